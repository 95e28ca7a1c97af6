"""Explicit Runge-Kutta-Munthe-Kaas integration of the plant on ``R^m x R^m x SE(3) x R^d``.

The joints and all velocities are integrated as vectors; the object pose as
``g(t) = g_0 exp(theta(t))`` with ``theta`` in se(3) obeying

    theta' = dexp^{-1}_{-theta}(V) = V + 1/2 ad_theta V + 1/12 ad_theta^2 V + O(theta^4),

the left-trivialised form for a body twist ``V`` (``g' = g V^``).  Each
Runge-Kutta stage evaluates the dynamics at ``g_0 exp(theta_stage)``, so the
pose stays in SE(3) to round-off and no Euler angles are ever formed.  The
truncated ``dexp^{-1}`` keeps the classical order for the methods here (the
first neglected term is ``O(h^4)`` in the stage derivative).  Planar twists
``(v_x, v_y, w_z)`` are embedded in se(3), so planar poses stay planar.

Methods (``METHODS``): ``"rk4"`` (classical, 4 evaluations a step, order 4),
``"midpoint"`` (2, order 2) and ``"euler"`` (1, order 1).

>>> import numpy as np
>>> f = lambda t, s: (s[1], -s[0], s[3], np.zeros(3))   # q'' = -q, constant planar twist
>>> y = (np.array([1.0]), np.array([0.0]), np.eye(4), np.array([1.0, 0.0, 1.0]))
>>> for i in range(100):
...     y = rkmk_step(f, 0.01 * i, y, 0.01 * np.pi / 2, "rk4")
>>> round(float(y[0][0]), 8) + 0.0, np.round(y[2][:2, 3], 8).tolist()   # quarter period, arc
(0.0, [1.0, 1.0])
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .. import lie
from ..errors import ValidationError

__all__ = ["METHODS", "dexpinv_left", "rkmk_step", "embed_twist"]

#: Butcher tableaux ``(A, b, c)`` of the explicit methods.
METHODS: dict[str, tuple[tuple[tuple[float, ...], ...], tuple[float, ...], tuple[float, ...]]] = {
    "euler": (((),), (1.0,), (0.0,)),
    "midpoint": (((), (0.5,)), (0.0, 1.0), (0.0, 0.5)),
    "rk4": (((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)), (1 / 6, 1 / 3, 1 / 3, 1 / 6),
            (0.0, 0.5, 0.5, 1.0)),
}

Stage = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def embed_twist(V: np.ndarray) -> np.ndarray:
    """A twist as (6,) ``(v, w)``; planar ``(v_x, v_y, w_z)`` -> ``(v_x, v_y, 0, 0, 0, w_z)``."""
    if V.shape[0] == 6:
        return V
    return np.array([V[0], V[1], 0.0, 0.0, 0.0, V[2]])


def dexpinv_left(theta: np.ndarray, V: np.ndarray) -> np.ndarray:
    """``dexp^{-1}_{-theta} V = V + [theta, V]/2 + [theta, [theta, V]]/12`` (6,).

    ``theta``, ``V`` (6,) twists ``(v, w)``; the Bernoulli series of the
    inverse differential of the exponential, truncated after the second
    bracket (exact to ``O(|theta|^4)``).
    """
    A = lie._ad(theta)
    AV = A @ V
    return V + 0.5 * AV + (A @ AV) / 12.0


def rkmk_step(f: Callable[[float, Stage], Stage], t: float, y: Stage, h: float,
              method: str = "rk4", k1: Stage | None = None) -> Stage:
    """One step of length ``h`` (s) from ``y = (q, dq, g, V)`` at time ``t`` (s).

    ``f(t, stage)`` returns ``(dq, ddq, V, dV)`` at a stage ``(q, dq, g, V)``
    (``g`` (4, 4), ``V`` (d,) body twist, d = 6 or planar 3).  Returns the new
    ``(q, dq, g, V)``.  ``k1``, if given, is ``f(t, y)`` already evaluated.
    """
    try:
        A, b, c = METHODS[method]
    except KeyError:
        raise ValidationError("method", f"unknown integration method {method!r}; known: "
                              f"{', '.join(METHODS)}", value=method) from None
    q0, dq0, g0, V0 = y
    planar = V0.shape[0] == 3
    Kq: list[np.ndarray] = []
    Kdq: list[np.ndarray] = []
    Kth: list[np.ndarray] = []
    KV: list[np.ndarray] = []
    for row, ci in zip(A, c, strict=True):
        if row:
            q = q0 + h * sum(a * k for a, k in zip(row, Kq, strict=False) if a)
            dq = dq0 + h * sum(a * k for a, k in zip(row, Kdq, strict=False) if a)
            th = h * sum(a * k for a, k in zip(row, Kth, strict=False) if a)
            V = V0 + h * sum(a * k for a, k in zip(row, KV, strict=False) if a)
            g = g0 @ lie._exp_se3(th)
            if planar:
                g = _planarise(g)
        else:
            q, dq, g, V, th = q0, dq0, g0, V0, np.zeros(6)
        if k1 is not None and not Kq:
            kq, kdq, kv, kdv = k1
        else:
            kq, kdq, kv, kdv = f(t + ci * h, (q, dq, g, V))
        Kq.append(kq)
        Kdq.append(kdq)
        KV.append(kdv)
        Kth.append(dexpinv_left(th, embed_twist(kv)))
    q1 = q0 + h * sum(bi * k for bi, k in zip(b, Kq, strict=True) if bi)
    dq1 = dq0 + h * sum(bi * k for bi, k in zip(b, Kdq, strict=True) if bi)
    V1 = V0 + h * sum(bi * k for bi, k in zip(b, KV, strict=True) if bi)
    g1 = g0 @ lie._exp_se3(h * sum(bi * k for bi, k in zip(b, Kth, strict=True) if bi))
    if planar:
        g1 = _planarise(g1)
    return q1, dq1, g1, V1


def _planarise(g: np.ndarray) -> np.ndarray:
    """Zero the out-of-plane round-off of a planar pose (exact for planar twists anyway)."""
    g[2, :2] = 0.0
    g[:2, 2] = 0.0
    g[2, 2] = 1.0
    g[2, 3] = 0.0
    return g
