"""``shearjam plot``: the paper's figures from a summary table, without the fits report."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "make the paper's figures (collapse, viscosity, omega) and raw plots of a summary table"

EPILOG = """\
STORE_OR_TABLE is a result store (its finished points are read and verified: a damaged
one is left out with a warning naming it) or a .parquet/.csv table.
Figures use the paper's phi_J, exponents and amplitudes; they are written as PNG and PDF into
--out (default STORE/figures, or a 'figures' folder beside the table).

exit status: 0 done, 2 bad input or an unreadable table, 130 interrupted.
"""


#: the figure sets of ``analysis.plots.PLOTS`` (named here so that --help imports nothing heavy)
PLOT_NAMES = ("collapse", "viscosity", "omega", "raw")


def _which(text: str) -> list[str]:
    return [w.strip() for w in text.split(",") if w.strip()]


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "plot", help=HELP, description=HELP, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("table", metavar="STORE_OR_TABLE", type=Path,
                        help="result store folder or summary table (.parquet, .csv)")
    parser.add_argument("--out", metavar="DIR", type=Path, default=None,
                        help="output folder (default: STORE/figures)")
    parser.add_argument("--which", type=_which, default=list(PLOT_NAMES),
                        metavar=",".join(PLOT_NAMES),
                        help="comma-separated figure sets (default: all of "
                        f"{', '.join(PLOT_NAMES)})")
    parser.set_defaults(func=handler)
    return parser


def handler(args: argparse.Namespace) -> int:
    from shearjam.analysis.fits import clean_table, load_table
    from shearjam.analysis.plots import plot_all

    table = args.table
    out = args.out if args.out is not None else (
        (table if table.is_dir() else table.parent) / "figures")
    paths = plot_all(clean_table(load_table(table), source=str(table)), out, which=args.which)
    for path in paths:
        print(path)
    return 0
