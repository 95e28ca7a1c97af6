"""ComputedTorque (eq. 5.3) and CartesianControl (eq. 5.11) linearise the chain exactly.

The chain's own forward dynamics give q'' under the commanded torque; the error
then obeys e'' + Kv e' + Kp e = 0 (joint space: exactly; task space: checked by
finite differences along the resulting motion).
"""

import numpy as np
import pytest

from gforce import lie
from gforce.chain import Chain, spatial_inertia
from gforce.control import (
    CartesianControl,
    ComputedTorque,
    Controller,
    Gains,
    GeodesicMinimumJerk,
    HandObjectState,
    MinimumJerkPath,
    SingularHandJacobian,
    thesis_circle,
)
from gforce.errors import ValidationError

GRAV = (0.0, -9.81, 0.0)


def planar3():
    return Chain.planar([0.5, 0.4, 0.3], masses=[1.0, 0.8, 0.5])


def spatial6():
    axes = [[0, 0, 1], [0, 1, 0], [0, 1, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0]]
    pts = [[0, 0, 0], [0, 0, 0.3], [0.4, 0, 0.3], [0.7, 0, 0.3], [0.7, 0, 0.3], [0.7, 0, 0.3]]
    frames = np.array([lie.transform(None, [0.05 * i, 0.0, 0.3]) for i in range(6)])
    G = np.array([spatial_inertia(1.0 - 0.1 * i, 0.01 * np.eye(3), [0.05, 0.01, 0.0])
                  for i in range(6)])
    return Chain.revolute(axes, pts, lie.transform(None, [0.8, 0.0, 0.3]), link_frames=frames,
                          link_inertias=G)


def test_computed_torque_error_dynamics_are_exact():
    arm = planar3()
    ref = MinimumJerkPath([0.0, 0.3, -0.2], [0.5, 0.9, 0.4], 2.0)
    gains = Gains.from_damping(6.0, 0.9, d=3)
    ct = ComputedTorque(arm, ref, gains, gravity=GRAV)
    assert isinstance(ct, Controller)
    q, dq = np.array([0.1, 0.2, 0.0]), np.array([0.3, -0.2, 0.1])
    tau = ct(0.7, HandObjectState(q, dq, None, None))
    ddq = arm.forward_dynamics(q, dq, tau, gravity=GRAV)
    qd, dqd, ddqd = ref.evaluate(0.7)
    e, ev = q - qd, dq - dqd
    assert np.allclose(ddq - ddqd + gains.Kv @ ev + gains.Kp @ e, 0.0, atol=1e-10)
    assert np.allclose(ct.last.e_p, e) and ct.last.x is None and ct.last.wall_time > 0
    ct.reset()
    assert ct.last is None


def _fd_task_check(ctl, chain, q, dq, t, task_errors):
    tau = ctl(t, HandObjectState(q, dq, None, None))
    ddq = chain.forward_dynamics(q, dq, tau, gravity=ctl.gravity)
    h = 1e-4
    es = [task_errors(q + s * dq + 0.5 * s * s * ddq, dq + s * ddq, t + s) for s in (-h, 0, h)]
    edd = (es[0][0] - 2 * es[1][0] + es[2][0]) / h ** 2
    tick = ctl.last
    return edd + ctl.gains.Kv @ tick.e_v + ctl.gains.Kp @ tick.e_p


def test_cartesian_planar_pose_task():
    arm = planar3()
    traj = thesis_circle(0.1, 0.6, 0.2)
    gains = Gains.from_damping(5.0, 1.0, d=3)
    ctl = CartesianControl(arm, traj, gains, gravity=GRAV)
    q, dq = np.array([0.4, 0.8, -0.5]), np.array([0.2, -0.3, 0.4])

    def errs(qq, dqq, tt):
        g = arm.fk(qq)
        V = arm.planar_jacobian(qq, "body") @ dqq
        r = traj.at(tt)
        return ctl.param.errors(g, V, r.pose, r.twist)

    assert np.allclose(_fd_task_check(ctl, arm, q, dq, 0.4, errs), 0.0, atol=1e-5)


@pytest.mark.parametrize("orientation", ["rpy", "so3"])
def test_cartesian_spatial_pose_task(orientation):
    arm = spatial6()
    q, dq = np.array([0.1, 0.3, -0.6, 0.2, 0.4, -0.1]), 0.2 * np.ones(6)
    g0 = arm.fk(q)
    traj = GeodesicMinimumJerk(g0, g0 @ lie.exp_se3([0.05, 0.02, -0.03, 0.2, -0.1, 0.3]), 2.0)
    gains = Gains.from_damping(4.0, 1.0, d=6)
    ctl = CartesianControl(arm, traj, gains, orientation=orientation)

    def errs(qq, dqq, tt):
        r = traj.at(tt)
        return ctl.param.errors(arm.fk(qq), arm.jacobian(qq, "body") @ dqq, r.pose, r.twist)

    res = _fd_task_check(ctl, arm, q, dq, 0.8, errs)
    assert np.allclose(res[:3] if orientation == "so3" else res, 0.0, atol=1e-4)


def test_cartesian_position_task_and_singularity():
    arm = Chain.planar([0.5, 0.4], masses=[1.0, 0.5])
    path = MinimumJerkPath([0.6, 0.3], [0.5, 0.5], 1.0)
    gains = Gains.from_damping(5.0, 1.0, d=2)
    ctl = CartesianControl(arm, path, gains, task="position", gravity=GRAV)
    q, dq = np.array([0.3, 0.9]), np.array([0.1, -0.2])

    def errs(qq, dqq, tt):
        p = arm.fk(qq)[:2, 3]
        v = (arm.jacobian(qq, "space")[:3] - lie.hat(arm.fk(qq)[:3, 3]) @
             arm.jacobian(qq, "space")[3:])[:2] @ dqq
        pd, dpd, _ = path.evaluate(tt)
        return p - pd, v - dpd

    assert np.allclose(_fd_task_check(ctl, arm, q, dq, 0.5, errs), 0.0, atol=1e-5)
    with pytest.raises(SingularHandJacobian) as exc:
        ctl(0.5, HandObjectState(np.array([0.3, 0.0]), dq, None, None))   # stretched arm
    assert exc.value.t == 0.5


def test_chain_controllers_reject_bad_input():
    arm = planar3()
    gains = Gains.from_damping(5.0, 1.0, d=3)
    with pytest.raises(ValidationError, match="chain"):
        CartesianControl(Chain.planar([1.0, 1.0], masses=[1, 1]), thesis_circle(0.1, 1, 0),
                         gains)
    with pytest.raises(ValidationError, match="gains"):
        ComputedTorque(arm, MinimumJerkPath([0, 0, 0], [1, 1, 1], 1.0),
                       Gains.from_damping(1.0, d=2))
    with pytest.raises(ValidationError, match="reference"):
        ComputedTorque(arm, MinimumJerkPath([0, 0], [1, 1], 1.0), gains)
    with pytest.raises(ValidationError, match="chain"):
        ComputedTorque(Chain.planar([1.0, 1.0, 1.0]), MinimumJerkPath([0] * 3, [1] * 3, 1.0),
                       gains)
    ct = ComputedTorque(arm, MinimumJerkPath([0, 0, 0], [1, 1, 1], 1.0), gains)
    with pytest.raises(ValidationError, match="q"):
        ct(0.0, HandObjectState(np.zeros(2), np.zeros(3), None, None))
    with pytest.raises(ValidationError, match="dq"):
        ct(0.0, HandObjectState(np.zeros(3), np.array([0.0, np.nan, 0.0]), None, None))
