"""Algorithm 4.3 (a sphere rolling on a plane): Lemma 4.1, the kite of Step 2B,
the latitude loops of Step 3, and random start/target pairs reached by
integrating the general rolling vector fields under the planned rolling
velocity."""

import math

import numpy as np
import pytest

from gforce.contact import ContactCoordinates
from gforce.errors import SurfaceError, ValidationError
from gforce.rolling.sphere_plane import (
    _figure_holonomy,
    kite,
    lemma_4_1_f,
    plan_sphere_on_plane,
    solve_lemma_4_1,
)

rng = np.random.default_rng(4)
DOWN = np.array([0.0, 0.0, -1.0])


@pytest.mark.parametrize("x", [0.05, 0.3, 0.8, 1.2, math.pi / 2])
def test_the_kite_moves_the_contact_by_f_of_x(x):
    """Lemma 4.1 (x = pi/2, the square) and Step 2B: rolling the closed kite ABCDE
    moves the contact point by f(x) = 2x - 2 atan(2x/pi) along the first leg's geodesic."""
    legs = kite(x)
    assert legs[0] == (0.0, x) and legs[1][1] == pytest.approx(math.pi / 2)
    assert sum(L * np.array([math.cos(h), math.sin(h)]) for h, L in legs) == pytest.approx(
        np.zeros(2), abs=1e-14)  # closed in the plane
    m = _figure_holonomy(legs).T @ DOWN
    assert math.acos(-m[2]) == pytest.approx(lemma_4_1_f(x), abs=1e-13)
    assert abs(m[1]) < 1e-13 and m[0] > 0  # along the first leg's direction


def test_lemma_4_1_root():
    for l in np.linspace(0.0, math.pi / 2, 7):
        x = solve_lemma_4_1(float(l))
        assert 0.0 <= x <= math.pi / 2 and lemma_4_1_f(x) == pytest.approx(l, abs=1e-14)
    # the printed f'(x) numerator 2 - 2/pi + 4x^2/pi^2 is a slip: it is 2 - 4/pi + 8x^2/pi^2
    x, h = 0.7, 1e-6
    fd = (lemma_4_1_f(x + h) - lemma_4_1_f(x - h)) / (2 * h)
    q = 1 + 4 * x * x / math.pi**2
    assert fd == pytest.approx((2 - 4 / math.pi + 8 * x * x / math.pi**2) / q, rel=1e-8)
    assert fd != pytest.approx((2 - 2 / math.pi + 4 * x * x / math.pi**2) / q, rel=1e-3)
    with pytest.raises(ValidationError):
        solve_lemma_4_1(2.0)


def random_configuration():
    chart = "f" if rng.random() < 0.7 else "f_hat"
    u = np.array([rng.uniform(-1.4, 1.4), rng.uniform(-3.0, 3.0)])
    return ContactCoordinates(u, rng.uniform(-2, 2, 2), rng.uniform(-math.pi, math.pi), chart, "f")


@pytest.mark.parametrize("radius", [1.0, 0.05, 2.5])
def test_algorithm_4_3_reaches_random_targets(radius):
    for _ in range(2):
        p0, pf = random_configuration(), random_configuration()
        pf = ContactCoordinates(pf.u_f, pf.u_o * radius, pf.psi, pf.chart_f, pf.chart_o)
        plan = plan_sphere_on_plane(p0, pf, radius=radius)
        assert plan.pair.configuration_error(plan.predicted, pf) < 1e-9 * max(1.0, radius)
        assert plan.error < 1e-6 * max(1.0, radius)  # integrated eq. 4.18, chart switches and all
        steps = [s.step for s in plan.segments]
        assert steps.count("3") in (0, 2) and steps[0] == "1"
        assert all(0.0 <= x <= math.pi / 2 for x in plan.x_star)
        # the rolling velocity is pure rolling about a tangent axis
        t = 0.37 * plan.duration
        c = plan.configuration(t)
        n = plan.pair.surface1.geometry(c.u_f, c.chart_f).normal
        assert abs(plan.omega_body(t) @ n) < 1e-12
        assert np.linalg.norm(plan.rolling_velocity(t)) == pytest.approx(1.0)


def test_only_the_angle_of_contact_differs():
    p0 = ContactCoordinates([0.3, 0.2], [0.0, 0.0], 0.1)
    pf = ContactCoordinates([0.3, 0.2], [0.0, 0.0], -2.9)
    plan = plan_sphere_on_plane(p0, pf)
    assert [s.step for s in plan.segments] == ["3", "3"]
    assert plan.delta_psi == pytest.approx(-3.0 + 2 * math.pi - 2 * math.pi, abs=1e-12) or \
        plan.delta_psi == pytest.approx(-3.0, abs=1e-12)
    assert plan.error < 1e-7
    # both curves of Step 3 are closed: the plane path returns, and so does the contact on the ball
    _, plane, ball = plan.sample(200)
    assert np.allclose(plane[-1], plane[0], atol=1e-12)
    assert np.allclose(ball[-1], ball[0], atol=1e-12)


def test_identical_start_and_target():
    p = ContactCoordinates([0.3, 0.2], [1.0, -1.0], 0.5)
    plan = plan_sphere_on_plane(p, p)
    assert plan.segments == () and plan.duration == 0.0
    assert plan.final is plan.start and plan.error == 0.0


def test_bad_input():
    with pytest.raises(ValidationError):
        plan_sphere_on_plane([0, 0, 0, 0, 0], [0, 0, 1, 0, 0], radius=-1.0)
    with pytest.raises(SurfaceError):
        plan_sphere_on_plane([1.7, 0, 0, 0, 0], [0, 0, 1, 0, 0])  # latitude beyond the chart
