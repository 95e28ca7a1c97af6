"""Rolling fingertips in the hand (issue 11, item 5): the kinematics, per tick and in the plant.

* the closed-form local geometry of the named surfaces (and the new :class:`Box`)
  against the general formulas; Montana's equations on plain floats against
  :func:`gforce.contact.contact_rates`; the contact frame's rate against finite
  differences;
* the grasp's per-tick state at contact coordinates (:meth:`GraspState.set_coordinates`)
  against a grasp built afresh from the hand at the same contact points;
* ``G_dot`` and ``c_h`` of :class:`gforce.control.rolling.RollingDynamics` against
  finite differences along a motion that keeps the contacts (the rolling term of
  ``c_h`` is needed: without it the constraint's rate is off);
* the plant with rolling contacts (:mod:`gforce.sim.rolling`): rolling is workless
  (energy conserved), the contact points computed from both bodies' poses coincide
  and the normals stay opposite, and its dynamics satisfy the controller's model;
* the force loop's ``G^+ G_dot`` term keeps the error in the moving ``eta(G)``;
* the check before a run and bad input.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gforce import lie
from gforce.contact import ContactCoordinates, contact_rates
from gforce.control import CoordinatedController, Gains, HandObjectSystem, hold, thesis_circle
from gforce.control.rolling import (
    RollingDynamics,
    check_rolling_trajectory,
    lemma_5_1_rate,
    matrix_measure,
)
from gforce.errors import ContactError, SingularContactGeometry, SurfaceError, ValidationError
from gforce.grasp import (
    Contact,
    Finger,
    Grasp,
    grip_jacobian_block,
    grip_jacobian_rate,
    rolling_contact_frame,
)
from gforce.models import two_finger_planar
from gforce.rolling.rates import contact_frame_rate, cross3, montana_rates
from gforce.sim.errors import ChartsExhausted
from gforce.sim.rolling import RollingPlant, RollingStepper
from gforce.surfaces import Box, Cylinder, Ellipsoid, Plane, Sphere

RNG = np.random.default_rng(20261216)


def planar_hand() -> HandObjectSystem:
    """§5.3.3's hand with 0.2 m balls at the fingertips rolling on the block's sides."""
    return HandObjectSystem.two_finger_planar(tip_radius=0.2)


def spatial_hand(shape: str) -> HandObjectSystem:
    """Three fingers with 12 mm balls rolling on a 4 cm sphere or box."""
    return HandObjectSystem.three_finger_spatial(shape, tip_radius=0.012)


HANDS = {"planar": planar_hand, "sphere": lambda: spatial_hand("sphere"),
         "box": lambda: spatial_hand("box")}


def random_twist(system: HandObjectSystem, scale: float = 0.3) -> np.ndarray:
    V = scale * RNG.standard_normal(system.d)
    if not system.planar:
        V[:3] *= 0.05                      # a 4 cm object: cm/s, not dm/s
    return V


def inside(chart, spread: float = 0.8) -> np.ndarray:
    """A random point of ``chart``'s domain, within ``spread`` of its middle (bounded)."""
    lo, hi = np.maximum(chart.lower, -1.0), np.minimum(chart.upper, 1.0)
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    return mid + spread * half * RNG.uniform(-1, 1, 2)


def _expv(V: np.ndarray, planar: bool) -> np.ndarray:
    return lie.exp_se3(np.array([V[0], V[1], 0, 0, 0, V[2]]) if planar else V)


# ---------------------------------------------------------------------------
# Surfaces, Montana's equations, the contact frame's rate
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("surface", [Plane(), Sphere(0.7), Cylinder(0.3), Box(1.0, 0.5, 0.25),
                                     Ellipsoid(1.0, 2.0, 3.0)], ids=repr)
def test_local_geometry_is_the_general_geometry(surface):
    for chart in surface.charts:
        lo, hi = np.maximum(chart.lower, -2.0), np.minimum(chart.upper, 2.0)
        for _ in range(10):
            u = lo + (hi - lo) * (0.05 + 0.9 * RNG.random(2))
            a, b = surface.geometry(u, chart.name), surface.local_geometry(chart, u)
            for name in ("point", "frame", "M", "K", "T"):
                assert np.allclose(getattr(a, name), getattr(b, name), atol=1e-12), name


def test_box_faces():
    box = Box(1.0, 0.5, 0.25)
    assert [c.name for c in box.charts] == ["+x", "-x", "+y", "-y", "+z", "-z"]
    for c in box.charts:                      # right-handed, normal outward, flat
        g = box.geometry(np.zeros(2), c.name)
        assert np.allclose(np.cross(g.frame[:, 0], g.frame[:, 1]), g.frame[:, 2])
        assert g.point @ g.frame[:, 2] > 0 and np.allclose(g.K, 0) and np.allclose(g.M, np.eye(2))
    assert box.locate([0.3, -0.5, 0.1])[0] == "-y"
    with pytest.raises(SurfaceError):          # off the faces (the edges are excluded)
        box.locate([1.2, 0.0, 0.0])


def test_montana_rates_are_the_contact_equations():
    pairs = [(Sphere(0.3), Ellipsoid(1.0, 0.7, 0.5)), (Ellipsoid(0.3, 0.2, 0.4), Sphere(1.0)),
             (Sphere(0.1), Box(1.0, 1.0, 1.0)), (Sphere(0.2), Cylinder(0.5))]
    for sf, so in pairs:
        for cf in sf.charts:
            for co in so.charts:
                uf, uo = inside(cf), inside(co)
                psi, tw = RNG.uniform(-3, 3), RNG.standard_normal(6)
                ref = contact_rates(sf, so, ContactCoordinates(uf, uo, psi, cf.name, co.name), tw)
                du_f, du_o, dpsi = montana_rates(sf.local_geometry(cf, uf),
                                                 so.local_geometry(co, uo), psi, tw)
                assert np.allclose(du_f, ref.du_f, atol=1e-12, rtol=1e-10)
                assert np.allclose(du_o, ref.du_o, atol=1e-12, rtol=1e-10)
                assert math.isclose(dpsi, ref.dpsi, abs_tol=1e-12, rel_tol=1e-10)
    flat = Plane().local_geometry(Plane().charts[0], np.zeros(2))
    with pytest.raises(SingularContactGeometry, match="contact 3"):
        montana_rates(flat, flat, 0.0, np.ones(6), index=3)


@pytest.mark.parametrize("surface", [Ellipsoid(1.0, 0.7, 0.5), Sphere(0.4), Box(1, 1, 1),
                                     Cylinder(0.5)], ids=repr)
def test_contact_frame_rate_is_the_frames_derivative(surface):
    for chart in surface.charts:
        u = inside(chart)
        du, h = RNG.standard_normal(2), 1e-6
        R, _ = rolling_contact_frame(surface.local_geometry(chart, u), False)
        Rp, pp = rolling_contact_frame(surface.local_geometry(chart, u + h * du), False)
        Rm, pm = rolling_contact_frame(surface.local_geometry(chart, u - h * du), False)
        omega, pdot = contact_frame_rate(surface.local_geometry(chart, u), du)
        assert np.allclose((Rp - Rm) / (2 * h), R @ lie.hat(omega), atol=1e-7)
        assert np.allclose((pp - pm) / (2 * h), pdot, atol=1e-7)


@pytest.mark.parametrize("planar", [False, True])
def test_grip_jacobian_rate_is_the_blocks_derivative(planar):
    from gforce.cones import ContactModel

    model = ContactModel.PLANAR_POINT_WITH_FRICTION if planar else \
        ContactModel.POINT_WITH_FRICTION
    h = 1e-6
    for _ in range(5):
        w, v, p0 = RNG.standard_normal(3), RNG.standard_normal(3), RNG.standard_normal(3)
        R0 = lie.exp_so3(RNG.standard_normal(3))
        if planar:
            th, wz = RNG.uniform(-3, 3), float(w[2])

            def frame(t, th=th, wz=wz, p0=p0, v=v):
                a = th + wz * t
                return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]), \
                    (p0 + t * v)[:2]

            R, p = frame(0.0)
            dG = grip_jacobian_rate(R, p, wz, v[:2], model)
        else:
            def frame(t, R0=R0, w=w, p0=p0, v=v):
                return R0 @ lie.exp_so3(t * w), p0 + t * v

            R, p = frame(0.0)
            dG = grip_jacobian_rate(R, p, w, v, model)
        fd = (grip_jacobian_block(*frame(h), model)
              - grip_jacobian_block(*frame(-h), model)) / (2 * h)
        assert np.allclose(dG, fd, atol=1e-7)


def test_cross3_is_the_cross_product():
    a, b = RNG.standard_normal(3), RNG.standard_normal(3)
    assert np.allclose(cross3(a, b), np.cross(a, b))


# ---------------------------------------------------------------------------
# The grasp at contact coordinates
# ---------------------------------------------------------------------------


def rolled_state(name: str, t_end: float = 0.3):
    """A system, its plant and a plant state after the object turned for ``t_end`` s
    with zero torques and no gravity (the contacts rolled)."""
    system = HANDS[name]()
    plant = RollingPlant(system.hand, system.obj, system.contacts, system.q_nominal,
                         gravity=(0.0, 0.0, 0.0))
    s0 = system.initial_state()
    V = np.zeros(system.d)
    V[-1] = 0.6
    s = plant.state(s0.q, pose=s0.pose, twist=V, coords=s0.contact_coords)
    st = RollingStepper(plant, s, "rk4", 2e-3)
    for j in range(round(t_end / 2e-3)):
        st.advance(j * 2e-3)
    return system, plant, st.state()


@pytest.mark.parametrize("name", ["planar", "sphere", "box"])
def test_grasp_state_at_contact_coordinates_is_the_grasp_built_there(name):
    """After rolling, the state set from the coordinates equals a grasp built anew by
    ``Grasp.from_hand`` with the contacts at the points the two bodies touch."""
    system, plant, s = rolled_state(name)
    coords = s.coordinates()
    assert all(np.abs(c.u_o - c0.u_o).max() > 1e-3                   # they did roll
               for c, c0 in zip(coords, system.initial_state().contact_coords, strict=True))
    st = system.grasp().state()
    st.update(s.q, s.g, touch_tol=None)
    st.set_coordinates(coords)
    contacts = []
    for c in coords:
        p = system.obj.surface.point(c.u_o, c.chart_o)
        n = system.obj.surface.normal(c.u_o, c.chart_o)
        dim = 2 if system.planar else 3
        contacts.append(Contact("point", mu=0.8, point=p[:dim], normal=n[:dim], rolling=True))
    fresh = Grasp.from_hand(system.hand, system.obj.with_pose(s.g), contacts, s.q, touch_tol=1e-9)
    assert np.allclose(st.G, fresh.G, atol=1e-9)
    assert np.allclose(st.J_h, fresh.J_h, atol=1e-9)
    for c, f in zip(coords, fresh.contact_coordinates, strict=True):
        assert np.allclose(c.u_o, f.u_o, atol=1e-6) and c.chart_o == f.chart_o
    assert st.coordinates == tuple(coords)
    snap = st.grasp()
    assert snap.contact_coordinates == tuple(coords) and np.allclose(snap.G, st.G)


def test_set_coordinates_bad_input():
    system = planar_hand()
    st = system.grasp().state()
    c = system.initial_state().contact_coords
    with pytest.raises(ValidationError, match="one entry per contact"):
        st.set_coordinates(c[:1])
    off = ContactCoordinates(c[0].u_f, [1.5, 0.0], c[0].psi, c[0].chart_f, c[0].chart_o)
    with pytest.raises(SurfaceError, match=r"coords\[0\].*ran out"):
        st.set_coordinates((off, None))
    with pytest.raises(SurfaceError, match="unknown chart"):
        st.set_coordinates((ContactCoordinates(c[0].u_f, c[0].u_o, 0.0, "nope", "+x"), None))
    out = ContactCoordinates(c[0].u_f, [0.0, 0.3], c[0].psi, c[0].chart_f, c[0].chart_o)
    with pytest.raises(SurfaceError, match="plane of motion"):
        st.set_coordinates((out, None))
    fixed = HandObjectSystem.two_finger_planar()
    with pytest.raises(ContactError, match="fixed contact"):
        fixed.grasp().state().set_coordinates((c[0], None))


# ---------------------------------------------------------------------------
# G_dot and c_h against finite differences
# ---------------------------------------------------------------------------


def moving(system, s, V):
    """``(RollingDynamics, its grasp state, dq, the update)`` at ``s`` with the object
    moving at ``V`` and the joints following (``J_h dq = G^T V``)."""
    rd = RollingDynamics(system, compiled=False)
    st = rd.state
    st.update(s.q, s.pose, touch_tol=None)
    st.set_coordinates(s.contact_coords)
    dq = np.linalg.solve(st.J_h, st.G.T @ V)
    return rd, st, dq, rd.update(s.q, dq, s.pose, V, s.contact_coords)


@pytest.mark.parametrize("name", ["planar", "sphere", "box"])
def test_G_dot_and_c_h_against_finite_differences(name):
    """Along ``q(t) = q + t q' + t^2 q''/2``, ``g(t) = g exp(t V + t^2 V'/2)`` and the
    coordinates moving at their Montana rates, with ``q' = J_h^-1 G^T V`` and
    ``q'' = J_h^-1 (G^T V' - c_h)``, the constraint ``J_h q' - G^T V`` stays zero to
    second order, and ``(G(h) - G(-h)) / 2h = G_dot``.  Dropping the rolling term of
    ``c_h`` (the fixed-contact formula) leaves a first-order error."""
    system = HANDS[name]()
    s, planar = system.initial_state(), system.planar
    V, Vd = random_twist(system), random_twist(system, 1.0)
    rd, st, dq, r = moving(system, s, V)
    Gd, c_h = r.G_dot.copy(), r.c_h.copy()
    fixed_c_h = rd.dynamics.update(s.q, dq, s.pose, V).c_h.copy()
    rates = [x.as_vector() for x in r.rates]

    def constraint(t, qdd):
        q, qd = s.q + t * dq + t * t / 2 * qdd, dq + t * qdd
        g = s.pose @ _expv(t * V + t * t / 2 * Vd, planar)
        cs = [ContactCoordinates.from_vector(c.as_vector() + t * rr, c.chart_f, c.chart_o)
              for c, rr in zip(s.contact_coords, rates, strict=True)]
        st.update(q, g, touch_tol=None)
        st.set_coordinates(cs)
        return st.J_h @ qd - st.G.T @ (V + t * Vd), st.G.copy()

    J, G = r.J_h.copy(), r.G.copy()
    qdd = np.linalg.solve(J, G.T @ Vd - c_h)
    qdd_fixed = np.linalg.solve(J, G.T @ Vd - fixed_c_h)
    assert np.abs(Gd).max() > 1e-3                       # the contacts do move
    errs = []
    for h in (1e-3, 1e-4):
        (rp, Gp), (rm, Gm) = constraint(h, qdd), constraint(-h, qdd)
        errs.append(np.abs((rp - rm) / (2 * h)).max())
        assert np.allclose((Gp - Gm) / (2 * h), Gd, atol=1e-7)
    assert errs[1] < 1e-6 and errs[0] / errs[1] > 50          # second order: the rate is 0
    rp, _ = constraint(1e-4, qdd_fixed)
    rm, _ = constraint(-1e-4, qdd_fixed)
    assert np.abs((rp - rm) / 2e-4).max() > 1e-3 * np.abs(c_h).max() + 1e-4


def test_at_rest_G_dot_vanishes_and_G_pinv_is_the_pseudo_inverse():
    system = spatial_hand("sphere")
    s = system.initial_state()
    r = RollingDynamics(system).update(s.q, s.dq, s.pose, s.twist, s.contact_coords)
    assert np.allclose(r.G_dot, 0.0) and np.allclose(r.G_pinv, np.linalg.pinv(r.G))
    assert np.allclose(r.P_eta @ r.G.T, 0.0, atol=1e-12)
    assert r.rates[0].v_z == pytest.approx(0.0, abs=1e-12)


def test_the_G_plus_G_dot_term_keeps_e_f_in_the_moving_null_space():
    """Eq. 5.51 keeps ``G e_f = 0`` as ``G`` moves: one step ``e(h) = (I - h (delta I +
    G^+ G_dot)) e(0)`` leaves ``|G(h) e(h)| = O(h^2)``; without the ``G^+ G_dot`` term
    it is ``O(h)``."""
    system = spatial_hand("box")
    s = system.initial_state()
    V = random_twist(system, 1.0)
    rd, st, dq, r = moving(system, s, V)
    A, P = r.Gp_Gdot.copy(), r.P_eta.copy()
    e0 = P @ RNG.standard_normal(r.G.shape[1])
    rates = [x.as_vector() for x in r.rates]
    out = {}
    for h in (1e-3, 1e-4):
        cs = [ContactCoordinates.from_vector(c.as_vector() + h * rr, c.chart_f, c.chart_o)
              for c, rr in zip(s.contact_coords, rates, strict=True)]
        st.update(s.q + h * dq, s.pose @ _expv(h * V, False), touch_tol=None)
        st.set_coordinates(cs)
        with_term = (1 - 10.0 * h) * e0 - h * A @ e0
        without = (1 - 10.0 * h) * e0
        out[h] = (np.linalg.norm(st.G @ with_term), np.linalg.norm(st.G @ without))
    assert out[1e-3][1] / out[1e-4][1] == pytest.approx(10.0, rel=0.05)      # O(h)
    assert out[1e-3][0] / out[1e-4][0] == pytest.approx(100.0, rel=0.1)     # O(h^2)
    assert out[1e-4][0] < 1e-3 * out[1e-4][1]


def test_lemma_5_1_rate_and_matrix_measure():
    A = RNG.standard_normal((6, 6))
    assert matrix_measure(A) == pytest.approx(np.linalg.eigvalsh(A + A.T).max() / 2)
    rate = lemma_5_1_rate(A, 10.0)
    assert rate >= 10.0 - np.linalg.norm(A, 2) - 1e-12
    assert rate == pytest.approx(10.0 - np.linalg.eigvalsh(-(A + A.T) / 2).max())


# ---------------------------------------------------------------------------
# The plant
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["planar", "sphere", "box"])
def test_rolling_is_workless_and_keeps_the_bodies_touching(name):
    """Zero torques, no gravity, the object spinning: the energy is conserved (no-slip
    rolling does no work), the two bodies' contact points coincide and the normals stay
    opposite while the coordinates travel."""
    system, plant, s = rolled_state(name, 0.4)
    s0 = plant.state(system.q_nominal, pose=system.obj.pose,
                     twist=np.eye(system.d)[-1] * 0.6, coords=system.initial_state().contact_coords)
    assert plant.energy(s) == pytest.approx(plant.energy(s0), rel=1e-9, abs=1e-12)
    gap, slip = plant.constraint_residual(s)
    assert gap < 1e-9 and slip < 1e-7
    assert plant.normal_errors(s).max() < 1e-9
    assert np.abs(s.eta - s0.eta).max() > 1e-3


@pytest.mark.parametrize("name", ["planar", "sphere", "box"])
def test_the_plant_satisfies_the_controllers_model(name):
    """At a rolled state with random torques: the plant's accelerations and forces satisfy
    ``J_h q'' + c_h = G^T V'``, ``M q'' + N = tau - J_h^T x`` and ``M_o V' + b_o = G x``
    with the controller's terms; and its coordinate rates are Montana's."""
    system, _, s = rolled_state(name)
    plant = RollingPlant.from_system(system, drift_omega=0.0)
    s = plant.state(s.q, None, s.g, s.V, s.coordinates())     # dq exactly on the constraint
    tau = RNG.standard_normal(system.m) * (1.0 if system.planar else 0.05)
    acc, deta, _ = plant.rates(s, tau)
    r = RollingDynamics(system, compiled=False).update(s.q, s.dq, s.g, s.V, s.coordinates())
    scale = 1.0 + np.abs(acc.ddq).max()
    assert np.abs(r.J_h @ acc.ddq + r.c_h - r.G.T @ acc.dV).max() < 1e-10 * scale
    assert np.abs(r.M @ acc.ddq + r.N - tau + r.J_h.T @ acc.x).max() < 1e-10 * scale
    assert np.abs(r.M_o @ acc.dV + r.b_o - r.G @ acc.x).max() < 1e-10 * scale
    assert np.allclose(plant.grip_jacobian(s), r.G, atol=1e-12)
    for i, rate in enumerate(r.rates):
        assert np.allclose(deta[i], rate.as_vector(), atol=1e-10)


def test_plant_bad_input():
    system = planar_hand()
    with pytest.raises(ValidationError, match="compiled"):
        RollingPlant.from_system(system, compiled=True)
    plant = RollingPlant.from_system(system)
    with pytest.raises(ValidationError, match="ContactCoordinates"):
        plant.state(system.q_nominal, coords=(None, None))


def test_charts_exhausted_when_a_ball_rolls_off_the_face():
    """A short block (5 cm high) pushed up: the balls roll down its sides and off."""
    system = short_block_hand()
    plant = RollingPlant.from_system(system, gravity=(0.0, 0.0, 0.0))
    s0 = system.initial_state()
    s = plant.state(s0.q, pose=s0.pose, twist=[0.0, 1.0, 0.0], coords=s0.contact_coords)
    st = RollingStepper(plant, s, "rk4", 5e-3)
    with pytest.raises(ChartsExhausted) as info:
        for j in range(200):
            st.advance(j * 5e-3)
    assert info.value.contact in (0, 1) and 0.05 < info.value.t < 1.0
    assert abs(info.value.coordinates[2]) >= 0.025 - 1e-3
    assert "ran off its charts" in str(info.value) and "t = " in str(info.value)


def short_block_hand() -> HandObjectSystem:
    m = two_finger_planar(0.8, height=0.05, masses=[1.0, 1.0], inertias=[1 / 12, 1 / 12],
                          tip_radius=0.2)
    q, _ = m.configuration(math.pi / 4)
    return HandObjectSystem(m.hand, m.obj, m.contacts, (0.0, -9.81, 0.0), q)


# ---------------------------------------------------------------------------
# Before a run; the law's bad input
# ---------------------------------------------------------------------------


def test_check_rolling_trajectory_follows_the_contacts_and_reports_lemma_5_1():
    system = planar_hand()
    y0 = system.obj.pose[1, 3]
    traj = thesis_circle(0.05, y0 - 0.05, 0.3)
    rep = check_rolling_trajectory(system, traj, 2.0, samples=41, delta=8.0)
    assert rep.ok and rep.q.shape == (41, 4) and rep.coords.shape == (41, 2, 5)
    assert rep.gap < 1e-6                                   # the integration keeps contact
    assert np.abs(rep.coords[-1, :, 3] - rep.coords[0, :, 3]).max() > 1e-4 or \
        np.abs(rep.coords[-1, :, 2] - rep.coords[0, :, 2]).max() > 1e-2     # they rolled
    assert 0.0 < rep.max_Gp_Gdot < 8.0 and rep.min_jacobian_measure > 0.1
    assert np.all(rep.lemma_rate >= 8.0 - rep.Gp_Gdot_norm - 1e-9)
    with pytest.raises(Exception) as info:
        check_rolling_trajectory(system, traj, 2.0, samples=41, delta=1e-3)
    assert getattr(info.value, "condition", None) == "delta"


def test_check_rolling_trajectory_reports_a_contact_rolling_off_the_face():
    from gforce.control import GraspConditionError, MinimumJerkPath, PlanarTrajectory

    system = short_block_hand()
    g = system.obj.pose
    traj = PlanarTrajectory(MinimumJerkPath([0.0, g[1, 3], 0.0], [0.0, g[1, 3] + 0.3, 0.0], 1.0))
    with pytest.raises(GraspConditionError) as info:
        check_rolling_trajectory(system, traj, 1.0, samples=41)
    assert info.value.condition == "chart" and info.value.index in (0, 1)
    assert 0.0 < info.value.t < 1.0


def test_rolling_contact_bad_input():
    m = two_finger_planar(0.8, masses=[1.0, 1.0], tip_radius=0.2)
    q, _ = m.configuration(math.pi / 4)
    bare = tuple(Finger(f.chain) for f in m.hand.fingers)
    from gforce.grasp import Hand

    with pytest.raises(ContactError, match="rolling contact needs a fingertip surface"):
        HandObjectSystem(Hand(bare), m.obj, m.contacts, (0.0, -9.81, 0.0), q)
    with pytest.raises(ContactError, match="surfaces on both"):
        Grasp.from_hand(Hand(bare), m.obj, m.contacts, q, touch_tol=None)
    # a flat fingertip on a flat face: the relative curvature form is singular
    flat = tuple(Finger(f.chain, tip=Plane()) for f in m.hand.fingers)
    contacts = tuple(Contact("point", mu=0.8, point=c.point, normal=c.normal, rolling=True,
                             tip_point=[0.0, 0.0, 0.0]) for c in m.contacts)
    with pytest.raises((SingularContactGeometry, ContactError)):
        Grasp.from_hand(Hand(flat), m.obj, contacts, q, touch_tol=None)


def test_thm5_3_bad_input():
    system = planar_hand()
    traj = hold(system.obj.pose, planar=True)
    g3 = Gains.from_damping(4.0, 1.0, d=3)
    with pytest.raises(ValidationError, match="thm5.3"):
        CoordinatedController(system, traj, g3)                       # rolling needs 5.3
    with pytest.raises(ValidationError, match="KI"):
        CoordinatedController(system, traj, Gains.from_damping(4.0, 1.0, d=3, ki=5.0),
                              law="thm5.3")
    for bad in (0.0, -1.0, math.inf):
        with pytest.raises(ValidationError, match="delta"):
            CoordinatedController(system, traj, g3, law="thm5.3", delta=bad)
    with pytest.raises(ValidationError, match="delta"):
        CoordinatedController(HandObjectSystem.two_finger_planar(), traj, g3, delta=5.0)
    ctl = CoordinatedController(system, traj, g3, law="thm5.3")
    s = system.initial_state()
    s.contact_coords = None
    with pytest.raises(ValidationError, match="contact_coords"):
        ctl(0.0, s)
    box4 = HandObjectSystem.three_finger_spatial("box", 4, tip_radius=0.012)
    with pytest.raises(Exception, match="J_h square"):
        CoordinatedController(box4, hold(box4.obj.pose), Gains.from_damping(4.0, 1.0, d=6),
                              law="thm5.3")


def test_thm5_3_on_fixed_contacts_is_thm5_1_without_a_force_loop():
    """With every contact fixed ``G_dot = 0`` and eq. 5.45 is eq. 5.26 term by term."""
    system = HandObjectSystem.three_finger_spatial("sphere")
    traj = hold(system.obj.pose)
    g6 = Gains.from_damping(10.0, 1.0, d=6)
    s = system.initial_state(twist0=[0.001, 0.0, -0.002, 0.1, 0.05, -0.2])
    a = CoordinatedController(system, traj, g6, squeeze=2.0)(0.1, s)
    b = CoordinatedController(system, traj, g6, law="thm5.3", squeeze=2.0)(0.1, s)
    assert np.allclose(a, b, rtol=1e-10, atol=1e-12)


def test_thm5_3_at_rest_holds_the_object_with_the_squeeze():
    system = planar_hand()
    s = system.initial_state()
    for alloc in ("analytic", "socp"):
        ctl = CoordinatedController(system, hold(s.pose, planar=True),
                                    Gains.from_damping(4.0, 1.0, d=3), law="thm5.3",
                                    squeeze=10.0, allocation=alloc)
        tau = ctl(0.0, s)
        x = ctl.last.x
        r = ctl.rolling_terms
        assert np.allclose(r.G @ x, r.M_o @ np.zeros(3) + r.b_o, atol=1e-6)
        assert np.allclose(r.J_h.T @ x + r.N, tau, atol=1e-9)
        assert x[1] == pytest.approx(10.0, abs=1e-3) and x[3] == pytest.approx(10.0, abs=1e-3)
        assert np.allclose(ctl.desired_internal_force(0.0), r.P_eta @ [0, 10.0, 0, 10.0])
