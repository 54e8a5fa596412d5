"""Execute docs/tutorial.ipynb at its full size and store the outputs in it (the site shows
them; mkdocs does not execute notebooks).

    python docs/run_tutorial.py            # a few minutes; then commit docs/tutorial.ipynb

The notebook's metadata records the sha256 of its code cells and the version that ran them;
tests/test_tutorial.py fails when a code cell changed after the outputs were stored.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

NOTEBOOK = Path(__file__).resolve().parent / "tutorial.ipynb"
KERNEL = "shearjam-tutorial"


def sources_sha256(nb: Any) -> str:
    """sha256 of the code cells' sources, in order: what the stored outputs belong to."""
    code = [cell.source for cell in nb.cells if cell.cell_type == "code"]
    return hashlib.sha256(json.dumps(code).encode()).hexdigest()


def kernel_spec(root: Path) -> Path:
    """A kernel spec (under ``root``, for JUPYTER_PATH) that runs ipykernel in this very
    interpreter, whatever else is installed."""
    spec = root / "kernels" / KERNEL
    spec.mkdir(parents=True, exist_ok=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "shearjam", "language": "python"}))
    return root


def execute(nb: Any, cwd: Path, timeout: float = 1800) -> float:
    """Run every cell of ``nb`` in a fresh kernel (outputs stored in ``nb``); seconds taken.
    Set JUPYTER_PATH to a ``kernel_spec`` root first."""
    import nbclient

    client = nbclient.NotebookClient(nb, kernel_name=KERNEL, timeout=timeout,
                                     resources={"metadata": {"path": str(cwd)}})
    start = time.perf_counter()
    client.execute()  # raises CellExecutionError, with the cell and traceback, on any error
    return time.perf_counter() - start


def main() -> int:
    import os

    import nbformat

    from shearjam import __version__

    nb = nbformat.read(NOTEBOOK, as_version=4)
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["JUPYTER_PATH"] = str(kernel_spec(Path(tmp) / "jupyter"))
        os.environ["MPLBACKEND"] = "module://matplotlib_inline.backend_inline"
        seconds = execute(nb, Path(tmp))
    nb.metadata["kernelspec"] = {"display_name": "Python 3", "language": "python",
                                 "name": "python3"}
    nb.metadata["shearjam"] = {"sources_sha256": sources_sha256(nb), "version": __version__,
                               "seconds": round(seconds, 1)}
    nbformat.write(nb, NOTEBOOK)
    print(f"{NOTEBOOK}: executed in {seconds:.0f} s, outputs stored")
    return 0


if __name__ == "__main__":
    sys.exit(main())
