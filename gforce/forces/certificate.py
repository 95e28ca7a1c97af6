"""Certificates that a wrench cannot be resisted, checked before they are returned.

Let ``X`` be the admissible forces: ``x`` in the (safety-scaled) cones with
margin ``delta``, in ``R(J_h)``, within the normal-force, torque and budget
limits -- everything except ``G x = w``.  ``w`` can be produced iff
``w in G X``.  A **certificate** is a unit direction ``y`` (d,) with

    y . w  >  sigma(y) = sup { y . G x : x in X },

a hyperplane separating ``w`` from the convex set ``G X``.

Where ``y`` comes from.  Clarabel's infeasibility certificate for
``A z + s = b, s in C`` is ``zeta`` with ``A^T zeta = 0``, ``b^T zeta < 0``,
``zeta in C*``.  Split ``zeta = (u, zeta_o)`` into the ``G x = w`` rows and
the rest.  For any admissible ``x`` (with its slack ``s_o in C_o``):
``-u . G x = zeta_o . (b_o - s_o) <= zeta_o . b_o < -u . w``, so
``y = -u / |u|`` separates with ``sigma(y) <= zeta_o . b_o / |u|`` -- the
range rows enter with ``b = 0`` and the auxiliary variables' columns of
``A^T zeta = 0`` keep ``t``/``s`` out of it.

How it is checked.  ``sigma(y)`` is computed **independently** of that dual:
by a second conic program, ``max (G^T y) . x`` over ``X`` (built once per
problem, only numbers updated), taking the larger of its primal and dual
objective values (so ``sigma`` is not under-estimated).  The certificate is
returned only if ``y . w - sigma(y) > 1e-8 (1 + ||w||)``.  If the dual's ``y``
fails (or the backend gives none, as active-set QP solvers do), the
**projection certificate** is tried: ``x* = argmin ||G x - w||`` over ``X``
and ``y = (w - G x*) / ||w - G x*||`` (the projection theorem makes
``sigma(y) = y . G x*``, and ``y . w - sigma(y)`` the distance from ``w`` to
``G X``), checked the same way.  If neither verifies -- ``w`` lies within the
solvers' tolerance of ``G X`` -- a :class:`~gforce.errors.SolverError` is
raised instead: an unverified claim is never returned.

>>> import numpy as np
>>> from gforce.grasp import Grasp
>>> from gforce.forces import ForceProblem, ForceAllocator
>>> from gforce.errors import InfeasibleWrench
>>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.5)
>>> alloc = ForceAllocator(ForceProblem.from_grasp(g, "min_norm", f_max=2.0))
>>> try:
...     alloc.solve(g.G, [0, 0, -5.0, 0, 0, 0])          # needs 10 N of normal force
... except InfeasibleWrench as e:
...     y = e.certificate
...     print(round(float(y @ e.wrench), 3) > e.support, round(e.support, 3))
True 2.0
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sp

from .. import _conic
from ..conic_forms import conic_form, pyramid_form
from ..errors import GforceError, InfeasibleWrench, SolverError
from ..subspaces import null_basis, numerical_rank, range_basis

__all__ = ["support", "projection_direction", "verify", "find_certificate",
           "infeasible_wrench"]


def support(problem: Any, tick: Any, y: np.ndarray, edges: int | None
            ) -> tuple[float, np.ndarray]:
    """``sigma(y) = sup { y . G x : x in X }`` and per-contact dual weights (k,).

    ``X`` uses the problem's cones (``edges`` None) or ``edges``-edge pyramids.
    Returns ``+inf`` if the supremum is unbounded (or cannot be bounded).
    """
    lay = problem.layout(edges, wrench=False, objective="feasibility")
    _, A_data, b = lay.fill(tick)
    c = np.zeros(lay.n_var)
    c[:lay.n_x] = tick.G.T @ y
    key = ("support_solver", edges)
    sup = problem._cache.get(key)
    if sup is None:                          # built once per problem, then only updated
        sup = problem._cache[key] = _conic.Support(lay.A, b, lay.cones, lay.P)
    val, z = sup(c, A_data, b)
    weights = np.zeros(problem.k)
    if z is not None:
        sel = lay.row_contact >= 0
        np.add.at(weights, lay.row_contact[sel], z[sel] ** 2)
        weights = np.sqrt(weights)
    return val, weights


def projection_direction(problem: Any, tick: Any, edges: int | None) -> np.ndarray | None:
    """``(w - G x*) / ||w - G x*||`` for ``x* = argmin ||G x - w||`` over ``X``, or None.

    None when ``X`` is empty or the distance is zero to solver precision.
    """

    lay = problem.layout(edges, wrench=False, objective="feasibility")
    _, A_data, b = lay.fill(tick)
    AX = lay.A.copy()
    AX.data[:] = A_data
    d, n = problem.d, problem.n
    A = sp.bmat([[sp.csc_matrix(tick.G), sp.identity(d)], [AX, None]], format="csc")
    # ``eps/2 |x|^2`` (eps = 1e-9, in the allocator's scaled units) makes ``x*`` unique:
    # without it the minimisers run off along the squeezes and the solver may not converge
    P = sp.block_diag([1e-9 * sp.identity(n), sp.identity(d)], format="csc")
    cones = (("zero", d),) + tuple(lay.cones)
    sol = _conic.solve(P, np.zeros(n + d), A, np.concatenate([tick.w, b]), cones)
    if not _conic.solved(sol):
        return None
    x = np.asarray(sol.x)[:n]
    r = tick.w - tick.G @ x
    nr = float(np.linalg.norm(r))
    if not nr > 1e-12 * (1.0 + float(np.linalg.norm(tick.w))):
        return None
    return r / nr


def farkas_dual(problem: Any, tick: Any, edges: int | None) -> np.ndarray | None:
    """The wrench part ``u`` (d,) of Clarabel's Farkas certificate of the feasibility problem
    ``G x = w, x in X`` (exact cones or ``edges``-edge pyramids), or None if Clarabel does
    not find it infeasible.

    An interior-point method's certificate comes from the centre of the set of
    certificates, not its boundary, so it survives the check where a backend's own
    dual (an active-set solver's, or none) or the projection certificate -- which
    lies on the boundary of the polar cone -- may not.
    """
    lay = problem.layout(edges, objective="feasibility")
    _, A_data, b = lay.fill(tick)
    A = lay.A.copy()
    A.data[:] = A_data
    sol = _conic.solve(lay.P, np.zeros(lay.n_var), A, b, lay.cones)
    if not _conic.primal_infeasible(sol):
        return None
    u = np.asarray(sol.z)[lay.wrench_rows]
    nu = float(np.linalg.norm(u))
    return u if nu > 0 and np.isfinite(nu) else None


def verify(problem: Any, tick: Any, y: np.ndarray, edges: int | None
           ) -> tuple[bool, float, np.ndarray]:
    """Check a candidate certificate: ``(ok, sigma(y), contact weights)``.

    ``ok`` iff ``y`` is a finite unit vector and ``y . w - sigma(y) > 1e-8 |w|``
    (``|w|`` the Euclidean norm; the allocator calls it in scaled units, where
    ``|w|`` is of order one).
    """
    if y is None or not np.all(np.isfinite(y)) or abs(float(np.linalg.norm(y)) - 1) > 1e-9:
        return False, float("inf"), np.zeros(problem.k)
    sig, weights = support(problem, tick, y, edges)
    gap = float(y @ tick.w) - sig
    return bool(gap > _GAP * float(np.linalg.norm(tick.w))), sig, weights


#: Relative gap ``y . w - sigma(y)`` (of ``|w|``) a certificate must show.
_GAP = 1e-8
#: Relative rank tolerance of ``G`` (restricted to ``R(J_h)``) for the range certificate.
_RANGE_RTOL = 1e-9


class _Subspaces:
    """The linear algebra the candidates are polished with, computed once per infeasible tick.

    ``Ur`` / ``Up``: orthonormal bases of ``R(G B)`` and its complement, ``B`` a basis of
    the forces allowed by the range constraint (``N^T x = 0``; all of ``R^n`` without one);
    ``lineality``: an orthonormal basis of the largest subspace of wrenches that the
    admissible set's recession cone produces in both directions (squeezes: every
    certificate is orthogonal to it).
    """

    def __init__(self, problem: Any, tick: Any, edges: int | None) -> None:
        self.problem, self.tick, self.edges = problem, tick, edges
        G = tick.G
        n = problem.n
        self.B = np.eye(n) if tick.N is None else null_basis(tick.N.T, 1e-10)
        GB = G @ self.B
        if GB.size:
            U, sv, _ = np.linalg.svd(GB, full_matrices=True)
            r = numerical_rank(sv, _RANGE_RTOL, GB.shape)
        else:
            U, r = np.eye(problem.d), 0
        self.Ur, self.Up = U[:, :r], U[:, r:]
        self._lin: np.ndarray | None = None

    @property
    def lineality(self) -> np.ndarray:
        if self._lin is None:
            self._lin = _lineality(self.problem, self.tick, self.edges, self.B)
        return self._lin

    def range_candidate(self) -> np.ndarray | None:
        """``y`` in ``N((G B)^T)`` along ``w``'s component outside ``R(G B)``, or None."""
        w = self.tick.w
        if self.Up.shape[1] == 0:
            return None
        wp = self.Up.T @ w
        nw = float(np.linalg.norm(wp))
        if not nw > 1e3 * _GAP * float(np.linalg.norm(w)):
            return None
        return self.Up @ (wp / nw)

    def polish(self, y: np.ndarray) -> np.ndarray | None:
        """``y`` without its parts that cannot separate: along ``N((G B)^T)`` when ``w`` has
        no component there, and along the lineality space; renormalised (None if nothing
        is left)."""
        w = self.tick.w
        if self.Up.shape[1] and np.linalg.norm(self.Up.T @ w) <= 1e3 * _GAP * np.linalg.norm(w):
            y = self.Ur @ (self.Ur.T @ y)
        Lb = self.lineality
        if Lb.shape[1]:
            y = y - Lb @ (Lb.T @ y)
        ny = float(np.linalg.norm(y))
        if not ny > 1e-6:
            return None
        return y / ny


def _lineality(problem: Any, tick: Any, edges: int | None, B: np.ndarray) -> np.ndarray:
    """Orthonormal basis (d, l) of the lineality space of ``G R``, ``R`` the recession
    cone of the admissible set (no forces with normal-force upper limits or a budget).

    On generic geometry it is ``G V``: ``V`` the forces supported on the contacts
    that carry an *interior* internal force (``G x = 0``, ``x`` in the range
    constraint and with ``J_h^T x = 0`` under torque limits, every such contact
    strictly inside its cone -- found by one SOCP maximising the cone margins),
    restricted by the same linear constraints.  ``(d, 0)`` when there is none.
    """
    p = problem
    d, n, k = p.d, p.n, p.k
    if p.f_max is not None or p.budget is not None or k == 0:
        return np.zeros((d, 0))
    form = conic_form(p.cones) if edges is None else pyramid_form(p.cones, edges)
    prog = _conic.Program(n + k)
    lin = [tick.G]
    if tick.N is not None:
        lin.append(tick.N.T)
    if p.has_torque_limits:
        lin.append(tick.J_h.T)
    E = np.vstack(lin)
    prog.add("zero", np.hstack([E, np.zeros((E.shape[0], k))]), 0.0)
    T = np.zeros((k, n + k))
    T[:, n:] = np.eye(k)
    prog.add("nonneg", T, 1.0)                   # t_i <= 1
    prog.add("nonneg", -T, 0.0)                  # t_i >= 0
    Fn = np.zeros((k, n + k))
    Fn[np.arange(k), form.normals] = 1.0
    prog.add("nonneg", Fn, 2.0)                  # f_n,i <= 2
    r0 = 0
    for kind, size in form.blocks:
        rows = form.A[r0:r0 + size]
        i = int(form.row_contact[r0])
        M = np.zeros((size, n + k))
        M[:, :n] = rows
        M[:, n + i] = -rows[:, form.normals[i]]
        prog.add(kind, -M, 0.0)                  # A_i (x_i - t_i e_n) in C_i
        r0 += size
    q = np.zeros(n + k)
    q[n:] = -1.0
    try:
        v, _ = prog.solve(q, "the internal-force subproblem of a certificate")
    except GforceError:
        return np.zeros((d, 0))
    t = v[n:]
    S = [i for i in range(k) if t[i] > 1e-6]
    if not S:
        return np.zeros((d, 0))
    cols = np.concatenate([np.arange(form.offsets[i], form.offsets[i + 1]) for i in S])
    mask = np.zeros(n, dtype=bool)
    mask[cols] = True
    # forces on S obeying the linear constraints other than G x = 0
    C = [np.eye(n)[~mask]]
    if tick.N is not None:
        C.append(tick.N.T)
    if p.has_torque_limits:
        C.append(tick.J_h.T)
    V = null_basis(np.vstack(C), 1e-10)
    GV = tick.G @ V
    if GV.size == 0:
        return np.zeros((d, 0))
    return range_basis(GV, 1e-10)


def find_certificate(problem: Any, tick: Any, raw: Any, edges: int | None
                     ) -> tuple[np.ndarray, float, np.ndarray, str] | None:
    """A verified certificate ``(y, sigma(y), contact weights, source)`` for a tick a
    backend reported infeasible, or None if none verifies.

    Candidates, in order: the **range** certificate (``w``'s component outside
    ``R(G)`` -- restricted to the range constraint -- normalised: ``G^T y = 0`` to
    rounding, so ``sigma(y) = 0``); the backend's **dual**; the **projection**
    certificate.  The last two are *polished* before the check: their parts along
    ``N(G^T)`` (when ``w`` has none) and along the squeezes' wrench subspace (the
    lineality of ``G R``, where every separating ``y`` is orthogonal) are removed, so
    that a solver's ~1e-8 residue there does not make ``sigma(y)`` unbounded.
    """
    subs = _Subspaces(problem, tick, edges)
    tried: list[tuple[str, Any]] = [("range", subs.range_candidate)]
    u = raw.dual_wrench
    if u is not None and np.all(np.isfinite(u)) and np.linalg.norm(u) > 0:
        tried.append(("dual", lambda: subs.polish(-u / np.linalg.norm(u))))
        tried.append(("dual", lambda: -u / np.linalg.norm(u)))

    def farkas() -> np.ndarray | None:
        u = farkas_dual(problem, tick, edges)
        return None if u is None else subs.polish(-u / np.linalg.norm(u))

    tried.append(("interior-point dual", farkas))

    def projection() -> np.ndarray | None:
        y = projection_direction(problem, tick, edges)
        return None if y is None else subs.polish(y)

    tried.append(("projection", projection))
    for source, make in tried:
        y = make()
        if y is None:
            continue
        ok, sig, weights = verify(problem, tick, y, edges)
        if ok:
            if source == "dual" and raw.contact_weights is not None:
                weights = np.asarray(raw.contact_weights)
            return y, sig, weights, source
    return None


def infeasible_wrench(problem: Any, tick: Any, raw: Any, backend: str, edges: int | None,
                      unscale: Callable[[np.ndarray, float], tuple] | None = None,
                      found: tuple | None = None) -> InfeasibleWrench:
    """The :class:`~gforce.errors.InfeasibleWrench` to raise for a backend's infeasible result.

    Tries the candidates of :func:`find_certificate`; raises
    :class:`~gforce.errors.SolverError` if none verifies.  ``unscale(y, sigma)``, if
    given, maps a certificate found in scaled units to ``(y, sigma, w, problem)`` in the
    user's (:meth:`gforce.forces.scaling.Scaling.unscale_certificate`); ``found``, if
    given, is :func:`find_certificate`'s result already computed.
    """
    w, prob = tick.w, problem
    if found is None:
        found = find_certificate(problem, tick, raw, edges)
    if found is not None:
        y, sig, weights, source = found
        if unscale is not None:
            y, sig, w, prob = unscale(y, sig)
        top = float(np.max(weights, initial=0.0))
        order = np.argsort(-weights, kind="stable")
        contacts = tuple(int(i) for i in order if top > 0 and weights[i] >= 1e-3 * top)
        cones = "exact cones" if edges is None else f"{edges}-edge pyramids"
        msg = (f"wrench w = {np.round(w, 6).tolist()} cannot be resisted by admissible contact "
               f"forces ({cones}, backend {backend!r}): certificate y = "
               f"{np.round(y, 6).tolist()} gives y.w = {float(y @ w):.6g} > "
               f"sup y.Gx = {sig:.6g} (from the {source}); most constraining contacts: "
               f"{list(contacts)}")
        return InfeasibleWrench(msg, wrench=np.array(w, dtype=float), certificate=y,
                                support=sig, contacts=contacts, problem=prob)
    if unscale is not None:
        _, _, w, prob = unscale(np.ones(problem.d) / np.sqrt(problem.d), 0.0)
    raise SolverError(
        f"the {backend!r} backend reports w = {np.round(w, 6).tolist()} infeasible, but no "
        f"separating certificate could be verified (w is within solver tolerance of the "
        f"achievable wrenches); solver status {raw.solver_status!r}",
        solver=backend, status=raw.solver_status)
