"""What a controller reads and reports each tick: :class:`HandObjectState`,
:class:`ControlTick` and the :class:`Controller` protocol.

These three types are the contract between the control laws of
:mod:`gforce.control` and whatever drives them -- a user's robot loop or the
simulator of :mod:`gforce.sim`.  A controller is a plain object:
``tau = controller(t, state)`` returns the joint torques (m,) in N m (N for
prismatic joints), ``controller.last`` is the :class:`ControlTick` of the
last call and ``controller.reset()`` clears integrators, warm starts and the
last tick.

Shapes (``m`` joints, ``d`` = 6 spatial or 3 planar, ``n`` contact-force
components; docs/conventions.md):

* ``q``, ``dq`` (m,): joint positions (rad, m) and velocities, the fingers
  stacked in the order :meth:`gforce.grasp.Hand.split` expects;
* ``pose`` (4, 4): ``g_po``, the object frame in the palm frame (planar
  systems: a rotation about z and a shift in the xy-plane);
* ``twist`` (d,): the object's **body** twist ``V^b_po = (v, w)``; planar
  ``(v_x, v_y, w_z)``;
* ``contact_forces`` (n,), optional: measured contact forces in the contact
  frames (the tactile sensors of the thesis' Assumption 5.1(c)).  When given,
  the coordinated laws close the internal-force loop ``K_I int e_f``; when
  None the loop is open (the desired squeeze is fed forward only).

Contract history: ``contact_forces`` (on the state) and ``saturated`` /
``infeasible`` (on the tick) were added after the first version, all with
defaults, so code written against the first version is unaffected.

>>> import numpy as np
>>> s = HandObjectState(q=np.zeros(4), dq=np.zeros(4), pose=np.eye(4), twist=np.zeros(3))
>>> s.t, s.contact_coords, s.contact_forces
(0.0, None, None)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .._validate import as_array, check_finite
from ..errors import NonFiniteError, ShapeError

__all__ = ["HandObjectState", "ControlTick", "Controller", "state_pose", "state_vector"]


def state_vector(x: Any, name: str, n: int) -> np.ndarray:
    """``x`` as a finite float (n,) array, cheaply (the controllers' per-tick input check).

    A float64 ndarray of the right shape is returned as is (no copy); one dot
    product tests finiteness.  Raises :class:`~gforce.errors.ShapeError` /
    :class:`~gforce.errors.NonFiniteError` naming ``name``.
    """
    a = x if type(x) is np.ndarray and x.dtype == np.float64 else as_array(x, name)
    if a.shape != (n,):
        raise ShapeError(name, f"expected shape ({n},), got {a.shape}")
    if not math.isfinite(a @ a):
        check_finite(a, name)
        raise NonFiniteError(name, "overflows (its entries are too large)")
    return a


def state_pose(g: Any, name: str = "pose") -> np.ndarray:
    """``g`` as a finite float (4, 4) array, cheaply (the controllers' per-tick pose check).

    A float64 (4, 4) ndarray is returned as is; anything else goes through
    :func:`~gforce._validate.as_array` (junk, complex and ragged input are refused).
    Not checked to be a rigid motion.  Raises a :class:`~gforce.errors.ValidationError`
    naming ``name``.
    """
    a = g if type(g) is np.ndarray and g.dtype == np.float64 else as_array(g, name)
    if a.shape != (4, 4):
        raise ShapeError(name, f"expected shape (4, 4), got {a.shape}")
    r = a.ravel()
    if not math.isfinite(r @ r):
        check_finite(a, name)
        raise NonFiniteError(name, "overflows (its entries are too large)")
    return a


@dataclass
class HandObjectState:
    """Measured state of hand and object at one instant (shapes in the module docstring).

    Attributes
    ----------
    q, dq:
        (m,) joint positions (rad or m) and velocities (rad/s or m/s).
    pose:
        (4, 4) ``g_po``, the object frame (at its centre of mass) in the palm frame.
    twist:
        (d,) the object's body twist ``(v, w)``, m/s and rad/s; planar ``(v_x, v_y, w_z)``.
    t:
        s (informational; controllers get ``t`` as an argument).
    contact_coords:
        Reserved for rolling contacts (Theorem 5.3); None for fixed contacts.
    contact_forces:
        (n,) measured contact forces in the contact frames (N, N m), or None.
    """

    q: np.ndarray
    dq: np.ndarray
    pose: np.ndarray
    twist: np.ndarray
    t: float = 0.0
    contact_coords: tuple | None = None
    contact_forces: np.ndarray | None = None


@dataclass
class ControlTick:
    """What one controller call computed.

    Attributes
    ----------
    t:
        s, the time the controller was called with.
    tau:
        (m,) commanded joint torques, N m.
    x:
        (n,) contact forces the law asked for (analytic or allocated, including
        the internal-force loop's correction), N / N m; None for laws without
        contacts.
    solution:
        The allocation's :class:`gforce.forces.ForceSolution` (``allocation="socp"``),
        else None.
    e_p, e_v:
        (d,) position/orientation error and velocity error in the law's
        parametrisation (m, rad; m/s, rad/s).
    e_f:
        (n,) internal-force error (Theorem 5.1, ``e_f`` in ``R^n``), N; None when
        the force loop is open (no measured contact forces) or absent.
    wall_time:
        s spent inside the controller call.
    saturated:
        True when the allocation was infeasible and the ``"saturate"`` policy
        replaced it (see ``infeasible``).
    infeasible:
        The :class:`gforce.errors.InfeasibleWrench` of a saturated tick, else None.
    """

    t: float
    tau: np.ndarray
    x: np.ndarray | None
    solution: Any | None
    e_p: np.ndarray
    e_v: np.ndarray
    e_f: np.ndarray | None
    wall_time: float
    saturated: bool = False
    infeasible: Any | None = None


@runtime_checkable
class Controller(Protocol):
    """A control law: ``tau = controller(t, state)`` from any loop."""

    def __call__(self, t: float, state: HandObjectState) -> np.ndarray:
        """Joint torques (m,) N m for the measured ``state`` at time ``t`` (s)."""
        ...

    def reset(self) -> None:
        """Clear integrators, warm starts and the last tick."""
        ...

    @property
    def last(self) -> ControlTick | None:
        """What the last call computed (None before the first call or after ``reset``)."""
        ...
