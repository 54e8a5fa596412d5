"""Point identity, and what this version does with the files of shearjam 0.1.

The ids must separate any two configurations with different physics, ignore engine settings,
and not depend on the defaults of the version that computes them. Stores and checkpoints of
0.1 (real files in tests/data/v0_1, written by 0.1.0) are migrated or read, never misread.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shearjam.campaign import store as store_mod
from shearjam.campaign.spec import (
    ADDED_FIELDS,
    campaign_from_dict,
    canonical_json,
    legacy_point_id,
    loads_campaign,
    point_id,
)
from shearjam.campaign.store import Store
from shearjam.campaign.sweep import run_campaign
from shearjam.config import EngineSettings, RunConfig
from shearjam.errors import ConfigError, ShearjamError, StoreError
from shearjam.md import checkpoint
from shearjam.md.engine import run_state

DATA = Path(__file__).parent / "data" / "v0_1"

#: for each physics field, values a configuration may take (all valid with n = 64, dim 2-3)
_VALUES = {
    "dim": [2, 3], "n": [64, 128], "phi": [0.5, 0.6, 0.8], "rate": [1e-4, 1e-3, 2e-3],
    "delta": [1.0, 1.5, 2.5], "k": [1.0, 2.0], "eta": [0.5, 1.0], "mass": [1.0, 2.0],
    "dt": [0.01, 0.02], "equil_strain": [0.0, 1.0], "strain": [1.0, 3.0],
    "sample_every": [5, 10], "seed": [0, 1, 7], "clamp": [False, True],
    "tangential_damping": [False, True], "exclude_rattlers": [False, True],
    "diameters": [(0.7, 0.8, 0.9, 1.0), (1.0, 1.2, 1.3, 1.4)],
    "fractions": [(0.25, 0.25, 0.25, 0.25), (0.5, 0.25, 0.125, 0.125)],
    "dynamics": ["inertial", "drag", "overdamped"], "zeta": [1.0, 0.5],
    "contact_law": ["power_law", "frictional", "hertz_mindlin"], "mu": [0.5, 0.0, 1.0],
    "kt": [0.5, 1.0], "eta_t": [0.5, 0.0], "slide_rule": ["spring", "spring_dashpot"],
}
_configs = st.fixed_dictionaries({k: st.sampled_from(v) for k, v in _VALUES.items()})
_FAST = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _valid(fields: dict) -> RunConfig | None:
    try:
        return RunConfig(**fields)
    except ConfigError:
        return None


def test_every_physics_field_is_covered() -> None:
    assert set(_VALUES) == {f for f in RunConfig().to_dict()}


@_FAST
@given(_configs, _configs)
def test_different_physics_never_share_an_id(a: dict, b: dict) -> None:
    ca, cb = _valid(a), _valid(b)
    if ca is None or cb is None:
        return
    assert (point_id(ca) == point_id(cb)) == (ca == cb)


@_FAST
@given(_configs, st.sampled_from(sorted(_VALUES)), st.data())
def test_one_changed_field_changes_the_id(fields: dict, name: str, data) -> None:
    cfg = _valid(fields)
    if cfg is None:
        return
    other = data.draw(st.sampled_from([v for v in _VALUES[name] if v != fields[name]]))
    changed = _valid({**fields, name: other})
    if changed is not None:
        assert point_id(changed) != point_id(cfg)


@_FAST
@given(_configs, st.floats(0.05, 0.5), st.floats(0.001, 0.05), st.integers(10, 10**6),
       st.integers(1, 8))
def test_engine_settings_keep_the_id(fields: dict, skin, near_skin, max_records, threads):
    """Settings travel with a campaign, not with its points: retuning them keeps every id."""
    cfg = _valid(fields)
    if cfg is None:
        return
    grid = {"name": "t", "grid": {"dims": [cfg.dim], "phi": [cfg.phi], "rates": [cfg.rate]},
            "n": {"default": cfg.n}}
    plain = campaign_from_dict(grid)
    tuned_engine = {"skin": skin, "near_skin": min(near_skin, skin),
                    "max_records": max_records, "threads": threads}
    try:
        tuned = campaign_from_dict({**grid, "engine": tuned_engine})
    except ConfigError:  # a skin too wide for a small box is refused, naming it
        return
    assert tuned.ids() == plain.ids()
    assert tuned.settings == EngineSettings(**tuned_engine)


def test_ids_do_not_depend_on_todays_defaults() -> None:
    """Every field is written out: an id is the same whether a field was given or defaulted,
    so changing a default later cannot give an old point the id of new physics."""
    cfg = RunConfig(n=64, rate=1e-3)
    spelled = RunConfig(**{**cfg.to_dict()})
    assert canonical_json(cfg) == canonical_json(spelled)
    written = json.loads(canonical_json(cfg))
    # fields added after id schema 2 are left out only at the value of the older physics
    assert set(written) == (set(cfg.to_dict()) - set(ADDED_FIELDS)) | {"id_schema"}
    drag = json.loads(canonical_json(cfg.replace(dynamics="drag")))
    assert drag["dynamics"] == "drag" and "zeta" not in drag  # each field on its own


def test_engine_settings_are_refused_as_physics() -> None:
    with pytest.raises(ConfigError, match="skin: engine setting"):
        RunConfig.from_dict({"n": 64, "skin": 0.3})


def test_legacy_ids_are_those_of_0_1() -> None:
    """The ids 0.1 gave its points are reproduced (for migration only)."""
    for path in sorted((DATA / "store" / "points").iterdir()):
        summary = json.loads((path / "summary.json").read_text())
        assert legacy_point_id(summary["config"]) == path.name
        assert point_id(summary["config"]) != path.name


# -- stores of 0.1 --------------------------------------------------------------------------
@pytest.fixture
def old_store(tmp_path: Path) -> Path:
    path = tmp_path / "old.store"
    shutil.copytree(DATA / "store", path)
    return path


def test_a_0_1_store_is_refused_with_the_migration_command(old_store: Path) -> None:
    campaign = loads_campaign((old_store / "campaign.toml").read_text())
    with pytest.raises(StoreError, match=r"shearjam store migrate"):
        run_campaign(campaign, old_store, workers=1, progress=False)
    assert sorted(p.name for p in (old_store / "points").iterdir()) == [
        "0dbf03571246", "44fec9aceb95"]  # untouched


def test_migration_keeps_every_point_under_its_new_id(old_store: Path) -> None:
    before = {p.name: json.loads((p / "summary.json").read_text())
              for p in (old_store / "points").iterdir()}
    report = store_mod.migrate(old_store)
    store = Store(old_store)
    assert store.format() == store_mod.FORMAT
    assert len(report.renamed) == 2 and not report.duplicates
    for old, summary in before.items():
        new = report.renamed[old]
        cfg = RunConfig.from_dict({k: v for k, v in summary["config"].items()
                                   if k not in ("skin", "near_skin", "max_records")})
        assert new == point_id(cfg)
        after = store.read_summary(new)
        assert after["migrated_from"] == old and after["point_id"] == new
        assert after["engine"] == {"skin": 0.2, "near_skin": 0.01, "max_records": 20000}
        for key in ("T", "T_err", "S", "S_err", "Z", "omega", "version"):
            assert after[key] == summary[key]  # the results themselves are not touched
    assert report.checkpoints == {"75da8d46f54b": "8069e61e074e"}
    table = store.table()
    assert sorted(table["point_id"]) == sorted(report.renamed.values())
    # the campaign's points are now known as done, so a sweep would not redo them
    campaign = loads_campaign((old_store / "campaign.toml").read_text())
    plan = run_campaign(campaign, old_store, dry_run=True).plan
    done = {r.point_id for r in plan if r.status == "done"}
    assert done == set(report.renamed.values())
    # a second migration finds nothing to do
    assert store_mod.migrate(old_store).renamed == {}


def test_a_killed_migration_is_run_again(old_store: Path, monkeypatch) -> None:
    """Killed after the first point: rerunning finishes, with no point lost or doubled."""
    real = store_mod._migrate_point
    calls = []

    def dying(store, entry, report):
        if calls:
            raise KeyboardInterrupt
        calls.append(entry.name)
        return real(store, entry, report)

    monkeypatch.setattr(store_mod, "_migrate_point", dying)
    with pytest.raises(KeyboardInterrupt):
        store_mod.migrate(old_store)
    monkeypatch.setattr(store_mod, "_migrate_point", real)
    assert Store(old_store).format() == 1  # the marker is changed last
    store_mod.migrate(old_store)
    summaries = list(Store(old_store).iter_summaries())
    assert len(summaries) == 2
    assert {s["migrated_from"] for s in summaries} == {"0dbf03571246", "44fec9aceb95"}


def test_points_differing_only_in_skin_are_both_kept(old_store: Path) -> None:
    points = old_store / "points"
    original = json.loads((points / "0dbf03571246" / "summary.json").read_text())
    twin = dict(original, config={**original["config"], "skin": 0.3})
    twin_id = legacy_point_id(twin["config"])
    (points / twin_id).mkdir()
    (points / twin_id / "summary.json").write_text(json.dumps(twin))
    report = store_mod.migrate(old_store)
    assert len(report.renamed) == 2 and len(report.duplicates) == 1
    kept = Path(next(iter(report.duplicates.values())))
    assert kept.is_dir() and (kept / "summary.json").is_file()


# -- checkpoints ----------------------------------------------------------------------------
def _copy_checkpoint(tmp_path: Path) -> Path:
    target = tmp_path / "ckpt"
    shutil.copytree(DATA / "checkpoint", target)
    return target


def test_a_0_1_checkpoint_resumes(tmp_path: Path) -> None:
    """The 0.1 checkpoint (schema 1) is read, its config split into physics and settings, and
    the run goes on from step 400: the records before it are 0.1's, those after it follow
    0.1's uninterrupted run."""
    directory = _copy_checkpoint(tmp_path)
    reference = json.loads((DATA / "uninterrupted.json").read_text())
    physics = {k: v for k, v in reference["config"].items()
               if k not in ("skin", "near_skin", "max_records")}
    cfg = RunConfig.from_dict(physics)
    assert checkpoint.load_config(directory) == cfg
    state = checkpoint.load(directory, cfg)
    assert state.step == 400 and state.settings == EngineSettings()
    run_state(state)
    assert state.step == reference["steps"]
    records = int(state.istate[2])
    from shearjam.md.result import time_series

    ts = time_series(state)
    assert records == len(reference["T"])
    np.testing.assert_array_equal(ts["T"][:40], reference["T"][:40])
    np.testing.assert_allclose(ts["T"], reference["T"], rtol=1e-6)
    np.testing.assert_allclose(ts["S"], reference["S"], rtol=1e-6, atol=1e-12)
    np.testing.assert_array_equal(ts["Z"], reference["Z"])


def _rewrite_meta(path: Path, change) -> None:
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["meta"]))
    change(meta)
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)


@pytest.mark.parametrize("change, match", [
    (lambda m: m.update(schema=99), "reads schemas 1 to"),
    (lambda m: m.update(schema=2, layout={**checkpoint.layout(), "I_STEP": 5}),
     "laid out differently"),
    (lambda m: m.update(schema=2), "laid out differently"),  # schema 2 without its layout
    (lambda m: m.update(layout={**checkpoint.LAYOUT_0_1, "OBS_T": 3}), "laid out differently"),
])
def test_a_checkpoint_of_another_schema_or_layout_is_refused(tmp_path, change, match):
    directory = _copy_checkpoint(tmp_path)
    _rewrite_meta(directory / checkpoint.FILENAME, change)
    cfg = checkpoint.load_config(directory)
    with pytest.raises(ShearjamError, match=match):
        checkpoint.load(directory, cfg)


def test_checkpoints_record_schema_and_layout(tmp_path: Path) -> None:
    directory = _copy_checkpoint(tmp_path)
    cfg = checkpoint.load_config(directory)
    state = checkpoint.load(directory, cfg)
    out = checkpoint.write(state, tmp_path / "new")
    with np.load(out) as data:
        meta = json.loads(str(data["meta"]))
    assert meta["schema"] == checkpoint.SCHEMA and meta["layout"] == checkpoint.layout()
    assert meta["settings"] == EngineSettings().to_dict()
    assert checkpoint.load(tmp_path / "new", cfg).step == 400


def test_a_0_1_store_is_read_as_it_is(old_store: Path) -> None:
    """Before any migration its finished points are read (analysis needs no lock and no
    migration) and none counts as damaged: they carry the ids of id schema 1."""
    store = Store(old_store)
    assert sorted(store.table()["point_id"]) == ["0dbf03571246", "44fec9aceb95"]
    assert store.check_points() == {}
    with pytest.raises(StoreError, match="store migrate"):  # repairing writes: refused
        store.open()
