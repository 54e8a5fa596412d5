"""``shearjam store``: look after a result store (``store migrate``, ``store info``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HELP = "inspect a result store, or migrate one written by an older shearjam"

EPILOG = """\
  shearjam store info STORE       format, points done and failed, unfinished checkpoints
  shearjam store migrate STORE    give the points of a shearjam 0.1 store their current ids

A migration keeps every finished point (its results are not touched; a second point that
differed from another only in engine settings is kept in STORE/duplicates/), moves the
checkpoints of unfinished points along, and can be rerun after an interruption.

exit status: 0 done, 2 bad input, an unreadable store or one in use by a sweep.
"""


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "store", help=HELP, description=HELP, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    for name, text in (("info", "what a store holds"),
                       ("migrate", "bring a store of shearjam 0.1 to the current format")):
        p = actions.add_parser(name, help=text, description=text)
        p.add_argument("store", metavar="STORE", type=Path, help="the result store folder")
        p.add_argument("--json", action="store_true", help="print one JSON object")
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
    info = {"store": str(store.path), "format": store.format(),
            "current_format": store_mod.FORMAT, "done": len(store.done_ids()),
            "failed": len(store.failed()),
            "unfinished": sorted(p.name for p in store.checkpoints_dir.glob("*")
                                 if p.is_dir()) if store.checkpoints_dir.is_dir() else []}
    if args.json:
        print(json.dumps(info))
        return 0
    print(f"store {info['store']}: format {info['format']}"
          + ("" if info["format"] == info["current_format"] else
             f" (this version writes {info['current_format']}: run shearjam store migrate)"))
    print(f"  {info['done']} points done, {info['failed']} failed, "
          f"{len(info['unfinished'])} with a checkpoint")
    return 0
