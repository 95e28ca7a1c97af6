"""The reference formulation: a parametrised (DPP) CVXPY problem.

Written directly from the mathematics (``G @ x == w``, one ``cp.SOC`` per
friction cone, ...), **independently** of :mod:`gforce.forces.layout`, so
that agreement with the direct backends is a real cross-check.  ``G``,
``w``, the range basis ``N``, ``J_h``, ``tau0`` and ``x_ref`` are
``cp.Parameter`` objects: the problem is canonicalised once (DPP) and each
tick only assigns parameter values and re-solves.

Options: ``solver`` (any installed conic solver by CVXPY name; default
``"CLARABEL"``), ``tol`` (the solver's gap and feasibility tolerance, written
under its own option names for CLARABEL, QOCO, ECOS and SCS; default: 1e-11
for Clarabel, as the direct backend, and the solver's own default for the
others), ``solver_options`` (dict passed to ``problem.solve``, last: it
overrides ``tol``).  With Clarabel, an inaccurate stop (``AlmostSolved``) is
repeated once with ``max_step_fraction = 0.9``, as in the direct backend.

>>> import numpy as np
>>> from gforce.grasp import Grasp
>>> from gforce.forces.problem import ForceProblem
>>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.5)
>>> p = ForceProblem.from_grasp(g, "track", squeeze=1.0)
>>> b = CvxpyBackend(p)
>>> b.cvx.is_dcp(dpp=True)
True
>>> np.round(b.solve(p.tick(g.G, np.zeros(6))).x, 6).tolist()
[0.0, 0.0, 1.0, 0.0, 0.0, 1.0]
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np

from ..cones import ContactModel
from ..errors import ValidationError
from .backend import FAILED, INFEASIBLE, OPTIMAL, Backend, RawResult

__all__ = ["CvxpyBackend", "BACKEND", "build_cvxpy_problem"]

#: Each solver's names for the gap and feasibility tolerances (the ``tol`` option).
_TOL_NAMES = {"CLARABEL": ("tol_gap_abs", "tol_gap_rel", "tol_feas"),
              "QOCO": ("abstol", "reltol", "feastol"),
              "ECOS": ("abstol", "reltol", "feastol"),
              "SCS": ("eps_abs", "eps_rel")}
#: ``tol`` when none is given (Clarabel: as the direct backend).
_DEFAULT_TOL = {"CLARABEL": 1e-11}


def build_cvxpy_problem(problem: Any, edges: int | None = None) -> tuple[Any, Any, Any, dict]:
    """``(cp.Problem, x, aux, parameters)`` for a force problem (exact cones or pyramids).

    ``parameters`` maps ``"G"``, ``"w"`` and, where the structure needs them,
    ``"N"``, ``"J_h"``, ``"tau0"``, ``"x_ref"`` to their ``cp.Parameter``.
    """
    import cvxpy as cp

    p = problem
    n, d, m = p.n, p.d, p.m
    x = cp.Variable(n, name="x")
    params: dict[str, Any] = {"G": cp.Parameter((d, n), name="G"),
                              "w": cp.Parameter(d, name="w")}
    cons = [params["G"] @ x == params["w"]]
    if p.range_rank is not None:
        params["N"] = cp.Parameter((n, p.n_range), name="N")
        cons.append(params["N"].T @ x == 0)
    aux = None
    shift: Any = p.margin
    if p.objective == "max_margin":
        aux = cp.Variable(name="t")
        cons.append(aux >= 0)
        shift = p.margin + aux
    elif p.objective == "min_max_normal":
        aux = cp.Variable(name="s")
    offs = p.offsets
    for i, cone in enumerate(p.cones):
        xi = x[offs[i]:offs[i + 1]]
        fn = xi[cone.normal_index] - shift          # f_n less the required margin
        mdl, mu, gam = cone.model, cone.mu, cone.gamma
        if mdl in (ContactModel.FRICTIONLESS, ContactModel.PLANAR_FRICTIONLESS):
            cons.append(fn >= 0)
        elif mdl is ContactModel.PLANAR_POINT_WITH_FRICTION:
            cons += [xi[0] <= mu * fn, -xi[0] <= mu * fn]
        elif edges is not None:
            Ap = cone.pyramid(edges)                  # Ap (x_i - shift e_n) <= 0
            cons.append(Ap @ xi - Ap[:, cone.normal_index] * shift <= 0)
        elif mdl is ContactModel.POINT_WITH_FRICTION:
            cons.append(cp.SOC(mu * fn, xi[:2]))
        elif cone.elliptic:
            cons.append(cp.SOC(fn, cp.hstack([xi[0] / mu, xi[1] / mu, xi[3] / gam])))
        else:
            cons += [cp.SOC(mu * fn, xi[:2]), cp.abs(xi[3]) <= gam * fn]
    fns = x[p.normals]
    if p.f_min is not None:
        cons.append(fns >= p.f_min)
    if p.f_max is not None:
        cons.append(fns <= p.f_max)
    if p.has_torque_limits:
        params["J_h"] = cp.Parameter((n, m), name="J_h")
        params["tau0"] = cp.Parameter(m, name="tau0")
        tau = params["J_h"].T @ x + params["tau0"]
        if p.tau_min is not None:
            cons.append(tau >= p.tau_min)
        if p.tau_max is not None:
            cons.append(tau <= p.tau_max)
    if p.budget is not None:
        cons.append(cp.sum(fns) <= p.budget)
    W = p.weights
    if p.objective == "min_norm":
        obj = 0.5 * cp.sum(cp.multiply(W, cp.square(x)))
    elif p.objective == "track":
        params["x_ref"] = cp.Parameter(n, name="x_ref")
        obj = 0.5 * cp.sum(cp.multiply(W, cp.square(x - params["x_ref"])))
    else:
        if p.objective == "min_max_normal":
            cons.append(fns <= aux)
            obj = aux
        else:
            obj = -aux
        if p.regularization > 0:
            obj = obj + 0.5 * p.regularization * cp.sum_squares(x)
    return cp.Problem(cp.Minimize(obj), cons), x, aux, params


class CvxpyBackend(Backend):
    """CVXPY with parameters (DPP): canonicalised once, re-solved per tick."""

    name = "cvxpy"
    exact = True
    requires = ("cvxpy",)
    defaults = {"solver": "CLARABEL", "tol": None, "solver_options": None}

    def __init__(self, problem: Any, **options: Any) -> None:
        super().__init__(problem, **options)
        self._cp = cp = self.require("cvxpy")
        solver = str(self.options["solver"]).upper()
        if solver not in cp.installed_solvers():
            raise ValidationError("solver", f"CVXPY solver {solver!r} is not installed; "
                                  f"installed: {', '.join(cp.installed_solvers())}", value=solver)
        self.solver = solver
        tol = self.options["tol"]
        if tol is None:
            tol = _DEFAULT_TOL.get(solver)
        elif solver not in _TOL_NAMES:
            raise ValidationError(
                "tol", f"the cvxpy backend does not know {solver}'s tolerance options (it "
                f"knows {', '.join(_TOL_NAMES)}); pass them in solver_options", value=tol)
        opts = {} if tol is None else dict.fromkeys(_TOL_NAMES[solver], float(tol))
        extra = self.options["solver_options"]
        if extra is not None and not isinstance(extra, dict):
            raise ValidationError("solver_options", f"expected a dict or None, got "
                                  f"{type(extra).__name__}", value=extra)
        opts.update(extra or {})
        self.solver_options = opts
        self.cvx, self.x, self.aux, self.params = build_cvxpy_problem(problem, problem.edges)

    def solve(self, tick: Any, warm_start: bool = True) -> RawResult:
        cp = self._cp
        prm = self.params
        prm["G"].value = tick.G
        prm["w"].value = tick.w
        if "N" in prm:
            prm["N"].value = tick.N
        if "J_h" in prm:
            prm["J_h"].value = tick.J_h
            prm["tau0"].value = tick.tau0
        if "x_ref" in prm:
            prm["x_ref"].value = tick.x_ref
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():      # "may be inaccurate": the status says so,
                warnings.simplefilter("ignore")  # and the allocator checks the residuals
                self.cvx.solve(solver=self.solver, warm_start=warm_start,
                               **self.solver_options)
        except cp.error.SolverError as exc:
            return RawResult(FAILED, solver_status=f"{self.solver}: {exc}",
                             solve_time=time.perf_counter() - t0)
        if (self.cvx.status == cp.OPTIMAL_INACCURATE and self.solver == "CLARABEL"
                and "max_step_fraction" not in self.solver_options):
            # as the direct backend: an AlmostSolved stop is repeated with shorter steps
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    self.cvx.solve(solver=self.solver, warm_start=warm_start,
                                   max_step_fraction=0.9, **self.solver_options)
            except cp.error.SolverError as exc:
                return RawResult(FAILED, solver_status=f"{self.solver}: {exc}",
                                 solve_time=time.perf_counter() - t0)
        elapsed = time.perf_counter() - t0
        st = self.cvx.status
        stats = self.cvx.solver_stats
        it = int(stats.num_iters or 0) if stats is not None else 0
        if st in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and self.x.value is not None:
            return RawResult(OPTIMAL, x=np.array(self.x.value, dtype=float),
                             aux=None if self.aux is None else float(self.aux.value),
                             solver_status=st, iterations=it, solve_time=elapsed)
        if st in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            return RawResult(INFEASIBLE, solver_status=st, iterations=it, solve_time=elapsed)
        return RawResult(FAILED, solver_status=st, iterations=it, solve_time=elapsed)


BACKEND = CvxpyBackend
