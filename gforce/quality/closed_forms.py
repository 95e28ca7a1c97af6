"""Closed-form structured quality measures (Prop. 4.1, eqs. 4.12, 4.13), ``K = R^n``.

``mu_t = sigma_max^{-1/2}(B^T G (J_h J_h^T)^{-1} G^T B)`` (eq. 4.12) and the closed form of
``mu_w`` (eq. 4.13), generalised to task ellipsoids with a centre by an exact
trust-region formula (:func:`max_norm_on_ellipsoid`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ZeroHandJacobian
from ..grasp import Grasp
from .ellipsoids import TaskEllipsoid, _check_grasp, _check_space

__all__ = ["ClosedFormMeasure", "max_norm_on_ellipsoid", "mu_t"]


def max_norm_on_ellipsoid(m0: Any, M: Any) -> float:
    """``max { |m0 + M x| : |x| <= 1 }`` exactly (a trust-region problem).

    ``m0`` (p,), ``M`` (p, q).  By strong duality of the trust-region subproblem,
    ``max_{|x|=1} x^T H x + 2 g^T x = min_{lam >= lam_max(H)} lam + g^T (lam I - H)^{-1} g``
    with ``H = M^T M``, ``g = M^T m0``; the right side is a convex function of one
    variable, minimised by bisection on its derivative (the "hard case" is its limit at
    ``lam_max``).  Used for ellipsoids with a centre, where Prop. 4.1 does not apply.

    >>> round(max_norm_on_ellipsoid([1.0, 0.0], np.diag([2.0, 1.0])), 12)
    3.0
    """
    m = np.asarray(m0, dtype=float)
    Mm = np.asarray(M, dtype=float)
    H = Mm.T @ Mm
    g = Mm.T @ m
    s2, V = np.linalg.eigh(H)
    gh = V.T @ g
    top = float(s2[-1])
    base = float(m @ m)
    if top <= 0:
        return math.sqrt(base)
    g2 = gh * gh
    nz = g2 > 0

    def dpsi(lam: float) -> float:
        den = lam - s2[nz]
        if np.any(den <= 0):
            return -math.inf
        return 1.0 - float(np.sum(g2[nz] / (den * den)))

    if dpsi(top) >= 0:          # no linear term on the top eigenspace: the hard case
        lam = top
    else:
        lo, hi = top, top + float(np.sqrt(g2.sum()))
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if mid <= lo or mid >= hi:
                break
            if dpsi(mid) < 0:
                lo = mid
            else:
                hi = mid
        lam = hi
    den = lam - s2[nz]
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(den > 0, g2[nz] / np.where(den > 0, den, 1.0), 0.0)
    val = base + lam + float(np.sum(terms))
    return math.sqrt(max(val, 0.0))


def _inscribed_scale(m0: np.ndarray, M: np.ndarray) -> float:
    """``sup { s >= 0 : |m0 + s M x| <= 1 for all |x| <= 1 }`` (0 if ``|m0| >= 1``)."""
    r0 = float(np.linalg.norm(m0))
    smax = float(np.linalg.norm(M, 2))
    if smax == 0:
        return math.inf if r0 <= 1 else 0.0
    if r0 >= 1:
        return 0.0
    if r0 == 0:
        return 1.0 / smax
    lo, hi = 0.0, (1.0 + r0) / smax
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if max_norm_on_ellipsoid(m0, mid * M) <= 1.0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-14 * hi:
            break
    return lo


def _segment_scale(m0: np.ndarray, v: np.ndarray) -> float:
    """``sup { s >= 0 : |m0 + t s v| <= 1 for |t| <= 1 }`` for one direction ``v``."""
    vv = float(v @ v)
    if vv == 0:
        return math.inf
    c = float(m0 @ m0) - 1.0
    if c > 0:
        return 0.0
    out = math.inf
    for b in (float(m0 @ v), -float(m0 @ v)):
        disc = b * b - vv * c
        out = min(out, (-b + math.sqrt(max(disc, 0.0))) / vv)
    return max(out, 0.0)


@dataclass(frozen=True)
class ClosedFormMeasure:
    """A closed-form structured quality measure (Prop. 4.1, ``K = R^n``).

    Attributes
    ----------
    value:
        ``mu_t`` (eq. 4.12) or ``mu_w`` (eq. 4.13); ``float(m)`` gives it.
    per_direction:
        (d,) the measure along each task direction ``U_i`` alone (``beta_i`` of §4.2.2
        for ``mu_t``; its wrench counterpart for ``mu_w``); ``inf`` along a direction
        that does not constrain it (for ``mu_t``: ``G^T U_i = 0``, a twist the contacts
        do not feel, e.g. a rotation about a point contact).
    worst_direction:
        (d,) unit ``x`` (eq. 4.5) whose boundary point ``s A x + centre`` leaves the
        reachable set first.
    kind:
        ``"mu_t"`` or ``"mu_w"``.
    """

    value: float
    per_direction: np.ndarray
    worst_direction: np.ndarray
    kind: str

    def __float__(self) -> float:
        return float(self.value)


def _range_ok(P: np.ndarray, T: np.ndarray, tol: float = 1e-10) -> bool:
    """True if every column of ``T`` lies in the range of ``P`` (relative ``tol``)."""
    if T.size == 0:
        return True
    Q = np.linalg.pinv(P) @ T
    res = P @ Q - T
    return float(np.max(np.abs(res))) <= tol * max(1.0, float(np.max(np.abs(T))))


def _measure_in_image(P: np.ndarray, T: np.ndarray, t0: np.ndarray, U: np.ndarray,
                      w: np.ndarray, kind: str, factor: float) -> ClosedFormMeasure:
    """``sup s : T(s x) + t0 in P(O)`` for all ``|x| <= 1`` (P(O): image of the unit ball).

    ``T`` (p, d) maps the task parameter ``x`` (after the structure matrix), ``t0`` the
    image of the centre, ``U``/``w`` the task directions and weights.
    """
    d = T.shape[1]
    if not _range_ok(P, np.column_stack([T, t0])):
        return ClosedFormMeasure(0.0, np.zeros(d), U[:, 0].copy(), kind)
    Pp = np.linalg.pinv(P)
    M = Pp @ T
    m0 = Pp @ t0
    if not np.any(t0):
        _, s, Vt = np.linalg.svd(M)
        val = 0.0 if s[0] == 0 else 1.0 / s[0]
        worst = Vt[0]
    else:
        val = _inscribed_scale(m0, M)
        _, _, Vt = np.linalg.svd(M)
        worst = Vt[0]
    # per direction: the structure matrix maps U_i to w_i U_i
    per = np.array([_segment_scale(m0, M @ U[:, i]) for i in range(d)])
    return ClosedFormMeasure(float(val * factor), per * factor, worst, kind)


def mu_t(grasp: Grasp, twist_task: TaskEllipsoid) -> ClosedFormMeasure:
    """Structured twist-space quality ``mu_t`` (Definition 4.1, closed form eq. 4.12).

    ``mu_t = sigma_max^{-1/2}(B^T G (J_h J_h^T)^{-1} G^T B)``: the largest ``beta`` with
    ``G^T(B_beta)`` inside ``J_h(O^m)`` (friction cones do not restrict velocities).
    ``per_direction[i] = beta_i = delta_i^{-1} <G^T U_i, (J_h J_h^T)^{-1} G^T U_i>^{-1/2}``.
    A hand Jacobian without full row rank maps onto a flat ellipsoid; the measure is
    then 0 unless ``G^T B`` maps into its range (pseudo-inverse).  A twist ellipsoid with
    a centre ``d`` (eq. 4.6) is handled exactly (the thesis assumes ``d = 0``): the
    containment is a trust-region problem (:func:`max_norm_on_ellipsoid`).
    Units: twist per unit joint velocity.
    """
    grasp = _check_grasp(grasp)
    task = _check_space(twist_task, "twist", "twist_task", grasp.d)
    u = task.unit                       # at order one: mu_t(A) = mu_t(A / sigma) / sigma
    GT = grasp.G.T
    return _measure_in_image(grasp.J_h, GT @ u.A, GT @ u.centre, u.directions,
                             u.weights, "mu_t", 1.0 / task.scale)


def _nonzero_sigma_max(s: Any, argument: str, first_index: int = 0,
                       indices: np.ndarray | None = None) -> Any:
    """``sigma_max(J_h)`` (a float, or (N,) for a stack) checked non-zero: the divisor of
    ``mu_w`` (eqs. 4.11, 4.13).  Raises :class:`~gforce.errors.ZeroHandJacobian` naming
    ``argument`` (and, for a stack, the first zero grasp's index plus ``first_index``,
    mapped through ``indices`` if the stack is a selection of the caller's)."""
    bad = np.flatnonzero(np.asarray(s) == 0)
    if bad.size:
        j = first_index + int(bad[0])
        raise ZeroHandJacobian(argument, index=None if np.ndim(s) == 0 else
                               (j if indices is None else int(indices[j])))
    return s


def _sigma_max_jh(grasp: Grasp) -> float:
    """``sigma_max(J_h)`` of a grasp, > 0 (else :class:`~gforce.errors.ValidationError`)."""
    return _nonzero_sigma_max(float(np.linalg.norm(grasp.J_h, 2)), "grasp.J_h")


def _mu_w_closed(grasp: Grasp, task: TaskEllipsoid) -> ClosedFormMeasure:
    smax = _sigma_max_jh(grasp)
    u = task.unit                       # at order one: mu_w(A) = mu_w(A / sigma) / sigma
    return _measure_in_image(grasp.G, u.A, u.centre, u.directions, u.weights,
                             "mu_w", 1.0 / (smax * task.scale))
