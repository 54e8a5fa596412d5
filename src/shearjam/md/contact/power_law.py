"""Power-law spring-dashpot normal contact (docs/model.md, "Contact force").

For a pair with minimum-image separation r_ij [D], n = r_ij / r, overlap delta = sigma_ij - r
> 0 and lab-frame relative velocity g_ij = u_i - u_j + gammadot y_ij e_x, the force on i is

    F_ij = [k delta^Delta - eta (g.n)] n                      (default)
    F_ij = max(k delta^Delta - eta (g.n), 0) n                (clamp)
    ... - eta (g - (g.n) n)                                   (tangential damping, added)

The elastic part k delta^Delta n derives from U(delta) = k delta^(Delta+1) / (Delta+1); the
dissipated power of a contact is (k delta^Delta n - F_ij) . g_ij >= 0. Units: k in
force / length^Delta, eta in mass / time.

The law has no per-pair history (``history_width`` 0): its force depends on the present
geometry and velocities only.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from shearjam.md.target import fmax, formula

if TYPE_CHECKING:
    from shearjam.config import RunConfig


def history_width(dim: int) -> int:
    """float64 values of per-pair history (e.g. a tangential spring) the law keeps: none."""
    return 0


class PowerLawParams(NamedTuple):
    """k [force / length^Delta], eta [mass / time], expo = Delta, clamp (F_n >= 0)."""

    k: float
    eta: float
    expo: float
    clamp: bool


#: the parameter record of the law (``contact`` resolves the compiled kernels by it)
RECORD = PowerLawParams


def params(cfg: RunConfig) -> PowerLawParams:
    """The law's parameters of a run."""
    return PowerLawParams(float(cfg.k), float(cfg.eta), float(cfg.delta), bool(cfg.clamp))


def elastic_part(par: PowerLawParams) -> PowerLawParams:
    """The conservative part of the law (no dashpot, no clamp): FIRE minimises its energy."""
    return par._replace(eta=0.0, clamp=False)


def stiffness(par: PowerLawParams) -> float:
    """d F_el / d delta at unit overlap, k Delta, never taken below k [force / length]
    (the time-step bound, ``config.max_time_step``)."""
    return par.k * max(par.expo, 1.0)


def elastic_force(par: PowerLawParams, overlap: np.ndarray | float) -> np.ndarray | float:
    """k delta^Delta [force]."""
    return par.k * np.asarray(overlap, float) ** par.expo


def elastic_energy(par: PowerLawParams, overlap: np.ndarray | float) -> np.ndarray | float:
    """U(delta) = k delta^(Delta+1) / (Delta+1) [energy]."""
    return elastic_force(par, overlap) * np.asarray(overlap, float) / (par.expo + 1.0)


@formula(contract=True)
def elastic_magnitude(k, expo, overlap):
    """k delta^Delta [force] on every backend: one branch on Delta (linear, Hertz via sqrt,
    else a pow: loop invariant, so it predicts perfectly)."""
    f_el = k * overlap
    if expo != 1.0:
        f_el = f_el * math.sqrt(overlap) if expo == 1.5 else k * overlap**expo
    return f_el


@formula(contract=True)
def force(k, eta, expo, clamp, tangential, dr, inv_r, overlap, g, fij, dim):
    """The law for one contact on every backend: the force on i from j into fij[D] from
    dr[D] = r_ij [length], 1 / r, the overlap [length] and g[D] = g_ij [length/time]; k
    [force/length^Delta], eta [mass/time], expo = Delta, ``clamp`` and ``tangential`` the
    law's options. Returns (k delta^Delta, dissipated power).
    """
    f_el = elastic_magnitude(k, expo, overlap)
    gn = 0.0
    for a in range(dim):
        gn += g[a] * dr[a]
    gn *= inv_r
    fn = fmax(f_el - eta * gn, 0.0 if clamp else -math.inf)  # branch-free clamp
    scale = fn * inv_r
    for a in range(dim):
        fij[a] = scale * dr[a]
    lost = (f_el - fn) * gn
    if tangential:
        # -eta times the tangential part g - (g.n) n of the relative velocity
        for a in range(dim):
            gt = g[a] - gn * dr[a] * inv_r
            fij[a] -= eta * gt
            lost += eta * gt * gt
    return f_el, lost


@formula(contract=True)
def pair(par, tangential, dr, inv_r, overlap, g, fij, dim):
    """``force`` with the law's parameter record (the CPU force loops' interface,
    ``contact.pair_force``); ``tangential`` and ``dim`` are compile-time constants of the
    calling kernel."""
    return force(par.k, par.eta, par.expo, par.clamp, tangential, dr, inv_r, overlap, g, fij,
                 dim)


@formula(contract=True)
def energy(expo, overlap, f_el):
    """U(delta) of a contact from its overlap and elastic force k delta^Delta [energy]."""
    return f_el * overlap / (expo + 1.0)


@formula(contract=True)
def pair_energy(par, overlap, f_el):
    """``energy`` with the law's parameter record (``contact.pair_energy``)."""
    return energy(par.expo, overlap, f_el)


class PairTerms(NamedTuple):
    """Per-contact results of ``reference``: force [M, D] on i from j, its normal component
    F.n [M] (positive = repulsive), elastic energy U [M], dissipated power [M]."""

    force: np.ndarray
    normal_force: np.ndarray
    energy: np.ndarray
    dissipation: np.ndarray


def reference(par: PowerLawParams, rij: np.ndarray, g: np.ndarray, sigma: np.ndarray,
              tangential: bool = False) -> PairTerms:
    """The law in numpy for M contacts (r < sigma): rij [M, D] minimum-image separations,
    g [M, D] lab-frame relative velocities, sigma [M] contact distances."""
    r = np.sqrt(np.einsum("ma,ma->m", rij, rij))
    normal = rij / r[:, None]
    overlap = sigma - r
    f_el = elastic_force(par, overlap)
    gn = np.einsum("ma,ma->m", g, normal)
    fn = f_el - par.eta * gn
    if par.clamp:
        fn = np.maximum(fn, 0.0)
    force = fn[:, None] * normal
    if tangential:
        force = force - par.eta * (g - gn[:, None] * normal)
    dissipation = np.einsum("ma,ma->m", f_el[:, None] * normal - force, g)
    return PairTerms(force, np.einsum("ma,ma->m", force, normal),
                     elastic_energy(par, overlap), dissipation)
