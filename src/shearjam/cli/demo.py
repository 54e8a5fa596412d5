"""``shearjam demo``: the reduced 2D campaign, its scaling collapse and fits."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo", help="run the demo campaign and produce the scaling collapse and fits",
        description="Sweep a reduced 2D campaign (N = 512, 8 phi at and around phi_J, rates "
        "3e-6..1e-3; 0.49 core-hours, about 15 minutes on 2 cores), then fit phi_J and the "
        "exponents over all rates and in the paper's rate window, and draw the paper's "
        "figures. Rerunning continues where it stopped.",
        epilog="exit status: 0 done (failed points, if any, are listed), 2 bad input or an "
        "unusable output directory, 130 interrupted (rerun to continue).",
    )
    p.add_argument("--out", type=Path, default=Path("demo-output"),
                   help="output directory (default ./demo-output)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: all)")
    p.add_argument("--bootstrap", type=int, default=50, help="bootstrap samples of the fits")
    p.add_argument("--quick", action="store_true",
                   help="a tiny grid at high rates (seconds), to check the installation")
    p.set_defaults(func=handle)


def handle(args: argparse.Namespace) -> int:
    from shearjam.demo import run_demo

    text, _ = run_demo(args.out, workers=args.workers, quick=args.quick,
                       n_bootstrap=args.bootstrap)
    print(text)
    return 0
