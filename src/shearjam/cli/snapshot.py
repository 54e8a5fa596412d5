"""``shearjam snapshot``: a picture of a run's final configuration."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "draw a configuration (run directory, .npz or .gsd) as coloured disks, PNG or PDF"

EPILOG = """\
RUN_DIR_OR_FILE is a directory written by 'shearjam run --out' (its final_state.npz is read),
a final_state.npz, or a .gsd file (its last frame). D = 3 and 4 are drawn as a slab cut by the
plane z = Z (D = 4: z = w = Z): every sphere the plane cuts, as its cross-section.
Colouring by pressure and --forces need the run's force parameters (stored in the .npz, or in a
summary.json beside a .gsd file).

exit status: 0 done, 2 bad input or a damaged file (the message names it), 130
interrupted.
"""


#: ``analysis.snapshot.COLOR_CHOICES`` (named here so that --help imports nothing heavy)
COLOR_CHOICES = ("speed", "pressure", "diameter", "none")


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "snapshot", help=HELP, description=HELP, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("target", metavar="RUN_DIR_OR_FILE", type=Path,
                        help="run directory, final_state.npz or .gsd file")
    parser.add_argument("--color", default="speed", metavar="|".join(COLOR_CHOICES),
                        help="particle colour: peculiar speed (default), contact pressure, "
                        "diameter or none")
    parser.add_argument("--forces", action="store_true",
                        help="draw the contact-force network (width ~ normal force)")
    parser.add_argument("--slice-axis", type=int, default=2, metavar="AXIS",
                        help="D = 3: axis normal to the drawn plane, 2 (x-y, default) or 1 (x-z)")
    parser.add_argument("--slice-center", type=float, default=None, metavar="Z",
                        help="position of the slicing plane in D = 3, 4 (default L/2)")
    parser.add_argument("--slice-width", type=float, default=None, metavar="W",
                        help="slab width in D = 3, 4 (default: the largest diameter)")
    parser.add_argument("--no-images", action="store_true",
                        help="do not draw the periodic images at the box edges")
    parser.add_argument("--dpi", type=int, default=150,
                        help="PNG resolution, 10 to 1200 (default 150)")
    parser.add_argument("--out", metavar="FILE", type=Path, default=None,
                        help="output .png or .pdf (default: RUN_DIR/snapshot.png, or "
                        "<file>_snapshot.png beside a file)")
    parser.set_defaults(func=handler)
    return parser


def default_output(target: Path) -> Path:
    """RUN_DIR/snapshot.png for a directory, FILE_snapshot.png beside a file."""
    return target / "snapshot.png" if target.is_dir() else \
        target.with_name(f"{target.stem}_snapshot.png")


def handler(args: argparse.Namespace) -> int:
    from shearjam.analysis.snapshot import DPI_RANGE, load_configuration, save_snapshot
    from shearjam.errors import ConfigError

    if args.color not in COLOR_CHOICES:
        raise ConfigError(f"--color must be one of {', '.join(COLOR_CHOICES)}; "
                          f"got {args.color!r}")
    lo, hi = DPI_RANGE
    if not lo <= args.dpi <= hi:
        raise ConfigError(f"--dpi must be an integer in [{lo}, {hi}], got {args.dpi}")
    conf = load_configuration(args.target)
    out = args.out if args.out is not None else default_output(args.target)
    path = save_snapshot(conf, out, dpi=args.dpi, color_by=args.color, forces=args.forces,
                         slice_axis=args.slice_axis, slice_center=args.slice_center,
                         slice_width=args.slice_width, images=not args.no_images)
    print(path)
    return 0
