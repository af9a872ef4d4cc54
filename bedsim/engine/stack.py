"""Scratch arrays of a fixed size on a compiled kernel's own stack.

``np.empty`` inside a kernel asks numba's runtime for memory: a heap allocation, a
reference count taken and dropped, and a kernel that needs the runtime (``jit``'s
``allocates=True``). The event loop's kernels want a few small arrays per call (the 27
cells around a grain, a contact normal, three support normals), thousands of times a
step. ``stack_vector`` and ``stack_matrix`` give such an array in the calling kernel's
stack frame instead: no allocation, no runtime, gone when the kernel returns.

Rules: the size is a literal integer (known when the kernel compiles); the array is
uninitialised, like ``np.empty``; it lives until the kernel that made it returns, so it
may be passed to callees but never returned or kept. Each call site has one buffer for
the whole call, wherever in the kernel it stands (LLVM places it on entry), so a loop
that makes one in every pass reuses the same memory.
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array


def _element_type(dtype):
    """The numba element type of a dtype argument (``np.int64``, ``np.float64``, ...)."""
    if isinstance(dtype, types.NumberClass):
        return dtype.instance_type
    if isinstance(dtype, types.DType):
        return dtype.dtype
    return None


def _stack_array(context, builder, array_type, shape):
    """Codegen: an ``array_type`` of C-ordered ``shape`` (ints) in the entry block's stack."""
    element = context.get_data_type(array_type.dtype)
    count = 1
    for extent in shape:
        count *= extent
    data = cgutils.alloca_once(builder, element, size=max(count, 1))
    intp = context.get_value_type(types.intp)
    itemsize = context.get_abi_sizeof(element)
    strides, stride = [], itemsize
    for extent in reversed(shape):
        strides.insert(0, intp(stride))
        stride *= extent
    array = make_array(array_type)(context, builder)
    populate_array(array, data=data, shape=[intp(extent) for extent in shape], strides=strides,
                   itemsize=intp(itemsize), meminfo=None)
    return array._getvalue()


@intrinsic
def stack_vector(typingctx, size, dtype):
    """``np.empty(size, dtype)`` on the kernel's stack; ``size`` a literal int (entries)."""
    element = _element_type(dtype)
    if not isinstance(size, types.IntegerLiteral) or element is None or size.literal_value < 0:
        return None
    array_type = types.Array(element, 1, "C")
    n = size.literal_value

    def codegen(context, builder, signature, args):
        return _stack_array(context, builder, array_type, (n,))

    return array_type(size, dtype), codegen


@intrinsic
def stack_matrix(typingctx, rows, columns, dtype):
    """``np.empty((rows, columns), dtype)`` on the kernel's stack; literal ints."""
    element = _element_type(dtype)
    literal = (types.IntegerLiteral, types.IntegerLiteral)
    if not all(isinstance(a, t) for a, t in zip((rows, columns), literal)) or element is None:
        return None
    if rows.literal_value < 0 or columns.literal_value < 0:
        return None
    array_type = types.Array(element, 2, "C")
    shape = (rows.literal_value, columns.literal_value)

    def codegen(context, builder, signature, args):
        return _stack_array(context, builder, array_type, shape)

    return array_type(rows, columns, dtype), codegen
