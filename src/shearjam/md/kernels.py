"""The compiled kernels of one dimension: the only place where D becomes a constant.

``compiled(dim, tangential, dynamics, rotations)`` returns the entry points for D = ``dim``
(and the contact law's tangential-damping option, the equations of motion ``dynamics``, an
``integrator.DYN_*`` code, and whether the law turns the particles, ``model.Law.rotations``),
as ``@njit(cache=True)`` closures over those values. numba types an int or bool closure
variable as a literal, so each closure calls the inner kernels (``forces``, ``friction``,
``integrator``, ``neighbors``, ``fire``) with D literal: their loops over the axes unroll and
their small vectors live in registers (``_intrinsics.stack_vector``). The closures are cached
on disk like the kernels (the cache key includes the closure values). Python code (engine,
analysis, tests, benchmarks) calls the kernels only through here; so ``compiled`` also starts
numba's threading layer before any of them runs (a cached caller of a parallel kernel may not
start it: ``_numba_cache.start_threading_layer``).

The contact law is not part of the key: the force loop picks the law's kernel by the class of
its parameter record (``contact``), so each law is its own compiled specialisation anyway.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

from numba import njit

from shearjam import model
from shearjam._numba_cache import start_threading_layer
from shearjam.md import fire as fire_kernel
from shearjam.md import forces, friction, integrator, neighbors


class Kernels(NamedTuple):
    """Entry points for one D; arguments as the inner kernels' without ``tangential``,
    ``dynamics``, ``rotations`` and ``dim``."""

    advance: Callable  # integrator.advance
    rebuild_lists: Callable  # integrator.rebuild_lists
    pair_forces: Callable  # forces.pair_forces
    frictional_forces: Callable  # friction.frictional_forces (D = 2, 3)
    thread_forces: Callable  # forces.thread_forces
    rattler_free_contacts: Callable  # forces.rattler_free_contacts
    build_neighbors: Callable  # neighbors.build_neighbors
    build_near: Callable  # neighbors.build_near
    fire: Callable  # fire.fire


_OPTIONS = {"cache": True, "error_model": "numpy", "fastmath": {"contract"}}


@functools.cache
def compiled(dim: int, tangential: bool = False, dynamics: int = 0,
             rotations: bool = False) -> Kernels:
    """The kernels for D = ``dim`` in 2..4; ``tangential``: the dashpot acts on the whole
    relative velocity (the contact law's option; it only changes the force kernels);
    ``dynamics``: ``integrator.DYN_INERTIAL`` (0), ``DYN_DRAG`` or ``DYN_OVERDAMPED``, and
    ``rotations``: spins and contact history (D = 2, 3, inertial); these two only change
    ``advance``, which compiles as if the other cases did not exist."""
    if dim not in (2, 3, 4):
        raise ValueError(f"dim must be 2, 3 or 4, got {dim!r}")
    if dynamics not in integrator.DYNAMICS_CODES.values():
        raise ValueError(f"dynamics must be one of {sorted(integrator.DYNAMICS_CODES.values())}"
                         f", got {dynamics!r}")
    if rotations and (dim not in (2, 3) or dynamics != integrator.DYN_INERTIAL):
        raise ValueError(f"rotations need dim 2 or 3 and inertial dynamics, got dim {dim!r}, "
                         f"dynamics {dynamics!r}")
    start_threading_layer()
    D = int(dim)  # noqa: N806 - the constant of every closure below
    T = bool(tangential)  # noqa: N806
    M = int(dynamics)  # noqa: N806
    R = bool(rotations)  # noqa: N806

    @njit(**_OPTIONS)
    def advance(particles, lists, rot, saved, par, flow, skins, sampling, nsteps, book, scratch,
                mid_step):
        return integrator.advance(particles, lists, rot, saved, par, flow, skins, sampling,
                                  nsteps, book, scratch, mid_step, T, M, R, D)

    @njit(**_OPTIONS)
    def rebuild_lists(x, x_ref, diam, lists, flow, skins, step, verlet, istate, fstate,
                      shifts):
        return integrator.rebuild_lists(x, x_ref, diam, lists, flow, skins, step, verlet,
                                        istate, fstate, shifts, D)

    @njit(**_OPTIONS)
    def pair_forces(x, u, diam, pairs, shifts, rate, par, f, measure, out):
        forces.pair_forces(x, u, diam, pairs, shifts, rate, par, f, measure, out, T, D)

    @njit(**_OPTIONS)
    def frictional_forces(x, u, upred, rot, diam, nbr, image, count, shifts, rate, dt, par, f,
                          measure, out, fmeas):
        if measure:
            friction.frictional_forces(x, u, upred, rot, diam, nbr, image, count, shifts, rate,
                                       dt, par, f, True, out, fmeas, D)
        else:
            friction.frictional_forces(x, u, upred, rot, diam, nbr, image, count, shifts, rate,
                                       dt, par, f, False, out, fmeas, D)

    @njit(**_OPTIONS)
    def thread_forces(x, u, diam, pairs, segments, shifts, rate, par, f, measure, out, vbuf,
                      mbuf):
        forces.thread_forces(x, u, diam, pairs, segments, shifts, rate, par, f, measure, out,
                             vbuf, mbuf, T, D)

    @njit(**_OPTIONS)
    def rattler_free_contacts(x, diam, pairs, shifts, contacts):
        return forces.rattler_free_contacts(x, diam, pairs, shifts, contacts, D)

    @njit(**_OPTIONS)
    def build_neighbors(x, diam, box, offset, skin, nbr, image, count):
        return neighbors.build_neighbors(x, diam, box, offset, skin, nbr, image, count, D)

    @njit(**_OPTIONS)
    def build_near(x, diam, outer_nbr, outer_image, outer_count, shifts, skin, pair_i, pair_j,
                   pair_image):
        return neighbors.build_near(x, diam, outer_nbr, outer_image, outer_count, shifts, skin,
                                    pair_i, pair_j, pair_image, D)

    @njit(**_OPTIONS)
    def fire(x, diam, box, skin, lists, par, mass, max_iter, ftol, max_step, energy_tol,
             force_rel):
        return fire_kernel.fire(x, diam, box, skin, lists, par, mass, max_iter, ftol, max_step,
                            energy_tol, force_rel, D)

    return Kernels(advance, rebuild_lists, pair_forces, frictional_forces, thread_forces,
                   rattler_free_contacts, build_neighbors, build_near, fire)


def for_config(cfg) -> Kernels:
    """The kernels of a run: its D, its contact law's tangential option and rotations, and its
    dynamics."""
    return compiled(cfg.dim, bool(cfg.tangential_damping),
                    integrator.DYNAMICS_CODES[getattr(cfg, "dynamics", "inertial")],
                    model.has_rotations(cfg.contact_law))
