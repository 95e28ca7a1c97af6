"""Control of a hand holding an object (thesis ch. 5).

Plain objects, no simulator inside: ``tau = controller(t, state)`` works from
any loop -- the user's robot or :mod:`gforce.sim` -- and reports its own
per-tick timing and the allocation's :class:`~gforce.forces.ForceSolution`
in ``controller.last`` (a :class:`ControlTick`).

Modules: :mod:`.state` (the contract types), :mod:`.system` (the hand-object
model), :mod:`.dynamics` (eqs. 5.14-5.25 per tick), :mod:`.orientation`
(roll-pitch-yaw with ``U(phi)``, SO(3)), :mod:`.trajectory`, :mod:`.gains`
(python-control), :mod:`.computed_torque` (eqs. 5.3, 5.11),
:mod:`.coordinated` (Theorems 5.1, 5.2), :mod:`.check` (the grasp along a
trajectory, before a run) and :mod:`.errors`.
"""

from __future__ import annotations

from .check import TrajectoryCheck, check_trajectory
from .computed_torque import CartesianControl, ComputedTorque
from .coordinated import CoordinatedController
from .dynamics import DynamicsTerms, HandObjectDynamics, ReducedDynamics
from .errors import (
    AllocationFailed,
    AllocationInfeasible,
    ControlError,
    GraspConditionError,
    OrientationSingularity,
    SingularHandJacobian,
    UnstableGains,
)
from .gains import Gains, error_model, force_error_model
from .orientation import ExponentialSO3, Parametrisation, PlanarAngle, RollPitchYaw
from .state import Controller, ControlTick, HandObjectState
from .system import HandObjectSystem
from .trajectory import (
    ConstantPath,
    GeodesicMinimumJerk,
    GeodesicWaypoints,
    MinimumJerkPath,
    Path,
    PlanarTrajectory,
    RPYTrajectory,
    SinusoidPath,
    Trajectory,
    TrajectoryPoint,
    WaypointPath,
    hold,
    spatial_circle,
    thesis_circle,
)

__all__ = [
    "Controller",
    "ControlTick",
    "HandObjectState",
    "HandObjectSystem",
    "HandObjectDynamics",
    "DynamicsTerms",
    "ReducedDynamics",
    "CoordinatedController",
    "ComputedTorque",
    "CartesianControl",
    "check_trajectory",
    "TrajectoryCheck",
    "Gains",
    "error_model",
    "force_error_model",
    "Parametrisation",
    "RollPitchYaw",
    "ExponentialSO3",
    "PlanarAngle",
    "Trajectory",
    "TrajectoryPoint",
    "Path",
    "ConstantPath",
    "SinusoidPath",
    "MinimumJerkPath",
    "WaypointPath",
    "PlanarTrajectory",
    "RPYTrajectory",
    "GeodesicMinimumJerk",
    "GeodesicWaypoints",
    "hold",
    "thesis_circle",
    "spatial_circle",
    "ControlError",
    "UnstableGains",
    "OrientationSingularity",
    "GraspConditionError",
    "SingularHandJacobian",
    "AllocationInfeasible",
    "AllocationFailed",
]
