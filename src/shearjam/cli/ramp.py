"""``shearjam ramp``: a flow curve at fixed phi, each rate starting from the last one's state."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from shearjam.errors import ConfigError, Interrupted

HELP = "sweep the shear rate down (and back up) at fixed phi, each stage continuing the last"

EPILOG = """\
Stage 0 starts from a fresh packing at the first rate; every later stage continues the final
state of the one before (positions, velocities, spins, contact springs, Lees-Edwards offset)
at its own rate. With --and-back the ramp returns through the same rates, and the summary
compares the two branches rate by rate: a continuous rheology gives the same S on both
(|z| ~ 1), a discontinuous one a hysteresis loop.

OUT gets ramp.json, one stage-KK/ directory per stage (summary.json, timeseries.h5,
final_state.npz/.gsd, checkpoint.npz), flowcurve.csv (one row per finished stage) and
flowcurve.png/.pdf. Running the same command again skips the finished stages and resumes
the one in progress from its checkpoint; a directory holding another ramp is refused.

examples:
  shearjam ramp --contact-law frictional --mu 1 --phi 0.80 --rates 1e-3,1e-4,1e-5 --and-back \\
      --out ramp1 --dry-run          # the stages and their cost; runs nothing
  shearjam ramp --contact-law frictional --mu 1 --phi 0.80 --n 1000 \\
      --rates 1e-3,3e-4,1e-4,3e-5 --and-back --out ramp-mu1-phi080
  shearjam ramp --phi 0.84 --rates 1e-3,1e-4,1e-5 --and-back --equil-strain 0.5 --out r084

exit status: 0 done, 2 bad input or an unusable OUT, 3 interrupted (the stage in progress
keeps its checkpoint: run the same command again), 1 an internal error.
"""


def _rates(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated shear rates, e.g. 1e-3,1e-4, got {text!r}") from None


def register(sub: argparse._SubParsersAction) -> None:
    from shearjam.cli.run import add_engine_options, add_model_options, add_state_point_options

    p = sub.add_parser("ramp", help=HELP, description=HELP + ".", epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rates", type=_rates, required=True, metavar="R1,R2,...",
                   help="the shear rates of the stages, in the order they run")
    p.add_argument("--and-back", action="store_true",
                   help="after the last rate, return through the same rates to the first")
    p.add_argument("--out", type=Path, required=True, metavar="OUT",
                   help="directory of the ramp (new or empty, or this ramp's to continue it)")
    add_state_point_options(p, dims="2, 3 or 4", rate=False)
    add_model_options(p)
    add_engine_options(p)
    p.add_argument("--checkpoint-every", type=float, default=300.0, metavar="SECONDS",
                   help="wall time between checkpoints of the stage in progress (default 300)")
    p.add_argument("--dry-run", action="store_true",
                   help="print the stages with their steps, estimated core-hours and (for an "
                   "existing OUT) status, and run nothing")
    p.add_argument("--json", action="store_true",
                   help="print the flow table and the hysteresis test as one JSON object")
    p.set_defaults(func=handle)


def handle(args: argparse.Namespace) -> int:
    from shearjam.cli.run import EXIT_INTERRUPTED, config_from_args, settings_from_args
    from shearjam.md.backend import check_backend
    from shearjam.ramp import Ramp, hysteresis, run_ramp

    if not (math.isfinite(args.checkpoint_every) and args.checkpoint_every > 0):
        raise ConfigError(f"--checkpoint-every must be a number of seconds > 0, got "
                          f"{args.checkpoint_every:g}")
    if args.threads < 1:
        raise ConfigError(f"--threads must be an integer >= 1, got {args.threads}")
    base = config_from_args(args)
    make = Ramp.there_and_back if args.and_back else Ramp
    ramp = make(base, args.rates)
    settings = settings_from_args(args)
    check_backend(settings.backend, ramp.base)
    n = len(ramp.rates)
    if args.dry_run:
        from shearjam.ramp import plan

        stages = plan(ramp, args.out if Path(args.out).is_dir() else None)
        if args.json:
            print(json.dumps(stages.to_dict(orient="records")))
            return 0
        print(stages.to_string(index=False, formatters={"core_h": "{:.3g}".format,
                                                        "rate": "{:.3g}".format}))
        todo = stages[stages["status"] != "done"]
        print(f"ramp of {n} stages: {todo['core_h'].sum():.3g} core-hours to run "
              f"({len(todo)} stages), longest stage {stages['core_h'].max():.3g} h")
        return 0

    def report(k: int, s: dict[str, Any]) -> None:
        if not args.json:
            print(f"stage {k + 1}/{n} ({s['branch']}) rate {s['rate']:.3g}: "
                  f"S = {s['S']:.4g} +- {s['S_err']:.2g}, T = {s['T']:.4g}, Z = {s['Z']:.3f}, "
                  f"S 5-95 % of records {s['S_q05']:.2g} .. {s['S_q95']:.2g}", flush=True)

    try:
        table = run_ramp(ramp, args.out, settings, progress=not args.json,
                         checkpoint_interval=args.checkpoint_every, on_stage=report)
    except (Interrupted, KeyboardInterrupt) as exc:
        text = f"{exc}; " if isinstance(exc, Interrupted) else "interrupted; "
        print(f"shearjam ramp: {text}continue by running the same command again",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    loop = hysteresis(table)
    from shearjam.analysis.plots import plot_flow_curve

    cfg = ramp.base
    law = f", mu = {cfg.mu:g}" if cfg.contact_law == "frictional" else ""
    figures = plot_flow_curve(table, args.out, title=f"Rate ramp: D = {cfg.dim}, N = {cfg.n}, "
                              f"$\\phi$ = {cfg.phi:g}{law}")
    if args.json:
        print(json.dumps({"flow": table.to_dict(orient="records"),
                          "hysteresis": loop.to_dict(orient="records")}, default=str))
        return 0
    print(f"flow curve: {Path(args.out) / 'flowcurve.csv'}; figure: {figures[0]}")
    if loop.empty:
        print("hysteresis: no rate was visited on both branches (use --and-back)")
    for row in loop.itertuples():
        print(f"hysteresis at rate {row.rate:.3g}: S down {row.down:.4g} +- {row.down_err:.2g}, "
              f"up {row.up:.4g} +- {row.up_err:.2g} (up/down {row.ratio:.3g}, z = {row.z:+.1f}"
              f"{'' if row.converged else '; errors not converged, |z| overstated'})")
    return 0
