"""Frictional runs: rotations, contact history and their integration (docs/model.md,
"Friction"), for D = 2 and 3 and inertial SLLOD dynamics.

Particles carry a lab-frame angular velocity omega [N, R] (R = 1 in D = 2, the z component;
R = 3 in D = 3) and moment of inertia I_i = c m d_i^2 (c = 1/8 disk, 1/10 solid sphere). The
surfaces of a pair at the contact point move relative to each other with

    g_c = g_ij - (a_i omega_i + a_j omega_j) x n,       a_i = (d_i - delta) / 2,

g_ij the lab-frame relative velocity of the centres (Lees-Edwards jump included). The
tangential force F_t on i gives the torques tau_i = -a_i n x F_t and tau_j = -a_j n x F_t
(the lever arms reach the middle of the overlap: a_i + a_j = r, and the total angular
momentum is conserved), so that F_ij . g_ij + tau_i . omega_i + tau_j . omega_j = F_ij . g_c:
the contact's power on the relative surface motion, which is what the energy identity needs.

The step is the one of ``integrator.advance`` (kick, drift, forces at the predicted velocities,
kick), with I d omega / dt = tau kicked alongside u (``kick_rotation``; no SLLOD term: the
streaming is a translation). The tangential spring of each contact lives in ``history`` [N,
capacity, W] (W = the law's ``history_width``: the spring's D components, and whatever else the
law keeps), aligned with the Verlet list (entry m of row i is the pair (i, nbr[i, m])); the
force loop reads the Verlet list, so the short-list rebuilds do not touch it. At a Verlet
rebuild the old list is kept (``Saved``) and every new entry takes the spring of the same pair
(i, j) from it (``carry_history``), so it survives rebuilds and reordering. A listed pair that
is not in contact has its spring zeroed by the force loop.

The records of a run with rotations add the friction columns (``integrator.FR_*``): the
fraction of sliding contacts, the mean angular velocity about z (-gammadot/2 in a rigidly
rotating flow), both measured, and the power of the shear -gammadot V P_yx, integrated at
every step like S and the dissipation.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numba import njit

from shearjam.md._intrinsics import stack_vector
from shearjam.md.contact import history_pair, history_release, history_stride, law_for, pair_energy
from shearjam.md.forces import M_CONTACTS, M_DISSIPATION, M_EPOT, M_MAX_OVERLAP, M_VIRIAL_XY
from shearjam.md.target import formula

# friction measures of the force loop: fmeas[...]
FM_SLIDING = 0  # number of sliding contacts
FM_VIRIAL_YX = 1  # sum_{i<j} y_ij F_ij,x
FM_TANGENTIAL_ENERGY = 2  # sum kt |xi|^2 / 2
N_FM = 3

#: the per-particle and per-pair arrays a frictional EngineState adds (checkpoints save them)
FRICTION_ARRAYS = ("omega", "omega_pred", "torque", "history")


def rotation_components(dim: int) -> int:
    """Components of an angular velocity: 1 in D = 2 (about z), 3 in D = 3."""
    if dim not in (2, 3):
        raise ValueError(f"rotations need dim 2 or 3, got {dim}")
    return 1 if dim == 2 else 3


def history_shape(cfg, capacity: int) -> tuple[int, int, int]:
    """Shape [N, capacity, W] of the contact history of a run with Verlet rows of
    ``capacity`` entries: W is the width its law declares (``contact`` ``history_width``)."""
    return (cfg.n, capacity, law_for(cfg).history_width(cfg.dim))


class Rotation(NamedTuple):
    """Rotational state and contact history: omega, omega_pred (predicted, for the
    dashpots), torque [N, R] (1/time, 1/time, force length), inertia [N] (mass length^2),
    history [N, capacity, W] (the tangential spring of each Verlet entry, length, and what
    else the law keeps: ``contact`` ``history_width``)."""

    omega: np.ndarray
    omega_pred: np.ndarray
    torque: np.ndarray
    inertia: np.ndarray
    history: np.ndarray


class Saved(NamedTuple):
    """The Verlet list and history before a rebuild: nbr [N, capacity] uint32,
    count [N] int32, history [N, capacity, W]."""

    nbr: np.ndarray
    count: np.ndarray
    history: np.ndarray


def no_rotation() -> tuple[Rotation, Saved]:
    """The empty ``Rotation`` and ``Saved`` of a run without rotations (the step loop takes
    them in every run; compiled without rotations, it never reads them)."""
    flat = np.empty((0, 1))
    return (Rotation(flat, flat, flat, np.empty(0), np.empty((0, 0, 1))),
            Saved(np.empty((0, 0), np.uint32), np.empty(0, np.int32), np.empty((0, 0, 1))))


@njit(cache=True, error_model="numpy")
def carry_history(old_nbr, old_count, old_hist, nbr, count, hist):
    """Give each entry (i, nbr[i, m]) of the new Verlet list the spring of the same pair in
    the old list (a search of the old row i; rows hold j > i), zero for new pairs."""
    n = nbr.shape[0]
    cap = nbr.shape[1]
    d = hist.shape[2]
    for i in range(n):
        for m in range(min(count[i], cap)):
            j = nbr[i, m]
            for a in range(d):
                hist[i, m, a] = 0.0
            for q in range(min(old_count[i], old_nbr.shape[1])):
                if old_nbr[i, q] == j:
                    for a in range(d):
                        hist[i, m, a] = old_hist[i, q, a]
                    break


@njit(cache=True, error_model="numpy")
def save_lists(nbr, count, hist, saved):
    """Copy the Verlet list and its history into ``saved`` (same shapes)."""
    saved.nbr[:, :] = nbr
    saved.count[:] = count
    saved.history[:, :, :] = hist


@formula(contract=True)
def surface_velocity(g, u, omega, i, j, rate, dr, nvec, ai, aj, dim):
    """g[D] = relative surface velocity at the contact of i and j from the peculiar
    velocities u [N, D] and the angular velocities omega [N, R], with the lever arms ai, aj
    [length] and the unit normal nvec[D]."""
    for a in range(dim):
        g[a] = u[i, a] - u[j, a]
    g[0] += rate * dr[1]  # the shear flow's velocity difference
    if dim == 2:
        w = ai * omega[i, 0] + aj * omega[j, 0]
        g[0] += w * nvec[1]
        g[1] -= w * nvec[0]
    else:
        w0 = ai * omega[i, 0] + aj * omega[j, 0]
        w1 = ai * omega[i, 1] + aj * omega[j, 1]
        w2 = ai * omega[i, 2] + aj * omega[j, 2]
        g[0] -= w1 * nvec[2] - w2 * nvec[1]
        g[1] -= w2 * nvec[0] - w0 * nvec[2]
        g[2] -= w0 * nvec[1] - w1 * nvec[0]


@formula(contract=True)
def lever_arms(diam_i, diam_j, overlap):
    """The lever arms (a_i, a_j) [length] of a contact: to the middle of the overlap, so
    that a_i + a_j = r and the torques conserve the angular momentum (with d_i / 2 it would
    leak as delta n x F_t)."""
    return 0.5 * (diam_i - overlap), 0.5 * (diam_j - overlap)


@formula(contract=True)
def normal_cross(nvec, ft, dim):
    """n x F_t: (its z component, 0, 0) in D = 2, its three components in D = 3."""
    if dim == 2:
        return nvec[0] * ft[1] - nvec[1] * ft[0], 0.0, 0.0
    return (nvec[1] * ft[2] - nvec[2] * ft[1], nvec[2] * ft[0] - nvec[0] * ft[2],
            nvec[0] * ft[1] - nvec[1] * ft[0])


@formula(contract=True)
def add_torque(torque, i, arm, c0, c1, c2, dim):
    """torque[i] -= arm (n x F_t), with (c0, c1, c2) = ``normal_cross``."""
    torque[i, 0] -= arm * c0
    if dim == 3:
        torque[i, 1] -= arm * c1
        torque[i, 2] -= arm * c2


@formula(contract=True)
def kick_spin(omega, torque, inertia, i, h, pred, predict):
    """omega_i += h tau_i / I_i; with ``predict`` also pred_i = omega_i + h tau_i / I_i after
    the kick (the predicted angular velocity). Returns I_i |omega_i|^2 (after)."""
    s = h / inertia[i]
    kin = 0.0
    for a in range(omega.shape[1]):
        w = omega[i, a] + s * torque[i, a]
        omega[i, a] = w
        if predict:
            pred[i, a] = w + s * torque[i, a]
        kin += inertia[i] * w * w
    return kin


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def frictional_forces(x, u, upred, rot, diam, nbr, image, count, shifts, rate, dt, par, f,
                      measure, out, fmeas, dim):
    """Overwrite f [N, D] and rot.torque [N, R] with the contact forces and torques of every
    pair of the Verlet list (nbr, image [N, capacity], count [N]), updating the springs in
    rot.history. u, rot.omega are the half-step velocities (they advance the springs),
    upred, rot.omega_pred the predicted ones (the dashpots); ``dt`` [time] the step.

    out (``forces.PairOutput``) gets what ``forces.pair_forces`` gives it (the elastic
    energy including kt |xi|^2 / 2, the dissipation including the friction's), fmeas [N_FM]
    the friction measures (FM_*). ``measure`` and ``dim`` are literal.
    """
    numba.literally(measure)
    numba.literally(dim)
    omega, omega_pred, torque, inertia, hist = rot
    n = x.shape[0]
    cap = nbr.shape[1]
    width = history_stride(par, dim)  # the law's history_width, known at compile time
    xs = x.reshape(x.size)
    fs = f.reshape(f.size)
    hs = hist.reshape(hist.size)
    table = shifts.reshape(shifts.size)
    dr = stack_vector(dim)
    nvec = stack_vector(dim)
    gh = stack_vector(dim)
    gp = stack_vector(dim)
    vt = stack_vector(dim)
    ft = stack_vector(dim)
    fij = stack_vector(dim)
    f[:, :] = 0.0
    torque[:, :] = 0.0
    meas = out.measures
    meas[:] = 0.0
    fmeas[:] = 0.0
    if measure:
        out.virial[:, :] = 0.0
        out.contacts[:] = 0
    dissipation = 0.0
    virial_xy = 0.0
    virial_yx = 0.0
    n_contacts = 0.0
    n_sliding = 0.0
    epot = 0.0
    etan = 0.0
    max_ratio = 0.0
    for i in range(n):
        for m in range(count[i]):
            j = nbr[i, m]
            base = (i * cap + m) * width
            rc = image[i, m] * dim
            sig = 0.5 * (diam[i] + diam[j])
            r2 = 0.0
            for a in range(dim):
                dr[a] = xs[i * dim + a] - xs[j * dim + a] + table[rc + a]
                r2 += dr[a] * dr[a]
            if r2 >= sig * sig:
                # an open contact forgets its spring, and the spring's energy is lost
                dissipation += history_release(par, hs, base, dim) / dt
                continue
            r = np.sqrt(r2)
            inv_r = 1.0 / r
            overlap = sig - r
            for a in range(dim):
                nvec[a] = dr[a] * inv_r
            ai, aj = lever_arms(diam[i], diam[j], overlap)
            surface_velocity(gh, u, omega, i, j, rate, dr, nvec, ai, aj, dim)
            surface_velocity(gp, upred, omega_pred, i, j, rate, dr, nvec, ai, aj, dim)
            f_el, lost, sliding, u_t = history_pair(par, nvec, overlap, gh, gp, hs, base, vt,
                                                    ft, fij, dt, dim)
            for a in range(dim):
                fs[i * dim + a] += fij[a]
                fs[j * dim + a] -= fij[a]
            # torques -a n x F_t on both
            c0, c1, c2 = normal_cross(nvec, ft, dim)
            add_torque(torque, i, ai, c0, c1, c2, dim)
            add_torque(torque, j, aj, c0, c1, c2, dim)
            dissipation += lost
            virial_xy += dr[0] * fij[1]
            virial_yx += dr[1] * fij[0]
            if measure:
                for a in range(dim):
                    for b in range(dim):
                        out.virial[a, b] += dr[a] * fij[b]
                n_contacts += 1.0
                n_sliding += 1.0 if sliding else 0.0
                epot += pair_energy(par, overlap, f_el) + u_t
                etan += u_t
                max_ratio = max(max_ratio, overlap / sig)
                out.contacts[i] += 1
                out.contacts[j] += 1
    meas[M_DISSIPATION] = dissipation
    meas[M_VIRIAL_XY] = virial_xy
    fmeas[FM_VIRIAL_YX] = virial_yx
    if measure:
        meas[M_CONTACTS] = n_contacts
        meas[M_EPOT] = epot
        meas[M_MAX_OVERLAP] = max_ratio
        fmeas[FM_SLIDING] = n_sliding
        fmeas[FM_TANGENTIAL_ENERGY] = etan


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def kick_rotation(omega, torque, inertia, h, pred):
    """``kick_spin`` for every particle, predicting into pred where it has rows (an array
    [N, R], or empty). Returns sum_i I_i |omega_i|^2 (after)."""
    kin = 0.0
    predict = pred.shape[0] > 0
    for i in range(omega.shape[0]):
        kin += kick_spin(omega, torque, inertia, i, h, pred, predict)
    return kin
