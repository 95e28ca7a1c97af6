"""The certified ``mu_w`` bracket (Definition 4.2, eq. 4.11 with the real cones ``K``).

:func:`mu_w` gives the closed form (eq. 4.13) or a certified bracket ``lower <= mu_w <=
upper``: upper bounds from the support function of ``W``, lower bounds from the
force-closure ball, a checked SDP certificate (:mod:`.sdp_bound`; over the cells of a
symmetric grasp's orbit, :mod:`.symmetry`) and the inradius of an inner polytope.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validate import as_int
from ..cones import ConeStack
from ..errors import GforceError, SolverError, ValidationError
from ..grasp import Grasp
from .cells import distinct_directions, voronoi_bound
from .closed_forms import ClosedFormMeasure, _mu_w_closed, _sigma_max_jh
from .ellipsoids import TaskEllipsoid, _check_grasp, _check_space
from .hull import _close, _facet_equations, _safe_hull
from .reachable import _closure, _ReachableSet
from .sdp_bound import LorentzSDP
from .symmetry import cell_bound, symmetries

#: the cell stage (:func:`_cell_stage`): descent starts, descent steps, the angle (rad)
#: between distinct minimisers, and the budget of SDP solves
_CELL_STARTS = 64
_CELL_DESCENT = 60
_CELL_SEPARATION = 0.14
_CELL_SOLVES = 32
_CELL_MIN = 4
_CELL_KEEP = 4.0
#: facets of the inner polytope beyond which the cell stage takes over (each refinement
#: step costs time linear in them; easy grasps close the gap with 2000-4000)
_HULL_FACETS = 4000

__all__ = ["MuWBracket", "mu_w"]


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
             what: str, max_time: float | None = None, cells: bool = True) -> _Bracket:
    """Certified ``alpha* = min_{|z|=1} f(z)``, ``f(z) = h_W(A^{-1} z) - c . A^{-1} z``.

    ``f`` is the support function of ``W' = A^{-1}(W - c)``; ``alpha*`` is the radius of the
    largest ball about 0 in ``W'``.  Upper bounds: ``f`` at sampled directions, improved by
    a descent on the sphere.  Lower bounds: the force-closure ball, the checked SDP
    certificate of :func:`_sdp_stage` (centred tasks), and the inradius of the hull of
    support points, refined along the normals of its deficient facets.  See :func:`mu_w`
    for the argument.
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
    low_sdp, ns_sdp = 0.0, 0
    cell_job = None
    if W.norm == "l2" and not W.free and not np.any(c):
        # a checked SDP certificate (centred tasks); on a symmetric grasp over one cell of
        # the orbit of the best direction, moved to the other cells and checked there
        low_sdp, ns_sdp, Qd, cell_job = _sdp_stage(W, A, A_inv, Z0, f0, evaluate, best,
                                                   rtol, max(8, max_evals - n_evals))
        if not cells:
            cell_job = None
        ns += ns_sdp
        pts.append(Qd)
    low = max(low_ball, low_sdp)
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
            if cell_job is not None and n_facets > _HULL_FACETS:
                # the polytope is slow here (many near-equal minima): certify the cells
                lo, ns_c, _ = cell_job()
                cell_job, ns, low_sdp = None, ns + ns_c, max(low_sdp, lo)
                continue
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


def _sdp_stage(W: _ReachableSet, A: np.ndarray, A_inv: np.ndarray, Z0: np.ndarray,
               f0: np.ndarray, evaluate: Any, best: dict, rtol: float, budget: int
               ) -> tuple[float, int, np.ndarray, Any]:
    """The checked SDP lower bound on ``alpha*`` (centred task, L2) and the descent that
    closes the gap from above: ``(bound, SDP solves, pulled-in support points)``.

    Without a symmetry: one SDP over all directions (:meth:`LorentzSDP.solve`), exact on
    grasps with a single minimising direction up to sign (``alpha*`` within ~1e-4 on
    random four-finger grasps), then a descent from its hint; the fourth value returned
    is then the deferred cell stage (:func:`_cell_stage`, a callable) for the caller to
    run if the inner polytope grows too slowly, else None.  With symmetries
    (:func:`symmetries`, Lorentz cones only: the polyhedral relaxation is already exact on
    the symmetric polyhedral grasps tried): a descent first, then one SDP over the
    Voronoi cell of the best direction's orbit, moved to the other cells and checked there
    (:func:`cell_bound`).  ``Z0`` (s, d) / ``f0`` (s,) are the directions evaluated so
    far, ``budget`` the support evaluations left.
    """
    sdp = LorentzSDP(W, A_inv)
    d = W.d
    cell_job = None
    extra = [np.zeros((0, d))]
    syms = symmetries(W, A, sdp) if sdp.has_soc else []
    iters = max(4, min(40, budget // 4))
    if syms:
        rng = np.random.default_rng(1)
        R = rng.normal(size=(4 * d, d))
        R /= np.linalg.norm(R, axis=1, keepdims=True)
        fr, _, _ = evaluate(R)
        Zs, Fs = np.vstack([Z0, R]), np.concatenate([f0, fr])
        starts = np.argsort(Fs)[:16]
        # near a minimiser is enough here (to ~1e-2): the cell's hint then refines it
        extra.append(_descend(evaluate, Zs[starts].copy(), Fs[starts].copy(), min(iters, 10)))
        low, hint, n_sdp = 0.0, None, 0
        for attempt in range(2):
            # the cell of the best direction holds one minimiser; re-centred once, with
            # the full Hermitian pairs, if the bound falls short
            sdp.hermitian = attempt > 0
            centre = best["z"].copy()
            cdir = centre + 0.03 * rng.normal(size=d)
            lo, hint, ns = cell_bound(sdp, syms, cdir / np.linalg.norm(cdir))
            low, n_sdp = max(low, lo), n_sdp + ns
            if hint is None:
                break
            evaluate(np.array([hint, -hint]))     # the relaxation's minimiser: a sharp upper
            if best["f"] - low <= rtol * best["f"]:
                break
            Z = np.array([best["z"], hint, -hint])
            F, _, _ = evaluate(Z)
            starts = np.argsort(F)[:2]
            extra.append(_descend(evaluate, Z[starts].copy(), F[starts].copy(), iters))
    else:
        cert = sdp.solve()
        low, hint, n_sdp = sdp.bound(cert), None if cert is None else cert.hint, 1
        if hint is not None:                  # the relaxation's minimiser: a sharp upper
            evaluate(np.array([hint, -hint]))
        if sdp.has_soc:
            # several near-equal minima mixed by the relaxation: one cell each, run by
            # the caller if the inner polytope does not close the gap quickly
            def cell_job(hint: np.ndarray | None = hint) -> tuple[float, int, np.ndarray]:
                return _cell_stage(sdp, evaluate, best, rtol, Z0, f0, hint)
    if best["f"] - low > rtol * best["f"]:
        Z = np.array([best["z"]] if hint is None else [best["z"], hint, -hint])
        F, _, _ = evaluate(Z)
        starts = np.argsort(F)[:2]
        extra.append(_descend(evaluate, Z[starts].copy(), F[starts].copy(), iters))
    return low, n_sdp, np.vstack(extra), cell_job


def _cell_stage(sdp: LorentzSDP, evaluate: Any, best: dict, rtol: float, Z0: np.ndarray,
                f0: np.ndarray, hint: np.ndarray | None) -> tuple[float, int, np.ndarray]:
    """The checked bound over the Voronoi cells of the local minimisers of ``f``
    (:func:`voronoi_bound`): ``(bound, SDP solves, pulled-in support points)``.

    The minimisers come from a descent (:func:`_descend`) started at the lowest of
    ``Z0`` (s, d) / ``f0`` (s,), the relaxation's ``hint`` and ``32 d`` random
    directions; they only shape the cells, the bound holds whatever they are.
    """
    d = Z0.shape[1]
    rng = np.random.default_rng(2)
    R = rng.normal(size=(32 * d, d))
    R /= np.linalg.norm(R, axis=1, keepdims=True)
    if hint is not None:
        R = np.vstack([R, hint, -hint])
    fr, _, _ = evaluate(R)
    Zs, Fs = np.vstack([Z0, R]), np.concatenate([f0, fr])
    starts = np.argsort(Fs)[:_CELL_STARTS]
    Z, F = Zs[starts].copy(), Fs[starts].copy()
    Q = _descend(evaluate, Z, F, _CELL_DESCENT)
    # only the low minima shape cells: the others fall into their neighbours' cells,
    # whose relaxation has room to spare there
    low_f = F <= (1.0 + _CELL_KEEP * rtol) * float(F.min())
    if np.count_nonzero(low_f) < _CELL_MIN:
        low_f[np.argsort(F)[:_CELL_MIN]] = True
    centres = distinct_directions(Z[low_f] / np.linalg.norm(Z[low_f], axis=1, keepdims=True),
                                  F[low_f], _CELL_SEPARATION)
    if centres.shape[0] < 2:
        # one minimiser: its cell is every direction, where the relaxation already fell
        # short; splits through the minimiser were measured to rarely close that gap
        return 0.0, 0, Q

    def probe(h: np.ndarray) -> float:
        evaluate(np.array([h, -h]))
        return float(best["f"])

    low, ns = voronoi_bound(sdp, centres, probe, rtol, _CELL_SOLVES)
    return low, ns, Q


def _descend(evaluate: Any, Z: np.ndarray, F: np.ndarray, iters: int) -> np.ndarray:
    """Armijo descent of ``f`` on the unit sphere from the rows of Z (s, d) (values F).

    ``f`` is the support function of ``W'``, so its gradient at ``z`` is the support
    point ``q(z)`` and its Riemannian gradient ``q - f z``; geodesic steps
    ``z cos t + u sin t`` along ``u = -grad/|grad|``, the angle doubled on success and
    quartered on failure; a start stops once the decrease its step predicts,
    ``t |grad| / 4``, is below ``1e-7 f`` (far below any ``rtol``).  Only upper bounds come
    out of it (every value ``f(z)``); the final support points (pulled in, (s, d)) are
    returned for the inner hull.  Z and F are updated in place.
    """
    if Z.shape[0] == 0 or iters <= 0:
        return np.zeros((0, Z.shape[1]))
    f, Q, _ = evaluate(Z)
    theta = np.full(Z.shape[0], 0.1)
    active = np.ones(Z.shape[0], bool)
    for _ in range(iters):
        g = Q - f[:, None] * Z
        gn = np.linalg.norm(g, axis=1)
        active &= (theta * gn > 4e-7 * np.abs(f)) & (gn > 1e-12 * np.linalg.norm(Q, axis=1))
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
    F[:] = f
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
        Subproblems solved: the force-closure SOCP, the lower-bound SDPs (centred task)
        and the closed-form support evaluations.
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
    * *Lower bound by an SDP certificate* (a centred task, any cones; :mod:`.sdp_bound`):
      ``f(z)^2 = dist^2(M^T z, K°) = min {|M^T z + A_K^T s|^2 : s in C}`` (Moreau;
      ``M = A^{-1} G``, ``K = {x : A_K x in C}`` with ``C`` a product of Lorentz cones
      and half-lines, ``K* = A_K^T C``), so ``alpha*^2 >= lam`` whenever the quadratic
      form ``|M^T z + A_K^T s|^2 - lam |z|^2`` is nonnegative on ``R^d x C``; it is
      certified by a PSD matrix plus products of the cone constraints that are
      nonnegative by construction (``t J(s_j)``, Lorentz vectors, and for two Lorentz
      blocks ``tr(Lambda (S(s_i) x S(s_j)))`` with ``Lambda ⪰ 0``, ``S(s)`` the PSD 2 x 2
      matrix of a Lorentz vector).  The solver's ``lam`` is re-checked in floating point
      (multipliers clipped into their cones, the smallest eigenvalue of the remainder must
      exceed ``1e-12 nt`` times its scale), so the bound does not rest on the solver's
      accuracy.
    * *The same on the cells of a symmetric grasp* (:mod:`.symmetry`): when rotations or
      reflections of the object map the contacts onto each other and preserve the task,
      the directions are split into the Voronoi cells of the orbit of a direction near a
      minimiser -- cells that cover all directions whatever the floating-point orbit --
      and each cell gets its own certificate (region functionals ``(c_k - c_j) . z >= 0``
      enter as more products).  One SDP certifies the first cell; the symmetry carries
      its certificate to the others, where it is checked against the cell's own data (a
      cell whose carried certificate fails is solved on its own), so the bound never
      depends on the symmetry being exact.  Over all directions at once the relaxation
      mixes the orbit of minimisers and falls 2-8 % short on such grasps; on one cell it
      is as tight as on a grasp without symmetry (within ~0.5 %).
    * *Refinement* (an expanding-polytope iteration): the support point in the direction
      of the nearest facet's normal ``z`` is added; ``f(z)`` tightens the upper bound, the
      new point pushes that facet out.  It stops when ``upper - lower <= rtol * upper``.
      Only the part of ``W'`` near the inscribed ball gets refined.  It is the fallback
      for tasks with a centre, the L1 / L-inf sets of :func:`epsilon` and grasps where
      the SDP falls short; with a centred task a descent of ``f`` on the unit sphere
      (its gradient is the support point) from the best directions and the
      relaxation's own minimiser closes the gap from above, usually with no hull at
      all.
    * *The cells of an asymmetric grasp* (:mod:`.cells`): when several local minima of
      ``f`` lie within a few per cent of each other (four fingers around a ball, nearly
      but not exactly symmetric) the relaxation over all directions mixes them and the
      inner polytope needs 10^4-10^5 facets in six dimensions.  Once the polytope has
      more than 4000 facets, the directions are split into the Voronoi cells of the
      local minimisers a multi-start descent finds (each cell as a polyhedral cone
      ``(c_k - c_j) . z >= 0`` over its nearest centres -- a superset of the cell, so
      the cells cover every direction), each certified by its own checked SDP; a cell
      that falls short is split by its relaxation's hint.  The smallest cell bound is a
      lower bound whatever the centres are.  Four soft fingers on a ball from a URDF
      hand: 17 SDPs and ~1 s instead of ~48000 facets and ~60 s at ``rtol = 1e-2``.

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
    comes first; with second-order cones the polytope alone needed 10^3-10^4 support
    evaluations and 5-40 s for three fingers at 120 deg (or four soft fingers at 90 deg)
    on a sphere's equator, the cell certificates one SDP and ~0.1 s.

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
