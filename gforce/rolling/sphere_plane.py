"""Algorithm 4.3: an exact rolling path for a sphere on a plane (thesis §4.4.2).

The sphere (obj1, radius ``r``) rolls without slipping or spinning on the plane
(obj2).  A plane curve determines the motion (Cor. 4.1); here every curve is a
chain of **segments** of constant curvature (straight lines and circular
arcs), along which the sphere's orientation has a closed form: rolling with
unit heading ``h(s)`` turns it at ``omega = e_z × h / r`` per metre, so on a
segment of curvature ``kappa`` (1/m) starting at heading ``theta``
``R(s) = Rz(kappa s) exp(s (omega_0 - kappa e_z)^) R(0)``.

The three steps (the thesis' Steps 1, 2A/2B, 3'):

1. roll straight from ``u2^0`` to ``u2^f`` (Step 1);
2. plane-closed **Lie bracket motions** move the contact point on the sphere
   to ``u1^f``: Lemma 4.1's square of side ``pi r / 2`` for each ``pi / 2``
   of geodesic distance, then the kite ``ABCDE`` (``AB = DA = x r``,
   ``BC = CD = pi r / 2``, right angles at B and D) with ``x`` the root of
   Lemma 4.1's ``f(x) = 2x - 2 atan(2x / pi) = l`` for the remaining distance
   ``l < pi / 2`` (Step 2B); each figure is turned so that its net motion
   points along the geodesic to ``u1^f``;
3. the angle of contact is corrected by ``delta = psi^f - psi~`` with two
   latitude-circle loops (Step 3'): the sphere rolls once round a circle of
   angular radius ``rho`` through the contact point, ``cos rho = |delta| / (4 pi)``
   (each loop turns the plane heading by ``tau = -delta / 2`` and changes psi by
   ``-tau``, Prop. 4.4), the second loop started heading back so that the plane
   curve closes.  (The thesis' single latitude loop closes on the sphere but
   not on the plane: its plane image is an arc of turning ``2 pi sin u1``; see
   ``docs/thesis-errata.md``.)

:func:`plan_sphere_on_plane` returns a :class:`SpherePlan`: the segments, the
rolling velocity as a function of time (contact-frame components and the
chart-free body angular velocity) and :attr:`SpherePlan.final`, the
configuration reached by *integrating* the general rolling vector fields
(eq. 4.18, :meth:`RollingPair.integrate`) under that rolling velocity -- an
independent check of the closed forms.

>>> import numpy as np
>>> plan = plan_sphere_on_plane([0.1, 0.2, 0.0, 0.0, 0.3], [-0.4, 1.0, 1.0, -0.5, -1.2])
>>> sorted(set(s.step for s in plan.segments))   # a square (2A), a kite (2B), two loops (3)
['1', '2A', '2B', '3']
>>> bool(plan.pair.configuration_error(plan.predicted, plan.target) < 1e-9)
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from scipy.optimize import brentq

from .. import lie
from .._validate import as_positive
from ..contact import ContactCoordinates, angle_of_contact
from ..errors import ValidationError
from ..surfaces import Plane, Sphere
from .pair import RollingPair, wrap_angle

__all__ = [
    "PlaneSegment",
    "SpherePlan",
    "lemma_4_1_f",
    "solve_lemma_4_1",
    "kite",
    "plan_sphere_on_plane",
    "ball_state",
    "ball_configuration",
]

_EZ = np.array([0.0, 0.0, 1.0])
_TINY = 1e-12


def lemma_4_1_f(x: float) -> float:
    """Lemma 4.1's ``f(x) = 2x - 2 atan(2x / pi)`` (rad): the geodesic distance
    the kite of side ``x`` (rad) moves the contact point on the unit sphere."""
    return 2.0 * x - 2.0 * math.atan(2.0 * x / math.pi)


def solve_lemma_4_1(l: float) -> float:
    """The unique root ``x* in [0, pi/2]`` of ``f(x) = l`` (eq. 4.27) for
    ``0 <= l <= pi / 2`` (``f`` is increasing, ``f(0) = 0``, ``f(pi/2) = pi/2``)."""
    if not (0.0 <= l <= math.pi / 2 + 1e-15):
        raise ValidationError("l", f"must lie in [0, pi/2], got {l!r}", value=l)
    if l == 0.0:
        return 0.0
    return brentq(lambda x: lemma_4_1_f(x) - l, 0.0, math.pi / 2, xtol=1e-15, rtol=1e-15)


def kite(x: float) -> list[tuple[float, float]]:
    """The kite ``ABCD`` of Fig. 4.14 on the unit sphere's scale, as legs
    ``(heading, length)`` (rad, rad) from ``A = 0`` heading 0: ``AB = x``,
    ``BC = CD = pi/2``, ``DA = x``, right angles at ``B`` and ``D``
    (``x = pi/2`` is Lemma 4.1's square)."""
    A = np.zeros(2)
    B = np.array([x, 0.0])
    C = np.array([x, math.pi / 2])
    n = C / np.linalg.norm(C)
    D = 2.0 * (B @ n) * n - B  # B mirrored in the diagonal AC
    legs = []
    for P, Q in ((A, B), (B, C), (C, D), (D, A)):
        d = Q - P
        legs.append((math.atan2(d[1], d[0]), float(np.linalg.norm(d))))
    return legs


@dataclass(frozen=True, eq=False)
class PlaneSegment:
    """A constant-curvature piece of the plane path, rolled at speed ``r`` m/s
    (the sphere turns at 1 rad/s).

    ``start`` (2,) m, ``heading`` rad, ``length`` m, ``curvature`` 1/m (left
    turns positive), ``R0`` (3, 3) the sphere's orientation at the start,
    ``t0`` s its start time; ``step`` names the step of Algorithm 4.3.
    """

    step: str
    start: np.ndarray
    heading: float
    length: float
    curvature: float
    R0: np.ndarray
    t0: float
    radius: float

    @property
    def duration(self) -> float:
        return self.length / self.radius

    def state(self, s: float) -> tuple[np.ndarray, np.ndarray, float]:
        """``(centre (2,), R (3, 3), heading)`` after rolling ``s`` m."""
        th, k, r = self.heading, self.curvature, self.radius
        w0 = np.array([-math.sin(th), math.cos(th), 0.0]) / r
        R = lie.rot_z(k * s) @ lie.exp_so3((w0 - k * _EZ) * s) @ self.R0
        if abs(k) * s < 1e-9:
            d = s * np.array([math.cos(th + 0.5 * k * s), math.sin(th + 0.5 * k * s)])
        else:
            d = np.array([math.sin(th + k * s) - math.sin(th), math.cos(th) - math.cos(th + k * s)])
            d /= k
        return self.start + d, R, th + k * s

    def omega_world(self, s: float) -> np.ndarray:
        """The sphere's angular velocity (3,) rad/s in the plane frame at ``s``."""
        h = self.heading + self.curvature * s
        return np.array([-math.sin(h), math.cos(h), 0.0])  # e_z x h * (speed r) / r

    @property
    def end(self) -> tuple[np.ndarray, np.ndarray, float]:
        return self.state(self.length)


def ball_state(pair: RollingPair, p: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(contact point on the plane (2,) m, orientation R (3, 3))`` of the
    sphere at configuration ``p``."""
    g = pair.contact_pose(p)
    return g[:2, 3].copy(), g[:3, :3].copy()


def ball_configuration(
    pair: RollingPair, c: np.ndarray, R: np.ndarray, chart: str | None = None
) -> ContactCoordinates:
    """The contact coordinates of the sphere at plane point ``c`` (2,) with
    orientation ``R`` (3, 3), on the sphere chart ``chart`` if it holds the
    contact point, else on the chart farthest from its boundary."""
    sphere = pair.surface1
    q = R.T @ (-_EZ)
    cand = []
    for ch in sphere.charts:
        if ch.name == "f":
            u = np.array([math.asin(max(-1.0, min(1.0, q[2]))), math.atan2(-q[1], q[0])])
        else:
            u = np.array([math.asin(max(-1.0, min(1.0, q[1]))), math.atan2(q[2], -q[0])])
        pref = 1.0 if (ch.name == chart and ch.contains(u)) else 0.0
        cand.append((pref, ch.margin(u), ch, u))
    _, _, ch, u = max(cand, key=lambda t: (t[0], t[1]))
    frame_f = R @ sphere.geometry(u, ch).frame
    psi = angle_of_contact(frame_f, np.eye(3))
    return ContactCoordinates(u, c, psi, ch.name, "f")


@dataclass(frozen=True, eq=False)
class SpherePlan:
    """An admissible rolling path from ``start`` to ``target`` (Algorithm 4.3).

    ``segments``: the plane path; ``duration`` s; ``predicted``: the
    configuration at the end by the closed forms; :attr:`final`: by integrating
    eq. 4.18 under :meth:`omega_body`; :attr:`error` their distance to the
    target (:meth:`RollingPair.configuration_error`).  ``x_star`` holds the
    roots of eq. 4.27 used in Step 2B, ``delta_psi`` the Step 3 correction.
    """

    pair: RollingPair
    start: ContactCoordinates
    target: ContactCoordinates
    segments: tuple[PlaneSegment, ...]
    predicted: ContactCoordinates
    x_star: tuple[float, ...] = field(default=())
    delta_psi: float = 0.0

    @property
    def duration(self) -> float:
        return sum(s.duration for s in self.segments)

    @property
    def radius(self) -> float:
        return self.pair.surface1.radius

    def _locate(self, t: float) -> tuple[PlaneSegment, float]:
        if not self.segments:
            raise ValidationError("t", "the plan is empty (start = target)", value=t)
        for seg in self.segments:
            if t <= seg.t0 + seg.duration:
                return seg, max(0.0, t - seg.t0) * seg.radius
        seg = self.segments[-1]
        return seg, seg.length

    def omega_body(self, t: float) -> np.ndarray:
        """The sphere's angular velocity relative to the plane in its own body
        frame (3,) rad/s at time ``t`` (s) -- the chart-free rolling velocity."""
        seg, s = self._locate(t)
        R = seg.state(s)[1]
        return R.T @ seg.omega_world(s)

    def configuration(self, t: float) -> ContactCoordinates:
        """The closed-form configuration at time ``t`` (s)."""
        seg, s = self._locate(t)
        c, R, _ = seg.state(s)
        return ball_configuration(self.pair, c, R)

    def rolling_velocity(self, t: float) -> np.ndarray:
        """``(w_x, w_y)`` rad/s on the contact frame of :meth:`configuration`
        ``(t)`` (eq. 4.18's inputs; ``w_z = 0``)."""
        c = self.configuration(t)
        F = self.pair.surface1.geometry(c.u_f, c.chart_f).frame
        return (F.T @ self.omega_body(t))[:2]

    def sample(self, n: int = 400) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(t (n,), plane points (n, 2) m, contact points on the sphere (n, 3)
        in its body frame, m)`` along the path, with the segment corners included."""
        ts = [np.array([0.0])]
        per = max(2, int(n) // max(1, len(self.segments)))
        for seg in self.segments:
            ts.append(seg.t0 + np.linspace(0.0, seg.duration, per)[1:])
        t = np.concatenate(ts)
        plane = np.empty((t.size, 2))
        ball = np.empty((t.size, 3))
        for i, ti in enumerate(t):
            seg, s = self._locate(float(ti))
            c, R, _ = seg.state(s)
            plane[i] = c
            ball[i] = self.radius * (R.T @ (-_EZ))
        return t, plane, ball

    @cached_property
    def final(self) -> ContactCoordinates:
        """The configuration reached by integrating the rolling vector fields
        (eq. 4.18) from ``start`` under :meth:`omega_body`, segment by segment."""
        p = self.start
        for seg in self.segments:
            if seg.duration <= 0.0:
                continue
            tr = self.pair.integrate(p, self.omega_body, (seg.t0, seg.t0 + seg.duration),
                                     body=True, rtol=1e-10, atol=1e-11)
            p = tr.final
        return p

    @property
    def error(self) -> float:
        """:meth:`RollingPair.configuration_error` of :attr:`final` and ``target``."""
        return self.pair.configuration_error(self.final, self.target)


def _roll(segments: list, step: str, c, R, heading, length, curvature, radius, t):
    seg = PlaneSegment(step, np.asarray(c, float).copy(), float(heading), float(length),
                       float(curvature), R.copy(), t, radius)
    segments.append(seg)
    c2, R2, _ = seg.end
    return c2, R2, t + seg.duration


def _figure_holonomy(legs: list[tuple[float, float]]) -> np.ndarray:
    """The rotation ``H`` (``R_end = H R_start``) of rolling the polygon ``legs``
    (headings, lengths in units of the sphere's radius)."""
    H = np.eye(3)
    for h, L in legs:
        a = np.array([-math.sin(h), math.cos(h), 0.0])
        H = lie.exp_so3(a * L) @ H  # length L in radians of the unit-scaled figure
    return H


def plan_sphere_on_plane(p0: Any, pf: Any, radius: float = 1.0) -> SpherePlan:
    """Algorithm 4.3: an admissible path for a sphere of ``radius`` (m) rolling
    on the plane from ``p0`` to ``pf``.

    ``p0``, ``pf``: :class:`~gforce.contact.ContactCoordinates` of
    ``RollingPair(Sphere(radius), Plane())`` (``u1`` on a sphere chart, rad;
    ``u2`` on the plane, m; ``psi`` rad) or 5-vectors on the first charts.
    Every target is reachable (Ex. 4.4).  See the module documentation.
    """
    r = as_positive(radius, "radius")
    pair = RollingPair(Sphere(r), Plane())
    start = pair.as_coordinates(p0)
    target = pair.as_coordinates(pf)
    c, R = ball_state(pair, start)
    cf, Rf = ball_state(pair, target)
    segs: list[PlaneSegment] = []
    t = 0.0
    # Step 1: the straight line u2^0 -> u2^f
    d = cf - c
    L = float(np.linalg.norm(d))
    if L > _TINY * r:
        c, R, t = _roll(segs, "1", c, R, math.atan2(d[1], d[0]), L, 0.0, r, t)
    c = cf.copy()  # exact arrival (the line's end agrees to rounding)
    # Step 2: plane-closed bracket motions to u1^f
    b_f = Rf.T @ (-_EZ)  # the target contact point on the unit sphere, body frame
    xs: list[float] = []
    for _ in range(4):
        q = R @ b_f  # where the target point is now, plane frame
        dist = math.atan2(math.hypot(q[0], q[1]), float(-q[2]))  # accurate near 0 and pi
        if dist < 1e-13:
            break
        x = math.pi / 2 if dist >= math.pi / 2 else solve_lemma_4_1(dist)
        legs = kite(x)
        H0 = _figure_holonomy(legs)
        m = H0.T @ (-_EZ)  # where the canonical figure moves the contact point
        phi = math.atan2(q[1], q[0]) - math.atan2(m[1], m[0]) if dist < math.pi - 1e-12 else 0.0
        xs.append(x)
        for h, ln in legs:
            c, R, t = _roll(segs, "2A" if x == math.pi / 2 else "2B", c, R, h + phi, ln * r,
                            0.0, r, t)
        c = cf.copy()
    # Step 3: two latitude loops turn psi by delta with both curves closed
    psi_now = ball_configuration(pair, c, R, target.chart_f).psi  # psi on the target's chart
    delta = float(wrap_angle(target.psi - psi_now))
    if abs(delta) > 1e-13:
        tau = -0.5 * delta  # plane turning of each loop; each changes psi by -tau
        cos_rho = abs(tau) / (2.0 * math.pi)
        sin_rho = math.sqrt(1.0 - cos_rho * cos_rho)
        kappa = math.copysign(cos_rho / (r * sin_rho), tau)  # 1/(r tan rho), signed
        length = 2.0 * math.pi * r * sin_rho  # one full loop on the sphere
        h0 = 0.0
        c, R, t = _roll(segs, "3", c, R, h0, length, kappa, r, t)
        c, R, t = _roll(segs, "3", c, R, h0 + math.pi, length, kappa, r, t)
        c = cf.copy()
    predicted = ball_configuration(pair, c, R, target.chart_f)
    return SpherePlan(pair, start, target, tuple(segs), predicted, tuple(xs), delta)
