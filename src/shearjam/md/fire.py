"""FIRE energy minimisation (Bitzek et al., PRL 97, 170201 (2006)) of a packing without shear
or dashpot, the kernel behind ``initial.random_packing`` and the jamming protocol
(``md.jamming``); compiled per D by ``md.kernels``.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit

from shearjam.md.forces import M_CONTACTS, M_EPOT, N_PAIR_MEASURES, PairOutput, Pairs, pair_forces
from shearjam.md.geometry import image_shifts, n_image_codes, wrap_positions
from shearjam.md.neighbors import build_near, build_neighbors

#: iterations between the energy checks of ``fire`` (when it makes them)
ENERGY_CHECK_EVERY = 20


@njit(cache=True, error_model="numpy")
def fire(x, diam, box, skin, lists, par, mass, max_iter, ftol, max_step, energy_tol, force_rel,
         dim):
    """FIRE relaxation of x[N, D] in place under the contact law ``par`` (its elastic part,
    ``law.elastic_part``), with the Verlet list of ``skin`` as the pair list (``lists``, a
    ``neighbors.Lists``). ``dim`` (= D) is a compile-time constant (``kernels``).

    It stops when max |F| < ftol. With energy_tol > 0 it also measures the energy every
    ``ENERGY_CHECK_EVERY`` iterations and stops when the energy per particle is below
    energy_tol (the packing is unjammed: FIRE only descends, so its minimum is lower still)
    or max |F| is below force_rel times the mean contact force (a jammed minimum, converged
    relative to its own forces: near jamming they are tiny, and an absolute tolerance would
    take most of the time). energy_tol = 0 makes the same steps as FIRE without the checks.

    Returns (iterations, max |F|, status): status 0 converged or finished, 1 the lists
    overflowed (grow them, ``neighbors.grow_lists``, and call again: FIRE restarts from the
    positions reached), 2 the energy fell below energy_tol.
    """
    numba.literally(dim)
    n = x.shape[0]
    d = dim
    nbr, image, count, all_i, all_j, all_image = lists[:6]
    v = np.zeros((n, d))
    f = np.zeros((n, d))
    zero_u = np.zeros((n, d))
    disp = np.zeros((n, d))
    out = PairOutput(np.zeros((d, d)), np.zeros(N_PAIR_MEASURES), np.zeros(n, np.int64))
    shifts = np.empty((n_image_codes(d), d))
    image_shifts(box, 0.0, shifts, d)
    wrap_positions(x, box, 0.0, d)
    if not _build(x, diam, box, skin, lists, d):
        return 0, np.inf, 1
    npairs = build_near(x, diam, nbr, image, count, shifts, skin, all_i, all_j, all_image, d)
    pairs = Pairs(all_i[:npairs], all_j[:npairs], all_image[:npairs])
    checks = energy_tol > 0.0
    mean_diam = diam.mean()
    pair_forces(x, zero_u, diam, pairs, shifts, 0.0, par, f, checks, out, False, d)
    dt, dt_max, alpha, alpha0 = 0.05, 0.5, 0.1, 0.1
    n_positive = 0
    fmax = np.inf
    for it in range(max_iter):
        fmax2 = 0.0
        for i in range(n):
            s = 0.0
            for a in range(d):
                s += f[i, a] * f[i, a]
            if s > fmax2:
                fmax2 = s
        fmax = np.sqrt(fmax2)
        if fmax < ftol:
            wrap_positions(x, box, 0.0, d)
            return it, fmax, 0
        if checks and it % ENERGY_CHECK_EVERY == 0:
            if out.measures[M_EPOT] < energy_tol * n:
                wrap_positions(x, box, 0.0, d)
                return it, fmax, 2
            contacts = out.measures[M_CONTACTS]
            trace = 0.0
            for a in range(d):
                trace += out.virial[a, a]
            # |r_ij| F_ij summed over contacts, over their number and a typical distance
            if contacts > 0.0 and fmax < force_rel * trace / (contacts * mean_diam):
                wrap_positions(x, box, 0.0, d)
                return it, fmax, 0
        power = 0.0
        vnorm2 = 0.0
        fnorm2 = 0.0
        for i in range(n):
            for a in range(d):
                power += f[i, a] * v[i, a]
                vnorm2 += v[i, a] * v[i, a]
                fnorm2 += f[i, a] * f[i, a]
        if power > 0.0:
            n_positive += 1
            if n_positive > 5:
                dt = min(dt * 1.1, dt_max)
                alpha *= 0.99
        else:
            n_positive = 0
            dt *= 0.5
            alpha = alpha0
            v[:, :] = 0.0
        for i in range(n):
            for a in range(d):
                v[i, a] += dt * f[i, a] / mass
        vnorm = np.sqrt(vnorm2)
        fnorm = np.sqrt(fnorm2)
        max_d2 = 0.0
        for i in range(n):
            step2 = 0.0
            for a in range(d):
                if fnorm > 0.0:
                    v[i, a] = (1.0 - alpha) * v[i, a] + alpha * vnorm * f[i, a] / fnorm
                step2 += (dt * v[i, a]) ** 2
            scale = 1.0 if step2 <= max_step * max_step else max_step / np.sqrt(step2)
            d2 = 0.0
            for a in range(d):
                dx = scale * dt * v[i, a]
                x[i, a] += dx
                disp[i, a] += dx
                d2 += disp[i, a] * disp[i, a]
            if d2 > max_d2:
                max_d2 = d2
        if 2.0 * np.sqrt(max_d2) >= skin:
            # positions stay unwrapped between builds: the pairs keep their image codes
            wrap_positions(x, box, 0.0, d)
            disp[:, :] = 0.0
            if not _build(x, diam, box, skin, lists, d):
                return it, fmax, 1
            npairs = build_near(x, diam, nbr, image, count, shifts, skin, all_i, all_j,
                                all_image, d)
            pairs = Pairs(all_i[:npairs], all_j[:npairs], all_image[:npairs])
        measure = checks and (it + 1) % ENERGY_CHECK_EVERY == 0
        pair_forces(x, zero_u, diam, pairs, shifts, 0.0, par, f, measure, out, False, d)
    wrap_positions(x, box, 0.0, d)
    return max_iter, fmax, 0


@njit(cache=True, error_model="numpy")
def _build(x, diam, box, skin, lists, dim):
    """Verlet list of the wrapped positions (no shear); False when it does not fit the
    arrays (rows, or the room for its pairs)."""
    count = lists.outer_count
    most = build_neighbors(x, diam, box, 0.0, skin, lists.outer_nbr, lists.outer_image, count,
                           dim)
    return most <= lists.outer_nbr.shape[1] and count.sum() <= lists.pair_i.shape[0]
