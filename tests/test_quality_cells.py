"""Tests of gforce.quality.cells: checked SDP bounds over the Voronoi cells of local
minimisers, and the certified mu_w bracket on asymmetric soft-finger grasps that need them
(the four-finger URDF hand's grasp), against an independent CVXPY ray-shooting estimate."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from quality_helpers import random_grasp, random_task, ray_estimate, soft_ball_grasp

from gforce.quality import mu_w
from gforce.quality.bracket import _bracket
from gforce.quality.cells import distinct_directions, voronoi_bound
from gforce.quality.reachable import _ReachableSet
from gforce.quality.sdp_bound import LorentzSDP
from gforce.spec.jobs import load_problem

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def urdf_grasp():
    model = load_problem(str(ROOT / "problems" / "four_finger_urdf.yaml")).jobs[0].build()
    return model.grasp, model.tasks["wrench"]


def _sdp(g, task):
    W = _ReachableSet(g, "l2")
    A_inv = np.linalg.inv(task.unit.A)
    return W, LorentzSDP(W, 0.5 * (A_inv + A_inv.T))


def test_urdf_hand_grasp_is_certified_at_rtol_1e2_by_the_cells(urdf_grasp):
    g, task = urdf_grasp
    b = mu_w(g, task, with_cones=True, rtol=1e-2)
    b.check(g, task)
    assert b.force_closure and b.upper - b.lower <= 1e-2 * b.upper
    # the cells closed the gap: the inner polytope stopped near its switch-over size
    # (it needed ~48000 facets without them)
    assert b.n_facets <= 6000, b.n_facets
    rng = np.random.default_rng(40)
    ref = ray_estimate(g, task, b.worst_direction, rng) / b.sigma_max_jh
    assert b.lower <= ref * (1 + 1e-6) and ref <= b.upper * (1 + 1e-6), (b, ref)


def test_cells_bound_is_below_the_ray_estimate_whatever_the_centres(urdf_grasp):
    """The cells cover every direction for any centres: random centres give a (weaker)
    valid bound, never above the rays; one centre is the global relaxation."""
    g, task = urdf_grasp
    W, sdp = _sdp(g, task)
    rng = np.random.default_rng(41)
    C = rng.normal(size=(5, 6))
    C /= np.linalg.norm(C, axis=1, keepdims=True)
    probes = []

    def probe(h):
        probes.append(h)
        return 1.0                                    # any upper bound: target 1e-3

    lo, ns = voronoi_bound(sdp, C, probe, 0.999, 64)
    assert ns == 5 and len(probes) == 5               # one solve per cell, no split
    ref = ray_estimate(g, task, rng.normal(size=6), rng, n=20) * task.scale
    assert 0 < lo <= ref * (1 + 1e-6)
    sdp.hermitian = False
    one, ns1 = voronoi_bound(sdp, C[:1], probe, 0.999, 64)
    assert ns1 == 1 and one == pytest.approx(sdp.bound(sdp.solve()), rel=1e-6)


def test_failing_cells_split_within_the_budget(urdf_grasp):
    """An unreachable target: the smallest cell is split (three parts when the
    relaxation's hint is its centre) until the budget or a stall; the bound stays valid."""
    g, task = urdf_grasp
    _, sdp = _sdp(g, task)
    C = np.eye(6)[:2]
    herm = sdp.hermitian
    lo, ns = voronoi_bound(sdp, C, lambda h: np.inf, 0.5, 9)
    assert sdp.hermitian == herm                       # the pairing mode is restored
    assert 4 < ns <= 9 + 6                             # at least one split was certified
    rng = np.random.default_rng(43)
    ref = ray_estimate(g, task, rng.normal(size=6), rng, n=20) * task.scale
    assert 0 < lo <= ref * (1 + 1e-6)
    lo0, ns0 = voronoi_bound(sdp, C, lambda h: np.inf, 0.5, 1)
    assert (lo0, ns0) == (0.0, 2)                      # out of budget before every cell


def test_distinct_directions_keeps_the_lowest_of_each_cluster():
    rng = np.random.default_rng(42)
    Z = rng.normal(size=(50, 4))
    Z /= np.linalg.norm(Z, axis=1, keepdims=True)
    F = rng.random(50)
    C = distinct_directions(Z, F, 0.5)
    assert C.shape[0] >= 1 and np.allclose(C[0], Z[np.argmin(F)])
    G = C @ C.T - 2 * np.eye(C.shape[0])
    assert np.all(G < np.cos(0.5))
    # every row lies within the angle of some kept row of no larger value
    assert np.all(np.max(Z @ C.T, axis=1) >= np.cos(0.5) - 1e-12)
    assert distinct_directions(Z[:0], F[:0], 0.5).shape == (0, 4)


@pytest.mark.parametrize("seed", [1, 3, 15])
def test_soft_ball_grasps_bracket_contains_ray_estimate(seed):
    g, task = soft_ball_grasp(np.random.default_rng(seed))
    b = mu_w(g, task, with_cones=True, rtol=1e-2)
    b.check(g, task)
    assert b.n_facets > 4000                           # these seeds reach the cell stage
    assert b.force_closure and b.upper - b.lower <= 1e-2 * b.upper
    ref = ray_estimate(g, task, b.worst_direction, np.random.default_rng(seed)) / \
        b.sigma_max_jh
    assert b.lower <= ref * (1 + 1e-6) and ref <= b.upper * (1 + 1e-6), (b, ref)


def test_with_and_without_the_cells_the_brackets_overlap():
    """The previous path (the inner polytope alone) and the cell stage certify the same
    value on a grasp where both finish quickly."""
    rng = np.random.default_rng(11)
    g = random_grasp(rng, planar=False, k=4, models=["soft"] * 4)
    task = random_task(rng, 6)
    W = _ReachableSet(g, "l2")
    u = task.unit
    a = _bracket(W, u.A, u.centre, 1e-2, 20000, "mu_w", None, True)
    b = _bracket(W, u.A, u.centre, 1e-2, 20000, "mu_w", None, False)
    assert a.closure and b.closure
    assert max(a.lower, b.lower) <= min(a.upper, b.upper) * (1 + 1e-9)
