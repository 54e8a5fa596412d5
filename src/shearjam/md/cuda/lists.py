"""Neighbour lists on the GPU: a cell list by binning, a full Verlet list, the short list.

The rule of when to rebuild is the CPU engine's (``neighbors``: the Verlet list with
``skin``, the short list with ``near_skin`` rebuilt from it, the shear-safe criterion of
``neighbors.needs_rebuild``, evaluated in ``kernels.decide``). The lists differ in form: on
the GPU each particle keeps a full row (every neighbour j != i, with the image code of
r_i - r_j), sorted by j, so that one thread per particle gathers its forces in a fixed order.
The host ``EngineState`` keeps the CPU's half lists (pairs i < j), and ``to_full`` /
``to_half`` convert between the two: a checkpoint restores on either backend.

Binning: each particle is put into its cell with an atomic counter; the order within a cell
depends on scheduling, the sorted rows do not. A cell row across the y boundary is searched
around x_i -+ offset, as in ``neighbors._build_cells``; with fewer than 3 cells per axis the
build compares every pair of the system. Rows or cells too small for a build set S_OVERFLOW
and the needed sizes (S_NEED_CAP, S_NEED_CELL); the batch grows its arrays and redoes the
build (``batch``).
"""

from __future__ import annotations

import numpy as np
from numba import float64

from shearjam.md import geometry
from shearjam.md.cuda import cuda_module
from shearjam.md.cuda.kernels import (
    G_BOX,
    G_NEAR_SKIN,
    G_SKIN,
    G_WRAP,
    S_ACTIVE,
    S_CELL_BASE,
    S_N,
    S_NCELL,
    S_NEAR,
    S_NEED_CAP,
    S_NEED_CELL,
    S_OVERFLOW,
    S_START,
    S_VERLET,
    imin,
)
from shearjam.md.cuda.primitives import on_device

cuda = cuda_module()


# the single-source formulas of the list builds (``md.target``)
separation_image = on_device(geometry.separation_image)
wrap_particle = on_device(geometry.wrap_particle)
wrap_cell = on_device(geometry.wrap_cell)
cell_index = on_device(geometry.cell_index)
sheared_row_x = on_device(geometry.sheared_row_x)


@cuda.jit
def bin_particles(x, sys_of, sysi, sysf, cell_count, cell_members):
    """For the systems rebuilding their Verlet list: wrap x_i into the box through the
    Lees-Edwards boundaries (``geometry.wrap_positions``) and put i into its cell."""
    i = cuda.grid(1)
    if i >= x.shape[0]:
        return
    s = sys_of[i]
    if sysi[s, S_ACTIVE] == 0 or sysi[s, S_VERLET] == 0:
        return
    dim = x.shape[1]
    box = sysf[s, G_BOX]
    offset = sysf[s, G_WRAP]
    wrap_particle(x, i, box, offset, dim)
    ncell = sysi[s, S_NCELL]
    if ncell < 3:
        return
    inv_width = ncell / box
    c = 0
    mult = 1
    for a in range(dim):
        c += cell_index(x[i, a], inv_width, ncell) * mult
        mult *= ncell
    cell = sysi[s, S_CELL_BASE] + c
    slot = cuda.atomic.add(cell_count, cell, 1)
    if slot < cell_members.shape[1]:
        cell_members[cell, slot] = i
    else:
        sysi[s, S_OVERFLOW] = 1
        cuda.atomic.max(sysi, (s, S_NEED_CELL), slot + 1)


@cuda.jit(device=True)
def _insert(nbr, image, i, c, j, code):
    """Put (j, code) into row i, which holds c entries sorted by j, if it has room."""
    if c >= nbr.shape[1]:
        return
    m = c
    while m > 0 and nbr[i, m - 1] > j:
        nbr[i, m] = nbr[i, m - 1]
        image[i, m] = image[i, m - 1]
        m -= 1
    nbr[i, m] = j
    image[i, m] = code


@cuda.jit
def build_verlet(x, diam, sys_of, sysi, sysf, cell_count, cell_members, nbr, image, count):
    """Row i of the full Verlet list for the systems rebuilding it: every j != i of its
    system closer than (d_i + d_j)/2 + skin (wrapped positions), sorted by j, with the image
    code of r_i - r_j; count[i] is the row's length even where it did not fit."""
    i = cuda.grid(1)
    if i >= x.shape[0]:
        return
    s = sys_of[i]
    if sysi[s, S_ACTIVE] == 0 or sysi[s, S_VERLET] == 0:
        return
    dim = x.shape[1]
    box = sysf[s, G_BOX]
    offset = sysf[s, G_WRAP]
    skin = sysf[s, G_SKIN]
    ncell = sysi[s, S_NCELL]
    di = diam[i]
    dr = cuda.local.array(4, dtype=float64)  # (the separation, unused here)
    c = 0
    if ncell < 3:
        start = sysi[s, S_START]
        for j in range(start, start + sysi[s, S_N]):
            if j != i:
                cut = 0.5 * (di + diam[j]) + skin
                r2, code = separation_image(x, i, j, box, offset, dr, dim)
                if r2 < cut * cut:
                    _insert(nbr, image, i, c, j, code)
                    c += 1
    else:
        inv_width = ncell / box
        home = cuda.local.array(4, dtype=np.int64)
        for a in range(dim):
            home[a] = cell_index(x[i, a], inv_width, ncell)
        base_cell = sysi[s, S_CELL_BASE]
        ncombo = 1
        for _ in range(1, dim):
            ncombo *= 3
        for combo in range(ncombo):  # the rows of the stencil over the axes 1..D-1
            rest = combo
            row = 0
            mult = ncell
            y_row = 0
            for a in range(1, dim):
                step = rest % 3 - 1
                rest //= 3
                if a == 1:
                    y_row = home[1] + step
                row += wrap_cell(home[a] + step, ncell) * mult
                mult *= ncell
            cx = home[0]
            if y_row < 0 or y_row >= ncell:  # seen through the shifted image
                cx = cell_index(sheared_row_x(x[i, 0], offset, y_row < 0, box), inv_width,
                                ncell)
            for ox in range(-1, 2):
                cell = base_cell + row + wrap_cell(cx + ox, ncell)
                members = imin(cell_count[cell], cell_members.shape[1])
                for p in range(members):
                    j = cell_members[cell, p]
                    if j != i:
                        cut = 0.5 * (di + diam[j]) + skin
                        r2, code = separation_image(x, i, j, box, offset, dr, dim)
                        if r2 < cut * cut:
                            _insert(nbr, image, i, c, j, code)
                            c += 1
    count[i] = c
    if c > nbr.shape[1]:
        sysi[s, S_OVERFLOW] = 1
        cuda.atomic.max(sysi, (s, S_NEED_CAP), c)


@cuda.jit
def build_near(x, x_ref, diam, sys_of, sysi, sysf, shifts, nbr, image, count, near_nbr,
               near_image, near_count):
    """Row i of the short list for the systems rebuilding it: the Verlet neighbours now
    closer than (d_i + d_j)/2 + near_skin (image table of the step), in the Verlet row's
    order; x_ref_i = x_i."""
    i = cuda.grid(1)
    if i >= x.shape[0]:
        return
    s = sys_of[i]
    if sysi[s, S_ACTIVE] == 0 or sysi[s, S_NEAR] == 0 or sysi[s, S_OVERFLOW] != 0:
        return
    dim = x.shape[1]
    skin = sysf[s, G_NEAR_SKIN]
    xi = cuda.local.array(4, dtype=float64)
    for a in range(dim):
        xi[a] = x[i, a]
        x_ref[i, a] = xi[a]
    di = diam[i]
    kept = 0
    for m in range(count[i]):
        j = nbr[i, m]
        code = image[i, m]
        cut = 0.5 * (di + diam[j]) + skin
        r2 = 0.0
        for a in range(dim):
            da = xi[a] - x[j, a] + shifts[s, code, a]
            r2 += da * da
        if r2 < cut * cut:
            near_nbr[i, kept] = j
            near_image[i, kept] = code
            kept += 1
    near_count[i] = kept


# -- host side: the CPU's half lists <-> the GPU's full rows --------------------------------
def inverse_codes(dim: int) -> np.ndarray:
    """inverse[code]: the image code of r_j - r_i for a pair whose r_i - r_j has ``code``
    (every image number negated; ``geometry``'s layout)."""
    from shearjam.md.geometry import n_image_codes

    codes = np.arange(n_image_codes(dim))
    nx = codes % geometry.N_X_IMAGES - 2
    rest = codes // geometry.N_X_IMAGES
    out = (-nx + 2) + geometry.N_X_IMAGES * (-(rest % 3 - 1) + 1)
    rest //= 3
    mult = 3 * geometry.N_X_IMAGES
    for _ in range(2, dim):
        out += (-(rest % 3 - 1) + 1) * mult
        rest //= 3
        mult *= 3
    return out.astype(np.uint8)


def to_full(i: np.ndarray, j: np.ndarray, code: np.ndarray, dim: int,
            values: np.ndarray | None = None, parity: np.ndarray | None = None,
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Full rows from the pairs i < j [P] (image codes [P]): (row of each entry [2P],
    neighbour [2P], code [2P], values [2P, W]) sorted by row, then neighbour. ``values``
    [P, W] (a contact history) go with their pairs, times ``parity`` [W] in the entries
    seen from j (the law's ``history_parity``); without them the fourth is None."""
    inv = inverse_codes(dim)
    rows = np.concatenate([i, j]).astype(np.int64)
    cols = np.concatenate([j, i]).astype(np.int64)
    codes = np.concatenate([code, inv[code]]).astype(np.uint8)
    order = np.lexsort((cols, rows))
    full = None if values is None else np.concatenate([values, values * parity])[order]
    return rows[order], cols[order], codes[order], full


def pack_rows(n: int, rows: np.ndarray, cols: np.ndarray, codes: np.ndarray, capacity: int,
              values: np.ndarray | None = None,
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Entries sorted by row into (nbr [N, capacity] int32, image [N, capacity] uint8,
    count [N] int32, values [N, capacity, W] of the entries' ``values`` [E, W], or None)."""
    count = np.bincount(rows, minlength=n).astype(np.int32)
    starts = np.concatenate([[0], np.cumsum(count)[:-1]])
    slot = np.arange(rows.size) - starts[rows]
    nbr = np.zeros((n, capacity), np.int32)
    image = np.zeros((n, capacity), np.uint8)
    nbr[rows, slot] = cols
    image[rows, slot] = codes
    packed = None
    if values is not None:
        packed = np.zeros((n, capacity, values.shape[1]))
        packed[rows, slot] = values
    return nbr, image, count, packed


def to_half(nbr: np.ndarray, image: np.ndarray, count: np.ndarray, first: int,
            values: np.ndarray | None = None,
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """The pairs i < j of full rows (nbr holding global indices, ``first`` the system's
    first particle): (i, j, code) [P] in row order, local indices, and the rows' ``values``
    [N, capacity, W] of those entries [P, W] (None without)."""
    n, capacity = nbr.shape
    valid = np.arange(capacity)[None, :] < count[:, None]
    rows = np.broadcast_to(np.arange(n)[:, None], nbr.shape)[valid]
    cols = nbr[valid].astype(np.int64) - first
    codes = image[valid]
    upper = cols > rows
    kept = None if values is None else values[valid][upper]
    return rows[upper], cols[upper], codes[upper], kept
