"""Engine speed: ns per particle-step and wall time per unit strain in the sheared steady state.

    python benchmarks/bench_engine.py [--n 4000] [--rate 1e-5] [--steps 4000] [--dims 2 3 4]

N particles near phi_J at the given rate, one thread. Compilation and the initial FIRE
relaxation are excluded; a short warm-up of shear precedes the timed steps; the best of
three timed blocks is reported (the machine may be shared).
"""

from __future__ import annotations

import argparse
import json
import platform
import time

from shearjam.config import RunConfig
from shearjam.engine import initial_state, run_state

NEAR_JAMMING = {2: 0.8428, 3: 0.6443, 4: 0.4615}


def measure(dim: int, n: int, rate: float, steps: int) -> dict:
    cfg = RunConfig(dim=dim, n=n, phi=NEAR_JAMMING[dim], rate=rate, equil_strain=0.0,
                    strain=rate * cfg_dt() * 10 * steps)
    t0 = time.perf_counter()
    state = initial_state(cfg)
    setup = time.perf_counter() - t0
    run_state(state, stop_after_steps=max(200, steps // 10))  # warm-up (and compilation)
    best = float("inf")
    for _ in range(3):
        w0, s0 = state.wall_s, state.step
        run_state(state, stop_after_steps=steps)
        best = min(best, (state.wall_s - w0) / (state.step - s0))
    ns = 1e9 * best / n
    return {"dim": dim, "n": n, "phi": cfg.phi, "rate": rate, "ns_per_particle_step": ns,
            "wall_s_per_unit_strain": best / (rate * cfg.dt),
            "neighbours_per_particle": float(state.count.mean()), "setup_s": setup}


def cfg_dt() -> float:
    return RunConfig().dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=4000)
    ap.add_argument("--rate", type=float, default=1e-5)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--dims", type=int, nargs="+", default=[2, 3, 4])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = [measure(d, args.n, args.rate, args.steps) for d in args.dims]
    if args.json:
        print(json.dumps({"machine": platform.processor() or platform.machine(), "rows": rows}))
        return
    print(f"{'D':>2} {'N':>6} {'phi':>7} {'ns/particle-step':>17} {'s per unit strain':>18} "
          f"{'neigh/particle':>15}")
    for r in rows:
        print(f"{r['dim']:>2} {r['n']:>6} {r['phi']:>7} {r['ns_per_particle_step']:>17.1f} "
              f"{r['wall_s_per_unit_strain']:>18.0f} {r['neighbours_per_particle']:>15.2f}")


if __name__ == "__main__":
    main()
