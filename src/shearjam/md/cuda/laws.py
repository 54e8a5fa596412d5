"""The contact laws on the GPU: the device versions of the laws' single-source formulas
(``md.contact``, ``md.cuda.primitives.on_device``), the same code as the CPU force loops inline.

``CUDA_LAWS`` names the laws the cuda backend implements; a law with per-pair history
(``history_width > 0``) would need that history carried through the GPU list rebuilds, which
this backend does not do.
"""

from __future__ import annotations

from shearjam.md.contact import power_law
from shearjam.md.cuda.primitives import on_device

#: contact laws (``md.contact.LAWS`` names) the cuda backend runs
CUDA_LAWS = ("power_law",)

#: ``power_law.force`` and ``power_law.energy`` as device functions
power_law_force = on_device(power_law.force)
power_law_energy = on_device(power_law.energy)
