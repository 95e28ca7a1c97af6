"""The closed forms (eqs. 4.12, 4.13, 4.15) vectorised over stacks of N grasps.

A hand Jacobian is block-diagonal by finger (eq. 3.48); the stacks are treated finger
block by finger block, in cache-sized chunks.  Where the compiled kernel is available
(:mod:`._closed_kernel`) contiguous float64 stacks go to it directly, four grasps per
vector, with the input checks done on the way (:func:`_kernel_direct`); NumPy is the
reference and the fallback.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import as_array, as_float_array
from ..errors import ShapeError
from . import _closed_kernel
from .closed_forms import _measure_in_image, _nonzero_sigma_max
from .ellipsoids import TaskEllipsoid, _check_space
from .performance import check_gamma, pm_from

__all__ = ["mu_t_batch", "mu_w_batch", "performance_measure_batch"]


def _fast_array(x: Any, name: str, shape: tuple, pattern: bool = False
                ) -> tuple[np.ndarray, np.ndarray | None]:
    """``as_array`` for large stacks: one pass over the data decides finiteness in the
    common case -- a sum, or with ``pattern=True`` the entrywise sum of squares over the
    stack, whose nonzero entries (shape[1:]) are returned too."""
    if type(x) is np.ndarray and x.dtype == np.float64:
        a = np.ascontiguousarray(x)
    else:
        a = np.ascontiguousarray(as_float_array(x, name))   # refuses complex, strings, None
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape,
                                                                           strict=False)):
        return as_array(x, name, shape), None    # raises the ShapeError
    with np.errstate(over="ignore", invalid="ignore"):
        if pattern:
            flat = a.reshape(a.shape[0], -1)
            sq = np.einsum("ni,ni->i", flat, flat).reshape(a.shape[1:])
            if np.all(np.isfinite(sq)):
                return a, sq != 0
        elif np.isfinite(a.sum()):
            return a, None
    return as_array(a, name, shape), None        # raises the NonFiniteError (or passes)


def _stack(G: Any, J_h: Any, d: int) -> tuple[np.ndarray, np.ndarray | None, Blocks]:
    """The checked stacks ``G`` (N, d, n) and ``J_h`` (N, n, m) (or None) and the finger
    blocks of ``J_h`` (:func:`_finger_blocks`), with two passes over the data."""
    Gs, _ = _fast_array(G, "G", (None, d, None))
    if 0 in Gs.shape:
        raise ShapeError("G", f"expected a stack (N, {d}, n) of at least one grasp with "
                              f"n >= 1 contact components, got shape {Gs.shape}")
    if J_h is None:
        return Gs, None, None
    Js, pat = _fast_array(J_h, "J_h", (Gs.shape[0], Gs.shape[2], None), pattern=True)
    if Js.shape[2] == 0:
        raise ShapeError("J_h", f"expected (N, n, m) with m >= 1 joints, got shape {Js.shape}")
    return Gs, Js, _finger_blocks(Js, pat)


def _kernel_direct(G: Any, J_h: Any, d: int, wt: TaskEllipsoid | None,
                   tt: TaskEllipsoid | None
                   ) -> tuple[np.ndarray | None, np.ndarray | None] | None:
    """:func:`_fast_closed` straight from the caller's arrays, or None (use the checked path).

    For C-contiguous float64 stacks ``G`` (N, d, n) and ``J_h`` (N, n, m) of the
    expected shapes, without the passes of :func:`_stack` over the data: ``J_h``'s finger
    blocks are read off the first grasps and the compiled kernel checks the stacks on its
    way through them (every entry finite, ``J_h`` zero outside those blocks).  Then the
    stack's blocks are those (the union of the patterns is inside them and contains the
    first grasps'), and the answer is :func:`_fast_closed`'s on the checked stacks; if the
    check fails, None, and the caller's validation names the offending argument.
    """
    if not _KERNEL or type(G) is not np.ndarray or type(J_h) is not np.ndarray \
            or G.dtype != np.float64 or J_h.dtype != np.float64 or G.ndim != 3 \
            or J_h.ndim != 3 or not G.flags.c_contiguous or not J_h.flags.c_contiguous \
            or G.shape[0] == 0 or G.shape[1] != d or J_h.shape[:2] != (G.shape[0], G.shape[2]) \
            or (wt is not None and not wt.centred) or (tt is not None and not tt.centred):
        return None
    head = J_h[:_HEAD].reshape(min(_HEAD, J_h.shape[0]), -1)
    with np.errstate(over="ignore", invalid="ignore"):
        sq = np.einsum("ni,ni->i", head, head)             # as _fast_array's pattern
    if not np.all(np.isfinite(sq)):
        return None
    blocks = _finger_blocks(J_h, (sq != 0).reshape(J_h.shape[1:]))
    sq_blocks = _square_blocks(blocks)
    if sq_blocks is None:
        return None
    R, C = sq_blocks
    res = _closed_kernel.closed_forms(G, J_h, R, C, None if wt is None else wt.A_inv,
                                      None if tt is None else tt.A.T, check=True)
    return None if res is None else _settle(res, G, J_h, blocks, R, C, wt, tt)


def _settle(res: tuple, Gs: np.ndarray, Js: np.ndarray, blocks: Blocks, R: np.ndarray,
            C: np.ndarray, wt: TaskEllipsoid | None, tt: TaskEllipsoid | None
            ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The kernel's ``(mu_t, mu_w, flagged)`` with the flagged grasps settled by the NumPy
    path (which raises where the input is at fault)."""
    mt, mw, bad = res
    if bad.size:
        rt, rw = _fast_closed_numpy(Gs[bad], Js[bad], blocks, R, C, wt, tt, bad)
        if mt is not None:
            mt[bad] = rt
        if mw is not None:
            mw[bad] = rw
    return mt, mw


def _idx(ix: np.ndarray) -> slice | np.ndarray:
    """A slice for a contiguous index run (no copy), else the index array."""
    if ix.size and np.all(np.diff(ix) == 1):
        return slice(int(ix[0]), int(ix[-1]) + 1)
    return ix


def _gram(M: np.ndarray) -> np.ndarray:
    """``M^T M`` for a stack (N, p, q), by broadcasting (fast for small q)."""
    if M.shape[-1] <= 3:
        return np.einsum("nki,nkj->nij", M, M)
    return np.swapaxes(M, 1, 2) @ M


_EPS = float(np.finfo(float).eps)
#: grasps per chunk of the vectorised closed forms: (6, 6, chunk) stacks stay in cache
_CHUNK = 4096
#: use the compiled kernel of the closed forms where it is available (False: NumPy only)
_KERNEL = True
#: grasps whose pattern of non-zeros gives the finger blocks on the kernel's direct path
_HEAD = 8


def _tridiag_soa(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Householder tridiagonalisation of symmetric stacks laid out as (p, p, C) (overwritten).

    Returns the diagonal ``d`` (p, C) and the squared off-diagonal ``e2`` (p-1, C).  The
    batch index is last, so every step is a handful of contiguous elementwise operations
    over all C matrices (no per-matrix LAPACK call); backward stable like LAPACK's
    ``dsytrd``: the eigenvalues of the result are those of ``S + E``, ``|E| ~ eps |S|``.
    """
    p = S.shape[0]
    d = np.empty((p,) + S.shape[2:])
    e2 = np.empty((p - 1,) + S.shape[2:])
    for k in range(p - 2):
        d[k] = S[k, k]
        x = S[k + 1:, k]                                  # (m, C)
        s2 = np.einsum("ic,ic->c", x, x)
        e2[k] = s2
        x0 = x[0]
        nrm = np.sqrt(s2)
        v = x.copy()                                      # x - alpha e1, alpha = -sign(x0)|x|
        v[0] += np.copysign(nrm, x0)
        vv = 2.0 * nrm * (nrm + np.abs(x0))               # |v|^2, without cancellation
        with np.errstate(divide="ignore"):
            beta = 2.0 / vv
        beta[vv == 0] = 0.0
        sub = S[k + 1:, k + 1:]
        q = sub[:, 0] * v[0]
        for j in range(1, sub.shape[0]):
            q += sub[:, j] * v[j]
        q *= beta
        w = q - (0.5 * beta * np.einsum("ic,ic->c", v, q)) * v
        for i in range(sub.shape[0]):                     # sub -= v w^T + w v^T
            sub[i] -= v[i] * w + w[i] * v
    if p >= 2:
        d[p - 2] = S[p - 2, p - 2]
        e2[p - 2] = S[p - 1, p - 2] ** 2
    d[p - 1] = S[p - 1, p - 1]
    return d, e2


def _laguerre_step(G: np.ndarray, H: np.ndarray, n: np.ndarray | float) -> np.ndarray:
    """Laguerre's step towards the largest root from above, for a degree-n factor with
    ``G = sum 1/(x - lam_i)``, ``H = sum 1/(x - lam_i)^2``; 0 once x is not above it."""
    disc = np.sqrt(np.maximum((n - 1.0) * (n * H - G * G), 0.0))
    s = n / (G + disc)
    return np.where((G > 0) & np.isfinite(s), s, 0.0)


def _laguerre_top(d: np.ndarray, e2: np.ndarray, x: np.ndarray, iters: int,
                  splits: list | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``iters`` Laguerre iterations for ``lambda_max`` of tridiag(d, e2), from x above it.

    ``p(x) = det(T - x I)`` is evaluated by the LDL^T (Sturm) recurrence
    ``q_k = d_k - x - e_{k-1}^2 / q_{k-1}`` with its first two derivatives, which is
    backward stable (no overflow, unlike the coefficients of ``p``).  For a real-rooted
    polynomial, Laguerre's iterates from above the largest root decrease monotonically to
    it, cubically for a simple root.  At ``e2 = 0`` the matrix splits and ``p`` factors;
    each factor gets its own step and the smallest is taken (still safe, and an exactly
    repeated eigenvalue across the split no longer slows the convergence down).
    ``splits[k]`` is the mask ``e2[k] == 0`` (None where no column splits), found once
    per call if not given.  Returns the iterate and the last step.
    """
    p = d.shape[0]
    if splits is None:
        splits = [m if m.any() else None for m in (e2 == 0)]
    tiny = np.finfo(float).tiny
    step = np.zeros_like(x)
    with np.errstate(all="ignore"):
        for _ in range(iters):
            q = d[0] - x
            q[q == 0] = -tiny
            r = -1.0 / q
            G = r.copy()
            H = r * r
            dq = np.full_like(x, -1.0)
            ddq = np.zeros_like(x)
            nseg: np.ndarray | None = None
            step = np.full_like(x, np.inf)
            for k in range(1, p):
                sp = splits[k - 1]
                if sp is not None:                        # T splits after row k-1
                    n = float(k) if nseg is None else nseg
                    step = np.minimum(step, np.where(sp, _laguerre_step(G, H, n), np.inf))
                    G[sp] = 0.0
                    H[sp] = 0.0
                    if nseg is None:
                        nseg = np.full_like(x, float(k))
                    nseg[sp] = 0.0
                eiq = e2[k - 1] / q
                r1 = dq / q
                ddq = eiq * (ddq - 2.0 * dq * r1) / q
                dq = eiq * r1 - 1.0
                q = d[k] - x - eiq
                q[q == 0] = -tiny
                r = dq / q
                G += r
                H += r * r - ddq / q
                if nseg is not None:
                    nseg += 1.0
            step = np.minimum(step, _laguerre_step(G, H, float(p) if nseg is None else nseg))
            x = x - step
    return x, step


def _eig_extreme_soa(S: np.ndarray, sign: np.ndarray | float, orig: Any = None
                     ) -> np.ndarray:
    """The largest (``sign = +1``) or smallest (``-1``) eigenvalue of each symmetric matrix
    of a stack (p, p, C) (S overwritten); ``sign`` is one number or one per column.

    ``orig`` (C, p, p), or a function returning the matrices of given columns, serves
    LAPACK on any that do not converge (None: they are rebuilt from ``S``'s copy).
    Accuracy: LAPACK's (``eps |S|`` absolute), checked against ``eigvalsh``.
    """
    if orig is None:
        orig = np.moveaxis(S, -1, 0).copy()
    d, e2 = _tridiag_soa(S)
    d *= sign                                    # lambda_min(T) = -lambda_max(-T)
    scale = np.sqrt(np.sum(d * d, axis=0) + 2.0 * np.sum(e2, axis=0))   # |S|_F
    # an off-diagonal below rounding level splits T (moves eigenvalues by <= eps |S|)
    e2[e2 <= (_EPS * scale) ** 2] = 0.0
    e = np.sqrt(e2)
    rad = np.zeros_like(d)
    rad[:-1] += e
    rad[1:] += e
    x0 = np.max(d + rad, axis=0)                 # Gershgorin: above every eigenvalue
    # a Gram matrix is PSD: |S|_F bounds lambda_max, 0 bounds -lambda_min (rounding aside:
    # starting at or just below the extreme root only returns that value)
    x0 = np.minimum(x0, np.where(np.asarray(sign) > 0, scale, 0.0))
    splits = [m if m.any() else None for m in (e2 == 0)]
    tol = 4.0 * _EPS
    floor = tol * scale
    x, step = _laguerre_top(d, e2, x0, 4, splits)
    act = np.flatnonzero(step > tol * np.abs(x) + floor)
    it = 4
    while act.size and it < 40:
        xa, sa = _laguerre_top(d[:, act], e2[:, act], x[act], 2,
                               [None if m is None else m[act] for m in splits])
        x[act] = xa
        act = act[sa > tol * np.abs(xa) + floor[act]]
        it += 2
    if act.size:                                 # pragma: no cover - a safety net
        w = np.linalg.eigvalsh(orig[act] if not callable(orig) else orig(act))
        sg = np.broadcast_to(sign, x.shape)[act]
        x[act] = np.where(sg > 0, w[:, -1], -w[:, 0])
    return x * sign


def _eig_extreme(S: np.ndarray, largest: bool = True) -> np.ndarray:
    """Largest (``largest=True``) or smallest eigenvalue of symmetric stacks (N, p, p): (N,).

    Equivalent to ``np.linalg.eigvalsh(S)[:, -1]`` (resp. ``[:, 0]``) to rounding, but
    faster on stacks of small matrices: batched Householder tridiagonalisation and
    Laguerre's iteration on the Sturm recurrence, in chunks of ``_CHUNK`` matrices laid
    out batch-last (:func:`_tridiag_soa`, :func:`_laguerre_top`).  ``bench/quality.py``
    measures it against NumPy's batched ``eigvalsh`` in the same run (1.5-2x on 10^5
    6 x 6 and 4 x 10^5 3 x 3 stacks, 1.2-1.5x on the closed forms end to end): it is kept
    while that holds.
    """
    N, p = S.shape[:2]
    if p == 1:
        return S[:, 0, 0].copy()
    out = np.empty(N)
    for i in range(0, N, _CHUNK):
        blk = S[i:i + _CHUNK]
        out[i:i + blk.shape[0]] = _eig_extreme_soa(
            np.ascontiguousarray(np.moveaxis(blk, 0, -1)), 1.0 if largest else -1.0, blk)
    return out


def _eigmax_sym(S: np.ndarray) -> np.ndarray:
    """Largest eigenvalue of symmetric stacks (N, p, p)."""
    return _eig_extreme(S, True)


def _inv_small(J: np.ndarray) -> np.ndarray:
    """Inverses of square stacks (N, p, p); adjugate formulas for p <= 3.

    Raises ``LinAlgError`` if a matrix is singular to working precision.
    """
    p = J.shape[-1]
    if p > 3:
        return np.linalg.inv(J)
    scale = np.max(np.abs(J), axis=(1, 2)) ** p
    if p == 1:
        det = J[:, 0, 0]
        inv = J.copy()
    elif p == 2:
        det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
        inv = np.empty_like(J)
        inv[:, 0, 0], inv[:, 1, 1] = J[:, 1, 1], J[:, 0, 0]
        inv[:, 0, 1], inv[:, 1, 0] = -J[:, 0, 1], -J[:, 1, 0]
    else:
        a, b, c = J[:, 0, 0], J[:, 0, 1], J[:, 0, 2]
        d, e, f = J[:, 1, 0], J[:, 1, 1], J[:, 1, 2]
        g, h, i = J[:, 2, 0], J[:, 2, 1], J[:, 2, 2]
        A_, B_, C_ = e * i - f * h, f * g - d * i, d * h - e * g
        det = a * A_ + b * B_ + c * C_
        inv = np.empty_like(J)
        inv[:, 0, 0], inv[:, 1, 0], inv[:, 2, 0] = A_, B_, C_
        inv[:, 0, 1], inv[:, 1, 1], inv[:, 2, 1] = c * h - b * i, a * i - c * g, b * g - a * h
        inv[:, 0, 2], inv[:, 1, 2], inv[:, 2, 2] = b * f - c * e, c * d - a * f, a * e - b * d
    if np.any(np.abs(det) <= 1e-13 * scale):
        raise np.linalg.LinAlgError("singular hand-Jacobian block")
    if p == 1:
        return 1.0 / inv
    inv /= det[:, None, None]
    return inv


Blocks = list[tuple[np.ndarray, np.ndarray]] | None


def _finger_blocks(Js: np.ndarray, pat: np.ndarray | None = None) -> Blocks:
    """Row/column index sets of ``J_h``'s diagonal blocks, common to the stack (N, n, m).

    A hand Jacobian is block-diagonal by finger (eq. 3.48); the blocks are the connected
    components of the rows-columns graph of the stack's non-zero pattern (``pat`` (n, m)
    if known).  None if some row is zero throughout (``J_h J_h^T`` singular) or there is
    a single block.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n, m = Js.shape[1:]
    if pat is None:
        pat = np.any(Js.reshape(Js.shape[0], n * m), axis=0).reshape(n, m)
    if not pat.any(axis=1).all():
        return None
    r, c = np.nonzero(pat)
    graph = coo_matrix((np.ones(r.size), (r, n + c)), shape=(n + m, n + m))
    k, lab = connected_components(graph, directed=False)
    blocks = []
    for b in range(k):
        rows = np.flatnonzero(lab[:n] == b)
        cols = np.flatnonzero(lab[n:] == b)
        if rows.size:
            blocks.append((rows, cols))
    return blocks if len(blocks) > 1 else None


def _stacked_blocks(Js: np.ndarray, blocks: Blocks) -> np.ndarray | None:
    """The finger blocks as one array (N, k, p, q) when they all have the same shape."""
    if blocks is None or len({(r.size, c.size) for r, c in blocks}) != 1:
        return None
    R = np.array([r for r, _ in blocks])
    C = np.array([c for _, c in blocks])
    return Js[:, R[:, :, None], C[:, None, :]]


def _square_blocks(blocks: Blocks) -> tuple[np.ndarray, np.ndarray] | None:
    """Row and column indices (k, p) of ``J_h``'s finger blocks if all are square p x p."""
    if blocks is None or len({(r.size, c.size) for r, c in blocks}) != 1 \
            or blocks[0][0].size != blocks[0][1].size:
        return None
    return np.array([r for r, _ in blocks]), np.array([c for _, c in blocks])


def _gram_soa(M: np.ndarray, A: np.ndarray | None = None, out: np.ndarray | None = None
              ) -> np.ndarray:
    """``A M M^T A^T`` (``A`` (p, p) fixed, None: the identity) for a stack laid out
    batch-last, M (p, q, C): (p, p, C), by rows; a diagonal ``A`` scales them in cache."""
    p = M.shape[0]
    S = np.empty((p, p) + M.shape[2:]) if out is None else out
    diag = A is None or np.count_nonzero(A - np.diag(np.diagonal(A))) == 0
    a = None if A is None else np.diagonal(A)
    for i in range(p):
        row = np.einsum("kc,jkc->jc", M[i], M[i:])
        if diag and a is not None:
            row *= (a[i] * a[i:])[:, None]
        S[i, i:] = row
        S[i + 1:, i] = row[1:]
    if not diag:
        S[...] = np.einsum("ij,jkc,lk->ilc", A, S, A)
    return S


def _sym3_max(a11: np.ndarray, a22: np.ndarray, a33: np.ndarray, a12: np.ndarray,
              a13: np.ndarray, a23: np.ndarray) -> np.ndarray:
    """Largest eigenvalue of symmetric 3 x 3 matrices from their six entries (each (...,)).

    The trigonometric solution of the characteristic cubic: with ``q = tr/3``, ``p^2 =
    |A - q I|_F^2 / 6`` and ``r = det((A - q I)/p) / 2`` in [-1, 1], ``lambda_max = q + 2 p
    cos(acos(r) / 3)``.  Its absolute error is ``~ eps |A|`` (near a double top
    eigenvalue, ``r -> 1``, the ``sqrt(eps)`` error of ``acos`` enters ``cos`` squared).
    """
    q = (a11 + a22 + a33) / 3.0
    b11, b22, b33 = a11 - q, a22 - q, a33 - q
    p1 = a12 * a12 + a13 * a13 + a23 * a23
    p = np.sqrt((b11 * b11 + b22 * b22 + b33 * b33 + 2.0 * p1) / 6.0)
    det = b11 * (b22 * b33 - a23 * a23) - a12 * (a12 * b33 - a23 * a13) \
        + a13 * (a12 * a23 - b22 * a13)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.clip(det / (2.0 * p ** 3), -1.0, 1.0)
    r = np.where(p > 0, r, 1.0)
    return q + 2.0 * p * np.cos(np.arccos(r) / 3.0)


def _block_sigma2_soa(Jb: np.ndarray) -> np.ndarray:
    """``sigma_max^2`` of square blocks laid out (k, p, p, C): (k, C) -- closed forms for
    p <= 3 (``lambda_max`` of ``J^T J``), the batched kernel beyond."""
    k, p = Jb.shape[:2]
    if p == 1:
        return Jb[:, 0, 0] ** 2
    cols = [Jb[:, :, j] for j in range(p)]                 # (k, p, C) each
    if p == 2:
        a11 = np.einsum("kic,kic->kc", cols[0], cols[0])
        a22 = np.einsum("kic,kic->kc", cols[1], cols[1])
        a12 = np.einsum("kic,kic->kc", cols[0], cols[1])
        h = 0.5 * (a11 + a22)
        return h + np.sqrt(0.25 * (a11 - a22) ** 2 + a12 * a12)
    if p == 3:
        ent = [np.einsum("kic,kic->kc", cols[i], cols[j])
               for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))]
        return _sym3_max(*ent)
    JtJ = np.einsum("kaic,kajc->ijkc", Jb, Jb).reshape(p, p, -1)
    return _eig_extreme_soa(np.ascontiguousarray(JtJ), 1.0).reshape(k, -1)


def _inv_soa(Jb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverses of square blocks laid out (k, p, p, C) and, per column, whether every
    block is invertible to working precision (``|det| > 1e-13 max|J|^p``); adjugates for
    p <= 3, ``np.linalg.inv`` beyond."""
    k, p = Jb.shape[:2]
    scale = np.max(np.abs(Jb), axis=(1, 2)) ** p
    if p > 3:
        A = np.moveaxis(Jb, -1, 1).reshape(-1, p, p)
        det = np.linalg.det(A).reshape(k, -1)
        ok = np.all(np.abs(det) > 1e-13 * scale, axis=0)
        inv = np.zeros_like(A)
        good = np.repeat(ok[None], k, axis=0).ravel()
        inv[good] = np.linalg.inv(A[good])
        return np.moveaxis(inv.reshape(k, -1, p, p), 1, -1), ok
    if p == 1:
        det = Jb[:, 0, 0]
        inv = np.ones_like(Jb)
    elif p == 2:
        det = Jb[:, 0, 0] * Jb[:, 1, 1] - Jb[:, 0, 1] * Jb[:, 1, 0]
        inv = np.empty_like(Jb)
        inv[:, 0, 0], inv[:, 1, 1] = Jb[:, 1, 1], Jb[:, 0, 0]
        inv[:, 0, 1], inv[:, 1, 0] = -Jb[:, 0, 1], -Jb[:, 1, 0]
    else:
        a, b, c = Jb[:, 0, 0], Jb[:, 0, 1], Jb[:, 0, 2]
        d, e, f = Jb[:, 1, 0], Jb[:, 1, 1], Jb[:, 1, 2]
        g, h, i = Jb[:, 2, 0], Jb[:, 2, 1], Jb[:, 2, 2]
        inv = np.empty_like(Jb)
        inv[:, 0, 0], inv[:, 1, 0], inv[:, 2, 0] = e * i - f * h, f * g - d * i, d * h - e * g
        det = a * inv[:, 0, 0] + b * inv[:, 1, 0] + c * inv[:, 2, 0]
        inv[:, 0, 1], inv[:, 1, 1], inv[:, 2, 1] = c * h - b * i, a * i - c * g, b * g - a * h
        inv[:, 0, 2], inv[:, 1, 2], inv[:, 2, 2] = b * f - c * e, c * d - a * f, a * e - b * d
    ok = np.all(np.abs(det) > 1e-13 * scale, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv /= det[:, None, None]
    return inv, ok


def _fast_closed(Gs: np.ndarray, Js: np.ndarray | None, blocks: Blocks,
                 wt: TaskEllipsoid | None, tt: TaskEllipsoid | None
                 ) -> tuple[np.ndarray | None, np.ndarray | None] | None:
    """``(mu_t, mu_w)`` (each (N,) or None if not asked) for a block-diagonal ``J_h`` of
    equal square finger blocks (eq. 3.48) and centred tasks; None if that does not apply.

    Per chunk of ``_CHUNK`` grasps, laid out batch-last (every step an elementwise
    operation over the chunk; no BLAS call, whose threads a busy machine starves):

    * ``mu_w = sigma_min(A^{-1} G) / sigma_max(J_h)`` (eq. 4.13): ``lambda_min`` of
      ``A^{-1} (G G^T) A^{-1}``, and ``sigma_max(J_h) = max_b sigma_max(J_b)``, in
      closed form for blocks of up to 3 joints (:func:`_sym3_max`);
    * ``mu_t = lambda_max(B^T G (J_h J_h^T)^{-1} G^T B)^{-1/2}`` (eq. 4.12), with
      ``G (J_h J_h^T)^{-1} G^T = sum_b N_b N_b^T``, ``N_b = G_b J_b^{-T}`` (3 x 3
      adjugates, no 12 x 12 solve).

    Both extreme eigenvalues come from one call of :func:`_eig_extreme_soa` (LAPACK's
    accuracy) on the two 6 x 6 stacks side by side.  A chunk with a singular finger block
    goes through the general path (pseudo-inverse).

    The same in C (:mod:`._closed_kernel`: Householder and Laguerre as above, four grasps
    per vector, the grasps outside the generic case one by one, adjugate or Gauss-Jordan
    block inverses) when it could be built and ``_KERNEL`` is true; the grasps it flags
    (a singular block, no convergence) take the NumPy path.
    """
    if Js is None or (wt is not None and not wt.centred) or \
            (tt is not None and not tt.centred):
        return None
    sq = _square_blocks(blocks)
    if sq is None:
        return None
    R, C = sq
    if _KERNEL:
        res = _closed_kernel.closed_forms(Gs, Js, R, C, None if wt is None else wt.A_inv,
                                          None if tt is None else tt.A.T)
        if res is not None:
            return _settle(res, Gs, Js, blocks, R, C, wt, tt)
    return _fast_closed_numpy(Gs, Js, blocks, R, C, wt, tt)


def _fast_closed_numpy(Gs: np.ndarray, Js: np.ndarray, blocks: Blocks, R: np.ndarray,
                       C: np.ndarray, wt: TaskEllipsoid | None, tt: TaskEllipsoid | None,
                       indices: np.ndarray | None = None
                       ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """:func:`_fast_closed` in NumPy, chunk by chunk (the reference of the kernel);
    ``indices``: the caller's grasp numbers of a selected stack (for error messages)."""
    k, p = R.shape
    N, d = Gs.shape[:2]
    mt = None if tt is None else np.empty(N)
    mw = None if wt is None else np.empty(N)
    for i in range(0, N, _CHUNK):
        sl = slice(i, min(i + _CHUNK, N))
        Gc, Jc = Gs[sl], Js[sl]
        c = Gc.shape[0]
        Gt = np.ascontiguousarray(Gc.transpose(1, 2, 0))            # (d, n, c)
        Jb = np.ascontiguousarray(Jc[:, R[:, :, None], C[:, None, :]].transpose(1, 2, 3, 0))
        ok = True
        srcs: list[tuple[np.ndarray, np.ndarray]] = []      # (rows, fixed factor) per stack
        signs: list[float] = []                             # -1: lambda_min, +1: lambda_max
        if wt is not None:
            srcs.append((Gt, wt.A_inv))
            signs.append(-1.0)
        if tt is not None:
            Jinv, good = _inv_soa(Jb)                                 # (k, p, p, c)
            ok = bool(np.all(good))
            if ok:                                                    # N_b = G_b J_b^{-T}
                Nb = np.einsum("jbsc,brsc->jbrc", Gt[:, R], Jinv).reshape(d, k * p, c)
                srcs.append((Nb, tt.A.T))
                signs.append(1.0)
        if srcs:
            S = np.empty((d, d, c * len(srcs)))
            for j, (rows, fac) in enumerate(srcs):
                _gram_soa(rows, fac, out=S[:, :, j * c:(j + 1) * c])
            sign = np.repeat(signs, c)

            def orig(cols: np.ndarray, srcs: list = srcs, c: int = c) -> np.ndarray:
                """The stacks' matrices at columns ``cols`` (LAPACK's safety net)."""
                out = []
                for col in cols:
                    rows, fac = srcs[col // c]
                    X = fac @ rows[:, :, col % c]
                    out.append(X @ X.T)
                return np.array(out)

            lam = _eig_extreme_soa(S, sign, orig)
        if wt is not None:
            s2 = _block_sigma2_soa(Jb).max(axis=0)
            s = _nonzero_sigma_max(np.sqrt(np.maximum(s2, 0.0)), "J_h", i, indices)
            mw[sl] = np.sqrt(np.maximum(lam[:c], 0.0)) / s
        if tt is not None:
            lt = lam[-c:] if ok else None
            if ok and np.all(np.isfinite(lt)) and np.all(lt > 0):
                mt[sl] = 1.0 / np.sqrt(lt)
            else:
                mt[sl] = _mu_t_stack(Gc, Jc, tt, blocks, False)
    return mt, mw


def _sigma_max_stack(Js: np.ndarray | None, N: int, blocks: Blocks) -> np.ndarray:
    if Js is None:
        return np.ones(N)
    stacked = _stacked_blocks(Js, blocks)
    if stacked is not None:                      # equal finger blocks: one pass for all
        k = stacked.shape[1]
        Jb = stacked.reshape((N * k,) + stacked.shape[2:])
        n, m = Jb.shape[1:]
        S = _gram(Jb) if m <= n else _gram(np.swapaxes(Jb, 1, 2))
        s = np.sqrt(np.maximum(_eigmax_sym(S), 0.0)).reshape(N, k).max(axis=1)
        parts = []
    else:
        parts = [(slice(None), slice(None))] if blocks is None else \
            [(_idx(r), _idx(c)) for r, c in blocks]
        s = np.zeros(N)
    for rows, cols in parts:
        Jb = Js[:, rows][:, :, cols]
        n, m = Jb.shape[1:]
        S = _gram(Jb) if m <= n else _gram(np.swapaxes(Jb, 1, 2))
        s = np.maximum(s, np.sqrt(np.maximum(_eigmax_sym(S), 0.0)))
    return _nonzero_sigma_max(s, "J_h")


def _mu_w_stack(Gs: np.ndarray, Js: np.ndarray | None, task: TaskEllipsoid,
                blocks: Blocks, fast: bool = True) -> np.ndarray:
    N = Gs.shape[0]
    if fast:
        res = _fast_closed(Gs, Js, blocks, task, None)
        if res is not None:
            assert res[1] is not None
            return res[1]
    smax = _sigma_max_stack(Js, N, blocks)
    if not task.centred:
        out = np.empty(N)
        for i in range(N):
            out[i] = _measure_in_image(Gs[i], task.A, task.centre, task.directions,
                                       task.weights, "mu_w", 1.0).value
        return out / smax
    M = task.A_inv @ Gs
    lam = _eig_extreme(M @ np.swapaxes(M, 1, 2), largest=False)
    return np.sqrt(np.maximum(lam, 0.0)) / smax


def _mu_t_stack(Gs: np.ndarray, Js: np.ndarray | None, task: TaskEllipsoid,
                blocks: Blocks, fast: bool = True) -> np.ndarray:
    N, d, n = Gs.shape
    if fast:
        res = _fast_closed(Gs, Js, blocks, None, task)
        if res is not None:
            assert res[0] is not None
            return res[0]
    T = np.swapaxes(Gs, 1, 2) @ task.A                      # G^T B, (N, n, d)
    if task.centred:
        try:
            if Js is None:
                S = np.swapaxes(T, 1, 2) @ T
            elif blocks is not None and all(r.size == c.size for r, c in blocks):
                # block-diagonal square J_h: J_h^{-1} is block-diagonal too
                Jinv = np.zeros((N, n, n))
                stacked = _stacked_blocks(Js, blocks)
                if stacked is not None:
                    k, p = stacked.shape[1:3]
                    inv = _inv_small(stacked.reshape(N * k, p, p)).reshape(N, k, p, p)
                    R = np.array([r for r, _ in blocks])
                    C = np.array([c for _, c in blocks])
                    Jinv[:, C[:, :, None], R[:, None, :]] = inv
                else:
                    for rows, cols in blocks:
                        Jinv[:, cols[:, None], rows[None, :]] = _inv_small(
                            Js[:, _idx(rows)][:, :, _idx(cols)])
                Mfull = Jinv @ T
                S = np.swapaxes(Mfull, 1, 2) @ Mfull
            elif Js.shape[1] == Js.shape[2]:
                M = np.linalg.solve(Js, T)
                S = np.swapaxes(M, 1, 2) @ M
            else:
                S = np.swapaxes(T, 1, 2) @ np.linalg.solve(Js @ np.swapaxes(Js, 1, 2), T)
            lam = _eig_extreme(S, largest=True)
            if np.all(np.isfinite(lam)) and np.all(lam > 0):
                return 1.0 / np.sqrt(lam)
        except np.linalg.LinAlgError:
            pass
    out = np.empty(N)
    for i in range(N):
        J = np.eye(n) if Js is None else Js[i]
        out[i] = _measure_in_image(J, T[i], Gs[i].T @ task.centre, task.directions,
                                   task.weights, "mu_t", 1.0).value
    return out


def _task_dim(task: Any) -> int:
    """The dimension of a task argument (0 for anything but a task: the check then says so)."""
    return task.dim if isinstance(task, TaskEllipsoid) else 0


def mu_w_batch(G: Any, J_h: Any, wrench_task: TaskEllipsoid) -> np.ndarray:
    """Closed-form ``mu_w`` (eq. 4.13) of N grasps at once: (N,).

    ``G`` (N, d, n), ``J_h`` (N, n, m) or None (identity).  ``mu_w = sigma_min(A^{-1} G) /
    sigma_max(J_h)`` (equivalent to eq. 4.13 for an invertible ``A``), by batched
    symmetric extreme eigenvalues (:func:`_eig_extreme`: batched tridiagonalisation and
    Laguerre's iteration, LAPACK's accuracy); a block-diagonal ``J_h`` (one block per
    finger, eq. 3.48) is treated block by block, in cache-sized chunks
    (:func:`_fast_closed`).  Tasks with a centre fall back to a per-grasp loop.  The
    task is solved at order one (:attr:`TaskEllipsoid.unit`) and the result divided by
    its scale, exactly.
    """
    task = _check_space(wrench_task, "wrench", "wrench_task", _task_dim(wrench_task))
    res = _kernel_direct(G, J_h, task.dim, task.unit, None)
    if res is not None and res[1] is not None:
        return res[1] / task.scale
    Gs, Js, blocks = _stack(G, J_h, task.dim)
    return _mu_w_stack(Gs, Js, task.unit, blocks) / task.scale


def mu_t_batch(G: Any, J_h: Any, twist_task: TaskEllipsoid) -> np.ndarray:
    """Closed-form ``mu_t`` (eq. 4.12) of N grasps at once: (N,).

    ``G`` (N, d, n), ``J_h`` (N, n, m) or None.  ``mu_t = lambda_max(B^T G (J_h J_h^T)^{-1}
    G^T B)^{-1/2}``; square ``J_h`` are solved directly (``|J_h^{-1} G^T B|``), finger by
    finger when ``J_h`` is block-diagonal (the same blocks across the stack).  Stacks
    with a singular ``J_h J_h^T`` (or a task with a centre) fall back to the exact
    per-grasp pseudo-inverse formula.
    """
    task = _check_space(twist_task, "twist", "twist_task", _task_dim(twist_task))
    res = _kernel_direct(G, J_h, task.dim, None, task.unit)
    if res is not None and res[0] is not None:
        return res[0] / task.scale
    Gs, Js, blocks = _stack(G, J_h, task.dim)
    return _mu_t_stack(Gs, Js, task.unit, blocks) / task.scale


def performance_measure_batch(G: Any, J_h: Any, wrench_task: TaskEllipsoid,
                              twist_task: TaskEllipsoid, gamma: float = 0.5
                              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(mu_t, mu_w, PM)`` (each (N,)) of N grasps by the closed forms (eqs. 4.12-4.15).

    >>> G = np.stack([np.array([[-1, 0, 1, 0], [0, -1, 0, 1], [0, -1, 0, -1.0]])] * 2)
    >>> from gforce.quality import planar_peg_in_hole
    >>> w, t = planar_peg_in_hole()
    >>> mt, mw, pm = performance_measure_batch(G, None, w, t)
    >>> bool(np.allclose(pm, np.sqrt(mt * mw)))
    True
    """
    g = check_gamma(gamma)
    wt = _check_space(wrench_task, "wrench", "wrench_task", _task_dim(wrench_task))
    tt = _check_space(twist_task, "twist", "twist_task", wt.dim)
    res = _kernel_direct(G, J_h, wt.dim, wt.unit, tt.unit)   # both in one pass
    if res is None:
        Gs, Js, blocks = _stack(G, J_h, wt.dim)
        res = _fast_closed(Gs, Js, blocks, wt.unit, tt.unit)
        if res is None:
            res = (_mu_t_stack(Gs, Js, tt.unit, blocks), _mu_w_stack(Gs, Js, wt.unit, blocks))
    mt, mw = res
    assert mt is not None and mw is not None
    mt, mw = mt / tt.scale, mw / wt.scale
    return mt, mw, pm_from(mt, mw, g)
