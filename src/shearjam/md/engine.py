"""Run driver: configuration -> relaxed packing -> sheared steady state -> time series.

``simulate(config)`` is the one entry point. The compiled kernels advance the state in chunks
of steps; between chunks the driver updates the progress display, writes checkpoints and
reacts to SIGINT/SIGTERM. All state lives in the arrays of ``EngineState``, so a run resumed
from a checkpoint continues bit for bit (same thread count).
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
import time
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from shearjam import _signals, model
from shearjam.config import EngineSettings, RunConfig, check_memory, check_real
from shearjam.errors import ConfigError, Interrupted
from shearjam.md import checkpoint as ckpt
from shearjam.md import friction as fr
from shearjam.md import integrator as itg
from shearjam.md.backend import check_backend, get_backend
from shearjam.md.contact import law_for
from shearjam.md.cpu import build_growing, ensure_scratch, rotation
from shearjam.md.forces import PairOutput, Pairs
from shearjam.md.initial import Packing, random_packing
from shearjam.md.kernels import for_config
from shearjam.md.neighbors import NBR_DTYPE, neighbor_capacity
from shearjam.md.result import RunResult, summarize
from shearjam.md.start_state import InitialState, as_initial, note_start, resumed_record
from shearjam.md.state import EngineState, Schedule, record_width
from shearjam.md.trajectory import D4_TRAJECTORY, TrajectoryWriter, resume_frames
from shearjam.progress import ProgressBar

#: seconds of wall time between checkpoints when a checkpoint directory is given
DEFAULT_CHECKPOINT_INTERVAL = 300.0


def initial_state(cfg: RunConfig, settings: EngineSettings | None = None,
                  packing: Packing | None = None, velocities: np.ndarray | None = None,
                  schedule: Schedule | None = None, strain0: float = 0.0) -> EngineState:
    """Relaxed random packing with u = 0, its forces and neighbour list, empty records.

    ``packing``, ``velocities`` (peculiar, [N, D]) and ``schedule`` replace the defaults, e.g.
    for a hand-made two-body collision or a given initial state (``start_state``), whose
    Lees-Edwards offset is ``strain0`` L.
    """
    settings = EngineSettings() if settings is None else settings
    settings.check_for(cfg)
    check_backend(settings.backend, cfg)  # before the packing: a missing GPU fails at once
    packing = random_packing(cfg) if packing is None else packing
    sched = Schedule.for_config(cfg, settings.max_records) if schedule is None else schedule
    n, d = cfg.n, cfg.dim
    frictional = model.has_rotations(cfg.contact_law)
    nobs = record_width(cfg)
    capacity = neighbor_capacity(d, cfg.number_density, float(packing.diameters.max()),
                                 settings.skin)
    state = EngineState(
        config=cfg, settings=settings, schedule=sched, box=packing.box, x=packing.positions,
        u=np.zeros((n, d)) if velocities is None else np.array(velocities, float),
        f=np.zeros((n, d)), upred=np.zeros((n, d)), x_ref=np.zeros((n, d)),
        diam=packing.diameters, outer_nbr=np.empty((n, capacity), NBR_DTYPE),
        outer_image=np.empty((n, capacity), np.uint8), outer_count=np.zeros(n, np.int32),
        pair_i=np.empty(0, NBR_DTYPE), pair_j=np.empty(0, NBR_DTYPE),
        pair_image=np.empty(0, np.uint8), istate=np.zeros(itg.N_ISTATE, np.int64),
        fstate=np.zeros(itg.N_FSTATE),
        acc=np.zeros(nobs), records=np.full((sched.n_records, nobs), np.nan),
        record_steps=np.zeros(sched.n_records, np.int64), fire_iterations=packing.fire_iterations,
        strain0=strain0,
    )
    if frictional:  # at rest, no springs yet
        r = fr.rotation_components(d)
        state.omega, state.omega_pred, state.torque = (np.zeros((n, r)) for _ in range(3))
        state.history = np.zeros(fr.history_shape(cfg, capacity))
    build_growing(state, state.step)
    ensure_scratch(state, 1)
    s = state.scratch
    out = PairOutput(s["virial"], s["pair_measures"], s["contacts"])
    par = law_for(cfg).params(cfg)
    if frictional:
        for_config(cfg).frictional_forces(
            state.x, state.u, state.upred, rotation(state), state.diam, state.outer_nbr,
            state.outer_image, state.outer_count, state.image_shifts(), cfg.rate, cfg.dt, par,
            state.f, False, out, s["fmeas"])
    else:
        for_config(cfg).pair_forces(state.x, state.u, state.diam, Pairs(*state.pairs()),
                                    state.image_shifts(), cfg.rate, par, state.f, False, out)
    if cfg.dynamics == "overdamped":  # massless: the velocities follow from the forces
        state.u[:] = state.f / cfg.zeta
    start_backend(state)
    return state


#: what a continued run may change: the shear rate and the run's lengths and sampling
CONTINUABLE_FIELDS = ("rate", "equil_strain", "strain", "sample_every")


def check_continuable(previous: RunConfig, config: RunConfig) -> None:
    """Refuse to continue ``previous`` as ``config`` when they differ in more than
    ``CONTINUABLE_FIELDS`` (same particles, box, contact law and dynamics)."""
    old, new = previous.to_dict(), config.to_dict()
    changed = sorted(k for k in set(old) | set(new)
                     if k not in CONTINUABLE_FIELDS and old.get(k) != new.get(k))
    if changed:
        raise ConfigError(
            f"a run can continue another one only with a new {', '.join(CONTINUABLE_FIELDS)}; "
            f"these differ: " + ", ".join(f"{k} ({old.get(k)!r} -> {new.get(k)!r})"
                                          for k in changed))


def continue_state(previous: EngineState, config: RunConfig,
                   settings: EngineSettings | None = None) -> EngineState:
    """A new run of ``config`` that starts where ``previous`` stands (a finished run, or one
    stopped anywhere): the same positions, peculiar velocities u [N, D], forces, spins and
    contact springs, and the Lees-Edwards offset reached (kept as ``strain0``), with step,
    records and schedule new. ``config`` may differ from ``previous.config`` only in
    ``CONTINUABLE_FIELDS``: a change of rate keeps the peculiar velocities, so the streaming
    profile gammadot y e_x switches to the new rate at once (SLLOD's own start-up of shear).

    The forces of the last step are kept rather than recomputed: a frictional force call
    also advances the springs, and at an unchanged rate the continuation then takes exactly
    the steps of the uninterrupted run (up to the order of the pairs after the list rebuild).
    """
    check_continuable(previous.config, config)
    settings = previous.settings if settings is None else settings
    settings.check_for(config)
    check_backend(settings.backend, config)
    if previous.backend is not None:
        previous.backend.sync(previous)
    old = previous.config
    strain = previous.strain0 + old.rate * old.dt * previous.step
    sched = Schedule.for_config(config, settings.max_records)
    nobs = record_width(config)
    n, d = config.n, config.dim
    capacity = previous.outer_nbr.shape[1]
    state = EngineState(
        config=config, settings=settings, schedule=sched, box=previous.box,
        x=previous.wrapped_positions(), u=previous.u.copy(), f=previous.f.copy(),
        upred=previous.upred.copy(), x_ref=np.zeros((n, d)), diam=previous.diam.copy(),
        outer_nbr=np.empty((n, capacity), NBR_DTYPE),
        outer_image=np.empty((n, capacity), np.uint8), outer_count=np.zeros(n, np.int32),
        pair_i=np.empty(0, NBR_DTYPE), pair_j=np.empty(0, NBR_DTYPE),
        pair_image=np.empty(0, np.uint8), istate=np.zeros(itg.N_ISTATE, np.int64),
        fstate=np.zeros(itg.N_FSTATE), acc=np.zeros(nobs),
        records=np.full((sched.n_records, nobs), np.nan),
        record_steps=np.zeros(sched.n_records, np.int64), strain0=strain - math.floor(strain),
    )
    saved = None
    if state.frictional:
        state.omega, state.omega_pred, state.torque = (
            getattr(previous, name).copy() for name in ("omega", "omega_pred", "torque"))
        state.history = np.zeros(fr.history_shape(config, capacity))
        saved = fr.Saved(previous.outer_nbr, previous.outer_count, previous.history)
    build_growing(state, 0, saved)
    ensure_scratch(state, 1)
    start_backend(state)
    return state


def start_backend(state: EngineState) -> None:
    """Hand ``state`` to the backend its settings name (``md.backend``)."""
    state.backend = get_backend(state.settings.backend, state.config)
    state.backend.start(state)


class _SignalTrap:
    """Turns SIGINT/SIGTERM into a flag checked between chunks (main thread only).

    While ``immediate`` is set (the first chunk of a session, which may spend many seconds
    compiling the kernels), a signal raises ``Interrupted`` at once instead: nothing of the
    session is saved then, the last checkpoint on disk stays the one to resume from.
    """

    def __init__(self, enabled: bool):
        self.enabled = enabled and threading.current_thread() is threading.main_thread()
        self.caught: int | None = None
        self.immediate = False
        self._old: dict[int, Any] = {}

    def __enter__(self) -> _SignalTrap:
        if self.enabled:
            for sig in (signal.SIGINT, signal.SIGTERM):
                if signal.getsignal(sig) is not signal.SIG_IGN:  # a background job's SIGINT
                    self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, frame: object) -> None:
        self.caught = signum
        _signals.note_signal()
        if self.immediate:
            if _signals.resend_if_in_callback(signum, frame):  # an exception would be lost there
                return
            self.immediate = False
            raise Interrupted(f"stopped by signal {signum} before the first steps of this "
                              "session were done (while the kernels compiled); the last "
                              "checkpoint, if any, is kept", checkpoint=None)

    def __exit__(self, *exc: object) -> None:
        _signals.cancel_resends()
        for sig, old in self._old.items():
            signal.signal(sig, old)


def run_state(state: EngineState, *, progress: bool | Callable[[int, int], None] = False,
              checkpoint_dir: Path | None = None,
              checkpoint_interval: float = DEFAULT_CHECKPOINT_INTERVAL,
              stop_after_steps: int | None = None,
              trajectory: TrajectoryWriter | None = None, trajectory_every: int = 0,
              checkpoint_steps: int = 0) -> None:
    """Advance ``state`` to the end of its schedule (or by ``stop_after_steps``).

    With ``trajectory``, a frame is appended every ``trajectory_every`` steps; the frames are
    flushed to disk before each checkpoint, so a resumed run (``simulate``, which drops the
    frames past the checkpoint) writes the same file as an uninterrupted one. Checkpoints go
    to ``checkpoint_dir`` every ``checkpoint_interval`` seconds of wall time and, when
    ``checkpoint_steps`` > 0, also at every multiple of that many steps.
    """
    if state.backend is None:
        start_backend(state)
    backend = state.backend
    total = state.schedule.total_steps
    goal = total if stop_after_steps is None else min(total, state.step + stop_after_steps)
    n = state.config.n
    chunk = max(1, min(200, goal - state.step))
    last_ckpt = time.perf_counter()
    callback = progress if callable(progress) else None
    first_chunk = True
    with ProgressBar(f"D={state.config.dim} phi={state.config.phi:g} "
                     f"rate={state.config.rate:g}",
                     enabled=None if progress is True else False) as bar, \
            _SignalTrap(checkpoint_dir is not None) as trap:
        bar.update(state.step, total, "first steps (the first run compiles the kernels)")
        while state.step < goal:
            nsteps = min(chunk, goal - state.step)
            for every in (trajectory_every if trajectory is not None else 0,
                          checkpoint_steps if checkpoint_dir is not None else 0):
                if every > 0:  # stop exactly on the next frame / strain checkpoint
                    nsteps = min(nsteps, every - state.step % every)
            t0 = time.perf_counter()
            trap.immediate = first_chunk
            backend.advance(state, nsteps)
            trap.immediate = False
            if trajectory is not None and state.step % trajectory_every == 0:
                backend.sync(state)
                trajectory.append(state.wrapped_positions(), state.u, state.diam, state.box,
                                  state.offset(), state.step)
            dt_wall = time.perf_counter() - t0
            if not first_chunk:
                state.wall_s += dt_wall
                state.timed_steps += nsteps
            first_chunk = False
            # aim at ~0.5 s per chunk: responsive progress, signals and checkpoints
            chunk = int(min(max(1, nsteps * 0.5 / max(dt_wall, 1e-6)), 10 * nsteps + 1))
            ns = 1e9 * dt_wall / (nsteps * n)
            bar.update(state.step, total, f"{ns:.1f} ns/particle-step")
            if callback is not None:
                callback(state.step, total)
            now = time.perf_counter()
            if trap.caught is not None:
                backend.sync(state)
                if trajectory is not None and checkpoint_dir is not None:
                    trajectory.flush()  # every frame up to the checkpoint is on disk first
                path = _checkpoint(state, checkpoint_dir, trajectory) if checkpoint_dir else None
                raise Interrupted(f"stopped by signal {trap.caught} at step {state.step}; "
                                  f"checkpoint written to {path}", checkpoint=str(path))
            on_strain = checkpoint_steps > 0 and state.step % checkpoint_steps == 0
            if checkpoint_dir is not None and (on_strain or now - last_ckpt >= checkpoint_interval):
                backend.sync(state)
                if trajectory is not None:
                    trajectory.flush()  # every frame up to the checkpoint is on disk first
                _checkpoint(state, checkpoint_dir, trajectory)
                last_ckpt = now


def _checkpoint(state: EngineState, directory: Path, trajectory: TrajectoryWriter | None
                ) -> Path:
    """The checkpoint of ``state``, with the digest of the trajectory frames so far."""
    if trajectory is None:
        return ckpt.write(state, directory)
    return ckpt.write(state, directory, trajectory=trajectory.chain)


def simulate(config: RunConfig, settings: EngineSettings | None = None, *,
             progress: bool | Callable[[int, int], None] = False,
             checkpoint_dir: str | Path | None = None,
             checkpoint_interval: float = DEFAULT_CHECKPOINT_INTERVAL,
             resume: bool = True, trajectory_path: str | Path | None = None,
             trajectory_every: int = 0, checkpoint_strain: float | None = None,
             initial: InitialState | str | Path | Mapping[str, Any] | None = None) -> RunResult:
    """Run one state point to the end and return its time series and steady-state averages.

    settings: how to compute it (skins, record limit, threads); changes speed, not physics.
    progress: True for a bar on a terminal, or a callback(done_steps, total_steps).
    checkpoint_dir: where checkpoints go; with ``resume`` an existing checkpoint there for the
        same configuration is continued, and SIGINT/SIGTERM write one and raise Interrupted.
    checkpoint_interval, checkpoint_strain: a checkpoint every so many seconds of wall time,
        and (if given) every time the strain passes a multiple of ``checkpoint_strain``.
    trajectory_path, trajectory_every: a GSD file (D = 2, 3) that gets a frame every
        ``trajectory_every`` steps; on resume, frames past the checkpoint are dropped.
    initial: start from this state instead of the random packing of ``config.seed``: an
        ``InitialState``, the path of a .gsd file (its last frame;
        ``InitialState.from_gsd(path, frame)`` for another) or of an .npz (as
        final_state.npz), or a mapping of ``positions``, ``diameters``, ``box``, optionally
        ``velocities`` and ``offset``. It must fit ``config`` (``md.start_state``: N, D, the
        mixture, and the box of ``config.phi``); the summary records it as ``initial``.
    """
    if not isinstance(config, RunConfig):
        raise TypeError(f"config must be a RunConfig, got {type(config).__name__}")
    settings = EngineSettings() if settings is None else settings
    if not isinstance(settings, EngineSettings):
        raise TypeError(f"settings must be EngineSettings, got {type(settings).__name__}")
    config.require_shear()
    settings.check_for(config)
    check_memory(config, settings)
    _set_threads(settings.threads)
    t_start = time.perf_counter()
    ckpt_dir = Path(checkpoint_dir) if checkpoint_dir is not None else None
    if isinstance(checkpoint_interval, bool) or not isinstance(checkpoint_interval, int | float) \
            or not checkpoint_interval > 0:  # inf: no checkpoints by wall time
        raise ConfigError(f"checkpoint_interval must be a number of seconds > 0, got "
                          f"{checkpoint_interval!r}")
    checkpoint_steps = 0
    if checkpoint_strain is not None:
        strain = check_real("checkpoint_strain", checkpoint_strain, 0.0, None, lo_open=True)
        checkpoint_steps = max(1, math.ceil(strain / (config.rate * config.dt)))
    if trajectory_path is not None:
        if isinstance(trajectory_every, bool) or not isinstance(trajectory_every, int) \
                or trajectory_every < 1:
            raise ConfigError(f"trajectory_every must be an integer >= 1, got {trajectory_every!r}")
        if config.dim not in (2, 3):
            raise ConfigError(D4_TRAJECTORY)
    start = None if initial is None else as_initial(initial).for_config(config)
    state = ckpt.load(ckpt_dir, config, settings) if (ckpt_dir is not None and resume) else None
    if state is not None:
        record = resumed_record(ckpt_dir, start)
    else:
        state = initial_state(config, settings) if start is None else initial_state(
            config, settings, Packing(start.positions, start.diameters, start.box, 0,
                                      float("nan")), start.velocities, strain0=start.strain0)
        record = None if start is None else start.record()
        if ckpt_dir is not None:
            note_start(ckpt_dir, start)
    chain = ""
    if trajectory_path is not None:
        # frames that differ from the ones the checkpoint saw written are damage, not data
        recorded = ckpt.trajectory_chain(ckpt_dir) if state.step > 0 and ckpt_dir else None
        kept, chain = resume_frames(trajectory_path, state.step, recorded)
        expected = state.step // trajectory_every
        if kept < expected:
            warnings.warn(f"{trajectory_path} holds {kept} of the {expected} frames up to the "
                          f"checkpoint (step {state.step}); the missing ones cannot be "
                          "written again", stacklevel=2)
    writer = (TrajectoryWriter(trajectory_path, config.dim, chain)
              if trajectory_path is not None else contextlib.nullcontext())
    # A signal after the last chunk (the trap of run_state is gone then) waits until the end
    # state is checkpointed: the run is then kept whole, never lost to a half-written file.
    with _signals.Deferred() if ckpt_dir is not None else contextlib.nullcontext() as late:
        with writer as traj:
            run_state(state, progress=progress, checkpoint_dir=ckpt_dir,
                      checkpoint_interval=checkpoint_interval, trajectory=traj,
                      trajectory_every=trajectory_every, checkpoint_steps=checkpoint_steps)
        state.backend.sync(state)
        if ckpt_dir is not None:
            path = _checkpoint(state, ckpt_dir, traj)
        with np.errstate(invalid="ignore", divide="ignore"):  # a gas: omega = S/(nT) NaN
            result = summarize(state, wall_total=time.perf_counter() - t_start)
        if record is not None:
            result.summary["initial"] = record
    if late is not None and late.caught is not None:
        raise Interrupted(f"stopped by signal {late.caught} after the last step "
                          f"({state.step}); the end state is checkpointed in {path}",
                          checkpoint=str(path))
    return result


def _set_threads(threads: int) -> None:
    import numba

    limit = numba.config.NUMBA_NUM_THREADS
    if threads > limit:
        raise ConfigError(f"threads = {threads} is above the {limit} threads numba can use here")
    numba.set_num_threads(threads)
