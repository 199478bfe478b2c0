"""An atomic counter for kernels that share a queue of work between threads.

Numba's CPU target has no atomic operations, so :func:`_fetch_add` is an
intrinsic: one LLVM ``atomicrmw add`` (sequentially consistent) on the first
element of an int64 array.  Threads running the same kernel on the same
counter each take the next item of a shared list with it, so the work is
balanced as it is done, not guessed beforehand.
"""

from __future__ import annotations

from numba import types
from numba.extending import intrinsic


@intrinsic
def _fetch_add(typingctx, counter, delta):
    """counter[0] += delta atomically (counter a 1-D int64 array, delta int64); returns the value
    counter[0] had before."""
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64 and counter.ndim == 1
            and isinstance(delta, types.Integer)):
        return None
    sig = types.int64(counter, types.int64)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.atomic_rmw("add", ary.data, args[1], "seq_cst")

    return sig, codegen
