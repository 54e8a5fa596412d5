"""``shearjam report``: the validation report from the committed result tables."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

HELP = "rebuild the validation report (page, figures, numbers) from result tables"

EPILOG = """\
Reads every .csv summary table in --results (default validation/results, the committed
tables of the validation campaign), runs the paper's tests on each data set (collapse with
the paper's values and free fits, the fit-window study, the Bagnold coefficient, the
amplitudes at phi_J, the overdamped viscosity), adds the rate ramps of --ramps (flow
curves down and back up, hysteresis test) and writes report.md, report.json and figures/
into --out (default docs/report, the documentation site's page).

exit status: 0 done, 2 bad input or an unreadable table, 130 interrupted.
"""


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "report", help=HELP, description=HELP, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--results", metavar="DIR", type=Path,
                        default=Path("validation/results"),
                        help="folder of summary tables (default validation/results)")
    parser.add_argument("--ramps", metavar="DIR", type=Path,
                        default=Path("validation/ramps/results"),
                        help="folder of rate-ramp tables, one flowcurve .csv per ramp "
                        "(default validation/ramps/results; skipped where missing)")
    parser.add_argument("--jam", metavar="DIR", type=Path,
                        default=Path("validation/jam/results"),
                        help="folder of isotropic jamming tables, one packings .csv per "
                        "`shearjam jam` study (default validation/jam/results; skipped "
                        "where missing)")
    parser.add_argument("--out", metavar="DIR", type=Path, default=Path("docs/report"),
                        help="output folder (default docs/report)")
    parser.add_argument("--bootstrap", metavar="N", type=int, default=100,
                        help="bootstrap replicas per collapse fit (default 100)")
    parser.add_argument("--seed", type=int, default=0, help="bootstrap random seed (default 0)")
    parser.add_argument("--workers", metavar="N", type=int, default=os.cpu_count() or 1,
                        help="processes building the sections side by side (default: one "
                        "per core; the page is the same for any number)")
    parser.set_defaults(func=handler)
    return parser


def handler(args: argparse.Namespace) -> int:
    from shearjam.analysis.report import build_report

    report = build_report(args.results, args.out, n_bootstrap=args.bootstrap, seed=args.seed,
                          ramps=args.ramps, workers=args.workers, jam=args.jam)
    print(f"wrote {len(report.files)} files to {args.out} in {report.seconds:.1f} s "
          f"({args.out / 'report.md'})")
    return 0
