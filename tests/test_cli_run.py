"""The ``shearjam run`` command line: JSON fields, files and errors."""

from __future__ import annotations

import json
import subprocess
import sys

import h5py
import pytest

FIELDS = ("dim", "n", "phi", "rate", "delta", "dt", "seed", "T", "T_err", "S", "S_err", "P",
          "P_err", "Z", "Z_err", "omega", "omega_err", "energy_balance", "steps", "wall_s",
          "resumed_from_step", "stepping_wall_s", "ns_per_particle_step", "version")


def shearjam(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "shearjam.cli", *args], capture_output=True,
                          text=True, timeout=300)


def test_json_has_every_field(tmp_path):
    out = tmp_path / "point"
    p = shearjam("run", "--dim", "2", "--n", "128", "--phi", "0.8", "--rate", "1e-2",
                 "--equil-strain", "0.5", "--strain", "1", "--json", "--out", str(out))
    assert p.returncode == 0, p.stderr
    data = json.loads(p.stdout)  # exactly one JSON object on stdout
    for key in FIELDS:
        assert key in data, key
    assert data["dim"] == 2 and data["n"] == 128 and data["rate"] == 1e-2
    assert data["config"]["phi"] == 0.8
    saved = json.loads((out / "summary.json").read_text())
    assert saved["T"] == data["T"]
    with h5py.File(out / "timeseries.h5") as h5:
        assert json.loads(h5.attrs["config"])["n"] == 128
        assert h5["pressure_tensor"].shape[1:] == (2, 2)
        assert len(h5["S"]) == len(h5["T"]) > 10
    assert (out / "final_state.gsd").exists() and (out / "final_state.npz").exists()


@pytest.mark.parametrize("args, words", [
    (["--dim", "7"], "dim = 7"), (["--phi", "1.2"], "phi"), (["--rate", "-1"], "rate"),
    (["--n", "1001"], "multiple of 4"), (["--dt", "1.0"], "dt"), (["--rate", "0"], "rate"),
])
def test_bad_input_exits_nonzero_with_message(args, words):
    p = shearjam("run", *args, "--json")
    assert p.returncode != 0
    assert words in p.stderr
    assert p.stdout == ""
    assert "Traceback" not in p.stderr


def test_trajectory_frames(tmp_path):
    import gsd.hoomd

    out = tmp_path / "traj"
    p = shearjam("run", "--dim", "3", "--n", "128", "--phi", "0.6", "--rate", "1e-2",
                 "--equil-strain", "0.05", "--strain", "0.1", "--out", str(out),
                 "--trajectory-every", "50")
    assert p.returncode == 0, p.stderr
    with gsd.hoomd.open(str(out / "trajectory.gsd")) as traj:
        steps = [f.configuration.step for f in traj]
        assert traj[0].particles.N == 128 and traj[0].configuration.dimensions == 3
    assert steps == list(range(50, steps[-1] + 1, 50)) and len(steps) >= 5


def test_dry_run_prints_the_cost_and_runs_nothing(tmp_path):
    out = tmp_path / "never"
    p = shearjam("run", "--n", "1000", "--rate", "1e-5", "--dry-run", "--json")
    assert p.returncode == 0, p.stderr
    plan = json.loads(p.stdout)
    # strains 1 + 2 at rate 1e-5 and dt 0.05: 6e6 steps; 15 ns per particle-step in D = 2
    assert plan["steps"] == 6_000_000 and plan["equil_steps"] == 2_000_000
    assert plan["estimated_core_s"] == pytest.approx(1000 * 6e6 * 15e-9)
    p = shearjam("run", "--n", "1000", "--dry-run", "--out", str(out))
    assert p.returncode == 0 and "core-seconds" in p.stdout and "nothing was run" in p.stdout
    assert not out.exists()
    p = shearjam("run", "--phi", "7", "--dry-run")  # checked like a run
    assert p.returncode == 2 and "phi" in p.stderr
