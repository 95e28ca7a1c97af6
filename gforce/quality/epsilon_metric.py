"""The Ferrari–Canny epsilon metric (L1 / L-infinity), with qhull pyramids or exact cones."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .._validate import as_int, as_real
from ..cones import ContactCone, ContactModel
from ..errors import ValidationError
from ..grasp import Grasp
from .bracket import _bracket, _renamed, _rtol
from .ellipsoids import _check_grasp
from .hull import _hull_epsilon
from .reachable import _ReachableSet

__all__ = ["EpsilonResult", "epsilon"]


@dataclass(frozen=True)
class EpsilonResult:
    """The epsilon metric: radius of the largest origin-centred ball of wrenches inside the
    grasp wrench space (Ferrari & Canny 1992).

    ``norm`` ``"L1"``: wrench space ``G({x in K : sum f_n <= 1})`` (the GraspIt!/Dex-Net
    default); ``"Linf"``: ``G({x in K : f_n <= 1 each})``.  Units: wrench per unit normal
    force (moments divided by ``torque_scale``).

    Attributes
    ----------
    value:
        The metric: exact for the pyramid's polytope (``method="pyramid"``), the
        bracket's midpoint for ``method="exact"``; 0 without force closure.
    lower, upper:
        Bounds (equal to ``value`` for the pyramid; certified for the exact cones).
    force_closure:
        False if the origin is not interior to the wrench space (then ``value = 0``).
    full_dimensional:
        False if the wrench space is not full-dimensional (qhull would fail).
    worst_direction:
        (d,) unit wrench direction in which the wrench space is thinnest (the nearest
        facet's normal), or a separating direction without force closure.
    method, norm, edges:
        ``"pyramid"``/``"exact"``, ``"L1"``/``"Linf"``, friction-pyramid edges.
    n_points:
        Wrench points given to qhull (pyramid) or support evaluations (exact).
    elapsed:
        Wall-clock seconds.
    """

    value: float
    lower: float
    upper: float
    force_closure: bool
    full_dimensional: bool
    worst_direction: np.ndarray
    method: str
    norm: str
    edges: int | None
    n_points: int
    elapsed: float

    def __float__(self) -> float:
        return float(self.value)


def _generators(cone: ContactCone, edges: int) -> np.ndarray:
    """Edges (rows, at ``f_n = 1``) of the inscribed pyramid of :meth:`ContactCone.pyramid`."""
    m = cone.model
    if m in (ContactModel.FRICTIONLESS, ContactModel.PLANAR_FRICTIONLESS):
        return np.ones((1, 1))
    if m is ContactModel.PLANAR_POINT_WITH_FRICTION:
        return np.array([[cone.mu, 1.0], [-cone.mu, 1.0]]) if cone.mu > 0 else \
            np.array([[0.0, 1.0]])
    if cone.mu == 0 and m is ContactModel.POINT_WITH_FRICTION:
        return np.array([[0.0, 0.0, 1.0]])
    th = 2 * np.pi * np.arange(edges) / edges
    pts = np.column_stack([cone.mu * np.cos(th), cone.mu * np.sin(th), np.ones(edges)])
    if m is ContactModel.POINT_WITH_FRICTION:
        return pts
    gam = float(cone.gamma)
    pts = np.column_stack([pts, np.zeros(edges)])
    return np.vstack([pts, [[0, 0, 1.0, gam], [0, 0, 1.0, -gam]]])


def _norm_name(norm: str) -> str:
    if not isinstance(norm, str):
        raise ValidationError("norm", f"expected 'L1' or 'Linf', got {norm!r}", value=norm)
    key = norm.strip().lower().replace("-", "").replace("_", "")
    table = {"l1": "L1", "linf": "Linf", "linfinity": "Linf", "inf": "Linf"}
    if key not in table:
        raise ValidationError("norm", f"expected 'L1' or 'Linf', got {norm!r}", value=norm)
    return table[key]


def _scaled_grasp(grasp: Grasp, torque_scale: float) -> Grasp:
    if not (math.isfinite(torque_scale) and torque_scale > 0):
        raise ValidationError("torque_scale", f"must be finite and > 0 m, got {torque_scale!r}",
                              value=torque_scale)
    if torque_scale == 1.0:
        return grasp
    G = grasp.G.copy()
    G[(2 if grasp.planar else 3):] /= torque_scale
    return Grasp(G, grasp.J_h, grasp.cones, grasp.planar, grasp.positions, grasp.rotations)


def epsilon(grasp: Grasp, norm: str = "L1", method: str = "exact", edges: int = 8,
            rtol: float = 1e-3, *, torque_scale: float = 1.0, max_points: int = 300000,
            cones: str | None = None) -> EpsilonResult:
    """The Ferrari–Canny epsilon metric, with linearised or exact friction cones.

    Parameters
    ----------
    grasp:
        The grasp (its ``G`` and cones; ``J_h`` is not used).
    norm:
        ``"L1"`` (sum of normal forces <= 1) or ``"Linf"`` (each normal force <= 1).
    method:
        How the friction cones enter (the result's ``method``).  ``"pyramid"``: every cone
        replaced by its inscribed ``edges``-sided pyramid and the wrench space built as a
        polytope for qhull (through scipy), as GraspIt! and Dex-Net do -- L1 the hull of
        the contact wrenches, L-inf the hull of their Minkowski sum.  ``"exact"``: the real
        cones, certified to ``rtol`` by the same support-function bracket as :func:`mu_w`
        (closed-form section supports, no linearisation).  The pyramid is inscribed, so
        its value never exceeds the exact.
    edges:
        Pyramid edges per point contact (>= 3).
    rtol:
        Relative width of the exact bracket.
    torque_scale:
        Moments are divided by this length (m) before the ball is measured.
    max_points:
        Cap on the L-inf Minkowski sum's size (``prod (edges_i + 1)``).
    cones:
        Deprecated name of ``method`` (a ``DeprecationWarning``).

    A wrench space that is not full-dimensional, or does not contain the origin in its
    interior, gives ``value = 0`` and ``force_closure = False`` (never a qhull error).

    >>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "frictionless")
    >>> e = epsilon(g, "L1", "pyramid")                 # a 1-D wrench space: no qhull error
    >>> e.value, e.force_closure, e.full_dimensional
    (0.0, False, False)
    >>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]],
    ...                         [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], "point", mu=0.5)
    >>> ex, py = epsilon(g, "L1", "exact"), epsilon(g, "L1", "pyramid", edges=8)
    >>> bool(0 < py.value <= ex.upper), ex.force_closure
    (True, True)
    """
    t0 = time.perf_counter()
    if cones is not None:
        _renamed("epsilon", "cones", "method")
        method = cones
    nm = _norm_name(norm)
    grasp = _check_grasp(grasp)
    rtol = _rtol(rtol)
    g = _scaled_grasp(grasp, as_real(torque_scale, "torque_scale", lo=0.0, lo_open=True))
    max_points = as_int(max_points, "max_points", lo=1)
    d = g.d
    if method == "pyramid":
        if isinstance(edges, (bool, np.bool_)) or not isinstance(edges, (int, np.integer)) \
                or edges < 3:
            raise ValidationError("edges", f"a friction pyramid needs >= 3 edges, got {edges!r}",
                                  value=edges)
        offs = g.offsets
        sets = []
        for i, c in enumerate(g.cones):
            gen = _generators(c, int(edges))
            sets.append(gen @ g.G[:, offs[i]:offs[i + 1]].T)
        if nm == "L1":
            P = np.vstack(sets)
        else:
            total = 1
            for s_ in sets:
                total *= s_.shape[0] + 1
            if total > max_points:
                raise ValidationError("edges", f"the L-inf wrench space would have {total} "
                                      f"Minkowski-sum points (> max_points={max_points}); use "
                                      "fewer edges, the L1 norm, or method='exact'", value=edges)
            P = np.zeros((1, d))
            for s_ in sets:
                S = np.vstack([np.zeros((1, d)), s_])
                P = (P[:, None, :] + S[None, :, :]).reshape(-1, d)
        P = np.unique(np.round(P, 15), axis=0)
        eps, closure, full, direction = _hull_epsilon(P, d)
        return EpsilonResult(eps, eps, eps, closure, full, direction, "pyramid", nm, int(edges),
                             int(P.shape[0]), time.perf_counter() - t0)
    if method != "exact":
        raise ValidationError("method", f"expected 'pyramid' or 'exact', got {method!r}",
                              value=method)
    W = _ReachableSet(g, "l1" if nm == "L1" else "linf")
    full = W.full_rank
    br = _bracket(W, np.eye(d), np.zeros(d), rtol, 20000, "epsilon")
    return EpsilonResult(0.5 * (br.lower + br.upper), br.lower, br.upper, br.closure, full,
                         br.certificate, "exact", nm, None, br.n_evals,
                         time.perf_counter() - t0)
