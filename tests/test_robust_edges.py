"""Issue 38: the edges of run, ramp and the store. Derived tables rebuilt from their sources,
signals after the last step, damage advice that keeps what it names, --force touching only
its own files, trajectories verified on resume, damaged ramp files named, store formats,
full disks."""

from __future__ import annotations

import errno
import json
import os
import re
import signal
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from shearjam.cli import main
from shearjam.config import RunConfig
from shearjam.md import checkpoint
from shearjam.ramp import TABLE, Ramp, flow_table, run_ramp, stage_dir, write_table

TINY = ["--n", "64", "--rate", "1e-2", "--equil-strain", "0.05", "--strain", "0.05"]
BASE = RunConfig(dim=2, n=64, phi=0.75, equil_strain=0.1, strain=0.2)
RAMP_ARGS = ["ramp", "--n", "64", "--phi", "0.75", "--rates", "1e-2,3e-3",
             "--equil-strain", "0.1", "--strain", "0.2"]


def run_main(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


# -- 1. a ramp's flowcurve.csv is rebuilt from the stages whenever the ramp finishes ---------
def test_stale_flowcurve_is_rebuilt_by_the_rerun(tmp_path, capsys):
    out = tmp_path / "r"
    rc, _, err = run_main(capsys, *RAMP_ARGS, "--out", str(out))
    assert rc == 0, err
    # a kill between stage 1's summary.json and the table leaves the table of stage 0 only
    write_table(flow_table(out).iloc[:1], out / TABLE)
    rc, _, err = run_main(capsys, *RAMP_ARGS, "--out", str(out))
    assert rc == 0, err
    assert list(pd.read_csv(out / TABLE)["stage"]) == [0, 1]
    write_table(flow_table(out).iloc[:1], out / TABLE)
    run_ramp(Ramp(BASE, (1e-2, 3e-3)), out)  # the Python entry point too
    assert list(pd.read_csv(out / TABLE)["stage"]) == [0, 1]


# -- 2. a signal after the last step keeps the run -------------------------------------------
@pytest.mark.parametrize("where", ["summarize", "final checkpoint"])
def test_signal_after_the_last_step_keeps_the_run(tmp_path, capsys, monkeypatch, where):
    import shearjam.md.engine as engine

    out = tmp_path / "w"
    if where == "summarize":
        real = engine.summarize

        def signalled(*a, **k):
            os.kill(os.getpid(), signal.SIGTERM)
            return real(*a, **k)

        monkeypatch.setattr(engine, "summarize", signalled)
    else:
        real_write = checkpoint.write

        def signalled_write(state, directory, **kw):
            if state.step == state.schedule.total_steps:  # the end state, after the trap
                os.kill(os.getpid(), signal.SIGTERM)
            return real_write(state, directory, **kw)

        monkeypatch.setattr(checkpoint, "write", signalled_write)
    rc, _, err = run_main(capsys, "run", *TINY, "--out", str(out))
    assert rc == 3, err
    assert "before the first checkpoint" not in err and f"--resume {out}" in err
    state = checkpoint.load(out / "checkpoint", RunConfig.from_dict(
        json.loads((out / "run.json").read_text())["config"]))
    assert state.step == state.schedule.total_steps  # every step kept
    monkeypatch.undo()
    rc, _, err = run_main(capsys, "run", "--resume", str(out))
    assert rc == 0, err
    assert json.loads((out / "run.json").read_text())["status"] == "complete"


# -- 4. the damaged-checkpoint advice keeps the copy it names ----------------------------------
def test_damaged_checkpoint_copy_survives_the_completed_run(tmp_path, capsys):
    out = tmp_path / "w"
    (out / "checkpoint").mkdir(parents=True)
    (out / "checkpoint" / checkpoint.FILENAME).write_bytes(b"not a checkpoint")
    rc, _, err = run_main(capsys, "run", *TINY, "--out", str(out))
    assert rc == 2
    move = re.search(r"mv (\S+) (\S+?),", err)
    assert move, err
    os.rename(move.group(1), move.group(2))
    rc, _, err = run_main(capsys, "run", *TINY, "--out", str(out))
    assert rc == 0, err
    assert Path(move.group(2)).read_bytes() == b"not a checkpoint"


# -- 8. --force replaces only the files a run writes -----------------------------------------
def test_force_keeps_foreign_files(tmp_path, capsys):
    out = tmp_path / "u"
    (out / "checkpoint").mkdir(parents=True)
    (out / "checkpoint" / "model.pt").write_text("w")
    (out / "notes.txt").write_text("mine")
    rc, _, err = run_main(capsys, "run", *TINY, "--out", str(out), "--force")
    assert rc == 0, err
    assert (out / "checkpoint" / "model.pt").read_text() == "w"
    assert (out / "notes.txt").read_text() == "mine"
    assert not (out / "checkpoint" / checkpoint.FILENAME).exists()
    rc, _, err = run_main(capsys, "run", *TINY, "--seed", "4", "--out", str(out), "--force")
    assert rc == 0, err
    assert (out / "checkpoint" / "model.pt").read_text() == "w"


# -- 5. a trajectory is verified on resume and recorded in run.json --------------------------
def _flip_frame_positions(path: Path, frame: int) -> None:
    """Change one position of ``frame`` in place, as a bad disk block would."""
    import gsd.hoomd

    with gsd.hoomd.open(str(path), "r") as traj:
        pos = traj[frame].particles.position.tobytes()
    data = bytearray(path.read_bytes())
    at = data.find(pos)
    assert at > 0
    data[at:at + 8] = bytes(b ^ 0x5A for b in data[at:at + 8])
    path.write_bytes(bytes(data))


def test_damaged_trajectory_is_named_on_resume_and_after_completion(tmp_path, capsys,
                                                                    monkeypatch):
    import shearjam.md.engine as engine

    out = tmp_path / "w"
    real = engine.summarize

    def signalled(*a, **k):  # stop after the last step: the end state is checkpointed
        os.kill(os.getpid(), signal.SIGTERM)
        return real(*a, **k)

    monkeypatch.setattr(engine, "summarize", signalled)
    args = ["run", *TINY, "--trajectory-every", "10", "--out", str(out)]
    rc, _, err = run_main(capsys, *args)
    assert rc == 3, err
    monkeypatch.undo()
    traj = out / "trajectory.gsd"
    good = traj.read_bytes()
    _flip_frame_positions(traj, 3)
    rc, _, err = run_main(capsys, "run", "--resume", str(out))
    assert rc == 2, err
    assert str(traj) in err and "damaged" in err and "Traceback" not in err
    traj.write_bytes(good)
    rc, _, err = run_main(capsys, "run", "--resume", str(out))
    assert rc == 0, err
    marker = json.loads((out / "run.json").read_text())
    assert "trajectory.gsd" in marker["files"]
    _flip_frame_positions(traj, 3)
    rc, _, err = run_main(capsys, *args)
    assert rc == 2 and str(traj) in err and "changed" in err


# -- 6. damaged files of a ramp are named, with a remedy that works ---------------------------
@pytest.mark.parametrize("name,damage", [("summary.json", "truncate"),
                                         ("timeseries.h5", "garbage")])
def test_damaged_ramp_files_are_named(tmp_path, capsys, name, damage):
    out = tmp_path / "r"
    rc, _, err = run_main(capsys, *RAMP_ARGS, "--out", str(out))
    assert rc == 0, err
    before = flow_table(out)
    path = stage_dir(out, 1) / name
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2] if damage == "truncate" else b"\x00garbage" * 64)
    rc, _, err = run_main(capsys, *RAMP_ARGS, "--out", str(out))
    assert rc == 2, err
    assert str(path) in err and "internal error" not in err and "Traceback" not in err
    remove = re.search(r"rm (\S+)", err)
    assert remove, err
    os.unlink(remove.group(1))
    rc, _, err = run_main(capsys, *RAMP_ARGS, "--out", str(out))
    assert rc == 0, err
    pd.testing.assert_series_equal(flow_table(out)["S"], before["S"])


# -- 9, 10. a store of another format is refused with the right advice; a broken table is
# found by verify and info, and rebuilt ---------------------------------------------------
CAMPAIGN = ('name = "c"\n[grid]\ndims = [2]\nphi = [0.8]\nrates = [1e-2]\n[n]\ndefault = 64\n'
            '[strain]\nequil = 0.05\nmeasure = 0.05\n')


@pytest.fixture
def one_point_store(tmp_path, capsys) -> tuple[Path, Path]:
    camp = tmp_path / "c.toml"
    camp.write_text(CAMPAIGN)
    store = tmp_path / "c.store"
    rc, _, err = run_main(capsys, "sweep", str(camp), "--store", str(store), "--workers", "1")
    assert rc == 0, err
    return camp, store


def _set_format(store: Path, fmt: int) -> None:
    marker = json.loads((store / "store.json").read_text())
    marker["format"] = fmt
    (store / "store.json").write_text(json.dumps(marker))


def test_store_of_a_newer_format_is_refused_everywhere(one_point_store, capsys):
    camp, store = one_point_store
    _set_format(store, 99)
    for argv in (["sweep", str(camp), "--store", str(store)],
                 ["sweep", str(camp), "--store", str(store), "--dry-run"],
                 ["store", "verify", str(store)], ["store", "migrate", str(store)],
                 ["analyze", str(store), "--no-figures"]):
        rc, _, err = run_main(capsys, *argv)
        assert rc == 2, (argv, err)
        assert "format 99" in err and "newer" in err and "0.1" not in err, (argv, err)
        assert "migrate" not in err.split("error:")[1], (argv, err)
    rc, out, _ = run_main(capsys, "store", "info", str(store))
    assert rc == 0 and "format 99" in out and "newer" in out and "migrate" not in out


def test_dry_run_on_an_unmigrated_store_refuses_like_the_sweep(one_point_store, capsys):
    camp, store = one_point_store
    _set_format(store, 1)
    rc, out, err = run_main(capsys, "sweep", str(camp), "--store", str(store), "--dry-run")
    assert rc == 2 and "store migrate" in err and "to run" not in out, err
    run = store.parent / "run"  # nor is a run directory a store, dry run or not
    rc, _, err = run_main(capsys, "run", *TINY, "--out", str(run))
    assert rc == 0, err
    rc, out, err = run_main(capsys, "sweep", str(camp), "--store", str(run), "--dry-run")
    assert rc == 2 and "not a shearjam store" in err, err


def test_broken_summary_table_is_found_and_rebuilt(one_point_store, capsys):
    _camp, store = one_point_store
    parquet = store / "summary.parquet"
    parquet.write_bytes(parquet.read_bytes()[:200])
    rc, out, _ = run_main(capsys, "store", "verify", str(store))
    assert rc == 1 and str(parquet) in out, out
    rc, out, _ = run_main(capsys, "store", "info", str(store))
    assert rc == 0 and str(parquet) in out and "unreadable" in out, out
    rc, out, _ = run_main(capsys, "store", "verify", str(store), "--repair")
    assert rc == 1 and "rebuilt" in out, out
    assert len(pd.read_parquet(parquet)) == 1
    rc, out, _ = run_main(capsys, "store", "verify", str(store))
    assert rc == 0, out


# -- 11. a full disk names the file, keeps what was done, and the rerun completes ------------
class FullDiskAt:
    """Within the block, the ``k``-th ``os.fsync`` (every atomic write of shearjam ends in
    one) fails with ENOSPC, as on a disk that filled up there; ``calls`` counts them."""

    def __init__(self, k: int, monkeypatch: pytest.MonkeyPatch):
        self.k, self.calls, self._monkeypatch = k, 0, monkeypatch
        self._real = os.fsync

    def _fsync(self, fd: int) -> None:
        self.calls += 1
        if self.calls == self.k:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._real(fd)

    def __enter__(self) -> FullDiskAt:
        self._monkeypatch.setattr(os, "fsync", self._fsync)
        return self

    def __exit__(self, *exc: object) -> None:
        self._monkeypatch.setattr(os, "fsync", self._real)


def _reference_summary(tmp_path_factory, *args: str) -> dict:
    out = tmp_path_factory.mktemp("ref") / "w"
    assert main(["run", *args, "--out", str(out)]) == 0
    return json.loads((out / "summary.json").read_text())


def _same_physics(a: dict, b: dict) -> None:
    for key in ("T", "S", "P", "Z", "steps", "energy_balance"):
        assert a[key] == b[key], key


def test_each_failed_write_of_a_run_is_named_and_the_rerun_completes(tmp_path,
                                                                     tmp_path_factory,
                                                                     capsys, monkeypatch):
    """ENOSPC at the k-th fsync, for every k of a short run with a trajectory: the run
    stops with exit 2 and a message naming where, and the same command then completes to
    the numbers of a run that saw no fault."""
    args = [*TINY, "--trajectory-every", "20", "--checkpoint-strain", "0.02"]
    reference = _reference_summary(tmp_path_factory, *args)
    capsys.readouterr()
    k = 0
    while True:
        k += 1
        out = tmp_path / f"w{k}"
        with FullDiskAt(k, monkeypatch) as disk:
            rc, _, err = run_main(capsys, "run", *args, "--out", str(out))
        if disk.calls < k:  # every write of the run has failed once
            assert rc == 0
            break
        assert rc == 2, (k, err)
        assert str(out) in err and "No space left" in err and "run the same command" in err, \
            (k, err)
        assert "Traceback" not in err
        rc, _, err = run_main(capsys, "run", *args, "--out", str(out))
        assert rc == 0, (k, err)
        _same_physics(json.loads((out / "summary.json").read_text()), reference)
        assert json.loads((out / "run.json").read_text())["status"] == "complete"
    assert k > 6  # run.json, checkpoints, results, trajectory


@pytest.fixture
def small_tmpfs(tmp_path) -> Path:
    """A 200 kB tmpfs (unmounted afterwards); skipped where mounting is not allowed."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(mnt)],
                      capture_output=True).returncode != 0:
        pytest.skip("mounting a tmpfs is not allowed here")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_full_tmpfs_names_the_path_and_the_rerun_completes(small_tmpfs, tmp_path_factory,
                                                          capsys):
    args = ["--n", "1000", "--rate", "1e-2", "--equil-strain", "0.05", "--strain", "0.05"]
    reference = _reference_summary(tmp_path_factory, *args)
    out = small_tmpfs / "w"
    rc, _, err = run_main(capsys, "run", *args, "--out", str(out))
    assert rc == 2
    assert str(out) in err and "No space left" in err and "free space" in err, err
    assert not [p for p in out.rglob("*") if p.is_file() and ".tmp" in p.name]  # cleaned
    subprocess.run(["mount", "-o", "remount,size=4m", str(small_tmpfs)], check=True)
    rc, _, err = run_main(capsys, "run", *args, "--out", str(out))
    assert rc == 0, err
    _same_physics(json.loads((out / "summary.json").read_text()), reference)


def test_each_failed_write_of_a_ramp_is_named_and_the_rerun_completes(tmp_path, monkeypatch):
    from shearjam._files import StorageError

    ramp = Ramp(BASE, (1e-2, 3e-3))
    reference = run_ramp(ramp, tmp_path / "ref")
    k = 0
    while True:
        k += 1
        out = tmp_path / f"r{k}"
        with FullDiskAt(k, monkeypatch) as disk:
            try:
                run_ramp(ramp, out)
            except StorageError as exc:
                assert str(out) in str(exc) and "No space left" in str(exc), (k, exc)
        if disk.calls < k:
            break
        table = run_ramp(ramp, out)
        for key in ("S", "T", "Z", "steps"):
            np.testing.assert_array_equal(table[key], reference[key], err_msg=f"{k} {key}")
        assert list(pd.read_csv(out / TABLE)["stage"]) == [0, 1]
    assert k > 8


# -- 3. an interrupt that lands in a callback of compiled code ends the command with 130 -----
def test_interrupt_inside_compiled_code_is_an_interrupt(monkeypatch, capsys):
    """A compiled function that calls back into Python (numba unpickles objects at run time)
    may meet the Ctrl-C there; numba then returns with the exception set, a SystemError.
    The command must still end as interrupted (130), never as an internal error."""
    import threading
    import time

    from numba import njit

    import shearjam.cli.exponents as exponents

    @njit(error_model="numpy")
    def compiled(x, args):
        s = np.empty(3)
        for i in range(3):
            s[i] = x[i] * args[0][i] + args[1][i]
        return s.copy(), s[0]

    x, args = np.ones(3), (np.ones(3), np.ones(3), 1.0, np.arange(3))
    compiled(x, args)

    timers: list[threading.Timer] = []

    def busy(_args) -> int:  # Ctrl-C a moment after the compiled loop starts
        timer = threading.Timer(0.002 + 0.0001 * len(timers), os.kill,
                                (os.getpid(), signal.SIGINT))
        timers.append(timer)
        timer.start()
        while True:
            compiled(x, args)

    monkeypatch.setattr(exponents, "handler", busy)
    codes = []
    # between the calls a signal is harmless (one resent as a call ended may come late)
    outside = signal.signal(signal.SIGINT, lambda signum, frame: None)
    try:
        for _ in range(150):
            codes.append(main(["exponents"]))
            timers[-1].join()
            time.sleep(0.06)
    finally:
        signal.signal(signal.SIGINT, outside)
    err = capsys.readouterr().err
    assert "internal error" not in err and set(codes) == {130}, err[-500:]


# -- the confusing cases ------------------------------------------------------------------------
def test_negative_values_get_the_range_message(capsys, tmp_path):
    for argv, words in ((["run", "--rate", "-1e-3"], ("rate = -0.001", "allowed range")),
                        (["ramp", "--rates", "-1e-3,1e-4", "--out", str(tmp_path / "r")],
                         ("rates[0]", "allowed range"))):
        rc, _, err = run_main(capsys, *argv)
        assert rc == 2 and "usage:" not in err, err
        assert all(w in err for w in words), err


def test_unrecognized_arguments_show_the_commands_usage(capsys, tmp_path):
    with pytest.raises(SystemExit) as stop:
        main(["report", str(tmp_path)])
    err = capsys.readouterr().err
    assert stop.value.code == 2
    assert "usage: shearjam report" in err and f"unrecognized arguments: {tmp_path}" in err


def test_a_gas_prints_no_warnings_and_no_nan(capsys, tmp_path):
    rc, out, err = run_main(capsys, "run", "--n", "64", "--phi", "1e-3", "--rate", "1e-2",
                            "--equil-strain", "0.05", "--strain", "0.05")
    assert rc == 0 and err == "", err
    assert "nan" not in out.lower() and "omega     = n/a" in out and "energy balance: n/a" in out


def test_resume_edges(tmp_path, capsys):
    """--resume on someone's directory says what --resume is for (not --force); the thread
    count a run continues with is recorded and a change told; --out "" and a dangling
    symlink are named as what they are; one list of --resume's options everywhere."""
    from shearjam.cli.run import EPILOG, RESUME_OPTIONS

    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("x")
    rc, _, err = run_main(capsys, "run", "--resume", str(mine))
    assert rc == 2 and "not a directory written by shearjam run" in err and "--force" not in err
    rc, _, err = run_main(capsys, "run", "--resume", str(mine), "--n", "10")
    assert rc == 2
    for name in RESUME_OPTIONS:
        flag = "--" + name.replace("_", "-")
        assert flag in err and flag in " ".join(EPILOG.split()), flag
    readme = " ".join((Path(__file__).parents[1] / "README.md").read_text().split())
    assert "accepts only " + ", ".join(
        f"`--{n.replace('_', '-')}`" for n in RESUME_OPTIONS[:-1]) in readme
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "gone")
    rc, _, err = run_main(capsys, "run", *TINY, "--out", str(link))
    assert rc == 2 and "symbolic link" in err and "File exists" not in err, err
    with pytest.raises(SystemExit):
        main(["run", *TINY, "--out", ""])
    assert "empty path" in capsys.readouterr().err
    # threads: kept on resume, a change recorded and told
    import shearjam.md.engine as engine

    out = tmp_path / "w"
    real = engine.summarize

    def signalled(*a, **k):
        os.kill(os.getpid(), signal.SIGTERM)
        return real(*a, **k)

    engine.summarize = signalled
    try:
        rc, _, err = run_main(capsys, "run", *TINY, "--threads", "2", "--out", str(out))
        assert rc == 3, err
        rc, _, err = run_main(capsys, "run", "--resume", str(out))  # keeps 2, says nothing
        assert rc == 3 and "thread" not in err, err
        assert json.loads((out / "run.json").read_text())["options"]["threads_history"] == [2]
        rc, _, err = run_main(capsys, "run", "--resume", str(out), "--threads", "1")
        assert rc == 3 and "ran with 2 thread(s) and continues with 1" in err, err
    finally:
        engine.summarize = real
    rc, _, err = run_main(capsys, "run", "--resume", str(out))
    assert rc == 0 and "thread" not in err, err
    marker = json.loads((out / "run.json").read_text())
    assert marker["options"]["threads_history"] == [2, 1]
    assert marker["options"]["settings"]["threads"] == 1


def test_random_bytes_checkpoint_message_gives_no_pickle_advice(tmp_path, capsys):
    (tmp_path / "checkpoint.npz").write_bytes(np.random.default_rng(1).bytes(5000))
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    os.replace(tmp_path / "obj.npy", tmp_path / "checkpoint.npz")
    with pytest.raises(Exception) as damaged:
        checkpoint.load_config(tmp_path)
    assert "allow_pickle" not in str(damaged.value) and "damaged" in str(damaged.value)


@pytest.fixture
def read_only_copy(tmp_path) -> tuple[Path, Path]:
    """A read-only bind mount of tmp_path/src at tmp_path/ro; skipped where not allowed."""
    src, ro = tmp_path / "src", tmp_path / "ro"
    src.mkdir()
    ro.mkdir()
    if subprocess.run(["mount", "--bind", str(src), str(ro)], capture_output=True).returncode:
        pytest.skip("bind mounts are not allowed here")
    if subprocess.run(["mount", "-o", "remount,bind,ro", str(ro)],
                      capture_output=True).returncode:
        subprocess.run(["umount", "-l", str(ro)], capture_output=True)
        pytest.skip("read-only remounts are not allowed here")
    yield src, ro
    subprocess.run(["umount", "-l", str(ro)], capture_output=True)


def test_finished_run_on_a_read_only_mount_is_told_finished(read_only_copy, capsys):
    src, ro = read_only_copy
    rc, _, err = run_main(capsys, "run", *TINY, "--out", str(src / "w"))
    assert rc == 0, err
    rc, out, err = run_main(capsys, "run", *TINY, "--out", str(ro / "w"), "--json")
    assert rc == 0 and "already holds this finished run" in err, err
    assert json.loads(out)["S"] == json.loads((src / "w" / "summary.json").read_text())["S"]


def test_sigint_ignored_by_the_caller_stays_ignored_while_running(tmp_path):
    """A background job (SIGINT ignored by the shell) keeps running through a Ctrl-C, in
    every phase, as it does at start-up; SIGTERM still stops it."""
    import sys
    import time

    out = tmp_path / "w"
    # seconds of stepping after the first checkpoint (N = 1024, 1e5 steps), so that the run
    # is still going 0.5 s after the Ctrl-C on a fast machine; SIGTERM ends it early
    args = ["run", "--n", "1024", "--rate", "1e-3", "--equil-strain", "0.05", "--strain",
            "5", "--checkpoint-strain", "0.05", "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-m", "shearjam.cli", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    t0 = time.monotonic()
    ckpt = out / "checkpoint" / checkpoint.FILENAME
    while not ckpt.exists() and proc.poll() is None and time.monotonic() - t0 < 300:
        time.sleep(0.02)
    assert proc.poll() is None, proc.stderr.read()
    proc.send_signal(signal.SIGINT)
    time.sleep(0.5)
    still_running = proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert still_running, err
    assert proc.returncode in (0, 3), err  # SIGTERM: stopped with its checkpoint


def test_blow_up_of_an_absurd_mixture_blames_the_mixture():
    from shearjam.md import integrator as itg
    from shearjam.md.blowup import blowup_error

    absurd = RunConfig(dim=2, n=64, phi=0.8, rate=1e-2, diameters=(1.0, 1e6),
                       fractions=(0.5, 0.5))
    text = str(blowup_error(absurd, itg.STATUS_OVERLAP, 10))
    assert "diameters span a factor 1e+06" in text and "lower dt" not in text
    text = str(blowup_error(absurd.replace(diameters=(1.0, 1.4)), itg.STATUS_OVERLAP, 10))
    assert "lower dt or k" in text
