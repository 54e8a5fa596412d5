"""Small fixed-size float64 scratch vectors on the stack, for the compiled kernels.

``np.empty(D)`` inside a kernel is a heap allocation that LLVM cannot keep in registers; a
stack vector of literal length D is, once the loops over it are unrolled, promoted to
registers. The length must be a compile-time constant (the literal ``dim`` of the kernels).
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

_VECTOR = types.Array(types.float64, 1, "C")


@intrinsic
def stack_vector(typingctx, length):
    """An uninitialised float64 array of ``length`` (a literal int) that lives on the stack
    of the calling kernel; it must not escape that kernel."""
    if not isinstance(length, types.IntegerLiteral):
        return None

    def codegen(context, builder, signature, args):
        size = length.literal_value
        data = cgutils.alloca_once(builder, context.get_value_type(types.float64), size=size)
        ary = context.make_array(_VECTOR)(context, builder)
        itemsize = context.get_constant(types.intp, 8)
        context.populate_array(
            ary, data=data, shape=cgutils.pack_array(builder, [context.get_constant(
                types.intp, size)]),
            strides=cgutils.pack_array(builder, [itemsize]), itemsize=itemsize, meminfo=None)
        return ary._getvalue()

    return _VECTOR(length), codegen
