"""Tests of the private Clarabel helper gforce._conic against CVXPY models of the same sets."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from gforce import _conic
from gforce.errors import SolverError


def _random_set(rng: np.random.Generator, nv: int = 4):
    """{v : |v|_inf <= r, ||v[1:]|| <= v[0] + a}: box and shifted Lorentz cone rows."""
    p = _conic.Program(nv)
    p.add("nonneg", np.vstack([np.eye(nv), -np.eye(nv)]), rng.uniform(0.5, 2.0, 2 * nv))
    soc = -np.eye(nv)
    p.add("soc", soc, np.r_[rng.uniform(0.1, 1.0), np.zeros(nv - 1)])
    return p


def _cvx_support(p: _conic.Program, c: np.ndarray, b: np.ndarray | None = None) -> float:
    A, b0, blocks, _ = p.matrices()
    b = b0 if b is None else b
    A = A.toarray()
    v = cp.Variable(p.nv)
    cons, r0 = [], 0
    for kind, size in blocks:
        s = b[r0:r0 + size] - A[r0:r0 + size] @ v
        cons.append(s == 0 if kind == "zero" else s >= 0 if kind == "nonneg"
                    else cp.SOC(s[0], s[1:]))
        r0 += size
    prob = cp.Problem(cp.Maximize(c @ v), cons)
    prob.solve(solver=cp.CLARABEL)
    return float(prob.value)


def test_support_matches_cvxpy_and_updates_in_place():
    rng = np.random.default_rng(3)
    p = _random_set(rng)
    A, b, blocks, _ = p.matrices()
    sup = _conic.Support(A, b, blocks)
    for k in range(5):
        c = rng.normal(size=p.nv)
        bk = b if k < 2 else b * rng.uniform(0.5, 1.5, b.size)   # new numbers, same pattern
        val, z = sup(c, None, None if k < 2 else bk)
        assert val == pytest.approx(_cvx_support(p, c, bk), abs=1e-7)
        assert z is not None and z.shape == b.shape
    # a direction along which the set is unbounded: +inf, no multipliers
    q = _conic.Program(2)
    q.add("nonneg", -np.eye(2), 0.0)                                # the quadrant v >= 0
    assert _conic.Support(*q.matrices()[:3])(np.ones(2)) == (float("inf"), None)


def test_program_duals_and_failure():
    p = _conic.Program(2)
    p.add("zero", np.array([[1.0, 1.0]]), 1.0, tag="sum")            # v_1 + v_2 = 1
    p.add("nonneg", -np.eye(2), 0.0)
    x, duals = p.solve(np.array([1.0, 2.0]))
    assert np.allclose(x, [1.0, 0.0], atol=1e-7)
    # stationarity: q + A^T z = 0 on the free direction: z_sum = -1 (the cheaper price)
    assert duals["sum"] == pytest.approx([-1.0], abs=1e-7)
    bad = _conic.Program(1)
    bad.add("nonneg", np.array([[1.0], [-1.0]]), [-1.0, -1.0])       # v <= -1 and v >= 1
    with pytest.raises(SolverError, match="could not solve a test program"):
        bad.solve(np.zeros(1), "a test program")


def test_settings_keep_the_pattern():
    s = _conic.settings(tol=1e-9, max_iter=50)
    assert (s.presolve_enable, s.input_sparse_dropzeros, s.tol_feas, s.max_iter) == (
        False, False, 1e-9, 50)
