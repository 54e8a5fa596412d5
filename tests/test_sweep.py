"""Sweeps with a fake engine: exactly-once points, interruption, SIGKILL, lock, Dask, dry run.

The fake engine lives in this module so that worker processes (forkserver/spawn, Dask) can
import it by name: pytest puts tests/ on sys.path.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from shearjam.campaign import sweep as sweep_mod
from shearjam.campaign.spec import Campaign, campaign_from_dict, dumps_toml, point_id
from shearjam.campaign.store import Store
from shearjam.campaign.sweep import point_cost_s, run_campaign
from shearjam.cli import main
from shearjam.config import RunConfig
from shearjam.errors import BlowUpError, Interrupted, StoreError

TESTS = Path(__file__).resolve().parent


# -- the fake engine --------------------------------------------------------------------
class FakeResult:
    """Deterministic function of the config, with the engine's summary keys and files."""

    def __init__(self, config: RunConfig):
        c = config
        self.summary = {
            "dim": c.dim, "n": c.n, "phi": c.phi, "rate": c.rate, "delta": c.delta,
            "dt": c.dt, "seed": c.seed, "T": c.rate**1.2 * c.phi, "T_err": 1e-9,
            "S": c.rate**0.4 * c.phi, "S_err": 1e-6, "P": c.phi, "P_err": 1e-3,
            "Z": 4.0 * c.phi, "Z_err": 0.01, "omega": c.rate**0.2, "omega_err": 1e-4,
            "viscosity": c.rate**-0.6, "energy_balance": 1.0, "steps": c.total_steps,
            "wall_s": 0.0, "ns_per_particle_step": 12.5, "version": "fake-1",
            "config": c.to_dict(),
        }
        self.n = c.n

    def save(self, directory: Path) -> None:
        directory = Path(directory)
        (directory / "summary.json").write_text(json.dumps(self.summary))
        np.savez(directory / "final_state.npz", positions=np.zeros((self.n, 2)))
        (directory / "timeseries.h5").write_bytes(b"fake hdf5")


class FakeEngine:
    """Picklable engine(config, checkpoint_dir): logs each finished run to ``log``."""

    def __init__(self, log: Path | str | None = None, sleep: float = 0.0,
                 fail_phi: tuple[float, ...] = (), crash_phi: tuple[float, ...] = (),
                 stall_after: int | None = None):
        self.log = None if log is None else str(log)
        self.sleep = sleep
        self.fail_phi = fail_phi
        self.crash_phi = crash_phi
        self.stall_after = stall_after   # once the log has this many runs, hang for 60 s

    def __call__(self, config: RunConfig, checkpoint_dir: Path | None) -> FakeResult:
        if config.phi in self.crash_phi:
            os._exit(3)
        time.sleep(self.sleep)
        if self.stall_after is not None and len(logged(Path(str(self.log)))) >= self.stall_after:
            time.sleep(60)
        if config.phi in self.fail_phi:
            raise BlowUpError(f"fake blow-up at phi = {config.phi}")
        assert checkpoint_dir is None or Path(checkpoint_dir).is_dir()
        if self.log is not None:
            with open(self.log, "a") as fh:
                fh.write(point_id(config) + "\n")
        return FakeResult(config)


def fake_run_point(config: RunConfig, checkpoint_dir: Path | None = None) -> FakeResult:
    """Stand-in for sweep.run_point (the module-level hook)."""
    return FakeResult(config)


def campaign_spec(n_phi: int = 3, n_rates: int = 2) -> dict:
    phis = [0.78, 0.80, 0.82, 0.84, 0.86, 0.88][:n_phi]
    rates = [1e-2, 5e-3, 2e-3][:n_rates]
    return {"name": "t", "grid": {"dims": [2], "phi": phis, "rates": rates},
            "n": {"default": 64},
            "strain": {"equil": 0.1, "measure": 0.2, "min_time": 0.0, "equil_min_time": 0.0}}


def small_campaign(n_points: int = 6) -> Campaign:
    shapes = {6: (3, 2), 8: (4, 2), 12: (4, 3)}
    return campaign_from_dict(campaign_spec(*shapes[n_points]))


def logged(log: Path) -> list[str]:
    return log.read_text().split() if log.exists() else []


def assert_complete(store: Store, camp: Campaign) -> pd.DataFrame:
    ids = set(camp.ids())
    assert store.done_ids() == ids
    for pid in ids:
        names = {p.name for p in store.point_dir(pid).iterdir()}
        assert {"summary.json", "final_state.npz", "timeseries.h5"} <= names
    table = pd.read_parquet(store.summary_parquet)
    assert sorted(table["point_id"]) == sorted(ids)          # every point exactly once
    assert len(pd.read_csv(store.summary_csv)) == len(ids)
    return table


# -- tests --------------------------------------------------------------------------------
def test_dry_run_lists_runs_and_writes_nothing(tmp_path: Path) -> None:
    camp = small_campaign(6)
    path = tmp_path / "never.store"
    report = run_campaign(camp, path, dry_run=True, workers=3)
    assert not path.exists()
    assert report.dry_run and len(report.plan) == 6
    assert {r.point_id for r in report.plan} == set(camp.ids())
    hours = [r.core_hours for r in report.plan]
    assert hours == sorted(hours, reverse=True)               # longest first
    expected = sum(point_cost_s(c) for c in camp.points()) / 3600
    assert report.estimated_core_hours == pytest.approx(expected)
    row = report.plan[0]
    assert row.steps == next(c.total_steps for c in camp.points()
                             if point_id(c) == row.point_id)
    text = report.format_plan()
    assert "core-hours" in text and row.point_id in text and "steps" in text


def test_dry_run_on_existing_store_changes_nothing(tmp_path: Path) -> None:
    camp = small_campaign(6)
    path = tmp_path / "s.store"
    run_campaign(camp, path, workers=2, progress=False, engine=FakeEngine())
    before = {p: p.stat().st_mtime_ns for p in path.rglob("*")}
    bigger = campaign_from_dict(campaign_spec(4, 2))
    report = run_campaign(bigger, path, dry_run=True)
    assert {p: p.stat().st_mtime_ns for p in path.rglob("*")} == before
    assert report.already_done == 6
    assert [r.status for r in report.plan].count("todo") == 2
    # measured speed (12.5 ns from the fake summaries) replaces the default
    assert report.speeds == {2: 12.5}


def test_dry_run_counts_a_checkpoint_as_work_done(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture) -> None:
    """A point with a checkpoint is 'resume', costs what is left of it, and the header says
    how far it is; a damaged checkpoint counts as no progress."""
    from shearjam.md import checkpoint
    from shearjam.md.engine import initial_state, run_state

    camp = small_campaign(6)
    store = Store(tmp_path / "s.store")
    with store:  # an empty store: created, nothing run yet
        pass
    configs = {point_id(c): c for c in camp.points()}
    started, broken = sorted(configs)[:2]
    state = initial_state(configs[started])
    total = state.schedule.equil_steps + state.schedule.measure_steps
    run_state(state, stop_after_steps=total // 4)
    checkpoint.write(state, store.checkpoint_dir(started))
    store.checkpoint_dir(broken).mkdir(parents=True)
    (store.checkpoint_dir(broken) / checkpoint.FILENAME).write_bytes(b"not a zip")
    assert checkpoint.progress(store.checkpoint_dir(started)) == pytest.approx(0.25, abs=0.01)
    assert checkpoint.progress(store.checkpoint_dir(broken)) is None
    report = run_campaign(camp, store, dry_run=True)
    rows = {r.point_id: r for r in report.plan}
    full = point_cost_s(configs[started]) / 3600
    assert rows[started].status == "resume"
    assert rows[started].core_hours == pytest.approx(full * (1 - rows[started].progress))
    assert rows[broken].status == "todo" and rows[broken].progress == 0.0
    expected = sum(point_cost_s(c) for c in camp.points()) / 3600 - full * rows[started].progress
    assert report.estimated_core_hours == pytest.approx(expected)
    assert "6 to run (1 from a checkpoint: 25% done)" in report.format_plan()
    assert main(["store", "info", str(store.path)]) == 0
    out = capsys.readouterr().out
    assert f"{started}: 25% of its steps done" in out
    assert f"{broken}: checkpoint unreadable" in out
    (store.checkpoint_dir(broken) / checkpoint.FILENAME).unlink()  # a point just started
    assert main(["store", "info", str(store.path)]) == 0
    assert f"{broken}: started, no checkpoint written yet" in capsys.readouterr().out


def test_a_point_with_a_checkpoint_runs_before_the_longer_ones(tmp_path: Path) -> None:
    """Two points with checkpoints run first, the nearer to done first (their progress lives
    only in the checkpoints), though both are cheaper than the rest; the others follow
    longest first. The dry run lists that order."""
    from shearjam.md import checkpoint
    from shearjam.md.engine import initial_state, run_state

    camp = small_campaign(6)
    cost = {point_id(c): point_cost_s(c) for c in camp.points()}
    configs = {point_id(c): c for c in camp.points()}
    cheapest, second = sorted(cost, key=cost.__getitem__)[:2]
    store = Store(tmp_path / "s.store")
    with store:
        pass
    for pid, share in ((cheapest, 0.1), (second, 0.9)):  # second: less left of it
        state = initial_state(configs[pid])
        total = state.schedule.equil_steps + state.schedule.measure_steps
        run_state(state, stop_after_steps=int(share * total))
        checkpoint.write(state, store.checkpoint_dir(pid))
    assert (1 - 0.9) * cost[second] < (1 - 0.1) * cost[cheapest]
    others = sorted((pid for pid in cost if pid not in (cheapest, second)),
                    key=lambda p: -cost[p])
    plan = run_campaign(camp, store, dry_run=True).plan
    assert [r.point_id for r in plan] == [second, cheapest, *others]
    assert [r.status for r in plan[:3]] == ["resume", "resume", "todo"]
    log = tmp_path / "calls.log"
    report = run_campaign(camp, store, workers=1, progress=False, engine=FakeEngine(log))
    assert report.ok and logged(log) == [second, cheapest, *others]


def test_sweep_runs_every_point_once_longest_first(tmp_path: Path) -> None:
    camp = small_campaign(6)
    log = tmp_path / "calls.log"
    store = Store(tmp_path / "s.store")
    report = run_campaign(camp, store, workers=1, progress=False, engine=FakeEngine(log))
    assert report.ok and len(report.completed) == 6 and report.already_done == 0
    cost = {point_id(c): point_cost_s(c) for c in camp.points()}
    order = [cost[pid] for pid in logged(log)]
    assert order == sorted(order, reverse=True)
    table = assert_complete(store, camp)
    assert set(table["version"]) == {"fake-1"} and "dt" in table.columns
    assert (store.path / "campaign.toml").read_text() == camp.to_toml()
    # a rerun does nothing
    again = run_campaign(camp, store, workers=2, progress=False, engine=FakeEngine(log))
    assert again.already_done == 6 and again.completed == [] and len(logged(log)) == 6


def test_failing_point_is_recorded_and_does_not_stop_others(tmp_path: Path) -> None:
    camp = small_campaign(6)
    store = Store(tmp_path / "s.store")
    report = run_campaign(camp, store, workers=2, progress=False,
                          engine=FakeEngine(fail_phi=(0.80,)))
    bad = {point_id(c) for c in camp.points() if c.phi == 0.80}
    assert set(report.failed) == bad and len(report.completed) == 4 and not report.ok
    for pid in bad:
        rec = json.loads((store.failed_dir / f"{pid}.json").read_text())
        assert "BlowUpError: fake blow-up" in rec["error"] and "Traceback" in rec["traceback"]
        assert rec["config"]["phi"] == 0.80
    assert "failed" in report.format() and len(store.table()) == 4
    # rerun with a working engine: only the failed ones run, failure records go away
    log = tmp_path / "calls.log"
    report = run_campaign(camp, store, workers=2, progress=False, engine=FakeEngine(log))
    assert set(logged(log)) == bad and report.ok
    assert list(store.failed_dir.iterdir()) == []
    assert_complete(store, camp)


def test_crashing_worker_is_a_failed_point(tmp_path: Path) -> None:
    camp = small_campaign(6)
    store = Store(tmp_path / "s.store")
    report = run_campaign(camp, store, workers=2, progress=False,
                          engine=FakeEngine(crash_phi=(0.82,), sleep=0.05))
    crashed = {point_id(c) for c in camp.points() if c.phi == 0.82}
    # points that shared the broken pool are rerun in pools of their own: only culprits fail
    assert set(report.failed) == crashed
    assert all("died abruptly while this point ran alone" in e for e in report.failed.values())
    assert store.done_ids() == set(report.completed) == set(camp.ids()) - crashed


def test_interrupted_sweep_then_rerun(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    camp = small_campaign(6)
    store = Store(tmp_path / "s.store")
    original = Store.write_point
    calls = {"n": 0}

    def flaky(self: Store, *args: object, **kw: object) -> Path:
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return original(self, *args, **kw)

    monkeypatch.setattr(Store, "write_point", flaky)
    monkeypatch.setattr(sweep_mod, "INTERRUPT_GRACE_S", 5.0)
    with pytest.raises(Interrupted, match="2 of 6 points done; rerun"):
        run_campaign(camp, store, workers=2, progress=False, engine=FakeEngine(sleep=0.05))
    monkeypatch.undo()
    first = store.done_ids()
    assert len(first) == 2
    assert len(pd.read_parquet(store.summary_parquet)) == 2
    assert list(store.tmp_dir.iterdir()) == []
    log = tmp_path / "calls.log"
    report = run_campaign(camp, store, workers=2, progress=False, engine=FakeEngine(log))
    assert report.already_done == 2 and len(report.completed) == 4
    assert sorted(logged(log)) == sorted(set(camp.ids()) - first)   # nothing run twice
    assert_complete(store, camp)


SCRIPT = """
import sys
sys.path.insert(0, {tests!r})
from test_sweep import FakeEngine, small_campaign
from shearjam.campaign.sweep import run_campaign

if __name__ == "__main__":
    run_campaign(small_campaign(12), {store!r}, workers=2, progress=False,
                 engine=FakeEngine({log!r}, sleep=0.2, stall_after=4))
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat.rsplit(")", 1)[1].split()[0] not in ("Z", "X")


def _tracker_alive(err: Path) -> bool:
    """Whether a process still holds the file ``err`` open (the resource tracker, until it
    has cleaned up after the killed sweep)."""
    for fd in Path("/proc").glob("[0-9]*/fd/*"):
        try:
            if os.readlink(fd) == str(err):
                return True
        except OSError:
            continue
    return False


def test_sigkilled_sweep_then_rerun(tmp_path: Path) -> None:
    camp = small_campaign(12)
    assert len(camp) == 12
    path = tmp_path / "s.store"
    script = tmp_path / "run.py"
    script.write_text(SCRIPT.format(tests=str(TESTS), store=str(path),
                                    log=str(tmp_path / "first.log")))
    err = tmp_path / "stderr.txt"
    with open(err, "wb") as fh:
        proc = subprocess.Popen([sys.executable, str(script)], stderr=fh)
    store = Store(path)
    deadline = time.monotonic() + 60
    while len(store.done_ids()) < 3:     # the fake engine stalls after 4 runs
        assert proc.poll() is None, f"sweep exited ({proc.returncode}): {err.read_text()}"
        assert time.monotonic() < deadline, f"the sweep did not get going: {err.read_text()}"
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    partial = store.done_ids()
    assert 3 <= len(partial) <= 4, (partial, err.read_text())
    for pid in partial:          # what is there is complete
        names = {p.name for p in store.point_dir(pid).iterdir()}
        assert {"summary.json", "final_state.npz", "timeseries.h5"} <= names
        json.loads((store.point_dir(pid) / "summary.json").read_text())
    # the orphaned workers notice the dead parent and exit
    workers = {store.read_summary(pid)["run_info"]["worker_pid"] for pid in partial}
    deadline = time.monotonic() + 20
    while any(_alive(w) for w in workers):
        assert time.monotonic() < deadline, f"orphan workers {workers} still alive"
        time.sleep(0.05)
    # the resource tracker (sharing the sweep's stderr) removed the pool's semaphores quietly
    deadline = time.monotonic() + 10
    while _tracker_alive(err) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert "leaked semaphore" not in err.read_text()
    log = tmp_path / "second.log"
    report = run_campaign(camp, store, workers=2, progress=False, engine=FakeEngine(log))
    assert report.already_done == len(partial)
    assert sorted(logged(log)) == sorted(set(camp.ids()) - partial)
    assert list(store.tmp_dir.iterdir()) == []
    assert_complete(store, camp)


def test_second_sweep_on_same_store_is_refused(tmp_path: Path,
                                               capsys: pytest.CaptureFixture) -> None:
    camp = small_campaign(6)
    path = tmp_path / "s.store"
    toml = tmp_path / "t.toml"
    toml.write_text(dumps_toml(campaign_spec()))
    with Store(path):
        with pytest.raises(StoreError, match=rf"is in use by pid {os.getpid()}"):
            run_campaign(camp, path, workers=1, progress=False, engine=FakeEngine())
        assert main(["sweep", str(toml), "--store", str(path)]) == 2
        assert "in use by pid" in capsys.readouterr().err
    assert Store(path).done_ids() == set()


def _same_tables(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a.reset_index(drop=True), b.reset_index(drop=True))


@pytest.mark.parametrize("processes", [False, True])
def test_dask_gives_the_same_table_as_local(tmp_path: Path, processes: bool) -> None:
    distributed = pytest.importorskip("distributed")
    camp = small_campaign(6)
    local = Store(tmp_path / "local.store")
    run_campaign(camp, local, workers=2, progress=False, engine=FakeEngine())
    remote = Store(tmp_path / "dask.store")
    with distributed.LocalCluster(n_workers=2, processes=processes, threads_per_worker=1,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        report = run_campaign(camp, remote, scheduler=client, progress=False,
                              engine=FakeEngine(fail_phi=(0.82,) if processes else ()))
        if processes:   # a failure on a Dask worker is recorded like a local one
            assert len(report.failed) == 2
            report = run_campaign(camp, remote, scheduler=client, progress=False,
                                  engine=FakeEngine())
        assert report.ok
    _same_tables(pd.read_parquet(local.summary_parquet), pd.read_parquet(remote.summary_parquet))
    assert_complete(remote, camp)


def test_cli_with_module_hook(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                              capsys: pytest.CaptureFixture) -> None:
    monkeypatch.setattr(sweep_mod, "run_point", fake_run_point)
    toml = tmp_path / "t.toml"
    toml.write_text(dumps_toml(campaign_spec()))
    monkeypatch.chdir(tmp_path)
    assert main(["sweep", str(toml), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "6 to run" in out and not (tmp_path / "t.store").exists()
    assert main(["sweep", str(toml), "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert "6 finished now" in out
    assert_complete(Store(tmp_path / "t.store"), campaign_from_dict(campaign_spec()))
    assert main(["sweep", str(toml), "--export-csv", "-"]) == 0
    csv = capsys.readouterr().out
    assert csv.startswith("point_id,") and len(csv.strip().splitlines()) == 7
    assert main(["sweep", str(toml), "--dry-run"]) == 0
    assert "0 to run, 6 already done" in capsys.readouterr().out
    assert main(["sweep", str(toml), "--workers", "0"]) == 2


def test_log_progress_lines(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    run_campaign(small_campaign(6), tmp_path / "s.store", workers=2, progress="log",
                 engine=FakeEngine())
    err = capsys.readouterr().err
    assert err.count(" done ") == 6 and "[6/6]" in err
