"""A campaign goes on from its results tables: points held by a done table are not run, and
the merged table keeps every finished point (campaign.tables, ``shearjam sweep --done``)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from test_sweep import FakeEngine, campaign_spec, logged

from shearjam.campaign.spec import campaign_from_dict, dumps_toml, load_campaign, point_id
from shearjam.campaign.store import Store
from shearjam.campaign.sweep import run_campaign
from shearjam.campaign.tables import legacy_id, load_done_tables, merged_table, row_points
from shearjam.cli import main
from shearjam.errors import ConfigError

VALIDATION = Path(__file__).resolve().parents[1] / "validation"


@pytest.mark.parametrize("stem", ["p12-2d-hertz-N1000-slow", "p13-4d-lin-N2000-slow",
                                  "p22-2d-lin-N4000-collapse-grid"])
def test_rows_written_by_shearjam_01_are_known_by_their_01_ids(stem: str) -> None:
    """The tables of the validation campaign (validation/results) name the points that 0.1
    computed by their 0.1 ids, and those of later versions by the current ids; each row
    must be found as exactly one point of its campaign file."""
    campaign = load_campaign(VALIDATION / "campaigns" / f"{stem}.toml")
    table = pd.read_csv(VALIDATION / "results" / f"v01-{stem}.csv", dtype={"point_id": str})
    by_01 = table["version"] == "0.1.0"
    assert by_01.sum() >= 4
    legacy = {legacy_id(c, campaign.settings): point_id(c) for c in campaign.points()}
    assert not set(legacy) & set(campaign.ids())  # the two schemas differ here
    found = row_points(campaign, table)
    assert None not in found and len(set(found)) == len(table)
    assert found == [legacy[pid] if old else pid
                     for pid, old in zip(table["point_id"], by_01, strict=True)]
    for pid, (_, row) in zip(found, table.iterrows(), strict=True):  # and the same physics
        config = next(c for c in campaign.points() if point_id(c) == pid)
        assert (config.phi, config.rate, config.n) == (row["phi"], row["rate"], row["n"])


def test_rows_of_the_current_schema_match_by_their_ids() -> None:
    campaign = load_campaign(VALIDATION / "campaigns" / "ot-overdamped-2d.toml")
    table = pd.read_csv(VALIDATION / "results" / "ot-overdamped-2d.csv",
                        dtype={"point_id": str})
    assert row_points(campaign, table) == list(table["point_id"])


def test_no_01_id_for_physics_that_01_did_not_have() -> None:
    spec = campaign_spec(2, 1)
    spec["engine"] = {"dynamics": "drag", "zeta": 0.1}
    campaign = campaign_from_dict(spec)
    assert all(legacy_id(c, campaign.settings) is None for c in campaign.points())


def _export(store: Store, path: Path) -> Path:
    store.table().to_csv(path, index=False)
    return path


def test_a_sweep_runs_only_the_points_no_table_holds(tmp_path: Path, capsys) -> None:
    full = campaign_from_dict(campaign_spec(4, 2))
    part_spec = campaign_spec(4, 2)
    part_spec["grid"]["phi"] = part_spec["grid"]["phi"][:2]
    part = campaign_from_dict(part_spec)
    first = Store(tmp_path / "elsewhere.store")
    run_campaign(part, first, workers=1, progress=False, engine=FakeEngine())
    table = _export(first, tmp_path / "committed.csv")

    # a machine with only the table: the dry run and the sweep count its points as done
    store = Store(tmp_path / "here.store")
    plan = run_campaign(full, store, dry_run=True, done_tables=[table])
    assert not store.path.exists()
    assert plan.already_done == plan.in_tables == 4
    assert {r.point_id for r in plan.plan if r.status == "table"} == set(part.ids())
    assert plan.estimated_core_hours == pytest.approx(
        sum(r.core_hours for r in plan.plan if r.point_id not in set(part.ids())))
    log = tmp_path / "calls.log"
    report = run_campaign(full, store, workers=1, progress=False, engine=FakeEngine(log),
                          done_tables=[table])
    assert report.ok and report.in_tables == 4 and len(report.completed) == 4
    assert set(logged(log)) == set(full.ids()) - set(part.ids())
    assert "4 of them in the done tables" in report.format()

    # the merged table holds every point once, the table's rows as they were
    toml = tmp_path / "full.toml"
    toml.write_text(dumps_toml(campaign_spec(4, 2)))
    merged_csv = tmp_path / "merged.csv"
    assert main(["sweep", str(toml), "--store", str(store.path), "--done", str(table),
                 "--export-csv", str(merged_csv)]) == 0
    merged = pd.read_csv(merged_csv, dtype={"point_id": str})
    assert sorted(merged["point_id"]) == sorted(full.ids())
    old = pd.read_csv(table, dtype={"point_id": str}).set_index("point_id")
    assert merged.set_index("point_id").loc[old.index, "T"].tolist() == old["T"].tolist()
    assert "8 rows" in capsys.readouterr().err
    # and a rerun of the sweep with the table runs nothing
    again = run_campaign(full, store, workers=1, progress=False, engine=FakeEngine(log),
                         done_tables=[table])
    assert again.completed == [] and len(logged(log)) == 4


def test_a_row_in_01_ids_is_not_run_again(tmp_path: Path) -> None:
    campaign = campaign_from_dict(campaign_spec(3, 1))
    held = campaign.points()[1]
    table = tmp_path / "v01.csv"
    pd.DataFrame({"point_id": [legacy_id(held, campaign.settings)], "phi": [held.phi],
                  "version": ["0.1.0"]}).to_csv(table, index=False)
    log = tmp_path / "calls.log"
    report = run_campaign(campaign, tmp_path / "s.store", workers=1, progress=False,
                          engine=FakeEngine(log), done_tables=[table])
    assert report.in_tables == 1 and point_id(held) not in logged(log)
    assert len(logged(log)) == 2


def test_the_merged_table_loses_no_finished_point(tmp_path: Path) -> None:
    campaign = campaign_from_dict(campaign_spec(3, 1))
    a, b, c = campaign.points()
    store = Store(tmp_path / "s.store")
    run_campaign(campaign_from_dict({**campaign_spec(3, 1), "grid": {
        **campaign_spec(3, 1)["grid"], "phi": [a.phi]}}), store, workers=1, progress=False,
        engine=FakeEngine())
    stale = pd.DataFrame({"point_id": [point_id(a), point_id(b), point_id(b), "0123456789ab"],
                          "phi": [a.phi, b.phi, b.phi, 0.5], "T": [-1.0, 2.0, 3.0, 4.0]})
    first, second = tmp_path / "first.csv", tmp_path / "second.csv"
    stale.iloc[:2].to_csv(first, index=False)
    stale.iloc[2:].to_csv(second, index=False)
    out = merged_table(campaign, store.table(), [first, second])
    by_id = out.groupby("point_id")["T"].apply(list).to_dict()
    assert by_id[point_id(a)] != [-1.0] and len(by_id[point_id(a)]) == 1  # the store wins
    assert by_id[point_id(b)] == [2.0]           # the first table holding a point
    assert by_id["0123456789ab"] == [4.0]        # a row of no point of this campaign: kept
    assert point_id(c) not in by_id and "done_table" not in out.columns


@pytest.mark.parametrize(("name", "content", "message"), [
    ("missing.csv", None, "does not exist"),
    ("table.txt", "point_id\nabc\n", "must be a"),
    ("noid.csv", "phi,T\n0.8,1.0\n", "no point_id column"),
])
def test_a_bad_done_table_is_refused_before_any_work(tmp_path: Path, name: str,
                                                      content: str | None, message: str,
                                                      capsys) -> None:
    path = tmp_path / name
    if content is not None:
        path.write_text(content)
    campaign = campaign_from_dict(campaign_spec(2, 1))
    with pytest.raises(ConfigError, match=message):
        load_done_tables(campaign, [path])
    store = tmp_path / "s.store"
    toml = tmp_path / "c.toml"
    toml.write_text(dumps_toml(campaign_spec(2, 1)))
    assert main(["sweep", str(toml), "--store", str(store), "--done", str(path)]) == 2
    assert message in capsys.readouterr().err and not store.exists()
