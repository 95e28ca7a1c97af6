"""gforce.control.dynamics against independent implementations.

Finger M and N against :class:`gforce.chain.Chain` (itself checked against
modern_robotics and Pinocchio in test_chain.py), J_h against
:meth:`gforce.grasp.Grasp.update`, c_h = (d/dt J_h) q' against central finite
differences along the constrained motion, the object terms against Newton-Euler
written out in the test plant, and the reduced dynamics (Remark 5.2) against the
plant's constrained response.
"""

import numpy as np
import pytest
from test_control_plant import (
    consistent_state,
    finger_terms,
    hand_bias,
    object_inertia,
    object_wrench_bias,
    respond,
)

from gforce.control import HandObjectDynamics, HandObjectSystem
from gforce.control.dynamics import object_bias

SYSTEMS = {
    "planar": HandObjectSystem.two_finger_planar,
    "sphere3": HandObjectSystem.three_finger_spatial,
    "box3": lambda: HandObjectSystem.three_finger_spatial("box", 3),
    "sphere4": lambda: HandObjectSystem.three_finger_spatial("sphere", 4),
    "box4": lambda: HandObjectSystem.three_finger_spatial("box", 4),
}


@pytest.fixture(params=sorted(SYSTEMS), scope="module")
def system(request):
    return SYSTEMS[request.param]()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_terms_match_independent_implementations(system, seed):
    rng = np.random.default_rng(seed)
    s = consistent_state(system, rng)
    dyn = HandObjectDynamics(system)
    t = dyn.update(s.q, s.dq, s.pose, s.twist)
    M, N = finger_terms(system, s.q, s.dq)
    scale = 1.0 + np.abs(M).max()
    assert np.abs(t.M - M).max() <= 1e-12 * scale
    assert np.abs(t.N - N).max() <= 1e-12 * (1.0 + np.abs(N).max())
    J = system.grasp(s.q, s.pose).J_h
    assert np.abs(t.J_h - J).max() <= 1e-12
    ch = hand_bias(system, s.q, s.dq, s.pose, s.twist)
    assert np.abs(t.c_h - ch).max() <= 1e-6 * (1.0 + np.abs(ch).max())
    bo = object_wrench_bias(system, s.pose, s.twist)
    assert np.allclose(t.b_o, bo, rtol=1e-12, atol=1e-12)
    assert np.allclose(t.M_o, object_inertia(system))
    assert np.allclose(t.G, system.grasp().G)


def test_update_off_the_constraint_still_matches_chain(system):
    """M, N and J_h do not assume the contact constraint (arbitrary q, q', V)."""
    rng = np.random.default_rng(7)
    q = system.q_nominal + 0.1 * rng.standard_normal(system.m)
    dq = rng.standard_normal(system.m)
    dyn = HandObjectDynamics(system)
    t = dyn.update(q, dq, system.obj.pose, rng.standard_normal(system.d))
    M, N = finger_terms(system, q, dq)
    assert np.allclose(t.M, M, rtol=1e-12, atol=1e-14)
    assert np.allclose(t.N, N, rtol=1e-12, atol=1e-12)
    assert np.allclose(t.J_h, system.grasp(q, system.obj.pose).J_h, atol=1e-13)


def test_reduced_dynamics_predict_the_object_acceleration(system):
    """M~ V' + h~ = B~ tau (Remark 5.2) gives the plant's object acceleration."""
    rng = np.random.default_rng(11)
    s = consistent_state(system, rng)
    tau = rng.standard_normal(system.m) * (1.0 if system.planar else 0.01)
    _, dV, _ = respond(system, s.q, s.dq, s.pose, s.twist, tau)
    red = HandObjectDynamics(system).reduced(s.q, s.dq, s.pose, s.twist)
    assert np.all(np.linalg.eigvalsh(0.5 * (red.M + red.M.T)) > 0)
    pred = np.linalg.solve(red.M, red.B @ tau - red.h)
    assert np.allclose(pred, dV, rtol=1e-6, atol=1e-8 * (1 + np.abs(dV).max()))


def test_square_generalised_inertia_is_the_thesis_form():
    """For a square J_h, M~ = M_o + G J_h^-T M J_h^-1 G^T (Remark 5.2)."""
    system = HandObjectSystem.three_finger_spatial()
    s = system.initial_state()
    dyn = HandObjectDynamics(system)
    t = dyn.update(s.q, s.dq, s.pose, s.twist)
    Ji = np.linalg.inv(t.J_h)
    thesis = t.M_o + t.G @ Ji.T @ t.M @ Ji @ t.G.T
    assert np.allclose(t.reduced().M, thesis, rtol=1e-10)


def test_object_bias_planar_and_spatial_agree():
    """The planar object terms are the spatial ones restricted to the plane."""
    R = np.eye(3)
    R[:2, :2] = [[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]]
    V = np.array([0.2, -0.1, 0.7])
    g = np.array([0.0, -9.81, 0.0])
    planar = object_bias(2.0, 0.5, V, R, g, True)
    spatial = object_bias(2.0, np.diag([0.3, 0.4, 0.5]), np.array([0.2, -0.1, 0, 0, 0, 0.7]),
                          R, g, False)
    assert np.allclose(planar, spatial[[0, 1, 5]])


def test_finger_bases_change_nothing_physical():
    """The same hand with each chain written in its own base frame (Finger.base) has the
    same dynamics terms, compiled and in NumPy."""
    from gforce import lie
    from gforce.chain import Chain
    from gforce.grasp import Finger, Hand

    system = HandObjectSystem.three_finger_spatial()
    fingers = []
    for i, f in enumerate(system.hand.fingers):
        B = lie.exp_se3(np.array([0.01 * i, -0.02, 0.005, 0.3, -0.2 * i, 0.5 + i]))
        Bi = lie.inverse(B)
        ch = f.chain
        c2 = Chain((lie.adjoint(Bi) @ ch.twists.T).T, Bi @ ch.home,
                   link_frames=Bi @ ch.link_frames, link_inertias=ch.link_inertias)
        fingers.append(Finger(c2, base=B))
    moved = HandObjectSystem(Hand(fingers), system.obj, system.contacts, system.gravity,
                             system.q_nominal)
    s = consistent_state(system, np.random.default_rng(5))
    ref = HandObjectDynamics(system, compiled=False).update(s.q, s.dq, s.pose, s.twist)
    for compiled in (True, False):
        t = HandObjectDynamics(moved, compiled=compiled).update(s.q, s.dq, s.pose, s.twist)
        for field in ("M", "N", "J_h", "c_h", "b_o", "measure"):
            assert np.allclose(getattr(t, field), getattr(ref, field), rtol=1e-9, atol=1e-12), \
                (compiled, field)
