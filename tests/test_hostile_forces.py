"""Hostile inputs for force allocation, the quality measures and grasp planning.

The machinery (hostile values, the property) is in ``test_hostile.py``.  Here: every
``ForceProblem.from_grasp`` option, the allocator's constructor and solver options for
every backend, one tick's numbers (``G``, ``w``, ``J_h``, ``x_ref``, ``tau0``),
:func:`~gforce.forces.allocate`; the task ellipsoids, ``mu_t``, ``mu_w`` (closed form and
certified bracket), ``epsilon``, the performance measure and the batched closed forms;
``score_grasps`` and ``plan_grasp``; the thesis' models.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from test_hostile import (
    BOOL,
    INT,
    OBJ,
    POS,
    REAL,
    STR,
    Entry,
    Kind,
    entry_test,
    hostile,
    hostile_settings,
    mat,
    outcome,
    vec,
)

from gforce.forces import ForceAllocator, ForceProblem, allocate, available_backends
from gforce.grasp import Grasp
from gforce.models import three_finger_spatial, two_finger_planar, two_link_ik
from gforce.planning import plan_grasp, score_grasps
from gforce.quality import (
    TaskEllipsoid,
    epsilon,
    mu_t,
    mu_t_batch,
    mu_w,
    mu_w_batch,
    peg_in_hole,
    performance_measure,
    performance_measure_batch,
    planar_peg_in_hole,
    scribing,
)

_P = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0.3]])
GRASP = Grasp.from_contacts(_P, _P, "point", mu=0.6)
PLANAR = Grasp.from_contacts(_P[:3, :2], _P[:3, :2], "point", mu=0.6, planar=True)
W = np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0])

FROM_GRASP = {"grasp": GRASP, "objective": "track", "edges": None, "weights": None,
              "squeeze": 2.0, "f_min": None, "f_max": 20.0, "tau_min": None, "tau_max": None,
              "safety": 0.9, "margin": 0.1, "budget": None, "regularization": 0.0,
              "range_constraint": None}
FROM_GRASP_KINDS = {"grasp": OBJ, "objective": STR, "edges": INT, "weights": vec(12),
                    "squeeze": vec(12), "f_min": vec(4), "f_max": vec(4), "tau_min": vec(12),
                    "tau_max": vec(12), "safety": POS, "margin": POS, "budget": POS,
                    "regularization": POS, "range_constraint": BOOL}
FROM_GRASP_GOOD = {**FROM_GRASP, "weights": np.ones(12), "f_min": [0.0] * 4,
                   "tau_min": [-50.0] * 12, "tau_max": [50.0] * 12}


def _problem_check(p: ForceProblem) -> None:
    """A problem that builds also allocates (or raises a gforce error) on a tick."""
    outcome(lambda: ForceAllocator(p).solve(GRASP.G, W))


def _from_grasp(**kw):
    return ForceProblem.from_grasp(**kw)


PROBLEM = ForceProblem.from_grasp(GRASP, "track", squeeze=2.0, f_max=20.0,
                                  tau_min=-50.0, tau_max=50.0)
ALLOC = {b: ForceAllocator(PROBLEM, b) for b in available_backends()}
TICK = {"G": GRASP.G, "w": W, "J_h": GRASP.J_h, "x_ref": None, "tau0": np.zeros(12)}
TICK_KINDS = {"G": mat(6, 12), "w": vec(6), "J_h": mat(12, 12), "x_ref": vec(12),
              "tau0": vec(12)}
OPTIONS = {
    "clarabel": ({"tol": 1e-11, "max_iter": 100, "equilibrate": True, "rebuild": False},
                 {"tol": POS, "max_iter": INT, "equilibrate": BOOL, "rebuild": BOOL}),
    "cvxpy": ({"solver": "CLARABEL", "tol": None}, {"solver": STR, "tol": POS}),
    "qp": ({"solver": "daqp", "edges": 4, "regularization": 1e-7, "tol": None},
           {"solver": STR, "edges": INT, "regularization": POS, "tol": POS}),
    "codegen": ({"tol": 1e-12, "max_iter": 50, "fallback": True},
                {"tol": POS, "max_iter": INT, "fallback": BOOL}),
    "fast": ({"tol": 1e-11, "max_iter": 60, "warm_start": True, "warm_shift": 1e-4,
              "refine": 4, "static_reg": 1e-8},
             {"tol": POS, "max_iter": INT, "warm_start": BOOL, "warm_shift": POS,
              "refine": INT, "static_reg": POS}),
}


def _allocator(backend: str, **options):
    check_tol = options.pop("check_tol", 1e-6)
    return ForceAllocator(PROBLEM, backend, check_tol=check_tol, **options)


FORCES = [
    Entry("ForceProblem.from_grasp", _from_grasp, FROM_GRASP_GOOD, FROM_GRASP_KINDS,
          check=_problem_check, examples=40),
    Entry("ForceProblem.from_grasp(max_margin)", _from_grasp,
          {**FROM_GRASP, "objective": "max_margin", "budget": 10.0, "f_max": None,
           "margin": 0.0}, {"budget": POS, "regularization": POS, "edges": INT},
          check=_problem_check),
    Entry("ForceAllocator", ForceAllocator,
          {"problem": PROBLEM, "backend": "clarabel", "check_tol": 1e-6},
          {"problem": OBJ, "backend": STR, "check_tol": POS}),
    Entry("allocate", allocate,
          {"grasp": GRASP, "w": W, "objective": "min_norm", "backend": "clarabel"},
          {"grasp": OBJ, "w": vec(6), "objective": STR, "backend": STR}),
    Entry("ForceProblem.cone_margins", PROBLEM.cone_margins, {"x": np.ones(12)},
          {"x": vec(12)}),
]
for _b in available_backends():
    _opts, _kinds = OPTIONS[_b]
    FORCES.append(Entry(f"ForceAllocator({_b}, options)", _allocator,
                        {"backend": _b, **_opts, "check_tol": 1e-6},
                        {**_kinds, "check_tol": POS}, fixed=("backend",), examples=20))
    FORCES.append(Entry(f"ForceAllocator({_b}).solve", ALLOC[_b].solve, TICK, TICK_KINDS,
                        examples=40))

test_forces = entry_test(FORCES)


@hostile_settings(40)
@given(scale=st.sampled_from([1e-300, 1e-200, 1e-100, 1e-9, 1e9, 1e100, 1e200, 1e300]),
       backend=st.sampled_from(available_backends()),
       which=st.sampled_from(["w", "G", "both", "x_ref"]))
def test_allocation_at_extreme_magnitudes(scale: float, backend: str, which: str) -> None:
    """Valid but huge or tiny numbers: a checked solution, an InfeasibleWrench or a
    SolverError -- never a raw exception, never inf or NaN in the solution."""
    G = GRASP.G * (scale if which in ("G", "both") else 1.0)
    w = W * (scale if which in ("w", "both") else 1.0)
    x_ref = np.ones(12) * scale if which == "x_ref" else None
    outcome(lambda: ALLOC[backend].solve(G, w, x_ref=x_ref))


# --------------------------------------------------------------------------- #
# Quality measures and planning                                               #
# --------------------------------------------------------------------------- #

TASK6 = TaskEllipsoid(np.diag([1.0, 2.0, 0.5, 0.1, 0.2, 0.3]), space="wrench")
TWIST6 = TaskEllipsoid(np.diag([1.0, 1.0, 1.0, 0.5, 0.5, 0.5]), space="twist")
W3, T3 = planar_peg_in_hole()


def _bracket_check(task: TaskEllipsoid):
    def check(b) -> None:
        b.check(GRASP, task)
    return check


def _task_check(t: TaskEllipsoid) -> None:
    assert np.all(np.isfinite(t.A_inv)) and t.weights[0] > 0
    outcome(lambda: mu_w(GRASP, t) if t.dim == 6 else None)


QUALITY = [
    Entry("quality.TaskEllipsoid", TaskEllipsoid,
          {"A": np.diag([1.0, 2.0, 0.5, 0.1, 0.2, 0.3]), "centre": np.zeros(6),
           "space": "wrench", "name": "t"},
          {"A": mat(6, 6), "centre": vec(6), "space": STR, "name": STR}, check=_task_check),
    Entry("TaskEllipsoid.from_axes", TaskEllipsoid.from_axes,
          {"U": np.eye(3), "weights": [1.0, 2.0, 3.0], "centre": [0.0, 0.1, 0.0]},
          {"U": mat(3, 3), "weights": vec(3), "centre": vec(3)}),
    Entry("TaskEllipsoid.contains", TASK6.contains, {"y": np.ones(6), "scale": 2.0},
          {"y": vec(6), "scale": POS}),
    Entry("TaskEllipsoid.support", TASK6.support, {"y": np.ones(6), "scale": 2.0},
          {"y": vec(6), "scale": POS}),
    Entry("quality.peg_in_hole", peg_in_hole,
          {"r": [1.0] * 6, "delta": [1.0] * 6, "c1": 0.1, "c2": 0.2},
          {"r": vec(6), "delta": vec(6), "c1": REAL, "c2": REAL}),
    Entry("quality.scribing", scribing, {"r": [1.0] * 6, "delta": [1.0] * 6, "c": 0.1},
          {"r": vec(6), "delta": vec(6), "c": REAL}),
    Entry("quality.mu_t", mu_t, {"grasp": GRASP, "twist_task": TWIST6},
          {"grasp": OBJ, "twist_task": OBJ}),
    Entry("quality.mu_w", mu_w, {"grasp": GRASP, "wrench_task": TASK6},
          {"grasp": OBJ, "wrench_task": OBJ}),
    Entry("quality.mu_w(with_cones)", mu_w,
          {"grasp": GRASP, "wrench_task": TASK6, "with_cones": True, "rtol": 0.05,
           "max_evals": 5000, "max_time": 30.0},
          {"grasp": OBJ, "wrench_task": OBJ, "with_cones": BOOL, "rtol": POS,
           "max_evals": INT, "max_time": POS}, check=_bracket_check(TASK6), examples=20),
    Entry("quality.epsilon", epsilon,
          {"grasp": GRASP, "norm": "L1", "method": "pyramid", "edges": 6, "rtol": 1e-2,
           "torque_scale": 1.0, "max_points": 10000},
          {"grasp": OBJ, "norm": STR, "method": STR, "edges": INT, "rtol": POS,
           "torque_scale": POS, "max_points": INT}, examples=20),
    Entry("quality.performance_measure", performance_measure,
          {"grasp": GRASP, "wrench_task": TASK6, "twist_task": TWIST6, "gamma": 0.5},
          {"grasp": OBJ, "wrench_task": OBJ, "twist_task": OBJ, "gamma": POS}),
    Entry("quality.mu_t_batch", mu_t_batch,
          {"G": np.stack([GRASP.G] * 3), "J_h": np.stack([GRASP.J_h] * 3),
           "twist_task": TWIST6},
          {"G": Kind("array", (3, 6, 12)), "J_h": Kind("array", (3, 12, 12)),
           "twist_task": OBJ}),
    Entry("quality.mu_w_batch", mu_w_batch,
          {"G": np.stack([GRASP.G] * 3), "J_h": None, "wrench_task": TASK6},
          {"G": Kind("array", (3, 6, 12)), "wrench_task": OBJ}),
    Entry("quality.performance_measure_batch", performance_measure_batch,
          {"G": np.stack([PLANAR.G] * 2), "J_h": None, "wrench_task": W3, "twist_task": T3,
           "gamma": 0.3},
          {"G": Kind("array", (2, 3, 6)), "wrench_task": OBJ, "twist_task": OBJ,
           "gamma": POS}),
]


def _family(q: np.ndarray) -> Grasp:
    p = np.array([[np.cos(q[0]), np.sin(q[0])], [-np.cos(q[0]), -np.sin(q[0])]])
    return Grasp.from_contacts(p, p, "point", mu=0.5, planar=True)


PLANNING = [
    Entry("planning.score_grasps", score_grasps,
          {"grasps": [PLANAR, PLANAR], "wrench_task": W3, "twist_task": T3, "gamma": 0.5,
           "with_cones": False},
          {"grasps": OBJ, "wrench_task": OBJ, "twist_task": OBJ, "gamma": POS,
           "with_cones": BOOL}),
    Entry("planning.plan_grasp", plan_grasp,
          {"family": _family, "bounds": (0.0, 1.5), "wrench_task": W3, "twist_task": T3,
           "gamma": 0.5, "objective": "pm", "n_sweep": 9, "refine": True, "xtol": 1e-4},
          {"family": OBJ, "bounds": vec(2), "wrench_task": OBJ, "twist_task": OBJ,
           "gamma": POS, "objective": STR, "n_sweep": INT, "refine": BOOL, "xtol": POS},
          examples=30),
    Entry("models.two_finger_planar", two_finger_planar,
          {"mu": 0.5, "link_lengths": (1.0, 1.0), "spacing": 2.0, "width": 2.0,
           "height": 2.0, "object_mass": 1.0},
          {"mu": POS, "link_lengths": vec(2), "spacing": POS, "width": POS, "height": POS,
           "object_mass": POS}),
    Entry("TwoFingerPlanar.grasp_at", two_finger_planar().grasp_at, {"theta11": 0.5},
          {"theta11": REAL}),
    Entry("models.two_link_ik", two_link_ik, {"d": np.array([1.0, 1.0]), "l1": 1.0,
                                              "l2": 1.0, "bend": 1.0},
          {"d": vec(2), "l1": POS, "l2": POS, "bend": REAL}),
    Entry("models.three_finger_spatial", three_finger_spatial,
          {"shape": "sphere", "joints_per_finger": 3, "mu": 0.8, "object_mass": 0.2},
          {"shape": STR, "joints_per_finger": INT, "mu": POS, "object_mass": POS},
          examples=15),
]

test_quality = entry_test(QUALITY)
test_planning = entry_test(PLANNING)


@functools.lru_cache(maxsize=1)
def _unit_bracket() -> float:
    """The with-cones bracket's upper bound of the unit task (computed once)."""
    return mu_w(GRASP, TaskEllipsoid(np.eye(6)), with_cones=True, rtol=5e-2).upper


@pytest.mark.parametrize("scale", [1e-200, 1e-155, 1e-12, 1e12, 1e155, 1e200])
def test_task_scales(scale: float) -> None:
    """Tasks at any magnitude: the measures scale exactly (a power of two) or nearly so."""
    task, ref_task = TaskEllipsoid(scale * np.eye(6)), TaskEllipsoid(np.eye(6))
    b = mu_w(GRASP, task, with_cones=True, rtol=5e-2)
    b.check(GRASP, task)
    assert 0 < b.lower <= b.upper
    assert b.upper * scale == pytest.approx(_unit_bracket(), rel=1e-9)
    assert float(mu_w(GRASP, task).value) * scale == pytest.approx(
        float(mu_w(GRASP, ref_task).value), rel=1e-12)
    t = TaskEllipsoid(scale * np.eye(6), space="twist")
    assert float(mu_t(GRASP, t).value) * scale == pytest.approx(
        float(mu_t(GRASP, TaskEllipsoid(np.eye(6))).value), rel=1e-12)


@hostile_settings(20)
@given(st.data())
def test_batch_stacks(data: st.DataObject) -> None:
    """The batched closed forms on hostile stacks (the stack is the corrupted argument)."""
    G = np.stack([GRASP.G] * 3)
    which = data.draw(st.sampled_from(["G", "J_h"]))
    bad = data.draw(hostile(mat(6, 12), G[0]))
    args = {"G": G, "J_h": np.stack([GRASP.J_h] * 3)}
    args[which] = bad
    outcome(lambda: mu_w_batch(args["G"], args["J_h"], TASK6))
    outcome(lambda: mu_t_batch(args["G"], args["J_h"], TWIST6))
