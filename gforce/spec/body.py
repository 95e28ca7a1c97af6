"""The ``object:``, ``contacts:`` and ``configuration:`` sections.

``object`` -- the grasped body: ``mass`` kg, ``inertia`` about its centre of mass
(planar: the number ``I_zz``; default from the shape as a solid of uniform
density), ``pose`` in the palm frame, ``shape`` (``none``, ``sphere``,
``ellipsoid``, ``cylinder`` -- surfaces the contacts are checked against -- or
``box``, drawn and used for the default inertia), ``planar``.

``contacts`` -- one per finger (in finger order): ``model`` (``frictionless``,
``point``, ``soft``), ``mu``, ``gamma`` (soft fingers, m), ``elliptic``; located
by ``point`` and the object's **outward** ``normal`` (object frame), by surface
coordinates ``u`` on a ``chart`` of the object's surface, or ``at: fingertip``
(the point where the finger's tip is at the configuration; the normal given, or
radial from the object frame's origin).

``configuration`` -- the joint angles ``q`` (stacked over fingers, rad / m), or
``ik: true`` to solve each finger's inverse kinematics onto its contact point
from ``q`` (default zeros) as the initial guess.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from .types import Inertia, NonNegative, Pose, Positive, Spec, Vec2, Vec3, model_validator

__all__ = ["Shape", "ObjectSpec", "ContactSpec", "Configuration"]


class Shape(Spec):
    """The object's shape in its frame: ``type`` and its dimensions (m)."""

    type: Literal["none", "sphere", "ellipsoid", "cylinder", "box"] = "none"
    radius: Positive | None = Field(None, description="sphere and cylinder radius, m")
    axes: Annotated[list[Positive], Field(min_length=3, max_length=3)] | None = Field(
        None, description="ellipsoid semi-axes, m")
    size: Annotated[list[Positive], Field(min_length=2, max_length=3)] | None = Field(
        None, description="box edge lengths, m ([w, h] planar)")
    length: Positive | None = Field(None, description="cylinder length (for its inertia), m")

    @model_validator(mode="after")
    def _dims(self) -> Shape:
        need = {"sphere": ["radius"], "ellipsoid": ["axes"], "cylinder": ["radius"],
                "box": ["size"], "none": []}[self.type]
        allowed = set(need) | ({"length"} if self.type == "cylinder" else set())
        missing = [k for k in need if getattr(self, k) is None]
        extra = [k for k in ("radius", "axes", "size", "length")
                 if getattr(self, k) is not None and k not in allowed]
        if missing:
            raise ValueError(f"a {self.type} needs {', '.join(missing)}")
        if extra:
            raise ValueError(f"a {self.type} has no {', '.join(extra)}")
        return self


class ObjectSpec(Spec):
    """The grasped object (module docstring)."""

    mass: Positive = Field(description="kg")
    inertia: Inertia | None = None
    pose: Pose = Field(default_factory=Pose)
    shape: Shape = Field(default_factory=Shape)
    planar: bool = False

    @model_validator(mode="after")
    def _planar(self) -> ObjectSpec:
        if self.planar:
            if not self.pose.planar:
                raise ValueError("a planar object needs a planar pose (position [x, y] and "
                                 "an angle about z)")
            if self.inertia is not None and not isinstance(self.inertia, float):
                raise ValueError("a planar object's inertia is the number I_zz (kg m^2)")
            if self.shape.type not in ("none", "box", "sphere"):
                raise ValueError(f"a planar object is a box, a disc (sphere) or has no "
                                 f"shape, not a {self.shape.type}")
        return self


class ContactSpec(Spec):
    """One contact of a finger with the object (module docstring)."""

    model: Literal["frictionless", "point", "soft"] = "point"
    mu: NonNegative | None = Field(None, description="Coulomb friction coefficient")
    gamma: Positive | None = Field(None, description="torsional coefficient (soft), m")
    elliptic: bool = True
    at: Literal["point", "fingertip"] = "point"
    point: Annotated[list[float], Field(min_length=2, max_length=3)] | None = None
    normal: Annotated[list[float], Field(min_length=2, max_length=3)] | None = None
    u: Vec2 | None = Field(None, description="surface coordinates on the chart")
    chart: str | None = None
    tip_point: Vec3 | None = Field(None, description="contact point in the tool frame, m")
    rolling: bool = False

    @model_validator(mode="after")
    def _located(self) -> ContactSpec:
        if self.model != "frictionless" and self.mu is None:
            raise ValueError(f"a {self.model} contact needs mu (the friction coefficient)")
        if self.model == "soft" and self.gamma is None:
            raise ValueError("a soft-finger contact needs gamma (the torsional coefficient, m)")
        if self.model != "soft" and self.gamma is not None:
            raise ValueError(f"gamma applies to soft fingers only, not to a {self.model} "
                             f"contact")
        if self.at == "fingertip" and (self.point is not None or self.u is not None):
            raise ValueError("a contact at the fingertip takes its point from the finger; "
                             "drop point / u")
        if self.point is not None and self.u is not None:
            raise ValueError("locate a contact by point or by u, not both")
        if self.normal is not None and sum(c * c for c in self.normal) < 1e-24:
            raise ValueError("a contact normal must be non-zero")
        return self


class Configuration(Spec):
    """The hand's joint configuration: ``q`` (stacked, rad / m) and/or ``ik``."""

    q: list[float] | None = None
    ik: bool = False
    touch_tol: Positive = Field(1e-6, description="fingertip-to-contact tolerance, m")
