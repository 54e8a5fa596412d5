"""``shearjam exponents``: the six critical exponents of the theory for a force law Delta."""

from __future__ import annotations

import argparse
import json

from shearjam import model

HELP = "print the paper's six critical exponents and alpha for contact force k delta^Delta"

EPILOG = """\
The exponents solve the six relations of Otsuki & Hayakawa (2009) numerically; for Delta = 1
they are x_phi = 3, x_gamma = 6/5, y_phi = 1, y_gamma = 2/5, z_phi = 1/2, z_gamma = 1/5.

With --dynamics overdamped (or drag, which becomes overdamped as gammadot -> 0) the
Bagnold limits are replaced by Newtonian ones and omega = D zeta/m is a constant
(z_phi = z_gamma = 0); the relations then leave one exponent free, so --beta (the
Newtonian viscosity exponent, S/gammadot ~ |Phi|^-beta below phi_J) is required:
y_phi = Delta, y_gamma = Delta/(Delta + beta), x_gamma = 1 + y_gamma, x_phi = 2 Delta + beta.

exit status: 0 done, 2 bad input, 130 interrupted.
"""


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "exponents", help=HELP, description=HELP, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--delta", type=float, default=1.0, metavar="DELTA",
                        help="force-law exponent Delta > 0 (1: linear spring, 1.5: Hertz; "
                             "default 1)")
    parser.add_argument("--dynamics", choices=model.DYNAMICS, default=model.DYNAMICS[0],
                        help="the dynamics of the theory (default inertial, the paper's)")
    parser.add_argument("--beta", type=float, default=None,
                        help="Newtonian viscosity exponent, required with --dynamics "
                             "overdamped or drag (the relations leave it free)")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object (delta, the six exponents, alpha and the "
                             "derived exponents) instead of a table")
    parser.set_defaults(func=handler)
    return parser


#: significant digits printed: the relations are solved to about 1e-14 relative, and the digits
#: past that are the solver's rounding (3.4999999999999973 for Delta = 1.5)
DIGITS = 12


def _printed(values: dict[str, float]) -> dict[str, float]:
    return {name: float(f"{value:.{DIGITS}g}") for name, value in values.items()}


def handler(args: argparse.Namespace) -> int:
    from shearjam.analysis.theory import derived_exponents, exponents

    exps = exponents(args.delta, args.dynamics, args.beta)
    values = _printed(exps.as_dict())
    derived = _printed(derived_exponents(exps, args.dynamics))
    if args.json:
        extra = {} if args.dynamics == "inertial" else {"dynamics": args.dynamics,
                                                         "beta": args.beta}
        print(json.dumps({"delta": args.delta, **extra, **values, "derived": derived}))
        return 0
    head = "" if args.dynamics == "inertial" else f", {args.dynamics}, beta = {args.beta:g}"
    print(f"critical exponents for Delta = {args.delta:g}{head}")
    for name, value in values.items():
        print(f"  {name:18s} {value:.6g}")
    print("predicted power laws (exponents)")
    for name, value in derived.items():
        print(f"  {name:18s} {value:.6g}")
    return 0
