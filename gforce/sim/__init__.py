"""gforce.sim: closed-loop simulation of a hand holding an object (thesis §5.3.3)."""

from __future__ import annotations

from .disturbance import WrenchPulse
from .errors import SimulationDiverged, SimulationError, SingularConstraints
from .events import AllocationEvent, SlipEvent, contact_status
from .hold import static_hold
from .integrator import METHODS, rkmk_step
from .noise import MeasurementNoise
from .plant import Accelerations, Plant, PlantState
from .result import SimResult
from .simulate import simulate
from .stepper import Stepper

__all__ = [
    "simulate",
    "SimResult",
    "SlipEvent",
    "AllocationEvent",
    "contact_status",
    "WrenchPulse",
    "MeasurementNoise",
    "METHODS",
    "Accelerations",
    "Plant",
    "PlantState",
    "Stepper",
    "static_hold",
    "SimulationDiverged",
    "SimulationError",
    "SingularConstraints",
    "rkmk_step",
]
