"""The simulator's plant: constrained hand + object dynamics (gforce.sim.plant),
cross-checked against the grasp model (G, J_h) it was written apart from, and
the RKMK integrator on SE(3).  Every physical test runs on both evaluation
paths of the plant: the chains' NumPy methods and the compiled kernel."""

from __future__ import annotations

import numpy as np
import pytest

from gforce import lie
from gforce.chain import Chain, spatial_inertia
from gforce.errors import ValidationError
from gforce.grasp import Contact, Finger, Grasp, Hand, Object
from gforce.models import two_finger_planar
from gforce.sim import Plant, PlantState, SingularConstraints, Stepper, static_hold
from gforce.sim.integrator import dexpinv_left
from gforce.surfaces import Sphere

G_PLANAR = (0.0, -9.81, 0.0)
G_SPATIAL = (0.0, 0.0, -9.81)


def spatial_hand(q0=None):
    """Three 3R fingers (yaw, then two flexion joints) around a sphere, 120 deg apart."""
    fingers = []
    up = np.array([0.0, 0.0, 1.0])
    for i in range(3):
        Rz = lie.rot_z(2 * np.pi * i / 3)
        b, t = Rz @ np.array([0.12, 0, 0]), Rz @ np.array([0, 1.0, 0])
        pts = [b, b + 0.02 * up, b + 0.10 * up]
        lens = [0.02, 0.08, 0.06]
        home = lie.transform(Rz, pts[-1] + lens[-1] * up)
        L = [lie.transform(Rz, pts[j] + 0.5 * lens[j] * up) for j in range(3)]
        G = [spatial_inertia(m, np.diag([m * ln**2 / 12 + 1e-5] * 2 + [1e-5]))
             for m, ln in zip((0.02, 0.05, 0.05), lens, strict=True)]
        fingers.append(Finger(Chain.revolute(np.array([up, t, t]), np.array(pts), home,
                                             link_frames=np.array(L), link_inertias=np.array(G))))
    hand = Hand(fingers)
    q0 = np.tile([0.0, -0.5, -1.2], 3) if q0 is None else q0
    tips = [f.pose(q)[:3, 3] for f, q in zip(hand.fingers, hand.split(q0), strict=True)]
    c = np.mean(tips, axis=0)
    rho = float(np.linalg.norm(tips[0] - c))
    obj = Object(Sphere(rho), mass=0.1, inertia=np.diag([0.4 * 0.1 * rho**2] * 2 + [0.3e-4]),
                 pose=lie.transform(None, c))
    contacts = [Contact("point", mu=0.8, point=tp - c) for tp in tips]
    return hand, obj, contacts, q0


@pytest.fixture(scope="module")
def planar():
    model = two_finger_planar(mu=0.5, masses=[1.0, 1.0])
    q0, pose0 = model.configuration(np.pi / 4)
    return model, q0, pose0


@pytest.fixture(scope="module")
def spatial():
    return spatial_hand()


@pytest.fixture(params=[False, True], ids=["numpy", "compiled"])
def compiled(request):
    return request.param


def run(plant, s, tau, h, steps, method="rk4", each=None):
    """Integrate the plant from ``s`` under constant torques with the simulator's
    stepper; ``each(state)`` is called after every step.  Returns the final state."""
    st = Stepper(plant, s, method, h)
    st.set_torques(tau)
    for i in range(steps):
        st.advance(i * h)
        if each is not None:
            each(st.state())
    return st.state()


def test_static_equilibrium_matches_the_grasp_model_planar(planar, compiled):
    model, q0, pose0 = planar
    plant = Plant(model.hand, model.obj, model.contacts, q0, pose0, gravity=G_PLANAR,
                  compiled=compiled)
    assert plant.compiled == compiled
    grasp = model.grasp(q0, pose0)
    tau, x = static_hold(grasp, model.hand, q0, G_PLANAR, 5.0)
    acc = plant.accelerations(plant.state(q0, pose=pose0), tau)
    assert np.abs(acc.ddq).max() < 1e-10 and np.abs(acc.dV).max() < 1e-10
    np.testing.assert_allclose(acc.x, x, atol=1e-10)            # multipliers = contact forces
    np.testing.assert_allclose(grasp.G @ acc.x, acc.contact_wrench, atol=1e-12)   # eq. 5.18


def test_static_equilibrium_matches_the_grasp_model_spatial(spatial, compiled):
    hand, obj, contacts, q0 = spatial
    plant = Plant(hand, obj, contacts, q0, gravity=G_SPATIAL, compiled=compiled)
    grasp = Grasp.from_hand(hand, obj, contacts, q0)
    tau, x = static_hold(grasp, hand, q0, G_SPATIAL, 1.0)
    acc = plant.accelerations(plant.state(q0), tau)
    assert np.abs(acc.ddq).max() < 1e-9 and np.abs(acc.dV).max() < 1e-9
    np.testing.assert_allclose(acc.x, x, atol=1e-10)
    np.testing.assert_allclose(grasp.G @ acc.x, acc.contact_wrench, atol=1e-12)


def test_joint_rates_satisfy_the_fundamental_constraint(planar, spatial):
    """eq. 5.14 from the plant's own point kinematics equals J_h dq = G^T V."""
    model, q0, pose0 = planar
    plant = Plant(model.hand, model.obj, model.contacts, q0, pose0, gravity=G_PLANAR)
    grasp = model.grasp(q0, pose0)
    V = np.array([0.1, -0.2, 0.3])
    dq = plant.joint_rates(q0, plant.obj.pose, V)
    np.testing.assert_allclose(grasp.J_h @ dq, grasp.G.T @ V, atol=1e-12)
    hand, obj, contacts, q0 = spatial
    plant = Plant(hand, obj, contacts, q0)
    grasp = Grasp.from_hand(hand, obj, contacts, q0)
    V = np.array([0.01, -0.02, 0.005, 0.1, -0.2, 0.3])
    dq = plant.joint_rates(q0, obj.pose, V)
    np.testing.assert_allclose(grasp.J_h @ dq, grasp.G.T @ V, atol=1e-12)


def test_accelerations_keep_the_contacts_to_second_order(spatial, compiled):
    """A short step along the computed accelerations keeps the contact points
    together to O(h^3): the acceleration-level constraint (eq. 5.15) is right."""
    hand, obj, contacts, q0 = spatial
    plant = Plant(hand, obj, contacts, q0, drift_omega=0.0, compiled=compiled)
    V = np.array([0.02, -0.01, 0.01, 0.3, -0.2, 0.4])
    s = plant.state(q0, twist=V)
    acc = plant.accelerations(s, np.array([0.01, -0.02, 0.03, 0.0, 0.02, -0.01, 0.01, 0, 0]))
    errs = []
    for h in (1e-3, 5e-4):
        q = s.q + h * s.dq + 0.5 * h * h * acc.ddq
        dq = s.dq + h * acc.ddq
        th = h * V + 0.5 * h * h * acc.dV
        g = s.g @ lie.exp_se3(th)
        errs.append(plant.constraint_residual(PlantState(q, dq, g, V + h * acc.dV))[0])
    assert errs[0] < 1e-8
    assert errs[0] / errs[1] > 6.0     # ~ 8 for an O(h^3) error


def test_free_motion_conserves_energy_and_contacts(spatial, compiled):
    hand, obj, contacts, q0 = spatial
    plant = Plant(hand, obj, contacts, q0, gravity=(0.0, 0.0, 0.0), compiled=compiled)
    s = plant.state(q0, twist=[0.005, -0.01, 0.0025, 0.05, -0.1, 0.15])
    E0 = plant.energy(s)
    st = run(plant, s, np.zeros(plant.m), 1e-3, 300)
    assert abs(plant.energy(st) - E0) <= 1e-9 * E0
    assert max(plant.constraint_residual(st)) < 1e-10
    assert lie.is_transform(st.g, tol=1e-12)


def test_energy_balance_under_torques(planar, compiled):
    """dE/dt = tau . dq: integrate the power alongside and compare."""
    model, q0, pose0 = planar
    plant = Plant(model.hand, model.obj, model.contacts, q0, pose0, gravity=G_PLANAR,
                  compiled=compiled)
    grasp = model.grasp(q0, pose0)
    tau = static_hold(grasp, model.hand, q0, G_PLANAR, 5.0)[0] + np.array([0.3, -0.2, 0.1, 0.25])
    s = plant.state(q0, pose=pose0)
    E0 = plant.energy(s)
    h = 1e-3
    P = [plant.power(s, tau)]
    E1 = plant.energy(run(plant, s, tau, h, 200, each=lambda st: P.append(plant.power(st, tau))))
    work = 0.5 * h * (np.sum(P[1:]) + np.sum(P[:-1]))         # trapezoid, O(h^2)
    assert abs(E1 - E0) > 1e-3                  # the torques did work
    assert abs((E1 - E0) - work) < 1e-5 * (1.0 + abs(work))


def test_rk4_converges_at_fourth_order(planar, compiled):
    model, q0, pose0 = planar
    plant = Plant(model.hand, model.obj, model.contacts, q0, pose0, gravity=G_PLANAR,
                  compiled=compiled)
    grasp = model.grasp(q0, pose0)
    tau = static_hold(grasp, model.hand, q0, G_PLANAR, 5.0)[0] + np.array([0.5, -0.3, 0.2, 0.4])
    s = plant.state(q0, pose=pose0, twist=[0.05, 0.1, -0.2])

    def final(h, method):
        y = run(plant, s, tau, h, round(0.2 / h), method)
        return np.concatenate([y.q, y.g[:2, 3], y.V])

    ref = final(1e-3 / 8, "rk4")
    e1 = np.abs(final(4e-3, "rk4") - ref).max()
    e2 = np.abs(final(2e-3, "rk4") - ref).max()
    assert 10.0 < e1 / e2 < 22.0               # 16 for order 4
    m1 = np.abs(final(4e-3, "midpoint") - ref).max()
    m2 = np.abs(final(2e-3, "midpoint") - ref).max()
    assert 3.0 < m1 / m2 < 5.0                 # 4 for order 2


def test_dexpinv_inverts_the_exponential_differential():
    """d/ds exp(theta + s dtheta) at s = 0, as a body velocity, maps back to dtheta."""
    rng = np.random.default_rng(3)
    theta = 0.05 * rng.standard_normal(6)
    dtheta = rng.standard_normal(6)
    eps = 1e-6
    g0 = lie.exp_se3(theta)
    gd = (lie.exp_se3(theta + eps * dtheta) - lie.exp_se3(theta - eps * dtheta)) / (2 * eps)
    V = lie.twist_vee(lie.inverse(g0) @ gd)
    np.testing.assert_allclose(dexpinv_left(theta, V), dtheta, atol=1e-5)


def test_bad_input_is_named(planar, spatial):
    model, q0, pose0 = planar
    with pytest.raises(ValidationError, match="gravity"):
        Plant(model.hand, model.obj, model.contacts, q0, pose0, gravity=(0, 0, -9.81))
    with pytest.raises(ValidationError, match="drift_omega"):
        Plant(model.hand, model.obj, model.contacts, q0, pose0, gravity=G_PLANAR,
              drift_omega=-1.0)
    bare = two_finger_planar(mu=0.5)
    with pytest.raises(ValidationError, match=r"hand\[0\].*inertias"):
        Plant(bare.hand, bare.obj, bare.contacts, q0, pose0, gravity=G_PLANAR)
    hand, obj, contacts, q = spatial
    soft = [Contact("soft", mu=0.5, gamma=0.01, point=c.point) for c in contacts]
    with pytest.raises(ValidationError, match=r"contacts\[0\].*soft"):
        Plant(hand, obj, soft, q)


def test_dependent_constraints_are_reported(compiled):
    """Two straight fingers pushing at each other along the line of the contacts:
    a squeeze along that line is felt neither by the joints nor by the object, so
    the constraint forces are not determined."""
    f1 = Finger(Chain.planar([1.0, 1.0], masses=[1.0, 1.0],
                             base=lie.transform(lie.rot_z(np.pi), [3.0, 0.0, 0.0])))
    f2 = Finger(Chain.planar([1.0, 1.0], masses=[1.0, 1.0],
                             base=lie.transform(None, [-3.0, 0.0, 0.0])))
    obj = Object(None, mass=1.0, inertia=0.5, planar=True)
    contacts = [Contact("point", mu=0.5, point=[1.0, 0.0], normal=[1.0, 0.0]),
                Contact("point", mu=0.5, point=[-1.0, 0.0], normal=[-1.0, 0.0])]
    plant = Plant(Hand([f1, f2]), obj, contacts, np.zeros(4), gravity=G_PLANAR,
                  compiled=compiled)
    with pytest.raises(SingularConstraints, match="dependent"):
        plant.accelerations(plant.state(np.zeros(4)), np.zeros(4))
    # a fingertip singularity alone is not one: the object still moves the contacts
    model = two_finger_planar(mu=0.5, masses=[1.0, 1.0])
    q = model.inverse_kinematics([0.0, 2.0, 0.0])          # both fingers straight up
    plant = Plant(model.hand, model.obj, model.contacts, q, [0.0, 2.0, 0.0], gravity=G_PLANAR,
                  compiled=compiled)
    acc = plant.accelerations(plant.state(q, np.zeros(4), [0.0, 2.0, 0.0]), np.zeros(4))
    assert np.all(np.isfinite(acc.x))
