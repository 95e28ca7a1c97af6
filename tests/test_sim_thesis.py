"""§5.3.3 reproduced in closed loop: Fig. 5.5 (the initial error decays as the LTI
error model predicts) and Figs. 5.6/5.7 (no squeeze: the analytic law's forces
leave the cones; 10 N of squeeze, or the SOCP allocation: they stay inside).

The object follows ``x = c1 sin t, y = c2 + c1 cos t, alpha = c3 sin t`` with
``c1 = 0.1 m``, ``c2 = 2 sin(pi/4) - 0.1 m`` (the circle's top passes Ex. 4.3's
nominal height, well inside the fingers' reach) and ``c3 = 0.1 rad``; along it
the grasp stays stable and manipulable (``check_trajectory`` passes before
each run).  Gains: ``omega_n = 4 rad/s``, ``zeta = 1`` on every axis.
"""

from __future__ import annotations

import numpy as np
import pytest

from gforce.control import CoordinatedController, Gains, HandObjectSystem, thesis_circle
from gforce.sim import simulate

C1, C2, C3 = 0.1, 2.0 * np.sin(np.pi / 4) - 0.1, 0.1
T_FINAL, DT = 2.0, 2e-3


@pytest.fixture(scope="module")
def setup():
    system = HandObjectSystem.two_finger_planar()
    traj = thesis_circle(C1, C2, C3)
    gains = Gains.from_damping(4.0, 1.0, d=3)
    pose0 = traj.at(0.0)[0].copy()
    pose0[0, 3] += 0.05                  # the initial position error of Fig. 5.5
    pose0[1, 3] -= 0.03
    return system, traj, gains, system.initial_state(pose0=pose0)


def _run(setup, **options):
    system, traj, gains, s0 = setup
    ctl = CoordinatedController(system, traj, gains, **options)
    return simulate(system, ctl, traj, T_FINAL, DT, state0=s0)


@pytest.fixture(scope="module")
def no_squeeze(setup):
    return _run(setup, allocation="analytic", squeeze=0.0)


def test_fig_5_5_error_decays_as_the_lti_model_predicts(setup, no_squeeze):
    _, _, gains, _ = setup
    r = no_squeeze
    e, _ = gains.predicted_error(r.e_p[0], r.e_v[0], r.t)
    e0 = np.abs(r.e_p[0]).max()
    assert e0 > 0.04
    assert np.abs(r.e_p - e).max() <= 0.01 * e0
    np.testing.assert_allclose(r.error, r.e_p, atol=1e-12)    # the law's e_p is the true error
    assert np.abs(r.e_p[-1]).max() < 0.01 * e0                 # decayed (rate 4 /s, 2 s)
    assert r.residual.max() < 1e-8


def test_fig_5_6_without_squeeze_the_analytic_forces_leave_the_cones(no_squeeze):
    r = no_squeeze
    assert {e.contact for e in r.slips} == {0, 1}
    assert r.margins.min() < -1.0
    assert r.metrics["slips"] == len(r.slips)


def test_fig_5_7_ten_units_of_squeeze_keep_the_forces_inside(setup):
    r = _run(setup, allocation="analytic", squeeze=10.0)
    assert r.slips == [] and r.margins.min() > 1.0


def test_socp_allocation_stays_inside_where_the_analytic_law_leaves(setup, no_squeeze):
    r = _run(setup, allocation="socp", squeeze=0.0, margin=0.5)
    assert r.slips == []
    assert r.margins.min() >= 0.5 - 1e-6                      # the margin it was asked for
    slipping = no_squeeze.margins.min(axis=1) < 0
    assert slipping.any() and (r.margins[slipping] > 0).all()


def test_a_trajectory_out_of_reach_is_rejected_before_the_run(setup):
    from gforce.control import PlanarTrajectory, SinusoidPath
    from gforce.control.errors import GraspConditionError

    system, _, gains, s0 = setup
    # lifts the block 0.8 m: the fingers straighten (J_h singular) near t = 0.82 s
    far = PlanarTrajectory(SinusoidPath([0.0, C2 + C1, 0.0], [0.0, 0.8, 0.0], [0.0, 0.0, 0.0],
                                        1.0))
    ctl = CoordinatedController(system, far, gains)
    calls = []

    def spy(t, state):
        calls.append(t)
        return ctl(t, state)

    spy.law = ctl.law
    with pytest.raises(GraspConditionError) as info:
        simulate(system, spy, far, T_FINAL, DT, state0=s0)
    assert info.value.t is not None and 0.0 < info.value.t <= T_FINAL
    assert calls == []                           # reported before anything ran


def test_controller_output_is_the_same_in_a_hand_written_loop(setup):
    """The simulator only feeds states to the controller: replaying the recorded
    states through a fresh controller in a plain loop gives the same torques."""
    system, traj, gains, s0 = setup
    from gforce.control import HandObjectState

    ctl = CoordinatedController(system, traj, gains, allocation="socp", squeeze=5.0)
    r = simulate(system, ctl, traj, 0.1, DT, state0=s0, measure_forces=False)
    mine = CoordinatedController(system, traj, gains, allocation="socp", squeeze=5.0)
    for j, t in enumerate(r.t):
        state = HandObjectState(q=r.q[j], dq=r.dq[j], pose=r.pose[j], twist=r.twist[j], t=t)
        np.testing.assert_array_equal(mine(t, state), r.tau[j])
