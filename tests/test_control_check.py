"""check_trajectory: the grasp along a trajectory, before the run; each failing condition."""

import math

import numpy as np
import pytest

from gforce import lie
from gforce.control import (
    GeodesicMinimumJerk,
    GraspConditionError,
    HandObjectSystem,
    MinimumJerkPath,
    PlanarTrajectory,
    check_trajectory,
    hold,
    spatial_circle,
    thesis_circle,
)
from gforce.control.orientation import rpy_matrix
from gforce.errors import ValidationError


@pytest.fixture(scope="module")
def planar():
    return HandObjectSystem.two_finger_planar()


@pytest.fixture(scope="module")
def sphere():
    return HandObjectSystem.three_finger_spatial()


def test_the_thesis_circle_passes(planar):
    rep = check_trajectory(planar, thesis_circle(0.2, 1.2, 0.2), 2 * math.pi, samples=60,
                           forces=True, squeeze=10.0)
    assert rep.ok and rep.q.shape == (60, 4) and rep.min_jacobian_measure > 0.1
    assert rep.cone_margin.min() > 0
    # the IK follows the trajectory: fingertips on the contacts at every sample
    for t, q in zip(rep.times[::10], rep.q[::10], strict=True):
        pose = thesis_circle(0.2, 1.2, 0.2).at(t).pose
        assert planar.contact_gaps(q, pose).max() < 1e-9


def test_the_spatial_circle_passes(sphere):
    tr = spatial_circle(sphere.obj.pose[:3, 3], 0.01, tilt=(0.1, 0.1, 0.1), omega=2.0)
    rep = check_trajectory(sphere, tr, math.pi, samples=30, forces=True, squeeze=2.0,
                           margin=0.1)
    assert rep.ok and rep.cone_margin.min() >= 0.1 - 1e-6


def test_unreachable_is_reported_with_time_and_finger(planar):
    up = PlanarTrajectory(MinimumJerkPath([0.0, 1.4, 0.0], [0.0, 2.5, 0.0], 2.0))
    with pytest.raises(GraspConditionError) as exc:
        check_trajectory(planar, up, 2.0, samples=41)
    e = exc.value
    assert e.condition in ("reachable", "J_h") and 0.0 < e.t <= 2.0
    assert e.index in (0, 1) and isinstance(e, ValueError)


def test_singular_hand_jacobian_is_reported(planar):
    """Raising the block to y = 2 stretches both fingers: J_h singular before unreachable."""
    up = PlanarTrajectory(MinimumJerkPath([0.0, 1.4, 0.0], [0.0, 2.0, 0.0], 2.0))
    with pytest.raises(GraspConditionError) as exc:
        check_trajectory(planar, up, 2.0, samples=41, singular_tol=1e-3)
    assert exc.value.condition == "J_h" and exc.value.t == pytest.approx(2.0, abs=0.2)


def test_rpy_singularity_is_reported(sphere):
    g0 = sphere.obj.pose
    g1 = lie.transform(rpy_matrix([0.0, math.pi / 2, 0.0]), g0[:3, 3])
    tr = GeodesicMinimumJerk(g0, g1, 1.0)
    with pytest.raises(GraspConditionError) as exc:
        check_trajectory(sphere, tr, 1.0, samples=11)
    assert exc.value.condition == "orientation" and exc.value.t == pytest.approx(1.0)
    assert "so3" in str(exc.value)


def test_force_infeasibility_is_reported(planar):
    slippery = HandObjectSystem.two_finger_planar(mu=0.2)
    with pytest.raises(GraspConditionError) as exc:
        check_trajectory(slippery, thesis_circle(0.2, 1.2, 0.2), 1.0, samples=5, forces=True,
                         squeeze=10.0, f_max=10.0)
    assert exc.value.condition == "force" and exc.value.t == 0.0
    assert exc.value.__cause__ is not None
    check_trajectory(slippery, thesis_circle(0.2, 1.2, 0.2), 1.0, samples=5)   # kinematics ok


def test_redundant_hand_needs_thm52():
    box4 = HandObjectSystem.three_finger_spatial("box", 4)
    with pytest.raises(GraspConditionError) as exc:
        check_trajectory(box4, hold(box4.obj.pose), 1.0, samples=3)
    assert exc.value.condition == "J_h" and exc.value.index == 0
    assert check_trajectory(box4, hold(box4.obj.pose), 1.0, samples=3, law="thm5.2").ok


def test_bad_arguments(planar):
    with pytest.raises(ValidationError, match="trajectory"):
        check_trajectory(planar, hold(np.eye(4)), 1.0)
    with pytest.raises(ValidationError, match="samples"):
        check_trajectory(planar, thesis_circle(0.2, 1.2, 0.2), 1.0, samples=1)
    with pytest.raises(ValidationError, match="t_final"):
        check_trajectory(planar, thesis_circle(0.2, 1.2, 0.2), float("nan"))
