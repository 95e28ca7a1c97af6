"""The ``trajectories:``, ``controllers:`` and ``simulation:`` sections (thesis ch. 5).

``trajectories`` maps a name to the object's desired motion, by ``type``:

* ``hold`` -- stay at ``pose`` (default: the object's pose);
* ``circle`` -- §5.3.3's planar ``x = c1 sin(w t), y = c2 + c1 cos(w t), alpha = c3 sin(w t)``;
* ``spatial_circle`` -- ``r = center + radius (sin w t, cos w t, 0)``, roll-pitch-yaw
  ``rpy0 + tilt sin(w t)``;
* ``sinusoid`` -- coordinates ``offset + a sin(w t + phase) + b cos(w t + phase)``
  (planar ``(x, y, alpha)``, spatial ``(x, y, z, roll, pitch, yaw)``);
* ``minimum_jerk`` -- from ``start`` (default: the object's pose) to ``goal`` in
  ``duration`` s (spatial: along the SE(3) geodesic);
* ``waypoints`` -- coordinates ``points`` at ``times``, ``mode`` ``stop`` (at rest at
  each) or ``spline``.

``controllers`` maps a name to a coordinated controller (Theorems 5.1/5.2): ``law``,
``gains`` (``omega``/``zeta`` per direction, or the matrices ``kp``/``kv``, or an
LQR design ``lqr: {q, r}``; ``ki`` the internal-force integral gain), the internal
force ``squeeze`` (N), the ``allocation`` (``analytic``, eq. 5.19, or ``socp`` per
tick with a ``backend``, ``margin``, ``safety``, ``torque_limit``, ``f_max``,
``on_infeasible``), the orientation parametrisation and, for Theorem 5.2, the
posture gains ``null_space: [K_np, K_nv]`` towards the file's configuration.

``simulation`` holds the run's settings: ``t_final``, ``dt``, ``control_dt`` (s),
``gravity`` (palm frame, m/s^2), ``start_offset`` (m, added to the trajectory's
initial position), the integration ``method``, ``stop_on_slip``, a wrench
``disturbance`` pulse, measurement ``noise`` and the GIF's ``frames``.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from .types import NonNegative, Pose, Positive, Spec, Vec3, model_validator

__all__ = ["HoldTrajectory", "CircleTrajectory", "SpatialCircleTrajectory",
           "SinusoidTrajectory", "MinimumJerkTrajectory", "WaypointsTrajectory", "Trajectory",
           "GainsSpec", "ControllerSpec", "DisturbanceSpec", "NoiseSpec", "SimulationSpec"]

Numbers = float | list[float]


class HoldTrajectory(Spec):
    """Stay at ``pose`` (default: the object's pose)."""

    type: Literal["hold"]
    pose: Pose | None = None


class CircleTrajectory(Spec):
    """§5.3.3's planar circle (``c1``, ``c2`` m, ``c3`` rad, ``omega`` rad/s)."""

    type: Literal["circle"]
    c1: float
    c2: float
    c3: float = 0.0
    omega: Positive = 1.0


class SpatialCircleTrajectory(Spec):
    """A horizontal circle with a rocking body (m, rad, rad/s)."""

    type: Literal["spatial_circle"]
    center: Vec3
    radius: float
    tilt: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy0: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    omega: Positive = 1.0


class SinusoidTrajectory(Spec):
    """Coordinates ``offset + a sin(w t + phase) + b cos(w t + phase)``."""

    type: Literal["sinusoid"]
    offset: list[float]
    a: list[float]
    b: list[float] | None = None
    omega: Positive = 1.0
    phase: float = 0.0

    @model_validator(mode="after")
    def _sizes(self) -> SinusoidTrajectory:
        n = len(self.offset)
        if n not in (3, 6) or len(self.a) != n or (self.b is not None and len(self.b) != n):
            raise ValueError("offset, a (and b) are 3 (planar: x, y, alpha) or 6 (spatial: x, "
                             "y, z, roll, pitch, yaw) coordinates each")
        return self


class MinimumJerkTrajectory(Spec):
    """From ``start`` (default: the object's pose) to ``goal`` in ``duration`` s."""

    type: Literal["minimum_jerk"]
    goal: Pose
    start: Pose | None = None
    duration: Positive
    t0: NonNegative = 0.0


class WaypointsTrajectory(Spec):
    """Coordinates ``points`` (rows) at increasing ``times`` (s)."""

    type: Literal["waypoints"]
    times: Annotated[list[float], Field(min_length=2)]
    points: Annotated[list[list[float]], Field(min_length=2)]
    mode: Literal["stop", "spline"] = "stop"

    @model_validator(mode="after")
    def _sizes(self) -> WaypointsTrajectory:
        if len(self.points) != len(self.times):
            raise ValueError(f"{len(self.times)} times but {len(self.points)} points")
        if len({len(p) for p in self.points}) != 1 or len(self.points[0]) not in (3, 6):
            raise ValueError("every point has 3 (planar) or 6 (spatial) coordinates")
        if any(b <= a for a, b in zip(self.times, self.times[1:], strict=False)):
            raise ValueError("times must increase")
        return self


Trajectory = Annotated[
    HoldTrajectory | CircleTrajectory | SpatialCircleTrajectory | SinusoidTrajectory
    | MinimumJerkTrajectory | WaypointsTrajectory,
    Field(discriminator="type"),
]


class LQRSpec(Spec):
    """An LQR gain design for the error dynamics: ``q`` the state weights' diagonal
    (2d: position errors then velocity errors), ``r`` the input weight."""

    q: Annotated[list[Positive], Field(min_length=6, max_length=12)]
    r: Positive = 1.0


class GainsSpec(Spec):
    """Gains by design (``omega`` rad/s and ``zeta``, or ``lqr``) or as matrices
    (``kp``, ``kv``: diagonals or d x d); ``ki`` the internal-force integral gain."""

    omega: Numbers | None = None
    zeta: Numbers = 1.0
    kp: list[float] | list[list[float]] | None = None
    kv: list[float] | list[list[float]] | None = None
    lqr: LQRSpec | None = None
    ki: NonNegative | None = None

    @model_validator(mode="after")
    def _one(self) -> GainsSpec:
        given = [k for k, v in (("omega", self.omega), ("kp/kv", self.kp or self.kv),
                                ("lqr", self.lqr)) if v is not None]
        if len(given) != 1:
            raise ValueError("gains are given by exactly one of omega (with zeta), kp and kv, "
                             "or lqr" + (f", not {' and '.join(given)}" if given else ""))
        if (self.kp is None) != (self.kv is None):
            raise ValueError("kp and kv go together")
        return self


class ControllerSpec(Spec):
    """A coordinated controller (module docstring)."""

    law: Literal["thm5.1", "thm5.2"] = "thm5.1"
    gains: GainsSpec
    allocation: Literal["analytic", "socp"] = "analytic"
    orientation: Literal["rpy", "so3"] = "rpy"
    squeeze: Numbers = 0.0
    backend: Literal["clarabel", "cvxpy", "qp", "codegen"] | None = None
    margin: NonNegative = 0.0
    safety: Annotated[float, Field(gt=0, le=1)] = 1.0
    torque_limit: Annotated[float, Field(gt=0)] | list[Positive] | None = None
    f_max: Annotated[float, Field(gt=0)] | list[Positive] | None = None
    on_infeasible: Literal["raise", "saturate"] = "raise"
    null_space: Annotated[list[NonNegative], Field(min_length=2, max_length=2)] | None = None

    @model_validator(mode="after")
    def _socp_only(self) -> ControllerSpec:
        if self.null_space is not None and self.law != "thm5.2":
            raise ValueError("null_space (the posture term in the fingers' internal motions) "
                             "applies to law: thm5.2 (redundant fingers) only")
        if self.allocation == "analytic":
            given = [k for k, v in (("margin", self.margin != 0.0), ("safety", self.safety != 1.0),
                                    ("torque_limit", self.torque_limit is not None),
                                    ("f_max", self.f_max is not None),
                                    ("backend", self.backend is not None),
                                    ("on_infeasible", self.on_infeasible != "raise")) if v]
            if given:
                raise ValueError(f"{', '.join(given)} apply to allocation: socp only (the "
                                 f"analytic allocation is x = G^+ w + x_o^d, eq. 5.19)")
        return self


class DisturbanceSpec(Spec):
    """A wrench pulse on the object: ``wrench`` (palm axes, about the centre of mass;
    N, N m) from ``start`` for ``duration`` s."""

    start: NonNegative
    duration: Positive
    wrench: list[float]


class NoiseSpec(Spec):
    """Gaussian measurement noise (standard deviations) and its ``seed``."""

    q: NonNegative = 0.0
    dq: NonNegative = 0.0
    position: NonNegative = 0.0
    rotation: NonNegative = 0.0
    twist: NonNegative = 0.0
    forces: NonNegative = 0.0
    seed: int = 0


class SimulationSpec(Spec):
    """The settings of a closed-loop run (module docstring)."""

    t_final: Positive
    dt: Positive
    control_dt: Positive | None = None
    gravity: Vec3 = Field(default_factory=lambda: [0.0, 0.0, -9.81])
    start_offset: Annotated[list[float], Field(min_length=2, max_length=3)] | None = None
    method: Literal["rk4", "midpoint", "euler"] = "rk4"
    stop_on_slip: bool = False
    slip_tol: Positive = 1e-9
    torque_limit: Annotated[float, Field(gt=0)] | list[Positive] | None = None
    disturbance: DisturbanceSpec | None = None
    noise: NoiseSpec | None = None
    frames: Annotated[int, Field(ge=2, le=500)] = 40

    @model_validator(mode="after")
    def _times(self) -> SimulationSpec:
        if self.dt > self.t_final:
            raise ValueError(f"dt = {self.dt} s exceeds t_final = {self.t_final} s")
        if self.t_final / self.dt > 2e7:
            raise ValueError("more than 2e7 integration steps; raise dt or lower t_final")
        return self

