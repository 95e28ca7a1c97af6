"""The simulator's errors (all derive from :class:`gforce.errors.GforceError`).

Each carries the simulated time ``t`` (s) at which it happened, so a failed
run says *when*, and what the state was where that helps.

>>> e = SimulationDiverged("object twist is not finite", t=1.25)
>>> str(e)
't = 1.25 s: object twist is not finite'
"""

from __future__ import annotations

from typing import Any

from ..errors import GforceError

__all__ = ["SimulationError", "SimulationDiverged", "SingularConstraints", "ChartsExhausted"]


class SimulationError(GforceError):
    """A simulation could not go on; ``t`` (s) says when (None if before the run)."""

    def __init__(self, message: str, *, t: float | None = None, **info: Any) -> None:
        self.t = t
        self.info = info
        for key, value in info.items():
            setattr(self, key, value)
        super().__init__(message if t is None else f"t = {t:.6g} s: {message}")


class SimulationDiverged(SimulationError):
    """The state (or a controller's output) stopped being finite."""


class SingularConstraints(SimulationError):
    """The contact constraints became dependent (a finger at a singularity): the
    contact forces are not determined.  ``q`` holds the joint configuration."""



class ChartsExhausted(SimulationError):
    """A rolling contact ran off every chart of its surfaces (over a box's edge, off
    a bounded chart): its coordinates cannot go on.  ``contact`` is its index and
    ``coordinates`` its last ``(u_f, u_o, psi)`` (5,)."""
