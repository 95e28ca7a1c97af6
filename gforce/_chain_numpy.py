"""The NumPy engine of :class:`gforce.chain.Chain`: the reference the compiled kernel
(:mod:`gforce._chain_kernel`) is tested against (to 1e-12).

Small pure functions on the chain's precomputed structure, every link handled in one
vectorised operation, all in base (spatial) coordinates (thesis §2.3-2.4):

* :func:`forward_pass` -- product of exponentials (eq. 2.28) and the spatial joint
  twists ``xi_i'(q)`` (Algorithm 2.1, eqs. 2.32-2.36);
* :func:`spatial_jacobian_dot` -- ``d/dt xi_i'`` along ``dq`` (eq. 2.26);
* :func:`spatial_link_inertias` -- ``G_i^s(q)``;
* :func:`composite_mass_matrix` -- ``M(q)`` (eq. 2.62) by composite rigid bodies;
* :func:`newton_euler` -- the recursive Newton-Euler pass (eqs. 2.44-2.56).

Shapes: ``n`` joints; twists ``(v, w)``, wrenches ``(f, m)``; SI units.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "cross_rows",
    "inv_adjoint_apply",
    "forward_pass",
    "spatial_jacobian_dot",
    "spatial_link_inertias",
    "composite_mass_matrix",
    "newton_euler",
    "tool_wrench_in_base",
    "HAT9",
    "AD36",
]

#: ``hat(c) = reshape(c @ HAT9, (3, 3))`` for ``c`` of shape (..., 3).
HAT9 = np.zeros((3, 9))
for _k, (_i, _j, _s) in enumerate(
    [(1, 2, -1.0), (2, 1, 1.0), (2, 0, -1.0), (0, 2, 1.0), (0, 1, -1.0), (1, 0, 1.0)]
):
    HAT9[_k // 2, 3 * _i + _j] = _s
del _k, _i, _j, _s

#: ``ad_xi = reshape(xi @ AD36, (6, 6))`` for ``xi = (v, w)`` of shape (..., 6):
#: ``ad_xi = [[hat(w), hat(v)], [0, hat(w)]]``.
AD36 = np.zeros((6, 36))
for _k in range(3):
    _h = HAT9[_k].reshape(3, 3)
    _blk = np.zeros((6, 6))
    _blk[:3, 3:] = _h
    AD36[_k] = _blk.ravel()
    _blk = np.zeros((6, 6))
    _blk[:3, :3] = _h
    _blk[3:, 3:] = _h
    AD36[3 + _k] = _blk.ravel()
del _k, _h, _blk


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product ``a_k x b_k`` of (k, 3) arrays, as ``hat(a_k) b_k``
    (a few times cheaper than ``np.cross`` for small k).

    >>> cross_rows(np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]])).tolist()
    [[0.0, 0.0, 1.0]]
    """
    k = a.shape[0]
    return ((a @ HAT9).reshape(k, 3, 3) @ b[:, :, None])[:, :, 0]


def inv_adjoint_apply(g: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``Ad_{g^-1} X`` (6, k) for twists stacked as the columns of ``X`` (6, k) and a
    rigid motion ``g`` (4, 4): ``(R^T (v - p x w), R^T w)``."""
    Rt = g[:3, :3].T
    P = (g[:3, 3] @ HAT9).reshape(3, 3)
    out = np.empty(X.shape)
    W = X[3:]
    np.matmul(Rt, W, out=out[3:])
    np.matmul(Rt, X[:3] - P @ W, out=out[:3])
    return out


def forward_pass(q: np.ndarray, coef0: np.ndarray, B: np.ndarray, E0: np.ndarray,
                 T0: np.ndarray, VW: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(T, Jsr)``: ``T`` (n + 1, 4, 4) with ``T[i] = exp(xi_1 q_1) ... exp(xi_i q_i)``
    (eq. 2.28) and the spatial joint twists ``Jsr`` (n, 6), row ``i`` =
    ``Ad_{T[i]} xi_i = (R v + p x R w, R w)`` (Algorithm 2.1).

    ``q`` (n,) rad or m; the structure: ``coef0`` (n, 1, 4) (rows ``(1, ., ., .)``),
    ``B`` (n, 4, 12) the exponential's coefficients in ``(1, sin q, 1 - cos q, q)``,
    ``E0`` (n, 4, 4) and ``T0`` (n + 1, 4, 4) templates (bottom rows, ``T0[0] = I``),
    ``VW`` (n, 3, 2) the twists' ``(v, w)`` as columns.
    """
    n = q.shape[0]
    coef = coef0.copy()
    coef[:, 0, 1] = np.sin(q)
    coef[:, 0, 2] = 1.0 - np.cos(q)
    coef[:, 0, 3] = q
    E = E0.copy()
    E[:, :3] = (coef @ B).reshape(n, 3, 4)
    T = T0.copy()
    T[1] = E[0]
    for i in range(1, n):
        np.matmul(T[i], E[i], out=T[i + 1])
    RVW = T[:n, :3, :3] @ VW
    Jsr = np.empty((n, 6))
    Rw = RVW[:, :, 1]
    Jsr[:, 3:] = Rw
    Jsr[:, :3] = RVW[:, :, 0] + cross_rows(T[:n, :3, 3], Rw)
    return T, Jsr


def spatial_jacobian_dot(Jsr: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(dJsr, V)``: the rates (n, 6) of the spatial joint twists along ``dq`` (n,),
    ``d/dt xi_i' = [V_i, xi_i']`` with the spatial link velocities
    ``V_i = sum_{j <= i} xi_j' dq_j`` (n, 6) (eq. 2.26)."""
    V = (Jsr * dq[:, None]).cumsum(axis=0)
    adV = (V @ AD36).reshape(Jsr.shape[0], 6, 6)
    return (adV @ Jsr[:, :, None])[:, :, 0], V


def spatial_link_inertias(T: np.ndarray, Lc: np.ndarray, m: np.ndarray, mI: np.ndarray,
                          Ic: np.ndarray) -> np.ndarray:
    """Link spatial inertias (n, 6, 6) in base coordinates,
    ``G_i^s = Ad_{g_i^-1}^T G_i Ad_{g_i^-1}`` for the centre-of-mass frames
    ``g_i = T[i+1] Lc_i``: ``[[m I3, -m hat(c)], [m hat(c), R I_c R^T - m hat(c)^2]]``.

    ``T`` from :func:`forward_pass`; ``Lc`` (n, 4, 4) the CoM frames at home in the
    joint frames, ``m`` (n,) kg, ``mI`` (n, 3, 3) ``m_i I3``, ``Ic`` (n, 3, 3) kg m^2.
    """
    n = Lc.shape[0]
    TL = T[1:] @ Lc
    R = TL[:, :3, :3]
    H = (TL[:, :3, 3] @ HAT9).reshape(n, 3, 3)
    mH = m[:, None, None] * H
    Gs = np.empty((n, 6, 6))
    Gs[:, :3, :3] = mI
    Gs[:, :3, 3:] = -mH
    Gs[:, 3:, :3] = mH
    Gs[:, 3:, 3:] = R @ Ic @ R.transpose(0, 2, 1) - mH @ H
    return Gs


def composite_mass_matrix(Gs: np.ndarray, Jsr: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """``M(q)`` (n, n) of eq. 2.62 by composite rigid bodies in base coordinates:
    ``M_jk = xi_j'^T (sum_{i >= max(j, k)} G_i^s) xi_k'``; ``lower`` (n, n) bool marks
    ``j >= k`` (the half computed with the composite of the later joint)."""
    Cc = Gs[::-1].cumsum(axis=0)[::-1]
    Y = (Cc @ Jsr[:, :, None])[:, :, 0]
    P = Y @ Jsr.T
    return np.where(lower, P, P.T)


def tool_wrench_in_base(g: np.ndarray, F: np.ndarray) -> np.ndarray:
    """A tool wrench ``F = (f, m)`` (6,) in the tool frame of pose ``g`` (4, 4), in base
    coordinates: ``Ad_{g^-1}^T F = (R f, p x R f + R m)``."""
    R, p = g[:3, :3], g[:3, 3]
    f = R @ F[:3]
    return np.concatenate([f, np.cross(p, f) + R @ F[3:]])


def newton_euler(Jsr: np.ndarray, Gs: np.ndarray, dq: np.ndarray, ddq: np.ndarray | None,
                 gravity: np.ndarray, F_tip: np.ndarray | None) -> np.ndarray:
    """Joint torques (n,) by recursive Newton-Euler in base coordinates (eqs. 2.44-2.56).

    Outward: ``V_i = V_{i-1} + xi_i' dq_i``, ``A_i = A_{i-1} + xi_i' ddq_i +
    [V_i, xi_i'] dq_i`` with ``A_0 = (-gravity, 0)``; link wrenches
    ``F_i = G_i^s A_i - ad_{V_i}^T G_i^s V_i`` (eq. 2.47 in base coordinates);
    inward ``tau_j = <xi_j', sum_{i >= j} F_i + F_tip>``.  ``ddq`` None means zero;
    ``gravity`` (3,) m/s^2; ``F_tip`` (6,) in base coordinates
    (:func:`tool_wrench_in_base`) or None.
    """
    n = Jsr.shape[0]
    VA = np.empty((n, 6, 2))  # columns: spatial velocity V_i, acceleration A_i
    V = VA[:, :, 0]
    (Jsr * dq[:, None]).cumsum(axis=0, out=V)
    adV = (V @ AD36).reshape(n, 6, 6)
    Ac = (adV @ Jsr[:, :, None])[:, :, 0] * dq[:, None]
    if ddq is not None:
        Ac += Jsr * ddq[:, None]
    Ac.cumsum(axis=0, out=VA[:, :, 1])
    VA[:, :3, 1] -= gravity
    GVA = Gs @ VA
    F = GVA[:, :, 1] - (adV.transpose(0, 2, 1) @ GVA[:, :, :1])[:, :, 0]
    W = F[::-1].cumsum(axis=0)[::-1]
    if F_tip is not None:
        W += F_tip
    return np.einsum("ij,ij->i", Jsr, W)
