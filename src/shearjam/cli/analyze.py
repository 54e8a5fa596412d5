"""``shearjam analyze``: the scaling analysis of a store's summary table."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HELP = "fit phi_J and the critical exponents of a summary table and make the paper's figures"

EPILOG = """\
STORE_OR_TABLE is a result store (its finished points are read and verified: a damaged
one is left out with a warning naming it) or a .parquet/.csv table. Rows outside the
physical domain of a column (phi outside (0, 1), a rate <= 0, negative T, S, omega or
errors, infinite values, ...) are left out, counted in a warning and in the summary.
Writes fits.json, fits.csv, summary.txt, scaled.csv and the figures (PNG and PDF) into
--out (default STORE/analysis, or an 'analysis' folder beside the table), and prints the
summary (or, with --json, the fits.json object). A parameter the data do not determine
(phi_J outside the data, the overlap limit, too few overlapping points, an error spanning
its range, ...) is printed as "not determined (why)" and written as null / NaN.

exit status: 0 done, 2 bad input or an unreadable table, 130 interrupted.
"""


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "analyze", help=HELP, description=HELP, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("table", metavar="STORE_OR_TABLE", type=Path,
                        help="result store folder or summary table (.parquet, .csv)")
    parser.add_argument("--out", metavar="DIR", type=Path, default=None,
                        help="output folder (default: STORE/analysis)")
    parser.add_argument("--bootstrap", metavar="N", type=int, default=50,
                        help="bootstrap replicas for the collapse errors (default 50)")
    parser.add_argument("--seed", type=int, default=0, help="bootstrap random seed (default 0)")
    parser.add_argument("--no-figures", action="store_true", help="write the fits only")
    parser.add_argument("--json", action="store_true",
                        help="print the fits.json object on stdout instead of the summary")
    parser.set_defaults(func=handler)
    return parser


def handler(args: argparse.Namespace) -> int:
    from shearjam.analysis.fits import analyze_table, clean_table, default_out_dir, load_table
    from shearjam.errors import ConfigError

    if args.bootstrap < 0:
        raise ConfigError(f"--bootstrap must be >= 0, got {args.bootstrap}")
    out = args.out if args.out is not None else default_out_dir(args.table)
    table = clean_table(load_table(args.table), source=str(args.table))
    result = analyze_table(table, out, n_bootstrap=args.bootstrap,
                           seed=args.seed, figures=not args.no_figures)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print((Path(out) / "summary.txt").read_text(), end="")
        print(f"wrote {len(result['files'])} files to {out}")
    return 0
