"""Theorems 5.1 and 5.2 converge at their designed rates in closed loop, planar and spatial.

**Position and orientation.**  Both laws make the error obey ``e'' + K_v e' +
K_p e = 0`` (eqs. 5.5, 5.37) in the law's parametrisation.  Each run starts
off its trajectory (position and orientation), and the simulated ``e_p(t)``
is compared with python-control's free response of ``Gains.error_model()``
from the same ``(e_p(0), e_v(0))`` (``Gains.predicted_error``).

*Tolerance.*  The plant has the controller's own masses, so the law's model
is exact and the only departure is the zero-order hold: the torques computed
at ``t_k`` act unchanged for a control period while the state moves, an
error of first order in the period.  Each case runs at 1 kHz and 2 kHz and
checks that the deviation halves (ratio 1.8-2.2: the hold, not the law) and
that at 2 kHz it is at most 1 % of the initial error for the planar hands
(1 kg links, loops at 4 rad/s; measured 0.03-0.1 %), and 2 % (position) and
6 % (orientation) for the spatial hands (measured 0.3-1.2 % and 2.1-5.4 %),
whose 30 g links and 0.2 kg object under 10 rad/s loops turn a held torque
into large angular accelerations.

**Internal force** (Theorem 5.1's loop ``x = x_target - K_I int e_f``, used by
both laws).  An actuator offset ``J_h^T d`` with ``d`` in ``eta(G)`` (a
miscalibrated squeeze: it moves nothing, the object holds still) is a
constant internal-force disturbance ``d``; the loop must remove it as
python-control's forced response of ``Gains.force_error_model(n)`` to the
step ``u = d``: ``e_f(t) = d exp(-K_I t)``.  The sensors read the forces of
the period before, so the simulated loop is the Euler recursion ``e_{j+1} =
(1 - K_I dt) e_j``; against the exponential it stays within 0.5 % of
``|d|`` for ``K_I dt = 0.005``.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from gforce import lie
from gforce.chain import Chain
from gforce.control import (
    CoordinatedController,
    Gains,
    GeodesicMinimumJerk,
    GeodesicWaypoints,
    HandObjectSystem,
    hold,
    spatial_circle,
    thesis_circle,
)
from gforce.grasp import Contact, Finger, Hand, Object
from gforce.sim import simulate

LINKS_3R = (0.8, 0.7, 0.5)      # m, the planar redundant fingers
BLOCK_Y = 1.3                   # m, its block's nominal height
T_RUN = 1.5                     # s


def _three_link_q(side: float, y: float) -> list[float]:
    """Joints of a 3R finger based at (side, 0) touching the block's face at (side, y):
    last link level and pointing at the block, elbow outward."""
    l1, l2, l3 = LINKS_3R
    px, py = side * l3, y
    c2 = (px * px + py * py - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    t2 = -side * math.acos(c2)
    phi1 = math.atan2(py, px) - math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2))
    phi3 = math.pi if side > 0 else 0.0
    t3 = (phi3 - phi1 - t2 + math.pi) % (2.0 * math.pi) - math.pi
    return [phi1, t2, t3]


def planar_redundant() -> HandObjectSystem:
    """The §5.3.3 block (1 kg, 2 m wide) held by two planar 3R fingers: one internal
    motion per finger (Theorem 5.2 in the plane)."""
    fingers = [Finger(Chain.planar(LINKS_3R, masses=[1.0, 0.8, 0.5],
                                   base=lie.transform(None, [s, 0.0, 0.0]))) for s in (1.0, -1.0)]
    obj = Object(None, 1.0, 8.0 / 12.0, lie.transform(None, [0.0, BLOCK_Y, 0.0]), planar=True)
    contacts = (Contact("point", mu=0.8, point=[1.0, 0.0], normal=[1.0, 0.0]),
                Contact("point", mu=0.8, point=[-1.0, 0.0], normal=[-1.0, 0.0]))
    q = _three_link_q(1.0, BLOCK_Y) + _three_link_q(-1.0, BLOCK_Y)
    return HandObjectSystem(Hand(fingers), obj, contacts, (0.0, -9.81, 0.0), q, name="planar_3r")


def _case(name: str):
    """``(system, trajectory, gains, law, orientation, squeeze)`` of a named case."""
    g10 = Gains.from_damping(10.0, 1.0, d=6)
    if name == "planar-thm5.1":
        return (HandObjectSystem.two_finger_planar(),
                thesis_circle(0.1, 2.0 * math.sin(math.pi / 4) - 0.1, 0.1),
                Gains.from_damping(4.0, 1.0, d=3), "thm5.1", "rpy", 10.0)
    if name == "planar-thm5.2":
        return (planar_redundant(), thesis_circle(0.1, BLOCK_Y - 0.1, 0.1),
                Gains.from_damping(4.0, 1.0, d=3), "thm5.2", "rpy", 10.0)
    shape, joints = ("sphere" if "sphere" in name else "box"), (4 if "thm5.2" in name else 3)
    system = HandObjectSystem.three_finger_spatial(shape, joints)
    g0 = system.obj.pose
    if name == "sphere3-thm5.1":
        traj = spatial_circle(g0[:3, 3], 0.01, tilt=(0.1, 0.15, 0.2), omega=2.0)
        return system, traj, g10, "thm5.1", "rpy", 1.0
    if name == "box3-thm5.1":
        traj = GeodesicWaypoints([0.0, 0.6, 1.2], [
            g0, g0 @ lie.exp_se3([0.01, 0.0, 0.005, 0.0, 0.15, 0.1]),
            g0 @ lie.exp_se3([-0.005, 0.008, 0.0, 0.1, 0.0, -0.1])])
        lqr = Gains.from_lqr(np.r_[np.full(6, 1e4), np.ones(6)], 1.0, d=6)
        return system, traj, lqr, "thm5.1", "so3", 2.0
    if name == "sphere4-thm5.2":
        traj = spatial_circle(g0[:3, 3], 0.01, tilt=(0.1, 0.15, 0.2), omega=2.0)
        return system, traj, g10, "thm5.2", "rpy", 1.0
    traj = GeodesicMinimumJerk(g0, g0 @ lie.exp_se3([0.01, -0.01, 0.005, 0.1, 0.1, -0.15]), 1.0)
    return system, traj, g10, "thm5.2", "so3", 2.0


def _offset_start(system: HandObjectSystem, traj) -> object:
    """A start 5 cm / 0.05 rad (planar) or ~6 mm / ~0.05 rad (spatial) off the trajectory."""
    g = traj.at(0.0)[0]
    if system.planar:
        p0 = lie.transform(lie.rot_z(0.05) @ g[:3, :3], g[:3, 3] + np.array([0.05, -0.03, 0.0]))
    else:
        p0 = g @ lie.exp_se3([0.004, -0.003, 0.003, 0.03, -0.02, 0.04])
    return system.initial_state(pose0=p0)


CASES = ["planar-thm5.1", "planar-thm5.2", "sphere3-thm5.1", "box3-thm5.1", "sphere4-thm5.2",
         "box4-thm5.2"]


@pytest.mark.parametrize("name", CASES)
def test_tracking_error_converges_as_the_error_model(name):
    system, traj, gains, law, orientation, squeeze = _case(name)
    s0 = _offset_start(system, traj)
    pd = 2 if system.planar else 3
    devs = []
    for cdt in (1e-3, 5e-4):
        ctl = CoordinatedController(system, traj, gains, law=law, orientation=orientation,
                                    squeeze=squeeze)
        r = simulate(system, ctl, traj, T_RUN, cdt, state0=s0)
        assert r.status == "completed" and r.residual.max() < 1e-8
        e, _ = gains.predicted_error(r.e_p[0], r.e_v[0], r.t)
        dev = np.abs(r.e_p - e)
        e0 = np.abs(r.e_p[0])
        devs.append((dev[:, :pd].max() / e0[:pd].max(), dev[:, pd:].max() / e0[pd:].max()))
    (p1, o1), (p2, o2) = devs
    assert 1.8 < p1 / p2 < 2.2 and 1.8 < o1 / o2 < 2.2          # first order in the hold
    assert p2 <= (0.01 if system.planar else 0.02)
    assert o2 <= (0.01 if system.planar else 0.06)


class ActuatorOffset:
    """A controller whose actuators add a constant torque ``offset`` (m,) to its output."""

    def __init__(self, controller: CoordinatedController, offset: np.ndarray) -> None:
        self.controller, self.offset = controller, offset
        self.law, self.param = controller.law, controller.param

    def __call__(self, t, state):
        return self.controller(t, state) + self.offset

    def reset(self) -> None:
        self.controller.reset()

    @property
    def last(self):
        return self.controller.last


@pytest.mark.parametrize("name", ["planar-thm5.1", "planar-thm5.2", "sphere3-thm5.1",
                                  "sphere4-thm5.2"])
def test_internal_force_error_decays_at_K_I(name):
    system, _, gains, law, orientation, squeeze = _case(name)
    ki, dt = 5.0, 1e-3
    gains = Gains.from_matrices(gains.Kp, gains.Kv, ki)
    s0 = system.initial_state()
    traj = hold(s0.pose, planar=system.planar)
    ctl = CoordinatedController(system, traj, gains, law=law, squeeze=squeeze)
    E = ctl.internal_force_basis
    d = E @ (0.2 * squeeze * np.linspace(1.0, -1.0, E.shape[1]) + 0.1 * squeeze)
    grasp = system.grasp(s0.q, s0.pose)
    r = simulate(system, ActuatorOffset(ctl, grasp.J_h.T @ d), traj, 1.0, dt, state0=s0)
    assert r.status == "completed"
    assert np.abs(r.error).max() < 1e-9                     # nothing moves: d is internal
    ef = r.e_f[1:]                                          # tick 0 reads the unloaded hand
    np.testing.assert_allclose(ef[0], d, atol=1e-9 * np.abs(d).max())
    resp = control.forced_response(gains.force_error_model(system.n), T=r.t[1:] - r.t[1],
                                   U=np.tile(d[:, None], len(r.t) - 1))
    predicted = np.asarray(resp.outputs).T
    assert np.abs(ef - predicted).max() <= 0.005 * np.abs(d).max()
    assert np.abs(ef[-1]).max() < 0.01 * np.abs(d).max()     # e^-5 of it is left after 1 s
    # the plant's contact forces exceed those the law asked for by exactly d, every tick
    np.testing.assert_allclose(r.internal_force_error, np.tile(d, (len(r.t), 1)),
                               atol=1e-9 * np.abs(d).max())
