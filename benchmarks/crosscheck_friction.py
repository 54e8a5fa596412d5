"""Frictional contacts in shearjam and in LAMMPS at sheared steady states: T, S, P, Z and the
mean spin omega_z side by side, with z-scores (issue 36; docs/crosscheck.md).

    python benchmarks/crosscheck_friction.py [--strain 20] [--json out.json]

Three state points, each with LAMMPS's sliding rule (``slide_rule = "spring_dashpot"``) and
the default tangential dashpot: D = 2 linear Cundall-Strack at mu = 0.5, D = 2 Hertz-Mindlin
at mu = 0.3, D = 3 Cundall-Strack at mu = 1 (N = 128, rate 1e-2). Needs the optional extra
``shearjam[lammps]``. A z-score beyond 3 at one of the 15 observables flags a difference.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from shearjam.config import RunConfig
from shearjam.crosscheck import lammps as L

POINTS = {
    "d2-frictional-mu0.5": dict(dim=2, phi=0.82, contact_law="frictional", mu=0.5),
    "d2-hertz-mindlin-mu0.3": dict(dim=2, phi=0.82, contact_law="hertz_mindlin", mu=0.3,
                                   delta=1.5),
    "d3-frictional-mu1": dict(dim=3, phi=0.60, contact_law="frictional", mu=1.0),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strain", type=float, default=20.0, help="measured strain per point")
    ap.add_argument("--json", type=Path, default=None, help="write the comparisons here")
    args = ap.parse_args()
    out = {}
    worst = 0.0
    for name, fields in POINTS.items():
        cfg = RunConfig(n=128, rate=1e-2, equil_strain=2.0, strain=args.strain,
                        slide_rule="spring_dashpot", **fields)
        with tempfile.TemporaryDirectory() as tmp:
            comparison = L.compare(cfg, tmp)
        print(name)
        print(comparison.table(), flush=True)
        z = comparison.z_scores()
        worst = max(worst, *(abs(v) for v in z.values()))
        out[name] = comparison.to_dict()
    print(f"largest |z| over {sum(len(c['observables']) for c in out.values())} "
          f"observables: {worst:.2f}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
