"""Cross-check of gforce.sim's plant against MuJoCo (test-only dependency).

The planar hand and block of §5.3.3 are written as MJCF (gforce.sim.mjcf): the
same link masses, centres of mass and inertias, the object on (x, y, alpha)
joints, the fingertips pinned to the object by ``equality/connect``.  Both
simulators are driven open-loop by the same torque history for 1 s (a static
hold plus a 1 Hz wobble that moves the block ~0.3 m and ~0.9 rad).

Tolerance, from MuJoCo's constraint softness: a connect constraint is a
spring-damper in constraint space; its reference acceleration is ``-b v - k
r`` with ``k = d / (d_width^2 timeconst^2)`` and the solver leaves a fraction
``(1 - d)/d`` of the constraint's "free" acceleration ``a_0`` (the joint torques
and gravity pulling the fingertip off the block, here ``|a_0| ~ 30 m/s^2``)
unresisted.  The pin therefore yields by about ``r ~ (1 - d)/d * |a_0| *
timeconst^2``: with the stiff settings used (``timeconst = 4e-4 s`` = 4 steps
of 1e-4 s, ``d = 0.9999``) ``r ~ 1e-4 * 30 * 1.6e-7 ~ 5e-10 m``, and with
MuJoCo's defaults (``timeconst = 0.02 s``, ``d = 0.9``) ``r ~ 1.3e-3 m``.  Both
integrate with RK4 (MuJoCo at 1e-4 s, gforce at 5e-4 s, whose own error there is
~1e-10), so the trajectories must agree to within 20 times the softness estimate: 1e-8 (m, rad)
for the stiff pins.  The default pins are checked to differ by about their
estimate, which shows that the comparison can see a soft constraint.
"""

from __future__ import annotations

import numpy as np
import pytest

from gforce.control.system import HandObjectSystem
from gforce.sim import simulate, static_hold
from gforce.sim.mjcf import object_qpos, planar_mjcf

mujoco = pytest.importorskip("mujoco")

T_FINAL, DT, CONTROL_DT = 1.0, 1e-4, 1e-3
SIM_DT = 5e-4          # gforce.sim step (its RK4 error over the run: ~1e-10)


@pytest.fixture(scope="module")
def run():
    system = HandObjectSystem.two_finger_planar()
    s0 = system.initial_state()
    tau0 = static_hold(system.grasp(s0.q, s0.pose), system.hand, s0.q, system.gravity, 10.0)[0]

    def wobble(t, state):
        return tau0 + 0.5 * np.sin(2 * np.pi * t) * np.array([1.0, -0.5, 0.5, 1.0])

    res = simulate(system, wobble, None, T_FINAL, SIM_DT, control_dt=CONTROL_DT)
    return system, s0, res


def replay(system, s0, res, solref, solimp):
    """MuJoCo driven by the recorded torques (zero-order hold per control period)."""
    model = mujoco.MjModel.from_xml_string(
        planar_mjcf(system, s0, timestep=DT, solref=solref, solimp=solimp))
    data = mujoco.MjData(model)
    data.qpos[:4] = s0.q
    data.qpos[4:] = object_qpos(s0.pose)
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    assert np.abs(data.efc_pos[:data.nefc]).max() < 1e-12   # the pins start closed
    sub = round(CONTROL_DT / DT)
    obj, joints = [data.qpos[4:].copy()], [data.qpos[:4].copy()]
    for j in range(len(res.t) - 1):
        data.ctrl[:] = res.tau[j]
        for _ in range(sub):
            mujoco.mj_step(model, data)
        obj.append(data.qpos[4:].copy())
        joints.append(data.qpos[:4].copy())
    return np.array(obj), np.array(joints)


def test_same_inertia_as_the_chains(run):
    system, s0, _ = run
    model = mujoco.MjModel.from_xml_string(planar_mjcf(system, s0))
    data = mujoco.MjData(model)
    data.qpos[:4] = s0.q
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    for i, (f, q) in enumerate(zip(system.hand.fingers, system.hand.split(s0.q), strict=True)):
        np.testing.assert_allclose(M[2 * i:2 * i + 2, 2 * i:2 * i + 2], f.chain.mass_matrix(q),
                                   atol=1e-12)
    np.testing.assert_allclose(np.diag(M)[4:], [1.0, 1.0, system.obj.inertia], atol=1e-12)


def test_object_trajectory_agrees_with_stiff_mujoco_pins(run):
    system, s0, res = run
    ref = np.array([object_qpos(p) for p in res.pose])
    assert np.abs(ref - ref[0]).max(axis=0).min() > 0.1        # the block really moves
    obj, joints = replay(system, s0, res, (4e-4, 1.0), (0.9999, 0.9999, 0.001, 0.5, 2.0))
    assert np.abs(obj - ref).max() < 1e-8
    assert np.abs(joints - res.q).max() < 1e-8


def test_default_soft_pins_differ_by_their_softness(run):
    system, s0, res = run
    ref = np.array([object_qpos(p) for p in res.pose])
    obj, _ = replay(system, s0, res, (0.02, 1.0), (0.9, 0.95, 0.001, 0.5, 2.0))
    dev = np.abs(obj - ref).max()
    estimate = (1 - 0.9) / 0.9 * 30.0 * 0.02**2
    assert 0.1 * estimate < dev < 10 * estimate
