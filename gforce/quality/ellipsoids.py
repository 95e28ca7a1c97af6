"""Task ellipsoids (thesis §4.2.1, eqs. 4.1–4.9) and the thesis' example tasks.

A task is modelled by an ellipsoid ``E_s = {s A x + centre : |x| <= 1}`` in the wrench
space (``A_alpha``, eq. 4.5) or the twist space (``B_beta``, eq. 4.6), with structure
matrix ``A = U Sigma U^T`` (task directions ``U``, weights ``Sigma``; eq. 4.7).  Units:
wrenches ``(f, m)`` in N and N m, twists ``(v, w)`` in m/s and rad/s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from .._validate import as_matrix, as_real, as_vector
from ..errors import NonFiniteError, ShapeError, ValidationError

__all__ = ["TaskEllipsoid", "peg_in_hole", "scribing", "planar_peg_in_hole"]

_SYM_RTOL = 1e-9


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
        if A.shape[1] != d or d == 0:
            raise ShapeError("A", f"a structure matrix must be square and non-empty, got "
                             f"shape {A.shape}")
        if not isinstance(self.name, str):
            raise ValidationError("name", f"expected a string, got {self.name!r}",
                                  value=self.name)
        big = float(np.max(np.abs(A)))
        if not big > 0:
            raise ValidationError("A", "structure matrix is zero (every task direction needs "
                                  "a weight > 0)", value=A)
        s = _pow2(big)                 # eigen-decomposed at order one: no over/underflow
        An = A / s
        asym = float(np.max(np.abs(An - An.T)))
        if asym > _SYM_RTOL * big / s:
            i, j = np.unravel_index(int(np.argmax(np.abs(A - A.T))), A.shape)
            raise ValidationError("A", f"structure matrix must be symmetric (A = U Sigma U^T, "
                                  f"eq. 4.7); A[{i},{j}] - A[{j},{i}] = {A[i, j] - A[j, i]:.3g}",
                                  value=A)
        An = 0.5 * (An + An.T)
        A = An * s
        wn, U = np.linalg.eigh(An)
        w = wn * s
        if wn[0] <= 1e-12 * max(wn[-1], 0.0) or wn[-1] <= 0:
            raise ValidationError(
                "A", f"structure matrix must be positive definite (every task direction needs "
                f"a weight > 0); smallest eigenvalue {w[0]:.3g}, largest {w[-1]:.3g}. A weight "
                "0 (a position- or force-controlled direction, §4.2.1) makes the ellipsoid "
                "degenerate: drop that direction or give it a small positive weight", value=A)
        A_inv = (U / w) @ U.T
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(A_inv)) and w[0] > 0):
            raise ValidationError("A", f"structure matrix is too small to invert in floating "
                                  f"point (smallest weight {w[0]:.3g})", value=A)
        c = np.zeros(d) if self.centre is None else as_vector(self.centre, "centre", d)
        if self.space not in (None, "wrench", "twist"):
            raise ValidationError("space", f"expected 'wrench', 'twist' or None, got "
                                  f"{self.space!r}", value=self.space)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "centre", c)
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "directions", U)
        object.__setattr__(self, "A_inv", A_inv)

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

    # -- scale -------------------------------------------------------------
    @property
    def scale(self) -> float:
        """``sigma``: the power of two nearest the largest weight (the task's own scale)."""
        return _pow2(float(self.weights[-1]))

    @cached_property
    def unit(self) -> TaskEllipsoid:
        """The same task with ``A / sigma`` (:attr:`scale`), the centre kept.

        The structured measures are computed on it: ``c + alpha A B`` is
        ``c + (alpha sigma) (A / sigma) B``, so ``mu(A) = mu(A / sigma) / sigma`` exactly
        (``sigma`` a power of two), and a task of any magnitude (1e-200 .. 1e200) is solved
        at order one.
        """
        s = self.scale
        if s == 1.0:
            return self
        return TaskEllipsoid(self.A / s, self.centre, self.space, self.name)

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
        with np.errstate(over="ignore", invalid="ignore"):
            return _finite(float(np.linalg.norm(self.A_inv @ (v - self.centre))), "y")

    def contains(self, y: Any, scale: float = 1.0, tol: float = 1e-12) -> bool:
        """True if ``y`` lies in ``E_scale``."""
        scale = as_real(scale, "scale", lo=0.0)
        tol = as_real(tol, "tol", lo=0.0)
        return self.scale_of(y) <= scale * (1 + tol) + tol

    def boundary(self, x: Any, scale: float = 1.0) -> np.ndarray:
        """The point ``scale A x/|x| + centre`` of ``E_scale``'s boundary, (d,)."""
        v = as_vector(x, "x", self.dim)
        scale = as_real(scale, "scale", lo=0.0)
        big = float(np.max(np.abs(v)))
        if big == 0:
            raise ValidationError("x", "direction must be non-zero")
        u = v / big
        return _finite(scale * self.A @ (u / np.linalg.norm(u)) + self.centre, "scale")

    def support(self, y: Any, scale: float = 1.0) -> float:
        """Support function ``max {y . e : e in E_scale} = y . centre + scale |A y|``."""
        v = as_vector(y, "y", self.dim)
        scale = as_real(scale, "scale", lo=0.0)
        with np.errstate(over="ignore", invalid="ignore"):
            return _finite(float(v @ self.centre + scale * np.linalg.norm(self.A @ v)), "y")


def _finite(v: Any, name: str) -> Any:
    if not np.all(np.isfinite(v)):
        raise NonFiniteError(name, "is so large that the result overflows the float range")
    return v


def _pow2(v: float) -> float:
    """The power of two nearest ``v > 0`` (in the log)."""
    m, e = math.frexp(v)
    return math.ldexp(1.0, e - 1 if m < math.sqrt(0.5) else e)


def _check_grasp(grasp: Any, argument: str = "grasp") -> Any:
    """``grasp`` if it is a :class:`~gforce.grasp.Grasp`, else a :class:`ValidationError`."""
    from ..grasp import Grasp

    if not isinstance(grasp, Grasp):
        raise ValidationError(argument, f"expected a Grasp, got {type(grasp).__name__}",
                              value=grasp)
    return grasp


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
    c1, c2 = as_real(c1, "c1"), as_real(c2, "c2")
    wrench = TaskEllipsoid.from_axes(np.eye(6), w, [0.0, -c1, c2, 0, 0, 0],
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
    c = as_real(c, "c")
    wrench = TaskEllipsoid.from_axes(np.eye(6), rr, [-c, 0, 0, 0, 0, 0], space="wrench",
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
