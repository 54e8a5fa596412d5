"""``shearjam run``: one state point from the command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from shearjam.config import EngineSettings, RunConfig
from shearjam.errors import ConfigError, Interrupted

#: exit status of a run stopped by SIGINT/SIGTERM after writing its checkpoint
EXIT_INTERRUPTED = 3

SUMMARY_FIELDS = ("dim", "n", "phi", "rate", "delta", "dt", "seed", "T", "T_err", "S", "S_err",
                  "P", "P_err", "Z", "Z_err", "omega", "omega_err", "energy_balance", "steps",
                  "wall_s", "ns_per_particle_step", "version")


def _diameters(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}")\
            from None


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run", help="simulate one state point and print its steady-state averages",
        description="Shear N frictionless spheres at volume fraction phi and shear rate rate; "
        "print T, S, P, Z, omega with blocking errors and the energy balance.",
    )
    p.add_argument("--dim", type=int, default=2, help="dimension D (2, 3 or 4; default 2)")
    p.add_argument("--n", type=int, default=1000, help="number of particles (default 1000)")
    p.add_argument("--phi", type=float, default=0.80, help="volume fraction (default 0.80)")
    p.add_argument("--rate", type=float, default=1e-4, help="shear rate gammadot (default 1e-4)")
    p.add_argument("--delta", type=float, default=1.0,
                   help="contact exponent: 1 linear (default), 1.5 Hertz")
    p.add_argument("--k", type=float, default=1.0, help="spring constant (default 1)")
    p.add_argument("--eta", type=float, default=1.0, help="dashpot coefficient (default 1)")
    p.add_argument("--dt", type=float, default=0.05, help="time step (default 0.05)")
    p.add_argument("--equil-strain", type=float, default=None,
                   help="transient strain discarded (default max(1, 200 rate))")
    p.add_argument("--strain", type=float, default=None,
                   help="measured strain (default max(2, 500 rate))")
    p.add_argument("--sample-every", type=int, default=10, help="steps between measurements")
    p.add_argument("--seed", type=int, default=0, help="seed of the initial packing")
    p.add_argument("--diameters", type=_diameters, default=None,
                   help="custom mixture diameters, e.g. 1.0,1.4")
    p.add_argument("--fractions", type=_diameters, default=None,
                   help="number fractions of the custom mixture, e.g. 0.5,0.5")
    p.add_argument("--clamp", action="store_true", help="clamp the normal force at zero")
    p.add_argument("--tangential-damping", action="store_true",
                   help="dashpot on the full relative velocity (not only its normal part)")
    p.add_argument("--exclude-rattlers", action="store_true",
                   help="also report the rattler-free coordination number Z_nr")
    p.add_argument("--dynamics", choices=("inertial", "drag", "overdamped"), default="inertial",
                   help="equations of motion: inertial (default), drag (a force -zeta u on "
                   "every particle) or overdamped (u = F/zeta; needs --eta 0)")
    p.add_argument("--zeta", type=float, default=1.0, help="drag coefficient (default 1)")
    engine = p.add_argument_group("engine settings (speed only, not physics)")
    engine.add_argument("--threads", type=int, default=1,
                        help="threads for the kernels (default 1)")
    engine.add_argument("--skin", type=float, default=0.2,
                        help="Verlet-list skin (default 0.2)")
    engine.add_argument("--near-skin", type=float, default=0.01,
                        help="skin of the short list the forces read (default 0.01)")
    engine.add_argument("--max-records", type=int, default=20000,
                        help="most time-series records of the measured strain (default 20000)")
    p.add_argument("--out", type=Path, default=None,
                   help="directory for summary.json, timeseries.h5 and the final configuration")
    p.add_argument("--resume", type=Path, default=None, metavar="DIR",
                   help="continue the interrupted run that was started with --out DIR (its "
                   "stored configuration is used)")
    p.add_argument("--checkpoint-every", type=float, default=300.0, metavar="SECONDS",
                   help="wall time between checkpoints when --out or --resume is given")
    p.add_argument("--checkpoint-strain", type=float, default=None, metavar="STRAIN",
                   help="also checkpoint each time the strain passes a multiple of STRAIN")
    p.add_argument("--trajectory-every", type=int, default=None, metavar="K",
                   help="with --out: append a GSD frame to OUT/trajectory.gsd every K steps")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    p.set_defaults(func=handle)


def config_from_args(args: argparse.Namespace) -> RunConfig:
    fields = dict(dim=args.dim, n=args.n, phi=args.phi, rate=args.rate, delta=args.delta,
                  k=args.k, eta=args.eta, dt=args.dt, equil_strain=args.equil_strain,
                  strain=args.strain, sample_every=args.sample_every, seed=args.seed,
                  clamp=args.clamp, tangential_damping=args.tangential_damping,
                  exclude_rattlers=args.exclude_rattlers, dynamics=args.dynamics,
                  zeta=args.zeta)
    if (args.diameters is None) != (args.fractions is None):
        raise ConfigError("--diameters and --fractions must be given together")
    if args.diameters is not None:
        fields.update(diameters=args.diameters, fractions=args.fractions)
    return RunConfig(**fields)


def settings_from_args(args: argparse.Namespace) -> EngineSettings:
    return EngineSettings(skin=args.skin, near_skin=args.near_skin,
                          max_records=args.max_records, threads=args.threads)


def handle(args: argparse.Namespace) -> int:
    from shearjam.md import checkpoint
    from shearjam.md.engine import simulate

    if args.resume is not None:
        out = args.resume
        ckpt_dir = out / "checkpoint"
        cfg = checkpoint.load_config(ckpt_dir)
    else:
        cfg = config_from_args(args)
        cfg.require_shear()
        out = args.out
        ckpt_dir = out / "checkpoint" if out is not None else None
    settings = settings_from_args(args)
    trajectory = None
    if args.trajectory_every is not None:
        if out is None:
            raise ConfigError("--trajectory-every needs --out DIR (the trajectory goes there)")
        trajectory = out / "trajectory.gsd"
        out.mkdir(parents=True, exist_ok=True)
    try:
        result = simulate(cfg, settings, progress=True, checkpoint_dir=ckpt_dir,
                          checkpoint_interval=args.checkpoint_every,
                          checkpoint_strain=args.checkpoint_strain, trajectory_path=trajectory,
                          trajectory_every=args.trajectory_every or 0)
    except Interrupted as exc:
        print(f"shearjam run: {exc}; continue with: shearjam run --resume {out}",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    if out is not None:
        result.save(out)
    if args.json:
        print(result.to_json())
    else:
        _print_table(result.summary, out)
    return 0


def _print_table(s: dict, out: Path | None) -> None:
    print(f"D = {s['dim']}  N = {s['n']}  phi = {s['phi']}  rate = {s['rate']:g}  "
          f"Delta = {s['delta']}  dt = {s['dt']}  seed = {s['seed']}")
    for key in ("T", "S", "P", "Z", "omega", "mu"):
        n_eff = s["n_eff"].get(key, float("nan"))
        print(f"  {key:6s} = {s[key]:.6g} +- {s[key + '_err']:.2g}   (n_eff {n_eff:.0f})")
    print(f"  energy balance <rate S V>/<Dis> - 1 = {s['energy_balance']:+.3%}")
    print(f"  {s['steps']} steps in {s['wall_s']:.1f} s, "
          f"{s['ns_per_particle_step']:.1f} ns per particle-step")
    if not s["errors_converged"]:
        print("  note: the blocking errors did not reach a plateau; measure a longer strain")
    if out is not None:
        print(f"  written to {out}")
