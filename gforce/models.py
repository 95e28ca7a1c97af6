"""Named models from the thesis, built from the hand model of :mod:`gforce.hand`.

:func:`two_finger_planar` -- the planar two-finger hand of Examples 4.3
(Fig. 4.6) and Section 5.3.3 (Fig. 5.4): two identical 2-link fingers with
unit links, bases ``spacing = 2`` apart, holding a block of width 2 with
point contacts with friction on its two vertical sides.

Layout (palm frame, metres, radians; docs/conventions.md):

* finger 1 (the thesis' ``theta_11, theta_12``) is the **right** finger, base
  at ``(+spacing/2, 0)``; link 1 at angle ``theta_11`` from +x, link 2 at
  ``theta_11 + theta_12`` (both joint axes +z);
* finger 2 (``theta_21, theta_22``) is the **left** finger, base at
  ``(-spacing/2, 0)``; link 1 at ``theta_21``, link 2 at ``theta_21 - theta_22``
  -- its second joint turns about **-z**, exactly as the thesis' ``J_2`` has it;
* the object frame sits at the block's centre, at the height of the
  contacts; contact 1 (finger 1) is at ``(+width/2, 0)`` with outward normal
  +x, contact 2 at ``(-width/2, 0)`` with outward normal -x.  The fingertips
  are points (the tool frames' origins), the contacts fixed.

Example 4.3's one-degree-of-freedom family (the object at ``alpha = 0``
moving vertically): ``theta_12 = pi - 2 theta_11``, ``theta_21 = pi -
theta_11`` and ``theta_21 - theta_22 = pi - (theta_11 + theta_12)`` (the
constraint as corrected in docs/thesis-errata.md), i.e. ``theta_22 = theta_12``; the
object's centre is at ``(0, 2 sin theta_11)``.

>>> import numpy as np
>>> hand = two_finger_planar(mu=0.5)
>>> g = hand.grasp_at(0.475)                  # Ex. 4.3's optimum
>>> g.G.shape, g.J_h.shape
((3, 4), (4, 4))
>>> np.round(hand.configuration(0.475)[0], 4).tolist()
[0.475, 2.1916, 2.6666, 2.1916]
>>> bool(g.force_closure())
True
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import lie
from ._validate import as_vector
from .chain import Chain, revolute_twist, spatial_inertia
from .errors import ValidationError
from .grasp import Grasp
from .hand import Contact, Finger, Hand, Object

__all__ = ["TwoFingerPlanar", "two_finger_planar", "two_link_ik"]


def two_link_ik(d: np.ndarray, l1: float, l2: float, bend: float = 1.0,
                index: int | None = None) -> tuple[float, float]:
    """Angles ``(phi_1, theta_2)`` of a planar 2-link arm reaching ``d`` (2,) from its base.

    ``phi_1`` is link 1's angle from +x and ``theta_2`` the elbow angle
    (link 2 at ``phi_1 + bend * theta_2``), ``theta_2 = acos((|d|^2 - l1^2 -
    l2^2) / (2 l1 l2))`` in ``[0, pi]``.  ``bend = +1`` bends the elbow
    counter-clockwise (elbow to the right of the base-to-tip line),
    ``-1`` clockwise.  Raises :class:`~gforce.errors.ValidationError` (naming
    ``pose`` and the finger ``index``) when ``d`` is out of reach.
    """
    r2 = float(d @ d)
    c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if not -1.0 - 1e-12 <= c2 <= 1.0 + 1e-12:
        raise ValidationError("pose", f"contact at distance {math.sqrt(r2):.6g} m from the "
                              f"finger base is out of reach (links {l1:g} + {l2:g} m)",
                              index=index, value=math.sqrt(r2))
    t2 = math.acos(max(-1.0, min(1.0, c2)))
    phi = math.atan2(float(d[1]), float(d[0]))
    beta = math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2))
    return phi - bend * beta, t2


@dataclass(frozen=True, eq=False)
class TwoFingerPlanar:
    """The planar two-finger hand of Ex. 4.3 / §5.3.3 with its object and contacts.

    Build it with :func:`two_finger_planar`.  ``q = (theta_11, theta_12,
    theta_21, theta_22)`` in the thesis' convention (module docstring).

    Attributes
    ----------
    hand:
        The :class:`~gforce.hand.Hand` (finger 1 right, finger 2 left).
    obj:
        The planar :class:`~gforce.hand.Object` (a block ``width x height``)
        at Ex. 4.3's pose for ``theta_11 = pi / 4``.
    contacts:
        The two :class:`~gforce.hand.Contact` (point contacts with friction).
    link_lengths, spacing, width:
        m.
    """

    hand: Hand
    obj: Object
    contacts: tuple[Contact, Contact]
    link_lengths: tuple[float, float]
    spacing: float
    width: float

    # -- kinematics ------------------------------------------------------------
    def inverse_kinematics(self, pose: Any) -> np.ndarray:
        """Joint angles ``q`` (4,) putting both fingertips on the contacts for an
        object pose ``(x, y, alpha)`` (m, m, rad; or (3, 3) SE(2)).

        Elbows outward (finger 1's to the right, finger 2's to the left), as
        in Figs. 4.6 and 5.4; raises :class:`~gforce.errors.ValidationError`
        if a contact is out of a finger's reach.
        """
        g = self.obj.with_pose(pose).pose
        l1, l2 = self.link_lengths
        q = np.zeros(4)
        for i, sign in ((0, 1.0), (1, -1.0)):
            p = g[:2, :2] @ np.array([sign * self.width / 2.0, 0.0]) + g[:2, 3]
            d = p - np.array([sign * self.spacing / 2.0, 0.0])
            phi1, t2 = two_link_ik(d, l1, l2, bend=sign, index=i)
            q[2 * i] = _wrap(phi1)
            q[2 * i + 1] = t2
        return q

    def configuration(self, theta11: float) -> tuple[np.ndarray, np.ndarray]:
        """Ex. 4.3's configuration at ``theta_11`` (rad): ``(q (4,), pose (x, y, alpha))``.

        The object stays at ``x = 0, alpha = 0`` and moves vertically; finger 1's
        link 2 is at the angle ``phi_2`` with ``l1 cos theta_11 + l2 cos phi_2 =
        (width - spacing)/2`` (elbow outward), so for the thesis' unit links and
        ``width = spacing``: ``theta_12 = pi - 2 theta_11``, ``theta_21 = pi -
        theta_11``, ``theta_22 = theta_12`` and ``y = 2 sin theta_11``.
        """
        t = float(as_vector([theta11], "theta11", 1)[0])
        l1, l2 = self.link_lengths
        c = ((self.width - self.spacing) / 2.0 - l1 * math.cos(t)) / l2
        if not -1.0 <= c <= 1.0:
            raise ValidationError("theta11", f"no configuration of the family at theta_11 = {t}",
                                  value=t)
        phi2 = math.acos(c)
        y = l1 * math.sin(t) + l2 * math.sin(phi2)
        t12 = phi2 - t
        q = np.array([t, t12, math.pi - t, t12])
        return q, np.array([0.0, y, 0.0])

    # -- grasps ------------------------------------------------------------------
    def grasp(self, q: Any, pose: Any, **kwargs: Any) -> Grasp:
        """The grasp at joints ``q`` (4,) and object pose ``(x, y, alpha)``
        (:meth:`gforce.grasp.Grasp.from_hand`; ``kwargs`` go there)."""
        return Grasp.from_hand(self.hand, self.obj.with_pose(pose), self.contacts, q, **kwargs)

    def grasp_at(self, theta11: float) -> Grasp:
        """Ex. 4.3's grasp at ``theta_11`` (rad) (see :meth:`configuration`)."""
        q, pose = self.configuration(theta11)
        return self.grasp(q, pose)

    def grasp_at_pose(self, pose: Any) -> Grasp:
        """The grasp with the object at ``pose`` and the fingers by :meth:`inverse_kinematics`."""
        return self.grasp(self.inverse_kinematics(pose), pose)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi if abs(a) > math.pi else a


def _finger(base_x: float, l1: float, l2: float, second_axis: float, masses: Any,
            com: Any, inertias: Any) -> Chain:
    """A planar 2R finger based at ``(base_x, 0)``; joint 2 about ``second_axis * z``."""
    ez = np.array([0.0, 0.0, 1.0])
    S = np.array([revolute_twist(ez, [base_x, 0.0, 0.0]),
                  revolute_twist(second_axis * ez, [base_x + l1, 0.0, 0.0])])
    home = lie.transform(None, [base_x + l1 + l2, 0.0, 0.0])
    if masses is None:
        return Chain(S, home)
    m = as_vector(masses, "masses", 2)
    h = np.array([l1 / 2.0, l2 / 2.0]) if com is None else as_vector(com, "com", 2)
    izz = m * np.array([l1, l2]) ** 2 / 12.0 if inertias is None else as_vector(
        inertias, "inertias", 2)
    L = np.array([lie.transform(None, [base_x + h[0], 0.0, 0.0]),
                  lie.transform(None, [base_x + l1 + h[1], 0.0, 0.0])])
    G = np.array([spatial_inertia(m[j], izz[j]) for j in range(2)])
    return Chain(S, home, link_frames=L, link_inertias=G)


def two_finger_planar(
    mu: float = 0.5,
    *,
    link_lengths: Sequence[float] = (1.0, 1.0),
    spacing: float = 2.0,
    width: float = 2.0,
    height: float = 2.0,
    object_mass: float = 1.0,
    masses: Sequence[float] | None = None,
    com: Sequence[float] | None = None,
    inertias: Sequence[float] | None = None,
) -> TwoFingerPlanar:
    """The thesis' planar two-finger hand (Figs. 4.6, 5.4) and its block.

    Parameters
    ----------
    mu:
        Coulomb friction coefficient of both point contacts (the thesis gives
        none; 0.5 by default).
    link_lengths:
        ``(l_1, l_2)`` of both fingers, m (thesis: unit links).
    spacing, width, height:
        Distance between the finger bases, block width and height, m
        (thesis: spacing = width = 2; the height does not enter ``G`` or ``J_h``).
    object_mass:
        kg; the block's ``I_zz`` is ``m (width^2 + height^2) / 12``.
    masses, com, inertias:
        Optional link masses ``(m_1, m_2)`` kg, joint-to-CoM distances
        ``(h_1, h_2)`` m (default mid-link) and ``I_zz`` about the CoM
        ``(m_1 d_1^2, m_2 d_2^2)`` kg m^2 (default slender rods) for §5.3.3's
        finger dynamics; without masses the chains have kinematics only.

    Returns a :class:`TwoFingerPlanar`; its :meth:`~TwoFingerPlanar.grasp_at`
    gives Ex. 4.3's grasp at ``theta_11``, :meth:`~TwoFingerPlanar.grasp_at_pose`
    the grasp for any reachable object pose.
    """
    l1, l2 = (float(v) for v in as_vector(link_lengths, "link_lengths", 2))
    for name, v in (("link_lengths", min(l1, l2)), ("spacing", spacing), ("width", width),
                    ("height", height)):
        if not (math.isfinite(v) and v > 0):
            raise ValidationError(name, f"must be finite and > 0 m, got {v!r}", value=v)
    s, w = float(spacing), float(width)
    f1 = Finger(_finger(s / 2.0, l1, l2, 1.0, masses, com, inertias))
    f2 = Finger(_finger(-s / 2.0, l1, l2, -1.0, masses, com, inertias))
    hand = Hand((f1, f2))
    c1 = Contact("point", mu=mu, point=[w / 2.0, 0.0], normal=[1.0, 0.0])
    c2 = Contact("point", mu=mu, point=[-w / 2.0, 0.0], normal=[-1.0, 0.0])
    izz = object_mass * (w * w + float(height) ** 2) / 12.0
    model = TwoFingerPlanar(hand, Object(None, object_mass, izz, None, planar=True), (c1, c2),
                            (l1, l2), s, w)
    _, pose = model.configuration(math.pi / 4.0)
    model = TwoFingerPlanar(hand, model.obj.with_pose(pose), (c1, c2), (l1, l2), s, w)
    model.grasp_at(math.pi / 4.0)  # validates mu and the geometry now, not at first use
    return model
