"""Frictional contact: the power-law normal spring-dashpot with a Cundall-Strack tangential
spring-dashpot and a Coulomb limit (docs/model.md, "Friction").

For a contact with unit normal n = r_ij / r, the normal force is that of ``power_law``
(k delta^Delta - eta g_n, optionally clamped). The tangential force on i from j is

    F_t = -kt xi - eta_t v_t,     capped at |F_t| <= mu |F_n|,

with v_t the tangential part of the relative velocity of the two surfaces at the contact
point (rotations included, ``md.friction``) and xi [D] the tangential spring, the history of
the contact: in each step it is first turned into the current tangent plane (its normal
part removed, its length kept, so that the turn neither stores nor releases energy), then
advanced by v_t dt. When the trial force exceeds the cap the contact slides: F_t is scaled
to mu |F_n| and the spring is reset to carry it, by the rule ``slide_rule`` names: alone,
xi = -F_t / kt ("spring", shearjam 0.2's rule), or together with the dashpot,
-kt xi - eta_t v_t = F_t, xi = -(F_t + eta_t v_t) / kt ("spring_dashpot", the rule of LAMMPS's
``linear_history`` and of Luding, Granular Matter 10, 235 (2008)); the two agree when
eta_t = 0. The cap's |F_n| is the normal force with its dashpot, clamped at zero with
``clamp`` (LAMMPS's ``limit_damping``), else not: a contact whose net normal force pulls
still carries friction, as in LAMMPS by default. With mu = 0 every contact slides with
F_t = 0 and xi = 0 under the first rule: the frictionless law.

Units: kt in force / length, eta_t in mass / time, mu dimensionless. The tangential spring
stores U_t = kt |xi|^2 / 2 (part of the elastic energy). The dissipated power of a contact is
the normal one, (k delta^Delta - F_n) g_n, plus eta_t |v_t|^2 while it sticks, or
-F_t . v_t - dU_t/dt while it slides (dU_t/dt over the step); a contact that opens loses the
energy of its spring, which counts as dissipated in that step.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from shearjam.md.contact import power_law
from shearjam.md.contact.power_law import elastic_magnitude
from shearjam.md.target import fmax, formula

if TYPE_CHECKING:
    from shearjam.config import RunConfig



def history_width(dim: int) -> int:
    """float64 values of history per pair: the tangential spring xi, D of them (the history
    arrays are [N, capacity, D])."""
    return dim


def history_parity(dim: int) -> np.ndarray:
    """[history_width]: the sign of each history value when the pair is seen from the other
    particle (i <-> j): the spring turns with the normal, -1."""
    return -np.ones(dim)


class FrictionalParams(NamedTuple):
    """k [force / length^Delta], eta [mass / time], expo = Delta, clamp (F_n >= 0) of the
    normal law; kt [force / length], eta_t [mass / time], mu of the tangential one, and
    slide_dashpot: a sliding spring is reset so that spring and dashpot carry the Coulomb
    force (``slide_rule = "spring_dashpot"``), else the spring alone."""

    k: float
    eta: float
    expo: float
    clamp: bool
    kt: float
    eta_t: float
    mu: float
    slide_dashpot: bool


#: the parameter record of the law
RECORD = FrictionalParams


def params(cfg: RunConfig) -> FrictionalParams:
    """The law's parameters of a run."""
    return FrictionalParams(float(cfg.k), float(cfg.eta), float(cfg.delta), bool(cfg.clamp),
                            float(cfg.kt), float(cfg.eta_t), float(cfg.mu),
                            cfg.slide_rule == "spring_dashpot")


def normal_part(par: FrictionalParams) -> power_law.PowerLawParams:
    """The normal law alone (``power_law``; also of ``hertz_mindlin``'s record, which has the
    same normal fields)."""
    return power_law.PowerLawParams(par.k, par.eta, par.expo, par.clamp)


def elastic_part(par: FrictionalParams) -> power_law.PowerLawParams:
    """The conservative normal law that FIRE minimises (a packing without history)."""
    return power_law.elastic_part(normal_part(par))


def stiffness(par: FrictionalParams) -> float:
    """Normal stiffness at unit overlap [force / length] (``power_law.stiffness``)."""
    return power_law.stiffness(normal_part(par))


def elastic_force(par: FrictionalParams, overlap: np.ndarray | float) -> np.ndarray | float:
    """k delta^Delta [force]."""
    return power_law.elastic_force(normal_part(par), overlap)


def elastic_energy(par: FrictionalParams, overlap: np.ndarray | float) -> np.ndarray | float:
    """Normal elastic energy k delta^(Delta+1) / (Delta+1) [energy]."""
    return power_law.elastic_energy(normal_part(par), overlap)


@formula(contract=True)
def spring_turn(hs, base, nvec, gp, gh, ft, dim):
    """The normal parts of a contact's relative velocities and its spring turned into the
    current tangent plane: ft[D] = the spring xi = hs[base : base + D] less its normal part.
    Returns (g_n at the predicted velocities gp, g_n at the half step gh, |xi|^2,
    |ft|^2, the factor sqrt(|xi|^2 / |ft|^2) that gives ft the spring's length; 0 when
    nothing is left in the plane)."""
    gn = 0.0
    ghn = 0.0
    xn = 0.0
    old2 = 0.0
    for a in range(dim):
        gn += gp[a] * nvec[a]
        ghn += gh[a] * nvec[a]
        xn += hs[base + a] * nvec[a]
        old2 += hs[base + a] * hs[base + a]
    new2 = 0.0
    for a in range(dim):
        ft[a] = hs[base + a] - xn * nvec[a]
        new2 += ft[a] * ft[a]
    turn = math.sqrt(old2 / new2) if new2 > 0.0 else 0.0
    return gn, ghn, old2, new2, turn


@formula(contract=True)
def spring_trial(hs, base, nvec, gp, gh, gn, ghn, turn, kt, eta_t, vt, ft, dt, dim):
    """The spring advanced: xi = turn ft + v_t(half step) dt into hs[base : base + D], the
    tangential velocity vt[D] at the predicted velocities, and the trial force
    ft = -kt xi - eta_t vt (kt [force / length], the spring's stiffness now). Returns
    |ft|^2."""
    trial2 = 0.0
    for a in range(dim):
        vt[a] = gp[a] - gn * nvec[a]
        xi = turn * ft[a] + dt * (gh[a] - ghn * nvec[a])
        hs[base + a] = xi
        ft[a] = -kt * xi - eta_t * vt[a]
        trial2 += ft[a] * ft[a]
    return trial2


@formula(contract=True)
def spring_slide(hs, base, vt, ft, trial2, cap, kt, eta_t, slide_dashpot, dim):
    """Coulomb sliding: ft scaled to the cap, the spring reset to carry it alone,
    xi = -ft / kt, or with ``slide_dashpot`` together with the dashpot eta_t vt,
    xi = -(ft + eta_t vt) / kt. Returns (kt |xi|^2 / 2 after, ft . vt)."""
    scale = cap / math.sqrt(trial2)
    u_new = 0.0
    power = 0.0
    for a in range(dim):
        ft[a] *= scale
        if slide_dashpot:
            xi = -(ft[a] + eta_t * vt[a]) / kt
        else:
            xi = -ft[a] / kt
        hs[base + a] = xi
        u_new += xi * xi
        power += ft[a] * vt[a]
    u_new *= 0.5 * kt
    return u_new, power


@formula(contract=True)
def pair_history(par, nvec, overlap, gh, gp, hs, base, vt, ft, fij, dt, dim):
    """One contact: force on i from j into fij[D], its tangential part into ft[D], the spring
    xi = hs[base : base + D] updated in place.

    nvec[D] is the unit normal, gh[D] and gp[D] the relative surface velocities at the
    contact point at the half step (they advance the spring, as the drift advances the
    positions) and at the predicted velocities (the dashpots, as in the frictionless law);
    vt[D] is work space. Returns (k delta^Delta, dissipated power, sliding, U_t after the
    step) [force, energy / time, bool, energy].
    """
    f_el = elastic_magnitude(par.k, par.expo, overlap)
    gn, ghn, old2, new2, turn = spring_turn(hs, base, nvec, gp, gh, ft, dim)
    fn = fmax(f_el - par.eta * gn, 0.0 if par.clamp else -math.inf)
    lost = (f_el - fn) * gn
    u_old = 0.5 * par.kt * old2 if new2 > 0.0 else 0.0
    trial2 = spring_trial(hs, base, nvec, gp, gh, gn, ghn, turn, par.kt, par.eta_t, vt, ft,
                          dt, dim)
    cap = par.mu * abs(fn)
    sliding = trial2 > cap * cap
    if sliding:
        # Coulomb: the force at the cap, the spring reset to carry it (``slide_rule``)
        u_new, power = spring_slide(hs, base, vt, ft, trial2, cap, par.kt, par.eta_t,
                                    par.slide_dashpot, dim)
        lost += -power - (u_new - u_old) / dt
    else:
        u_new = 0.0
        for a in range(dim):
            u_new += hs[base + a] * hs[base + a]
            lost += par.eta_t * vt[a] * vt[a]
        u_new *= 0.5 * par.kt
    for a in range(dim):
        fij[a] = fn * nvec[a] + ft[a]
    return f_el, lost, sliding, u_new


@formula(contract=True)
def release(par, hs, base, dim):
    """A contact that opened: its spring zeroed; returns the energy kt |xi|^2 / 2 it
    stored."""
    s2 = 0.0
    for a in range(dim):
        s2 += hs[base + a] * hs[base + a]
        hs[base + a] = 0.0
    return 0.5 * par.kt * s2


@formula(contract=True)
def pair_energy(par, overlap, f_el):
    """Normal elastic energy of a contact from its overlap and k delta^Delta [energy] (the
    tangential spring's is returned by ``pair_history``)."""
    return f_el * overlap / (par.expo + 1.0)
