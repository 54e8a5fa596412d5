"""Recompute the errors of exported result tables from their stored time series.

The engines that computed the campaign (0.1 and the frozen copies of 0.2.dev) estimated
errors with the plateau rule alone, which is low for measured windows of a few dozen
correlation times (docs/model.md, section 8.3; validation/seed_errors.py). The time series
of every point are kept in its store, so the errors can be recomputed with the current
estimator without rerunning anything. For each table `results/<name>.csv` whose store
`stores/<name>.store` is here, this replaces, row by row (matched by point_id), the columns
`<observable>_err`, `energy_balance_err`, `n_eff` and `errors_converged`, checks that the
recomputed means equal the stored ones, and adds `errors_by` (the version of shearjam that
recomputed them; `version` stays the engine's). Written atomically.

Run with the current package (export.sh calls it after each export):

    .venv/bin/python validation/reestimate.py [NAME ...]      # default: every table
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import pandas as pd

from shearjam import __version__
from shearjam.md.result import estimate_fields, read_timeseries

HERE = Path(__file__).resolve().parent
STORES = HERE / "stores"
RESULTS = HERE / "results"
#: relative difference allowed between a stored and a recomputed mean (both are float64
#: means of the same array; they differ only by summation order, if at all)
MEAN_TOLERANCE = 1e-9


def reestimate_row(point: Path, row: pd.Series) -> dict:
    """The recomputed statistical columns of one table row, from its point's files."""
    summary = json.loads((point / "summary.json").read_text())
    ts = read_timeseries(point / "timeseries.h5")
    fields = estimate_fields(ts, summary["rate"], summary["number_density"],
                             rattler_free="Z_nr_err" in summary)
    update = {}
    for key, value in fields.items():
        if key.endswith("_err") and key in row.index:
            update[key] = value
        elif key in row.index and isinstance(value, float):
            stored = float(row[key])
            if not math.isclose(stored, value, rel_tol=MEAN_TOLERANCE, abs_tol=1e-300):
                raise ValueError(f"{point.name}: recomputed {key} = {value!r} differs from "
                                 f"the stored {stored!r}")
    update["n_eff"] = json.dumps(fields["n_eff"])
    update["errors_converged"] = fields["errors_converged"]
    update["errors_by"] = __version__
    return update


def reestimate(table_path: Path, store: Path) -> int:
    table = pd.read_csv(table_path)
    updates = [reestimate_row(store / "points" / row["point_id"], row)
               for _, row in table.iterrows()]
    new = pd.DataFrame(updates, index=table.index)
    for column in new.columns:
        table[column] = new[column]
    tmp = table_path.with_name(f".{table_path.name}.{os.getpid()}.tmp")
    table.to_csv(tmp, index=False)
    os.replace(tmp, table_path)
    return len(table)


def main(names: list[str]) -> int:
    tables = ([RESULTS / f"{n.removesuffix('.store')}.csv" for n in names] if names
              else sorted(RESULTS.glob("*.csv")))
    status = 0
    for table_path in tables:
        store = STORES / f"{table_path.stem}.store"
        if not table_path.is_file() or not (store / "points").is_dir():
            print(f"{table_path.stem}: no table or no store here; left as it is",
                  file=sys.stderr)
            continue
        try:
            rows = reestimate(table_path, store)
        except Exception as exc:  # report and go on with the others
            print(f"{table_path.stem}: not re-estimated: {type(exc).__name__}: {exc}",
                  file=sys.stderr)
            status = 1
            continue
        print(f"{table_path}: errors of {rows} points recomputed ({__version__})")
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
