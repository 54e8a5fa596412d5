"""GPU speed: aggregate particle-steps per second of the cuda backend, and the CPU's beside it.

    python benchmarks/bench_cuda.py [--dims 2 3] [--n 4000] [--batches 1 16 64 256]
                                    [--big 256000] [--steps 300] [--rate 1e-4]
                                    [--cpu-threads 1 16] [--json FILE]

For each D: one packing of N particles near phi_J (FIRE on the CPU), copied into batches of
B systems with shear rates spread by 1 % between the copies (the aggregate speed does not
depend on what the systems are); each batch is sheared ``--pre-steps`` steps (compilation,
leaving the FIRE minimum), then timed over ``--steps`` steps: B N steps / wall time. Then one
2D system of ``--big`` particles. The CPU backend runs the same N-particle state with each
of ``--cpu-threads`` in the same process for the ratio. Finally the 2D part of
examples/paper.toml is estimated: its particle-steps over the best 2D batch speed.

Needs a GPU (``NUMBA_ENABLE_CUDASIM`` unset or 0); reports to stdout and, with --json, to a
file.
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
CPU = EngineSettings(backend="cpu")


def packing(dim: int, n: int, rate: float, steps: int):
    """A relaxed packing near phi_J as a CPU state, with room for ``steps`` more steps."""
    cfg = RunConfig(dim=dim, n=n, phi=NEAR_JAMMING[dim], rate=rate, equil_strain=0.0,
                    strain=rate * 0.05 * steps, sample_every=10)
    return initial_state(cfg, CPU)


def gpu_speed(start, batch_size: int, pre_steps: int, steps: int) -> dict:
    """Particle-steps per second of a batch of copies of ``start``."""
    from shearjam.md.cuda.batch import Batch

    states = []
    for k in range(batch_size):
        st = copy.deepcopy(start)
        st.config = st.config.replace(rate=st.config.rate * (1.0 + 0.01 * k))
        st.backend = None
        states.append(st)
    batch = Batch(states)
    batch.advance([pre_steps] * batch_size)
    t0 = time.perf_counter()
    status = batch.advance([steps] * batch_size)
    wall = time.perf_counter() - t0
    assert (status == 0).all(), f"a system blew up: {status}"
    n = start.config.n
    return {"dim": start.config.dim, "n": n, "batch": batch_size, "steps": steps,
            "wall_s": wall, "particle_steps_per_s": batch_size * n * steps / wall}


def cpu_speed(start, threads: int, steps: int) -> dict:
    state = copy.deepcopy(start)
    numba.set_num_threads(threads)
    ensure_scratch(state, threads)
    run_state(state, stop_after_steps=50)  # compilation
    w0, s0 = state.wall_s, state.timed_steps
    run_state(state, stop_after_steps=steps)
    wall = (state.wall_s - w0) / (state.timed_steps - s0) * steps
    return {"dim": state.config.dim, "n": state.config.n, "threads": threads,
            "particle_steps_per_s": state.config.n * steps / wall}


def paper_2d_particle_steps() -> int:
    from shearjam.campaign.spec import example_path, load_campaign

    campaign = load_campaign(example_path("paper"))
    return sum(c.n * c.total_steps for c in campaign.points() if c.dim == 2)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dims", type=int, nargs="+", default=[2, 3])
    p.add_argument("--n", type=int, default=4000)
    p.add_argument("--batches", type=int, nargs="+", default=[1, 16, 64, 256])
    p.add_argument("--big", type=int, default=256_000, help="one 2D system of this N (0: none)")
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--pre-steps", type=int, default=100)
    p.add_argument("--rate", type=float, default=1e-4)
    p.add_argument("--cpu-threads", type=int, nargs="+", default=[1])
    p.add_argument("--cpu-steps", type=int, default=200)
    p.add_argument("--json", default=None)
    args = p.parse_args()
    from shearjam.md.cuda import cuda_module, gpu_present

    if not gpu_present():
        raise SystemExit("bench_cuda: no GPU (numba.cuda.is_available() is False)")
    device = cuda_module().get_current_device().name
    device = device.decode() if isinstance(device, bytes) else str(device)
    total = args.pre_steps + args.steps + args.cpu_steps + 100
    rows: list[dict] = []
    for dim in args.dims:
        start = packing(dim, args.n, args.rate, 2 * total)
        for b in args.batches:
            rows.append(gpu_speed(start, b, args.pre_steps, args.steps) | {"backend": "cuda"})
            print(json.dumps(rows[-1]), flush=True)
        for k in args.cpu_threads:
            rows.append(cpu_speed(start, k, args.cpu_steps) | {"backend": "cpu"})
            print(json.dumps(rows[-1]), flush=True)
    if args.big:
        big = packing(2, args.big, args.rate, 2 * total)
        rows.append(gpu_speed(big, 1, args.pre_steps, args.steps) | {"backend": "cuda"})
        print(json.dumps(rows[-1]), flush=True)
    best_2d = max((r["particle_steps_per_s"] for r in rows
                   if r["backend"] == "cuda" and r["dim"] == 2 and r["n"] == args.n),
                  default=float("nan"))
    paper = paper_2d_particle_steps()
    report = {"device": device, "host": platform.node(), "rows": rows,
              "paper_2d_particle_steps": paper,
              "paper_2d_estimated_minutes": paper / best_2d / 60.0}
    print(json.dumps({k: v for k, v in report.items() if k != "rows"}), flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(report, fh, indent=1)


if __name__ == "__main__":
    main()
