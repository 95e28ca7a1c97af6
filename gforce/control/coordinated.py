"""Coordinated manipulation: Theorems 5.1 and 5.2 (fixed contacts) and 5.3 (rolling
contacts), with per-tick allocation.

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

* ``law="thm5.3"`` (eq. 5.45; rolling contacts, non-redundant fingers): the
  same with the rolling terms of :class:`gforce.control.rolling.RollingDynamics`
  -- ``G``, ``J_h`` at the measured contact coordinates
  (``state.contact_coords``), ``q''_ref = J_h^-1 (G^T V'_ref + G_dot^T V -
  J_h_dot q')`` (eq. 5.47) -- and the force loop of §5.3.2 below.  Fixed
  contacts of the same hand are allowed (their ``G_dot`` is zero).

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
  clipped to the limits; the tick is marked ``saturated``).  A solver that
  fails without an infeasibility verdict raises
  :class:`~gforce.control.errors.AllocationFailed` with the time and the
  solver's status, under either policy.
  With torque limits the tick screens them (``torque_screening=True``): a
  second allocator, on the same problem without the ``2 m`` torque rows,
  solves first; when ``|tau0 + J_h^T x| <= torque_limit`` holds at its
  optimum, that ``x`` is also the optimum of the problem with the rows (a
  convex program's optimum stays optimal when constraints it satisfies are
  added; ``track`` is strictly convex, so it is *the* optimum) and the tick
  keeps it -- ``ControlTick.solution`` is then that allocation's
  :class:`~gforce.forces.ForceSolution`, whose ``problem`` has no torque rows;
  otherwise the full problem is solved (two solves on a tick where a limit
  binds or the relaxed problem is infeasible).  Torque rows are the costly part
  of an exact-cone solve, and limits are inactive on most ticks.

The desired internal force ``x_o^d`` (``squeeze``: a scalar in N along every
inward normal, an (n,) vector, or a callable ``t -> (n,)``) is projected onto
``eta(G)`` (the thesis requires ``x_o^d`` in ``eta(G)``).  With measured
contact forces in the state (``state.contact_forces``) the internal-force
loop of Theorem 5.1 runs: ``e_f = P_eta(x_measured - x_target)`` (n,) -- for
the analytic law exactly ``x_o - x_o^d`` -- and ``x = x_target - K_I int
e_f``, ``K_I`` (``gains.KI``) leaving ``eta(G)`` invariant (checked); without
measurements the squeeze is fed forward and ``e_f`` is None.

Theorem 5.3's force loop (``delta``, 1/s).  ``eta(G)`` moves with the contacts,
so the integral loop cannot be used; eq. 5.45 asks instead for ``x_o^d -
e_f'/delta - G^+ G_dot e_f / delta``, which (with eq. 5.49) makes the error
obey eq. 5.51, ``e_f' = -(delta I + G^+ G_dot) e_f``: the ``G^+ G_dot`` term keeps
``e_f`` in the moving ``eta(G)`` (``d/dt (G e_f) = -delta G e_f``), and by
Lemma 5.1 ``|e_f|`` decays at least at ``delta - max ||G^+ G_dot||``.  The law
contains the error's own rate, so in a sampled loop it is realised through
eq. 5.51 itself: the contact forces a state carries are those the previous
tick's torques produced, ``e_f`` of that tick is read off them
(``P_eta (x_measured - x_target)`` in that tick's frames), carried over the
period ``h`` by eq. 5.51 (``e^{-delta h} (I - h A + h^2 A^2 / 2)``, ``A = G^+
G_dot`` frozen over the period) and put into eq. 5.45 with ``e_f'`` from
eq. 5.51 -- so the law asks for ``x_target + e_f(t)`` and the error follows
eq. 5.51 tick by tick.  The squeeze is projected onto ``eta(G(t))`` every tick.

The tick.  ``J_h`` and ``M`` are block diagonal (finger ``i``'s joints move
only contact ``i``), so both laws are solved per finger block: Theorem 5.1's
``J_h^-1`` and Theorem 5.2's ``J_h^+ = J_h^T (J_h J_h^T)^-1`` (and eq. 5.39's
``M^-1``) from each finger's own small factorisation.  By default one call of
the compiled kernel (:class:`gforce.control.kernel.LawKernel`, built once with
the controller) evaluates the dynamics, the position loop of the built-in
parametrisations and that per-block law into preallocated buffers; Python
evaluates the trajectory into the kernel's input (``Trajectory.at_into``),
calls the allocator and forms ``tau = tau0 + J_h^T x``.  The NumPy law on the
whole matrices stays as :meth:`CoordinatedController.reference_tick` (also the
path of ``compiled=False``, of a custom parametrisation, of inputs that are not
float arrays, and of every tick the kernel refuses -- a singular block, the
roll-pitch-yaw singularity, a non-finite state -- so those raise the same
errors); tests hold the two equal to round-off.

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
>>> bool(np.allclose(ctl.reference_tick(0.0, s), tau, rtol=1e-12, atol=1e-12))
True
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.linalg.lapack import dgesv as _dgesv

from .._validate import as_array, as_real
from ..errors import (
    InfeasibleWrench,
    ShapeError,
    SingularContactGeometry,
    SolverError,
    ValidationError,
)
from ..subspaces import null_basis
from .dynamics import HandObjectDynamics
from .errors import (
    AllocationFailed,
    AllocationInfeasible,
    GraspConditionError,
    SingularHandJacobian,
)
from .gains import Gains, check_force_gain
from .orientation import Parametrisation, parametrisation
from .state import ControlTick, HandObjectState, state_pose, state_vector
from .system import HandObjectSystem
from .trajectory import Trajectory

__all__ = ["CoordinatedController", "LAWS", "ALLOCATIONS"]

_F64 = np.dtype(np.float64)

#: The coordinated laws.
LAWS = ("thm5.1", "thm5.2", "thm5.3")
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
        ``"thm5.1"`` (needs a square ``J_h``: every finger non-redundant),
        ``"thm5.2"`` (any ``J_h`` of full row rank) or ``"thm5.3"`` (rolling
        contacts, ``J_h`` square; the state must carry ``contact_coords``).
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
    delta:
        ``thm5.3`` only: the force loop's rate ``delta`` (1/s, default 10) of
        eqs. 5.45, 5.51 (the gains' ``KI`` must be None: the theorem has no
        integral loop).
    torque_screening:
        ``socp`` with ``torque_limit`` only: solve each tick first without the
        torque rows and keep that optimum when its torques are within the limits
        (then it is the optimum with them too), else solve with them (module
        docstring).
    compiled:
        Run the tick through the compiled law of :class:`~gforce.control.kernel.LawKernel`
        (``None``, the default: when the dynamics are compiled and the
        parametrisation is one of :mod:`gforce.control.orientation`'s; ``False``:
        the NumPy reference law, :meth:`reference_tick`).  Both give the same
        torques to round-off; :attr:`compiled` says which runs.
    """

    def __init__(self, system: HandObjectSystem, trajectory: Trajectory, gains: Gains, *,
                 law: str = "thm5.1", allocation: str = "analytic",
                 orientation: str | Parametrisation = "rpy",
                 squeeze: float | Any | Callable[[float], Any] = 0.0,
                 backend: str | None = None, backend_options: dict | None = None,
                 margin: float = 0.0, safety: float = 1.0, torque_limit: Any = None,
                 f_max: Any = None, on_infeasible: str = "raise",
                 null_space: tuple[float, float] | str | None = None, q_rest: Any = None,
                 singular_tol: float = 1e-6, delta: float | None = None,
                 compiled: bool | None = None, torque_screening: bool = True) -> None:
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
        self._rolling = None
        self.delta = None

        # internal forces: eta(G), the projector and the desired squeeze
        E = null_basis(dyn.G)
        self._P_eta = E @ E.T
        self._E = E
        self._squeeze_fn: Callable[[float], Any] | None = None
        self._xs = np.zeros(n)
        if callable(squeeze):
            self._squeeze_fn = squeeze
            self._xod = np.zeros(n)
        else:
            self._xs = self._raw_from(squeeze, grasp)
            self._xod = self._P_eta @ self._xs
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
        self._relaxed = None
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
            if self._limits is not None and torque_screening:
                relaxed = ForceProblem.from_grasp(grasp, "track", margin=margin, safety=safety,
                                                  f_max=f_max, range_constraint=False)
                self._relaxed = ForceAllocator(relaxed, self.allocator.backend_name,
                                               **(backend_options or {}))
        elif any(v for v in (torque_limit is not None, f_max is not None, margin != 0.0,
                             safety != 1.0, backend is not None)):
            raise ValidationError("allocation", "margin, safety, torque_limit, f_max and "
                                  "backend apply to allocation='socp' only")
        self._margin, self._safety = float(margin), float(safety)
        if law == "thm5.3":
            self._init_rolling(delta, gains)
        elif delta is not None:
            raise ValidationError("delta", "delta is Theorem 5.3's force-loop rate: it applies "
                                  "to law='thm5.3' only", value=delta)
        elif any(system.rolling):
            raise ValidationError("law", f"the system has rolling contacts "
                                  f"{[i for i, r in enumerate(system.rolling) if r]}: use "
                                  f"law='thm5.3' (Theorem 5.3)", value=law)
        self._mshape, self._dshape = (m,), (d,)
        self._traj_compiled: Trajectory | None = None
        self._law = None if compiled is False else self._compile_law()
        if compiled is True and self._law is None:
            raise ValidationError("compiled", "the compiled law needs the compiled dynamics "
                                  "kernel (a C compiler or a cached build) and one of "
                                  "gforce.control.orientation's parametrisations",
                                  value=compiled)
        self._law_terms = self.dynamics.terms
        self.reset()

    # -- construction helpers ----------------------------------------------------
    def _compile_law(self) -> Any:
        """The compiled law bound to the dynamics' kernel, or None (NumPy reference)."""
        from .kernel import PARAMETRISATION_CODES, LawKernel

        dyn = self.dynamics
        code = PARAMETRISATION_CODES.get(type(self.param).__name__)
        if (self.law not in ("thm5.1", "thm5.2") or not dyn.compiled or code is None
                or type(self.param).__module__ != "gforce.control.orientation"):
            return None
        kp, kv, qr = (0.0, 0.0, self.system.q_nominal) if self._null is None else self._null
        law = LawKernel(dyn._kernel, law=1 if self.law == "thm5.1" else 2,
                        thesis=self.law == "thm5.2" and self._null is None, param=code,
                        G=dyn.G, G_pinv=dyn.G_pinv, M_o=dyn.M_o, Kp=self.gains.Kp,
                        Kv=self.gains.Kv, kp=kp, kv=kv, q_rest=qr,
                        rpy_tol=getattr(self.param, "singular_tol", 0.0),
                        measure_tol=self.singular_tol, **self._compiled_trajectory())
        law.x_od[:] = self._xod
        return law

    def _compiled_trajectory(self) -> dict:
        """The kernel's own evaluation of the trajectory, where it has one: a
        :class:`~gforce.control.trajectory.SinusoidPath` in roll-pitch-yaw or planar
        coordinates (``thesis_circle``, ``spatial_circle``); else ``{}`` (Python's
        ``Trajectory.at_into``)."""
        from .trajectory import PlanarTrajectory, RPYTrajectory, SinusoidPath

        traj = self.trajectory
        code = {RPYTrajectory: 1, PlanarTrajectory: 2}.get(type(traj))
        if code is None or type(traj.path) is not SinusoidPath:
            return {}
        path = traj.path
        self._traj_compiled = traj
        return {"desired": code, "omega": path.omega, "phase": path.phase,
                "path_coefficients": path.coefficients}

    @property
    def compiled(self) -> bool:
        """True if the tick runs the compiled law (else the NumPy reference law)."""
        return self._law is not None

    def _check_law_shape(self, grasp: Any) -> None:
        dyn = self.dynamics
        for i in range(self.system.k):
            ni = dyn.finger_rows[i].stop - dyn.finger_rows[i].start
            mi = dyn.finger_cols[i].stop - dyn.finger_cols[i].start
            if self.law in ("thm5.1", "thm5.3") and ni != mi:
                raise GraspConditionError(
                    "law", f"Theorem {self.law[3:]} needs non-redundant fingers (J_h square), "
                    f"but finger "
                    f"{i} has {mi} joints for {ni} contact-force components; use law='thm5.2'"
                    if mi > ni else f"Theorem 5.1 needs J_h square, but finger {i} has {mi} "
                    f"joints for {ni} components (the grasp is not manipulable)",
                    condition="J_h", index=i, value=(ni, mi))
            if self.law == "thm5.2" and mi < ni:
                raise GraspConditionError(
                    "law", f"finger {i} has {mi} joints for {ni} contact-force components: "
                    f"J_h cannot be onto (the grasp is not manipulable)", condition="J_h",
                    index=i, value=(ni, mi))

    def _raw_from(self, squeeze: Any, grasp: Any) -> np.ndarray:
        """The squeeze (n,) before its projection onto ``eta(G)``."""
        n = self.n
        if np.isscalar(squeeze):
            s = as_real(squeeze, "squeeze")
            x = np.zeros(n)
            o = grasp.offsets
            for i, c in enumerate(grasp.cones):
                x[o[i] + c.normal_index] = s
            return x
        return state_vector(squeeze, "squeeze", n).copy()

    def reset(self) -> None:
        """Clear the force loop's integral, the allocator's warm start and the last tick."""
        self._integral = np.zeros(self.n)
        self._t_prev: float | None = None
        self._last: ControlTick | None = None
        self._prev_force: tuple | None = None          # thm5.3: (P_eta, x_target, G^+ G_dot, t)
        self.rolling_terms = None
        for alloc in (self.allocator, self._relaxed):
            if alloc is not None:
                alloc.reset_warm_start()

    @property
    def last(self) -> ControlTick | None:
        """The :class:`ControlTick` of the last call (None before the first)."""
        return self._last

    @property
    def internal_force_basis(self) -> np.ndarray:
        """Orthonormal basis (n, r) of ``eta(G)`` (constant for fixed contacts; for
        ``thm5.3`` at the last tick's contacts)."""
        if self.rolling_terms is not None:
            return null_basis(self.rolling_terms.G)
        return self._E.copy()

    def desired_internal_force(self, t: float) -> np.ndarray:
        """``x_o^d(t)`` (n,) N, projected onto ``eta(G)`` (``thm5.3``: ``G`` of the last tick)."""
        if self._rolling is not None:
            P = self._P_eta if self.rolling_terms is None else self.rolling_terms.P_eta
            return P @ self._raw_squeeze(t)
        if self._squeeze_fn is None:
            return self._xod.copy()
        return self._P_eta @ state_vector(self._squeeze_fn(t), "squeeze", self.n)

    # -- Theorem 5.3 -----------------------------------------------------------------
    def _init_rolling(self, delta: float | None, gains: Gains) -> None:
        from .rolling import RollingDynamics

        d = 10.0 if delta is None else delta
        if not (isinstance(d, (int, float)) and not isinstance(d, bool) and math.isfinite(d)
                and d > 0):
            raise ValidationError("delta", f"must be a finite number > 0 1/s, got {delta!r}",
                                  value=delta)
        if gains.KI is not None:
            raise ValidationError("gains", "Theorem 5.3 has no integral force loop (eta(G) "
                                  "moves with the contacts); give KI=None and set delta",
                                  value=gains.KI)
        self.delta = float(d)
        self._rolling = RollingDynamics(self.system, self.dynamics)

    def _raw_squeeze(self, t: float) -> np.ndarray:
        if self._squeeze_fn is not None:
            return state_vector(self._squeeze_fn(t), "squeeze", self.n)
        return self._xs

    def _rolling_tick(self, t: float, state: HandObjectState, q: np.ndarray, dq: np.ndarray,
                      g: np.ndarray, V: np.ndarray, t_start: float) -> np.ndarray:
        """One tick of Theorem 5.3 (eq. 5.45; module docstring)."""
        assert self._rolling is not None
        try:
            r = self._rolling.update(q, dq, g, V, state.contact_coords)
        except SingularContactGeometry as exc:
            raise SingularContactGeometry(f"t = {t:.6g} s: {exc}", index=exc.index) from None
        self.rolling_terms = r
        J, G = r.J_h, r.G
        self._check_singular(r.measure, t)
        ref = self.trajectory.at(t)
        Vdot, e_p, e_v = self.param.reference(g, V, ref[0], ref[1], ref[2], self.gains.Kp,
                                              self.gains.Kv, t)
        w = r.M_o @ Vdot
        w += r.b_o
        rhs = G.T @ Vdot
        rhs -= r.c_h                                  # G_dot^T V - J_h_dot q' (eq. 5.47)
        qdd, info = _dgesv(J, rhs)[2:]
        if info != 0:
            raise SingularHandJacobian(f"t = {t:.6g} s: J_h is singular (LU pivot {info})",
                                       t=float(t), measure=0.0)
        tau0 = r.M @ qdd
        tau0 += r.N
        xod = r.P_eta @ self._raw_squeeze(t)
        x_ref = r.G_pinv @ w
        x_ref += xod
        x_target, solution, saturated, infeasible = self._allocate(G, w, J, x_ref, tau0, t)
        A = r.G_pinv @ r.G_dot                        # G^+ G_dot (n, n), 1/s
        e_f = None
        x = x_target
        if state.contact_forces is not None:
            xm = state_vector(state.contact_forces, "contact_forces", self.n)
            delta = self.delta
            assert delta is not None
            if self._prev_force is None:              # first tick: the error as measured
                e_f = r.P_eta @ (xm - x_target)
            else:                                     # the last tick's error, carried by 5.51
                P0, xt0, A0, t0 = self._prev_force
                e_f = P0 @ (xm - xt0)
                h = float(t - t0)
                Ae = A0 @ e_f
                e_f = math.exp(-delta * h) * (e_f - h * Ae + 0.5 * h * h * (A0 @ Ae))
            edot = -(delta * e_f + A @ e_f)           # eq. 5.51
            x = x_target - (edot + A @ e_f) / delta   # eq. 5.45: x_o^d - e_f'/d - G^+G' e_f/d
            self._prev_force = (r.P_eta.copy(), x_target.copy(), A, float(t))
        tau = J.T @ x
        tau += tau0
        if saturated and self._limits is not None:
            np.clip(tau, -self._limits, self._limits, out=tau)
        self._last = ControlTick(t, tau, x, solution, e_p, e_v, e_f,
                                 time.perf_counter() - t_start, saturated, infeasible)
        return tau

    def _allocate(self, G: np.ndarray, w: np.ndarray, J: np.ndarray, x_ref: np.ndarray,
                  tau0: np.ndarray, t: float) -> tuple[np.ndarray, Any, bool, Any]:
        """``(x_target, solution, saturated, infeasible)``: the analytic ``x_ref`` or the
        allocator's solution near it (the ``on_infeasible`` policy applied)."""
        if self.allocator is None:
            return x_ref, None, False, None
        try:
            solution = None
            if self._relaxed is not None:
                solution, _ = self._screened(G, w, J, x_ref, tau0)
            if solution is None:
                solution = self.allocator.solve(G, w, J, x_ref, tau0)
            return solution.x, solution, False, None
        except InfeasibleWrench as exc:
            err = AllocationInfeasible(exc, float(t))
            if self.on_infeasible == "raise":
                raise err from None
            return self._saturated_forces(x_ref), None, True, err
        except SolverError as exc:
            raise AllocationFailed(exc, float(t)) from exc

    # -- the tick ---------------------------------------------------------------------
    def __call__(self, t: float, state: HandObjectState) -> np.ndarray:
        """Joint torques (m,) N m at time ``t`` (s) for the measured ``state``.

        Checks the state's shapes and finiteness (cheaply; ``pose`` is not checked
        to be a rigid motion), then runs the law -- compiled (:attr:`compiled`) or
        :meth:`reference_tick`; the :class:`ControlTick` is in :attr:`last`.
        Raises :class:`~gforce.control.errors.SingularHandJacobian`,
        :class:`~gforce.control.errors.OrientationSingularity` or (policy
        ``"raise"``) :class:`~gforce.control.errors.AllocationInfeasible`, each
        with ``t``.
        """
        if type(t) is not float or t - t != 0.0:      # one subtraction for a finite float
            t = as_real(t, "t")
        law = self._law
        if law is None:
            return self.reference_tick(t, state)
        t_start = time.perf_counter()
        q, dq, V, g = state.q, state.dq, state.twist, state.pose
        ms = self._mshape
        if (type(q) is not np.ndarray or q.shape != ms or q.dtype is not _F64
                or type(dq) is not np.ndarray or dq.shape != ms or dq.dtype is not _F64
                or type(V) is not np.ndarray or V.shape != self._dshape or V.dtype is not _F64
                or type(g) is not np.ndarray or g.shape != (4, 4) or g.dtype is not _F64):
            return self.reference_tick(t, state)     # converts, or names the argument
        if not float(q @ q) + float(dq @ dq) + float(V @ V) <= 1e200:
            return self.reference_tick(t, state)     # non-finite or beyond physical: it names it
        hk = law.hand
        hk._q[:] = q
        hk._dq[:] = dq
        hk._pose[:] = g
        hk._tw[:] = V
        if self.trajectory is self._traj_compiled:
            law.t[0] = t                             # the kernel evaluates the path
        else:
            self.trajectory.at_into(t, law.desired)
        if self._squeeze_fn is not None:
            law.x_od[:] = self.desired_internal_force(t)
        if self._KI is not None and self._null is None and self.law == "thm5.2":
            np.matmul(self._KI, self._integral, out=law.corr)
        if law.run() != 0:                           # not finite, singular: the reference
            return self.reference_tick(t, state)     # path raises the law's own error
        return self._finish(t, state, t_start, self._law_terms, law.w, law.x_ref, law.tau0,
                            law.e_p.copy(), law.e_v.copy(), law.tau)

    def reference_tick(self, t: float, state: HandObjectState) -> np.ndarray:
        """The tick in NumPy: the reference the compiled law is tested against.

        Same arguments, result and errors as calling the controller (it updates
        :attr:`last` and the force loop's integral likewise).
        """
        clock = time.perf_counter
        t_start = clock()
        m, d = self.m, self.d
        q = state_vector(state.q, "q", m)
        dq = state_vector(state.dq, "dq", m)
        V = state_vector(state.twist, "twist", d)
        g = state_pose(state.pose)
        if self._rolling is not None:
            return self._rolling_tick(t, state, q, dq, g, V, t_start)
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
        return self._finish(t, state, t_start, terms, w, x_ref, tau0, e_p, e_v, None)

    def _finish(self, t: float, state: HandObjectState, t_start: float, terms: Any,
                w: np.ndarray, x_ref: np.ndarray, tau0: np.ndarray, e_p: np.ndarray,
                e_v: np.ndarray, tau_ref: np.ndarray | None) -> np.ndarray:
        """Allocation, force loop and torques: ``tau = tau0 + J_h^T x``.

        ``tau_ref`` (m,): ``tau0 + J_h^T x_ref`` when the caller has it (the compiled
        law; ``x_ref``, ``tau0`` and ``tau_ref`` are then its buffers, copied here
        when kept).  A screened allocation (:meth:`_screened`) brings its own torques.
        """
        J, G = terms.J_h, terms.G
        solution = None
        saturated = False
        infeasible = None
        if self.allocator is None:
            x_target = x_ref
        else:
            tau_ref = None
            try:
                if self._relaxed is not None:
                    solution, tau_ref = self._screened(G, w, J, x_ref, tau0)
                if solution is None:
                    solution = self.allocator.solve(G, w, J, x_ref, tau0)
                x_target = solution.x
            except InfeasibleWrench as exc:
                err = AllocationInfeasible(exc, float(t))
                if self.on_infeasible == "raise":
                    raise err from None
                x_target = self._saturated_forces(x_ref)
                saturated, infeasible = True, err
            except SolverError as exc:
                raise AllocationFailed(exc, float(t)) from exc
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
        if x is x_ref and tau_ref is not None:
            x = x_ref.copy()
            tau = tau_ref.copy()
        elif solution is not None and x is solution.x and tau_ref is not None:
            tau = tau_ref                            # the screened allocation's own
        elif solution is not None and x is solution.x:
            tau = solution.tau.copy()                # tau0 + J_h^T x, of the solved tick
        else:
            tau = J.T @ x
            tau += tau0
        if saturated and self._limits is not None:
            np.clip(tau, -self._limits, self._limits, out=tau)
        self._last = ControlTick(t, tau, x, solution, e_p, e_v,
                                 e_f, time.perf_counter() - t_start, saturated, infeasible)
        return tau

    def _screened(self, G: np.ndarray, w: np.ndarray, J: np.ndarray, x_ref: np.ndarray,
                  tau0: np.ndarray) -> tuple[Any, np.ndarray | None]:
        """The allocation without torque rows and its torques ``tau0 + J_h^T x`` if they
        keep the limits, else ``(None, None)``."""
        try:
            sol = self._relaxed.solve(G, w, J, x_ref, tau0)
        except (InfeasibleWrench, SolverError):
            return None, None            # the full problem decides (and raises its own error)
        tau = sol.tau.copy()             # tau0 + J_h^T x (the fast backend's: formed in C)
        if (np.abs(tau) <= self._limits).all():
            return sol, tau
        return None, None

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
