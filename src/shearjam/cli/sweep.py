"""``shearjam sweep``: run a campaign grid into a result store (rerun to continue)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from shearjam import model
from shearjam.errors import ConfigError, Interrupted

if TYPE_CHECKING:
    from shearjam.campaign.spec import Campaign
    from shearjam.campaign.store import Store

HELP = "run every point of a campaign TOML into a store (locally or on a Dask cluster)"

EPILOG = """\
The store (default ./<name>.store) keeps one directory per finished point and a summary
table (summary.parquet, summary.csv). Rerunning the same command skips finished points and
retries failed or interrupted ones, so a killed sweep continues where it stopped.
CAMPAIGN may also name a shipped example: "paper" or "small".

To go on with a campaign on a machine that has only its results table (the store stayed
behind), give the table: the points it holds are not run again, and --export-csv writes
the store's rows together with the table's, one table that loses no finished point:

  shearjam sweep C.toml --done results/C.csv
  shearjam sweep C.toml --done results/C.csv --export-csv results/C.csv

A table of any shearjam version will do (its points are known by their point_id).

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
    parser.add_argument("--backend", choices=model.BACKEND_CHOICES, default=None,
                        help="what runs the points (default: the campaign's engine setting, "
                             "cpu): cuda packs them into batches on this machine's GPU")
    parser.add_argument("--dry-run", action="store_true",
                        help="list the runs (id, D, phi, rate, N, steps) and the estimated "
                             "cost in core-hours; write nothing")
    parser.add_argument("--done", metavar="TABLE", action="append", default=[], type=Path,
                        help="a results table (CSV or Parquet with a point_id column, "
                             "exported from a store): the points it holds count as done "
                             "and are not run; repeat for several tables")
    parser.add_argument("--export-csv", nargs="?", const="", default=None, metavar="FILE",
                        help="run nothing: rebuild summary.parquet/summary.csv from the "
                             "points in the store and also write the table to FILE "
                             "('-' for stdout); with --done, FILE also gets the rows of "
                             "the done tables for points the store does not hold")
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


def _export(campaign: Campaign, store: Store, target: str, done: list[Path]) -> int:
    """--export-csv: the store's summary rebuilt; the table (with the done tables' rows)
    written to ``target`` atomically, so that a crash never leaves a cut table there."""
    from shearjam._files import atomic_write
    from shearjam.campaign.tables import load_done_tables, merged_table

    if not store.exists():
        raise ConfigError(f"there is no store at {store.path}")
    tables = load_done_tables(campaign, done)  # checked before the store is touched
    with store:
        df = store.rebuild_summary()
    print(f"{len(df)} points: {store.summary_parquet}, {store.summary_csv}", file=sys.stderr)
    if done:
        df = merged_table(campaign, df, tables)
        print(f"with the done tables: {len(df)} rows", file=sys.stderr)
    if target == "-":
        _emit(df.to_csv(index=False).rstrip("\n"))
    elif target:
        out = Path(target)
        atomic_write(out, lambda tmp: df.to_csv(tmp, index=False),
                     kept=f"{out.name} is as it was")
        print(f"wrote {out}", file=sys.stderr)
    return 0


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
        return _export(campaign, store, args.export_csv, args.done)

    if args.dry_run:
        report = run_campaign(campaign, store, workers=args.workers, scheduler=args.scheduler,
                              dry_run=True, done_tables=args.done)
        _emit(report.format_plan())
        return 0

    try:
        report = run_campaign(campaign, store, workers=args.workers, scheduler=args.scheduler,
                              progress=True, backend=args.backend, done_tables=args.done)
    except Interrupted as exc:
        print(f"shearjam sweep: {exc}", file=sys.stderr)
        return 130
    _emit(report.format())
    return 1 if report.failed or report.remaining else 0
