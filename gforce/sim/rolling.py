"""The plant with rolling fingertips: contact coordinates as extra states (eqs. 3.56-3.58).

A rolling contact i (a point contact with friction between the fingertip's
surface ``S_f`` and the object's ``S_o``) is located by its contact
coordinates ``eta_i = (u_f, u_o, psi)`` (:class:`~gforce.contact.ContactCoordinates`):
the contact point is ``c_f = g_pf f_f(u_f)`` on the finger and ``c_o = g_po
f_o(u_o)`` on the object.  The constraint is rolling without slipping: the
two bodies' material points at the contact have the same velocity,

    v_f(c_f) - v_o(c_o) = 0        (3 rows; planar 2)

with ``v_f(x) = v_s + w_s x x`` (the finger's spatial twist ``J_s q'``) and
``v_o(x) = p' + w_o x (x - p)`` (the object's).  Differentiated along the
motion -- the contact points themselves move, ``c_f' = v_f(c_f) + R_pf [x y]_f
M_f u_f'`` and ``c_o' = v_o(c_o) + R_po [x y]_o M_o u_o'`` -- it gives the
acceleration constraint

    J_p(c_f) q'' + a_v + a_w x c_f + w_s x c_f'
        - R (v' + w' x p_oc) - R (w x (v + w x p_oc + p_oc'))  = Baumgarte terms

(``(a_v, a_w) = J_s' q'``, body twist ``V = (v, w)``, ``p_oc = f_o(u_o)`` in the
object frame, ``p_oc' = [x y]_o M_o u_o'``), imposed with the same drift
stabilisation as the fixed contacts (:mod:`gforce.sim.plant`) on the gap
``c_f - c_o`` and the relative velocity.  The coordinates evolve by
Montana's equations (Theorem 3.1) for the relative twist of the fingertip --
its contact frame ``R_pf [x y z]_f`` at ``c_f`` relative to the object,
``(v_f(c_f) - v_o(c_f), w_s - w_o)`` -- and are integrated with the rest of the
state (RK4 on the joints' vector, :func:`gforce.sim.integrator.rkmk_step`).
The spin about the normal is free (a point contact transmits no moment about
it): ``psi`` follows it.  Charts are switched between steps
(:func:`gforce.contact.rechart`) when a coordinate nears its chart's end and
another chart holds the contact farther in; a contact that runs out of every
chart (over a box's edge, off a bounded chart) stops the run with
:class:`~gforce.sim.errors.ChartsExhausted`.

The multiplier of contact i is the force the finger exerts on the object (palm
frame); its contact-frame components ``x_i = R_pc(eta_i)^T lambda_i`` use the
frame at the current contact point (the one the grasp's ``G`` uses,
:func:`gforce.grasp.rolling_contact_frame`).  Everything here is derived from
the two bodies' point kinematics -- not from the grasp's ``G`` and ``J_h``, nor
from the controllers' :mod:`gforce.control.rolling` -- so the tests compare
the two.

Speed: this is the NumPy path (the compiled plant kernel,
:mod:`gforce.sim.kernel`, holds fixed contacts only).  One evaluation of the
dynamics of the three-finger hand costs about 0.5 ms on the reference
machine, an RK4 step about 2 ms, so a second of simulated time at ``dt = 1
ms`` takes 2 s (the planar two-finger hand about two thirds of that);
``bench/sim.py`` does not cover it.

>>> import numpy as np
>>> from gforce.control import HandObjectSystem
>>> system = HandObjectSystem.two_finger_planar(tip_radius=0.2)
>>> plant = RollingPlant.from_system(system)
>>> s = plant.state(system.initial_state().q)
>>> acc = plant.accelerations(s, np.zeros(4))
>>> acc.x.shape, s.eta.shape, bool(np.allclose(plant.grip_jacobian(s) @ acc.x,
...                                             acc.contact_wrench))
((4,), (2, 5), True)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import as_vector
from ..contact import ContactCoordinates, rechart
from ..errors import SingularContactGeometry, SurfaceError, ValidationError
from ..grasp import grip_jacobian_block, rolling_contact_frame
from ..rolling.rates import cross3, montana_rates
from .disturbance import to_body_wrench
from .errors import ChartsExhausted, SimulationDiverged, SingularConstraints
from .integrator import rkmk_step
from .plant import (
    Accelerations,
    Plant,
    PlantState,
    _cross,
    _cross_matrix,
    point_velocity,
    solve_constrained,
)

__all__ = ["RollingPlant", "RollingPlantState", "RollingStepper"]


@dataclass
class RollingPlantState(PlantState):
    """A :class:`~gforce.sim.plant.PlantState` with the contact coordinates.

    ``eta`` (k, 5): ``(u_f, u_o, psi)`` per contact (rows of fixed contacts
    unused, NaN); ``charts``: per contact ``(chart_f, chart_o)`` (None for
    fixed contacts).
    """

    eta: np.ndarray = None  # type: ignore[assignment]
    charts: tuple = ()

    def copy(self) -> RollingPlantState:
        """A deep copy."""
        return RollingPlantState(self.q.copy(), self.dq.copy(), self.g.copy(), self.V.copy(),
                                 self.eta.copy(), tuple(self.charts))

    def is_finite(self) -> bool:
        """True if every number of the state (rolling rows of ``eta`` included) is finite."""
        rows = [i for i, c in enumerate(self.charts) if c is not None]
        return super().is_finite() and bool(np.isfinite(self.eta[rows]).all())

    def coordinates(self) -> tuple:
        """Per contact its :class:`~gforce.contact.ContactCoordinates` (None if fixed)."""
        return tuple(None if c is None else ContactCoordinates.from_vector(self.eta[i], *c)
                     for i, c in enumerate(self.charts))


@dataclass
class _Contact:
    """One rolling contact's geometry at a state (palm frame unless said)."""

    c_f: np.ndarray       # (3,) the fingertip's contact point
    c_o: np.ndarray       # (3,) the object's contact point
    p_oc: np.ndarray      # (3,) the object's contact point, object frame
    R_oc: np.ndarray      # (3, 3) the contact frame on the object (object frame)
    deta: np.ndarray      # (5,) Montana's rates
    cf_dot: np.ndarray    # (3,) c_f' - v_f(c_f): the point sliding over the fingertip
    po_dot: np.ndarray    # (3,) p_oc' (object frame)


class RollingPlant(Plant):
    """:class:`~gforce.sim.plant.Plant` with rolling contacts (module docstring).

    Fixed contacts of the same hand keep the plant's fixed-contact model.
    Rolling contacts must be point contacts with friction between a fingertip
    surface and the object's surface.  Always the NumPy path
    (``compiled=False``).  ``switch_margin`` (chart units): how near its
    chart's end a coordinate may come before the plant looks for a better chart.
    """

    def __init__(self, hand: Any, obj: Any, contacts: Sequence[Any], q0: Any, pose0: Any = None,
                 *, gravity: Any = (0.0, 0.0, -9.81), drift_omega: float = 50.0,
                 compiled: bool | None = None, switch_margin: float = 0.1) -> None:
        if compiled:
            raise ValidationError("compiled", "the plant kernel holds fixed contacts only; "
                                  "rolling contacts run the NumPy path (compiled=False)")
        super().__init__(hand, obj, contacts, q0, pose0, gravity=gravity,
                         drift_omega=drift_omega, compiled=False)
        self.rolling = tuple(bool(c.rolling) for c in self.contacts)
        st = self.grasp.structure
        assert st is not None
        self._surfaces = st.rolling_surfaces
        self._chart = st._charts
        self.coords0 = self.grasp.contact_coordinates or (None,) * self.k
        self.switch_margin = float(switch_margin)

    @classmethod
    def from_system(cls, system: Any, state0: Any = None, **kwargs: Any) -> RollingPlant:
        """The plant of a ``gforce.control.HandObjectSystem`` with rolling contacts."""
        s0 = system.initial_state() if state0 is None else state0
        kwargs.setdefault("gravity", system.gravity)
        return cls(system.hand, system.obj, system.contacts, s0.q, s0.pose, **kwargs)

    # -- state ---------------------------------------------------------------------
    def state(self, q: Any, dq: Any = None, pose: Any = None, twist: Any = None,
              coords: Any = None) -> RollingPlantState:
        """A checked :class:`RollingPlantState`; ``coords`` (per contact
        :class:`~gforce.contact.ContactCoordinates` or None) default to the
        grasp's at construction; ``dq`` defaults to the joint rates that keep
        the contacts for ``twist`` (default 0)."""
        qq = as_vector(q, "q", self.m).copy()
        g = self.obj.pose.copy() if pose is None else self.obj.with_pose(pose).pose
        V = np.zeros(self.d) if twist is None else as_vector(twist, "twist", self.d).copy()
        cs = self.coords0 if coords is None else tuple(coords)
        if len(cs) != self.k:
            raise ValidationError("coords", f"expected one entry per contact ({self.k}), got "
                                  f"{len(cs)}", value=len(cs))
        eta = np.full((self.k, 5), np.nan)
        charts: list = []
        for i, r in enumerate(self.rolling):
            c = cs[i]
            if not r:
                charts.append(None)
                continue
            if not isinstance(c, ContactCoordinates):
                raise ValidationError("coords", "a rolling contact needs its ContactCoordinates",
                                      index=i, value=c)
            sf, so = self._surfaces[i]
            charts.append((sf.chart(c.chart_f).name, so.chart(c.chart_o).name))
            eta[i] = c.as_vector()
        s = RollingPlantState(qq, np.zeros(self.m), g, V, eta, tuple(charts))
        s.dq = self.joint_rates_at(s) if dq is None else as_vector(dq, "dq", self.m).copy()
        return s

    def joint_rates_at(self, s: RollingPlantState) -> np.ndarray:
        """Joint rates (m,) that keep every contact for the object twist ``s.V``
        (least squares; exact when the grasp is manipulable)."""
        Aq, AV = self._velocity_rows(s)
        return np.linalg.lstsq(Aq, -AV @ s.V, rcond=None)[0]

    # -- geometry --------------------------------------------------------------------
    def _geometry(self, s: RollingPlantState, i: int):
        sf, so = self._surfaces[i]
        ch_f, ch_o = s.charts[i]
        e = s.eta[i]
        cf, co = self._chart[i][0][ch_f], self._chart[i][1][ch_o]
        for who, ch, u in (("u_f", cf, e[0:2]), ("u_o", co, e[2:4])):
            lo, hi = ch.lower, ch.upper
            if not (lo[0] < u[0] < hi[0] and lo[1] < u[1] < hi[1]):
                raise SurfaceError("eta", f"{who} = {u.tolist()} is outside chart {ch.name!r}",
                                   index=i, value=u)
        return sf.local_geometry(cf, e[0:2]), so.local_geometry(co, e[2:4])

    def contact_frame(self, s: RollingPlantState, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Contact ``i``'s frame on the object ``(R_oc, p_oc)`` at ``s`` (object frame;
        planar (2, 2), (2,)), the one its contact forces are expressed in."""
        if not self.rolling[i]:
            return self.R_oc[i], self.p_oc[i]
        return rolling_contact_frame(self._geometry(s, i)[1], self.planar)

    def grip_jacobian(self, s: RollingPlantState) -> np.ndarray:
        """``G`` (d, n) (eq. 3.53) at the state's contact frames."""
        o = self.grasp.offsets
        G = np.zeros((self.d, self.n))
        for i, cone in enumerate(self.grasp.cones):
            R, p = self.contact_frame(s, i)
            G[:, o[i]:o[i + 1]] = grip_jacobian_block(R, p, cone.model)
        return G

    def _rolling_contact(self, s: RollingPlantState, i: int, g_pf: np.ndarray, Vs: np.ndarray
                         ) -> _Contact:
        gf, go = self._geometry(s, i)
        self._go = go
        R, p = s.g[:3, :3], s.g[:3, 3]
        R_pf = g_pf[:3, :3]
        c_f = R_pf @ gf.point + g_pf[:3, 3]
        p_oc = go.point
        c_o = R @ p_oc + p
        w_b = s.V[2:] * np.array([0.0, 0.0, 1.0]) if self.planar else s.V[3:]
        v_b = np.array([s.V[0], s.V[1], 0.0]) if self.planar else s.V[:3]
        w_o = R @ w_b
        # the relative twist of the fingertip's contact frame (at c_f) w.r.t. the object
        v_fc = Vs[:3] + cross3(Vs[3:], c_f)
        v_oc = R @ v_b + cross3(w_o, c_f - p)
        Ff = R_pf @ gf.frame
        tw = np.concatenate([Ff.T @ (v_fc - v_oc), Ff.T @ (Vs[3:] - w_o)])
        du_f, du_o, dpsi = montana_rates(gf, go, float(s.eta[i, 4]), tw, index=i)
        cf_dot = Ff[:, :2] @ (gf.M @ du_f)
        po_dot = go.frame[:, :2] @ (go.M @ du_o)
        R_oc = go.frame * np.array([1.0, -1.0, -1.0])
        return _Contact(c_f, c_o, p_oc, R_oc, np.concatenate([du_f, du_o, [dpsi]]), cf_dot,
                        po_dot)

    def _finger(self, i: int, s: PlantState):
        o = self._joint
        f = self.hand.fingers[i]
        qi, dqi = s.q[o[i]:o[i + 1]], s.dq[o[i]:o[i + 1]]
        Ad = self._Ad_base[i]
        Js6 = Ad @ f.chain.jacobian(qi, "space")
        a6 = Ad @ (f.chain.jacobian_dot(qi, dqi, "space") @ dqi)
        return f, qi, dqi, Js6, a6, Js6 @ dqi, f.base @ f.chain.fk(qi)

    def _velocity_rows(self, s: RollingPlantState) -> tuple[np.ndarray, np.ndarray]:
        """``A_q`` (k pd, m), ``A_V`` (k pd, d): ``v_f - v_o = A_q dq + A_V V`` (palm)."""
        pd = self.pdim
        Aq = np.zeros((self._nc, self.m))
        AV = np.zeros((self._nc, self.d))
        R = s.g[:pd, :pd]
        o = self._joint
        for i in range(self.k):
            _, _, _, Js6, _, _, g_pf = self._finger(i, s)
            if self.rolling[i]:
                gf, go = self._geometry(s, i)
                c_f, p_oc = g_pf[:3, :3] @ gf.point + g_pf[:3, 3], go.point[:pd]
            else:
                c_f, p_oc = g_pf[:3, :3] @ self.tip_points[i] + g_pf[:3, 3], self.p_oc[i]
            r = slice(pd * i, pd * (i + 1))
            Aq[r, o[i]:o[i + 1]] = point_velocity(Js6[self._sel], c_f[:pd])
            AV[r, :pd] = -R
            AV[r, pd:] = -R @ _cross_matrix(p_oc)
        return Aq, AV

    def constraint_residual(self, s: RollingPlantState) -> tuple[float, float]:
        """``(max_i |c_f,i - c_o,i|, max_i |v_f,i - v_o,i|)`` in m and m/s."""
        Aq, AV = self._velocity_rows(s)
        dv = (Aq @ s.dq + AV @ s.V).reshape(self.k, self.pdim)
        return float(np.max(self.contact_gaps(s))), float(np.max(np.linalg.norm(dv, axis=1)))

    def contact_gaps(self, s: RollingPlantState) -> np.ndarray:
        """(k,) m: the distance between each contact's point on the finger and on the object."""
        out = np.zeros(self.k)
        pd = self.pdim
        for i in range(self.k):
            g_pf = self.hand.fingers[i].pose(s.q[self._joint[i]:self._joint[i + 1]])
            if self.rolling[i]:
                gf, go = self._geometry(s, i)
                c_f, c_o = g_pf[:3, :3] @ gf.point + g_pf[:3, 3], s.g[:3, :3] @ go.point \
                    + s.g[:3, 3]
            else:
                c_f = g_pf[:3, :3] @ self.tip_points[i] + g_pf[:3, 3]
                c_o = s.g[:3, :3] @ _embed(self.p_oc[i]) + s.g[:3, 3]
            out[i] = float(np.linalg.norm((c_f - c_o)[:pd]))
        return out

    def normal_errors(self, s: RollingPlantState) -> np.ndarray:
        """(k,) ``|n_f + n_o|`` of each rolling contact (0: the surfaces are tangent;
        fixed contacts: 0), the drift of the coordinates against the poses."""
        out = np.zeros(self.k)
        for i in range(self.k):
            if self.rolling[i]:
                g_pf = self.hand.fingers[i].pose(s.q[self._joint[i]:self._joint[i + 1]])
                gf, go = self._geometry(s, i)
                out[i] = float(np.linalg.norm(g_pf[:3, :3] @ gf.frame[:, 2]
                                              + s.g[:3, :3] @ go.frame[:, 2]))
        return out

    # -- dynamics --------------------------------------------------------------------
    def accelerations(self, s: PlantState, tau: np.ndarray,
                      wrench: np.ndarray | None = None) -> Accelerations:
        """Accelerations and contact forces (contact frames at ``s``) under ``tau`` (m,)."""
        return self.rates(s, tau, wrench)[0]

    def rates(self, s: PlantState, tau: np.ndarray, wrench: np.ndarray | None = None
              ) -> tuple[Accelerations, np.ndarray, np.ndarray]:
        """``(Accelerations, eta' (k, 5), residual (2,))``: the dynamics, the
        coordinates' rates and :meth:`constraint_residual` at ``s``."""
        assert isinstance(s, RollingPlantState)
        pd, m, d = self.pdim, self.m, self.d
        nv = self._nv
        K = self._K
        rhs = np.zeros(nv + self._nc)
        R3 = s.g[:3, :3]
        R = s.g[:pd, :pd]
        o = self._joint
        om = self.drift_omega
        deta = np.zeros((self.k, 5))
        frames, points = [], []
        gap = slip = 0.0
        w_b = np.array([0.0, 0.0, s.V[2]]) if self.planar else s.V[3:]
        v_b = np.array([s.V[0], s.V[1], 0.0]) if self.planar else s.V[:3]
        for i in range(self.k):
            a, b = o[i], o[i + 1]
            f, qi, dqi, Js6, a6, Vs, g_pf = self._finger(i, s)
            ch = f.chain
            K[a:b, a:b] = ch.mass_matrix(qi)
            rhs[a:b] = tau[a:b] - ch.bias_forces(qi, dqi, self._g_chain[i])
            if self.rolling[i]:
                rc = self._rolling_contact(s, i, g_pf, Vs)
                deta[i] = rc.deta
                c_f, p_oc3, c_o = rc.c_f, rc.p_oc, rc.c_o
                v_f = Vs[:3] + cross3(Vs[3:], c_f)
                cf = a6[:3] + cross3(a6[3:], c_f) + cross3(Vs[3:], v_f + rc.cf_dot)
                co = R3 @ cross3(w_b, v_b + cross3(w_b, p_oc3) + rc.po_dot)
                Rf = rc.R_oc if not self.planar else rolling_contact_frame(self._go, True)[0]
                frames.append(Rf)
                points.append(p_oc3[:pd])
            else:
                c_f = g_pf[:3, :3] @ self.tip_points[i] + g_pf[:3, 3]
                p_oc3 = _embed(self.p_oc[i])
                c_o = R3 @ p_oc3 + s.g[:3, 3]
                v_f = Vs[:3] + cross3(Vs[3:], c_f)
                cf = a6[:3] + cross3(a6[3:], c_f) + cross3(Vs[3:], v_f)
                co = R3 @ cross3(w_b, v_b + cross3(w_b, p_oc3))
                frames.append(self.R_oc[i])
                points.append(self.p_oc[i])
            v_o = R3 @ (v_b + cross3(w_b, p_oc3))
            Jp = point_velocity(Js6[self._sel], c_f[:pd])
            r = slice(nv + pd * i, nv + pd * (i + 1))
            K[r, a:b] = Jp
            K[a:b, r] = Jp.T
            AV = np.empty((pd, d))
            AV[:, :pd] = -R
            AV[:, pd:] = -R @ _cross_matrix(p_oc3[:pd])
            K[r, m:nv] = AV
            K[m:nv, r] = AV.T
            dv, dp = (v_f - v_o)[:pd], (c_f - c_o)[:pd]
            rhs[r] = -(cf - co)[:pd] - 2.0 * om * dv - om * om * dp
            gap, slip = max(gap, float(np.sqrt(dp @ dp))), max(slip, float(np.sqrt(dv @ dv)))
        rhs[m:nv] = self.object_forces(R, s.V, wrench)
        sol = solve_constrained(K, rhs, self._nv, s.q)
        lam = sol[nv:].reshape(self.k, pd)
        x = np.concatenate([(R @ frames[i]).T @ lam[i] for i in range(self.k)])
        wrench_c = np.zeros(d)
        for i in range(self.k):
            fb = R.T @ lam[i]
            wrench_c[:pd] += fb
            p_oc = points[i]
            if self.planar:
                wrench_c[2] += p_oc[0] * fb[1] - p_oc[1] * fb[0]
            else:
                wrench_c[3:] += _cross(p_oc, fb)
        return Accelerations(sol[:m], sol[m:nv], lam, x, wrench_c), deta, np.array([gap, slip])

    # -- charts ----------------------------------------------------------------------
    def switch_charts(self, s: RollingPlantState, t: float | None = None) -> RollingPlantState:
        """``s`` with every rolling contact near its chart's end moved to a better
        chart (:func:`gforce.contact.rechart`); raises
        :class:`~gforce.sim.errors.ChartsExhausted` if a coordinate has left its
        chart with none to go to."""
        out = s
        for i, r in enumerate(self.rolling):
            if not r:
                continue
            sf, so = self._surfaces[i]
            ch_f, ch_o = sf.chart(s.charts[i][0]), so.chart(s.charts[i][1])
            e = s.eta[i]
            m = min(ch_f.margin(e[0:2]), ch_o.margin(e[2:4]))
            if m >= self.switch_margin:
                continue
            c = ContactCoordinates.from_vector(e, ch_f.name, ch_o.name)
            c2 = None
            if m > 0.0:
                try:
                    c2 = rechart(sf, so, c)
                except (SurfaceError, ValidationError):
                    c2 = None
            m2 = -np.inf if c2 is None else min(sf.chart(c2.chart_f).margin(c2.u_f),
                                                so.chart(c2.chart_o).margin(c2.u_o))
            if c2 is not None and m2 > m:
                if out is s:
                    out = s.copy()
                out.eta[i] = c2.as_vector()
                charts = list(out.charts)
                charts[i] = (c2.chart_f, c2.chart_o)
                out.charts = tuple(charts)
            elif m <= 0.0:
                raise ChartsExhausted(
                    f"rolling contact {i} ran off its charts: u_f = {e[0:2].tolist()} on "
                    f"{ch_f.name!r} of {type(sf).__name__}, u_o = {e[2:4].tolist()} on "
                    f"{ch_o.name!r} of {type(so).__name__}, and no other chart holds it "
                    f"(e.g. the fingertip rolled over an edge)", t=t, contact=i,
                    coordinates=e.copy())
        return out


def _embed(p: np.ndarray) -> np.ndarray:
    return np.array([p[0], p[1], 0.0]) if p.shape[0] == 2 else p


class RollingStepper:
    """A :class:`~gforce.sim.stepper.Stepper` for a :class:`RollingPlant`: the
    coordinates ride along with the joints in the Runge-Kutta step, and charts
    are switched between steps.  Same attributes (:attr:`x`, :attr:`residual`,
    :attr:`energy`, :attr:`q`, :attr:`dq`, :attr:`g`, :attr:`V`) plus
    :attr:`coords` (the contact coordinates) and :attr:`switches` (time,
    contact) of the chart switches.
    """

    def __init__(self, plant: RollingPlant, state: RollingPlantState, method: str, dt: float,
                 disturbance: Callable[[float], np.ndarray] | None = None) -> None:
        self.plant = plant
        self.method = method
        self.dt = float(dt)
        self.disturbance = disturbance
        self._s = state.copy()
        self._pre = self._s                  # the state the last evaluation was at
        self.tau = np.zeros(plant.m)
        self.x = np.zeros(plant.n)
        self.residual = np.zeros(2)
        self.switches: list[tuple[float, int]] = []
        self._rows = [i for i, r in enumerate(plant.rolling) if r]

    q = property(lambda self: self._s.q, doc="(m,) joints, rad.")
    dq = property(lambda self: self._s.dq, doc="(m,) joint rates, rad/s.")
    g = property(lambda self: self._s.g, doc="(4, 4) the object pose.")
    V = property(lambda self: self._s.V, doc="(d,) the object's body twist.")

    @property
    def energy(self) -> float:
        """Mechanical energy (J) at the last evaluated state (computed when read)."""
        return self.plant.energy(self._pre)

    @property
    def coords(self) -> tuple:
        """Per contact the current :class:`~gforce.contact.ContactCoordinates` (None if fixed)."""
        return self._s.coordinates()

    def state(self) -> RollingPlantState:
        """A copy of the current state."""
        return self._s.copy()

    def set_torques(self, tau: np.ndarray) -> None:
        """Hold the joint torques ``tau`` (m,) N m from now on."""
        self.tau[:] = tau

    def _dynamics(self, t: float, st: RollingPlantState
                  ) -> tuple[Accelerations, np.ndarray, np.ndarray]:
        if not st.is_finite():
            raise SimulationDiverged("the state is no longer finite", t=t)
        w = None
        if self.disturbance is not None:
            w = to_body_wrench(np.asarray(self.disturbance(t), dtype=float), st.g)
        try:
            with np.errstate(all="ignore"):
                out = self.plant.rates(st, self.tau, w)
        except SingularConstraints as e:
            raise SingularConstraints(str(e), t=t, q=st.q.copy()) from None
        except SingularContactGeometry as e:
            raise SingularContactGeometry(f"t = {t:.6g} s: {e}", index=e.index) from None
        except SurfaceError as e:
            i = e.index
            raise ChartsExhausted(f"rolling contact {i} ran off its charts within a step ({e})",
                                  t=t, contact=i, coordinates=None if i is None
                                  else st.eta[i].copy()) from None
        except (ValueError, FloatingPointError, OverflowError, np.linalg.LinAlgError) as e:
            raise SimulationDiverged(f"the state has left any physical (finite) range: the "
                                     f"dynamics could not be evaluated ({e})", t=t) from None
        acc = out[0]
        if not (np.all(np.isfinite(acc.ddq)) and np.all(np.isfinite(acc.dV))):
            raise SimulationDiverged("the accelerations are no longer finite", t=t)
        return out

    def evaluate(self, t: float) -> tuple[Accelerations, np.ndarray]:
        """Contact forces and :attr:`residual` at the current state (time ``t``, s);
        :attr:`energy` then refers to it."""
        acc, deta, res = self._dynamics(t, self._s)
        self.x[:] = acc.x
        self.residual[:] = res
        self._pre = self._s
        return acc, deta

    def advance(self, t: float) -> None:
        """Evaluate at the current state (time ``t``, s), then step to ``t + dt``."""
        acc, deta = self.evaluate(t)
        s = self._s
        m, rows = self.plant.m, self._rows

        def pack(st: RollingPlantState) -> np.ndarray:
            return np.concatenate([st.q, st.eta[rows].ravel()])

        def rhs(tt: float, y: tuple) -> tuple:
            qa, dq, g, V = y
            eta = s.eta.copy()
            eta[rows] = qa[m:].reshape(len(rows), 5)
            st = RollingPlantState(qa[:m], dq, g, V, eta, s.charts)
            a, de, _ = self._dynamics(tt, st)
            return np.concatenate([dq, de[rows].ravel()]), a.ddq, V, a.dV

        k1 = (np.concatenate([s.dq, deta[rows].ravel()]), acc.ddq, s.V, acc.dV)
        with np.errstate(all="ignore"):
            qa, dq, g, V = rkmk_step(rhs, t, (pack(s), s.dq, s.g, s.V), self.dt, self.method,
                                     k1=k1)
        eta = s.eta.copy()
        eta[rows] = qa[m:].reshape(len(rows), 5)
        new = RollingPlantState(qa[:m], dq, g, V, eta, s.charts)
        if not new.is_finite():
            raise SimulationDiverged("the state is no longer finite", t=t + self.dt)
        sw = self.plant.switch_charts(new, t + self.dt)
        if sw is not new:
            self.switches.extend((t + self.dt, i) for i in rows
                                 if sw.charts[i] != new.charts[i])
        self._s = sw
