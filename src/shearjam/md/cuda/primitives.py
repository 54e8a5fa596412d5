"""The CUDA target of the single-source formulas (``md.target``): its primitives as device
functions, and ``on_device``, which compiles a formula for the GPU."""

from __future__ import annotations

import functools
import math
import types
from collections.abc import Callable

from shearjam.md import target
from shearjam.md.cuda import cuda_module

cuda = cuda_module()


@cuda.jit(device=True)
def fma(a, b, c):
    """a * b + c rounded once (``target.fma``)."""
    return cuda.fma(a, b, c)


@cuda.jit(device=True)
def fmax(a, b):
    """b where b > a, else a (``target.fmax``)."""
    return b if b > a else a


@cuda.jit(device=True)
def floor(v):
    """The largest integral float <= v (``target.floor``)."""
    return float(math.floor(v))


#: the CPU primitives of ``md.target`` and their device versions
_DEVICE_PRIMITIVES = ((target.fma, fma), (target.floor, floor), (target.fmax, fmax))


@functools.cache
def on_device(cpu_formula: Callable) -> Callable:
    """The CUDA device function of a formula: its Python source with every global that
    names another formula or a target primitive rebound to the device version, compiled by
    ``numba.cuda.jit(device=True)`` (numba's simulator under NUMBA_ENABLE_CUDASIM=1).
    A formula that reaches another through a module attribute (``power_law.force``) is
    refused: only names can be rebound."""
    if not target.is_formula(cpu_formula):
        raise TypeError(f"{cpu_formula!r} is not a @formula")
    source = cpu_formula.py_func
    names = dict(source.__globals__)
    for name in source.__code__.co_names:
        value = names.get(name)
        if value is None:
            continue
        if isinstance(value, types.ModuleType) and value is not math:
            # (module.f would reach the CPU dispatcher, which a GPU kernel cannot call; the
            # simulator would run it anyway and hide the fault)
            raise TypeError(f"formula {source.__qualname__} uses {name}.<attribute>; a "
                            "formula imports the formulas it calls by name")
        device = next((d for c, d in _DEVICE_PRIMITIVES if c is value), None)
        if device is not None:
            names[name] = device
        elif target.is_formula(value):
            names[name] = on_device(value)
    rebound = types.FunctionType(source.__code__, names, source.__name__, source.__defaults__,
                                 source.__closure__)
    rebound.__doc__ = source.__doc__
    rebound.__qualname__ = source.__qualname__
    return cuda.jit(device=True)(rebound)
