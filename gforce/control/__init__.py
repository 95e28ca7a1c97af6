"""Control of a hand holding an object (thesis ch. 5).

Plain objects, no simulator inside: ``tau = controller(t, state)`` works from
any loop.  :mod:`.state` holds the contract types every controller and the
simulator share.
"""

from __future__ import annotations

from .state import Controller, ControlTick, HandObjectState

__all__ = ["Controller", "ControlTick", "HandObjectState"]
