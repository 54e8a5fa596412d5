"""Contact forces of the listed pairs, dimension-generic (docs/model.md, "Contact force").

The kernels read a flat list of pairs, ``Pairs``: i, j [P] uint32 (i < j) and image [P]
uint8 (``neighbors.build_near``). For a pair, r_ij = r_i - r_j + shifts[image code] (the
minimum image chosen at the list build, ``geometry.image_shifts``), overlap
delta = (d_i+d_j)/2 - r, and the lab-frame relative velocity written with peculiar
velocities u is g_ij = u_i - u_j + gammadot * dy_ij * e_x. The force of a contact is the
contact law's (``contact``: the kernel is picked by the class of the law's parameter record
and inlined into the loop here).

The dissipated power of a contact is (F_el n - F_ij) . g_ij, with F_el n the elastic part.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numba import njit

from shearjam.md._intrinsics import stack_vector
from shearjam.md.contact import pair_energy, pair_force

#: Layout of the measurement vector filled by ``pair_forces(..., measure=True)``.
M_DISSIPATION = 0
M_CONTACTS = 1
M_EPOT = 2
M_MAX_OVERLAP = 3
M_VIRIAL_XY = 4
N_PAIR_MEASURES = 5


class Pairs(NamedTuple):
    """A flat pair list: i < j [P] uint32, image [P] uint8 (codes of ``geometry``)."""

    i: np.ndarray
    j: np.ndarray
    image: np.ndarray


class PairOutput(NamedTuple):
    """What the force kernels measure besides f: virial [D, D] sum_{i<j} r_ij,a F_ij,b
    [force length], measures [N_PAIR_MEASURES] (layout M_*), contacts [N] int64 per
    particle."""

    virial: np.ndarray
    measures: np.ndarray
    contacts: np.ndarray


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _pair_range(x, u, diam, pairs, shifts, rate, par, f, out, tangential, measure, dim):
    """Forces of the listed pairs, accumulated into f [N, D] and out (which the caller
    zeroes); ``par`` is the contact law's parameter record.

    ``tangential``, ``measure`` and ``dim`` are literal: each combination is its own
    specialisation, since run-time branches in the loop cost it a third of its speed. The
    law's kernel is inlined (a per-pair function call made the loop 1.5-3x slower); the small
    vectors live on the stack so that they stay in registers. One flat loop over pairs: a
    loop per particle over its 2-3 pairs mispredicted its exit about once per particle (2D:
    15 vs 11.6 ns per particle). The loop runs from 0 (with a start offset the index could be
    negative and every load would be checked: +1.3 ns per particle in 2D), over flat views
    of the [N, D] arrays (row offsets i * D with D literal, no multiplies by a stride).
    """
    numba.literally(tangential)
    numba.literally(measure)
    numba.literally(dim)
    pair_i, pair_j, pair_image = pairs
    xs = x.reshape(x.size)
    us = u.reshape(u.size)
    fs = f.reshape(f.size)
    table = shifts.reshape(shifts.size)
    dr = stack_vector(dim)
    g = stack_vector(dim)
    fij = stack_vector(dim)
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
        overlap = sig - r
        for a in range(dim):
            g[a] = us[ri + a] - us[rj + a]
        g[0] += rate * dr[1]  # the shear flow's velocity difference
        f_el, lost = pair_force(par, tangential, dr, 1.0 / r, overlap, g, fij, dim)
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
            epot += pair_energy(par, overlap, f_el)
            max_ratio = max(max_ratio, overlap / sig)
            out.contacts[i] += 1
            out.contacts[j] += 1
    meas = out.measures
    meas[M_DISSIPATION] += dissipation
    meas[M_VIRIAL_XY] += virial_xy
    if measure:
        for a in range(dim):
            for b in range(dim):
                out.virial[a, b] += vir[a * dim + b]
        meas[M_CONTACTS] += n_contacts
        meas[M_EPOT] += epot
        meas[M_MAX_OVERLAP] = max(meas[M_MAX_OVERLAP], max_ratio)


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _pair_slice(x, u, diam, pairs, lo, hi, shifts, rate, par, f, measure, out, tangential, dim):
    """``_pair_range`` over the pairs lo..hi-1, with the run-time ``measure`` turned into a
    literal."""
    numba.literally(tangential)
    numba.literally(dim)
    part = Pairs(pairs.i[lo:hi], pairs.j[lo:hi], pairs.image[lo:hi])
    if measure:
        _pair_range(x, u, diam, part, shifts, rate, par, f, out, tangential, True, dim)
    else:
        _pair_range(x, u, diam, part, shifts, rate, par, f, out, tangential, False, dim)


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def pair_forces(x, u, diam, pairs, shifts, rate, par, f, measure, out, tangential, dim):
    """Overwrite f[N, D] with the contact forces on every particle (one thread).

    Every call sets out.measures[M_DISSIPATION] (dissipation rate) and [M_VIRIAL_XY]
    (sum_{i<j} x_ij F_ij,y), cheap enough to integrate the energy budget at every step. When
    ``measure`` is true also fill out.virial, the rest of out.measures (number of contacts,
    elastic energy, largest overlap / contact distance) and out.contacts. Units: force =
    k length^Delta, virial = force length. ``tangential`` and ``dim`` (= D) are compile-time
    constants (the closures of ``kernels``).
    """
    numba.literally(tangential)
    numba.literally(dim)
    f[:, :] = 0.0
    out.measures[:] = 0.0
    if measure:
        out.virial[:, :] = 0.0
        out.contacts[:] = 0
    _pair_slice(x, u, diam, pairs, 0, pairs.i.shape[0], shifts, rate, par, f, measure, out,
                tangential, dim)


@njit(cache=True, error_model="numpy", fastmath={"contract"}, parallel=True)
def thread_forces(x, u, diam, pairs, segments, shifts, rate, par, f, measure, out, vbuf, mbuf,
                  tangential, dim):
    """``pair_forces`` on T = segments.shape[0] - 2 threads, for a short list laid out by
    ``neighbors.build_near_owned``: thread t zeroes and fills the rows of f (and contacts) of
    its own particles N t / T to N (t + 1) / T from the pairs among them, then one thread
    adds the pairs across ranges. No shared buffer is written or summed. The measurements of
    each part go to vbuf[T + 1, D, D] and mbuf[T + 1, N_PAIR_MEASURES] and are summed in a
    fixed order: results depend on T, not on thread scheduling.
    """
    numba.literally(tangential)
    numba.literally(dim)
    n = x.shape[0]
    threads = segments.shape[0] - 2
    contacts = out.contacts
    for t in numba.prange(threads):
        first = n * t // threads
        last = n * (t + 1) // threads
        f[first:last, :] = 0.0
        mbuf[t, :] = 0.0
        if measure:
            vbuf[t, :, :] = 0.0
            contacts[first:last] = 0
        _pair_slice(x, u, diam, pairs, segments[t], segments[t + 1], shifts, rate, par, f,
                    measure, PairOutput(vbuf[t], mbuf[t], contacts), tangential, dim)
    mbuf[threads, :] = 0.0
    vbuf[threads, :, :] = 0.0
    _pair_slice(x, u, diam, pairs, segments[threads], segments[threads + 1], shifts, rate, par,
                f, measure, PairOutput(vbuf[threads], mbuf[threads], contacts), tangential, dim)
    meas = out.measures
    meas[:] = 0.0
    for t in range(threads + 1):
        for q in range(meas.shape[0]):
            if q == M_MAX_OVERLAP:
                meas[q] = max(meas[q], mbuf[t, q])
            else:
                meas[q] += mbuf[t, q]
    if measure:
        out.virial[:, :] = 0.0
        for t in range(threads + 1):
            for a in range(dim):
                for b in range(dim):
                    out.virial[a, b] += vbuf[t, a, b]


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def rattler_free_contacts(x, diam, pairs, shifts, contacts, dim):
    """Number of contacts left after removing rattlers (fewer than D + 1 contacts), iteratively.

    Returns (contacts among non-rattlers, number of non-rattlers). ``contacts`` is the per
    particle contact count from ``pair_forces``; it is copied, not changed.
    """
    pair_i, pair_j, pair_image = pairs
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
