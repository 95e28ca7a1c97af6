"""The force-allocation problem: structure built once, numbers per tick.

A :class:`ForceProblem` is built once from a grasp's *structure* (contact
models, friction coefficients, planar or spatial, ``n`` force components,
``m`` joints) and a set of options; every control tick supplies only numbers
``(G, w, J_h, x_ref, tau0)``, which :meth:`ForceProblem.tick` checks and turns
into a :class:`TickData` (the per-tick linear algebra -- ``G^+ w``, the basis
of ``N(J_h^T)`` -- is done there, once, for every backend).

The problem (thesis Problem 3.1(a), eq. 3.59, with the force cone of §3.4):

    find x (n,)  minimising  objective(x)
    subject to   G x = w                               (d rows, eq. 3.59)
                 x_i - delta e_n in K_i(s mu)          (friction cones, margin delta >= 0)
                 x in R(J_h)   i.e.  N^T x = 0, N = basis of N(J_h^T)   (eq. 3.62)
                 f_min <= f_n,i <= f_max               (optional)
                 tau_min <= J_h^T x + tau0 <= tau_max  (optional, Remark 3.2)

Objectives (all in the minimisation convention; ``objective_value`` below):

``min_norm``        ``1/2 x^T W x``: eq. 3.63's minimum-norm solution restricted to K;
``track``           ``1/2 (x - x_ref)^T W (x - x_ref)``, ``x_ref = G^+ w + x_o^d`` by default
                    (``x_o^d`` the desired squeeze, option ``squeeze``);
``max_margin``      ``-t``: maximise the smallest cone margin ``t`` (N) under the force
                    budget ``sum_i f_n,i <= budget`` (and/or ``f_max``);
``min_max_normal``  ``max_i f_n,i``: the smallest largest normal force.

``W = diag(weights)`` (default the identity) makes the first two strictly
convex, so their ``x`` is unique; the last two are SOCPs (LPs on pyramids)
whose ``x`` need not be unique -- an optional ``regularization`` ``eps``
adds ``eps/2 ||x||^2`` (units 1/N) to make it so (default 0: the exact
objective).  Units: forces N, moments N m, torques N m.

>>> import numpy as np
>>> from gforce.grasp import Grasp
>>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.5)
>>> p = ForceProblem.from_grasp(g, objective="track", squeeze=2.0)
>>> p.n, p.d, p.k, p.objective
(6, 6, 2, 'track')
>>> t = p.tick(g.G, np.zeros(6))
>>> t.x_ref.round(3).tolist()          # the squeeze alone: 2 N along each inward normal
[0.0, 0.0, 2.0, 0.0, 0.0, 2.0]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.linalg.lapack import dposv as _dposv

from .._validate import as_bool, as_float_array, as_int, as_matrix, as_real, as_vector, check_finite
from ..cones import ConeStack, ContactCone, ContactModel
from ..errors import (
    ContactError,
    ShapeError,
    ValidationError,
)
from ..subspaces import RANK_RTOL, left_null_basis, numerical_rank
from .scaling import lever_arm

__all__ = ["OBJECTIVES", "ForceProblem", "TickData", "pseudo_inverse_solution"]

#: The objectives :meth:`ForceProblem.from_grasp` accepts.
OBJECTIVES = ("min_norm", "track", "max_margin", "min_max_normal")

_FRICTIONLESS = (ContactModel.FRICTIONLESS, ContactModel.PLANAR_FRICTIONLESS)
#: Relative rank tolerance of the range constraint's basis N(J_h^T) (see gforce.subspaces).
_RANGE_RTOL = 1e-10


def pseudo_inverse_solution(G: np.ndarray, w: np.ndarray, full_row_rank: bool = True
                            ) -> np.ndarray:
    """``G^+ w`` (n,): the minimum-norm solution of ``G x = w`` (eq. 3.63's first term).

    ``G`` (d, n), ``w`` (d,).  With ``full_row_rank`` it is
    ``G^T (G G^T)^{-1} w`` by one Cholesky solve (LAPACK ``dposv``, a few us);
    otherwise, or if ``G G^T`` is not numerically positive definite, the SVD
    pseudo-inverse with the relative rank tolerance of :mod:`gforce.subspaces` (a ``G``
    rank-deficient up to rounding does not give ``G^+ w`` of order ``|w| / eps``).
    """
    if full_row_rank:
        c, u, info = _dposv(G @ G.T, w)
        if info == 0:
            return G.T @ u
    return _svd_pinv(G) @ w


class TickData:
    """One tick's numbers, checked against the structure (treat as read-only).

    Built by :meth:`ForceProblem.tick`, it owns its arrays (private copies, never
    the caller's; ``G`` and ``J_h`` are read-only and may be shared with the
    next ticks while they do not change), so the lazily computed quantities
    of a :class:`~gforce.forces.solution.ForceSolution` stay those of the tick
    it solved whatever the caller does with its buffers afterwards.

    Attributes
    ----------
    G:
        Grip Jacobian (d, n).
    w:
        Wrench to produce (d,), N and N m.
    J_h:
        Hand Jacobian (n, m).
    N:
        Basis of ``N(J_h^T)`` (n, n_r) for the range constraint ``N^T x = 0``,
        or None when the problem has none.
    x_ref:
        Tracking reference (n,) (``track`` only, else None).
    tau0:
        Torque offset (m,), N m (zeros by default).
    Gpw:
        ``G^+ w`` (n,), the minimum-norm solution (eq. 3.63), computed on first
        access from the tick's own ``G`` and ``w`` (or the tick's ``G^+``): the
        per-tick path needs only ``x_ref`` (``track``), and ``G^+ w`` serves
        :attr:`ForceSolution.internal`.
    """

    __slots__ = ("G", "w", "J_h", "N", "x_ref", "tau0", "_Gpw", "_full_row_rank", "_Gp")

    def __init__(self, G: np.ndarray, w: np.ndarray, J_h: np.ndarray, N: np.ndarray | None,
                 x_ref: np.ndarray | None, tau0: np.ndarray, Gpw: np.ndarray | None = None,
                 full_row_rank: bool = False, Gp: np.ndarray | None = None) -> None:
        self.G = G
        self.w = w
        self.J_h = J_h
        self.N = N
        self.x_ref = x_ref
        self.tau0 = tau0
        self._Gpw = Gpw
        self._full_row_rank = full_row_rank
        self._Gp = Gp

    @property
    def Gpw(self) -> np.ndarray:
        """``G^+ w`` (n,) (:func:`pseudo_inverse_solution`, or ``G^+`` if the tick has it)."""
        g = self._Gpw
        if g is None:
            Gp = self._Gp
            g = (pseudo_inverse_solution(self.G, self.w, self._full_row_rank) if Gp is None
                 else Gp @ self.w)
            self._Gpw = g
        return g

    def __repr__(self) -> str:
        return (f"TickData(G={self.G!r}, w={self.w!r}, J_h={self.J_h!r}, N={self.N!r}, "
                f"x_ref={self.x_ref!r}, tau0={self.tau0!r})")


def _absmax(a: np.ndarray) -> float:
    """``max |a_i|`` (0 for an empty array)."""
    v = a.tolist()
    return max(max(v), -min(v)) if v else 0.0


def _is_scalar(value: Any) -> bool:
    """A number (or 0-d array), as opposed to a sequence of per-contact values."""
    return np.ndim(value) == 0 if not isinstance(value, (str, bytes)) else True


def _per_component(value: Any, k: int, name: str, default: float | None = None
                   ) -> np.ndarray | None:
    """``value`` (a real scalar or (k,)) as a finite (k,) array; ``default`` if None."""
    if value is None:
        return None if default is None else np.full(k, default)
    if _is_scalar(value):
        return np.full(k, as_real(value, name))
    return as_vector(value, name, k)


def _per_contact_array(value: Any, k: int, name: str) -> np.ndarray | None:
    return _per_component(value, k, name)


def _grasp_parts(grasp: Any) -> tuple[np.ndarray, np.ndarray, tuple[ContactCone, ...], bool]:
    """``(G, J_h, cones, planar)`` of a grasp, each checked (``grasp`` names the argument)."""
    missing = [a for a in ("G", "J_h", "cones", "planar") if not hasattr(grasp, a)]
    if missing:
        raise ValidationError("grasp", f"expected a Grasp (with G, J_h, cones and planar), "
                              f"got {type(grasp).__name__}", value=grasp)
    cones = grasp.cones
    if not isinstance(cones, (tuple, list)) or not all(isinstance(c, ContactCone)
                                                       for c in cones):
        raise ValidationError("grasp.cones", "expected a sequence of ContactCone")
    if len(cones) == 0:
        raise ValidationError("grasp.cones", "a grasp needs at least one contact")
    G0 = as_matrix(grasp.G, "grasp.G")
    n = G0.shape[1]
    if G0.shape[0] not in (3, 6):
        raise ShapeError("grasp.G", f"expected 3 (planar) or 6 rows, got {G0.shape}")
    J0 = as_matrix(grasp.J_h, "grasp.J_h")
    if J0.shape[0] != n:
        raise ShapeError("grasp.J_h", f"expected shape ({n}, m), got {J0.shape}")
    planar = grasp.planar
    if not isinstance(planar, (bool, np.bool_)):
        raise ValidationError("grasp.planar", f"must be True or False, got {planar!r}")
    if bool(planar) != (G0.shape[0] == 3):
        raise ShapeError("grasp.G", f"has {G0.shape[0]} rows but the grasp is "
                         f"{'planar' if planar else 'spatial'}")
    return G0, J0, tuple(cones), bool(planar)


_F64 = np.dtype(np.float64)


def _fast_array(x: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """``x`` as a float64 array of ``shape``, checked finite -- one cheap test per array.

    Finiteness is tested by one dot product, ``v . v`` (v the flattened array),
    which is finite exactly when every entry is (barring overflow for entries
    beyond ~1e154, which then get the exact, slower test).
    """
    a = x if type(x) is np.ndarray and x.dtype is _F64 else _as_float(x, name)
    if a.shape != shape:
        exp = f"({shape[0]},)" if len(shape) == 1 else f"({shape[0]}, {shape[1]})"
        raise ShapeError(name, f"expected shape {exp} to match the force problem's "
                         f"structure, got {a.shape}")
    v = a.reshape(-1)
    if not math.isfinite(v @ v):
        check_finite(a, name)
    return a


def _private_array(x: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """:func:`_fast_array`, but always an array of its own (never the caller's memory).

    A float64 ndarray is copied (~0.1 us for a few floats); anything else is
    converted, and copied again only if the conversion shares memory with ``x``
    (a memoryview, a buffer).
    """
    if type(x) is np.ndarray and x.dtype is _F64 and x.shape == shape and x.ndim == 1:
        a = x.copy()                  # the per-tick path: one copy, one finiteness test
        if not math.isfinite(a @ a):
            check_finite(a, name)
        return a
    a = _fast_array(x, name, shape)
    return a if a.flags.owndata else a.copy()


def _fast_matrix(x: Any, name: str, shape: tuple[int, int]) -> np.ndarray:
    return _fast_array(x, name, shape)


def _fast_vector(x: Any, name: str, n: int) -> np.ndarray:
    return _fast_array(x, name, (n,))


def _pinv_matrix(G: np.ndarray, full_row_rank: bool) -> np.ndarray:
    """``G^+`` (n, d): ``G^T (G G^T)^{-1}`` by one Cholesky solve, else the SVD pseudo-inverse."""
    if full_row_rank:
        c, X, info = _dposv(G @ G.T, G)
        if info == 0:
            return X.T
    return _svd_pinv(G)


def _svd_pinv(G: np.ndarray) -> np.ndarray:
    """``G^+`` (n, d) by the SVD, singular values below :data:`RANK_RTOL` of the largest
    dropped (:func:`gforce.subspaces.numerical_rank`)."""
    U, s, Vt = np.linalg.svd(G, full_matrices=False)
    r = numerical_rank(s, RANK_RTOL, G.shape)
    return (Vt[:r].T / s[:r]) @ U[:, :r].T


class _TickCache:
    """Per-problem memory of the last tick's structure-dependent linear algebra.

    ``G^+`` and the range basis ``N`` are recomputed only when ``G`` (``J_h``)
    differ bit for bit from the previous tick's (compared as bytes, ~0.1 us).
    The comparison is against the cache's own bytes, and the tick is handed the
    cache's private read-only copy of ``G`` (``J_h``), never the caller's array,
    so a caller reusing its buffers in place can neither fool the cache nor
    change a solution already returned.
    """

    __slots__ = ("G_key", "G", "Gp", "J_key", "J", "N", "zeros_m", "d", "n", "m", "shape_G",
                 "shape_J", "track", "squeeze", "range_rank", "frr", "J_default",
                 "N_default")

    def __init__(self, p: ForceProblem) -> None:
        self.G_key = None
        self.G = None            # the private, read-only copy of the last G (its bytes: G_key)
        self.Gp = None
        self.J_key = None
        self.J = None            # the private, read-only copy of the last caller's J_h
        self.N = None
        self.d, self.n, self.m = p.d, p.n, p.m
        self.shape_G = (p.d, p.n)
        self.shape_J = (p.n, p.m)
        self.zeros_m = np.zeros(p.m)
        self.track = p.objective == "track"
        self.squeeze = p.squeeze
        self.range_rank = p.range_rank
        self.frr = p.G_full_row_rank
        self.J_default = p.J_h
        self.N_default = None


def _as_float(x: Any, name: str) -> np.ndarray:
    return as_float_array(x, name)


@dataclass(frozen=True, eq=False)
class ForceProblem:
    """A force-allocation problem's structure and options (build with :meth:`from_grasp`).

    Attributes
    ----------
    cones:
        The contacts' cones with the safety factor applied (``mu_eff = s mu``).
    planar, d, n, m, k:
        Planar flag, wrench dimension, force components, joints, contacts.
    offsets, normals:
        (k + 1,) first index of each contact in ``x``; (k,) index of each ``f_n``.
    objective:
        One of :data:`OBJECTIVES`.
    edges:
        None for the exact second-order cones; an int for inscribed pyramids
        with that many edges (every backend then solves the pyramid problem).
    weights, squeeze:
        ``W``'s diagonal (n,) and the desired internal force ``x_o^d`` (n,), N.
    f_min, f_max:
        (k,) normal-force limits in N, or None.
    tau_min, tau_max:
        (m,) joint-torque limits in N m, or None.
    safety, margin, budget, regularization:
        Friction safety factor in (0, 1]; required cone margin ``delta`` >= 0 (N);
        force budget for ``max_margin`` (N) or None; ``eps`` (1/N).
    range_rank:
        Structural rank of ``J_h`` if the range constraint ``x in R(J_h)`` is
        imposed (``J_h`` not of full row rank), else None.
    J_h:
        The grasp's hand Jacobian (n, m), the default for :meth:`tick`.
    G_rank:
        Row rank of the grasp's ``G`` (``d``: ``G^+ w`` is one solve; less, e.g. two
        point contacts, which cannot resist a moment about the line through them).
    lever_arm:
        The grasp's lever arm ``L`` in m, a power of two
        (:func:`gforce.forces.scaling.lever_arm`): the backends solve with moments
        divided by it (:mod:`gforce.forces.scaling`).
    """

    cones: tuple[ContactCone, ...]
    planar: bool
    d: int
    n: int
    m: int
    objective: str
    edges: int | None
    weights: np.ndarray
    squeeze: np.ndarray
    f_min: np.ndarray | None
    f_max: np.ndarray | None
    tau_min: np.ndarray | None
    tau_max: np.ndarray | None
    safety: float
    margin: float
    budget: float | None
    regularization: float
    range_rank: int | None
    J_h: np.ndarray
    G_rank: int
    lever_arm: float = 1.0
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    # -- construction ------------------------------------------------------
    @classmethod
    def from_grasp(
        cls,
        grasp: Any,
        objective: str = "track",
        *,
        edges: int | None = None,
        weights: float | Sequence[float] | None = None,
        squeeze: float | Sequence[float] | None = None,
        f_min: float | Sequence[float] | None = None,
        f_max: float | Sequence[float] | None = None,
        tau_min: float | Sequence[float] | None = None,
        tau_max: float | Sequence[float] | None = None,
        safety: float = 1.0,
        margin: float = 0.0,
        budget: float | None = None,
        regularization: float = 0.0,
        range_constraint: bool | None = None,
    ) -> ForceProblem:
        """Build the structure once from a :class:`~gforce.grasp.Grasp`.

        Parameters
        ----------
        grasp:
            Supplies the cones, ``planar``, ``G`` (for its shape and row rank)
            and ``J_h`` (n, m).
        objective:
            ``"min_norm"``, ``"track"`` (default), ``"max_margin"`` or ``"min_max_normal"``.
        edges:
            None (exact cones) or the number of edges (>= 3) of inscribed pyramids.
        weights:
            ``W``'s diagonal, a positive scalar or (n,); default 1.
        squeeze:
            Desired internal force ``x_o^d``: (n,) in contact coordinates, or a
            scalar meaning that many N along every contact's inward normal.
        f_min, f_max:
            Normal-force limits (N), scalars or (k,); ``0 <= f_min <= f_max``.
        tau_min, tau_max:
            Joint-torque limits on ``J_h^T x + tau0`` (N m), scalars or (m,).
        safety:
            Friction safety factor ``s`` in (0, 1]: the cones use ``s mu`` (and ``s gamma``).
        margin:
            Required cone margin ``delta`` >= 0 (N): ``x_i - delta e_n in K_i``.
        budget:
            ``max_margin`` only: ``sum_i f_n,i <= budget`` (N).  ``max_margin``
            needs a budget or ``f_max`` (else the margin is unbounded).
        regularization:
            ``eps >= 0``: adds ``eps/2 ||x||^2`` to ``max_margin``/``min_max_normal``.
        range_constraint:
            Impose ``x in R(J_h)``; default: exactly when ``J_h`` is not of full row rank.
        """
        G0, J0, cones_in, planar = _grasp_parts(grasp)
        k = len(cones_in)
        d, n = G0.shape
        m = J0.shape[1]
        if not isinstance(objective, str) or objective not in OBJECTIVES:
            raise ValidationError("objective", f"unknown objective {objective!r}; known: "
                                  f"{', '.join(OBJECTIVES)}", value=objective)
        safety = as_real(safety, "safety", lo=0.0, hi=1.0, lo_open=True)
        for i, c in enumerate(cones_in):
            if c.model not in _FRICTIONLESS and c.mu <= 0:
                raise ContactError("mu", "a contact with friction needs mu > 0 (use the "
                                   "frictionless model for mu = 0)", index=i, value=c.mu)
            if c.model.planar != planar:
                raise ContactError("model", f"{c.model.name} does not match a "
                                   f"{'planar' if planar else 'spatial'} grasp", index=i)
        cones = tuple(c.scaled(safety) if safety != 1.0 else c for c in cones_in)
        dims = [c.dim for c in cones]
        if sum(dims) != n:
            raise ShapeError("grasp.G", f"has {n} columns but the contacts have {sum(dims)} "
                             f"force components")
        if edges is not None:
            edges = as_int(edges, "edges", lo=3, hi=1024)
        offsets = np.concatenate([[0], np.cumsum(dims)]).astype(int)
        normals = np.array([offsets[i] + c.normal_index for i, c in enumerate(cones)],
                           dtype=int)

        W = _per_component(weights, n, "weights", 1.0)
        if np.any(W <= 0):
            i = int(np.argmin(W))
            raise ValidationError("weights", f"must be > 0, got {W[i]}", index=i, value=W[i])
        if squeeze is None or _is_scalar(squeeze):
            s = 0.0 if squeeze is None else as_real(squeeze, "squeeze")
            xo = np.zeros(n)
            xo[normals] = s
        else:
            xo = as_vector(squeeze, "squeeze", n)

        fmin = _per_contact_array(f_min, k, "f_min")
        fmax = _per_contact_array(f_max, k, "f_max")
        if fmin is not None and np.any(fmin < 0):
            i = int(np.argmin(fmin))
            raise ValidationError("f_min", f"normal-force limit must be >= 0, got {fmin[i]}",
                                  index=i, value=fmin[i])
        if fmax is not None and np.any(fmax <= 0):
            i = int(np.argmin(fmax))
            raise ValidationError("f_max", f"normal-force limit must be > 0, got {fmax[i]}",
                                  index=i, value=fmax[i])
        if fmin is not None and fmax is not None and np.any(fmin > fmax):
            i = int(np.argmax(fmin - fmax))
            raise ValidationError("f_min", f"exceeds f_max ({fmin[i]} > {fmax[i]})",
                                  index=i, value=fmin[i])
        tmin = _per_component(tau_min, m, "tau_min")
        tmax = _per_component(tau_max, m, "tau_max")
        if tmin is not None and tmax is not None and np.any(tmin > tmax):
            i = int(np.argmax(tmin - tmax))
            raise ValidationError("tau_min", f"exceeds tau_max ({tmin[i]} > {tmax[i]})",
                                  index=i, value=tmin[i])
        margin = as_real(margin, "margin", lo=0.0)
        if fmax is not None and margin > 0 and np.any(fmax < margin):
            i = int(np.argmin(fmax))
            raise ValidationError("f_max", f"is below the required cone margin {margin} N",
                                  index=i, value=fmax[i])
        if budget is not None:
            budget = as_real(budget, "budget", lo=0.0, lo_open=True)
            if objective != "max_margin":
                raise ValidationError("budget", "a force budget applies to the max_margin "
                                      f"objective only (objective is {objective!r})")
        if objective == "max_margin" and budget is None and fmax is None:
            raise ValidationError("budget", "max_margin needs a force budget (or f_max): "
                                  "without one the margin grows without bound")
        regularization = as_real(regularization, "regularization", lo=0.0)
        if range_constraint is not None:
            range_constraint = as_bool(range_constraint, "range_constraint")

        r = int(np.linalg.matrix_rank(J0)) if J0.size else 0
        if range_constraint is None:
            range_constraint = r < n
        range_rank = r if (range_constraint and r < n) else None
        g_rank = numerical_rank(np.linalg.svd(G0, compute_uv=False), RANK_RTOL, G0.shape) \
            if G0.size else 0
        force_cols = np.array([j for i, c in enumerate(cones) for j in
                               range(offsets[i], offsets[i + 1])
                               if not (c.model is ContactModel.SOFT_FINGER
                                       and j == offsets[i] + 3)], dtype=int)
        J_def = J0.copy()
        J_def.setflags(write=False)      # every tick without J_h shares it (read-only)
        return cls(cones=cones, planar=planar, d=d, n=n, m=m, objective=objective,
                   edges=edges, weights=W, squeeze=xo,
                   f_min=fmin, f_max=fmax, tau_min=tmin, tau_max=tmax, safety=safety,
                   margin=margin, budget=budget, regularization=regularization,
                   range_rank=range_rank, J_h=J_def, G_rank=g_rank,
                   lever_arm=lever_arm(G0, planar, force_cols))

    # -- structure ----------------------------------------------------------
    @property
    def k(self) -> int:
        """Number of contacts."""
        return len(self.cones)

    @property
    def offsets(self) -> np.ndarray:
        """(k + 1,) first index of each contact's components in ``x``."""
        c = self._cache.get("offsets")
        if c is None:
            c = np.concatenate([[0], np.cumsum([cn.dim for cn in self.cones])]).astype(int)
            self._cache["offsets"] = c
        return c

    @property
    def normals(self) -> np.ndarray:
        """(k,) index of each contact's ``f_n`` in ``x``."""
        c = self._cache.get("normals")
        if c is None:
            c = np.array([self.offsets[i] + cn.normal_index for i, cn in enumerate(self.cones)],
                         dtype=int)
            self._cache["normals"] = c
        return c

    @property
    def G_full_row_rank(self) -> bool:
        """Whether ``G`` has full row rank ``d``."""
        return self.G_rank == self.d

    @property
    def n_range(self) -> int:
        """Rows of the range constraint ``N^T x = 0`` (0 if none)."""
        return 0 if self.range_rank is None else self.n - self.range_rank

    @property
    def has_torque_limits(self) -> bool:
        """Whether ``tau_min``/``tau_max`` constrain ``J_h^T x + tau0``."""
        return self.tau_min is not None or self.tau_max is not None

    def layout(self, edges: int | None = ..., *, wrench: bool = True,
               objective: str | None = None) -> Any:
        """The canonical conic layout (:class:`~gforce.forces.layout.ConicLayout`), cached.

        ``edges`` defaults to the problem's own (None: exact cones); ``wrench=False``
        drops the ``G x = w`` rows (used for support functions); ``objective``
        defaults to the problem's (``"feasibility"`` for none).
        """
        from .layout import ConicLayout

        e = self.edges if edges is ... else edges
        obj = self.objective if objective is None else objective
        key = ("layout", e, wrench, obj)
        lay = self._cache.get(key)
        if lay is None:
            lay = ConicLayout(self, edges=e, wrench=wrench, objective=obj)
            self._cache[key] = lay
        return lay

    # -- per tick -------------------------------------------------------------
    def tick(self, G: Any, w: Any, J_h: Any = None, x_ref: Any = None, tau0: Any = None
             ) -> TickData:
        """Check one tick's numbers against the structure and do the shared linear algebra.

        ``G`` (d, n), ``w`` (d,), ``J_h`` (n, m) (default: the grasp's),
        ``x_ref`` (n,) (``track`` only; default ``G^+ w + x_o^d``), ``tau0`` (m,).
        Raises :class:`~gforce.errors.ShapeError` / :class:`~gforce.errors.NonFiniteError`
        naming the argument.

        The tick holds private copies of every array it is given (``w``, ``x_ref``,
        ``tau0``: ~0.1 us each; ``G`` and ``J_h``: copied only when they differ bit for
        bit from the previous tick's, else the cached copy is shared), never the
        caller's, so the :class:`~gforce.forces.solution.ForceSolution` built on it
        stays right when the caller reuses its buffers in place.  ``G^+`` (and the
        range basis of ``J_h``) are kept from the previous tick when ``G`` (``J_h``)
        is unchanged, so a constant grasp pays one matrix-vector product for ``G^+ w``.
        """
        c = self._cache.get("tick")
        if c is None:
            c = self._cache["tick"] = _TickCache(self)
        Gc = G if type(G) is np.ndarray and G.dtype is _F64 else _as_float(G, "G")
        if Gc.shape != c.shape_G:
            raise ShapeError("G", f"expected shape ({c.d}, {c.n}) to match the force "
                             f"problem's structure, got {Gc.shape}")
        key = Gc.tobytes()
        if key != c.G_key:            # a new G: check it (an unchanged G was checked)
            v = Gc.reshape(-1)
            if not math.isfinite(v @ v):
                check_finite(Gc, "G")
            Gc = Gc.copy()            # private: the caller may overwrite its array;
            Gc.setflags(write=False)  # read-only: it is shared by the ticks until G changes
            c.G = Gc
            c.G_key = key
            c.Gp = None
        G = c.G
        w = _private_array(w, "w", (c.d,))
        if J_h is None:
            J = c.J_default
        else:
            Jc = J_h if type(J_h) is np.ndarray and J_h.dtype is _F64 else _as_float(J_h, "J_h")
            if Jc.shape != c.shape_J:
                raise ShapeError("J_h", f"expected shape ({c.n}, {c.m}) to match the force "
                                 f"problem's structure, got {Jc.shape}")
            key = Jc.tobytes()
            if key != c.J_key:
                v = Jc.reshape(-1)
                if not math.isfinite(v @ v):
                    check_finite(Jc, "J_h")
                Jc = Jc.copy()
                Jc.setflags(write=False)
                if c.range_rank is not None:
                    c.N = left_null_basis(Jc, _RANGE_RTOL, c.range_rank)
                c.J = Jc
                c.J_key = key
            J = c.J
        if c.range_rank is None:
            N = None
        elif J is c.J_default:
            N = c.N_default
            if N is None:
                N = c.N_default = left_null_basis(J, _RANGE_RTOL, c.range_rank)
        else:
            N = c.N
        Gp = c.Gp
        if c.track:
            if x_ref is None:
                if Gp is None:
                    Gp = c.Gp = _pinv_matrix(G, c.frr)
                xr = Gp @ w
                xr += c.squeeze
            else:
                xr = _private_array(x_ref, "x_ref", (c.n,))
        else:
            if x_ref is not None:
                raise ValidationError("x_ref", f"a reference applies to the track objective "
                                      f"only (objective is {self.objective!r})")
            xr = None
        t0 = c.zeros_m if tau0 is None else _private_array(tau0, "tau0", (c.m,))
        return TickData(G, w, J, N, xr, t0, None, c.frr, Gp)

    # -- evaluation (backend independent) -------------------------------------
    def cone_margins(self, x: np.ndarray) -> np.ndarray:
        """Per-contact cone margins ``f_n - h(x_i)`` (k,), N, in the safety-scaled exact cones.

        Vectorised over contacts of the same model (see :mod:`gforce.cones`).
        """
        ev = self._cache.get("margins")
        if ev is None:
            ev = self._cache["margins"] = ConeStack(self.cones)
        return ev.margins(x)

    def objective_value(self, x: np.ndarray, tick: TickData,
                        margins: np.ndarray | None = None) -> float:
        """The objective at ``x`` (n,), minimisation convention, without regularisation.

        ``min_norm``: ``1/2 x^T W x`` (N^2); ``track``: ``1/2 (x - x_ref)^T W (x - x_ref)``;
        ``max_margin``: ``-min_i margin_i`` (N); ``min_max_normal``: ``max_i f_n,i`` (N).
        ``margins`` may pass precomputed :meth:`cone_margins`.
        """
        o = self.objective
        if o == "min_norm":
            return 0.5 * float(x @ (self.weights * x))
        if o == "track":
            e = x - tick.x_ref
            return 0.5 * float(e @ (self.weights * e))
        if o == "max_margin":
            return -float(np.min(self.cone_margins(x) if margins is None else margins))
        return float(np.max(x[self.normals]))

    def violations(self, x: np.ndarray, tick: TickData,
                   margins: np.ndarray | None = None) -> dict[str, float]:
        """Largest violation of every constraint at ``x`` (n,): 0 when satisfied.

        Keys: ``wrench`` (``||G x - w||_inf``, N / N m), ``range`` (``||N^T x||_inf``),
        ``cone`` (``max(delta - margin_i)``, N), ``normal`` (normal-force limits, N),
        ``torque`` (joint-torque limits, N m), ``budget`` (N).  ``margins`` may pass
        precomputed :meth:`cone_margins`.  A non-finite ``x`` violates everything (inf).
        """
        x = np.asarray(x, dtype=float)
        return self._checker().residuals(x, tick, margins)[1]

    def check_point(self, x: np.ndarray, tick: TickData) -> tuple[np.ndarray, dict[str, float],
                                                                  float]:
        """``(cone_margins, violations, worst)`` at ``x`` in one pass (the allocator's check).

        ``worst`` is the largest violation; ``inf`` if ``x`` is not a finite (n,) array.
        """
        return self._checker().residuals(x, tick, None)

    def _checker(self) -> _Checker:
        c = self._cache.get("checker")
        if c is None:
            c = self._cache["checker"] = _Checker(self)
        return c

    def describe(self) -> str:
        """A one-paragraph summary of the structure (for logs and ``repr``-style inspection)."""
        lay = self.layout()
        kinds = sorted({c.model.value for c in self.cones})
        cone = "exact cones" if self.edges is None else f"{self.edges}-edge pyramids"
        lim = [name for name in ("f_min", "f_max", "tau_min", "tau_max", "budget")
               if getattr(self, name) is not None]
        return (f"ForceProblem({self.objective}, k={self.k} [{', '.join(kinds)}], "
                f"{'planar' if self.planar else 'spatial'}, n={self.n}, m={self.m}, {cone}, "
                f"safety={self.safety}, margin={self.margin}, range rows={self.n_range}, "
                f"limits={lim or 'none'}; conic form: {lay.n_var} variables, "
                f"{lay.n_rows} rows, cones {lay.cones})")


class _Checker:
    """The per-tick check of a claimed solution, with everything structural precomputed."""

    def __init__(self, p: ForceProblem) -> None:
        self.n = p.n
        self.shape = (p.n,)
        self.margins = ConeStack(p.cones).tick_margins
        self.delta = p.margin
        normals = p.normals
        # evenly spaced normal components (all contacts of one dimension): a strided view
        step = int(normals[1] - normals[0]) if len(normals) > 1 else 1
        if len(normals) and step > 0 and np.array_equal(
                normals, normals[0] + step * np.arange(len(normals))):
            self.normals = slice(int(normals[0]), int(normals[-1]) + 1, step)
        else:
            self.normals = normals
        self.k = p.k
        self.f_min, self.f_max, self.budget = p.f_min, p.f_max, p.budget
        self.normal_limits = p.f_min is not None or p.f_max is not None or p.budget is not None
        self.tau_min, self.tau_max = p.tau_min, p.tau_max
        self.torque_limits = p.has_torque_limits
        self.keys = ("wrench", "range", "cone", "normal", "torque", "budget")

    def residuals(self, x: Any, tick: TickData, margins: np.ndarray | None
                  ) -> tuple[np.ndarray, dict[str, float], float]:
        if not (type(x) is np.ndarray and x.shape == self.shape and x.dtype is _F64):
            return self._reject()
        if margins is None:
            margins = self.margins(x)
        # small arrays: Python's max over a list beats numpy's reduction machinery
        r = (tick.G @ x - tick.w).tolist()
        ml = margins.tolist()
        # every component of x enters some cone margin, so the margins (and G x) are
        # finite exactly when x is (a sum overflowing gets the exact test)
        if not math.isfinite(sum(ml) + sum(r)) and not np.isfinite(x).all():
            return self._reject()
        wr = max(max(r), -min(r))
        cone = self.delta - min(ml)
        if cone < 0.0:
            cone = 0.0
        rng = 0.0 if tick.N is None else _absmax(tick.N.T @ x)
        normal = torque = budget = 0.0
        if self.normal_limits:
            fn = x[self.normals]
            if self.f_min is not None:
                normal = max(normal, max((self.f_min - fn).tolist()))
            if self.f_max is not None:
                normal = max(normal, max((fn - self.f_max).tolist()))
            if self.budget is not None:
                budget = max(0.0, sum(fn.tolist()) - self.budget)
        if self.torque_limits:
            tau = tick.J_h.T @ x + tick.tau0
            if self.tau_min is not None:
                torque = max(torque, max((self.tau_min - tau).tolist(), default=0.0))
            if self.tau_max is not None:
                torque = max(torque, max((tau - self.tau_max).tolist(), default=0.0))
        worst = max(wr, rng, cone, normal, torque, budget)
        if not math.isfinite(worst):   # an overflow (x finite but absurd): no pass
            worst = math.inf
        return margins, {"wrench": wr, "range": rng, "cone": cone, "normal": normal,
                         "torque": torque, "budget": budget}, worst

    def _reject(self) -> tuple[np.ndarray, dict[str, float], float]:
        """The result for an ``x`` that is not a finite (n,) float array: everything violated."""
        inf = math.inf
        return np.full(self.k, -inf), dict.fromkeys(self.keys, inf), inf
