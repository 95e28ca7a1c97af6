"""Path lifting and holonomy of rolling (thesis Prop. 4.3, Cor. 4.1, Prop. 4.4).

A curve ``u1(t)`` on obj1's surface determines the whole rolling motion
(Prop. 4.3): the contact point on obj2 and the angle of contact follow from
eq. 4.24, and the rolling velocity from eq. 4.23::

    [-w_y, w_x] = (K1 + K~2) M1 u1_dot                                 (4.23)
    u2_dot = M2^-1 R_psi M1 u1_dot,  psi_dot = (T1 + T2 R_psi) M1 u1_dot  (4.24)

and likewise a curve ``u2(t)`` on obj2 (Cor. 4.1, eq. 4.25)::

    u1_dot = M1^-1 R_psi M2 u2_dot,  psi_dot = (T1 R_psi + T2) M2 u2_dot  (4.25)

(``R_psi`` is its own inverse; ``M1 u1_dot = R_psi M2 u2_dot`` says the contact
point moves with one velocity on both tangent planes.)

When obj2 is flat (``T2 = 0``) and ``u1`` is a closed curve, the net change
``delta psi`` of the angle of contact is minus the holonomy of the loop
(Prop. 4.4): ``-delta psi = iint_R k dA`` **modulo 2 pi**, ``R`` the region to
the left of the loop (the loop positively oriented about the outward normal,
i.e. counter-clockwise in a right-handed chart).  :func:`curvature_integral`
computes the right-hand side by quadrature, independently of the lift.

>>> import numpy as np
>>> from gforce.surfaces import Plane, Sphere
>>> from gforce.rolling import RollingPair
>>> pair = RollingPair(Sphere(1.0), Plane())
>>> loop = circle_loop([0.4, 0.2], 0.3)       # a small loop in the sphere's chart
>>> tr = lift_curve(pair, loop, [0.7, 0.2, 0.0, 0.0, 0.0], (0.0, 2 * np.pi))
>>> dpsi = tr.p[-1, 4] - tr.p[0, 4]
>>> k = curvature_integral(pair.surface1, [0.4, 0.2], lambda th: 0.3 + 0 * th)
>>> bool(abs(np.remainder(-dpsi - k + np.pi, 2 * np.pi) - np.pi) < 1e-8)
True
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from .._validate import as_array, as_bool, as_int, as_real, as_vector
from ..errors import SurfaceError, ValidationError
from ..surfaces import Surface
from .pair import RollingPair, RollingTrajectory, rolling_fields
from .surface_jets import Forms, forms_value

__all__ = [
    "Curve",
    "lift_rates",
    "rolling_velocity",
    "lift_curve",
    "circle_loop",
    "curvature_integral",
]

Curve = Callable[[float], tuple[Any, Any]]
"""A chart curve: ``t -> (u(t) (2,), du/dt (2,))``."""


def _R(psi: float) -> np.ndarray:
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s], [-s, -c]])


def lift_rates(
    f1: Forms, f2: Forms, psi: float, du: np.ndarray, on: int
) -> tuple[np.ndarray, float]:
    """Rates of the lifted coordinates: for a curve on obj1 (``on = 1``)
    ``(u2_dot, psi_dot)`` by eq. 4.24; on obj2 (``on = 2``) ``(u1_dot, psi_dot)``
    by eq. 4.25.  ``f1``, ``f2``: plain-array forms; ``du`` (2,) chart rate."""
    R = _R(psi)
    if on == 1:
        v = f1.M @ du  # the contact point's velocity in obj1's contact frame, m/s
        return np.linalg.solve(f2.M, R @ v), float(f1.T @ v + f2.T @ (R @ v))
    v = f2.M @ du
    return np.linalg.solve(f1.M, R @ v), float(f1.T @ (R @ v) + f2.T @ v)


def rolling_velocity(f1: Forms, f2: Forms, psi: float, du1: np.ndarray) -> np.ndarray:
    """The rolling velocity ``(w_x, w_y)`` rad/s that moves the contact at
    ``u1_dot`` (2,) on obj1: eq. 4.23, ``[-w_y, w_x] = (K1 + K~2) M1 u1_dot``."""
    Krel = rolling_fields(f1, f2, psi)[1]
    a = Krel @ (f1.M @ du1)
    return np.array([a[1], -a[0]])


def lift_curve(
    pair: RollingPair,
    curve: Curve,
    p0: Any,
    t_span: tuple[float, float],
    *,
    on: int = 1,
    rtol: float = 1e-11,
    atol: float = 1e-12,
    n_out: int = 200,
    max_evals: int = 200_000,
) -> RollingTrajectory:
    """The lift of a chart curve on obj1 (``on = 1``, Prop. 4.3) or obj2
    (``on = 2``, Cor. 4.1) through ``p0``: the admissible rolling motion whose
    contact point follows ``curve`` (on ``p0``'s chart of that surface).

    ``curve(t)`` returns ``(u, du/dt)``; ``u(t_span[0])`` must be ``p0``'s
    coordinate on that surface (checked to 1e-9).  Returns the trajectory
    sampled at ``n_out`` times; ``u`` on the curve's surface is taken from the
    curve itself, the others are integrated.  ``rtol``, ``atol``: the integrator's
    tolerances; more than ``max_evals`` right-hand-side evaluations (a span far longer
    than the curve's scale) raise :class:`~gforce.errors.ValidationError`.
    """
    if not isinstance(pair, RollingPair):
        raise ValidationError("pair", f"expected a RollingPair, got {type(pair).__name__}",
                              value=pair)
    if not callable(curve):
        raise ValidationError("curve", f"expected a callable t -> (u, du/dt), got "
                              f"{type(curve).__name__}", value=curve)
    on = as_int(on, "on", lo=1, hi=2)
    n = as_int(n_out, "n_out", lo=2, hi=10**6)
    rtol = as_real(rtol, "rtol", lo=0.0, hi=1.0, lo_open=True)
    atol = as_real(atol, "atol", lo=0.0, lo_open=True)
    budget = as_int(max_evals, "max_evals", lo=1)
    x0, ctx = pair._base(p0)
    t0, t1 = (float(t) for t in as_array(t_span, "t_span", (2,)))
    if not t1 > t0:
        raise ValidationError("t_span", f"need t0 < t1, got {t_span!r}", value=t_span)
    k = 0 if on == 1 else 2  # where the given curve sits in p
    o = 2 if on == 1 else 0  # the lifted surface coordinates

    def u_of(t: float) -> tuple[np.ndarray, np.ndarray]:
        out = curve(t)
        if not (isinstance(out, tuple | list) and len(out) == 2):
            raise ValidationError("curve", f"curve(t) must return (u, du/dt), got "
                                  f"{type(out).__name__}", value=out)
        return as_vector(out[0], "curve(t)[0]", 2), as_vector(out[1], "curve(t)[1]", 2)

    u_start, _ = u_of(t0)
    if np.max(np.abs(u_start - x0[k : k + 2])) > 1e-9:
        raise ValidationError(
            "curve",
            f"starts at {u_start.tolist()}, not at p0's u{on} = {x0[k:k + 2].tolist()}",
            value=u_start,
        )

    def state(t: float, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u, du = u_of(t)
        x = np.empty(5)
        x[k : k + 2] = u
        x[o : o + 2] = y[0:2]
        x[4] = y[2]
        return x, du

    evals = [0]

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        evals[0] += 1
        if evals[0] > budget:
            raise ValidationError("t_span", f"the lift over {t_span!r} needs more than "
                                  f"max_evals = {budget} evaluations (stopped at t = {t:.6g})",
                                  value=t_span)
        x, du = state(t, y)
        if not (ctx[0].contains(x[0:2]) and ctx[1].contains(x[2:4])):
            raise SurfaceError(
                "p", f"the lift leaves the charts at t = {t:.6g} s: p = {x.tolist()}", value=x
            )
        f1 = forms_value(pair.surface1, ctx[0], x[0:2])[0]
        f2 = forms_value(pair.surface2, ctx[1], x[2:4])[0]
        d_other, dpsi = lift_rates(f1, f2, float(x[4]), du, on)
        return np.array([d_other[0], d_other[1], dpsi])

    ts = np.linspace(t0, t1, n)
    y0 = np.array([x0[o], x0[o + 1], x0[4]])
    sol = solve_ivp(rhs, (t0, t1), y0, method="DOP853", rtol=rtol, atol=atol, t_eval=ts)
    if sol.status < 0:
        raise ValidationError("curve", f"the lift could not be integrated: {sol.message}")
    P = np.empty((ts.size, 5))
    for i, t in enumerate(ts):
        P[i] = state(t, sol.y[:, i])[0]
    charts = ((ctx[0].name, ctx[1].name),) * ts.size
    return RollingTrajectory(ts, P, charts)


def circle_loop(
    center: Any, radius: float, *, turns: float = 1.0, clockwise: bool = False
) -> Curve:
    """The chart circle ``u(t) = center + radius (cos t, sin t)`` (counter-clockwise
    unless ``clockwise``), starting at ``center + (radius, 0)``; one turn per
    ``2 pi`` of ``t`` (``turns`` scales the speed)."""
    c = as_vector(center, "center", 2)
    r = as_real(radius, "radius", lo=0.0)
    sgn = -1.0 if as_bool(clockwise, "clockwise") else 1.0
    w = as_real(turns, "turns") * sgn

    def curve(t: float) -> tuple[np.ndarray, np.ndarray]:
        a = w * t
        return (c + r * np.array([math.cos(a), math.sin(a)]),
                r * w * np.array([-math.sin(a), math.cos(a)]))

    return curve


def curvature_integral(
    surface: Surface,
    center: Any,
    radius: Callable[[np.ndarray], np.ndarray],
    *,
    chart: str | None = None,
    n_theta: int = 96,
    n_rho: int = 24,
) -> float:
    """``iint_R k dA`` (dimensionless) over the star-shaped chart region
    ``R = {center + rho (cos th, sin th): 0 <= rho < radius(th)}``.

    ``k = det K`` is the Gaussian curvature (1/m^2) and ``dA = |det M| du1 du2``
    (m^2).  Gauss–Legendre in ``rho`` (``n_rho`` nodes), the periodic trapezoid
    rule in ``theta`` (``n_theta``): spectrally accurate for smooth data.
    """
    c = as_vector(center, "center", 2)
    ch = surface.chart(chart)
    th = np.linspace(0.0, 2 * math.pi, int(n_theta), endpoint=False)
    R = np.asarray(radius(th), dtype=float) * np.ones_like(th)
    x, wx = np.polynomial.legendre.leggauss(int(n_rho))
    total = 0.0
    for t, r in zip(th, R, strict=True):
        rho = 0.5 * r * (x + 1.0)
        inner = 0.0
        for q, wq in zip(rho, wx, strict=True):
            u = c + q * np.array([math.cos(t), math.sin(t)])
            if not ch.contains(u):
                raise SurfaceError("radius", f"the region leaves chart {ch.name!r} at u = "
                                   f"{u.tolist()}", value=u)
            g = forms_value(surface, ch, u)[0]
            inner += wq * float(np.linalg.det(g.K) * abs(np.linalg.det(g.M))) * q
        total += 0.5 * r * inner
    return total * (2 * math.pi / th.size)
