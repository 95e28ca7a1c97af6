"""gforce.sim: closed-loop simulation of a hand holding an object (thesis §5.3.3)."""

from __future__ import annotations

from .errors import SimulationDiverged, SimulationError, SingularConstraints, TrajectoryRejected
from .integrator import METHODS, rkmk_step
from .plant import Accelerations, Plant, PlantState

__all__ = [
    "METHODS",
    "Accelerations",
    "Plant",
    "PlantState",
    "SimulationDiverged",
    "SimulationError",
    "SingularConstraints",
    "TrajectoryRejected",
    "rkmk_step",
]
