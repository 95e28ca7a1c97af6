"""The plant: a hand holding an object with fixed contacts, as constrained
rigid-body dynamics (thesis eqs. 5.14-5.17, 5.23).

This is the simulator's model of the world, written independently of the
controller's model (``gforce.control.dynamics``) so that the simulation
verifies the control laws instead of repeating their algebra.  It is a
differential-algebraic system in the coordinates

* ``q`` (m,) finger joints, ``dq`` (m,) their rates (rad, rad/s);
* ``g`` (4, 4) the object pose ``g_po`` in the palm frame (planar: a rotation
  about z and a shift in the xy-plane), ``V`` (d,) the object's **body**
  twist ``(v, w)`` (d = 6; planar d = 3, ``(v_x, v_y, w_z)``),

with, for every finger i (eq. 5.23 per finger, eq. 5.17 with gravity):

    M_i(q_i) ddq_i + N_i(q_i, dq_i) = tau_i - A_qi^T lambda_i
    M_o dV + (w x m v, w x I w)     = F_gravity + F_ext - A_V^T lambda

and the fixed-contact constraints (eq. 3.57): the fingertip's material point
``p_f,i(q)`` stays at the object's material point ``p_o,i = g p_oc,i``.  They
are imposed at acceleration level (eq. 5.15) with Baumgarte drift
stabilisation,

    a_f,i - a_o,i = -2 omega (v_f,i - v_o,i) - omega^2 (p_f,i - p_o,i),

where ``v`` and ``a`` are the points' velocities and accelerations in the
palm frame, computed from the fingers' spatial Jacobians (``gforce.Chain``)
and the object's body twist -- not from the grasp's ``J_h`` and ``G``, which
the tests compare against.  The multiplier ``lambda_i`` (palm frame, N) is the
force finger i exerts on the object; in the contact frame (z along the
object's inward normal, docs/conventions.md) it is the contact force ``x_i =
R_pc,i^T lambda_i`` the grasp's ``G`` maps to the object wrench (eq. 5.18).

Supported contacts: point contacts with friction (spatial ``(f_t1, f_t2,
f_n)``, planar ``(f_t, f_n)``), the fixed contacts of §5.3.1.  The object's
body frame is at its centre of mass (the frame in which eq. 5.17 holds).

>>> import numpy as np
>>> from gforce.models import two_finger_planar
>>> model = two_finger_planar(mu=0.5, masses=[1.0, 1.0])
>>> q0, pose0 = model.configuration(np.pi / 4)
>>> plant = Plant(model.hand, model.obj, model.contacts, q0, pose0, gravity=(0.0, -9.81, 0.0))
>>> s = plant.state(q0, pose=pose0)
>>> acc = plant.accelerations(s, np.zeros(4))
>>> acc.ddq.shape, acc.dV.shape, acc.x.shape
((4,), (3,), (4,))
>>> bool(np.allclose(plant.grasp.G @ acc.x, acc.contact_wrench))   # eq. 5.18
True
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import as_vector
from ..cones import ContactModel
from ..errors import BackendError, ValidationError
from ..grasp import Contact, Grasp, Hand, Object
from .errors import SimulationDiverged, SingularConstraints
from .kernel import STATUS, PlantKernel

__all__ = [
    "Plant",
    "PlantState",
    "Accelerations",
    "point_velocity",
    "point_acceleration",
    "object_point_velocity",
    "object_point_acceleration",
    "object_bias_wrench",
    "raise_status",
    "solve_constrained",
]

_SUPPORTED = (ContactModel.POINT_WITH_FRICTION, ContactModel.PLANAR_POINT_WITH_FRICTION)
_SINGULAR = ("the contact constraints are dependent at this configuration (a finger is at a "
             "kinematic singularity or two contacts coincide)")


# --------------------------------------------------------------------------- #
# Small pure functions (the kinematics of one contact point)                   #
# --------------------------------------------------------------------------- #


def _cross(w: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``w x p``: spatial ``w`` (3,), ``p`` (3,); planar scalar ``w`` (1,) and ``p`` (2,)."""
    if p.shape[0] == 2:
        return w[0] * np.array([-p[1], p[0]])
    return np.array([w[1] * p[2] - w[2] * p[1], w[2] * p[0] - w[0] * p[2],
                     w[0] * p[1] - w[1] * p[0]])


def _cross_matrix(p: np.ndarray) -> np.ndarray:
    """``C`` with ``C w = w x p``: (3, 3) ``-hat(p)``; planar (2, 1) ``(-p_y, p_x)``."""
    if p.shape[0] == 2:
        return np.array([[-p[1]], [p[0]]])
    return np.array([[0.0, p[2], -p[1]], [-p[2], 0.0, p[0]], [p[1], -p[0], 0.0]])


def point_velocity(J_s: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Point Jacobian (dim, m) of a finger's material point at ``p`` (palm frame, m).

    ``J_s`` is the finger's spatial Jacobian in the palm frame, rows ``(v, w)``
    (6, m), or planar rows ``(v_x, v_y, w_z)`` (3, m).  The point moves with
    ``v_p = v_s + w_s x p`` (eq. 2.9 read in the palm frame), so the result is
    ``J_s[v] + (w x p)``-columns: m/s per unit joint rate.
    """
    k = p.shape[0]
    return J_s[:k] + _cross_matrix(p) @ J_s[k:]


def point_acceleration(dJ_s_dq: np.ndarray, Vs: np.ndarray, p: np.ndarray,
                       v_p: np.ndarray) -> np.ndarray:
    """Velocity-product part (dim,) of a finger point's acceleration, m/s^2.

    ``a_p = J_p ddq + c`` with ``c = dv_s + dw_s x p + w_s x v_p`` where
    ``(dv_s, dw_s) = dJ_s dq`` (``dJ_s_dq`` (6,) / planar (3,)), ``Vs = J_s dq``
    the finger's spatial twist and ``v_p`` (dim,) the point's velocity.
    """
    k = p.shape[0]
    return dJ_s_dq[:k] + _cross(dJ_s_dq[k:], p) + _cross(Vs[k:], v_p)


def object_point_velocity(R: np.ndarray, V: np.ndarray, p_o: np.ndarray) -> np.ndarray:
    """Palm-frame velocity (dim,) m/s of the object's point ``p_o`` (body frame, m):
    ``R (v + w x p_o)`` for the body twist ``V = (v, w)`` (eq. 2.9)."""
    k = p_o.shape[0]
    return R @ (V[:k] + _cross(V[k:], p_o))


def object_point_acceleration(R: np.ndarray, V: np.ndarray, p_o: np.ndarray) -> np.ndarray:
    """Velocity-product part (dim,) m/s^2 of the object point's palm acceleration:
    ``a = R (dv + dw x p_o) + R (w x (v + w x p_o))``; this returns the second term."""
    k = p_o.shape[0]
    w = V[k:]
    return R @ _cross(w, V[:k] + _cross(w, p_o))


def object_bias_wrench(mass: float, inertia: np.ndarray, V: np.ndarray) -> np.ndarray:
    """``(w x m v, w x I w)`` (d,) of eq. (5.17), body frame, N and N m.

    Spatial ``V`` (6,) and ``inertia`` (3, 3); planar ``V = (v_x, v_y, w_z)``
    and ``inertia`` (1, 1) ``I_zz``, where the gyroscopic moment vanishes.
    """
    if V.shape[0] == 3:
        w = V[2]
        return np.array([-mass * w * V[1], mass * w * V[0], 0.0])
    v, w = V[:3], V[3:]
    return np.concatenate([mass * _cross(w, v), _cross(w, inertia @ w)])


def solve_constrained(K: np.ndarray, rhs: np.ndarray, nv: int, q: np.ndarray) -> np.ndarray:
    """``(acc (nv,), lam (nc,))`` stacked: the KKT system ``K = [[M, A^T], [A, 0]]``,
    ``K (acc, lam) = rhs`` (``M acc = h - A^T lam``, ``A acc = b``; the constraint
    forces ``lam`` N), solved by the Schur complement ``S = A M^-1 A^T`` on the
    multipliers.  Raises :class:`~gforce.sim.errors.SingularConstraints` (with
    the joints ``q``) when ``S`` is not safely positive definite (dependent
    constraints)."""
    nc = K.shape[0] - nv
    Mf, A = K[:nv, :nv], K[nv:, :nv]
    H = np.empty((nv, nc + 1))
    H[:, :nc] = A.T
    H[:, nc] = rhs[:nv]
    Y = np.linalg.solve(Mf, H)
    S = A @ Y[:, :nc]
    try:
        Ls = np.linalg.cholesky(S)
        dg = np.diag(Ls)
        ok = bool(dg.min() > 1e-7 * dg.max())
    except np.linalg.LinAlgError:
        ok = False
    if not ok:
        raise SingularConstraints(_SINGULAR, q=np.array(q, dtype=float))
    lam = np.linalg.solve(S, A @ Y[:, nc] - rhs[nv:])
    return np.concatenate([Y[:, nc] - Y[:, :nc] @ lam, lam])


# --------------------------------------------------------------------------- #
# State and results                                                            #
# --------------------------------------------------------------------------- #


@dataclass
class PlantState:
    """The plant's state: joints, their rates, the object pose and body twist.

    ``q``, ``dq`` (m,) rad, rad/s; ``g`` (4, 4) ``g_po``; ``V`` (d,) body twist
    ``(v, w)`` m/s, rad/s (planar ``(v_x, v_y, w_z)``).
    """

    q: np.ndarray
    dq: np.ndarray
    g: np.ndarray
    V: np.ndarray

    def copy(self) -> PlantState:
        """A deep copy."""
        return PlantState(self.q.copy(), self.dq.copy(), self.g.copy(), self.V.copy())

    def is_finite(self) -> bool:
        """True if every number of the state is finite."""
        return bool(np.isfinite(self.q).all() and np.isfinite(self.dq).all()
                    and np.isfinite(self.g).all() and np.isfinite(self.V).all())


@dataclass
class Accelerations:
    """What the plant's dynamics give at one state and torque.

    Attributes
    ----------
    ddq:
        (m,) joint accelerations, rad/s^2.
    dV:
        (d,) body acceleration of the object, m/s^2, rad/s^2.
    lam:
        (k, dim) the force each finger exerts on the object, palm frame, N.
    x:
        (n,) the same forces in the contact frames, stacked as ``G`` expects
        (``(f_t1, f_t2, f_n)`` / planar ``(f_t, f_n)`` per contact), N.
    contact_wrench:
        (d,) the resulting object wrench in the body frame (``G x``), N, N m.
    """

    ddq: np.ndarray
    dV: np.ndarray
    lam: np.ndarray
    x: np.ndarray
    contact_wrench: np.ndarray


# --------------------------------------------------------------------------- #
# The plant                                                                    #
# --------------------------------------------------------------------------- #


class Plant:
    """Hand + object + fixed contacts as a constrained multibody system.

    Parameters
    ----------
    hand, obj, contacts:
        The hand (fingers whose chains carry link inertias), the object (mass,
        inertia; its body frame at the centre of mass) and one point contact
        with friction per finger (:class:`gforce.grasp.Contact`).
    q0, pose0:
        A configuration (m,) where every fingertip touches its contact and the
        object pose (4, 4) (planar also ``(x, y, alpha)``; default
        ``obj.pose``).  The fingertip material points are fixed there.
    gravity:
        (3,) m/s^2 in the palm frame (planar systems: in the xy-plane).
    drift_omega:
        Baumgarte stabilisation rate ``omega`` (1/s) of the constraint error
        (critically damped: ``e'' + 2 omega e' + omega^2 e = 0``).
        ``0`` disables it.
    compiled:
        Evaluate the dynamics with the compiled kernel
        (:mod:`gforce.sim.kernel`, the same equations in C, ~100 times
        faster): ``None`` (default) when a C compiler is available, else the
        NumPy path; ``True`` requires it (raising
        :class:`~gforce.errors.CompilerUnavailable` without a compiler);
        ``False`` always uses NumPy, the chains' own methods.

    The structure (contact frames, tip points, index maps, the KKT matrix's
    buffer, the kernel's packed arrays) is built here once;
    :meth:`accelerations` only fills numbers.
    """

    def __init__(self, hand: Hand, obj: Object, contacts: Sequence[Contact], q0: Any,
                 pose0: Any = None, *, gravity: Any = (0.0, 0.0, -9.81),
                 drift_omega: float = 50.0, compiled: bool | None = None) -> None:
        if obj.inertia is None:
            raise ValidationError("obj", "the object needs an inertia for its dynamics "
                                  "(Object(..., inertia=...))")
        for i, f in enumerate(hand.fingers):
            if not f.chain.has_inertias:
                raise ValidationError("hand", "every finger chain needs link inertias for the "
                                      "dynamics (Chain.planar(..., masses=...))", index=i)
        obj0 = obj if pose0 is None else obj.with_pose(pose0)
        grasp = Grasp.from_hand(hand, obj0, contacts, q0)
        for i, cone in enumerate(grasp.cones):
            if cone.model not in _SUPPORTED:
                raise ValidationError("contacts", f"the simulator holds point contacts with "
                                      f"friction fixed; contact {i} is {cone.model.value}",
                                      index=i, value=cone.model.value)
        self.hand = hand
        self.obj = obj0
        self.contacts = tuple(contacts)
        self.grasp = grasp
        self.planar = bool(obj.planar)
        self.k = hand.k
        self.m = hand.m
        self.pdim = 2 if self.planar else 3          # rows per contact
        self.d = 3 if self.planar else 6             # twist dimension
        self.n = grasp.n
        g_vec = as_vector(gravity, "gravity", 3)
        if self.planar and abs(g_vec[2]) > 1e-12:
            raise ValidationError("gravity", "a planar system needs gravity in the xy-plane",
                                  value=g_vec.tolist())
        self.gravity = g_vec
        om = float(drift_omega)
        if not (math.isfinite(om) and om >= 0):
            raise ValidationError("drift_omega", f"must be finite and >= 0 1/s, got {om}",
                                  value=om)
        self.drift_omega = om

        # Object inertia.
        self.mass = obj.mass
        if self.planar:
            self.inertia = np.array([[float(obj.inertia)]])
            self.M_o = np.diag([obj.mass, obj.mass, float(obj.inertia)])
        else:
            self.inertia = np.asarray(obj.inertia, dtype=float).copy()
            self.M_o = np.zeros((6, 6))
            self.M_o[:3, :3] = obj.mass * np.eye(3)
            self.M_o[3:, 3:] = self.inertia

        # Contact geometry, fixed for the run (eq. 3.57).
        pd = self.pdim
        self.p_oc = np.array([p[:pd] for p in grasp.positions])       # (k, pd) body frame
        self.R_oc = grasp.rotations.copy()                            # (k, pd, pd)
        qs = hand.split(q0)
        tips = np.zeros((self.k, 3))
        g0 = obj0.pose
        for i, f in enumerate(hand.fingers):
            p_c = g0[:3, :3] @ _embed(self.p_oc[i]) + g0[:3, 3]
            g_pf = f.pose(qs[i])
            tips[i] = g_pf[:3, :3].T @ (p_c - g_pf[:3, 3])
        self.tip_points = tips                                         # (k, 3) tool frames
        self._joint = hand.joint_offsets
        self._Ad_base = [f.base_adjoint for f in hand.fingers]
        # gravity in each chain's base frame (the chains' dynamics use their own base)
        self._g_chain = [f.base[:3, :3].T @ g_vec for f in hand.fingers]
        self._sel = np.array([0, 1, 5]) if self.planar else slice(None)
        nv = self.m + self.d
        self._nv = nv
        self._nc = self.k * pd
        self._K = np.zeros((nv + self._nc, nv + self._nc))
        self._K[self.m:nv, self.m:nv] = self.M_o
        self.kernel = self._bind_kernel(compiled)

    def _bind_kernel(self, compiled: bool | None) -> Any:
        if compiled is False:
            return None
        try:
            return PlantKernel(self)
        except BackendError:
            if compiled:
                raise
            return None

    @property
    def compiled(self) -> bool:
        """True if the dynamics run in the compiled kernel (:mod:`gforce.sim.kernel`)."""
        return self.kernel is not None

    # -- construction helpers --------------------------------------------------
    @classmethod
    def from_system(cls, system: Any, state0: Any = None, **kwargs: Any) -> Plant:
        """The plant of a ``gforce.control.HandObjectSystem`` (``hand``, ``obj``,
        ``contacts``, ``gravity``) at ``state0`` (a state with ``q`` and ``pose``;
        default ``system.initial_state()``)."""
        s0 = system.initial_state() if state0 is None else state0
        return cls(system.hand, system.obj, system.contacts, s0.q, s0.pose,
                   gravity=system.gravity, **kwargs)

    def state(self, q: Any, dq: Any = None, pose: Any = None, twist: Any = None) -> PlantState:
        """A checked :class:`PlantState`; ``dq`` defaults to the joint rates that
        keep the contacts for ``twist`` (default 0), see :meth:`joint_rates`."""
        qq = as_vector(q, "q", self.m).copy()
        g = self.obj.pose.copy() if pose is None else self.obj.with_pose(pose).pose
        V = np.zeros(self.d) if twist is None else as_vector(twist, "twist", self.d).copy()
        dd = self.joint_rates(qq, g, V) if dq is None else as_vector(dq, "dq", self.m).copy()
        return PlantState(qq, dd, g, V)

    def joint_rates(self, q: np.ndarray, g: np.ndarray, V: np.ndarray) -> np.ndarray:
        """Joint rates (m,) that keep every contact for the object twist ``V``
        (eq. 5.14 solved in the least-squares sense; exact when the grasp is
        manipulable)."""
        Aq, AV = self._velocity_jacobians(q, g)
        return np.linalg.lstsq(Aq, -AV @ V, rcond=None)[0]

    # -- kinematics ---------------------------------------------------------------
    def _finger_terms(self, i: int, qi: np.ndarray, dqi: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Finger i's spatial Jacobian (palm frame), its ``dJ_s dq``, twist and tip point."""
        f = self.hand.fingers[i]
        ch = f.chain
        Ad = self._Ad_base[i]
        Js = (Ad @ ch.jacobian(qi, "space"))[self._sel]
        dJ = (Ad @ (ch.jacobian_dot(qi, dqi, "space") @ dqi))[self._sel]
        g_pf = f.base @ ch.fk(qi)
        p = (g_pf[:3, :3] @ self.tip_points[i] + g_pf[:3, 3])[:self.pdim]
        return Js, dJ, Js @ dqi, p

    def _velocity_jacobians(self, q: np.ndarray, g: np.ndarray
                            ) -> tuple[np.ndarray, np.ndarray]:
        """``A_q`` (k pd, m) and ``A_V`` (k pd, d): contact-point relative velocity
        ``v_f - v_o = A_q dq + A_V V`` (palm frame)."""
        pd = self.pdim
        Aq = np.zeros((self._nc, self.m))
        AV = np.zeros((self._nc, self.d))
        R = g[:pd, :pd]
        o = self._joint
        for i, f in enumerate(self.hand.fingers):
            qi = q[o[i]:o[i + 1]]
            Js = (self._Ad_base[i] @ f.chain.jacobian(qi, "space"))[self._sel]
            g_pf = f.base @ f.chain.fk(qi)
            p = (g_pf[:3, :3] @ self.tip_points[i] + g_pf[:3, 3])[:pd]
            r = slice(pd * i, pd * (i + 1))
            Aq[r, o[i]:o[i + 1]] = point_velocity(Js, p)
            AV[r, :pd] = -R
            AV[r, pd:] = -R @ _cross_matrix(self.p_oc[i])
        return Aq, AV

    def constraint_residual(self, s: PlantState) -> tuple[float, float]:
        """``(max_i |p_f,i - p_o,i|, max_i |v_f,i - v_o,i|)`` in m and m/s."""
        pd = self.pdim
        R = s.g[:pd, :pd]
        o = self._joint
        ep = ev = 0.0
        for i, f in enumerate(self.hand.fingers):
            qi, dqi = s.q[o[i]:o[i + 1]], s.dq[o[i]:o[i + 1]]
            Js = (self._Ad_base[i] @ f.chain.jacobian(qi, "space"))[self._sel]
            g_pf = f.base @ f.chain.fk(qi)
            p = (g_pf[:3, :3] @ self.tip_points[i] + g_pf[:3, 3])[:pd]
            po = R @ self.p_oc[i] + s.g[:pd, 3]
            vf = point_velocity(Js, p) @ dqi
            vo = object_point_velocity(R, s.V, self.p_oc[i])
            ep = max(ep, float(np.linalg.norm(p - po)))
            ev = max(ev, float(np.linalg.norm(vf - vo)))
        return ep, ev

    # -- dynamics -------------------------------------------------------------------
    def object_forces(self, R: np.ndarray, V: np.ndarray,
                      wrench: np.ndarray | None = None) -> np.ndarray:
        """The object's side of eq. 5.17 without the contact forces (d,), body frame:
        gravity (``R`` (pd, pd) the object's rotation), minus the bias wrench
        ``(w x m v, w x I w)`` at the body twist ``V``, plus ``wrench`` (N, N m)."""
        pd = self.pdim
        F = np.zeros(self.d)
        F[:pd] = self.mass * (R.T @ self.gravity[:pd])
        F -= object_bias_wrench(self.mass, self.inertia, V)
        if wrench is not None:
            F += wrench
        return F

    def accelerations(self, s: PlantState, tau: np.ndarray,
                      wrench: np.ndarray | None = None) -> Accelerations:
        """Accelerations and contact forces at state ``s`` under joint torques
        ``tau`` (m,) N m and an external object wrench ``wrench`` (d,) (body
        frame, N and N m about the centre of mass; None for none).

        Solves the KKT system of the constrained dynamics (module docstring),
        in the compiled kernel when :attr:`compiled`; raises
        :class:`~gforce.sim.errors.SingularConstraints` when the contact
        constraints are dependent (a finger at a singularity).
        """
        if self.kernel is None:
            return self._accelerations_numpy(s, tau, wrench)
        kr = self.kernel
        kr.q[:], kr.dq[:], kr.g[:], kr.V[:] = s.q, s.dq, s.g, s.V
        kr.tau[:] = tau
        if wrench is not None:              # body -> palm axes (the kernel's input)
            R = s.g[:3, :3]
            w = np.asarray(wrench, dtype=float)
            if self.planar:
                kr.wrench[0] = np.concatenate([R[:2, :2] @ w[:2], w[2:]])
            else:
                kr.wrench[0] = np.concatenate([R @ w[:3], R @ w[3:]])
        status = kr.evaluate(wrench is not None)
        if status:
            raise_status(status, s.q)
        return Accelerations(kr.ddq.copy(), kr.dV.copy(), kr.lam.reshape(self.k, self.pdim).copy(),
                             kr.x.copy(), kr.contact_wrench.copy())

    def _accelerations_numpy(self, s: PlantState, tau: np.ndarray,
                             wrench: np.ndarray | None = None) -> Accelerations:
        """:meth:`accelerations` with the chains' NumPy methods."""
        pd, m, d = self.pdim, self.m, self.d
        nv = self._nv
        K = self._K
        rhs = np.zeros(nv + self._nc)
        R = s.g[:pd, :pd]
        o = self._joint
        om = self.drift_omega
        for i, f in enumerate(self.hand.fingers):
            a, b = o[i], o[i + 1]
            qi, dqi = s.q[a:b], s.dq[a:b]
            ch = f.chain
            Js, dJ, Vs, p = self._finger_terms(i, qi, dqi)
            K[a:b, a:b] = ch.mass_matrix(qi)
            rhs[a:b] = tau[a:b] - ch.bias_forces(qi, dqi, self._g_chain[i])
            Jp = point_velocity(Js, p)
            vf = Jp @ dqi
            cf = point_acceleration(dJ, Vs, p, vf)
            po = R @ self.p_oc[i] + s.g[:pd, 3]
            vo = object_point_velocity(R, s.V, self.p_oc[i])
            co = object_point_acceleration(R, s.V, self.p_oc[i])
            r = slice(nv + pd * i, nv + pd * (i + 1))
            K[r, a:b] = Jp
            K[a:b, r] = Jp.T
            AV = np.empty((pd, d))
            AV[:, :pd] = -R
            AV[:, pd:] = -R @ _cross_matrix(self.p_oc[i])
            K[r, m:nv] = AV
            K[m:nv, r] = AV.T
            rhs[r] = -(cf - co) - 2.0 * om * (vf - vo) - om * om * (p - po)
        rhs[m:nv] = self.object_forces(R, s.V, wrench)
        sol = solve_constrained(K, rhs, nv, s.q)
        lam = sol[nv:].reshape(self.k, pd)
        x = np.concatenate([self.R_pc(s.g, i).T @ lam[i] for i in range(self.k)])
        wrench_c = np.zeros(d)
        for i in range(self.k):
            fb = R.T @ lam[i]
            wrench_c[:pd] += fb
            if self.planar:
                wrench_c[2] += self.p_oc[i][0] * fb[1] - self.p_oc[i][1] * fb[0]
            else:
                wrench_c[3:] += _cross(self.p_oc[i], fb)
        return Accelerations(sol[:m], sol[m:nv], lam, x, wrench_c)

    def R_pc(self, g: np.ndarray, i: int) -> np.ndarray:
        """Rotation (pd, pd) of contact i's frame in the palm frame at object pose ``g``."""
        return g[:self.pdim, :self.pdim] @ self.R_oc[i]

    # -- energy ---------------------------------------------------------------------
    def kinetic_energy(self, s: PlantState) -> float:
        """``0.5 dq^T M dq + 0.5 V^T M_o V`` in J."""
        o = self._joint
        T = 0.5 * float(s.V @ self.M_o @ s.V)
        for i, f in enumerate(self.hand.fingers):
            T += f.chain.kinetic_energy(s.q[o[i]:o[i + 1]], s.dq[o[i]:o[i + 1]])
        return T

    def potential_energy(self, s: PlantState) -> float:
        """Gravitational potential of the fingers and the object, J (0 at the palm origin)."""
        o = self._joint
        U = -self.mass * float(self.gravity @ s.g[:3, 3])
        for i, f in enumerate(self.hand.fingers):
            qi = s.q[o[i]:o[i + 1]]
            # chain potential is relative to its base origin; add the base offset term
            U += f.chain.potential_energy(qi, self._g_chain[i])
            U -= float(self._link_mass(i) * (self.gravity @ f.base[:3, 3]))
        return U

    def _link_mass(self, i: int) -> float:
        G = self.hand.fingers[i].chain.link_inertias
        return float(np.sum(G[:, 0, 0])) if G is not None else 0.0

    def energy(self, s: PlantState) -> float:
        """Total mechanical energy (kinetic + gravitational), J."""
        return self.kinetic_energy(s) + self.potential_energy(s)

    def power(self, s: PlantState, tau: np.ndarray, wrench: np.ndarray | None = None) -> float:
        """Power (W) the joint torques and the external wrench put in: ``tau . dq + F . V``."""
        P = float(tau @ s.dq)
        if wrench is not None:
            P += float(wrench @ s.V)
        return P


def raise_status(status: int, q: np.ndarray, t: float | None = None) -> None:
    """Raise the error a non-zero kernel status (:data:`gforce.sim.kernel.STATUS`) stands
    for: :class:`SingularConstraints` (1) or :class:`SimulationDiverged` (others)."""
    if status == 1:
        raise SingularConstraints(_SINGULAR, t=t, q=np.array(q, dtype=float))
    if status == 2:
        raise SimulationDiverged("the state or its accelerations are no longer finite", t=t)
    if status == 3:
        raise SimulationDiverged("a finger's mass matrix is not positive definite: the state "
                                 "is no longer finite or has left any physical range", t=t)
    raise SimulationDiverged(f"the plant kernel failed: {STATUS.get(status, status)}", t=t)


def _embed(p: np.ndarray) -> np.ndarray:
    """A planar point (2,) as (3,) with z = 0 (spatial points unchanged)."""
    return np.array([p[0], p[1], 0.0]) if p.shape[0] == 2 else p

