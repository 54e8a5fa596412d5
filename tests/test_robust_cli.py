"""Issue 13 at the command line: output targets checked before any work, run directories
locked and completed atomically, trajectories that survive SIGKILL, signals in every phase,
and no traceback from any command for any listed bad input."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shearjam.cli import main
from shearjam.config import RunConfig

TINY = ["--n", "64", "--rate", "1e-2", "--equil-strain", "0.05", "--strain", "0.05"]
ENV = {**os.environ, "NUMBA_NUM_THREADS": "1"}


def shearjam(*args: str, timeout: float = 300, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "shearjam.cli", *args], capture_output=True,
                          text=True, timeout=timeout, env=ENV, **kw)


def run_main(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def one_line_error(err: str, *words: str) -> None:
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1, err
    for word in words:
        assert word in lines[0], (word, err)


# -- 1. output targets checked before any work ----------------------------------------------
def test_unusable_out_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    import shearjam.md.engine as engine

    def no_work(*a, **k):
        raise AssertionError("simulate was called")

    monkeypatch.setattr(engine, "simulate", no_work)
    afile = tmp_path / "f"
    afile.write_text("x")
    for target, words in [(afile, ("is a file",)), ("/dev/null", ("not a directory",)),
                          (afile / "sub", ("cannot create",)),
                          ("/proc/shearjam-out", ("cannot create",))]:
        rc, out, err = run_main(capsys, "run", *TINY, "--out", str(target))
        assert rc == 2 and out == ""
        one_line_error(err, str(target), *words)
    assert afile.read_text() == "x"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_read_only_out_and_store_are_refused(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        rc, _, err = run_main(capsys, "run", *TINY, "--out", str(ro / "run"))
        assert rc == 2
        one_line_error(err, "cannot create")
        rc, _, err = run_main(capsys, "run", *TINY, "--out", str(ro))
        assert rc == 2
        one_line_error(err, "not writable")
    finally:
        ro.chmod(0o755)


def test_unwritable_store_is_refused_before_any_work(tmp_path, capsys):
    camp = tmp_path / "c.toml"
    camp.write_text('name = "c"\n[grid]\ndims = [2]\nphi = [0.8]\nrates = [1e-2]\n'
                    '[n]\ndefault = 64\n')
    afile = tmp_path / "f"
    afile.write_text("x")
    for target in (afile, Path("/proc/shearjam.store")):
        rc, _, err = run_main(capsys, "sweep", str(camp), "--store", str(target))
        assert rc == 2
        one_line_error(err, str(target))


# -- 3. nobody's files are clobbered ----------------------------------------------------------
def test_foreign_directory_and_other_run_are_kept(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    for name in ("summary.json", "timeseries.h5", "notes.txt"):
        (mine / name).write_text("user data")
    rc, _, err = run_main(capsys, "run", *TINY, "--out", str(mine))
    assert rc == 2
    one_line_error(err, "--force")
    assert all((mine / n).read_text() == "user data" for n in ("summary.json", "notes.txt"))

    out = tmp_path / "run"
    rc, _, err = run_main(capsys, "run", *TINY, "--out", str(out))
    assert rc == 0, err
    marker = json.loads((out / "run.json").read_text())
    assert marker["status"] == "complete" and set(marker["files"]) == {
        "timeseries.h5", "final_state.npz", "final_state.gsd", "summary.json"}
    assert not (out / "checkpoint").exists()  # a finished run keeps no checkpoint
    before = (out / "summary.json").read_bytes()
    rc, _, err = run_main(capsys, "run", *TINY, "--seed", "3", "--out", str(out))
    assert rc == 2
    one_line_error(err, "another configuration", "--force")
    assert (out / "summary.json").read_bytes() == before
    rc, _, err = run_main(capsys, "run", *TINY, "--out", str(out))  # the same: nothing to do
    assert rc == 0 and "already holds this finished run" in err
    assert (out / "summary.json").read_bytes() == before
    rc, _, err = run_main(capsys, "run", *TINY, "--seed", "3", "--out", str(out), "--force")
    assert rc == 0, err
    assert json.loads((out / "summary.json").read_text())["seed"] == 3


def test_run_directory_is_locked(tmp_path):
    from shearjam.errors import RunDirError
    from shearjam.rundir import RunDir

    with RunDir(tmp_path / "d").open():
        with pytest.raises(RunDirError, match=f"in use by pid {os.getpid()}"):
            RunDir(tmp_path / "d").open()
        p = shearjam("run", *TINY, "--out", str(tmp_path / "d"), timeout=120)
        assert p.returncode == 2 and f"in use by pid {os.getpid()}" in p.stderr
        assert "Traceback" not in p.stderr
    with RunDir(tmp_path / "d").open():  # released
        pass


# -- 7. completion is atomic --------------------------------------------------------------------
def test_killed_final_write_does_not_look_finished(tmp_path, capsys, monkeypatch):
    from shearjam._files import temporary_name
    from shearjam.md import result as result_mod

    out = tmp_path / "run"
    real = result_mod.atomic_write
    calls = []

    def dies_on_second_file(path, write, **kw):
        calls.append(path)
        if len(calls) == 2:  # as from a signal in the middle of the final write:
            write(temporary_name(path))  # the temporary file is left behind
            raise KeyboardInterrupt
        return real(path, write, **kw)

    monkeypatch.setattr(result_mod, "atomic_write", dies_on_second_file)
    monkeypatch.setattr("shearjam._signals.Deferred.__enter__", lambda self: self)
    rc, _, err = run_main(capsys, "run", *TINY, "--out", str(out))
    assert rc == 3 and "Traceback" not in err and "--resume" in err
    assert not (out / "summary.json").exists()
    assert json.loads((out / "run.json").read_text())["status"] == "running"
    assert (out / "checkpoint" / "checkpoint.npz").is_file()
    monkeypatch.undo()
    rc, _, err = run_main(capsys, "run", "--resume", str(out))
    assert rc == 0, err
    assert json.loads((out / "run.json").read_text())["status"] == "complete"
    assert not list(out.glob("*.tmp*"))


def test_signal_during_final_write_exits_3_complete(tmp_path, capsys, monkeypatch):
    from shearjam.md.result import RunResult

    real = RunResult.save

    def save(self, directory):
        os.kill(os.getpid(), signal.SIGTERM)
        return real(self, directory)

    monkeypatch.setattr(RunResult, "save", save)
    out = tmp_path / "run"
    rc, _, err = run_main(capsys, "run", *TINY, "--out", str(out))
    assert rc == 3 and "final write" in err and "Traceback" not in err
    assert json.loads((out / "run.json").read_text())["status"] == "complete"


# -- 10. options checked, --resume says what it takes ------------------------------------------
@pytest.mark.parametrize("args, words", [
    (["--checkpoint-every", "0"], "--checkpoint-every"),
    (["--checkpoint-every", "-5"], "--checkpoint-every"),
    (["--checkpoint-every", "nan"], "--checkpoint-every"),
    (["--checkpoint-strain", "0"], "--checkpoint-strain"),
    (["--trajectory-every", "0"], "--trajectory-every"),
    (["--trajectory-every", "5"], "needs --out"),
    (["--dim", "4", "--n", "512", "--trajectory-every", "5", "--out", "{tmp}/x"], "GSD"),
])
def test_bad_run_options_refused(tmp_path, capsys, args, words):
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    rc, out, err = run_main(capsys, "run", *TINY[:2], *args)
    assert rc == 2 and out == ""
    one_line_error(err, words)


def test_resume_refuses_options_it_would_ignore(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "run.json").write_text(json.dumps({
        "format": 1, "status": "running", "config": RunConfig(n=64, rate=1e-2).to_dict()}))
    rc, _, err = run_main(capsys, "run", "--resume", str(out), "--strain", "50",
                          "--out", str(tmp_path / "other"))
    assert rc == 2
    one_line_error(err, "--strain", "--out", "takes only")
    rc, _, err = run_main(capsys, "run", "--resume", str(tmp_path / "nothing"))
    assert rc == 2
    one_line_error(err, "no such directory")


def test_memory_limit_is_a_message(tmp_path):
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (3 * 2**30, 3 * 2**30))

    p = shearjam("run", "--n", "20000000", "--rate", "1e-3", preexec_fn=limit, timeout=120)
    assert p.returncode == 2 and "needs about" in p.stderr and "Traceback" not in p.stderr


# -- 4. damaged checkpoints at the command line ----------------------------------------------
@pytest.mark.parametrize("damage", ["truncate", "empty", "flip"])
def test_damaged_checkpoint_cli(tmp_path, capsys, damage):
    out = tmp_path / "run"
    rc, _, err = run_main(capsys, "run", *TINY[:4], "--equil-strain", "0.05", "--strain",
                          "0.1", "--checkpoint-strain", "0.05", "--out", str(out))
    assert rc == 0
    # an unfinished run of the same point: take its checkpoint back from a short run
    from shearjam.md import checkpoint
    from shearjam.md.engine import initial_state, run_state

    cfg = RunConfig(n=64, rate=1e-2, equil_strain=0.05, strain=0.1)
    state = initial_state(cfg)
    run_state(state, stop_after_steps=20)
    path = checkpoint.write(state, out / "checkpoint")
    marker = json.loads((out / "run.json").read_text())
    marker["status"] = "running"
    (out / "run.json").write_text(json.dumps(marker))
    data = path.read_bytes()
    path.write_bytes({"truncate": data[: len(data) // 2], "empty": b"",
                      "flip": data[:200] + bytes([data[200] ^ 0xFF]) + data[201:]}[damage])
    for argv in (["--resume", str(out)],
                 [*TINY[:4], "--equil-strain", "0.05", "--strain", "0.1", "--out", str(out)]):
        rc, _, err = run_main(capsys, "run", *argv)
        assert rc == 2
        one_line_error(err, str(path))


# -- 2. trajectories survive SIGKILL, frame for frame ---------------------------------------------
KILL_ARGS = ["--n", "256", "--phi", "0.8", "--rate", "1e-2", "--equil-strain", "1",
             "--strain", "15", "--checkpoint-strain", "0.5", "--trajectory-every", "100"]
KILL_CFG = RunConfig(n=256, phi=0.8, rate=1e-2, equil_strain=1.0, strain=15.0)


@pytest.fixture(scope="module")
def reference_frames(tmp_path_factory):
    from shearjam.md.engine import simulate

    path = tmp_path_factory.mktemp("ref") / "trajectory.gsd"
    result = simulate(KILL_CFG, trajectory_path=path, trajectory_every=100)
    return _frames(path), result.summary


def _frames(path: Path) -> list[tuple]:
    import gsd.hoomd

    with gsd.hoomd.open(str(path), "r") as traj:
        return [(int(f.configuration.step), f.particles.position.tobytes(),
                 f.particles.velocity.tobytes(), tuple(f.configuration.box)) for f in traj]


def _kill_and_resume(tmp: Path, delay: float, after_checkpoint: bool) -> tuple[list, dict]:
    out = tmp / "t"
    proc = subprocess.Popen([sys.executable, "-m", "shearjam.cli", "run", *KILL_ARGS,
                             "--out", str(out)], env=ENV, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    if after_checkpoint:
        while not (out / "checkpoint" / "checkpoint.npz").exists() and proc.poll() is None \
                and time.monotonic() - t0 < 120:
            time.sleep(0.01)
    time.sleep(delay)
    proc.kill()
    proc.wait()
    p = shearjam("run", *KILL_ARGS, "--out", str(out))  # the same command continues it
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    return _frames(out / "trajectory.gsd"), json.loads((out / "summary.json").read_text())


def _check_kill(tmp, reference_frames, delay, after_checkpoint):
    frames, summary = _kill_and_resume(tmp, delay, after_checkpoint)
    ref_frames, ref_summary = reference_frames
    assert [f[0] for f in frames] == [f[0] for f in ref_frames]
    assert frames == ref_frames
    for key in ("S", "T", "P", "steps"):
        assert summary[key] == ref_summary[key]


_KILLS = {"deadline": None, "derandomize": True, "database": None,
          "suppress_health_check": [HealthCheck.too_slow, HealthCheck.function_scoped_fixture]}


@settings(max_examples=2, **_KILLS)
@given(delay=st.floats(0.0, 1.5), after_checkpoint=st.booleans())
def test_sigkill_resume_trajectory_equals_uninterrupted(tmp_path_factory, reference_frames,
                                                        delay, after_checkpoint):
    _check_kill(tmp_path_factory.mktemp("k"), reference_frames, delay, after_checkpoint)


@pytest.mark.slow
@settings(max_examples=6, **_KILLS)
@given(delay=st.floats(0.0, 3.0), after_checkpoint=st.booleans())
def test_sigkill_resume_trajectory_many_moments(tmp_path_factory, reference_frames, delay,
                                                after_checkpoint):
    _check_kill(tmp_path_factory.mktemp("k"), reference_frames, delay, after_checkpoint)


# -- 9. start-up, signals, --version --------------------------------------------------------------
def test_cli_import_is_light():
    code = ("import sys, shearjam.cli as c; c.build_parser(); "
            "print([m for m in ('numba', 'numpy', 'scipy', 'matplotlib', 'pandas', 'h5py') "
            "if m in sys.modules])")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       check=True, env=ENV)
    assert p.stdout.strip() == "[]"
    t0 = time.perf_counter()
    p = shearjam("--version")
    assert p.returncode == 0 and p.stdout.startswith("shearjam ")
    assert time.perf_counter() - t0 < 2.0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("moment", [0.3, 0.6, 1.0])
def test_signal_at_start_up_is_clean(tmp_path, sig, moment):
    proc = subprocess.Popen([sys.executable, "-m", "shearjam.cli", "run", *TINY[:2], "--rate",
                             "1e-2", "--strain", "5", "--out", str(tmp_path / "r")],
                            env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(moment * random.uniform(0.8, 1.2))
    proc.send_signal(sig)
    _out, err = proc.communicate(timeout=120)
    assert "Traceback" not in err, err
    if proc.returncode == -sig:
        # on a loaded machine the signal can come before the interpreter has reached
        # shearjam's handler: the default action then ends it, before anything is written
        assert not (tmp_path / "r").exists()
        return
    assert proc.returncode in (3, 0), (proc.returncode, err)  # 0: it finished first
    if proc.returncode == 3:
        assert "shearjam run" in err


# -- 8. no traceback from any command for any listed bad input -----------------------------------
@pytest.fixture
def one_point_store(tmp_path):
    from test_robust_files import FakeResult

    from shearjam.campaign.spec import point_id
    from shearjam.campaign.store import Store

    store = Store(tmp_path / "one.store")
    c = RunConfig(n=64, phi=0.8, rate=1e-2)
    with store:
        store.write_point(point_id(c), FakeResult(c), c)
        store.rebuild_summary()
    return store


def test_analysis_commands_bad_inputs(tmp_path, capsys, one_point_store):
    from shearjam.campaign.store import Store

    empty = Store(tmp_path / "empty.store")
    with empty:
        empty.rebuild_summary()
    garbled = tmp_path / "garbled"
    garbled.mkdir()
    (garbled / "summary.parquet").write_bytes(b"PAR1 not really")
    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "bad.npz").write_bytes(b"PK\x03\x04 truncated")
    (tmp_path / "bad.gsd").write_bytes(b"nope")
    (tmp_path / "nan.csv").write_text("dim,phi,rate,T,S,omega\n,,,1,2,3\n")
    cases = [
        ["analyze", str(one_point_store.path), "--no-figures"],
        ["analyze", str(one_point_store.path), "--bootstrap", "2"],
        ["plot", str(one_point_store.path)],
        ["plot", str(empty.path)],
        ["analyze", str(empty.path)],
        ["analyze", str(garbled)],
        ["plot", str(garbled / "summary.parquet")],
        ["analyze", str(tmp_path / "empty.csv")],
        ["analyze", str(tmp_path / "nan.csv")],
        ["snapshot", str(tmp_path / "bad.npz")],
        ["snapshot", str(tmp_path / "bad.gsd")],
        ["snapshot", str(tmp_path / "missing")],
        ["store", "info", str(tmp_path / "missing")],
        ["store", "verify", str(garbled)],
        ["exponents", "--delta", "-1"],
        ["sweep", str(tmp_path / "missing.toml")],
    ]
    for argv in cases:
        rc, _, err = run_main(capsys, *argv)
        assert "Traceback" not in err and "internal error" not in err, (argv, err)
        assert rc in (0, 2), (argv, rc, err)
        if rc == 2:
            one_line_error(err)


def test_store_verify_and_analyze_name_a_damaged_point(capsys, one_point_store):
    rc, out, _ = run_main(capsys, "store", "verify", str(one_point_store.path))
    assert rc == 0 and "1 finished points checked, 0 damaged" in out
    (pid,) = one_point_store.done_ids()
    (one_point_store.point_dir(pid) / "timeseries.h5").write_bytes(b"garbled")
    rc, out, _ = run_main(capsys, "store", "verify", str(one_point_store.path), "--json")
    assert rc == 1 and pid in json.loads(out)["damaged"]
    rc, _, err = run_main(capsys, "analyze", str(one_point_store.path), "--no-figures")
    assert rc == 2 and f"point {pid} left out" in err and "timeseries.h5" in err
    rc, out, _ = run_main(capsys, "store", "verify", str(one_point_store.path), "--repair")
    assert rc == 1 and "set aside" in out
    assert one_point_store.done_ids() == set() and pid in one_point_store.failed()


def test_table_with_nan_rows_is_analysed(tmp_path, capsys):
    from shearjam.analysis.theory import synthetic_table

    df = synthetic_table(dim=2, seed=1)
    df = pd.concat([df, pd.DataFrame([{"dim": np.nan, "phi": np.nan, "rate": np.nan}])])
    path = tmp_path / "t.csv"
    df.to_csv(path, index=False)
    rc, _, err = run_main(capsys, "analyze", str(path), "--no-figures", "--bootstrap", "0")
    assert rc == 0, err
    assert "left out 1 of 85 rows" in err and "phi missing or outside (0, 1): 1" in err
