"""The ``rolling:`` section and the rolling analyses (thesis §4.4).

``rolling: {surface: {type, radius, axes}}`` names the surface the object rolls on
(``plane``, ``sphere``, ``ellipsoid``, ``cylinder``); the rolling body is the
object's own shape (a sphere, ellipsoid or cylinder), so the pair is
``RollingPair(object surface, on)``.  A configuration of contact is
``{u_object: [u1, v1], u_surface: [u2, v2], psi}`` (chart coordinates on each
surface, rad or m, and the angle of contact, rad), with optional chart names.

* ``chow`` -- the Chow rank test (Algorithm 4.2) at a configuration: the rank of
  the Lie brackets of the rolling fields up to ``depth``;
* ``rolling_plan`` -- a rolling motion from ``start`` to ``target``: Algorithm 4.3
  (a sphere on a plane, exact segments) or the general numerical planner
  (``method: numerical``, Fourier controls), checked by integrating eq. 4.18.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from .types import Positive, Spec, Vec2, model_validator

__all__ = ["RollingSurface", "RollingSpec", "ContactConfiguration", "ChowAnalysis",
           "RollingPlanAnalysis"]


class RollingSurface(Spec):
    """The surface rolled on: ``plane``, ``sphere`` (``radius``), ``ellipsoid``
    (``axes``) or ``cylinder`` (``radius``), m."""

    type: Literal["plane", "sphere", "ellipsoid", "cylinder"] = "plane"
    radius: Positive | None = None
    axes: Annotated[list[Positive], Field(min_length=3, max_length=3)] | None = None

    @model_validator(mode="after")
    def _dims(self) -> RollingSurface:
        need = {"plane": (), "sphere": ("radius",), "cylinder": ("radius",),
                "ellipsoid": ("axes",)}[self.type]
        for k in ("radius", "axes"):
            if k in need and getattr(self, k) is None:
                raise ValueError(f"a {self.type} needs {k}")
            if k not in need and getattr(self, k) is not None:
                raise ValueError(f"a {self.type} has no {k}")
        return self


class RollingSpec(Spec):
    """What the object rolls on."""

    surface: RollingSurface = Field(default_factory=RollingSurface)


class ContactConfiguration(Spec):
    """Contact coordinates: ``u_object`` on the object's chart, ``u_surface`` on the
    other surface's, the angle of contact ``psi`` (rad)."""

    u_object: Vec2
    u_surface: Vec2
    psi: float
    chart_object: str | None = None
    chart_surface: str | None = None


class ChowAnalysis(Spec):
    """The Chow rank test (Algorithm 4.2) at ``at``."""

    type: Literal["chow"]
    name: str | None = None
    at: ContactConfiguration
    depth: Annotated[int, Field(ge=1, le=6)] = 3
    tol: Positive = 1e-9


class RollingPlanAnalysis(Spec):
    """A rolling motion from ``start`` to ``target`` (module docstring)."""

    type: Literal["rolling_plan"]
    name: str | None = None
    start: ContactConfiguration
    target: ContactConfiguration
    method: Literal["algorithm_4_3", "numerical"] = "algorithm_4_3"
    duration: Positive = 1.0
    harmonics: Annotated[int, Field(ge=1, le=8)] = 2
    tol: Positive = 1e-9
    restarts: Annotated[int, Field(ge=0, le=20)] = 3
    seed: int = 0
    samples: Annotated[int, Field(ge=10, le=100_000)] = 2000
