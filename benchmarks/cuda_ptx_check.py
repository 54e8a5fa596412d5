"""Compile every kernel of the cuda backend to PTX, without a GPU (a check of the CUDA
target's typing and code generation that numba's simulator does not do).

    CUDA_HOME=/usr/local/cuda python benchmarks/cuda_ptx_check.py [--cc 9.0]

Needs the CUDA toolkit's NVVM (libnvvm), no driver. numba asks the current device for its
compute capability when it compiles a device function; with no device, this script answers
``--cc`` in its place (a patch of ``numba.cuda.dispatcher.get_current_device``, for this
process only). Prints each kernel's PTX size and its count of fused multiply-adds.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ["NUMBA_ENABLE_CUDASIM"] = "0"

import numba  # noqa: E402
import numpy as np  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cc", default="9.0", help="compute capability, e.g. 9.0 (H100)")
    args = p.parse_args()
    cc = tuple(int(v) for v in args.cc.split("."))
    from numba import cuda
    from numba.cuda import dispatcher

    class _Device:
        compute_capability = cc

    dispatcher.get_current_device = lambda: _Device()
    from shearjam.md.cuda import kernels as K
    from shearjam.md.cuda import lists as L

    f1, f2, f3 = np.zeros(2), np.zeros((2, 2)), np.zeros((2, 2, 2))
    i1, i2 = np.zeros(2, np.int64), np.zeros((2, 2), np.int64)
    n1, n2 = np.zeros(2, np.int32), np.zeros((2, 2), np.int32)
    b2 = np.zeros((2, 2), np.uint8)
    # the argument types of Batch._plan's launches (device arrays type as these)
    spins = (f2, f2, f2, f1, f2, f2)  # omega, omega_pred, torque, inertia, u_half, omega_half
    history = (f1, n2, n1, f1, 2)  # hist, saved rows, counts and history, width
    kernels = {
        K.drift: (f2, f2, f2, f2, f2, f1, n1, i2, f2, i2, *spins),
        K.chunk_max: (f1, i1, i1, f1),
        K.decide: (i2, f2, i2, f2, f1, f3, n1),
        K.save_verlet: (n1, i2, n2, n1, *history),
        L.bin_particles: (f2, n1, i2, f2, n1, n2),
        L.build_verlet: (f2, f1, n1, i2, f2, n1, n2, n2, b2, n1),
        K.carry_history: (n1, i2, n2, n1, *history),
        L.build_near: (f2, f2, f1, n1, i2, f2, f3, n2, b2, n1, n2, b2, n1),
        K.forces: (f2, f2, f2, f2, f1, n1, i2, f2, f3, n2, b2, n1, n2, b2, n1, *spins, f1, 2,
                   f2),
        K.chunk_sum: (f2, i1, i1, n1, i2, f2),
        K.finish: (i2, f2, i2, f2, f3, i2, f2, 2),
    }
    for kernel, types in kernels.items():
        t0 = time.perf_counter()
        ptx, _ = cuda.compile_ptx(kernel.py_func, tuple(numba.typeof(a) for a in types), cc=cc)
        print(f"{kernel.py_func.__name__:>14}: {len(ptx):7d} bytes of PTX, "
              f"{ptx.count('fma.rn.f64'):3d} fma.rn.f64, {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
