"""What a serial chain is built from: joint twists and link inertias (thesis §2.3-2.4).

A joint is a unit twist ``xi = (v, w)`` (6,) at the home configuration: revolute
``(-w x q, w)`` with ``|w| = 1`` through a point ``q`` on its axis, prismatic
``(v, 0)`` with ``|v| = 1`` (eq. 2.29).  A link's inertia is the spatial inertia
(6, 6) about a frame's origin in ``(v, w)`` order (eq. 2.58).  Units: m, kg,
kg m^2.  :class:`gforce.chain.Chain` validates its joints and links with these
functions (and re-exports them).

>>> revolute_twist([0, 0, 1.0], [1.0, 0, 0]).tolist()
[0.0, -1.0, 0.0, 0.0, 0.0, 1.0]
>>> joint_type(prismatic_twist([1.0, 0, 0]))
'P'
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import lie
from ._validate import as_array, as_float_array, as_real, check_finite
from .errors import InvalidTwist, ValidationError

__all__ = [
    "REVOLUTE",
    "PRISMATIC",
    "revolute_twist",
    "prismatic_twist",
    "joint_type",
    "spatial_inertia",
]

REVOLUTE = "R"
PRISMATIC = "P"

_TWIST_TOL = 1e-9
_EYE3 = np.eye(3)


def revolute_twist(axis: Any, point: Any) -> np.ndarray:
    """Unit revolute twist ``(-w x q, w)`` (6,) of eq. (2.29).

    ``axis`` (3,) is normalised to ``w``; ``point`` (3,) m is any point ``q``
    on the joint axis.

    >>> revolute_twist([0, 0, 2.0], [1.0, 0, 0])
    array([ 0., -1.,  0.,  0.,  0.,  1.])
    """
    w = as_array(axis, "axis", (3,))
    q = as_array(point, "point", (3,))
    nw = math.sqrt(float(w @ w))
    if nw < 1e-12:
        raise InvalidTwist("axis", "a revolute axis must be non-zero")
    w = w / nw
    return np.concatenate([np.cross(q, w), w])


def prismatic_twist(axis: Any) -> np.ndarray:
    """Unit prismatic twist ``(v, 0)`` (6,) of eq. (2.29); ``axis`` (3,) is normalised.

    >>> prismatic_twist([0, 3.0, 0])
    array([0., 1., 0., 0., 0., 0.])
    """
    v = as_array(axis, "axis", (3,))
    nv = math.sqrt(float(v @ v))
    if nv < 1e-12:
        raise InvalidTwist("axis", "a prismatic axis must be non-zero")
    return np.concatenate([v / nv, np.zeros(3)])


def joint_type(xi: Any, *, index: int | None = None, tol: float = _TWIST_TOL) -> str:
    """``"R"`` for a unit revolute twist (``|w| = 1``, ``w . v = 0``), ``"P"`` for a
    unit prismatic one (``w = 0``, ``|v| = 1``); otherwise :class:`InvalidTwist`
    naming ``twists`` and the joint ``index``."""
    xi = as_array(xi, "twists", (6,))
    v, w = xi[:3], xi[3:]
    nw = math.sqrt(float(w @ w))
    nv = math.sqrt(float(v @ v))
    if abs(nw - 1.0) <= tol:
        pitch = float(w @ v)
        if abs(pitch) <= tol:
            return REVOLUTE
        raise InvalidTwist(
            "twists",
            f"revolute twist must have zero pitch (w . v = 0), got w . v = {pitch:.3e}",
            index=index,
            value=xi.tolist(),
        )
    if nw <= tol:
        if abs(nv - 1.0) <= tol:
            return PRISMATIC
        raise InvalidTwist(
            "twists",
            f"prismatic twist (w = 0) must have |v| = 1, got |v| = {nv:.6g}",
            index=index,
            value=xi.tolist(),
        )
    raise InvalidTwist(
        "twists",
        f"neither a unit revolute (|w| = 1) nor a prismatic (w = 0) twist: |w| = {nw:.6g}",
        index=index,
        value=xi.tolist(),
    )


def spatial_inertia(mass: float, inertia: Any, com: Any = None) -> np.ndarray:
    """Spatial inertia (6, 6), ``(v, w)`` order, of a rigid body about a frame's origin.

    ``mass`` kg; ``inertia`` (3, 3) kg m^2 (or a scalar ``I``, meaning ``I * I3``)
    is the rotational inertia about the centre of mass in the frame's axes;
    ``com`` (3,) m the centre of mass in the frame (default the origin).
    Returns ``[[m I3, -m hat(c)], [m hat(c), I_c - m hat(c)^2]]`` so that the
    kinetic energy is ``0.5 xi^T G xi`` for the body twist ``xi`` (eq. 2.58).

    >>> spatial_inertia(2.0, 0.5)[[0, 3], [0, 3]]
    array([2. , 0.5])
    """
    m = as_real(mass, "mass", lo=0.0, lo_open=True)
    Ic = as_float_array(inertia, "inertia")
    Ic = Ic * _EYE3 if Ic.ndim == 0 else as_array(Ic, "inertia", (3, 3))
    check_finite(Ic, "inertia")
    c = np.zeros(3) if com is None else as_array(com, "com", (3,))
    C = lie.hat(c)
    G = np.zeros((6, 6))
    G[:3, :3] = m * _EYE3
    G[:3, 3:] = -m * C
    G[3:, :3] = m * C
    G[3:, 3:] = Ic - m * (C @ C)
    return G


def _rigid_body_parts(G: np.ndarray, index: int) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass (3,) and inertia about the CoM (3, 3) of a spatial inertia.

    Validates that ``G`` (6, 6) is symmetric, positive definite and of
    rigid-body form ``[[m I3, -m hat(c)], [m hat(c), I_o]]``.
    """
    name = "link_inertias"
    scale = max(1.0, float(np.max(np.abs(G))))
    if float(np.max(np.abs(G - G.T))) > 1e-9 * scale:
        raise ValidationError(name, "spatial inertia must be symmetric", index=index)
    m = float(G[0, 0])
    if float(np.max(np.abs(G[:3, :3] - m * _EYE3))) > 1e-9 * scale:
        raise ValidationError(
            name, "upper-left block must be m * I3 (a rigid body's mass)", index=index
        )
    B = G[3:, :3]  # = m hat(c)
    if float(np.max(np.abs(B + B.T))) > 1e-9 * scale:
        raise ValidationError(
            name, "coupling block must be m * hat(c) (skew-symmetric)", index=index
        )
    try:
        np.linalg.cholesky(G)
    except np.linalg.LinAlgError:
        raise ValidationError(
            name, "spatial inertia must be positive definite", index=index
        ) from None
    c = lie.vee(B) / m
    C = lie.hat(c)
    Ic = G[3:, 3:] + m * (C @ C)
    return m, c, 0.5 * (Ic + Ic.T)
