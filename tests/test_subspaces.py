"""Tests of gforce.subspaces against SciPy's independent null_space / orth."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import null_space, orth

from gforce.errors import SingularContactGeometry
from gforce.subspaces import left_null_basis, null_basis, numerical_rank, range_basis


def _same_span(A: np.ndarray, B: np.ndarray) -> bool:
    """Orthonormal A and B span the same subspace (equal projectors)."""
    return A.shape == B.shape and np.allclose(A @ A.T, B @ B.T, atol=1e-10)


def _random_rank(rng: np.random.Generator, r: int, n: int, rank: int) -> np.ndarray:
    return rng.normal(size=(r, rank)) @ rng.normal(size=(rank, n))


@pytest.mark.parametrize("shape", [(4, 4), (6, 9), (9, 6), (3, 1), (1, 5)])
def test_bases_match_scipy_on_rank_deficient_matrices(shape):
    rng = np.random.default_rng(sum(shape))
    r, n = shape
    for rank in range(min(shape) + 1):
        A = _random_rank(rng, r, n, rank) if rank else np.zeros(shape)
        N, R, L = null_basis(A), range_basis(A), left_null_basis(A)
        assert (N.shape, R.shape, L.shape) == ((n, n - rank), (r, rank), (r, r - rank))
        for Q in (N, R, L):
            assert np.allclose(Q.T @ Q, np.eye(Q.shape[1]), atol=1e-12)
        assert np.allclose(A @ N, 0, atol=1e-10) and np.allclose(L.T @ A, 0, atol=1e-10)
        assert _same_span(N, null_space(A, rcond=1e-9))
        assert _same_span(L, null_space(A.T, rcond=1e-9))
        if rank:
            assert _same_span(R, orth(A, rcond=1e-9))
        # R(A) and N(A^T) together are all of R^r
        assert np.allclose(np.hstack([R, L]) @ np.hstack([R, L]).T, np.eye(r), atol=1e-10)


def test_empty_and_zero_matrices():
    assert null_basis(np.zeros((0, 3))).shape == (3, 3)
    assert range_basis(np.zeros((3, 0))).shape == (3, 0)
    assert np.array_equal(left_null_basis(np.zeros((3, 0))), np.eye(3))
    assert numerical_rank(np.zeros(0)) == 0 and numerical_rank(np.zeros(3)) == 0
    assert numerical_rank(np.array([1.0, 1e-8, 1e-10])) == 2


def test_left_null_basis_checks_a_structural_rank():
    J = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    assert left_null_basis(J, rank=2).shape == (3, 1)
    with pytest.raises(SingularContactGeometry, match="numerical rank 1 differs from the "
                                                      "structural rank 2"):
        left_null_basis(np.array([[1.0, 1.0], [1.0, 1.0], [0.0, 0.0]]), rank=2)
