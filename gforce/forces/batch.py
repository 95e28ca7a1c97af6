"""Many ticks at once: :func:`solve_many` and its result, :class:`ForceBatch`.

For sweeps (a grasp planner trying thousands of wrenches, a workspace
study), :meth:`ForceAllocator.solve_many
<gforce.forces.allocator.ForceAllocator.solve_many>` solves ``T`` ticks of one
problem in one call.  A backend that has its own batch loop (``fast``: the
loop in C, warm-started tick to tick) runs it; any other backend is called
tick by tick through the allocator.  Every returned force passed the
allocator's check (wrench, range, cone margins, limits); a tick that did not
end that way has NaN forces and says why in ``status``.

>>> import numpy as np
>>> from gforce.grasp import Grasp
>>> from gforce.forces import ForceAllocator, ForceProblem
>>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0], [0, 1, 0]],
...                         [[1, 0, 0], [-1, 0, 0], [0, 1, 0]], "point", mu=0.6)
>>> alloc = ForceAllocator(ForceProblem.from_grasp(g, "track", squeeze=2.0, f_max=10.0))
>>> W = np.zeros((3, 6)); W[:, 2] = [-1.0, -2.0, -50.0]      # the last needs too much
>>> batch = alloc.solve_many(g.G, W)
>>> batch.status.tolist(), bool(np.isnan(batch.x[2]).all())
(['optimal', 'optimal', 'infeasible'], True)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import check_finite
from ..errors import InfeasibleWrench, ShapeError, SolverError

__all__ = ["ForceBatch", "solve_many"]

#: ``ForceBatch.status`` values by the fast backend's status code.
_CODES = {1: "optimal", 2: "infeasible", 3: "failed", 4: "failed", 5: "failed", 6: "optimal"}


@dataclass(frozen=True, eq=False)
class ForceBatch:
    """The result of :func:`solve_many` for ``T`` ticks.

    Attributes
    ----------
    x:
        (T, n) contact forces, N (N m); NaN rows where ``status`` is not ``"optimal"``.
    status:
        (T,) ``"optimal"`` (checked like :meth:`ForceAllocator.solve`),
        ``"infeasible"`` (the solver found a Farkas certificate; solve that tick
        with ``ForceAllocator.solve`` for the verified
        :class:`~gforce.errors.InfeasibleWrench`) or ``"failed"``.
    iterations:
        (T,) solver iterations per tick.
    residual:
        (T,) the check's largest violation per tick (inf where not solved).
    tolerance:
        (T,) the check's tolerance per tick (``check_tol (1 + ||w||_inf)``).
    backend:
        The backend that solved the ticks.
    elapsed:
        Wall-clock time of the whole call, s.
    """

    x: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    tolerance: np.ndarray
    backend: str
    elapsed: float

    @property
    def solved(self) -> np.ndarray:
        """(T,) True where ``status`` is ``"optimal"``."""
        return self.status == "optimal"

    def __len__(self) -> int:
        return int(self.x.shape[0])


def _batch_arrays(problem: Any, G: Any, W: Any) -> tuple[np.ndarray, np.ndarray]:
    """``G`` as (d, n) or (T, d, n) and ``W`` as (T, d), C-contiguous float64, checked."""
    d, n = problem.d, problem.n
    try:
        Wa = np.ascontiguousarray(W, dtype=float)
        Ga = np.ascontiguousarray(G, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError("G/W", f"cannot be read as numeric arrays ({exc})") from None
    if Wa.ndim != 2 or Wa.shape[1] != d:
        raise ShapeError("W", f"expected shape (T, {d}) (one wrench a row), got {Wa.shape}")
    T = Wa.shape[0]
    if Ga.shape != (d, n) and Ga.shape != (T, d, n):
        raise ShapeError("G", f"expected shape ({d}, {n}) or ({T}, {d}, {n}), got {Ga.shape}")
    check_finite(Wa, "W")
    check_finite(Ga, "G")
    return Ga, Wa


def solve_many(alloc: Any, G: Any, W: Any) -> ForceBatch:
    """Solve ``T`` ticks ``(G or G[t], W[t])`` of ``alloc``'s problem (module docstring).

    ``G`` (d, n) for every tick or (T, d, n); ``W`` (T, d) wrenches, N and N m.
    ``J_h``, ``tau0`` are the structure's; ``track`` uses its default reference
    ``G^+ w + x_o^d``.  Raises :class:`~gforce.errors.ShapeError` /
    :class:`~gforce.errors.NonFiniteError` for bad arrays.
    """
    import time

    t0 = time.perf_counter()
    Ga, Wa = _batch_arrays(alloc.problem, G, W)
    backend = alloc.backend
    loop = getattr(backend, "solve_many", None)
    if loop is not None and getattr(backend, "_batch_ok", False):
        X, code, its, worst, tol = loop(Ga, Wa, alloc.tol)
        status = np.array([_CODES.get(int(c), "failed") for c in code], dtype=object)
        ok = status == "optimal"
        status[ok & ~(worst <= tol)] = "failed"
        return ForceBatch(X, status.astype(str), its, np.where(ok, worst, np.inf), tol,
                          alloc.backend_name, time.perf_counter() - t0)
    T, n = Wa.shape[0], alloc.problem.n
    X = np.full((T, n), np.nan)
    status = np.empty(T, dtype=object)
    its = np.zeros(T, dtype=int)
    res = np.full(T, np.inf)
    tol = np.zeros(T)
    ran = alloc.backend_name
    for t in range(T):
        Gt = Ga if Ga.ndim == 2 else Ga[t]
        try:
            sol = alloc.solve(Gt, Wa[t])
        except InfeasibleWrench:
            status[t] = "infeasible"
            continue
        except SolverError:
            status[t] = "failed"
            continue
        X[t] = sol.x
        status[t] = "optimal"
        its[t] = sol.iterations
        res[t] = sol.max_residual
        tol[t] = sol.tolerance
        ran = sol.backend
    return ForceBatch(X, status.astype(str), its, res, tol, ran, time.perf_counter() - t0)
