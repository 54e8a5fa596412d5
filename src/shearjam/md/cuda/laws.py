"""The contact laws on the GPU: the device versions of the laws' single-source formulas
(``md.contact``, ``md.cuda.primitives.on_device``), the same code as the CPU force loops inline.

``CUDA_LAWS`` names the laws the cuda backend implements, in the order of their codes
(``law_code``: sysi[s, S_LAW]). The laws with per-pair history keep it aligned with the
GPU's full Verlet rows: each pair is seen from both of its particles, and the copy seen from
j holds the values of the copy seen from i times the law's ``history_parity`` (a spring
turns with the normal, its stored energy does not), which the kernels keep exact because a
contact's formulas are odd under i <-> j.
"""

from __future__ import annotations

import numpy as np

from shearjam.md import friction
from shearjam.md.contact import LAWS, frictional, hertz_mindlin, power_law
from shearjam.md.cuda.primitives import on_device

#: contact laws (``md.contact.LAWS`` names) the cuda backend runs, by code
CUDA_LAWS = ("power_law", "frictional", "hertz_mindlin")
LAW_POWER, LAW_FRICTIONAL, LAW_HERTZ_MINDLIN = range(len(CUDA_LAWS))


def law_code(name: str) -> int:
    """The code of a law on the device (its index in ``CUDA_LAWS``)."""
    return CUDA_LAWS.index(name)


def history_parity(name: str, dim: int) -> np.ndarray:
    """[W]: the sign each history value of law ``name`` takes when its pair is seen from the
    other particle (the law's ``history_parity``)."""
    return LAWS[name].history_parity(dim)


power_law_force = on_device(power_law.force)
power_law_energy = on_device(power_law.energy)
frictional_pair = on_device(frictional.pair_history)
frictional_release = on_device(frictional.release)
frictional_energy = on_device(frictional.pair_energy)
hertz_mindlin_pair = on_device(hertz_mindlin.pair_history)
hertz_mindlin_release = on_device(hertz_mindlin.release)

# the rotational formulas of ``md.friction``
surface_velocity = on_device(friction.surface_velocity)
lever_arms = on_device(friction.lever_arms)
normal_cross = on_device(friction.normal_cross)
add_torque = on_device(friction.add_torque)
kick_spin = on_device(friction.kick_spin)
