"""Named models from the thesis, built from the hand model of :mod:`gforce.hand`.

:func:`two_finger_planar` -- the planar two-finger hand of Examples 4.3
(Fig. 4.6) and Section 5.3.3 (Fig. 5.4): two identical 2-link fingers with
unit links, bases ``spacing = 2`` apart, holding a block of width 2 with
point contacts with friction on its two vertical sides.
:data:`SECTION_5_3_3` holds the link and object masses gforce uses for the
section's simulation (the thesis prints none) and
:func:`two_link_dynamics` the section's finger dynamics in absolute link
angles, as printed but corrected (docs/thesis-errata.md).

:func:`three_finger_spatial` -- a spatial hand of three fingers (3 joints
each, or 4 for a redundant hand) holding a sphere or a box under gravity, for
the coordinated control of chapter 5 in space.

:func:`four_finger_hand` -- four fingers of four joints each (abduction and
three flexions, Allegro-like link lengths and masses, :data:`ALLEGRO_LIKE`)
holding a ball with point contacts: the 16-joint hand of the control-tick
benchmark (redundant fingers, Theorem 5.2).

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
from ._validate import as_int, as_real, as_vector
from .chain import Chain, revolute_twist, spatial_inertia
from .errors import ValidationError
from .grasp import Grasp
from .hand import Contact, Finger, Hand, Object
from .surfaces import Box, Sphere

__all__ = ["TwoFingerPlanar", "two_finger_planar", "two_link_ik", "two_link_dynamics",
           "SECTION_5_3_3", "ThreeFingerSpatial", "three_finger_spatial", "FourFingerHand",
           "four_finger_hand", "ALLEGRO_LIKE"]


#: Lengths (m) and masses (kg) of the models are at most this (and at least its inverse).
_MAX_LENGTH = 1e6


def _length(v: Any, name: str) -> float:
    """A model length (m): a real number in ``[1e-6, 1e6]`` (beyond that it is not a hand,
    and squares of it are the model's areas and inertias)."""
    return as_real(v, name, lo=1.0 / _MAX_LENGTH, hi=_MAX_LENGTH)


def _mass(v: Any, name: str) -> float:
    return as_real(v, name, lo=1.0 / _MAX_LENGTH, hi=_MAX_LENGTH)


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
    d = as_vector(d, "d", 2)
    l1, l2 = _length(l1, "l1"), _length(l2, "l2")
    bend = as_real(bend, "bend")
    if bend not in (1.0, -1.0):
        raise ValidationError("bend", f"must be +1 or -1, got {bend!r}", value=bend)
    if not float(np.max(np.abs(d))) <= _MAX_LENGTH:
        raise ValidationError("d", f"beyond {_MAX_LENGTH:g} m is not a hand", value=d)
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
    tip_radius:
        m: 0 for point fingertips, else the radius of the spherical fingertips
        (centred at the tool frames) that roll on the block's sides.
    """

    hand: Hand
    obj: Object
    contacts: tuple[Contact, Contact]
    link_lengths: tuple[float, float]
    spacing: float
    width: float
    tip_radius: float = 0.0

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
            p = g[:2, :2] @ np.array([sign * (self.width / 2.0 + self.tip_radius), 0.0]) \
                + g[:2, 3]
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
        c = ((self.width + 2.0 * self.tip_radius - self.spacing) / 2.0 - l1 * math.cos(t)) / l2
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


def _positive_length(v: Any, name: str) -> float:
    if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            and v > 0):
        raise ValidationError(name, f"must be a finite number > 0 m, got {v!r}", value=v)
    return float(v)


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
    tip_radius: float | None = None,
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
    tip_radius:
        None (default): point fingertips and fixed contacts, as in the thesis.
        A radius (m): spherical fingertips centred at the tool frames that
        **roll** on the block's sides (rolling contacts, Theorem 5.3); the
        block then has a :class:`~gforce.surfaces.Box` surface and the family
        of :meth:`~TwoFingerPlanar.configuration` puts the balls' centres
        ``tip_radius`` outside its sides.

    Returns a :class:`TwoFingerPlanar`; its :meth:`~TwoFingerPlanar.grasp_at`
    gives Ex. 4.3's grasp at ``theta_11``, :meth:`~TwoFingerPlanar.grasp_at_pose`
    the grasp for any reachable object pose.
    """
    l1, l2 = (float(v) for v in as_vector(link_lengths, "link_lengths", 2))
    for i, v in enumerate((l1, l2)):
        if not (math.isfinite(v) and v > 0):
            raise ValidationError("link_lengths", f"must be finite and > 0 m, got {v!r}",
                                  index=i, value=v)
        _length(v, "link_lengths")
    s, w = _length(spacing, "spacing"), _length(width, "width")
    height = _length(height, "height")
    object_mass = _mass(object_mass, "object_mass")
    rolling = tip_radius is not None
    r = _positive_length(tip_radius, "tip_radius") if rolling else 0.0
    tip = Sphere(r) if rolling else None
    f1 = Finger(_finger(s / 2.0, l1, l2, 1.0, masses, com, inertias), tip=tip)
    f2 = Finger(_finger(-s / 2.0, l1, l2, -1.0, masses, com, inertias), tip=tip)
    hand = Hand((f1, f2))
    c1 = Contact("point", mu=mu, point=[w / 2.0, 0.0], normal=[1.0, 0.0], rolling=rolling)
    c2 = Contact("point", mu=mu, point=[-w / 2.0, 0.0], normal=[-1.0, 0.0], rolling=rolling)
    izz = object_mass * (w * w + float(height) ** 2) / 12.0
    surface = Box(w / 2.0, float(height) / 2.0, w / 2.0) if rolling else None
    model = TwoFingerPlanar(hand, Object(surface, object_mass, izz, None, planar=True),
                            (c1, c2), (l1, l2), s, w, r)
    _, pose = model.configuration(math.pi / 4.0)
    model = TwoFingerPlanar(hand, model.obj.with_pose(pose), (c1, c2), (l1, l2), s, w, r)
    model.grasp_at(math.pi / 4.0)  # validates mu and the geometry now, not at first use
    return model


# ---------------------------------------------------------------------------
# Section 5.3.3: the numbers and the finger dynamics
# ---------------------------------------------------------------------------

#: The §5.3.3 system's physical parameters (the thesis prints none): SI units.
#: ``link_masses`` (kg) and ``link_gyration`` (radii of gyration ``d_j``, m; the
#: slender rod ``l / sqrt(12)``) of both fingers' links, the CoM at mid-link;
#: the block's mass (kg, ``I_zz = m (w^2 + h^2) / 12``); the friction coefficient;
#: gravity in the plane of motion (m/s^2); and the circle ``(c1, c2, c3)`` (m, m,
#: rad) of the object trajectory ``x = c1 sin t, y = c2 + c1 cos t, alpha = c3 sin t``,
#: chosen so the grasp stays stable and manipulable, far from the fingers'
#: singularities, all along it.
SECTION_5_3_3: dict[str, Any] = {
    "link_masses": (1.0, 1.0),
    "link_gyration": (1.0 / math.sqrt(12.0), 1.0 / math.sqrt(12.0)),
    "object_mass": 1.0,
    "mu": 0.8,
    "gravity": (0.0, -9.81, 0.0),
    "circle": (0.2, 1.2, 0.2),
}


def two_link_dynamics(phi: Any, dphi: Any, masses: Sequence[float],
                      lengths: Sequence[float], com: Sequence[float],
                      gyration: Sequence[float], g: float = 9.81) -> tuple[np.ndarray, np.ndarray]:
    """§5.3.3's finger dynamics ``M(phi) ddphi + N(phi, dphi) = tau_phi``, corrected.

    In **absolute** link angles ``phi = (phi_1, phi_2)`` (rad, from +x; for
    finger 1 ``phi = (theta_11, theta_11 + theta_12)``, for finger 2
    ``(theta_21, theta_21 - theta_22)``), gravity ``g`` (m/s^2) along -y::

        M = [[m1 h1^2 + m1 d1^2 + m2 l1^2,  m2 l1 h2 cos(phi2 - phi1)],
             [m2 l1 h2 cos(phi2 - phi1),    m2 (h2^2 + d2^2)         ]]
        N = [-m2 l1 h2 dphi2^2 sin(phi2 - phi1) + (m1 h1 + m2 l1) g cos phi1,
             +m2 l1 h2 dphi1^2 sin(phi2 - phi1) + m2 h2 g cos phi2]

    ``M`` is as printed; the printed ``N`` has ``dphi2^2`` and a plus sign in
    both rows and the gravity terms ``m1 g l1 sin``, ``m2 g h2 sin`` (errata
    E27, E28 in docs/thesis-errata.md; the printed sines measure the angles from
    the direction of gravity, the cosines here from +x with gravity along -y);
    the form above follows from the Lagrangian.
    ``masses`` (kg), ``lengths``, ``com`` (joint to CoM ``h_j``), ``gyration``
    (``d_j``), m.  Returns ``M`` (2, 2) kg m^2 and ``N`` (2,) N m.  The joint
    torques of the chain follow as ``T^T tau_phi`` with ``dphi = T dtheta``.

    >>> M, N = two_link_dynamics([0.0, 0.0], [0.0, 0.0], (1, 1), (1, 1), (0.5, 0.5),
    ...                          (0.1, 0.1), g=10.0)
    >>> M.round(3).tolist(), N.round(3).tolist()
    ([[1.26, 0.5], [0.5, 0.26]], [15.0, 5.0])
    """
    p1, p2 = (float(v) for v in as_vector(phi, "phi", 2))
    w1, w2 = (float(v) for v in as_vector(dphi, "dphi", 2))
    m1, m2 = (float(v) for v in masses)
    l1 = float(lengths[0])
    h1, h2 = (float(v) for v in com)
    d1, d2 = (float(v) for v in gyration)
    c, s = math.cos(p2 - p1), math.sin(p2 - p1)
    M = np.array([[m1 * h1 * h1 + m1 * d1 * d1 + m2 * l1 * l1, m2 * l1 * h2 * c],
                  [m2 * l1 * h2 * c, m2 * (h2 * h2 + d2 * d2)]])
    N = np.array([-m2 * l1 * h2 * w2 * w2 * s + (m1 * h1 + m2 * l1) * g * math.cos(p1),
                  m2 * l1 * h2 * w1 * w1 * s + m2 * h2 * g * math.cos(p2)])
    return M, N


# ---------------------------------------------------------------------------
# A spatial three-finger hand
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ThreeFingerSpatial:
    """A spatial hand of three fingers holding a sphere or a box (build with
    :func:`three_finger_spatial`).

    Attributes
    ----------
    hand:
        The :class:`~gforce.grasp.Hand`: three fingers with link inertias.
    obj:
        The :class:`~gforce.grasp.Object` (frame at its centre of mass) at its
        nominal pose above the palm.
    contacts:
        Three point contacts with friction, one per finger (fixed contacts).
    q_nominal:
        (m,) joint angles putting the fingertips on the contacts at the
        nominal pose, rad (elbows bent outward).
    shape, joints_per_finger:
        ``"sphere"`` or ``"box"``; 3 (non-redundant) or 4 (redundant).
    """

    hand: Hand
    obj: Object
    contacts: tuple[Contact, ...]
    q_nominal: np.ndarray
    shape: str
    joints_per_finger: int


def _flexion_finger(base: np.ndarray, u: np.ndarray, lengths: Sequence[float], h0: float,
                    link_mass: float | Sequence[float]) -> Chain:
    """One finger of :func:`three_finger_spatial`, all in the palm frame.

    Joint 1 turns about the vertical through ``base`` (3,) (abduction); the
    others about the horizontal ``t = z x u`` (flexion), the first of them
    ``h0`` above the base, each next one a link length above the previous one
    at home (links straight up).  The tool frame (the point fingertip) sits at
    the tip of the last link, axes aligned with the palm.  Links are slender
    rods of ``link_mass`` kg along their length (link 1, the short post, too);
    a sequence gives each link's mass (post first).
    """
    ez = np.array([0.0, 0.0, 1.0])
    t = np.cross(ez, u)
    heights = np.concatenate([[0.0, h0], h0 + np.cumsum(lengths)])
    pts = [base + heights[j] * ez for j in range(len(heights))]
    axes = [ez] + [t] * len(lengths)
    S = np.array([revolute_twist(axes[j], pts[j]) for j in range(len(axes))])
    home = lie.transform(None, pts[-1])
    seg = np.diff(heights)                       # link j runs from joint j to joint j + 1
    masses = np.broadcast_to(np.asarray(link_mass, dtype=float), seg.shape)
    frames, inertias = [], []
    for j, ell in enumerate(seg):
        frames.append(lie.transform(None, pts[j] + 0.5 * ell * ez))
        izz = masses[j] * ell * ell / 12.0
        Ic = np.diag([izz, izz, max(1e-3 * izz, 1e-9)])
        inertias.append(spatial_inertia(masses[j], Ic))
    return Chain(S, home, link_frames=np.array(frames), link_inertias=np.array(inertias))


def three_finger_spatial(
    shape: str = "sphere",
    joints_per_finger: int = 3,
    *,
    mu: float = 0.8,
    object_mass: float = 0.2,
    size: float = 0.04,
    height: float = 0.09,
    palm_radius: float = 0.07,
    link_mass: float = 0.03,
    tip_radius: float | None = None,
) -> ThreeFingerSpatial:
    """A spatial hand of three fingers around a sphere or a box (palm at z = 0, z up).

    Parameters
    ----------
    shape:
        ``"sphere"``: a ball of radius ``size`` touched 20 degrees below its
        equator at azimuths 0, 120 and 240 deg by fingers based on a circle of
        ``palm_radius`` around the palm centre.  ``"box"``: a cube of side
        ``2 size`` touched on its +x face by finger 0 and on its -x face by
        fingers 1 and 2 (at ``y = +-size/2``), a quarter of the side below the
        centre, the thumb opposing two fingers.
    joints_per_finger:
        3 (abduction + two flexion joints: ``J_h`` square, Theorem 5.1) or 4
        (abduction + three flexion joints: one internal motion per finger,
        Theorem 5.2).
    mu:
        Friction coefficient of the point contacts.
    object_mass:
        kg; the inertia is the solid ball's ``2/5 m r^2`` or the cube's ``m s^2 / 6``.
    size:
        Ball radius or half the cube's side, m.
    height:
        Height of the object's centre above the palm, m.
    palm_radius:
        Distance of the finger bases from the palm's centre line, m.
    link_mass:
        kg per link (slender rods).
    tip_radius:
        None (default): point fingertips, fixed contacts.  A radius (m):
        spherical fingertips centred at the tool frames, touching the object at
        the same points and **rolling** on it (rolling contacts, Theorem 5.3);
        the box then has a :class:`~gforce.surfaces.Box` surface.

    >>> h = three_finger_spatial()
    >>> h.hand.m, [c.mu for c in h.contacts], h.q_nominal.shape
    (9, [0.8, 0.8, 0.8], (9,))
    >>> g = Grasp.from_hand(h.hand, h.obj, h.contacts, h.q_nominal)
    >>> g.G.shape, g.J_h.shape, bool(g.is_force_closure())
    ((6, 9), (9, 9), True)
    """
    if not isinstance(shape, str) or shape not in ("sphere", "box"):
        raise ValidationError("shape", f"must be 'sphere' or 'box', got {shape!r:.60}",
                              value=shape)
    if as_int(joints_per_finger, "joints_per_finger") not in (3, 4):
        raise ValidationError("joints_per_finger", f"must be 3 or 4, got {joints_per_finger!r}",
                              value=joints_per_finger)
    mu = as_real(mu, "mu", lo=0.0, lo_open=True)
    object_mass, link_mass = _mass(object_mass, "object_mass"), _mass(link_mass, "link_mass")
    size, height = _length(size, "size"), _length(height, "height")
    palm_radius = _length(palm_radius, "palm_radius")
    r = float(size)
    if shape == "sphere":
        beta = math.radians(-20.0)
        az = [0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0]
        normals = [np.array([math.cos(beta) * math.cos(a), math.cos(beta) * math.sin(a),
                             math.sin(beta)]) for a in az]
        points = [r * n for n in normals]
        radial = [np.array([math.cos(a), math.sin(a), 0.0]) for a in az]
        bases = [palm_radius * u for u in radial]
        surface = Sphere(r)
        inertia = 0.4 * object_mass * r * r * np.eye(3)
    else:
        z = -0.5 * r
        points = [np.array([r, 0.0, z]), np.array([-r, 0.5 * r, z]), np.array([-r, -0.5 * r, z])]
        normals = [np.array([1.0, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0]),
                   np.array([-1.0, 0.0, 0.0])]
        radial = [n.copy() for n in normals]
        bases = [np.array([palm_radius, 0.0, 0.0]), np.array([-palm_radius, 0.5 * r, 0.0]),
                 np.array([-palm_radius, -0.5 * r, 0.0])]
        surface = Box(r, r, r) if tip_radius is not None else None
        inertia = object_mass * (2.0 * r) ** 2 / 6.0 * np.eye(3)
    rolling = tip_radius is not None
    rt = _positive_length(tip_radius, "tip_radius") if rolling else 0.0
    tips = [p + rt * n for p, n in zip(points, normals, strict=True)]   # fingertip centres
    h0 = 0.02
    # link lengths: reach ~1.4x the base-to-contact distance, elbows well bent
    reach = max(float(np.linalg.norm(p + np.array([0, 0, height]) - b - np.array([0, 0, h0])))
                for p, b in zip(tips, bases, strict=True))
    lengths = ([0.75 * reach, 0.65 * reach] if joints_per_finger == 3
               else [0.55 * reach, 0.5 * reach, 0.4 * reach])
    fingers = tuple(Finger(_flexion_finger(b, u, lengths, h0, link_mass),
                           tip=Sphere(rt) if rolling else None)
                    for b, u in zip(bases, radial, strict=True))
    hand = Hand(fingers)
    pose = lie.transform(None, [0.0, 0.0, float(height)])
    obj = Object(surface, float(object_mass), inertia, pose)
    contacts = tuple(Contact("point", mu=float(mu), point=p, normal=n, rolling=rolling)
                     for p, n in zip(points, normals, strict=True))
    q = np.concatenate([_flexion_ik(p + pose[:3, 3], b, u, lengths, h0)
                        for p, b, u in zip(tips, bases, radial, strict=True)])
    return ThreeFingerSpatial(hand, obj, contacts, q, shape, joints_per_finger)


def _flexion_ik(target: np.ndarray, base: np.ndarray, u: np.ndarray, lengths: Sequence[float],
                h0: float) -> np.ndarray:
    """Joint angles of a :func:`_flexion_finger` putting its tip at ``target`` (3,), m.

    The abduction angle turns the finger's plane onto the target; in that
    plane (X along ``u`` after the turn, Y up) the flexion joints solve a
    planar 2-link problem (3 flexion joints: the first two links keep a fixed
    relative bend of 0.5 rad), elbow bent outward.  Positive flexion tilts a
    link towards +X.
    """
    d = target - base
    ang = math.atan2(d[1], d[0]) - math.atan2(u[1], u[0])
    # the finger plane contains the target with X = +-horizontal distance
    a1 = (ang + math.pi) % (2.0 * math.pi) - math.pi
    X = math.hypot(d[0], d[1])
    if abs(a1) > math.pi / 2:                    # the target is behind: reach over with X < 0
        a1 = (a1 + math.pi + math.pi) % (2.0 * math.pi) - math.pi
        X = -X
    Y = d[2] - h0
    if len(lengths) == 2:
        l1, l2 = lengths
        bend = 1.0 if X < 0 else -1.0            # elbow outward (away from the object)
        phi, t2 = two_link_ik(np.array([X, Y]), l1, l2, bend=bend, index=None)
        # planar angle from +X is pi/2 - theta for a link tilted by theta
        th1 = math.pi / 2 - phi
        th2 = -bend * t2
        return np.array([a1, th1, th2])
    l1, l2, l3 = lengths
    rel = 0.5 if X < 0 else -0.5
    # links 1-2 with a fixed bend act as one virtual link from joint 2 to joint 4
    c = math.hypot(l1 + l2 * math.cos(rel), l2 * math.sin(rel))
    off = math.atan2(l2 * math.sin(rel), l1 + l2 * math.cos(rel))
    bend = 1.0 if X < 0 else -1.0
    phi, t2 = two_link_ik(np.array([X, Y]), c, l3, bend=bend, index=None)
    th1 = math.pi / 2 - phi + off
    th2 = -rel
    th3 = -bend * t2 - off + rel
    return np.array([a1, th1, th2, th3])


# ---------------------------------------------------------------------------
# A four-finger, 16-joint hand
# ---------------------------------------------------------------------------

#: Allegro-like finger dimensions: the base post ``h0`` and the three flexion
#: links ``lengths`` (proximal, middle, distal with its tip), m; the mass of each
#: link (post first), kg.
ALLEGRO_LIKE = {"h0": 0.0164, "lengths": (0.054, 0.0384, 0.0437),
                "link_masses": (0.0119, 0.065, 0.0355, 0.0264)}


@dataclass(frozen=True, eq=False)
class FourFingerHand:
    """Four fingers of four joints holding a ball (build with :func:`four_finger_hand`).

    Attributes
    ----------
    hand:
        The :class:`~gforce.grasp.Hand`: four fingers (abduction + three flexions)
        with link inertias, 16 joints.
    obj:
        The ball (frame at its centre) at its nominal pose above the palm.
    contacts:
        Four point contacts with friction (fixed contacts).
    q_nominal:
        (16,) joint angles putting the fingertips on the contacts at the nominal
        pose, rad.
    """

    hand: Hand
    obj: Object
    contacts: tuple[Contact, ...]
    q_nominal: np.ndarray


def four_finger_hand(*, mu: float = 0.8, object_mass: float = 0.2, radius: float = 0.035,
                     height: float = 0.11, palm_radius: float = 0.08,
                     contact_latitude: float = -20.0) -> FourFingerHand:
    """A 16-joint hand: four Allegro-like fingers around a ball (palm at z = 0, z up).

    The fingers (:data:`ALLEGRO_LIKE`: a 16.4 mm post, links of 54, 38.4 and
    43.7 mm, 0.14 kg per finger) stand on a circle of ``palm_radius`` m at
    azimuths 0, 90, 180 and 270 degrees, each turning about the vertical through
    its base (abduction) and then about three horizontal axes (flexion); the
    ball (radius ``radius`` m, ``object_mass`` kg, solid-ball inertia) sits with
    its centre ``height`` m above the palm and is touched at
    ``contact_latitude`` degrees (below the equator when negative) at the
    fingers' azimuths, point contacts with friction ``mu``.  Each finger has one
    internal motion (4 joints, 3 contact-force components): Theorem 5.2.

    >>> h = four_finger_hand()
    >>> h.hand.k, h.hand.m, h.q_nominal.shape
    (4, 16, (16,))
    >>> g = Grasp.from_hand(h.hand, h.obj, h.contacts, h.q_nominal)
    >>> g.G.shape, g.J_h.shape, bool(g.force_closure())
    ((6, 12), (12, 16), True)
    """
    from .surfaces import Sphere

    for name, v in (("mu", mu), ("object_mass", object_mass), ("radius", radius),
                    ("height", height), ("palm_radius", palm_radius)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValidationError(name, f"must be a finite number > 0, got {v!r}", value=v)
    if not (isinstance(contact_latitude, (int, float)) and -90.0 < contact_latitude < 90.0):
        raise ValidationError("contact_latitude", f"must be in (-90, 90) degrees, got "
                              f"{contact_latitude!r}", value=contact_latitude)
    p = ALLEGRO_LIKE
    beta = math.radians(float(contact_latitude))
    az = [0.5 * math.pi * i for i in range(4)]
    radial = [np.array([math.cos(a), math.sin(a), 0.0]) for a in az]
    normals = [math.cos(beta) * u + np.array([0.0, 0.0, math.sin(beta)]) for u in radial]
    points = [float(radius) * nrm for nrm in normals]
    bases = [float(palm_radius) * u for u in radial]
    fingers = tuple(Finger(_flexion_finger(b, u, p["lengths"], p["h0"], p["link_masses"]))
                    for b, u in zip(bases, radial, strict=True))
    pose = lie.transform(None, [0.0, 0.0, float(height)])
    obj = Object(Sphere(float(radius)), float(object_mass),
                 0.4 * object_mass * radius * radius * np.eye(3), pose)
    contacts = tuple(Contact("point", mu=float(mu), point=pt, normal=nrm)
                     for pt, nrm in zip(points, normals, strict=True))
    q = np.concatenate([_flexion_ik(pt + pose[:3, 3], b, u, p["lengths"], p["h0"])
                        for pt, b, u in zip(points, bases, radial, strict=True)])
    return FourFingerHand(Hand(fingers), obj, contacts, q)
