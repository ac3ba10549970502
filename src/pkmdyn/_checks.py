"""The checks of the Python API's edge: arguments converted to what the numerics expect, or
refused with an InputError naming the argument (imports errors only).

* :func:`real_array` — any array-like of real numbers as a C-contiguous float64 array (lists,
  tuples, integer, float32 and non-contiguous arrays are converted, never reinterpreted);
  strings, None, ragged nesting, complex, boolean and object arrays are refused.
* :func:`real_number` — one real number (an option: a step, a tolerance), within a range.
* :func:`flag` — a bool option.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .errors import InputError

__all__ = ["flag", "real_array", "real_number"]

_F64 = np.dtype(np.float64)
#: what an array of another dtype kind holds, for the message
_KINDS = {
    "b": "booleans",
    "c": "complex numbers",
    "O": "Python objects",
    "U": "strings",
    "S": "bytes",
    "M": "datetimes",
    "m": "timedeltas",
    "V": "structured records",
}


def real_array(x, name: str, expected: str = "") -> np.ndarray:
    """``x`` as a C-contiguous float64 array (no copy when it already is one).

    Parameters
    ----------
    x : array_like
        Real numbers: a list, tuple or array of integers or floats of any precision and
        memory layout.
    name : str
        The argument's name, for the message.
    expected : str
        What the argument should be (e.g. ``"(N, 3) [rad, rad, m]"``), for the message.

    Raises
    ------
    InputError
        ``x`` is None, a string or bytes, a ragged nesting, or holds booleans, complex numbers
        (even with a zero imaginary part: their meaning is not a real array), strings or
        objects. The message names ``name``.
    """
    if type(x) is np.ndarray and x.dtype == _F64 and x.flags.c_contiguous:
        return x  # the common case, first (a servo loop calls this per pose)
    want = f" {expected}" if expected else ""
    if x is None or isinstance(x, str | bytes):
        raise InputError(f"{name} must be an array of real numbers{want}, got {type(x).__name__}")
    try:
        a = np.asarray(x)
    except (TypeError, ValueError):
        raise InputError(
            f"{name} must be an array of real numbers{want}, got a ragged or mixed "
            f"{type(x).__name__} (rows of different lengths?)"
        ) from None
    if a.dtype.kind not in "iuf":
        what = _KINDS.get(a.dtype.kind, f"dtype {a.dtype}")
        raise InputError(f"{name} must be an array of real numbers{want}, got an array of {what}")
    return np.asarray(a, dtype=np.float64, order="C")  # keeps a 0-d array 0-d


def real_number(
    v, name: str, *, unit: str = "", low: float = 0.0, strict: bool = True, none: bool = False
) -> float | None:
    """``v`` as a float, finite and > ``low`` (``strict``) or >= ``low``.

    ``none``: None is accepted (returned as None: the option's default). Booleans, strings,
    complex numbers and arrays are refused (InputError naming ``name``, the bound and ``unit``).
    """
    if v is None and none:
        return None
    bound = f"{'>' if strict else '>='} {low:g}{' ' + unit if unit else ''}"
    if isinstance(v, bool | np.bool_) or not isinstance(v, numbers.Real):
        raise InputError(f"{name} must be a finite number {bound}, got {v!r}")
    f = float(v)
    if not (math.isfinite(f) and (f > low if strict else f >= low)):
        raise InputError(f"{name} must be a finite number {bound}, got {v!r}")
    return f


def flag(v, name: str) -> bool:
    """``v`` as a bool: True, False or a numpy bool; InputError naming ``name`` otherwise (a
    string such as ``"no"`` would otherwise count as True)."""
    if not isinstance(v, bool | np.bool_):
        raise InputError(f"{name} must be True or False, got {v!r}")
    return bool(v)


def finite_rows(a: np.ndarray, name: str) -> None:
    """InputError naming the first sample (row; element of a 1-D array) of ``a`` that is not
    finite: ``"<name>: sample k is not finite (<values>)"``."""
    fin = np.isfinite(a)
    if fin.all():
        return
    k = int(np.argmax(~fin.reshape(a.shape[0], -1).all(axis=1)))
    row = a[k].tolist() if a.ndim > 1 else a[k]
    raise InputError(f"{name}: sample {k} is not finite ({row})")
