"""HandObjectSystem and the models it is built from."""

import math

import numpy as np
import pytest

from gforce import lie
from gforce.chain import Chain
from gforce.control import HandObjectSystem
from gforce.errors import ContactError, ValidationError
from gforce.grasp import Contact, Finger, Hand, Object
from gforce.models import (
    ALLEGRO_LIKE,
    SECTION_5_3_3,
    four_finger_hand,
    three_finger_spatial,
    two_link_dynamics,
)


def test_two_finger_system_is_section_5_3_3():
    s = HandObjectSystem.two_finger_planar()
    assert s.planar and (s.m, s.n, s.d, s.k) == (4, 4, 3, 2)
    assert np.allclose(s.gravity, SECTION_5_3_3["gravity"])
    assert s.obj.mass == SECTION_5_3_3["object_mass"]
    assert all(c.mu == SECTION_5_3_3["mu"] for c in s.contacts)
    G = s.grasp().G
    # the printed G of §5.3.3 up to the contact frames' orientation: columns (f_t, f_n)
    # of each contact map to (f_x, f_y, m_z) of the block
    assert np.allclose(np.abs(G), [[0, 1, 0, 1], [1, 0, 1, 0], [1, 0, 1, 0]])


@pytest.mark.parametrize("phi", [(0.3, 1.2), (0.8, 2.0), (1.1, 1.6)])
@pytest.mark.parametrize("finger", [0, 1])
def test_chain_dynamics_are_the_corrected_printed_finger_dynamics(phi, finger):
    """§5.3.3's M_i, N_i (absolute angles, corrected) equal the chains' (joint angles)."""
    s = HandObjectSystem.two_finger_planar()
    ch = s.hand.fingers[finger].chain
    sign = 1.0 if finger == 0 else -1.0                  # finger 2: phi2 = th21 - th22
    th = np.array([phi[0], sign * (phi[1] - phi[0])])
    T = np.array([[1.0, 0.0], [1.0, sign]])              # dphi = T dth
    dth = np.array([0.7, -1.3])
    lm, dg = SECTION_5_3_3["link_masses"], SECTION_5_3_3["link_gyration"]
    M, N = two_link_dynamics(T @ th, T @ dth, lm, (1.0, 1.0), (0.5, 0.5), dg, g=9.81)
    assert np.allclose(ch.mass_matrix(th), T.T @ M @ T, atol=1e-12)
    assert np.allclose(ch.bias_forces(th, dth, s.gravity), T.T @ N, atol=1e-12)


@pytest.mark.parametrize("shape", ["sphere", "box"])
@pytest.mark.parametrize("joints", [3, 4])
def test_spatial_systems(shape, joints):
    s = HandObjectSystem.three_finger_spatial(shape, joints)
    assert (s.m, s.n, s.d) == (3 * joints, 9, 6)
    g = s.grasp()
    assert g.is_stable() and g.is_manipulable() and bool(g.is_force_closure())
    assert s.contact_gaps(s.q_nominal).max() < 1e-12
    rng = np.random.default_rng(1)
    pose = s.obj.pose @ lie.exp_se3(np.concatenate([0.004 * rng.standard_normal(3),
                                                    0.05 * rng.standard_normal(3)]))
    q = s.inverse_kinematics(pose)
    assert s.contact_gaps(q, pose).max() < 1e-10
    if joints == 4:            # redundant: least-norm Newton stays near the seed
        assert np.abs(q - s.q_nominal).max() < 0.5


def test_four_finger_hand_system():
    """The 16-joint hand: Allegro-like fingers, a redundant grasp that a thm5.2 tick holds."""
    from gforce.control import CoordinatedController, Gains, hold

    s = HandObjectSystem.four_finger_hand()
    assert (s.m, s.n, s.d, s.k) == (16, 12, 6, 4) and s.name == "four_finger_hand"
    g = s.grasp()
    assert g.is_stable() and g.is_manipulable() and bool(g.force_closure())
    assert s.contact_gaps(s.q_nominal).max() < 1e-12
    masses = [G[0, 0] for f in s.hand.fingers for G in f.chain.link_inertias]
    assert np.allclose(masses, list(ALLEGRO_LIKE["link_masses"]) * 4)
    assert np.isclose(s.hand.fingers[0].chain.home[2, 3],
                      ALLEGRO_LIKE["h0"] + sum(ALLEGRO_LIKE["lengths"]))
    rng = np.random.default_rng(2)
    pose = s.obj.pose @ lie.exp_se3(np.concatenate([0.003 * rng.standard_normal(3),
                                                    0.05 * rng.standard_normal(3)]))
    q = s.inverse_kinematics(pose)
    assert s.contact_gaps(q, pose).max() < 1e-10 and np.abs(q - s.q_nominal).max() < 0.5
    st = s.initial_state()
    ctl = CoordinatedController(s, hold(st.pose), Gains.from_damping(20.0, 1.0, d=6),
                                law="thm5.2", allocation="socp", squeeze=2.0, margin=0.1)
    tau = ctl(0.0, st)
    x = ctl.last.x
    assert tau.shape == (16,) and np.allclose(g.G @ x, ctl.dynamics.terms.b_o, atol=1e-6)
    with pytest.raises(ValidationError, match="radius"):
        four_finger_hand(radius=-0.01)
    with pytest.raises(ValidationError, match="contact_latitude"):
        four_finger_hand(contact_latitude=95.0)


def test_initial_state_is_consistent():
    s = HandObjectSystem.three_finger_spatial()
    V = np.array([0.01, -0.02, 0.0, 0.1, 0.2, -0.1])
    st = s.initial_state(twist0=V)
    g = s.grasp(st.q, st.pose)
    assert np.allclose(g.J_h @ st.dq, g.G.T @ V, atol=1e-12) and st.t == 0.0
    st2 = s.initial_state(q0=st.q, pose0=st.pose)
    assert np.array_equal(st2.q, st.q) and not st2.dq.any()
    with pytest.raises(ContactError, match="q0"):
        s.initial_state(q0=st.q + 0.1)
    with pytest.raises(ValidationError, match="pose"):
        s.initial_state(pose0=lie.transform(None, [0.0, 0.0, 1.0]))   # far out of reach


def test_validation():
    s = HandObjectSystem.two_finger_planar()
    with pytest.raises(ValidationError, match="gravity"):
        HandObjectSystem(s.hand, s.obj, s.contacts, gravity=(0, 0, -9.81))
    with pytest.raises(ValidationError, match="hand"):
        HandObjectSystem(Hand([Finger(Chain.planar([1.0, 1.0]))] * 2), s.obj, s.contacts,
                         gravity=(0, -9.81, 0))
    with pytest.raises(ValidationError, match="obj"):
        HandObjectSystem(s.hand, Object(None, 1.0, None, None, planar=True), s.contacts,
                         gravity=(0, -9.81, 0))
    with pytest.raises(ValidationError, match="contacts"):
        HandObjectSystem(s.hand, s.obj, s.contacts[:1], gravity=(0, -9.81, 0))
    rolling = tuple(Contact(c.model, c.mu, point=c.point, normal=c.normal, rolling=True)
                    for c in s.contacts)
    with pytest.raises(ContactError, match="rolling"):
        HandObjectSystem(s.hand, s.obj, rolling, gravity=(0, -9.81, 0))
    with pytest.raises(ValidationError, match="q_nominal"):
        HandObjectSystem(s.hand, s.obj, s.contacts, (0, -9.81, 0), np.zeros(3))


def test_model_validation():
    with pytest.raises(ValidationError, match="shape"):
        three_finger_spatial("cylinder")
    with pytest.raises(ValidationError, match="joints_per_finger"):
        three_finger_spatial("sphere", 5)
    with pytest.raises(ValidationError, match="mu"):
        three_finger_spatial(mu=-1.0)
    assert math.isclose(SECTION_5_3_3["link_gyration"][0] ** 2, 1.0 / 12.0)


def test_grasp_state_is_the_per_tick_grasp():
    s = HandObjectSystem.three_finger_spatial()
    st = s.grasp_state()
    rng = np.random.default_rng(2)
    pose = s.obj.pose @ lie.exp_se3(np.concatenate([0.003 * rng.standard_normal(3),
                                                    0.03 * rng.standard_normal(3)]))
    q = s.inverse_kinematics(pose)
    st.update(q, pose, touch_tol=None)
    assert np.allclose(st.J_h, s.grasp(q, pose).J_h, atol=1e-14)
    assert np.allclose(s.grasp_state(q, pose).J_h, st.J_h)
