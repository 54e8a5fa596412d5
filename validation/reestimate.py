"""Recompute the errors of exported result tables from their stored time series.

The engines that computed the campaign (0.1 and the frozen copies of 0.2.dev) estimated
errors with the plateau rule alone, which is low for measured windows of a few dozen
correlation times (docs/model.md, section 8.3; validation/seed_errors.py). The time series
of every point are kept in its store, so the errors can be recomputed with the current
estimator without rerunning anything. For each table `results/<name>.csv` whose store
`stores/<name>.store` is here, this replaces, row by row (matched by point_id), the columns
`<observable>_err`, `energy_balance_err`, `n_eff` and `errors_converged`, checks that the
recomputed means equal the stored ones, and adds `errors_by` (the version of shearjam that
recomputed them; `version` stays the engine's), and `<observable>_halves_z` for T, S, P, Z
(second half of the measured window against the first, in their errors:
`shearjam.md.stats.halves_z`). Written atomically. The rate-ramp tables
`ramps/results/<name>.csv` (one row per stage of `ramps/runs/<name>/`) get the same.

A row whose recomputed columns come out as they were keeps its `errors_by`, so a table
changes only where a number does. "As they were" is the row itself, or, with `--previous
DIR`, the row of the same point in `DIR/<name>.csv` (export.sh keeps the tables there before
export.py rewrites them from the stores, with the engine's errors).

Run with the current package (export.sh calls it after each export; rerun it after copying
a ramp's flowcurve.csv into ramps/results/):

    .venv/bin/python validation/reestimate.py [--previous DIR] [NAME ...]
        # default: every table, ramps too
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
RAMPS = HERE / "ramps"
#: relative difference allowed between a stored and a recomputed mean (both are float64
#: means of the same array; they differ only by summation order, if at all)
MEAN_TOLERANCE = 1e-9


def reestimate_row(run: Path, row: pd.Series, before: pd.Series | None = None) -> dict:
    """The recomputed statistical columns of one table row, from the files of its run (a
    store's point, or a ramp's stage). ``before``: the row as it was (default ``row``); if
    every recomputed column equals it, its ``errors_by`` is kept."""
    summary = json.loads((run / "summary.json").read_text())
    ts = read_timeseries(run / "timeseries.h5")
    fields = estimate_fields(ts, summary["rate"], summary["number_density"],
                             rattler_free="Z_nr_err" in summary)
    update = {}
    for key, value in fields.items():
        if key.endswith("_err") and key in row.index:
            update[key] = value
        elif key in row.index and isinstance(value, float):
            stored = float(row[key])
            if not math.isclose(stored, value, rel_tol=MEAN_TOLERANCE, abs_tol=1e-300):
                raise ValueError(f"{run}: recomputed {key} = {value!r} differs from the "
                                 f"stored {stored!r}")
    if "n_eff" in row.index:
        update["n_eff"] = json.dumps(fields["n_eff"])
    for key, z in fields["halves_z"].items():  # the stationarity test of each row
        update[f"{key}_halves_z"] = z
    update["errors_converged"] = fields["errors_converged"]
    # a row whose errors come out as they are keeps the version that computed them (the
    # table changes only where a number does)
    before = row if before is None else before
    unchanged = isinstance(before.get("errors_by"), str) and all(
        key in before.index and _same(before[key], value) for key, value in update.items())
    update["errors_by"] = before["errors_by"] if unchanged else __version__
    return update


def _same(stored, value) -> bool:
    """A table cell (as read back from CSV) equals a recomputed value."""
    if isinstance(value, float):
        stored = float(stored)
        return stored == value or (math.isnan(stored) and math.isnan(value))
    return str(stored) == str(value)


def reestimate(table_path: Path, run_of_row, previous: Path | None = None) -> tuple[int, int]:
    """Recompute the rows of one table in place; ``run_of_row(row)`` is the run's folder.
    A row without its folder here (a point computed on another machine, kept from the
    committed table) stays as it is. ``previous``: the table as it was before an export
    rewrote it (its rows are the reference for keeping ``errors_by``). Returns (rows
    recomputed, rows kept)."""
    table = pd.read_csv(table_path, dtype={"point_id": str})
    before = {}
    if previous is not None and previous.is_file() and "point_id" in table.columns:
        old = pd.read_csv(previous, dtype={"point_id": str})
        before = {row["point_id"]: row for _, row in old.iterrows()}
    here = [i for i, row in table.iterrows() if run_of_row(row).is_dir()]
    updates = [reestimate_row(run_of_row(table.loc[i]), table.loc[i],
                              before.get(table.loc[i].get("point_id")))
               for i in here]
    new = pd.DataFrame(updates, index=here)
    for column in new.columns:
        if column not in table.columns:
            table[column] = pd.Series(dtype=new[column].dtype)
        table.loc[here, column] = new[column]
    tmp = table_path.with_name(f".{table_path.name}.{os.getpid()}.tmp")
    table.to_csv(tmp, index=False)
    os.replace(tmp, table_path)
    return len(here), len(table) - len(here)


def jobs(names: list[str]) -> list[tuple[Path, Path, object]]:
    """(table, the folder of its runs, row -> run folder) for the campaign tables (NAME:
    results/NAME.csv, stores/NAME.store) and, without names, also every ramp table
    (ramps/results/NAME.csv, ramps/runs/NAME/stage-KK)."""
    tables = ([RESULTS / f"{n.removesuffix('.store')}.csv" for n in names] if names
              else sorted(RESULTS.glob("*.csv")))
    out = []
    for table in tables:
        store = STORES / f"{table.stem}.store"
        out.append((table, store / "points",
                    lambda row, store=store: store / "points" / row["point_id"]))
    if not names:
        for table in sorted((RAMPS / "results").glob("*.csv")):
            runs = RAMPS / "runs" / table.stem
            out.append((table, runs,
                        lambda row, runs=runs: runs / f"stage-{int(row['stage']):02d}"))
    return out


def main(args: list[str]) -> int:
    previous = None
    if args[:1] == ["--previous"]:
        previous, args = Path(args[1]), args[2:]
    status = 0
    for table_path, runs, run_of_row in jobs(args):
        if not table_path.is_file() or not runs.is_dir():
            print(f"{table_path.stem}: no table or no runs here; left as it is",
                  file=sys.stderr)
            continue
        try:
            rows, kept = reestimate(table_path, run_of_row,
                                    None if previous is None else previous / table_path.name)
        except Exception as exc:  # report and go on with the others
            print(f"{table_path.stem}: not re-estimated: {type(exc).__name__}: {exc}",
                  file=sys.stderr)
            status = 1
            continue
        print(f"{table_path}: errors of {rows} rows recomputed ({__version__})"
              + (f"; {kept} rows not in this store kept as they were" if kept else ""))
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
