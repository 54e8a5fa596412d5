"""CUDA twins of the contact laws' pair kernels (``md.contact``), tested against the same
numpy ``reference`` as the CPU kernels (tests/test_cuda.py).

The CPU kernels take the law's parameter record and numpy intrinsics; a device function
takes scalars and ``math``. ``CUDA_LAWS`` names the laws the cuda backend implements; a law
with per-pair history (``HISTORY_WIDTH > 0``) would need that history carried through the
GPU list rebuilds, which this backend does not do.
"""

from __future__ import annotations

import math

from shearjam.md.cuda import cuda_module

cuda = cuda_module()

#: contact laws (``md.contact.LAWS`` names) with a CUDA twin here
CUDA_LAWS = ("power_law",)


@cuda.jit(device=True)
def power_law_pair(k, eta, expo, clamp, tangential, dr, inv_r, overlap, g, fij, dim):
    """``contact.power_law.pair`` on the GPU: the force of one contact on i from j into
    fij[D] from dr[D] = r_ij [length], 1/r, the overlap [length] and g[D] = g_ij
    [length/time]; k [force/length^Delta], eta [mass/time], expo = Delta, clamp and
    tangential the law's options. Returns (k delta^Delta, dissipated power)."""
    f_el = k * overlap
    if expo != 1.0:
        f_el = f_el * math.sqrt(overlap) if expo == 1.5 else k * math.pow(overlap, expo)
    gn = 0.0
    for a in range(dim):
        gn += g[a] * dr[a]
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
            gt = g[a] - gn * dr[a] * inv_r
            fij[a] -= eta * gt
            lost += eta * gt * gt
    return f_el, lost
