"""External wrenches on the object: the disturbances a run can apply.

A disturbance is any callable ``w = disturbance(t)`` returning the wrench
``(f, m)`` (d,) on the object in the **palm** frame, N and N m, the moment
about the object's centre of mass (planar: ``(f_x, f_y, m_z)``).
:class:`WrenchPulse` is the common case: a constant wrench switched on for a
while.

>>> pulse = WrenchPulse(start=1.0, duration=0.2, wrench=[0.0, 0.0, -3.0, 0.0, 0.0, 0.0])
>>> pulse(0.5).tolist(), float(pulse(1.1)[2])
([0.0, 0.0, 0.0, 0.0, 0.0, 0.0], -3.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import as_vector
from ..errors import ValidationError

__all__ = ["WrenchPulse", "to_body_wrench"]


@dataclass(frozen=True)
class WrenchPulse:
    """The wrench ``wrench`` (d,) (palm frame, N, N m) during ``[start, start + duration)`` s,
    zero otherwise."""

    start: float
    duration: float
    wrench: Any

    def __post_init__(self) -> None:
        w = as_vector(self.wrench, "wrench")
        if w.shape[0] not in (3, 6):
            raise ValidationError("wrench", f"expected 6 (spatial) or 3 (planar) components, "
                                  f"got {w.shape[0]}", value=w.tolist())
        for name in ("start", "duration"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or (name == "duration" and v < 0):
                raise ValidationError(name, f"must be finite (duration >= 0), got {v}", value=v)
        object.__setattr__(self, "wrench", w)

    def __call__(self, t: float) -> np.ndarray:
        """The wrench (d,) at time ``t`` (s)."""
        if self.start <= t < self.start + self.duration:
            return self.wrench.copy()
        return np.zeros_like(self.wrench)


def to_body_wrench(w_palm: np.ndarray, g: np.ndarray) -> np.ndarray:
    """A wrench about the object's centre of mass, palm axes -> body axes:
    ``(R^T f, R^T m)`` (d,) for ``g = g_po`` (4, 4); planar ``(R^T f, m_z)``."""
    if w_palm.shape[0] == 3:
        R = g[:2, :2]
        return np.concatenate([R.T @ w_palm[:2], w_palm[2:]])
    R = g[:3, :3]
    return np.concatenate([R.T @ w_palm[:3], R.T @ w_palm[3:]])
