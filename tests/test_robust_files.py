"""Issue 13: every file shearjam reads is validated; damage is named, set aside, recomputed.

Property tests corrupt each file type at random (empty, truncated, flipped bytes) and check
that reading it either gives the same content or a one-line error naming the file, never
another exception.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shearjam.campaign.spec import point_id
from shearjam.campaign.store import Store
from shearjam.config import RunConfig
from shearjam.errors import DamagedFileError, ShearjamError, StoreError
from shearjam.md import checkpoint
from shearjam.md.engine import initial_state, run_state

CFG = RunConfig(dim=2, n=64, phi=0.8, rate=1e-2, equil_strain=0.05, strain=0.05)
_PROPS = settings(max_examples=40, deadline=None,
                  suppress_health_check=[HealthCheck.too_slow,
                                         HealthCheck.function_scoped_fixture])

#: (kind, where in [0, 1), xor mask): "empty", "truncate" at where, "flip" the byte at where
corruptions = st.one_of(
    st.just(("empty", 0.0, 0)),
    st.tuples(st.just("truncate"), st.floats(0.0, 1.0, exclude_max=True), st.just(0)),
    st.tuples(st.just("flip"), st.floats(0.0, 1.0, exclude_max=True), st.integers(1, 255)),
)


def corrupt(data: bytes, how: tuple[str, float, int]) -> bytes:
    kind, where, mask = how
    if kind == "empty" or not data:
        return b""
    at = int(where * len(data))
    if kind == "truncate":
        return data[:at]
    return data[:at] + bytes([data[at] ^ mask]) + data[at + 1:]


# -- checkpoints ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def checkpoint_bytes() -> bytes:
    state = initial_state(CFG)
    run_state(state, stop_after_steps=50)
    with tempfile.TemporaryDirectory() as tmp:
        return checkpoint.write(state, tmp).read_bytes()


@_PROPS
@given(how=corruptions)
def test_damaged_checkpoint_is_named_never_a_traceback(checkpoint_bytes, how):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / checkpoint.FILENAME
        path.write_bytes(corrupt(checkpoint_bytes, how))
        for read in (lambda: checkpoint.load(tmp, CFG), lambda: checkpoint.load_config(tmp)):
            try:
                out = read()
            except ShearjamError as exc:
                assert str(path) in str(exc) and "\n" not in str(exc)
                if isinstance(exc, DamagedFileError):
                    assert "start the run over" in str(exc)
            else:  # a harmless byte (a zip timestamp): the same run
                assert out is not None


def test_damaged_checkpoint_of_a_store_point_is_set_aside(tmp_path, checkpoint_bytes):
    from shearjam.campaign.sweep import run_point

    store = Store(tmp_path / "s")
    with store:
        pass
    ckpt = store.checkpoint_dir(point_id(CFG))
    ckpt.mkdir(parents=True)
    (ckpt / checkpoint.FILENAME).write_bytes(checkpoint_bytes[:1000])  # truncated
    result = run_point(CFG, ckpt)
    assert result.summary["steps"] == CFG.total_steps
    aside = list(store.failed_dir.glob(f"{point_id(CFG)}.checkpoint.*.npz"))
    assert len(aside) == 1 and aside[0].read_bytes() == checkpoint_bytes[:1000]


# -- a store's finished points ---------------------------------------------------------------
class FakeResult:
    def __init__(self, config: RunConfig):
        c = config
        self.summary = {"dim": c.dim, "n": c.n, "phi": c.phi, "rate": c.rate, "seed": c.seed,
                        "T": c.rate * c.phi, "S": c.rate**0.4, "omega": c.rate**0.2,
                        "steps": c.total_steps, "version": "fake", "config": c.to_dict()}
        self.n = c.n

    def save(self, directory: Path) -> None:
        directory = Path(directory)
        np.savez(directory / "final_state.npz", positions=np.zeros((self.n, 2)))
        (directory / "timeseries.h5").write_bytes(b"fake hdf5" * 50)
        (directory / "summary.json").write_text(json.dumps(self.summary))


def configs(k: int = 3) -> list[RunConfig]:
    return [CFG.replace(phi=0.80 + 0.01 * i) for i in range(k)]


def fake_store(path: Path, k: int = 3) -> Store:
    store = Store(path)
    with store:
        for c in configs(k):
            store.write_point(point_id(c), FakeResult(c), c)
        store.rebuild_summary()
    return store


def test_a_summary_that_lost_its_own_checksum_key_is_damaged(tmp_path):
    """A bit flip in the key "summary_sha256" must not pass the point off as one stored
    before checksums were kept (hypothesis found this: flip of bit 1 at 15/16 of the file)."""
    store = fake_store(tmp_path / "s", 1)
    pid = point_id(configs(1)[0])
    path = store.point_dir(pid) / "summary.json"
    path.write_text(path.read_text().replace('"summary_sha256"', '"summary_sha254"'))
    assert "summary_sha256" in store.check_points()[pid]


def test_points_carry_checksums(tmp_path):
    store = fake_store(tmp_path / "s", 1)
    pid = point_id(configs(1)[0])
    summary = store.read_summary(pid)
    assert set(summary["files_sha256"]) == {"final_state.npz", "timeseries.h5"}
    assert len(summary["summary_sha256"]) == 64
    assert store.check_points() == {}
    assert "files_sha256" not in store.table().columns


@_PROPS
@given(name=st.sampled_from(["summary.json", "final_state.npz", "timeseries.h5"]),
       how=corruptions)
def test_any_damage_to_a_point_is_found(tmp_path_factory, name, how):
    store = fake_store(tmp_path_factory.mktemp("s") / "s", 2)
    pid = point_id(configs(2)[0])
    path = store.point_dir(pid) / name
    before = path.read_bytes()
    path.write_bytes(corrupt(before, how))
    problems = store.check_points()
    if name == "summary.json" and _same_json(before, path.read_bytes()):
        assert problems == {}  # e.g. a space turned into a tab
        return
    assert set(problems) == {pid}
    assert str(path.parent) in problems[pid] or str(path) in problems[pid]
    with store:
        store.repair()
        df = store.rebuild_summary()
    assert store.done_ids() == {point_id(configs(2)[1])} and len(df) == 1
    assert pid in store.failed() and "damaged" in store.failed()[pid]["error"]
    assert list(store.failed_dir.glob(f"{pid}.damaged.*"))


def _same_json(a: bytes, b: bytes) -> bool:
    try:
        return json.loads(a) == json.loads(b)
    except ValueError:
        return False


@pytest.mark.parametrize("text", ["garbage{", "[1, 2]", "{}", '{"config": {"dim": "x"}}', ""])
def test_bad_summary_does_not_block_a_sweep(tmp_path, text):
    from shearjam.campaign.spec import campaign_from_dict
    from shearjam.campaign.sweep import run_campaign

    camp = campaign_from_dict({
        "name": "t", "grid": {"dims": [2], "phi": [0.80, 0.81], "rates": [1e-2]},
        "n": {"default": 64},
        "strain": {"equil": 0.05, "measure": 0.05, "min_time": 0.0, "equil_min_time": 0.0}})
    store = Store(tmp_path / "s")
    with store:
        for c in camp.points():
            store.write_point(point_id(c), FakeResult(c), c)
    bad = point_id(camp.points()[0])
    (store.point_dir(bad) / "summary.json").write_text(text)
    with pytest.raises(StoreError, match="summary.json"):
        store.read_summary(bad)
    with pytest.warns(UserWarning, match=bad):
        assert len(store.table()) == 1  # readers leave it out, naming it
    report = run_campaign(camp, store, workers=1, progress=False, engine=_fake_engine)
    assert bad in report.damaged and report.completed == [bad] and report.ok
    assert store.check_points() == {} and len(store.table()) == 2


def _fake_engine(config: RunConfig, checkpoint_dir: Path | None) -> FakeResult:
    return FakeResult(config)


def test_stale_checkpoint_of_finished_point_removed(tmp_path):
    store = fake_store(tmp_path / "s", 1)
    pid = point_id(configs(1)[0])
    (store.checkpoint_dir(pid)).mkdir()
    (store.checkpoint_dir(pid) / "checkpoint.npz").write_bytes(b"old")
    (store.checkpoint_dir("0123456789ab")).mkdir()  # an unfinished point keeps its own
    with store:
        pass
    assert not store.checkpoint_dir(pid).exists()
    assert store.checkpoint_dir("0123456789ab").exists()


def test_store_creation_race_names_the_holder(tmp_path):
    import fcntl

    path = tmp_path / "s"
    path.mkdir()
    fd = os.open(path / "lock", os.O_RDWR | os.O_CREAT)  # another process creating it
    fcntl.flock(fd, fcntl.LOCK_EX)
    os.write(fd, b"4242 otherhost\n")
    try:
        with pytest.raises(StoreError, match="in use by pid 4242"):
            Store(path).open()
    finally:
        os.close(fd)
    (path / "user.txt").write_text("mine")
    with pytest.raises(StoreError, match="not a shearjam store"):
        Store(path).open()


# -- tables and configurations read by the analysis commands -------------------------------
@_PROPS
@given(how=corruptions, suffix=st.sampled_from([".parquet", ".csv"]))
def test_damaged_table_is_named(how, suffix):
    from shearjam.analysis.fits import load_table

    df = pd.DataFrame({"dim": [2, 2], "phi": [0.8, 0.81], "rate": [1e-3, 1e-3],
                       "T": [1e-4, 2e-4], "S": [1e-3, 2e-3], "omega": [0.1, 0.2]})
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"summary{suffix}"
        df.to_parquet(path) if suffix == ".parquet" else df.to_csv(path, index=False)
        path.write_bytes(corrupt(path.read_bytes(), how))
        try:
            load_table(path)
        except DamagedFileError as exc:
            assert str(path) in str(exc)


@pytest.fixture(scope="module")
def final_state_files(tmp_path_factory) -> dict[str, bytes]:
    from shearjam.md.engine import simulate

    out = tmp_path_factory.mktemp("run")
    simulate(CFG).save(out)
    return {name: (out / name).read_bytes() for name in ("final_state.npz", "final_state.gsd")}


@_PROPS
@given(name=st.sampled_from(["final_state.npz", "final_state.gsd"]), how=corruptions)
def test_damaged_configuration_is_named(final_state_files, name, how):
    from shearjam.analysis.snapshot import load_configuration

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / name
        path.write_bytes(corrupt(final_state_files[name], how))
        try:
            conf = load_configuration(path)
        except ShearjamError as exc:
            assert str(path) in str(exc)
        else:  # GSD has no checksum: a flipped byte may make another consistent frame
            assert conf.velocities.shape == conf.positions.shape
            assert conf.diameters.shape == (len(conf.positions),)


def test_a_header_asking_for_impossible_memory_is_damage(final_state_files, tmp_path,
                                                          monkeypatch):
    # a flipped bit in a GSD header once declared 4294967360 particles: numpy asked for
    # 48 GiB to read a 10 kB file (hypothesis found it); that is damage, not lack of memory
    from shearjam.analysis import snapshot

    path = tmp_path / "final_state.gsd"
    path.write_bytes(final_state_files["final_state.gsd"])

    def huge(_):
        raise MemoryError("Unable to allocate 48.0 GiB")

    monkeypatch.setattr(snapshot, "_load_gsd", huge)
    with pytest.raises(DamagedFileError, match="more memory than the machine has"):
        snapshot.load_configuration(path)
    # a file large against the machine's memory: a genuine shortage, passed on
    monkeypatch.setattr(snapshot, "_physical_memory", lambda: 1.0)
    with pytest.raises(MemoryError):
        snapshot.load_configuration(path)
