"""Coordinated manipulation with fixed contacts: Theorems 5.1 and 5.2, with per-tick allocation.

The hand (eq. 5.23), the object (eq. 5.17 with gravity) and the contact
constraint (eqs. 5.14-5.15) are those of :mod:`gforce.control.dynamics`.  Both
theorems' laws have the form

    ``tau = N + M q''_ref + J_h^T x``                                    (*)

with ``q''_ref`` any joint acceleration consistent with the wanted object
acceleration, ``J_h q''_ref + c_h = G^T V'_ref``, and ``x`` any contact force
with ``G x = w = M_o V'_ref + C_o + N_o``: substituting (*) into the
dynamics leaves ``(M_o + G A^-1 G^T)(V' - V'_ref) = 0`` with ``A = J_h M^-1
J_h^T`` positive definite, so ``V' = V'_ref``, ``q'' = q''_ref`` and the
contact forces are exactly ``x`` (for an exact model).  ``V'_ref`` comes from
the position loop in the chosen orientation parametrisation
(:mod:`gforce.control.orientation`) and makes ``e_p'' + K_v e_p' + K_p e_p = 0``.

* ``law="thm5.1"`` (eq. 5.26; non-redundant fingers, ``J_h`` square):
  ``q''_ref = J_h^-1 (G^T V'_ref - c_h)``.  With ``x = G^+ w + x_o^d - K_I int
  e_f``, (*) **is** eq. 5.26 term by term (``M_h`` of eq. 5.27 collects the
  ``V'_ref`` terms).
* ``law="thm5.2"`` (eq. 5.39; redundant fingers, ``J_h`` onto):
  ``q''_ref = J_h^+ (G^T V'_ref - c_h) + (I - J_h^+ J_h) z``: any internal
  motion ``z`` (eq. 5.16's ``theta''_o`` in ``eta(J_h)``) leaves the object
  and the contact forces alone.  ``null_space="thesis"`` takes the one
  eq. 5.39 implies, ``z = -M^-1 J_h^T (G^+ M_o V'_ref + x_o)``, which makes
  (*) equal to eq. 5.39 term by term (read with ``M_hat_h`` of eq. 5.40 in
  both places; the printed ``M_h`` in the ``U_hat'`` term needs ``J_h^-1``,
  which a redundant hand has not).  That choice accelerates the internal
  motions with the contact forces (for light fingers: thousands of rad/s^2
  while holding still) and the theorem does not bound them; the default
  ``null_space=(K_np, K_nv)`` = (25 1/s^2, 10 1/s) instead steers them to a
  posture, ``z = -K_nv q' - K_np (q - q_rest)`` (``q_rest`` default the
  system's ``q_nominal``), which moves the fingers' internal motions
  (eq. 3.64) without touching the object.

Contact forces, from the same dynamics terms:

* ``allocation="analytic"``: the thesis' ``x = G^+ w + x_o^d`` (eq. 5.19);
* ``allocation="socp"``: a :class:`gforce.forces.ForceAllocator` built once
  at construction chooses, every tick, the ``x`` nearest ``G^+ w + x_o^d``
  (objective ``"track"``) inside the friction cones with margin ``margin``
  (N) and safety factor ``safety``, within ``|tau| <= torque_limit`` (N m;
  the torque is ``tau0 + J_h^T x`` with ``tau0 = N + M q''_ref``) and
  ``f_n <= f_max`` -- any backend.  When it is infeasible the policy
  ``on_infeasible`` decides: ``"raise"``
  (:class:`~gforce.control.errors.AllocationInfeasible`, with the time and the
  allocator's verified certificate) or ``"saturate"`` (each contact's
  ``G^+ w + x_o^d`` projected onto its margin-shifted cone, the torques
  clipped to the limits; the tick is marked ``saturated``).

The desired internal force ``x_o^d`` (``squeeze``: a scalar in N along every
inward normal, an (n,) vector, or a callable ``t -> (n,)``) is projected onto
``eta(G)`` (the thesis requires ``x_o^d`` in ``eta(G)``).  With measured
contact forces in the state (``state.contact_forces``) the internal-force
loop of Theorem 5.1 runs: ``e_f = P_eta(x_measured - x_target)`` (n,) -- for
the analytic law exactly ``x_o - x_o^d`` -- and ``x = x_target - K_I int
e_f``, ``K_I`` (``gains.KI``) leaving ``eta(G)`` invariant (checked); without
measurements the squeeze is fed forward and ``e_f`` is None.

>>> import numpy as np
>>> from gforce.control import HandObjectSystem, Gains, hold
>>> sys = HandObjectSystem.two_finger_planar()
>>> s = sys.initial_state()
>>> ctl = CoordinatedController(sys, hold(s.pose, planar=True),
...                             Gains.from_damping(4.0, 1.0, d=3), squeeze=10.0)
>>> tau = ctl(0.0, s)
>>> tick = ctl.last
>>> tau.shape, np.round(tick.x, 6).tolist()          # holds the 1 kg block: 4.905 N each side
((4,), [4.905, 10.0, -4.905, 10.0])
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.linalg.lapack import dgesv as _dgesv

from .._validate import as_array, as_real
from ..errors import InfeasibleWrench, ShapeError, ValidationError
from ..subspaces import null_basis
from .dynamics import HandObjectDynamics
from .errors import AllocationInfeasible, GraspConditionError, SingularHandJacobian
from .gains import Gains, check_force_gain
from .orientation import Parametrisation, parametrisation
from .state import ControlTick, HandObjectState, state_pose, state_vector
from .system import HandObjectSystem
from .trajectory import Trajectory

__all__ = ["CoordinatedController", "LAWS", "ALLOCATIONS"]

#: The coordinated laws.
LAWS = ("thm5.1", "thm5.2")
#: The contact-force choices.
ALLOCATIONS = ("analytic", "socp")


class CoordinatedController:
    """Theorem 5.1 / 5.2 for a :class:`HandObjectSystem` tracking a :class:`Trajectory`.

    Parameters
    ----------
    system:
        The hand, object, fixed contacts and gravity.
    trajectory:
        The object's desired motion (planar or spatial, matching the system).
    gains:
        :class:`~gforce.control.gains.Gains` of dimension d (``gains.KI``: the
        force loop's ``K_I``, or None).
    law:
        ``"thm5.1"`` (needs a square ``J_h``: every finger non-redundant) or
        ``"thm5.2"`` (any ``J_h`` of full row rank).
    allocation:
        ``"analytic"`` or ``"socp"`` (module docstring).
    orientation:
        ``"rpy"`` (thesis) or ``"so3"`` (planar systems: either), or a
        :class:`~gforce.control.orientation.Parametrisation`.
    squeeze:
        The desired internal force ``x_o^d``: scalar N along the normals,
        (n,), or a callable ``t -> (n,)``; projected onto ``eta(G)``.
    backend, backend_options:
        The allocator's backend (default :data:`gforce.forces.DEFAULT_BACKEND`)
        and its options (``socp`` only).
    margin, safety, torque_limit, f_max:
        Allocation constraints (``socp`` only): cone margin (N), friction safety
        factor in (0, 1], ``|tau_j| <= torque_limit`` (scalar or (m,), N m),
        normal-force bound (N).
    on_infeasible:
        ``"raise"`` or ``"saturate"``.
    null_space:
        ``thm5.2`` only: the internal motion, ``(K_np, K_nv)`` (1/s^2, 1/s) of a
        posture term towards ``q_rest`` (default the system's ``q_nominal``;
        default gains (25, 10)) or ``"thesis"`` (eq. 5.39's own, unbounded).
    singular_tol:
        The least :func:`~gforce.control.dynamics.jacobian_measure` of a
        finger's block of ``J_h`` accepted; below it the tick raises
        :class:`~gforce.control.errors.SingularHandJacobian`.
    """

    def __init__(self, system: HandObjectSystem, trajectory: Trajectory, gains: Gains, *,
                 law: str = "thm5.1", allocation: str = "analytic",
                 orientation: str | Parametrisation = "rpy",
                 squeeze: float | Any | Callable[[float], Any] = 0.0,
                 backend: str | None = None, backend_options: dict | None = None,
                 margin: float = 0.0, safety: float = 1.0, torque_limit: Any = None,
                 f_max: Any = None, on_infeasible: str = "raise",
                 null_space: tuple[float, float] | str | None = None, q_rest: Any = None,
                 singular_tol: float = 1e-6) -> None:
        if not isinstance(system, HandObjectSystem):
            raise ValidationError("system", f"expected a HandObjectSystem, got "
                                  f"{type(system).__name__}", value=system)
        if not isinstance(trajectory, Trajectory):
            raise ValidationError("trajectory", f"expected a gforce.control Trajectory, got "
                                  f"{type(trajectory).__name__}", value=trajectory)
        if trajectory.planar != system.planar:
            raise ValidationError("trajectory", f"a {'planar' if trajectory.planar else 'spatial'}"
                                  f" trajectory for a {'planar' if system.planar else 'spatial'} "
                                  f"system")
        if not isinstance(gains, Gains):
            raise ValidationError("gains", f"expected a gforce.control Gains, got "
                                  f"{type(gains).__name__}", value=gains)
        if gains.d != system.d:
            raise ShapeError("gains", f"gains of dimension {gains.d} for a system with "
                             f"d = {system.d}", value=gains.d)
        if law not in LAWS:
            raise ValidationError("law", f"unknown law {law!r}; known: {', '.join(LAWS)}",
                                  value=law)
        if allocation not in ALLOCATIONS:
            raise ValidationError("allocation", f"unknown allocation {allocation!r}; known: "
                                  f"{', '.join(ALLOCATIONS)}", value=allocation)
        if on_infeasible not in ("raise", "saturate"):
            raise ValidationError("on_infeasible", f"must be 'raise' or 'saturate', got "
                                  f"{on_infeasible!r}", value=on_infeasible)
        self.system, self.trajectory, self.gains = system, trajectory, gains
        self.law, self.allocation, self.on_infeasible = law, allocation, on_infeasible
        self.param = parametrisation(orientation, system.planar)
        self.dynamics = dyn = HandObjectDynamics(system)
        m, n, d = system.m, dyn.n, system.d
        self.m, self.n, self.d = m, n, d
        grasp = system.grasp()
        if not grasp.is_stable():
            raise GraspConditionError("system", "the grasp is not stable: G is not onto "
                                      "(Assumption 5.2)", t=None, condition="stable")
        self._check_law_shape(grasp)
        self.singular_tol = as_real(singular_tol, "singular_tol", lo=0.0)

        # internal forces: eta(G), the projector and the desired squeeze
        E = null_basis(dyn.G)
        self._P_eta = E @ E.T
        self._E = E
        self._squeeze_fn: Callable[[float], Any] | None = None
        if callable(squeeze):
            self._squeeze_fn = squeeze
            self._xod = np.zeros(n)
        else:
            self._xod = self._project_squeeze(squeeze, grasp)
        self._KI = None if gains.KI is None else check_force_gain(gains.KI, E)

        # thm5.2's posture term
        self._null: tuple[float, float, np.ndarray] | None = None     # None: "thesis"
        if (null_space is not None or q_rest is not None) and law != "thm5.2":
            raise ValidationError("null_space", "the internal motion applies to law='thm5.2' "
                                  "(redundant fingers) only")
        if null_space != "thesis" and law == "thm5.2":
            try:
                kp, kv = (float(v) for v in ((25.0, 10.0) if null_space is None
                                             else null_space))
            except (TypeError, ValueError):
                raise ValidationError("null_space", f"expected (K_np, K_nv) or 'thesis', got "
                                      f"{null_space!r}", value=null_space) from None
            if not (math.isfinite(kp) and math.isfinite(kv) and kp >= 0 and kv >= 0):
                raise ValidationError("null_space", f"gains must be finite and >= 0, got "
                                      f"{null_space!r}", value=null_space)
            qr = system.q_nominal if q_rest is None else state_vector(q_rest, "q_rest", m)
            self._null = (kp, kv, np.array(qr, dtype=float))


        # the allocator: built once
        self.allocator = None
        self._limits = None
        if torque_limit is not None:
            tl = as_array(torque_limit, "torque_limit")
            tl = np.full(m, float(tl)) if tl.ndim == 0 else state_vector(tl, "torque_limit", m)
            if np.any(tl <= 0):
                i = int(np.argmin(tl))
                raise ValidationError("torque_limit", f"must be > 0 N m, got {tl[i]}", index=i,
                                      value=float(tl[i]))
            self._limits = tl
        if allocation == "socp":
            from ..forces import DEFAULT_BACKEND, ForceAllocator, ForceProblem

            problem = ForceProblem.from_grasp(
                grasp, "track", margin=margin, safety=safety, f_max=f_max,
                tau_min=None if self._limits is None else -self._limits,
                tau_max=self._limits, range_constraint=False)
            self.allocator = ForceAllocator(problem, backend or DEFAULT_BACKEND,
                                            **(backend_options or {}))
        elif any(v for v in (torque_limit is not None, f_max is not None, margin != 0.0,
                             safety != 1.0, backend is not None)):
            raise ValidationError("allocation", "margin, safety, torque_limit, f_max and "
                                  "backend apply to allocation='socp' only")
        self._margin, self._safety = float(margin), float(safety)
        self.reset()

    # -- construction helpers ----------------------------------------------------
    def _check_law_shape(self, grasp: Any) -> None:
        dyn = self.dynamics
        for i in range(self.system.k):
            ni = dyn.finger_rows[i].stop - dyn.finger_rows[i].start
            mi = dyn.finger_cols[i].stop - dyn.finger_cols[i].start
            if self.law == "thm5.1" and ni != mi:
                raise GraspConditionError(
                    "law", f"Theorem 5.1 needs non-redundant fingers (J_h square), but finger "
                    f"{i} has {mi} joints for {ni} contact-force components; use law='thm5.2'"
                    if mi > ni else f"Theorem 5.1 needs J_h square, but finger {i} has {mi} "
                    f"joints for {ni} components (the grasp is not manipulable)",
                    condition="J_h", index=i, value=(ni, mi))
            if self.law == "thm5.2" and mi < ni:
                raise GraspConditionError(
                    "law", f"finger {i} has {mi} joints for {ni} contact-force components: "
                    f"J_h cannot be onto (the grasp is not manipulable)", condition="J_h",
                    index=i, value=(ni, mi))

    def _project_squeeze(self, squeeze: Any, grasp: Any) -> np.ndarray:
        n = self.n
        if np.isscalar(squeeze):
            s = as_real(squeeze, "squeeze")
            x = np.zeros(n)
            o = grasp.offsets
            for i, c in enumerate(grasp.cones):
                x[o[i] + c.normal_index] = s
        else:
            x = state_vector(squeeze, "squeeze", n).copy()
        return self._P_eta @ x

    def reset(self) -> None:
        """Clear the force loop's integral, the allocator's warm start and the last tick."""
        self._integral = np.zeros(self.n)
        self._t_prev: float | None = None
        self._last: ControlTick | None = None
        if self.allocator is not None:
            self.allocator._warm = False

    @property
    def last(self) -> ControlTick | None:
        """The :class:`ControlTick` of the last call (None before the first)."""
        return self._last

    @property
    def internal_force_basis(self) -> np.ndarray:
        """Orthonormal basis (n, r) of ``eta(G)`` (constant for fixed contacts)."""
        return self._E.copy()

    def desired_internal_force(self, t: float) -> np.ndarray:
        """``x_o^d(t)`` (n,) N, projected onto ``eta(G)``."""
        if self._squeeze_fn is None:
            return self._xod.copy()
        return self._P_eta @ state_vector(self._squeeze_fn(t), "squeeze", self.n)

    # -- the tick ---------------------------------------------------------------------
    def __call__(self, t: float, state: HandObjectState) -> np.ndarray:
        """Joint torques (m,) N m at time ``t`` (s) for the measured ``state``.

        Checks the state's shapes and finiteness (cheaply; ``pose`` is not checked
        to be a rigid motion), then runs the law; the :class:`ControlTick` is in
        :attr:`last`.  Raises :class:`~gforce.control.errors.SingularHandJacobian`,
        :class:`~gforce.control.errors.OrientationSingularity` or (policy
        ``"raise"``) :class:`~gforce.control.errors.AllocationInfeasible`, each
        with ``t``.
        """
        clock = time.perf_counter
        t_start = clock()
        m, d = self.m, self.d
        q = state_vector(state.q, "q", m)
        dq = state_vector(state.dq, "dq", m)
        V = state_vector(state.twist, "twist", d)
        g = state_pose(state.pose)
        dyn = self.dynamics
        terms = dyn.update(q, dq, g, V)              # kinematics, dynamics, grasp update
        J, G = terms.J_h, terms.G
        self._check_singular(terms.measure, t)
        ref = self.trajectory.at(t)
        Kp, Kv = self.gains.Kp, self.gains.Kv
        Vdot, e_p, e_v = self.param.reference(g, V, ref[0], ref[1], ref[2], Kp, Kv, t)
        w = terms.M_o @ Vdot
        w += terms.b_o
        rhs = G.T @ Vdot
        rhs -= terms.c_h
        xod = self._xod if self._squeeze_fn is None else self.desired_internal_force(t)
        x_ref = dyn.G_pinv @ w
        x_ref += xod
        if self.law == "thm5.1":
            qdd, info = _dgesv(J, rhs)[2:]
            if info != 0:                            # exactly singular (the measure passed)
                raise SingularHandJacobian(f"t = {t:.6g} s: J_h is singular (LU pivot {info})",
                                           t=float(t), measure=0.0)
        else:
            y = x_ref - dyn.G_pinv @ terms.b_o       # G^+ M_o V'_ref + x_o (eq. 5.39)
            if self._KI is not None and self._null is None:
                y -= self._KI @ self._integral
            qdd = self._redundant_acceleration(terms, J, rhs, y, q, dq)
        tau0 = terms.M @ qdd
        tau0 += terms.N
        solution = None
        saturated = False
        infeasible = None
        if self.allocator is None:
            x_target = x_ref
        else:
            try:
                solution = self.allocator.solve(G, w, J, x_ref, tau0)
                x_target = solution.x
            except InfeasibleWrench as exc:
                err = AllocationInfeasible(exc, float(t))
                if self.on_infeasible == "raise":
                    raise err from None
                x_target = self._saturated_forces(x_ref)
                saturated, infeasible = True, err
        e_f = None
        x = x_target
        if state.contact_forces is not None and self._KI is not None:
            xm = state_vector(state.contact_forces, "contact_forces", self.n)
            e_f = self._P_eta @ (xm - x_target)
            if self._t_prev is not None:
                self._integral += e_f * (t - self._t_prev)
            x = x_target - self._KI @ self._integral
        elif state.contact_forces is not None:
            xm = state_vector(state.contact_forces, "contact_forces", self.n)
            e_f = self._P_eta @ (xm - x_target)
        self._t_prev = t
        tau = J.T @ x
        tau += tau0
        if saturated and self._limits is not None:
            np.clip(tau, -self._limits, self._limits, out=tau)
        self._last = ControlTick(t, tau, x, solution, e_p, e_v,
                                 e_f, clock() - t_start, saturated, infeasible)
        return tau

    def _redundant_acceleration(self, terms: Any, J: np.ndarray, rhs: np.ndarray,
                                y: np.ndarray, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``J^+ rhs + (I - J^+ J) z``: the posture term, or eq. 5.39's ``z = -M^-1 J^T y``."""
        JJt = J @ J.T
        qdd = J.T @ np.linalg.solve(JJt, rhs)
        if self._null is None:
            z = -np.linalg.solve(terms.M, J.T @ y)
        else:
            kp, kv, qr = self._null
            z = -kv * dq
            z -= kp * (q - qr)
        z -= J.T @ np.linalg.solve(JJt, J @ z)
        qdd += z
        return qdd

    def _check_singular(self, measure: np.ndarray, t: float) -> None:
        tol = self.singular_tol
        if measure.min() >= tol:
            return
        for i, v in enumerate(measure.tolist()):
            if not v >= tol:
                raise SingularHandJacobian(
                    f"t = {t:.6g} s: finger {i}'s block of J_h is singular (normalised "
                    f"determinant {v:.3g} < {tol:g}); the law needs J_h "
                    f"{'invertible' if self.law == 'thm5.1' else 'onto'} (Assumption 5.2)",
                    t=float(t), index=i, measure=v)

    def _saturated_forces(self, x_ref: np.ndarray) -> np.ndarray:
        """Each contact's reference projected onto its cone (safety-scaled, margin-shifted)."""
        x = x_ref.copy()
        p = self.allocator.problem
        o = p.offsets
        for i, cone in enumerate(p.cones):
            xi = x[o[i]:o[i + 1]].copy()
            xi[cone.normal_index] -= self._margin
            xi = cone.project(xi)
            xi[cone.normal_index] += self._margin
            x[o[i]:o[i + 1]] = xi
        return x
