"""Input checking shared by every module (private).

Each checker converts to a float ``ndarray`` and raises a gforce
:class:`~gforce.errors.ValidationError` subclass that names the argument.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .errors import NonFiniteError, ShapeError

__all__ = ["as_array", "as_vector", "as_matrix", "check_finite"]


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
            f"holds a non-finite value at index {idx if len(idx) > 1 else idx[0]}",
            index=where,
        )
    return a


def as_array(x: Any, name: str, shape: Sequence[int | None] | None = None) -> np.ndarray:
    """``x`` as a finite float array; ``shape`` entries of ``None`` match anything."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(name, f"cannot be read as a numeric array ({exc})") from None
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
