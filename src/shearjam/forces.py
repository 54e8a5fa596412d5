"""Spring-dashpot normal contact forces, dimension-generic (MODEL.md, "Contact force").

For a pair with r_ij = r_i - r_j (minimum image), n = r_ij / r, overlap delta = (d_i+d_j)/2 - r:

    F_ij = [k delta^Delta - eta (g_ij . n)] n,   g_ij = u_i - u_j + gammadot * dy_ij * e_x,

with g_ij the lab-frame relative velocity written with peculiar velocities u. Options: clamp
the normal force at zero; dashpot on the full relative velocity (-eta g_ij).

The dissipated power of a contact is (k delta^Delta n - F_ij) . g_ij, which is
eta (g.n)^2 for the default model (the elastic part is conservative).
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit

from .geometry import separation

#: Layout of the measurement vector filled by ``pair_forces(..., measure=True)``.
M_DISSIPATION = 0
M_CONTACTS = 1
M_EPOT = 2
M_MAX_OVERLAP = 3
M_VIRIAL_XY = 4
N_PAIR_MEASURES = 5


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _pair_range(x, u, diam, nbr, count, lo, hi, box, offset, rate, k, eta, expo, clamp,
                tangential, f, measure, virial, pair_measures, contacts, dim):
    """Forces of the pairs listed for particles lo..hi-1, accumulated into f, virial,
    pair_measures and contacts (which the caller zeroes). The loop body is written out in
    full: splitting it into a per-pair function made the kernel 1.5-3x slower."""
    dr = np.empty(dim)
    fij = np.empty(dim)
    linear = expo == 1.0
    hertz = expo == 1.5
    dissipation = 0.0
    virial_xy = 0.0
    for i in range(lo, hi):
        di = diam[i]
        for m in range(count[i]):
            j = nbr[i, m]
            sig = 0.5 * (di + diam[j])
            r2 = separation(x, i, j, box, offset, dr, dim)
            if r2 >= sig * sig:
                continue
            r = np.sqrt(r2)
            inv_r = 1.0 / r
            overlap = sig - r
            if linear:
                f_el = k * overlap
            elif hertz:
                f_el = k * overlap * np.sqrt(overlap)
            else:
                f_el = k * overlap**expo
            # normal relative velocity (g.n); the shear flow adds gammadot * dy along x
            gn = (u[i, 0] - u[j, 0] + rate * dr[1]) * dr[0]
            for a in range(1, dim):
                gn += (u[i, a] - u[j, a]) * dr[a]
            gn *= inv_r
            fn = f_el - eta * gn
            if clamp and fn < 0.0:
                fn = 0.0
            scale = fn * inv_r
            for a in range(dim):
                fij[a] = scale * dr[a]
            lost = (f_el - fn) * gn
            if tangential:
                # -eta times the tangential part g - (g.n) n of the relative velocity
                for a in range(dim):
                    ga = u[i, a] - u[j, a]
                    if a == 0:
                        ga += rate * dr[1]
                    gt = ga - gn * dr[a] * inv_r
                    fij[a] -= eta * gt
                    lost += eta * gt * gt
            for a in range(dim):
                f[i, a] += fij[a]
                f[j, a] -= fij[a]
            dissipation += lost
            virial_xy += dr[0] * fij[1]
            if measure:
                for a in range(dim):
                    for b in range(dim):
                        virial[a, b] += dr[a] * fij[b]
                pair_measures[M_CONTACTS] += 1.0
                pair_measures[M_EPOT] += f_el * overlap / (expo + 1.0)
                ratio = overlap / sig
                if ratio > pair_measures[M_MAX_OVERLAP]:
                    pair_measures[M_MAX_OVERLAP] = ratio
                contacts[i] += 1
                contacts[j] += 1
    pair_measures[M_DISSIPATION] += dissipation
    pair_measures[M_VIRIAL_XY] += virial_xy


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def pair_forces(x, u, diam, nbr, count, box, offset, rate, k, eta, expo, clamp, tangential,
                f, measure, virial, pair_measures, contacts, dim):
    """Entry point from Python: dispatches to the kernel compiled for D = dim."""
    if dim == 2:
        _pair_forces(x, u, diam, nbr, count, box, offset, rate, k, eta, expo, clamp, tangential,
                     f, measure, virial, pair_measures, contacts, 2)
    elif dim == 3:
        _pair_forces(x, u, diam, nbr, count, box, offset, rate, k, eta, expo, clamp, tangential,
                     f, measure, virial, pair_measures, contacts, 3)
    else:
        _pair_forces(x, u, diam, nbr, count, box, offset, rate, k, eta, expo, clamp, tangential,
                     f, measure, virial, pair_measures, contacts, 4)


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _pair_forces(x, u, diam, nbr, count, box, offset, rate, k, eta, expo, clamp, tangential,
                 f, measure, virial, pair_measures, contacts, dim):
    """Overwrite f[N, D] with the contact forces on every particle (one thread).

    Every call sets pair_measures[M_DISSIPATION] (dissipation rate) and [M_VIRIAL_XY]
    (sum_{i<j} x_ij F_ij,y), cheap enough to integrate the energy budget at every step. When
    ``measure`` is true also fill virial[D, D] with sum_{i<j} r_ij,a F_ij,b (not divided by the
    volume), the rest of pair_measures (number of contacts, elastic energy, largest overlap /
    contact distance) and contacts[N] with each particle's contact count. Units: force =
    k length^Delta, virial = force length. ``dim`` = D, a compile-time constant of each
    specialisation.
    """
    numba.literally(dim)
    f[:, :] = 0.0
    pair_measures[:] = 0.0
    if measure:
        virial[:, :] = 0.0
        contacts[:] = 0
    _pair_range(x, u, diam, nbr, count, 0, x.shape[0], box, offset, rate, k, eta, expo, clamp,
                tangential, f, measure, virial, pair_measures, contacts, dim)


@njit(cache=True, error_model="numpy", fastmath={"contract"}, parallel=True)
def pair_forces_threaded(x, u, diam, nbr, count, box, offset, rate, k, eta, expo, clamp,
                         tangential, f, measure, virial, pair_measures, contacts, fbuf, vbuf,
                         mbuf, cbuf, dim):
    """``_pair_forces`` split over fbuf.shape[0] slices of the half list, one per thread.

    Each slice (an equal share of the listed pairs) accumulates into its own buffers
    fbuf[T, N, D], vbuf[T, D, D], mbuf[T, N_PAIR_MEASURES], cbuf[T, N], which are then summed
    in a fixed order: results depend on the number of slices, not on thread scheduling.
    """
    n = x.shape[0]
    slices = fbuf.shape[0]
    bounds = np.zeros(slices + 1, np.int64)
    total = 0
    for i in range(n):
        total += count[i]
    done = 0
    t = 1
    for i in range(n):
        done += count[i]
        while t < slices and done * slices >= t * total:
            bounds[t] = i + 1
            t += 1
    for rest in range(t, slices + 1):
        bounds[rest] = n
    for t in numba.prange(slices):
        fbuf[t, :, :] = 0.0
        mbuf[t, :] = 0.0
        if measure:
            vbuf[t, :, :] = 0.0
            cbuf[t, :] = 0
        _pair_range(x, u, diam, nbr, count, bounds[t], bounds[t + 1], box, offset, rate, k,
                    eta, expo, clamp, tangential, fbuf[t], measure, vbuf[t], mbuf[t], cbuf[t],
                    dim)
    for i in numba.prange(n):
        for a in range(dim):
            acc = 0.0
            for t in range(slices):
                acc += fbuf[t, i, a]
            f[i, a] = acc
        if measure:
            c = 0
            for t in range(slices):
                c += cbuf[t, i]
            contacts[i] = c
    pair_measures[:] = 0.0
    for t in range(slices):
        for q in range(pair_measures.shape[0]):
            if q == M_MAX_OVERLAP:
                pair_measures[q] = max(pair_measures[q], mbuf[t, q])
            else:
                pair_measures[q] += mbuf[t, q]
    if measure:
        virial[:, :] = 0.0
        for t in range(slices):
            for a in range(dim):
                for b in range(dim):
                    virial[a, b] += vbuf[t, a, b]


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def rattler_free_contacts(x, diam, nbr, count, box, offset, contacts, dim):
    """Number of contacts left after removing rattlers (fewer than D + 1 contacts), iteratively.

    Returns (contacts among non-rattlers, number of non-rattlers). ``contacts`` is the per
    particle contact count from ``pair_forces``; it is copied, not changed.
    """
    n = x.shape[0]
    d = dim
    live = contacts.copy()
    rattler = np.zeros(n, np.bool_)
    dr = np.empty(d)
    changed = True
    while changed:
        changed = False
        for i in range(n):
            if not rattler[i] and live[i] < d + 1:
                rattler[i] = True
                changed = True
        if not changed:
            break
        live[:] = 0
        for i in range(n):
            if rattler[i]:
                continue
            for m in range(count[i]):
                j = nbr[i, m]
                if rattler[j]:
                    continue
                sig = 0.5 * (diam[i] + diam[j])
                if separation(x, i, j, box, offset, dr, d) < sig * sig:
                    live[i] += 1
                    live[j] += 1
    total = 0
    kept = 0
    for i in range(n):
        if not rattler[i]:
            total += live[i]
            kept += 1
    return total // 2, kept
