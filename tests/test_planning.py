"""Tests for gforce.planning (Algorithm 4.1) and Example 4.3 / Fig. 4.7 from the hand model."""

from __future__ import annotations

import numpy as np
import pytest

from gforce.errors import ValidationError
from gforce.grasp import Grasp
from gforce.models import two_finger_planar
from gforce.planning import plan_grasp, score_grasps
from gforce.quality import TaskEllipsoid, mu_t, mu_w, planar_peg_in_hole


@pytest.fixture(scope="module")
def example_4_3():
    hand = two_finger_planar(mu=0.5)
    wrench, twist = planar_peg_in_hole()
    return hand, wrench, twist, (lambda q: hand.grasp_at(float(q[0])))


@pytest.mark.parametrize("objective", ["mu_t", "pm"])
def test_example_4_3_optimum(example_4_3, objective):
    """Fig. 4.7: mu_t and PM (gamma = 0.5) peak at theta_11 = 0.475 rad (27 deg)."""
    _, wrench, twist, family = example_4_3
    plan = plan_grasp(family, (0.05, 1.5), wrench, twist, 0.5, objective=objective, n_sweep=146)
    assert plan.optimum[0] == pytest.approx(0.475, abs=0.01)
    assert plan.sweep.argmax(objective)[0] == pytest.approx(0.475, abs=0.015)
    assert plan.value >= plan.sweep._values(objective).max()
    assert plan.grasp.J_h.shape == (4, 4)


def test_example_4_3_exact_delta_moves_the_optimum(example_4_3):
    """Errata E21: with the exact K^-1 Sigma = diag(0.8, 5/7, 0.02) mu_t peaks at
    0.464 rad, outside +-0.01 of the printed 0.475 that the rounded 0.7 reproduces."""
    _, wrench, twist, family = example_4_3
    exact = TaskEllipsoid.from_axes(np.eye(3), [0.8, 5.0 / 7.0, 0.02], space="twist")
    printed = plan_grasp(family, (0.3, 0.7), wrench, twist, 0.5, objective="mu_t", n_sweep=81)
    moved = plan_grasp(family, (0.3, 0.7), wrench, exact, 0.5, objective="mu_t", n_sweep=81)
    assert printed.optimum[0] == pytest.approx(0.4725, abs=2e-3)
    assert moved.optimum[0] == pytest.approx(0.464, abs=2e-3)
    assert abs(moved.optimum[0] - 0.475) > 0.01


def test_example_4_3_mu_w_follows_sigma_max_of_the_hand_jacobian(example_4_3):
    """G is held constant, so mu_w * sigma_max(J_h) is constant along the family."""
    hand, wrench, twist, _ = example_4_3
    ts = np.linspace(0.1, 1.4, 27)
    grasps = [hand.grasp_at(t) for t in ts]
    mt, mw, pm = score_grasps(grasps, wrench, twist, 0.5)
    prod = mw * np.array([np.linalg.norm(g.J_h, 2) for g in grasps])
    np.testing.assert_allclose(prod, prod[0], rtol=1e-9)
    np.testing.assert_allclose(pm, np.sqrt(mt * mw), rtol=1e-12)
    for i in (0, 13, 26):       # batched equals single
        assert mt[i] == pytest.approx(mu_t(grasps[i], twist).value, rel=1e-9)
        assert mw[i] == pytest.approx(mu_w(grasps[i], wrench).value, rel=1e-9)
    # the certified, cone-aware mu_w has the same shape: constant times 1/sigma_max(J_h)
    _, mwc, _ = score_grasps(grasps[::13], wrench, twist, 0.5, with_cones=True, rtol=1e-3)
    ratio = mwc / mw[::13]
    np.testing.assert_allclose(ratio, ratio[0], rtol=2e-3)
    assert np.all(ratio <= 1 + 1e-9)


def test_cone_aware_planning_keeps_the_optimum(example_4_3):
    _, wrench, twist, family = example_4_3
    plan = plan_grasp(family, (0.2, 0.8), wrench, twist, 0.5, n_sweep=13, with_cones=True)
    assert plan.optimum[0] == pytest.approx(0.475, abs=0.01)
    assert plan.with_cones and plan.mu_w > 0


def test_workspace_violations_are_flagged_not_nan(example_4_3):
    hand, wrench, twist, _ = example_4_3

    def family(q):            # lift the block: above y = 2 it is out of the fingers' reach
        return hand.grasp_at_pose([0.0, float(q[0]), 0.0])

    plan = plan_grasp(family, (0.5, 3.0), wrench, twist, 0.5, n_sweep=26)
    sw = plan.sweep
    assert not sw.feasible.all() and sw.feasible.any()
    assert np.all(np.isfinite(sw.pm)) and np.all(sw.pm[~sw.feasible] == 0)
    bad = np.flatnonzero(~sw.feasible)
    assert all("reach" in sw.reasons[i] for i in bad)
    assert sw.params[bad].min() > 1.9
    assert plan.optimum[0] < 2.0
    with pytest.raises(ValidationError, match="no parameter"):
        plan_grasp(family, (2.5, 3.0), wrench, twist, 0.5, n_sweep=5)


def test_two_parameter_family_and_bad_arguments():
    w = TaskEllipsoid.from_axes(np.eye(3), [1.0, 2.0, 0.5])
    t = TaskEllipsoid.from_axes(np.eye(3), [1.0, 1.0, 0.3])

    def family(q):            # three fingers on a unit disc: two free angles
        ang = np.array([0.0, q[0], q[1]])
        p = np.column_stack([np.cos(ang), np.sin(ang)])
        return Grasp.from_contacts(p, p, "point", mu=0.4, planar=True)

    plan = plan_grasp(family, [[1.0, 3.0], [3.3, 5.3]], w, t, 0.3, n_sweep=9)
    assert plan.sweep.params.shape == (81, 2)
    assert plan.pm >= plan.sweep.pm.max()
    assert np.all(plan.optimum >= [1.0, 3.3]) and np.all(plan.optimum <= [3.0, 5.3])
    with pytest.raises(ValidationError, match="gamma"):
        plan_grasp(family, [[1.0, 3.0], [3.3, 5.3]], w, t, 1.2)
    with pytest.raises(ValidationError, match="bounds"):
        plan_grasp(family, (2.0, 1.0), w, t)
    with pytest.raises(ValidationError, match="objective"):
        plan_grasp(family, [[1.0, 3.0], [3.3, 5.3]], w, t, objective="volume")
    with pytest.raises(ValidationError, match="n_sweep"):
        plan_grasp(family, [[1.0, 3.0], [3.3, 5.3]], w, t, n_sweep=1)
