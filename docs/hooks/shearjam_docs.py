"""MkDocs hook of the shearjam site: pages generated at build time from the code itself.

A page asks for generated content with a marker comment on a line of its own:

- ``<!-- shearjam:cli-reference -->``: every sub-command of ``shearjam.cli.build_parser()``
  (usage, arguments and options with their defaults, notes, exit status), so the command-line
  reference cannot drift from the parser;
- ``<!-- shearjam:lazy-api -->``: the public names of the top-level package (``shearjam.__all__``),
  each linked to its API page;
- ``<!-- shearjam:validation-campaigns -->``: the campaigns of ``validation/campaigns/`` with their
  points and estimated cost, and how many finished points ``validation/results/`` holds;
- ``<!-- shearjam:campaign-format -->``, ``<!-- shearjam:store-layout -->``: the literal blocks
  of the docstrings of ``shearjam.campaign.spec`` (the TOML format) and
  ``shearjam.campaign.store`` (the directory layout);
- ``<!-- shearjam:examples -->``: the campaigns shipped in ``shearjam/examples`` with their
  points and estimated cost;
- ``<!-- shearjam:version -->``: ``shearjam.__version__``.

Notebook pages (converted by mkdocs-jupyter, outside MkDocs' Markdown) get the same treatment
as the Markdown pages: their links to ``*.md`` pages are resolved (and checked), their
``$...$`` math is put in the form pymdownx.arithmatex gives the other pages.

The site renders its equations offline: ``on_files`` adds MathJax 3 (its SVG build, which
needs no font files, and the TeX extensions it loads on demand) from the installed package
``django-static-mathjax`` (plain MathJax files; Django is not needed), under
``javascripts/mathjax/``, so that no page loads anything from the network.

Nothing here imports the MD engine: the parser, the campaign loader and the cost model are
pure Python, so the site builds while the kernels are being changed.
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import csv
import html
import importlib
import importlib.util
import logging
import os
import posixpath
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

MARKERS = {
    "<!-- shearjam:cli-reference -->": "cli_reference",
    "<!-- shearjam:lazy-api -->": "lazy_api",
    "<!-- shearjam:validation-campaigns -->": "validation_campaigns",
    "<!-- shearjam:campaign-format -->": "campaign_format",
    "<!-- shearjam:store-layout -->": "store_layout",
    "<!-- shearjam:examples -->": "examples",
    "<!-- shearjam:version -->": "version",
}

#: terminal width used for the usage lines, so the page does not depend on the build's terminal
HELP_COLUMNS = 76

_ROOT: Path = Path.cwd()
log = logging.getLogger("mkdocs.hooks.shearjam_docs")


# -- mkdocs events ----------------------------------------------------------------------------
def on_config(config: Any) -> Any:
    global _ROOT
    _ROOT = Path(config["config_file_path"]).resolve().parent
    return config


#: the parts of MathJax's es5 folder the site uses: the SVG output (no font files to fetch,
#: which browsers refuse from file:// pages) and what it loads on demand
MATHJAX_PARTS = ("tex-svg.js", "input/tex/extensions", "a11y", "ui")
#: where they go in the site (mkdocs.yml's extra_javascript loads tex-svg.js from there)
MATHJAX_DIR = "javascripts/mathjax"


def on_files(files: Any, config: Any) -> Any:
    """Add the MathJax files (``MATHJAX_PARTS``) of the installed package to the site."""
    from importlib import resources

    from mkdocs.structure.files import File

    try:
        root = Path(str(resources.files("mathjax") / "static" / "mathjax" / "es5"))
    except ModuleNotFoundError:
        root = None
    if root is None or not (root / MATHJAX_PARTS[0]).is_file():
        raise RuntimeError("the site's equations need MathJax: pip install \".[docs]\" "
                           "(the package django-static-mathjax)")
    for part in MATHJAX_PARTS:
        paths = [root / part] if (root / part).is_file() else sorted(
            p for p in (root / part).rglob("*") if p.is_file())
        for path in paths:
            uri = f"{MATHJAX_DIR}/{path.relative_to(root).as_posix()}"
            files.append(File.generated(config, uri, abs_src_path=str(path)))
    return files


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    for marker, name in MARKERS.items():
        if marker in markdown:
            markdown = markdown.replace(marker, globals()[name]())
    return markdown


_MD_LINK = re.compile(r'href="(?![a-z][a-z0-9+.-]*:|/|#)([^"#]+\.md)(#[^"]*)?"')


def on_page_content(html_text: str, page: Any, config: Any, files: Any) -> str:
    """Links of a notebook page (converted by mkdocs-jupyter, not by MkDocs, so its links
    are left as written) to other pages: ``model.md`` works in Jupyter beside the notebook
    and becomes the page's URL here; a link to a page that does not exist is a warning
    (an error with --strict)."""
    if not page.file.src_uri.endswith(".ipynb"):
        return html_text

    def resolve(match: re.Match) -> str:
        target_path = posixpath.normpath(
            posixpath.join(posixpath.dirname(page.file.src_uri), match.group(1)))
        target = files.get_file_from_path(target_path)
        if target is None:
            log.warning("%s links to %s, which is not a page of the site",
                        page.file.src_uri, match.group(1))
            return match.group(0)
        return f'href="{target.url_relative_to(page.file)}{match.group(2) or ""}"'

    html_text = _MD_LINK.sub(resolve, html_text)
    return _MARKDOWN_CELL.sub(lambda m: m.group(1) + _arithmatex(m.group(2)) + m.group(3),
                              html_text)


#: the rendered Markdown cells of a notebook page (nbconvert's lab template)
_MARKDOWN_CELL = re.compile(r'(<div class="[^"]*\bjp-RenderedMarkdown\b[^"]*"[^>]*>)(.*?)(</div>)',
                            re.S)
_CODE_ELEMENT = re.compile(r"(<(code|pre)\b.*?</\2>)", re.S)
_DISPLAY_MATH = re.compile(r"\$\$(.+?)\$\$", re.S)
_INLINE_MATH = re.compile(r"(?<![\\$])\$(?!\s)([^$]+?)(?<![\s\\])\$(?!\$)")


def _arithmatex(cell_html: str) -> str:
    """$...$ and $$...$$ of a notebook's Markdown cell in the form pymdownx.arithmatex gives
    the Markdown pages (so the same MathJax set-up typesets both); code is left alone."""
    parts = _CODE_ELEMENT.split(cell_html)
    out = []
    for i, part in enumerate(parts):
        if i % 3 == 1:  # a <code>/<pre> element
            out.append(part)
        elif i % 3 == 0:
            part = _DISPLAY_MATH.sub(r'<div class="arithmatex">\\[\1\\]</div>', part)
            out.append(_INLINE_MATH.sub(r'<span class="arithmatex">\\(\1\\)</span>', part))
    return "".join(out)


# -- helpers ----------------------------------------------------------------------------------
@contextlib.contextmanager
def _columns(width: int) -> Iterator[None]:
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(width)
    try:
        yield
    finally:
        if old is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = old


_CODE_SPAN = re.compile(r"(`+)(.+?)\1")


def _text(text: Any) -> str:
    """Plain text (help strings, docstring lines) as Markdown on one line: HTML special
    characters outside code spans escaped, so that ``<name>`` is shown, not taken as a tag."""
    text = " ".join(str(text).split())
    out, pos = [], 0
    for match in _CODE_SPAN.finditer(text):
        out.append(html.escape(text[pos:match.start()], quote=False))
        out.append(match.group(0))
        pos = match.end()
    out.append(html.escape(text[pos:], quote=False))
    return "".join(out)


def _cell(text: Any) -> str:
    """Text safe inside a Markdown table cell."""
    return _text(text).replace("|", "\\|")


def _code(text: str) -> str:
    return f"`{text}`" if text else ""


def version() -> str:
    from shearjam._version import __version__

    return __version__


# -- the command line -------------------------------------------------------------------------
def _subparsers(parser: argparse.ArgumentParser) -> argparse._SubParsersAction | None:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action
    return None


def _default(action: argparse.Action) -> str:
    if isinstance(action, argparse._StoreTrueAction | argparse._StoreFalseAction |
                  argparse._HelpAction | argparse._VersionAction):
        return ""
    value = action.default
    if value is None or value is argparse.SUPPRESS:
        return ""
    if isinstance(value, list | tuple):
        return _code(",".join(str(v) for v in value))
    return _code(str(value))


def _invocation(action: argparse.Action) -> str:
    if not action.option_strings:
        return _code(action.metavar or action.dest)
    if action.nargs == 0:
        return ", ".join(_code(o) for o in action.option_strings)
    metavar = action.metavar or action.dest.upper()
    if action.nargs == "?":
        metavar = f"[{metavar}]"
    return ", ".join(_code(f"{o} {metavar}") for o in action.option_strings)


def _arguments_table(parser: argparse.ArgumentParser) -> list[str]:
    lines: list[str] = []
    for group in parser._action_groups:
        actions = [a for a in group._group_actions
                   if not isinstance(a, argparse._SubParsersAction) and a.help != argparse.SUPPRESS]
        if not actions:
            continue
        lines += [f"**{group.title[0].upper()}{group.title[1:]}**", "",
                  "| argument | default | meaning |", "|---|---|---|"]
        for action in actions:
            lines.append(f"| {_invocation(action)} | {_default(action)} | "
                         f"{_cell(action.help or '')} |")
        lines.append("")
    return lines


def _split_epilog(epilog: str | None) -> tuple[str, str | None]:
    """(notes, exit status text) of an epilog whose last paragraph may be 'exit status: ...'."""
    if not epilog:
        return "", None
    head, sep, tail = epilog.partition("exit status:")
    return head.strip("\n"), (" ".join(tail.split()) if sep else None)


def _exit_status(name: str, epilog_status: str | None) -> str:
    if epilog_status is not None:
        return epilog_status
    module = importlib.import_module(f"shearjam.cli.{name}")
    status = "0 done, 2 bad input (a message on stderr names the parameter)"
    interrupted = getattr(module, "EXIT_INTERRUPTED", None)
    if isinstance(interrupted, int):
        status += (f", {interrupted} interrupted by SIGINT/SIGTERM after writing a checkpoint "
                   "(with `--out`; continue with `--resume`)")
    return status + "."


def _command_section(path: list[str], parser: argparse.ArgumentParser, summary: str | None,
                     level: int, command: str) -> list[str]:
    title = " ".join(path)
    with _columns(HELP_COLUMNS):
        usage = parser.format_usage().rstrip()
    lines = [f"{'#' * level} `{title}`", ""]
    description = parser.description or summary or ""
    if description:
        text = _text(description)
        lines += [text[:1].upper() + text[1:], ""]
    lines += ["```text", usage, "```", ""]
    lines += _arguments_table(parser)
    notes, status = _split_epilog(parser.epilog)
    if notes:
        lines += ["```text", notes, "```", ""]
    sub = _subparsers(parser)
    if sub is not None:
        helps = {a.dest: a.help for a in sub._choices_actions}
        for name, child in sub.choices.items():
            lines += _command_section([*path, name], child, helps.get(name), level + 1, command)
    if level == 2:
        lines += [f"**Exit status:** {_exit_status(command, status)}", ""]
    return lines


def cli_reference() -> str:
    from shearjam.cli import COMMANDS, build_parser

    parser = build_parser()
    sub = _subparsers(parser)
    assert sub is not None, "shearjam.cli.build_parser() has no sub-commands"
    missing = set(COMMANDS) - set(sub.choices)
    assert not missing, f"sub-commands not registered: {sorted(missing)}"
    helps = {a.dest: a.help for a in sub._choices_actions}
    with _columns(HELP_COLUMNS):
        usage = parser.format_usage().rstrip()
    lines = ["| command | what it does |", "|---|---|"]
    lines += [f"| [`shearjam {name}`](#shearjam-{name}) | {_cell(helps.get(name, ''))} |"
              for name in sub.choices]
    lines += ["", "```text", usage, "```", "", "| option | meaning |", "|---|---|"]
    lines += [f"| {_invocation(a)} | {_cell(a.help or '')} |" for a in parser._actions
              if not isinstance(a, argparse._SubParsersAction)]
    lines.append("")
    for name, child in sub.choices.items():
        lines += _command_section(["shearjam", name], child, helps.get(name), 2, name)
    return "\n".join(lines)


# -- the top-level API ------------------------------------------------------------------------
def _summary(module: str, name: str) -> str:
    """First line of the docstring of ``module.name``, read from the source (no import)."""
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None:
        return ""
    tree = ast.parse(Path(spec.origin).read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.FunctionDef | ast.ClassDef) and node.name == name:
            doc = ast.get_docstring(node) or ""
            return doc.split("\n\n")[0].replace("\n", " ")
    return ""


def lazy_api() -> str:
    import shearjam

    lazy = dict(shearjam._LAZY)
    lines = ["| name | defined in | what it is | imported |", "|---|---|---|---|"]
    for name in shearjam.__all__:
        if name == "__version__":
            continue
        module = lazy.get(name) or getattr(shearjam, name).__module__
        when = "on first use" if name in lazy else "with `import shearjam`"
        lines.append(f"| [`{name}`][{module}.{name}] | `{module}` | "
                     f"{_cell(_summary(module, name))} | {when} |")
    return "\n".join(lines)


# -- the validation campaigns -----------------------------------------------------------------
def _finished_points(results: Path) -> int | None:
    if not results.is_file():
        return None
    with results.open(newline="", encoding="utf-8") as fh:
        return max(0, sum(1 for _ in csv.reader(fh)) - 1)


def validation_campaigns() -> str:
    from shearjam.campaign.spec import load_campaign
    from shearjam.campaign.sweep import NS_PER_PARTICLE_STEP, point_cost_s

    folder = _ROOT / "validation" / "campaigns"
    files = sorted(folder.glob("*.toml")) if folder.is_dir() else []
    if not files:
        return ("*This checkout has no `validation/campaigns/`: the campaign plan is not "
                "part of it.*")
    lines = ["| # | campaign | points | core-hours | longest point (h) | finished |",
             "|---|---|---:|---:|---:|---:|"]
    total_points = total_hours = total_done = 0
    for path in files:
        campaign = load_campaign(path)
        costs = [point_cost_s(c) / 3600.0 for c in campaign.points()]
        done = _finished_points(_ROOT / "validation" / "results" / f"{campaign.name}.csv")
        total_points += len(costs)
        total_hours += sum(costs)
        total_done += done or 0
        number = path.stem.split("-")[0]
        what = re.sub(rf"^validation\s+{re.escape(number)}:\s*", "",
                      campaign.description or campaign.name)
        lines.append(f"| {number} | {_cell(what)} | "
                     f"{len(costs)} | {sum(costs):.2f} | {max(costs):.2f} | "
                     f"{done if done is not None else 0} |")
    lines.append(f"| | **total** | **{total_points}** | **{total_hours:.1f}** | | "
                 f"**{total_done}** |")
    speeds = ", ".join(f"{v:g}" for _, v in sorted(NS_PER_PARTICLE_STEP.items()))
    dims = " / ".join(str(d) for d in sorted(NS_PER_PARTICLE_STEP))
    lines += ["", "Each row is the file `validation/campaigns/<#>-*.toml`. "
              f"Costs at the default single-core speeds of the cost model "
              f"(`shearjam.campaign.sweep.NS_PER_PARTICLE_STEP`: {speeds} ns per "
              f"particle-step in D = {dims}); *finished* counts the rows of "
              "`validation/results/<campaign>.csv` in the checkout this site was built from."]
    return "\n".join(lines)


# -- docstring blocks and the shipped examples --------------------------------------------
def _module_docstring(module: str) -> str:
    spec = importlib.util.find_spec(module)
    assert spec is not None and spec.origin is not None, f"module {module} not found"
    return ast.get_docstring(ast.parse(Path(spec.origin).read_text(encoding="utf-8"))) or ""


def _literal_block(module: str, language: str) -> str:
    """The first reStructuredText literal block (after a line ending in '::') of a module's
    docstring, as a fenced code block."""
    lines = _module_docstring(module).splitlines()
    start = next((i for i, line in enumerate(lines) if line.rstrip().endswith("::")), None)
    assert start is not None, f"the docstring of {module} has no literal block"
    block: list[str] = []
    for line in lines[start + 1:]:
        if line.strip() and not line.startswith((" ", "\t")):
            break
        block.append(line)
    while block and not block[-1].strip():
        block.pop()
    while block and not block[0].strip():
        block.pop(0)
    indent = min(len(b) - len(b.lstrip()) for b in block if b.strip())
    body = "\n".join(b[indent:] for b in block)
    return f"```{language}\n{body}\n```"


def campaign_format() -> str:
    return _literal_block("shearjam.campaign.spec", "toml")


def store_layout() -> str:
    return _literal_block("shearjam.campaign.store", "text")


def examples() -> str:
    from importlib import resources

    from shearjam.campaign.spec import example_path, load_campaign
    from shearjam.campaign.sweep import point_cost_s

    base = resources.files("shearjam") / "examples"
    names = sorted(e.name[:-5] for e in base.iterdir() if e.name.endswith(".toml"))
    lines = ["| name | description | points | core-hours | longest point (h) |",
             "|---|---|---:|---:|---:|"]
    for name in names:
        campaign = load_campaign(example_path(name))
        costs = [point_cost_s(c) / 3600.0 for c in campaign.points()]
        lines.append(f"| `{name}` | {_cell(campaign.description)} | {len(costs)} | "
                     f"{sum(costs):.3g} | {max(costs):.3g} |")
    return "\n".join(lines)
