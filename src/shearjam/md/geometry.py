"""Lees-Edwards geometry of a cubic periodic box, dimension-generic.

Conventions (docs/model.md): flow along axis 0 (x), gradient along axis 1 (y). The image above the
box (y + L) is shifted by +offset along x, the one below by -offset, with offset = gammadot L t.
Arrays: positions x[N, D], float64.

Two ways to get a minimum-image separation:
- ``separation`` searches the images, for positions in [0, L) and offset in [0, L) (list
  builds, tests, analysis);
- image codes: the list build records which image of j each pair uses, and between builds
  the positions are not wrapped, so r_i - r_j + shifts[code] stays that image's separation
  (no branches in the force loop). ``image_shifts`` gives the table for the offset at the
  current step, counted continuously from the build (not modulo L).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from shearjam.md.target import floor, formula

#: image codes: code = (n_x + 2) + 5 (n_y + 1) + 15 sum_{a>=2} (n_a + 1) 3^(a-2), the image of
#: j being r_j - (n_x L + n_y offset, n_y L, n_2 L, ...); n_x in -2..2 (the offset can push
#: x across a second box length), the others in -1..1.
N_X_IMAGES = 5


@formula
def periodic(da, box):
    """(da + n L, n): the nearest periodic image of a difference in (-2L, 2L)."""
    n = 0
    if da > 0.5 * box:
        da -= box
        n = -1
        if da > 0.5 * box:
            da -= box
            n = -2
    elif da < -0.5 * box:
        da += box
        n = 1
        if da < -0.5 * box:
            da += box
            n = 2
    return da, n


@formula
def separation_image(x, i, j, box, offset, dr, dim):
    """Minimum-image vector r_i - r_j into dr[D]; returns (|r|^2, the image code).

    dy is mapped first: crossing the y boundary shifts x by the Lees-Edwards offset, then x and
    the other axes are mapped periodically. Valid for positions in [0, L) and offset in [0, L).
    ``dim`` (= D) is passed separately so that the kernels are compiled for each D. The code
    (layout of N_X_IMAGES above) comes from the branches taken, with no division.
    """
    dx = x[i, 0] - x[j, 0]
    dy = x[i, 1] - x[j, 1]
    ny = 0
    if dy > 0.5 * box:
        dy -= box
        dx -= offset
        ny = -1
    elif dy < -0.5 * box:
        dy += box
        dx += offset
        ny = 1
    dx, nx = periodic(dx, box)
    dr[0] = dx
    dr[1] = dy
    r2 = dx * dx + dy * dy
    code = nx + 2 + N_X_IMAGES * (ny + 1)
    mult = 3 * N_X_IMAGES
    for a in range(2, dim):
        da, na = periodic(x[i, a] - x[j, a], box)
        dr[a] = da
        r2 += da * da
        code += (na + 1) * mult
        mult *= 3
    return r2, code


@formula
def separation(x, i, j, box, offset, dr, dim):
    """Minimum-image vector r_i - r_j into dr[D]; returns |r|^2 (``separation_image``)."""
    return separation_image(x, i, j, box, offset, dr, dim)[0]


@formula
def wrap_particle(x, i, box, offset, dim):
    """Map particle i back into [0, L)^D in place, applying the Lees-Edwards x shift.

    Leaving through the top (y >= L) re-enters at the bottom shifted by -offset in x, and the
    reverse through the bottom. Peculiar velocities do not change (SLLOD frame).
    """
    y = x[i, 1]
    if y >= box or y < 0.0:
        shifts = floor(y / box)
        x[i, 1] = y - shifts * box
        x[i, 0] -= shifts * offset
        if x[i, 1] >= box:  # guard against rounding y - L to exactly L
            x[i, 1] = 0.0
    for a in range(dim):
        if a == 1:
            continue
        xa = x[i, a]
        if xa >= box or xa < 0.0:
            xa -= box * floor(xa / box)
            if xa >= box:
                xa = 0.0
            x[i, a] = xa


@njit(cache=True, error_model="numpy")
def wrap_positions(x, box, offset, dim):
    """``wrap_particle`` for every particle of x [N, D]."""
    for i in range(x.shape[0]):
        wrap_particle(x, i, box, offset, dim)


@njit(cache=True)
def n_image_codes(dim):
    """Number of image codes in D = dim."""
    return N_X_IMAGES * 3 ** (dim - 1)


@formula
def image_shift(code, box, offset, row, dim):
    """Fill row[D] with the vector that image code ``code`` adds to r_i - r_j at Lees-Edwards
    offset ``offset`` [length] (layout of N_X_IMAGES above)."""
    nx = code % N_X_IMAGES - 2
    rest = code // N_X_IMAGES
    ny = rest % 3 - 1
    rest //= 3
    row[0] = nx * box + ny * offset
    row[1] = ny * box
    for a in range(2, dim):
        row[a] = (rest % 3 - 1) * box
        rest //= 3


@njit(cache=True, error_model="numpy")
def image_shifts(box, offset, shifts, dim):
    """Fill shifts[n_image_codes(D), D]: ``image_shift`` of every code."""
    for code in range(shifts.shape[0]):
        image_shift(code, box, offset, shifts[code], dim)


@formula
def cell_index(xa, inv_width, ncell):
    """Cell of a coordinate xa in [0, L) along one axis of ncell cells of width L/ncell
    (``inv_width`` = ncell/L), the last cell taking xa rounded up to L."""
    c = int(xa * inv_width)
    return c if c < ncell else ncell - 1


@formula
def sheared_row_x(x0, offset, below, box):
    """Where a row of cells across the y boundary sees streamwise position x0: the image
    below (``below``) is shifted by +offset, the one above by -offset; mapped into [0, L)."""
    xc = x0 + (offset if below else -offset)
    return xc - box * floor(xc / box)


@formula
def wrap_cell(c, ncell):
    """Cell index c in -1..ncell mapped periodically into 0..ncell-1."""
    if c < 0:
        return c + ncell
    if c >= ncell:
        return c - ncell
    return c


def minimum_image(positions: np.ndarray, i: np.ndarray, j: np.ndarray, box: float,
                  offset: float) -> np.ndarray:
    """r_i - r_j [M, D] for index arrays i, j [M] of positions in [0, L) (numpy; the same
    convention as ``separation``: y first, the Lees-Edwards x shift where it crosses, then x
    and the other axes periodically)."""
    dr = positions[i] - positions[j]
    up = dr[:, 1] > 0.5 * box
    down = dr[:, 1] < -0.5 * box
    dr[up, 1] -= box
    dr[up, 0] -= offset
    dr[down, 1] += box
    dr[down, 0] += offset
    dr -= box * np.round(dr / box)
    return dr


def shift_table(box: float, offset: float, dim: int) -> np.ndarray:
    """``image_shifts`` as a new array [n_image_codes(D), D] (for use from Python)."""
    table = np.empty((n_image_codes(dim), dim))
    image_shifts(box, offset, table, dim)
    return table
