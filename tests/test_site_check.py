"""The documentation build check (.ci/check_site.py) finds missing and unlinked figures."""

from __future__ import annotations

import importlib.util
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / ".ci" / "check_site.py"


def _check():
    spec = importlib.util.spec_from_file_location("check_site", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.check


def _page(path: Path, body: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"<html><body>{body}</body></html>")


def test_a_complete_site_passes(tmp_path):
    (tmp_path / "report" / "figures").mkdir(parents=True)
    (tmp_path / "report" / "figures" / "a.png").write_bytes(b"png")
    _page(tmp_path / "report" / "report" / "index.html",
          '<a href="../figures/a.png"><img src="../figures/a.png"></a>'
          '<img src="https://example.org/x.png"><a href="#top">top</a>')
    assert _check()(tmp_path) == []


def test_missing_and_unlinked_figures_are_named(tmp_path):
    (tmp_path / "report" / "figures").mkdir(parents=True)
    (tmp_path / "report" / "figures" / "a.png").write_bytes(b"png")
    _page(tmp_path / "report" / "report" / "index.html",
          '<img src="../figures/a.png"><a href="../figures/gone.pdf">pdf</a>')
    _page(tmp_path / "index.html", '<img src="assets/logo.svg">')
    problems = _check()(tmp_path)
    assert any("gone.pdf is not in the build" in p for p in problems)
    assert any("logo.svg is not in the build" in p for p in problems)
    assert any("a.png is not a link to its full size" in p for p in problems)


def test_a_site_without_the_report_fails(tmp_path):
    _page(tmp_path / "index.html", "nothing")
    assert any("report/report/index.html" in p for p in _check()(tmp_path))
