"""Whether two builds of shearjam give the same trajectories, bit for bit.

Run it with each build's Python, then compare the two outputs:

    /path/to/old/.venv/bin/python benchmarks/same_trajectories.py run old.npz
    .venv/bin/python benchmarks/same_trajectories.py run new.npz
    .venv/bin/python benchmarks/same_trajectories.py compare old.npz new.npz

The cases cover every code path of the CPU engine that a refactoring of the kernels can
change: D = 2, 3, 4, the three dynamics, the clamp and the tangential dashpot, Hertz, the
frictional and Hertz-Mindlin laws in 2D and 3D, one and two threads (a build without a
law skips its cases, and ``compare`` names them). Each runs a few thousand steps from its
seed's random packing, and the final positions, velocities and every record are compared.
"""

from __future__ import annotations

import sys

import numpy as np

CASES = {
    "d2-linear": dict(dim=2, n=256, phi=0.85),
    "d2-linear-threads": dict(dim=2, n=512, phi=0.85, threads=2),
    "d3-hertz-clamp": dict(dim=3, n=256, phi=0.66, delta=1.5, clamp=True),
    "d4-linear": dict(dim=4, n=256, phi=0.47),
    "d2-tangential": dict(dim=2, n=256, phi=0.85, tangential_damping=True),
    "d2-drag": dict(dim=2, n=256, phi=0.85, dynamics="drag", zeta=0.5),
    "d3-overdamped": dict(dim=3, n=256, phi=0.66, dynamics="overdamped", zeta=1.0, eta=0.0,
                          dt=0.02),
    "d2-frictional": dict(dim=2, n=256, phi=0.84, contact_law="frictional", mu=0.5),
    "d3-frictional": dict(dim=3, n=256, phi=0.64, contact_law="frictional", mu=0.5),
    "d2-hertz-mindlin": dict(dim=2, n=256, phi=0.84, contact_law="hertz_mindlin", mu=0.5,
                             delta=1.5),
    "d3-hertz-mindlin": dict(dim=3, n=256, phi=0.64, contact_law="hertz_mindlin", mu=0.5,
                             delta=1.5),
}


def run(out: str) -> None:
    from shearjam.config import RunConfig
    from shearjam.md.engine import EngineSettings, simulate

    arrays = {}
    for name, opts in CASES.items():
        opts = dict(opts)
        threads = opts.pop("threads", 1)
        try:
            cfg = RunConfig(rate=1e-3, equil_strain=0.5, strain=1.0, seed=3, **opts)
        except ValueError as err:  # a law this build does not have
            print(name, "skipped:", err, flush=True)
            continue
        res = simulate(cfg, EngineSettings(threads=threads))
        arrays[f"{name}/x"] = np.asarray(res.final_positions)
        arrays[f"{name}/u"] = np.asarray(res.final_velocities)
        for key, series in res.timeseries.items():
            arrays[f"{name}/ts/{key}"] = np.asarray(series)
        print(name, "done", flush=True)
    np.savez(out, **arrays)


def compare(old: str, new: str) -> int:
    a, b = np.load(old), np.load(new)
    bad = 0
    for key in sorted(set(a) | set(b)):
        if key not in a or key not in b:
            print(f"{key}: only in {'new' if key in b else 'old'}")
            continue
        x, y = a[key], b[key]
        same = x.shape == y.shape and np.array_equal(x, y, equal_nan=True)
        if not same:
            bad += 1
            rel = np.inf
            if x.shape == y.shape:
                rel = np.nanmax(np.abs(x - y) / np.maximum(np.abs(x), 1e-300))
            print(f"{key}: DIFFERS (max relative difference {rel:.3g})")
    cases = sorted({k.split('/')[0] for k in a})
    print(f"{len(cases)} cases, {len(a)} arrays: {bad} differ")
    return 1 if bad else 0


if __name__ == "__main__":
    if sys.argv[1] == "run":
        run(sys.argv[2])
    else:
        sys.exit(compare(sys.argv[2], sys.argv[3]))
