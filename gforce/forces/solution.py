"""The result of one force allocation: a frozen record that can check itself.

>>> import numpy as np
>>> from gforce.grasp import Grasp
>>> from gforce.forces import ForceProblem, ForceAllocator
>>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.5)
>>> sol = ForceAllocator(ForceProblem.from_grasp(g, "track", squeeze=1.0)).solve(
...     g.G, [0, 0, -0.5, 0, 0, 0])
>>> sol.status, bool(sol.cone_margins.min() > 0), sol.check() is sol
('optimal', True, True)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from ..errors import SolverError

__all__ = ["ForceSolution"]

#: The fields a solution of :meth:`ForceSolution._make_lazy` computes on first access.
_LAZY_FIELDS = frozenset(("cone_margins", "residuals", "tolerance", "tick"))
#: The fields a solution of :meth:`ForceSolution._make_lazy` holds in its record, and where.
_RECORD_AT = {"iterations": 1, "solve_time": 2, "total_time": 3, "backend": 4,
              "solver_status": 5, "aux": 6, "problem": 7}
_ARGS_AT = 8


@dataclass(frozen=True, eq=False)
class ForceSolution:
    """Contact forces for one tick, with the evidence that they are admissible.

    Attributes
    ----------
    x:
        Contact forces (n,), each contact's components in its contact frame, N (N m).
    status:
        ``"optimal"`` (the only status a returned solution has; infeasibility
        and failures raise).
    cone_margins:
        (k,) ``f_n - h(x_i)`` per contact in the safety-scaled cones, N.
    residuals:
        Largest violation of every constraint (``wrench``, ``range``, ``cone``,
        ``normal``, ``torque``, ``budget``), see
        :meth:`~gforce.forces.problem.ForceProblem.violations`.
    iterations:
        Solver iterations.
    solve_time:
        Wall-clock time of the backend's solve, s.
    total_time:
        Wall-clock time of the whole ``ForceAllocator.solve`` up to the checks, s.
    backend:
        The registry name of the backend that produced ``x``: the allocator's,
        or ``"clarabel"`` on a tick the ``codegen`` backend handed over.
    solver_status:
        The solver's own status.
    tolerance:
        The absolute tolerance the allocator checked the residuals with.
    aux:
        The backend's auxiliary variable (margin ``t`` or bound ``s``), if any.
    problem, tick:
        The problem and the tick's data (``G``, ``w``, ``J_h``, ...) it solved --
        private copies, not the caller's arrays (``G``, ``J_h`` read-only).

    ``objective``, ``internal`` and ``tau`` are computed on first access
    (they cost a few us each, which a 1 kHz loop need not pay if unused); so are
    all fields but ``x`` of a solution from a backend's one-call tick
    (:meth:`_make_lazy`), from the numbers it saved at the solve.
    They use only the solution's own data, so a solution is self-contained:
    a controller may overwrite its ``G``, ``w``, ``J_h``, ``x_ref`` and
    ``tau0`` buffers in place after the solve without changing any of them.
    """

    x: np.ndarray
    status: str
    cone_margins: np.ndarray
    residuals: dict[str, float]
    iterations: int
    solve_time: float
    total_time: float
    backend: str
    solver_status: Any
    tolerance: float
    # default factories leave no class attribute, so these reach __getattr__ (_make_lazy)
    aux: float | None = field(default_factory=lambda: None, repr=False)
    problem: Any = field(default_factory=lambda: None, repr=False)
    tick: Any = field(default_factory=lambda: None, repr=False)

    @classmethod
    def _make(cls, x: np.ndarray, cone_margins: np.ndarray, residuals: dict[str, float],
              iterations: int, solve_time: float, total_time: float, backend: str,
              solver_status: Any, tolerance: float, aux: float | None, problem: Any,
              tick: Any) -> ForceSolution:
        """An optimal solution without the frozen dataclass' per-field ``__init__``
        (the per-tick path; the fields are exactly those of the constructor)."""
        self = object.__new__(cls)
        self.__dict__.update(
            x=x, status="optimal", cone_margins=cone_margins, residuals=residuals,
            iterations=iterations, solve_time=solve_time, total_time=total_time,
            backend=backend, solver_status=solver_status, tolerance=tolerance, aux=aux,
            problem=problem, tick=tick)
        return self

    @classmethod
    def _make_lazy(cls, x: np.ndarray, record: tuple) -> ForceSolution:
        """An optimal solution made of ``x`` and one ``record``, the per-tick path of a
        one-call backend: ``record = (fn, iterations, solve_time, total_time, backend,
        solver_status, aux, problem, *args)``.  Its other fields are read on first
        access and then kept as ordinary attributes: those in the record as they are,
        ``status`` (``"optimal"``), and ``cone_margins``, ``residuals``, ``tolerance``,
        ``tick`` as ``fn(name, *args)`` (a module-level function of numbers the tick
        saved, so the solution stays self-contained)."""
        self = object.__new__(cls)
        d = self.__dict__
        d["x"] = x
        d["_lazy"] = record
        return self

    def __getattr__(self, name: str) -> Any:
        """A field of a :meth:`_make_lazy` solution, on its first access."""
        d = self.__dict__
        record = d.get("_lazy")
        if record is not None:
            i = _RECORD_AT.get(name)
            if i is not None:
                value = record[i]
            elif name == "status":
                value = "optimal"
            elif name in _LAZY_FIELDS:
                value = record[0](name, *record[_ARGS_AT:])
            else:
                record = None
            if record is not None:
                d[name] = value
                return value
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @cached_property
    def objective(self) -> float:
        """The objective at ``x``, minimisation convention
        (:meth:`~gforce.forces.problem.ForceProblem.objective_value`)."""
        return self.problem.objective_value(self.x, self.tick, self.cone_margins)

    @cached_property
    def internal(self) -> np.ndarray:
        """``x - G^+ w`` (n,): the internal (squeezing) part, in ``N(G)`` up to the
        wrench residual (eq. 3.63)."""
        return self.x - self.tick.Gpw

    @cached_property
    def tau(self) -> np.ndarray:
        """``J_h^T x + tau0`` (m,), the joint torques that hold the forces, N m (Remark 3.2).

        Computed on first access (a fused tick's were formed in C at the solve)."""
        record = self.__dict__.get("_lazy")
        if record is not None:
            tau = record[0]("tau", *record[_ARGS_AT:])
            if tau is not None:
                return tau
        return self.tick.J_h.T @ self.x + self.tick.tau0

    @property
    def max_residual(self) -> float:
        """The largest entry of :attr:`residuals`."""
        return max(self.residuals.values())

    @property
    def wrench_residual(self) -> float:
        """``||G x - w||_inf`` (N, N m)."""
        return self.residuals["wrench"]

    @property
    def min_margin(self) -> float:
        """The smallest cone margin (N)."""
        return float(np.min(self.cone_margins))

    def check(self, tol: float | None = None) -> ForceSolution:
        """Return ``self`` if every residual is ``<= tol`` (default: :attr:`tolerance`).

        Raises :class:`~gforce.errors.SolverError` naming the violated constraint.
        """
        t = self.tolerance if tol is None else tol
        bad = {k: v for k, v in self.residuals.items() if not v <= t}
        if bad:
            worst = max(bad, key=bad.get)
            raise SolverError(
                f"the {self.backend!r} backend's solution violates the {worst} constraint by "
                f"{bad[worst]:.3g} (tolerance {t:.3g}); all violations: "
                + ", ".join(f"{k}={v:.3g}" for k, v in bad.items()),
                solver=self.backend, status=self.solver_status)
        return self
