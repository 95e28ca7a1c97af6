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

from typing import Any

import numpy as np
import scipy.sparse as sp

from .. import _conic
from ..errors import InfeasibleWrench, SolverError

__all__ = ["support", "projection_direction", "verify", "infeasible_wrench"]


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
    P = sp.block_diag([sp.csc_matrix((n, n)), sp.identity(d)], format="csc")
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


def verify(problem: Any, tick: Any, y: np.ndarray, edges: int | None
           ) -> tuple[bool, float, np.ndarray]:
    """Check a candidate certificate: ``(ok, sigma(y), contact weights)``.

    ``ok`` iff ``y`` is a finite unit vector and ``y . w - sigma(y) > 1e-8 (1 + ||w||)``.
    """
    if y is None or not np.all(np.isfinite(y)) or abs(float(np.linalg.norm(y)) - 1) > 1e-9:
        return False, float("inf"), np.zeros(problem.k)
    sig, weights = support(problem, tick, y, edges)
    gap = float(y @ tick.w) - sig
    return bool(gap > 1e-8 * (1.0 + float(np.linalg.norm(tick.w)))), sig, weights


def infeasible_wrench(problem: Any, tick: Any, raw: Any, backend: str, edges: int | None
                      ) -> InfeasibleWrench:
    """The :class:`~gforce.errors.InfeasibleWrench` to raise for a backend's infeasible result.

    Tries the backend's dual (``raw.dual_wrench``), then the projection
    certificate; raises :class:`~gforce.errors.SolverError` if neither verifies.
    """
    candidates = []
    u = raw.dual_wrench
    if u is not None and np.all(np.isfinite(u)) and np.linalg.norm(u) > 0:
        candidates.append(("dual", -u / np.linalg.norm(u)))
    for source, y in candidates + [("projection", None)]:
        if y is None:
            y = projection_direction(problem, tick, edges)
            if y is None:
                continue
        ok, sig, weights = verify(problem, tick, y, edges)
        if not ok:
            continue
        if source == "dual" and raw.contact_weights is not None:
            weights = np.asarray(raw.contact_weights)
        top = float(np.max(weights, initial=0.0))
        order = np.argsort(-weights, kind="stable")
        contacts = tuple(int(i) for i in order if top > 0 and weights[i] >= 1e-3 * top)
        cones = "exact cones" if edges is None else f"{edges}-edge pyramids"
        w = tick.w
        msg = (f"wrench w = {np.round(w, 6).tolist()} cannot be resisted by admissible contact "
               f"forces ({cones}, backend {backend!r}): certificate y = "
               f"{np.round(y, 6).tolist()} gives y.w = {float(y @ w):.6g} > "
               f"sup y.Gx = {sig:.6g} (from the {source}); most constraining contacts: "
               f"{list(contacts)}")
        return InfeasibleWrench(msg, wrench=w.copy(), certificate=y, support=sig,
                                contacts=contacts, problem=problem)
    raise SolverError(
        f"the {backend!r} backend reports w = {np.round(tick.w, 6).tolist()} infeasible, but no "
        f"separating certificate could be verified (w is within solver tolerance of the "
        f"achievable wrenches); solver status {raw.solver_status!r}",
        solver=backend, status=raw.solver_status)
