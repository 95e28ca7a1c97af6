"""The default backend: Clarabel's interior-point method through its direct Python API.

The :class:`~gforce.forces.layout.ConicLayout` (fixed CSC patterns) is handed
to ``clarabel.DefaultSolver`` once; every tick only overwrites the numbers
with ``solver.update(q=..., A=A_data, b=...)`` and re-solves, so no matrix
is rebuilt and no symbolic factorisation is repeated.

Settings (measured on the k = 4 spatial ``track`` problem, see
``bench/force_allocation.py``):

* ``presolve_enable = False`` -- required for data updates (presolve may
  drop rows), and these problems have nothing to presolve;
* ``input_sparse_dropzeros = False`` -- the per-tick blocks (``G``, ``N^T``,
  ``J^T``) keep their explicit zeros so the pattern never changes;
* ``equilibrate_enable = True`` (default) -- costs ~2 us per solve but keeps
  the iteration count flat when ``w`` and the limits differ in scale by 1e3;
* ``tol_gap_abs = tol_gap_rel = tol_feas = 1e-11`` -- when a contact lifts off
  (``x_i = 0``, the cone's vertex) an interior-point ``x`` is only accurate
  to about the square root of the gap, so the defaults (1e-8) leave ``x``
  ~1e-5 off; at 1e-11 it is within ~1e-7 (cross-checked against QOCO) for
  one to three iterations more;
* ``max_iter = 100``;
* a solve that ends ``AlmostSolved`` (Clarabel stopped short of ``tol`` on
  numerical trouble, its reduced tolerances are ~1e-5) is repeated once with
  ``max_step_fraction = 0.9`` instead of 0.99, which reaches ``tol`` on such
  ticks (measured on random 3-6 contact ``min_norm`` grasps: 27% of the ticks end
  ``AlmostSolved`` with 0.99, some 1e-5 off the optimum, and the retry solves all
  but ~1%); a tick that solves at once pays nothing (0.9 throughout would cost
  ~50% more iterations on the benchmark's grasps).

``update`` + ``solve`` was measured against building a new ``DefaultSolver``
every tick: update is faster (it skips the symbolic KKT set-up), so it is
used (option ``rebuild=True`` restores rebuilding, for comparison).

Interior-point methods do not warm start; ``warm_start`` is accepted and ignored.

>>> import numpy as np
>>> from gforce.grasp import Grasp
>>> from gforce.forces.problem import ForceProblem
>>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.5)
>>> p = ForceProblem.from_grasp(g, "track", squeeze=1.0)
>>> r = ClarabelBackend(p).solve(p.tick(g.G, np.zeros(6)))
>>> r.status, np.round(r.x, 6).tolist()
('optimal', [0.0, 0.0, 1.0, 0.0, 0.0, 1.0])
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .. import _conic
from .backend import FAILED, INFEASIBLE, OPTIMAL, Backend, RawResult

__all__ = ["ClarabelBackend", "BACKEND"]


class ClarabelBackend(Backend):
    """Clarabel on the fixed conic layout; numbers updated in place each tick.

    Options: ``tol`` (gap and feasibility tolerance, default 1e-11), ``max_iter``
    (100), ``equilibrate`` (True), ``rebuild`` (False: update the workspace;
    True: build a new solver each tick), ``verbose`` (False).
    """

    name = "clarabel"
    exact = True
    requires = ("clarabel",)
    defaults = {"tol": 1e-11, "max_iter": 100, "equilibrate": True, "rebuild": False,
                "verbose": False}

    def __init__(self, problem: Any, **options: Any) -> None:
        super().__init__(problem, **options)
        opts = self.options
        self._clarabel = clarabel = self.require("clarabel")
        self.layout = problem.layout()
        self.settings = _conic.settings(opts["tol"], opts["max_iter"],
                                        equilibrate=opts["equilibrate"],
                                        verbose=opts["verbose"])
        self.rebuild = bool(opts["rebuild"])
        self._cones = _conic.cones(self.layout.cones)
        lay = self.layout
        self._A = lay.A.copy()
        self._solver = None
        self._bufs: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._status_ok = {clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved}
        self._almost = clarabel.SolverStatus.AlmostSolved
        self._retry = _conic.settings(opts["tol"], opts["max_iter"],
                                      equilibrate=opts["equilibrate"], verbose=opts["verbose"])
        self._retry.max_step_fraction = 0.9
        self._status_inf = {clarabel.SolverStatus.PrimalInfeasible,
                            clarabel.SolverStatus.AlmostPrimalInfeasible}
        self._n_eq = lay.n_eq
        self._wrench = lay.wrench_rows
        self._rc = lay.row_contact

    def _solve_again(self, first: Any) -> tuple[Any, Any]:
        """Repeat an ``AlmostSolved`` solve with shorter steps (module docstring); keep the
        first answer unless the second is ``Solved``."""
        S = self._solver
        S.update(settings=self._retry)
        try:
            again = S.solve()
        finally:
            S.update(settings=self.settings)
        if again.status == self._clarabel.SolverStatus.Solved:
            return again, again.status
        return first, first.status

    def _new_solver(self, q: np.ndarray, A_data: np.ndarray, b: np.ndarray) -> Any:
        self._A.data[:] = A_data
        return self._clarabel.DefaultSolver(self.layout.P, q, self._A, b, self._cones,
                                            self.settings)

    def solve(self, tick: Any, warm_start: bool = True) -> RawResult:
        bufs = self._bufs
        q, A_data, b = self.layout.fill(tick, bufs)   # in place after the first tick
        if bufs is None:
            self._bufs = (q, A_data, b)
        if self._solver is None or self.rebuild:
            self._solver = self._new_solver(q, A_data, b)
        else:
            self._solver.update(q=q, A=A_data, b=b)
        t0 = time.perf_counter()
        sol = self._solver.solve()
        st = sol.status
        if st is self._almost or st == self._almost:
            sol, st = self._solve_again(sol)
        elapsed = time.perf_counter() - t0
        n = self.layout.n_x
        if st in self._status_ok:
            z = np.array(sol.x, dtype=float)      # a copy: x must not alias solver memory
            return RawResult(OPTIMAL, x=z if z.size == n else z[:n].copy(),
                             aux=float(z[n]) if z.size > n else None,
                             solver_status=str(st), iterations=int(sol.iterations),
                             solve_time=float(sol.solve_time) if sol.solve_time else elapsed)
        if st in self._status_inf:
            zd = np.asarray(sol.z)
            return RawResult(INFEASIBLE, solver_status=str(st), iterations=int(sol.iterations),
                             solve_time=elapsed, **farkas_parts(zd, b, self._wrench,
                                                                self._rc, self.problem.k))
        return RawResult(FAILED, solver_status=str(st), iterations=int(sol.iterations),
                         solve_time=elapsed)


def farkas_parts(z: np.ndarray, b: np.ndarray, wrench: slice, row_contact: np.ndarray,
                 k: int) -> dict:
    """Split a Farkas certificate ``z`` (``A^T z = 0, b^T z < 0, z in C*``) for the allocator.

    Returns ``dual_wrench`` ``u = z[wrench rows]`` (d,), ``dual_bound``
    ``z_o . b_o / |u|`` (the dual's bound on ``sup y . G x`` for ``y = -u/|u|``;
    see :mod:`gforce.forces.certificate`) and ``contact_weights`` (k,), the
    norm of ``z`` over each contact's rows.
    """
    u = z[wrench]
    nu = float(np.linalg.norm(u))
    mask = np.ones(z.size, dtype=bool)
    mask[wrench] = False
    bound = float(z[mask] @ b[mask]) / nu if nu > 0 else None
    weights = np.zeros(k)
    sel = row_contact >= 0
    np.add.at(weights, row_contact[sel], z[sel] ** 2)
    return {"dual_wrench": u.copy(), "dual_bound": bound, "contact_weights": np.sqrt(weights)}


BACKEND = ClarabelBackend
