"""
Borrowed array views for the compiled loops: the same data, no reference count.

Numba counts the references of every array variable it holds: each inlined per-tick
function that takes an array adds an atomic increment and decrement of the array's
meminfo where its pruning pass cannot pair them across the function's loops.  In the
batch kernel's tick (sim/batch_kernels.py) they took about a sixth of a run (perf on the
kernel; the kernel alone ran 10 to 17 % faster without them, commit fac1d1e).
:func:`borrowed` returns a view of
an array with the same data pointer, shape and strides but no meminfo: Numba's
NRT_incref / NRT_decref return at once on a null meminfo, so the counts cost a compare.

Safe only while the array it borrows from stays alive: use it on a compiled function's
own arguments (the caller holds them for the whole call) or on arrays the function
keeps in other variables until it returns, and never return a borrowed view or store it
in an array or a container that outlives the call.  (An ``inline='always'`` helper that
hands views back into its caller's body, as sim/loop_kernels.py's borrowed_tick_arrays
does, returns nothing at run time: the views live in the borrowing function.)  Not a
copy: writes go to the owner.
"""

from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

__all__ = ['borrowed', 'borrowed_shaped']


@intrinsic
def borrowed(typingctx, array):
    """Return a view of ``array`` (its data, shape, strides) without a meminfo."""
    signature = array(array)

    def codegen(context, builder, sig, args):
        return _without_owner(context.data_model_manager[sig.args[0]], builder, args[0])
    return signature, codegen


def _without_owner(model, builder, value):
    # the array's struct with its meminfo and its parent (the Python object) null
    for field in ('meminfo', 'parent'):
        position = model.get_field_position(field)
        value = builder.insert_value(value, ir.Constant(value.type.elements[position], None),
                                     position)
    return value


@intrinsic
def borrowed_shaped(typingctx, array, shape):
    """:func:`borrowed` with the sizes of ``shape`` (literal ints; -1 keeps that size)."""
    if not (isinstance(shape, types.BaseTuple) and len(shape) == array.ndim
            and all(isinstance(size, types.IntegerLiteral) for size in shape)):
        return None
    sizes = [size.literal_value for size in shape]
    signature = array(array, shape)

    def codegen(context, builder, sig, args):
        model = context.data_model_manager[sig.args[0]]
        view = _without_owner(model, builder, args[0])
        position = model.get_field_position('shape')
        for axis, size in enumerate(sizes):
            if size >= 0:
                old = builder.extract_value(view, position)
                new = builder.insert_value(old, ir.Constant(old.type.element, size), axis)
                view = builder.insert_value(view, new, position)
        return view
    return signature, codegen
