"""Hertz-Mindlin contact: Hertz's normal spring-dashpot with Mindlin's tangential spring, a
Coulomb limit and rotations (docs/model.md, "Friction"; LAMMPS's granular ``hertz`` normal
and ``mindlin`` tangential models).

The normal force is ``power_law``'s with Delta = 3/2, k delta^(3/2) - eta g_n (optionally
clamped). The tangential spring is ``frictional``'s (the same history xi [D], turned into the
tangent plane and advanced by v_t dt, the same Coulomb cap mu |F_n|), but its stiffness
grows with the contact area, as the radius of a Hertz contact grows as delta^(1/2):

    F_t = -kt delta^(1/2) xi - eta_t v_t,        capped at |F_t| <= mu |F_n|.

Units: kt in force / length^(3/2) (the stiffness at unit overlap), eta_t in mass / time.

Energy: the spring stores U_t = kt delta^(1/2) |xi|^2 / 2. Its stiffness changes with the
overlap while xi is held, so U_t is not a potential of the positions (Mindlin's model,
like LAMMPS's, does not conserve energy when a loaded contact is compressed or relaxed). To
keep the energy identity exact, the history keeps U_t after each step beside xi (the history
is D + 1 wide) and the dissipated power of a contact is what its forces do on the surfaces'
relative motion less the change of the stored energy:

    lost = (k delta^Delta - F_n) g_n - F_t . v_t - (U_t(after) - U_t(before)) / dt,

which can be negative (energy the stiffening spring gives back). A contact that opens loses
its stored U_t, counted as dissipated in that step.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from shearjam.md.contact import frictional
from shearjam.md.contact.frictional import spring_slide, spring_trial, spring_turn
from shearjam.md.contact.power_law import elastic_magnitude
from shearjam.md.target import fmax, formula

if TYPE_CHECKING:
    from shearjam.config import RunConfig

#: Hertz's normal exponent, the one the law is defined for (``model.HERTZ_MINDLIN.delta``)
HERTZ = 1.5


def history_width(dim: int) -> int:
    """float64 values of history per pair: the spring xi [D], then its stored energy U_t."""
    return dim + 1


def history_parity(dim: int) -> np.ndarray:
    """[history_width]: the sign of each history value when the pair is seen from the other
    particle (i <-> j): -1 for the spring, +1 for its stored energy."""
    return np.concatenate([-np.ones(dim), [1.0]])


class HertzMindlinParams(NamedTuple):
    """k [force / length^(3/2)], eta [mass / time], expo = 3/2, clamp (F_n >= 0) of the
    normal law; kt [force / length^(3/2)], eta_t [mass / time], mu, slide_dashpot of the
    tangential one.
    (The fields of ``frictional.FrictionalParams``: its normal-law helpers serve both; the
    class tells the compiled kernels which law it is.)"""

    k: float
    eta: float
    expo: float
    clamp: bool
    kt: float
    eta_t: float
    mu: float
    slide_dashpot: bool


#: the parameter record of the law
RECORD = HertzMindlinParams


def params(cfg: RunConfig) -> HertzMindlinParams:
    """The law's parameters of a run (``cfg.delta`` is 1.5: ``RunConfig`` checks it)."""
    return HertzMindlinParams(*frictional.params(cfg))


# the normal law is frictional's with Delta = 3/2
normal_part = frictional.normal_part
elastic_part = frictional.elastic_part
stiffness = frictional.stiffness
elastic_force = frictional.elastic_force
elastic_energy = frictional.elastic_energy
pair_energy = frictional.pair_energy


@formula(contract=True)
def tangential_stiffness(kt, overlap):
    """Mindlin's tangential stiffness kt delta^(1/2) [force / length]."""
    return kt * math.sqrt(overlap)


@formula(contract=True)
def pair_history(par, nvec, overlap, gh, gp, hs, base, vt, ft, fij, dt, dim):
    """One contact: force on i from j into fij[D], its tangential part into ft[D]; the
    spring xi = hs[base : base + D] and its stored energy hs[base + D] updated in place.
    Arguments and returns as ``frictional.pair_history``."""
    f_el = elastic_magnitude(par.k, par.expo, overlap)
    gn, ghn, _old2, _new2, turn = spring_turn(hs, base, nvec, gp, gh, ft, dim)
    fn = fmax(f_el - par.eta * gn, 0.0 if par.clamp else -math.inf)
    lost = (f_el - fn) * gn
    kt = tangential_stiffness(par.kt, overlap)
    trial2 = spring_trial(hs, base, nvec, gp, gh, gn, ghn, turn, kt, par.eta_t, vt, ft, dt,
                          dim)
    cap = par.mu * abs(fn)
    sliding = trial2 > cap * cap
    if sliding:
        u_new, power = spring_slide(hs, base, vt, ft, trial2, cap, kt, par.eta_t,
                                    par.slide_dashpot, dim)
    else:
        u_new = 0.0
        power = 0.0
        for a in range(dim):
            u_new += hs[base + a] * hs[base + a]
            power += ft[a] * vt[a]
        u_new *= 0.5 * kt
    # the stored energy telescopes from step to step (module docstring)
    lost += -power - (u_new - hs[base + dim]) / dt
    hs[base + dim] = u_new
    for a in range(dim):
        fij[a] = fn * nvec[a] + ft[a]
    return f_el, lost, sliding, u_new


@formula(contract=True)
def release(par, hs, base, dim):
    """A contact that opened: its history zeroed; returns the energy its spring stored."""
    stored = hs[base + dim]
    for a in range(dim + 1):
        hs[base + a] = 0.0
    return stored


class StepTerms(NamedTuple):
    """Per-contact results of ``reference_step`` for M contacts: force [M, D] on i from j,
    its tangential part [M, D], the spring after the step [M, D] and its stored energy [M],
    the dissipated power [M], whether each slides [M]."""

    force: np.ndarray
    tangential: np.ndarray
    spring: np.ndarray
    stored: np.ndarray
    dissipation: np.ndarray
    sliding: np.ndarray


def reference_step(par: HertzMindlinParams, normal: np.ndarray, overlap: np.ndarray,
                   g_half: np.ndarray, g_pred: np.ndarray, spring: np.ndarray,
                   stored: np.ndarray, dt: float) -> StepTerms:
    """One step of the law in numpy for M contacts, written from the module docstring:
    unit normals normal [M, D], overlaps [M] > 0, the relative surface velocities at the
    half step g_half and at the predicted velocities g_pred [M, D], the springs [M, D] and
    their stored energies [M] before the step, the time step dt."""
    dot = lambda a, b: np.einsum("ma,ma->m", a, b)  # noqa: E731
    f_el = elastic_force(par, overlap)
    gn = dot(g_pred, normal)
    fn = f_el - par.eta * gn
    if par.clamp:
        fn = np.maximum(fn, 0.0)
    # the spring turned into the tangent plane, its length kept
    flat = spring - dot(spring, normal)[:, None] * normal
    old = np.linalg.norm(spring, axis=1)
    new = np.linalg.norm(flat, axis=1)
    turned = np.where((new > 0)[:, None], flat * (old / np.where(new > 0, new, 1))[:, None],
                      0.0)
    v_t = g_pred - gn[:, None] * normal
    spring = turned + dt * (g_half - dot(g_half, normal)[:, None] * normal)
    kt = par.kt * np.sqrt(overlap)
    f_t = -kt[:, None] * spring - par.eta_t * v_t
    size = np.linalg.norm(f_t, axis=1)
    cap = par.mu * np.abs(fn)
    sliding = size > cap
    scale = np.where(sliding, cap / np.where(size > 0, size, 1), 1.0)
    f_t = f_t * scale[:, None]
    carried = f_t + par.eta_t * v_t if par.slide_dashpot else f_t
    spring = np.where(sliding[:, None], -carried / kt[:, None], spring)
    new_stored = 0.5 * kt * dot(spring, spring)
    lost = (f_el - fn) * gn - dot(f_t, v_t) - (new_stored - stored) / dt
    return StepTerms(fn[:, None] * normal + f_t, f_t, spring, new_stored, lost, sliding)
