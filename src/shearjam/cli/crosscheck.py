"""``shearjam crosscheck lammps``: one state point in shearjam and in LAMMPS, side by side."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from shearjam import model
from shearjam.cli.run import add_state_point_options

HELP = "run one state point in shearjam and in LAMMPS and compare T, S, P, Z"

EPILOG = """\
The LAMMPS run starts from shearjam's initial packing for the same configuration and seed
and uses the same model and units (docs/crosscheck.md: the command mapping and where the
two integrators differ). Running it needs the optional extra: pip install ".[lammps]" from a
checkout (or the wheel: pip install "shearjam-VERSION.whl[lammps]").
--write-only DIR writes the data file and input deck only (run them with
'cd DIR && lmp -in in.shearjam'; the series goes to DIR/lammps_series.txt).
Options LAMMPS cannot reproduce (D = 4, Delta other than 1 and 1.5, the clamp together
with tangential damping, a bath, rattler removal) are refused, naming the option.

exit status: 0 done, 2 bad input, LAMMPS not installed or LAMMPS failed, 130 interrupted.
"""
EXIT_STATUS = EPILOG.rpartition("exit status: ")[2].strip()


def register(sub: argparse._SubParsersAction) -> None:
    top = sub.add_parser("crosscheck", help="compare shearjam with another MD code",
                         description="Compare shearjam with another molecular dynamics code.",
                         epilog=f"exit status: {EXIT_STATUS}")
    codes = top.add_subparsers(dest="code", metavar="CODE", required=True)
    p = codes.add_parser("lammps", help=HELP, description=HELP, epilog=EPILOG,
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    add_state_point_options(p, dims="2 or 3",
                            delta_help="contact exponent: 1 linear (default) or 1.5 Hertz")
    p.add_argument("--clamp", action="store_true", default=None,
                   help="clamp the normal force at zero (LAMMPS: limit_damping)")
    p.add_argument("--tangential-damping", action="store_true", default=None,
                   help="dashpot on the full relative velocity (LAMMPS: tangential "
                   "linear_nohistory 1 1e20)")
    # accepted so that the refusal can name them, like every other shearjam option
    p.add_argument("--exclude-rattlers", action="store_true", default=None,
                   help=argparse.SUPPRESS)
    p.add_argument("--dynamics", choices=model.DYNAMICS, default=None,
                   help=argparse.SUPPRESS)
    p.add_argument("--zeta", type=float, default=None, help=argparse.SUPPRESS)
    p.add_argument("--lammps-dt", type=float, default=None,
                   help="LAMMPS's time step, at most --dt (default: the same as --dt)")
    p.add_argument("--threads", type=int, default=1,
                   help="threads of the shearjam run (default 1; LAMMPS runs serially)")
    p.add_argument("--dir", type=Path, default=None,
                   help="directory for the LAMMPS files (default: a new temporary one, kept)")
    p.add_argument("--write-only", type=Path, default=None, metavar="DIR",
                   help="only write the LAMMPS data file and deck into DIR, run nothing")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.set_defaults(func=handle)


def handle(args: argparse.Namespace) -> int:
    import tempfile

    from shearjam.cli.run import config_from_args
    from shearjam.config import EngineSettings
    from shearjam.crosscheck import lammps
    from shearjam.errors import ConfigError

    cfg = config_from_args(args)
    lammps.check_mappable(cfg)
    if args.write_only is not None:
        if args.dir is not None:
            raise ConfigError("--write-only DIR and --dir are exclusive: give one")
        inputs = lammps.write_inputs(cfg, args.write_only, args.lammps_dt)
        if args.json:
            print(json.dumps({"data": str(inputs.data), "deck": str(inputs.deck),
                              "series": str(inputs.series), "lammps_dt": inputs.dt}))
        else:
            print(f"wrote {inputs.data} and {inputs.deck}; run them with: "
                  f"cd {inputs.directory} && lmp -in {inputs.deck.name}")
        return 0
    settings = EngineSettings(threads=args.threads)
    directory = args.dir or Path(tempfile.mkdtemp(prefix="shearjam-lammps-"))
    comparison = lammps.compare(cfg, directory, lammps_dt=args.lammps_dt, settings=settings,
                                progress=not args.json)
    if args.json:
        print(json.dumps(comparison.to_dict()))
    else:
        print(comparison.table())
        print(f"  LAMMPS files in {directory}", file=sys.stderr)
    return 0
