"""Two bodies rolling on each other: the configuration space of contact and the
rolling vector fields (thesis §4.4.1, eqs. 4.17–4.19).

:class:`RollingPair` ``(surface1, surface2)``: obj1 (e.g. a fingertip, the
*finger* of :mod:`gforce.contact`) rolls on obj2 (the *object*).  A contact
configuration is ``p = (u1, u2, psi)`` (Def. 4.5) on a pair of charts, held as
a :class:`~gforce.contact.ContactCoordinates` (``u_f = u1``, ``u_o = u2``); a
plain 5-vector means the first chart of each surface.

Rolling (eq. 4.17: ``v = 0``, ``w_z = 0``) turns Montana's equations
(Theorem 3.1) into ``p_dot = X1(p) w_x + X2(p) w_y`` (eq. 4.18) with::

    X1 = [M1^-1; M2^-1 R_psi; T1 + T2 R_psi] (K1 + R_psi K2 R_psi)^-1 [0; 1]
    X2 = [M1^-1; M2^-1 R_psi; T1 + T2 R_psi] (K1 + R_psi K2 R_psi)^-1 [-1; 0]

(eq. 4.19 as corrected: the thesis prints the middle block as ``M2^-1``; the
``R_psi`` is needed, see Ex. 4.4's own eq. 4.22 and ``docs/thesis-errata.md``).
``(w_x, w_y)`` are the components of obj1's angular velocity relative to obj2
on the x, y axes of obj1's contact frame, rad/s.

The fields are evaluated on Taylor jets (:mod:`gforce.rolling.surface_jets`),
so :meth:`~gforce.rolling.brackets.DriftlessSystem.lie_bracket` and
:meth:`~gforce.rolling.brackets.DriftlessSystem.accessibility` are exact to
rounding.  :meth:`RollingPair.integrate` follows a rolling motion, switching
charts (:func:`gforce.contact.rechart`) before a chart ends.

>>> import numpy as np
>>> from gforce.surfaces import Plane, Sphere
>>> ball = RollingPair(Sphere(1.0), Plane())                  # Ex. 4.4
>>> X = ball.vector_fields([0.2, 0.0, 0.0, 0.0, 0.0])
>>> bool(np.allclose(X[:, 0], [0, 1 / np.cos(0.2), 0, -1, -np.tan(0.2)]))
True
>>> A = ball.accessibility([0.2, 0.1, 0.0, 0.0, 0.3])     # Algorithm 4.2, depth 3
>>> A.rank, round(abs(float(np.linalg.det(A.matrix) * np.cos(0.2))), 12)  # det = sec u1
(5, 1.0)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from .. import contact as _contact
from .._validate import as_vector
from ..contact import ContactCoordinates
from ..errors import ShapeError, SurfaceError, ValidationError
from ..surfaces import Chart, Surface
from . import jets as jt
from .brackets import DriftlessSystem
from .jets import Jet
from .plain_fields import (
    check_relative_curvature,
    forms_batch_closed,
    plain_geometry,
    rolling_fields_plain,
)
from .surface_jets import Forms, forms, forms_batch, forms_value, plain_stack

__all__ = [
    "RollingPair",
    "RollingDisk",
    "RollingTrajectory",
    "rolling_fields",
    "wrap_angle",
]


def wrap_angle(a: Any) -> Any:
    """``a`` wrapped into ``(-pi, pi]`` (rad)."""
    return -np.remainder(-np.asarray(a, dtype=float) + math.pi, 2 * math.pi) + math.pi


# ---------------------------------------------------------------------------
# The mathematics: eq. 4.19 on jets (works for plain values through order-0 jets)
# ---------------------------------------------------------------------------


def rolling_fields(f1: Forms, f2: Forms, psi: Jet | float) -> tuple[Any, Any]:
    """The rolling vector fields ``[X1 X2]`` (*batch, 5, 2) (eq. 4.19, corrected)
    and the relative curvature form ``K1 + R_psi K2 R_psi`` (*batch, 2, 2), 1/m.

    ``f1``, ``f2``: the forms ``M`` (2, 2) m, ``K`` (2, 2) 1/m, ``T`` (2,) 1/m of
    obj1 and obj2 at the contact, either jets over the same variables as
    ``psi`` (rad) or, for a float ``psi``, plain arrays (the fast path).
    """
    jet = isinstance(psi, Jet)
    c, s = (jt.cos(psi), jt.sin(psi)) if jet else (np.cos(psi), np.sin(psi))
    stack = jt.stack if jet else plain_stack
    p, q, r = f2.K[..., 0, 0], f2.K[..., 0, 1], f2.K[..., 1, 1]
    cc, ss, cs = c * c, s * s, c * s
    a11 = f1.K[..., 0, 0] + cc * p - 2.0 * cs * q + ss * r
    a12 = f1.K[..., 0, 1] + cs * (r - p) + (ss - cc) * q
    a22 = f1.K[..., 1, 1] + ss * p + 2.0 * cs * q + cc * r
    inv_det = 1.0 / (a11 * a22 - a12 * a12)
    # (K1 + K~2)^-1 [0, 1] and (K1 + K~2)^-1 [-1, 0]
    g = ((-a12 * inv_det, a11 * inv_det), (-a22 * inv_det, a12 * inv_det))
    M1, M2 = f1.M, f2.M
    i11, i22 = 1.0 / M1[..., 0, 0], 1.0 / M1[..., 1, 1]
    j11, j22 = 1.0 / M2[..., 0, 0], 1.0 / M2[..., 1, 1]
    i12 = -M1[..., 0, 1] * i11 * i22
    j12 = -M2[..., 0, 1] * j11 * j22
    cols = []
    for g0, g1 in g:
        h0, h1 = c * g0 - s * g1, -s * g0 - c * g1  # R_psi g
        du1 = (i11 * g0 + i12 * g1, i22 * g1)
        du2 = (j11 * h0 + j12 * h1, j22 * h1)
        dpsi = f1.T[..., 0] * g0 + f1.T[..., 1] * g1 + f2.T[..., 0] * h0 + f2.T[..., 1] * h1
        cols.append(stack([du1[0], du1[1], du2[0], du2[1], dpsi], axis=-1))
    Krel = stack([stack([a11, a12], -1), stack([a12, a22], -1)], -2)
    return stack(cols, axis=-1), Krel


@lru_cache(maxsize=32)
def _embed_table(order: int, first: int) -> np.ndarray:
    """Indices of the 2-variable monomials among the 5-variable ones, the two
    variables placed at ``first``, ``first + 1``."""
    s2, s5 = jt.jet_space(2, order), jt.jet_space(5, order)
    idx = np.empty(s2.ncoef, dtype=int)
    for k, (e0, e1) in enumerate(s2.monomials):
        e = [0] * 5
        e[first], e[first + 1] = int(e0), int(e1)
        idx[k] = s5.index[tuple(e)]
    return idx


def _embed(f: Forms, order: int, first: int) -> Forms:
    idx = _embed_table(order, first)
    s5 = jt.jet_space(5, order)

    def one(x: Jet) -> Jet:
        c = np.zeros(x.c.shape[:-1] + (s5.ncoef,))
        c[..., idx] = x.c
        return Jet(c, s5)

    return Forms(one(f.M), one(f.K), one(f.T))


# ---------------------------------------------------------------------------
# Trajectories
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RollingTrajectory:
    """A rolling motion: times ``t`` (k,) s, coordinates ``p`` (k, 5) and the
    charts ``charts[i] = (chart1, chart2)`` each sample is on."""

    t: np.ndarray
    p: np.ndarray
    charts: tuple[tuple[str, str], ...]
    switches: tuple[float, ...] = field(default=())

    @property
    def final(self) -> ContactCoordinates:
        """The last configuration."""
        c1, c2 = self.charts[-1]
        return ContactCoordinates.from_vector(self.p[-1], c1, c2)

    def configuration(self, i: int) -> ContactCoordinates:
        """Sample ``i`` as :class:`~gforce.contact.ContactCoordinates`."""
        c1, c2 = self.charts[i]
        return ContactCoordinates.from_vector(self.p[i], c1, c2)


# ---------------------------------------------------------------------------
# The pair
# ---------------------------------------------------------------------------


class RollingPair(DriftlessSystem):
    """obj1 (``surface1``) rolling on obj2 (``surface2``) (§4.4).

    ``dim = 5`` (``p = (u1, u2, psi)``), ``inputs = 2`` (``w_x, w_y``).
    Configurations are :class:`~gforce.contact.ContactCoordinates` or 5-vectors
    (first charts).  Coordinates outside their chart raise
    :class:`~gforce.errors.SurfaceError`; a singular relative curvature form
    raises :class:`~gforce.errors.SingularContactGeometry`.
    """

    dim = 5
    inputs = 2

    def __init__(self, surface1: Surface, surface2: Surface) -> None:
        for name, s in (("surface1", surface1), ("surface2", surface2)):
            if not isinstance(s, Surface):
                raise SurfaceError(name, f"expected a Surface, got {type(s).__name__}", value=s)
        self.surface1 = surface1
        self.surface2 = surface2

    def __repr__(self) -> str:
        return f"RollingPair({self.surface1!r}, {self.surface2!r})"

    # -- configurations -------------------------------------------------------
    def configuration(
        self, u1: Any, u2: Any, psi: float, chart1: str | None = None, chart2: str | None = None
    ) -> ContactCoordinates:
        """A checked configuration ``(u1, u2, psi)`` on the named charts."""
        c = ContactCoordinates(u1, u2, psi, chart1, chart2)
        self._base(c)
        return c

    def as_coordinates(self, p: Any) -> ContactCoordinates:
        """``p`` (ContactCoordinates or 5-vector) as checked ContactCoordinates."""
        x, (c1, c2) = self._base(p)
        return ContactCoordinates.from_vector(x, c1.name, c2.name)

    def _base(self, p: Any) -> tuple[np.ndarray, tuple[Chart, Chart]]:
        if isinstance(p, ContactCoordinates):
            x, n1, n2 = p.as_vector(), p.chart_f, p.chart_o
        else:
            x, n1, n2 = as_vector(p, "p", 5), None, None
        c1 = self._chart(self.surface1, n1, "chart1")
        c2 = self._chart(self.surface2, n2, "chart2")
        for k, (c, s, who) in enumerate(((c1, self.surface1, "u1"), (c2, self.surface2, "u2"))):
            u = x[2 * k : 2 * k + 2]
            if not c.contains(u):
                raise SurfaceError(
                    "p",
                    f"{who} = {u.tolist()} is outside the domain {list(c.lower)} < u < "
                    f"{list(c.upper)} of chart {c.name!r} of {type(s).__name__}",
                    index=2 * k,
                    value=u,
                )
        return x, (c1, c2)

    @staticmethod
    def _chart(s: Surface, name: str | None, arg: str) -> Chart:
        try:
            return s.chart(name)
        except SurfaceError as e:
            raise SurfaceError(arg, str(e).split(": ", 1)[-1], value=name) from None

    # -- the vector fields ------------------------------------------------------
    def fields_jet(self, P: Jet, context: Any = None) -> Jet:
        """``[X1 X2]`` (*batch, 5, 2) on the coordinate jet ``P`` (*batch, 5)
        (``P`` must be :func:`~gforce.rolling.jets.variables` of the base point)."""
        X, _ = self._fields_and_krel(P, context)
        return X

    def _fields_and_krel(self, P: Jet, context: Any) -> tuple[Jet, Jet]:
        c1, c2 = context if context is not None else (self.surface1.charts[0],
                                                      self.surface2.charts[0])
        x0 = P.value
        N = P.order
        f1 = _embed(forms(self.surface1, c1, x0[..., 0:2], N), N, 0)
        f2 = _embed(forms(self.surface2, c2, x0[..., 2:4], N), N, 2)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            X, Krel = rolling_fields(f1, f2, P[..., 4])
        self._check_krel(Krel.value, x0)
        return X, Krel

    @staticmethod
    def _check_krel(K: np.ndarray, x0: np.ndarray) -> None:
        K = K.reshape(-1, 2, 2)
        h = 0.5 * (K[:, 0, 0] + K[:, 1, 1])
        g = np.sqrt(0.25 * (K[:, 0, 0] - K[:, 1, 1]) ** 2 + K[:, 0, 1] ** 2)
        ev = np.stack([h - g, h + g], axis=1)  # eigenvalues of the symmetric 2x2
        big = np.abs(ev).max(axis=1)
        small = np.abs(ev).min(axis=1)
        bad = ~(small > np.maximum(1e-10 * big, 1e-9))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            check_relative_curvature(float(ev[i, 0]), float(ev[i, 1]),
                                     np.asarray(x0).reshape(-1, 5)[i])

    def fields_value(self, x: np.ndarray, ctx: tuple[Chart, Chart]) -> np.ndarray:
        """``X(p)`` (5, 2) at one configuration ``x`` (5,) on the charts ``ctx``:
        the plain-array fast path of the integrators (no chart-domain check)."""
        return self.fields_and_frame(x, ctx)[0]

    def fields_and_frame(self, x: np.ndarray, ctx: tuple[Chart, Chart]) -> tuple[np.ndarray,
                                                                               np.ndarray]:
        """``(X (5, 2), obj1's Gauss frame (3, 3))`` at ``x`` (5,): the fast path, on
        plain floats (:mod:`gforce.rolling.plain_fields`)."""
        try:
            gf = plain_geometry(self.surface1, ctx[0], x[0:2])
            go = plain_geometry(self.surface2, ctx[1], x[2:4])
            return rolling_fields_plain(gf, go, float(x[4])), gf.frame
        except ZeroDivisionError:  # a degenerate chart point: the array path's inf/nan
            pass
        f1, frame = forms_value(self.surface1, ctx[0], x[0:2])
        f2, _ = forms_value(self.surface2, ctx[1], x[2:4])
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            X, Krel = rolling_fields(f1, f2, float(x[4]))
        self._check_krel(Krel, x)
        return X, frame

    def fields_batch(self, P: np.ndarray, ctx: tuple[Chart, Chart]) -> np.ndarray:
        """``X(p)`` for a batch of configurations ``P`` (B, 5) on the charts
        ``ctx``: shape (B, 5, 2), plain arrays (no chart-domain check)."""
        P = np.asarray(P, dtype=float)
        f1 = forms_batch_closed(self.surface1, ctx[0], P[:, 0:2])
        f2 = forms_batch_closed(self.surface2, ctx[1], P[:, 2:4])
        f1 = forms_batch(self.surface1, ctx[0], P[:, 0:2]) if f1 is None else f1
        f2 = forms_batch(self.surface2, ctx[1], P[:, 2:4]) if f2 is None else f2
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            X, Krel = rolling_fields(f1, f2, P[:, 4])
        self._check_krel(Krel, P)
        return X

    def relative_curvature(self, p: Any) -> np.ndarray:
        """``K1 + R_psi K2 R_psi`` (2, 2) 1/m at ``p``."""
        x, ctx = self._base(p)
        c1, c2 = ctx
        f1 = forms(self.surface1, c1, x[0:2], 0)
        f2 = forms(self.surface2, c2, x[2:4], 0)
        sp = jt.jet_space(2, 0)
        return rolling_fields(f1, f2, jt.constant(x[4], sp))[1].value

    # -- chart switching ----------------------------------------------------------
    def rechart(self, p: Any) -> ContactCoordinates:
        """The same contact on the charts farthest from their boundaries
        (:func:`gforce.contact.rechart`)."""
        c = self.as_coordinates(p)
        return _contact.rechart(self.surface1, self.surface2, c)

    def chart_margin(self, p: Any) -> float:
        """Coordinate distance from ``p`` to the nearest chart boundary of a
        surface that has another chart to switch to (inf if none)."""
        x, (c1, c2) = self._base(p)
        m = math.inf
        if len(self.surface1.charts) > 1:
            m = min(m, c1.margin(x[0:2]))
        if len(self.surface2.charts) > 1:
            m = min(m, c2.margin(x[2:4]))
        return m

    def contact_pose(self, p: Any) -> np.ndarray:
        """Pose (4, 4) of obj1 in obj2's frame for which they touch at ``p``."""
        return _contact.contact_pose(self.surface1, self.surface2, self.as_coordinates(p))

    def configuration_error(self, p: Any, q: Any) -> float:
        """A chart-free distance between two configurations: the largest of the
        contact-point distances on each surface (m) and the rotation angle (rad)
        between the relative poses of the bodies (``|psi_p - psi_q|`` wrapped,
        when the points agree).  Works across charts."""
        cp, cq = self.as_coordinates(p), self.as_coordinates(q)
        s1, s2 = self.surface1, self.surface2
        d1 = float(np.linalg.norm(s1.point(cp.u_f, cp.chart_f) - s1.point(cq.u_f, cq.chart_f)))
        d2 = float(np.linalg.norm(s2.point(cp.u_o, cp.chart_o) - s2.point(cq.u_o, cq.chart_o)))
        # with the points equal, the poses differ by a turn about the normal: |d psi|
        gp = _contact.contact_pose(s1, s2, cp)
        gq = _contact.contact_pose(s1, s2, cq)
        dR = gp[:3, :3].T @ gq[:3, :3]
        sk = 0.5 * np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]])
        ang = math.atan2(float(np.linalg.norm(sk)), 0.5 * (float(np.trace(dR)) - 1.0))
        return max(d1, d2, ang)

    # -- following a rolling motion -----------------------------------------------
    def integrate(
        self,
        p0: Any,
        control: Callable[[float], Any],
        t_span: tuple[float, float],
        *,
        body: bool = False,
        rtol: float = 1e-11,
        atol: float = 1e-12,
        max_step: float = math.inf,
        switch_margin: float = 0.2,
        max_evaluations: int = 200_000,
    ) -> RollingTrajectory:
        """Integrate ``p_dot = X1 w_x + X2 w_y`` from ``p0`` over ``t_span`` (s).

        ``control(t)`` gives the rolling velocity: with ``body=False`` the
        contact-frame components ``(w_x, w_y)`` rad/s (the thesis' inputs, on
        the charts of ``p0``; no chart switching, since the contact frame depends
        on the chart); with ``body=True`` obj1's angular velocity relative to obj2
        in obj1's body frame, (3,) rad/s -- chart-free, so charts are switched
        (:meth:`rechart`) whenever a coordinate comes within ``switch_margin`` of
        its chart's boundary.  A normal component of the body angular velocity is
        spin (``psi_dot += w_z``, Def. 3.9).  A motion that runs into the end
        of a chart it cannot leave, or needs more than ``max_evaluations`` field
        evaluations, raises :class:`~gforce.errors.SurfaceError`.
        """
        c = self.as_coordinates(p0)
        t0, t1 = (float(t_span[0]), float(t_span[1]))
        if not (math.isfinite(t0) and math.isfinite(t1) and t1 >= t0):
            raise ValidationError("t_span", f"need finite t0 <= t1, got {t_span!r}", value=t_span)
        ts, ps, chs, sw = [np.array([t0])], [c.as_vector()[None, :]], [(c.chart_f, c.chart_o)], []
        while True:
            x0, ctx = self._base(c)
            charts = (ctx[0].name, ctx[1].name)
            if body and self.chart_margin(c) < switch_margin:
                c2 = self.rechart(c)
                if self.chart_margin(c2) > self.chart_margin(c):
                    c = c2
                    x0, ctx = self._base(c)
                    charts = (ctx[0].name, ctx[1].name)
                    sw.append(ts[-1][-1])
            rhs = self._rhs(control, ctx, body, max_evaluations)
            events = []
            if body:
                ev = self._margin_event(ctx, switch_margin / 2)
                if ev is not None:
                    events.append(ev)
            t_start = float(ts[-1][-1])
            if t_start >= t1:
                break
            try:
                sol = solve_ivp(rhs, (t_start, t1), x0, method="DOP853", rtol=rtol, atol=atol,
                                events=events or None, max_step=max_step)
            except SurfaceError as e:
                raise SurfaceError("p", f"the motion left the charts: {e}") from None
            ts.append(sol.t[1:])
            ps.append(sol.y[:, 1:].T)
            chs.extend([charts] * (sol.t.size - 1))
            c = ContactCoordinates.from_vector(sol.y[:, -1], *charts)
            if sol.status == 1 and sol.t[-1] < t1:
                c2 = self.rechart(c)
                if self.chart_margin(c2) <= self.chart_margin(c):
                    raise SurfaceError(
                        "p", f"the motion reaches the end of every chart at t = {sol.t[-1]:.6g} s",
                        value=sol.y[:, -1],
                    )
                c = c2
                sw.append(float(sol.t[-1]))
                ts.append(np.array([sol.t[-1]]))
                ps.append(c.as_vector()[None, :])
                chs.append((c.chart_f, c.chart_o))
                continue
            if sol.status < 0:
                raise SurfaceError("p", f"integration failed: {sol.message}")
            break
        return RollingTrajectory(np.concatenate(ts), np.vstack(ps), tuple(chs), tuple(sw))

    def _rhs(self, control, ctx, body: bool, budget: int):
        count = [0]

        def rhs(t: float, x: np.ndarray) -> np.ndarray:
            count[0] += 1
            if count[0] > budget:
                raise SurfaceError(
                    "p", f"the motion needs more than {budget} evaluations by t = {t:.6g} s "
                    f"(it approaches the end of a chart or a singularity at p = {x.tolist()})",
                    value=x)
            if not body and not (ctx[0].contains(x[0:2]) and ctx[1].contains(x[2:4])):
                raise SurfaceError("p", f"the motion leaves the charts {ctx[0].name!r}, "
                                   f"{ctx[1].name!r} at t = {t:.6g} s: p = {x.tolist()}", value=x)
            X, fr = self.fields_and_frame(x, ctx)
            w = np.asarray(control(t), dtype=float)
            if body:
                if w.shape != (3,):
                    raise ShapeError("control", f"expected (3,) with body=True, got {w.shape}")
                wc = fr.T @ w
                out = X @ wc[:2]
                out[4] += wc[2]
                return out
            if w.shape != (2,):
                raise ShapeError("control", f"expected (2,) rolling velocity, got {w.shape}")
            return X @ w

        return rhs

    def _margin_event(self, ctx, margin: float):
        c1, c2 = ctx
        multi1 = len(self.surface1.charts) > 1
        multi2 = len(self.surface2.charts) > 1
        if not (multi1 or multi2):
            return None

        def ev(t: float, x: np.ndarray) -> float:
            m = math.inf
            if multi1:
                m = min(m, c1.margin(x[0:2]))
            if multi2:
                m = min(m, c2.margin(x[2:4]))
            return m - margin

        ev.terminal = True  # type: ignore[attr-defined]
        ev.direction = -1  # type: ignore[attr-defined]
        return ev


class RollingDisk(DriftlessSystem):
    """The thin disk of radius ``radius`` (m) rolling upright on the plane
    (Ex. 3.7, eq. 3.35; Ex. 4.6).

    ``p = (u1, u2, v2, psi)``: the angle ``u1`` of the contact point on the
    disk, the contact point ``(u2, v2)`` on the plane (m) and the heading
    ``psi`` (rad).  Inputs ``(w_y, w_z)``: rolling about the disk's axle
    ("driving", ``X1 = (-1, -r cos psi, r sin psi, 0)``) and spinning about the
    normal ("steering", ``X2 = (0, 0, 0, 1)``).
    """

    dim = 4
    inputs = 2

    def __init__(self, radius: float = 1.0) -> None:
        r = float(radius)
        if not (math.isfinite(r) and r > 0.0):
            raise ValidationError("radius", f"must be positive and finite, got {radius!r}",
                                  value=radius)
        self.radius = r

    def fields_jet(self, P: Jet, context: Any = None) -> Jet:
        psi = P[..., 3]
        sp = P.space
        one = jt.constant(np.ones(psi.shape), sp)
        zero = jt.constant(np.zeros(psi.shape), sp)
        r = self.radius
        X1 = jt.stack([-one, -r * jt.cos(psi), r * jt.sin(psi), zero], axis=-1)
        X2 = jt.stack([zero, zero, zero, one], axis=-1)
        return jt.stack([X1, X2], axis=-1)

    def __repr__(self) -> str:
        return f"RollingDisk({self.radius!r})"
