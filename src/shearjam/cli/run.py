"""``shearjam run``: one state point from the command line."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Any

from shearjam import _signals, model
from shearjam._files import storage_error
from shearjam.config import EngineSettings, RunConfig
from shearjam.errors import ConfigError, Interrupted, RunDirError

#: exit status of a run stopped by SIGINT/SIGTERM (its checkpoint, if any, kept)
EXIT_INTERRUPTED = 3

#: the RunConfig fields that are options (None in the parser when not given, so that --resume
#: can tell which were; a field not given keeps the RunConfig default)
CONFIG_OPTIONS = tuple(f.name for f in dataclasses.fields(RunConfig) if f.init)
#: the EngineSettings fields that are options (--threads and --backend apart: see
#: ``settings_from_args``)
SETTINGS_OPTIONS = ("skin", "near_skin", "max_records")
#: options --resume takes (the run's own configuration and files are fixed); the help, the
#: refusal and the README list these
RESUME_OPTIONS = ("threads", "backend", "checkpoint_every", "checkpoint_strain",
                  "trajectory_every", "json")


def _flags(names: tuple[str, ...] | list[str]) -> str:
    """--a, --b and --c"""
    flags = ["--" + name.replace("_", "-") for name in names]
    return flags[0] if len(flags) == 1 else ", ".join(flags[:-1]) + " and " + flags[-1]


def default(name: str) -> Any:
    """The default of a RunConfig or EngineSettings field (for the options' help)."""
    for cls in (RunConfig, EngineSettings):
        for f in dataclasses.fields(cls):
            if f.name == name:
                return f.default
    raise KeyError(name)


def _choices(names: tuple[str, ...], first_default: str) -> str:
    """a (default), b or c"""
    words = [f"{n} (default)" if n == first_default else n for n in names]
    return ", ".join(words[:-1]) + " or " + words[-1]


DEFAULT_CHECKPOINT_EVERY = 300.0
#: |halves_z| above which the table warns that the measured window is not stationary
HALVES_Z_WARN = 3.0

EPILOG = f"""\
With --out DIR the directory must be new, empty, or one written by shearjam run (--force
writes into any directory, replacing the run there); it is locked while the run writes
(a second run on it is refused). Rerunning the same command continues an interrupted run
from its checkpoint; DIR/run.json says "complete" once every result file is written.
--resume DIR continues the run stored in DIR with its stored configuration and options;
only {_flags(RESUME_OPTIONS)} may be given with it (--trajectory-every unchanged; a
checkpoint of either backend resumes on either; another --threads is recorded and told, as
the trajectory from there on differs in the last digits).

exit status: 0 done (or already finished), 2 bad input, an unusable --out or a damaged
file (the message names it), 3 interrupted by SIGINT/SIGTERM (the checkpoint is kept:
continue with the printed command), 1 an internal error.
"""


def directory_path(text: str) -> Path:
    """An argparse type: a directory path, not empty (Path("") would be the current one)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a directory, got an empty path")
    return Path(text)


def comma_floats(text: str) -> tuple[float, ...]:
    """An argparse type: comma-separated numbers, e.g. 1.0,1.4 (--diameters, ramp --rates)."""
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}")\
            from None


def add_state_point_options(p: argparse.ArgumentParser, dims: str,
                            delta_help: str = "contact exponent: 1 linear (default), 1.5 Hertz",
                            rate: bool = True) -> None:
    """The options of one state point's geometry, contact law, time step and strains
    (shared by ``run``, ``ramp`` and ``crosscheck``; ``ramp`` has its rates instead of
    ``--rate``); each defaults to None = the RunConfig default."""
    def option(name: str, kind: type, text: str) -> None:
        p.add_argument("--" + name.replace("_", "-"), type=kind, default=None,
                       help=f"{text} (default {default(name):g})")

    option("dim", int, f"dimension D, {dims}")
    option("n", int, "number of particles")
    option("phi", float, "volume fraction")
    if rate:
        option("rate", float, "shear rate gammadot")
    p.add_argument("--delta", type=float, default=None, help=delta_help)
    option("k", float, "spring constant")
    option("eta", float, "dashpot coefficient")
    option("dt", float, "time step")
    p.add_argument("--equil-strain", type=float, default=None,
                   help="transient strain discarded (default max(1, 200 rate))")
    p.add_argument("--strain", type=float, default=None,
                   help="measured strain (default max(2, 500 rate))")
    option("sample_every", int, "steps between measurements")
    option("seed", int, "seed of the initial packing")
    p.add_argument("--diameters", type=comma_floats, default=None,
                   help="custom mixture diameters, e.g. 1.0,1.4")
    p.add_argument("--fractions", type=comma_floats, default=None,
                   help="number fractions of the custom mixture, e.g. 0.5,0.5")


def add_model_options(p: argparse.ArgumentParser) -> None:
    """The options of the model beyond the state point: force options, dynamics, friction
    (shared by ``run`` and ``ramp``)."""
    p.add_argument("--clamp", action="store_true", default=None,
                   help="clamp the normal force at zero")
    p.add_argument("--tangential-damping", action="store_true", default=None,
                   help="dashpot on the full relative velocity (not only its normal part)")
    p.add_argument("--exclude-rattlers", action="store_true", default=None,
                   help="also report the rattler-free coordination number Z_nr")
    add_dynamics_option(p)
    p.add_argument("--zeta", type=float, default=None,
                   help=f"drag coefficient (default {default('zeta'):g})")
    p.add_argument("--contact-law", choices=model.CONTACT_LAWS, default=None,
                   help="; ".join(f"{law.name}: {law.help}" for law in model.LAWS.values()))
    for par in model.LAW_PARAMS.values():  # the laws' own parameters (model.LAWS)
        owners = " and ".join(law.name for law in model.LAWS.values() if par in law.params)
        if par.choices:
            p.add_argument("--" + par.name.replace("_", "-"), choices=par.choices,
                           default=None, help=f"{par.help} ({owners}; default "
                           f"{par.default})")
        else:
            p.add_argument("--" + par.name.replace("_", "-"), type=float, default=None,
                           help=f"{par.help}, in {par.range_text} ({owners}; default "
                           f"{par.default:g})")


def add_dynamics_option(p: argparse.ArgumentParser) -> None:
    """--dynamics (``run``, ``ramp``, ``crosscheck``)."""
    p.add_argument("--dynamics", choices=model.DYNAMICS, default=None,
                   help="equations of motion: " + _choices(model.DYNAMICS, default("dynamics"))
                   + " (drag: a force -zeta u on every particle; overdamped: u = F/zeta, "
                   "needs --eta 0)")


def add_engine_options(p: argparse.ArgumentParser) -> None:
    """The engine settings, which change speed and not physics (``run``, ``ramp``)."""
    engine = p.add_argument_group("engine settings (speed only, not physics)")
    engine.add_argument("--threads", type=int, default=1,
                        help=f"threads for the kernels (default {default('threads')})")
    add_backend_option(engine)
    engine.add_argument("--skin", type=float, default=None,
                        help=f"Verlet-list skin (default {default('skin')})")
    engine.add_argument("--near-skin", type=float, default=None,
                        help=f"skin of the short list the forces read (default "
                        f"{default('near_skin')})")
    engine.add_argument("--max-records", type=int, default=None,
                        help=f"most time-series records of the measured strain (default "
                        f"{default('max_records')})")


def add_backend_option(p: Any) -> None:
    """--backend (``run``, ``ramp``, ``sweep``)."""
    p.add_argument("--backend", choices=model.BACKEND_CHOICES, default=None,
                   help="what advances the run: " + _choices(model.BACKEND_CHOICES,
                                                             default("backend"))
                   + " (cpu: numba; cuda: a GPU; auto: per point, the first of "
                   + ", ".join(model.AUTO_ORDER) + " that runs here and supports it)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run", help="simulate one state point and print its steady-state averages",
        description="Shear N frictionless spheres at volume fraction phi and shear rate rate; "
        "print T, S, P, Z, omega with blocking errors and the energy balance.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_state_point_options(p, dims="2, 3 or 4")
    add_model_options(p)
    add_engine_options(p)
    p.add_argument("--out", type=directory_path, default=None,
                   help="directory for summary.json, timeseries.h5 and the final configuration")
    p.add_argument("--resume", type=directory_path, default=None, metavar="DIR",
                   help="continue the interrupted run that was started with --out DIR (its "
                   "stored configuration is used)")
    p.add_argument("--force", action="store_true",
                   help="with --out: write into DIR even if it holds other files or another "
                   "run (that run's results, checkpoint and trajectory are removed)")
    p.add_argument("--checkpoint-every", type=float, default=None, metavar="SECONDS",
                   help="wall time between checkpoints when --out or --resume is given "
                   "(default 300)")
    p.add_argument("--checkpoint-strain", type=float, default=None, metavar="STRAIN",
                   help="also checkpoint each time the strain passes a multiple of STRAIN")
    p.add_argument("--trajectory-every", type=int, default=None, metavar="K",
                   help="with --out: append a GSD frame to OUT/trajectory.gsd every K steps")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    p.add_argument("--dry-run", action="store_true",
                   help="check the configuration, print its steps and estimated cost; run "
                   "nothing")
    # None: not given, so that --resume keeps the threads the run was started with
    p.set_defaults(func=handle, threads=None)


def _given(args: argparse.Namespace, name: str) -> bool:
    return getattr(args, name, None) not in (None, False)


def config_from_args(args: argparse.Namespace) -> RunConfig:
    """The RunConfig of the options given (the others at their defaults)."""
    given = {name: getattr(args, name) for name in CONFIG_OPTIONS
             if getattr(args, name, None) is not None}
    if ("diameters" in given) != ("fractions" in given):
        raise ConfigError("--diameters and --fractions must be given together")
    return RunConfig(**given)


def settings_from_args(args: argparse.Namespace) -> EngineSettings:
    """The EngineSettings of the options given (the others at their defaults)."""
    given = {name: getattr(args, name) for name in (*SETTINGS_OPTIONS, "threads", "backend")
             if getattr(args, name, None) is not None}
    return EngineSettings(**given)


def _check_run_options(args: argparse.Namespace) -> None:
    """The options of the run driver, checked before any work."""
    every = args.checkpoint_every
    if every is not None and not (math.isfinite(every) and every > 0):
        raise ConfigError(f"--checkpoint-every must be a number of seconds > 0, got {every:g}")
    strain = args.checkpoint_strain
    if strain is not None and not (math.isfinite(strain) and strain > 0):
        raise ConfigError(f"--checkpoint-strain must be a strain > 0, got {strain:g}")
    if args.trajectory_every is not None and args.trajectory_every < 1:
        raise ConfigError(f"--trajectory-every must be an integer >= 1, got "
                          f"{args.trajectory_every}")
    if args.threads is not None and args.threads < 1:
        raise ConfigError(f"--threads must be an integer >= 1, got {args.threads}")


def handle(args: argparse.Namespace) -> int:
    from shearjam.config import check_memory
    from shearjam.md.backend import check_backend

    _check_run_options(args)
    if args.resume is not None:
        return _resume(args)
    cfg = config_from_args(args)
    cfg.require_shear()
    settings = settings_from_args(args)
    settings.check_for(cfg)
    check_memory(cfg, settings)
    check_backend(settings.backend, cfg)
    if args.dry_run:
        return _dry_run(cfg, settings, args.json)
    if args.out is None:
        if args.trajectory_every is not None:
            raise ConfigError("--trajectory-every needs --out DIR (the trajectory goes there)")
        if args.force:
            raise ConfigError("--force applies to --out DIR only")
        return _execute(None, cfg, settings, _options(args, None), args)
    from shearjam.rundir import RunDir

    rd = RunDir(args.out)
    if not args.force and rd.path.is_dir() and rd.is_complete() \
            and _existing_run(rd)[1] == cfg:
        return _already_finished(rd, args)  # nothing to write: no lock (a read-only mount)
    with rd.open(force=args.force):
        if args.force:
            rd.clear()
        status, stored = _existing_run(rd)
        if stored is not None and stored != cfg:
            raise RunDirError(
                f"--out {rd.path} holds a{' finished' if status == 'complete' else 'n unfinished'}"
                " run of another configuration; choose another directory, or add --force to "
                "replace it")
        if status == "complete":
            return _already_finished(rd, args)
        options = _options(args, _stored_options(rd))
        return _execute(rd, cfg, settings, options, args)


def _dry_run(cfg: RunConfig, settings: EngineSettings, as_json: bool) -> int:
    """The run's size and its single-core cost at the sweep's default speeds."""
    from shearjam.campaign.sweep import point_cost_s

    seconds = point_cost_s(cfg)
    plan = {"n": cfg.n, "dim": cfg.dim, "equil_steps": cfg.equil_steps,
            "steps": cfg.total_steps, "particle_steps": cfg.n * cfg.total_steps,
            "estimated_core_s": seconds, "threads": settings.threads}
    if as_json:
        print(json.dumps(plan))
        return 0
    print(f"{cfg.total_steps} steps ({cfg.equil_steps} of them the transient) of N = {cfg.n} "
          f"in D = {cfg.dim}: about {seconds:.3g} core-seconds ({seconds / 3600:.3g} "
          "core-hours) at the default speeds, before the kernels compile on a first run "
          "(about 40 s); nothing was run")
    return 0


def _existing_run(rd: Any) -> tuple[str | None, RunConfig | None]:
    """(status, configuration) of the run already in ``rd``: (None, None) when empty."""
    from shearjam.md import checkpoint

    marker = rd.marker()
    if marker is not None:
        try:
            return marker["status"], RunConfig.from_dict(marker["config"])
        except (ConfigError, TypeError, ValueError) as exc:
            raise RunDirError(f"{rd.marker_path} holds an unreadable configuration ({exc}); "
                              "add --force to start the run over") from None
    if (rd.checkpoint_dir / checkpoint.FILENAME).is_file():  # a directory of shearjam 0.1
        return "running", checkpoint.load_config(rd.checkpoint_dir)
    summary = rd.path / "summary.json"
    if summary.is_file():
        with contextlib.suppress(OSError, ValueError, TypeError, KeyError, ConfigError):
            return "complete", RunConfig.from_dict(json.loads(summary.read_text())["config"])
        raise RunDirError(f"--out {rd.path} holds a summary.json of unknown origin; choose "
                          "another directory or add --force to replace it")
    return None, None


def _stored_threads(rd: Any) -> int | None:
    """The threads the run in ``rd`` last ran with (None: not recorded)."""
    settings = (_stored_options(rd) or {}).get("settings")
    threads = settings.get("threads") if isinstance(settings, dict) else None
    return threads if isinstance(threads, int) and threads >= 1 else None


def _stored_options(rd: Any) -> dict[str, Any] | None:
    marker = rd.marker()
    options = marker.get("options") if marker is not None else None
    return options if isinstance(options, dict) else None


def _options(args: argparse.Namespace, stored: dict[str, Any] | None) -> dict[str, Any]:
    """The run driver's options: given ones, else the stored run's, else the defaults. The
    trajectory interval of a run in progress cannot change (its frames would not match)."""
    stored = stored or {}
    traj = stored.get("trajectory_every")
    if args.trajectory_every is not None and traj is not None and args.trajectory_every != traj:
        raise ConfigError(f"the run was started with --trajectory-every {traj}; it cannot "
                          f"continue with {args.trajectory_every} (its frames would not match)")
    every = args.checkpoint_every or stored.get("checkpoint_every") or DEFAULT_CHECKPOINT_EVERY
    return {"trajectory_every": args.trajectory_every or traj,
            "checkpoint_every": float(every),
            "checkpoint_strain": args.checkpoint_strain or stored.get("checkpoint_strain")}


def _resume(args: argparse.Namespace) -> int:
    from shearjam.md import checkpoint
    from shearjam.rundir import RunDir

    fixed = [name for name in (*CONFIG_OPTIONS, *SETTINGS_OPTIONS, "force", "dry_run")
             if _given(args, name)]
    if args.out is not None and Path(args.out).absolute() != Path(args.resume).absolute():
        fixed.insert(0, "out")
    if fixed:
        flags = ", ".join("--" + name.replace("_", "-") for name in fixed)
        raise ConfigError(
            f"--resume {args.resume} continues the run stored there with its own configuration "
            f"and files; it takes only {_flags(RESUME_OPTIONS)} (--trajectory-every "
            f"unchanged), not {flags}; start a new run with --out instead")
    rd = RunDir(args.resume)
    if not rd.path.is_dir():
        raise RunDirError(f"--resume {rd.path}: there is no such directory")
    if not rd.is_run_dir():
        raise RunDirError(f"--resume {rd.path}: not a directory written by shearjam run (no "
                          "run.json, no checkpoint); --resume continues a run started with "
                          "shearjam run --out DIR")
    with rd.open():
        marker = rd.marker()
        if marker is not None and marker["status"] == "complete":
            return _already_finished(rd, args)
        threads = args.threads or _stored_threads(rd) or 1
        settings = EngineSettings(threads=threads, backend=args.backend or "cpu")
        if (rd.checkpoint_dir / checkpoint.FILENAME).is_file():
            cfg = checkpoint.load_config(rd.checkpoint_dir)
        elif marker is not None:
            _status, cfg = _existing_run(rd)
            print(f"shearjam run: {rd.path} has no checkpoint yet; starting its run from the "
                  "beginning", file=sys.stderr)
            with contextlib.suppress(ConfigError, TypeError, ValueError):
                settings = EngineSettings.from_dict(
                    {**((marker.get("options") or {}).get("settings") or {}),
                     "threads": threads, "backend": args.backend or "cpu"})
        else:
            raise RunDirError(f"--resume {rd.path}: no run to continue there (no run.json and "
                              "no checkpoint); start one with --out")
        from shearjam.md.backend import check_backend

        check_backend(settings.backend, cfg)
        return _execute(rd, cfg, settings, _options(args, _stored_options(rd)), args)


def _threads_history(rd: Any, threads: int) -> list[int]:
    """The thread counts the run in ``rd`` has run with, ``threads`` last; a change is told:
    the sums of the force loop then go in another order, so the trajectory from the resume
    on differs in the last digits from one run throughout with the first count."""
    stored = _stored_options(rd) or {}
    history = [t for t in stored.get("threads_history") or [] if isinstance(t, int)]
    before = history[-1] if history else _stored_threads(rd)
    if before is not None and not history:
        history = [before]
    if before is not None and before != threads:
        print(f"shearjam run: note: {rd.path} ran with {before} thread(s) and continues with "
              f"{threads}: the trajectory from here on differs in the last digits from a run "
              f"with {before} throughout (the statistics do not); recorded in "
              f"{rd.marker_path}", file=sys.stderr)
    return history if history and history[-1] == threads else [*history, threads]


def _already_finished(rd: Any, args: argparse.Namespace) -> int:
    problems = rd.verify() if rd.marker() is not None else []
    if problems:
        raise RunDirError(f"{rd.path} holds a finished run, but {problems[0]}; add --force "
                          "to run it again")
    print(f"shearjam run: {rd.path} already holds this finished run; nothing was run "
          f"(results in {rd.path / 'summary.json'}; --force runs it again)", file=sys.stderr)
    if args.json:
        try:
            print(json.dumps(json.loads((rd.path / "summary.json").read_text())))
        except (OSError, ValueError) as exc:
            raise RunDirError(f"{rd.path / 'summary.json'} is unreadable ({exc}); add "
                              "--force to run it again") from None
    return 0


def _execute(rd: Any, cfg: RunConfig, settings: EngineSettings, options: dict[str, Any],
             args: argparse.Namespace) -> int:
    from shearjam.md.engine import simulate

    if rd is not None:
        options = {**options, "threads_history": _threads_history(rd, settings.threads)}
        rd.start(cfg.to_dict(), {**options, "settings": settings.to_dict()})
        out, ckpt_dir = rd.path, rd.checkpoint_dir
    else:
        out = ckpt_dir = None
    every = options["trajectory_every"]
    again = f"shearjam run --resume {out}"
    try:
        result = simulate(cfg, settings, progress=True, checkpoint_dir=ckpt_dir,
                          checkpoint_interval=options["checkpoint_every"],
                          checkpoint_strain=options["checkpoint_strain"],
                          trajectory_path=out / "trajectory.gsd" if every else None,
                          trajectory_every=every or 0)
    except (Interrupted, KeyboardInterrupt) as exc:
        if out is None:
            print("shearjam run: interrupted (nothing is kept without --out)", file=sys.stderr)
        elif (ckpt_dir / "checkpoint.npz").is_file():
            text = f"{exc}; " if isinstance(exc, Interrupted) else "interrupted; "
            print(f"shearjam run: {text}continue with: {again}", file=sys.stderr)
        else:
            print(f"shearjam run: interrupted before the first checkpoint; start again with: "
                  f"{again}", file=sys.stderr)
        return EXIT_INTERRUPTED
    try:
        with _signals.Deferred() as deferred:
            if rd is not None:
                try:
                    paths = result.save(out)
                except OSError as exc:  # a full disk: the end state is in the checkpoint
                    rd.clean_tmp()  # the half-written results take no space
                    raise storage_error(exc, out, "the run's end state is kept in "
                                        f"{ckpt_dir}, from which the results are written "
                                        "again") from None
                # the trajectory is a result too: its checksum goes into run.json
                rd.complete([*paths, rd.trajectory_path] if every else paths)
    except KeyboardInterrupt:  # only where signals cannot be deferred (not the main thread)
        print(f"shearjam run: interrupted during the final write; the final checkpoint is "
              f"kept: write the results with: {again}", file=sys.stderr)
        return EXIT_INTERRUPTED
    if args.json:
        print(result.to_json())
    else:
        _print_table(result.summary, out)
    if deferred.caught is not None:
        print(f"shearjam run: signal {deferred.caught} came during the final write; the "
              f"results were completed first ({out / 'run.json'} says complete)",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0


def _print_table(s: dict, out: Path | None) -> None:
    print(f"D = {s['dim']}  N = {s['n']}  phi = {s['phi']}  rate = {s['rate']:g}  "
          f"Delta = {s['delta']}  dt = {s['dt']}  seed = {s['seed']}")
    for key in ("T", "S", "P", "Z", "omega", "viscosity"):
        value, err = s[key], s[key + "_err"]
        if not math.isfinite(value):  # omega of a gas (T = 0): undefined, not a number
            print(f"  {key:9s} = n/a")
        elif err == 0 and value == 0:  # nothing moved or touched: no samples to count
            print(f"  {key:9s} = 0 (every record)")
        else:
            n_eff = s["n_eff"].get(key, float("nan"))
            print(f"  {key:9s} = {value:.6g} +- {err:.2g}   (n_eff {n_eff:.0f})")
    if model.has_rotations(s.get("contact_law", model.DEFAULT_LAW)):
        print(f"  {s['contact_law']}, mu = {s['mu']:g}: sliding fraction = "
              f"{s['sliding_fraction']:.4g} +- {s['sliding_fraction_err']:.2g}, mean spin "
              f"omega_z = {s['omega_z']:.4g} +- {s['omega_z_err']:.2g} (vorticity/2 = "
              f"{-s['rate'] / 2:.4g})")
        print(f"  energy balance <-rate P_yx V>/<Dis> - 1 = {s['energy_balance']:+.3%}")
    elif math.isfinite(s["energy_balance"]):
        print(f"  energy balance <rate S V>/<Dis> - 1 = {s['energy_balance']:+.3%}")
    else:
        print("  energy balance: n/a (no dissipation: no contacts)")
    resumed = s["resumed_from_step"]
    session = f" (this session, resumed at step {resumed})" if resumed else ""
    speed = s["ns_per_particle_step"]  # NaN when every step was in the untimed first chunk
    speed_text = f", {speed:.1f} ns per particle-step" if math.isfinite(speed) else ""
    print(f"  {s['steps']} steps in {s['wall_s']:.1f} s{session}{speed_text}")
    if not s["errors_converged"]:
        print("  note: the blocking errors did not reach a plateau; measure a longer strain")
    drifting = [f"{k} ({z:+.1f})" for k, z in (s.get("halves_z") or {}).items()
                if z is not None and abs(z) > HALVES_Z_WARN]
    if drifting:
        print(f"  note: the two halves of the measured strain differ by more than "
              f"{HALVES_Z_WARN:g} errors in {', '.join(drifting)}: not stationary (a transient "
              "still going on, or switching states); discard more strain or measure longer")
    if out is not None:
        print(f"  written to {out}")
