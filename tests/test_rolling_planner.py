"""The general rolling planner: random reachable targets for pairs that the
rank test says are controllable, and a refusal with the reachable dimension
for equal balls (Ex. 4.5, rho = 1)."""

import numpy as np
import pytest

from gforce.contact import ContactCoordinates
from gforce.errors import SurfaceError, ValidationError
from gforce.rolling import NotReachable, RollingPair
from gforce.rolling.planner import FourierControl, plan_rolling
from gforce.surfaces import Ellipsoid, Plane, Sphere

rng = np.random.default_rng(7)


def random_pair_of_targets(spread=0.35):
    p0 = np.r_[rng.uniform(-0.5, 0.5, 4), rng.uniform(-1, 1)]
    return p0, p0 + np.r_[rng.uniform(-spread, spread, 4), rng.uniform(-0.6, 0.6)]


@pytest.mark.parametrize("pair", [RollingPair(Sphere(1.0), Sphere(2.0)),
                                  RollingPair(Ellipsoid(1.0, 0.8, 0.6), Plane())],
                         ids=["ball-on-ball", "ellipsoid-on-plane"])
def test_reaches_random_reachable_targets(pair):
    for _ in range(2):
        p0, pf = random_pair_of_targets()
        plan = plan_rolling(pair, p0, pf)
        assert plan.reachable_dim == 5
        assert plan.error < 1e-8
        # independent check: integrate the returned rolling velocity again
        tr = pair.integrate(p0, plan.rolling_velocity, (0.0, plan.duration), rtol=1e-12,
                            atol=1e-13)
        assert pair.configuration_error(tr.final, pf) < 1e-8


def test_equal_balls_refuse_off_orbit_targets_with_the_reachable_dimension():
    pair = RollingPair(Sphere(1.0), Sphere(1.0))
    p0 = np.array([0.1, 0.2, 0.3, -0.2, 0.5])
    with pytest.raises(NotReachable) as e:
        plan_rolling(pair, p0, p0 + [0.2, 0.1, 0.1, 0.3, 0.2], restarts=1)
    assert e.value.reachable_dim == 2 and e.value.dim == 5
    assert e.value.distance > 1e-3
    assert e.value.singular_values[2:].max() < 1e-10 < e.value.singular_values[1]


def test_equal_balls_reach_targets_on_their_orbit():
    pair = RollingPair(Sphere(1.0), Sphere(1.0))
    p0 = np.array([0.1, 0.2, 0.3, -0.2, 0.5])
    w = FourierControl(np.array([[0.3, 0.2, 0.0], [-0.2, 0.0, 0.3]]), 1.0)
    pf = pair.integrate(p0, w, (0.0, 1.0)).final  # reachable by construction
    plan = plan_rolling(pair, p0, pf, harmonics=1)
    assert plan.reachable_dim == 2 and plan.error < 1e-8


def test_bad_input():
    pair = RollingPair(Sphere(1.0), Sphere(2.0))
    with pytest.raises(ValidationError):
        plan_rolling("pair", [0] * 5, [0] * 5)
    with pytest.raises(ValidationError):
        plan_rolling(pair, [0] * 5, [0.1] * 5, duration=-1.0)
    with pytest.raises(ValidationError):
        plan_rolling(pair, [0] * 5, ContactCoordinates([0, 0], [0, 0], 0.0, "f_hat", "f"))
    with pytest.raises(SurfaceError):
        plan_rolling(pair, [0] * 5, [1.7, 0, 0, 0, 0])
