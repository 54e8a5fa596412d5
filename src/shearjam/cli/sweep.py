"""``shearjam sweep``: run a campaign grid into a result store (rerun to continue)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from shearjam.errors import ConfigError, Interrupted

HELP = "run every point of a campaign TOML into a store (locally or on a Dask cluster)"

EPILOG = """\
The store (default ./<name>.store) keeps one directory per finished point and a summary
table (summary.parquet, summary.csv). Rerunning the same command skips finished points and
retries failed or interrupted ones, so a killed sweep continues where it stopped.
CAMPAIGN may also name a shipped example: "paper" or "small".

A finished point found damaged (its summary.json or a file changed since it was stored,
see `shearjam store verify`) is set aside into STORE/failed/ and run again, as is a point
whose checkpoint is damaged (the checkpoint is kept there too).

exit status: 0 all points done, 1 some points failed, 2 bad input, an unusable store or
one in use by another sweep, 130 interrupted (finished points kept; rerun to continue).
"""


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "sweep", help=HELP, description=HELP, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("campaign", metavar="CAMPAIGN.toml",
                        help="campaign file (see shearjam.campaign.spec for the format)")
    parser.add_argument("--store", metavar="DIR", type=Path, default=None,
                        help="result store directory (default: ./<name>.store)")
    parser.add_argument("--workers", metavar="K", type=int, default=None,
                        help="local worker processes, one point each (default: all cores)")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="address of a running Dask scheduler (tcp://host:8786) to send "
                             "the points to instead of local workers")
    parser.add_argument("--backend", choices=("auto", "cpu", "cuda"), default=None,
                        help="what runs the points (default: the campaign's engine setting, "
                             "cpu): cuda packs them into batches on this machine's GPU")
    parser.add_argument("--dry-run", action="store_true",
                        help="list the runs (id, D, phi, rate, N, steps) and the estimated "
                             "cost in core-hours; write nothing")
    parser.add_argument("--export-csv", nargs="?", const="", default=None, metavar="FILE",
                        help="run nothing: rebuild summary.parquet/summary.csv from the "
                             "points in the store and also write the table to FILE "
                             "('-' for stdout)")
    parser.set_defaults(func=handler)
    return parser


def _resolve_campaign(arg: str) -> Path:
    from shearjam.campaign.spec import example_path

    path = Path(arg)
    if path.exists() or path.suffix == ".toml" or "/" in arg:
        return path
    try:
        return example_path(arg)
    except ConfigError:
        return path


def _emit(text: str) -> None:
    """Print to stdout; a closed pipe (``| head``) is not an error."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def handler(args: argparse.Namespace) -> int:
    from shearjam.campaign.spec import load_campaign
    from shearjam.campaign.store import Store
    from shearjam.campaign.sweep import run_campaign

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {args.workers}")
    if args.workers is not None and args.scheduler:
        raise ConfigError("--workers applies to local runs only; with --scheduler the "
                          "cluster's workers run the points")
    campaign = load_campaign(_resolve_campaign(args.campaign))
    store_path = args.store if args.store is not None else Path(f"{campaign.name}.store")
    store = Store(store_path)

    if args.export_csv is not None:
        if not store.exists():
            raise ConfigError(f"there is no store at {store.path}")
        with store:
            df = store.rebuild_summary()
        print(f"{len(df)} points: {store.summary_parquet}, {store.summary_csv}",
              file=sys.stderr)
        if args.export_csv == "-":
            _emit(df.to_csv(index=False).rstrip("\n"))
        elif args.export_csv:
            df.to_csv(args.export_csv, index=False)
            print(f"wrote {args.export_csv}", file=sys.stderr)
        return 0

    if args.dry_run:
        report = run_campaign(campaign, store, workers=args.workers, scheduler=args.scheduler,
                              dry_run=True)
        _emit(report.format_plan())
        return 0

    try:
        report = run_campaign(campaign, store, workers=args.workers, scheduler=args.scheduler,
                              progress=True, backend=args.backend)
    except Interrupted as exc:
        print(f"shearjam sweep: {exc}", file=sys.stderr)
        return 130
    _emit(report.format())
    return 1 if report.failed or report.remaining else 0
