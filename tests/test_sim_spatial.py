"""The spatial hand in closed loop (issue item 5): three fingers around a sphere or a box
under gravity, tracking 6-DOF trajectories, analytic against SOCP allocation, the
redundant 4-joint hand under Theorem 5.2 (its two internal-motion choices) and a
disturbance the SOCP law rides out without slip where the analytic law slips.

Systems: :meth:`HandObjectSystem.three_finger_spatial` (0.2 kg object of radius /
half-side 4 cm, 30 g links, mu = 0.8, gravity -z).  Gains ``omega_n = 10 rad/s``,
``zeta = 1`` unless stated; controller and integration at 1 kHz.
"""

from __future__ import annotations

import numpy as np
import pytest

from gforce import lie
from gforce.control import (
    CoordinatedController,
    Gains,
    GeodesicWaypoints,
    HandObjectSystem,
    hold,
    spatial_circle,
)
from gforce.errors import GforceError
from gforce.sim import WrenchPulse, simulate

DT = 1e-3
G10 = Gains.from_damping(10.0, 1.0, d=6)


def circle(system):
    """A 1 cm circle at 2 rad/s with the body rocking by 0.1-0.2 rad (roll-pitch-yaw)."""
    return spatial_circle(system.obj.pose[:3, 3], 0.01, tilt=(0.1, 0.15, 0.2), omega=2.0)


def waypoints(system):
    """Rest-to-rest SE(3) segments through three poses (positions up to 1 cm, turns
    up to 0.18 rad), no orientation parametrisation involved."""
    g0 = system.obj.pose
    return GeodesicWaypoints([0.0, 0.7, 1.4], [
        g0, g0 @ lie.exp_se3([0.01, 0.0, 0.005, 0.0, 0.15, 0.1]),
        g0 @ lie.exp_se3([-0.005, 0.008, 0.0, 0.1, 0.0, -0.1])])


@pytest.fixture(scope="module", params=["sphere", "box"])
def hand(request):
    return HandObjectSystem.three_finger_spatial(request.param)


@pytest.mark.parametrize("make, orientation", [(circle, "rpy"), (waypoints, "so3")],
                         ids=["circle-rpy", "waypoints-so3"])
def test_the_spatial_hand_tracks_6_dof_trajectories(hand, make, orientation):
    traj = make(hand)
    s0 = hand.initial_state(pose0=traj.at(0.0)[0] @ lie.exp_se3(
        [0.003, -0.002, 0.002, 0.02, -0.02, 0.03]))
    runs = {}
    for alloc, options in (("analytic", {"squeeze": 0.0}),
                           ("socp", {"squeeze": 0.0, "margin": 0.2})):
        ctl = CoordinatedController(hand, traj, G10, allocation=alloc, orientation=orientation,
                                    **options)
        r = simulate(hand, ctl, traj, 2.0, DT, state0=s0)
        assert r.status == "completed"
        assert r.residual.max() < 1e-8
        e0 = np.abs(r.error[0]).max()
        assert np.abs(r.error[-1]).max() < 0.05 * e0               # converged (rate 10 /s)
        runs[alloc] = r
    a, s = runs["analytic"], runs["socp"]
    # without a squeeze the analytic forces leave the cones; the SOCP's never do
    assert a.slips and a.margins.min() < 0.0
    assert s.slips == [] and s.margins.min() >= 0.2 - 1e-6
    assert np.abs(s.internal_force_error).max() < 1e-6 * np.abs(s.x).max() + 1e-9


def test_theorem_5_2_on_the_redundant_hand_posture_against_thesis():
    """The 4-joint fingers have one internal motion each.  With the default posture
    term the hand tracks and its internal motions stay slow; eq. 5.39's own choice
    accelerates those light fingers to hundreds of rad/s while the object merely
    holds still, and the run ends in a gforce error within a second."""
    for shape in ("sphere", "box"):
        system = HandObjectSystem.three_finger_spatial(shape, 4)
        traj = circle(system)
        s0 = system.initial_state(pose0=traj.at(0.0)[0])
        ctl = CoordinatedController(system, traj, G10, law="thm5.2", squeeze=2.0)
        r = simulate(system, ctl, traj, 2.0, DT, state0=s0)
        assert r.status == "completed" and r.slips == []
        assert np.abs(r.dq).max() < 5.0                              # rad/s
        assert np.abs(r.error[:, :3]).max() < 2e-3                   # m
        assert np.abs(r.error[:, 3:]).max() < 0.03                   # rad (the 1 ms hold)
        assert r.residual.max() < 1e-8

        still = hold(system.obj.pose)
        s_rest = system.initial_state()
        posture = simulate(system, CoordinatedController(system, still, G10, law="thm5.2",
                                                         squeeze=1.0), still, 0.1, DT,
                           state0=s_rest)
        thesis = simulate(system, CoordinatedController(system, still, G10, law="thm5.2",
                                                        squeeze=1.0, null_space="thesis"),
                          still, 0.1, DT, state0=s_rest)
        assert np.abs(posture.dq).max() < 1e-9                       # at rest, stays at rest
        assert np.abs(thesis.dq).max() > 100.0                       # rad/s within 0.1 s
        with pytest.raises(GforceError) as info:
            simulate(system, CoordinatedController(system, still, G10, law="thm5.2",
                                                   squeeze=1.0, null_space="thesis"),
                     still, 1.0, DT, state0=s_rest)
        assert "t = " in str(info.value)                             # says when


def test_a_push_the_socp_law_rides_out_where_the_analytic_law_slips():
    """A 1.5 N downward push for 0.2 s mid-run on the box (whose normals are
    horizontal: the push must be carried by friction).  Both laws want the same
    2 N squeeze; the analytic law keeps it and a contact slips under the push, the
    SOCP law (margin 0.5 N) squeezes harder where it must and no contact slips."""
    system = HandObjectSystem.three_finger_spatial("box")
    traj = circle(system)
    gains = Gains.from_damping(20.0, 1.0, d=6)
    s0 = system.initial_state(pose0=traj.at(0.0)[0])
    push = WrenchPulse(1.0, 0.2, [0.0, 0.0, -1.5, 0.0, 0.0, 0.0])
    during = None
    runs = {}
    for alloc, options in (("analytic", {}), ("socp", {"margin": 0.5})):
        for pulse in (None, push):
            ctl = CoordinatedController(system, traj, gains, allocation=alloc, squeeze=2.0,
                                        **options)
            r = simulate(system, ctl, traj, 2.0, DT, state0=s0, disturbance=pulse)
            assert r.status == "completed" and r.residual.max() < 1e-8
            runs[alloc, pulse is not None] = r
            during = (r.t >= 1.0) & (r.t < 1.2)
    assert runs["analytic", False].slips == []                    # safe until pushed
    slips = runs["analytic", True].slips
    assert slips and all(1.0 <= e.t < 1.2 for e in slips)         # slips under the push
    assert runs["analytic", True].margins[during].min() < 0.0
    socp = runs["socp", True]
    assert socp.slips == [] and socp.margins.min() > 0.0
    # both reject the push alike (the same position loop) and come back to the circle
    for r in (runs["analytic", True], socp):
        assert 0.005 < np.abs(r.error[during, :3]).max() < 0.03   # m: it was a real push
        assert np.abs(r.error[-1]).max() < 0.002
