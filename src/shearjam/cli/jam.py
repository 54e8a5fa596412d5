"""``shearjam jam``: isotropic jamming points of many packings and their finite-size scaling."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HELP = "find the jamming point of many packings per size (O'Hern et al. 2003) and extrapolate"

EPILOG = """\
Each packing starts from uniformly random positions at --phi-start and is compressed or
decompressed in steps of phi, its elastic energy minimised by FIRE after each, the step
halved at each change of direction, until the step is below --tolerance: phi_J is the middle
of the last jammed/unjammed bracket (docs/jamming.md). Packings are kept in --store (one file
each, written when finished): rerunning the command computes only the missing ones, and more
sizes or packings can be added later. The store's packings.csv / packings.parquet have one
row per packing; its analysis/ folder the per-size table, the finite-size fits
(<phi_J>(N) = phi_J(inf) - a N^(-1/(nu D)), width ~ N^(-1/(nu D))) and the figure.

examples:
  shearjam jam --dim 2 --sizes 64,256,1024,4096 --packings 20 --store jam-2d.store
  shearjam jam --dim 2 --diameters 1,1.4 --fractions 0.5,0.5 --sizes 64,128,256,512 \\
      --packings 30 --store bidisperse.store
  shearjam jam --dim 3 --diameters 1 --fractions 1 --sizes 128,256,512,1024 --dry-run

exit status: 0 done, 1 some packings failed, 2 bad input or an unusable store, 130
interrupted (finished packings are kept).
"""


def _ints(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") \
            from None


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    from shearjam.cli.run import comma_floats
    from shearjam.config import DEFAULT_DIAMETERS, DEFAULT_FRACTIONS

    p = subparsers.add_parser("jam", help=HELP, description=HELP, epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--dim", type=int, default=2, help="dimension D, 2..4 (default 2)")
    p.add_argument("--sizes", type=_ints, default=(64, 256, 1024),
                   help="particle numbers N, comma-separated (default 64,256,1024)")
    p.add_argument("--packings", type=int, default=10,
                   help="packings per size, seeds seed-offset .. (default 10)")
    p.add_argument("--seed-offset", type=int, default=0, help="first seed (default 0)")
    p.add_argument("--diameters", type=comma_floats, default=DEFAULT_DIAMETERS,
                   help="mixture diameters [sigma0] (default the paper's 0.7,0.8,0.9,1)")
    p.add_argument("--fractions", type=comma_floats, default=DEFAULT_FRACTIONS,
                   help="number fractions of the diameters (default 0.25 each)")
    p.add_argument("--delta", type=float, default=1.0,
                   help="contact exponent Delta of the minimised energy (default 1)")
    p.add_argument("--phi-start", type=float, default=None,
                   help="volume fraction of the random start (default 0.80 / 0.60 / 0.40 "
                        "in D = 2 / 3 / 4)")
    p.add_argument("--step", type=float, default=1e-2,
                   help="first change of phi (default 0.01)")
    p.add_argument("--tolerance", type=float, default=1e-6,
                   help="stop when the step is below this (default 1e-6)")
    p.add_argument("--energy-tol", type=float, default=1e-16,
                   help="energy per particle above which a minimum is jammed "
                        "[k sigma0^(Delta+1)] (default 1e-16)")
    p.add_argument("--store", type=Path, default=None,
                   help="the jam store (default jam-D<dim>.store)")
    p.add_argument("--workers", type=int, default=None,
                   help="packings side by side, one core each (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing Dask scheduler (tcp://host:8786) instead of --workers")
    p.add_argument("--bootstrap", type=int, default=200,
                   help="bootstrap resamplings of the packings for the fit errors (default 200)")
    p.add_argument("--dry-run", action="store_true",
                   help="print what is left and its cost; compute nothing")
    p.add_argument("--no-figures", action="store_true", help="write the tables and fits only")
    p.add_argument("--json", action="store_true",
                   help="print the analysis as one JSON object instead of a table")
    p.set_defaults(func=handler)
    return p


def handler(args: argparse.Namespace) -> int:
    import hashlib
    import sys

    from shearjam._files import atomic_write, atomic_write_text
    from shearjam.analysis.jamming import analyze_jamming, plot_jamming
    from shearjam.campaign.jam import JamStore, JamStudy, run_study, wall_time_text
    from shearjam.campaign.sweep import default_workers
    from shearjam.errors import ConfigError
    from shearjam.jsonable import to_jsonable
    from shearjam.md.jamming import JamProtocol
    from shearjam.progress import ProgressBar

    if args.bootstrap < 10:
        raise ConfigError(f"--bootstrap must be >= 10, got {args.bootstrap}")
    protocol = JamProtocol(phi_start=args.phi_start, step=args.step, tolerance=args.tolerance,
                           energy_tol=args.energy_tol)
    study = JamStudy(dim=args.dim, sizes=args.sizes, packings=args.packings,
                     diameters=args.diameters, fractions=args.fractions, delta=args.delta,
                     seed_offset=args.seed_offset, protocol=protocol)
    workers = default_workers() if args.workers is None else args.workers
    store_path = args.store or Path(f"jam-D{args.dim}.store")
    if args.dry_run:
        report = run_study(study, store_path, workers=max(workers, 1), dry_run=True)
        print(f"{store_path}: {report.done_before} packings done, {report.todo} to compute, "
              f"about {wall_time_text(report.cost_s)} on one core "
              f"({wall_time_text(report.cost_s / max(workers, 1))} on {workers} workers)")
        return 0
    with JamStore(store_path) as store:
        with ProgressBar(f"jam D={args.dim}") as bar:
            report = run_study(study, store, workers=workers, scheduler=args.scheduler,
                               progress=bar.update)
        table = store.table()
    analyses = analyze_jamming(table, n_bootstrap=args.bootstrap)
    out = store_path / "analysis"
    out.mkdir(exist_ok=True)
    files = []
    for a in analyses:
        stem = f"jamming-D{a.dim}" if len(analyses) == 1 else \
            f"jamming-D{a.dim}-{hashlib.sha256(a.key.encode()).hexdigest()[:6]}"
        atomic_write(out / f"{stem}-sizes.csv",
                     lambda tmp, stats=a.stats: stats.to_csv(tmp, index=False))
        atomic_write_text(out / f"{stem}.json", json.dumps(a.to_dict(), indent=2))
        atomic_write_text(out / f"{stem}.txt", a.text() + "\n")
        files += [out / f"{stem}-sizes.csv", out / f"{stem}.json", out / f"{stem}.txt"]
        if not args.no_figures:
            files += plot_jamming(a, out / stem)
    if args.json:
        print(json.dumps(to_jsonable({"done_now": report.done_now,
                                      "done_before": report.done_before,
                                      "failed": report.failed,
                                      "analyses": [a.to_dict() for a in analyses]})))
    else:
        print(f"{store_path}: {report.done_now} packings computed now, {report.done_before} "
              f"found done, {len(report.failed)} failed")
        for a in analyses:
            print(a.text())
        print(f"wrote {len(files)} files to {out}")
    for pid, error in report.failed.items():
        print(f"shearjam jam: packing {pid} failed: {error}", file=sys.stderr)
    return 1 if report.failed else 0
