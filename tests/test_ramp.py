"""Continued runs (``engine.continue_state``) and rate ramps (``shearjam.ramp``, ``shearjam ramp``).

A continuation carries the Lees-Edwards offset as ``strain0``; the checks are that a run
continued at its own rate takes the steps of the uninterrupted run, that the offset
arithmetic is the strain's, and that a ramp finishes, resumes and compares its branches.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shearjam.cli import main
from shearjam.config import RunConfig
from shearjam.errors import ConfigError, RunDirError
from shearjam.md import checkpoint
from shearjam.md import integrator as itg
from shearjam.md.engine import check_continuable, continue_state, initial_state, run_state
from shearjam.ramp import (
    Ramp,
    flow_table,
    hysteresis,
    pooled_hysteresis,
    run_ramp,
    stage_dir,
    strain_trace,
)


def _minimum_image(a: np.ndarray, b: np.ndarray, box: float) -> np.ndarray:
    d = a - b
    return d - box * np.round(d / box)


@pytest.mark.parametrize("dim,law", [(2, "power_law"), (3, "power_law"), (2, "frictional")])
def test_continued_run_takes_the_steps_of_the_uninterrupted_one(dim, law):
    cfg = RunConfig(dim=dim, n=128, phi=0.85 if dim == 2 else 0.66, rate=2e-3,
                    equil_strain=0.5, strain=0.5, contact_law=law, mu=0.5)
    whole = initial_state(cfg)
    run_state(whole, stop_after_steps=2400)
    first = initial_state(cfg)
    run_state(first, stop_after_steps=1200)
    second = continue_state(first, cfg)
    # the shear went on from where it was: a Lees-Edwards offset of 0.12 L, not 0
    assert second.strain0 == pytest.approx(2e-3 * 0.05 * 1200)
    assert second.offset() == pytest.approx(first.offset(), abs=1e-12 * cfg.box_length)
    run_state(second, stop_after_steps=1200)
    assert second.step == 1200
    assert second.offset() == pytest.approx(whole.offset(), abs=1e-12 * cfg.box_length)
    dx = _minimum_image(whole.wrapped_positions(), second.wrapped_positions(), whole.box)
    assert np.abs(dx).max() < 1e-10
    np.testing.assert_allclose(second.u, whole.u, atol=1e-10 * np.abs(whole.u).max())
    if law == "frictional":
        assert np.abs(whole.history).max() > 1e-4  # springs were carried, not restarted
        np.testing.assert_allclose(second.omega, whole.omega, atol=1e-10)


@settings(max_examples=200, deadline=None)
@given(step=st.integers(0, 10**9), strain0=st.floats(0.0, 1.0, exclude_max=True),
       rate=st.floats(1e-8, 1e-1), box=st.floats(5.0, 100.0))
def test_offset_is_the_strain_modulo_one_box(step, strain0, rate, box):
    dt = 0.05
    offset = itg.offset_at(step, dt, rate, box, strain0)
    strain = strain0 + rate * dt * step
    assert 0.0 <= offset <= box
    # the offset is the fractional part of the strain, times L (up to rounding at 0 == L)
    frac = (strain - math.floor(strain)) * box
    assert min(abs(offset - frac), box - abs(offset - frac)) <= 1e-9 * box * max(1.0, strain)
    # and a list built at build_step sees the offset counted on without the modulo
    build = step // 2
    ahead = itg.list_offset(step, build, dt, rate, box, strain0)
    moved = ahead - itg.offset_at(build, dt, rate, box, strain0)
    assert moved == pytest.approx(rate * dt * box * (step - build), rel=1e-9, abs=1e-9)


def test_rate_jump_reaches_the_steady_state_of_the_new_rate():
    # Bagnold regime: after the jump from 4e-3 to 1e-3 the continued run forgets where it came
    # from and matches a run started from a fresh packing at 1e-3 (T scales as rate^2: the
    # start value is 16 times off)
    base = dict(dim=2, n=256, phi=0.78, equil_strain=0.5, strain=3.0, seed=3)
    fast = initial_state(RunConfig(rate=4e-3, **base))
    run_state(fast)
    slow = RunConfig(rate=1e-3, **base)
    jumped = continue_state(fast, slow)
    run_state(jumped)
    from shearjam.md.result import summarize

    a = summarize(jumped, 0.0).summary
    fresh = initial_state(slow)
    run_state(fresh)
    b = summarize(fresh, 0.0).summary
    for key in ("T", "S", "Z"):
        err = math.hypot(a[f"{key}_err"], b[f"{key}_err"])
        assert abs(a[key] - b[key]) < 5 * err + 0.02 * abs(b[key]), key
    assert abs(a["energy_balance"]) < 0.03


def test_continuation_refuses_another_system():
    cfg = RunConfig(dim=2, n=64, phi=0.80, rate=1e-3)
    check_continuable(cfg, cfg.replace(rate=1e-4, strain=3.0, equil_strain=0.1,
                                       sample_every=5))
    with pytest.raises(ConfigError, match=r"phi \(0.8 -> 0.81\)"):
        check_continuable(cfg, cfg.replace(phi=0.81))
    with pytest.raises(ConfigError, match="contact_law"):
        check_continuable(cfg, cfg.replace(contact_law="frictional"))
    with pytest.raises(ConfigError, match="n "):
        continue_state(initial_state(cfg), cfg.replace(n=65))


def test_ramp_validation_and_branches():
    base = RunConfig(dim=2, n=64, phi=0.80)
    with pytest.raises(ConfigError, match="at least one"):
        Ramp(base, ())
    with pytest.raises(ConfigError, match=r"rates\[1\] = -0.001"):
        Ramp(base, (1e-3, -1e-3))
    with pytest.raises(ConfigError, match=r"rates\[0\] must be a number"):
        Ramp(base, ("fast",))
    ramp = Ramp.there_and_back(base, (1e-2, 1e-3, 1e-4))
    assert ramp.rates == (1e-2, 1e-3, 1e-4, 1e-3, 1e-2)
    assert [ramp.branch(k) for k in range(5)] == ["start", "down", "down", "up", "up"]
    assert ramp.base.rate == 1e-2
    assert Ramp.from_dict(json.loads(json.dumps(ramp.to_dict()))) == ramp


def test_hysteresis_pairs_the_branches():
    table = pd.DataFrame({
        "stage": [0, 1, 2, 3], "branch": ["start", "down", "up", "up"],
        "rate": [1e-2, 1e-3, 1e-2, 1e-1],
        "S": [4.0, 1.0, 5.0, 9.0], "S_err": [0.3, 0.1, 0.4, 1.0]})
    loop = hysteresis(table)
    assert list(loop["rate"]) == [1e-2]  # 1e-3 and 1e-1 were visited once
    row = loop.iloc[0]
    assert (row["down"], row["up"], row["ratio"]) == (4.0, 5.0, 1.25)
    assert row["converged"]  # no errors_converged column: nothing says otherwise
    assert row["z"] == pytest.approx(1.0 / 0.5)
    flagged = table.assign(errors_converged=[True, True, False, True])
    assert not hysteresis(flagged).iloc[0]["converged"]
    # a ramp that sets out upwards: its first stage belongs to the up branch
    up_first = table.assign(branch=["start", "up", "down", "down"])
    assert hysteresis(up_first).iloc[0]["down"] == 5.0
    assert (row["down_stage"], row["up_stage"]) == (0, 2)
    assert tuple(hysteresis(up_first).iloc[0][["down_stage", "up_stage"]]) == (2, 0)



def test_pooled_hysteresis_takes_its_errors_from_the_seeds():
    def ramp(up_at_1e3: float) -> pd.DataFrame:
        return pd.DataFrame({"stage": [0, 1, 2], "branch": ["start", "down", "up"],
                             "rate": [1e-3, 1e-4, 1e-3], "S": [4.0, 1.0, up_at_1e3],
                             "S_err": [1e-9] * 3})
    pooled = pooled_hysteresis([ramp(5.0), ramp(6.0), ramp(7.0)])
    row = pooled.iloc[0]
    assert (row["rate"], row["ramps"], row["down"], row["up"]) == (1e-3, 3, 4.0, 6.0)
    # differences 1, 2, 3: mean 2, standard error 1/sqrt(3), whatever the blocking errors
    assert row["diff"] == 2.0 and row["diff_err"] == pytest.approx(1 / math.sqrt(3))
    assert row["z"] == pytest.approx(2 * math.sqrt(3))
    assert pooled_hysteresis([ramp(5.0)]).empty  # one ramp: no scatter to take errors from
    # seeds that agree by chance: the error falls back to what the blocking errors give
    lucky = [ramp(5.0).assign(S_err=0.3), ramp(5.0 + 1e-9).assign(S_err=0.3)]
    row = pooled_hysteresis(lucky).iloc[0]
    assert row["diff_err"] == pytest.approx(math.sqrt(4 * 0.3**2) / 2)
    assert row["blocking_err"] == row["diff_err"] and row["z"] == pytest.approx(1 / 0.3)

def test_ramp_runs_resumes_and_refuses_another(tmp_path):
    base = RunConfig(dim=2, n=100, phi=0.75, equil_strain=0.3, strain=1.0)
    ramp = Ramp.there_and_back(base, (1e-2, 3e-3))
    seen = []
    table = run_ramp(ramp, tmp_path, on_stage=lambda k, s: seen.append((k, s["rate"])))
    assert seen == [(0, 1e-2), (1, 3e-3), (2, 1e-2)]
    assert list(table["branch"]) == ["start", "down", "up"]
    assert list(table["rate"]) == [1e-2, 3e-3, 1e-2]
    assert (table["strain0"].iloc[1:] > 0).all()
    assert table["version"].notna().all() and table["config"].str.contains('"phi": 0.75').all()
    on_disk = pd.read_csv(tmp_path / "flowcurve.csv")
    np.testing.assert_array_equal(on_disk["S"], table["S"])
    # the strain trace: blocks in the order they ran, whose measured records average to
    # each stage's mean
    trace = strain_trace(tmp_path, block_strain=0.1)
    assert (np.diff(trace["strain"]) > 0).all() and list(trace["stage"].unique()) == [0, 1, 2]
    assert trace["strain"].iloc[-1] == pytest.approx(3 * 1.3, rel=1e-3)  # whole records
    for k, g in trace[~trace["transient"]].groupby("stage"):
        mean = np.average(g["S"], weights=g["records"])
        assert mean == pytest.approx(table["S"].iloc[k], rel=1e-9)
        assert g["stage_strain"].min() > 0.3 - 1e-9
    assert ((trace["stage_strain"] <= 0.3 + 1e-9) == trace["transient"]).all()
    with pytest.raises(ConfigError, match="block_strain"):
        strain_trace(tmp_path, block_strain=0.0)
    # Bagnold below jamming: the same S on both branches, S ~ rate^2 between the rates
    loop = hysteresis(table)
    assert abs(loop.iloc[0]["z"]) < 5
    assert 4.0 < table["S"].iloc[0] / table["S"].iloc[1] < 20.0
    # nothing to do the second time
    again = []
    run_ramp(ramp, tmp_path, on_stage=lambda k, s: again.append(k))
    assert again == []
    # a stage lost after its end state was saved is redone from that state, identically
    s2 = json.loads((stage_dir(tmp_path, 2) / "summary.json").read_text())
    (stage_dir(tmp_path, 2) / "summary.json").unlink()
    run_ramp(ramp, tmp_path)
    assert json.loads((stage_dir(tmp_path, 2) / "summary.json").read_text())["S"] == s2["S"]
    # a stage lost entirely is run again from the end state of the one before, identically
    for path in stage_dir(tmp_path, 2).iterdir():
        path.unlink()
    run_ramp(ramp, tmp_path)
    assert flow_table(tmp_path)["S"].iloc[2] == s2["S"]
    with pytest.raises(RunDirError, match="another ramp"):
        run_ramp(Ramp(base, (1e-2,)), tmp_path)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(RunDirError, match="non-empty"):
        run_ramp(ramp, tmp_path / "other")


def test_ramp_resumes_a_stage_from_its_checkpoint(tmp_path):
    base = RunConfig(dim=2, n=100, phi=0.75, equil_strain=0.3, strain=1.0)
    ramp = Ramp(base, (1e-2, 3e-3))
    reference = run_ramp(ramp, tmp_path / "whole")
    # stage 1 stopped half-way: its checkpoint holds the state at that point
    first = checkpoint.load(stage_dir(tmp_path / "whole", 0), ramp.stage_config(0))
    cut = tmp_path / "cut"
    run_ramp(Ramp(base, (1e-2,)), cut)  # a ramp of stage 0 only, then widened by hand:
    marker = json.loads((cut / "ramp.json").read_text())
    marker["ramp"] = ramp.to_dict()
    (cut / "ramp.json").write_text(json.dumps(marker))
    half = continue_state(first, ramp.stage_config(1))
    run_state(half, stop_after_steps=half.schedule.total_steps // 2)
    checkpoint.write(half, stage_dir(cut, 1))
    resumed = run_ramp(ramp, cut)
    assert resumed["S"].iloc[1] == reference["S"].iloc[1]
    assert resumed["T"].iloc[1] == reference["T"].iloc[1]


def test_ramp_from_the_end_state_of_another(tmp_path, capsys):
    """A ramp started from a stage of another one continues exactly as that ramp's next
    stage did: both load the same saved end state."""
    base = RunConfig(dim=2, n=100, phi=0.75, equil_strain=0.3, strain=1.0)
    first = run_ramp(Ramp(base, (1e-2, 3e-3)), tmp_path / "first")
    held = Ramp.from_origin(stage_dir(tmp_path / "first", 0), (3e-3, 1e-3))
    assert held.base == base.replace(rate=3e-3) and held.origin is not None
    table = run_ramp(held, tmp_path / "held")
    assert table["S"].iloc[0] == first["S"].iloc[1]
    assert table["T"].iloc[0] == first["T"].iloc[1]
    marker = json.loads((tmp_path / "held" / "ramp.json").read_text())
    assert marker["ramp"]["origin"] == str((tmp_path / "first" / "stage-00").resolve())
    # the same from the command line, with a longer stage; run again, nothing to do
    args = ["ramp", "--from", str(stage_dir(tmp_path / "first", 0)), "--rates", "3e-3",
            "--strain", "1.5", "--out", str(tmp_path / "cli")]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "stage 1/1 (start) rate 0.003" in text and "stationarity: S of the second" in text
    assert json.loads(flow_table(tmp_path / "cli")["config"].iloc[0])["strain"] == 1.5
    assert main(args) == 0
    assert "stage 1/1" not in capsys.readouterr().out
    # refused before any work: the origin's own configuration cannot be changed ...
    assert main([*args[:-1], str(tmp_path / "x"), "--phi", "0.8", "--seed", "3"]) == 2
    err = capsys.readouterr().err
    assert "--phi, --seed cannot be given" in err and not (tmp_path / "x").exists()
    with pytest.raises(ConfigError, match="phi"):
        run_ramp(Ramp(base.replace(phi=0.8), (1e-2,), str(stage_dir(tmp_path / "first", 0))),
                 tmp_path / "y")
    # ... and the origin must hold the end state of a finished run
    with pytest.raises(RunDirError, match="no checkpoint.npz"):
        run_ramp(Ramp(base, (1e-2,), str(tmp_path)), tmp_path / "y")
    state = initial_state(base.replace(rate=1e-2))
    run_state(state, stop_after_steps=50)
    checkpoint.write(state, tmp_path / "half")
    with pytest.raises(RunDirError, match="not its end state"):
        run_ramp(Ramp(base, (1e-2,), str(tmp_path / "half")), tmp_path / "y")
    assert not (tmp_path / "y").exists()


def test_ramp_cli(tmp_path, capsys):
    out = tmp_path / "r"
    rc = main(["ramp", "--n", "100", "--phi", "0.75", "--rates", "1e-2,3e-3", "--and-back",
               "--equil-strain", "0.3", "--strain", "1", "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "stage 3/3 (up)" in text and "hysteresis at rate 0.01" in text
    assert (out / "flowcurve.png").is_file() and (out / "flowcurve.pdf").is_file()
    assert (out / "straintrace.png").is_file() and (out / "straintrace.pdf").is_file()
    assert pd.read_csv(out / "straintrace.csv")["stage"].max() == 2
    # the cost and status of every stage, nothing run
    args = ["ramp", "--n", "100", "--phi", "0.75", "--rates", "1e-2,3e-3,1e-3", "--and-back",
            "--equil-strain", "0.3", "--strain", "1", "--dry-run", "--json"]
    assert main([*args, "--out", str(tmp_path / "new")]) == 0
    stages = json.loads(capsys.readouterr().out)
    assert [s["status"] for s in stages] == ["todo"] * 5
    assert stages[2]["steps"] > 9 * stages[0]["steps"]  # 1.3 strains at a tenth of the rate
    assert stages[2]["core_h"] == pytest.approx(100 * stages[2]["steps"] * 15e-9 / 3600)
    assert not (tmp_path / "new").exists()
    assert main([*args[:6], "1e-2,3e-3", *args[7:], "--out", str(out)]) == 0
    assert [s["status"] for s in json.loads(capsys.readouterr().out)] == ["done"] * 3
    assert main([*args, "--out", str(out)]) == 2  # another ramp
    # one ramp per seed, and the test pooled over them
    seeds = ["ramp", "--n", "100", "--phi", "0.75", "--rates", "1e-2,3e-3", "--and-back",
             "--equil-strain", "0.3", "--strain", "1", "--out", str(tmp_path / "s")]
    assert main([*seeds, "--seeds", "4,5", "--dry-run", "--json"]) == 0
    assert [s["seed"] for s in json.loads(capsys.readouterr().out)] == [4] * 3 + [5] * 3
    assert main([*seeds, "--seeds", "4,5"]) == 0
    text = capsys.readouterr().out
    assert "seed 5 stage 3/3 (up)" in text and "pooled over 2 seeds at rate 0.01" in text
    for seed in (4, 5):
        table = flow_table(tmp_path / "s" / f"seed-{seed}")
        assert json.loads(table["config"].iloc[0])["seed"] == seed
        assert (tmp_path / "s" / f"seed-{seed}" / "flowcurve.png").is_file()
    assert main([*seeds, "--seeds", "4,5", "--seed", "1"]) == 2
    assert "not both" in capsys.readouterr().err
    rc = main(["ramp", "--rates", "1e-3,0", "--out", str(tmp_path / "bad")])
    assert rc == 2
    assert "rates[1]" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()  # refused before anything was written


@pytest.mark.parametrize("how", ["SIGTERM", "SIGKILL"])
def test_killed_ramp_continues_to_the_same_numbers(tmp_path, how):
    """A ramp stopped in its second stage (SIGTERM: a checkpoint at once; SIGKILL: the last
    one, every 0.2 s here) finishes, run again, with the numbers of an uninterrupted ramp."""
    import signal
    import subprocess
    import sys
    import time

    # stage 1 takes 800 000 steps of 200 disks, about 2.5 s
    args = ["ramp", "--n", "200", "--phi", "0.80", "--rates", "1e-2,3e-5", "--equil-strain",
            "0.2", "--strain", "1", "--checkpoint-every", "0.2"]
    # The subprocess loads the kernels from the cache that the suite's workers fill: so it
    # also checks that a cached caller of the parallel kernels runs in a fresh process
    # (it segfaulted before kernels.compiled started the threading layer).
    env = {**__import__("os").environ, "NUMBA_NUM_THREADS": "1"}
    reference = tmp_path / "whole"
    assert main([*args, "--out", str(reference)]) == 0
    out = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, "-m", "shearjam.cli", *args, "--out", str(out)],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    t0 = time.monotonic()
    while not (stage_dir(out, 1) / "checkpoint.npz").exists() and proc.poll() is None \
            and time.monotonic() - t0 < 120:
        time.sleep(0.01)
    assert proc.poll() is None, proc.stderr.read()
    proc.send_signal(getattr(signal, how))
    _, err = proc.communicate(timeout=60)
    if how == "SIGTERM":
        assert proc.returncode == 3, err
        assert "checkpoint written to" in err and "the same command again" in err
        assert "Traceback" not in err
    assert not (stage_dir(out, 1) / "summary.json").exists()
    assert main([*args, "--out", str(out)]) == 0
    done, whole = flow_table(out), flow_table(reference)
    for key in ("S", "T", "Z", "steps"):
        np.testing.assert_array_equal(done[key], whole[key], err_msg=key)
