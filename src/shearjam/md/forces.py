"""Spring-dashpot normal contact forces, dimension-generic (MODEL.md, "Contact force").

The kernels read a flat list of pairs: pair_i, pair_j [P] uint32 (i < j) and pair_image [P]
uint8 (``neighbors.build_near``). For a pair, r_ij = r_i - r_j + shifts[image code] (the
minimum image chosen at the list build, ``geometry.image_shifts``), n = r_ij / r, overlap
delta = (d_i+d_j)/2 - r:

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

from shearjam.md._intrinsics import stack_vector

#: Layout of the measurement vector filled by ``pair_forces(..., measure=True)``.
M_DISSIPATION = 0
M_CONTACTS = 1
M_EPOT = 2
M_MAX_OVERLAP = 3
M_VIRIAL_XY = 4
N_PAIR_MEASURES = 5


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _pair_range(x, u, diam, pair_i, pair_j, pair_image, shifts, rate, k, eta, expo, clamp,
                tangential, f, measure, virial, pair_measures, contacts, dim):
    """Forces of the listed pairs, accumulated into f, virial, pair_measures and contacts
    (which the caller zeroes).

    ``tangential`` and ``measure`` are literal: each combination is its own specialisation,
    since run-time branches in the loop cost it a third of its speed. The loop body is
    written out in full (a per-pair function made it 1.5-3x slower); the small vectors live
    on the stack so that they stay in registers. One flat loop over pairs: a loop per
    particle over its 2-3 pairs mispredicted its exit about once per particle (2D: 15 vs
    11.6 ns per particle). The loop runs from 0 (with a start offset the index could be
    negative and every load would be checked: +1.3 ns per particle in 2D), over flat views
    of the [N, D] arrays (row offsets i * D with D literal, no multiplies by a stride),
    with the clamp as a max and one branch for the force law (8-10 % of the loop each).
    """
    numba.literally(tangential)
    numba.literally(measure)
    xs = x.reshape(x.size)
    us = u.reshape(u.size)
    fs = f.reshape(f.size)
    table = shifts.reshape(shifts.size)
    dr = stack_vector(dim)
    fij = stack_vector(dim)
    linear = expo == 1.0
    hertz = expo == 1.5
    floor = 0.0 if clamp else -np.inf  # the normal force is max(F_n, floor)
    dissipation = 0.0
    virial_xy = 0.0
    # measurements accumulate in registers, not through memory: virial_ab at a * D + b
    vir = stack_vector(16)
    for q in range(dim * dim):
        vir[q] = 0.0
    n_contacts = 0.0
    epot = 0.0
    max_ratio = 0.0
    for p in range(pair_i.shape[0]):
        i = pair_i[p]
        j = pair_j[p]
        ri = i * dim
        rj = j * dim
        rc = pair_image[p] * dim
        sig = 0.5 * (diam[i] + diam[j])
        r2 = 0.0
        for a in range(dim):
            dr[a] = xs[ri + a] - xs[rj + a] + table[rc + a]
            r2 += dr[a] * dr[a]
        if r2 >= sig * sig:
            continue
        r = np.sqrt(r2)
        inv_r = 1.0 / r
        overlap = sig - r
        f_el = k * overlap
        if not linear:
            f_el = f_el * np.sqrt(overlap) if hertz else k * overlap**expo
        # normal relative velocity (g.n); the shear flow adds gammadot * dy along x
        gn = rate * dr[1] * dr[0]
        for a in range(dim):
            gn += (us[ri + a] - us[rj + a]) * dr[a]
        gn *= inv_r
        fn = max(f_el - eta * gn, floor)
        scale = fn * inv_r
        for a in range(dim):
            fij[a] = scale * dr[a]
        lost = (f_el - fn) * gn
        if tangential:
            # -eta times the tangential part g - (g.n) n of the relative velocity
            for a in range(dim):
                ga = us[ri + a] - us[rj + a]
                if a == 0:
                    ga += rate * dr[1]
                gt = ga - gn * dr[a] * inv_r
                fij[a] -= eta * gt
                lost += eta * gt * gt
        for a in range(dim):
            fs[ri + a] += fij[a]
            fs[rj + a] -= fij[a]
        dissipation += lost
        virial_xy += dr[0] * fij[1]
        if measure:
            for a in range(dim):
                for b in range(dim):
                    vir[a * dim + b] += dr[a] * fij[b]
            n_contacts += 1.0
            epot += f_el * overlap
            max_ratio = max(max_ratio, overlap / sig)
            contacts[i] += 1
            contacts[j] += 1
    pair_measures[M_DISSIPATION] += dissipation
    pair_measures[M_VIRIAL_XY] += virial_xy
    if measure:
        for a in range(dim):
            for b in range(dim):
                virial[a, b] += vir[a * dim + b]
        pair_measures[M_CONTACTS] += n_contacts
        pair_measures[M_EPOT] += epot / (expo + 1.0)
        pair_measures[M_MAX_OVERLAP] = max(pair_measures[M_MAX_OVERLAP], max_ratio)


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def pair_forces(x, u, diam, pair_i, pair_j, pair_image,
                shifts, rate, k, eta, expo, clamp, tangential,
                f, measure, virial, pair_measures, contacts, dim):
    """Entry point from Python: dispatches to the kernel compiled for D = dim."""
    if dim == 2:
        _pair_forces(x, u, diam, pair_i, pair_j, pair_image,
                     shifts, rate, k, eta, expo, clamp, tangential,
                     f, measure, virial, pair_measures, contacts, 2)
    elif dim == 3:
        _pair_forces(x, u, diam, pair_i, pair_j, pair_image,
                     shifts, rate, k, eta, expo, clamp, tangential,
                     f, measure, virial, pair_measures, contacts, 3)
    else:
        _pair_forces(x, u, diam, pair_i, pair_j, pair_image,
                     shifts, rate, k, eta, expo, clamp, tangential,
                     f, measure, virial, pair_measures, contacts, 4)


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _pair_forces(x, u, diam, pair_i, pair_j, pair_image,
                 shifts, rate, k, eta, expo, clamp, tangential,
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
    _pair_slice(x, u, diam, pair_i, pair_j, pair_image,
                0, pair_i.shape[0], shifts, rate, k, eta, expo, clamp,
                tangential, f, measure, virial, pair_measures, contacts, dim)


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _pair_slice(x, u, diam, pair_i, pair_j, pair_image, lo, hi, shifts, rate, k, eta, expo, clamp,
                tangential, f, measure, virial, pair_measures, contacts, dim):
    """``_pair_range`` over the pairs lo..hi-1, with its run-time flags turned into literal
    ones."""
    numba.literally(dim)
    pi, pj, pc = pair_i[lo:hi], pair_j[lo:hi], pair_image[lo:hi]
    if tangential:
        if measure:
            _pair_range(x, u, diam, pi, pj, pc, shifts, rate, k, eta, expo, clamp, True, f,
                        True, virial, pair_measures, contacts, dim)
        else:
            _pair_range(x, u, diam, pi, pj, pc, shifts, rate, k, eta, expo, clamp, True, f,
                        False, virial, pair_measures, contacts, dim)
    elif measure:
        _pair_range(x, u, diam, pi, pj, pc, shifts, rate, k, eta, expo, clamp, False, f,
                    True, virial, pair_measures, contacts, dim)
    else:
        _pair_range(x, u, diam, pi, pj, pc, shifts, rate, k, eta, expo, clamp, False, f,
                    False, virial, pair_measures, contacts, dim)


@njit(cache=True, error_model="numpy", fastmath={"contract"}, parallel=True)
def thread_forces(x, u, diam, pair_i, pair_j, pair_image, segments, shifts, rate, k, eta, expo,
                  clamp, tangential, f, measure, virial, pair_measures, contacts, vbuf, mbuf,
                  dim):
    """``_pair_forces`` on T = segments.shape[0] - 2 threads, for a short list laid out by
    ``neighbors.build_near_owned``: thread t zeroes and fills the rows of f (and contacts) of
    its own particles N t / T to N (t + 1) / T from the pairs among them, then one thread
    adds the pairs across ranges. No shared buffer is written or summed. The measurements of
    each part go to vbuf[T + 1, D, D] and mbuf[T + 1, N_PAIR_MEASURES] and are summed in a
    fixed order: results depend on T, not on thread scheduling.
    """
    n = x.shape[0]
    threads = segments.shape[0] - 2
    for t in numba.prange(threads):
        first = n * t // threads
        last = n * (t + 1) // threads
        f[first:last, :] = 0.0
        mbuf[t, :] = 0.0
        if measure:
            vbuf[t, :, :] = 0.0
            contacts[first:last] = 0
        # literal D again: the parallel region does not pass the literal on
        if dim == 2:
            _pair_slice(x, u, diam, pair_i, pair_j, pair_image, segments[t], segments[t + 1],
                        shifts, rate, k, eta, expo, clamp, tangential, f, measure, vbuf[t],
                        mbuf[t], contacts, 2)
        elif dim == 3:
            _pair_slice(x, u, diam, pair_i, pair_j, pair_image, segments[t], segments[t + 1],
                        shifts, rate, k, eta, expo, clamp, tangential, f, measure, vbuf[t],
                        mbuf[t], contacts, 3)
        else:
            _pair_slice(x, u, diam, pair_i, pair_j, pair_image, segments[t], segments[t + 1],
                        shifts, rate, k, eta, expo, clamp, tangential, f, measure, vbuf[t],
                        mbuf[t], contacts, 4)
    mbuf[threads, :] = 0.0
    vbuf[threads, :, :] = 0.0
    _pair_slice(x, u, diam, pair_i, pair_j, pair_image, segments[threads],
                segments[threads + 1], shifts, rate, k, eta, expo, clamp, tangential, f,
                measure, vbuf[threads], mbuf[threads], contacts, dim)
    pair_measures[:] = 0.0
    for t in range(threads + 1):
        for q in range(pair_measures.shape[0]):
            if q == M_MAX_OVERLAP:
                pair_measures[q] = max(pair_measures[q], mbuf[t, q])
            else:
                pair_measures[q] += mbuf[t, q]
    if measure:
        virial[:, :] = 0.0
        for t in range(threads + 1):
            for a in range(dim):
                for b in range(dim):
                    virial[a, b] += vbuf[t, a, b]


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def rattler_free_contacts(x, diam, pair_i, pair_j, pair_image, shifts, contacts, dim):
    """Number of contacts left after removing rattlers (fewer than D + 1 contacts), iteratively.

    Returns (contacts among non-rattlers, number of non-rattlers). ``contacts`` is the per
    particle contact count from ``pair_forces``; it is copied, not changed.
    """
    n = x.shape[0]
    d = dim
    live = contacts.copy()
    rattler = np.zeros(n, np.bool_)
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
        for p in range(pair_i.shape[0]):
            i = pair_i[p]
            j = pair_j[p]
            if rattler[i] or rattler[j]:
                continue
            sig = 0.5 * (diam[i] + diam[j])
            r2 = 0.0
            for a in range(d):
                da = x[i, a] - x[j, a] + shifts[pair_image[p], a]
                r2 += da * da
            if r2 < sig * sig:
                live[i] += 1
                live[j] += 1
    total = 0
    kept = 0
    for i in range(n):
        if not rattler[i]:
            total += live[i]
            kept += 1
    return total // 2, kept
