"""Control of a hand holding an object (thesis ch. 5).

Plain objects, no simulator inside: ``tau = controller(t, state)`` works from
any loop.  :mod:`.state` holds the contract types every controller and the
simulator share; :mod:`.system` the hand-object model both start from.
"""

from __future__ import annotations

from .errors import (
    AllocationInfeasible,
    ControlError,
    GraspConditionError,
    OrientationSingularity,
    SingularHandJacobian,
    UnstableGains,
)
from .state import Controller, ControlTick, HandObjectState
from .system import HandObjectSystem

__all__ = [
    "Controller",
    "ControlTick",
    "HandObjectState",
    "HandObjectSystem",
    "ControlError",
    "UnstableGains",
    "OrientationSingularity",
    "GraspConditionError",
    "SingularHandJacobian",
    "AllocationInfeasible",
]
