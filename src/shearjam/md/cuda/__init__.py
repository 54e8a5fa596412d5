"""The CUDA backend: the engine's step on an NVIDIA GPU with numba-cuda (docs/cuda.md).

Layout: ``primitives`` (the CUDA target of ``md.target``: ``on_device`` compiles the CPU's
formulas as device functions), ``kernels`` (the kernels of one step), ``lists`` (the GPU cell
and Verlet lists, and their conversion from and to the host's half lists), ``batch`` (many
systems side by side in one set of device arrays, each with its own step count and
schedule), ``backend`` (``CudaBackend``, one system through the ``md.backend`` protocol).
A campaign in batches is ``campaign.gpu_sweep``'s.

Importing this package never imports ``numba.cuda``: ``cuda_module`` does, on first use, so
that shearjam runs where CUDA is absent. numba's CUDA simulator (pure Python, for tests) is
used when ``NUMBA_ENABLE_CUDASIM=1`` is set before that first use; it is never picked by
``--backend auto``.
"""

from __future__ import annotations

import functools
import os
import sys
from types import ModuleType


def simulator_requested() -> bool:
    """Whether NUMBA_ENABLE_CUDASIM asks for numba's CUDA simulator."""
    return os.environ.get("NUMBA_ENABLE_CUDASIM", "0").strip() not in ("", "0")


@functools.cache
def cuda_module() -> ModuleType:
    """``numba.cuda``, imported on first use. numba reads NUMBA_ENABLE_CUDASIM when it is
    itself imported, which is earlier than this; the variable's value now is what counts,
    as long as numba.cuda is not imported yet."""
    import numba

    if "numba.cuda" not in sys.modules:
        numba.config.ENABLE_CUDASIM = int(simulator_requested())
    from numba import cuda

    return cuda


def simulated() -> bool:
    """Whether ``numba.cuda`` is the simulator (no GPU is used)."""
    import numba

    cuda_module()
    return bool(numba.config.ENABLE_CUDASIM)


@functools.cache
def gpu_present() -> bool:
    """A real CUDA GPU and driver (never the simulator)."""
    if simulator_requested():
        return False
    try:
        return bool(cuda_module().is_available())
    except Exception:  # a broken driver install reads as no GPU
        return False


def unavailable_reason() -> str:
    """Why the cuda backend cannot run here, for error messages."""
    return ("no CUDA GPU was found (numba.cuda.is_available() is False: no NVIDIA driver or "
            "device); run with --backend cpu, or set NUMBA_ENABLE_CUDASIM=1 for numba's CUDA "
            "simulator (tiny systems only, for tests)")
