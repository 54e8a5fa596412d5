"""Engine speed: ns per particle-step and wall time per unit strain in the sheared steady state.

    python benchmarks/bench_engine.py [--n 4000] [--rate 1e-5] [--steps 4000] [--dims 2 3 4]
                                      [--threads 1 2] [--pre-strain 0.02] [--skin 0.2]
                                      [--near-skin 0.01] [--mu MU] [--law LAW]

N particles near phi_J at the given rate, for each thread count (the speed-up is relative to
the first). Compilation and the initial FIRE relaxation are excluded. The packing is first
sheared by ``--pre-strain`` (the default 0.02 leaves the start-up transient, in which the
particles leave the energy minimum and the lists are rebuilt more often; from there to a
strain of 0.5 the speed stays within the machine's noise); the best of three timed blocks
is reported (the machine may be shared). With ``--mu`` the contact law is a frictional one
(``--law``: frictional, the default, or hertz_mindlin) with that friction coefficient
(D = 2, 3; one thread).
"""

from __future__ import annotations

import argparse
import copy
import json
import platform
import time

import numba

from shearjam.config import EngineSettings, RunConfig
from shearjam.md.cpu import ensure_scratch
from shearjam.md.engine import initial_state, run_state

NEAR_JAMMING = {2: 0.8428, 3: 0.6443, 4: 0.4615}


def measure(dim: int, n: int, rate: float, steps: int, threads: list[int],
            engine: EngineSettings, pre_strain: float, mu: float | None = None,
            law: str = "frictional") -> list[dict]:
    pre_steps = max(200, round(pre_strain / (rate * cfg_dt())))
    friction = {} if mu is None else {"contact_law": law, "mu": mu}
    if law == "hertz_mindlin":
        friction["delta"] = 1.5
    cfg = RunConfig(dim=dim, n=n, phi=NEAR_JAMMING[dim], rate=rate, equil_strain=0.0,
                    strain=rate * cfg_dt() * (pre_steps + 10 * steps), **friction)
    t0 = time.perf_counter()
    start = initial_state(cfg, engine)
    setup = time.perf_counter() - t0
    run_state(start, stop_after_steps=pre_steps)  # leave the FIRE minimum
    rows = []
    for k in threads:
        numba.set_num_threads(k)
        state = copy.deepcopy(start)
        ensure_scratch(state, k)
        rows.append(_time(state, cfg, steps, setup) | {"threads": k})
    numba.set_num_threads(threads[0])
    for row in rows:
        row["speedup"] = rows[0]["ns_per_particle_step"] / row["ns_per_particle_step"]
    return rows


def _time(state, cfg: RunConfig, steps: int, setup: float) -> dict:
    n, rate = cfg.n, cfg.rate
    run_state(state, stop_after_steps=200)  # warm-up (and compilation)
    best = float("inf")
    for _ in range(3):
        w0, s0 = state.wall_s, state.timed_steps
        run_state(state, stop_after_steps=steps)
        best = min(best, (state.wall_s - w0) / (state.timed_steps - s0))
    ns = 1e9 * best / n
    return {"dim": cfg.dim, "n": n, "phi": cfg.phi, "rate": rate, "ns_per_particle_step": ns,
            "wall_s_per_unit_strain": best / (rate * cfg.dt),
            "neighbours_per_particle": state.pairs()[0].size / n, "setup_s": setup}


def cfg_dt() -> float:
    return RunConfig().dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=4000)
    ap.add_argument("--rate", type=float, default=1e-5)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--dims", type=int, nargs="+", default=[2, 3, 4])
    ap.add_argument("--threads", type=int, nargs="+", default=[1])
    ap.add_argument("--pre-strain", type=float, default=0.02,
                    help="strain sheared before the timing starts")
    ap.add_argument("--skin", type=float, default=EngineSettings().skin,
                    help="Verlet-list skin")
    ap.add_argument("--near-skin", type=float, default=EngineSettings().near_skin,
                    help="skin of the short list the force loop reads")
    ap.add_argument("--mu", type=float, default=None,
                    help="frictional contacts with this friction coefficient (D = 2, 3)")
    ap.add_argument("--law", choices=("frictional", "hertz_mindlin"), default="frictional",
                    help="the frictional law of --mu (default frictional)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    engine = EngineSettings(skin=args.skin, near_skin=args.near_skin)
    rows = [r for d in args.dims
            for r in measure(d, args.n, args.rate, args.steps, args.threads, engine,
                             args.pre_strain, args.mu, args.law)]
    if args.json:
        print(json.dumps({"machine": platform.processor() or platform.machine(), "rows": rows}))
        return
    print(f"{'D':>2} {'N':>6} {'phi':>7} {'threads':>7} {'ns/particle-step':>17} "
          f"{'speed-up':>8} {'s per unit strain':>18} {'neigh/particle':>15}")
    for r in rows:
        print(f"{r['dim']:>2} {r['n']:>6} {r['phi']:>7} {r['threads']:>7} "
              f"{r['ns_per_particle_step']:>17.1f} {r['speedup']:>8.2f} "
              f"{r['wall_s_per_unit_strain']:>18.0f} {r['neighbours_per_particle']:>15.2f}")


if __name__ == "__main__":
    main()
