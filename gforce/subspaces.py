"""Orthonormal bases of a matrix's fundamental subspaces, by the SVD.

The grasp's subspaces are all of this kind: the internal forces
``eta(G) = N(G)`` (eq. 3.63), the internal motions ``eta(J_h) = N(J_h)``
(eq. 3.64), the forces the joints can apply ``R(J_h)`` and the forces they
cannot feel ``N(J_h^T)`` (``x in R(J_h)`` iff ``N^T x = 0``, the range
constraint of Cor. 3.1 and of the force problems).  One function per
subspace, shared by :mod:`gforce.grasp`, :mod:`gforce.closure` and
:mod:`gforce.forces`.

The numerical rank counts singular values above ``max(rtol, max(r, n) eps)``
times the largest one (none when the largest is 0).

>>> import numpy as np
>>> J = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])        # R(J) = the xy-plane
>>> left_null_basis(J).round(12).tolist(), range_basis(J).shape, null_basis(J).shape
([[0.0], [0.0], [1.0]], (3, 2), (2, 0))
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._validate import as_int, as_matrix, as_real, check_finite
from .errors import SingularContactGeometry

__all__ = ["RANK_RTOL", "numerical_rank", "null_basis", "range_basis", "left_null_basis"]

#: Default relative tolerance of the numerical rank.
RANK_RTOL = 1e-9
_EPS = float(np.finfo(float).eps)


def _matrix(A: Any) -> np.ndarray:
    """A finite real 2-D array (a float64 array passes through with one finiteness test)."""
    if type(A) is np.ndarray and A.dtype == np.float64 and A.ndim == 2:
        if not np.isfinite(A).all():
            check_finite(A, "A")
        return A
    return as_matrix(A, "A")


def _rtol(rtol: Any) -> float:
    return rtol if type(rtol) is float and 0.0 <= rtol < 1.0 else as_real(
        rtol, "rtol", lo=0.0, hi=1.0, hi_open=True)


def numerical_rank(s: np.ndarray, rtol: float = RANK_RTOL, shape: tuple[int, ...] = ()) -> int:
    """Number of singular values ``s`` (descending) above ``max(rtol, max(shape) eps) s[0]``."""
    if s.size == 0 or not s[0] > 0.0:
        return 0
    tol = max(rtol, max(shape, default=0) * _EPS) * s[0]
    return int(np.sum(s > tol))


def null_basis(A: np.ndarray, rtol: float = RANK_RTOL) -> np.ndarray:
    """Orthonormal basis (n, n - rank) of the null space ``N(A)`` of ``A`` (r, n)."""
    A = _matrix(A)
    rtol = _rtol(rtol)
    n = A.shape[1]
    if A.shape[0] == 0:
        return np.eye(n)
    _, s, Vt = np.linalg.svd(A, full_matrices=True)
    return Vt[numerical_rank(s, rtol, A.shape):].T.copy()


def range_basis(A: np.ndarray, rtol: float = RANK_RTOL) -> np.ndarray:
    """Orthonormal basis (r, rank) of the range ``R(A)`` of ``A`` (r, n)."""
    A = _matrix(A)
    rtol = _rtol(rtol)
    if A.shape[1] == 0:
        return np.zeros((A.shape[0], 0))
    U, s, _ = np.linalg.svd(A, full_matrices=False)
    return U[:, :numerical_rank(s, rtol, A.shape)].copy()


def left_null_basis(A: np.ndarray, rtol: float = RANK_RTOL, rank: int | None = None
                    ) -> np.ndarray:
    """Orthonormal basis ``N`` (r, r - rank) of the left null space ``N(A^T)`` of ``A`` (r, n).

    For the hand Jacobian ``J_h`` (n, m) (eq. 3.48) these are the contact forces
    the joints cannot feel: ``x in R(J_h)`` iff ``N^T x = 0``; empty (n, 0) when
    ``J_h`` has full row rank.  With ``rank`` given, the numerical rank must
    equal it (a structure built for that rank), else
    :class:`~gforce.errors.SingularContactGeometry` is raised naming both
    ranks and the singular values.
    """
    A = _matrix(A)
    rtol = _rtol(rtol)
    if rank is not None:
        rank = as_int(rank, "rank", lo=0)
    r_rows = A.shape[0]
    if A.shape[1] == 0:
        s = np.zeros(0)
        U = np.eye(r_rows)
    else:
        U, s, _ = np.linalg.svd(A, full_matrices=True)
    r = numerical_rank(s, rtol, A.shape)
    if rank is not None and r != rank:
        raise SingularContactGeometry(
            f"J_h: numerical rank {r} differs from the structural rank {rank} it was built "
            f"with (a hand singularity changes the range constraint x in R(J_h)); singular "
            f"values {np.round(s, 12).tolist()}")
    return U[:, r:]
