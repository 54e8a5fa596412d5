"""Checks of the cuda backend that need a real GPU (run by benchmarks/device_check.sh).

    python benchmarks/cuda_device_check.py stats [--seeds 4] [--strain 8] [--json FILE]
    python benchmarks/cuda_device_check.py resume

stats: one 2D and one 3D point near phi_J (N = 1024, rate 1e-3): ``--seeds`` replicas on the
GPU (one batch per D) and the same replicas on the CPU backend. The trajectories part after a
few hundred steps (chaos), so the check is statistical: for T, S, P and Z the replica means
of the two backends must agree within 4 standard errors of their difference, and the energy
balance of every run must hold to 2 %.

resume: 2D N = 4000 on the GPU, frictionless and frictional, 2000 steps in one go against
1000 steps, a checkpoint written and read, and 1000 more: the two must end bit for bit the
same (positions, velocities, forces, records, bookkeeping, and with friction the spins,
torques and springs).
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import tempfile
import time

import numpy as np

from shearjam.config import EngineSettings, RunConfig

POINTS = {2: 0.843, 3: 0.645}
KEYS = ("T", "S", "P", "Z")


def stats(seeds: int, strain: float) -> dict:
    from shearjam.md.cuda.batch import Batch
    from shearjam.md.engine import initial_state, simulate
    from shearjam.md.result import summarize

    out: dict = {"ok": True, "points": []}
    for dim, phi in POINTS.items():
        cfgs = [RunConfig(dim=dim, n=1024, phi=phi, rate=1e-3, equil_strain=2.0,
                          strain=strain, seed=s) for s in range(seeds)]
        t0 = time.perf_counter()
        cpu = [simulate(c, EngineSettings(backend="cpu")).summary for c in cfgs]
        t_cpu = time.perf_counter() - t0
        t0 = time.perf_counter()
        states = [initial_state(c, EngineSettings(backend="cpu")) for c in cfgs]
        for st in states:
            st.settings = EngineSettings(backend="cuda")
            st.backend = None
        batch = Batch(states)
        status = batch.advance([st.schedule.total_steps - st.step for st in states])
        batch.sync()
        gpu = [summarize(st, 0.0).summary for st in states]
        t_gpu = time.perf_counter() - t0
        row = {"dim": dim, "phi": phi, "seeds": seeds, "status": status.tolist(),
               "cpu_s": t_cpu, "gpu_s": t_gpu, "steps": int(states[0].step)}
        for key in KEYS:
            a = np.array([s[key] for s in cpu])
            b = np.array([s[key] for s in gpu])
            err = np.sqrt(a.var(ddof=1) / seeds + b.var(ddof=1) / seeds)
            row[key] = {"cpu": a.mean(), "gpu": b.mean(), "err": err,
                        "z": abs(a.mean() - b.mean()) / err if err > 0 else float("inf")}
            out["ok"] &= bool(row[key]["z"] < 4.0)
        row["energy_balance"] = [s["energy_balance"] for s in cpu + gpu]
        out["ok"] &= bool(max(abs(v) for v in row["energy_balance"]) < 0.02)
        out["ok"] &= bool((status == 0).all())
        out["points"].append(row)
        print(json.dumps(row, default=float), flush=True)
    return out


def resume(n: int = 4000, steps: int = 2000) -> dict:
    from shearjam.md import checkpoint
    from shearjam.md.engine import initial_state, run_state

    out: dict = {"ok": True}
    for law, extra in (("power_law", {}), ("frictional", {"mu": 0.5})):
        cfg = RunConfig(dim=2, n=n, phi=0.843, rate=1e-3, equil_strain=0.0, strain=0.2,
                        contact_law=law, **extra)
        settings = EngineSettings(backend="cuda")
        whole = initial_state(cfg, settings)
        cut = copy.deepcopy(whole)
        run_state(whole, stop_after_steps=steps)
        run_state(cut, stop_after_steps=steps // 2)
        with tempfile.TemporaryDirectory() as tmp:
            cut.backend.sync(cut)
            checkpoint.write(cut, tmp)
            resumed = checkpoint.load(tmp, cfg, settings)
        run_state(resumed, stop_after_steps=steps - steps // 2)
        for st in (whole, resumed):
            st.backend.sync(st)
        same = {name: bool(np.array_equal(getattr(whole, name), getattr(resumed, name),
                                          equal_nan=True))
                for name in ("x", "u", "f", "acc", "records", "istate",
                             *(("omega", "torque", "history") if whole.frictional else ()))}
        out[law] = {"identical": same, "step": resumed.step}
        out["ok"] &= all(same.values())
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("check", choices=("stats", "resume"))
    p.add_argument("--seeds", type=int, default=4)
    p.add_argument("--strain", type=float, default=8.0)
    p.add_argument("--json", default=None)
    args = p.parse_args()
    result = stats(args.seeds, args.strain) if args.check == "stats" else resume()
    print(json.dumps(result, default=float), flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1, default=float)
    sys.exit(0 if result["ok"] else 1)


if __name__ == "__main__":
    main()
