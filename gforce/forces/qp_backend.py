"""Linearised cones: the force problem as a QP on inscribed friction pyramids.

Each friction cone is replaced by the inscribed ``edges``-sided pyramid of
:meth:`gforce.cones.ContactCone.pyramid` (default 4, the classical
linearisation), so the problem's conic layout has only zero and
non-negative rows -- a QP::

    minimise 1/2 z^T H z + f^T z   s.t.  A_eq z = b_eq,  A_in z <= b_in

Because the pyramids are inscribed, every solution is feasible for the exact
cones (the allocator checks the exact margins) and its objective is never
better than the exact optimum; an infeasible answer is with respect to the
pyramids (the certificate says so).

Solvers (option ``solver``): ``"daqp"`` (default) is called **directly**
(dense arrays, no qpsolvers layer; it is a dual active-set method, and the
previous tick's active set is passed as a warm start); any other name
(``"quadprog"``, ``"osqp"``, ``"proxqp"``, ``"clarabel"``, ``"highs"``...) goes
through ``qpsolvers.solve_problem``.

``max_margin`` and ``min_max_normal`` are LPs; an LP has no strictly convex
Hessian, which dual active-set QP solvers need, so the backend adds
``regularization/2 ||z||^2`` (option, default 1e-7, units 1/N) to them.  The
reported objective is the exact one evaluated at ``x`` (regularisation excluded).

>>> import numpy as np
>>> from gforce.grasp import Grasp
>>> from gforce.forces.problem import ForceProblem
>>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.5)
>>> p = ForceProblem.from_grasp(g, "track", squeeze=1.0)
>>> r = QPBackend(p).solve(p.tick(g.G, np.zeros(6)))
>>> r.status, (np.round(r.x, 6) + 0.0).tolist()
('optimal', [0.0, 0.0, 1.0, 0.0, 0.0, 1.0])
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..errors import BackendUnavailable, ValidationError
from .backend import FAILED, INFEASIBLE, OPTIMAL, Backend, RawResult

__all__ = ["QPBackend", "BACKEND"]

_INF = 1e30


class QPBackend(Backend):
    """Inscribed pyramids + linear equalities, solved as a QP.

    Options: ``solver`` (``"daqp"``), ``edges`` (default: the problem's, else 4),
    ``regularization`` (LP objectives, 1e-7), ``warm_start`` (True: reuse the
    active set), ``tol`` (daqp's primal feasibility tolerance, default 1e-9; other
    solvers take their own tolerances in ``solver_options``), ``solver_options``
    (dict, passed on).
    """

    name = "qp"
    exact = False
    defaults = {"solver": "daqp", "edges": None, "regularization": 1e-7, "warm_start": True,
                "tol": None, "solver_options": None}

    @classmethod
    def available(cls) -> None:
        """daqp (the default solver) or qpsolvers (every other) must import."""
        try:
            cls.require("daqp")
        except BackendUnavailable:
            cls.require("qpsolvers", " (or `pip install daqp`)")

    def __init__(self, problem: Any, **options: Any) -> None:
        super().__init__(problem, **options)
        options = self.options
        self.solver = str(options["solver"]).lower()
        edges = options["edges"]
        if edges is None:
            edges = problem.edges if problem.edges is not None else 4
        if not isinstance(edges, (int, np.integer)) or edges < 3:
            raise ValidationError("edges", f"a friction pyramid needs an integer >= 3 edges, "
                                  f"got {edges!r}", value=edges)
        if problem.edges is not None and edges != problem.edges:
            raise ValidationError("edges", f"the problem was built with {problem.edges}-edge "
                                  f"pyramids; the qp backend cannot use {edges}", value=edges)
        self.edges = int(edges)
        self.warm = bool(options["warm_start"])
        extra = options["solver_options"]
        if extra is not None and not isinstance(extra, dict):
            raise ValidationError("solver_options", f"expected a dict or None, got "
                                  f"{type(extra).__name__}", value=extra)
        self.solver_options = dict(extra or {})
        tol = options["tol"]
        if tol is not None and self.solver != "daqp":
            raise ValidationError(
                "tol", f"applies to the daqp solver; pass {self.solver}'s own tolerances in "
                f"solver_options", value=tol)
        self.tol = 1e-9 if tol is None else float(tol)
        reg = float(options["regularization"])
        self.layout = lay = problem.layout(self.edges)
        if any(kind == "soc" for kind, _ in lay.cones):
            raise ValidationError("edges", "the linearised problem still has second-order "
                                  "cones (a soft-finger cone without a pyramid)")
        H = lay.P.toarray()
        if problem.objective in ("max_margin", "min_max_normal"):
            H = H + reg * np.eye(lay.n_var)
        self.H = np.ascontiguousarray(H)
        self.n_eq = lay.n_eq
        self.n_in = lay.n_rows - lay.n_eq
        self._sense0 = np.zeros(lay.n_rows, dtype=np.int32)
        self._sense0[:self.n_eq] = 5
        self._lower: np.ndarray | None = None
        self._model: Any = None
        self._bufs: Any = None
        self._reduce = not problem.G_full_row_rank
        self._rank_prev = -1
        # the per-tick part of A is G alone (no range or torque rows, no row reduction)
        self._A_from_G_only = (problem.n_range == 0 and not problem.has_torque_limits
                               and not self._reduce)
        self._A_key: bytes | None = None
        if self.solver == "daqp":
            self._daqp = self.require("daqp", " or pass solver='quadprog'")
        else:
            qpsolvers = self.require("qpsolvers", " (solver names other than 'daqp' go "
                                     "through it)")
            if self.solver not in qpsolvers.available_solvers:
                raise ValidationError(
                    "solver", f"QP solver {self.solver!r} is not installed; available: "
                    f"{', '.join(qpsolvers.available_solvers)}", value=self.solver)
            self._qpsolvers = qpsolvers

    def solve(self, tick: Any, warm_start: bool = True) -> RawResult:
        if self.solver == "daqp":
            return self._solve_daqp(tick, warm_start and self.warm)
        q, A, b = self.layout.fill_dense(tick)
        n_eq = self.n_eq
        if self._reduce:
            red = self._reduce_wrench_rows(q, A, b, tick)
            if red is None:
                return RawResult(INFEASIBLE, solver_status="w has a component outside R(G)")
            A, b, _ = red
            n_eq = A.shape[0] - self.n_in
        return self._solve_qpsolvers(q, A, b, n_eq)

    def _reduce_wrench_rows(self, q: np.ndarray, A: np.ndarray, b: np.ndarray, tick: Any
                            ) -> tuple[np.ndarray, np.ndarray, int] | None:
        """Replace rank-deficient ``G x = w`` rows by ``U_r^T G x = U_r^T w`` (r independent rows).

        Active-set QP solvers fail on linearly dependent equalities (two point
        contacts give ``rank G = 5``).  Returns ``(A, b, r)``, or None when ``w``
        has a component outside ``R(G)`` (then no ``x`` exists; the allocator's
        certificate step proves it).
        """
        d = self.problem.d
        U, sv, _ = np.linalg.svd(tick.G)
        r = int(np.sum(sv > sv[0] * 1e-10)) if sv.size and sv[0] > 0 else 0
        Ur = U[:, :r]
        wr = Ur.T @ tick.w
        if np.linalg.norm(tick.w - Ur @ wr) > 1e-9 * (1.0 + np.linalg.norm(tick.w)):
            return None
        top = np.zeros((r, A.shape[1]))
        top[:, :self.layout.n_x] = Ur.T @ tick.G
        return np.vstack([top, A[d:]]), np.concatenate([wr, b[d:]]), r

    def _solve_daqp(self, tick: Any, warm: bool) -> RawResult:
        """DAQP through a persistent ``daqp.Model``: set up once, then ``update`` + ``solve``.

        The model keeps its working set between calls, which is the warm start;
        after an infeasible or failed tick (or with ``warm=False``) it is set up afresh.
        """
        bufs = self._bufs
        q, A, b = self.layout.fill_dense(tick, bufs)
        if bufs is None:
            self._bufs = (q, A, b)
        t0 = time.perf_counter()
        if self._reduce:
            red = self._reduce_wrench_rows(q, A, b, tick)
            if red is None:
                self._model = None
                return RawResult(INFEASIBLE, solver_status="w has a component outside R(G)",
                                 solve_time=time.perf_counter() - t0)
            A, b, r = red
            if r != self._rank_prev:
                self._model = None
                self._rank_prev = r
        n_eq = A.shape[0] - self.n_in
        model = self._model
        if model is None or not warm:
            model = self._daqp.Model()
            lower = b.copy()
            lower[n_eq:] = -_INF
            self._lower = lower
            sense = np.zeros(A.shape[0], dtype=np.int32)
            sense[:n_eq] = 5
            self._setup_refs = (q, A, b, lower, sense)   # keep alive
            flag = model.setup(self.H, *self._setup_refs)
            if isinstance(flag, tuple):
                flag = flag[0]
            if flag < 0:
                self._model = None
                status = INFEASIBLE if flag == -1 else FAILED
                return RawResult(status, solver_status=f"daqp setup exitflag {flag}",
                                 solve_time=time.perf_counter() - t0)
            settings = model.settings
            settings["primal_tol"] = self.tol
            settings.update(self.solver_options)
            model.settings = settings
            self._model = model
            self._A_key = None
        else:
            self._lower[:n_eq] = b[:n_eq]
            # A changes only through G (the range and torque rows through J_h): when G
            # is bit for bit the last tick's, daqp keeps its factorisation of A
            key = tick.G.tobytes() if self._A_from_G_only else None
            if key is not None and key == self._A_key:
                model.update(f=q, bupper=b, blower=self._lower)
            else:
                model.update(f=q, A=A, bupper=b, blower=self._lower)
            self._A_key = key
        x, _, flag, info = model.solve()
        elapsed = time.perf_counter() - t0
        it = int(info.get("iterations", 0)) if isinstance(info, dict) else 0
        n = self.layout.n_x
        if flag == 1 or flag == 2:
            z = np.asarray(x)    # a fresh array per solve (daqp allocates it)
            if z.size == n:
                return RawResult(OPTIMAL, z, None, f"daqp exitflag {flag}", it, elapsed)
            return RawResult(OPTIMAL, x=z[:n].copy(), aux=float(z[n]) if z.size > n else None,
                             solver_status=f"daqp exitflag {flag}", iterations=it,
                             solve_time=elapsed)
        self._model = None
        status = INFEASIBLE if flag == -1 else FAILED
        return RawResult(status, solver_status=f"daqp exitflag {flag}", iterations=it,
                         solve_time=elapsed)

    def _solve_qpsolvers(self, q: np.ndarray, A: np.ndarray, b: np.ndarray, e: int
                         ) -> RawResult:
        qps = self._qpsolvers
        prob = qps.Problem(self.H, q, A[e:] if self.n_in else None, b[e:] if self.n_in else None,
                           A[:e] if e else None, b[:e] if e else None)
        t0 = time.perf_counter()
        try:
            sol = qps.solve_problem(prob, solver=self.solver, **self.solver_options)
        except Exception as exc:  # solver-specific exceptions (quadprog raises ValueError)
            msg = str(exc)
            status = INFEASIBLE if "constraints are inconsistent" in msg else FAILED
            return RawResult(status, solver_status=f"{self.solver}: {msg}",
                             solve_time=time.perf_counter() - t0)
        elapsed = time.perf_counter() - t0
        n = self.layout.n_x
        if sol.found and sol.x is not None and np.all(np.isfinite(sol.x)):
            z = np.asarray(sol.x)
            return RawResult(OPTIMAL, x=z[:n].copy(), aux=float(z[n]) if z.size > n else None,
                             solver_status=f"{self.solver}: found", solve_time=elapsed)
        # qpsolvers does not say why; the allocator's certificate step decides whether the
        # wrench is provably infeasible (and raises SolverError otherwise).
        return RawResult(INFEASIBLE, solver_status=f"{self.solver}: not found",
                         solve_time=elapsed)


BACKEND = QPBackend
