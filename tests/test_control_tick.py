"""The compiled coordinated tick (gforce.control.kernel.LawKernel) against the NumPy law.

The compiled path evaluates the dynamics, the position loop and Theorem 5.1 / 5.2's
law per finger block of ``J_h`` and ``M`` in one C call.  Here every term it
produces is checked against the same term assembled in NumPy from the whole
matrices (``J_h^-1``, ``J_h^+ = J_h^T (J_h J_h^T)^-1``, ``M^-1``), and its torques
against :meth:`CoordinatedController.reference_tick`, on random states of the
planar 2x2 hand, the spatial 3x3 hand, the redundant 3x4 box grasp and the 16-joint
hand; then the allocation, the force loop and the errors through both paths.
"""

import functools
import math

import numpy as np
import pytest
from test_control_coordinated import SYSTEMS as COORDINATED
from test_control_coordinated import trajectory_for
from test_control_plant import consistent_state

from gforce import lie
from gforce.control import (
    CoordinatedController,
    Gains,
    HandObjectState,
    HandObjectSystem,
    OrientationSingularity,
    hold,
)
from gforce.errors import NonFiniteError, ShapeError, ValidationError

# the coordinated tests' planar 2x2, spatial 3x3 and redundant 3x4 box, and the 16-joint hand
SYSTEMS = {"planar2x2": COORDINATED["planar"], "spatial3x3": COORDINATED["sphere3"],
           "box3x4": COORDINATED["box4"], "hand16": (HandObjectSystem.four_finger_hand, "thm5.2")}


@functools.cache
def system_of(name):
    return SYSTEMS[name][0]()


def close(a, b, rtol=1e-12):
    """Equal to round-off: ``|a - b| <= rtol (1 + max |b|)``."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and float(np.abs(a - b).max()) <= rtol * (1 + np.abs(b).max())


CASES = [(name, orient, ns) for name in SYSTEMS for orient in ("rpy", "so3")
         for ns in ((None, "thesis", (40.0, 5.0)) if SYSTEMS[name][1] == "thm5.2" else (None,))]


@pytest.mark.parametrize(("name", "orientation", "null_space"), CASES)
def test_compiled_terms_equal_the_numpy_law(name, orientation, null_space):
    system = system_of(name)
    law = SYSTEMS[name][1]
    traj = trajectory_for(system)
    gains = Gains.from_damping(6.0, 0.7, d=system.d)
    opts = {} if null_space is None else {"null_space": null_space}
    ctl = CoordinatedController(system, traj, gains, law=law, orientation=orientation,
                                squeeze=2.0, compiled=True, **opts)
    ref = CoordinatedController(system, traj, gains, law=law, orientation=orientation,
                                squeeze=2.0, compiled=False, **opts)
    assert ctl.compiled and not ref.compiled
    rng = np.random.default_rng(len(name) + len(orientation))
    kp, kv = (25.0, 10.0) if null_space is None else (null_space if null_space != "thesis"
                                                        else (None, None))
    for k in range(6):
        s = consistent_state(system, rng)
        t = 0.37 * k
        tau = ctl(t, s)
        tau_ref = ref.reference_tick(t, s)
        assert close(tau, tau_ref), np.abs(tau - tau_ref).max()
        lk = ctl._law
        # the NumPy terms, from the whole matrices
        T = ctl.dynamics.update(s.q, s.dq, s.pose, s.twist)
        J, G, M = T.J_h, T.G, T.M
        d = traj.at(t)
        V_ref, e_p, e_v = ctl.param.reference(s.pose, s.twist, d.pose, d.twist, d.accel,
                                              gains.Kp, gains.Kv, t)
        assert close(lk.V_ref, V_ref) and close(lk.e_p, e_p) and close(lk.e_v, e_v)
        assert close(ctl.last.e_p, e_p) and close(ctl.last.e_v, e_v)
        w = T.M_o @ V_ref + T.b_o
        Gp = np.linalg.pinv(G)
        x_ref = Gp @ w + ctl.desired_internal_force(t)
        assert close(lk.w, w) and close(lk.x_ref, x_ref) and close(ctl.last.x, x_ref)
        rhs = G.T @ V_ref - T.c_h
        if law == "thm5.1":
            qdd = np.linalg.inv(J) @ rhs
        else:
            Jp = J.T @ np.linalg.inv(J @ J.T)
            if null_space == "thesis":
                z = -np.linalg.inv(M) @ J.T @ (Gp @ T.M_o @ V_ref + ctl.desired_internal_force(t))
            else:
                z = -kv * s.dq - kp * (s.q - system.q_nominal)
            qdd = Jp @ rhs + (np.eye(system.m) - Jp @ J) @ z
        assert close(lk.qdd, qdd, 1e-10)
        tau0 = M @ qdd + T.N
        assert close(lk.tau0, tau0, 1e-10)
        assert close(tau, tau0 + J.T @ x_ref, 1e-10)
        assert tau is ctl.last.tau and ctl.last.tau is not lk.tau and ctl.last.x is not lk.x_ref


@pytest.mark.parametrize("name", sorted(SYSTEMS))
def test_the_tick_sequence_equals_the_reference_with_allocation_and_force_loop(name):
    """socp allocation with torque limits, the K_I loop on measured forces, a time-varying
    squeeze: the compiled and the reference controller agree tick after tick."""
    system = system_of(name)
    law = SYSTEMS[name][1]
    traj = trajectory_for(system)
    gains = Gains.from_damping(5.0, 0.8, d=system.d, ki=15.0)
    n = system.n

    def squeeze(t):
        return np.full(n, 1.5 + 0.5 * math.sin(3 * t))

    opts = dict(law=law, allocation="socp", backend="clarabel", squeeze=squeeze,
                torque_limit=50.0, margin=0.05)
    if law == "thm5.2":
        opts["null_space"] = "thesis"                # the force loop enters eq. 5.39's y
    ctl = CoordinatedController(system, traj, gains, **opts)
    ref = CoordinatedController(system, traj, gains, compiled=False, **opts)
    assert ctl.compiled and not ref.compiled
    rng = np.random.default_rng(7)
    for k in range(5):
        s = consistent_state(system, rng)
        xm = rng.standard_normal(n)
        st = HandObjectState(s.q, s.dq, s.pose, s.twist, contact_forces=xm)
        t = 0.001 * k
        tau, tau_ref = ctl(t, st), ref(t, st)
        a, b = ctl.last, ref.last
        assert close(tau, tau_ref, 1e-8) and close(a.x, b.x, 1e-8)
        assert close(a.e_f, b.e_f, 1e-8) and a.solution is not None
    assert close(ctl._integral, ref._integral, 1e-8) and np.abs(ctl._integral).max() > 0


def test_fallback_paths_and_errors_are_the_reference_ones():
    system = system_of("spatial3x3")
    s = system.initial_state()
    gains = Gains.from_damping(4.0, 1.0, d=6)
    ctl = CoordinatedController(system, trajectory_for(system), gains, squeeze=1.0)
    assert ctl.compiled
    tau = ctl(0.1, s).copy()
    # lists instead of arrays: converted by the reference path, same torques
    as_lists = HandObjectState(list(s.q), list(s.dq), s.pose.tolist(), list(s.twist))
    assert close(ctl(0.1, as_lists), tau)
    as_objects = HandObjectState(s.q.astype(object), s.dq, s.pose, s.twist)
    assert close(ctl(0.1, as_objects), tau)
    bad = HandObjectState(s.q.copy(), s.dq, s.pose, s.twist)
    bad.q[4] = math.nan
    with pytest.raises(NonFiniteError) as exc:
        ctl(0.2, bad)
    assert exc.value.argument == "q"
    with pytest.raises(ShapeError) as exc:
        ctl(0.2, HandObjectState(s.q[:5], s.dq, s.pose, s.twist))
    assert exc.value.argument == "q"
    pitch = lie.transform(lie.rot_y(math.pi / 2), s.pose[:3, 3])
    sing = CoordinatedController(system, hold(pitch), gains)
    assert sing.compiled
    with pytest.raises(OrientationSingularity) as exc:
        sing(0.5, s)
    assert exc.value.t == 0.5


def test_compiled_can_be_required_or_refused():
    system = system_of("planar2x2")
    traj = trajectory_for(system)
    gains = Gains.from_damping(4.0, 1.0, d=3)
    assert not CoordinatedController(system, traj, gains, compiled=False).compiled

    class Custom(type(CoordinatedController(system, traj, gains).param)):
        pass

    assert not CoordinatedController(system, traj, gains, orientation=Custom()).compiled
    with pytest.raises(ValidationError) as exc:
        CoordinatedController(system, traj, gains, orientation=Custom(), compiled=True)
    assert exc.value.argument == "compiled"


@pytest.mark.parametrize("name", ["planar2x2", "spatial3x3"])
def test_the_kernel_evaluates_sinusoid_trajectories_as_python_does(name):
    system = system_of(name)
    traj = trajectory_for(system)                    # thesis_circle / spatial_circle
    gains = Gains.from_damping(4.0, 1.0, d=system.d)
    ctl = CoordinatedController(system, traj, gains, squeeze=1.0)
    assert ctl._traj_compiled is traj
    other = CoordinatedController(system, hold(system.obj.pose, planar=system.planar), gains)
    assert other.compiled and other._traj_compiled is None
    s = system.initial_state()
    out = np.empty(16 + 2 * system.d)
    for t in (0.0, 0.4, 2.9):
        ctl(t, s)
        traj.at_into(t, out)
        assert close(ctl._law.desired, out, 1e-14)
    with pytest.raises(ValueError):
        traj.path.a[0] = 1.0                         # built once: read-only


@pytest.mark.parametrize("name", ["spatial3x3", "hand16"])
@pytest.mark.parametrize("backend", ["clarabel", "fast"])
def test_torque_screening_keeps_the_optimum(name, backend):
    """Solving without the torque rows first and keeping that optimum when the limits hold
    gives the allocation with the rows: on ticks where a limit binds and where none does."""
    system = system_of(name)
    law = SYSTEMS[name][1]
    traj = trajectory_for(system)
    gains = Gains.from_damping(5.0, 0.8, d=system.d)
    rng = np.random.default_rng(3)
    states = [consistent_state(system, rng) for _ in range(8)]
    free = CoordinatedController(system, traj, gains, law=law, allocation="socp",
                                 backend=backend, squeeze=2.0, margin=0.05)
    peaks = [float(np.abs(free(0.1 * i, s)).max()) for i, s in enumerate(states)]
    limit = float(np.median(peaks))                  # binds on about half of the ticks
    opts = dict(law=law, allocation="socp", backend=backend, squeeze=2.0, margin=0.05,
                torque_limit=limit)
    screened = CoordinatedController(system, traj, gains, **opts)
    full = CoordinatedController(system, traj, gains, torque_screening=False, **opts)
    assert screened._relaxed is not None and full._relaxed is None
    kinds = set()
    for i, s in enumerate(states):
        t = 0.1 * i
        a, b = screened(t, s), full(t, s)
        assert close(a, b, 1e-6) and np.abs(a).max() <= limit * (1 + 1e-6)
        assert close(screened.last.x, full.last.x, 1e-6)
        binding = peaks[i] > limit
        assert screened.last.solution.problem.has_torque_limits == binding
        kinds.add(binding)
    assert kinds == {True, False}
