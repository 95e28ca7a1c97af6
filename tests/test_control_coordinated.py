"""CoordinatedController (Theorems 5.1, 5.2) against the independent test plant.

The plant (tests/test_control_plant.py) gives the accelerations and contact
forces the commanded torques produce.  For an exact model the laws must

* realise exactly the contact forces they asked for (``tick.x``), analytic or
  allocated, and
* make the position error obey ``e'' + K_v e' + K_p e = 0`` (checked by finite
  differences of the error along the resulting motion; SO(3): the position part
  and the angular-velocity error, see gforce.control.orientation).
"""

import math

import numpy as np
import pytest
from test_control_plant import consistent_state, curve_pose, respond

from gforce import lie
from gforce.control import (
    AllocationFailed,
    AllocationInfeasible,
    Controller,
    CoordinatedController,
    Gains,
    GraspConditionError,
    HandObjectState,
    HandObjectSystem,
    OrientationSingularity,
    SingularHandJacobian,
    hold,
    spatial_circle,
    thesis_circle,
)
from gforce.errors import InfeasibleWrench, ShapeError, SolverError, ValidationError

SYSTEMS = {
    "planar": (HandObjectSystem.two_finger_planar, "thm5.1"),
    "sphere3": (HandObjectSystem.three_finger_spatial, "thm5.1"),
    "box3": (lambda: HandObjectSystem.three_finger_spatial("box", 3), "thm5.1"),
    "sphere4": (lambda: HandObjectSystem.three_finger_spatial("sphere", 4), "thm5.2"),
    "box4": (lambda: HandObjectSystem.three_finger_spatial("box", 4), "thm5.2"),
}
_cache: dict = {}


def system_of(name):
    if name not in _cache:
        _cache[name] = SYSTEMS[name][0]()
    return _cache[name]


def trajectory_for(system):
    if system.planar:
        return thesis_circle(0.2, 1.2, 0.2)
    return spatial_circle(system.obj.pose[:3, 3], 0.01, tilt=(0.1, 0.15, 0.2), omega=2.0)


def error_dynamics_residual(ctl, system, s, dV, t):
    """``e'' + Kv e' + Kp e`` (or, for SO(3), its angular-velocity form) by finite differences."""
    h = 1e-3
    traj = ctl.trajectory
    es = []
    for sg in (-1.0, 0.0, 1.0):
        g = curve_pose(system, s.pose, s.twist, dV, sg * h)
        ref = traj.at(t + sg * h)
        es.append(ctl.param.errors(g, s.twist + sg * h * dV, ref.pose, ref.twist))
    tick = ctl.last
    K = ctl.gains.Kv @ tick.e_v + ctl.gains.Kp @ tick.e_p
    edd = (es[0][0] - 2 * es[1][0] + es[2][0]) / h ** 2 + K
    evd = (es[2][1] - es[0][1]) / (2 * h) + K
    return edd, evd, np.abs(K).max()


@pytest.mark.parametrize("name", sorted(SYSTEMS))
@pytest.mark.parametrize("allocation", ["analytic", "socp"])
@pytest.mark.parametrize("orientation", ["rpy", "so3"])
def test_law_linearises_and_realises_its_forces(name, allocation, orientation):
    system = system_of(name)
    law = SYSTEMS[name][1]
    s = consistent_state(system, np.random.default_rng(len(name)))
    gains = Gains.from_damping(5.0, 0.8, d=system.d)
    ctl = CoordinatedController(system, trajectory_for(system), gains, law=law,
                                allocation=allocation, orientation=orientation,
                                squeeze=10.0 if system.planar else 2.0)
    assert isinstance(ctl, Controller)
    t = 0.3
    tau = ctl(t, s)
    _, dV, x = respond(system, s.q, s.dq, s.pose, s.twist, tau)
    tick = ctl.last
    assert np.allclose(x, tick.x, rtol=1e-6, atol=1e-7 * (1 + np.abs(x).max()))
    edd, evd, scale = error_dynamics_residual(ctl, system, s, dV, t)
    tol = 1e-4 * (1.0 + scale)
    assert np.abs(evd).max() <= tol
    assert np.abs(edd if ctl.param.name != "so3" else edd[:3]).max() <= tol
    assert tick.tau is tau and tick.t == t and tick.wall_time > 0
    assert (tick.solution is None) == (allocation == "analytic")


def _law_at(name, law, seed, t, **options):
    """A controller's torque at a random state and the terms to assemble it by hand."""
    system = system_of(name)
    s = consistent_state(system, np.random.default_rng(seed))
    gains = Gains.from_damping(4.0, 1.0, d=6)
    traj = trajectory_for(system)
    ctl = CoordinatedController(system, traj, gains, law=law, squeeze=1.5, **options)
    tau = ctl(t, s)
    T = ctl.dynamics.update(s.q, s.dq, s.pose, s.twist)
    ref = traj.at(t)
    dV_ref, _, _ = ctl.param.reference(s.pose, s.twist, ref.pose, ref.twist, ref.accel,
                                       gains.Kp, gains.Kv)
    Gp = T.G.T @ np.linalg.inv(T.G @ T.G.T)
    return tau, T, Gp, dV_ref, ctl.desired_internal_force(t)


def test_thm51_torque_is_eq_5_26_term_by_term():
    """tau of the analytic law equals eq. 5.26 assembled from its printed terms."""
    tau, T, Gp, dV_ref, xod = _law_at("sphere3", "thm5.1", 2, 0.2)
    J, G, M = T.J_h, T.G, T.M
    Jinv = np.linalg.inv(J)
    Mh = M @ Jinv @ G.T + J.T @ Gp @ T.M_o                       # eq. 5.27
    # eq. 5.26 (with gravity in the object's terms): tau_1 + tau_2 + tau_3, where
    # M_h (U_hat x''_ref + U_hat' x') = M_h dV_ref
    tau_thesis = T.N + J.T @ Gp @ T.b_o - M @ Jinv @ T.c_h + J.T @ xod + Mh @ dV_ref
    assert np.allclose(tau, tau_thesis, rtol=1e-9, atol=1e-12)


def test_thm52_torque_is_eq_5_39():
    """tau of the redundant law equals eq. 5.39 (M_hat_h of eq. 5.40 in both places)."""
    tau, T, Gp, dV_ref, xod = _law_at("box4", "thm5.2", 4, 0.1, null_space="thesis")
    J, G, M = T.J_h, T.G, T.M
    Jp = J.T @ np.linalg.inv(J @ J.T)
    A = J @ np.linalg.solve(M, J.T)
    Mhat = np.linalg.inv(A) @ G.T + Gp @ T.M_o                   # eq. 5.40
    tau_thesis = (T.N + J.T @ Gp @ T.b_o - M @ Jp @ T.c_h + M @ Jp @ A @ xod
                  + M @ Jp @ A @ Mhat @ dV_ref)
    assert np.allclose(tau, tau_thesis, rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("other", ["thesis", (50.0, 10.0)])
def test_internal_motion_moves_fingers_not_the_object(other):
    system = system_of("sphere4")
    s = consistent_state(system, np.random.default_rng(6))
    gains = Gains.from_damping(4.0, 1.0, d=6)
    traj = trajectory_for(system)
    a = CoordinatedController(system, traj, gains, law="thm5.2", squeeze=1.0)
    b = CoordinatedController(system, traj, gains, law="thm5.2", squeeze=1.0,
                              null_space=other, q_rest=None if other == "thesis"
                              else system.q_nominal + 0.1)
    ta, tb = a(0.0, s), b(0.0, s)
    assert not np.allclose(ta, tb)
    ddqa, dVa, xa = respond(system, s.q, s.dq, s.pose, s.twist, ta)
    ddqb, dVb, xb = respond(system, s.q, s.dq, s.pose, s.twist, tb)
    assert np.allclose(dVa, dVb, atol=1e-8) and np.allclose(xa, xb, atol=1e-7)
    J = system.grasp(s.q, s.pose).J_h
    assert np.allclose(J @ (ddqa - ddqb), 0.0, atol=1e-6)      # an internal motion (eq. 3.64)
    assert not np.allclose(ddqa, ddqb)


def test_the_thesis_internal_motion_is_violent_the_posture_term_is_not():
    """Holding still, eq. 5.39's internal motion accelerates light fingers by ~1e3 rad/s^2."""
    system = system_of("sphere4")
    s = system.initial_state()
    gains = Gains.from_damping(4.0, 1.0, d=6)
    J = system.grasp(s.q, s.pose).J_h
    P = np.eye(system.m) - np.linalg.pinv(J) @ J
    internal = {}
    for ns in ("thesis", None):
        ctl = CoordinatedController(system, hold(s.pose), gains, law="thm5.2", squeeze=1.0,
                                    null_space=ns)
        ddq, _, _ = respond(system, s.q, s.dq, s.pose, s.twist, ctl(0.0, s))
        internal[ns] = float(np.abs(P @ ddq).max())
    assert internal["thesis"] > 100.0 and internal[None] < 1e-6


def test_socp_keeps_forces_in_the_cones_where_the_analytic_law_leaves():
    """§5.3.3 / Fig. 5.6: no squeeze; G^+ w has zero normal force, outside every cone."""
    system = system_of("planar")
    s = system.initial_state()
    gains = Gains.from_damping(4.0, 1.0, d=3)
    traj = hold(s.pose, planar=True)
    an = CoordinatedController(system, traj, gains, squeeze=0.0)
    so = CoordinatedController(system, traj, gains, squeeze=0.0, allocation="socp", margin=0.5)
    an(0.0, s)
    so(0.0, s)
    cones = system.grasp().cones
    xa, xs = an.last.x, so.last.x
    assert min(c.margin(xa[2 * i:2 * i + 2]) for i, c in enumerate(cones)) < 0
    assert min(c.margin(xs[2 * i:2 * i + 2]) for i, c in enumerate(cones)) >= 0.5 - 1e-6
    assert np.allclose(system.grasp().G @ xa, system.grasp().G @ xs, atol=1e-8)
    assert so.last.solution.min_margin >= 0.5 - 1e-6


@pytest.mark.parametrize("backend", ["clarabel", "qp", "cvxpy", "codegen"])
def test_any_backend(backend, tmp_path, monkeypatch):
    monkeypatch.setenv("GFORCE_CACHE_DIR", str(tmp_path))
    system = system_of("sphere3")
    s = consistent_state(system, np.random.default_rng(9))
    ctl = CoordinatedController(system, trajectory_for(system),
                                Gains.from_damping(4.0, 1.0, d=6), allocation="socp",
                                backend=backend, squeeze=1.0, margin=0.1, torque_limit=1.0)
    tau = ctl(0.0, s)
    _, _, x = respond(system, s.q, s.dq, s.pose, s.twist, tau)
    assert np.allclose(x, ctl.last.x, atol=1e-7)
    assert ctl.last.solution.backend == backend and np.all(np.abs(tau) <= 1.0 + 1e-6)
    assert ctl.last.solution.min_margin >= 0.1 - 1e-6


def test_torque_limits_bind():
    system = system_of("sphere3")
    s = system.initial_state()
    traj = trajectory_for(system)
    gains = Gains.from_damping(4.0, 1.0, d=6)
    free = CoordinatedController(system, traj, gains, allocation="socp", squeeze=5.0)
    tau_free = free(0.0, s)
    lim = 0.8 * float(np.abs(tau_free).max())
    lim_ctl = CoordinatedController(system, traj, gains, allocation="socp", squeeze=5.0,
                                    torque_limit=lim)
    tau = lim_ctl(0.0, s)
    assert np.abs(tau).max() <= lim + 1e-6
    G = system.grasp().G
    assert np.allclose(G @ lim_ctl.last.x, G @ free.last.x, atol=1e-7)     # same wrench


def test_infeasible_allocation_raises_with_time_or_saturates():
    system = HandObjectSystem.two_finger_planar(mu=0.1)       # cannot hold 1 kg at 10 N
    s = system.initial_state()
    traj = hold(s.pose, planar=True)
    gains = Gains.from_damping(4.0, 1.0, d=3)
    ctl = CoordinatedController(system, traj, gains, allocation="socp", squeeze=10.0,
                                f_max=10.0)
    with pytest.raises(AllocationInfeasible) as exc:
        ctl(1.25, s)
    err = exc.value
    assert isinstance(err, InfeasibleWrench) and err.t == 1.25 and "1.25" in str(err)
    assert err.certificate is not None and err.support is not None
    sat = CoordinatedController(system, traj, gains, allocation="socp", squeeze=10.0,
                                f_max=10.0, on_infeasible="saturate", torque_limit=50.0)
    tau = sat(1.25, s)
    tick = sat.last
    assert tick.saturated and tick.infeasible is not None and tick.infeasible.t == 1.25
    assert np.all(np.abs(tau) <= 50.0)
    for i, c in enumerate(system.grasp().cones):
        assert c.margin(tick.x[2 * i:2 * i + 2]) >= -1e-9


def test_force_loop_integrates_the_internal_force_error():
    """e_f = P_eta(x_measured - x_target); the integral corrects the command inside eta(G)."""
    system = system_of("planar")
    s = system.initial_state()
    traj = hold(s.pose, planar=True)
    gains = Gains.from_damping(4.0, 1.0, d=3, ki=20.0)
    ctl = CoordinatedController(system, traj, gains, squeeze=10.0)
    ctl(0.0, s)
    x0 = ctl.last.x.copy()
    assert ctl.last.e_f is None                       # no measurement: open loop
    E = ctl.internal_force_basis
    bias = 2.0 * E[:, 0]                              # the hand squeezes 2 N too much
    for k in range(3):
        st = HandObjectState(s.q, s.dq, s.pose, s.twist, contact_forces=x0 + bias)
        ctl(0.001 * (k + 1), st)
    tick = ctl.last
    assert np.allclose(tick.e_f, bias)
    assert np.allclose(tick.x, x0 - 20.0 * 0.003 * bias)   # three 1 ms intervals since t = 0
    G = system.grasp().G
    assert np.allclose(G @ tick.x, G @ x0)
    ctl.reset()
    assert ctl.last is None
    ctl(0.0, HandObjectState(s.q, s.dq, s.pose, s.twist, contact_forces=x0 + bias))
    assert np.allclose(ctl.last.x, x0)


def test_squeeze_is_projected_onto_internal_forces():
    system = system_of("sphere3")
    ctl = CoordinatedController(system, trajectory_for(system),
                                Gains.from_damping(4.0, 1.0, d=6), squeeze=3.0)
    xod = ctl.desired_internal_force(0.0)
    G = system.grasp().G
    assert np.allclose(G @ xod, 0.0, atol=1e-12) and np.abs(xod).max() > 1.0
    fn = CoordinatedController(system, trajectory_for(system),
                               Gains.from_damping(4.0, 1.0, d=6),
                               squeeze=lambda t: np.full(9, t))
    assert np.allclose(G @ fn.desired_internal_force(2.0), 0.0, atol=1e-12)


def test_rpy_singularity_and_singular_hand_jacobian_raise():
    system = system_of("sphere3")
    s = system.initial_state()
    gains = Gains.from_damping(4.0, 1.0, d=6)
    pitch = lie.transform(lie.rot_y(math.pi / 2), s.pose[:3, 3])
    ctl = CoordinatedController(system, hold(pitch), gains)
    with pytest.raises(OrientationSingularity) as exc:
        ctl(0.5, s)
    assert exc.value.t == 0.5 and exc.value.argument == "trajectory"
    CoordinatedController(system, hold(pitch), gains, orientation="so3")(0.5, s)
    planar = system_of("planar")
    sp = planar.initial_state()
    ctl = CoordinatedController(planar, hold(sp.pose, planar=True),
                                Gains.from_damping(4.0, 1.0, d=3))
    up = lie.transform(None, [0.0, 2.0, 0.0])        # both fingers straight up, stretched
    stretched = HandObjectState(np.array([math.pi / 2, 0.0, math.pi / 2, 0.0]), np.zeros(4),
                                up, np.zeros(3))
    assert planar.contact_gaps(stretched.q, up).max() < 1e-12
    with pytest.raises(SingularHandJacobian) as exc:
        ctl(2.0, stretched)
    assert exc.value.t == 2.0 and exc.value.index == 0


def test_construction_errors():
    planar = system_of("planar")
    box4 = system_of("box4")
    g3 = Gains.from_damping(4.0, 1.0, d=3)
    g6 = Gains.from_damping(4.0, 1.0, d=6)
    traj = trajectory_for(box4)
    with pytest.raises(GraspConditionError, match="thm5.2") as exc:
        CoordinatedController(box4, traj, g6)
    assert exc.value.condition == "J_h" and exc.value.index == 0
    with pytest.raises(ValidationError, match="trajectory"):
        CoordinatedController(planar, traj, g3)
    with pytest.raises(ShapeError, match="gains"):
        CoordinatedController(planar, thesis_circle(0.2, 1.2, 0.2), g6)
    with pytest.raises(ValidationError, match="law"):
        CoordinatedController(planar, thesis_circle(0.2, 1.2, 0.2), g3, law="thm5.4")
    with pytest.raises(ValidationError, match="allocation"):
        CoordinatedController(planar, thesis_circle(0.2, 1.2, 0.2), g3, allocation="lp")
    with pytest.raises(ValidationError, match="socp"):
        CoordinatedController(planar, thesis_circle(0.2, 1.2, 0.2), g3, margin=1.0)
    with pytest.raises(ValidationError, match="null_space"):
        CoordinatedController(planar, thesis_circle(0.2, 1.2, 0.2), g3, null_space=(1, 1))
    with pytest.raises(ValidationError, match="null_space"):
        CoordinatedController(box4, traj, g6, law="thm5.2", null_space="posture")
    with pytest.raises(ValidationError, match="KI"):
        CoordinatedController(planar, thesis_circle(0.2, 1.2, 0.2),
                              Gains.from_damping(4.0, 1.0, d=3, ki=np.diag([1.0, 2, 3, 4])))
    with pytest.raises(ValidationError, match="on_infeasible"):
        CoordinatedController(planar, thesis_circle(0.2, 1.2, 0.2), g3, on_infeasible="x")


def test_bad_state_is_named():
    planar = system_of("planar")
    s = planar.initial_state()
    ctl = CoordinatedController(planar, thesis_circle(0.2, 1.2, 0.2),
                                Gains.from_damping(4.0, 1.0, d=3))
    with pytest.raises(ShapeError, match="q"):
        ctl(0.0, HandObjectState(np.zeros(3), s.dq, s.pose, s.twist))
    with pytest.raises(ValidationError, match="twist"):
        ctl(0.0, HandObjectState(s.q, s.dq, s.pose, np.array([0.0, np.inf, 0.0])))
    with pytest.raises(ShapeError, match="pose"):
        ctl(0.0, HandObjectState(s.q, s.dq, np.eye(3), s.twist))
    with pytest.raises(ShapeError, match="contact_forces"):
        ctl(0.0, HandObjectState(s.q, s.dq, s.pose, s.twist, contact_forces=np.zeros(3)))


def test_same_output_from_any_loop():
    """The controller is a pure function of (t, state) and its own integrator state."""
    system = system_of("planar")
    s = consistent_state(system, np.random.default_rng(8))
    gains = Gains.from_damping(4.0, 1.0, d=3, ki=5.0)
    a = CoordinatedController(system, thesis_circle(0.2, 1.2, 0.2), gains, squeeze=10.0,
                              allocation="socp")
    b = CoordinatedController(system, thesis_circle(0.2, 1.2, 0.2), gains, squeeze=10.0,
                              allocation="socp")
    for k in range(5):
        st = HandObjectState(s.q.copy(), s.dq.copy(), s.pose.copy(), s.twist.copy(),
                             contact_forces=np.full(4, 1.0 + k))
        assert np.array_equal(a(0.001 * k, st), b(0.001 * k, st))


@pytest.mark.parametrize("policy", ["raise", "saturate"])
def test_solver_failure_mid_run_names_the_time_and_the_status(policy):
    """A solver stopped short (one interior-point iteration) is not an infeasibility:
    AllocationFailed carries t and the solver's status under either policy."""
    system = HandObjectSystem.two_finger_planar()
    s = system.initial_state()
    gains = Gains.from_damping(4.0, 1.0, d=3)
    ctl = CoordinatedController(system, hold(s.pose, planar=True), gains,
                                allocation="socp", squeeze=5.0, backend="clarabel",
                                backend_options={"max_iter": 1}, on_infeasible=policy)
    with pytest.raises(AllocationFailed) as exc:
        ctl(0.75, s)
    err = exc.value
    assert isinstance(err, SolverError) and not isinstance(err, InfeasibleWrench)
    assert err.t == 0.75 and str(err).startswith("t = 0.75 s:")
    assert err.solver == err.cause.solver and err.status == err.cause.status
    assert err.status is not None and "MaxIter" in str(err.status)
