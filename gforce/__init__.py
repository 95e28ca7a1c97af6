"""gforce: mechanics, planning and control of multi-fingered robot hands.

After Z. Li, *Kinematics, Planning and Control of Dextrous Robot Hands*
(UCB/ERL M89/127, 1989).  Conventions: ``docs/conventions.md``.
"""

from __future__ import annotations

from . import errors, lie
from .errors import (
    GforceError,
    InfeasibleWrench,
    SolverError,
    ValidationError,
)

__all__ = [
    "errors",
    "lie",
    "GforceError",
    "ValidationError",
    "InfeasibleWrench",
    "SolverError",
]

__version__ = "0.1.0"
