"""The tutorial notebook (docs/tutorial.ipynb) runs from top to bottom, in its reduced size.

The notebook is executed in a fresh kernel of this interpreter with
SHEARJAM_TUTORIAL_SIZE=ci (tiny systems at high rates), its files going to a temporary
directory. Every cell must run without error, and the figures must be there.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip(
    "nbformat", reason="the tutorial test needs nbformat (pip install '.[test]')")
nbclient = pytest.importorskip(
    "nbclient", reason="the tutorial test needs nbclient (pip install '.[test]')")
pytest.importorskip("ipykernel", reason="the tutorial test needs ipykernel (pip install '.[test]')")

NOTEBOOK = Path(__file__).resolve().parents[1] / "docs" / "tutorial.ipynb"
KERNEL = "shearjam-tutorial-test"
#: seconds one cell may take (the first cell to simulate compiles the kernels when the numba
#: cache is cold, about a minute on 2 cores)
CELL_TIMEOUT = 600


def _kernel_spec(root: Path) -> None:
    """A kernel spec that runs ipykernel in this very interpreter, whatever else is installed."""
    spec = root / "kernels" / KERNEL
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "shearjam test", "language": "python"}))


def _outputs(nb, kind: str) -> list:
    return [o for cell in nb.cells if cell.cell_type == "code"
            for o in cell.get("outputs", []) if kind in o.get("data", {})]


def test_tutorial_notebook_runs_in_ci_size(tmp_path, monkeypatch):
    assert NOTEBOOK.is_file(), f"{NOTEBOOK} is missing"
    jupyter = tmp_path / "jupyter"
    _kernel_spec(jupyter)
    monkeypatch.setenv("JUPYTER_PATH", str(jupyter))
    monkeypatch.setenv("SHEARJAM_TUTORIAL_SIZE", "ci")
    monkeypatch.setenv("SHEARJAM_TUTORIAL_DIR", str(tmp_path / "work"))
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")

    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(nb, kernel_name=KERNEL, timeout=CELL_TIMEOUT,
                                     resources={"metadata": {"path": str(tmp_path)}})
    start = time.perf_counter()
    client.execute()  # raises CellExecutionError, with the cell and traceback, on any error
    elapsed = time.perf_counter() - start
    print(f"tutorial (ci size) executed in {elapsed:.1f} s")

    errors = [o for cell in nb.cells if cell.cell_type == "code"
              for o in cell.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors
    assert len(_outputs(nb, "image/png")) >= 2  # the time series and the collapse figure
    work = tmp_path / "work"
    store = work / "tutorial-ci.store"
    assert (store / "summary.parquet").is_file()
    assert len(list((store / "points").iterdir())) == 12  # 4 phi x 3 rates, all finished
    assert (work / "analysis" / "collapse_S.png").is_file()
    assert (work / "analysis" / "fits.json").is_file()
