"""Lees-Edwards geometry of a cubic periodic box, dimension-generic.

Conventions (MODEL.md): flow along axis 0 (x), gradient along axis 1 (y). Positions lie in
[0, L)^D. The image above the box (y + L) is shifted by +offset along x, the one below by
-offset, with offset = (gammadot L t) mod L. Arrays: positions x[N, D], float64.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always", error_model="numpy")
def _periodic(da, box):
    """Nearest periodic image of a difference in (-2L, 2L)."""
    if da > 0.5 * box:
        da -= box
        if da > 0.5 * box:
            da -= box
    elif da < -0.5 * box:
        da += box
        if da < -0.5 * box:
            da += box
    return da


@njit(cache=True, inline="always", error_model="numpy")
def separation(x, i, j, box, offset, dr, dim):
    """Minimum-image vector r_i - r_j into dr[D]; returns |r|^2.

    dy is mapped first: crossing the y boundary shifts x by the Lees-Edwards offset, then x and
    the other axes are mapped periodically. Valid for positions in [0, L) and offset in [0, L).
    ``dim`` (= D) is passed separately so that the kernels are compiled for each D.
    """
    dx = x[i, 0] - x[j, 0]
    dy = x[i, 1] - x[j, 1]
    if dy > 0.5 * box:
        dy -= box
        dx -= offset
    elif dy < -0.5 * box:
        dy += box
        dx += offset
    dx = _periodic(dx, box)
    dr[0] = dx
    dr[1] = dy
    r2 = dx * dx + dy * dy
    for a in range(2, dim):
        da = _periodic(x[i, a] - x[j, a], box)
        dr[a] = da
        r2 += da * da
    return r2


@njit(cache=True, error_model="numpy")
def wrap_positions(x, box, offset, dim):
    """Map every particle back into [0, L)^D in place, applying the Lees-Edwards x shift.

    Leaving through the top (y >= L) re-enters at the bottom shifted by -offset in x, and the
    reverse through the bottom. Peculiar velocities do not change (SLLOD frame).
    """
    n = x.shape[0]
    for i in range(n):
        y = x[i, 1]
        if y >= box or y < 0.0:
            shifts = np.floor(y / box)
            x[i, 1] = y - shifts * box
            x[i, 0] -= shifts * offset
            if x[i, 1] >= box:  # guard against rounding y - L to exactly L
                x[i, 1] = 0.0
        for a in range(dim):
            if a == 1:
                continue
            xa = x[i, a]
            if xa >= box or xa < 0.0:
                xa -= box * np.floor(xa / box)
                if xa >= box:
                    xa = 0.0
                x[i, a] = xa
