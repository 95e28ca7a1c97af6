"""Hostile inputs for rolling, control (constructors and one tick) and the simulator.

The machinery (hostile values, the property) is in ``test_hostile.py``.  Here: the
rolling pair and its planners (Algorithm 4.3, the Fourier planner, lifting), the
trajectories, the gains, the controllers' constructors and one control tick with a
hostile measured state, and :func:`gforce.sim.simulate`'s argument checks (a hostile
argument, one short run).
"""

from __future__ import annotations

import numpy as np
from test_hostile import (
    BOOL,
    INT,
    OBJ,
    POS,
    REAL,
    STR,
    TF,
    Entry,
    entry_test,
    mat,
    outcome,
    vec,
)

from gforce.chain import Chain
from gforce.control import (
    ComputedTorque,
    ConstantPath,
    CoordinatedController,
    Gains,
    GeodesicMinimumJerk,
    HandObjectSystem,
    MinimumJerkPath,
    SinusoidPath,
    WaypointPath,
    hold,
    spatial_circle,
    thesis_circle,
)
from gforce.control.orientation import rpy_from_matrix, rpy_matrix, so3_error, wrap_angle
from gforce.rolling import RollingPair, plan_rolling, plan_sphere_on_plane
from gforce.rolling.lifting import circle_loop, lift_curve
from gforce.sim import simulate
from gforce.surfaces import Plane, Sphere

PAIR = RollingPair(Sphere(1.0), Plane())
P0 = [0.3, 0.2, 0.0, 0.0, 0.1]
PF = [0.5, -0.1, 0.4, 0.3, -0.2]

ROLLING = [
    Entry("rolling.RollingPair", RollingPair, {"surface1": Sphere(1.0), "surface2": Plane()},
          {"surface1": OBJ, "surface2": OBJ}),
    Entry("RollingPair.as_coordinates", PAIR.as_coordinates, {"p": P0}, {"p": vec(5)}),
    Entry("rolling.plan_sphere_on_plane", plan_sphere_on_plane,
          {"p0": P0, "pf": PF, "radius": 1.0}, {"p0": vec(5), "pf": vec(5), "radius": POS},
          examples=30),
    Entry("rolling.plan_rolling", plan_rolling,
          {"pair": PAIR, "p0": P0, "pf": [0.32, 0.2, 0.02, 0.0, 0.1], "duration": 1.0,
           "harmonics": 2, "tol": 1e-4, "max_iter": 8, "restarts": 0, "rk_steps": 16,
           "seed": 0, "max_step": 1.0},
          {"pair": OBJ, "p0": vec(5), "pf": vec(5), "duration": POS, "harmonics": INT,
           "tol": POS, "max_iter": INT, "restarts": INT, "rk_steps": INT, "seed": INT,
           "max_step": POS}, examples=8),
    Entry("rolling.circle_loop", circle_loop,
          {"center": [0.3, 0.2], "radius": 0.1, "turns": 1.0, "clockwise": False},
          {"center": vec(2), "radius": POS, "turns": REAL, "clockwise": BOOL},
          check=lambda c: None),
    Entry("rolling.lift_curve", lift_curve,
          {"pair": PAIR, "curve": circle_loop([0.3, 0.2], 0.05), "p0": [0.35, 0.2, 0, 0, 0],
           "t_span": (0.0, 1.0), "on": 1, "n_out": 20},
          {"pair": OBJ, "curve": OBJ, "p0": vec(5), "t_span": vec(2), "on": INT,
           "n_out": INT}, examples=20),
]

# -- control ----------------------------------------------------------------------------
SYSTEM = HandObjectSystem.two_finger_planar()
C2 = 2.0 * np.sin(np.pi / 4) - 0.1
TRAJ = thesis_circle(0.1, C2, 0.1)
GAINS = Gains.from_damping(4.0, 1.0, d=3)
CTRL = CoordinatedController(SYSTEM, TRAJ, GAINS)
SOCP = CoordinatedController(SYSTEM, TRAJ, GAINS, allocation="socp", margin=0.5)
STATE = SYSTEM.initial_state(pose0=TRAJ.at(0.0)[0])


def _tick_check(tau: np.ndarray) -> None:
    assert tau.shape == (SYSTEM.hand.m,) and np.all(np.isfinite(tau))


def _state(q=STATE.q, dq=STATE.dq, pose=STATE.pose, twist=STATE.twist, t=0.0):
    return type(STATE)(q, dq, pose, twist, t)


def _tick(controller):
    def tick(t=0.0, q=STATE.q, dq=STATE.dq, pose=STATE.pose, twist=STATE.twist):
        return controller(t, _state(q, dq, pose, twist, t))
    return tick


_STATE_ARGS = {"t": 0.0, "q": STATE.q, "dq": STATE.dq, "pose": STATE.pose,
               "twist": STATE.twist}
_STATE_KINDS = {"t": REAL, "q": vec(4), "dq": vec(4), "pose": TF, "twist": vec(6)}

CONTROL = [
    Entry("control.thesis_circle", thesis_circle, {"c1": 0.1, "c2": C2, "c3": 0.1,
                                                   "omega": 1.0},
          {"c1": REAL, "c2": REAL, "c3": REAL, "omega": REAL}),
    Entry("control.spatial_circle", spatial_circle,
          {"center": [0.0, 0.0, 0.1], "radius": 0.02, "tilt": (0.1, 0.0, 0.0), "omega": 1.0},
          {"center": vec(3), "radius": POS, "tilt": vec(3), "omega": REAL}),
    Entry("control.hold", hold, {"pose": [0.0, 1.3, 0.0], "planar": True},
          {"pose": vec(3), "planar": BOOL}),
    Entry("control.ConstantPath", ConstantPath, {"x0": [1.0, 2.0]}, {"x0": vec(2)}),
    Entry("control.SinusoidPath", SinusoidPath,
          {"offset": [0.0, 1.0], "a": [0.1, 0.2], "omega": 2.0, "phase": 0.1},
          {"offset": vec(2), "a": vec(2), "omega": REAL, "phase": REAL}),
    Entry("control.MinimumJerkPath", MinimumJerkPath,
          {"start": [0.0, 1.0], "goal": [1.0, 0.0], "duration": 2.0, "t0": 0.0},
          {"start": vec(2), "goal": vec(2), "duration": POS, "t0": REAL}),
    Entry("control.WaypointPath", WaypointPath,
          {"times": [0.0, 1.0, 2.0], "points": [[0.0, 0.0], [1.0, 0.5], [0.0, 1.0]],
           "mode": "stop"},
          {"times": vec(3), "points": mat(3, 2), "mode": STR}),
    Entry("control.GeodesicMinimumJerk", GeodesicMinimumJerk,
          {"start": np.eye(4), "goal": np.eye(4), "duration": 1.0},
          {"start": TF, "goal": TF, "duration": POS}),
    Entry("Trajectory.at", TRAJ.at, {"t": 0.3}, {"t": REAL}),
    Entry("control.Gains.from_damping", Gains.from_damping,
          {"omega_n": 4.0, "zeta": 1.0, "d": 3, "ki": None},
          {"omega_n": POS, "zeta": POS, "d": INT, "ki": POS}),
    Entry("control.Gains.from_matrices", Gains.from_matrices,
          {"Kp": np.eye(3) * 16.0, "Kv": np.eye(3) * 8.0},
          {"Kp": mat(3, 3), "Kv": mat(3, 3)}),
    Entry("control.Gains.from_lqr", Gains.from_lqr,
          {"Q": np.eye(6), "R": 1.0, "d": 3}, {"Q": mat(6, 6), "R": POS, "d": INT}),
    Entry("control.CoordinatedController", CoordinatedController,
          {"system": SYSTEM, "trajectory": TRAJ, "gains": GAINS, "law": "thm5.1",
           "allocation": "socp", "squeeze": 2.0, "margin": 0.1, "safety": 0.9,
           "torque_limit": 100.0, "f_max": 50.0, "on_infeasible": "raise",
           "singular_tol": 1e-6},
          {"system": OBJ, "trajectory": OBJ, "gains": OBJ, "law": STR, "allocation": STR,
           "squeeze": REAL, "margin": POS, "safety": POS, "torque_limit": POS, "f_max": POS,
           "on_infeasible": STR, "singular_tol": POS}, examples=40),
    Entry("CoordinatedController tick (analytic)", _tick(CTRL), _STATE_ARGS, _STATE_KINDS,
          check=_tick_check, examples=40),
    Entry("CoordinatedController tick (socp)", _tick(SOCP), _STATE_ARGS, _STATE_KINDS,
          check=_tick_check, examples=40),
    Entry("HandObjectSystem.initial_state", SYSTEM.initial_state,
          {"pose0": [0.0, 1.3, 0.0]}, {"pose0": vec(3)}),
    Entry("control.ComputedTorque", ComputedTorque,
          {"chain": Chain.planar([1.0, 1.0], masses=[1.0, 1.0]),
           "reference": ConstantPath([0.1, 0.2]), "gains": Gains.from_damping(4.0, d=2),
           "gravity": (0.0, -9.81, 0.0)},
          {"chain": OBJ, "reference": OBJ, "gains": OBJ, "gravity": vec(3)}),
    Entry("orientation.rpy_matrix", rpy_matrix, {"phi": [0.1, 0.2, 0.3]}, {"phi": vec(3)}),
    Entry("orientation.rpy_from_matrix", rpy_from_matrix, {"R": rpy_matrix([0.1, 0.2, 0.3])},
          {"R": mat(3, 3)}),
    Entry("orientation.so3_error", so3_error,
          {"R": rpy_matrix([0.1, 0.2, 0.3]), "R_d": np.eye(3)},
          {"R": mat(3, 3), "R_d": mat(3, 3)}),
    Entry("orientation.wrap_angle", wrap_angle, {"a": 7.0}, {"a": REAL}),
]

test_rolling = entry_test(ROLLING)
test_control = entry_test(CONTROL)


# -- the simulator's argument checks ------------------------------------------------------
def _simulate(**kw):
    return simulate(SYSTEM, CTRL, TRAJ, **kw)


SIM = [
    Entry("sim.simulate", _simulate,
          {"t_final": 0.004, "dt": 0.002, "control_dt": None, "state0": STATE,
           "torque_limit": None, "stop_on_slip": False, "slip_tol": 1e-9, "method": "rk4",
           "drift_omega": 50.0, "measure_forces": True, "record_energy": True,
           "check": True},
          {"t_final": POS, "dt": POS, "control_dt": POS, "state0": OBJ, "torque_limit": POS,
           "stop_on_slip": BOOL, "slip_tol": POS, "method": STR, "drift_omega": POS,
           "measure_forces": BOOL, "record_energy": BOOL, "check": BOOL},
          check=lambda res: None, examples=40),
]

test_simulate = entry_test(SIM)


def test_simulate_refuses_bad_system_controller_and_trajectory() -> None:
    """The three objects simulate takes: anything else is a gforce error, not a crash
    (a None trajectory is an open-loop run)."""
    for bad in (None, "x", 1.0, object(), np.eye(3)):
        assert outcome(lambda b=bad: simulate(b, CTRL, TRAJ, 0.004, 0.002)) == "error"
        assert outcome(lambda b=bad: simulate(SYSTEM, b, TRAJ, 0.004, 0.002)) == "error"
        if bad is not None:
            assert outcome(lambda b=bad: simulate(SYSTEM, CTRL, b, 0.004, 0.002)) == "error"
