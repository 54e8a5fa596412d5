"""The tutorial notebook (docs/tutorial.ipynb): its stored outputs belong to its code, and it
runs from top to bottom in a reduced size.

The site shows the outputs stored by ``docs/run_tutorial.py`` (the full size). Here the same
cells run with tiny systems at high rates: ``CI_SIZES`` replaces the sizes in the cells'
sources (each replacement must match, so a changed cell fails here rather than running at
full size), in a fresh kernel of this interpreter, its files in a temporary directory.
"""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip(
    "nbformat", reason="the tutorial test needs nbformat (pip install '.[test]')")
pytest.importorskip("nbclient", reason="the tutorial test needs nbclient (pip install '.[test]')")
pytest.importorskip("ipykernel", reason="the tutorial test needs ipykernel (pip install '.[test]')")

SCRIPT = Path(__file__).resolve().parents[1] / "docs" / "run_tutorial.py"
_spec = importlib.util.spec_from_file_location("run_tutorial", SCRIPT)
run_tutorial = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(run_tutorial)

#: the reduced sizes: (text in a code cell, its replacement)
CI_SIZES = [
    ("config = RunConfig(dim=2, n=1000, phi=0.80, rate=1e-4)",
     "config = RunConfig(dim=2, n=256, phi=0.80, rate=1e-3, equil_strain=0.5, strain=1.0)"),
    ('''grid = dict(n=512, phi=[0.80, 0.82, 0.83, 0.835, 0.85, 0.855, 0.87],
            rates=[1e-4, 3e-4, 1e-3, 3e-3],
            equil=1.0, equil_min_time=200.0, measure=2.0, min_time=500.0)''',
     '''grid = dict(n=128, phi=[0.80, 0.82, 0.86, 0.88], rates=[1e-3, 3e-3, 1e-2],
            equil=0.3, equil_min_time=20.0, measure=0.5, min_time=50.0)'''),
    ("workers = None", "workers = 2"),
    ("n_bootstrap = 50", "n_bootstrap = 5"),
    ('''base = RunConfig(dim=2, n=1000, phi=0.80)   # strains 1 + 2 per stage
rates = (1e-3, 3e-4, 1e-4)''',
     '''base = RunConfig(dim=2, n=128, phi=0.78, equil_strain=0.3, strain=1.0)
rates = (1e-2, 3e-3)'''),
    ('WORK = Path(tempfile.mkdtemp(prefix="shearjam-tutorial-"))',
     'import os\nWORK = Path(os.environ["SHEARJAM_TUTORIAL_DIR"])'),
]


def _outputs(nb, kind: str) -> list:
    return [o for cell in nb.cells if cell.cell_type == "code"
            for o in cell.get("outputs", []) if kind in o.get("data", {})]


def test_stored_outputs_belong_to_the_code_and_show_the_figures():
    nb = nbformat.read(run_tutorial.NOTEBOOK, as_version=4)
    stored = nb.metadata.get("shearjam", {})
    assert stored.get("sources_sha256") == run_tutorial.sources_sha256(nb), \
        "a code cell changed after its outputs were stored: run python docs/run_tutorial.py"
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    assert all(cell.get("execution_count") for cell in code)
    assert not [o for cell in code for o in cell.get("outputs", [])
                if o.get("output_type") == "error"]
    assert len(_outputs(nb, "image/png")) >= 2  # the time series and the collapse figure
    text = "".join(o.get("text", "") for cell in code for o in cell.get("outputs", []))
    assert "SHEARJAM_TUTORIAL" not in text and "tutorial-ci" not in text


def test_tutorial_notebook_runs_in_ci_size(tmp_path, monkeypatch):
    nb = nbformat.read(run_tutorial.NOTEBOOK, as_version=4)
    for old, new in CI_SIZES:
        cells = [cell for cell in nb.cells if cell.cell_type == "code" and old in cell.source]
        assert len(cells) == 1, f"the tutorial no longer holds {old!r}"
        cells[0].source = cells[0].source.replace(old, new)
    monkeypatch.setenv("JUPYTER_PATH", str(run_tutorial.kernel_spec(tmp_path / "jupyter")))
    monkeypatch.setenv("SHEARJAM_TUTORIAL_DIR", str(tmp_path / "work"))
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    (tmp_path / "work").mkdir()
    start = time.perf_counter()
    run_tutorial.execute(nb, tmp_path, timeout=600)
    print(f"tutorial (ci size) executed in {time.perf_counter() - start:.1f} s")

    assert len(_outputs(nb, "image/png")) >= 2  # the time series and the collapse figure
    work = tmp_path / "work"
    store = work / "tutorial.store"
    assert (store / "summary.parquet").is_file()
    assert len(list((store / "points").iterdir())) == 12  # 4 phi x 3 rates, all finished
    assert (work / "analysis" / "collapse_S.png").is_file()
    assert (work / "analysis" / "fits.json").is_file()
