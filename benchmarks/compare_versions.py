"""Same state points, two installations of shearjam: do T, S, P, Z agree within errors?

    python benchmarks/compare_versions.py --other /path/to/old/venv/bin/python
        [--points 2:0.84:1e-3 3:0.645:1e-3] [--seeds 0 1 2 3] [--n 512] [--strain 5]

Runs every (point, seed) with this interpreter's shearjam and with the other one (each in a
subprocess, through its own Python API), then prints per point and quantity the mean over
seeds of each version, its standard error from the seed scatter, and the difference in units
of the combined error (|z| below about 2-3 is agreement). The other installation may be
shearjam 0.1 (``shearjam.engine.simulate``) or later (``shearjam.simulate``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import numpy as np

QUANTITIES = ("T", "S", "P", "Z")

_RUN = f"""
import json, sys
QUANTITIES = {QUANTITIES!r}
try:
    from shearjam import simulate
except ImportError:
    from shearjam.engine import simulate
from shearjam import RunConfig, __version__
out = []
for spec in json.loads(sys.argv[1]):
    r = simulate(RunConfig(**spec)).summary
    out.append({{q: r[q] for q in QUANTITIES}})
print(json.dumps({{"version": __version__, "rows": out}}))
"""


def run_all(python: str, specs: list[dict]) -> dict:
    done = subprocess.run([python, "-c", _RUN, json.dumps(specs)], check=True,
                          capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--other", required=True, help="python of the other installation")
    ap.add_argument("--points", nargs="+", default=["2:0.84:1e-3", "3:0.645:1e-3"],
                    help="D:phi:rate of each point")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--n", type=int, default=512)
    ap.add_argument("--strain", type=float, default=5.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    specs = []
    for point in args.points:
        dim, phi, rate = point.split(":")
        for seed in args.seeds:
            specs.append({"dim": int(dim), "n": args.n, "phi": float(phi), "rate": float(rate),
                          "equil_strain": 1.0, "strain": args.strain, "seed": seed})
    this = run_all(sys.executable, specs)
    other = run_all(args.other, specs)
    table = []
    k = len(args.seeds)
    for p, point in enumerate(args.points):
        rows = slice(p * k, (p + 1) * k)
        for q in QUANTITIES:
            a = np.array([r[q] for r in this["rows"][rows]])
            b = np.array([r[q] for r in other["rows"][rows]])
            err = np.hypot(a.std(ddof=1), b.std(ddof=1)) / np.sqrt(k)
            table.append({"point": point, "quantity": q, "this": a.mean(),
                          "this_err": a.std(ddof=1) / np.sqrt(k), "other": b.mean(),
                          "other_err": b.std(ddof=1) / np.sqrt(k),
                          "z": (a.mean() - b.mean()) / err if err > 0 else 0.0})
    if args.json:
        print(json.dumps({"this": this["version"], "other": other["version"], "rows": table}))
        return
    print(f"this: shearjam {this['version']}   other: shearjam {other['version']}   "
          f"N = {args.n}, strain {args.strain} after 1, seeds {args.seeds}")
    print(f"{'point':>14} {'Q':>2} {'this':>12} {'+-':>9} {'other':>12} {'+-':>9} {'z':>6}")
    for r in table:
        print(f"{r['point']:>14} {r['quantity']:>2} {r['this']:>12.5g} {r['this_err']:>9.2g} "
              f"{r['other']:>12.5g} {r['other_err']:>9.2g} {r['z']:>6.2f}")


if __name__ == "__main__":
    main()
