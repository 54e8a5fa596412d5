"""``shearjam ramp``: a flow curve at fixed phi, each rate starting from the last one's state."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from shearjam import model
from shearjam.errors import ConfigError, Interrupted

HELP = "sweep the shear rate down (and back up) at fixed phi, each stage continuing the last"

EPILOG = """\
Stage 0 starts from a fresh packing at the first rate; every later stage continues the final
state of the one before (positions, velocities, spins, contact springs, Lees-Edwards offset)
at its own rate. With --and-back the ramp returns through the same rates, and the summary
compares the two branches rate by rate: a continuous rheology gives the same S on both
(|z| ~ 1), a discontinuous one a hysteresis loop.

With --from DIR stage 0 continues the end state saved in DIR (a finished stage of another
ramp) instead of a fresh packing, in DIR's configuration: for example, hold the state a
ramp reached at 1e-5 at 1e-4 for a long strain, to see whether the stress relaxes to that of
the way down.

With --seeds S1,S2,... the same ramp runs from each seed's packing into OUT/seed-S, and
the summary adds the test pooled over them: the paired difference S_up - S_down per rate,
with its error from the scatter between the seeds (at least the one the blocking errors
give: a few seeds can agree by chance).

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
  shearjam ramp --contact-law frictional --mu 1 --phi 0.80 --rates 1e-3,1e-4,1e-5 --and-back \\
      --seeds 0,1,2 --out ramps-mu1          # three packings, pooled hysteresis test
  shearjam ramp --from ramp1/stage-02 --rates 1e-4 --strain 20 --out hold1

exit status: 0 done, 2 bad input or an unusable OUT, 3 interrupted (the stage in progress
keeps its checkpoint: run the same command again), 1 an internal error.
"""


def register(sub: argparse._SubParsersAction) -> None:
    from shearjam.cli.run import (
        add_engine_options,
        add_model_options,
        add_state_point_options,
        comma_floats,
        directory_path,
    )

    p = sub.add_parser("ramp", help=HELP, description=HELP + ".", epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rates", type=comma_floats, required=True, metavar="R1,R2,...",
                   help="the shear rates of the stages, in the order they run")
    p.add_argument("--and-back", action="store_true",
                   help="after the last rate, return through the same rates to the first")
    p.add_argument("--out", type=directory_path, required=True, metavar="OUT",
                   help="directory of the ramp (new or empty, or this ramp's to continue it)")
    p.add_argument("--from", dest="origin", type=Path, default=None, metavar="DIR",
                   help="start stage 0 from the end state saved in DIR (a finished stage-KK/ "
                   "of another ramp) instead of a fresh packing; the configuration is DIR's, "
                   "with only --equil-strain, --strain and --sample-every to change")
    add_state_point_options(p, dims="2, 3 or 4", rate=False)
    add_model_options(p)
    add_engine_options(p)
    p.add_argument("--checkpoint-every", type=float, default=300.0, metavar="SECONDS",
                   help="wall time between checkpoints of the stage in progress (default 300)")
    p.add_argument("--seeds", type=_seeds, default=None, metavar="S1,S2,...",
                   help="one ramp per seed (independent packings), each in OUT/seed-S, and "
                   "the hysteresis test pooled over them, with errors from their scatter")
    p.add_argument("--dry-run", action="store_true",
                   help="print the stages with their steps, estimated core-hours and (for an "
                   "existing OUT) status, and run nothing")
    p.add_argument("--json", action="store_true",
                   help="print the flow table and the hysteresis test as one JSON object")
    p.set_defaults(func=handle)


def _seeds(text: str) -> tuple[int, ...]:
    try:
        seeds = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integer seeds, e.g. 0,1,2, got {text!r}") from None
    if len(set(seeds)) != len(seeds) or not seeds:
        raise argparse.ArgumentTypeError(f"expected distinct seeds, got {text!r}")
    return seeds


def handle(args: argparse.Namespace) -> int:
    from shearjam.cli.run import EXIT_INTERRUPTED, config_from_args, settings_from_args
    from shearjam.md.backend import check_backend
    from shearjam.ramp import Ramp, hysteresis, pooled_hysteresis, run_ramp

    if not (math.isfinite(args.checkpoint_every) and args.checkpoint_every > 0):
        raise ConfigError(f"--checkpoint-every must be a number of seconds > 0, got "
                          f"{args.checkpoint_every:g}")
    if args.threads is not None and args.threads < 1:
        raise ConfigError(f"--threads must be an integer >= 1, got {args.threads}")
    if args.seeds is not None and args.seed is not None:
        raise ConfigError("give --seed (one ramp) or --seeds (one ramp per seed), not both")
    out = Path(args.out)
    if args.origin is not None:
        ramps = [(_from_origin(args), out)]
    else:
        base = config_from_args(args)
        make = Ramp.there_and_back if args.and_back else Ramp
        if args.seeds is None:
            ramps = [(make(base, args.rates), out)]
        else:  # one ramp per packing, each in its own directory
            ramps = [(make(base.replace(seed=seed), args.rates), out / f"seed-{seed}")
                     for seed in args.seeds]
    settings = settings_from_args(args)
    for ramp, _ in ramps:
        check_backend(settings.backend, ramp.base)
    if args.dry_run:
        return _dry_run(ramps, args.json)
    tables = []
    for ramp, where in ramps:
        n = len(ramp.rates)

        def report(k: int, s: dict[str, Any], n: int = n, seed: int = ramp.base.seed) -> None:
            if not args.json:
                print(f"seed {seed} stage {k + 1}/{n} ({s['branch']}) rate {s['rate']:.3g}: "
                      f"S = {s['S']:.4g} +- {s['S_err']:.2g}, T = {s['T']:.4g}, "
                      f"Z = {s['Z']:.3f}, S 5-95 % of records {s['S_q05']:.2g} .. "
                      f"{s['S_q95']:.2g}", flush=True)

        try:
            table = run_ramp(ramp, where, settings, progress=not args.json,
                             checkpoint_interval=args.checkpoint_every, on_stage=report)
        except (Interrupted, KeyboardInterrupt) as exc:
            text = f"{exc}; " if isinstance(exc, Interrupted) else "interrupted; "
            print(f"shearjam ramp: {text}continue by running the same command again",
                  file=sys.stderr)
            return EXIT_INTERRUPTED
        _figure(ramp, table, where)
        tables.append((ramp.base.seed, where, table))
    pooled = pooled_hysteresis([t for _, _, t in tables])
    if args.json:
        result: dict[str, Any] = {str(seed): {
            "out": str(where), "flow": table.to_dict(orient="records"),
            "hysteresis": hysteresis(table).to_dict(orient="records")}
            for seed, where, table in tables}
        if args.seeds is None:
            result = result[str(tables[0][0])]
            result.pop("out")
        else:
            result = {"ramps": result, "pooled": pooled.to_dict(orient="records")}
        print(json.dumps(result, default=str))
        return 0
    for seed, where, table in tables:
        print(f"seed {seed}: flow curve {where / 'flowcurve.csv'}, figure "
              f"{where / 'flowcurve.png'}")
        loop = hysteresis(table)
        if loop.empty and len(table) == 1:  # a hold: is it steady?
            z = table["S_halves_z"].iloc[0]
            print(f"stationarity: S of the second half of the measured window against the "
                  f"first, z = {z:+.1f} (|z| above 3: still drifting; the strain trace shows "
                  "how)")
        elif loop.empty:
            print("hysteresis: no rate was visited on both branches (use --and-back)")
        for row in loop.itertuples():
            print(f"hysteresis at rate {row.rate:.3g}: S down {row.down:.4g} +- "
                  f"{row.down_err:.2g}, up {row.up:.4g} +- {row.up_err:.2g} "
                  f"(up/down {row.ratio:.3g}, z = {row.z:+.1f}"
                  f"{'' if row.converged else '; errors not converged, |z| overstated'})")
    for row in pooled.itertuples():
        print(f"pooled over {row.ramps} seeds at rate {row.rate:.3g}: S down {row.down:.4g}, "
              f"up {row.up:.4g}, up - down {row.diff:.3g} +- {row.diff_err:.2g} "
              f"(z = {row.z:+.1f}, error from the seed scatter, at least the blocking errors')")
    return 0


def _from_options() -> tuple[str, ...]:
    """The stage options that may go with --from: the continuable fields but the rate
    (--rates sets it); the rest of the configuration is the origin's."""
    from shearjam.md.engine import CONTINUABLE_FIELDS

    return tuple(f for f in CONTINUABLE_FIELDS if f != "rate")


def _from_origin(args: argparse.Namespace) -> Any:
    """The ramp of ``--from DIR``: DIR's configuration, the stage options given, the rates."""
    from shearjam.cli.run import CONFIG_OPTIONS
    from shearjam.ramp import Ramp

    allowed = _from_options()
    physics = list(CONFIG_OPTIONS)
    clash = [name for name in physics if name not in allowed
             and getattr(args, name, None) not in (None, False)]
    if args.seeds is not None:
        clash.append("seeds")
    if clash:
        raise ConfigError("with --from the configuration is the origin's: "
                          + ", ".join("--" + c.replace("_", "-") for c in clash)
                          + " cannot be given (allowed: --rates, --and-back, "
                          + ", ".join("--" + c.replace("_", "-") for c in allowed) + ")")
    changes = {name: getattr(args, name) for name in allowed
               if getattr(args, name, None) is not None}
    return Ramp.from_origin(args.origin, args.rates, args.and_back, **changes)


def _figure(ramp: Any, table: Any, where: Path) -> None:
    """The flow curve and the strain trace (its table too) of a finished ramp."""
    from shearjam.analysis.plots import plot_flow_curve, plot_strain_trace
    from shearjam.ramp import TRACE, strain_trace, write_table

    cfg = ramp.base
    law = f", {cfg.contact_law}, mu = {cfg.mu:g}" if model.has_rotations(cfg.contact_law) else ""
    title = (f"Rate ramp: D = {cfg.dim}, N = {cfg.n}, $\\phi$ = {cfg.phi:g}{law}, "
             f"seed {cfg.seed}")
    plot_flow_curve(table, where, title=title)
    trace = strain_trace(where)
    write_table(trace, where / TRACE)
    plot_strain_trace(trace, where, title=title)


def _dry_run(ramps: list[tuple[Any, Path]], as_json: bool) -> int:
    import pandas as pd

    from shearjam.ramp import plan

    stages = pd.concat([plan(ramp, where if where.is_dir() else None).assign(
        seed=ramp.base.seed) for ramp, where in ramps], ignore_index=True)
    if as_json:
        print(json.dumps(stages.to_dict(orient="records")))
        return 0
    print(stages.to_string(index=False, formatters={"core_h": "{:.3g}".format,
                                                    "rate": "{:.3g}".format}))
    todo = stages[stages["status"] != "done"]
    print(f"{len(ramps)} ramp(s) of {len(ramps[0][0].rates)} stages: "
          f"{todo['core_h'].sum():.3g} core-hours to run ({len(todo)} stages), longest stage "
          f"{stages['core_h'].max():.3g} h")
    return 0
