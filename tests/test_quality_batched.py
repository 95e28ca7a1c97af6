"""Tests of gforce.quality.batched: the closed forms vectorised over stacks of grasps."""

from __future__ import annotations

import numpy as np
import pytest
from quality_helpers import random_grasp, random_task

from gforce.quality import (
    TaskEllipsoid,
    mu_t,
    mu_t_batch,
    mu_w,
    mu_w_batch,
    performance_measure,
    performance_measure_batch,
)


def test_batched_closed_forms_equal_single():
    rng = np.random.default_rng(2)
    grasps = [random_grasp(rng, planar=False, models=["point"] * 4, k=4) for _ in range(30)]
    Gs = np.stack([g.G for g in grasps])
    fingers = np.zeros((30, 12, 12))                  # four 3-joint fingers (eq. 3.48)
    for f in range(4):
        fingers[:, 3 * f:3 * f + 3, 3 * f:3 * f + 3] = rng.normal(size=(30, 3, 3))
    uneven = np.zeros((30, 12, 12))                   # fingers of 2, 4 and 6 joints
    for a, b in ((0, 2), (2, 6), (6, 12)):
        uneven[:, a:b, a:b] = rng.normal(size=(30, b - a, b - a))
    for J in (rng.normal(size=(30, 12, 12)), rng.normal(size=(30, 12, 14)), fingers, uneven,
              None):
        wt, tt = random_task(rng, 6), random_task(rng, 6, space="twist")
        mt_b, mw_b, pm_b = performance_measure_batch(Gs, J, wt, tt, gamma=0.3)
        for i, g in enumerate(grasps):
            gi = g if J is None else g.with_hand_jacobian(J[i])
            pm = performance_measure(gi, wt, tt, 0.3)
            assert mt_b[i] == pytest.approx(pm.mu_t, rel=1e-10)
            assert mw_b[i] == pytest.approx(pm.mu_w_lower, rel=1e-10)
            assert pm_b[i] == pytest.approx(pm.value, rel=1e-10)
    # a task with a centre falls back to the exact per-grasp formula
    wc = random_task(rng, 6, centre=True)
    np.testing.assert_allclose(mu_w_batch(Gs, None, wc),
                               [mu_w(g, wc).value for g in grasps], rtol=1e-10)
    tc = random_task(rng, 6, centre=True, space="twist")
    np.testing.assert_allclose(mu_t_batch(Gs, None, tc),
                               [mu_t(g, tc).value for g in grasps], rtol=1e-10)


def test_batched_closed_forms_degenerate_finger_blocks():
    """Repeated singular values (scaled rotations), a singular finger, chunk boundaries."""
    from gforce.quality import batched as q

    rng = np.random.default_rng(21)
    grasps = [random_grasp(rng, planar=False, models=["point"] * 4, k=4) for _ in range(12)]
    N = q._CHUNK + 7                                  # more than one chunk
    idx = rng.integers(0, 12, size=N)
    Gs = np.stack([grasps[i].G for i in idx])
    J = np.zeros((N, 12, 12))
    for f in range(4):                                # blocks 2 R: sigma = (2, 2, 2)
        J[:, 3 * f:3 * f + 3, 3 * f:3 * f + 3] = 2.0 * np.linalg.qr(
            rng.normal(size=(N, 3, 3)))[0]
    J[5, 0:3, 0:3] = np.diag([1.0, 1.0, 0.0])         # a singular finger: pseudo-inverse path
    wt, tt = random_task(rng, 6), TaskEllipsoid(np.eye(6), space="twist")
    mt, mw, _ = performance_measure_batch(Gs, J, wt, tt)
    for i in list(range(8)) + [N - 3, N - 1]:
        gi = grasps[idx[i]].with_hand_jacobian(J[i])
        assert mt[i] == pytest.approx(mu_t(gi, tt).value, rel=1e-10, abs=1e-300)
        assert mw[i] == pytest.approx(mu_w(gi, wt).value, rel=1e-10)
    assert mt[5] == pytest.approx(mu_t(grasps[idx[5]].with_hand_jacobian(J[5]), tt).value,
                                  rel=1e-10, abs=1e-14)


def test_extreme_eigenvalue_kernel_matches_lapack():
    from gforce.quality.batched import _eig_extreme

    rng = np.random.default_rng(22)
    mats = []
    for p in (2, 3, 6, 12):
        X = rng.normal(size=(300, p, p + 3))
        mats.append(X @ np.swapaxes(X, 1, 2))               # random SPD
        Q = np.linalg.qr(rng.normal(size=(300, p, p)))[0]
        lam = np.sort(rng.choice([0.0, 1e-9, 1.0, 1.0, 3.0, 3.0], size=(300, p)), axis=1)
        mats.append((Q * lam[:, None, :]) @ np.swapaxes(Q, 1, 2))   # repeated, singular
        mats.append(np.tile(np.diag(np.linspace(1, 2, p)), (5, 1, 1)))  # already diagonal
        mats.append(np.tile(np.eye(p), (5, 1, 1)))
    for S in mats:
        ref = np.linalg.eigvalsh(S)
        scale = np.linalg.norm(S, axis=(1, 2))
        for largest, col in ((True, -1), (False, 0)):
            got = _eig_extreme(S, largest)
            assert np.all(np.abs(got - ref[:, col]) <= 1e-13 * scale + 1e-300)



def test_compiled_kernel_equals_numpy_path(monkeypatch):
    """The C kernel of the block-diagonal closed forms against the NumPy path (and both
    against LAPACK's per-grasp formula): dense and diagonal tasks, a singular finger and
    a zero finger block (flagged, settled by the NumPy path), 2- and 3-joint fingers."""
    from gforce.quality import _closed_kernel, batched

    if _closed_kernel.kernel() is None:
        pytest.skip("no C compiler: the NumPy path is the only one")
    rng = np.random.default_rng(23)
    grasps = [random_grasp(rng, planar=False, models=["point"] * 4, k=4) for _ in range(40)]
    Gs = np.stack([g.G for g in grasps])
    for p in (3, 2):
        J = np.zeros((40, 12, 12))
        for f in range(12 // p):
            J[:, p * f:p * f + p, p * f:p * f + p] = rng.normal(size=(40, p, p))
        J[3, 0:p, 0:p] = 0.0
        J[3, 0, 0] = 1.0                              # singular finger
        for wt, tt in ((random_task(rng, 6), random_task(rng, 6, space="twist")),
                       (TaskEllipsoid.from_axes(np.eye(6), [1, 1, 2, .3, .3, .2]),
                        TaskEllipsoid(np.eye(6), space="twist"))):
            got = performance_measure_batch(Gs, J, wt, tt)
            monkeypatch.setattr(batched, "_KERNEL", False)
            ref = performance_measure_batch(Gs, J, wt, tt)
            monkeypatch.setattr(batched, "_KERNEL", True)
            for a, b in zip(got, ref, strict=True):
                np.testing.assert_allclose(a, b, rtol=1e-12)
            for i in (0, 3, 17):
                pm = performance_measure(grasps[i].with_hand_jacobian(J[i]), wt, tt)
                assert got[0][i] == pytest.approx(pm.mu_t, rel=1e-10)
                assert got[1][i] == pytest.approx(pm.mu_w_lower, rel=1e-10)
    mt, mw, bad = _closed_kernel.closed_forms(Gs, np.ascontiguousarray(J), *batched._square_blocks(
        batched._finger_blocks(J)), None, np.eye(6))
    assert mw is None and 3 in bad                   # the singular finger is flagged


def test_without_the_kernel_the_numpy_path_answers(monkeypatch):
    from gforce.quality import _closed_kernel

    rng = np.random.default_rng(24)
    Gs = np.stack([random_grasp(rng, planar=False, models=["point"] * 4, k=4).G
                   for _ in range(10)])
    J = np.zeros((10, 12, 12))
    for f in range(4):
        J[:, 3 * f:3 * f + 3, 3 * f:3 * f + 3] = rng.normal(size=(10, 3, 3))
    wt, tt = random_task(rng, 6), random_task(rng, 6, space="twist")
    got = performance_measure_batch(Gs, J, wt, tt)
    monkeypatch.setitem(_closed_kernel._STATE, "lib", None)       # as without a compiler
    assert _closed_kernel.closed_forms(Gs, J, np.zeros((4, 3), int), np.zeros((4, 3), int),
                                       None, None) is None
    ref = performance_measure_batch(Gs, J, wt, tt)
    for a, b in zip(got, ref, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12)


@pytest.mark.parametrize("G_shape, J_shape", [((0, 6, 12), (0, 12, 12)), ((3, 6, 0), (3, 0, 12)),
                                              ((3, 6, 12), (3, 12, 0)), ((0, 6, 12), None)])
def test_empty_stacks_are_named_shape_errors(G_shape, J_shape):
    """No grasp, no contact component or no joint: a ShapeError naming G or J_h, from
    every batched measure (not numpy's reshape error)."""
    from gforce.errors import ShapeError

    rng = np.random.default_rng(5)
    wt, tt = random_task(rng, 6), random_task(rng, 6, space="twist")
    G = rng.normal(size=G_shape)
    J = None if J_shape is None else rng.normal(size=J_shape)
    name = "J_h" if G_shape[0] and G_shape[2] else "G"
    for call in (lambda: mu_w_batch(G, J, wt), lambda: mu_t_batch(G, J, tt),
                 lambda: performance_measure_batch(G, J, wt, tt)):
        with pytest.raises(ShapeError, match=name):
            call()
