"""Initial state: random positions at the requested phi, then FIRE relaxation of the overlaps.

FIRE (Bitzek et al., PRL 97, 170201 (2006); the kernel is ``md.fire``'s) minimises the
elastic energy sum k delta^(Delta+1) / (Delta+1) without shear or dashpot; below jamming it
removes every overlap, above it reaches a mechanically balanced packing. Reproducible from the seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shearjam.config import RunConfig
from shearjam.md.contact import law_for
from shearjam.md.kernels import compiled
from shearjam.md.neighbors import empty_lists, grow_lists, neighbor_capacity


@dataclass
class Packing:
    """Relaxed configuration: positions x[N, D] in [0, L)^D, diameters[N], box side L."""

    positions: np.ndarray
    diameters: np.ndarray
    box: float
    fire_iterations: int
    max_force: float


def particle_diameters(cfg: RunConfig) -> np.ndarray:
    """Diameters [N] in mixture order: counts[0] of diameters[0], then the next species..."""
    return np.repeat(np.asarray(cfg.diameters, float), cfg.counts)


def slab_order(x: np.ndarray, box: float, width: float) -> np.ndarray:
    """Particle order by slabs of ``width`` along y, then along z, w (D > 2), then x.

    Numbered in this order, particles that touch sit close in memory, so the force loop
    reads from cache. Simple shear moves particles along x, not across the y slabs, so the
    order stays good for a whole run (it decays only as fast as particles diffuse in y).
    """
    nslab = max(1, int(box // width))
    cells = np.minimum((x / box * nslab).astype(np.int64), nslab - 1)
    axes = [0] + list(range(x.shape[1] - 1, 1, -1)) + [1]  # np.lexsort: last key is primary
    return np.lexsort([x[:, 0]] + [cells[:, a] for a in axes[1:]])


#: neighbour-list skin of the packing's FIRE relaxation and width beyond d_max of the slabs
#: that number the particles [length]: fixed, so the initial state depends on the physics and
#: the seed only, not on the engine settings
PACKING_SKIN = 0.2


def random_packing(cfg: RunConfig, max_iter: int = 20000, ftol: float = 1e-7) -> Packing:
    """Uniformly random positions relaxed by FIRE (force tolerance ftol in units of k sigma0).

    The species are drawn at random places: the positions are i.i.d. uniform, and then
    numbered in ``slab_order`` (diameters permuted with them).
    """
    rng = np.random.default_rng(np.random.SeedSequence(cfg.seed))
    box = cfg.box_length
    x = rng.uniform(0.0, box, size=(cfg.n, cfg.dim))
    order = slab_order(x, box, max(cfg.diameters) + PACKING_SKIN)
    x = np.ascontiguousarray(x[order])
    diam = particle_diameters(cfg)[order]
    law = law_for(cfg)
    par = law.elastic_part(law.params(cfg))
    relax = compiled(cfg.dim).fire
    capacity = neighbor_capacity(cfg.dim, cfg.number_density, float(diam.max()), PACKING_SKIN)
    lists = empty_lists(cfg.n, capacity, cfg.n * capacity)  # room: the rows could not overflow
    while True:
        iters, fmax, status = relax(x, diam, box, PACKING_SKIN, lists, par, cfg.mass, max_iter,
                                    ftol * cfg.k, 0.1 * float(diam.min()), 0.0, 0.0)
        if status == 0:
            return Packing(x, diam, box, int(iters), float(fmax))
        lists = grow_lists(lists)  # overflow: continue relaxing from where FIRE stopped
