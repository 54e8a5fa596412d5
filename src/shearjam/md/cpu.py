"""The CPU backend: the numba kernels of ``md.kernels`` stepping an ``EngineState`` in place,
on ``EngineSettings.threads`` cores.

``step_chunk`` drives its one step loop: it hands the state's arrays to the compiled
``advance`` of the configuration (``integrator.advance``, with or without rotations) and
rebuilds the neighbour lists (``build_growing``, growing them until they fit, carrying a
frictional run's springs) when a kernel returns for that. The host arrays are the kernels' own,
so there is nothing to synchronise.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from shearjam.config import RunConfig
from shearjam.md import friction as fr
from shearjam.md import integrator as itg
from shearjam.md.blowup import blowup_error, temperature_bound
from shearjam.md.contact import law_for
from shearjam.md.forces import N_PAIR_MEASURES, PairOutput
from shearjam.md.geometry import n_image_codes
from shearjam.md.kernels import compiled, for_config
from shearjam.md.neighbors import Lists, grow_lists
from shearjam.md.state import EngineState


class CpuBackend:
    """The numba kernels on this machine's cores (``EngineSettings.threads`` of them per run).

    The host arrays are the kernels' own, so ``sync`` has nothing to do.
    """

    name: ClassVar[str] = "cpu"

    def start(self, state: EngineState) -> None:
        ensure_scratch(state, state.settings.threads)

    def advance(self, state: EngineState, nsteps: int) -> None:
        step_chunk(state, nsteps)

    def sync(self, state: EngineState) -> None:
        return None

    @staticmethod
    def supports(cfg: RunConfig) -> str | None:
        """Every configuration ``RunConfig`` accepts."""
        return None

    @staticmethod
    def available() -> bool:
        return True


def ensure_scratch(state: EngineState, threads: int) -> None:
    """Work arrays of the force kernels, with per-thread measurement buffers; for threads > 1
    the short list is rebuilt in the layout of ``forces.thread_forces`` (each thread's pairs,
    then the pairs across its range)."""
    d, n = state.config.dim, state.config.n
    t = threads if threads > 1 else 1
    state.scratch = {
        "virial": np.zeros((d, d)), "pair_measures": np.zeros(N_PAIR_MEASURES),
        "contacts": np.zeros(n, np.int64),
        "buffers": (np.zeros((t + 1, d, d)), np.zeros((t + 1, N_PAIR_MEASURES))),
        "segments": np.zeros(t + 2, np.int64), "fmeas": np.zeros(fr.N_FM),
    }
    if t > 1:
        build_growing(state, state.step)


def rotation(state: EngineState) -> fr.Rotation:
    """The rotational state and contact history of a frictional run, as the kernels take it."""
    return fr.Rotation(state.omega, state.omega_pred, state.torque, state.inertia(),
                       state.history)


def scratch_tuple(state: EngineState) -> itg.Scratch:
    """The force kernels' work arrays of ``ensure_scratch``, as the kernels take them."""
    s = state.scratch
    return itg.Scratch(PairOutput(s["virial"], s["pair_measures"], s["contacts"]),
                       *s["buffers"], s["fmeas"])


def saved_lists(state: EngineState) -> fr.Saved:
    """Room for the Verlet list and history before a rebuild (``friction.Saved``), of the
    lists' present shapes."""
    saved = state.scratch.get("saved")
    if saved is None or saved.history.shape != state.history.shape:
        saved = fr.Saved(np.empty_like(state.outer_nbr), np.empty_like(state.outer_count),
                         np.empty_like(state.history))
        state.scratch["saved"] = saved
    return saved


def build_growing(state: EngineState, step: int, saved: fr.Saved | None = None) -> None:
    """Wrap the positions at ``step`` into the box and build both lists
    (``integrator.rebuild_lists``), enlarging their arrays until they fit. A frictional
    run's history follows the list: its pairs take their springs from ``saved`` (the list
    before the build, ``friction.carry_history``), or keep none without it (a new run)."""
    cfg, eng = state.config, state.settings
    rebuild = compiled(cfg.dim).rebuild_lists
    flow = state.flow()
    skins = itg.Skins(eng.skin, eng.near_skin)
    shifts = np.empty((n_image_codes(cfg.dim), cfg.dim))
    lists = Lists(*state.lists())
    while not rebuild(state.x, state.x_ref, state.diam, lists, flow, skins, step, True,
                      state.istate, state.fstate, shifts):
        # the counts of an overflowing build are complete, only the pairs past capacity lost
        lists = grow_lists(lists)
        (state.outer_nbr, state.outer_image, state.outer_count, state.pair_i, state.pair_j,
         state.pair_image) = lists[:6]
    if state.frictional:
        if state.history.shape[1] != state.outer_nbr.shape[1]:
            state.history = np.zeros(fr.history_shape(cfg, state.outer_nbr.shape[1]))
        if saved is not None:
            fr.carry_history(saved.nbr, saved.count, saved.history, state.outer_nbr,
                             state.outer_count, state.history)


def step_chunk(state: EngineState, nsteps: int) -> None:
    cfg, eng = state.config, state.settings
    advance = for_config(cfg).advance
    par = law_for(cfg).params(cfg)
    flow = state.flow()
    skins = itg.Skins(eng.skin, eng.near_skin)
    sampling = itg.Sampling(state.schedule.sample_every, state.schedule.per_record,
                            cfg.exclude_rattlers, temperature_bound(cfg), state.kinetic_slot)
    scratch = scratch_tuple(state)
    mid_step = False
    target = state.step + nsteps
    rot, saved = fr.no_rotation()
    while state.step < target:
        particles = itg.Particles(state.x, state.u, state.f, state.upred, state.x_ref,
                                  state.diam)
        book = itg.Book(state.istate, state.fstate, state.acc, state.records,
                        state.record_steps)
        if state.frictional:  # (the lists, and with them these arrays, may have grown)
            rot, saved = rotation(state), saved_lists(state)
        status = advance(particles, Lists(*state.lists()), rot, saved, par, flow, skins,
                         sampling, target - state.step, book, scratch, mid_step)
        if status == itg.STATUS_OK:
            return
        if status == itg.STATUS_OVERFLOW:
            # the kernel drifted to step + 1 and reset the bookkeeping; only the list is
            # missing (and with friction the springs, carried from the list it saved)
            build_growing(state, state.step + 1, saved if state.frictional else None)
            mid_step = True
            continue
        raise blowup_error(cfg, status, state.step)
