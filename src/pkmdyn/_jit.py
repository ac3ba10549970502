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
return unwritten rows).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba
from numba import get_num_threads, prange

__all__ = ["CACHE_DIR", "get_num_threads", "njit", "prange"]

_ROOT = Path(__file__).resolve().parent


def njit(*args, **kwargs):
    """numba.njit with ``error_model="numpy"`` unless given (see the module docstring)."""
    kwargs.setdefault("error_model", "numpy")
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
