"""Guarded qhull plumbing (through scipy): hulls that never raise, facet planes that a
joggle cannot move outwards, and the inradius of a polytope about the origin."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import SolverError

__all__: list[str] = []


def _close(hull: Any) -> None:
    try:
        hull.close()
    except (RuntimeError, ValueError, AttributeError):   # pragma: no cover
        pass


def _safe_hull(P: np.ndarray, rng: np.random.Generator, *, incremental: bool = False
               ) -> Any | None:
    """``scipy.spatial.ConvexHull(P)`` that never raises: None if qhull gives up.

    Tries qhull's defaults (merged facets, 'Qt'), then the points pulled towards 0 by
    fresh random factors in ``[1 - 1e-8, 1)`` (which breaks exact coplanarities; a caller
    whose set is star-shaped about 0 keeps every point inside it), then joggled input
    ('QJ', non-incremental) on those pulled points.  Results with non-finite facets are
    rejected.  ``P`` must be finite.
    """
    from scipy.spatial import ConvexHull

    P = np.asarray(P, dtype=float)
    if P.ndim != 2 or P.shape[0] <= P.shape[1] or not np.all(np.isfinite(P)):
        return None
    tries = [(P, incremental, None),
             (P * (1.0 - 1e-8 * rng.random(P.shape[0]))[:, None], incremental, None)]
    for pts, inc, opts in tries + [(tries[1][0], False, "QJ")]:
        try:
            hull = ConvexHull(pts, incremental=inc, qhull_options=opts)
        except (RuntimeError, ValueError):              # QhullError is a RuntimeError
            continue
        if not (np.all(np.isfinite(hull.equations)) and hull.equations.shape[0] > 0):
            _close(hull)
            continue
        if opts == "QJ":
            planes = _planes_from_vertices(hull, pts)
            if planes is None:
                _close(hull)
                continue
            hull._gforce_planes = planes
        return hull
    return None


def _facet_equations(hull: Any) -> np.ndarray:
    """Facet planes ``[n, -b]`` (F, d+1) (``n . x <= b``) of a hull from :func:`_safe_hull`:
    qhull's, or for a joggled hull those through its unjoggled vertices."""
    planes = getattr(hull, "_gforce_planes", None)
    if planes is None:
        return hull.equations
    return np.column_stack([planes[:, :-1], -planes[:, -1]])


def _planes_from_vertices(hull: Any, P: np.ndarray) -> np.ndarray | None:
    """Facet planes ``(n, b)`` (F, d+1) of a joggled ('QJ') hull, recomputed through each
    facet simplex's *given* (unjoggled) vertices, so the joggle cannot move a facet out.

    The joggled simplices surround 0 (each at distance > 0 with the outward normal); the
    joggle is tiny against those distances (checked: the recomputed offsets must agree
    with qhull's to 1e-6 relative), so the unjoggled simplices still wrap once around 0
    and the ball of radius ``min b`` lies in their hull.  Degenerate (flat) simplices cover
    nothing and are skipped.  None if any check fails.
    """
    S = np.asarray(hull.simplices)
    d = P.shape[1]
    V = P[S]                                          # (F, d, d)
    E = V[:, 1:] - V[:, :1]
    _, sv, Vt = np.linalg.svd(E)
    nrm = Vt[:, -1]
    scale = max(float(np.max(np.abs(P))), np.finfo(float).tiny)
    ok = sv[:, -1] > 1e-10 * scale if d > 1 else np.ones(S.shape[0], bool)
    q_n = hull.equations[:, :-1]
    nrm = nrm * np.sign(np.einsum("ij,ij->i", nrm, q_n))[:, None]
    b = np.einsum("ij,ij->i", nrm, V[:, 0])
    qb = -hull.equations[:, -1]
    if not ok.any() or np.any(b[ok] <= 0) or \
            np.any(np.abs(b[ok] - qb[ok]) > 1e-6 * np.abs(qb[ok])):
        return None
    return np.column_stack([nrm[ok], b[ok]])


def _hull_epsilon(P: np.ndarray, d: int) -> tuple[float, bool, bool, np.ndarray]:
    """``(eps, closure, full_dim, direction)`` of the convex hull of points P (N, d)."""
    if P.shape[0] <= d or not np.all(np.isfinite(P)):
        return 0.0, False, False, np.eye(d)[0]
    centred = P - P.mean(axis=0)
    _, s, Vt = np.linalg.svd(centred, full_matrices=False)
    scale = max(float(np.max(np.abs(P))), 1e-300)
    if s[-1] <= 1e-10 * max(float(s[0]), 1e-300):      # not full-dimensional: no qhull call
        return 0.0, False, False, Vt[-1].copy()
    hull = _safe_hull(P, np.random.default_rng(0))
    if hull is None:
        raise SolverError("epsilon: qhull could not build the pyramid wrench space's hull "
                          "(even with pulled-in and joggled points); use method='exact'",
                          solver="qhull", status="degenerate")
    eq = _facet_equations(hull)
    _close(hull)
    dist = -eq[:, -1]
    j = int(np.argmin(dist))
    eps = float(dist[j])
    closure = eps > 1e-12 * scale
    return (eps if closure else 0.0), closure, True, eq[j, :-1].copy()
