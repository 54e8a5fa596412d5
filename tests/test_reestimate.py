"""validation/reestimate.py: the errors of a result table recomputed from its stored runs."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pandas as pd
import pytest

from shearjam import __version__

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def reestimate():
    spec = importlib.util.spec_from_file_location("reestimate",
                                                  REPO / "validation" / "reestimate.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def run_and_table(tmp_path_factory):
    """One finished run (its folder) and its table row as the engine wrote it."""
    from shearjam.config import RunConfig
    from shearjam.md.engine import simulate

    folder = tmp_path_factory.mktemp("runs")
    result = simulate(RunConfig(dim=2, n=64, phi=0.8, rate=1e-2, equil_strain=0.05,
                                strain=0.2))
    run = folder / "points" / "p0"
    result.save(run)
    row = {"point_id": "p0", **{k: v for k, v in result.summary.items()
                                if not isinstance(v, dict | list)}}
    return run, pd.DataFrame([row])


def test_a_row_gets_its_errors_back_and_keeps_errors_by_until_a_number_changes(
        tmp_path, reestimate, run_and_table) -> None:
    run, row = run_and_table
    table = tmp_path / "t.csv"
    true_err = float(row["S_err"].iloc[0])
    row.assign(S_err=3 * true_err, errors_by="0.0-old").to_csv(table, index=False)
    assert reestimate.reestimate(table, lambda r: run.parent / r["point_id"]) == (1, 0)
    first = pd.read_csv(table)
    # a wrong error is replaced by the recomputed one, stamped with this version
    assert first["S_err"].iloc[0] == pytest.approx(true_err, rel=1e-12)
    assert first["errors_by"].iloc[0] == __version__
    assert "S_halves_z" in first.columns
    # recomputed again with nothing changed: the table is unchanged, stamp included
    first.assign(errors_by="0.0-old").to_csv(table, index=False)
    before = table.read_bytes()
    reestimate.reestimate(table, lambda r: run.parent / r["point_id"])
    assert table.read_bytes() == before


def test_a_row_without_its_run_is_kept_and_a_changed_mean_is_refused(
        tmp_path, reestimate, run_and_table) -> None:
    run, row = run_and_table
    table = tmp_path / "t.csv"
    pd.concat([row, row.assign(point_id="elsewhere", S_err=1.0)]).to_csv(table, index=False)
    assert reestimate.reestimate(table, lambda r: run.parent / r["point_id"]) == (1, 1)
    kept = pd.read_csv(table).set_index("point_id").loc["elsewhere"]
    assert kept["S_err"] == 1.0 and pd.isna(kept["errors_by"])
    row.assign(S=2 * row["S"]).to_csv(table, index=False)
    with pytest.raises(ValueError, match="recomputed S"):
        reestimate.reestimate(table, lambda r: run.parent / r["point_id"])


def test_after_an_export_the_previous_table_decides_what_changed(
        tmp_path, reestimate, run_and_table) -> None:
    """export.py rewrites a table from the store, with the engine's errors and no
    errors_by; against the table as it was, an unchanged row keeps its stamp."""
    run, row = run_and_table
    table, previous = tmp_path / "t.csv", tmp_path / "previous.csv"
    row.to_csv(table, index=False)
    reestimate.reestimate(table, lambda r: run.parent / r["point_id"])
    pd.read_csv(table).assign(errors_by="0.0-old").to_csv(previous, index=False)
    row.to_csv(table, index=False)  # as the export writes it
    reestimate.reestimate(table, lambda r: run.parent / r["point_id"], previous)
    assert table.read_bytes() == previous.read_bytes()
    row.to_csv(table, index=False)
    reestimate.reestimate(table, lambda r: run.parent / r["point_id"])  # no reference
    assert pd.read_csv(table)["errors_by"].iloc[0] == __version__
