"""Tests of gforce.quality.bracket: the certified mu_w bracket (eq. 4.11 with the real
cones), checked against an independent brute force (ray-shooting SOCPs in CVXPY)."""

from __future__ import annotations

import numpy as np
import pytest
from quality_helpers import RayShooter, random_grasp, random_task, symmetric_polyhedral_grasps

from gforce.errors import SolverError, ValidationError
from gforce.grasp import Grasp
from gforce.quality import MuWBracket, TaskEllipsoid, epsilon, mu_w, performance_measure


def test_bracket_contains_brute_force_reference_on_random_grasps():
    rng = np.random.default_rng(5)
    n_closure = 0
    trial = 0
    while n_closure < 50:
        trial += 1
        g = random_grasp(rng)
        task = random_task(rng, g.d, centre=bool(rng.random() < 0.3))
        b = mu_w(g, task, with_cones=True, rtol=1e-2)
        assert isinstance(b, MuWBracket)
        b.check(g, task)
        assert 0 <= b.lower <= b.upper
        closed = mu_w(g, task).value
        assert b.upper <= closed * (1 + 1e-9) + 1e-12          # cones only shrink W
        if not b.force_closure:
            assert b.lower == b.upper == 0.0
            continue
        n_closure += 1
        assert b.upper - b.lower <= 1e-2 * b.upper
        ray = RayShooter(g, task)
        U = rng.normal(size=(40 if g.d == 6 else 120, g.d))
        rhos = [ray(u) for u in U]
        # the ray along the worst direction leaves W' through the certificate's hyperplane
        rho_w = ray(b.worst_direction)
        ref = min(min(rhos), rho_w)
        assert b.lower <= ref * (1 + 1e-6), (b.lower, ref)   # every ray bounds mu_w above
        assert ref <= b.upper * (1 + 1e-6), (ref, b.upper)
    assert trial < 200


def test_bracket_without_cones_reproduces_eq_4_13():
    rng = np.random.default_rng(6)
    for planar in (True, False):
        for centre in (False, True):
            g = random_grasp(rng, planar=planar)
            J = rng.normal(size=(g.n, g.n))
            g = g.with_hand_jacobian(J)
            task = random_task(rng, g.d, centre=centre)
            b = mu_w(g, task, with_cones=False, certified=True, rtol=3e-3)
            closed = mu_w(g, task).value
            assert b.lower <= closed * (1 + 1e-9)
            assert closed <= b.upper * (1 + 1e-9)


def test_mu_w_non_decreasing_in_mu():
    rng = np.random.default_rng(7)
    for planar in (True, False):
        P = rng.normal(size=(4, 3 - planar))
        P /= np.linalg.norm(P, axis=1, keepdims=True)
        task = random_task(rng, 3 if planar else 6)
        prev = None
        for mu in (0.2, 0.4, 0.8, 1.6):
            g = Grasp.from_contacts(P, P, "point", mu=mu, planar=planar)
            b = mu_w(g, task, with_cones=True, rtol=1e-3)
            if prev is not None:
                assert prev.lower <= b.upper * (1 + 1e-12)
            prev = b


def test_without_force_closure_mu_w_is_zero_with_certificate():
    g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "frictionless")
    task = TaskEllipsoid(np.eye(6))
    b = mu_w(g, task, with_cones=True)
    assert (b.lower, b.upper, b.force_closure) == (0.0, 0.0, False)
    assert not g.is_force_closure()
    # the certificate separates: no admissible force pushes along it
    y = b.certificate
    assert np.linalg.norm(y) == pytest.approx(1.0)
    assert b.certificate_gap <= 1e-9
    # a closure grasp whose task centre (e.g. gravity) it cannot resist
    g2 = Grasp.from_contacts([[1, 0], [-1, 0]], [[1, 0], [-1, 0]], "point", 0.5, planar=True)
    assert g2.is_force_closure()
    far = TaskEllipsoid(np.eye(3), centre=[0.0, 5.0, 0.0])
    b2 = mu_w(g2, far, with_cones=True)
    assert not b2.force_closure and b2.upper == 0.0
    ray = RayShooter(g2, TaskEllipsoid(np.eye(3)))
    # the separating direction: nothing in W reaches the centre's side
    assert float(b2.certificate @ far.centre) > 0
    assert ray(b2.certificate) <= float(b2.certificate @ far.centre) + 1e-6


def test_soft_fingers_and_mu_zero_point_contacts():
    rng = np.random.default_rng(8)
    P = rng.normal(size=(3, 3))
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    task = TaskEllipsoid(np.eye(6))
    soft = Grasp.from_contacts(P, P, "soft", mu=0.6, gamma=0.3)
    point = Grasp.from_contacts(P, P, "point", mu=0.6)
    bs = mu_w(soft, task, with_cones=True, rtol=1e-3)
    bp = mu_w(point, task, with_cones=True, rtol=1e-3)
    assert bs.force_closure and bs.lower > 0
    assert bp.lower <= bs.upper                 # a soft finger transmits more
    # mu = 0 point contacts are frictionless contacts
    P7 = rng.normal(size=(8, 3))
    P7 /= np.linalg.norm(P7, axis=1, keepdims=True)
    a = mu_w(Grasp.from_contacts(P7, P7, "point", mu=0.0), task, with_cones=True, rtol=1e-3)
    f = mu_w(Grasp.from_contacts(P7, P7, "frictionless"), task, with_cones=True, rtol=1e-3)
    assert a.lower <= f.upper and f.lower <= a.upper


def test_bad_arguments():
    g = Grasp.from_contacts([[1, 0], [-1, 0]], [[1, 0], [-1, 0]], "point", 0.5, planar=True)
    w, t = TaskEllipsoid(np.eye(3)), TaskEllipsoid(np.eye(3))
    for gamma in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValidationError, match="gamma"):
            performance_measure(g, w, t, gamma)
    with pytest.raises(ValidationError, match="rtol"):
        mu_w(g, w, with_cones=True, rtol=0.0)
    with pytest.raises(ValidationError, match="with_cones"):
        mu_w(g, w, with_cones="yes")
    with pytest.raises(ValidationError, match="certified"):
        mu_w(g, w, with_cones=True, certified=False)     # no closed form with the cones
    with pytest.raises(ValidationError, match="certified"):
        mu_w(g, w, certified="yes")
    with pytest.raises(ValidationError):
        mu_w(g.with_hand_jacobian(np.zeros((4, 4))), w)


@pytest.mark.parametrize("name", sorted(symmetric_polyhedral_grasps()))
def test_symmetric_polyhedral_grasps_reach_rtol_quickly(name):
    g = symmetric_polyhedral_grasps()[name]
    rng = np.random.default_rng(30)
    for task in (TaskEllipsoid(np.eye(g.d)),
                 TaskEllipsoid.from_axes(np.eye(g.d), np.linspace(0.5, 2.0, g.d))):
        b = mu_w(g, task, with_cones=True, rtol=1e-2, max_evals=200)
        assert b.force_closure and b.upper - b.lower <= 1e-2 * b.upper
        assert b.n_solves <= 100, b.n_solves
        assert b.elapsed < 2.0
        b.check(g, task)
        ray = RayShooter(g, task)
        U = rng.normal(size=(20, g.d))
        ref = min(min(ray(u) for u in U), ray(b.worst_direction))
        assert b.lower <= ref * (1 + 1e-6) and ref <= b.upper * (1 + 1e-6), (b, ref)


def test_cube18_bracket_is_tight_around_the_known_value():
    """f = 0.3 sqrt(2) on every pure moment of unit length (by symmetry and by hand)."""
    g = symmetric_polyhedral_grasps()["cube18"]
    b = mu_w(g, TaskEllipsoid(np.eye(6)), with_cones=True, rtol=1e-2)
    exact = 0.3 * np.sqrt(2.0)
    assert b.lower <= exact * (1 + 1e-12) and exact <= b.upper * (1 + 1e-12)
    assert b.upper - b.lower <= 1e-6 * b.upper          # the SDP bound is exact here
    assert b.n_facets == 0                              # no qhull call at all


def test_time_budget_raises_with_a_certified_bracket():
    th = 2 * np.pi * np.arange(3) / 3
    P = np.column_stack([np.cos(th), np.sin(th), np.zeros(3)])
    g = Grasp.from_contacts(P, P, "soft", mu=0.5, gamma=0.2)     # second-order cones: no SDP
    task = TaskEllipsoid(np.eye(6))
    with pytest.raises(SolverError, match="max_time") as info:
        mu_w(g, task, with_cones=True, rtol=1e-3, max_time=0.05)
    lo, up = info.value.status
    assert 0 < lo <= up
    ray = RayShooter(g, task)
    rng = np.random.default_rng(32)
    ref = min(ray(u) for u in rng.normal(size=(30, 6)))
    assert lo <= ref * (1 + 1e-6)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValidationError, match="max_time"):
            mu_w(g, task, with_cones=True, max_time=bad)



def test_renamed_keywords_still_work_with_a_deprecation_warning():
    """mu_w/performance_measure(cones=bool) is with_cones, cones='free' is certified=True;
    epsilon(cones=str) is method."""
    g = Grasp.from_contacts([[1, 0], [-1, 0], [0, 1]], [[1, 0], [-1, 0], [0, 1]], "point",
                            0.5, planar=True)
    w, t = TaskEllipsoid(np.eye(3)), TaskEllipsoid(np.eye(3), space="twist")
    pairs = [(dict(cones=True), dict(with_cones=True)), (dict(cones=False), {}),
             (dict(cones="free"), dict(certified=True))]
    for old, new in pairs:
        with pytest.warns(DeprecationWarning, match="mu_w"):
            a = mu_w(g, w, rtol=1e-3, **old)
        b = mu_w(g, w, rtol=1e-3, **new)
        assert type(a) is type(b) and float(a) == float(b)
    with pytest.warns(DeprecationWarning), pytest.raises(ValidationError, match="cones"):
        mu_w(g, w, cones="yes")
    with pytest.warns(DeprecationWarning, match="performance_measure"):
        a = performance_measure(g, w, t, 0.5, cones=True, rtol=1e-3)
    assert a == performance_measure(g, w, t, 0.5, with_cones=True, rtol=1e-3)
    with pytest.warns(DeprecationWarning, match="epsilon"):
        a = epsilon(g, "L1", cones="pyramid")
    b = epsilon(g, "L1", method="pyramid")
    assert (a.value, a.method) == (b.value, b.method) == (b.value, "pyramid")
