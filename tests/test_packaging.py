"""Installation: dask is optional (the cluster extra), local sweeps never import it; the
citation file names the current version."""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap
from pathlib import Path

from shearjam._version import BASE_VERSION

ROOT = Path(__file__).resolve().parents[1]

#: run before the code under test: dask and distributed cannot be imported
WITHOUT_DASK = "import sys; sys.modules['dask'] = None; sys.modules['distributed'] = None\n"


def _run(code: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", WITHOUT_DASK + textwrap.dedent(code)],
                          cwd=cwd, capture_output=True, text=True, timeout=300)


def test_local_sweep_plans_and_imports_without_dask(tmp_path: Path) -> None:
    proc = _run("""
        from shearjam.cli import main
        import shearjam.campaign.sweep
        code = main(["sweep", "small", "--dry-run"])
        assert not {"dask", "distributed"} & {m for m in sys.modules if sys.modules[m]}
        sys.exit(code)
    """, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "todo" in proc.stdout


def test_scheduler_without_dask_names_the_extra(tmp_path: Path) -> None:
    proc = _run("""
        from shearjam.cli import main
        sys.exit(main(["sweep", "small", "--scheduler", "tcp://127.0.0.1:1",
                       "--store", "s.store"]))
    """, tmp_path)
    assert proc.returncode == 2
    assert 'pip install ".[cluster]"' in proc.stderr and "Traceback" not in proc.stderr


def test_citation_file_has_the_version_and_the_paper() -> None:
    text = (ROOT / "CITATION.cff").read_text()
    assert re.search(r"^version: (\S+)$", text, re.M)[1] == BASE_VERSION
    assert "Universal scaling for the jamming transition" in text and "start: 647" in text
    assert f"## [Unreleased] — {BASE_VERSION.split('.dev')[0]}" in \
        (ROOT / "CHANGELOG.md").read_text()


def test_the_site_loads_nothing_from_the_network() -> None:
    """The docs render offline: MathJax comes from the site (docs/hooks/shearjam_docs.py
    copies it in), and the theme uses the system's fonts."""
    config = (ROOT / "mkdocs.yml").read_text()
    scripts = re.search(r"^extra_javascript:\n((?:  - .*\n)+)", config, re.M)[1]
    assert "javascripts/mathjax/tex-svg.js" in scripts and "://" not in scripts
    assert re.search(r"^  font: false$", config, re.M)
