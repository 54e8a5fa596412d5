"""Verlet neighbour lists built from a Lees-Edwards-aware cell list, dimension-generic.

The list holds each pair once (j > i) whose minimum-image distance is below
(d_i + d_j)/2 + skin. It stays valid while

    2 max_i |s_i| + gammadot * t_since_build * (d_max + skin) < skin,

with s_i = r_i(t) - r_i(t_b) - gammadot t (y_i(t_b) - L/2) e_x the displacement of i since
the build at t_b less the streaming at its height then (positions unwrapped since t_b). The
separation of a pair changes by s_i - s_j + gammadot t y_ij(t_b) e_x, exactly (for a pair
across the y boundary the image's offset grows by gammadot L t as well), and
|y_ij(t_b)| <= d_max + skin for any pair that could have come into contact (see
``needs_rebuild``).

The engine keeps two lists: the Verlet list (skin ``skin``, from the cell list, rebuilt
rarely) and a short list with a small ``near_skin`` built from it (``build_near``: one pass
over the listed pairs), which is what the force loop reads. Fewer listed non-contacts make
the force loop faster (its contact test is a branch that mispredicts on them), and so does
listing the pairs in contact at the build first. The short
list is valid by the criterion above with its own skin and displacements since its build; it
can be rebuilt from the Verlet list while that still holds every pair closer than
(d_i + d_j)/2 + near_skin, i.e. while the criterion holds with skin - near_skin on the right
(the displacement since the Verlet build is bounded by the sum of the largest ones of each
short-list period).

Arrays: the Verlet list is nbr[N, capacity] uint32 (unsigned, so the kernels need no
negative-index checks), image[N, capacity] uint8 (the image code of each pair,
``geometry.separation_image``) and count[N] int32; the short list is flat: pair_i < pair_j [P]
uint32 and pair_image [P] uint8, the contacts first.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numba import njit

from shearjam.md._intrinsics import stack_vector
from shearjam.md.geometry import cell_index, separation_image, sheared_row_x, wrap_cell
from shearjam.md.target import formula

#: dtype of the neighbour indices
NBR_DTYPE = np.uint32


class Lists(NamedTuple):
    """The Verlet list and the room for the short list, as the kernels take them.

    outer_nbr [N, capacity] uint32, outer_image [N, capacity] uint8, outer_count [N] int32
    (the Verlet list); pair_i, pair_j [room] uint32, pair_image [room] uint8 (the short
    list, of which the kernels report how many are current); segments [T + 2] int64, the
    bounds of its parts for T threads (``build_near_owned``; T = 1: [0, P, P]).
    """

    outer_nbr: np.ndarray
    outer_image: np.ndarray
    outer_count: np.ndarray
    pair_i: np.ndarray
    pair_j: np.ndarray
    pair_image: np.ndarray
    segments: np.ndarray


def empty_lists(n: int, capacity: int, room: int = 0) -> Lists:
    """Lists for N particles with ``capacity`` neighbours per row and ``room`` pairs in the
    short list (by default none: the first build overflows and ``grow_lists`` sizes it),
    laid out for one thread."""
    return Lists(np.empty((n, capacity), NBR_DTYPE), np.empty((n, capacity), np.uint8),
                 np.zeros(n, np.int32), np.empty(room, NBR_DTYPE), np.empty(room, NBR_DTYPE),
                 np.empty(room, np.uint8), np.zeros(3, np.int64))


def lists_fit(lists: Lists) -> bool:
    """Whether the last Verlet build (its counts, complete even when it overflowed) fits
    the arrays: every neighbour in its row, every Verlet pair in the short-list room."""
    count = lists.outer_count
    return (int(count.max(initial=0)) <= lists.outer_nbr.shape[1]
            and int(count.sum()) <= lists.pair_i.size)


def grow_lists(lists: Lists) -> Lists:
    """The one growth policy of the lists, after a build reported an overflow: the arrays
    that were too small for its counts are replaced (contents dropped: the caller builds
    again), with 50 % more neighbours per row and 25 % more pairs than needed."""
    count = lists.outer_count
    top, total = int(count.max(initial=0)), int(count.sum())
    if top > lists.outer_nbr.shape[1]:
        shape = (count.size, int(top * 1.5) + 1)
        lists = lists._replace(outer_nbr=np.empty(shape, NBR_DTYPE),
                               outer_image=np.empty(shape, np.uint8))
    if total > lists.pair_i.size:
        room = int(total * 1.25) + 64  # every Verlet pair, and growth
        lists = lists._replace(pair_i=np.empty(room, NBR_DTYPE), pair_j=np.empty(room, NBR_DTYPE),
                               pair_image=np.empty(room, np.uint8))
    return lists


@formula(inline=False)  # (called from kernels compiled with contraction; see md.target)
def needs_rebuild(max_disp, rate, time_since_build, dmax, skin, margin):
    """True when a list of this skin may have missed a pair closer than (d_i + d_j)/2 +
    margin (criterion in the module docstring, margin 0 for contacts)."""
    return 2.0 * max_disp + rate * time_since_build * (dmax + skin) >= skin - margin


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract"})
def _listed_r2(xs, table, i, j, code, dim):
    """|r_i - r_j + shifts[code]|^2 of a listed pair, from flat views of x and the shift
    table (``build_near``)."""
    ri = i * dim
    rj = j * dim
    rc = code * dim
    r2 = 0.0
    for a in range(dim):
        da = xs[ri + a] - xs[rj + a] + table[rc + a]
        r2 += da * da
    return r2


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def build_near(x, diam, outer_nbr, outer_image, outer_count, shifts, skin, pair_i, pair_j,
               pair_image, dim):
    """The short list: the pairs of the Verlet list (outer_*) now closer than
    (d_i + d_j)/2 + skin, flat (pair_i < pair_j [P] uint32, pair_image [P] uint8): first
    the pairs in contact now, then the others. x is unwrapped since the Verlet list was built
    and shifts is the image table at this step; the arrays need room for every pair of the
    Verlet list. Returns P.

    Contacts last many steps, so with them first the force loop's contact test mostly goes
    the same way as for the pair before (3D: 10 % fewer cycles). Each listed pair is written
    at the next free slot from the front and from the back, and kept by advancing one of the
    two ends: no branch on the distance tests, which go either way unpredictably.
    """
    xs = x.reshape(x.size)
    table = shifts.reshape(shifts.size)
    front = 0
    back = pair_i.shape[0] - 1
    for i in range(x.shape[0]):
        for m in range(outer_count[i]):
            j = outer_nbr[i, m]
            code = outer_image[i, m]
            sig = 0.5 * (diam[i] + diam[j])
            cut = sig + skin
            r2 = _listed_r2(xs, table, i, j, code, dim)
            pair_i[front] = i
            pair_j[front] = j
            pair_image[front] = code
            pair_i[back] = i
            pair_j[back] = j
            pair_image[back] = code
            touching = r2 < sig * sig
            front += touching
            back -= (r2 < cut * cut) and not touching
    # the near pairs fill the back from the end down: move them up behind the contacts
    near = pair_i.shape[0] - 1 - back
    for q in range(near):
        pair_i[front + q] = pair_i[back + 1 + q]
        pair_j[front + q] = pair_j[back + 1 + q]
        pair_image[front + q] = pair_image[back + 1 + q]
    return front + near


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def build_near_owned(x, diam, outer_nbr, outer_image, outer_count, shifts, skin, pair_i, pair_j,
                     pair_image, segments, dim):
    """``build_near`` for T = segments.shape[0] - 2 threads, each owning the particles
    N t / T to N (t + 1) / T: first the pairs of each thread's own particles (from
    segments[t] to segments[t + 1]), then the pairs across ranges (segments[T] to
    segments[T + 1] = P); contacts first in each. A thread can then add the forces of its
    pairs straight into f. Slab numbering keeps the pairs across ranges few (the boundaries
    of the ranges and the y boundary). Returns P."""
    n = x.shape[0]
    threads = segments.shape[0] - 2
    owner = np.empty(n, np.int64)
    for t in range(threads):
        for i in range(n * t // threads, n * (t + 1) // threads):
            owner[i] = t
    xs = x.reshape(x.size)
    table = shifts.reshape(shifts.size)
    # class of each Verlet pair: 2 * segment + (0 in contact, 1 near), -1 dropped
    klass = np.empty(outer_count.sum(), np.int64)
    counts = np.zeros(2 * (threads + 1), np.int64)
    q = 0
    for i in range(n):
        for m in range(outer_count[i]):
            j = outer_nbr[i, m]
            sig = 0.5 * (diam[i] + diam[j])
            cut = sig + skin
            r2 = _listed_r2(xs, table, i, j, outer_image[i, m], dim)
            c = -1
            if r2 < cut * cut:
                segment = owner[i] if owner[i] == owner[j] else threads
                c = 2 * segment + (0 if r2 < sig * sig else 1)
                counts[c] += 1
            klass[q] = c
            q += 1
    start = np.empty(counts.shape[0], np.int64)
    total = 0
    for c in range(counts.shape[0]):
        start[c] = total
        total += counts[c]
    for segment in range(threads + 1):
        segments[segment] = start[2 * segment]
    segments[threads + 1] = total
    q = 0
    for i in range(n):
        for m in range(outer_count[i]):
            c = klass[q]
            q += 1
            if c >= 0:
                p = start[c]
                start[c] = p + 1
                pair_i[p] = i
                pair_j[p] = outer_nbr[i, m]
                pair_image[p] = outer_image[i, m]
    return total


@njit(cache=True, error_model="numpy")
def _store(nbr, image, count, i, j, code):
    c = count[i]
    if c < nbr.shape[1]:
        nbr[i, c] = j
        image[i, c] = code
    count[i] = c + 1


@njit(cache=True, error_model="numpy")
def _build_brute(x, diam, box, offset, skin, nbr, image, count, d):
    n = x.shape[0]
    dr = stack_vector(d)
    for i in range(n):
        for j in range(i + 1, n):
            cut = 0.5 * (diam[i] + diam[j]) + skin
            r2, code = separation_image(x, i, j, box, offset, dr, d)
            if r2 < cut * cut:
                _store(nbr, image, count, i, j, code)


@njit(cache=True, error_model="numpy")
def _build_cells(x, diam, box, offset, skin, nbr, image, count, ncell, d):
    """Cell-list search over a half stencil: each pair of neighbouring cells is visited
    from one side only, so no candidate is rejected for its index (j > i within the own
    cell only). The cells of a row across the y boundary are taken around x_i -+ offset.

    Offsets (o_x, o_y, o_z, ...) of a cell are ordered by o_y, then o_z, ..., then o_x; the
    stencil is the own cell and the offsets whose first non-zero component is +1. A pair of
    particles in rows r and r + 1 is found from the particle in row r only, through the
    boundary as well (from the top row, row 0 is the image above, shifted by +offset).
    Integer divisions are kept out of the particle loop (the stencil is a table, cells wrap
    by comparison).
    """
    n = x.shape[0]
    inv_width = ncell / box
    home = np.empty((n, d), np.int64)
    cell_of = np.empty(n, np.int64)
    for i in range(n):
        c = 0
        mult = 1
        for a in range(d):
            ca = cell_index(x[i, a], inv_width, ncell)
            home[i, a] = ca
            c += ca * mult
            mult *= ncell
        cell_of[i] = c
    total = ncell**d
    start = np.zeros(total + 1, np.int64)
    for i in range(n):
        start[cell_of[i] + 1] += 1
    for c in range(total):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    members = np.empty(n, np.int64)
    for i in range(n):
        members[fill[cell_of[i]]] = i
        fill[cell_of[i]] += 1

    # rows of the stencil over the axes 1..D-1: steps[row, a] in -1..1, and the first x
    # offset taken in that row (-1: all three; 0: the own cell, then +1; 1: only +1)
    ncombo = 3 ** (d - 1)
    steps = np.zeros((ncombo, d), np.int64)
    first_x = np.zeros(ncombo, np.int64)
    rows = 0
    for combo in range(ncombo):
        rest = combo
        lead = 0
        for a in range(1, d):
            steps[rows, a] = rest % 3 - 1
            rest //= 3
        for a in range(1, d):
            if steps[rows, a] != 0:
                lead = steps[rows, a]
                break
        if lead >= 0:
            first_x[rows] = -1 if lead > 0 else 0
            rows += 1
    dr = stack_vector(d)
    for i in range(n):
        for row in range(rows):
            base = 0
            mult = ncell
            for a in range(1, d):
                base += wrap_cell(home[i, a] + steps[row, a], ncell) * mult
                mult *= ncell
            # A row across the y boundary is seen through the shifted image: its particles
            # near i sit around x_i + offset (row below) or x_i - offset (row above).
            y_row = home[i, 1] + steps[row, 1]
            cx = home[i, 0]
            if y_row < 0 or y_row >= ncell:
                cx = cell_index(sheared_row_x(x[i, 0], offset, y_row < 0, box), inv_width,
                                ncell)
            for ox in range(first_x[row], 2):
                cell = base + wrap_cell(cx + ox, ncell)
                own = ox == 0 and first_x[row] == 0
                for p in range(start[cell], start[cell + 1]):
                    j = members[p]
                    if own and j <= i:
                        continue
                    cut = 0.5 * (diam[i] + diam[j]) + skin
                    r2, code = separation_image(x, i, j, box, offset, dr, d)
                    if r2 < cut * cut:
                        if i < j:
                            _store(nbr, image, count, i, j, code)
                        else:  # the list keeps i < j: the code of the image of i seen from j
                            _store(nbr, image, count, j, i,
                                   separation_image(x, j, i, box, offset, dr, d)[1])


@njit(cache=True, error_model="numpy")
def build_neighbors(x, diam, box, offset, skin, nbr, image, count, dim):
    """Fill nbr/image/count with the half list; returns the largest per-particle count.

    Positions must lie in [0, L) and offset in [0, L) (``geometry.wrap_positions``).
    ``dim`` (= D) is a compile-time constant (``kernels``).

    A return value above nbr.shape[1] means the capacity overflowed: the counts are still
    complete (``grow_lists``); enlarge and call again.
    """
    numba.literally(dim)
    count[:] = 0
    rlist = diam.max() + skin
    ncell = int(box // rlist)
    if ncell >= 3:
        _build_cells(x, diam, box, offset, skin, nbr, image, count, ncell, dim)
    else:
        _build_brute(x, diam, box, offset, skin, nbr, image, count, dim)
    return count.max()


def neighbor_capacity(dim: int, number_density: float, dmax: float, skin: float) -> int:
    """Generous capacity of the half list: twice the mean count in a ball of d_max + skin."""
    import math

    r = dmax + skin
    ball = math.pi ** (dim / 2) / math.gamma(dim / 2 + 1) * r**dim
    return int(max(16, 2.0 * number_density * ball))
