"""The hand-object system a model-based controller and the simulator both start from.

A :class:`HandObjectSystem` is a :class:`~gforce.grasp.Hand` whose fingers
carry link inertias, an :class:`~gforce.grasp.Object` with mass and inertia
(its frame at the centre of mass), one fixed :class:`~gforce.grasp.Contact`
per finger (eq. 3.57) and the gravity vector, all in the palm frame, SI
units.  It builds the grasp once (:meth:`HandObjectSystem.grasp`, via
:meth:`gforce.grasp.Grasp.from_hand` and its per-tick
:meth:`~gforce.grasp.Grasp.update`), solves the fingers' inverse kinematics
for an object pose and gives consistent initial states.

The contact point on each fingertip is the contact's ``tip_point`` (tool
frame) or, without one, the tool frame's origin (a point fingertip).

Three named systems:

* :meth:`HandObjectSystem.two_finger_planar` -- the thesis' §5.3.3 system
  (Fig. 5.4) with the masses of :data:`gforce.models.SECTION_5_3_3` and
  gravity in the plane;
* :meth:`HandObjectSystem.three_finger_spatial` -- three fingers of 3 (or 4,
  redundant) joints around a sphere or a box under gravity
  (:func:`gforce.models.three_finger_spatial`);
* :meth:`HandObjectSystem.four_finger_hand` -- four Allegro-like fingers of 4
  joints (16 in all) around a ball under gravity
  (:func:`gforce.models.four_finger_hand`).

>>> import numpy as np
>>> sys = HandObjectSystem.two_finger_planar()
>>> sys.planar, sys.m, sys.n, sys.d
(True, 4, 4, 3)
>>> s0 = sys.initial_state()
>>> bool(np.max(sys.contact_gaps(s0.q, s0.pose)) < 1e-9)
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import lie
from .._validate import as_vector
from ..cones import ContactModel
from ..errors import ContactError, ShapeError, ValidationError
from ..grasp import Contact, Grasp, GraspState, Hand, Object
from .state import HandObjectState

__all__ = ["HandObjectSystem"]


@dataclass(frozen=True, eq=False)
class HandObjectSystem:
    """A hand holding an object with fixed contacts, under gravity (thesis §5.3.1).

    Parameters
    ----------
    hand:
        The hand; every finger's chain needs link inertias (``Chain.has_inertias``).
    obj:
        The object: mass (kg) and inertia about its centre of mass (3, 3) kg m^2
        (planar: ``I_zz``); its frame is at the centre of mass and its pose
        the nominal pose.
    contacts:
        One contact per finger: fixed (eq. 3.57) or rolling (eq. 3.58; the
        finger needs a tip surface and the object a surface).
    gravity:
        (3,) m/s^2 in the palm frame (default ``(0, 0, -9.81)``); planar
        systems need it in the xy-plane, e.g. ``(0, -9.81, 0)``.
    q_nominal:
        (m,) a configuration near the grasp, the seed of the inverse kinematics
        (default: zeros).
    name:
        A label for logs and plots.
    """

    hand: Hand
    obj: Object
    contacts: tuple[Contact, ...]
    gravity: Any = (0.0, 0.0, -9.81)
    q_nominal: Any = None
    name: str = ""
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.hand, Hand):
            raise ValidationError("hand", f"expected a gforce Hand, got "
                                  f"{type(self.hand).__name__}", value=self.hand)
        if not isinstance(self.obj, Object):
            raise ValidationError("obj", f"expected a gforce Object, got "
                                  f"{type(self.obj).__name__}", value=self.obj)
        try:
            cs = tuple(self.contacts)
        except TypeError:
            raise ValidationError("contacts", "expected a sequence of Contact") from None
        if len(cs) != self.hand.k:
            raise ShapeError("contacts", f"expected one contact per finger ({self.hand.k}), "
                             f"got {len(cs)}", value=len(cs))
        for i, c in enumerate(cs):
            if not isinstance(c, Contact):
                raise ValidationError("contacts", f"expected a Contact, got "
                                      f"{type(c).__name__}", index=i, value=c)
            if c.rolling and (self.hand.fingers[i].tip is None or self.obj.surface is None):
                raise ContactError("contacts", "a rolling contact needs a fingertip surface "
                                   "(Finger(tip=...)) and an object surface "
                                   "(Object(surface=...))", index=i)
            if c.tip_point is None and self.hand.fingers[i].tip is not None and not c.rolling:
                raise ContactError("contacts", "a finger with a tip surface needs the contact's "
                                   "tip_point (in the tool frame)", index=i)
        object.__setattr__(self, "contacts", cs)
        for i, f in enumerate(self.hand.fingers):
            if not f.chain.has_inertias:
                raise ValidationError("hand", "every finger needs link inertias for the "
                                      "dynamics (Chain(..., link_inertias=...) or "
                                      "Chain.planar(..., masses=...))", index=i)
        if self.obj.inertia is None:
            raise ValidationError("obj", "the object needs an inertia (Object(..., inertia=...))")
        g = as_vector(self.gravity, "gravity", 3).copy()
        if self.obj.planar and abs(g[2]) > 0.0:
            raise ValidationError("gravity", f"a planar system needs gravity in the xy-plane "
                                  f"(g_z = 0), got {g.tolist()}", value=g)
        g.setflags(write=False)
        object.__setattr__(self, "gravity", g)
        m = self.hand.m
        qn = np.zeros(m) if self.q_nominal is None else as_vector(self.q_nominal, "q_nominal",
                                                                  m).copy()
        qn.setflags(write=False)
        object.__setattr__(self, "q_nominal", qn)
        object.__setattr__(self, "name", str(self.name))

    # -- sizes -----------------------------------------------------------------
    @property
    def planar(self) -> bool:
        """True for a planar system (``d = 3``)."""
        return self.obj.planar

    @property
    def d(self) -> int:
        """Object twist / wrench dimension: 6, or 3 planar."""
        return 3 if self.planar else 6

    @property
    def m(self) -> int:
        """Number of joints."""
        return self.hand.m

    @property
    def k(self) -> int:
        """Number of fingers (= contacts)."""
        return self.hand.k

    @property
    def n(self) -> int:
        """Number of contact-force components."""
        return sum(ContactModel.parse(c.model, planar=self.planar, index=i).dim
                   for i, c in enumerate(self.contacts))

    @property
    def rolling(self) -> tuple[bool, ...]:
        """Per contact: True for a rolling contact (Theorem 5.3), False for a fixed one."""
        return tuple(bool(c.rolling) for c in self.contacts)

    @property
    def tip_points(self) -> np.ndarray:
        """(k, 3) the contact point on each fingertip in its tool frame, m (rolling
        contacts: where they touch at the nominal configuration)."""
        out = np.zeros((self.k, 3))
        for i, c in enumerate(self.contacts):
            if c.rolling:
                out[i] = self.grasp().structure.tip_points[i]
            elif c.tip_point is not None:
                out[i] = as_vector(c.tip_point, "tip_point", 3)
        return out

    # -- grasp -------------------------------------------------------------------
    def grasp(self, q: Any = None, pose: Any = None) -> Grasp:
        """The grasp at joints ``q`` (m,) and object pose ``pose`` (default: nominal).

        Built once by :meth:`gforce.grasp.Grasp.from_hand` at the first call
        (which checks that the fingertips touch the contacts, within 1e-6 m);
        later calls use :meth:`~gforce.grasp.Grasp.update` (no touch check; see
        :meth:`contact_gaps`), which returns a new :class:`~gforce.grasp.Grasp`
        -- for a loop keep a :meth:`grasp_state` instead.
        """
        qq = self.q_nominal if q is None else q
        base = self._cache.get("grasp")
        if base is None:
            g_po = self.obj.pose if pose is None else self.obj.with_pose(pose).pose
            cs = tuple(c if c.rolling else Contact(
                c.model, c.mu, c.gamma, c.point, c.normal, c.u, c.chart,
                np.zeros(3) if c.tip_point is None else c.tip_point, c.elliptic, False)
                for c in self.contacts)
            base = Grasp.from_hand(self.hand, self.obj.with_pose(g_po), cs, qq)
            self._cache["grasp"] = base
            return base
        return base.update(qq, pose, touch_tol=None)

    def grasp_state(self, q: Any = None, pose: Any = None) -> GraspState:
        """A new per-tick :class:`~gforce.grasp.GraspState` of the grasp at ``q``, ``pose``.

        Keep it and call its ``update(q, pose, touch_tol=None)`` every tick: it
        rewrites ``J_h`` in place (``G`` is fixed); the controllers' own per-tick
        terms come from :class:`~gforce.control.dynamics.HandObjectDynamics`.
        """
        st = self.grasp().state()
        if q is not None or pose is not None:
            st.update(self.q_nominal if q is None else q,
                      self.obj.pose if pose is None else pose, touch_tol=None)
        return st

    def contact_points(self, pose: Any = None) -> np.ndarray:
        """(k, 3) the contact points on the object in the palm frame at ``pose``, m."""
        g = self.obj.pose if pose is None else self.obj.with_pose(pose).pose
        P = self._object_points()
        return P @ g[:3, :3].T + g[:3, 3]

    def fingertip_points(self, q: Any) -> np.ndarray:
        """(k, 3) the contact points on the fingertips in the palm frame at ``q``, m."""
        qs = self.hand.split(q)
        tips = self.tip_points
        out = np.zeros((self.k, 3))
        for i, f in enumerate(self.hand.fingers):
            g = f.pose(qs[i])
            out[i] = g[:3, :3] @ tips[i] + g[:3, 3]
        return out

    def contact_gaps(self, q: Any, pose: Any = None) -> np.ndarray:
        """(k,) distance between each fingertip's contact point and the object's, m."""
        return np.linalg.norm(self.fingertip_points(q) - self.contact_points(pose), axis=1)

    def _object_points(self) -> np.ndarray:
        P = self._cache.get("object_points")
        if P is None:
            g = self.grasp()
            P = np.zeros((self.k, 3))
            P[:, :g.positions.shape[1]] = g.positions
            self._cache["object_points"] = P
        return P

    # -- kinematics ----------------------------------------------------------------
    def inverse_kinematics(self, pose: Any = None, q_guess: Any = None, *, tol: float = 1e-12,
                           max_iter: int = 100) -> np.ndarray:
        """Joints ``q`` (m,) putting every fingertip's contact point on the object's at ``pose``.

        Per finger, Newton steps on the contact point's position (3 equations,
        2 planar) from ``q_guess`` (default :attr:`q_nominal`); a redundant
        finger takes least-norm steps, so it stays near the guess.  Raises
        :class:`~gforce.errors.ValidationError` naming ``pose`` and the finger
        when a contact is out of reach (no convergence to ``tol`` m).
        """
        targets = self.contact_points(pose)
        q0 = self.q_nominal if q_guess is None else as_vector(q_guess, "q_guess", self.m)
        qs = self.hand.split(np.array(q0, dtype=float))
        tips = self.tip_points
        rows = slice(0, 2) if self.planar else slice(0, 3)
        out = []
        for i, f in enumerate(self.hand.fingers):
            qi = qs[i].copy()
            res = math.inf
            for _ in range(max_iter):
                g = f.pose(qi)
                p = g[:3, :3] @ tips[i] + g[:3, 3]
                r = (targets[i] - p)[rows]
                res = float(np.linalg.norm(r))
                if res <= tol:
                    break
                J = f.jacobian(qi)
                Jp = (J[:3] - lie._hat(p) @ J[3:])[rows]
                step = np.linalg.lstsq(Jp, r, rcond=None)[0]
                nrm = float(np.linalg.norm(step))
                if nrm > 0.5:                     # rad: keep Newton inside its basin
                    step *= 0.5 / nrm
                qi = qi + step
            if not res <= max(tol, 1e-9):
                raise ValidationError("pose", f"finger {i} cannot reach its contact at "
                                      f"{np.round(targets[i], 9).tolist()} (residual "
                                      f"{res:.3g} m after {max_iter} Newton steps)",
                                      index=i, value=res)
            out.append(qi)
        return np.concatenate(out)

    def initial_state(self, q0: Any = None, pose0: Any = None, twist0: Any = None
                      ) -> HandObjectState:
        """A :class:`HandObjectState` consistent with the contacts.

        ``pose0``: the object pose (default nominal); ``q0``: the joints (default:
        :meth:`inverse_kinematics` at ``pose0``; given ones are checked to
        touch, within 1e-6 m); ``twist0`` (d,): the object's body twist (default
        zero), the joint rates then being ``J_h^+ G^T twist0`` (Problem 3.1(b)).
        With rolling contacts the state carries their coordinates
        (``contact_coords``), read off the poses (the inverse kinematics keeps
        the nominal contact points, so away from the nominal configuration the
        surfaces must still be tangent there, else a ContactError).
        """
        g = self.obj.pose if pose0 is None else self.obj.with_pose(pose0).pose
        if q0 is None:
            q = self.inverse_kinematics(g)
        else:
            q = as_vector(q0, "q0", self.m).copy()
            gaps = self.contact_gaps(q, g)
            i = int(np.argmax(gaps))
            if gaps[i] > 1e-6:
                raise ContactError("q0", f"finger {i}'s contact point is {gaps[i]:.3g} m from "
                                   f"contact {i} on the object", index=i, value=float(gaps[i]))
        V = np.zeros(self.d) if twist0 is None else as_vector(twist0, "twist0", self.d).copy()
        dq = np.zeros(self.m) if not np.any(V) else self.grasp(q, g).joint_velocity(V).qdot
        coords = self._rolling_coordinates(q, g) if any(self.rolling) else None
        return HandObjectState(q=q, dq=dq, pose=g.copy(), twist=V, t=0.0, contact_coords=coords)

    def _rolling_coordinates(self, q: np.ndarray, g: np.ndarray) -> tuple:
        """The rolling contacts' coordinates at ``q``, ``g`` (ContactError unless tangent)."""
        qs = self.hand.split(q)
        P = self.contact_points(g)
        obj = self.obj.with_pose(g)
        return tuple(c.rolling_coordinates(self.hand.fingers[i], obj, i,
                                           self.hand.fingers[i].pose(qs[i]), P[i])
                     if c.rolling else None for i, c in enumerate(self.contacts))

    # -- named systems -----------------------------------------------------------------
    @classmethod
    def two_finger_planar(cls, mu: float | None = None, *, link_masses: Any = None,
                          link_gyration: Any = None, object_mass: float | None = None,
                          gravity: Any = None, theta11: float = math.pi / 4.0,
                          tip_radius: float | None = None) -> HandObjectSystem:
        """The thesis' §5.3.3 system (Fig. 5.4), built from :func:`gforce.models.two_finger_planar`.

        Unit links, finger spacing and block width 2 m, point contacts with
        friction; defaults from :data:`gforce.models.SECTION_5_3_3` (link masses
        1 kg with slender-rod radii of gyration, CoM mid-link, a 1 kg block,
        ``mu = 0.8``, gravity ``(0, -9.81, 0)``).  The nominal configuration is
        Ex. 4.3's family at ``theta11`` (rad), the object at ``(0, 2 sin theta11, 0)``.
        ``tip_radius`` (m): ball fingertips of that radius rolling on the block's
        sides instead of point fingertips (rolling contacts, Theorem 5.3).
        """
        from ..models import SECTION_5_3_3, two_finger_planar

        p = SECTION_5_3_3
        lm = as_vector(p["link_masses"] if link_masses is None else link_masses,
                       "link_masses", 2)
        dg = as_vector(p["link_gyration"] if link_gyration is None else link_gyration,
                       "link_gyration", 2)
        model = two_finger_planar(p["mu"] if mu is None else mu, masses=lm,
                                  inertias=lm * dg * dg,
                                  object_mass=p["object_mass"] if object_mass is None
                                  else object_mass, tip_radius=tip_radius)
        q, pose = model.configuration(theta11)
        obj = model.obj.with_pose(pose)
        return cls(model.hand, obj, model.contacts,
                   p["gravity"] if gravity is None else gravity, q, name="two_finger_planar")

    @classmethod
    def three_finger_spatial(cls, shape: str = "sphere", joints_per_finger: int = 3, *,
                             gravity: Any = (0.0, 0.0, -9.81), **model_options: Any
                             ) -> HandObjectSystem:
        """Three fingers of 3 joints (or 4: redundant) around a sphere or a box, under gravity.

        See :func:`gforce.models.three_finger_spatial` for the geometry and
        ``model_options`` (``mu``, ``object_mass``, ``size``, ...).
        """
        from ..models import three_finger_spatial

        h = three_finger_spatial(shape, joints_per_finger, **model_options)
        return cls(h.hand, h.obj, h.contacts, gravity, h.q_nominal,
                   name=f"three_finger_{shape}_{joints_per_finger}")

    @classmethod
    def four_finger_hand(cls, *, gravity: Any = (0.0, 0.0, -9.81), **model_options: Any
                         ) -> HandObjectSystem:
        """Four Allegro-like fingers of 4 joints (16 in all) around a ball, under gravity.

        See :func:`gforce.models.four_finger_hand` for the geometry and
        ``model_options`` (``mu``, ``object_mass``, ``radius``, ...).  The fingers
        are redundant (law ``"thm5.2"``).

        >>> s = HandObjectSystem.four_finger_hand()
        >>> s.m, s.n, s.d
        (16, 12, 6)
        """
        from ..models import four_finger_hand

        h = four_finger_hand(**model_options)
        return cls(h.hand, h.obj, h.contacts, gravity, h.q_nominal, name="four_finger_hand")
