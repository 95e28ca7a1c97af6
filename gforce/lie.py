"""Rigid motions: SO(3), SE(3) and their Lie algebras (thesis §2.2).

Conventions (``docs/conventions.md``):

* ``g_ab = (R_ab, p_ab)`` is *active*: it maps coordinates in frame b to
  coordinates in frame a, ``q_a = R_ab q_b + p_ab``.
* Twists are ``xi = (v, w)``, translation first; wrenches ``F = (f, m)``; the
  pairing ``F . xi`` is power.
* ``Ad_g = [[R, hat(p) R], [0, R]]`` maps twist coordinates in frame b to
  frame a; wrenches transform with ``Ad_g^T`` (eq. 2.39):
  ``F_b = Ad_gab^T F_a``.
* ``ad_xi = [[hat(w), hat(v)], [0, hat(w)]]``.

All functions are pure and take plain arrays; the exponentials and
logarithms are closed form and accurate near angle 0 and near pi.

Every public function checks its arguments (``docs/conventions.md``): shapes,
real and finite entries, and -- where the mathematics needs one -- a rotation
or a rigid transform within :data:`RIGID_TOL` (``|R^T R - I| <= tol``,
``det R > 0``, bottom row ``[0 0 0 1]``), raising a
:class:`~gforce.errors.ValidationError` subclass that names the argument:
``log_so3(diag(1, 1, -1))`` is a reflection and ``log_so3(2 I)`` not a
rotation, so neither returns ``[0, 0, 0]``.  The exponentials are
overflow-safe (``exp_so3([1e200, 0, 0])`` is a rotation about x).  Per-tick
internals of the library call the unchecked kernels (``_exp_se3``,
``_log_so3``, ...) on matrices they built themselves.

>>> import numpy as np
>>> xi = np.array([0.1, -0.2, 0.3, 0.0, 0.0, np.pi / 2])
>>> g = exp_se3(xi)
>>> bool(np.allclose(log_se3(g), xi))
True
>>> bool(np.allclose(adjoint(g @ g), adjoint(g) @ adjoint(g)))
True
"""

from __future__ import annotations

import math

import numpy as np

from ._validate import as_array, as_real
from .errors import NonFiniteError, NotARigidTransform

__all__ = [
    "RIGID_TOL",
    "hat",
    "vee",
    "twist_hat",
    "twist_vee",
    "exp_so3",
    "log_so3",
    "exp_se3",
    "log_se3",
    "transform",
    "inverse",
    "adjoint",
    "ad",
    "is_rotation",
    "is_transform",
    "check_rotation",
    "check_transform",
    "rot_x",
    "rot_y",
    "rot_z",
    "exp_se2",
    "adjoint_se2",
]

_EYE3 = np.eye(3)
_BOTTOM = np.array([0.0, 0.0, 0.0, 1.0])

#: Tolerance of the rotation / rigid-transform checks of the public functions
#: (``|R^T R - I|_max`` and the bottom row of a 4x4 transform).
RIGID_TOL = 1e-6
#: Above this angle (rad) the exponentials use the unit axis (``hat(w)^2`` would overflow).
_AXIS_FORM = 1e3


# ---------------------------------------------------------------------------
# checks
# ---------------------------------------------------------------------------
def _tol(tol: float) -> float:
    return as_real(tol, "tol", lo=0.0)


def check_rotation(R: np.ndarray, name: str = "R", tol: float = 1e-9) -> np.ndarray:
    """R as a (3, 3) float array, or :class:`NotARigidTransform` saying what is wrong.

    ``R`` must be real and finite, ``max |R^T R - I| <= tol`` and ``det R > 0``.
    """
    R = as_array(R, name, (3, 3))
    tol = _tol(tol)
    with np.errstate(over="ignore", invalid="ignore"):
        err = float(np.max(np.abs(R.T @ R - _EYE3)))
    if not err <= tol:
        raise NotARigidTransform(
            name, f"rotation block is not orthonormal (|R^T R - I| = {err:.2e} > {tol:g})"
        )
    if np.linalg.det(R) <= 0.0:
        raise NotARigidTransform(name, "rotation block has determinant -1 (a reflection)")
    return R


def check_transform(g: np.ndarray, name: str = "g", tol: float = 1e-9) -> np.ndarray:
    """g as a (4, 4) float array, or :class:`NotARigidTransform` saying what is wrong."""
    g = as_array(g, name, (4, 4))
    check_rotation(g[:3, :3], name, tol)
    if not float(np.max(np.abs(g[3] - _BOTTOM))) <= _tol(tol):
        raise NotARigidTransform(name, f"bottom row must be [0 0 0 1], got {g[3].tolist()}")
    return g


def is_rotation(R: np.ndarray, tol: float = 1e-9) -> bool:
    """True if R is (3, 3), real, finite, ``R^T R = I`` within ``tol`` and ``det R > 0``
    (False for anything else, never an exception)."""
    try:
        check_rotation(R, "R", tol)
    except ValueError:
        return False
    return True


def is_transform(g: np.ndarray, tol: float = 1e-9) -> bool:
    """True if g is (4, 4), real, finite, with a rotation block and bottom row ``[0 0 0 1]``
    (False for anything else, never an exception)."""
    try:
        check_transform(g, "g", tol)
    except ValueError:
        return False
    return True


def _finite_result(out: np.ndarray, name: str) -> np.ndarray:
    if not np.all(np.isfinite(out)):
        raise NonFiniteError(name, "is so large that the result overflows")
    return out


# ---------------------------------------------------------------------------
# kernels (unchecked: for arrays the library built itself)
# ---------------------------------------------------------------------------
def _hat(w: np.ndarray) -> np.ndarray:
    w0, w1, w2 = (float(c) for c in w)
    return np.array([[0.0, -w2, w1], [w2, 0.0, -w0], [-w1, w0, 0.0]])


def _sinc_coeffs(t: float) -> tuple[float, float, float]:
    """``(sin t / t, (1 - cos t) / t^2, (t - sin t) / t^3)`` for ``t >= 0``, free of
    cancellation: the second as ``(sin(t/2) / (t/2))^2 / 2``, the third by its
    Taylor series below ``t = 0.1`` (truncation < 1e-19)."""
    if t < 1e-4:
        t2 = t * t
        return 1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
    s = math.sin(t)
    h = math.sin(0.5 * t) / (0.5 * t)
    if t < 0.1:
        t2 = t * t
        c3 = 1.0 / 6.0 + t2 * (-1.0 / 120.0 + t2 * (1.0 / 5040.0 + t2 * (
            -1.0 / 362880.0 + t2 / 39916800.0)))
    else:
        c3 = (t - s) / (t * t * t)
    return s / t, 0.5 * h * h, c3


def _log_se3_coeff(t: float) -> float:
    """``(1 - (t/2) cot(t/2)) / t^2`` for ``0 <= t <= pi``, by its Taylor series below
    ``t = 0.3`` (truncation < 1e-17), where the closed form cancels."""
    if t < 0.3:
        t2 = t * t
        return 1.0 / 12.0 + t2 * (1.0 / 720.0 + t2 * (1.0 / 30240.0 + t2 * (
            1.0 / 1209600.0 + t2 * (1.0 / 47900160.0 + t2 / 1892437580.3))))
    return (1.0 - t * math.sin(t) / (2.0 * (1.0 - math.cos(t)))) / (t * t)


def _exp_so3(w: np.ndarray) -> np.ndarray:
    w0, w1, w2 = (float(c) for c in w)
    t = math.hypot(w0, w1, w2)
    if t > _AXIS_FORM:        # unit axis K: R = I + sin t K + (1 - cos t) K^2
        K = _hat((w0 / t, w1 / t, w2 / t))
        return _EYE3 + math.sin(t) * K + (1.0 - math.cos(t)) * (K @ K)
    a, b, _ = _sinc_coeffs(t)
    W = _hat((w0, w1, w2))
    return _EYE3 + a * W + b * (W @ W)


def _log_so3(R: np.ndarray) -> np.ndarray:
    s_vec = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = math.sqrt(float(s_vec @ s_vec))
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    t = math.atan2(s, c)
    if t < 1e-4:
        return s_vec * (1.0 + t * t / 6.0)
    if c > -0.7:
        return s_vec * (t / s)
    # Near pi: (R + R^T)/2 - c I = (1 - c) n n^T.
    B = 0.5 * (R + R.T) - c * _EYE3
    k = int(np.argmax(np.diag(B)))
    n = B[:, k] / math.sqrt(max(B[k, k], 1e-300) * (1.0 - c))
    n /= np.linalg.norm(n)
    if float(n @ s_vec) < 0.0:
        n = -n
    return t * n


def _exp_se3(xi: np.ndarray) -> np.ndarray:
    v = np.asarray(xi[:3], dtype=float)
    w0, w1, w2 = (float(c) for c in xi[3:])
    t = math.hypot(w0, w1, w2)
    g = np.eye(4)
    if t > _AXIS_FORM:        # V v = v + (1 - cos t)/t K v + (1 - sin t / t) K^2 v
        K = _hat((w0 / t, w1 / t, w2 / t))
        K2 = K @ K
        s, c = math.sin(t), math.cos(t)
        g[:3, :3] = _EYE3 + s * K + (1.0 - c) * K2
        g[:3, 3] = v + ((1.0 - c) / t) * (K @ v) + (1.0 - s / t) * (K2 @ v)
        return g
    a, b, c = _sinc_coeffs(t)
    W = _hat((w0, w1, w2))
    W2 = W @ W
    g[:3, :3] = _EYE3 + a * W + b * W2
    g[:3, 3] = v + b * (W @ v) + c * (W2 @ v)
    return g


def _log_se3(g: np.ndarray) -> np.ndarray:
    w = _log_so3(g[:3, :3])
    t = math.sqrt(float(w @ w))
    W = _hat(w)
    Vinv = _EYE3 - 0.5 * W + _log_se3_coeff(t) * (W @ W)
    return np.concatenate([Vinv @ g[:3, 3], w])


def _transform(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    g = np.eye(4)
    g[:3, :3] = R
    g[:3, 3] = p
    return g


def _inverse(g: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    Rt = g[:3, :3].T
    out[:3, :3] = Rt
    out[:3, 3] = -Rt @ g[:3, 3]
    return out


def _adjoint(g: np.ndarray) -> np.ndarray:
    R, p = g[:3, :3], g[:3, 3]
    out = np.zeros((6, 6))
    out[:3, :3] = R
    out[3:, 3:] = R
    out[:3, 3:] = _hat(p) @ R
    return out


def _ad(xi: np.ndarray) -> np.ndarray:
    out = np.zeros((6, 6))
    W = _hat(xi[3:])
    out[:3, :3] = W
    out[3:, 3:] = W
    out[:3, 3:] = _hat(xi[:3])
    return out


# ---------------------------------------------------------------------------
# the public, checked functions
# ---------------------------------------------------------------------------
def hat(w: np.ndarray) -> np.ndarray:
    """so(3) hat map: ``w`` shape (3,) -> skew matrix (3, 3) with ``hat(w) q = w x q``.

    >>> hat([1.0, 2.0, 3.0])
    array([[ 0., -3.,  2.],
           [ 3.,  0., -1.],
           [-2.,  1.,  0.]])
    """
    return _hat(as_array(w, "w", (3,)))


def vee(W: np.ndarray) -> np.ndarray:
    """Inverse of :func:`hat`: (3, 3) -> (3,) (the skew part is taken)."""
    W = as_array(W, "W", (3, 3))
    return _finite_result(0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0],
                                          W[1, 0] - W[0, 1]]), "W")


def twist_hat(xi: np.ndarray) -> np.ndarray:
    """se(3) hat map: ``xi = (v, w)`` shape (6,) -> (4, 4) ``[[hat(w), v], [0, 0]]``."""
    xi = as_array(xi, "xi", (6,))
    out = np.zeros((4, 4))
    out[:3, :3] = _hat(xi[3:])
    out[:3, 3] = xi[:3]
    return out


def twist_vee(X: np.ndarray) -> np.ndarray:
    """Inverse of :func:`twist_hat`: (4, 4) -> ``(v, w)`` shape (6,) (skew part of the block)."""
    X = as_array(X, "X", (4, 4))
    return _finite_result(np.concatenate([X[:3, 3], vee(X[:3, :3])]), "X")


def exp_so3(w: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: ``exp(hat(w))`` for a rotation vector ``w`` (3,), rad.

    ``w = theta * axis``; returns R (3, 3) (eq. 2.23 restricted to so(3)).  Any finite
    ``w`` is accepted; beyond ``|w| = 1e3`` rad the unit-axis form is used (no overflow).
    """
    return _exp_so3(as_array(w, "w", (3,)))


def log_so3(R: np.ndarray, tol: float = RIGID_TOL) -> np.ndarray:
    """Rotation vector ``w`` (3,) with ``exp_so3(w) = R`` and ``|w| <= pi``.

    ``R`` must be a rotation within ``tol`` (:func:`check_rotation`; a reflection or a
    scaled matrix raises :class:`~gforce.errors.NotARigidTransform`).  Accurate near the
    identity (series) and near a half turn (axis from the symmetric part, sign from the
    skew part).
    """
    return _log_so3(check_rotation(R, "R", tol))


def exp_se3(xi: np.ndarray) -> np.ndarray:
    """``exp(twist_hat(xi))`` for a twist ``xi = (v, w)`` (6,), scaled by the motion.

    Returns g (4, 4), the closed form of the series (eq. 2.23); the translation
    is ``V v`` (m) with ``V = I + (1 - cos t)/t^2 W + (t - sin t)/t^3 W^2``,
    ``t = |w|`` rad, ``W = hat(w)`` (the unit-axis form beyond ``t = 1e3``).  A
    translation too large for a float raises :class:`~gforce.errors.NonFiniteError`.
    """
    return _finite_result(_exp_se3(as_array(xi, "xi", (6,))), "xi")


def log_se3(g: np.ndarray, tol: float = RIGID_TOL) -> np.ndarray:
    """Twist ``xi = (v, w)`` (6,) with ``exp_se3(xi) = g`` and ``|w| <= pi``.

    ``g`` must be a rigid transform within ``tol`` (:func:`check_transform`).
    ``v`` in m, ``w`` in rad; ``v = V^-1 p`` with
    ``V^-1 = I - W/2 + (1 - (t/2) cot(t/2))/t^2 W^2`` (series below t = 0.3).
    At a half turn ``w`` is one of the two equally valid answers.
    """
    return _finite_result(_log_se3(check_transform(g, "g", tol)), "g")


def transform(R: np.ndarray | None = None, p: np.ndarray | None = None,
              tol: float = RIGID_TOL) -> np.ndarray:
    """The homogeneous matrix (4, 4) of rotation ``R`` (3, 3) and translation ``p`` (3,) m.

    ``R`` must be a rotation within ``tol``; either may be omitted (identity, zero).
    """
    g = np.eye(4)
    if R is not None:
        g[:3, :3] = check_rotation(R, "R", tol)
    if p is not None:
        g[:3, 3] = as_array(p, "p", (3,))
    return g


def inverse(g: np.ndarray, tol: float = RIGID_TOL) -> np.ndarray:
    """SE(3) inverse ``(R^T, -R^T p)`` of g (4, 4), a rigid transform within ``tol``."""
    return _finite_result(_inverse(check_transform(g, "g", tol)), "g")


def adjoint(g: np.ndarray, tol: float = RIGID_TOL) -> np.ndarray:
    """``Ad_g = [[R, hat(p) R], [0, R]]`` (6, 6) for g (4, 4) (thesis eqs. 2.11-2.12).

    Maps twist coordinates ``(v, w)`` in frame b to frame a for ``g = g_ab``; ``g``
    must be a rigid transform within ``tol``.
    """
    return _finite_result(_adjoint(check_transform(g, "g", tol)), "g")


def ad(xi: np.ndarray) -> np.ndarray:
    """``ad_xi = [[hat(w), hat(v)], [0, hat(w)]]`` (6, 6) for ``xi = (v, w)``.

    ``ad_xi eta`` is the Lie bracket ``[xi, eta]`` (eqs. 2.13-2.14); it is the derivative of
    ``Ad_exp(t xi)`` at ``t = 0``.
    """
    return _ad(as_array(xi, "xi", (6,)))


def rot_x(t: float) -> np.ndarray:
    """Rotation (3, 3) by ``t`` rad about x."""
    t = as_real(t, "t")
    c, s = math.cos(t), math.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(t: float) -> np.ndarray:
    """Rotation (3, 3) by ``t`` rad about y."""
    t = as_real(t, "t")
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(t: float) -> np.ndarray:
    """Rotation (3, 3) by ``t`` rad about z."""
    t = as_real(t, "t")
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def exp_se2(xi: np.ndarray) -> np.ndarray:
    """Planar exponential: twist ``(v_x, v_y, w_z)`` (3,) -> (3, 3) homogeneous SE(2)."""
    v = as_array(xi, "xi", (3,))
    t = float(v[2])
    if abs(t) > _AXIS_FORM:
        a, bt = math.sin(t) / t, (1.0 - math.cos(t)) / t
    else:
        a, b, _ = _sinc_coeffs(abs(t))
        bt = b * t
    c, s = math.cos(t), math.sin(t)
    # V = [[sin t/t, -(1-cos t)/t], [(1-cos t)/t, sin t/t]]
    return _finite_result(np.array(
        [
            [c, -s, a * v[0] - bt * v[1]],
            [s, c, bt * v[0] + a * v[1]],
            [0.0, 0.0, 1.0],
        ]
    ), "xi")


def adjoint_se2(g: np.ndarray, tol: float = RIGID_TOL) -> np.ndarray:
    """Planar ``Ad_g`` (3, 3) on twists ``(v_x, v_y, w_z)``: ``[[R, (p_y, -p_x)], [0, 1]]``.

    ``g`` (3, 3) must be a planar rigid transform within ``tol`` (rotation block
    orthonormal with ``det > 0``, bottom row ``[0 0 1]``).
    """
    g = as_array(g, "g", (3, 3))
    tol = _tol(tol)
    R = g[:2, :2]
    with np.errstate(over="ignore", invalid="ignore"):
        err = float(np.max(np.abs(R.T @ R - np.eye(2))))
    if not err <= tol or np.linalg.det(R) <= 0.0:
        raise NotARigidTransform("g", f"rotation block is not a planar rotation "
                                 f"(|R^T R - I| = {err:.2e}, det {np.linalg.det(R):.3g})")
    if not float(np.max(np.abs(g[2] - [0.0, 0.0, 1.0]))) <= tol:
        raise NotARigidTransform("g", f"bottom row must be [0 0 1], got {g[2].tolist()}")
    out = np.eye(3)
    out[:2, :2] = R
    out[0, 2] = g[1, 2]
    out[1, 2] = -g[0, 2]
    return out
