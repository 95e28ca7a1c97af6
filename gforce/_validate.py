"""Input checking shared by every module (private).

Each checker converts to a float ``ndarray`` (or a Python number) and raises a
gforce :class:`~gforce.errors.ValidationError` subclass that names the
argument.  Only real numbers pass: ``None``, strings, complex numbers (never
truncated to their real part), ragged nesting and integers too large for a
float are rejected with a message saying what was given.

The checkers are for the public boundary; per-tick internals call unchecked
kernels.

>>> as_vector([1, 2.5], "q", 2).tolist()
[1.0, 2.5]
>>> try:
...     as_vector([1 + 2j, 0], "w")
... except ValueError as e:
...     print(e)
w: must be real, got a complex array (dtype complex128)
>>> as_real(np.float32(0.5), "safety", lo=0.0, hi=1.0, lo_open=True)
0.5
>>> try:
...     as_int(2.7, "n_sweep", lo=1)
... except ValueError as e:
...     print(e)
n_sweep: must be an integer, got 2.7 (float)
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np

from .errors import NonFiniteError, ShapeError, ValidationError

__all__ = ["as_float_array", "as_array", "as_vector", "as_matrix", "check_finite", "as_real",
           "as_int", "as_bool", "as_positive", "vector_norm"]

_NUMERIC_KINDS = frozenset("biuf")


def check_finite(a: np.ndarray, name: str) -> np.ndarray:
    """Raise :class:`NonFiniteError` naming ``name`` (and the first bad index)."""
    if not np.all(np.isfinite(a)):
        if a.ndim == 0:
            raise NonFiniteError(name, f"must be finite, got {float(a)}", value=float(a))
        bad = np.argwhere(~np.isfinite(a))[0]
        idx = tuple(int(i) for i in bad)
        where = idx[0] if len(idx) == 1 else None
        raise NonFiniteError(
            name,
            f"holds a non-finite value {a[idx]} at index {idx if len(idx) > 1 else idx[0]}",
            index=where, value=float(a[idx]),
        )
    return a


def _describe(x: Any) -> str:
    """A short description of ``x`` for an error message (its type, and repr if short)."""
    r = repr(x)
    return f"{r} ({type(x).__name__})" if len(r) <= 40 else f"a {type(x).__name__}"


def as_float_array(x: Any, name: str) -> np.ndarray:
    """``x`` as a float array of any shape, refusing what is not a real number (the common
    conversion; finiteness is not checked)."""
    if x is None:
        raise ShapeError(name, "expected a numeric array, got None")
    if isinstance(x, (str, bytes)):
        raise ShapeError(name, f"expected a numeric array, got the string {x!r:.40}")
    try:
        a = np.asarray(x)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ShapeError(name, f"cannot be read as a numeric array ({exc})") from None
    kind = a.dtype.kind
    if kind == "c":
        raise ValidationError(name, f"must be real, got a complex array (dtype {a.dtype})")
    if kind == "O":
        flat = a.reshape(-1).tolist() if a.ndim else [a.item()]
        for v in flat:
            if isinstance(v, complex | np.complexfloating):
                raise ValidationError(name, "must be real, got a complex entry "
                                      f"{v!r}")
            if isinstance(v, bool) or not isinstance(v, numbers.Real):
                raise ShapeError(name, f"cannot be read as a numeric array (an entry is "
                                 f"{_describe(v)})")
        try:
            return np.array(flat, dtype=float).reshape(a.shape)
        except (TypeError, ValueError, OverflowError) as exc:
            raise ShapeError(name, f"cannot be read as a numeric array ({exc})") from None
    if kind not in _NUMERIC_KINDS:
        raise ShapeError(name, f"expected a numeric array, got dtype {a.dtype} "
                         f"({_describe(x)})")
    return a.astype(float, copy=False) if kind != "f" or a.dtype != np.float64 else a


def as_array(x: Any, name: str, shape: Sequence[int | None] | None = None) -> np.ndarray:
    """``x`` as a finite, real float array; ``shape`` entries of ``None`` match anything."""
    a = as_float_array(x, name)
    if shape is not None:
        if a.ndim != len(shape) or any(
            s is not None and s != n for s, n in zip(shape, a.shape, strict=True)
        ):
            want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
            raise ShapeError(name, f"expected shape {want}, got {a.shape}")
    return check_finite(a, name)


def as_vector(x: Any, name: str, n: int | None = None) -> np.ndarray:
    """``x`` as a finite 1-D float array of length ``n`` (any length if None)."""
    return as_array(x, name, (n,))


def as_matrix(x: Any, name: str, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    """``x`` as a finite 2-D float array of the given shape."""
    return as_array(x, name, (rows, cols))


def _is_real_scalar(x: Any) -> bool:
    return (isinstance(x, numbers.Real | np.integer | np.floating) and not isinstance(x, bool)
            and not isinstance(x, np.bool_))


def as_real(x: Any, name: str, *, lo: float | None = None, hi: float | None = None,
            lo_open: bool = False, hi_open: bool = False, finite: bool = True,
            index: int | None = None) -> float:
    """``x`` as a Python float: a real number (any NumPy real scalar or 0-d array), finite
    unless ``finite=False``, within ``[lo, hi]`` (``lo_open``/``hi_open``: open ends).

    Booleans, strings, complex numbers and ``None`` are rejected.
    """
    v = x
    if isinstance(v, np.ndarray) and v.ndim == 0 and v.dtype.kind in "iuf":
        v = v[()]
    if not _is_real_scalar(v):
        raise ValidationError(name, f"must be a real number, got {_describe(x)}", index=index,
                              value=x)
    try:
        f = float(v)
    except OverflowError:
        raise ValidationError(name, "is too large for a float", index=index, value=x) from None
    if math.isnan(f) or (finite and not math.isfinite(f)):
        raise NonFiniteError(name, f"must be finite, got {f}", index=index, value=f)
    if lo is not None and (f < lo or (lo_open and f == lo)):
        raise ValidationError(name, f"must be {'>' if lo_open else '>='} {lo}, got {f!r}",
                              index=index, value=f)
    if hi is not None and (f > hi or (hi_open and f == hi)):
        raise ValidationError(name, f"must be {'<' if hi_open else '<='} {hi}, got {f!r}",
                              index=index, value=f)
    return f


def as_positive(x: Any, name: str, *, index: int | None = None) -> float:
    """``x`` as a finite float ``> 0`` (:func:`as_real` with ``lo=0`` open)."""
    return as_real(x, name, lo=0.0, lo_open=True, index=index)


def as_int(x: Any, name: str, *, lo: int | None = None, hi: int | None = None,
           index: int | None = None) -> int:
    """``x`` as a Python int (``int`` or a NumPy integer; not a bool, not a float) within
    ``[lo, hi]``."""
    v = x
    if isinstance(v, np.ndarray) and v.ndim == 0 and v.dtype.kind in "iu":
        v = v[()]
    if isinstance(v, bool | np.bool_) or not isinstance(v, numbers.Integral | np.integer):
        raise ValidationError(name, f"must be an integer, got {_describe(x)}", index=index,
                              value=x)
    i = int(v)
    if lo is not None and i < lo:
        raise ValidationError(name, f"must be >= {lo}, got {i}", index=index, value=i)
    if hi is not None and i > hi:
        raise ValidationError(name, f"must be <= {hi}, got {i}", index=index, value=i)
    return i


def as_bool(x: Any, name: str) -> bool:
    """``x`` as a bool (``True``/``False`` or a NumPy bool only)."""
    if isinstance(x, bool | np.bool_):
        return bool(x)
    raise ValidationError(name, f"must be True or False, got {_describe(x)}", value=x)


def vector_norm(v: np.ndarray) -> float:
    """Euclidean norm of a finite 1-D array without overflow or underflow
    (``|[1e300, 1e300, 0]| = 1.414e300``, not inf)."""
    return math.hypot(*v.tolist())
