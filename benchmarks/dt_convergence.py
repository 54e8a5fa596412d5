"""Time-step convergence near jamming: T and S at dt and dt/2 over independent seeds.

    python benchmarks/dt_convergence.py [--seeds 8] [--strain 20] [--phi 0.84] [--rate 1e-3]

2D, N = 256 by default. Prints the seed means with their standard errors (from the
seed-to-seed scatter) and the relative change between the two time steps in units of its
error. docs/model.md asks that halving dt change nothing within the errors.
"""

from __future__ import annotations

import argparse

import numpy as np

from shearjam.config import RunConfig
from shearjam.md.engine import simulate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=2)
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--phi", type=float, default=0.84)
    ap.add_argument("--rate", type=float, default=1e-3)
    ap.add_argument("--strain", type=float, default=20.0)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--dt", type=float, default=0.05)
    args = ap.parse_args()
    means = {}
    for dt in (args.dt, args.dt / 2):
        runs = [simulate(RunConfig(dim=args.dim, n=args.n, phi=args.phi, rate=args.rate, dt=dt,
                                   equil_strain=1.0, strain=args.strain, seed=s)).summary
                for s in range(args.seeds)]
        for key in ("T", "S", "P", "Z"):
            v = np.array([r[key] for r in runs])
            means[dt, key] = (v.mean(), v.std(ddof=1) / np.sqrt(len(v)))
    print(f"D = {args.dim}, N = {args.n}, phi = {args.phi}, rate = {args.rate:g}, "
          f"{args.seeds} seeds, strain {args.strain} each")
    for key in ("T", "S", "P", "Z"):
        (a, ea), (b, eb) = means[args.dt, key], means[args.dt / 2, key]
        sigma = np.hypot(ea, eb)
        print(f"  {key}: dt = {args.dt:g}: {a:.5g} +- {ea:.2g}   dt = {args.dt / 2:g}: "
              f"{b:.5g} +- {eb:.2g}   change {100 * (a - b) / b:+.2f} % = "
              f"{(a - b) / sigma:+.1f} sigma")


if __name__ == "__main__":
    main()
