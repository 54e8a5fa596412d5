"""Contact laws: one module per law, picked from the configuration by ``law_for``.

A law module provides
- its parameter record ``RECORD``, a ``typing.NamedTuple`` (numba types it by field and by
  class), and
  ``params(cfg)`` building it from a ``RunConfig``; ``elastic_part(par)``, the conservative
  law whose energy FIRE minimises;
- ``pair(par, tangential, dr, inv_r, overlap, g, fij, dim)``, its kernel for one contact, an
  ``@njit(inline="always")`` function: it writes the force on i from j into fij[D] and returns
  (the elastic force magnitude, the dissipated power); ``pair_energy(par, overlap, f_el)``,
  the elastic energy of the contact;
- ``reference(par, rij, g, sigma, tangential)``, the same law in numpy over M contacts;
- ``stiffness(par)`` at unit overlap (time-step bound), ``elastic_force`` and
  ``elastic_energy`` in numpy;
- ``history_width(dim)``, the float64 values it keeps per pair between steps (0: none). A
  law with history (``frictional``, ``hertz_mindlin``: a tangential spring; rotations in
  ``model.LAWS``) has no ``pair``, ``reference`` or ``tangential`` option: its kernel
  ``pair_history`` needs the contact's history and the rotations, ``release`` forgets the
  history of a contact that opened, and both run in the force loop of ``md.friction``,
  which allocates the history (``history_width`` wide), keeps it with the contact across
  list rebuilds and saves it in checkpoints; ``history_parity(dim)`` gives the sign of each
  history value when the pair is seen from its other particle (the GPU's full rows hold
  both copies). Its numpy reference is of one step
  (``hertz_mindlin.reference_step``).

The force loops call the generic ``pair_force``, ``pair_energy``, ``history_pair`` and
``history_release`` below; numba resolves them by the class of the parameter record to the
law's kernels and inlines them, so a new law is one new module and one entry in ``LAWS``
(and its declaration in ``model.LAWS``).
"""

from __future__ import annotations

from types import ModuleType
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba.extending import overload

from shearjam import model
from shearjam.md.contact import frictional, hertz_mindlin, power_law

if TYPE_CHECKING:
    from shearjam.config import RunConfig

#: the registered laws by name
LAWS: dict[str, ModuleType] = {"power_law": power_law, "frictional": frictional,
                               "hertz_mindlin": hertz_mindlin}
#: the law of a configuration that names none (``RunConfig.contact_law``'s default)
DEFAULT_LAW = model.DEFAULT_LAW


def law_for(cfg: RunConfig) -> ModuleType:
    """The law module of a run."""
    return LAWS[getattr(cfg, "contact_law", DEFAULT_LAW)]


def pair_force(par, tangential, dr, inv_r, overlap, g, fij, dim):
    """Compiled only: the ``pair`` kernel of the law whose record ``par`` is."""
    raise NotImplementedError("pair_force runs inside compiled kernels only")


def pair_energy(par, overlap, f_el):
    """Compiled only: the ``pair_energy`` of the law whose record ``par`` is."""
    raise NotImplementedError("pair_energy runs inside compiled kernels only")


def history_pair(par, nvec, overlap, gh, gp, hs, base, vt, ft, fij, dt, dim):
    """Compiled only: the ``pair_history`` kernel of the law whose record ``par`` is."""
    raise NotImplementedError("history_pair runs inside compiled kernels only")


def history_release(par, hs, base, dim):
    """Compiled only: the ``release`` kernel of the law whose record ``par`` is."""
    raise NotImplementedError("history_release runs inside compiled kernels only")


def history_stride(par, dim):
    """Compiled only: the law's ``history_width(dim)``, a compile-time constant for a
    literal ``dim`` (a law's width is D plus a constant)."""
    raise NotImplementedError("history_stride runs inside compiled kernels only")


def _law_of(par_type: object) -> ModuleType | None:
    """The law whose parameter record (``RECORD``) has the numba type ``par_type``."""
    record = getattr(par_type, "instance_class", None)
    return next((law for law in LAWS.values() if law.RECORD is record), None)


def keeps_history(par_type: object) -> bool:
    """At typing time: whether the law whose record has the numba type ``par_type`` keeps a
    history per contact (its kernel is ``pair_history``, run by ``md.friction``'s loop)."""
    law = _law_of(par_type)
    return law is not None and hasattr(law, "pair_history")


@overload(pair_force, inline="always")
def _pair_force(par, tangential, dr, inv_r, overlap, g, fij, dim):
    law = _law_of(par)
    if law is None:
        return None
    kernel = law.pair

    def impl(par, tangential, dr, inv_r, overlap, g, fij, dim):
        return kernel(par, tangential, dr, inv_r, overlap, g, fij, dim)

    return impl


@overload(pair_energy, inline="always")
def _pair_energy(par, overlap, f_el):
    law = _law_of(par)
    if law is None:
        return None
    kernel = law.pair_energy

    def impl(par, overlap, f_el):
        return kernel(par, overlap, f_el)

    return impl


@overload(history_pair, inline="always")
def _history_pair(par, nvec, overlap, gh, gp, hs, base, vt, ft, fij, dt, dim):
    law = _law_of(par)
    if law is None or not hasattr(law, "pair_history"):
        return None
    kernel = law.pair_history

    def impl(par, nvec, overlap, gh, gp, hs, base, vt, ft, fij, dt, dim):
        return kernel(par, nvec, overlap, gh, gp, hs, base, vt, ft, fij, dt, dim)

    return impl


@overload(history_release, inline="always")
def _history_release(par, hs, base, dim):
    law = _law_of(par)
    if law is None or not hasattr(law, "release"):
        return None
    kernel = law.release

    def impl(par, hs, base, dim):
        return kernel(par, hs, base, dim)

    return impl


@overload(history_stride, inline="always")
def _history_stride(par, dim):
    law = _law_of(par)
    if law is None:
        return None
    extra = law.history_width(3) - 3
    if law.history_width(2) != 2 + extra:
        raise TypeError(f"{law.__name__}.history_width is not D plus a constant")

    def impl(par, dim):
        return dim + extra

    return impl


class ReferenceTotals(NamedTuple):
    """Sums of a law's numpy reference over the contacts of a configuration: forces [N, D]
    on each particle, virial [D, D] sum_{i<j} r_ij,a F_ij,b, elastic energy, dissipated
    power, number of contacts."""

    forces: np.ndarray
    virial: np.ndarray
    energy: float
    dissipation: float
    contacts: int


def reference_totals(law: ModuleType, par: NamedTuple, tangential: bool, u: np.ndarray,
                     diam: np.ndarray, i: np.ndarray, j: np.ndarray, rij: np.ndarray,
                     rate: float) -> ReferenceTotals:
    """The law's ``reference`` summed over the listed pairs i < j (index arrays [M]) with
    minimum-image separations rij [M, D]; the pairs not in contact are left out. u [N, D]
    are the peculiar velocities, so g_ij = u_i - u_j + rate y_ij e_x."""
    n, dim = u.shape
    sigma = 0.5 * (diam[i] + diam[j])
    touch = np.einsum("ma,ma->m", rij, rij) < sigma * sigma
    i, j, rij, sigma = i[touch], j[touch], rij[touch], sigma[touch]
    g = u[i] - u[j]
    g[:, 0] += rate * rij[:, 1]
    terms = law.reference(par, rij, g, sigma, tangential)
    forces = np.zeros((n, dim))
    np.add.at(forces, i, terms.force)
    np.add.at(forces, j, -terms.force)
    return ReferenceTotals(forces, rij.T @ terms.force, float(terms.energy.sum()),
                           float(terms.dissipation.sum()), int(i.size))
