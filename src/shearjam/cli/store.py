"""``shearjam store``: look after a result store (``info``, ``verify``, ``migrate``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HELP = "inspect or verify a result store, or migrate one written by an older shearjam"

EPILOG = """\
  shearjam store info STORE       format, points done and failed, unfinished checkpoints
  shearjam store verify STORE     check every finished point: its summary.json and the
                                  sha256 of each of its files, and the summary tables;
                                  --repair sets damaged points aside into STORE/failed/ (the
                                  next sweep runs them again) and rebuilds the tables
  shearjam store migrate STORE    give the points of a shearjam 0.1 store their current ids

A migration keeps every finished point (its results are not touched; a second point that
differed from another only in engine settings is kept in STORE/duplicates/), moves the
checkpoints of unfinished points along, and can be rerun after an interruption.

exit status: 0 done (verify: every point and table sound), 1 verify found damaged points
or an unreadable summary table (also with --repair, which rebuilds the tables), 2 bad
input, an unreadable store, one of another format or one in use by a sweep (migrate,
verify --repair), 130 interrupted.
"""


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "store", help=HELP, description=HELP, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    for name, text in (("info", "what a store holds"),
                       ("verify", "check the files of every finished point"),
                       ("migrate", "bring a store of shearjam 0.1 to the current format")):
        p = actions.add_parser(name, help=text, description=text)
        p.add_argument("store", metavar="STORE", type=Path, help="the result store folder")
        p.add_argument("--json", action="store_true", help="print one JSON object")
        if name == "verify":
            p.add_argument("--repair", action="store_true",
                           help="move damaged points to STORE/failed/ (needs the store's lock)")
    parser.set_defaults(func=handle)
    return parser


def handle(args: argparse.Namespace) -> int:
    from shearjam.campaign import store as store_mod

    if args.action == "migrate":
        report = store_mod.migrate(args.store)
        if args.json:
            print(json.dumps({"store": str(report.store), "from_format": report.from_format,
                              "renamed": report.renamed, "duplicates": report.duplicates,
                              "checkpoints": report.checkpoints}))
        else:
            print(report.text())
        return 0
    store = store_mod.Store(args.store)
    if not store.exists():
        raise store_mod.StoreError(f"{store.path} is not a shearjam store (no "
                                   f"{store_mod.MARKER})")
    if args.action == "verify":
        return _verify(store, args)
    info = {"store": str(store.path), "format": store.format(),
            "current_format": store_mod.FORMAT, "format_problem": store.format_problem(),
            "done": len(store.done_ids()), "failed": len(store.failed()),
            "unfinished": sorted(p.name for p in store.checkpoints_dir.glob("*")
                                 if p.is_dir()) if store.checkpoints_dir.is_dir() else [],
            "table_problems": store.table_problems()}
    if args.json:
        print(json.dumps(info))
        return 0
    print(f"store {info['store']}: format {info['format']}"
          + ("" if info["format_problem"] is None else f" ({info['format_problem']})"))
    print(f"  {info['done']} points done, {info['failed']} failed, "
          f"{len(info['unfinished'])} with a checkpoint")
    for problem in info["table_problems"]:
        print(f"  {problem}")
    if info["unfinished"]:
        from shearjam.md import checkpoint

        for pid in info["unfinished"]:
            share = checkpoint.progress(store.checkpoint_dir(pid))
            if share is not None:
                state = f"{share:.0%} of its steps done"
            elif (store.checkpoint_dir(pid) / checkpoint.FILENAME).exists():
                state = "checkpoint unreadable"
            else:
                state = "started, no checkpoint written yet"
            print(f"    {pid}: {state}")
    return 0


def _verify(store: object, args: argparse.Namespace) -> int:
    store.require_readable_format()
    if args.repair:
        with store:
            damaged = store.repair()
            tables = store.table_problems()
            if damaged or tables:  # the tables are derived: rebuilt from the points
                store.rebuild_summary()
    else:
        damaged = store.check_points()
        tables = store.table_problems()
    checked = len(store.done_ids()) + (len(damaged) if args.repair else 0)
    if args.json:
        print(json.dumps({"store": str(store.path), "checked": checked, "damaged": damaged,
                          "tables": tables, "repaired": bool(args.repair)}))
    else:
        print(f"store {store.path}: {checked} finished points checked, {len(damaged)} damaged")
        for pid, why in damaged.items():
            action = f"set aside into {store.failed_dir}" if args.repair else \
                "run `shearjam store verify STORE --repair`, then the sweep again"
            print(f"  {pid}: {why} ({action})")
        for problem in tables:
            print(f"  {problem.split('; ')[0]}: rebuilt from the points" if args.repair
                  else f"  {problem}")
    return 1 if damaged or tables else 0
