"""A hostile pass over run, sweep and ramp: kills and signals at random moments, then the rerun.

Each attempt starts a command in a fresh directory, sends it SIGKILL (or SIGTERM, SIGINT) after a
random delay drawn over the whole life of an uninterrupted run (start-up, compilation, stepping,
checkpoints, the final writes), then runs the command's resume until it exits 0. An attempt is
clean when

- the interrupted command exited as documented (SIGKILL: killed; SIGTERM/SIGINT: 0 when it had
  finished, 3 with the run kept, or 130), and no output held a traceback;
- the resumed results equal the uninterrupted reference bit for bit: a run's summary (without
  its timings), every dataset of timeseries.h5, the arrays of final_state.npz and every frame of
  trajectory.gsd; each point of a sweep, stored exactly once, and `store verify` clean; a
  ramp's flowcurve.csv and each stage's summary.

A third category feeds numerically or syntactically hostile input to every command and counts the
clean refusals (exit 2, one line naming the problem, no traceback).

    python benchmarks/hostile_pass.py                 # every category, 8 attempts each
    python benchmarks/hostile_pass.py --attempts 20 --only run-kill,sweep-kill --json out.json

Prints one line per attempt and a table of attempts and clean results per category.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
import pandas as pd

ENV = {**os.environ, "NUMBA_NUM_THREADS": "1"}
#: summary fields that describe the process, not the physics
TIMINGS = {"wall_s", "resumed_from_step", "stepping_wall_s", "ns_per_particle_step", "engine",
           "threads", "threads_history", "run_info",
           # digests of files whose attributes carry the timings (their data are compared)
           "files_sha256", "summary_sha256",
           # the build that wrote the file (a commit during the pass changes it)
           "version"}

#: the runs attacked: frictionless with a trajectory, frictional 2D and 3D, overdamped
RUNS = {
    "frictionless-2d-traj": ["--n", "1024", "--phi", "0.84", "--rate", "1e-3",
                             "--equil-strain", "0.3", "--strain", "6",
                             "--trajectory-every", "2000"],
    "frictional-2d": ["--contact-law", "frictional", "--mu", "1", "--n", "512", "--phi", "0.82",
                      "--rate", "1e-3", "--equil-strain", "0.2", "--strain", "5"],
    "frictional-3d": ["--dim", "3", "--contact-law", "frictional", "--mu", "1", "--n", "512",
                      "--phi", "0.62", "--rate", "1e-3", "--equil-strain", "0.1",
                      "--strain", "2.5"],
    "overdamped-2d": ["--dynamics", "overdamped", "--eta", "0", "--n", "1024", "--phi", "0.84",
                      "--rate", "1e-3", "--equil-strain", "0.3", "--strain", "4"],
}
CHECKPOINTS = ["--checkpoint-strain", "0.25", "--threads", "1"]

CAMPAIGN = """name = "hostile"
[grid]
dims = [2]
phi = [0.82, 0.84, 0.86]
rates = [3e-2, 1e-2]
[n]
default = 128
[strain]
equil = 0.2
measure = 1.0
"""

RAMP = ["--rates", "3e-2,1e-2", "--and-back", "--n", "64", "--phi", "0.84",
        "--equil-strain", "0.2", "--strain", "0.4", "--seed", "2", "--threads", "1"]

#: hostile input: (command line, a word the one error line must hold)
BAD_INPUT = [
    (["run", "--phi", "7"], "phi"),
    (["run", "--phi", "nan"], "phi"),
    (["run", "--rate", "-1e-3"], "rate"),
    (["run", "--rate", "1e3"], "rate"),
    (["run", "--n", "1"], "n"),
    (["run", "--dt", "10"], "dt"),
    (["run", "--delta", "0"], "delta"),
    (["run", "--dim", "5"], "dim"),
    (["run", "--diameters", "1,-1", "--fractions", "0.5,0.5"], "diameters"),
    (["run", "--contact-law", "frictional", "--dim", "4"], "frictional"),
    (["run", "--contact-law", "frictional", "--mu", "-1"], "mu"),
    (["run", "--strain", "inf"], "strain"),
    (["run", "--out", ""], "--out"),
    (["run", "--resume", "/nonexistent/run"], "/nonexistent/run"),
    (["ramp", "--rates", "1e-2,abc", "--out", "R"], "--rates"),
    (["ramp", "--rates", "", "--out", "R"], "--rates"),
    (["exponents", "--delta", "1e308"], "delta"),
    (["exponents", "--delta", "-1"], "delta"),
    (["snapshot", "/nonexistent.gsd"], "/nonexistent.gsd"),
    (["sweep", "/nonexistent.toml"], "/nonexistent.toml"),
    (["analyze", "/nonexistent.csv"], "/nonexistent.csv"),
    (["store", "verify", "/nonexistent.store"], "/nonexistent.store"),
]


def shearjam(args: list[str], cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "shearjam.cli", *args], cwd=cwd, env=ENV,
                          capture_output=True, text=True, timeout=timeout)


def start(args: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "shearjam.cli", *args], cwd=cwd, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def interrupt(args: list[str], cwd: Path, delay: float, sig: int) -> tuple[int, str]:
    """Start ``args``, send ``sig`` after ``delay`` s; the exit status and stderr."""
    proc = start(args, cwd)
    try:
        proc.wait(timeout=delay)
    except subprocess.TimeoutExpired:
        proc.send_signal(sig)
    _, err = proc.communicate(timeout=600)
    return proc.returncode, err


# -- comparisons --------------------------------------------------------------------------------
def physics_summary(path: Path) -> dict:
    return {k: v for k, v in json.loads(path.read_text()).items() if k not in TIMINGS}


def h5_datasets(path: Path) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()])
                     if isinstance(obj, h5py.Dataset) else None)
    return out


def gsd_frames(path: Path) -> list[dict[str, np.ndarray]]:
    import gsd.hoomd

    with gsd.hoomd.open(str(path), "r") as traj:
        return [{"position": np.array(f.particles.position), "box": np.array(f.configuration.box),
                 "velocity": np.array(f.particles.velocity), "step": f.configuration.step}
                for f in traj]


def same_array(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal bit for bit, NaN where NaN (a column that is not measured)."""
    a, b = np.asarray(a), np.asarray(b)
    return np.array_equal(a, b, equal_nan=a.dtype.kind in "fc" and b.dtype.kind in "fc")


def same_arrays(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(same_array(a[k], b[k]) for k in a)


def differences_of_run(ref: Path, got: Path) -> list[str]:
    """What differs between two run directories (empty: bit-identical physics)."""
    diffs = []
    if physics_summary(ref / "summary.json") != physics_summary(got / "summary.json"):
        diffs.append("summary.json")
    if not same_arrays(h5_datasets(ref / "timeseries.h5"), h5_datasets(got / "timeseries.h5")):
        diffs.append("timeseries.h5")
    with np.load(ref / "final_state.npz") as a, np.load(got / "final_state.npz") as b:
        if not same_arrays(*({k: v for k, v in f.items() if k not in TIMINGS} for f in (a, b))):
            diffs.append("final_state.npz")
    if (ref / "trajectory.gsd").exists():
        fa, fb = gsd_frames(ref / "trajectory.gsd"), gsd_frames(got / "trajectory.gsd")
        if len(fa) != len(fb) or not all(same_arrays(x, y) for x, y in zip(fa, fb, strict=True)):
            diffs.append(f"trajectory.gsd ({len(fb)} frames, reference {len(fa)})")
    return diffs


# -- categories ---------------------------------------------------------------------------------
@dataclass
class Tally:
    attempts: int = 0
    clean: int = 0
    failures: list[str] = field(default_factory=list)

    def add(self, ok: bool, what: str) -> None:
        self.attempts += 1
        self.clean += ok
        if not ok:
            self.failures.append(what)
        print(f"  {'clean' if ok else 'FAILED'}: {what}", flush=True)


def resume_until_done(args: list[str], cwd: Path, limit: int = 5) -> tuple[bool, str]:
    for _ in range(limit):
        done = shearjam(args, cwd)
        if "Traceback" in done.stderr:
            return False, done.stderr
        if done.returncode == 0:
            return True, ""
    return False, done.stderr


def warm_life(args: list[str], cwd: Path) -> float:
    """Wall time of a command once its kernels are in numba's cache (the kills are spread
    over it; a cold start would put most of them into a compilation that happens once)."""
    t0 = time.monotonic()
    done = shearjam([*args, "--force"] if args[0] == "run" else args, cwd)
    assert done.returncode == 0, done.stderr
    return time.monotonic() - t0


def attack_runs(tally: Tally, work: Path, attempts: int, rng: random.Random,
                signals: tuple[int, ...]) -> None:
    for name, opts in RUNS.items():
        ref = work / f"ref-{name}"
        done = shearjam(["run", *opts, *CHECKPOINTS, "--out", str(ref)], work)
        assert done.returncode == 0, done.stderr
        life = warm_life(["run", *opts, *CHECKPOINTS, "--out", str(work / "warm")], work)
        for i in range(attempts):
            sig = signals[i % len(signals)]
            out = work / f"{name}-{sig}-{i}"
            delay = rng.uniform(0.0, 1.1 * life)
            rc, err = interrupt(["run", *opts, *CHECKPOINTS, "--out", str(out)], work, delay, sig)
            what = f"{name} {signal.Signals(sig).name} at {delay:.1f} s of {life:.1f} s: exit {rc}"
            allowed = {-signal.SIGKILL, 0} if sig == signal.SIGKILL else {0, 3, 130}
            ok = rc in allowed and "Traceback" not in err
            if rc == -sig and sig != signal.SIGKILL and not out.exists():
                # the signal came during Python's own start-up, before shearjam's handlers
                # exist: the process ends by the signal (a shell says 128 + sig), nothing was
                # written (SIGINT: Python prints its KeyboardInterrupt traceback)
                ok = True
                what += " (during Python's start-up: ended by the signal, nothing written)"
            if ok and rc != 0:
                if not (out / "run.json").exists():    # killed before the directory existed
                    resumed, err = resume_until_done(
                        ["run", *opts, *CHECKPOINTS, "--out", str(out)], work)
                else:
                    resumed, err = resume_until_done(["run", "--resume", str(out)], work)
                ok = resumed
                what += ", resumed" if resumed else f", resume failed: {err.strip()[-300:]}"
            if ok:
                diffs = differences_of_run(ref, out)
                ok = not diffs
                what += ", identical" if ok else f", differs: {', '.join(diffs)}"
            tally.add(ok, what)
            shutil.rmtree(out, ignore_errors=True)


def store_differences(ref: Path, got: Path) -> list[str]:
    """Points missing, extra or different (their physics) between two stores."""
    ids = {p.name for p in (ref / "points").iterdir()}
    found = {p.name for p in (got / "points").iterdir()}
    diffs = [f"missing {sorted(ids - found)}"] if ids - found else []
    diffs += [f"extra {sorted(found - ids)}"] if found - ids else []
    for pid in sorted(ids & found):
        point = differences_of_run(ref / "points" / pid, got / "points" / pid)
        diffs += [f"{pid}: {', '.join(point)}"] if point else []
    return diffs


def attack_sweeps(tally: Tally, work: Path, attempts: int, rng: random.Random) -> None:
    camp = work / "hostile.toml"
    camp.write_text(CAMPAIGN)
    ref = work / "ref.store"
    done = shearjam(["sweep", str(camp), "--store", str(ref), "--workers", "2"], work)
    assert done.returncode == 0, done.stderr
    life = warm_life(["sweep", str(camp), "--store", str(work / "warm.store"), "--workers", "2"],
                     work)
    for i in range(attempts):
        store = work / f"s{i}.store"
        args = ["sweep", str(camp), "--store", str(store), "--workers", "2"]
        delay = rng.uniform(0.0, 1.1 * life)
        rc, err = interrupt(args, work, delay, signal.SIGKILL)
        what = f"sweep SIGKILL at {delay:.1f} s of {life:.1f} s: exit {rc}"
        time.sleep(1.0)  # orphaned workers checkpoint and leave
        resumed, err2 = resume_until_done(args, work)
        ok = resumed and "Traceback" not in err
        if ok:
            diffs = store_differences(ref, store)
            verify = shearjam(["store", "verify", str(store)], work)
            ok = not diffs and verify.returncode == 0
            what += (", every point stored once, identical, verify clean" if ok
                     else f", {'; '.join(diffs)}; verify exit {verify.returncode}")
        else:
            what += f", rerun failed: {err2.strip()[-300:]}"
        tally.add(ok, what)
        shutil.rmtree(store, ignore_errors=True)


def ramp_results(out: Path) -> tuple[pd.DataFrame, list[dict]]:
    table = pd.read_csv(out / "flowcurve.csv")
    table = table[[c for c in table.columns if c not in TIMINGS]]
    stages = [physics_summary(p) for p in sorted(out.glob("stage-*/summary.json"))]
    return table, stages


def attack_ramps(tally: Tally, work: Path, attempts: int, rng: random.Random) -> None:
    ref = work / "ref-ramp"
    done = shearjam(["ramp", *RAMP, "--out", str(ref)], work)
    assert done.returncode == 0, done.stderr
    life = warm_life(["ramp", *RAMP, "--out", str(work / "warm")], work)
    table, stages = ramp_results(ref)
    for i in range(attempts):
        out = work / f"ramp{i}"
        args = ["ramp", *RAMP, "--out", str(out)]
        delay = rng.uniform(0.0, 1.1 * life)
        rc, err = interrupt(args, work, delay, signal.SIGKILL)
        what = f"ramp SIGKILL at {delay:.1f} s of {life:.1f} s: exit {rc}"
        resumed, err2 = resume_until_done(args, work)
        ok = resumed and "Traceback" not in err
        if ok:
            got_table, got_stages = ramp_results(out)
            ok = got_table.equals(table) and got_stages == stages
            what += ", flowcurve.csv and stages identical" if ok else ", results differ"
        else:
            what += f", rerun failed: {err2.strip()[-300:]}"
        tally.add(ok, what)
        shutil.rmtree(out, ignore_errors=True)


def attack_inputs(tally: Tally, work: Path) -> None:
    for args, word in BAD_INPUT:
        done = shearjam(args, work, timeout=120)
        lines = [line for line in done.stderr.splitlines() if "error:" in line]
        ok = (done.returncode == 2 and "Traceback" not in done.stderr and len(lines) == 1
              and word in lines[0] and "warning" not in done.stderr)
        tally.add(ok, f"{' '.join(args)}: exit {done.returncode}, "
                      f"{lines[0] if lines else done.stderr.strip()[-200:]!r}")


CATEGORIES: dict[str, Callable[..., None]] = {
    "run-kill": lambda t, w, a, r: attack_runs(t, w, a, r, (signal.SIGKILL,)),
    "run-signal": lambda t, w, a, r: attack_runs(t, w, a, r, (signal.SIGTERM, signal.SIGINT)),
    "sweep-kill": attack_sweeps,
    "ramp-kill": attack_ramps,
    "bad-input": lambda t, w, a, r: attack_inputs(t, w),
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--attempts", type=int, default=8,
                        help="attempts per run configuration, sweep and ramp (default 8)")
    parser.add_argument("--only", default=",".join(CATEGORIES),
                        help=f"comma-separated categories (default all: {','.join(CATEGORIES)})")
    parser.add_argument("--seed", type=int, default=1, help="seed of the random delays")
    parser.add_argument("--json", type=Path, default=None, help="write the tallies here")
    args = parser.parse_args()
    chosen = args.only.split(",")
    unknown = set(chosen) - set(CATEGORIES)
    if unknown:
        parser.error(f"--only: unknown categories {sorted(unknown)}; "
                     f"choose from {','.join(CATEGORIES)}")
    rng = random.Random(args.seed)
    tallies: dict[str, Tally] = {}
    with tempfile.TemporaryDirectory(prefix="shearjam-hostile-") as tmp:
        for name in chosen:
            print(f"{name}:", flush=True)
            work = Path(tmp) / name
            work.mkdir()
            tallies[name] = Tally()
            CATEGORIES[name](tallies[name], work, args.attempts, rng)
    print(f"\n{'category':12s} {'attempts':>8s} {'clean':>6s}")
    for name, t in tallies.items():
        print(f"{name:12s} {t.attempts:8d} {t.clean:6d}")
    if args.json:
        args.json.write_text(json.dumps({k: vars(v) for k, v in tallies.items()}, indent=1))
    return 0 if all(t.clean == t.attempts for t in tallies.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
