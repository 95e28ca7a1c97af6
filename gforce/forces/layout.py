"""The canonical conic form of a force problem, with a sparsity pattern fixed at build time.

Every exact-cone backend (and the linearised one, with pyramids) consumes the
same standard form -- Clarabel's convention::

    minimise    1/2 z^T P z + q^T z
    subject to  s = b - A z  in  C = C_1 x ... x C_p

with ``z = (x, aux)``: the ``n`` contact-force components, then ``aux`` --
nothing (``min_norm``, ``track``), the margin ``t`` (``max_margin``) or the
bound ``s`` on the normal forces (``min_max_normal``).  ``C`` is, in order,

``("zero", d + n_r)``   ``G x = w`` (unless ``wrench=False``) and ``N^T x = 0``;
``("nonneg", r)``       linear cone rows (frictionless, planar, product soft
                        fingers' ``|m_n| <= gamma f_n``, or every row of the
                        pyramids), then ``f_n >= f_min``, ``f_n <= f_max``,
                        ``J^T x <= tau_max - tau0``, ``-J^T x <= tau0 - tau_min``,
                        the budget ``sum f_n <= budget``, ``t >= 0``, and
                        ``f_n,i - s <= 0``;
``("soc", 3 | 4)``      one second-order cone per contact with friction
                        (first entry the bound), ``C_i (x_i - (delta + t) e_n)``.

The CSC pattern of ``A`` (and ``P``) never changes; :meth:`ConicLayout.fill`
writes one tick's numbers into fresh ``A.data`` / ``b`` / ``q`` arrays:
``G`` and ``w`` into the wrench rows, ``N^T`` into the range rows, ``+-J^T``
and ``tau0`` into the torque rows, ``-W x_ref`` into ``q`` (``track``).
Every entry of those dense blocks is in the pattern, zero or not.

>>> import numpy as np
>>> from gforce.grasp import Grasp
>>> from gforce.forces.problem import ForceProblem
>>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.5)
>>> lay = ForceProblem.from_grasp(g, "min_norm").layout()
>>> lay.n_var, lay.n_rows, lay.cones
(6, 12, (('zero', 6), ('soc', 3), ('soc', 3)))
>>> q, A_data, b = lay.fill(ForceProblem.from_grasp(g, "min_norm").tick(g.G, np.zeros(6)))
>>> A_data.shape == lay.A.data.shape
True
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from ..conic_forms import conic_form, pyramid_form

__all__ = ["ConicLayout"]


class ConicLayout:
    """``(P, q, A, b, cones)`` of a :class:`~gforce.forces.problem.ForceProblem`.

    Attributes
    ----------
    problem:
        The problem it was built from.
    edges:
        None (exact cones) or the pyramid edge count used.
    objective:
        The objective encoded in ``P`` and ``q`` (``"feasibility"``: ``P = 0, q = 0``).
    n_x, n_var, n_rows:
        Force components, variables (``n_x`` + aux), constraint rows.
    aux:
        None, ``"t"`` or ``"s"``; index ``n_x`` in ``z`` when present.
    P:
        (n_var, n_var) upper-triangular CSC, constant.
    A:
        (n_rows, n_var) CSC with the fixed pattern; its ``data`` holds the
        constant entries and zeros where per-tick numbers go.
    b_base, q_base:
        Constant parts of ``b`` (n_rows,) and ``q`` (n_var,).
    cones:
        ``(kind, size)`` per cone, ``kind`` in ``"zero"``, ``"nonneg"``, ``"soc"``.
    n_eq:
        Rows of the zero cone (the first rows).
    wrench_rows, range_rows, torque_rows:
        ``slice`` objects of those rows in ``A``/``b``.
    row_contact:
        (n_rows,) contact index of each cone / normal-limit row, -1 elsewhere.
    rows, cols:
        (nnz,) the pattern's row and column of each ``A.data`` entry.
    """

    def __init__(self, problem: Any, *, edges: int | None, wrench: bool = True,
                 objective: str = "track") -> None:
        p = problem
        self.problem = p
        self.edges = edges
        self.objective = objective
        n, d, k, m = p.n, p.d, p.k, p.m
        normals = p.normals
        self.n_x = n
        self.aux = {"max_margin": "t", "min_max_normal": "s"}.get(objective)
        self.n_var = n + (1 if self.aux else 0)
        a = n  # aux column

        rows: list[int] = []
        cols: list[int] = []
        vals: list[float] = []
        b: list[float] = []
        rc: list[int] = []

        def add(r: int, c: int, v: float) -> int:
            rows.append(r)
            cols.append(c)
            vals.append(v)
            return len(rows) - 1

        def dense_block(r0: int, rows: int) -> np.ndarray:
            """``rows`` dense rows over all n columns from row r0 (numbers filled per tick);
            returns the (rows, n) indices of their entries in the CSC data."""
            idx = np.empty((rows, n), dtype=int)
            for i in range(rows):
                for j in range(n):
                    idx[i, j] = add(r0 + i, j, 0.0)
            b.extend([0.0] * rows)
            rc.extend([-1] * rows)
            return idx

        r = 0
        # --- zero cone: G x = w, N^T x = 0 -------------------------------
        if wrench:
            g_idx = dense_block(r, d)
            self.wrench_rows = slice(r, r + d)
            r += d
        else:
            g_idx = None
            self.wrench_rows = slice(r, r)
        nr = p.n_range
        n_idx = dense_block(r, nr)
        self.range_rows = slice(r, r + nr)
        r += nr
        self.n_eq = r

        # --- the cone rows of every contact ------------------------------
        form = conic_form(p.cones) if edges is None else pyramid_form(p.cones, edges)
        delta = p.margin
        lin_blocks, soc_blocks = [], []
        r0 = 0
        for kind, size in form.blocks:
            blk = (form.A[r0:r0 + size], int(form.row_contact[r0]))
            (soc_blocks if kind == "soc" else lin_blocks).append(blk)
            r0 += size

        def add_cone_rows(C: np.ndarray, i: int) -> None:
            nonlocal r
            en = C[:, normals[i]]          # C e_n
            for row in range(C.shape[0]):
                for j in np.flatnonzero(C[row]):
                    add(r, int(j), -float(C[row, j]))
                if self.aux == "t" and en[row] != 0.0:
                    add(r, a, float(en[row]))
                b.append(-delta * float(en[row]))
                rc.append(i)
                r += 1

        nonneg_start = r
        for C, i in lin_blocks:
            add_cone_rows(C, i)
        if p.f_min is not None:
            for i in range(k):
                add(r, int(normals[i]), -1.0)
                b.append(-float(p.f_min[i]))
                rc.append(i)
                r += 1
        if p.f_max is not None:
            for i in range(k):
                add(r, int(normals[i]), 1.0)
                b.append(float(p.f_max[i]))
                rc.append(i)
                r += 1
        t_start = r
        jp_idx = jm_idx = None
        if p.tau_max is not None:
            jp_idx = dense_block(r, m)
            self._tmax_rows = slice(r, r + m)
            r += m
        if p.tau_min is not None:
            jm_idx = dense_block(r, m)
            self._tmin_rows = slice(r, r + m)
            r += m
        self.torque_rows = slice(t_start, r)
        if p.budget is not None:
            for i in range(k):
                add(r, int(normals[i]), 1.0)
            b.append(float(p.budget))
            rc.append(-1)
            r += 1
        if self.aux == "t":
            add(r, a, -1.0)
            b.append(0.0)
            rc.append(-1)
            r += 1
        if self.aux == "s":
            for i in range(k):
                add(r, int(normals[i]), 1.0)
                add(r, a, -1.0)
                b.append(0.0)
                rc.append(i)
                r += 1
        n_nonneg = r - nonneg_start
        cones: list[tuple[str, int]] = []
        if self.n_eq:
            cones.append(("zero", self.n_eq))
        if n_nonneg:
            cones.append(("nonneg", n_nonneg))
        for C, i in soc_blocks:
            add_cone_rows(C, i)
            cones.append(("soc", C.shape[0]))
        self.cones = tuple(cones)
        self.n_rows = r

        # --- CSC with a fixed pattern --------------------------------------
        R = np.array(rows, dtype=int)
        Cc = np.array(cols, dtype=int)
        order = np.lexsort((R, Cc))
        pos = np.empty(len(order), dtype=int)
        pos[order] = np.arange(len(order))
        indptr = np.zeros(self.n_var + 1, dtype=np.int64)
        np.add.at(indptr, Cc + 1, 1)
        indptr = np.cumsum(indptr)
        self.A = sp.csc_matrix((np.array(vals)[order], R[order].astype(np.int64), indptr),
                               shape=(self.n_rows, self.n_var))
        self.rows = R[order]
        self.cols = Cc[order]
        self._g_pos = None if g_idx is None else pos[g_idx]
        self._n_pos = pos[n_idx] if nr else None
        self._jp_pos = None if jp_idx is None else pos[jp_idx]
        self._jm_pos = None if jm_idx is None else pos[jm_idx]
        self.b_base = np.array(b, dtype=float)
        self.row_contact = np.array(rc, dtype=int)

        # --- objective -------------------------------------------------------
        q = np.zeros(self.n_var)
        if objective in ("min_norm", "track"):
            pd = p.weights.copy()
        elif objective in ("max_margin", "min_max_normal") and p.regularization > 0:
            pd = np.full(n, p.regularization)
        else:
            pd = np.zeros(0)
        if self.aux == "t":
            q[a] = -1.0
        elif self.aux == "s":
            q[a] = 1.0
        np_ = pd.size
        self.P = sp.csc_matrix((pd, np.arange(np_, dtype=np.int64),
                                np.concatenate([np.arange(np_ + 1),
                                                np.full(self.n_var - np_, np_)]).astype(np.int64)),
                               shape=(self.n_var, self.n_var))
        self.q_base = q
        self._track = objective == "track"
        self._dense_base: np.ndarray | None = None
        self._neg_w = -p.weights

    # -- per tick ----------------------------------------------------------
    def fill(self, tick: Any, out: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, A_data, b)`` for one :class:`~gforce.forces.problem.TickData`.

        ``A_data`` (nnz,) is aligned with ``self.A``'s pattern; all three are new
        arrays, unless ``out`` (arrays from a previous call, owned by the caller)
        is given: then only the per-tick entries are written into them in place.
        """
        if out is None:
            q, A, b = self.q_base.copy(), self.A.data.copy(), self.b_base.copy()
        else:
            q, A, b = out
        if self._g_pos is not None:
            A[self._g_pos] = tick.G
            b[self.wrench_rows] = tick.w
        if self._n_pos is not None:
            A[self._n_pos] = tick.N.T
        if self._jp_pos is not None:
            A[self._jp_pos] = tick.J_h.T
            b[self._tmax_rows] = self.problem.tau_max - tick.tau0
        if self._jm_pos is not None:
            A[self._jm_pos] = -tick.J_h.T
            b[self._tmin_rows] = tick.tau0 - self.problem.tau_min
        if self._track:
            np.multiply(self._neg_w, tick.x_ref, out=q[:self.n_x])
        return q, A, b

    def fill_dense(self, tick: Any, out: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, A, b)`` for one tick with ``A`` dense (n_rows, n_var), C-ordered.

        The constant part of ``A`` is densified once; per tick only the
        ``G``, ``N^T`` and ``+-J^T`` blocks are written (for dense QP solvers).
        With ``out`` (arrays from a previous call, owned by the caller) the
        per-tick entries are written into them in place and they are returned.
        """
        if out is None:
            base = self._dense_base
            if base is None:
                base = self._dense_base = self.dense_A(self.A.data)
            q, A, b = self.q_base.copy(), base.copy(), self.b_base.copy()
        else:
            q, A, b = out
        n = self.n_x
        if self._g_pos is not None:
            A[self.wrench_rows, :n] = tick.G
            b[self.wrench_rows] = tick.w
        if self._n_pos is not None:
            A[self.range_rows, :n] = tick.N.T
        if self._jp_pos is not None:
            A[self._tmax_rows, :n] = tick.J_h.T
            b[self._tmax_rows] = self.problem.tau_max - tick.tau0
        if self._jm_pos is not None:
            A[self._tmin_rows, :n] = -tick.J_h.T
            b[self._tmin_rows] = tick.tau0 - self.problem.tau_min
        if self._track:
            np.multiply(self._neg_w, tick.x_ref, out=q[:n])
        return q, A, b

    def dense_A(self, A_data: np.ndarray) -> np.ndarray:
        """``A`` as a dense (n_rows, n_var) array from a ``fill``'s ``A_data``."""
        out = np.zeros((self.n_rows, self.n_var))
        out[self.rows, self.cols] = A_data
        return out

    def __repr__(self) -> str:
        return (f"ConicLayout({self.objective}, n_var={self.n_var}, n_rows={self.n_rows}, "
                f"nnz={self.A.nnz}, cones={self.cones})")
