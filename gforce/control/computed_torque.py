"""Control of one chain (thesis §5.2): the computed-torque method (eq. 5.3) and
Cartesian space control (eq. 5.11).

Both read ``state.q`` and ``state.dq`` (n,) of a :class:`~gforce.control.state.HandObjectState`
(``pose`` and ``twist`` are ignored and may be None) and return joint torques
(n,) N m; ``controller.last`` is the :class:`~gforce.control.state.ControlTick`
(``x`` and ``solution`` None).  Gravity is in the chain's base frame (m/s^2).

* :class:`ComputedTorque`: ``tau = N(q, q') + M(q) (q''_d - K_v e' - K_p e)``,
  ``e = q - q_d`` from a joint-space :class:`~gforce.control.trajectory.Path`;
  the error obeys ``e'' + K_v e' + K_p e = 0`` (eqs. 5.4-5.5).
* :class:`CartesianControl`: ``task="pose"`` -- the tool frame follows a
  :class:`~gforce.control.trajectory.Trajectory` (d = 6, or 3 for a planar
  chain), orientation measured in roll-pitch-yaw angles (the thesis) or on
  SO(3); ``tau = M q''_ref + N`` with ``q''_ref = J_b^-1 (V'_ref - J_b' q')``,
  ``V'_ref`` from :mod:`gforce.control.orientation`.  With ``J_x = U_hat^-1
  J_b`` (eq. 5.7) this is eq. 5.11 term by term.  ``task="position"`` -- the
  tool origin follows a :class:`~gforce.control.trajectory.Path` in R^3 (R^2
  planar): ``p'' = J_p q'' + J_p' q'``.  Both need ``J`` square and
  invertible (a singular one raises
  :class:`~gforce.control.errors.SingularHandJacobian` with ``index=None``).

>>> import numpy as np
>>> from gforce.chain import Chain
>>> from gforce.control import Gains, HandObjectState, MinimumJerkPath
>>> arm = Chain.planar([1.0, 1.0], masses=[1.0, 1.0])
>>> ct = ComputedTorque(arm, MinimumJerkPath([0.0, 0.0], [0.5, 0.5], 1.0),
...                     Gains.from_damping(10.0, 1.0, d=2), gravity=(0.0, -9.81, 0.0))
>>> tau = ct(0.0, HandObjectState(np.zeros(2), np.zeros(2), None, None))
>>> bool(np.allclose(tau, arm.gravity_torques(np.zeros(2), (0.0, -9.81, 0.0))))
True
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .. import lie
from .._validate import as_vector
from ..chain import GRAVITY, Chain
from ..errors import ShapeError, ValidationError
from .dynamics import jacobian_measure
from .errors import SingularHandJacobian
from .gains import Gains
from .orientation import Parametrisation, parametrisation
from .state import ControlTick, state_vector
from .trajectory import Path, Trajectory

__all__ = ["ComputedTorque", "CartesianControl"]


class _ChainController:
    """Shared plumbing: the chain, gravity, gains and the last tick."""

    def __init__(self, chain: Chain, gains: Gains, gravity: Any, d: int) -> None:
        if not isinstance(chain, Chain):
            raise ValidationError("chain", f"expected a gforce Chain, got "
                                  f"{type(chain).__name__}", value=chain)
        if not chain.has_inertias:
            raise ValidationError("chain", "the chain needs link inertias for the dynamics")
        if not isinstance(gains, Gains):
            raise ValidationError("gains", f"expected a gforce.control Gains, got "
                                  f"{type(gains).__name__}", value=gains)
        if gains.d != d:
            raise ShapeError("gains", f"gains of dimension {gains.d}, expected {d}",
                             value=gains.d)
        self.chain, self.gains = chain, gains
        self.gravity = as_vector(gravity, "gravity", 3).copy()
        self._last: ControlTick | None = None

    @property
    def last(self) -> ControlTick | None:
        """The :class:`ControlTick` of the last call (None before the first)."""
        return self._last

    def reset(self) -> None:
        """Forget the last tick (these laws have no integrators or warm starts)."""
        self._last = None


class ComputedTorque(_ChainController):
    """Eq. 5.3 for one chain: ``tau = N + M (q''_d - K_v e' - K_p e)``.

    ``reference``: a joint-space :class:`Path` (k = n); ``gains``: d = n.
    """

    def __init__(self, chain: Chain, reference: Path, gains: Gains, *,
                 gravity: Any = GRAVITY) -> None:
        if not isinstance(chain, Chain):
            raise ValidationError("chain", f"expected a gforce Chain, got "
                                  f"{type(chain).__name__}", value=chain)
        super().__init__(chain, gains, gravity, chain.n)
        if not isinstance(reference, Path) or reference.k != chain.n:
            raise ValidationError("reference", f"expected a joint-space Path of dimension "
                                  f"{chain.n}", value=reference)
        self.reference = reference

    def __call__(self, t: float, state: Any) -> np.ndarray:
        """Joint torques (n,) N m at ``t`` (s) for ``state.q``, ``state.dq`` (n,)."""
        t0 = time.perf_counter()
        n = self.chain.n
        q, dq = state_vector(state.q, "q", n), state_vector(state.dq, "dq", n)
        qd, dqd, ddqd = self.reference.evaluate(t)
        e, ev = q - qd, dq - dqd
        a = ddqd - self.gains.Kv @ ev - self.gains.Kp @ e
        tau = self.chain.mass_matrix(q) @ a + self.chain.bias_forces(q, dq, self.gravity)
        self._last = ControlTick(t, tau, None, None, e, ev, None, time.perf_counter() - t0)
        return tau


class CartesianControl(_ChainController):
    """Eq. 5.11 for one chain: the tool frame (``task="pose"``) or the tool origin
    (``task="position"``) follows a trajectory in the chain's base frame.

    ``trajectory``: a :class:`Trajectory` (pose task; planar for a planar chain)
    or a :class:`Path` of the tool origin (position task, k = 3, or 2 for a
    planar chain); ``orientation``: ``"rpy"`` or ``"so3"`` (pose task).
    ``singular_tol``: the least normalised determinant of the task Jacobian accepted
    (:func:`~gforce.control.dynamics.jacobian_measure`).
    """

    def __init__(self, chain: Chain, trajectory: Trajectory | Path, gains: Gains, *,
                 task: str = "pose", orientation: str | Parametrisation = "rpy",
                 gravity: Any = GRAVITY, planar: bool | None = None,
                 singular_tol: float = 1e-6) -> None:
        pl = chain.is_planar if planar is None else bool(planar)
        if pl and not chain.is_planar:
            raise ValidationError("planar", "the chain is not planar")
        if task not in ("pose", "position"):
            raise ValidationError("task", f"must be 'pose' or 'position', got {task!r}",
                                  value=task)
        d = (3 if pl else 6) if task == "pose" else (2 if pl else 3)
        super().__init__(chain, gains, gravity, d)
        if chain.n != d:
            raise ValidationError("chain", f"the {task} task needs {d} joints (a square "
                                  f"Jacobian), the chain has {chain.n}", value=chain.n)
        if task == "pose":
            if not isinstance(trajectory, Trajectory) or trajectory.planar != pl:
                raise ValidationError("trajectory", f"the pose task needs a "
                                      f"{'planar' if pl else 'spatial'} Trajectory",
                                      value=trajectory)
            self.param = parametrisation(orientation, pl)
        elif not isinstance(trajectory, Path) or trajectory.k != d:
            raise ValidationError("trajectory", f"the position task needs a Path of dimension "
                                  f"{d}", value=trajectory)
        self.trajectory, self.task, self.planar, self.d = trajectory, task, pl, d
        self.singular_tol = float(singular_tol)
        self._rows = [0, 1, 5] if pl else slice(0, 6)

    def _check(self, J: np.ndarray, t: float) -> None:
        ratio = float(jacobian_measure(J))
        if not ratio >= self.singular_tol:
            raise SingularHandJacobian(f"t = {t:.6g} s: the chain's task Jacobian is singular "
                                       f"(normalised determinant {ratio:.3g} < "
                                       f"{self.singular_tol:g}); eq. 5.11 needs it invertible",
                                       t=float(t), measure=ratio)

    def __call__(self, t: float, state: Any) -> np.ndarray:
        """Joint torques (n,) N m at ``t`` (s) for ``state.q``, ``state.dq`` (n,)."""
        t0 = time.perf_counter()
        ch = self.chain
        n = ch.n
        q, dq = state_vector(state.q, "q", n), state_vector(state.dq, "dq", n)
        Kp, Kv = self.gains.Kp, self.gains.Kv
        if self.task == "pose":
            J = ch.jacobian(q, "body")[self._rows]
            bias = (ch.jacobian_dot(q, dq, "body") @ dq)[self._rows]
            self._check(J, t)
            g = ch.fk(q)
            V = J @ dq
            ref = self.trajectory.at(t)
            acc, e, ev = self.param.reference(g, V, ref[0], ref[1], ref[2], Kp, Kv, t)
        else:
            Js = ch.jacobian(q, "space")
            p = ch.fk(q)[:3, 3]
            Jp = Js[:3] - lie._hat(p) @ Js[3:]
            V = Js @ dq
            pdot = Jp @ dq
            A = ch.jacobian_dot(q, dq, "space") @ dq
            bias = A[:3] + np.cross(A[3:], p) + np.cross(V[3:], pdot)
            rows = slice(0, self.d)
            J, bias = Jp[rows], bias[rows]
            self._check(J, t)
            pd, dpd, ddpd = self.trajectory.evaluate(t)
            e, ev = p[rows] - pd, pdot[rows] - dpd
            acc = ddpd - Kv @ ev - Kp @ e
        qdd = np.linalg.solve(J, acc - bias)
        tau = ch.mass_matrix(q) @ qdd + ch.bias_forces(q, dq, self.gravity)
        self._last = ControlTick(t, tau, None, None, e, ev, None, time.perf_counter() - t0)
        return tau
