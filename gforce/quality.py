"""Task-oriented grasp quality (thesis §4.2): task ellipsoids, ``mu_t``, ``mu_w``, PM, epsilon.

A task is modelled by two ellipsoids (eqs. 4.5–4.8): ``A_alpha = {alpha A x + c : |x| <= 1}``
in the wrench space and ``B_beta = {beta B x + d : |x| <= 1}`` in the twist space, with
structure matrices ``A = U Sigma U^T`` and ``B = U Delta U^T`` (task directions ``U``,
weights ``Sigma``, ``Delta``).  A grasp ``Omega = (G, K, J_h)`` (:class:`gforce.grasp.Grasp`)
is scored by

* ``mu_t`` (Definition 4.1, eq. 4.10): the largest ``beta`` with ``G^T(B_beta)`` inside the
  image ``J_h(O^m)`` of the unit joint-velocity ball -- closed form eq. 4.12;
* ``mu_w`` (Definition 4.2, eq. 4.11): the largest ``alpha`` with ``A_alpha`` inside
  ``W = G(O^n ∩ K)``, divided by ``sigma_max(J_h)`` -- closed form eq. 4.13 when
  ``K = R^n``, and a **certified bracket** with the real cones ``K`` (:func:`mu_w`
  with ``cones=True``);
* ``PM = mu_t^gamma mu_w^(1 - gamma)`` (eq. 4.15);
* the Ferrari–Canny epsilon metric (L1 / L-infinity), with linearised cones through qhull
  or with the exact cones.

Units: wrenches ``(f, m)`` in N and N m (planar ``(f_x, f_y, m_z)``), twists ``(v, w)``
in m/s and rad/s; ``mu_w`` is in wrench units per unit joint torque, ``mu_t`` in twist units
per unit joint velocity.

>>> import numpy as np
>>> g = Grasp.from_contacts([[1, 0], [-1, 0]], [[1, 0], [-1, 0]], "point", mu=0.5, planar=True)
>>> task = TaskEllipsoid.from_axes(np.eye(3), [1.0, 1.0, 0.5])
>>> closed = mu_w(g, task)                          # eq. 4.13, K = R^n
>>> exact = mu_w(g, task, cones=True, rtol=1e-3)    # eq. 4.11 with the friction cones
>>> bool(exact.lower <= exact.upper <= closed.value + 1e-12)
True
>>> round(float(mu_t(g, TaskEllipsoid(np.eye(3)))), 4)     # 1 / sigma_max(G), eq. 4.12
0.7071
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._validate import as_array, as_matrix, as_vector
from .cones import ContactCone, ContactModel, conic_form
from .errors import GforceError, ShapeError, SolverError, ValidationError
from .grasp import Grasp

__all__ = [
    "TaskEllipsoid",
    "peg_in_hole",
    "scribing",
    "planar_peg_in_hole",
    "ClosedFormMeasure",
    "MuWBracket",
    "PerformanceMeasure",
    "EpsilonResult",
    "mu_t",
    "mu_w",
    "performance_measure",
    "epsilon",
    "mu_t_batch",
    "mu_w_batch",
    "performance_measure_batch",
    "max_norm_on_ellipsoid",
    "check_gamma",
    "pm_from",
]

_SYM_RTOL = 1e-9


# =============================================================================
# Task ellipsoids (eqs. 4.1-4.9)
# =============================================================================


@dataclass(frozen=True, eq=False)
class TaskEllipsoid:
    """A task ellipsoid ``E_s = {s A x + centre : |x| <= 1}`` (eqs. 4.5, 4.6).

    Parameters
    ----------
    A:
        Structure matrix (d, d), symmetric positive definite (``A = U Sigma U^T``,
        eq. 4.7); d = 6 spatially (wrench ``(f, m)`` or twist ``(v, w)``), 3 planar.
    centre:
        (d,) centre ``c`` (wrench tasks: e.g. the gravity offset of eq. 4.1) or ``d``
        (twist tasks); zeros if omitted.
    space:
        ``"wrench"``, ``"twist"`` or ``None`` (either); :func:`mu_w` refuses a twist
        task and :func:`mu_t` a wrench task, to catch swapped arguments.
    name:
        A label for reports.

    >>> e = TaskEllipsoid.from_axes(np.eye(3), [4.0, 5.0, 2.0], space="wrench")
    >>> e.weights.tolist(), e.contains([4.0, 0.0, 0.0]), e.contains([4.0, 1.0, 0.0])
    ([2.0, 4.0, 5.0], True, False)
    """

    A: np.ndarray
    centre: np.ndarray | None = None
    space: str | None = None
    name: str = ""
    #: (d,) the weights ``sigma_i`` / ``delta_i`` (eigenvalues of ``A``, ascending)
    weights: np.ndarray = field(init=False, repr=False)
    #: (d, d) the task directions ``U_i`` (columns, matching ``weights``)
    directions: np.ndarray = field(init=False, repr=False)
    A_inv: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        A = as_matrix(self.A, "A")
        d = A.shape[0]
        if A.shape[1] != d:
            raise ShapeError("A", f"a structure matrix must be square, got shape {A.shape}")
        scale = max(float(np.max(np.abs(A))), np.finfo(float).tiny)
        asym = float(np.max(np.abs(A - A.T)))
        if asym > _SYM_RTOL * scale:
            i, j = np.unravel_index(int(np.argmax(np.abs(A - A.T))), A.shape)
            raise ValidationError("A", f"structure matrix must be symmetric (A = U Sigma U^T, "
                                  f"eq. 4.7); A[{i},{j}] - A[{j},{i}] = {A[i, j] - A[j, i]:.3g}",
                                  value=A)
        A = 0.5 * (A + A.T)
        w, U = np.linalg.eigh(A)
        if w[0] <= 1e-12 * max(w[-1], 0.0) or w[-1] <= 0:
            raise ValidationError(
                "A", f"structure matrix must be positive definite (every task direction needs "
                f"a weight > 0); smallest eigenvalue {w[0]:.3g}, largest {w[-1]:.3g}. A weight "
                "0 (a position- or force-controlled direction, §4.2.1) makes the ellipsoid "
                "degenerate: drop that direction or give it a small positive weight", value=A)
        c = np.zeros(d) if self.centre is None else as_vector(self.centre, "centre", d)
        if self.space not in (None, "wrench", "twist"):
            raise ValidationError("space", f"expected 'wrench', 'twist' or None, got "
                                  f"{self.space!r}", value=self.space)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "centre", c)
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "directions", U)
        object.__setattr__(self, "A_inv", (U / w) @ U.T)

    @classmethod
    def from_axes(cls, U: Any, weights: Any, centre: Any = None, *, space: str | None = None,
                  name: str = "") -> TaskEllipsoid:
        """``A = U diag(weights) U^T`` (eqs. 4.7, 4.8) from task directions and weights.

        ``U`` (d, d) has the task directions ``U_i`` as orthonormal columns; ``weights``
        (d,) are ``sigma_i`` (wrench) or ``delta_i`` (twist), > 0.  With ``U = I`` this is
        the axis-ratio form of eqs. 4.1–4.4: ``sum (y_i - c_i)^2 / r_i^2 <= s^2``.
        """
        Um = as_matrix(U, "U")
        d = Um.shape[0]
        if Um.shape[1] != d:
            raise ShapeError("U", f"task directions must form a square matrix, got {Um.shape}")
        err = float(np.max(np.abs(Um.T @ Um - np.eye(d))))
        if err > 1e-8:
            raise ValidationError("U", f"task directions must be orthonormal columns "
                                  f"(max |U^T U - I| = {err:.3g})", value=Um)
        w = as_vector(weights, "weights", d)
        for i, wi in enumerate(w):
            if wi <= 0:
                raise ValidationError("weights", f"task weight must be > 0, got {wi}", index=i,
                                      value=float(wi))
        return cls((Um * w) @ Um.T, centre, space, name)

    # -- geometry ----------------------------------------------------------
    @property
    def dim(self) -> int:
        """The space's dimension d."""
        return self.A.shape[0]

    @property
    def centred(self) -> bool:
        """True if the centre is 0 (the thesis' ``c = d = 0`` case)."""
        return not np.any(self.centre)

    def scale_of(self, y: Any) -> float:
        """The least ``s`` with ``y`` in ``E_s``: ``|A^{-1}(y - centre)|`` (eq. 4.9)."""
        v = as_vector(y, "y", self.dim)
        return float(np.linalg.norm(self.A_inv @ (v - self.centre)))

    def contains(self, y: Any, scale: float = 1.0, tol: float = 1e-12) -> bool:
        """True if ``y`` lies in ``E_scale``."""
        return self.scale_of(y) <= scale * (1 + tol) + tol

    def boundary(self, x: Any, scale: float = 1.0) -> np.ndarray:
        """The point ``scale A x/|x| + centre`` of ``E_scale``'s boundary, (d,)."""
        v = as_vector(x, "x", self.dim)
        r = float(np.linalg.norm(v))
        if r == 0:
            raise ValidationError("x", "direction must be non-zero")
        return scale * self.A @ (v / r) + self.centre

    def support(self, y: Any, scale: float = 1.0) -> float:
        """Support function ``max {y . e : e in E_scale} = y . centre + scale |A y|``."""
        v = as_vector(y, "y", self.dim)
        return float(v @ self.centre + scale * np.linalg.norm(self.A @ v))


def _check_space(task: Any, want: str, argument: str, d: int) -> TaskEllipsoid:
    if not isinstance(task, TaskEllipsoid):
        raise ValidationError(argument, f"expected a TaskEllipsoid, got {type(task).__name__}")
    if task.space is not None and task.space != want:
        raise ValidationError(argument, f"expected a {want} task ellipsoid, got a {task.space} "
                              "one (arguments swapped?)")
    if task.dim != d:
        raise ShapeError(argument, f"task ellipsoid has dimension {task.dim} but the grasp's "
                         f"{'wrench' if want == 'wrench' else 'twist'} space has {d}")
    return task


def peg_in_hole(r: Sequence[float], delta: Sequence[float], c1: float = 0.0, c2: float = 0.0
                ) -> tuple[TaskEllipsoid, TaskEllipsoid]:
    """The spatial peg-in-hole task of Example 4.1 (eqs. 4.1, 4.2), as (wrench, twist) tasks.

    The thesis fixes the structure, not the numbers: ``r`` (6,) are the ratios of the
    expected collision forces for ``(f_y, tau_z, tau_x, f_z, f_x, tau_y)`` in that order
    (eq. 4.1; the thesis lists the likelihoods ``-f_y, ±tau_z, ±tau_x, ±f_z, ±f_x,
    ±tau_y``), ``delta`` (6,) the motion ratios for ``(v_x, v_y, v_z, w_x, w_y, w_z)``
    (eq. 4.2; ``delta_2`` largest, then ``delta_5, delta_3, delta_1``).  The wrench
    ellipsoid is centred at ``f_y = -c1`` (the collision-force offset) and ``f_z = +c2``
    (gravity), as the formula of eq. 4.1 reads (its text prints the centre as
    ``(0, c1, c2, ...)``, a sign slip in ``c1``).
    """
    rr = as_vector(r, "r", 6)
    dd = as_vector(delta, "delta", 6)
    # wrench order (f_x, f_y, f_z, tau_x, tau_y, tau_z) <- (r5, r1, r4, r3, r6, r2)
    w = np.array([rr[4], rr[0], rr[3], rr[2], rr[5], rr[1]])
    wrench = TaskEllipsoid.from_axes(np.eye(6), w, [0.0, -float(c1), float(c2), 0, 0, 0],
                                     space="wrench", name="peg-in-hole (Ex. 4.1) wrench")
    twist = TaskEllipsoid.from_axes(np.eye(6), dd, space="twist",
                                    name="peg-in-hole (Ex. 4.1) twist")
    return wrench, twist


def scribing(r: Sequence[float], delta: Sequence[float], c: float = 0.0
             ) -> tuple[TaskEllipsoid, TaskEllipsoid]:
    """The scribing task of Example 4.2 (eqs. 4.3, 4.4), as (wrench, twist) tasks.

    ``r`` (6,) are the force ratios for ``(f_x, f_y, f_z, tau_x, tau_y, tau_z)`` (``r_1``,
    the normal force at the lead, the largest), ``delta`` (6,) the motion ratios for
    ``(v_x, ..., w_z)`` (``delta_5, delta_6`` the largest); the wrench ellipsoid is centred
    at ``f_x = -c`` (eq. 4.3).  The thesis gives no numbers for this example.
    """
    rr = as_vector(r, "r", 6)
    dd = as_vector(delta, "delta", 6)
    wrench = TaskEllipsoid.from_axes(np.eye(6), rr, [-float(c), 0, 0, 0, 0, 0], space="wrench",
                                     name="scribing (Ex. 4.2) wrench")
    twist = TaskEllipsoid.from_axes(np.eye(6), dd, space="twist", name="scribing (Ex. 4.2) twist")
    return wrench, twist


def planar_peg_in_hole() -> tuple[TaskEllipsoid, TaskEllipsoid]:
    """The planar peg-in-hole task of Example 4.3 with the thesis' values.

    ``U = I``, ``Sigma = diag(4, 5, 2)`` (printed ``diag(4,52)``) and
    ``Delta = diag(0.8, 0.7, 0.02)`` as printed: ``K^{-1} Sigma`` for the stiffness
    ``K = diag(5, 7, 100)`` of eq. 4.16 with ``5/7`` rounded to 0.7.  The printed,
    rounded ``Delta`` is what reproduces the thesis' optimum ``theta_11 = 0.475 rad``
    (Fig. 4.7); the unrounded ``5/7`` moves it to 0.464 rad.

    >>> w, t = planar_peg_in_hole()
    >>> w.weights.tolist(), t.A.diagonal().tolist()
    ([2.0, 4.0, 5.0], [0.8, 0.7, 0.02])
    """
    wrench = TaskEllipsoid.from_axes(np.eye(3), [4.0, 5.0, 2.0], space="wrench",
                                     name="planar peg-in-hole (Ex. 4.3) wrench")
    twist = TaskEllipsoid.from_axes(np.eye(3), [0.8, 0.7, 0.02], space="twist",
                                    name="planar peg-in-hole (Ex. 4.3) twist")
    return wrench, twist


# =============================================================================
# Closed forms (Prop. 4.1, eqs. 4.12, 4.13) and the centred-ellipsoid generalisation
# =============================================================================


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
        for ``mu_t``; its wrench counterpart for ``mu_w``).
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
    task = _check_space(twist_task, "twist", "twist_task", grasp.d)
    GT = grasp.G.T
    return _measure_in_image(grasp.J_h, GT @ task.A, GT @ task.centre, task.directions,
                             task.weights, "mu_t", 1.0)


def _mu_w_closed(grasp: Grasp, task: TaskEllipsoid) -> ClosedFormMeasure:
    smax = float(np.linalg.norm(grasp.J_h, 2))
    if smax == 0:
        raise ValidationError("grasp.J_h", "hand Jacobian is zero: mu_w (eq. 4.11) divides by "
                              "sigma_max(J_h)")
    return _measure_in_image(grasp.G, task.A, task.centre, task.directions, task.weights,
                             "mu_w", 1.0 / smax)


# =============================================================================
# Contact-force blocks: vectorised projections, margins and section supports
# =============================================================================


class _Blocks:
    """Per-contact index sets of a stacked force ``x`` (n,), grouped by cone kind.

    Every method takes ``X`` (N, n) and works on all N rows at once.
    """

    def __init__(self, cones: Sequence[ContactCone]) -> None:
        self.k = len(cones)
        offs = np.concatenate([[0], np.cumsum([c.dim for c in cones])]).astype(int)
        self.n = int(offs[-1])
        groups: dict[str, list] = {"fl": [], "lo": [], "se": [], "sp": []}
        lip = np.empty(self.k)
        for i, c in enumerate(cones):
            o = int(offs[i])
            m = c.model
            if m in (ContactModel.FRICTIONLESS, ContactModel.PLANAR_FRICTIONLESS):
                groups["fl"].append((i, [o]))
                lip[i] = 1.0
            elif m is ContactModel.PLANAR_POINT_WITH_FRICTION:
                groups["lo"].append((i, [o, -1, o + 1], c.mu))
                lip[i] = math.sqrt(1 + 1 / c.mu ** 2)
            elif m is ContactModel.POINT_WITH_FRICTION:
                groups["lo"].append((i, [o, o + 1, o + 2], c.mu))
                lip[i] = math.sqrt(1 + 1 / c.mu ** 2)
            else:
                key = "se" if c.elliptic else "sp"
                groups[key].append((i, [o, o + 1, o + 2, o + 3], c.mu, c.gamma))
                kap = max(1 / c.mu, 1 / c.gamma)
                lip[i] = math.sqrt(1 + kap * kap)
        self.lip = lip
        self.normals = np.array([int(offs[i]) + c.normal_index for i, c in enumerate(cones)])
        self.fl = (np.array([g[0] for g in groups["fl"]], dtype=int),
                   np.array([g[1][0] for g in groups["fl"]], dtype=int))
        lo = groups["lo"]
        # planar point contacts have one tangential component: pad with a zero column
        self.lo = (np.array([g[0] for g in lo], dtype=int),
                   np.array([g[1] for g in lo], dtype=int).reshape(-1, 3),
                   np.array([g[2] for g in lo], dtype=float))
        self.se = self._soft(groups["se"])
        self.sp = self._soft(groups["sp"])

    @staticmethod
    def _soft(g: list) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return (np.array([x[0] for x in g], dtype=int),
                np.array([x[1] for x in g], dtype=int).reshape(-1, 4),
                np.array([x[2] for x in g], dtype=float),
                np.array([x[3] for x in g], dtype=float))

    @staticmethod
    def _tang(X: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """Tangential parts (N, j, 2) of the contacts ``idx`` (j, 3); column -1 means 0."""
        T = np.zeros(X.shape[:1] + (idx.shape[0], 2))
        T[:, :, 0] = X[:, idx[:, 0]]
        has2 = idx[:, 1] >= 0
        if np.any(has2):
            T[:, has2, 1] = X[:, idx[has2, 1]]
        return T

    # -- projections -----------------------------------------------------
    def project(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Euclidean projection of every row onto ``K``; also the per-contact norms (N, k)."""
        P = np.zeros_like(X)
        norms = np.zeros((X.shape[0], self.k))
        ci, ni = self.fl
        if ci.size:
            v = np.maximum(X[:, ni], 0.0)
            P[:, ni] = v
            norms[:, ci] = v
        ci, idx, mu = self.lo
        if ci.size:
            T = self._tang(X, idx)
            nn = X[:, idx[:, 2]]
            Tp, npj, nrm = _proj_lorentz(T, nn, mu)
            P[:, idx[:, 0]] = Tp[:, :, 0]
            has2 = idx[:, 1] >= 0
            if np.any(has2):
                P[:, idx[has2, 1]] = Tp[:, has2, 1]
            P[:, idx[:, 2]] = npj
            norms[:, ci] = nrm
        for grp, fn in ((self.se, _proj_soft_elliptic), (self.sp, _proj_soft_product)):
            ci, idx, mu, gam = grp
            if ci.size:
                Y = fn(X[:, idx], mu, gam)
                P[:, idx] = Y
                norms[:, ci] = np.linalg.norm(Y, axis=-1)
        return P, norms

    def margins(self, X: np.ndarray) -> np.ndarray:
        """Cone margins ``f_n - h(x_i)`` (N, k), N."""
        out = np.zeros((X.shape[0], self.k))
        ci, ni = self.fl
        if ci.size:
            out[:, ci] = X[:, ni]
        ci, idx, mu = self.lo
        if ci.size:
            r = np.linalg.norm(self._tang(X, idx), axis=-1)
            out[:, ci] = X[:, idx[:, 2]] - r / mu
        for grp, ell in ((self.se, True), (self.sp, False)):
            ci, idx, mu, gam = grp
            if ci.size:
                Y = X[:, idx]
                a = np.linalg.norm(Y[..., :2], axis=-1) / mu
                b = np.abs(Y[..., 3]) / gam
                h = np.hypot(a, b) if ell else np.maximum(a, b)
                out[:, ci] = Y[..., 2] - h
        return out

    def section(self, X: np.ndarray) -> np.ndarray:
        """``max { g_i . x_i : x_i in K_i, f_n = 1 }`` for rows ``g`` (N, k) (L1/L-inf support)."""
        out = np.zeros((X.shape[0], self.k))
        ci, ni = self.fl
        if ci.size:
            out[:, ci] = X[:, ni]
        ci, idx, mu = self.lo
        if ci.size:
            r = np.linalg.norm(self._tang(X, idx), axis=-1)
            out[:, ci] = X[:, idx[:, 2]] + mu * r
        for grp, ell in ((self.se, True), (self.sp, False)):
            ci, idx, mu, gam = grp
            if ci.size:
                Y = X[:, idx]
                a = mu * np.linalg.norm(Y[..., :2], axis=-1)
                b = gam * np.abs(Y[..., 3])
                out[:, ci] = Y[..., 2] + (np.hypot(a, b) if ell else a + b)
        return out


    def section_points(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-contact section supports (N, k) and their maximisers (N, n) at ``f_n = 1``."""
        out = np.zeros((X.shape[0], self.k))
        P = np.zeros_like(X)
        ci, ni = self.fl
        if ci.size:
            out[:, ci] = X[:, ni]
            P[:, ni] = 1.0
        ci, idx, mu = self.lo
        if ci.size:
            T = self._tang(X, idx)
            r = np.linalg.norm(T, axis=-1)
            out[:, ci] = X[:, idx[:, 2]] + mu * r
            with np.errstate(divide="ignore", invalid="ignore"):
                Tu = np.where(r[..., None] > 0, T / np.where(r > 0, r, 1.0)[..., None], 0.0)
            P[:, idx[:, 0]] = mu * Tu[:, :, 0]
            has2 = idx[:, 1] >= 0
            if np.any(has2):
                P[:, idx[has2, 1]] = (mu * Tu[:, :, 1])[:, has2]
            P[:, idx[:, 2]] = 1.0
        for grp, ell in ((self.se, True), (self.sp, False)):
            ci, idx, mu, gam = grp
            if ci.size:
                Y = X[:, idx]
                gt = Y[..., :2]
                gm = Y[..., 3]
                rt = np.linalg.norm(gt, axis=-1)
                Xi = np.zeros_like(Y)
                Xi[..., 2] = 1.0
                if ell:
                    nrm = np.hypot(mu * rt, gam * gm)
                    out[:, ci] = Y[..., 2] + nrm
                    with np.errstate(divide="ignore", invalid="ignore"):
                        inv = np.where(nrm > 0, 1.0 / np.where(nrm > 0, nrm, 1.0), 0.0)
                    Xi[..., :2] = (mu * mu * inv)[..., None] * gt
                    Xi[..., 3] = gam * gam * inv * gm
                else:
                    out[:, ci] = Y[..., 2] + mu * rt + gam * np.abs(gm)
                    with np.errstate(divide="ignore", invalid="ignore"):
                        inv = np.where(rt > 0, 1.0 / np.where(rt > 0, rt, 1.0), 0.0)
                    Xi[..., :2] = (mu * inv)[..., None] * gt
                    Xi[..., 3] = gam * np.sign(gm)
                P[:, idx] = Xi
        return out, P


def _proj_lorentz(T: np.ndarray, nn: np.ndarray, mu: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project ``(t, n)`` onto ``{|t| <= mu n}``: T (N, j, 2), nn (N, j) -> (Tp, np, norm)."""
    r = np.linalg.norm(T, axis=-1)
    inside = r <= mu * nn
    polar = mu * r <= -nn
    s = (mu * r + nn) / (1.0 + mu * mu)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(r > 0, mu * s / np.where(r > 0, r, 1.0), 0.0)
    Tp = T * f[..., None]
    npj = s.copy()
    nrm = s * np.sqrt(1.0 + mu * mu)
    Tp = np.where(inside[..., None], T, Tp)
    npj = np.where(inside, nn, npj)
    nrm = np.where(inside, np.hypot(r, nn), nrm)
    Tp = np.where(polar[..., None], 0.0, Tp)
    npj = np.where(polar, 0.0, npj)
    nrm = np.where(polar, 0.0, nrm)
    return Tp, npj, nrm


def _proj_soft_elliptic(Y: np.ndarray, mu: np.ndarray, gam: np.ndarray) -> np.ndarray:
    """Project ``(f_t1, f_t2, f_n, m_n)`` rows (N, j, 4) onto ``|(f_t/mu, m_n/gamma)| <= f_n``.

    KKT: ``z = z0 / (1 + lam / (a^2 n))``, ``n = n0 + lam`` with ``a = (mu, mu, gamma)``;
    ``|z/a| / n`` decreases in ``lam``, so ``lam`` is found by bisection (vectorised).
    """
    z0 = Y[..., [0, 1, 3]]
    n0 = Y[..., 2]
    a = np.stack([mu, mu, gam], axis=-1)[None]
    inside = np.linalg.norm(z0 / a, axis=-1) <= n0
    polar = np.linalg.norm(z0 * a, axis=-1) <= -n0
    lo = np.maximum(0.0, -n0)
    hi = np.maximum(1.0, np.abs(n0)) + np.linalg.norm(z0 / a, axis=-1)

    def f_minus_1(lam: np.ndarray) -> np.ndarray:
        n = n0 + lam
        den = a * a * n[..., None] + lam[..., None]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.linalg.norm(a * z0 / den, axis=-1) - 1.0

    for _ in range(110):
        mid = 0.5 * (lo + hi)
        pos = f_minus_1(mid) > 0
        lo = np.where(pos, mid, lo)
        hi = np.where(pos, hi, mid)
    lam = hi
    n = n0 + lam
    z = z0 * (a * a * n[..., None]) / (a * a * n[..., None] + lam[..., None])
    out = np.stack([z[..., 0], z[..., 1], n, z[..., 2]], axis=-1)
    out = np.where(inside[..., None], Y, out)
    return np.where(polar[..., None], 0.0, out)


def _proj_soft_product(Y: np.ndarray, mu: np.ndarray, gam: np.ndarray) -> np.ndarray:
    """Project rows (N, j, 4) onto ``{|f_t| <= mu f_n, |m_n| <= gamma f_n}`` exactly.

    By symmetry in ``f_t`` the problem reduces to ``v = (r, n, m)``, ``r = |f_t|``, and the
    polyhedral cone ``{r <= mu n, |m| <= gamma n}``; its projection is the closest of the
    projections onto the spans of its faces that lies in the cone (face enumeration).
    """
    t = Y[..., :2]
    r = np.linalg.norm(t, axis=-1)
    v = np.stack([r, Y[..., 2], Y[..., 3]], axis=-1)            # (N, j, 3)
    one = np.ones_like(mu)
    zero = np.zeros_like(mu)
    a = np.stack([np.stack([one, -mu, zero], -1), np.stack([zero, -gam, one], -1),
                  np.stack([zero, -gam, -one], -1)], axis=-2)    # (j, 3 faces, 3)
    cands = [v, np.zeros_like(v)]
    for f in range(3):
        af = a[:, f]
        cands.append(v - (np.sum(v * af, -1) / np.sum(af * af, -1))[..., None] * af)
    for f, g in ((0, 1), (0, 2), (1, 2)):
        e = np.cross(a[:, f], a[:, g])
        cands.append((np.sum(v * e, -1) / np.sum(e * e, -1))[..., None] * e)
    C = np.stack(cands, axis=-2)                                 # (N, j, 8, 3)
    viol = np.einsum("jfc,njkc->njkf", a, C).max(axis=-1)        # (N, j, 8)
    scale = 1e-12 * (1.0 + np.linalg.norm(v, axis=-1))[..., None]
    dist = np.linalg.norm(C - v[..., None, :], axis=-1)
    dist = np.where(viol <= scale, dist, np.inf)
    best = np.take_along_axis(C, np.argmin(dist, axis=-1)[..., None, None], axis=-2)[..., 0, :]
    rp = np.maximum(best[..., 0], 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(r > 0, rp / np.where(r > 0, r, 1.0), 0.0)
    out = np.empty_like(Y)
    out[..., :2] = t * f[..., None]
    out[..., 2] = best[..., 1]
    out[..., 3] = best[..., 2]
    return out


# =============================================================================
# The reachable wrench set W = G(K ∩ {phi(x) <= 1}) and its inscribed ellipsoid
# =============================================================================

_NORMS = ("l2", "l1", "linf")


class _ReachableSet:
    """``W = G(K ∩ {phi(x) <= 1})`` with ``phi`` = ``|x|`` (eq. 4.11), ``sum f_n`` (L1) or
    ``max f_n`` (L-inf), its closed-form support function and its conic description.

    Point contacts with ``mu = 0`` transmit only ``f_n``; they are treated as frictionless
    (their tangential columns dropped) so that ``K`` has an interior.
    """

    def __init__(self, grasp: Grasp, norm: str, free: bool = False) -> None:
        if norm not in _NORMS:
            raise ValidationError("norm", f"expected one of {_NORMS}, got {norm!r}", value=norm)
        self.norm = norm
        # free: K = R^n (Prop. 4.1's assumption), L2 only -- a cross-check of eq. 4.13
        self.free = bool(free) and norm == "l2"
        cones = []
        cols = []
        offs = grasp.offsets
        for i, c in enumerate(grasp.cones):
            o = int(offs[i])
            if c.model in (ContactModel.POINT_WITH_FRICTION,
                           ContactModel.PLANAR_POINT_WITH_FRICTION) and c.mu == 0:
                m = ContactModel.PLANAR_FRICTIONLESS if c.model.planar else \
                    ContactModel.FRICTIONLESS
                cones.append(ContactCone(m, 0.0, index=i))
                cols.append(o + c.normal_index)
            else:
                cones.append(c)
                cols.extend(range(o, o + c.dim))
        self.cones = tuple(cones)
        self.cols = np.array(cols, dtype=int)
        self.n_full = grasp.n
        self.G = np.ascontiguousarray(grasp.G[:, self.cols])
        self.d, self.n = self.G.shape
        self.blocks = _Blocks(self.cones)
        self.form = conic_form(self.cones)
        U, s, Vt = np.linalg.svd(self.G, full_matrices=True)
        self.sv = s
        self.left = U
        rank_tol = 1e-12 * max(float(s[0]) if s.size else 0.0, 1e-300)
        self.full_rank = s.size == self.d and float(s[-1]) > rank_tol
        self.smin = float(s[-1]) if self.full_rank else 0.0
        self.Gpinv = np.linalg.pinv(self.G) if self.full_rank else None
        k = self.blocks.k
        # phi(x + delta) <= phi(x) + nu |delta| on K
        self.nu = {"l2": 1.0, "l1": math.sqrt(k), "linf": 1.0}[norm]
        # owner[j]: the contact that force component j belongs to
        self.owner = np.repeat(np.arange(k), [c.dim for c in self.cones])

    def expand(self, x: np.ndarray) -> np.ndarray:
        """Effective forces (n_eff,) -> the grasp's force vector (n,)."""
        out = np.zeros(self.n_full)
        out[self.cols] = x
        return out

    def phi(self, X: np.ndarray) -> np.ndarray:
        """The force norm of rows X (N, n) (for forces in K)."""
        if self.norm == "l2":
            return np.linalg.norm(X, axis=-1)
        fn = X[:, self.blocks.normals]
        return fn.sum(axis=-1) if self.norm == "l1" else fn.max(axis=-1)

    def support(self, Y: np.ndarray) -> np.ndarray:
        """``h_W(y) = max { y . G x : x in K, phi(x) <= 1 }`` for rows Y (N, d), in closed form.

        L2 (eq. 4.11): ``|Pi_K(G^T y)|`` -- for a closed convex cone ``K``,
        ``max {g . x : x in K, |x| <= 1} = |Pi_K(g)|`` (Moreau decomposition); the
        projection is blockwise.  L1: ``max(0, max_i s_i)``; L-inf: ``sum_i max(0, s_i)``
        with ``s_i`` the support of contact i's cone section at ``f_n = 1``.
        """
        Gt = Y @ self.G
        if self.free:
            return np.linalg.norm(Gt, axis=-1)
        if self.norm == "l2":
            _, nr = self.blocks.project(Gt)
            return np.sqrt(np.sum(nr * nr, axis=-1))
        s = np.maximum(self.blocks.section(Gt), 0.0)
        return s.max(axis=-1) if self.norm == "l1" else s.sum(axis=-1)

    def support_points(self, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Support values ``h_W(y)`` (N,) and maximising forces ``x`` (N, n_eff) for rows Y.

        Each ``x`` lies in ``K`` with ``phi(x) <= 1`` by construction (a cone projection
        scaled into the unit ball, or cone-section maximisers), and ``y . G x = h_W(y)``.
        """
        Gt = Y @ self.G
        if self.norm == "l2":
            if self.free:
                P, h = Gt, np.linalg.norm(Gt, axis=-1)
            else:
                P, nr = self.blocks.project(Gt)
                h = np.sqrt(np.sum(nr * nr, axis=-1))
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = np.where(h > 0, 1.0 / np.where(h > 0, h, 1.0), 0.0)
            return h, P * inv[:, None]
        S, P = self.blocks.section_points(Gt)
        pos = S > 0
        owner = self.owner
        if self.norm == "linf":
            return np.where(pos, S, 0.0).sum(axis=-1), P * pos[:, owner]
        j = np.argmax(S, axis=-1)
        h = np.maximum(S[np.arange(S.shape[0]), j], 0.0)
        keep = (owner[None, :] == j[:, None]) & (h > 0)[:, None]
        return h, P * keep


def _clarabel():
    try:
        import clarabel
    except ImportError as exc:  # pragma: no cover - clarabel is a hard dependency
        from .errors import BackendUnavailable
        raise BackendUnavailable("the cone-aware quality measures need clarabel "
                                 "(pip install clarabel)") from exc
    return clarabel


def _cone_rows(W: _ReachableSet, clarabel) -> tuple[np.ndarray, list]:
    """Rows ``-A_K`` (so that ``s = A_K x`` lies in the product cone) and Clarabel cones."""
    cones = []
    for kind, size in W.form.blocks:
        cones.append(clarabel.NonnegativeConeT(size) if kind == "nonneg"
                     else clarabel.SecondOrderConeT(size))
    return -W.form.A, cones


def _settings(clarabel):
    st = clarabel.DefaultSettings()
    st.verbose = False
    st.tol_gap_abs = 1e-10
    st.tol_gap_rel = 1e-10
    st.tol_feas = 1e-10
    st.presolve_enable = False
    return st


_OK = ("Solved", "AlmostSolved")
#: ``c`` counts as interior to ``W`` if a ball of radius ``> _INTERIOR_RTOL sigma_max(G)``
#: about it is certified (``W`` is about ``sigma_max(G)`` across)
_INTERIOR_RTOL = 1e-9


def _closure(W: _ReachableSet, c: np.ndarray
             ) -> tuple[bool, np.ndarray | None, float, np.ndarray, float, int]:
    """Is ``c`` interior to ``W``?  ``(interior, x_c, r_c, y, gap, n_solves)``.

    One SOCP: ``max tau  s.t.  G x = c,  margin_i(x) >= L_i tau,  phi(x) <= 1 - tau``.
    If ``interior``: ``x_c`` (n_eff,) in ``K`` with ``G x_c = c`` and the ball ``c + r_c B``
    lies in ``W``, certified from ``x_c``'s margins (``r_c = sigma_min(G) min(margin_i /
    L_i, (1 - phi(x_c)) / nu) > 0``, ``L_i`` the Lipschitz constant of contact i's margin).
    Otherwise ``y`` (d,) is a unit certificate with ``h_W(y) - c . y = gap`` (~0): the
    hyperplane ``y`` separates ``c`` from the interior of ``W``.
    """
    d, n = W.d, W.n
    if not W.full_rank:
        y = W.left[:, -1].copy()
        if y @ c < 0:
            y = -y
        return False, None, 0.0, y, float(W.support(y[None])[0] - y @ c), 0
    if W.free:
        assert W.Gpinv is not None
        x = W.Gpinv @ c
        r_c = W.smin * (1.0 - float(np.linalg.norm(x)))
        if r_c > _INTERIOR_RTOL * float(W.sv[0]):
            return True, x, r_c, np.zeros(d), 0.0, 0
        y = np.linalg.solve(W.G @ W.G.T, c)
        y /= np.linalg.norm(y)
        return False, None, 0.0, y, float(W.support(y[None])[0] - y @ c), 0
    import scipy.sparse as sp
    cl = _clarabel()
    AK, kcones = _cone_rows(W, cl)
    nK = AK.shape[0]
    E = np.zeros(n)
    E[W.blocks.normals] = W.blocks.lip
    normals = W.blocks.normals
    rows = [np.hstack([W.G, np.zeros((d, 1))]), np.hstack([AK, (W.form.A @ E)[:, None]])]
    cones = [cl.ZeroConeT(d)] + kcones
    b = [c, np.zeros(nK)]
    if W.norm == "l2":
        blk = np.zeros((n + 1, n + 1))
        blk[0, n] = 1.0
        blk[1:, :n] = -np.eye(n)
        rows.append(blk)
        cones.append(cl.SecondOrderConeT(n + 1))
        bb = np.zeros(n + 1)
        bb[0] = 1.0
        b.append(bb)
    else:
        m = 1 if W.norm == "l1" else normals.size
        r = np.zeros((m, n + 1))
        if W.norm == "l1":
            r[0, normals] = 1.0
        else:
            r[np.arange(m), normals] = 1.0
        r[:, n] = 1.0
        rows.append(r)
        cones.append(cl.NonnegativeConeT(m))
        b.append(np.ones(m))
    q = np.zeros(n + 1)
    q[n] = -1.0
    solver = cl.DefaultSolver(sp.csc_matrix((n + 1, n + 1)), q, sp.csc_matrix(np.vstack(rows)),
                              np.concatenate(b), cones, _settings(cl))
    sol = solver.solve()
    status = str(sol.status)
    if status not in _OK:
        raise SolverError(f"force-closure SOCP failed with status {status}", solver="clarabel",
                          status=status)
    x = np.asarray(sol.x)[:n]
    x = x + W.Gpinv @ (c - W.G @ x)
    marg = W.blocks.margins(x[None])[0]
    slack = 1.0 - float(W.phi(x[None])[0])
    r_c = W.smin * min(float(np.min(marg / W.blocks.lip)), slack / W.nu)
    # a ball below rounding level (relative to the size of W) is no interior
    if r_c > _INTERIOR_RTOL * float(W.sv[0]):
        return True, x, r_c, np.zeros(d), 0.0, 1
    ydual = np.asarray(sol.z)[:d]
    best: tuple[np.ndarray, float] | None = None
    for y in (ydual, -ydual, W.left[:, -1], -W.left[:, -1]):
        ny = float(np.linalg.norm(y))
        if ny == 0:
            continue
        y = y / ny
        gap = float(W.support(y[None])[0] - y @ c)
        if best is None or gap < best[1]:
            best = (y, gap)
    assert best is not None
    return False, None, 0.0, best[0], best[1], 1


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


def _polyhedral_rows(W: _ReachableSet) -> np.ndarray | None:
    """Rows ``C`` (p, n_eff) with ``K = {x : C x >= 0}``, or None if some cone of ``W`` is
    not polyhedral (frictionless contacts: one row ``f_n >= 0``; planar point contacts
    with friction: the two rows ``mu f_n -+ f_t >= 0``, normalised)."""
    rows = []
    o = 0
    for c in W.cones:
        m = c.model
        if m in (ContactModel.FRICTIONLESS, ContactModel.PLANAR_FRICTIONLESS):
            r = np.zeros(W.n)
            r[o] = 1.0
            rows.append(r)
        elif m is ContactModel.PLANAR_POINT_WITH_FRICTION:
            s = math.sqrt(1.0 + c.mu * c.mu)
            for sg in (-1.0, 1.0):
                r = np.zeros(W.n)
                r[o], r[o + 1] = sg / s, c.mu / s
                rows.append(r)
        else:
            return None
        o += c.dim
    return np.array(rows) if rows else None


def _svec_index(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(rows, cols, scale)`` of Clarabel's PSD-triangle vectorisation of an n x n matrix
    (upper triangle, column by column, off-diagonal entries times sqrt(2))."""
    I, J = np.triu_indices(n)
    order = np.lexsort((I, J))
    I, J = I[order], J[order]
    return I, J, np.where(I == J, 1.0, math.sqrt(2.0))


def _dnn_lower(W: _ReachableSet, A_inv: np.ndarray) -> tuple[float, np.ndarray] | None:
    """A certified lower bound on ``alpha* = min_{|z|=1} |Pi_K(M^T z)|``, ``M = A^{-1} G``,
    for a polyhedral ``K = {x : C x >= 0}`` (L2 norm, centred task), by one small SDP.

    By Moreau, ``|Pi_K(g)|^2 = dist^2(g, K°)`` and ``K° = {-C^T nu : nu >= 0}`` (Farkas), so
    ``alpha*^2 = min { |M^T z + C^T nu|^2 : |z| = 1, nu >= 0 }`` and ``alpha*^2 >= lam`` as
    soon as the quadratic form ``Q(z, nu) = |M^T z + C^T nu|^2 - lam |z|^2`` is
    nonnegative on ``R^d x R^p_+``.  A sufficient (doubly-nonnegative) condition:
    ``H(lam) = [[M M^T - lam I, M C^T], [C M^T, C C^T]] = S + [[0, 0], [0, N]]`` with
    ``S ⪰ 0`` and ``N >= 0`` entrywise (zero diagonal), since then
    ``Q = [z; nu]^T S [z; nu] + nu^T N nu >= 0`` for ``nu >= 0``.  The SDP maximises
    ``lam`` with the margin ``S ⪰ eta I``; the returned bound is then *re-certified in
    floating point*, independently of the solver: ``N`` is clipped to ``>= 0``,
    ``S = H(lam) - N`` is formed and its smallest eigenvalue (LAPACK, error ``~ eps |S|``)
    must exceed ``1e-12 (d + p) max|H|`` -- far above the rounding of ``H`` itself.  If it
    does not (an inaccurate solve), the margin is raised and the SDP re-solved; None if
    that fails too.  The relaxation is often exact (polyhedral pieces, symmetric grasps:
    the 18-contact frictionless cube, where the inscribed ball touches ``W'`` along a
    whole 2-sphere of pure moments and no inner polytope of support points reaches
    ``rtol = 1e-2`` with thousands of points); when it is not, it is merely one more lower
    bound.  Also returns the top eigenvector of the dual moment matrix's ``z`` block, a
    guess of the minimising direction.  (d, n) are ``W``'s; the SDP has a
    ``(d + p)``-square PSD block and ``p (p - 1) / 2`` sign constraints.
    """
    import scipy.sparse as sp

    C = _polyhedral_rows(W)
    if C is None or W.norm != "l2" or W.free:
        return None
    cl = _clarabel()
    M = A_inv @ W.G
    scale = float(np.linalg.norm(M, 2)) ** 2
    if not (scale > 0 and math.isfinite(scale)):
        return None
    Mn = M / math.sqrt(scale)
    d, p = Mn.shape[0], C.shape[0]
    Bc = C @ Mn.T
    H = np.block([[Mn @ Mn.T, Bc.T], [Bc, C @ C.T]])
    nt = d + p
    hmax = max(1.0, float(np.max(np.abs(H))))
    I, J, sc = _svec_index(nt)
    pos = np.full((nt, nt), -1, dtype=int)
    pos[I, J] = np.arange(I.size)
    ii, jj = np.triu_indices(p, 1)
    nv = 1 + ii.size
    rows = np.concatenate([pos[np.arange(d), np.arange(d)], pos[d + ii, d + jj]])
    cols = np.concatenate([np.zeros(d, dtype=int), 1 + np.arange(ii.size)])
    vals = np.concatenate([np.ones(d), np.full(ii.size, math.sqrt(2.0))])
    A_psd = sp.csc_matrix((vals, (rows, cols)), shape=(I.size, nv))
    A_nn = sp.hstack([sp.csc_matrix((ii.size, 1)), -sp.identity(ii.size)])
    Acl = sp.vstack([A_psd, A_nn]).tocsc()
    q = np.zeros(nv)
    q[0] = -1.0
    cones = [cl.PSDTriangleConeT(nt)] + ([cl.NonnegativeConeT(ii.size)] if ii.size else [])
    st = _settings(cl)
    for eta in (1e-8 * hmax, 1e-6 * hmax):
        b = np.concatenate([(H - eta * np.eye(nt))[I, J] * sc, np.zeros(ii.size)])
        try:
            sol = cl.DefaultSolver(sp.csc_matrix((nv, nv)), q, Acl, b, cones, st).solve()
        except (RuntimeError, ValueError):               # pragma: no cover
            return None
        if str(sol.status) not in _OK:
            continue
        x = np.asarray(sol.x)
        lam = float(x[0])
        Nv = np.maximum(x[1:], 0.0)
        S = H.copy()
        S[np.arange(d), np.arange(d)] -= lam
        S[d + ii, d + jj] -= Nv
        S[d + jj, d + ii] -= Nv
        if not np.all(np.isfinite(S)) or lam <= 0:
            continue
        if float(np.linalg.eigvalsh(S)[0]) >= 1e-12 * nt * hmax:
            zd = np.asarray(sol.z)[:I.size]
            X = np.zeros((nt, nt))
            X[I, J] = zd / sc
            X[J, I] = zd / sc
            hint = np.linalg.eigh(X[:d, :d])[1][:, -1]
            return math.sqrt(lam * scale), hint
    return None


@dataclass(frozen=True)
class _Bracket:
    lower: float
    upper: float
    direction: np.ndarray      # unit z (task coordinates) of the best upper bound
    forces: np.ndarray         # (n,) support forces in direction A^{-1} z
    closure: bool
    certificate: np.ndarray    # unit y = A^{-1} z / |A^{-1} z| (wrench-space normal)
    gap: float
    n_evals: int
    n_facets: int
    elapsed: float


def _bracket(W: _ReachableSet, A: np.ndarray, c: np.ndarray, rtol: float, max_evals: int,
             what: str, max_time: float | None = None) -> _Bracket:
    """Certified ``alpha* = min_{|z|=1} f(z)``, ``f(z) = h_W(A^{-1} z) - c . A^{-1} z``.

    ``f`` is the support function of ``W' = A^{-1}(W - c)``; ``alpha*`` is the radius of the
    largest ball about 0 in ``W'``.  Upper bounds: ``f`` at sampled directions, improved by
    a descent on the sphere.  Lower bounds: the force-closure ball, the SDP of
    :func:`_dnn_lower` (polyhedral cones), and the inradius of the hull of support points,
    refined in batches along the normals of its deficient facets.  See :func:`mu_w` for
    the argument.
    """
    t0 = time.perf_counter()
    d = W.d
    interior, _, r_c, ycert, gap, ns = _closure(W, c)
    if not interior:
        return _Bracket(0.0, 0.0, ycert.copy(), np.zeros(W.n_full), False, ycert,
                        max(gap, 0.0), ns, 0, time.perf_counter() - t0)
    A_inv = np.linalg.inv(A)
    A_inv = 0.5 * (A_inv + A_inv.T)
    best = {"f": math.inf, "z": np.eye(d)[0], "x": np.zeros(W.n)}
    n_evals = 0

    def evaluate(Zn: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Support values f (N,), support points of W' (N, d) and their pulled-in copies."""
        nonlocal n_evals
        h, X = W.support_points(Zn @ A_inv)
        Qp = (X @ W.G.T - c) @ A_inv              # support points of W' = A^{-1}(W - c)
        f = np.einsum("ij,ij->i", Qp, Zn)
        # the hull gets the points pulled towards 0 (still in W', which is star-shaped
        # about 0) by distinct tiny factors: this breaks the exact coplanarities of
        # polyhedral pieces of W, on which qhull's incremental mode is fragile
        Qin = Qp * (1.0 - 1e-8 * (1.0 + rng.random(Qp.shape[0])))[:, None]
        j = int(np.argmin(f))
        if f[j] < best["f"]:
            best.update(f=float(f[j]), z=Zn[j].copy(), x=X[j].copy())
        n_evals += Zn.shape[0]
        return f, Qp, Qin

    def out_of_budget() -> str | None:
        if n_evals >= max_evals:
            return f"{max_evals} support evaluations (max_evals)"
        if max_time is not None and time.perf_counter() - t0 >= max_time:
            return f"{max_time:g} s (max_time)"
        return None

    rng = np.random.default_rng(0)
    pts: list[np.ndarray] = []
    eye = np.eye(d)
    # qhull-free lower bound: the closure SOCP certified c + r_c B inside W, so W' contains
    # the ball of radius r_c sigma_min(A^{-1}) = r_c / sigma_max(A) about 0
    low_ball = r_c / float(np.max(np.abs(np.linalg.eigvalsh(0.5 * (A + A.T)))))
    f0, _, Q0 = evaluate(np.concatenate([eye, -eye]))
    pts.append(Q0)
    Z0 = np.concatenate([eye, -eye])
    # SDP lower bound for polyhedral cones (centred tasks): often exact
    low_sdp = 0.0
    if not np.any(c):
        res = _dnn_lower(W, A_inv)
        if res is not None:
            ns += 1
            low_sdp, hint = res
            Zh = np.stack([hint, -hint])
            fh, _, Qh = evaluate(Zh)
            pts.append(Qh)
            Z0, f0 = np.vstack([Z0, Zh]), np.concatenate([f0, fh])
    low = max(low_ball, low_sdp)
    if low_sdp > 0 and best["f"] - low > rtol * best["f"]:
        # the SDP bound is often exact: close the gap from above by a descent on the
        # sphere from the best directions so far (SDP hint included)
        starts = np.argsort(f0)[:min(2, f0.size)]
        _descend(evaluate, Z0[starts].copy(), f0[starts].copy(),
                 max(4, min(40, (max_evals - n_evals) // 4)))
    if best["f"] - low <= rtol * best["f"]:
        y = A_inv @ best["z"]
        return _Bracket(max(low, 0.0), float(best["f"]), best["z"], W.expand(best["x"]), True,
                        y / np.linalg.norm(y), 0.0, n_evals + ns, 0, time.perf_counter() - t0)
    Qall = np.vstack(pts)
    hull = None
    for _ in range(8):
        hull = _safe_hull(Qall, rng, incremental=True)
        if hull is not None:
            break
        R = rng.normal(size=(4 * d, d))
        _, _, Qn = evaluate(R / np.linalg.norm(R, axis=1, keepdims=True))
        Qall = np.vstack([Qall, Qn])
    pts = [Qall]
    if hull is None:
        raise SolverError(f"{what}: qhull could not build the inner polytope; certified "
                          f"bracket [{low:.6g}, {best['f']:.6g}] (the lower bound from "
                          "the force-closure ball)", solver="qhull",
                          status=(low, best["f"]))
    n_facets = 0
    # one facet per step: batches of the deepest facets (4 d or growing) were measured
    # to cost 2-10x more evaluations and time on ordinary grasps -- they cluster -- and do
    # not rescue the symmetric ones either (those get the SDP bound above)
    batch = 1
    try:
        while True:
            # qhull's facet offsets carry rounding; allow for it in the lower bound
            slack = 1e-12 * float(np.max(np.abs(hull.points)))
            planes = getattr(hull, "_gforce_planes", None)
            eq = hull.equations if planes is None else \
                np.column_stack([planes[:, :-1], -planes[:, -1]])
            n_facets = int(eq.shape[0])
            off = -eq[:, -1]
            low = max(float(off.min()) - slack, low_ball, low_sdp)
            up = best["f"]
            if up - low <= rtol * up:
                break
            why = out_of_budget()
            if why is not None:
                raise SolverError(
                    f"{what}: bracket [{max(low, 0.0):.6g}, {up:.6g}] did not reach "
                    f"rtol={rtol:g} within {why}; raise the budget or rtol",
                    solver="gforce.quality", status=(max(low, 0.0), up))
            # every facet below (1 - rtol) up is deficient; refine the deepest ones at once
            # (an exact face of W' -- support value = offset -- is never deficient)
            deficient = np.flatnonzero(off < (1.0 - rtol) * up)
            deficient = deficient[np.argsort(off[deficient])][:batch]
            Z = eq[deficient, :-1]
            Z = Z / np.linalg.norm(Z, axis=1, keepdims=True)
            Z = np.unique(np.round(Z, 12), axis=0)
            fz, _, Qn = evaluate(Z)
            if best["f"] - low <= rtol * best["f"]:
                break
            # points on (or inside) their facet push nothing out: frozen faces
            keep = fz > np.max(Z @ hull.points.T, axis=1) * (1.0 + 1e-9) + slack
            Qn = Qn[keep]
            if Qn.shape[0] == 0:
                continue
            pts.append(Qn)
            try:
                hull.add_points(Qn)
                if not np.all(np.isfinite(hull.equations)):
                    raise ValueError("non-finite facet")
            except (RuntimeError, ValueError):          # QhullError is a RuntimeError
                # precision trouble in the incremental update: rebuild from all points,
                # pulled in by fresh tiny factors (they stay in W')
                _close(hull)
                allp = np.vstack(pts)
                hull = _safe_hull(allp * (1.0 - 1e-8 * rng.random(allp.shape[0]))[:, None],
                                  rng, incremental=True)
                if hull is None:
                    raise SolverError(
                        f"{what}: qhull failed on the inner polytope; certified bracket "
                        f"[{low:.6g}, {best['f']:.6g}]", solver="qhull",
                        status=(low, best["f"])) from None
    finally:
        if hull is not None:
            _close(hull)
    y = A_inv @ best["z"]
    return _Bracket(max(low, 0.0), float(best["f"]), best["z"], W.expand(best["x"]), True,
                    y / np.linalg.norm(y), 0.0, n_evals + ns, n_facets,
                    time.perf_counter() - t0)


def _descend(evaluate: Any, Z: np.ndarray, F: np.ndarray, iters: int) -> np.ndarray:
    """Armijo descent of ``f`` on the unit sphere from the rows of Z (s, d) (values F).

    ``f`` is the support function of ``W'``, so its gradient at ``z`` is the support
    point ``q(z)`` and its Riemannian gradient ``q - f z``; geodesic steps
    ``z cos t + u sin t`` along ``u = -grad/|grad|``, the angle doubled on success and
    quartered on failure.  Only upper bounds come out of it (every value ``f(z)``); the
    final support points (pulled in, (s, d)) are returned for the inner hull.
    """
    if Z.shape[0] == 0 or iters <= 0:
        return np.zeros((0, Z.shape[1]))
    f, Q, _ = evaluate(Z)
    theta = np.full(Z.shape[0], 0.1)
    active = np.ones(Z.shape[0], bool)
    for _ in range(iters):
        g = Q - f[:, None] * Z
        gn = np.linalg.norm(g, axis=1)
        active &= (theta > 1e-7) & (gn > 1e-12 * np.linalg.norm(Q, axis=1))
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        u = -g[idx] / gn[idx, None]
        t = theta[idx]
        Zt = np.cos(t)[:, None] * Z[idx] + np.sin(t)[:, None] * u
        Zt /= np.linalg.norm(Zt, axis=1, keepdims=True)
        ft, Qt, _ = evaluate(Zt)
        ok = ft <= f[idx] - 0.25 * t * gn[idx]
        acc = idx[ok]
        Z[acc], f[acc], Q[acc] = Zt[ok], ft[ok], Qt[ok]
        theta[acc] *= 2.0
        theta[idx[~ok]] *= 0.25
    return Q * (1.0 - 1e-8 * (1.0 + np.random.default_rng(1).random(Q.shape[0])))[:, None]


# =============================================================================
# mu_w: closed form (eq. 4.13) and the certified bracket (eq. 4.11 with K)
# =============================================================================


@dataclass(frozen=True)
class MuWBracket:
    """A certified bracket ``lower <= mu_w <= upper`` of eq. 4.11 with the real cones.

    Attributes
    ----------
    lower, upper:
        Bounds on ``mu_w`` (wrench per unit joint torque), ``upper - lower <= rtol *
        upper``; both 0 without force closure.
    worst_direction:
        (d,) unit ``x`` of eq. 4.5: the task ellipsoid ``c + alpha A x`` touches the
        boundary of ``W = G(O^n ∩ K)`` near ``c + mu A x`` (``mu`` the bracketed value
        times ``sigma_max(J_h)``); ``A^{-1} x`` is the normal of the supporting hyperplane.
    forces:
        (n,) contact forces in ``K`` with ``|forces| <= 1`` realising ``wrench``.
    n_solves:
        Subproblems solved: the force-closure SOCP, the lower-bound SDP (polyhedral
        cones, centred task) and the closed-form support evaluations.
    elapsed:
        Wall-clock seconds.
    wrench:
        (d,) ``G forces``: the support point of ``W`` in direction ``certificate``, which
        proves ``upper``.
    force_closure:
        False if the centre ``c`` is not interior to ``W`` (for ``c = 0``: the grasp is
        not force closure); then ``lower = upper = 0``.
    certificate:
        (d,) unit ``y``: ``alpha* <= (h_W(y) - c . y) / |A y| = upper sigma_max(J_h)``,
        with ``h_W(y) = y . wrench``.  Without force closure it separates ``c`` from the
        interior of ``W``: ``h_W(y) - c . y = certificate_gap`` (~0).
    certificate_gap:
        ``h_W(y) - c . y`` of a non-closure certificate (rounding level, >= 0).
    sigma_max_jh:
        ``sigma_max(J_h)``, the divisor of eq. 4.11.
    rtol:
        The relative tolerance asked for.
    n_facets:
        Facets of the final inner polytope.
    """

    lower: float
    upper: float
    worst_direction: np.ndarray
    forces: np.ndarray
    n_solves: int
    elapsed: float
    wrench: np.ndarray = field(default_factory=lambda: np.zeros(0))
    force_closure: bool = True
    certificate: np.ndarray = field(default_factory=lambda: np.zeros(0))
    certificate_gap: float = 0.0
    sigma_max_jh: float = 1.0
    rtol: float = 1e-2
    n_facets: int = 0

    @property
    def value(self) -> float:
        """The bracket's midpoint (0 without force closure)."""
        return 0.5 * (self.lower + self.upper)

    def __float__(self) -> float:
        return self.value

    def check(self, grasp: Grasp, task: TaskEllipsoid, tol: float = 1e-8) -> dict[str, float]:
        """Re-derive the certificate from scratch; raise :class:`GforceError` if it fails.

        Checks that ``forces`` lie in ``K`` and the unit ball and give ``wrench``, that the
        certificate ``y`` with ``h_W(y) >= y . wrench`` reproduces ``upper``, and that
        the bracket is ordered and ``rtol`` is met.  Returns the residuals.
        """
        offs = grasp.offsets
        margins = [c.margin(self.forces[offs[i]:offs[i + 1]]) for i, c in enumerate(grasp.cones)]
        out = {"equality": float(np.linalg.norm(grasp.G @ self.forces - self.wrench)),
               "norm_excess": float(np.linalg.norm(self.forces)) - 1.0,
               "min_margin": float(min(margins)),
               "gap": 0.0 if self.upper == 0 else (self.upper - self.lower) / self.upper}
        y = self.certificate
        ok = out["equality"] <= tol and out["norm_excess"] <= tol and out["min_margin"] >= -tol
        ok = ok and out["gap"] <= self.rtol * (1 + 1e-9) and 0 <= self.lower <= self.upper
        if self.force_closure:
            bound = (y @ self.wrench - y @ task.centre) / np.linalg.norm(task.A @ y)
            out["upper_residual"] = abs(bound / self.sigma_max_jh - self.upper)
            ok = ok and out["upper_residual"] <= tol * max(1.0, self.upper)
        if not ok:
            raise GforceError(f"mu_w bracket failed its check: {out}")
        return out


def _rtol(rtol: float) -> float:
    if not (isinstance(rtol, (int, float, np.floating)) and math.isfinite(rtol)
            and 0 < rtol < 1):
        raise ValidationError("rtol", f"relative tolerance must lie in (0, 1), got {rtol!r}",
                              value=rtol)
    return float(rtol)


def _sigma_max_jh(grasp: Grasp) -> float:
    s = float(np.linalg.norm(grasp.J_h, 2))
    if s == 0:
        raise ValidationError("grasp.J_h", "hand Jacobian is zero: mu_w (eq. 4.11) divides by "
                              "sigma_max(J_h)")
    return s


def mu_w(grasp: Grasp, wrench_task: TaskEllipsoid, cones: bool | str = False, rtol: float = 1e-2,
         *, max_evals: int = 20000, max_time: float | None = None
         ) -> ClosedFormMeasure | MuWBracket:
    """Structured wrench-space quality ``mu_w`` (Definition 4.2, eq. 4.11).

    ``mu_w = sup {alpha : G(O^n ∩ K) ⊃ A_alpha} / sigma_max(J_h)``.

    With ``cones=False`` (default): Prop. 4.1's closed form (eq. 4.13, ``K = R^n``),
    ``sigma_max^{-1/2}(A^T (G G^T)^{-1} A) / sigma_max(J_h)``, as a
    :class:`ClosedFormMeasure` (a centred task exactly as printed; a task with a centre
    by the trust-region formula of :func:`max_norm_on_ellipsoid`).

    With ``cones=True``: the definition itself with the real force cone ``K`` (unisense
    contacts, finite friction, soft fingers; planar or spatial; a centre ``c`` such as the
    gravity offset of eq. 4.1), as a certified :class:`MuWBracket` with
    ``upper - lower <= rtol * upper``.

    **Why the bracket is valid.**  ``W = G(O^n ∩ K)`` is convex and compact.  First one
    SOCP decides whether ``c`` is interior to ``W``; if not, ``alpha* = 0`` (no ellipsoid
    around ``c`` fits) and the result carries a separating direction ``y`` with
    ``h_W(y) <= c . y`` (for ``c = 0``: the grasp is not force closure).  Otherwise, by the
    support-function criterion for convex sets, ``c + alpha A B ⊂ W`` iff
    ``c . y + alpha |A y| <= h_W(y)`` for every ``y``, i.e. with ``y = A^{-1} z``,
    ``alpha* = min_{|z|=1} f(z)``, ``f(z) = h_W(A^{-1} z) - c . A^{-1} z`` -- the support
    function of ``W' = A^{-1}(W - c)``, a convex, positively homogeneous function.  Its
    value and maximiser are closed-form: ``max {g . x : x in K, |x| <= 1} = |Pi_K(g)|``
    (Moreau decomposition, ``g = G^T y``), attained at ``x = Pi_K(g)/|Pi_K(g)|``, and the
    projection onto ``K`` is blockwise and exact.

    * *Upper bound:* ``f(z)`` at any unit ``z`` -- exact; ``certificate`` is the best
      ``y = A^{-1} z`` found, ``wrench`` its support point.
    * *Lower bound:* every support point ``q_j = A^{-1}(G x_j - c)`` lies in ``W'`` (its
      forces ``x_j`` are in ``O^n ∩ K`` by construction), so their convex hull ``P`` lies
      in ``W'`` and ``alpha* >= r(P)``, the distance from 0 to the nearest facet of ``P``
      (qhull, through scipy).  The points are pulled towards 0 by factors ``>= 1 - 3e-8``
      at most, which keeps them in ``W'`` (star-shaped about 0) and keeps qhull's
      incremental mode away from exact coplanarities; ``r(P)`` is further lowered by
      ``1e-12 max |q_j|`` for qhull's rounding of the facet offsets.  Every qhull call is
      guarded (:func:`_safe_hull`): on a qhull error the hull is rebuilt from freshly
      pulled-in points, then with joggled input ('QJ') -- whose facet planes are then
      recomputed through the facets' *unjoggled* vertices, so the joggle cannot push a
      facet outwards -- and the lower bound never drops below the qhull-free one
      ``r_c / sigma_max(A)`` (the closure SOCP's certified ball ``c + r_c B ⊂ W``).  If
      qhull gives up altogether a :class:`SolverError` carries that certified bracket.
    * *Lower bound by an SDP* (polyhedral cones -- frictionless and planar contacts --
      and a centred task, :func:`_dnn_lower`): ``f(z)^2 = dist^2(M^T z, K°)``,
      ``M = A^{-1} G``, ``K° = {-C^T nu : nu >= 0}``, so ``alpha*^2 >= lam`` whenever
      ``|M^T z + C^T nu|^2 - lam |z|^2 >= 0`` on ``R^d x R^p_+``; a PSD-plus-nonnegative
      splitting of that form's matrix certifies it.  The solver's ``lam`` is re-checked in
      floating point (clipped multipliers, the smallest eigenvalue of the remainder), so
      the bound does not rest on the solver's accuracy.
    * *Refinement* (an expanding-polytope iteration): the support point in the direction
      of the nearest facet's normal ``z`` is added; ``f(z)`` tightens the upper bound, the
      new point pushes that facet out.  It stops when ``upper - lower <= rtol * upper``.
      Only the part of ``W'`` near the inscribed ball gets refined: a few dozen support
      evaluations for 4-contact spatial grasps.  When the SDP bound exists, a descent of
      ``f`` on the unit sphere (its gradient is the support point) from the best
      directions closes the gap from above, usually with no hull at all.

    **What W' is, and why the inner polytope alone stalls on symmetric grasps.**  The
    maximiser ``x = Pi_K(g)/|Pi_K(g)|`` is unique, so every support point of ``W`` is
    unique: ``W`` (hence ``W'``) is *strictly convex* -- never polyhedral, even for
    polyhedral ``K``, because of the ball ``O^n``.  A facet ``F`` of the inner polytope
    (offset ``b_F``, normal ``n_F``) is an exact face of ``W'`` iff ``f(n_F) = b_F``; such
    a facet needs no more work, and the rule "refine facets with ``b_F < (1 - rtol)
    upper``" never selects it (``upper <= f(n_F) = b_F`` would contradict it) -- for the
    polytopes of :func:`epsilon` (L1 / L-inf norms with polyhedral cones) this makes the
    iteration finite.  For ``mu_w``, though, no facet is ever exact, and the inradius of
    an inner polytope converges only as fast as its vertices cover the set of
    near-minimising directions.  For a symmetric grasp that set can be a manifold: for 18
    frictionless contacts on a cube, ``f`` is constant on the whole 2-sphere of pure
    moments, and 8000 support points give ``lower = 0.412`` against ``alpha* = 0.4243``.
    The SDP bound is exact there (``lam`` certifies ``0.42426399``), which is why it
    comes first.  Spatial friction cones (second-order) are not polyhedral; such grasps
    keep the polytope bound only (symmetric three-finger grasps then need ~10^3 support
    evaluations for ``rtol = 1e-2``).

    Both bounds are then divided by ``sigma_max(J_h)``.  Nothing relies on the SOCP
    solver's accuracy except the yes/no closure test, whose "yes" is itself certified by
    a ball ``c + r_c B ⊂ W`` from the cone margins of a strictly interior force (and
    requires ``r_c > 1e-9 sigma_max(G)``: a grasp closer than that to losing closure is
    reported as not force closure, ``mu_w = 0``).

    Parameters
    ----------
    grasp:
        The grasp ``Omega = (G, K, J_h)``.
    wrench_task:
        The wrench task ellipsoid ``A_alpha``.
    cones:
        ``True``: the real cones ``K`` (certified bracket); ``False``: eq. 4.13;
        ``"free"``: the certified bracket with ``K = R^n`` (a cross-check of eq. 4.13).
    rtol:
        Relative width of the bracket, in (0, 1).
    max_evals:
        Budget of support evaluations; exceeding it raises :class:`SolverError` (with the
        certified bracket ``(lower, upper)`` reached in ``status``).
    max_time:
        Wall-clock budget in seconds (None: unlimited), checked once per refinement step;
        exceeding it raises :class:`SolverError` with the certified bracket in ``status``,
        like ``max_evals``.

    >>> E = np.eye(3)
    >>> faces = np.vstack([E, -E])
    >>> P = np.vstack([faces, faces + 0.3 * np.roll(faces, 1, axis=1),
    ...                faces - 0.3 * np.roll(faces, 1, axis=1)])
    >>> cube = Grasp.from_contacts(P, np.vstack([faces] * 3), "frictionless")
    >>> b = mu_w(cube, TaskEllipsoid(np.eye(6)), cones=True, rtol=1e-2)
    >>> round(b.upper, 9), bool(b.upper - b.lower <= 1e-6 * b.upper), b.n_solves < 100
    (0.424264069, True, True)
    """
    task = _check_space(wrench_task, "wrench", "wrench_task", grasp.d)
    if cones not in (True, False, "free"):
        raise ValidationError("cones", f"expected True, False or 'free', got {cones!r}",
                              value=cones)
    if cones is False:
        return _mu_w_closed(grasp, task)
    rtol = _rtol(rtol)
    if max_time is not None and not (isinstance(max_time, (int, float, np.floating))
                                     and max_time > 0 and not math.isnan(max_time)):
        raise ValidationError("max_time", f"time budget must be > 0 s or None, got "
                              f"{max_time!r}", value=max_time)
    smax = _sigma_max_jh(grasp)
    W = _ReachableSet(grasp, "l2", free=cones == "free")
    br = _bracket(W, task.A, task.centre, rtol, max_evals, "mu_w",
                  None if max_time is None else float(max_time))
    return MuWBracket(br.lower / smax, br.upper / smax, br.direction, br.forces, br.n_evals,
                      br.elapsed, wrench=grasp.G @ br.forces, force_closure=br.closure,
                      certificate=br.certificate, certificate_gap=br.gap, sigma_max_jh=smax,
                      rtol=rtol, n_facets=br.n_facets)


# =============================================================================
# Performance measure (eq. 4.15)
# =============================================================================


def check_gamma(gamma: float) -> float:
    """The selection parameter ``gamma`` of eq. 4.15, validated: a float in [0, 1].

    ``gamma > 0.5`` favours dexterity (``mu_t``), ``gamma < 0.5`` power (``mu_w``).
    Raises :class:`~gforce.errors.ValidationError` (argument ``gamma``) otherwise.

    >>> check_gamma(1)
    1.0
    """
    if not (isinstance(gamma, (int, float, np.floating, np.integer)) and math.isfinite(gamma)
            and 0.0 <= gamma <= 1.0):
        raise ValidationError("gamma", f"selection parameter must lie in [0, 1] (eq. 4.15), got "
                              f"{gamma!r}", value=gamma)
    return float(gamma)


def pm_from(mt: Any, mw: Any, gamma: float) -> Any:
    """``PM = mu_t^gamma mu_w^(1 - gamma)`` (eq. 4.15) of given measures, elementwise.

    ``mt`` (twist per unit joint velocity) and ``mw`` (wrench per unit joint torque) are
    scalars or arrays of one shape; ``gamma`` a checked selection parameter
    (:func:`check_gamma`).  ``0^0 = 1``: ``gamma = 1`` gives ``PM = mu_t`` even where
    ``mu_w = 0`` (and vice versa).

    >>> float(pm_from(4.0, 1.0, 0.5)), float(pm_from(2.0, 0.0, 1.0))
    (2.0, 2.0)
    """
    return np.power(mt, gamma) * np.power(mw, 1.0 - gamma)


@dataclass(frozen=True)
class PerformanceMeasure:
    """``PM = mu_t^gamma mu_w^(1 - gamma)`` (eq. 4.15) with its ingredients.

    ``lower``/``upper`` bracket PM when ``mu_w`` is cone-aware (``certified``); for the
    closed form they equal ``value``.
    """

    value: float
    lower: float
    upper: float
    mu_t: float
    mu_w_lower: float
    mu_w_upper: float
    gamma: float
    certified: bool
    force_closure: bool = True

    def __float__(self) -> float:
        return float(self.value)


def performance_measure(grasp: Grasp, wrench_task: TaskEllipsoid, twist_task: TaskEllipsoid,
                        gamma: float = 0.5, *, cones: bool = False, rtol: float = 1e-2
                        ) -> PerformanceMeasure:
    """The performance measure ``PM = mu_t^gamma mu_w^(1 - gamma)`` (eq. 4.15).

    ``gamma`` in [0, 1] is the selection parameter (> 0.5 dexterity, < 0.5 power).
    ``mu_t`` is eq. 4.12; ``mu_w`` the closed form eq. 4.13 or, with ``cones=True``,
    the certified bracket of :func:`mu_w` (then PM is bracketed too, since PM is
    increasing in ``mu_w``).
    """
    g = check_gamma(gamma)
    mt = float(mu_t(grasp, twist_task).value)
    res = mu_w(grasp, wrench_task, cones=cones, rtol=rtol)
    if isinstance(res, MuWBracket):
        lo, hi = pm_from(mt, res.lower, g), pm_from(mt, res.upper, g)
        return PerformanceMeasure(float(pm_from(mt, res.value, g)), float(lo), float(hi), mt,
                                  res.lower, res.upper, g, True, res.force_closure)
    v = float(pm_from(mt, res.value, g))
    return PerformanceMeasure(v, v, v, mt, res.value, res.value, g, False, res.value > 0)


# =============================================================================
# Vectorised closed forms over stacks of grasps
# =============================================================================


def _fast_array(x: Any, name: str, shape: tuple) -> np.ndarray:
    """``as_array`` for large stacks: one summation decides finiteness in the common case."""
    try:
        a = np.ascontiguousarray(x, dtype=float)
    except (TypeError, ValueError):
        return as_array(x, name, shape)
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape,
                                                                           strict=False)):
        return as_array(x, name, shape)          # raises the ShapeError
    with np.errstate(over="ignore", invalid="ignore"):
        if np.isfinite(a.sum()):
            return a
    return as_array(a, name, shape)              # raises the NonFiniteError (or passes)


def _stack(G: Any, J_h: Any, d: int) -> tuple[np.ndarray, np.ndarray | None]:
    Gs = _fast_array(G, "G", (None, d, None))
    if J_h is None:
        return Gs, None
    Js = _fast_array(J_h, "J_h", (Gs.shape[0], Gs.shape[2], None))
    return Gs, Js


def _idx(ix: np.ndarray) -> slice | np.ndarray:
    """A slice for a contiguous index run (no copy), else the index array."""
    if ix.size and np.all(np.diff(ix) == 1):
        return slice(int(ix[0]), int(ix[-1]) + 1)
    return ix


def _gram(M: np.ndarray) -> np.ndarray:
    """``M^T M`` for a stack (N, p, q), by broadcasting (fast for small q)."""
    if M.shape[-1] <= 3:
        return np.einsum("nki,nkj->nij", M, M)
    return np.swapaxes(M, 1, 2) @ M


_EPS = float(np.finfo(float).eps)
#: grasps per chunk of the vectorised closed forms: (6, 6, chunk) stacks stay in cache
_CHUNK = 4096


def _tridiag_soa(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Householder tridiagonalisation of symmetric stacks laid out as (p, p, C) (overwritten).

    Returns the diagonal ``d`` (p, C) and the squared off-diagonal ``e2`` (p-1, C).  The
    batch index is last, so every step is a handful of contiguous elementwise operations
    over all C matrices (no per-matrix LAPACK call); backward stable like LAPACK's
    ``dsytrd``: the eigenvalues of the result are those of ``S + E``, ``|E| ~ eps |S|``.
    """
    p = S.shape[0]
    d = np.empty((p,) + S.shape[2:])
    e2 = np.empty((p - 1,) + S.shape[2:])
    for k in range(p - 2):
        d[k] = S[k, k]
        x = S[k + 1:, k]                                  # (m, C)
        s2 = np.einsum("ic,ic->c", x, x)
        e2[k] = s2
        x0 = x[0]
        nrm = np.sqrt(s2)
        alpha = np.copysign(nrm, -x0)                     # the reflection maps x to alpha e1
        v = x.copy()
        v[0] -= alpha
        vv = 2.0 * nrm * (nrm + np.abs(x0))               # |v|^2, without cancellation
        beta = np.where(vv > 0, 2.0 / np.where(vv > 0, vv, 1.0), 0.0)
        sub = S[k + 1:, k + 1:]
        q = np.einsum("ijc,jc->ic", sub, v) * beta
        w = q - (0.5 * beta * np.einsum("ic,ic->c", v, q)) * v
        sub -= v[:, None] * w[None] + w[:, None] * v[None]
    if p >= 2:
        d[p - 2] = S[p - 2, p - 2]
        e2[p - 2] = S[p - 1, p - 2] ** 2
    d[p - 1] = S[p - 1, p - 1]
    return d, e2


def _laguerre_step(G: np.ndarray, H: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Laguerre's step towards the largest root from above, for a degree-n factor with
    ``G = sum 1/(x - lam_i)``, ``H = sum 1/(x - lam_i)^2``; 0 once x is not above it."""
    disc = np.sqrt(np.maximum((n - 1.0) * (n * H - G * G), 0.0))
    s = n / (G + disc)
    return np.where((G > 0) & np.isfinite(s), s, 0.0)


def _laguerre_top(d: np.ndarray, e2: np.ndarray, x: np.ndarray, iters: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """``iters`` Laguerre iterations for ``lambda_max`` of tridiag(d, e2), from x above it.

    ``p(x) = det(T - x I)`` is evaluated by the LDL^T (Sturm) recurrence
    ``q_k = d_k - x - e_{k-1}^2 / q_{k-1}`` with its first two derivatives, which is
    backward stable (no overflow, unlike the coefficients of ``p``).  For a real-rooted
    polynomial, Laguerre's iterates from above the largest root decrease monotonically to
    it, cubically for a simple root.  At ``e2 = 0`` the matrix splits and ``p`` factors;
    each factor gets its own step and the smallest is taken (still safe, and an exactly
    repeated eigenvalue across the split no longer slows the convergence down).
    Returns the iterate and the last step.
    """
    p = d.shape[0]
    tiny = np.finfo(float).tiny
    step = np.zeros_like(x)
    with np.errstate(all="ignore"):
        for _ in range(iters):
            q = d[0] - x
            q[q == 0] = -tiny
            dq = np.full_like(x, -1.0)
            ddq = np.zeros_like(x)
            r = dq / q
            G = r
            H = r * r
            nseg = np.ones_like(x)
            step = np.full_like(x, np.inf)
            for k in range(1, p):
                e = e2[k - 1]
                iq = 1.0 / q
                r1 = dq * iq
                split = e == 0
                if split.any():
                    step = np.minimum(step, np.where(split, _laguerre_step(G, H, nseg), np.inf))
                    G = np.where(split, 0.0, G)
                    H = np.where(split, 0.0, H)
                    nseg = np.where(split, 0.0, nseg)
                ndq = e * r1 * iq - 1.0
                ddq = e * (ddq - 2.0 * dq * r1) * (iq * iq)
                q = d[k] - x - e * iq
                q[q == 0] = -tiny
                dq = ndq
                r = dq / q
                G = G + r
                H = H + (r * r - ddq / q)
                nseg = nseg + 1.0
            step = np.minimum(step, _laguerre_step(G, H, nseg))
            x = x - step
    return x, step


def _eig_extreme_soa(S: np.ndarray, largest: bool, orig: np.ndarray) -> np.ndarray:
    """Largest (or smallest) eigenvalue of symmetric stacks (p, p, C) (S overwritten).

    ``orig`` (C, p, p) are the same matrices, for LAPACK on any that do not converge.
    Accuracy: LAPACK's (``eps |S|`` absolute), checked against ``eigvalsh``.
    """
    d, e2 = _tridiag_soa(S)
    if not largest:
        d = -d                                   # lambda_min(T) = -lambda_max(-T)
    scale = np.sqrt(np.sum(d * d, axis=0) + 2.0 * np.sum(e2, axis=0))   # |S|_F
    # an off-diagonal below rounding level splits T (moves eigenvalues by <= eps |S|)
    e2 = np.where(e2 <= (_EPS * scale) ** 2, 0.0, e2)
    e = np.sqrt(e2)
    rad = np.zeros_like(d)
    rad[:-1] += e
    rad[1:] += e
    x0 = np.max(d + rad, axis=0)                 # Gershgorin: above every eigenvalue
    # a Gram matrix is PSD: |S|_F bounds lambda_max, 0 bounds -lambda_min (rounding aside:
    # starting at or just below the extreme root only returns that value)
    x0 = np.minimum(x0, scale) if largest else np.minimum(x0, 0.0)
    tol = 4.0 * _EPS
    floor = tol * scale
    x, step = _laguerre_top(d, e2, x0, 4)
    act = np.flatnonzero(step > tol * np.abs(x) + floor)
    it = 4
    while act.size and it < 40:
        xa, sa = _laguerre_top(d[:, act], e2[:, act], x[act], 2)
        x[act] = xa
        act = act[sa > tol * np.abs(xa) + floor[act]]
        it += 2
    if act.size:                                 # pragma: no cover - a safety net
        w = np.linalg.eigvalsh(orig[act])
        x[act] = w[:, -1] if largest else -w[:, 0]
    return x if largest else -x


def _eig_extreme(S: np.ndarray, largest: bool = True) -> np.ndarray:
    """Largest (``largest=True``) or smallest eigenvalue of symmetric stacks (N, p, p): (N,).

    Equivalent to ``np.linalg.eigvalsh(S)[:, -1]`` (resp. ``[:, 0]``) to rounding, but
    several times faster on stacks of small matrices: batched Householder
    tridiagonalisation and Laguerre's iteration on the Sturm recurrence, in chunks of
    ``_CHUNK`` matrices laid out batch-last (:func:`_tridiag_soa`, :func:`_laguerre_top`).
    """
    N, p = S.shape[:2]
    if p == 1:
        return S[:, 0, 0].copy()
    out = np.empty(N)
    for i in range(0, N, _CHUNK):
        blk = S[i:i + _CHUNK]
        out[i:i + blk.shape[0]] = _eig_extreme_soa(
            np.ascontiguousarray(np.moveaxis(blk, 0, -1)), largest, blk)
    return out


def _eigmax_sym(S: np.ndarray) -> np.ndarray:
    """Largest eigenvalue of symmetric stacks (N, p, p)."""
    return _eig_extreme(S, True)


def _inv_small(J: np.ndarray) -> np.ndarray:
    """Inverses of square stacks (N, p, p); adjugate formulas for p <= 3.

    Raises ``LinAlgError`` if a matrix is singular to working precision.
    """
    p = J.shape[-1]
    if p > 3:
        return np.linalg.inv(J)
    scale = np.max(np.abs(J), axis=(1, 2)) ** p
    if p == 1:
        det = J[:, 0, 0]
        inv = J.copy()
    elif p == 2:
        det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
        inv = np.empty_like(J)
        inv[:, 0, 0], inv[:, 1, 1] = J[:, 1, 1], J[:, 0, 0]
        inv[:, 0, 1], inv[:, 1, 0] = -J[:, 0, 1], -J[:, 1, 0]
    else:
        a, b, c = J[:, 0, 0], J[:, 0, 1], J[:, 0, 2]
        d, e, f = J[:, 1, 0], J[:, 1, 1], J[:, 1, 2]
        g, h, i = J[:, 2, 0], J[:, 2, 1], J[:, 2, 2]
        A_, B_, C_ = e * i - f * h, f * g - d * i, d * h - e * g
        det = a * A_ + b * B_ + c * C_
        inv = np.empty_like(J)
        inv[:, 0, 0], inv[:, 1, 0], inv[:, 2, 0] = A_, B_, C_
        inv[:, 0, 1], inv[:, 1, 1], inv[:, 2, 1] = c * h - b * i, a * i - c * g, b * g - a * h
        inv[:, 0, 2], inv[:, 1, 2], inv[:, 2, 2] = b * f - c * e, c * d - a * f, a * e - b * d
    if np.any(np.abs(det) <= 1e-13 * scale):
        raise np.linalg.LinAlgError("singular hand-Jacobian block")
    if p == 1:
        return 1.0 / inv
    inv /= det[:, None, None]
    return inv


Blocks = list[tuple[np.ndarray, np.ndarray]] | None


def _finger_blocks(Js: np.ndarray) -> Blocks:
    """Row/column index sets of ``J_h``'s diagonal blocks, common to the stack (N, n, m).

    A hand Jacobian is block-diagonal by finger (eq. 3.48); the blocks are the connected
    components of the rows-columns graph of the stack's non-zero pattern.  None if some
    row is zero throughout (``J_h J_h^T`` singular) or there is a single block.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n, m = Js.shape[1:]
    pat = np.any(Js.reshape(Js.shape[0], n * m), axis=0).reshape(n, m)
    if not pat.any(axis=1).all():
        return None
    r, c = np.nonzero(pat)
    graph = coo_matrix((np.ones(r.size), (r, n + c)), shape=(n + m, n + m))
    k, lab = connected_components(graph, directed=False)
    blocks = []
    for b in range(k):
        rows = np.flatnonzero(lab[:n] == b)
        cols = np.flatnonzero(lab[n:] == b)
        if rows.size:
            blocks.append((rows, cols))
    return blocks if len(blocks) > 1 else None


def _stacked_blocks(Js: np.ndarray, blocks: Blocks) -> np.ndarray | None:
    """The finger blocks as one array (N, k, p, q) when they all have the same shape."""
    if blocks is None or len({(r.size, c.size) for r, c in blocks}) != 1:
        return None
    R = np.array([r for r, _ in blocks])
    C = np.array([c for _, c in blocks])
    return Js[:, R[:, :, None], C[:, None, :]]


def _square_blocks(blocks: Blocks) -> tuple[np.ndarray, np.ndarray] | None:
    """Row and column indices (k, p) of ``J_h``'s finger blocks if all are square p x p."""
    if blocks is None or len({(r.size, c.size) for r, c in blocks}) != 1 \
            or blocks[0][0].size != blocks[0][1].size:
        return None
    return np.array([r for r, _ in blocks]), np.array([c for _, c in blocks])


def _block_chunk(Js: np.ndarray, R: np.ndarray, C: np.ndarray) -> np.ndarray:
    """The finger blocks of a chunk of hand Jacobians, (c, k, p, p)."""
    k, p = R.shape
    out = np.empty((Js.shape[0], k, p, p))
    for b in range(k):
        rows, cols = _idx(R[b]), _idx(C[b])
        out[:, b] = Js[:, rows][:, :, cols] if isinstance(rows, np.ndarray) or \
            isinstance(cols, np.ndarray) else Js[:, rows, cols]
    return out


def _fast_closed(Gs: np.ndarray, Js: np.ndarray | None, blocks: Blocks,
                 wt: TaskEllipsoid | None, tt: TaskEllipsoid | None
                 ) -> tuple[np.ndarray | None, np.ndarray | None] | None:
    """``(mu_t, mu_w)`` (each (N,) or None if not asked) for a block-diagonal ``J_h`` of
    equal square finger blocks (eq. 3.48) and centred tasks; None if that does not apply.

    Per chunk of ``_CHUNK`` grasps, in cache:

    * ``mu_w = sigma_min(A^{-1} G) / sigma_max(J_h)`` (eq. 4.13): ``lambda_min`` of the
      6 x 6 Gram matrix ``A^{-1} G G^T A^{-1}``, and ``sigma_max(J_h) = max_b
      sigma_max(J_b)`` from the p x p Gram matrices of the blocks;
    * ``mu_t = lambda_max(B^T G (J_h J_h^T)^{-1} G^T B)^{-1/2}`` (eq. 4.12), with
      ``J_h^{-1} G^T B`` formed block by block (3 x 3 adjugates, no 12 x 12 solve):
      ``lambda_max(sum_b M_b^T M_b)``, ``M_b = J_b^{-1} (G^T B)_b``.

    The extreme eigenvalues come from :func:`_eig_extreme` (LAPACK's accuracy).  A chunk
    with a singular finger block goes through the general path (pseudo-inverse).
    """
    if Js is None or (wt is not None and not wt.centred) or \
            (tt is not None and not tt.centred):
        return None
    sq = _square_blocks(blocks)
    if sq is None:
        return None
    R, C = sq
    k, p = R.shape
    N = Gs.shape[0]
    mt = None if tt is None else np.empty(N)
    mw = None if wt is None else np.empty(N)
    Rf = _idx(R.ravel())
    for i in range(0, N, _CHUNK):
        sl = slice(i, min(i + _CHUNK, N))
        Gc = Gs[sl]
        c = Gc.shape[0]
        Jb = _block_chunk(Js[sl], R, C)
        if wt is not None:
            M = wt.A_inv @ Gc
            lw = _eig_extreme(M @ np.swapaxes(M, 1, 2), largest=False)
            s2 = _eig_extreme(_gram(Jb.reshape(c * k, p, p)), largest=True).reshape(c, k)
            s = np.sqrt(np.maximum(s2.max(axis=1), 0.0))
            bad = np.flatnonzero(s == 0)
            if bad.size:
                raise ValidationError("J_h", "hand Jacobian is zero: mu_w (eq. 4.11) divides "
                                      "by sigma_max(J_h)", index=int(i + bad[0]))
            mw[sl] = np.sqrt(np.maximum(lw, 0.0)) / s
        if tt is not None:
            T = np.swapaxes(Gc, 1, 2) @ tt.A                  # G^T B, (c, n, d)
            T4 = T[:, Rf].reshape(c, k, p, T.shape[2])
            try:
                Jinv = _inv_small(Jb.reshape(c * k, p, p)).reshape(c, k, p, p)
                Mt = (Jinv @ T4).reshape(c, k * p, T.shape[2])
                lam = _eig_extreme(np.swapaxes(Mt, 1, 2) @ Mt, largest=True)
                ok = bool(np.all(np.isfinite(lam)) and np.all(lam > 0))
            except np.linalg.LinAlgError:
                ok = False
            mt[sl] = 1.0 / np.sqrt(lam) if ok else _mu_t_stack(Gc, Js[sl], tt, blocks, False)
    return mt, mw


def _sigma_max_stack(Js: np.ndarray | None, N: int, blocks: Blocks) -> np.ndarray:
    if Js is None:
        return np.ones(N)
    stacked = _stacked_blocks(Js, blocks)
    if stacked is not None:                      # equal finger blocks: one pass for all
        k = stacked.shape[1]
        Jb = stacked.reshape((N * k,) + stacked.shape[2:])
        n, m = Jb.shape[1:]
        S = _gram(Jb) if m <= n else _gram(np.swapaxes(Jb, 1, 2))
        s = np.sqrt(np.maximum(_eigmax_sym(S), 0.0)).reshape(N, k).max(axis=1)
        parts = []
    else:
        parts = [(slice(None), slice(None))] if blocks is None else \
            [(_idx(r), _idx(c)) for r, c in blocks]
        s = np.zeros(N)
    for rows, cols in parts:
        Jb = Js[:, rows][:, :, cols]
        n, m = Jb.shape[1:]
        S = _gram(Jb) if m <= n else _gram(np.swapaxes(Jb, 1, 2))
        s = np.maximum(s, np.sqrt(np.maximum(_eigmax_sym(S), 0.0)))
    bad = np.flatnonzero(s == 0)
    if bad.size:
        raise ValidationError("J_h", "hand Jacobian is zero: mu_w (eq. 4.11) divides by "
                              "sigma_max(J_h)", index=int(bad[0]))
    return s


def _mu_w_stack(Gs: np.ndarray, Js: np.ndarray | None, task: TaskEllipsoid,
                blocks: Blocks, fast: bool = True) -> np.ndarray:
    N = Gs.shape[0]
    if fast:
        res = _fast_closed(Gs, Js, blocks, task, None)
        if res is not None:
            assert res[1] is not None
            return res[1]
    smax = _sigma_max_stack(Js, N, blocks)
    if not task.centred:
        out = np.empty(N)
        for i in range(N):
            out[i] = _measure_in_image(Gs[i], task.A, task.centre, task.directions,
                                       task.weights, "mu_w", 1.0).value
        return out / smax
    M = task.A_inv @ Gs
    lam = _eig_extreme(M @ np.swapaxes(M, 1, 2), largest=False)
    return np.sqrt(np.maximum(lam, 0.0)) / smax


def _mu_t_stack(Gs: np.ndarray, Js: np.ndarray | None, task: TaskEllipsoid,
                blocks: Blocks, fast: bool = True) -> np.ndarray:
    N, d, n = Gs.shape
    if fast:
        res = _fast_closed(Gs, Js, blocks, None, task)
        if res is not None:
            assert res[0] is not None
            return res[0]
    T = np.swapaxes(Gs, 1, 2) @ task.A                      # G^T B, (N, n, d)
    if task.centred:
        try:
            if Js is None:
                S = np.swapaxes(T, 1, 2) @ T
            elif blocks is not None and all(r.size == c.size for r, c in blocks):
                # block-diagonal square J_h: J_h^{-1} is block-diagonal too
                Jinv = np.zeros((N, n, n))
                stacked = _stacked_blocks(Js, blocks)
                if stacked is not None:
                    k, p = stacked.shape[1:3]
                    inv = _inv_small(stacked.reshape(N * k, p, p)).reshape(N, k, p, p)
                    R = np.array([r for r, _ in blocks])
                    C = np.array([c for _, c in blocks])
                    Jinv[:, C[:, :, None], R[:, None, :]] = inv
                else:
                    for rows, cols in blocks:
                        Jinv[:, cols[:, None], rows[None, :]] = _inv_small(
                            Js[:, _idx(rows)][:, :, _idx(cols)])
                Mfull = Jinv @ T
                S = np.swapaxes(Mfull, 1, 2) @ Mfull
            elif Js.shape[1] == Js.shape[2]:
                M = np.linalg.solve(Js, T)
                S = np.swapaxes(M, 1, 2) @ M
            else:
                S = np.swapaxes(T, 1, 2) @ np.linalg.solve(Js @ np.swapaxes(Js, 1, 2), T)
            lam = _eig_extreme(S, largest=True)
            if np.all(np.isfinite(lam)) and np.all(lam > 0):
                return 1.0 / np.sqrt(lam)
        except np.linalg.LinAlgError:
            pass
    out = np.empty(N)
    for i in range(N):
        J = np.eye(n) if Js is None else Js[i]
        out[i] = _measure_in_image(J, T[i], Gs[i].T @ task.centre, task.directions,
                                   task.weights, "mu_t", 1.0).value
    return out


def mu_w_batch(G: Any, J_h: Any, wrench_task: TaskEllipsoid) -> np.ndarray:
    """Closed-form ``mu_w`` (eq. 4.13) of N grasps at once: (N,).

    ``G`` (N, d, n), ``J_h`` (N, n, m) or None (identity).  ``mu_w = sigma_min(A^{-1} G) /
    sigma_max(J_h)`` (equivalent to eq. 4.13 for an invertible ``A``), by batched
    symmetric extreme eigenvalues (:func:`_eig_extreme`: batched tridiagonalisation and
    Laguerre's iteration, LAPACK's accuracy); a block-diagonal ``J_h`` (one block per
    finger, eq. 3.48) is treated block by block, in cache-sized chunks
    (:func:`_fast_closed`).  Tasks with a centre fall back to a per-grasp loop.
    """
    task = _check_space(wrench_task, "wrench", "wrench_task", wrench_task.dim)
    Gs, Js = _stack(G, J_h, task.dim)
    return _mu_w_stack(Gs, Js, task, None if Js is None else _finger_blocks(Js))


def mu_t_batch(G: Any, J_h: Any, twist_task: TaskEllipsoid) -> np.ndarray:
    """Closed-form ``mu_t`` (eq. 4.12) of N grasps at once: (N,).

    ``G`` (N, d, n), ``J_h`` (N, n, m) or None.  ``mu_t = lambda_max(B^T G (J_h J_h^T)^{-1}
    G^T B)^{-1/2}``; square ``J_h`` are solved directly (``|J_h^{-1} G^T B|``), finger by
    finger when ``J_h`` is block-diagonal (the same blocks across the stack).  Stacks
    with a singular ``J_h J_h^T`` (or a task with a centre) fall back to the exact
    per-grasp pseudo-inverse formula.
    """
    task = _check_space(twist_task, "twist", "twist_task", twist_task.dim)
    Gs, Js = _stack(G, J_h, task.dim)
    return _mu_t_stack(Gs, Js, task, None if Js is None else _finger_blocks(Js))


def performance_measure_batch(G: Any, J_h: Any, wrench_task: TaskEllipsoid,
                              twist_task: TaskEllipsoid, gamma: float = 0.5
                              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(mu_t, mu_w, PM)`` (each (N,)) of N grasps by the closed forms (eqs. 4.12-4.15).

    >>> G = np.stack([np.array([[-1, 0, 1, 0], [0, -1, 0, 1], [0, -1, 0, -1.0]])] * 2)
    >>> w, t = planar_peg_in_hole()
    >>> mt, mw, pm = performance_measure_batch(G, None, w, t)
    >>> bool(np.allclose(pm, np.sqrt(mt * mw)))
    True
    """
    g = check_gamma(gamma)
    wt = _check_space(wrench_task, "wrench", "wrench_task", wrench_task.dim)
    tt = _check_space(twist_task, "twist", "twist_task", wrench_task.dim)
    Gs, Js = _stack(G, J_h, wt.dim)
    blocks = None if Js is None else _finger_blocks(Js)
    res = _fast_closed(Gs, Js, blocks, wt, tt)        # both in one pass over the chunks
    if res is not None and res[0] is not None and res[1] is not None:
        mt, mw = res
    else:
        mt = _mu_t_stack(Gs, Js, tt, blocks)
        mw = _mu_w_stack(Gs, Js, wt, blocks)
    return mt, mw, pm_from(mt, mw, g)


# =============================================================================
# Ferrari-Canny epsilon metric (L1 / L-infinity), pyramid (qhull) and exact cones
# =============================================================================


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
    key = str(norm).strip().lower().replace("-", "").replace("_", "")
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
                          "(even with pulled-in and joggled points); use cones='exact'",
                          solver="qhull", status="degenerate")
    planes = getattr(hull, "_gforce_planes", None)
    eq = hull.equations if planes is None else \
        np.column_stack([planes[:, :-1], -planes[:, -1]])
    _close(hull)
    dist = -eq[:, -1]
    j = int(np.argmin(dist))
    eps = float(dist[j])
    closure = eps > 1e-12 * scale
    return (eps if closure else 0.0), closure, True, eq[j, :-1].copy()


def epsilon(grasp: Grasp, norm: str = "L1", cones: str = "exact", edges: int = 8,
            rtol: float = 1e-3, *, torque_scale: float = 1.0, max_points: int = 300000
            ) -> EpsilonResult:
    """The Ferrari–Canny epsilon metric, with linearised or exact friction cones.

    Parameters
    ----------
    grasp:
        The grasp (its ``G`` and cones; ``J_h`` is not used).
    norm:
        ``"L1"`` (sum of normal forces <= 1) or ``"Linf"`` (each normal force <= 1).
    cones:
        ``"pyramid"``: every cone replaced by its inscribed ``edges``-sided pyramid and
        the wrench space built as a polytope for qhull (through scipy), as GraspIt! and
        Dex-Net do -- L1 the hull of the contact wrenches, L-inf the hull of their
        Minkowski sum.  ``"exact"``: the real cones, certified to ``rtol`` by the same
        support-function bracket as :func:`mu_w` (closed-form section supports, no
        linearisation).  The pyramid is inscribed, so its value never exceeds the exact.
    edges:
        Pyramid edges per point contact (>= 3).
    rtol:
        Relative width of the exact bracket.
    torque_scale:
        Moments are divided by this length (m) before the ball is measured.
    max_points:
        Cap on the L-inf Minkowski sum's size (``prod (edges_i + 1)``).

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
    nm = _norm_name(norm)
    g = _scaled_grasp(grasp, float(torque_scale))
    d = g.d
    if cones == "pyramid":
        if not isinstance(edges, (int, np.integer)) or edges < 3:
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
                                      "fewer edges, the L1 norm, or cones='exact'", value=edges)
            P = np.zeros((1, d))
            for s_ in sets:
                S = np.vstack([np.zeros((1, d)), s_])
                P = (P[:, None, :] + S[None, :, :]).reshape(-1, d)
        P = np.unique(np.round(P, 15), axis=0)
        eps, closure, full, direction = _hull_epsilon(P, d)
        return EpsilonResult(eps, eps, eps, closure, full, direction, "pyramid", nm, int(edges),
                             int(P.shape[0]), time.perf_counter() - t0)
    if cones != "exact":
        raise ValidationError("cones", f"expected 'pyramid' or 'exact', got {cones!r}",
                              value=cones)
    W = _ReachableSet(g, "l1" if nm == "L1" else "linf")
    full = W.full_rank
    br = _bracket(W, np.eye(d), np.zeros(d), _rtol(rtol), 20000, "epsilon")
    return EpsilonResult(0.5 * (br.lower + br.upper), br.lower, br.upper, br.closure, full,
                         br.certificate, "exact", nm, None, br.n_evals,
                         time.perf_counter() - t0)
