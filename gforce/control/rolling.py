"""Rolling contacts in the hand: the per-tick terms of Theorem 5.3 and the check before a run.

With rolling fingertips (eq. 3.58) the contact frames move along the
surfaces, so ``G`` and ``J_h`` change with the contact coordinates
``eta_i = (u_f, u_o, psi)`` and the constraint ``J_h q' = G^T V`` (eq. 5.14)
differentiates to eq. 5.15 with a ``G_dot`` term.
:class:`RollingDynamics` evaluates, at a measured state (``q``, ``q'``, pose,
body twist and the contact coordinates ``state.contact_coords``):

* ``G`` (eq. 3.53) and ``J_h`` (eq. 3.48) at the moving contact frames
  (:meth:`gforce.grasp.GraspState.set_coordinates`), ``G^+`` and the
  projector onto ``eta(G)``;
* the rates of the contact coordinates by Montana's equations
  (:func:`gforce.rolling.rates.montana_rates`) for the relative twist of each
  fingertip, and from them ``G_dot`` (:func:`gforce.grasp.grip_jacobian_rate`
  with :func:`gforce.rolling.rates.contact_frame_rate`);
* ``c_h`` with ``J_h q'' + c_h = G^T V'`` on the constraint (eq. 5.15's
  ``J_h' q' - G'^T V``): per point contact, in its contact frame ``R_pc``,
  ``c_h,i = R_pc^T (a_v + a_w x c + (w_f - w_o) x c')`` with ``(a_v, a_w) =
  J_s' q'`` the finger's spatial bias acceleration, ``w_f``, ``w_o`` the
  angular velocities of finger and object and ``c' = p_f' + R_po p_oc'`` the
  velocity of the (geometric) contact point -- for a fixed contact ``p_oc' =
  0`` and this is :mod:`gforce.control.dynamics`' ``c_h``;
* ``M``, ``N`` and the object's terms from :class:`~gforce.control.dynamics.HandObjectDynamics`.

Rolling contacts are point contacts with friction (spatial or planar): the
contact points have no relative velocity (no slip, eq. 3.56's ``v = 0``) and
the fingertip turns freely about the normal (a point contact transmits no
moment about it, so ``w_z`` is whatever the hand's motion gives; ``psi``
follows it by eq. 3.10).  Planar grasps use spatial surfaces cut by the plane
of motion (a ball fingertip on a box's side).

:func:`check_rolling_trajectory` runs the kinematics of the grasp along a
desired trajectory before a simulation (Problem 3.1(b) integrated with the
contact equations) and reports the first place where Theorem 5.3's
assumptions fail: ``G`` not onto, a singular finger block of ``J_h``, a
singular relative curvature form, a contact coordinate leaving the charts
(the contact rolls off a face), or ``delta`` too small for Lemma 5.1
(``mu(-(delta I + G^+ G_dot)) >= 0``).  It also returns the largest
``||G^+ G_dot||`` along the way, which bounds the force error's decay rate
from below by ``delta - max ||G^+ G_dot||`` (:func:`lemma_5_1_rate`).

>>> import numpy as np
>>> from gforce.control import HandObjectSystem
>>> sys = HandObjectSystem.two_finger_planar(tip_radius=0.2)
>>> s = sys.initial_state()
>>> rd = RollingDynamics(sys)
>>> r = rd.update(s.q, s.dq, s.pose, s.twist, s.contact_coords)
>>> r.G.shape, r.G_dot.shape, bool(np.allclose(r.G_dot, 0.0))        # at rest: G_dot = 0
((3, 4), (3, 4), True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import lie
from ..cones import ContactModel, wrench_basis
from ..contact import ContactCoordinates, ContactRates, rechart
from ..errors import SingularContactGeometry, SurfaceError, ValidationError
from ..grasp import grip_jacobian_rate
from ..rolling.rates import contact_frame_rate, cross3, montana_rates
from .dynamics import DynamicsTerms, HandObjectDynamics, jacobian_measure
from .errors import GraspConditionError, OrientationSingularity
from .orientation import parametrisation
from .system import HandObjectSystem
from .trajectory import Trajectory

__all__ = [
    "RollingDynamics",
    "RollingTerms",
    "RollingTrajectoryCheck",
    "check_rolling_trajectory",
    "lemma_5_1_rate",
    "matrix_measure",
]

_ROLLING_MODELS = (ContactModel.POINT_WITH_FRICTION, ContactModel.PLANAR_POINT_WITH_FRICTION)


def matrix_measure(A: np.ndarray) -> float:
    """``mu(A) = lambda_max((A^T + A) / 2)`` (Lemma 5.1, the matrix measure of [Vid78]), 1/s."""
    return float(np.linalg.eigvalsh(0.5 * (A + A.T))[-1])


def lemma_5_1_rate(Gp_Gdot: np.ndarray, delta: float) -> float:
    """The decay rate (1/s) Lemma 5.1 guarantees for the force error of eq. 5.51.

    ``e_f' = A e_f`` with ``A = -(delta I + G^+ G_dot)`` (``Gp_Gdot`` (n, n),
    1/s; ``delta`` 1/s) gives ``|e_f(t)| <= |e_f(0)| exp(int mu(A))``, and
    ``-mu(A) = delta - lambda_max(-(G^+ G_dot + (G^+ G_dot)^T) / 2) >= delta -
    ||G^+ G_dot||``.  Returns ``-mu(A)``.
    """
    n = Gp_Gdot.shape[0]
    return -matrix_measure(-(delta * np.eye(n) + Gp_Gdot))


@dataclass
class RollingTerms:
    """The terms of eqs. 5.14-5.23 at one state of a grasp with rolling contacts
    (arrays owned by the :class:`RollingDynamics`, overwritten by its next update).

    Attributes
    ----------
    M, N, b_o, M_o:
        As :class:`~gforce.control.dynamics.DynamicsTerms` (finger inertia and
        bias torques; the object's ``C_o + N_o`` and inertia).
    J_h:
        (n, m) the hand Jacobian at the moving contact frames (eq. 3.48).
    G, G_pinv, P_eta:
        (d, n) the grip Jacobian at the moving frames (eq. 3.53), (n, d)
        ``G^+ = G^T (G G^T)^-1`` and (n, n) the projector ``I - G^+ G`` onto ``eta(G)``.
    G_dot:
        (d, n) ``dG/dt`` from the contact kinematics, 1/s.
    c_h:
        (n,) ``J_h' q' - G'^T V`` (eq. 5.15), so ``J_h q'' + c_h = G^T V'``, m/s^2.
    rates:
        Per contact the :class:`~gforce.contact.ContactRates` of its coordinates
        (Montana's equations; ``v_z`` the normal relative velocity), None for
        fixed contacts.
    measure:
        (k,) :func:`~gforce.control.dynamics.jacobian_measure` of each finger's
        block of ``J_h``.
    """

    M: np.ndarray
    N: np.ndarray
    b_o: np.ndarray
    M_o: np.ndarray
    J_h: np.ndarray
    G: np.ndarray
    G_pinv: np.ndarray
    P_eta: np.ndarray
    G_dot: np.ndarray
    c_h: np.ndarray
    rates: tuple
    measure: np.ndarray

    @property
    def Gp_Gdot(self) -> np.ndarray:
        """(n, n) ``G^+ G_dot`` (eqs. 5.45, 5.51), 1/s."""
        return self.G_pinv @ self.G_dot


class RollingDynamics:
    """The per-tick terms of Theorem 5.3 for a :class:`HandObjectSystem` (module docstring).

    Built once (a :class:`~gforce.grasp.GraspState` of its own, the fingers'
    base adjoints and contact models); :meth:`update` fills a
    :class:`RollingTerms`.  ``compiled`` goes to the
    :class:`~gforce.control.dynamics.HandObjectDynamics` that gives ``M``,
    ``N`` and the object's terms (``dynamics`` reuses one already built).
    Rolling contacts must be point contacts with friction (a
    :class:`~gforce.errors.ContactError` names the contact otherwise).
    """

    def __init__(self, system: HandObjectSystem, dynamics: HandObjectDynamics | None = None,
                 *, compiled: bool | None = None) -> None:
        if not isinstance(system, HandObjectSystem):
            raise ValidationError("system", f"expected a HandObjectSystem, got "
                                  f"{type(system).__name__}", value=system)
        self.system = system
        self.dynamics = dyn = HandObjectDynamics(system, compiled) if dynamics is None \
            else dynamics
        grasp = system.grasp()
        self.planar = system.planar
        self.k, self.m, self.n, self.d = system.k, system.m, dyn.n, system.d
        self.rolling = system.rolling
        self.models = tuple(c.model for c in grasp.cones)
        from ..errors import ContactError

        for i, (r, mo) in enumerate(zip(self.rolling, self.models, strict=True)):
            if r and mo not in _ROLLING_MODELS:
                raise ContactError("contacts", f"a rolling contact must be a point contact with "
                                   f"friction here, got {mo.value}", index=i, value=mo.value)
        self.state = grasp.state()
        self.offsets = grasp.offsets
        self._joint = system.hand.joint_offsets
        self._Ad = [f.base_adjoint for f in system.hand.fingers]
        self._rows = [np.argmax(np.abs(wrench_basis(mo)), axis=0) for mo in self.models]
        n, d = self.n, self.d
        self._G_dot = np.zeros((d, n))
        self._c_h = np.zeros(n)
        self._Gp = np.zeros((n, d))
        self._P = np.zeros((n, n))
        self._eye = np.eye(n)
        self._measure = np.zeros(self.k)

    def update(self, q: np.ndarray, dq: np.ndarray, pose: np.ndarray, twist: np.ndarray,
               coords: Any) -> RollingTerms:
        """Every term at ``q``, ``dq`` (m,), ``pose`` (4, 4), body ``twist`` (d,) and
        the contact coordinates ``coords`` (one :class:`~gforce.contact.ContactCoordinates`
        per rolling contact, None for fixed ones).

        No checks on ``q`` ... (the caller's); a coordinate outside its chart
        raises :class:`~gforce.errors.SurfaceError`, a singular relative
        curvature form :class:`~gforce.errors.SingularContactGeometry`, each
        naming the contact.
        """
        sys = self.system
        terms: DynamicsTerms = self.dynamics.update(q, dq, pose, twist)
        st = self.state
        st.update(q, pose, touch_tol=None)
        if coords is None:
            if any(self.rolling):
                raise ValidationError("contact_coords", "rolling contacts need their measured "
                                      "contact coordinates (state.contact_coords)")
        else:
            if len(coords) != self.k:
                raise ValidationError("contact_coords", f"expected one entry per contact "
                                      f"({self.k}), got {len(coords)}", value=len(coords))
            for i, r in enumerate(self.rolling):
                if r and coords[i] is None:
                    raise ValidationError("contact_coords", "a rolling contact needs its "
                                          "contact coordinates", index=i)
            st.set_coordinates(coords)
        c_h = self._c_h
        np.copyto(c_h, terms.c_h)                      # fixed contacts: dynamics' own c_h
        Gd = self._G_dot
        Gd[:] = 0.0
        R_po, p_po = pose[:3, :3], pose[:3, 3]
        if self.planar:
            w_o = R_po[:, 2] * twist[2]
            v_b, w_b = np.array([twist[0], twist[1], 0.0]), np.array([0.0, 0.0, twist[2]])
        else:
            w_o = R_po @ twist[3:]
            v_b, w_b = twist[:3], twist[3:]
        rates: list[ContactRates | None] = [None] * self.k
        o, jo = self.offsets, self._joint
        hand = sys.hand
        for i, rolling in enumerate(self.rolling):
            if not rolling:
                continue
            f = hand.fingers[i]
            qi, dqi = q[jo[i]:jo[i + 1]], dq[jo[i]:jo[i + 1]]
            Ad = self._Ad[i]
            Vs = Ad @ (f.chain.jacobian(qi, "space") @ dqi)
            a = Ad @ (f.chain.jacobian_dot(qi, dqi, "space") @ dqi)
            g_pf = f.base @ f.chain.fk(qi)
            c = coords[i]
            sf, so = st.structure.rolling_surfaces[i]
            ch_f, ch_o = st._rolling_charts(i, c)
            gf, go = sf.local_geometry(ch_f, c.u_f), so.local_geometry(ch_o, c.u_o)
            R_oc, p_oc = _embed_frame(st.rotations[i], st.positions[i])
            pc = R_po @ p_oc + p_po
            R_pc = R_po @ R_oc
            vt, wt = Vs[:3], Vs[3:]
            pdot = vt + cross3(wt, pc)
            vo = R_po @ (v_b + cross3(w_b, p_oc))
            Ff = g_pf[:3, :3] @ gf.frame                   # the finger's contact frame
            tw = np.concatenate([Ff.T @ (pdot - vo), Ff.T @ (wt - w_o)])
            du_f, du_o, dpsi = montana_rates(gf, go, c.psi, tw, index=i)
            rates[i] = ContactRates(du_f, du_o, dpsi, float(tw[2]))
            om, pdot_oc = contact_frame_rate(go, du_o)     # the frame on the object, moving
            cdot = pdot + R_po @ pdot_oc
            acc = R_pc.T @ (a[:3] + cross3(a[3:], pc) + cross3(wt - w_o, cdot))
            rows = self._rows[i]
            c_h[o[i]:o[i + 1]] = acc[rows]
            if self.planar:
                wz = float((R_oc @ om)[2])
                Gd[:, o[i]:o[i + 1]] = grip_jacobian_rate(st.rotations[i], st.positions[i], wz,
                                                          pdot_oc[:2], self.models[i])
            else:
                Gd[:, o[i]:o[i + 1]] = grip_jacobian_rate(R_oc, p_oc, om, pdot_oc,
                                                          self.models[i])
        G, J = st.G, st.J_h
        GGt = G @ G.T
        self._Gp[:] = np.linalg.solve(GGt, G).T
        np.subtract(self._eye, self._Gp @ G, out=self._P)
        dyn = self.dynamics
        for i in range(self.k):
            self._measure[i] = jacobian_measure(J[dyn.finger_rows[i], dyn.finger_cols[i]])
        return RollingTerms(terms.M, terms.N, terms.b_o, terms.M_o, J, G, self._Gp, self._P,
                            Gd, c_h, tuple(rates), self._measure)


def _embed_frame(R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A (planar or spatial) contact frame as a spatial one: (3, 3), (3,)."""
    if R.shape == (3, 3):
        return R, p
    R3 = np.eye(3)
    R3[:2, :2] = R
    return R3, np.array([p[0], p[1], 0.0])


# ---------------------------------------------------------------------------
# Before a run
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class RollingTrajectoryCheck:
    """What :func:`check_rolling_trajectory` found along a trajectory that passed.

    Attributes
    ----------
    times:
        (N,) sample times, s.
    q:
        (N, m) the fingers' joints following the trajectory, rad.
    coords:
        (N, k, 5) the contact coordinates ``(u_f, u_o, psi)`` (NaN for fixed
        contacts), on the charts of ``charts``.
    charts:
        Per sample, per contact, ``(chart_f, chart_o)`` (None for fixed ones).
    jacobian_measure:
        (N,) the smallest finger-block measure of ``J_h`` at each sample.
    min_jacobian_measure:
        Its minimum.
    Gp_Gdot_norm:
        (N,) ``||G^+ G_dot||`` (spectral norm, 1/s) at each sample.
    max_Gp_Gdot:
        Its maximum: with ``delta`` (1/s) the force error of Theorem 5.3
        decays at least at ``delta - max_Gp_Gdot`` (Lemma 5.1).
    lemma_rate:
        (N,) ``-mu(-(delta I + G^+ G_dot))`` at each sample (``delta`` given), else None.
    gap:
        The largest distance between the two bodies' contact points met (m):
        the drift of the integration (should be round-off).
    ok:
        True (a failing trajectory raises instead).
    """

    times: np.ndarray
    q: np.ndarray
    coords: np.ndarray
    charts: tuple
    jacobian_measure: np.ndarray
    min_jacobian_measure: float
    Gp_Gdot_norm: np.ndarray
    max_Gp_Gdot: float
    lemma_rate: np.ndarray | None
    gap: float
    ok: bool = True


def check_rolling_trajectory(system: HandObjectSystem, trajectory: Trajectory, t_final: float,
                             *, samples: int = 100, substeps: int = 4,
                             orientation: str = "rpy", state0: Any = None,
                             delta: float | None = None, singular_tol: float = 1e-6,
                             switch_margin: float = 0.1) -> RollingTrajectoryCheck:
    """Follow ``trajectory`` on ``[0, t_final]`` (s) with the grasp's kinematics, rolling.

    From ``state0`` (a :class:`~gforce.control.state.HandObjectState` with
    ``q`` and ``contact_coords``; default ``system.initial_state()``) the object
    moves with the trajectory's body twist (its pose is the trajectory's,
    carried to start at ``state0.pose``), the fingers with ``q' = J_h^-1 G^T V``
    (Problem 3.1(b); ``J_h`` square as Theorem 5.3 needs) and the contact
    coordinates by Montana's equations (eq. 3.58), integrated by RK4 with
    ``substeps`` steps per sample interval.  Charts are switched
    (:func:`gforce.contact.rechart`) when a coordinate comes within
    ``switch_margin`` (chart units) of a boundary and another chart holds it
    farther in.  At every sample it checks, and reports the first failure as a
    :class:`~gforce.control.errors.GraspConditionError` with its time and
    ``condition``: ``"orientation"`` (the parametrisation's singularity),
    ``"stable"`` (``G`` not onto), ``"J_h"`` (a finger block not square or
    singular: measure below ``singular_tol``), ``"curvature"`` (a singular
    relative curvature form), ``"chart"`` (a contact rolled off its charts,
    e.g. over a box's edge) and, with ``delta`` (1/s), ``"delta"`` (Lemma
    5.1's ``mu(-(delta I + G^+ G_dot)) < 0`` fails).
    """
    if not isinstance(system, HandObjectSystem):
        raise ValidationError("system", f"expected a HandObjectSystem, got "
                              f"{type(system).__name__}", value=system)
    if not isinstance(trajectory, Trajectory) or trajectory.planar != system.planar:
        raise ValidationError("trajectory", "expected a Trajectory matching the system "
                              "(planar or spatial)", value=trajectory)
    if not (isinstance(t_final, (int, float)) and math.isfinite(t_final) and t_final > 0):
        raise ValidationError("t_final", f"must be finite and > 0 s, got {t_final!r}",
                              value=t_final)
    for name, v in (("samples", samples), ("substeps", substeps)):
        if not (isinstance(v, int) and v >= (2 if name == "samples" else 1)):
            raise ValidationError(name, f"need an integer >= {2 if name == 'samples' else 1}, "
                                  f"got {v!r}", value=v)
    if delta is not None and not (math.isfinite(delta) and delta > 0):
        raise ValidationError("delta", f"must be finite and > 0 1/s, got {delta!r}", value=delta)
    param = parametrisation(orientation, system.planar)
    rd = RollingDynamics(system)
    for i in range(system.k):
        r, c = rd.dynamics.finger_rows[i], rd.dynamics.finger_cols[i]
        if r.stop - r.start != c.stop - c.start:
            raise GraspConditionError("trajectory", f"finger {i} has {c.stop - c.start} joints "
                                      f"for {r.stop - r.start} contact-force components: "
                                      f"Theorem 5.3 needs J_h square", t=0.0, condition="J_h",
                                      index=i, value=(r.stop - r.start, c.stop - c.start))
    s0 = system.initial_state() if state0 is None else state0
    q = np.array(s0.q, dtype=float)
    coords = list(s0.contact_coords) if s0.contact_coords is not None else [None] * system.k
    times = np.linspace(0.0, float(t_final), samples)
    refs = [trajectory.at(float(t)) for t in times]
    for t, ref in zip(times, refs, strict=True):
        try:
            param.check_pose(ref.pose, float(t), "trajectory")
        except OrientationSingularity as exc:
            raise GraspConditionError("trajectory", str(exc), t=float(t),
                                      condition="orientation", value=exc.value) from None
    offset = np.asarray(s0.pose, dtype=float) @ lie.inverse(refs[0].pose)

    def motion(t: float) -> tuple[np.ndarray, np.ndarray]:
        ref = trajectory.at(t)
        return offset @ ref.pose, ref.twist

    def rates(t: float, q: np.ndarray, cs: list) -> tuple[np.ndarray, list, RollingTerms]:
        g, V = motion(t)
        # joint rates first (J_h, G do not depend on dq), then the coordinates' rates
        st = rd.state
        st.update(q, g, touch_tol=None)
        try:
            st.set_coordinates(cs)
        except SurfaceError as exc:
            raise GraspConditionError("trajectory", f"t = {t:.6g} s: {exc}", t=float(t),
                                      condition="chart", index=exc.index,
                                      value=exc.value) from None
        dq = np.linalg.solve(st.J_h, st.G.T @ V)
        terms = _update(rd, q, dq, g, V, cs, t)
        return dq, [None if r is None else r.as_vector() for r in terms.rates], terms

    m, k, n = system.m, system.k, rd.n
    Q = np.zeros((samples, m))
    C = np.full((samples, k, 5), np.nan)
    charts: list = []
    measure = np.zeros(samples)
    gp_norm = np.zeros(samples)
    lrate = np.zeros(samples) if delta is not None else None
    gap = 0.0
    G0 = None
    for s_idx, t in enumerate(times):
        if s_idx > 0:
            h = (t - times[s_idx - 1]) / substeps
            for j in range(substeps):
                ts = times[s_idx - 1] + j * h
                q, coords = _rk4(rates, ts, h, q, coords)
                coords = _switch(rd, coords, switch_margin, ts + h)
        dq, _, terms = rates(float(t), q, coords)
        G0 = terms.G
        sv = np.linalg.svd(G0, compute_uv=False)
        if not sv[-1] > 1e-9 * sv[0]:
            raise GraspConditionError("trajectory", f"t = {t:.6g} s: G is not onto (singular "
                                      f"values {np.round(sv, 6).tolist()}): the grasp is not "
                                      f"stable (Prop. 3.2(1))", t=float(t), condition="stable")
        for i in range(k):
            if not terms.measure[i] >= singular_tol:
                raise GraspConditionError("trajectory", f"t = {t:.6g} s: finger {i}'s block of "
                                          f"J_h is singular (normalised determinant "
                                          f"{terms.measure[i]:.3g} < {singular_tol:g})",
                                          t=float(t), condition="J_h", index=i,
                                          value=float(terms.measure[i]))
        A = terms.Gp_Gdot
        gp_norm[s_idx] = float(np.linalg.norm(A, 2))
        if lrate is not None:
            lrate[s_idx] = lemma_5_1_rate(A, float(delta))
            if not lrate[s_idx] > 0.0:
                raise GraspConditionError(
                    "delta", f"t = {t:.6g} s: delta = {delta:g} 1/s does not make "
                    f"mu(-(delta I + G^+ G_dot)) negative (||G^+ G_dot|| = "
                    f"{gp_norm[s_idx]:.3g} 1/s): the force error need not decay (Lemma 5.1)",
                    t=float(t), condition="delta", value=float(delta))
        measure[s_idx] = float(terms.measure.min())
        Q[s_idx] = q
        chs = []
        for i, c in enumerate(coords):
            if c is None:
                chs.append(None)
                continue
            C[s_idx, i] = c.as_vector()
            chs.append((c.chart_f, c.chart_o))
            gap = max(gap, _gap(system, rd, i, q, motion(float(t))[0], c))
        charts.append(tuple(chs))
    del n
    return RollingTrajectoryCheck(times, Q, C, tuple(charts), measure, float(measure.min()),
                                  gp_norm, float(gp_norm.max()), lrate, gap)


def _update(rd: RollingDynamics, q, dq, g, V, cs, t) -> RollingTerms:
    """:meth:`RollingDynamics.update` with its errors turned into grasp conditions at ``t``."""
    try:
        return rd.update(q, dq, g, V, cs)
    except SingularContactGeometry as exc:
        raise GraspConditionError("trajectory", f"t = {t:.6g} s: {exc}", t=float(t),
                                  condition="curvature", index=exc.index) from None
    except SurfaceError as exc:
        raise GraspConditionError("trajectory", f"t = {t:.6g} s: {exc}", t=float(t),
                                  condition="chart", index=exc.index, value=exc.value) from None


def _advance(cs: list, rates: list, h: float) -> list:
    return [None if c is None else ContactCoordinates.from_vector(
        c.as_vector() + h * r, c.chart_f, c.chart_o) for c, r in zip(cs, rates, strict=True)]


def _rk4(rates, t: float, h: float, q: np.ndarray, cs: list) -> tuple[np.ndarray, list]:
    """One RK4 step of ``(q, eta)`` (the charts held)."""
    k1q, k1c, _ = rates(t, q, cs)
    k2q, k2c, _ = rates(t + h / 2, q + h / 2 * k1q, _advance(cs, k1c, h / 2))
    k3q, k3c, _ = rates(t + h / 2, q + h / 2 * k2q, _advance(cs, k2c, h / 2))
    k4q, k4c, _ = rates(t + h, q + h * k3q, _advance(cs, k3c, h))
    qn = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
    comb = [None if a is None else (a + 2 * b + 2 * c + d) / 6
            for a, b, c, d in zip(k1c, k2c, k3c, k4c, strict=True)]
    return qn, _advance(cs, comb, h)


def _switch(rd: RollingDynamics, cs: list, margin: float, t: float) -> list:
    """Contact coordinates moved to better charts where one is within ``margin`` of its end."""
    out = list(cs)
    for i, c in enumerate(cs):
        if c is None:
            continue
        sf, so = rd.state.structure.rolling_surfaces[i]
        ch_f, ch_o = sf.chart(c.chart_f), so.chart(c.chart_o)
        m = min(ch_f.margin(c.u_f), ch_o.margin(c.u_o))
        if m >= margin:
            continue
        if m <= 0.0:
            raise GraspConditionError("trajectory", f"t = {t:.6g} s: contact {i} ran off its "
                                      f"charts (u_f = {c.u_f.tolist()} on {ch_f.name!r}, u_o = "
                                      f"{c.u_o.tolist()} on {ch_o.name!r})", t=float(t),
                                      condition="chart", index=i, value=c.as_vector())
        try:
            c2 = rechart(sf, so, c)
        except (SurfaceError, ValidationError):
            continue
        m2 = min(sf.chart(c2.chart_f).margin(c2.u_f), so.chart(c2.chart_o).margin(c2.u_o))
        if m2 > m:
            out[i] = c2
    return out


def _gap(system: HandObjectSystem, rd: RollingDynamics, i: int, q: np.ndarray, g: np.ndarray,
         c: ContactCoordinates) -> float:
    """Distance (m) between contact ``i``'s point on the fingertip and on the object."""
    f = system.hand.fingers[i]
    qi = system.hand.split(q)[i]
    sf, so = rd.state.structure.rolling_surfaces[i]
    pf = f.pose(qi) @ np.append(sf.point(c.u_f, c.chart_f), 1.0)
    po = g @ np.append(so.point(c.u_o, c.chart_o), 1.0)
    return float(np.linalg.norm(pf[:3] - po[:3]))
