"""The grip Jacobian ``G`` and the hand Jacobian ``J_h``, block by block (thesis §3.4).

Small pure functions of one contact: its frame ``(R, p)`` (in the object frame
for ``G``, in the palm frame for ``J_h``) and its contact model's wrench basis
``B_i`` (eq. 3.50, :func:`gforce.cones.wrench_basis`):

* :func:`grip_jacobian_block` -- ``G_i`` (eqs. 3.51, 3.53), contact force to
  object wrench, and :func:`grip_jacobian_rate`, its time derivative for a
  moving (rolling) contact;
* :func:`hand_jacobian_block` -- ``J_h,i`` (eqs. 3.41, 3.48), joint rates to
  the fingertip's contact velocity;
* :func:`rolling_contact_frame` -- the contact frame of a rolling contact from
  the object's surface geometry.

Spatial blocks are (6, dim) and (dim, m_i); planar ones (3, dim) and
(dim, m_i) for wrenches ``(f_x, f_y, m_z)`` and twists ``(v_x, v_y, w_z)``.
Units: m, N, N m, rad/s.  :mod:`gforce.grasp` assembles them (and re-exports
them).

>>> import numpy as np
>>> from gforce.cones import ContactModel
>>> G1 = grip_jacobian_block(np.eye(3), np.array([1.0, 0, 0]), ContactModel.POINT_WITH_FRICTION)
>>> G1.shape, G1[4].tolist()           # a force along z at x = 1 has moment -1 about y
((6, 3), [0.0, 0.0, -1.0])
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import lie
from .cones import ContactModel, wrench_basis
from .surfaces import SurfaceGeometry

__all__ = [
    "grip_jacobian_block",
    "grip_jacobian_rate",
    "hand_jacobian_block",
    "rolling_contact_frame",
]


def grip_jacobian_block(R: np.ndarray, p: np.ndarray, model: ContactModel) -> np.ndarray:
    """``G_i = Ad^T_{g_oc^{-1}} B_i`` (eqs. 3.51, 3.53): contact force -> object wrench.

    Spatial: ``R`` (3, 3), ``p`` (3,) m, the contact frame in the object frame;
    returns (6, dim).  Planar: ``R`` (2, 2), ``p`` (2,); returns (3, dim) for
    wrenches ``(f_x, f_y, m_z)`` (N, N m).
    """
    B = wrench_basis(model)
    if model.planar:
        T = np.zeros((3, 3))
        T[:2, :2] = R
        # m_z = p_x f_y - p_y f_x of the force R f_c
        T[2, :2] = p[0] * R[1] - p[1] * R[0]
        T[2, 2] = 1.0
        return T @ B
    T = np.zeros((6, 6))
    T[:3, :3] = R
    T[3:, 3:] = R
    T[3:, :3] = lie._hat(p) @ R
    return T @ B


def grip_jacobian_rate(R: np.ndarray, p: np.ndarray, omega: Any, pdot: np.ndarray,
                       model: ContactModel) -> np.ndarray:
    """``dG_i/dt`` (d, dim) of a moving contact frame: the time derivative of
    :func:`grip_jacobian_block` (eq. 3.53) -- the ``G_dot`` of eqs. 5.15, 5.43-5.51.

    ``R``, ``p``: the contact frame in the object frame as for
    :func:`grip_jacobian_block`; ``omega``: its angular velocity in its own
    axes, rad/s (``R_dot = R hat(omega)``; (3,), planar the scalar rate about
    z); ``pdot`` (3,) / (2,) m/s, the contact point's velocity on the object
    (object frame).  Spatial: ``[[R_dot, 0], [hat(pdot) R + hat(p) R_dot,
    R_dot]] B_i``; planar the same for ``(f_x, f_y, m_z)``.
    """
    B = wrench_basis(model)
    if model.planar:
        w = float(omega)
        Rd = R @ np.array([[0.0, -w], [w, 0.0]])
        T = np.zeros((3, 3))
        T[:2, :2] = Rd
        T[2, :2] = pdot[0] * R[1] + p[0] * Rd[1] - pdot[1] * R[0] - p[1] * Rd[0]
        return T @ B
    Rd = R @ lie.hat(np.asarray(omega, dtype=float))
    T = np.zeros((6, 6))
    T[:3, :3] = Rd
    T[3:, 3:] = Rd
    T[3:, :3] = lie.hat(pdot) @ R + lie.hat(p) @ Rd
    return T @ B


def rolling_contact_frame(geometry: SurfaceGeometry, planar: bool
                          ) -> tuple[np.ndarray, np.ndarray]:
    """The contact frame ``(R_oc, p_oc)`` of a rolling contact at the object's
    surface ``geometry`` (object frame): z along the inward normal, x the Gauss
    frame's x, so ``R_oc = [x, -y, -z]`` (3, 3) and ``p_oc`` (3,) m; planar
    grasps (the surface cut by the xy-plane) take ``R_oc`` (2, 2) with y the
    inward normal (:func:`contact_frame_planar`) and ``p_oc`` (2,)."""
    F = geometry.frame
    if planar:
        n = F[:2, 2]
        return np.array([[-n[1], -n[0]], [n[0], -n[1]]]) / math.hypot(n[0], n[1]), \
            geometry.point[:2].copy()
    return F * np.array([1.0, -1.0, -1.0]), geometry.point.copy()


def hand_jacobian_block(R: np.ndarray, p: np.ndarray, J: np.ndarray,
                        model: ContactModel) -> np.ndarray:
    """``J_h,i = B_i^T Ad^{-1}_{g_pc} J_i`` (eqs. 3.41, 3.48): joint rates -> contact velocity.

    ``R``, ``p``: the contact frame in the palm frame ((3, 3), (3,) m; planar
    (2, 2), (2,)); ``J``: the finger's spatial Jacobian in the palm frame
    ((6, m_i), twists ``(v, w)``; planar (3, m_i), rows ``(v_x, v_y, w_z)``).
    Returns (dim, m_i): the velocity (m/s, rad/s) of the fingertip's material
    point at the contact, in the contact frame, selected by ``B_i`` -- the same
    components ``G_i^T V`` gives for the object's point, so the contact is
    kept when they are equal (eq. 3.47).
    """
    B = wrench_basis(model)
    if model.planar:
        T = np.zeros((3, 3))
        T[:2, :2] = R.T
        T[:2, 2] = R.T @ np.array([-p[1], p[0]])
        T[2, 2] = 1.0
        return B.T @ (T @ J)
    Rt = R.T
    T = np.zeros((6, 6))
    T[:3, :3] = Rt
    T[3:, 3:] = Rt
    T[:3, 3:] = -Rt @ lie._hat(p)
    return B.T @ (T @ J)
