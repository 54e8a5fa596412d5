"""Checkpoints: a resumed run is the same run, bit for bit; kills lose nothing finished."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from shearjam._files import StorageError
from shearjam.config import RunConfig
from shearjam.errors import BlowUpError, ConfigError, ShearjamError
from shearjam.md import checkpoint
from shearjam.md.engine import initial_state, run_state, simulate

OBSERVABLES = ("T", "S", "P", "Z", "omega", "energy_balance", "T_err", "S_err", "steps")
CFG = RunConfig(dim=2, n=128, phi=0.84, rate=2e-3, equil_strain=0.5, strain=2.0)


@pytest.mark.parametrize("dynamics", [
    {}, {"dynamics": "drag", "zeta": 0.5}, {"dynamics": "overdamped", "eta": 0.0, "zeta": 1.0}])
def test_resumed_run_is_identical(tmp_path, dynamics):
    """Also with a bath, whose records carry one more column (its dissipation)."""
    cfg = CFG.replace(**dynamics)
    reference = simulate(cfg).summary
    state = initial_state(cfg)
    run_state(state, stop_after_steps=7_777)
    checkpoint.write(state, tmp_path)
    del state
    resumed = simulate(cfg, checkpoint_dir=tmp_path).summary
    for key in OBSERVABLES:
        assert resumed[key] == reference[key], key
    # the summary tells a resumed run (whose wall_s is its last session's) from a whole one
    assert (reference["resumed_from_step"], resumed["resumed_from_step"]) == (0, 7_777)
    assert resumed["stepping_wall_s"] > 0.0


def test_checkpoint_of_other_config_is_refused(tmp_path):
    state = initial_state(CFG)
    checkpoint.write(state, tmp_path)
    with pytest.raises(ShearjamError, match="another configuration"):
        simulate(CFG.replace(seed=5), checkpoint_dir=tmp_path)


def test_failed_checkpoint_write_keeps_previous(tmp_path, monkeypatch):
    state = initial_state(CFG)
    run_state(state, stop_after_steps=100)
    checkpoint.write(state, tmp_path)
    run_state(state, stop_after_steps=100)

    def broken_savez(target, **arrays):
        Path(target).write_bytes(b"partial garbage")
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken_savez)
    with pytest.raises(StorageError, match="disk full") as failed:  # named, with a remedy
        checkpoint.write(state, tmp_path)
    assert str(tmp_path / checkpoint.FILENAME) in str(failed.value)
    monkeypatch.undo()
    restored = checkpoint.load(tmp_path, CFG)
    assert restored.step == 100
    assert [p.name for p in tmp_path.iterdir()] == [checkpoint.FILENAME]


def test_too_large_dt_is_caught_as_blow_up():
    # RunConfig refuses dt above a tenth of the contact time; force a far larger one past the
    # validation, as a mis-set stiffness would, to check that the detector stops the run
    cfg = RunConfig(dim=2, n=128, phi=0.9, rate=1e-3, equil_strain=0.1, strain=0.1)
    object.__setattr__(cfg, "dt", 1.5)
    with pytest.raises(BlowUpError, match=r"blew up at step \d+ .*dt = 1.5"):
        simulate(cfg)


def _cli(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "shearjam.cli", "run", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


RUN_ARGS = ("--dim", "2", "--n", "256", "--phi", "0.84", "--rate", "1e-3", "--equil-strain",
            "1", "--strain", "40", "--checkpoint-every", "0.3", "--json")


def _wait_for_new_checkpoint(path, proc, since: float, timeout: float = 120.0) -> bool:
    """True once the checkpoint file is newer than ``since``; False if proc ended first."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            return False
        if path.exists() and path.stat().st_mtime > since:
            return True
        time.sleep(0.05)
    raise AssertionError("no checkpoint was written")


@pytest.mark.slow
def test_sigkill_and_resume_gives_the_uninterrupted_result(tmp_path):
    ref = _cli(*RUN_ARGS)
    ref_out, err = ref.communicate(timeout=600)
    assert ref.returncode == 0, err
    reference = json.loads(ref_out)

    out = tmp_path / "run"
    ckpt = out / "checkpoint" / checkpoint.FILENAME
    rng = np.random.default_rng(0)
    proc = _cli(*RUN_ARGS, "--out", str(out))
    kills = 0
    while kills < 3:
        # kill at a random moment after the run has made progress past a new checkpoint
        if not _wait_for_new_checkpoint(ckpt, proc, ckpt.stat().st_mtime if ckpt.exists() else 0):
            break
        time.sleep(float(rng.uniform(0.0, 0.4)))
        proc.kill()
        proc.communicate()
        kills += 1
        proc = _cli("--resume", str(out), "--json")
    stdout, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    assert kills == 3
    resumed = json.loads(stdout)
    for key in OBSERVABLES:
        assert resumed[key] == reference[key], key
    assert reference["resumed_from_step"] == 0 < resumed["resumed_from_step"] < resumed["steps"]
    assert json.loads((out / "summary.json").read_text())["S"] == reference["S"]


@pytest.mark.slow
def test_sigterm_writes_checkpoint_and_exits_3(tmp_path):
    out = tmp_path / "run"
    proc = _cli(*RUN_ARGS, "--out", str(out))
    assert _wait_for_new_checkpoint(out / "checkpoint" / checkpoint.FILENAME, proc, 0.0)
    os.kill(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 3, err
    assert "checkpoint written" in err and "--resume" in err
    assert (out / "checkpoint" / checkpoint.FILENAME).exists()


def test_checkpoints_at_chosen_strain(tmp_path, monkeypatch):
    # with checkpoint_strain the checkpoints fall exactly on multiples of that strain
    steps_seen = []
    real_write = checkpoint.write

    def spy(state, directory):
        steps_seen.append(state.step)
        return real_write(state, directory)

    monkeypatch.setattr(checkpoint, "write", spy)
    cfg = CFG.replace(strain=0.5, equil_strain=0.2)
    result = simulate(cfg, checkpoint_dir=tmp_path, checkpoint_interval=1e9,
                      checkpoint_strain=0.1).summary
    every = round(0.1 / (cfg.rate * cfg.dt))
    assert steps_seen[:-1] == list(range(every, result["steps"] + 1, every))
    assert steps_seen[-1] == result["steps"]  # the final state is checkpointed too
    with pytest.raises(ConfigError, match="checkpoint_strain"):
        simulate(cfg, checkpoint_dir=tmp_path, checkpoint_strain=-1.0)
