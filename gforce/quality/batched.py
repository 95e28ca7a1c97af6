"""The closed forms (eqs. 4.12, 4.13, 4.15) vectorised over stacks of N grasps.

A hand Jacobian is block-diagonal by finger (eq. 3.48); the stacks are treated finger
block by finger block, in cache-sized chunks.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import as_array, as_float_array
from .closed_forms import _measure_in_image, _nonzero_sigma_max
from .ellipsoids import TaskEllipsoid, _check_space
from .performance import check_gamma, pm_from

__all__ = ["mu_t_batch", "mu_w_batch", "performance_measure_batch"]


def _fast_array(x: Any, name: str, shape: tuple) -> np.ndarray:
    """``as_array`` for large stacks: one summation decides finiteness in the common case."""
    if type(x) is np.ndarray and x.dtype == np.float64:
        a = np.ascontiguousarray(x)
    else:
        a = np.ascontiguousarray(as_float_array(x, name))   # refuses complex, strings, None
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape,
                                                                           strict=False)):
        return as_array(x, name, shape)          # raises the ShapeError
    with np.errstate(over="ignore", invalid="ignore"):
        if np.isfinite(a.sum()):
            return a
    return as_array(a, name, shape)              # raises the NonFiniteError (or passes)


def _stack(G: Any, J_h: Any, d: int) -> tuple[np.ndarray, np.ndarray | None]:
    Gs = _fast_array(G, "G", (None, d, None))
    if J_h is None:
        return Gs, None
    Js = _fast_array(J_h, "J_h", (Gs.shape[0], Gs.shape[2], None))
    return Gs, Js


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
        alpha = np.copysign(nrm, -x0)                     # the reflection maps x to alpha e1
        v = x.copy()
        v[0] -= alpha
        vv = 2.0 * nrm * (nrm + np.abs(x0))               # |v|^2, without cancellation
        beta = np.where(vv > 0, 2.0 / np.where(vv > 0, vv, 1.0), 0.0)
        sub = S[k + 1:, k + 1:]
        q = np.einsum("ijc,jc->ic", sub, v) * beta
        w = q - (0.5 * beta * np.einsum("ic,ic->c", v, q)) * v
        sub -= v[:, None] * w[None] + w[:, None] * v[None]
    if p >= 2:
        d[p - 2] = S[p - 2, p - 2]
        e2[p - 2] = S[p - 1, p - 2] ** 2
    d[p - 1] = S[p - 1, p - 1]
    return d, e2


def _laguerre_step(G: np.ndarray, H: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Laguerre's step towards the largest root from above, for a degree-n factor with
    ``G = sum 1/(x - lam_i)``, ``H = sum 1/(x - lam_i)^2``; 0 once x is not above it."""
    disc = np.sqrt(np.maximum((n - 1.0) * (n * H - G * G), 0.0))
    s = n / (G + disc)
    return np.where((G > 0) & np.isfinite(s), s, 0.0)


def _laguerre_top(d: np.ndarray, e2: np.ndarray, x: np.ndarray, iters: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """``iters`` Laguerre iterations for ``lambda_max`` of tridiag(d, e2), from x above it.

    ``p(x) = det(T - x I)`` is evaluated by the LDL^T (Sturm) recurrence
    ``q_k = d_k - x - e_{k-1}^2 / q_{k-1}`` with its first two derivatives, which is
    backward stable (no overflow, unlike the coefficients of ``p``).  For a real-rooted
    polynomial, Laguerre's iterates from above the largest root decrease monotonically to
    it, cubically for a simple root.  At ``e2 = 0`` the matrix splits and ``p`` factors;
    each factor gets its own step and the smallest is taken (still safe, and an exactly
    repeated eigenvalue across the split no longer slows the convergence down).
    Returns the iterate and the last step.
    """
    p = d.shape[0]
    tiny = np.finfo(float).tiny
    step = np.zeros_like(x)
    with np.errstate(all="ignore"):
        for _ in range(iters):
            q = d[0] - x
            q[q == 0] = -tiny
            dq = np.full_like(x, -1.0)
            ddq = np.zeros_like(x)
            r = dq / q
            G = r
            H = r * r
            nseg = np.ones_like(x)
            step = np.full_like(x, np.inf)
            for k in range(1, p):
                e = e2[k - 1]
                iq = 1.0 / q
                r1 = dq * iq
                split = e == 0
                if split.any():
                    step = np.minimum(step, np.where(split, _laguerre_step(G, H, nseg), np.inf))
                    G = np.where(split, 0.0, G)
                    H = np.where(split, 0.0, H)
                    nseg = np.where(split, 0.0, nseg)
                ndq = e * r1 * iq - 1.0
                ddq = e * (ddq - 2.0 * dq * r1) * (iq * iq)
                q = d[k] - x - e * iq
                q[q == 0] = -tiny
                dq = ndq
                r = dq / q
                G = G + r
                H = H + (r * r - ddq / q)
                nseg = nseg + 1.0
            step = np.minimum(step, _laguerre_step(G, H, nseg))
            x = x - step
    return x, step


def _eig_extreme_soa(S: np.ndarray, largest: bool, orig: np.ndarray) -> np.ndarray:
    """Largest (or smallest) eigenvalue of symmetric stacks (p, p, C) (S overwritten).

    ``orig`` (C, p, p) are the same matrices, for LAPACK on any that do not converge.
    Accuracy: LAPACK's (``eps |S|`` absolute), checked against ``eigvalsh``.
    """
    d, e2 = _tridiag_soa(S)
    if not largest:
        d = -d                                   # lambda_min(T) = -lambda_max(-T)
    scale = np.sqrt(np.sum(d * d, axis=0) + 2.0 * np.sum(e2, axis=0))   # |S|_F
    # an off-diagonal below rounding level splits T (moves eigenvalues by <= eps |S|)
    e2 = np.where(e2 <= (_EPS * scale) ** 2, 0.0, e2)
    e = np.sqrt(e2)
    rad = np.zeros_like(d)
    rad[:-1] += e
    rad[1:] += e
    x0 = np.max(d + rad, axis=0)                 # Gershgorin: above every eigenvalue
    # a Gram matrix is PSD: |S|_F bounds lambda_max, 0 bounds -lambda_min (rounding aside:
    # starting at or just below the extreme root only returns that value)
    x0 = np.minimum(x0, scale) if largest else np.minimum(x0, 0.0)
    tol = 4.0 * _EPS
    floor = tol * scale
    x, step = _laguerre_top(d, e2, x0, 4)
    act = np.flatnonzero(step > tol * np.abs(x) + floor)
    it = 4
    while act.size and it < 40:
        xa, sa = _laguerre_top(d[:, act], e2[:, act], x[act], 2)
        x[act] = xa
        act = act[sa > tol * np.abs(xa) + floor[act]]
        it += 2
    if act.size:                                 # pragma: no cover - a safety net
        w = np.linalg.eigvalsh(orig[act])
        x[act] = w[:, -1] if largest else -w[:, 0]
    return x if largest else -x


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
            np.ascontiguousarray(np.moveaxis(blk, 0, -1)), largest, blk)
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


def _finger_blocks(Js: np.ndarray) -> Blocks:
    """Row/column index sets of ``J_h``'s diagonal blocks, common to the stack (N, n, m).

    A hand Jacobian is block-diagonal by finger (eq. 3.48); the blocks are the connected
    components of the rows-columns graph of the stack's non-zero pattern.  None if some
    row is zero throughout (``J_h J_h^T`` singular) or there is a single block.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n, m = Js.shape[1:]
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


def _block_chunk(Js: np.ndarray, R: np.ndarray, C: np.ndarray) -> np.ndarray:
    """The finger blocks of a chunk of hand Jacobians, (c, k, p, p)."""
    k, p = R.shape
    out = np.empty((Js.shape[0], k, p, p))
    for b in range(k):
        rows, cols = _idx(R[b]), _idx(C[b])
        out[:, b] = Js[:, rows][:, :, cols] if isinstance(rows, np.ndarray) or \
            isinstance(cols, np.ndarray) else Js[:, rows, cols]
    return out


def _fast_closed(Gs: np.ndarray, Js: np.ndarray | None, blocks: Blocks,
                 wt: TaskEllipsoid | None, tt: TaskEllipsoid | None
                 ) -> tuple[np.ndarray | None, np.ndarray | None] | None:
    """``(mu_t, mu_w)`` (each (N,) or None if not asked) for a block-diagonal ``J_h`` of
    equal square finger blocks (eq. 3.48) and centred tasks; None if that does not apply.

    Per chunk of ``_CHUNK`` grasps, in cache:

    * ``mu_w = sigma_min(A^{-1} G) / sigma_max(J_h)`` (eq. 4.13): ``lambda_min`` of the
      6 x 6 Gram matrix ``A^{-1} G G^T A^{-1}``, and ``sigma_max(J_h) = max_b
      sigma_max(J_b)`` from the p x p Gram matrices of the blocks;
    * ``mu_t = lambda_max(B^T G (J_h J_h^T)^{-1} G^T B)^{-1/2}`` (eq. 4.12), with
      ``J_h^{-1} G^T B`` formed block by block (3 x 3 adjugates, no 12 x 12 solve):
      ``lambda_max(sum_b M_b^T M_b)``, ``M_b = J_b^{-1} (G^T B)_b``.

    The extreme eigenvalues come from :func:`_eig_extreme` (LAPACK's accuracy).  A chunk
    with a singular finger block goes through the general path (pseudo-inverse).
    """
    if Js is None or (wt is not None and not wt.centred) or \
            (tt is not None and not tt.centred):
        return None
    sq = _square_blocks(blocks)
    if sq is None:
        return None
    R, C = sq
    k, p = R.shape
    N = Gs.shape[0]
    mt = None if tt is None else np.empty(N)
    mw = None if wt is None else np.empty(N)
    Rf = _idx(R.ravel())
    for i in range(0, N, _CHUNK):
        sl = slice(i, min(i + _CHUNK, N))
        Gc = Gs[sl]
        c = Gc.shape[0]
        Jb = _block_chunk(Js[sl], R, C)
        if wt is not None:
            M = wt.A_inv @ Gc
            lw = _eig_extreme(M @ np.swapaxes(M, 1, 2), largest=False)
            s2 = _eig_extreme(_gram(Jb.reshape(c * k, p, p)), largest=True).reshape(c, k)
            s = _nonzero_sigma_max(np.sqrt(np.maximum(s2.max(axis=1), 0.0)), "J_h", i)
            mw[sl] = np.sqrt(np.maximum(lw, 0.0)) / s
        if tt is not None:
            T = np.swapaxes(Gc, 1, 2) @ tt.A                  # G^T B, (c, n, d)
            T4 = T[:, Rf].reshape(c, k, p, T.shape[2])
            try:
                Jinv = _inv_small(Jb.reshape(c * k, p, p)).reshape(c, k, p, p)
                Mt = (Jinv @ T4).reshape(c, k * p, T.shape[2])
                lam = _eig_extreme(np.swapaxes(Mt, 1, 2) @ Mt, largest=True)
                ok = bool(np.all(np.isfinite(lam)) and np.all(lam > 0))
            except np.linalg.LinAlgError:
                ok = False
            mt[sl] = 1.0 / np.sqrt(lam) if ok else _mu_t_stack(Gc, Js[sl], tt, blocks, False)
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
    Gs, Js = _stack(G, J_h, task.dim)
    return _mu_w_stack(Gs, Js, task.unit, None if Js is None else _finger_blocks(Js)) \
        / task.scale


def mu_t_batch(G: Any, J_h: Any, twist_task: TaskEllipsoid) -> np.ndarray:
    """Closed-form ``mu_t`` (eq. 4.12) of N grasps at once: (N,).

    ``G`` (N, d, n), ``J_h`` (N, n, m) or None.  ``mu_t = lambda_max(B^T G (J_h J_h^T)^{-1}
    G^T B)^{-1/2}``; square ``J_h`` are solved directly (``|J_h^{-1} G^T B|``), finger by
    finger when ``J_h`` is block-diagonal (the same blocks across the stack).  Stacks
    with a singular ``J_h J_h^T`` (or a task with a centre) fall back to the exact
    per-grasp pseudo-inverse formula.
    """
    task = _check_space(twist_task, "twist", "twist_task", _task_dim(twist_task))
    Gs, Js = _stack(G, J_h, task.dim)
    return _mu_t_stack(Gs, Js, task.unit, None if Js is None else _finger_blocks(Js)) \
        / task.scale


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
    Gs, Js = _stack(G, J_h, wt.dim)
    blocks = None if Js is None else _finger_blocks(Js)
    res = _fast_closed(Gs, Js, blocks, wt.unit, tt.unit)  # both in one pass over the chunks
    if res is not None and res[0] is not None and res[1] is not None:
        mt, mw = res
    else:
        mt = _mu_t_stack(Gs, Js, tt.unit, blocks)
        mw = _mu_w_stack(Gs, Js, wt.unit, blocks)
    mt, mw = mt / tt.scale, mw / wt.scale
    return mt, mw, pm_from(mt, mw, g)
