"""Rolling contacts on plain arrays, for a control tick or a simulation step.

Two bodies touching at a point: the finger (obj1) and the object (obj2), each
with its local geometry at the contact (a :class:`~gforce.surfaces.SurfaceGeometry`
from :meth:`~gforce.surfaces.Surface.local_geometry`: point, Gauss frame,
``M``, ``K``, ``T``).  These small pure functions give

* :func:`montana_rates` -- Montana's contact equations (Theorem 3.1,
  eqs. 3.8-3.11; eq. 3.58 is their rolling case) written out for 2 x 2
  matrices: the rates ``(du_f, du_o, dpsi)`` of the contact coordinates for a
  relative twist;
* :func:`contact_frame_rate` -- how fast the object's contact frame turns and
  its origin moves when the contact point moves on the object's surface
  (``du_o``): what ``dG/dt`` (eqs. 5.15, 5.43-5.51) is made of, with
  :func:`gforce.grasp.grip_jacobian_rate`.

They agree with :func:`gforce.contact.contact_rates` to rounding and are
about ten times faster (no checks on the inputs, no LAPACK calls).

>>> import numpy as np
>>> from gforce.surfaces import Plane, Sphere
>>> ball, plane = Sphere(1.0), Plane()
>>> gf = ball.local_geometry(ball.charts[0], np.array([0.0, 0.0]))
>>> go = plane.local_geometry(plane.charts[0], np.array([0.2, 0.1]))
>>> du_f, du_o, dpsi = montana_rates(gf, go, 0.0, np.array([0, 0, 0, 0.5, 0, 0.0]))
>>> (du_f + 0.0).tolist(), (du_o + 0.0).tolist(), dpsi       # Ex. 3.6: w_x rolls along y
([0.0, 0.5], [0.0, -0.5], 0.0)
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SingularContactGeometry
from ..surfaces import SurfaceGeometry

__all__ = ["montana_rates", "contact_frame_rate", "relative_curvature_eigenvalues", "cross3"]


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` (3,) of two (3,) float arrays, in plain floats (``np.cross`` costs
    some 30 times more on so small arrays; the per-tick paths use this)."""
    ax, ay, az = a.tolist()
    bx, by, bz = b.tolist()
    return np.array([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx])


def relative_curvature_eigenvalues(K_f: np.ndarray, K_o: np.ndarray, psi: float
                                   ) -> tuple[float, float]:
    """Eigenvalues (1/m, ascending) of the relative curvature form ``K_f + R_psi K_o R_psi``
    (2, 2; §3.3), the matrix Theorem 3.1 inverts."""
    c, s = math.cos(psi), math.sin(psi)
    p, q, r = float(K_o[0, 0]), float(K_o[0, 1]), float(K_o[1, 1])
    a11 = float(K_f[0, 0]) + c * c * p - 2.0 * c * s * q + s * s * r
    a12 = float(K_f[0, 1]) + c * s * (r - p) + (s * s - c * c) * q
    a22 = float(K_f[1, 1]) + s * s * p + 2.0 * c * s * q + c * c * r
    h, g = 0.5 * (a11 + a22), math.hypot(0.5 * (a11 - a22), a12)
    return h - g, h + g


def montana_rates(gf: SurfaceGeometry, go: SurfaceGeometry, psi: float, twist: np.ndarray,
                  *, rtol: float = 1e-10, atol: float = 1e-9, index: int | None = None
                  ) -> tuple[np.ndarray, np.ndarray, float]:
    """Montana's contact equations (Theorem 3.1) on plain floats: ``(du_f, du_o, dpsi)``.

    ``gf``, ``go``: the finger's and the object's local geometry at the contact
    (``M`` (2, 2) m, ``K`` (2, 2) 1/m, ``T`` (1, 2) 1/m); ``psi`` rad, the
    angle of contact; ``twist`` (6,) ``(v_x, v_y, v_z, w_x, w_y, w_z)`` m/s,
    rad/s, the finger's contact frame relative to the object's, in the finger's
    contact frame (as for :func:`gforce.contact.contact_rates`).  With
    ``K~_o = R_psi K_o R_psi`` and ``K = K_f + K~_o``::

        du_f = M_f^-1 K^-1 ([-w_y, w_x] - K~_o [v_x, v_y])       (2,) chart units/s
        du_o = M_o^-1 R_psi K^-1 ([-w_y, w_x] + K_f [v_x, v_y])  (2,)
        dpsi = w_z + T_f M_f du_f + T_o M_o du_o                 rad/s

    Raises :class:`~gforce.errors.SingularContactGeometry` (naming contact
    ``index``) when the smallest eigenvalue of ``K`` in size is at most
    ``max(rtol * largest, atol)``.
    """
    c, s = math.cos(psi), math.sin(psi)
    Kf, Ko = gf.K, go.K
    p, q, r = float(Ko[0, 0]), float(Ko[0, 1]), float(Ko[1, 1])
    # K~_o = R_psi K_o R_psi with R_psi = [[c, -s], [-s, -c]]
    t11 = c * c * p - 2.0 * c * s * q + s * s * r
    t12 = c * s * (r - p) + (s * s - c * c) * q
    t22 = s * s * p + 2.0 * c * s * q + c * c * r
    f11, f12, f22 = float(Kf[0, 0]), float(Kf[0, 1]), float(Kf[1, 1])
    a11, a12, a22 = f11 + t11, f12 + t12, f22 + t22
    h, g = 0.5 * (a11 + a22), math.hypot(0.5 * (a11 - a22), a12)
    small, big = min(abs(h - g), abs(h + g)), max(abs(h - g), abs(h + g))
    if not small > max(rtol * big, atol):
        raise SingularContactGeometry(
            f"the relative curvature form K_f + R_psi K_o R_psi = [[{a11:.4g}, {a12:.4g}], "
            f"[{a12:.4g}, {a22:.4g}]] 1/m is singular (eigenvalues {h - g:.3g}, {h + g:.3g}) at "
            f"u_f = {gf.u.tolist()}, u_o = {go.u.tolist()}, psi = {psi:.6g}; rolling "
            f"(Theorem 3.1) needs it invertible (e.g. not a flat fingertip on a flat face)",
            index=index)
    det = a11 * a22 - a12 * a12
    vx, vy = float(twist[0]), float(twist[1])
    wx, wy, wz = float(twist[3]), float(twist[4]), float(twist[5])
    # K^-1 ([-w_y, w_x] - K~_o v) and K^-1 ([-w_y, w_x] + K_f v)
    b1, b2 = -wy - (t11 * vx + t12 * vy), wx - (t12 * vx + t22 * vy)
    a_1, a_2 = (a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det   # = M_f du_f
    b1, b2 = -wy + (f11 * vx + f12 * vy), wx + (f12 * vx + f22 * vy)
    e1, e2 = (a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det
    m_1, m_2 = c * e1 - s * e2, -s * e1 - c * e2                          # = M_o du_o
    du_f = _solve_upper(gf.M, a_1, a_2)
    du_o = _solve_upper(go.M, m_1, m_2)
    Tf, To = gf.T, go.T
    dpsi = wz + float(Tf[0, 0]) * a_1 + float(Tf[0, 1]) * a_2 + float(To[0, 0]) * m_1 \
        + float(To[0, 1]) * m_2
    return du_f, du_o, dpsi


def _solve_upper(M: np.ndarray, b1: float, b2: float) -> np.ndarray:
    """``M^-1 b`` for an upper-triangular metric ``M`` (2, 2) (eq. 3.7)."""
    m11, m12, m22 = float(M[0, 0]), float(M[0, 1]), float(M[1, 1])
    x2 = b2 / m22
    return np.array([(b1 - m12 * x2) / m11, x2])


def contact_frame_rate(go: SurfaceGeometry, du_o: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(omega (3,), pdot (3,))``: the object's contact frame as the contact
    point moves on its surface at ``du_o`` (2,) (chart units/s).

    The frame is gforce's rolling contact frame ``R_oc = [x, -y, -z]`` on the
    Gauss frame ``[x y z]`` of ``go`` (:func:`gforce.grasp.rolling_contact_frame`).
    By eqs. 3.20-3.21 (``[x y]^T dz = K M du``, ``y^T dx = T M du``) the
    Gauss frame turns at ``W = (-(K m)_2, (K m)_1, T m)`` (rad/s, in its own
    axes) with ``m = M du_o``, so ``R_oc_dot = R_oc hat(omega)`` with
    ``omega = (W_1, -W_2, -W_3)``; the point moves at ``pdot = [x y] m`` (m/s,
    object frame).
    """
    M, K, T = go.M, go.K, go.T
    u1, u2 = float(du_o[0]), float(du_o[1])
    m1 = float(M[0, 0]) * u1 + float(M[0, 1]) * u2
    m2 = float(M[1, 1]) * u2
    km1 = float(K[0, 0]) * m1 + float(K[0, 1]) * m2
    km2 = float(K[1, 0]) * m1 + float(K[1, 1]) * m2
    tm = float(T[0, 0]) * m1 + float(T[0, 1]) * m2
    F = go.frame
    return np.array([-km2, -km1, -tm]), F[:, 0] * m1 + F[:, 1] * m2
