"""Trajectories: small objects with position, velocity and acceleration at ``t``.

Two kinds:

* **paths** in a coordinate space R^k (joint angles for
  :class:`~gforce.control.computed_torque.ComputedTorque`, or the coordinates
  of a pose): ``path.evaluate(t) -> (x, x', x'')``, each (k,):
  :class:`ConstantPath`, :class:`SinusoidPath` (``offset + a sin(w t) + b
  cos(w t)``), :class:`MinimumJerkPath` (point to point), :class:`WaypointPath`
  (piecewise from waypoints: rest-to-rest minimum-jerk segments, or a C^2
  cubic spline through them);
* **pose trajectories** of a body (the object of a hand, the tool of a chain):
  ``trajectory.at(t) -> TrajectoryPoint(pose, twist, accel)`` with ``pose``
  ``g_d(t)`` (4, 4) in the palm (base) frame, ``twist`` the **body** twist
  ``V_d = g_d^-1 g_d'`` (d,) and ``accel = dV_d/dt`` (d,) -- no orientation
  parametrisation is implied (the controller chooses its own,
  :mod:`gforce.control.orientation`).  Planar bodies have ``d = 3``:
  ``(v_x, v_y, w_z)``.  :class:`PlanarTrajectory` (a path in ``(x, y, alpha)``),
  :class:`RPYTrajectory` (a path in ``(r, phi)``, roll-pitch-yaw ``phi``),
  :class:`GeodesicMinimumJerk` and :class:`GeodesicWaypoints` (SE(3): positions
  on straight lines, rotations on geodesics ``R_0 exp(s(t) w)``, singularity
  free).

The thesis' §5.3.3 circle ``x = c1 sin t, y = c2 + c1 cos t, alpha = c3 sin t``
is :func:`thesis_circle`; :func:`spatial_circle` is its 6-DOF counterpart.

>>> import numpy as np
>>> traj = thesis_circle(0.2, 1.2, 0.2)
>>> p = traj.at(0.0)
>>> np.round(p.pose[:2, 3], 12).tolist(), np.round(p.twist, 12).tolist()
([0.0, 1.4], [0.2, 0.0, 0.2])
>>> path = MinimumJerkPath([0.0], [1.0], duration=2.0)
>>> [float(v[0]) for v in path.evaluate(1.0)]
[0.5, 0.9375, 0.0]
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from .. import lie
from .._validate import as_array, as_real, as_vector
from ..errors import ShapeError, ValidationError
from .orientation import _cross3, _mtv, rpy_rate_dot_times, rpy_rate_times

__all__ = [
    "TrajectoryPoint",
    "Path",
    "ConstantPath",
    "SinusoidPath",
    "MinimumJerkPath",
    "WaypointPath",
    "Trajectory",
    "PlanarTrajectory",
    "RPYTrajectory",
    "GeodesicMinimumJerk",
    "GeodesicWaypoints",
    "minimum_jerk",
    "thesis_circle",
    "spatial_circle",
    "hold",
]


class TrajectoryPoint(NamedTuple):
    """A desired pose (4, 4), body twist (d,) and body acceleration (d,) at one ``t``."""

    pose: np.ndarray
    twist: np.ndarray
    accel: np.ndarray


def minimum_jerk(tau: float) -> tuple[float, float, float]:
    """``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` and its first two derivatives in ``tau``.

    ``tau`` is clipped to ``[0, 1]`` (rest before and after).
    """
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    return (t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2),
            30.0 * t2 * (1.0 - 2.0 * tau + t2),
            60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2))


def _waypoint_times(times: Any, count: int, what: str) -> np.ndarray:
    """Strictly increasing waypoint times (N,) s, one per ``what`` (``count`` given, N >= 2)."""
    ts = as_vector(times, "times")
    if count != ts.shape[0] or ts.shape[0] < 2:
        raise ShapeError(what, f"expected one waypoint per time (>= 2), got {count} {what} "
                         f"and {ts.shape[0]} times")
    bad = np.nonzero(np.diff(ts) <= 0)[0]
    if bad.size:
        i = int(bad[0]) + 1
        raise ValidationError("times", "must increase strictly", index=i, value=float(ts[i]))
    return ts.copy()


def _time(t: Any) -> float:
    """``t`` (s) as a finite float: a float passes at the cost of one subtraction."""
    if type(t) is float and t - t == 0.0:
        return t
    return as_real(t, "t")


def _duration(x: Any, name: str) -> float:
    if not (isinstance(x, (int, float, np.floating, np.integer)) and math.isfinite(x) and x > 0):
        raise ValidationError(name, f"must be a finite number > 0 s, got {x!r}", value=x)
    return float(x)


# ---------------------------------------------------------------------------
# Paths in R^k
# ---------------------------------------------------------------------------


class Path(ABC):
    """A curve ``x(t)`` in R^k with its first two derivatives."""

    #: dimension k
    k: int = 0
    #: s; ``inf`` for periodic or constant paths
    duration: float = math.inf

    @abstractmethod
    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x, x', x'')`` at ``t`` (s), each (k,)."""


class ConstantPath(Path):
    """``x(t) = x0``."""

    def __init__(self, x0: Any) -> None:
        self.x0 = as_vector(x0, "x0").copy()
        self.k = self.x0.shape[0]
        self._zero = np.zeros(self.k)

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.x0.copy(), self._zero.copy(), self._zero.copy()


class SinusoidPath(Path):
    """``x(t) = offset + a sin(omega t + phase) + b cos(omega t + phase)`` (each (k,)).

    ``omega`` rad/s, ``phase`` rad.  The §5.3.3 circle is ``offset = (0, c2,
    0)``, ``a = (c1, 0, c3)``, ``b = (0, c1, 0)``, ``omega = 1``.  Built once
    (read-only arrays): ``coefficients`` (3k, 3) gives ``(x, x', x'')`` stacked
    as ``coefficients @ (1, sin th, cos th)``, ``th = omega t + phase``.
    """

    def __init__(self, offset: Any, a: Any, b: Any = None, omega: float = 1.0,
                 phase: float = 0.0) -> None:
        self.offset = as_vector(offset, "offset").copy()
        self.k = self.offset.shape[0]
        self.a = as_vector(a, "a", self.k).copy()
        self.b = np.zeros(self.k) if b is None else as_vector(b, "b", self.k).copy()
        self.omega = w = as_real(omega, "omega")
        self.phase = as_real(phase, "phase")
        # (x, x', x'') stacked (3k,) = K (1, sin, cos): the coefficients, built once
        z = np.zeros(self.k)
        self.coefficients = np.stack([np.concatenate([self.offset, z, z]),
                                      np.concatenate([self.a, -w * self.b, -(w * w) * self.a]),
                                      np.concatenate([self.b, w * self.a, -(w * w) * self.b])],
                                     axis=1)
        for arr in (self.offset, self.a, self.b, self.coefficients):
            arr.setflags(write=False)                # built once: the path is immutable

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        th = self.omega * t + self.phase
        out = self.coefficients @ np.array((1.0, math.sin(th), math.cos(th)))
        k = self.k
        return out[:k], out[k:2 * k], out[2 * k:]


class MinimumJerkPath(Path):
    """Rest-to-rest minimum-jerk motion from ``start`` to ``goal`` over ``duration`` s from ``t0``.

    ``x = start + (goal - start) s((t - t0) / T)`` with :func:`minimum_jerk`
    (zero velocity and acceleration at both ends; held before and after).
    """

    def __init__(self, start: Any, goal: Any, duration: float, t0: float = 0.0) -> None:
        self.start = as_vector(start, "start").copy()
        self.k = self.start.shape[0]
        self.goal = as_vector(goal, "goal", self.k).copy()
        self.T = _duration(duration, "duration")
        self.t0 = as_real(t0, "t0")
        self.duration = self.t0 + self.T
        self._delta = self.goal - self.start

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, ds, dds = minimum_jerk((t - self.t0) / self.T)
        T = self.T
        return (self.start + s * self._delta, (ds / T) * self._delta,
                (dds / (T * T)) * self._delta)


class WaypointPath(Path):
    """Piecewise from waypoints ``points`` (N, k) at increasing ``times`` (N,) s.

    ``mode="stop"``: a :class:`MinimumJerkPath` between consecutive waypoints
    (at rest at each one); ``mode="spline"``: a C^2 cubic spline through them
    (``scipy.interpolate.CubicSpline``, clamped: at rest at the first and last).
    Held at the ends outside ``[times[0], times[-1]]``.
    """

    def __init__(self, times: Any, points: Any, mode: str = "stop") -> None:
        P = as_array(points, "points", (None, None))
        ts = _waypoint_times(times, P.shape[0], "points")
        if mode not in ("stop", "spline"):
            raise ValidationError("mode", f"must be 'stop' or 'spline', got {mode!r}",
                                  value=mode)
        self.times, self.points, self.mode = ts, P.copy(), mode
        self.k = P.shape[1]
        self.duration = float(ts[-1])
        if mode == "spline":
            from scipy.interpolate import CubicSpline

            self._spline = CubicSpline(ts, P, axis=0, bc_type="clamped")
            self._d1 = self._spline.derivative(1)
            self._d2 = self._spline.derivative(2)
        else:
            self._segments = [MinimumJerkPath(P[i], P[i + 1], ts[i + 1] - ts[i], ts[i])
                              for i in range(len(ts) - 1)]

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ts = self.times
        if self.mode == "spline":
            tc = min(max(t, ts[0]), ts[-1])
            x = self._spline(tc)
            if tc != t:
                z = np.zeros(self.k)
                return x, z, z.copy()
            return x, self._d1(tc), self._d2(tc)
        i = int(np.searchsorted(ts, t, side="right")) - 1
        i = min(max(i, 0), len(self._segments) - 1)
        return self._segments[i].evaluate(t)


# ---------------------------------------------------------------------------
# Pose trajectories
# ---------------------------------------------------------------------------


class Trajectory(ABC):
    """A desired motion of a body: ``at(t) -> TrajectoryPoint(pose, twist, accel)``."""

    #: planar body (``d = 3``) or spatial (``d = 6``)
    planar: bool = False
    #: s; ``inf`` when it never ends
    duration: float = math.inf

    @property
    def d(self) -> int:
        """Twist dimension: 3 planar, 6 spatial."""
        return 3 if self.planar else 6

    @abstractmethod
    def at(self, t: float) -> TrajectoryPoint:
        """The desired pose (4, 4), body twist (d,) and body acceleration (d,) at ``t`` s."""

    def at_into(self, t: float, out: np.ndarray) -> None:
        """:meth:`at` written into ``out`` (16 + 2 d,): the pose row by row, the twist,
        the acceleration (a controller's per-tick buffer; no checks)."""
        p = self.at(t)
        d = self.d
        out[:16] = np.reshape(p.pose, 16)
        out[16:16 + d] = p.twist
        out[16 + d:] = p.accel

    def sample(self, times: Sequence[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Poses (N, 4, 4), twists (N, d) and accelerations (N, d) at ``times``."""
        pts = [self.at(float(t)) for t in times]
        return (np.array([p.pose for p in pts]), np.array([p.twist for p in pts]),
                np.array([p.accel for p in pts]))


class PlanarTrajectory(Trajectory):
    """A planar body following a path in ``(x, y, alpha)`` (m, m, rad).

    ``V = (R^T r', alpha')``, ``V' = (R^T r'' - alpha' J v, alpha'')`` with ``J``
    the quarter turn.
    """

    planar = True

    def __init__(self, path: Path) -> None:
        if not isinstance(path, Path) or path.k != 3:
            raise ValidationError("path", "a planar trajectory needs a Path in (x, y, alpha) "
                                  "(k = 3)", value=path)
        self.path = path
        self.duration = path.duration

    def _values(self, t: float) -> tuple[float, ...]:
        """Pose (16, row major), twist and acceleration (3 each) at ``t``, as floats."""
        x, dx, ddx = (u.tolist() for u in self.path.evaluate(_time(t)))
        c, s = math.cos(x[2]), math.sin(x[2])
        v0, v1 = c * dx[0] + s * dx[1], -s * dx[0] + c * dx[1]
        a0, a1 = c * ddx[0] + s * ddx[1], -s * ddx[0] + c * ddx[1]
        w = dx[2]
        return (c, -s, 0.0, x[0], s, c, 0.0, x[1], 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
                v0, v1, w, a0 + w * v1, a1 - w * v0, ddx[2])

    def at(self, t: float) -> TrajectoryPoint:
        out = np.array(self._values(t))
        return TrajectoryPoint(out[:16].reshape(4, 4), out[16:19], out[19:])

    def at_into(self, t: float, out: np.ndarray) -> None:
        out[:] = self._values(t)


class RPYTrajectory(Trajectory):
    """A spatial body following a path in ``(r, phi)`` (k = 6): position (m) and
    roll-pitch-yaw angles (rad), ``R = Rz(phi_1) Ry(phi_2) Rx(phi_3)``.

    ``V = (R^T r', U(phi) phi')`` (eq. 5.12) and ``V' = (R^T r'' - w x v,
    U phi'' + U' phi')`` (eq. 5.13).  The pose is defined everywhere; only a
    controller measuring orientation in roll-pitch-yaw angles meets the
    singularity at pitch ``+-pi/2``.
    """

    planar = False

    def __init__(self, path: Path) -> None:
        if not isinstance(path, Path) or path.k != 6:
            raise ValidationError("path", "an RPY trajectory needs a Path in (r, phi) (k = 6)",
                                  value=path)
        self.path = path
        self.duration = path.duration

    def _values(self, t: float) -> tuple[float, ...]:
        """Pose (16, row major), twist and acceleration (6 each) at ``t``, as floats."""
        xl, dl, al = (u.tolist() for u in self.path.evaluate(_time(t)))
        phi, dphi = xl[3:], dl[3:]
        c1, s1 = math.cos(phi[0]), math.sin(phi[0])
        c2, s2 = math.cos(phi[1]), math.sin(phi[1])
        c3, s3 = math.cos(phi[2]), math.sin(phi[2])
        R = ((c1 * c2, c1 * s2 * s3 - s1 * c3, c1 * s2 * c3 + s1 * s3),     # rpy_matrix
             (s1 * c2, s1 * s2 * s3 + c1 * c3, s1 * s2 * c3 - c1 * s3),
             (-s2, c2 * s3, c2 * c3))
        v = _mtv(R, dl)
        w = rpy_rate_times(phi, dphi)
        lin = _mtv(R, al)
        wv = _cross3(w, v)
        ang = rpy_rate_times(phi, al[3:])
        ud = rpy_rate_dot_times(phi, dphi)
        return (R[0][0], R[0][1], R[0][2], xl[0], R[1][0], R[1][1], R[1][2], xl[1],
                R[2][0], R[2][1], R[2][2], xl[2], 0.0, 0.0, 0.0, 1.0,
                v[0], v[1], v[2], w[0], w[1], w[2],
                lin[0] - wv[0], lin[1] - wv[1], lin[2] - wv[2],
                ang[0] + ud[0], ang[1] + ud[1], ang[2] + ud[2])

    def at(self, t: float) -> TrajectoryPoint:
        out = np.array(self._values(t))
        return TrajectoryPoint(out[:16].reshape(4, 4), out[16:22], out[22:])

    def at_into(self, t: float, out: np.ndarray) -> None:
        out[:] = self._values(t)


def _pose(x: Any, name: str) -> np.ndarray:
    return lie.check_transform(as_array(x, name, (4, 4)), name, tol=1e-6)


class GeodesicMinimumJerk(Trajectory):
    """Rest-to-rest SE(3) motion from ``start`` to ``goal`` (4, 4) over ``duration`` s from ``t0``.

    ``p(t) = p_0 + s (p_1 - p_0)``, ``R(t) = R_0 exp(s hat(w))`` with ``w =
    log(R_0^T R_1)`` and ``s`` the :func:`minimum_jerk` profile, so the body
    angular velocity is ``s' w`` and its rate ``s'' w`` (no parametrisation,
    no singularity; a half-turn ``R_0^T R_1`` picks one of the two geodesics).
    """

    planar = False

    def __init__(self, start: Any, goal: Any, duration: float, t0: float = 0.0) -> None:
        self.start, self.goal = _pose(start, "start"), _pose(goal, "goal")
        self.T = _duration(duration, "duration")
        self.t0 = as_real(t0, "t0")
        self.duration = self.t0 + self.T
        self._dp = self.goal[:3, 3] - self.start[:3, 3]
        self._w = lie._log_so3(self.start[:3, :3].T @ self.goal[:3, :3])

    def at(self, t: float) -> TrajectoryPoint:
        t = _time(t)
        s, ds, dds = minimum_jerk((t - self.t0) / self.T)
        T = self.T
        ds, dds = ds / T, dds / (T * T)
        R = self.start[:3, :3] @ lie._exp_so3(s * self._w)
        g = lie._transform(R, self.start[:3, 3] + s * self._dp)
        v = R.T @ (ds * self._dp)
        w = ds * self._w
        acc = np.concatenate([R.T @ (dds * self._dp) - np.cross(w, v), dds * self._w])
        return TrajectoryPoint(g, np.concatenate([v, w]), acc)


class GeodesicWaypoints(Trajectory):
    """Piecewise :class:`GeodesicMinimumJerk` through ``poses`` (N, 4, 4) at ``times`` (N,) s.

    At rest at every waypoint; held at the ends.
    """

    planar = False

    def __init__(self, times: Any, poses: Any) -> None:
        Ps = as_array(poses, "poses", (None, 4, 4))
        ts = _waypoint_times(times, Ps.shape[0], "poses")
        self.times = ts
        self.duration = float(ts[-1])
        self._segments = [GeodesicMinimumJerk(Ps[i], Ps[i + 1], ts[i + 1] - ts[i], ts[i])
                          for i in range(len(ts) - 1)]

    def at(self, t: float) -> TrajectoryPoint:
        t = _time(t)
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        i = min(max(i, 0), len(self._segments) - 1)
        return self._segments[i].at(t)


class _Hold(Trajectory):
    def __init__(self, pose: np.ndarray, planar: bool) -> None:
        self.planar = planar
        self._g = pose.copy()
        self._z = np.zeros(3 if planar else 6)

    def at(self, t: float) -> TrajectoryPoint:
        return TrajectoryPoint(self._g.copy(), self._z.copy(), self._z.copy())

    def at_into(self, t: float, out: np.ndarray) -> None:
        out[:16] = self._g.reshape(16)
        out[16:] = 0.0


def hold(pose: Any, planar: bool = False) -> Trajectory:
    """Stay at ``pose`` (4, 4) (planar: also ``(x, y, alpha)``) for ever."""
    if planar and np.shape(pose) == (3,):
        x = as_vector(pose, "pose", 3)
        return _Hold(lie.transform(lie.rot_z(float(x[2])), [x[0], x[1], 0.0]), True)
    return _Hold(_pose(pose, "pose"), planar)


def thesis_circle(c1: float, c2: float, c3: float, omega: float = 1.0) -> PlanarTrajectory:
    """§5.3.3's object trajectory ``x = c1 sin(w t), y = c2 + c1 cos(w t), alpha = c3 sin(w t)``.

    ``c1``, ``c2`` m, ``c3`` rad, ``omega`` rad/s (the thesis: 1).
    """
    c1, c2, c3 = as_real(c1, "c1"), as_real(c2, "c2"), as_real(c3, "c3")
    return PlanarTrajectory(SinusoidPath([0.0, c2, 0.0], [c1, 0.0, c3], [0.0, c1, 0.0], omega))


def spatial_circle(center: Any, radius: float, tilt: Any = (0.0, 0.0, 0.0), omega: float = 1.0,
                   rpy0: Any = (0.0, 0.0, 0.0)) -> RPYTrajectory:
    """The 6-DOF counterpart of :func:`thesis_circle`: a horizontal circle with a rocking body.

    ``r(t) = center + radius (sin w t, cos w t, 0)`` (m), ``phi(t) = rpy0 +
    tilt sin(w t)`` (rad): roll-pitch-yaw amplitudes ``tilt`` (3,).
    """
    c = as_vector(center, "center", 3)
    tl = as_vector(tilt, "tilt", 3)
    p0 = as_vector(rpy0, "rpy0", 3)
    r = as_real(radius, "radius", lo=0.0)
    off = np.concatenate([c, p0])
    a = np.concatenate([[r, 0.0, 0.0], tl])
    b = np.array([0.0, r, 0.0, 0.0, 0.0, 0.0])
    return RPYTrajectory(SinusoidPath(off, a, b, omega))
