"""docs/validation.md quotes the report: every result number on it is marked with the
report.json key it comes from, and must agree with report.json to the precision it is
printed with.

Markers (HTML comments, invisible on the site):

- ``<!-- report: KEY KEY ... -->`` right after the numbers it covers: the last k numbers of
  the text since the previous marker are compared, in order, with the k keys. A KEY is a
  path under report.json's ``headline``, its parts joined by ``/`` (an integer part indexes
  a list); ``a/b/{x,y}`` stands for ``a/b/x a/b/y``. A printed number with d decimals agrees
  when it is the value rounded to d decimals (half a unit of the last digit).
- ``<!-- given -->``: the numbers since the previous marker are inputs or definitions (the
  theory's exponents, the campaign's state points), not results.
- Between ``<!-- checked -->`` and ``<!-- /checked -->`` every number with a decimal point
  must be covered by one of the two (inline code is left out).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "validation.md"
REPORT = ROOT / "docs" / "report" / "report.json"

MARKER = re.compile(r"<!--\s*(report:\s*(?P<keys>.*?)|(?P<given>given)|(?P<open>checked)|"
                    r"(?P<close>/checked))\s*-->", re.S)
NUMBER = re.compile(r"(?<![\w.])[+\-−]?\d+(?:\.\d+)?(?![\w.]*\d)")
DECIMAL = re.compile(r"(?<![\w.])\d+\.\d+")
CODE = re.compile(r"`[^`\n]*`")
# a LaTeX command glued to a number (``\pm0.02``) would hide it from NUMBER's look-behind
LATEX_COMMAND = re.compile(r"\\[A-Za-z]+")


def _blank_code(text: str) -> str:
    """Inline code and LaTeX command names replaced by spaces (offsets kept)."""
    text = CODE.sub(lambda m: " " * len(m.group(0)), text)
    return LATEX_COMMAND.sub(lambda m: " " * len(m.group(0)), text)


def expand(keys: str) -> list[str]:
    """The keys of a marker, each ``{x,y}`` expanded in order (the first group outermost:
    ``{T,S}/{a,b}`` is T/a T/b S/a S/b)."""
    out = []
    for key in keys.split():
        m = re.search(r"\{([^}]*)\}", key)
        if m:
            out += expand(" ".join(key[:m.start()] + alt + key[m.end():]
                                   for alt in m.group(1).split(",")))
        else:
            out.append(key)
    return out


def lookup(headline: dict, key: str):
    node = headline
    for part in key.split("/"):
        if isinstance(node, list):
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            raise KeyError(f"{key}: no '{part}' in report.json's headline")
    return node


def _decimals(printed: str) -> int:
    return len(printed.split(".")[1]) if "." in printed else 0


def agrees(printed: str, value: float) -> bool:
    number = float(printed.replace("−", "-"))
    return abs(number - value) <= 0.5 * 10.0 ** -_decimals(printed) * (1 + 1e-9) + 1e-12


def check_page(text: str, headline: dict) -> tuple[list[str], list[str]]:
    """(disagreements, uncovered decimal numbers in the checked region) of a page."""
    plain = _blank_code(text)
    bad, uncovered = [], []
    start, region = 0, False
    for m in MARKER.finditer(plain):
        segment = plain[start:m.start()]
        numbers = list(NUMBER.finditer(segment))
        covered: set[int] = set()
        if m.group("keys") is not None:
            keys = expand(m.group("keys"))
            line = text.count("\n", 0, m.start()) + 1
            if len(numbers) < len(keys):
                bad.append(f"line {line}: {len(keys)} keys but {len(numbers)} numbers before "
                           "the marker")
            for num, key in zip(numbers[-len(keys):], keys, strict=False):
                covered.add(num.start())
                try:
                    value = lookup(headline, key)
                except KeyError as exc:
                    bad.append(f"line {line}: {exc}")
                    continue
                if not isinstance(value, int | float) or isinstance(value, bool):
                    bad.append(f"line {line}: {key} is {value!r}, not a number")
                elif not agrees(num.group(0), float(value)):
                    bad.append(f"line {line}: the page says {num.group(0)}, report.json's "
                               f"{key} is {value:.6g}")
        elif m.group("given") is not None:
            covered = {n.start() for n in numbers}
        if region:
            for d in DECIMAL.finditer(segment):
                if not any(n.start() <= d.start() < n.end() for n in numbers
                           if n.start() in covered):
                    line = text.count("\n", 0, start + d.start()) + 1
                    uncovered.append(f"line {line}: {d.group(0)}")
        if m.group("open") is not None:
            region = True
        elif m.group("close") is not None:
            region = False
        start = m.end()
    if region:
        tail = plain[start:]
        uncovered += [f"after the last marker: {d.group(0)}" for d in DECIMAL.finditer(tail)]
    return bad, uncovered


@pytest.fixture(scope="module")
def headline() -> dict:
    return json.loads(REPORT.read_text())["headline"]


def test_every_marked_number_agrees_with_report_json(headline):
    text = PAGE.read_text()
    assert "<!-- report:" in text
    bad, _ = check_page(text, headline)
    assert not bad, "docs/validation.md disagrees with report.json:\n" + "\n".join(bad)


def test_every_result_number_is_marked(headline):
    text = PAGE.read_text()
    assert "<!-- checked -->" in text
    _, uncovered = check_page(text, headline)
    assert not uncovered, ("numbers in the checked part of docs/validation.md without a "
                           "marker:\n" + "\n".join(uncovered))


def test_the_check_catches_a_wrong_number():
    head = {"D2": {"budget": {"alpha": {"value": 2.1474, "stat": 0.0379}}}}
    good = ("<!-- checked -->$\\alpha = 2.15 \\pm 0.04$ <!-- report: "
            "D2/budget/alpha/{value,stat} --><!-- /checked -->")
    assert check_page(good, head) == ([], [])
    wrong = good.replace("2.15", "2.16")
    bad, _ = check_page(wrong, head)
    assert bad and "2.16" in bad[0]
    # an unmarked result number in the checked part is flagged
    _, uncovered = check_page("<!-- checked -->beta = 3.05<!-- /checked -->", head)
    assert uncovered
    # a missing key is flagged, and the precision printed is the precision checked
    assert check_page("x 2.147 <!-- report: D2/budget/alpha/value -->", head)[0] == []
    assert check_page("x 2.146 <!-- report: D2/budget/alpha/value -->", head)[0]
    assert check_page("x 2.15 <!-- report: D2/budget/beta/value -->", head)[0]


def test_a_number_after_a_latex_command_is_seen():
    head = {"a": {"value": 2.15, "err": 0.04}}
    assert check_page("<!-- checked -->$2.15\\pm0.04$ <!-- report: a/{value,err} -->"
                      "<!-- /checked -->", head) == ([], [])
    assert check_page("<!-- checked -->$2.15\\pm0.05$ <!-- report: a/{value,err} -->"
                      "<!-- /checked -->", head)[0]
    _, uncovered = check_page("<!-- checked -->$\\alpha\\pm0.05$<!-- /checked -->", head)
    assert uncovered


def test_brace_groups_expand_in_reading_order():
    assert expand("a/{T,S}/{v,e} b") == ["a/T/v", "a/T/e", "a/S/v", "a/S/e", "b"]


def test_signs_and_unicode_minus():
    head = {"a": -1.938, "b": 1.577}
    assert check_page("−1.9 and +1.6 <!-- report: a b -->", head)[0] == []
    assert check_page("1.9 and +1.6 <!-- report: a b -->", head)[0]
