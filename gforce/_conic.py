"""Small conic programs on Clarabel (private): settings, cones, a builder and the support SOCP.

Every program here has Clarabel's standard form

    minimise  1/2 v^T P v + q^T v   subject to   s = b - A v  in  C,

with ``C`` a product of blocks ``(kind, size)``, ``kind`` in ``"zero"``,
``"nonneg"`` and ``"soc"`` (the layout convention of
:mod:`gforce.forces.layout` and :func:`gforce.conic_forms.conic_form`).

* :func:`settings` -- the one ``clarabel.DefaultSettings`` recipe (presolve
  off and explicit zeros kept, so a solver's data can be updated in place;
  gap and feasibility tolerance ``tol``);
* :func:`cones` -- Clarabel cone objects for ``(kind, size)`` blocks;
* :func:`solve` -- build and solve once; :func:`solved` -- its status is usable;
  :func:`primal_infeasible` -- it is a Farkas certificate;
* :class:`Program` -- a builder: add constraint rows by kind (optionally
  tagged to read their dual multipliers back), then solve a linear objective;
* :class:`Support` -- the support function ``sigma(c) = sup {c . v : b - A v in C}``
  of a fixed conic set, solved once per pattern and then only updated, reporting
  the larger of its primal and dual objective values so that ``sigma`` is never
  under-estimated (used by force closure and by the force certificates).

>>> import numpy as np
>>> p = Program(2)
>>> p.add("nonneg", np.eye(2), 1.0)              # v <= 1
>>> p.add("nonneg", -np.eye(2), 0.0)             # v >= 0
>>> x, _ = p.solve(np.array([-1.0, -2.0]))        # min -v_1 - 2 v_2
>>> np.round(x, 6).tolist()
[1.0, 1.0]
>>> round(Support(*p.matrices()[:3])(np.array([1.0, 2.0]))[0], 6)
3.0
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
import scipy.sparse as sp

from .errors import SolverError

__all__ = ["settings", "cones", "solve", "solved", "primal_infeasible", "Program", "Support"]

Blocks = tuple[tuple[str, int], ...]


def settings(tol: float = 1e-10, max_iter: int = 200, *, equilibrate: bool = True,
             verbose: bool = False) -> Any:
    """``clarabel.DefaultSettings`` with gap/feasibility tolerance ``tol`` and ``max_iter``.

    ``presolve_enable = False`` (presolve may drop rows, which would break
    in-place data updates) and ``input_sparse_dropzeros = False`` (a fixed
    sparsity pattern keeps its explicit zeros); equilibration on by default.
    """
    import clarabel

    s = clarabel.DefaultSettings()
    s.verbose = verbose
    s.presolve_enable = False
    s.input_sparse_dropzeros = False
    s.equilibrate_enable = equilibrate
    s.tol_gap_abs = tol
    s.tol_gap_rel = tol
    s.tol_feas = tol
    s.max_iter = max_iter
    return s


def cones(blocks: Iterable[tuple[str, int]]) -> list:
    """Clarabel cone objects for ``(kind, size)`` blocks."""
    import clarabel

    make = {"zero": clarabel.ZeroConeT, "nonneg": clarabel.NonnegativeConeT,
            "soc": clarabel.SecondOrderConeT}
    return [make[kind](size) for kind, size in blocks]


def solved(sol: Any) -> bool:
    """True if a Clarabel solution's status is ``Solved`` or ``AlmostSolved``."""
    import clarabel

    return sol.status in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)


def primal_infeasible(sol: Any) -> bool:
    """True if a Clarabel solution's status is ``PrimalInfeasible`` (or ``Almost...``)."""
    import clarabel

    return sol.status in (clarabel.SolverStatus.PrimalInfeasible,
                          clarabel.SolverStatus.AlmostPrimalInfeasible)


def solve(P: Any, q: np.ndarray, A: Any, b: np.ndarray, blocks: Iterable[tuple[str, int]],
          tol: float = 1e-10, max_iter: int = 200) -> Any:
    """Build a ``clarabel.DefaultSolver`` for ``(P, q, A, b, C)`` and solve it once."""
    import clarabel

    return clarabel.DefaultSolver(P, np.asarray(q, dtype=float), A, b, cones(blocks),
                                  settings(tol, max_iter)).solve()


class Program:
    """Constraint rows ``s = b - A v in C`` collected by kind; solved for a linear objective.

    Rows are added in any order; :meth:`matrices` stacks the zero rows, then
    the nonnegative rows, then each second-order block.  A ``tag`` names rows
    whose dual multipliers :meth:`solve` returns (concatenated per tag).
    """

    def __init__(self, nv: int) -> None:
        self.nv = nv
        self.parts: dict[str, list[tuple[np.ndarray, np.ndarray, str | None]]] = {
            "zero": [], "nonneg": [], "soc": []}

    def add(self, kind: str, A: np.ndarray, b: np.ndarray | float = 0.0,
            tag: str | None = None) -> None:
        """Rows ``b - A v`` (A (r, nv)) in a ``kind`` cone (one block per ``"soc"`` call)."""
        A = np.atleast_2d(np.asarray(A, dtype=float))
        if A.shape[0] == 0:
            return
        bb = np.broadcast_to(np.asarray(b, dtype=float), (A.shape[0],)).copy()
        self.parts[kind].append((A, bb, tag))

    def matrices(self) -> tuple[Any, np.ndarray, Blocks, list[tuple[str | None, int, int]]]:
        """``(A (csc), b, blocks, tags)``; ``tags`` lists ``(tag, first row, end row)``."""
        rows, bs, blocks, tags = [], [], [], []
        r0 = 0

        def put(A: np.ndarray, b: np.ndarray, tag: str | None) -> None:
            nonlocal r0
            rows.append(A)
            bs.append(b)
            tags.append((tag, r0, r0 + A.shape[0]))
            r0 += A.shape[0]

        for kind in ("zero", "nonneg"):
            size = 0
            for A, b, tag in self.parts[kind]:
                put(A, b, tag)
                size += A.shape[0]
            if size:
                blocks.append((kind, size))
        for A, b, tag in self.parts["soc"]:
            put(A, b, tag)
            blocks.append(("soc", A.shape[0]))
        A = sp.csc_matrix(np.vstack(rows)) if rows else sp.csc_matrix((0, self.nv))
        return A, (np.concatenate(bs) if bs else np.zeros(0)), tuple(blocks), tags

    def solve(self, q: np.ndarray, what: str = "a force-closure subproblem"
              ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Minimise ``q . v``: ``(v, duals by tag)``; :class:`SolverError` if Clarabel fails."""
        A, b, blocks, tags = self.matrices()
        sol = solve(sp.csc_matrix((self.nv, self.nv)), q, A, b, blocks)
        if not solved(sol):
            raise SolverError(f"Clarabel could not solve {what} (status {sol.status})",
                              solver="clarabel", status=str(sol.status))
        z = np.asarray(sol.z)
        duals: dict[str, np.ndarray] = {}
        for tag, a, c in tags:
            if tag is not None:
                duals[tag] = np.concatenate([duals.get(tag, np.zeros(0)), z[a:c]])
        return np.asarray(sol.x), duals


class Support:
    """The support function ``sigma(c) = sup { c . v : s = b - A v in C }`` of a conic set.

    ``A`` (csc, r x nv) fixes the sparsity pattern, ``b`` (r,) and ``blocks``
    the cones; ``P`` (nv x nv, csc) defaults to zero (a quadratic term is
    allowed for layouts that carry one, e.g. auxiliary variables).  The solver
    is built at the first call and afterwards only updated (``c``, and
    optionally ``A``'s data in its pattern order and ``b``).

    Calling returns ``(sigma, z)``: ``sigma = max(-primal, -dual objective)``
    of ``min -c . v`` (so it is not under-estimated when the solver stops
    within tolerance) and the dual multipliers ``z`` (r,); ``(+inf, None)``
    if the program is unbounded or could not be solved.
    """

    def __init__(self, A: Any, b: np.ndarray, blocks: Iterable[tuple[str, int]],
                 P: Any = None, tol: float = 1e-10, max_iter: int = 200) -> None:
        self.A = sp.csc_matrix(A)
        self.b = np.asarray(b, dtype=float)
        self.blocks = tuple(blocks)
        nv = self.A.shape[1]
        self.P = sp.csc_matrix((nv, nv)) if P is None else P
        self.tol, self.max_iter = tol, max_iter
        self._solver: Any = None

    def __call__(self, c: np.ndarray, A_data: np.ndarray | None = None,
                 b: np.ndarray | None = None) -> tuple[float, np.ndarray | None]:
        q = -np.asarray(c, dtype=float)
        if self._solver is None:
            import clarabel

            A = self.A
            if A_data is not None:
                A = A.copy()
                A.data[:] = A_data
            self._solver = clarabel.DefaultSolver(
                self.P, q, A, self.b if b is None else b, cones(self.blocks),
                settings(self.tol, self.max_iter))
        else:
            upd: dict[str, np.ndarray] = {"q": q}
            if A_data is not None:
                upd["A"] = A_data
            if b is not None:
                upd["b"] = b
            self._solver.update(**upd)
        sol = self._solver.solve()
        if not solved(sol):
            return float("inf"), None
        return max(-float(sol.obj_val), -float(sol.obj_val_dual)), np.asarray(sol.z)
