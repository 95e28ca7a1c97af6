"""The rolling vector fields on plain floats and plain arrays: the fast path of
the integrators (:meth:`RollingPair.integrate`, path lifting, Algorithm 4.3's
check) and of the general planner's batched shooting.

The jets of :mod:`gforce.rolling.surface_jets` give exact derivatives for the
Lie brackets; following a motion needs only the values of ``X1, X2``
(eq. 4.19), many thousands of times.  Here

* :func:`plain_geometry` -- a surface's local geometry (Gauss frame, ``M``,
  ``K``, ``T``) at one point: the closed forms of
  :meth:`gforce.surfaces.Surface.local_geometry` for the named surfaces
  (:class:`~gforce.surfaces.Plane`, :class:`~gforce.surfaces.Sphere`,
  :class:`~gforce.surfaces.Cylinder`, :class:`~gforce.surfaces.Box`), and for
  any other surface the general formulas (eqs. 3.5-3.7, Def. 3.6) written out
  on Python floats from the surface's first and second derivatives;
* :func:`rolling_fields_plain` -- ``[X1 X2]`` (5, 2) at one configuration,
  eq. 4.19 written out on floats (with :func:`check_relative_curvature`);
* :func:`forms_batch_closed` -- ``M, K, T`` for a batch of points, vectorised
  over the batch: in closed form for the plane, the box faces, the sphere and
  the cylinder, from vectorised chart derivatives for the ellipsoid; ``None``
  for other surfaces (the caller loops over the points).

All agree with the jet path (and :meth:`gforce.surfaces.Surface.geometry`) to
rounding; no input checks (the callers check the charts).

>>> import numpy as np
>>> from gforce.surfaces import Plane, Sphere
>>> ball, plane = Sphere(1.0), Plane()
>>> gf = plain_geometry(ball, ball.charts[0], np.array([0.2, 0.0]))
>>> go = plain_geometry(plane, plane.charts[0], np.array([0.0, 0.0]))
>>> X = rolling_fields_plain(gf, go, 0.0)                       # Ex. 4.4, eq. 4.22
>>> bool(np.allclose(X[:, 0], [0, 1 / np.cos(0.2), 0, -1, -np.tan(0.2)]))
True
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import SingularContactGeometry
from ..surfaces import Box, Chart, Cylinder, Ellipsoid, Plane, Sphere, Surface, SurfaceGeometry
from .surface_jets import Forms, forms_from_derivatives

__all__ = [
    "plain_geometry",
    "geometry_from_derivatives",
    "rolling_fields_plain",
    "check_relative_curvature",
    "forms_batch_closed",
]

def plain_geometry(surface: Surface, chart: Chart, u: np.ndarray) -> SurfaceGeometry:
    """Local geometry of ``surface`` at ``u`` (2,) on ``chart`` (a :class:`Chart` of
    the surface): Gauss frame (3, 3), ``M`` (2, 2) m, ``K`` (2, 2) 1/m, ``T``
    (1, 2) 1/m, as :meth:`Surface.geometry` gives them, on plain floats.

    Raises ``ZeroDivisionError`` where the chart is singular (a degenerate
    metric), which the callers treat as off the chart.
    """
    if type(surface).local_geometry is not Surface.local_geometry:
        return surface.local_geometry(chart, u)  # closed forms
    f, df, ddf = surface._evaluate(chart, u)
    return geometry_from_derivatives(chart, u, np.asarray(f, dtype=float),
                                     np.asarray(df, dtype=float), np.asarray(ddf, dtype=float))


def geometry_from_derivatives(chart: Chart, u: np.ndarray, f: np.ndarray, df: np.ndarray,
                              ddf: np.ndarray) -> SurfaceGeometry:
    """Eqs. 3.5-3.7 and Def. 3.6 on Python floats from ``f`` (3,), ``df`` (3, 2)
    and ``ddf`` (3, 2, 2) (general charts: ``M`` upper triangular)::

        x = f_u1 / |f_u1|,  z = o (f_u1 x f_u2) / |f_u1 x f_u2|,  y = z x x
        M = [x y]^T [f_u1 f_u2],  II_ij = -z . f_uiuj,  K = M^-T II M^-1
        T = (y . f_u1u1, y . f_u1u2) / |f_u1| M^-1

    (``o`` = the chart's orientation, +-1), as
    :func:`gforce.rolling.surface_jets.forms_from_derivatives` on arrays."""
    (e1x, e2x), (e1y, e2y), (e1z, e2z) = df.tolist()
    (f11x, f12x), (_, f22x) = ddf[0].tolist()
    (f11y, f12y), (_, f22y) = ddf[1].tolist()
    (f11z, f12z), (_, f22z) = ddf[2].tolist()
    o = float(chart.orientation)
    nx, ny, nz = (o * (e1y * e2z - e1z * e2y), o * (e1z * e2x - e1x * e2z),
                  o * (e1x * e2y - e1y * e2x))
    inv_n = 1.0 / math.sqrt(nx * nx + ny * ny + nz * nz)
    nx, ny, nz = nx * inv_n, ny * inv_n, nz * inv_n
    inv_e1 = 1.0 / math.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
    xx, xy, xz = e1x * inv_e1, e1y * inv_e1, e1z * inv_e1
    yx, yy, yz = ny * xz - nz * xy, nz * xx - nx * xz, nx * xy - ny * xx
    m11 = xx * e1x + xy * e1y + xz * e1z
    m12 = xx * e2x + xy * e2y + xz * e2z
    m22 = yx * e2x + yy * e2y + yz * e2z
    ii11 = -(nx * f11x + ny * f11y + nz * f11z)
    ii12 = -(nx * f12x + ny * f12y + nz * f12z)
    ii22 = -(nx * f22x + ny * f22y + nz * f22z)
    a, d = 1.0 / m11, 1.0 / m22
    b = -m12 * a * d  # M^-1 = [[a, b], [0, d]]
    r1 = ii11 * b + ii12 * d
    k11, k12 = a * a * ii11, a * r1
    k22 = b * r1 + d * (ii12 * b + ii22 * d)
    t1 = (yx * f11x + yy * f11y + yz * f11z) * inv_e1
    t2 = (yx * f12x + yy * f12y + yz * f12z) * inv_e1
    return SurfaceGeometry(
        chart.name, u, f, np.array([[xx, yx, nx], [xy, yy, ny], [xz, yz, nz]]),
        np.array([[m11, m12], [0.0, m22]]), np.array([[k11, k12], [k12, k22]]),
        np.array([[t1 * a, t1 * b + t2 * d]]))


def rolling_fields_plain(gf: SurfaceGeometry, go: SurfaceGeometry, psi: float) -> np.ndarray:
    """``[X1 X2]`` (5, 2) of eq. 4.19 (corrected) at one configuration, on floats:
    obj1's local geometry ``gf``, obj2's ``go`` (:func:`plain_geometry`), the
    angle of contact ``psi`` rad.  Column ``j`` is ``(du1, du2, dpsi)`` (chart
    units and rad per rad of rolling) for a unit rolling velocity about obj1's
    contact x (``j = 0``) or y (``j = 1``) axis::

        X = [M1^-1; M2^-1 R_psi; T1 + T2 R_psi] (K1 + R_psi K2 R_psi)^-1 [[0, -1], [1, 0]]

    the same arithmetic as :func:`gforce.rolling.pair.rolling_fields` on arrays.
    Raises :class:`~gforce.errors.SingularContactGeometry` where the relative
    curvature form ``K1 + R_psi K2 R_psi`` is singular
    (:func:`check_relative_curvature`).
    """
    (m11, m12), (_, m22) = gf.M.tolist()
    (n11, n12), (_, n22) = go.M.tolist()
    (k11, k12), (_, k22) = gf.K.tolist()
    (p, q), (_, r) = go.K.tolist()
    (tf1, tf2), = gf.T.tolist()
    (to1, to2), = go.T.tolist()
    c, s = math.cos(psi), math.sin(psi)
    cc, ss, cs = c * c, s * s, c * s
    a11 = k11 + cc * p - 2.0 * cs * q + ss * r
    a12 = k12 + cs * (r - p) + (ss - cc) * q
    a22 = k22 + ss * p + 2.0 * cs * q + cc * r
    h, g = 0.5 * (a11 + a22), math.hypot(0.5 * (a11 - a22), a12)
    check_relative_curvature(h - g, h + g, (*gf.u.tolist(), *go.u.tolist(), psi))
    inv_det = 1.0 / (a11 * a22 - a12 * a12)
    out = []
    for g0, g1 in ((-a12 * inv_det, a11 * inv_det), (-a22 * inv_det, a12 * inv_det)):
        h0, h1 = c * g0 - s * g1, -s * g0 - c * g1  # R_psi g
        x2, y2 = g1 / m22, h1 / n22
        out.append(((g0 - m12 * x2) / m11, x2, (h0 - n12 * y2) / n11, y2,
                    tf1 * g0 + tf2 * g1 + to1 * h0 + to2 * h1))
    return np.array(out).T


def check_relative_curvature(ev_min: float, ev_max: float, where: Any) -> None:
    """Raise :class:`~gforce.errors.SingularContactGeometry` unless the relative
    curvature form with eigenvalues ``ev_min <= ev_max`` (1/m) is invertible:
    its smallest eigenvalue in size above ``max(1e-10 * largest, 1e-9)``.
    ``where``: the configuration ``p`` (5,), for the message."""
    big, small = max(abs(ev_min), abs(ev_max)), min(abs(ev_min), abs(ev_max))
    if not small > max(1e-10 * big, 1e-9):
        raise SingularContactGeometry(
            f"relative curvature form K1 + R_psi K2 R_psi is singular (eigenvalues "
            f"{[round(ev_min, 12), round(ev_max, 12)]} 1/m) at p = {list(map(float, where))}; "
            "the rolling vector fields (eq. 4.19) need it invertible (e.g. not plane on plane)"
        )


def forms_batch_closed(surface: Surface, chart: Chart, U: np.ndarray) -> Forms | None:
    """``M`` (B, 2, 2) m, ``K`` (B, 2, 2) 1/m, ``T`` (B, 2) 1/m at the points
    ``U`` (B, 2) of ``chart``, vectorised over the batch; ``None`` if
    ``surface`` has no closed form here (exact types only: a subclass may
    change the chart)."""
    kind = type(surface)
    B = U.shape[0]
    if kind is Plane or kind is Box:  # flat: M = I, K = 0, T = 0
        return Forms(np.broadcast_to(np.eye(2), (B, 2, 2)), np.zeros((B, 2, 2)),
                     np.zeros((B, 2)))
    if kind is Cylinder:  # M = diag(r, 1), K = diag(1/r, 0), T = 0
        r = surface.radius
        return Forms(np.broadcast_to(np.diag([r, 1.0]), (B, 2, 2)),
                     np.broadcast_to(np.diag([1.0 / r, 0.0]), (B, 2, 2)), np.zeros((B, 2)))
    if kind is Sphere:  # Ex. 3.5: M = diag(r, +-r cos u), K = I / r, T = (0, -tan u / r)
        r, cu = surface.radius, np.cos(U[:, 0])
        M = np.zeros((B, 2, 2))
        M[:, 0, 0] = r
        M[:, 1, 1] = r * cu if chart.orientation > 0 else -r * cu
        T = np.zeros((B, 2))
        T[:, 1] = -np.sin(U[:, 0]) / (cu * r)
        return Forms(M, np.broadcast_to(np.eye(2) / r, (B, 2, 2)), T)
    if kind is Ellipsoid:
        df, ddf = _ellipsoid_derivatives(surface, chart, U)
        return forms_from_derivatives(df[..., 0], df[..., 1], ddf[..., 0, 0], ddf[..., 0, 1],
                                      ddf[..., 1, 1], chart.orientation)[0]
    return None


def _ellipsoid_derivatives(e: Ellipsoid, chart: Chart, U: np.ndarray
                           ) -> tuple[np.ndarray, np.ndarray]:
    """``f_u`` (B, 3, 2) and ``f_uu`` (B, 3, 2, 2) of the ellipsoid's charts
    (:class:`~gforce.surfaces.Ellipsoid`) at ``U`` (B, 2), vectorised."""
    a, b, c = e.a, e.b, e.c
    cu, su, cv, sv = np.cos(U[:, 0]), np.sin(U[:, 0]), np.cos(U[:, 1]), np.sin(U[:, 1])
    z = np.zeros_like(cu)
    if chart.name == "f":  # (a cu cv, -b cu sv, c su)
        df = [[-a * su * cv, -a * cu * sv], [b * su * sv, -b * cu * cv], [c * cu, z]]
        d11, d12 = [-a * cu * cv, b * cu * sv, -c * su], [a * su * sv, b * su * cv, z]
        d22 = [-a * cu * cv, b * cu * sv, z]
    else:  # (-a cu cv, b su, c cu sv)
        df = [[a * su * cv, a * cu * sv], [b * cu, z], [-c * su * sv, c * cu * cv]]
        d11, d12 = [a * cu * cv, -b * su, -c * cu * sv], [-a * su * sv, z, -c * su * cv]
        d22 = [a * cu * cv, z, -c * cu * sv]
    dfa = np.moveaxis(np.array(df), -1, 0)  # (B, 3, 2)
    ddf = np.empty((U.shape[0], 3, 2, 2))
    ddf[..., 0, 0] = np.array(d11).T
    ddf[..., 0, 1] = ddf[..., 1, 0] = np.array(d12).T
    ddf[..., 1, 1] = np.array(d22).T
    return dfa, ddf
