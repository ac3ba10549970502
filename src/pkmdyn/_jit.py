"""numba's on-disk cache, keyed by the source of every compiled kernel.

numba keys a cached function by its own file's timestamp only, so a kernel that calls a kernel
of another file keeps stale machine code after that file is edited. Every module that compiles
kernels imports :data:`njit` and :data:`prange` from here instead of from numba: the cache lives
in a folder named after a hash of all pkmdyn sources that contain kernels (and the numba
version), so any edit gives a fresh cache and a stale one can never be loaded. The folder is
``$PKMDYN_NUMBA_CACHE`` if set, else ``$XDG_CACHE_HOME/pkmdyn`` (default ``~/.cache/pkmdyn``).

:func:`njit` is numba's with ``error_model="numpy"`` by default: a division by zero gives inf or
NaN (which the kernels' status checks report as a singular pose) instead of raising
ZeroDivisionError, because an exception raised inside a ``prange`` loop is not propagated
reliably (numba skips the rest of that block and may return a SystemError, so a batch could
return unwritten rows). It also compiles a kernel without numba's reference counting unless
the kernel allocates, runs in parallel or is inlined (see :func:`njit`).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba
from numba import get_num_threads, prange, types
from numba.core import cgutils
from numba.core.imputils import impl_ret_borrowed
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

__all__ = ["CACHE_DIR", "get_num_threads", "njit", "prange", "view"]

_ROOT = Path(__file__).resolve().parent


def njit(*args, nrt: bool | None = None, **kwargs):
    """numba.njit with ``error_model="numpy"`` unless given (see the module docstring) and
    without numba's reference counting unless ``nrt`` (default: True for ``parallel=True`` or
    ``inline="always"``, False otherwise).

    The per-sample kernels never allocate, and the reference counts numba keeps on every array
    view and argument were 11-17% of a prepared inverse call (an atomic update each, profiled
    with perf on lomp and delta, 2026-12-25) and half of its dispatch from Python (an 11-array
    call: 1.1 us with reference counting, 0.58 us without). A kernel that allocates needs
    ``nrt=True`` (without it numba refuses to compile ``np.zeros``), and one without it must
    not return an array: its caller, or Python, would release a reference it was never given
    (an inlined function follows its caller's setting, and is counted when called on its own;
    tests/test_compiled.py checks the kernels' sources and compiled signatures).
    """
    kwargs.setdefault("error_model", "numpy")
    if nrt is None:
        nrt = bool(kwargs.get("parallel", False)) or kwargs.get("inline") == "always"
    if not nrt:
        kwargs["_nrt"] = False
    return numba.njit(*args, **kwargs)


def _cache_dir() -> Path:
    h = hashlib.sha256(numba.__version__.encode())
    for path in sorted(_ROOT.rglob("*.py")):
        text = path.read_bytes()
        if b"njit" in text:
            h.update(path.relative_to(_ROOT).as_posix().encode())
            h.update(text)
    base = os.environ.get("PKMDYN_NUMBA_CACHE") or Path(
        os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    ) / "pkmdyn"
    return Path(base) / f"numba-{h.hexdigest()[:16]}"


CACHE_DIR = _cache_dir()
if not os.environ.get("NUMBA_CACHE_DIR"):  # a user's own choice wins
    numba.config.CACHE_DIR = str(CACHE_DIR)


@intrinsic
def _c_view(typingctx, arr, start, shape):
    """The C-ordered array of ``shape`` that starts at element ``start`` of the 1-D C-contiguous
    ``arr`` and shares its memory (no bounds check: see :func:`view`)."""
    if not (isinstance(arr, types.Array) and arr.ndim == 1 and arr.layout == "C"):
        return None
    if not (isinstance(shape, types.UniTuple) and isinstance(shape.dtype, types.Integer)):
        return None
    ndim = shape.count
    ret = types.Array(arr.dtype, ndim, "C")

    def codegen(context, builder, sig, args):
        a = make_array(sig.args[0])(context, builder, args[0])
        intp = context.get_value_type(types.intp)
        dims = [builder.sext(d, intp) if d.type.width < intp.width else d
                for d in cgutils.unpack_tuple(builder, args[2])]  # fmt: skip
        size = context.get_abi_sizeof(context.get_data_type(sig.args[0].dtype))
        itemsize = context.get_constant(types.intp, size)
        strides = [itemsize] * ndim
        for i in range(ndim - 2, -1, -1):
            strides[i] = builder.mul(strides[i + 1], dims[i + 1])
        off = args[1]
        if off.type.width < intp.width:
            off = builder.sext(off, intp)
        out = make_array(ret)(context, builder)
        populate_array(
            out, data=builder.gep(a.data, [off]), shape=dims, strides=strides,
            itemsize=itemsize, meminfo=a.meminfo, parent=a.parent,
        )  # fmt: skip
        return impl_ret_borrowed(context, builder, ret, out._getvalue())

    return ret(arr, start, shape), codegen


@numba.njit(cache=True, inline="always")
def view(a, start, shape):
    """``a[start : start + prod(shape)].reshape(shape)`` for a 1-D C-contiguous ``a``, without
    the cost of numba's general reshape (~17 ns, as much as a few dozen flops; the kernels carve
    their workspaces into dozens of such views per sample). IndexError outside ``a``."""
    n = 1
    for d in shape:
        n *= d
    if start < 0 or start + n > a.shape[0]:
        raise IndexError("pkmdyn: a workspace view outside its buffer")
    return _c_view(a, start, shape)
