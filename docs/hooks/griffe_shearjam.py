"""Griffe extension of the shearjam site: how the package's docstring conventions render.

Three conventions of the sources are shown as meant, without touching the sources:

1. ``#:`` comments above a module or class attribute are its documentation (the Sphinx
   convention; Griffe alone reads only a string literal after the assignment).
2. Plain-text parameter lists become Markdown lists (below).
3. The public API comes first on a module's page: a module without ``__all__`` is given one
   (``public_first``), which mkdocs.yml's ``members_order: [__all__, source]`` follows: the
   names that ``shearjam.__all__`` takes from the module, then its other classes and
   functions, then its constants, each in source order.

Many docstrings of the package describe their parameters in plain text, one per line::

    settings: how to compute it (skins, record limit, threads); changes speed, not physics.
    checkpoint_dir: where checkpoints go; with ``resume`` an existing checkpoint there for the
        same configuration is continued, ...

Rendered as Markdown, such lines run together into one paragraph. This extension turns a
paragraph made of such lines into a bulleted list before the docstring is rendered, without
touching the source. It is conservative: a line is an item only if it starts with names of
the object's own parameters or members (``name:`` or ``name1, name2:``), at the start of a
paragraph (or after a line ending with ':'), continued only by more indented lines; a
paragraph that does not fit this pattern as a whole is left as it is. Google-style sections
(``Parameters:`` ...) are left to the docstring parser.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ITEM = re.compile(r"^(?P<indent>\s*)(?P<names>[A-Za-z_]\w*(?:\s*,\s*[A-Za-z_]\w*)*)\s*:"
                   r"\s+(?P<text>\S.*)$")
_SECTION = re.compile(r"^\s*(Args|Arguments|Parameters|Params|Attributes|Returns?|Raises|Yields|"
                      r"Examples?|Notes?|Warnings?|Other Parameters|Receives|Methods|Functions|"
                      r"Classes|Modules)\s*:\s*$")
_ENDS_SENTENCE = (".", ";", ")", "!", "?")


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


_Parsed = tuple[list[str], list[list[str]], list[str]]


def _items(lines: list[str], names: set[str]) -> _Parsed | None:
    """(lines before the list, items as (names, text lines), lines after) or None."""
    start = None
    for i, line in enumerate(lines):
        match = _ITEM.match(line)
        if match and set(re.split(r"\s*,\s*", match["names"])) <= names:
            start = i
            break
    if start is None:
        return None
    head = lines[:start]
    if head and (not head[-1].rstrip().endswith(":") or _SECTION.match(head[-1])):
        return None
    indent = _indent(lines[start])
    items: list[list[str]] = []
    j = start
    while j < len(lines):
        line = lines[j]
        match = _ITEM.match(line)
        if match and _indent(line) == indent and \
                set(re.split(r"\s*,\s*", match["names"])) <= names:
            items.append([match["names"], match["text"]])
        elif _indent(line) > indent:
            items[-1].append(line.strip())
        elif items[-1][-1].rstrip().endswith(_ENDS_SENTENCE):
            break  # a new paragraph follows the list
        else:
            return None  # prose that merely contains "name:" at a line start
        j += 1
    return head, items, lines[j:]


def convert(text: str, names: set[str]) -> str:
    """The docstring ``text`` with its plain parameter paragraphs as Markdown lists."""
    out: list[str] = []
    for paragraph in re.split(r"\n\s*\n", text):
        lines = paragraph.split("\n")
        parsed = _items(lines, names) if names else None
        if parsed is None:
            out.append(paragraph)
            continue
        head, items, tail = parsed
        block = [line.strip() for line in head]
        if block:
            block.append("")
        for names_text, *rest in items:
            label = ", ".join(f"`{n}`" for n in re.split(r"\s*,\s*", names_text))
            block.append(f"- {label}: {' '.join(rest)}")
        if tail:
            block += ["", *[line.strip() for line in tail]]
        out.append("\n".join(block))
    return "\n\n".join(out)


def _names(obj: Any) -> set[str]:
    names: set[str] = set()
    if isinstance(obj, griffe.Function):
        names |= {p.name for p in obj.parameters}
    elif isinstance(obj, griffe.Class):
        names |= {n for n in obj.members if not n.startswith("_")}
        try:
            names |= {p.name for p in obj.parameters}
        except Exception:  # no __init__ to read the parameters from
            pass
    names.discard("self")
    names.discard("cls")
    return names


def comment_docstring(attribute: griffe.Attribute) -> str | None:
    """The ``#:`` comment lines right above an attribute's assignment, or None."""
    lines = attribute.module.lines
    if not lines or attribute.lineno is None:
        return None
    comment: list[str] = []
    i = attribute.lineno - 2  # the line above the assignment (lineno counts from 1)
    while i >= 0 and lines[i].lstrip().startswith("#:"):
        comment.insert(0, lines[i].lstrip()[2:].strip())
        i -= 1
    return "\n".join(comment) or None


def _top_level_sources() -> dict[str, list[str]]:
    """module -> the names of ``shearjam.__all__`` defined there, in ``__all__``'s order."""
    import shearjam

    sources: dict[str, list[str]] = {}
    for name in shearjam.__all__:
        module = shearjam._LAZY.get(name) or getattr(getattr(shearjam, name), "__module__", "")
        sources.setdefault(module, []).append(name)
    return sources


def public_first(module: griffe.Module, api: list[str]) -> None:
    """Give ``module`` (if it has no ``__all__``) the exports ``api`` (the top-level names
    it defines), its other public classes and functions, then its public attributes."""
    if module.exports is not None:
        return
    own = sorted((m for m in module.members.values()
                  if not m.is_alias and not m.name.startswith("_") and m.name not in api
                  and not isinstance(m, griffe.Module)), key=lambda m: m.lineno or 0)
    module.exports = [n for n in api if n in module.members] + \
        [m.name for m in own if not isinstance(m, griffe.Attribute)] + \
        [m.name for m in own if isinstance(m, griffe.Attribute)]


class ShearjamDocstrings(griffe.Extension):
    """``#:`` attribute comments as docstrings; plain parameter paragraphs as lists."""

    def __init__(self) -> None:
        self._done: set[str] = set()
        self._api = _top_level_sources()

    def _walk(self, obj: Any) -> None:
        for member in obj.members.values():
            if member.is_alias or member.path in self._done:
                continue
            self._done.add(member.path)
            if isinstance(member, griffe.Attribute) and member.docstring is None:
                text = comment_docstring(member)
                if text:
                    member.docstring = griffe.Docstring(text, lineno=member.lineno,
                                                        parent=member)
            elif isinstance(member, griffe.Function | griffe.Class) and member.docstring:
                member.docstring.value = convert(member.docstring.value, _names(member))
            if isinstance(member, griffe.Module):
                public_first(member, self._api.get(member.path, []))
            if isinstance(member, griffe.Module | griffe.Class):
                self._walk(member)

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        self._walk(pkg)

    def on_package_loaded(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        """The same event in older versions of Griffe."""
        self._walk(pkg)
