"""The compiled closed-form kernel's fast paths (gforce.quality._closed_kernel.c) against the
NumPy reference of gforce.quality.batched: the vector lanes, their scalar fallback, every
build variant, and the direct path that checks the input inside the kernel."""

from __future__ import annotations

import numpy as np
import pytest
from quality_helpers import random_grasp, random_task

from gforce import _cbuild
from gforce.errors import NonFiniteError
from gforce.quality import (
    TaskEllipsoid,
    _closed_kernel,
    batched,
    mu_t_batch,
    mu_w_batch,
    performance_measure,
    performance_measure_batch,
)


def _kernel_or_skip() -> None:
    if _closed_kernel.kernel() is None:
        pytest.skip("no C compiler: the NumPy path is the only one")


def _stack(rng: np.random.Generator, N: int, planar: bool, p: int
           ) -> tuple[list, np.ndarray, np.ndarray]:
    """N grasps (4 contacts spatial, 3 planar) and a block-diagonal J_h of p-joint fingers."""
    k = 3 if planar else 4
    grasps = [random_grasp(rng, planar=planar, models=["point"] * k, k=k) for _ in range(N)]
    Gs = np.stack([g.G for g in grasps])
    n = Gs.shape[2]
    J = np.zeros((N, n, n))
    for f in range(n // p):
        J[:, p * f:p * f + p, p * f:p * f + p] = rng.normal(size=(N, p, p)) + 2 * np.eye(p)
    return grasps, Gs, J


def _numpy_path(monkeypatch, *args) -> tuple:
    monkeypatch.setattr(batched, "_KERNEL", False)
    try:
        return performance_measure_batch(*args)
    finally:
        monkeypatch.setattr(batched, "_KERNEL", True)


@pytest.fixture(scope="module")
def builds(tmp_path_factory) -> dict:
    """The kernel as built by default, for the compiler's target only, and scalar only."""
    _kernel_or_skip()
    libs = {"default": _closed_kernel.kernel()}
    for name, extra in (("no-clones", ("-DGF_NO_CLONES",)), ("scalar", ("-DGF_NO_VEC",))):
        lib, _ = _cbuild.build_library(
            _closed_kernel._source(), component="quality-test", abi=_closed_kernel._ABI,
            lib_name=_closed_kernel._LIB, flags=(*_cbuild.DEFAULT_FLAGS, *extra),
            cache_dir=tmp_path_factory.mktemp(name), check=_closed_kernel._check)
        libs[name] = lib
    return libs


@pytest.mark.parametrize("planar, p", [(False, 3), (False, 2), (True, 3), (True, 2)])
def test_every_build_equals_the_numpy_path(builds, monkeypatch, planar, p):
    """Vector lanes (SIMD clones or not) and the scalar code agree with the NumPy path, on a
    stack that is not a multiple of the lane count, with dense and diagonal tasks."""
    rng = np.random.default_rng(31 + p + 10 * planar)
    N = 4 * 9 + 3
    grasps, Gs, J = _stack(rng, N, planar, p)
    d = Gs.shape[1]
    for wt, tt in ((random_task(rng, d), random_task(rng, d, space="twist")),
                   (TaskEllipsoid.from_axes(np.eye(d), rng.uniform(0.5, 2, d)),
                    TaskEllipsoid(np.eye(d), space="twist"))):
        ref = _numpy_path(monkeypatch, Gs, J, wt, tt)
        for name, lib in builds.items():
            monkeypatch.setitem(_closed_kernel._STATE, "lib", lib)
            got = performance_measure_batch(Gs, J, wt, tt)
            for a, b in zip(got, ref, strict=True):
                np.testing.assert_allclose(a, b, rtol=1e-12, err_msg=name)
        pm = performance_measure(grasps[N - 1].with_hand_jacobian(J[N - 1]), wt, tt)
        assert got[0][N - 1] == pytest.approx(pm.mu_t, rel=1e-10)
        assert got[1][N - 1] == pytest.approx(pm.mu_w_lower, rel=1e-10)


def test_degenerate_lanes_beside_generic_ones(builds, monkeypatch):
    """Within one group of lanes: a finger with a repeated singular value (a split
    tridiagonal matrix), a singular finger and a zero finger (flagged to the NumPy path)
    next to generic grasps; each build flags the same and answers the same."""
    rng = np.random.default_rng(32)
    grasps, Gs, J = _stack(rng, 16, False, 3)
    J[1, 3:6, 3:6] = 1.5 * np.linalg.qr(rng.normal(size=(3, 3)))[0]   # sigma = (1.5,) * 3
    J[2, 0:3, 0:3] = np.diag([1.0, 2.0, 0.0])                       # singular finger
    J[6, 6:9, 6:9] = np.diag([3.0, 1.0, 1.0])                       # diagonal: splits
    wt, tt = random_task(rng, 6), random_task(rng, 6, space="twist")
    ref = _numpy_path(monkeypatch, Gs, J, wt, tt)
    flagged = {}
    for name, lib in builds.items():
        monkeypatch.setitem(_closed_kernel._STATE, "lib", lib)
        got = performance_measure_batch(Gs, J, wt, tt)
        for a, b in zip(got, ref, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, err_msg=name)
        R, C = batched._square_blocks(batched._finger_blocks(J))
        flagged[name] = set(_closed_kernel.closed_forms(Gs, J, R, C, wt.unit.A_inv,
                                                        tt.unit.A.T)[2])
    assert flagged["default"] == flagged["no-clones"] == flagged["scalar"] == {2}
    for i in (0, 1, 2, 6):
        pm = performance_measure(grasps[i].with_hand_jacobian(J[i]), wt, tt)
        assert ref[0][i] == pytest.approx(pm.mu_t, rel=1e-10)
        assert ref[1][i] == pytest.approx(pm.mu_w_lower, rel=1e-10)


def test_direct_path_reads_blocks_off_the_head_and_checks_the_rest(monkeypatch):
    """The blocks come from the first grasps; a later grasp that couples two fingers (even
    by an entry whose square underflows) sends the stack through the checked path, with
    the NumPy path's answer."""
    _kernel_or_skip()
    stacked = []                  # the checked path's calls (the direct path makes none)
    real_stack = batched._stack
    monkeypatch.setattr(batched, "_stack", lambda *a: stacked.append(1) or real_stack(*a))
    rng = np.random.default_rng(33)
    N = batched._HEAD + 21
    grasps, Gs, J = _stack(rng, N, False, 3)
    wt, tt = random_task(rng, 6), random_task(rng, 6, space="twist")
    for value in (0.7, 1e-200):
        Jc = J.copy()
        Jc[N - 2, 0, 5] = value                       # fingers 1 and 2 of grasp N - 2
        stacked.clear()
        got = performance_measure_batch(Gs, Jc, wt, tt)
        assert stacked, "a coupled grasp must send the stack through the checked path"
        ref = _numpy_path(monkeypatch, Gs, Jc, wt, tt)
        for a, b in zip(got, ref, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12)
        pm = performance_measure(grasps[N - 2].with_hand_jacobian(Jc[N - 2]), wt, tt)
        assert got[0][N - 2] == pytest.approx(pm.mu_t, rel=1e-10)
        assert got[1][N - 2] == pytest.approx(pm.mu_w_lower, rel=1e-10)
    # mu_w_batch and mu_t_batch take the direct path too, with the same answers
    stacked.clear()
    got = performance_measure_batch(Gs, J, wt, tt)
    np.testing.assert_allclose(mu_t_batch(Gs, J, tt), got[0], rtol=1e-12)
    np.testing.assert_allclose(mu_w_batch(Gs, J, wt), got[1], rtol=1e-12)
    assert not stacked, "a clean contiguous stack must take the direct path"
    # non-contiguous, float32 and list input: the checked path, the same answers
    J32 = J.astype(np.float32)
    want32 = performance_measure_batch(Gs, J32.astype(float), wt, tt)
    for Gx, Jx, want in ((np.asfortranarray(Gs), J, got), (Gs, J32, want32),
                         (Gs.tolist(), J[:, ::-1][:, ::-1], got)):
        stacked.clear()
        res = performance_measure_batch(Gx, Jx, wt, tt)
        assert stacked, "this input must take the checked path"
        for a, b in zip(res, want, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12)


@pytest.mark.parametrize("where", ["G", "J_h block", "J_h elsewhere"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_direct_path_refuses_non_finite_input_late_in_the_stack(where, bad):
    _kernel_or_skip()
    rng = np.random.default_rng(34)
    N = batched._HEAD + 13
    _, Gs, J = _stack(rng, N, False, 3)
    wt, tt = random_task(rng, 6), random_task(rng, 6, space="twist")
    if where == "G":
        Gs[N - 1, 2, 7] = bad
    elif where == "J_h block":
        J[N - 1, 4, 4] = bad
    else:
        J[N - 1, 4, 9] = bad
    name = "G" if where == "G" else "J_h"
    for call in (lambda: performance_measure_batch(Gs, J, wt, tt),
                 lambda: mu_w_batch(Gs, J, wt), lambda: mu_t_batch(Gs, J, tt)):
        with pytest.raises(NonFiniteError, match=name):
            call()
