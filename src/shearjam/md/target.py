"""Single-source formulas: each per-particle and per-pair formula is written once, as scalar
Python against a small target layer, and every backend compiles that one source.

A *formula* is a plain Python function decorated with ``@formula``. It may use arithmetic,
``math.sqrt`` / ``math.exp`` / ``math.expm1`` / ``math.isfinite``, element access of arrays
it is given (small scratch vectors included), the target layer's primitives ``fma`` (a * b + c
rounded once), ``floor`` (a float) and ``fmax``, and other formulas. Nothing else: no numpy calls,
no allocation, no builtins that a GPU target lacks (``max`` on floats, for one: ``fmax``).

- The CPU backend uses what ``@formula`` returns: the function compiled with numba's CPU
  target, inlined into its callers (``inline="always"``), cached on disk, with the numpy
  error model; ``fma`` is ``_intrinsics.fma`` (llvm.fma) and the callers' kernels are compiled
  without contraction, so that a formula rounds the same wherever it is inlined.
- The CUDA backend calls ``md.cuda.primitives.on_device(f)``: the same code object, with its
  global names of other formulas and of the primitives rebound to their device versions
  (``cuda.fma``, ``math.floor``), compiled with ``numba.cuda.jit(device=True)``. The kernels
  of ``md.cuda`` contain no formula of their own, only the loops over particles, pairs and
  systems.

This is how gamdpy hands its box functions to each integrator, and why HOOMD-blue's pair
evaluators are one class for ``PotentialPair`` and ``PotentialPairGPU``: the physics is
written once; a target decides how it is compiled.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit

from shearjam.md._intrinsics import fma

__all__ = ["floor", "fma", "fmax", "formula", "is_formula"]

#: options of every formula on the CPU (``contract``: see ``formula``)
_CPU_OPTIONS = {"cache": True, "inline": "always", "error_model": "numpy"}


def formula(func: Callable | None = None, *, contract: bool = False, inline: bool = True):
    """Mark ``func`` as a single-source formula and compile it for the CPU.

    ``contract=True`` lets LLVM fuse a multiply and an add where it can (fastmath
    "contract"), for formulas whose rounding no bit-exact comparison depends on (the contact
    laws, which were written that way); the integrator's formulas spell their fused
    operations out with ``fma`` instead. An inlined formula takes its caller's fastmath
    flags; ``inline=False`` compiles it as a function of its own, with its own flags (for
    a formula called from kernels compiled with contraction whose rounding must not change).
    Returns the CPU dispatcher, which keeps the Python source for ``on_device``
    (``py_func``)."""

    def compile_cpu(f: Callable) -> Callable:
        options = dict(_CPU_OPTIONS)
        if not inline:
            del options["inline"]
        if contract:
            options["fastmath"] = {"contract"}
        dispatcher = njit(**options)(f)
        dispatcher.__shearjam_formula__ = True
        return dispatcher

    return compile_cpu(func) if func is not None else compile_cpu


def is_formula(obj: object) -> bool:
    """Whether ``obj`` is a formula's CPU dispatcher (``formula``)."""
    return getattr(obj, "__shearjam_formula__", False) is True


@formula
def floor(v):
    """The largest integral float <= v (a float on every target)."""
    return np.floor(v)


@formula
def fmax(a, b):
    """The larger of two floats: b where b > a, else a (Python's max(a, b): a NaN a stays
    NaN). Branch-free on the CPU; the CUDA target's builtin max does not compile everywhere,
    so its device version spells the comparison out."""
    return max(a, b)
