"""Parametrised surfaces: Gauss frame, metric, curvature and torsion (thesis §3.2).

A :class:`Surface` is the boundary of a rigid body, given in the body's own
frame (metres) by one or more coordinate charts ``f: U -> R^3``, ``u = (u1,
u2)``.  At each ``u`` it yields the thesis' local geometry (Def. 3.5–3.6):

* the **normalised Gauss frame** ``[x y z]`` (eq. 3.5): ``x = f_u1 / |f_u1|``,
  ``z = n`` the **outward** unit normal, ``y = z × x``;
* the **metric tensor** ``M = [x y]^T [f_u1 f_u2]`` (2x2).  For an orthogonal
  right-handed chart this is eq. 3.7's ``diag(|f_u1|, |f_u2|)``; it is upper
  triangular for a non-orthogonal chart and has ``M22 = -|f_u2|`` for a
  left-handed orthogonal one (``f_u1 × f_u2`` inward, e.g. Ex. 3.1's ``f_hat``);
* the **curvature form** ``K = M^-T II M^-1`` (eq. 3.6), ``II_ij = n_ui . f_uj``
  (the sign of Ex. 3.3), so that ``K = [x y]^T [z_u1 z_u2] M^-1`` and a convex
  body has positive ``K`` — the sphere of radius r has ``K = I / r``;
* the **torsion (connection) form** ``T = y^T [x_u1 x_u2] M^-1`` (1x2, Def. 3.6).

These are exactly the quantities of the proof of Theorem 3.1 (eqs. 3.20–3.21:
``[x y z]^T df = [M; 0]``, ``[x y]^T dz = K M``, ``y^T dx = T M``), so the
contact equations in :mod:`gforce.contact` hold for every chart this module
accepts, orthogonal or not, right- or left-handed.

>>> import numpy as np
>>> ball = Sphere(2.0)
>>> g = ball.geometry([0.3, -0.5])
>>> bool(np.allclose(g.K, np.eye(2) / 2.0))
True
>>> bool(np.allclose(g.T, [[0.0, -np.tan(0.3) / 2.0]]))
True
>>> chart, u = ball.locate(ball.point([0.3, -0.5]))
>>> chart, bool(np.allclose(u, [0.3, -0.5]))
('f', True)
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._validate import as_array, as_vector
from .errors import ShapeError, SurfaceError

__all__ = [
    "Chart",
    "SurfaceGeometry",
    "Surface",
    "Plane",
    "Ellipsoid",
    "Sphere",
    "Cylinder",
    "Box",
    "ParametricSurface",
    "first_fundamental_form",
    "second_fundamental_form",
    "outward_normal",
    "gauss_frame",
    "metric_tensor",
    "curvature_form",
    "torsion_form",
    "richardson_derivatives",
]

_INF = math.inf


# ---------------------------------------------------------------------------
# The mathematics: small pure functions of the chart's derivatives.
#   df  (3, 2):    df[:, i]     = d f / d u_i
#   ddf (3, 2, 2): ddf[:, i, j] = d^2 f / d u_i d u_j
# ---------------------------------------------------------------------------


def first_fundamental_form(df: np.ndarray) -> np.ndarray:
    """First fundamental form ``I_u = df^T df`` (2, 2), m^2 (Def. 3.3).

    ``df`` (3, 2) holds the coordinate vector fields ``E_1 = f_u1``,
    ``E_2 = f_u2`` as columns.  The chart is orthogonal where ``I_u`` is diagonal.
    """
    df = np.asarray(df, dtype=float)
    return df.T @ df


def outward_normal(df: np.ndarray, orientation: int = 1) -> np.ndarray:
    """Unit normal (3,) ``orientation * (f_u1 × f_u2) / |f_u1 × f_u2|`` (Def. 3.4).

    ``orientation`` is +1 for a right-handed chart (``f_u1 × f_u2`` points out
    of the body) and -1 for a left-handed one, so the result is the outward
    Gauss map.  Raises :class:`SurfaceError` where ``f_u1 × f_u2 = 0``.
    """
    df = np.asarray(df, dtype=float)
    N = np.cross(df[:, 0], df[:, 1])
    nN = float(np.linalg.norm(N))
    scale = float(np.linalg.norm(df[:, 0]) * np.linalg.norm(df[:, 1]))
    if not nN > 1e-12 * scale or scale == 0.0:
        raise SurfaceError("u", "the chart is singular here (f_u1 x f_u2 = 0)")
    return orientation * N / nN


def second_fundamental_form(n: np.ndarray, ddf: np.ndarray) -> np.ndarray:
    """Second fundamental form ``II_ij = n_ui . f_uj = -n . f_uiuj`` (2, 2), m.

    Sign as in Example 3.3 (the sphere with the outward normal has
    ``II = diag(r, r cos^2 u)``) and as eq. 3.6 needs for Ex. 3.5's
    ``K = I / r``.  Def. 3.4 prints a leading minus (``II = -dn . df``), which
    contradicts both examples; gforce follows the examples.  ``n`` (3,) is the
    outward unit normal, ``ddf`` (3, 2, 2) the second derivatives of f.
    """
    n = np.asarray(n, dtype=float)
    ddf = np.asarray(ddf, dtype=float)
    II = -np.einsum("k,kij->ij", n, ddf)
    return 0.5 * (II + II.T)


def gauss_frame(df: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Normalised Gauss frame (3, 3), columns ``x, y, z`` (eq. 3.5), dimensionless.

    ``x = f_u1 / |f_u1|``, ``z = n`` (outward unit normal), ``y = z × x``; the
    frame is orthonormal and right-handed.  For an orthogonal right-handed chart
    ``y = f_u2 / |f_u2|`` as in eq. 3.5.
    """
    df = np.asarray(df, dtype=float)
    z = np.asarray(n, dtype=float)
    x = df[:, 0] / np.linalg.norm(df[:, 0])
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def metric_tensor(frame: np.ndarray, df: np.ndarray) -> np.ndarray:
    """Metric tensor ``M = [x y]^T [f_u1 f_u2]`` (2, 2), m (eq. 3.7, generalised).

    The coordinates of the coordinate vector fields in the Gauss frame, so that
    ``df = [x y] M`` (eq. 3.20: ``[x y z]^T df u_dot = [M u_dot; 0]``).  Upper
    triangular; ``diag(|f_u1|, |f_u2|) = I_u^(1/2)`` for an orthogonal
    right-handed chart.
    """
    frame = np.asarray(frame, dtype=float)
    M = frame[:, :2].T @ np.asarray(df, dtype=float)
    M[1, 0] = 0.0  # y is orthogonal to f_u1 by construction
    return M


def curvature_form(M: np.ndarray, II: np.ndarray) -> np.ndarray:
    """Curvature form ``K = M^-T II M^-1`` (2, 2), 1/m (eq. 3.6).

    Equals ``[x y]^T [z_u1 z_u2] M^-1``: the shape operator in the basis
    ``{x, y}``; symmetric; positive definite for a convex body (outward normal).
    """
    Minv = np.linalg.inv(np.asarray(M, dtype=float))
    K = Minv.T @ np.asarray(II, dtype=float) @ Minv
    return 0.5 * (K + K.T)


def torsion_form(frame: np.ndarray, M: np.ndarray, df: np.ndarray, ddf: np.ndarray) -> np.ndarray:
    """Torsion (connection) form ``T = y^T [x_u1 x_u2] M^-1`` (1, 2), 1/m (Def. 3.6).

    With ``x = f_u1/|f_u1|``, ``y . x_uj = y . f_u1uj / |f_u1|``; for an
    orthogonal chart this is Def. 3.6's ``y^T [x_u/|f_u|, x_v/|f_v|]``.
    ``T M u_dot`` is the rate at which ``x`` turns about the normal (eq. 3.21).
    """
    y = np.asarray(frame, dtype=float)[:, 1]
    df = np.asarray(df, dtype=float)
    ddf = np.asarray(ddf, dtype=float)
    row = (y @ ddf[:, 0, :]) / np.linalg.norm(df[:, 0])
    return (row @ np.linalg.inv(np.asarray(M, dtype=float))).reshape(1, 2)


def richardson_derivatives(
    f: Callable[[np.ndarray], np.ndarray],
    u: np.ndarray,
    step: float = 1e-2,
    df: Callable[[np.ndarray], np.ndarray] | None = None,
    *,
    levels: int = 3,
) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivatives of ``f: R^2 -> R^3`` at ``u`` by
    Richardson-extrapolated central differences.

    Returns ``(df (3, 2), ddf (3, 2, 2))``.  Central differences with steps
    ``h, h/2, h/4`` (``levels = 3``) are extrapolated twice in ``h^2``, leaving
    an ``O(h^6)`` truncation error.  If ``df`` (a callable giving the exact
    (3, 2) Jacobian) is passed, it is used for the first derivatives and
    differenced for the second.  The second derivatives of ``f`` alone use
    steps four times larger (``4 h``) to keep the ``eps/h^2`` rounding small.
    For ``f`` analytic on the scale of ``u`` (derivatives of order ``|f|``) and
    the default ``step = 1e-2``: first derivatives to about ``1e-11 |f|``,
    second derivatives to about ``1e-9 |f|`` (``1e-11`` when ``df`` is given).
    ``f`` is evaluated up to ``4 step`` outside ``u`` (``8 step`` for second
    derivatives), so it must be defined slightly beyond its chart's domain.
    """
    u = np.asarray(u, dtype=float)
    eye = np.eye(2)

    def extrapolate(D: Callable[[float], np.ndarray], h0: float) -> np.ndarray:
        A = [D(h0 / 2**k) for k in range(levels)]
        for m in range(1, levels):
            fac = 4.0**m
            A = [(fac * A[k + 1] - A[k]) / (fac - 1.0) for k in range(len(A) - 1)]
        return A[0]

    def F(x: np.ndarray) -> np.ndarray:
        return np.asarray(f(x), dtype=float)

    if df is not None:
        J = np.asarray(df(u), dtype=float)
        H = np.empty((3, 2, 2))
        for j in range(2):
            e = eye[j]
            H[:, :, j] = extrapolate(
                lambda h, e=e: (np.asarray(df(u + h * e)) - np.asarray(df(u - h * e))) / (2 * h),
                step,
            )
        return J, 0.5 * (H + H.transpose(0, 2, 1))

    J = np.empty((3, 2))
    for j in range(2):
        e = eye[j]
        J[:, j] = extrapolate(lambda h, e=e: (F(u + h * e) - F(u - h * e)) / (2 * h), step)
    f0 = F(u)
    H = np.empty((3, 2, 2))
    h2 = 4.0 * step
    for i in range(2):
        e = eye[i]
        H[:, i, i] = extrapolate(lambda h, e=e: (F(u + h * e) - 2 * f0 + F(u - h * e)) / h**2, h2)
    H[:, 0, 1] = H[:, 1, 0] = extrapolate(
        lambda h: (
            (
                F(u + h * (eye[0] + eye[1]))
                - F(u + h * (eye[0] - eye[1]))
                - F(u - h * (eye[0] - eye[1]))
                + F(u - h * (eye[0] + eye[1]))
            )
            / (4 * h**2)
        ),
        h2,
    )
    return J, H


# ---------------------------------------------------------------------------
# Charts, geometry record, the Surface interface
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Chart:
    """A coordinate chart: its name, open domain and handedness.

    ``lower``/``upper`` (2,) bound the open box ``lower < u < upper`` (entries
    may be infinite); ``orientation`` is +1 if ``f_u1 × f_u2`` points out of
    the body (right-handed chart, as §3.3 assumes), -1 otherwise.
    """

    name: str
    lower: tuple[float, float]
    upper: tuple[float, float]
    orientation: int = 1

    def contains(self, u: np.ndarray) -> bool:
        """True if ``u`` (2,) lies in the open domain."""
        return bool(all(lo < x < hi for lo, x, hi in zip(self.lower, u, self.upper, strict=True)))

    def margin(self, u: np.ndarray) -> float:
        """Distance (in coordinates) from ``u`` to the domain boundary; inf if unbounded."""
        m = _INF
        for lo, x, hi in zip(self.lower, u, self.upper, strict=True):
            m = min(m, x - lo, hi - x)
        return float(m)


@dataclass(frozen=True, eq=False)
class SurfaceGeometry:
    """Local geometry of a surface at ``u`` on ``chart`` (thesis Def. 3.5–3.6).

    ``point`` (3,) m; ``frame`` (3, 3) Gauss frame, columns x, y, z (outward
    normal); ``M`` (2, 2) m; ``K`` (2, 2) 1/m; ``T`` (1, 2) 1/m; all in the
    body frame of the surface.
    """

    chart: str
    u: np.ndarray
    point: np.ndarray
    frame: np.ndarray
    M: np.ndarray
    K: np.ndarray
    T: np.ndarray

    @property
    def normal(self) -> np.ndarray:
        """Outward unit normal (3,) = the z axis of the Gauss frame."""
        return self.frame[:, 2]

    @property
    def pose(self) -> np.ndarray:
        """Contact frame pose (4, 4) in the body frame: origin ``point``, axes ``frame``."""
        g = np.eye(4)
        g[:3, :3] = self.frame
        g[:3, 3] = self.point
        return g


class Surface(ABC):
    """A body's surface on one or more coordinate charts (thesis §3.2).

    Subclasses give ``charts`` and ``_evaluate(chart, u) -> (f, df, ddf)``
    (shapes (3,), (3, 2), (3, 2, 2)) and may give ``_guess(chart, p)``, an
    approximate inverse used by :meth:`locate`.  Every public method takes
    ``u`` (2,) and an optional ``chart`` name (default: the first chart), and
    raises :class:`SurfaceError` for ``u`` outside that chart's open domain.
    """

    @property
    @abstractmethod
    def charts(self) -> tuple[Chart, ...]:
        """The charts (at least one) covering the surface."""

    @abstractmethod
    def _evaluate(self, chart: Chart, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(f (3,), df (3, 2), ddf (3, 2, 2))`` at ``u`` on ``chart``."""

    def _guess(self, chart: Chart, p: np.ndarray) -> np.ndarray | None:
        """An approximate ``f^-1(p)`` on ``chart`` or None (then a grid search is used)."""
        return None

    def _point(self, chart: Chart, u: np.ndarray) -> np.ndarray:
        """``f(u)`` (3,) without derivatives; override when cheaper than ``_evaluate``."""
        return np.asarray(self._evaluate(chart, u)[0], dtype=float)

    def _jet1(self, chart: Chart, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(f (3,), df (3, 2))`` at ``u``; override when cheaper than ``_evaluate``."""
        f, df, _ = self._evaluate(chart, u)
        return np.asarray(f, dtype=float), np.asarray(df, dtype=float)

    # -- chart handling -------------------------------------------------------

    def chart(self, chart: str | Chart | None = None) -> Chart:
        """The :class:`Chart` named ``chart`` (default: the first one)."""
        charts = self.charts
        if chart is None:
            return charts[0]
        if isinstance(chart, Chart):
            if chart in charts:
                return chart
            chart = chart.name
        for c in charts:
            if c.name == chart:
                return c
        raise SurfaceError(
            "chart",
            f"unknown chart {chart!r} of {type(self).__name__}; known: {[c.name for c in charts]}",
            value=chart,
        )

    def _checked(self, u: Any, chart: str | Chart | None) -> tuple[Chart, np.ndarray]:
        c = self.chart(chart)
        uu = as_vector(u, "u", 2)
        if not c.contains(uu):
            raise SurfaceError(
                "u",
                f"{uu.tolist()} is outside the domain {list(c.lower)} < u < {list(c.upper)} "
                f"of chart {c.name!r} of {type(self).__name__}",
                value=uu,
            )
        return c, uu

    def _eval_checked(self, c: Chart, u: np.ndarray):
        f, df, ddf = self._evaluate(c, u)
        f = as_array(f, "f(u)", (3,))
        df = as_array(df, "df(u)", (3, 2))
        ddf = as_array(ddf, "ddf(u)", (3, 2, 2))
        return f, df, ddf

    # -- evaluation -----------------------------------------------------------

    def point(self, u: Any, chart: str | Chart | None = None) -> np.ndarray:
        """``f(u)`` (3,), m, in the body frame."""
        c, uu = self._checked(u, chart)
        return self._eval_checked(c, uu)[0]

    def derivatives(
        self, u: Any, chart: str | Chart | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(f (3,), df (3, 2), ddf (3, 2, 2))`` at ``u``; ``ddf[:, i, j] = f_uiuj``."""
        c, uu = self._checked(u, chart)
        return self._eval_checked(c, uu)

    def normal(self, u: Any, chart: str | Chart | None = None) -> np.ndarray:
        """Outward unit normal (3,) at ``u``."""
        c, uu = self._checked(u, chart)
        df = self._eval_checked(c, uu)[1]
        return outward_normal(df, c.orientation)

    def geometry(self, u: Any, chart: str | Chart | None = None) -> SurfaceGeometry:
        """Point, Gauss frame, ``M``, ``K``, ``T`` at ``u`` (eqs. 3.5–3.7, Def. 3.6)."""
        c, uu = self._checked(u, chart)
        f, df, ddf = self._eval_checked(c, uu)
        try:
            n = outward_normal(df, c.orientation)
        except SurfaceError:
            raise SurfaceError(
                "u",
                f"chart {c.name!r} is singular at u = {uu.tolist()} (f_u1 x f_u2 = 0)",
                value=uu,
            ) from None
        frame = gauss_frame(df, n)
        M = metric_tensor(frame, df)
        K = curvature_form(M, second_fundamental_form(n, ddf))
        T = torsion_form(frame, M, df, ddf)
        return SurfaceGeometry(c.name, uu, f, frame, M, K, T)

    def local_geometry(self, chart: Chart, u: np.ndarray) -> SurfaceGeometry:
        """:meth:`geometry` on the per-tick path: no checks, closed forms where known.

        ``chart`` must be one of :attr:`charts` (a :class:`Chart`, not a name)
        and ``u`` (2,) a float array inside its domain -- the caller checks
        (rolling contacts in a control loop or a simulation step).  The named
        surfaces (:class:`Plane`, :class:`Sphere`, :class:`Cylinder`,
        :class:`Box`) give ``M``, ``K``, ``T`` and the Gauss frame in closed
        form (agreeing with :meth:`geometry` to rounding); any other surface
        uses the general formulas of :meth:`geometry`.  The arrays may be shared
        with the surface (read-only): copy before writing.
        """
        f, df, ddf = self._evaluate(chart, u)
        f = np.asarray(f, dtype=float)
        df = np.asarray(df, dtype=float)
        ddf = np.asarray(ddf, dtype=float)
        n = outward_normal(df, chart.orientation)
        frame = gauss_frame(df, n)
        M = metric_tensor(frame, df)
        K = curvature_form(M, second_fundamental_form(n, ddf))
        return SurfaceGeometry(chart.name, u, f, frame, M, K, torsion_form(frame, M, df, ddf))

    def gauss_frame(self, u: Any, chart: str | Chart | None = None) -> np.ndarray:
        """Normalised Gauss frame (3, 3), columns x, y, z (eq. 3.5)."""
        return self.geometry(u, chart).frame

    def metric(self, u: Any, chart: str | Chart | None = None) -> np.ndarray:
        """Metric tensor ``M`` (2, 2), m (eq. 3.7)."""
        return self.geometry(u, chart).M

    def curvature(self, u: Any, chart: str | Chart | None = None) -> np.ndarray:
        """Curvature form ``K`` (2, 2), 1/m (eq. 3.6); positive for convex bodies."""
        return self.geometry(u, chart).K

    def torsion(self, u: Any, chart: str | Chart | None = None) -> np.ndarray:
        """Torsion form ``T`` (1, 2), 1/m (Def. 3.6)."""
        return self.geometry(u, chart).T

    def fundamental_forms(
        self, u: Any, chart: str | Chart | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(I_u, II_u)`` (2, 2) each (Def. 3.3, Ex. 3.3 sign of II)."""
        c, uu = self._checked(u, chart)
        _, df, ddf = self._eval_checked(c, uu)
        n = outward_normal(df, c.orientation)
        return first_fundamental_form(df), second_fundamental_form(n, ddf)

    def contact_frame(self, u: Any, chart: str | Chart | None = None) -> np.ndarray:
        """Pose (4, 4) of the contact frame at ``u`` in the body frame: origin
        ``f(u)``, axes the Gauss frame (z = outward normal)."""
        return self.geometry(u, chart).pose

    # -- inverse --------------------------------------------------------------

    def _project(self, c: Chart, p: np.ndarray, u0: np.ndarray) -> tuple[np.ndarray, float]:
        """Gauss–Newton for the closest point ``f(u)`` to ``p`` from ``u0``."""
        u = u0.copy()
        lo, hi = np.array(c.lower), np.array(c.upper)
        best_u, best_d = u, _INF
        for _ in range(60):
            f, df = self._jet1(c, u)
            r = p - f
            d = float(np.linalg.norm(r))
            if d < best_d:
                best_u, best_d = u.copy(), d
            du = np.linalg.lstsq(df, r, rcond=None)[0]
            if not np.all(np.isfinite(du)):
                break
            # stay strictly inside the open domain
            t = 1.0
            for i in range(2):
                if du[i] > 0 and np.isfinite(hi[i]):
                    t = min(t, 0.9 * (hi[i] - u[i]) / du[i])
                elif du[i] < 0 and np.isfinite(lo[i]):
                    t = min(t, 0.9 * (lo[i] - u[i]) / du[i])
            u = u + t * du
            if np.linalg.norm(t * du) <= 1e-15 * (1.0 + np.linalg.norm(u)):
                break
        d = float(np.linalg.norm(p - self._jet1(c, u)[0]))
        if d < best_d:
            best_u, best_d = u, d
        return best_u, best_d

    def _seeds(self, c: Chart) -> list[np.ndarray]:
        if not all(np.isfinite(c.lower)) or not all(np.isfinite(c.upper)):
            raise SurfaceError(
                "p",
                f"cannot search chart {c.name!r} with an unbounded domain; give an inverse",
            )
        g = [np.linspace(lo, hi, 11)[1:-1] for lo, hi in zip(c.lower, c.upper, strict=True)]
        return [np.array([a, b]) for a in g[0] for b in g[1]]

    def locate(self, p: Any, tol: float = 1e-9) -> tuple[str, np.ndarray]:
        """Chart name and coordinates ``u`` (2,) of the surface point ``p`` (3,), m.

        Of the charts whose domain holds ``p``, the one where ``u`` lies
        farthest from the domain boundary is returned.  Raises
        :class:`SurfaceError` naming the distance (m) if ``p`` is farther than
        ``tol`` (m) from the surface.
        """
        pp = as_vector(p, "p", 3)
        if not (tol > 0 and math.isfinite(tol)):
            raise SurfaceError("tol", f"must be positive and finite, got {tol!r}", value=tol)
        best: tuple[float, str, np.ndarray] | None = None
        dmin = _INF
        for c in self.charts:
            g = self._guess(c, pp)
            if g is None:
                seeds = self._seeds(c)
                g = min(
                    seeds,
                    key=lambda s: float(np.linalg.norm(pp - np.asarray(self._point(c, s)))),
                )
            g = np.asarray(g, dtype=float)
            if not c.contains(g):
                continue
            u, d = self._project(c, pp, g)
            dmin = min(dmin, d)
            if d <= tol and c.contains(u):
                m = c.margin(u)
                if best is None or m > best[0]:
                    best = (m, c.name, u)
        if best is None:
            if not math.isfinite(dmin):
                raise SurfaceError(
                    "p",
                    f"{pp.tolist()} is not inside any chart of {type(self).__name__}",
                    value=pp,
                )
            raise SurfaceError(
                "p",
                f"{pp.tolist()} is {dmin:.3g} m from the surface of {type(self).__name__} "
                f"(tol {tol:g} m)",
                value=dmin,
            )
        return best[1], best[2]


def _positive(x: Any, name: str) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise SurfaceError(name, f"must be a positive number, got {x!r}", value=x) from None
    if not (math.isfinite(v) and v > 0.0):
        raise SurfaceError(name, f"must be positive and finite, got {x!r}", value=x)
    return v


# ---------------------------------------------------------------------------
# Concrete surfaces
# ---------------------------------------------------------------------------


class Plane(Surface):
    """The plane ``f(u) = (u1, u2, 0)`` (Ex. 3.4), outward normal +z.

    Gauss frame = identity, ``M = I``, ``K = 0``, ``T = 0``.

    >>> Plane().geometry([1.0, 2.0]).K.tolist()
    [[0.0, 0.0], [0.0, 0.0]]
    """

    _CHARTS = (Chart("f", (-_INF, -_INF), (_INF, _INF), 1),)

    @property
    def charts(self) -> tuple[Chart, ...]:
        return self._CHARTS

    def _evaluate(self, chart, u):
        return (
            np.array([u[0], u[1], 0.0]),
            np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]),
            np.zeros((3, 2, 2)),
        )

    def _guess(self, chart, p):
        return p[:2].copy()

    def local_geometry(self, chart: Chart, u: np.ndarray) -> SurfaceGeometry:
        return SurfaceGeometry(chart.name, u, np.array([u[0], u[1], 0.0]), np.eye(3),
                               np.eye(2), np.zeros((2, 2)), np.zeros((1, 2)))

    def __repr__(self) -> str:
        return "Plane()"


class Ellipsoid(Surface):
    """Ellipsoid ``x^2/a^2 + y^2/b^2 + z^2/c^2 = 1`` (semi-axes a, b, c > 0, m).

    Two charts after Ex. 3.1/3.2, ``U = (-pi/2, pi/2) x (-pi, pi)``:

    * ``"f"``:     ``(a cos u cos v, -b cos u sin v, c sin u)`` (right-handed);
    * ``"f_hat"``: ``(-a cos u cos v, b sin u, c cos u sin v)`` (left-handed:
      ``f_u × f_v`` points inward, so ``M22 = -|f_v|``).

    Ex. 3.2's football is ``Ellipsoid(1, 1, c)``.  For ``a != b`` the charts are
    not orthogonal (``f_u . f_v = (a^2 - b^2) sin u cos u sin v cos v``); the
    general ``M``, ``K``, ``T`` of this module apply.
    """

    def __init__(self, a: float, b: float, c: float) -> None:
        self.a = _positive(a, "a")
        self.b = _positive(b, "b")
        self.c = _positive(c, "c")
        dom = ((-math.pi / 2, -math.pi), (math.pi / 2, math.pi))
        self._charts = (Chart("f", dom[0], dom[1], 1), Chart("f_hat", dom[0], dom[1], -1))

    @property
    def charts(self) -> tuple[Chart, ...]:
        return self._charts

    def _evaluate(self, chart, u):
        a, b, c = self.a, self.b, self.c
        cu, su, cv, sv = math.cos(u[0]), math.sin(u[0]), math.cos(u[1]), math.sin(u[1])
        ddf = np.empty((3, 2, 2))
        if chart.name == "f":
            f = np.array([a * cu * cv, -b * cu * sv, c * su])
            df = np.array(
                [[-a * su * cv, -a * cu * sv], [b * su * sv, -b * cu * cv], [c * cu, 0.0]]
            )
            ddf[:, 0, 0] = [-a * cu * cv, b * cu * sv, -c * su]
            ddf[:, 0, 1] = ddf[:, 1, 0] = [a * su * sv, b * su * cv, 0.0]
            ddf[:, 1, 1] = [-a * cu * cv, b * cu * sv, 0.0]
        else:
            f = np.array([-a * cu * cv, b * su, c * cu * sv])
            df = np.array([[a * su * cv, a * cu * sv], [b * cu, 0.0], [-c * su * sv, c * cu * cv]])
            ddf[:, 0, 0] = [a * cu * cv, -b * su, -c * cu * sv]
            ddf[:, 0, 1] = ddf[:, 1, 0] = [-a * su * sv, 0.0, -c * su * cv]
            ddf[:, 1, 1] = [a * cu * cv, 0.0, -c * cu * sv]
        return f, df, ddf

    def _guess(self, chart, p):
        q = p / np.array([self.a, self.b, self.c])
        r = float(np.linalg.norm(q))
        if r == 0.0:
            return None
        q = q / r
        if chart.name == "f":
            return np.array([math.asin(max(-1.0, min(1.0, q[2]))), math.atan2(-q[1], q[0])])
        return np.array([math.asin(max(-1.0, min(1.0, q[1]))), math.atan2(q[2], -q[0])])

    def __repr__(self) -> str:
        return f"Ellipsoid({self.a!r}, {self.b!r}, {self.c!r})"


class Sphere(Ellipsoid):
    """Sphere of radius ``radius`` (m) on the two charts of Ex. 3.1.

    Chart ``"f"`` (eq. 3.1) gives Ex. 3.5: ``M = diag(r, r cos u)``,
    ``K = I / r``, ``T = [0, -tan(u) / r]``.  Chart ``"f_hat"`` is left-handed
    (see :class:`Ellipsoid`).
    """

    def __init__(self, radius: float) -> None:
        r = _positive(radius, "radius")
        super().__init__(r, r, r)
        self.radius = r
        self._K = np.eye(2) / r
        self._K.setflags(write=False)

    def local_geometry(self, chart: Chart, u: np.ndarray) -> SurfaceGeometry:
        # Ex. 3.5: M = diag(r, +-r cos u), K = I / r, T = (0, -tan u / r) on both charts
        r = self.radius
        cu, su = math.cos(u[0]), math.sin(u[0])
        cv, sv = math.cos(u[1]), math.sin(u[1])
        if chart.name == "f":
            n = (cu * cv, -cu * sv, su)
            frame = np.array([[-su * cv, -sv, n[0]], [su * sv, -cv, n[1]], [cu, 0.0, n[2]]])
            m22 = r * cu
        else:
            n = (-cu * cv, su, cu * sv)
            frame = np.array([[su * cv, -sv, n[0]], [cu, 0.0, n[1]], [-su * sv, -cv, n[2]]])
            m22 = -r * cu
        return SurfaceGeometry(chart.name, u, r * np.array(n), frame,
                               np.array([[r, 0.0], [0.0, m22]]), self._K,
                               np.array([[0.0, -su / (cu * r)]]))

    def __repr__(self) -> str:
        return f"Sphere({self.radius!r})"


class Cylinder(Surface):
    """Lateral surface of the infinite circular cylinder of radius ``radius`` (m)
    about the body z axis.

    Charts ``f(theta, z) = (r cos theta, r sin theta, z)`` (right-handed): ``"f"``
    with ``-pi < theta < pi`` and ``"f_hat"`` with ``0 < theta < 2 pi``.
    ``x`` is circumferential, ``y`` = +z axis; ``M = diag(r, 1)``,
    ``K = diag(1/r, 0)``, ``T = 0``.
    """

    def __init__(self, radius: float) -> None:
        self.radius = _positive(radius, "radius")
        self._charts = (
            Chart("f", (-math.pi, -_INF), (math.pi, _INF), 1),
            Chart("f_hat", (0.0, -_INF), (2 * math.pi, _INF), 1),
        )

    @property
    def charts(self) -> tuple[Chart, ...]:
        return self._charts

    def _evaluate(self, chart, u):
        r = self.radius
        ct, st = math.cos(u[0]), math.sin(u[0])
        f = np.array([r * ct, r * st, u[1]])
        df = np.array([[-r * st, 0.0], [r * ct, 0.0], [0.0, 1.0]])
        ddf = np.zeros((3, 2, 2))
        ddf[:, 0, 0] = [-r * ct, -r * st, 0.0]
        return f, df, ddf

    def _guess(self, chart, p):
        t = math.atan2(p[1], p[0])
        if chart.name == "f_hat" and t <= 0.0:
            t += 2 * math.pi
        return np.array([t, p[2]])

    def local_geometry(self, chart: Chart, u: np.ndarray) -> SurfaceGeometry:
        r = self.radius
        ct, st = math.cos(u[0]), math.sin(u[0])
        frame = np.array([[-st, 0.0, ct], [ct, 0.0, st], [0.0, 1.0, 0.0]])
        return SurfaceGeometry(chart.name, u, np.array([r * ct, r * st, u[1]]), frame,
                               np.diag([r, 1.0]), np.diag([1.0 / r, 0.0]), np.zeros((1, 2)))

    def __repr__(self) -> str:
        return f"Cylinder({self.radius!r})"


class Box(Surface):
    """The six faces of the box ``|x| <= a, |y| <= b, |z| <= c`` (half sides, m).

    One chart per face, named after its outward normal (``"+x"``, ``"-x"``,
    ``"+y"``, ``"-y"``, ``"+z"``, ``"-z"``): ``f(u) = centre + u1 e1 + u2 e2``
    on the open face (its edges excluded), right-handed (``e1 x e2`` the outward
    normal).  The ``x`` faces have ``e1 = +-y``, ``e2 = z``; the ``y`` faces
    ``e1 = -+x``, ``e2 = z``; the ``z`` faces ``e1 = +-x``, ``e2 = y``: so
    ``u1`` runs horizontally round the box and ``u2`` up the side faces.  Each
    face is flat: Gauss frame ``(e1, e2, n)``, ``M = I``, ``K = 0``, ``T = 0``.
    The edges are not smooth, so a contact rolling off a face has no chart to
    go on (its coordinate leaves the face's domain).

    >>> box = Box(1.0, 0.5, 0.25)
    >>> box.locate([1.0, 0.2, -0.1])[0], box.normal([0.2, -0.1], "+x").tolist()
    ('+x', [1.0, 0.0, 0.0])
    """

    # name, axis of the normal, its sign, e1 (axis, sign), e2 axis
    _FACES = (("+x", 0, 1.0, (1, 1.0), 2), ("-x", 0, -1.0, (1, -1.0), 2),
              ("+y", 1, 1.0, (0, -1.0), 2), ("-y", 1, -1.0, (0, 1.0), 2),
              ("+z", 2, 1.0, (0, 1.0), 1), ("-z", 2, -1.0, (0, -1.0), 1))

    def __init__(self, a: float, b: float, c: float) -> None:
        self.a = _positive(a, "a")
        self.b = _positive(b, "b")
        self.c = _positive(c, "c")
        half = (self.a, self.b, self.c)
        charts, axes = [], {}
        for name, k, sgn, (i1, s1), i2 in self._FACES:
            e = np.eye(3)
            charts.append(Chart(name, (-half[i1], -half[i2]), (half[i1], half[i2]), 1))
            axes[name] = (sgn * half[k] * e[k], s1 * e[i1], e[i2], sgn * e[k])
        self._charts = tuple(charts)
        self._axes = axes
        self._frames = {n: np.column_stack(v[1:]) for n, v in axes.items()}

    @property
    def charts(self) -> tuple[Chart, ...]:
        return self._charts

    def _evaluate(self, chart, u):
        c0, e1, e2, _ = self._axes[chart.name]
        return c0 + u[0] * e1 + u[1] * e2, np.column_stack([e1, e2]), np.zeros((3, 2, 2))

    def _guess(self, chart, p):
        c0, e1, e2, n = self._axes[chart.name]
        d = p - c0
        return np.array([d @ e1, d @ e2])

    def local_geometry(self, chart: Chart, u: np.ndarray) -> SurfaceGeometry:
        c0, e1, e2, _ = self._axes[chart.name]
        return SurfaceGeometry(chart.name, u, c0 + u[0] * e1 + u[1] * e2,
                               self._frames[chart.name].copy(), np.eye(2), np.zeros((2, 2)),
                               np.zeros((1, 2)))

    def __repr__(self) -> str:
        return f"Box({self.a!r}, {self.b!r}, {self.c!r})"


class ParametricSurface(Surface):
    """A surface given by a user chart ``f: U -> R^3`` (body frame, m).

    Parameters
    ----------
    f:
        ``f(u)`` for ``u`` (2,) -> (3,).
    df, ddf:
        Optional exact derivatives: ``df(u)`` (3, 2) with columns ``f_u1, f_u2``;
        ``ddf(u)`` (3, 2, 2) with ``ddf[:, i, j] = f_uiuj``.
    domain:
        ``((lo1, hi1), (lo2, hi2))``, the open box ``U`` (infinite bounds allowed).
    orientation:
        +1 if ``f_u1 × f_u2`` is the outward normal (right-handed), -1 if inward.
    inverse:
        Optional ``p (3,) -> u (2,)``, an (approximate) inverse used by
        :meth:`locate`; without it, a bounded domain is searched from a grid.
    complex_step:
        If True, ``f`` must accept complex ``u`` (be complex-analytic, e.g.
        built from numpy ufuncs, no ``abs``); first derivatives are then taken by
        the complex step ``Im f(u + i h e_j) / h`` (h = 1e-30), exact to
        rounding (about ``1e-16 |f|``).
    step:
        Base step ``h`` (units of ``u``) of the finite differences.

    Accuracy of missing derivatives (f analytic on the scale of ``u``,
    default ``step``): by :func:`richardson_derivatives`, ``df`` to about
    ``1e-11 |f|`` and ``ddf`` to about ``1e-9 |f|``; with ``df`` given or
    ``complex_step``, ``ddf`` to about ``1e-11 |f|``.  ``K`` and ``T`` inherit
    the accuracy of ``ddf``.  Non-orthogonal charts are handled by the general
    formulas (``M`` upper triangular).

    >>> import numpy as np
    >>> cyl = ParametricSurface(lambda u: np.array([np.cos(u[0]), np.sin(u[0]), u[1]]),
    ...                         domain=((-3, 3), (-1, 1)))
    >>> bool(np.allclose(cyl.curvature([0.2, 0.1]), np.diag([1.0, 0.0]), atol=1e-8))
    True
    """

    def __init__(
        self,
        f: Callable[[np.ndarray], Any],
        df: Callable[[np.ndarray], Any] | None = None,
        ddf: Callable[[np.ndarray], Any] | None = None,
        *,
        domain: Sequence[Sequence[float]] = ((-_INF, _INF), (-_INF, _INF)),
        orientation: int = 1,
        inverse: Callable[[np.ndarray], Any] | None = None,
        complex_step: bool = False,
        step: float = 1e-2,
        name: str = "f",
    ) -> None:
        for arg, fn in (("f", f), ("df", df), ("ddf", ddf), ("inverse", inverse)):
            if fn is not None and not callable(fn):
                raise SurfaceError(arg, f"must be callable, got {type(fn).__name__}", value=fn)
        if f is None:
            raise SurfaceError("f", "a chart function is required")
        if orientation not in (1, -1):
            raise SurfaceError("orientation", f"must be +1 or -1, got {orientation!r}")
        try:
            dom = np.asarray(domain, dtype=float)
        except (TypeError, ValueError):
            raise ShapeError("domain", "expected ((lo1, hi1), (lo2, hi2))") from None
        if dom.shape != (2, 2) or np.any(np.isnan(dom)) or np.any(dom[:, 0] >= dom[:, 1]):
            raise SurfaceError(
                "domain", f"expected ((lo1, hi1), (lo2, hi2)) with lo < hi, got {domain!r}"
            )
        self.step = _positive(step, "step")
        self._f, self._df, self._ddf = f, df, ddf
        self._inverse = inverse
        self.complex_step = bool(complex_step)
        self._charts = (
            Chart(
                str(name),
                (float(dom[0, 0]), float(dom[1, 0])),
                (float(dom[0, 1]), float(dom[1, 1])),
                int(orientation),
            ),
        )

    @property
    def charts(self) -> tuple[Chart, ...]:
        return self._charts

    def _first(self, u: np.ndarray) -> np.ndarray:
        if self._df is not None:
            return np.asarray(self._df(u), dtype=float)
        h = 1e-30
        J = np.empty((3, 2))
        for j in range(2):
            uc = u.astype(complex)
            uc[j] += 1j * h
            J[:, j] = np.imag(np.asarray(self._f(uc), dtype=complex)) / h
        return J

    def _point(self, chart, u):
        return as_array(self._f(u), "f(u)", (3,))

    def _jet1(self, chart, u):
        f = self._point(chart, u)
        if self._df is not None or self.complex_step:
            return f, self._first(u)
        return f, richardson_derivatives(self._f, u, self.step)[0]

    def _evaluate(self, chart, u):
        f = self._point(chart, u)
        exact_first = self._df is not None or self.complex_step
        if self._ddf is not None:
            df = self._first(u) if exact_first else richardson_derivatives(self._f, u, self.step)[0]
            return f, df, np.asarray(self._ddf(u), dtype=float)
        if exact_first:
            df, ddf = richardson_derivatives(self._f, u, self.step, df=self._first)
        else:
            df, ddf = richardson_derivatives(self._f, u, self.step)
        return f, df, ddf

    def _guess(self, chart, p):
        if self._inverse is None:
            return None
        return as_vector(self._inverse(p), "inverse(p)", 2)

    def __repr__(self) -> str:
        return f"ParametricSurface({getattr(self._f, '__name__', 'f')})"
