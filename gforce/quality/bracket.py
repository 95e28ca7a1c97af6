"""The certified ``mu_w`` bracket (Definition 4.2, eq. 4.11 with the real cones ``K``).

:func:`mu_w` gives the closed form (eq. 4.13) or a certified bracket ``lower <= mu_w <=
upper``: upper bounds from the support function of ``W``, lower bounds from the
force-closure ball, an SDP (polyhedral cones) and the inradius of an inner polytope.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _conic
from .._validate import as_int
from ..cones import ConeStack, ContactModel
from ..errors import GforceError, SolverError, ValidationError
from ..grasp import Grasp
from .closed_forms import ClosedFormMeasure, _mu_w_closed, _sigma_max_jh
from .ellipsoids import TaskEllipsoid, _check_grasp, _check_space
from .hull import _close, _facet_equations, _safe_hull
from .reachable import _CONIC_TOL, _OK, _clarabel, _closure, _ReachableSet

__all__ = ["MuWBracket", "mu_w"]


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
    st = _conic.settings(_CONIC_TOL)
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
            eq = _facet_equations(hull)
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
    with_cones:
        Whether ``forces`` were confined to the friction cones (False: the cone-free
        bracket, ``certified=True`` without cones).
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
    with_cones: bool = True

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
        # the cone-free bracket (free forces, the closed form's set): no cone to meet
        margins = (ConeStack(grasp.cones).margins(self.forces) if self.with_cones
                   else np.zeros(1))
        out = {"equality": float(np.linalg.norm(grasp.G @ self.forces - self.wrench)),
               "norm_excess": float(np.linalg.norm(self.forces)) - 1.0,
               "min_margin": float(np.min(margins)),
               "gap": 0.0 if self.upper == 0 else (self.upper - self.lower) / self.upper}
        y = self.certificate
        ok = out["equality"] <= tol and out["norm_excess"] <= tol and out["min_margin"] >= -tol
        ok = ok and out["gap"] <= self.rtol * (1 + 1e-9) and 0 <= self.lower <= self.upper
        if self.force_closure:
            # |A y| = sigma |(A / sigma) y|: no underflow for tasks of magnitude 1e-200
            bound = (y @ self.wrench - y @ task.centre) / (
                np.linalg.norm(task.unit.A @ y) * task.scale)
            out["upper_residual"] = abs(bound / self.sigma_max_jh - self.upper)
            ok = ok and out["upper_residual"] <= tol * max(1.0, self.upper)
        if not ok:
            raise GforceError(f"mu_w bracket failed its check: {out}")
        return out


def _flag(value: Any, argument: str) -> bool:
    """A bool argument (NumPy's included), else :class:`ValidationError` naming it."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValidationError(argument, f"expected True or False, got {value!r}", value=value)
    return bool(value)


def _renamed(function: str, old: str, new: str) -> None:
    """Warn that ``function``'s keyword ``old`` is deprecated in favour of ``new``."""
    warnings.warn(f"{function}({old}=...) is deprecated; use {new}", DeprecationWarning,
                  stacklevel=3)


def _rtol(rtol: float) -> float:
    if isinstance(rtol, (bool, np.bool_)) or not (
            isinstance(rtol, (int, float, np.floating)) and math.isfinite(rtol)
            and 0 < rtol < 1):
        raise ValidationError("rtol", f"relative tolerance must lie in (0, 1), got {rtol!r}",
                              value=rtol)
    return float(rtol)


def mu_w(grasp: Grasp, wrench_task: TaskEllipsoid, with_cones: bool = False,
         rtol: float = 1e-2, *, certified: bool | None = None, max_evals: int = 20000,
         max_time: float | None = None, cones: bool | str | None = None
         ) -> ClosedFormMeasure | MuWBracket:
    """Structured wrench-space quality ``mu_w`` (Definition 4.2, eq. 4.11).

    ``mu_w = sup {alpha : G(O^n ∩ K) ⊃ A_alpha} / sigma_max(J_h)``.

    With ``with_cones=False`` (default): Prop. 4.1's closed form (eq. 4.13, ``K = R^n``),
    ``sigma_max^{-1/2}(A^T (G G^T)^{-1} A) / sigma_max(J_h)``, as a
    :class:`ClosedFormMeasure` (a centred task exactly as printed; a task with a centre
    by the trust-region formula of :func:`max_norm_on_ellipsoid`).

    With ``with_cones=True``: the definition itself with the real force cone ``K`` (unisense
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

    Both bounds are then divided by ``sigma_max(J_h)``.  The bracket is computed for the
    task at order one (:attr:`TaskEllipsoid.unit`, ``A / sigma`` with ``sigma`` a power of
    two) and divided by ``sigma`` too, exactly: a task of magnitude 1e-200 or 1e200 gives
    the same, correctly scaled bracket.  Nothing relies on the SOCP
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
    with_cones:
        ``True``: the real cones ``K`` (the certified bracket); ``False``: ``K = R^n``.
    rtol:
        Relative width of the bracket, in (0, 1).
    certified:
        The certified bracket (:class:`MuWBracket`) rather than the closed form
        (:class:`ClosedFormMeasure`); by default ``with_cones``.  ``with_cones=False,
        certified=True`` brackets eq. 4.13 itself (a cross-check of the closed form);
        there is no closed form with the cones.
        Relative width of the bracket, in (0, 1).
    max_evals:
        Budget of support evaluations, an integer >= 1; exceeding it raises
        :class:`SolverError` (with the certified bracket ``(lower, upper)`` reached in
        ``status``).
    max_time:
        Wall-clock budget in seconds (None: unlimited), checked once per refinement step;
        exceeding it raises :class:`SolverError` with the certified bracket in ``status``,
        like ``max_evals``.
    cones:
        Deprecated (a ``DeprecationWarning``): ``True``/``False`` is ``with_cones``,
        ``"free"`` is ``with_cones=False, certified=True``.

    >>> E = np.eye(3)
    >>> faces = np.vstack([E, -E])
    >>> P = np.vstack([faces, faces + 0.3 * np.roll(faces, 1, axis=1),
    ...                faces - 0.3 * np.roll(faces, 1, axis=1)])
    >>> cube = Grasp.from_contacts(P, np.vstack([faces] * 3), "frictionless")
    >>> b = mu_w(cube, TaskEllipsoid(np.eye(6)), with_cones=True, rtol=1e-2)
    >>> round(b.upper, 9), bool(b.upper - b.lower <= 1e-6 * b.upper), b.n_solves < 100
    (0.424264069, True, True)
    """
    grasp = _check_grasp(grasp)
    task = _check_space(wrench_task, "wrench", "wrench_task", grasp.d)
    if cones is not None:
        _renamed("mu_w", "cones", "with_cones=True/False, or certified=True for 'free'")
        if cones not in (True, False, "free"):
            raise ValidationError("cones", f"expected True, False or 'free', got {cones!r}",
                                  value=cones)
        with_cones, certified = (False, True) if cones == "free" else (bool(cones), certified)
    with_cones = _flag(with_cones, "with_cones")
    certified = with_cones if certified is None else _flag(certified, "certified")
    if with_cones and not certified:
        raise ValidationError("certified", "mu_w with the friction cones has no closed form: "
                              "it is always the certified bracket (leave certified out)",
                              value=certified)
    rtol = _rtol(rtol)
    max_evals = as_int(max_evals, "max_evals", lo=1)
    if not certified:
        return _mu_w_closed(grasp, task)
    if max_time is not None and (isinstance(max_time, (bool, np.bool_)) or not (
            isinstance(max_time, (int, float, np.floating, np.integer))
            and max_time > 0 and not math.isnan(max_time))):
        raise ValidationError("max_time", f"time budget must be > 0 s or None, got "
                              f"{max_time!r}", value=max_time)
    smax = _sigma_max_jh(grasp)
    W = _ReachableSet(grasp, "l2", free=not with_cones)
    u = task.unit                       # at order one: mu_w(A) = mu_w(A / sigma) / sigma
    div = smax * task.scale
    br = _bracket(W, u.A, u.centre, rtol, max_evals, "mu_w",
                  None if max_time is None else float(max_time))
    return MuWBracket(br.lower / div, br.upper / div, br.direction, br.forces, br.n_evals,
                      br.elapsed, wrench=grasp.G @ br.forces, force_closure=br.closure,
                      certificate=br.certificate, certificate_gap=br.gap, sigma_max_jh=smax,
                      rtol=rtol, n_facets=br.n_facets, with_cones=with_cones)
