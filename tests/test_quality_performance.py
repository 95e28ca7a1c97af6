"""Tests of gforce.quality.performance: PM (eq. 4.15), closed and certified."""

from __future__ import annotations

import numpy as np
import pytest
from quality_helpers import random_grasp, random_task

from gforce.errors import ValidationError
from gforce.quality import check_gamma, performance_measure, pm_from


def test_performance_measure_closed_and_certified():
    rng = np.random.default_rng(9)
    g = random_grasp(rng, planar=False, models=["point"] * 4, k=4, mu=1.0)
    wt, tt = random_task(rng, 6), random_task(rng, 6, space="twist")
    pm = performance_measure(g, wt, tt, 0.5)
    assert pm.value == pytest.approx(np.sqrt(pm.mu_t * pm.mu_w_lower))
    pc = performance_measure(g, wt, tt, 0.5, with_cones=True, rtol=1e-3)
    assert pc.certified and pc.lower <= pc.value <= pc.upper <= pm.value * (1 + 1e-9)
    assert performance_measure(g, wt, tt, 1.0).value == pytest.approx(pm.mu_t)
    assert performance_measure(g, wt, tt, 0.0).value == pytest.approx(pm.mu_w_lower)



def test_selection_parameter_and_eq_4_15_helpers():
    assert check_gamma(np.float64(0.25)) == 0.25 and isinstance(check_gamma(1), float)
    for bad in (-0.1, 1.5, float("nan"), "0.5", None):
        with pytest.raises(ValidationError, match="gamma") as info:
            check_gamma(bad)
        assert info.value.argument == "gamma"
    mt, mw = np.array([4.0, 2.0, 0.0]), np.array([1.0, 0.0, 3.0])
    np.testing.assert_allclose(pm_from(mt, mw, 0.5), np.sqrt(mt * mw))
    # 0^0 = 1: the extreme selections ignore the other measure
    np.testing.assert_array_equal(pm_from(mt, mw, 1.0), mt)
    np.testing.assert_array_equal(pm_from(mt, mw, 0.0), mw)
