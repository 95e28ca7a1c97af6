"""The errors of :mod:`gforce.control`, all rooted at :class:`gforce.errors.GforceError`.

Bad input (gains, trajectories, grasps that cannot follow a trajectory) raises
:class:`~gforce.errors.ValidationError` subclasses naming the argument, the
index (finger, contact) and the value; conditions met while running (a
singular hand Jacobian, an allocation that turns infeasible) carry the time
``t`` (s) at which they happened.

>>> e = GraspConditionError("trajectory", "J_h is singular", t=1.25, condition="J_h",
...                         index=2, value=1e-9)
>>> isinstance(e, ValueError), e.t, e.condition, str(e)
(True, 1.25, 'J_h', 'trajectory[2]: J_h is singular')
"""

from __future__ import annotations

from typing import Any

from ..errors import GforceError, InfeasibleWrench, SolverError, ValidationError

__all__ = [
    "ControlError",
    "UnstableGains",
    "OrientationSingularity",
    "GraspConditionError",
    "SingularHandJacobian",
    "AllocationInfeasible",
    "AllocationFailed",
]


class ControlError(GforceError):
    """Root of the errors a controller raises while running (they carry ``t``, s)."""

    def __init__(self, message: str, *, t: float | None = None) -> None:
        self.t = t
        super().__init__(message)


class UnstableGains(ValidationError):
    """Gains that make the error model unstable; ``poles`` holds its closed-loop poles."""

    def __init__(self, argument: str, message: str, *, poles: Any = None,
                 value: Any = None) -> None:
        self.poles = poles
        super().__init__(argument, message, value=value)


class OrientationSingularity(ValidationError):
    """An orientation at (or too near) a singularity of its parametrisation.

    For roll-pitch-yaw angles (eq. 5.1) ``U(phi)`` is singular at pitch
    ``phi_2 = +-pi/2``; ``value`` is the pitch (rad) and ``t`` the time (s), if known.
    """

    def __init__(self, argument: str, message: str, *, t: float | None = None,
                 value: Any = None) -> None:
        self.t = t
        super().__init__(argument, message, value=value)


class GraspConditionError(ValidationError):
    """The grasp fails a condition the control law needs (Assumption 5.2) at time ``t``.

    ``condition`` names it: ``"reachable"`` (a finger cannot reach its contact),
    ``"stable"`` (``G`` not onto), ``"manipulable"`` (``R(J_h)`` does not
    contain ``R(G^T)``), ``"J_h"`` (the hand Jacobian is singular or the hand
    redundant where the law needs it square), ``"orientation"`` (the
    trajectory meets its parametrisation's singularity) or ``"force"`` (the
    wrench the trajectory needs cannot be resisted inside the cones).
    ``index`` is the finger or contact where it applies.
    """

    def __init__(self, argument: str, message: str, *, t: float | None = None,
                 condition: str = "", index: int | None = None, value: Any = None) -> None:
        self.t = t
        self.condition = condition
        super().__init__(argument, message, index=index, value=value)


class SingularHandJacobian(ControlError, ValueError):
    """``J_h`` is (numerically) singular at the measured configuration.

    ``index`` is the finger whose block lost rank, ``measure`` the block's
    normalised determinant in [0, 1] (:func:`gforce.control.dynamics.jacobian_measure`).
    """

    def __init__(self, message: str, *, t: float | None = None, index: int | None = None,
                 measure: float | None = None) -> None:
        self.index = index
        self.measure = measure
        super().__init__(message, t=t)


class AllocationInfeasible(InfeasibleWrench):
    """The per-tick force allocation turned infeasible at time ``t`` (s).

    Carries the allocator's verified certificate (``certificate``, ``support``,
    ``contacts``, ``wrench``, ``problem``) and the original error as ``cause``.
    """

    def __init__(self, cause: InfeasibleWrench, t: float) -> None:
        self.t = t
        self.cause = cause
        super().__init__(f"t = {t:.6g} s: {cause}", wrench=cause.wrench,
                         certificate=cause.certificate, support=cause.support,
                         contacts=cause.contacts, problem=cause.problem)


class AllocationFailed(SolverError):
    """The per-tick force allocation's solver failed (not infeasible) at time ``t`` (s).

    ``solver`` and ``status`` are the solver's, as in
    :class:`~gforce.errors.SolverError`; the original error is ``cause``.
    """

    def __init__(self, cause: SolverError, t: float) -> None:
        self.t = t
        self.cause = cause
        super().__init__(f"t = {t:.6g} s: {cause}", solver=cause.solver, status=cause.status)
