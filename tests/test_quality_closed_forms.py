"""Tests of gforce.quality.closed_forms: mu_t, mu_w by Prop. 4.1 (eqs. 4.12, 4.13) and the
trust-region formula for ellipsoids with a centre."""

from __future__ import annotations

import numpy as np
import pytest
from quality_helpers import random_grasp, random_task

from gforce.errors import ZeroHandJacobian
from gforce.grasp import Grasp
from gforce.quality import TaskEllipsoid, max_norm_on_ellipsoid, mu_t, mu_w, mu_w_batch


def test_closed_forms_match_eqs_4_12_and_4_13():
    rng = np.random.default_rng(1)
    for _ in range(20):
        g = random_grasp(rng, planar=False, models=["point"] * 4, k=4)
        J = rng.normal(size=(g.n, g.n + 2))
        gr = g.with_hand_jacobian(J)
        wt = random_task(rng, 6)
        tt = random_task(rng, 6, space="twist")
        B, A, G = tt.A, wt.A, g.G
        S = B.T @ G @ np.linalg.inv(J @ J.T) @ G.T @ B
        ref_t = np.linalg.eigvalsh(S).max() ** -0.5
        ref_w = np.linalg.eigvalsh(A.T @ np.linalg.inv(G @ G.T) @ A).max() ** -0.5 \
            / np.linalg.norm(J, 2)
        mt, mw = mu_t(gr, tt), mu_w(gr, wt)
        assert mt.value == pytest.approx(ref_t, rel=1e-9)
        assert mw.value == pytest.approx(ref_w, rel=1e-9)
        # beta_i = delta_i^{-1} <G^T U_i, (J J^T)^{-1} G^T U_i>^{-1/2}
        Ui, di = tt.directions, tt.weights
        beta = [(GtU @ np.linalg.solve(J @ J.T, GtU)) ** -0.5 / di[i]
                for i, GtU in enumerate((G.T @ Ui).T)]
        np.testing.assert_allclose(mt.per_direction, beta, rtol=1e-9)
        assert np.all(mt.per_direction >= mt.value * (1 - 1e-12))
        assert float(mt) == mt.value


def test_max_norm_on_ellipsoid_against_sampling():
    rng = np.random.default_rng(3)
    for trial in range(30):
        p, q = rng.integers(2, 6, size=2)
        M = rng.normal(size=(p, q))
        if trial % 3 == 0:                       # a repeated top singular value (hard case)
            U, s, Vt = np.linalg.svd(M, full_matrices=False)
            s[:2] = s[0]
            M = (U * s) @ Vt
        m0 = rng.normal(size=p) * (0 if trial % 5 == 0 else 1)
        X = rng.normal(size=(20000, q))
        X /= np.linalg.norm(X, axis=1, keepdims=True)
        sampled = np.linalg.norm(m0 + X @ M.T, axis=1).max()
        exact = max_norm_on_ellipsoid(m0, M)
        assert sampled <= exact * (1 + 1e-9)
        assert exact <= sampled * 1.02


def test_dual_relation_of_section_4_2_2():
    """Unit task balls, fixed G: mu_t ~ sigma_min(J_h), mu_w ~ 1/sigma_max(J_h)."""
    rng = np.random.default_rng(4)
    g = random_grasp(rng, planar=False, models=["point"] * 4, k=4, mu=0.8)
    unit_w, unit_t = TaskEllipsoid(np.eye(6)), TaskEllipsoid(np.eye(6))
    R = np.linalg.qr(rng.normal(size=(12, 12)))[0]
    base_t = mu_t(g, unit_t).value
    base_w = mu_w(g, unit_w).value
    base_c = mu_w(g, unit_w, with_cones=True, rtol=1e-3)
    for s in (0.5, 2.0, 7.0):
        gj = g.with_hand_jacobian(s * R)
        assert mu_t(gj, unit_t).value == pytest.approx(s * base_t, rel=1e-9)
        assert mu_w(gj, unit_w).value == pytest.approx(base_w / s, rel=1e-9)
        bc = mu_w(gj, unit_w, with_cones=True, rtol=1e-3)
        assert bc.lower == pytest.approx(base_c.lower / s, rel=1e-9)
        assert bc.upper == pytest.approx(base_c.upper / s, rel=1e-9)
    # holding J_h and varying G: mu_w ~ sigma_min(G), mu_t ~ 1/sigma_max(G)
    Gs = Grasp(3.0 * g.G, g.J_h, g.cones, g.planar, g.positions, g.rotations)
    assert mu_w(Gs, unit_w).value == pytest.approx(3.0 * base_w, rel=1e-9)
    assert mu_t(Gs, unit_t).value == pytest.approx(base_t / 3.0, rel=1e-9)


def test_mu_t_rank_deficient_hand_jacobian():
    g = Grasp.from_contacts([[1, 0], [-1, 0]], [[1, 0], [-1, 0]], "point", 0.5, planar=True)
    tw = TaskEllipsoid(np.eye(3), space="twist")
    flat = g.with_hand_jacobian(np.diag([1.0, 1.0, 1.0, 0.0]))
    assert mu_t(flat, tw).value == 0.0
    # a twist ellipsoid with a centre: exact, never above the centred value
    tc = TaskEllipsoid(np.eye(3), centre=[0.1, 0.0, 0.0], space="twist")
    assert 0 < mu_t(g, tc).value < mu_t(g, tw).value



def test_zero_hand_jacobian_is_one_error_everywhere():
    """mu_w divides by sigma_max(J_h): closed form, bracket and both batched paths refuse 0."""
    g = Grasp.from_contacts([[1, 0], [-1, 0]], [[1, 0], [-1, 0]], "point", 0.5, planar=True)
    w = TaskEllipsoid(np.eye(3))
    flat = g.with_hand_jacobian(np.zeros((4, 4)))
    for with_cones in (False, True):
        with pytest.raises(ZeroHandJacobian, match="hand Jacobian is zero") as info:
            mu_w(flat, w, with_cones=with_cones)
        assert info.value.argument == "grasp.J_h" and info.value.index is None
    G = np.stack([g.G] * 5)
    fingers = np.stack([np.eye(4)] * 5)               # two 2-joint fingers: the fast path
    fingers[3] = 0.0
    dense = np.stack([np.eye(4) + 0.1] * 5)           # one block: the general path
    dense[2] = 0.0
    for J, bad in ((fingers, 3), (dense, 2)):
        with pytest.raises(ZeroHandJacobian, match="hand Jacobian is zero") as info:
            mu_w_batch(G, J, w)
        assert info.value.argument == "J_h" and info.value.index == bad
