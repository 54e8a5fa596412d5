"""Two LLVM-level helpers for the compiled kernels that numba does not offer.

``stack_vector``: small fixed-size float64 scratch vectors on the stack. ``np.empty(D)``
inside a kernel is a heap allocation that LLVM cannot keep in registers; a stack vector of
literal length D is, once the loops over it are unrolled, promoted to registers. The length
must be a compile-time constant (the literal ``dim`` of the kernels).

``fma``: a fused multiply-add, a * b + c with one rounding. With fastmath "contract" LLVM
fuses a multiply and an add only where the product has a single use, so the same formula
rounds differently where a product is shared (one kick in a pass vs three kicks of the same
force in another). Written with explicit fma and compiled without contraction, the
integrator's arithmetic is the same in every pass, which keeps runs independent of how they
are cut into calls, bit for bit.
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


@intrinsic
def fma(typingctx, a, b, c):
    """a * b + c rounded once (float64; llvm.fma, one instruction where the CPU has FMA)."""
    if not all(isinstance(t, types.Float) for t in (a, b, c)):
        return None

    def codegen(context, builder, signature, args):
        values = [context.cast(builder, v, t, types.float64)
                  for v, t in zip(args, signature.args, strict=True)]
        return builder.fma(*values)

    return types.float64(a, b, c), codegen
