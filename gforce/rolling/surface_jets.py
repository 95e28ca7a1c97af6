"""A surface's local geometry ``M, K, T`` (thesis §3.2) as Taylor jets in the
chart coordinates, to any order.

:mod:`gforce.surfaces` gives ``f`` and its first two derivatives, enough for
``M``, ``K`` and ``T`` at a point.  The Lie brackets of the rolling vector
fields differentiate ``M, K, T`` again (a depth-``d`` bracket needs ``f`` to
order ``d + 1``), so here each chart is evaluated on a
:class:`~gforce.rolling.jets.Jet` of order ``N + 2`` and the forms come out as
jets of order ``N``, exact to rounding.  The formulas are those of
:mod:`gforce.surfaces` (eqs. 3.5–3.7, Def. 3.6, general charts):

* ``x = f_u1/|f_u1|``, ``z = orientation (f_u1 × f_u2)/|f_u1 × f_u2|``, ``y = z × x``;
* ``M = [x y]^T [f_u1 f_u2]`` (upper triangular), ``II_ij = -z . f_uiuj``;
* ``K = M^-T II M^-1``, ``T = (y^T f_u1uj / |f_u1|)_j M^-1``.

Charts with a closed form here: :class:`~gforce.surfaces.Plane`,
:class:`~gforce.surfaces.Ellipsoid` (and :class:`~gforce.surfaces.Sphere`),
:class:`~gforce.surfaces.Cylinder`, :class:`~gforce.surfaces.Box`; a
:class:`~gforce.surfaces.ParametricSurface` is evaluated by calling its ``f`` on
jets (it must be written with NumPy functions, as for its complex step).  Any
other surface gets ``M, K, T`` at order 0 from :meth:`Surface.geometry` and a
:class:`~gforce.rolling.errors.MissingDerivatives` error beyond.

>>> import numpy as np
>>> from gforce.surfaces import Sphere
>>> F = forms(Sphere(2.0), "f", np.array([0.3, -0.5]), order=1)
>>> bool(np.allclose(F.K.value, np.eye(2) / 2.0)), bool(np.isclose(F.T[1].value, -np.tan(0.3) / 2))
(True, True)
>>> bool(np.isclose(F.T[1].derivative(0).value, -1.0 / (2.0 * np.cos(0.3) ** 2)))
True
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from ..surfaces import Box, Chart, Cylinder, Ellipsoid, ParametricSurface, Plane, Surface
from . import jets as jt
from .errors import MissingDerivatives
from .jets import Jet

__all__ = [
    "Forms",
    "chart_jet",
    "forms",
    "forms_from_chart",
    "forms_from_derivatives",
    "forms_value",
    "forms_batch",
    "plain_stack",
]


class Forms(NamedTuple):
    """``M`` (2, 2) m, ``K`` (2, 2) 1/m, ``T`` (2,) 1/m as jets in the two chart
    coordinates (leading batch dimensions allowed before the matrix ones)."""

    M: Jet
    K: Jet
    T: Jet


def chart_jet(surface: Surface, chart: Chart, u: Jet) -> Jet | None:
    """``f(u)`` (*batch, 3) for a jet ``u`` (*batch, 2) on a closed-form chart;
    ``None`` if the surface has no closed form here."""
    u1, u2 = u[..., 0], u[..., 1]
    if isinstance(surface, Plane):
        return jt.stack([u1, u2, jt.constant(np.zeros(u1.shape), u.space)], axis=-1)
    if isinstance(surface, Ellipsoid):
        a, b, c = surface.a, surface.b, surface.c
        cu, su, cv, sv = jt.cos(u1), jt.sin(u1), jt.cos(u2), jt.sin(u2)
        if chart.name == "f":
            return jt.stack([a * cu * cv, -b * cu * sv, c * su], axis=-1)
        return jt.stack([-a * cu * cv, b * su, c * cu * sv], axis=-1)
    if isinstance(surface, Cylinder):
        r = surface.radius
        return jt.stack([r * jt.cos(u1), r * jt.sin(u1), u2], axis=-1)
    if isinstance(surface, Box):
        c0, e1, e2, _ = surface._axes[chart.name]
        return jt.stack([u1 * float(e1[k]) + u2 * float(e2[k]) + float(c0[k])
                         for k in range(3)], axis=-1)
    if isinstance(surface, ParametricSurface):
        return _user_chart(surface, u)
    return None


def _user_chart(surface: ParametricSurface, u: Jet) -> Jet | None:
    """Call a ParametricSurface's ``f`` on jets, one base point at a time."""
    f = surface._f  # the user's chart function (same package)
    batch = u.shape[:-1]
    flat = u.reshape(-1, 2)
    out = []
    try:
        for i in range(flat.shape[0]):
            r = f(flat[i])
            items = list(r) if not isinstance(r, Jet) else [r[k] for k in range(3)]
            if len(items) != 3:
                return None
            out.append(jt.stack([jt.as_jet(x, u.space) for x in items], axis=0))
    except (TypeError, ValueError, AttributeError, IndexError):
        return None
    if not all(isinstance(x, Jet) for x in out):
        return None
    return jt.stack(out, axis=0).reshape(*batch, 3)


def forms_from_chart(F: Jet, orientation: int, order: int) -> Forms:
    """``M, K, T`` (jets of ``order``) from the chart jet ``F`` (*batch, 3) of
    order ``order + 2`` (eqs. 3.5–3.7, Def. 3.6)."""
    E1, E2 = F.derivative(0), F.derivative(1)
    F11, F12, F22 = E1.derivative(0), E1.derivative(1), E2.derivative(1)
    return forms_from_derivatives(
        E1.truncate(order), E2.truncate(order), F11, F12, F22, orientation
    )[0]


def plain_stack(items: list[Any], axis: int = 0) -> np.ndarray:
    """``np.stack`` for the plain-array paths, with a fast case for scalars."""
    if np.ndim(items[0]) == 0:
        return np.array(items, dtype=float)
    return np.stack(items, axis=axis)


def _cross(a: Any, b: Any, stack: Any) -> Any:
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def forms_from_derivatives(
    E1: Any, E2: Any, F11: Any, F12: Any, F22: Any, orientation: int
) -> tuple[Forms, Any]:
    """``(Forms, frame)`` from the chart's derivatives ``f_u1, f_u2, f_u1u1,
    f_u1u2, f_u2u2`` (*batch, 3), all jets of one order or all plain arrays
    (eqs. 3.5–3.7, Def. 3.6, general charts); ``frame`` is the Gauss frame as
    the triple ``(x, y, z)`` of (*batch, 3)."""
    jet = isinstance(E1, Jet)
    stack = jt.stack if jet else plain_stack
    Nv = _cross(E1, E2, stack) * float(orientation)
    n = Nv * ((Nv * Nv).sum(axis=-1) ** -0.5)[..., None]
    inv_e1 = (E1 * E1).sum(axis=-1) ** -0.5
    x = E1 * inv_e1[..., None]
    y = _cross(n, x, stack)
    m11, m12, m22 = (x * E1).sum(axis=-1), (x * E2).sum(axis=-1), (y * E2).sum(axis=-1)
    ii11, ii12, ii22 = -(n * F11).sum(axis=-1), -(n * F12).sum(axis=-1), -(n * F22).sum(axis=-1)
    a, d = 1.0 / m11, 1.0 / m22
    b = -m12 * a * d  # M^-1 = [[a, b], [0, d]]
    r1 = ii11 * b + ii12 * d
    K11 = a * a * ii11
    K12 = a * r1
    K22 = b * r1 + d * (ii12 * b + ii22 * d)
    t1 = (y * F11).sum(axis=-1) * inv_e1
    t2 = (y * F12).sum(axis=-1) * inv_e1
    zero = jt.constant(np.zeros(m11.shape), m11.space) if jet else np.zeros_like(m11)
    M = stack([stack([m11, m12], -1), stack([zero, m22], -1)], -2)
    K = stack([stack([K11, K12], -1), stack([K12, K22], -1)], -2)
    T = stack([t1 * a, t1 * b + t2 * d], -1)
    return Forms(M, K, T), (x, y, n)


def forms(surface: Surface, chart: str | Chart | None, u0: np.ndarray, order: int) -> Forms:
    """``M, K, T`` of ``surface`` on ``chart`` about ``u0`` (*batch, 2), as jets
    of ``order`` in the chart coordinates.

    ``u0`` must lie in the chart (the caller checks).  Raises
    :class:`~gforce.rolling.errors.MissingDerivatives` if ``order > 0`` and the
    surface has no closed form and its ``f`` cannot be evaluated on jets.
    """
    c = surface.chart(chart)
    u = jt.variables(u0, order + 2)
    F = chart_jet(surface, c, u)
    if F is not None:
        return forms_from_chart(F, c.orientation, order)
    if order > 0:
        raise MissingDerivatives(
            "surface",
            f"{surface!r} has no closed-form chart and its f cannot be evaluated on Taylor "
            f"jets, so its derivatives of order {order + 2} are not available; write f with "
            "NumPy functions (np.sin, np.cos, arithmetic) or use a closed-form Surface",
            order=order + 2,
        )
    return _forms_by_geometry(surface, c, np.asarray(u0, dtype=float))


def _forms_by_geometry(surface: Surface, c: Chart, u0: np.ndarray) -> Forms:
    """Order-0 forms from :meth:`Surface.geometry`, point by point."""
    flat = u0.reshape(-1, 2)
    M = np.empty((flat.shape[0], 2, 2))
    K = np.empty_like(M)
    T = np.empty((flat.shape[0], 2))
    for i, u in enumerate(flat):
        g = surface.geometry(u, c)
        M[i], K[i], T[i] = g.M, g.K, g.T[0]
    sp = jt.jet_space(2, 0)
    b = u0.shape[:-1]
    return Forms(
        jt.constant(M.reshape(*b, 2, 2), sp),
        jt.constant(K.reshape(*b, 2, 2), sp),
        jt.constant(T.reshape(*b, 2), sp),
    )


def forms_value(surface: Surface, chart: Chart, u: np.ndarray) -> tuple[Forms, np.ndarray]:
    """``(Forms, frame)`` at one point as plain arrays: ``M`` (2, 2), ``K`` (2, 2),
    ``T`` (2,) and the Gauss frame (3, 3) (columns x, y, z), from the surface's
    own derivatives (no input checks: the fast path of the integrators)."""
    _, df, ddf = surface._evaluate(chart, u)
    df = np.asarray(df, dtype=float)
    ddf = np.asarray(ddf, dtype=float)
    f, frame = forms_from_derivatives(
        df[:, 0], df[:, 1], ddf[:, 0, 0], ddf[:, 0, 1], ddf[:, 1, 1], chart.orientation
    )
    return f, np.column_stack(frame)


def forms_batch(surface: Surface, chart: Chart, U: np.ndarray) -> Forms:
    """``M, K, T`` at the points ``U`` (B, 2) as plain arrays (B, 2, 2), (B, 2, 2),
    (B, 2): one derivative call per point, the algebra vectorised."""
    d = [surface._evaluate(chart, u) for u in U]
    df = np.array([x[1] for x in d], dtype=float)
    ddf = np.array([x[2] for x in d], dtype=float)
    return forms_from_derivatives(
        df[:, :, 0], df[:, :, 1], ddf[:, :, 0, 0], ddf[:, :, 0, 1], ddf[:, :, 1, 1],
        chart.orientation,
    )[0]
