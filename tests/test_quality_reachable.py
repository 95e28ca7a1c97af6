"""Tests of gforce.quality.reachable: the closed-form support function of the reachable
wrench set ``W = G(K ∩ {phi(x) <= 1})`` against CVXPY, and its maximising forces."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from quality_helpers import cvx_force_set, random_grasp

from gforce.quality.reachable import _ReachableSet


@pytest.mark.parametrize("norm", ["l2", "l1", "linf"])
def test_support_function_against_cvxpy(norm):
    """h_W(y) = max {y . G x : x in K, phi(x) <= 1}, closed form vs an SOCP per direction."""
    rng = np.random.default_rng(40)
    for _ in range(4):
        g = random_grasp(rng)
        W = _ReachableSet(g, norm)
        x = cp.Variable(g.n)
        y = cp.Parameter(g.d)
        prob = cp.Problem(cp.Maximize(y @ (g.G @ x)), cvx_force_set(g, x, norm))
        Y = rng.normal(size=(5, g.d))
        h, X = W.support_points(Y)
        np.testing.assert_allclose(W.support(Y), h, rtol=1e-12, atol=1e-14)
        for yi, hi, xi in zip(Y, h, X, strict=True):
            y.value = yi
            prob.solve(solver=cp.CLARABEL)
            assert prob.status == cp.OPTIMAL
            assert hi == pytest.approx(prob.value, rel=1e-6, abs=1e-8)
            # the maximiser is admissible and attains the support value
            xf = W.expand(xi)
            assert yi @ (g.G @ xf) == pytest.approx(hi, rel=1e-9, abs=1e-12)
            o = g.offsets
            assert all(c.contains(xf[o[i]:o[i + 1]], 1e-9) for i, c in enumerate(g.cones))
            assert float(W.phi(xi[None])[0]) <= 1 + 1e-9
