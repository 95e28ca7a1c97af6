"""Trajectories: twists and accelerations against finite differences of the poses."""

import math

import numpy as np
import pytest

from gforce import lie
from gforce.control import (
    ConstantPath,
    GeodesicMinimumJerk,
    GeodesicWaypoints,
    MinimumJerkPath,
    PlanarTrajectory,
    RPYTrajectory,
    SinusoidPath,
    WaypointPath,
    hold,
    spatial_circle,
    thesis_circle,
)
from gforce.control.orientation import rpy_matrix
from gforce.control.trajectory import minimum_jerk
from gforce.errors import ShapeError, ValidationError


def body_twist_fd(traj, t, h=1e-5):
    """``g^-1 g'`` and its rate by central differences (6-vector, planar rows picked)."""
    def V(tt):
        gm, gp = traj.at(tt - h).pose, traj.at(tt + h).pose
        g = traj.at(tt).pose
        dg = (gp - gm) / (2 * h)
        X = lie.inverse(g) @ dg
        return np.concatenate([X[:3, 3], lie.vee(X[:3, :3])])
    V0 = V(t)
    A0 = (V(t + h) - V(t - h)) / (2 * h)
    if traj.planar:
        return V0[[0, 1, 5]], A0[[0, 1, 5]]
    return V0, A0


R0 = lie.transform(rpy_matrix([0.2, -0.3, 0.5]), [0.1, 0.2, 0.3])
R1 = lie.transform(rpy_matrix([-0.4, 0.2, 1.5]), [-0.2, 0.1, 0.5])
TRAJECTORIES = {
    "thesis_circle": thesis_circle(0.2, 1.2, 0.2, omega=1.3),
    "planar_minjerk": PlanarTrajectory(MinimumJerkPath([0, 1, 0], [0.3, 1.5, 0.6], 2.0)),
    "planar_spline": PlanarTrajectory(WaypointPath([0, 1, 2.5], [[0, 1, 0], [0.2, 1.1, 0.3],
                                                                 [0.1, 1.4, -0.2]], "spline")),
    "rpy_circle": spatial_circle([0, 0, 0.1], 0.02, tilt=(0.1, 0.2, 0.3), omega=2.0),
    "geodesic": GeodesicMinimumJerk(R0, R1, 1.5, t0=0.2),
    "geodesic_waypoints": GeodesicWaypoints([0, 1, 2], [R0, R1, R0]),
    "rpy_waypoints": RPYTrajectory(WaypointPath([0, 1, 2], [[0, 0, 0, 0, 0, 0],
                                                            [0.1, 0, 0.1, 0.3, 0.2, 0.1],
                                                            [0, 0.1, 0, -0.2, 0.1, 0.4]])),
}


@pytest.mark.parametrize("name", sorted(TRAJECTORIES))
@pytest.mark.parametrize("t", [0.37, 0.9, 1.61])
def test_twist_and_accel_are_the_derivatives_of_the_pose(name, t):
    traj = TRAJECTORIES[name]
    p = traj.at(t)
    assert lie.is_transform(p.pose, 1e-10)
    V, A = body_twist_fd(traj, t)
    assert np.allclose(p.twist, V, atol=1e-7)
    assert np.allclose(p.accel, A, atol=1e-5)


def test_thesis_circle_is_the_printed_curve():
    tr = thesis_circle(0.2, 1.2, 0.3)
    for t in (0.0, 0.5, 2.0):
        g = tr.at(t).pose
        assert np.allclose(g[:2, 3], [0.2 * math.sin(t), 1.2 + 0.2 * math.cos(t)])
        assert math.atan2(g[1, 0], g[0, 0]) == pytest.approx(0.3 * math.sin(t))


def test_minimum_jerk_rests_at_both_ends_and_holds():
    s = [minimum_jerk(x) for x in (-0.1, 0.0, 0.5, 1.0, 1.3)]
    assert s[0] == s[1] == (0.0, 0.0, 0.0) and s[3] == s[4] == (1.0, 0.0, 0.0)
    assert s[2][0] == pytest.approx(0.5) and s[2][2] == pytest.approx(0.0)
    path = MinimumJerkPath([1.0, 2.0], [3.0, 0.0], 2.0, t0=1.0)
    for t, x in ((0.0, [1, 2]), (3.0, [3, 0]), (5.0, [3, 0])):
        pos, vel, acc = path.evaluate(t)
        assert np.allclose(pos, x) and not vel.any() and not acc.any()
    h = 1e-6
    x, v, a = path.evaluate(1.7)
    assert np.allclose(v, (path.evaluate(1.7 + h)[0] - path.evaluate(1.7 - h)[0]) / (2 * h))
    assert np.allclose(a, (path.evaluate(1.7 + h)[1] - path.evaluate(1.7 - h)[1]) / (2 * h),
                       atol=1e-6)


def test_waypoints_pass_through_the_points():
    pts = np.array([[0.0, 0.0], [1.0, 2.0], [0.5, -1.0]])
    for mode in ("stop", "spline"):
        path = WaypointPath([0.0, 1.0, 3.0], pts, mode)
        for t, p in zip((0.0, 1.0, 3.0), pts, strict=True):
            assert np.allclose(path.evaluate(t)[0], p)
        assert np.allclose(path.evaluate(5.0)[0], pts[-1]) and not path.evaluate(5.0)[1].any()
    stop = WaypointPath([0.0, 1.0, 3.0], pts)
    assert not stop.evaluate(1.0)[1].any()             # at rest at each waypoint


def test_geodesic_reaches_the_goal_and_holds():
    tr = GeodesicMinimumJerk(R0, R1, 1.0)
    assert np.allclose(tr.at(0.0).pose, R0) and np.allclose(tr.at(1.0).pose, R1)
    assert np.allclose(tr.at(2.0).pose, R1) and not tr.at(2.0).twist.any()


def test_constant_sinusoid_and_hold():
    c = ConstantPath([1.0, 2.0])
    assert np.allclose(c.evaluate(3.0)[0], [1, 2]) and not c.evaluate(3.0)[2].any()
    s = SinusoidPath([0.0], [1.0], [0.0], omega=2.0)
    assert s.evaluate(0.25 * math.pi)[0][0] == pytest.approx(1.0)
    hp = hold([0.1, 0.2, 0.3], planar=True)
    assert hp.planar and hp.d == 3 and np.allclose(hp.at(7.0).pose[:2, 3], [0.1, 0.2])
    assert hold(R0).d == 6
    poses, twists, accels = thesis_circle(0.1, 1.0, 0.1).sample([0.0, 1.0])
    assert poses.shape == (2, 4, 4) and twists.shape == (2, 3) and accels.shape == (2, 3)


def test_bad_trajectory_input():
    with pytest.raises(ValidationError, match="duration"):
        MinimumJerkPath([0.0], [1.0], 0.0)
    with pytest.raises(ShapeError, match="goal"):
        MinimumJerkPath([0.0], [1.0, 2.0], 1.0)
    with pytest.raises(ValidationError, match=r"times\[2\]"):
        WaypointPath([0.0, 1.0, 1.0], [[0.0], [1.0], [2.0]])
    with pytest.raises(ValidationError, match="mode"):
        WaypointPath([0.0, 1.0], [[0.0], [1.0]], "linear")
    with pytest.raises(ValidationError, match="path"):
        PlanarTrajectory(MinimumJerkPath([0.0], [1.0], 1.0))
    with pytest.raises(ValidationError, match="path"):
        RPYTrajectory(ConstantPath([0.0, 0.0, 0.0]))
    with pytest.raises(ValidationError, match="start"):
        GeodesicMinimumJerk(np.ones((4, 4)), R1, 1.0)


@pytest.mark.parametrize("name", sorted(TRAJECTORIES))
def test_at_into_writes_what_at_returns(name):
    traj = TRAJECTORIES[name]
    out = np.full(16 + 2 * traj.d, np.nan)
    for t in (0.0, 0.35, 1.7):
        p = traj.at(t)
        traj.at_into(t, out)
        assert np.array_equal(out, np.concatenate([p.pose.ravel(), p.twist, p.accel]))
    h = hold(np.eye(4))
    h.at_into(2.0, out[:28])
    assert np.array_equal(out[:16], np.eye(4).ravel()) and not out[16:28].any()
