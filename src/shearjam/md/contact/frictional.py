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
to mu |F_n| and the spring is set to carry the cap alone, xi = -F_t / kt. With mu = 0 every
contact slides with F_t = 0 and xi = 0: the frictionless law.

Units: kt in force / length, eta_t in mass / time, mu dimensionless. The tangential spring
stores U_t = kt |xi|^2 / 2 (part of the elastic energy). The dissipated power of a contact is
the normal one, (k delta^Delta - F_n) g_n, plus eta_t |v_t|^2 while it sticks, or
-F_t . v_t - dU_t/dt while it slides (dU_t/dt over the step); a contact that opens loses the
energy of its spring, which counts as dissipated in that step.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit

from shearjam.md.contact import power_law

if TYPE_CHECKING:
    from shearjam.config import RunConfig

#: float64 values of history per pair: the tangential spring xi, D of them (D = 2, 3; the
#: arrays are [N, capacity, D]), at most 3
HISTORY_WIDTH = 3


class FrictionalParams(NamedTuple):
    """k [force / length^Delta], eta [mass / time], expo = Delta, clamp (F_n >= 0) of the
    normal law; kt [force / length], eta_t [mass / time], mu of the tangential one."""

    k: float
    eta: float
    expo: float
    clamp: bool
    kt: float
    eta_t: float
    mu: float


#: the parameter record of the law
RECORD = FrictionalParams


def params(cfg: RunConfig) -> FrictionalParams:
    """The law's parameters of a run."""
    return FrictionalParams(float(cfg.k), float(cfg.eta), float(cfg.delta), bool(cfg.clamp),
                            float(cfg.kt), float(cfg.eta_t), float(cfg.mu))


def normal_part(par: FrictionalParams) -> power_law.PowerLawParams:
    """The normal law alone (``power_law``)."""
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


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract"})
def pair_history(par, nvec, overlap, gh, gp, hs, base, vt, ft, fij, dt, dim):
    """One contact: force on i from j into fij[D], its tangential part into ft[D], the spring
    xi = hs[base : base + D] updated in place.

    nvec[D] is the unit normal, gh[D] and gp[D] the relative surface velocities at the
    contact point at the half step (they advance the spring, as the drift advances the
    positions) and at the predicted velocities (the dashpots, as in the frictionless law);
    vt[D] is work space. Returns (k delta^Delta, dissipated power, sliding, U_t after the
    step) [force, energy / time, bool, energy].
    """
    f_el = par.k * overlap
    if par.expo != 1.0:
        f_el = f_el * np.sqrt(overlap) if par.expo == 1.5 else par.k * overlap**par.expo
    gn = 0.0
    ghn = 0.0
    xn = 0.0
    old2 = 0.0
    for a in range(dim):
        gn += gp[a] * nvec[a]
        ghn += gh[a] * nvec[a]
        xn += hs[base + a] * nvec[a]
        old2 += hs[base + a] * hs[base + a]
    fn = max(f_el - par.eta * gn, 0.0 if par.clamp else -np.inf)
    lost = (f_el - fn) * gn
    # turn the spring into the tangent plane, keeping its length
    new2 = 0.0
    for a in range(dim):
        ft[a] = hs[base + a] - xn * nvec[a]
        new2 += ft[a] * ft[a]
    turn = np.sqrt(old2 / new2) if new2 > 0.0 else 0.0
    u_old = 0.5 * par.kt * old2 if new2 > 0.0 else 0.0
    trial2 = 0.0
    for a in range(dim):
        vt[a] = gp[a] - gn * nvec[a]
        xi = turn * ft[a] + dt * (gh[a] - ghn * nvec[a])
        hs[base + a] = xi
        ft[a] = -par.kt * xi - par.eta_t * vt[a]
        trial2 += ft[a] * ft[a]
    cap = par.mu * abs(fn)
    sliding = trial2 > cap * cap
    if sliding:
        # Coulomb: the force at the cap, the spring carrying it alone
        scale = cap / np.sqrt(trial2)
        u_new = 0.0
        power = 0.0
        for a in range(dim):
            ft[a] *= scale
            xi = -ft[a] / par.kt
            hs[base + a] = xi
            u_new += xi * xi
            power += ft[a] * vt[a]
        u_new *= 0.5 * par.kt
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


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract"})
def pair_energy(par, overlap, f_el):
    """Normal elastic energy of a contact from its overlap and k delta^Delta [energy] (the
    tangential spring's is returned by ``pair_history``)."""
    return f_el * overlap / (par.expo + 1.0)
