"""Neighbour lists of a configuration, for use from Python (analysis, the jamming protocol,
tests): the half Verlet list and the flat pair list that the force kernels read, built by the
compiled kernels of ``md.neighbors`` with a capacity that fits. (The engine keeps and regrows
its own arrays.)
"""

from __future__ import annotations

import numpy as np

from shearjam.md.geometry import shift_table
from shearjam.md.kernels import compiled
from shearjam.md.neighbors import Lists, empty_lists, grow_lists, lists_fit, neighbor_capacity


def _verlet_lists(x: np.ndarray, diam: np.ndarray, box: float, offset: float, skin: float,
                  ) -> Lists:
    """Lists holding the Verlet list of wrapped positions x[N, D] and room for its pairs."""
    n, dim = x.shape
    build = compiled(dim).build_neighbors
    lists = empty_lists(n, max(8, neighbor_capacity(dim, n / box**dim, float(diam.max()), skin)))
    while True:
        build(x, diam, box, offset, skin, lists.outer_nbr, lists.outer_image, lists.outer_count)
        if lists_fit(lists):
            return lists
        lists = grow_lists(lists)


def neighbor_list(x: np.ndarray, diam: np.ndarray, box: float, offset: float, skin: float,
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The half list (nbr, image, count) of wrapped positions x[N, D], with a capacity that
    fits (for use from Python; the engine keeps and regrows its own arrays)."""
    lists = _verlet_lists(x, diam, box, offset, skin)
    return lists.outer_nbr, lists.outer_image, lists.outer_count


def neighbor_pairs(x: np.ndarray, diam: np.ndarray, box: float, offset: float, skin: float,
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The flat pair list (pair_i, pair_j, pair_image) the force kernels read, for wrapped
    positions x[N, D] and pairs closer than (d_i + d_j)/2 + skin (for use from Python)."""
    dim = x.shape[1]
    lists = _verlet_lists(x, diam, box, offset, skin)
    kept = compiled(dim).build_near(x, diam, *lists[:3], shift_table(box, offset, dim), skin,
                                    *lists[3:6])
    return lists.pair_i[:kept], lists.pair_j[:kept], lists.pair_image[:kept]
