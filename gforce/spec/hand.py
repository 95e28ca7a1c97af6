"""The ``hand:`` section: fingers from a compact builder, from joint twists, or a URDF file.

``hand: {fingers: [...]}`` lists the fingers, each built one of three ways:

* ``planar: {lengths, axes, masses, com, inertias}`` -- a planar nR finger (§5.3.3),
  links along the base's x axis at home, joint i about ``axes[i] * z`` (+1 or -1);
* ``spatial: {joints: [{type, axis, point}], home, links}`` -- revolute and
  prismatic joints by axis and a point on it, in the finger's base frame at home,
  and the tool (fingertip) frame ``home``;
* ``poe: {twists, home, frame, links}`` -- the product-of-exponentials data itself
  (eq. 2.28): unit twists ``(v, w)`` in the base (``space``) or tool (``body``) frame.

``links`` (one per joint) carry the link inertias the dynamics need; ``base`` is
the finger's base in the palm frame and ``tip`` its fingertip shape (a point, or
a sphere of ``radius`` about the tool frame's origin).

``hand: {urdf: {file, palm, fingertips: [{link, offset, tip}]}}`` reads a URDF
file (its path relative to the problem file): each finger is the chain of joints
from the ``palm`` link to a fingertip link, ``offset`` the fingertip point in
that link's frame.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from .types import Inertia, Pose, Positive, Spec, Vec3, Vec6, model_validator

__all__ = ["Tip", "LinkInertia", "PlanarFinger", "JointSpec", "SpatialFinger", "PoeFinger",
           "FingerSpec", "URDFFingertip", "URDFHand", "HandSpec"]


class Tip(Spec):
    """A fingertip shape: a point (default) or a sphere of ``radius`` m about the tool origin."""

    shape: Literal["point", "sphere"] = "point"
    radius: Positive | None = Field(None, description="sphere radius, m")

    @model_validator(mode="after")
    def _radius(self) -> Tip:
        if self.shape == "sphere" and self.radius is None:
            raise ValueError("a sphere fingertip needs a radius (m)")
        if self.shape == "point" and self.radius is not None:
            raise ValueError("a point fingertip has no radius (use shape: sphere)")
        return self


class LinkInertia(Spec):
    """One link's mass properties: ``mass`` kg, ``inertia`` about its centre of mass
    (in the link frame's axes), ``com`` in the link frame (m), and the link frame's
    home pose ``frame`` in the finger's base frame (default: the base frame)."""

    mass: Positive
    inertia: Inertia
    com: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    frame: Pose | None = None


def _one_link_per_joint(links: list[LinkInertia] | None, n: int) -> None:
    if links is not None and len(links) != n:
        raise ValueError(f"links has {len(links)} entries but the finger has {n} joints")


class PlanarFinger(Spec):
    """A planar nR finger: ``lengths`` m; joint i about ``axes[i] * z`` (default +1);
    optional ``masses`` kg, ``com`` (distance from joint i along link i, m; default
    mid-link) and ``inertias`` (``I_zz`` about the centre of mass, kg m^2; default
    slender rods ``m l^2 / 12``)."""

    lengths: Annotated[list[Positive], Field(min_length=1)]
    axes: list[Literal[1, -1]] | None = None
    masses: list[Positive] | None = None
    com: list[float] | None = None
    inertias: list[Positive] | None = None

    @model_validator(mode="after")
    def _lengths(self) -> PlanarFinger:
        n = len(self.lengths)
        for name in ("axes", "masses", "com", "inertias"):
            v = getattr(self, name)
            if v is not None and len(v) != n:
                raise ValueError(f"{name} has {len(v)} entries but the finger has {n} links")
        if self.masses is None and (self.com is not None or self.inertias is not None):
            raise ValueError("com and inertias need masses")
        return self


class JointSpec(Spec):
    """A joint at home, in the finger's base frame: a unit ``axis`` (normalised) and,
    for a revolute joint, a ``point`` on it (m)."""

    type: Literal["revolute", "prismatic"] = "revolute"
    axis: Vec3
    point: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])

    @model_validator(mode="after")
    def _axis(self) -> JointSpec:
        if sum(a * a for a in self.axis) < 1e-24:
            raise ValueError("a joint axis must be non-zero")
        return self


class SpatialFinger(Spec):
    """Joints by axis and point, the tool frame at home (``home``), optional ``links``."""

    joints: Annotated[list[JointSpec], Field(min_length=1)]
    home: Pose = Field(default_factory=Pose)
    links: list[LinkInertia] | None = None

    @model_validator(mode="after")
    def _links(self) -> SpatialFinger:
        _one_link_per_joint(self.links, len(self.joints))
        return self


class PoeFinger(Spec):
    """Unit joint twists ``(v, w)`` at home in the ``space`` (base) or ``body`` (tool)
    frame, the tool frame at home, optional ``links``."""

    twists: Annotated[list[Vec6], Field(min_length=1)]
    home: Pose = Field(default_factory=Pose)
    frame: Literal["space", "body"] = "space"
    links: list[LinkInertia] | None = None

    @model_validator(mode="after")
    def _links(self) -> PoeFinger:
        _one_link_per_joint(self.links, len(self.twists))
        return self


class FingerSpec(Spec):
    """One finger: exactly one of ``planar``, ``spatial``, ``poe``; its ``base`` in the
    palm frame; its fingertip ``tip``."""

    name: str | None = None
    base: Pose | None = None
    tip: Tip = Field(default_factory=Tip)
    planar: PlanarFinger | None = None
    spatial: SpatialFinger | None = None
    poe: PoeFinger | None = None

    @model_validator(mode="after")
    def _one_builder(self) -> FingerSpec:
        given = [k for k in ("planar", "spatial", "poe") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("a finger is given by exactly one of planar, spatial or poe"
                             + (f", not {' and '.join(given)}" if given else ""))
        return self

    @property
    def n(self) -> int:
        """Number of joints."""
        if self.planar is not None:
            return len(self.planar.lengths)
        if self.spatial is not None:
            return len(self.spatial.joints)
        assert self.poe is not None
        return len(self.poe.twists)


class URDFFingertip(Spec):
    """A fingertip link of a URDF hand and the fingertip point ``offset`` in its frame (m)."""

    link: str = Field(min_length=1)
    offset: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    tip: Tip = Field(default_factory=Tip)
    name: str | None = None


class URDFHand(Spec):
    """A hand from a URDF file: ``file`` (relative to the problem file), the ``palm``
    link and one fingertip per finger (each finger is the joint chain palm -> tip)."""

    file: str = Field(min_length=1)
    palm: str = Field(min_length=1)
    fingertips: Annotated[list[URDFFingertip], Field(min_length=1)]


class HandSpec(Spec):
    """Exactly one of ``fingers`` (builders) or ``urdf``."""

    fingers: Annotated[list[FingerSpec], Field(min_length=1)] | None = None
    urdf: URDFHand | None = None

    @model_validator(mode="after")
    def _one(self) -> HandSpec:
        if (self.fingers is None) == (self.urdf is None):
            raise ValueError("a hand is given by exactly one of fingers or urdf")
        return self
