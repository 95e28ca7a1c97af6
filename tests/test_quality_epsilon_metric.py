"""Tests of gforce.quality.epsilon_metric: the Ferrari-Canny epsilon metric, qhull pyramids
against the exact cones and an independent CVXPY ray."""

from __future__ import annotations

import numpy as np
import pytest
from quality_helpers import RayShooter

from gforce.errors import ValidationError
from gforce.grasp import Grasp
from gforce.quality import TaskEllipsoid, epsilon


def test_epsilon_pyramid_converges_to_exact_from_below():
    rng = np.random.default_rng(10)
    done = 0
    while done < 6:
        P = rng.normal(size=(4, 3))
        P /= np.linalg.norm(P, axis=1, keepdims=True)
        g = Grasp.from_contacts(P, P, "point", mu=0.6)
        ex = epsilon(g, "L1", "exact", rtol=1e-4)
        if not ex.force_closure:
            continue
        done += 1
        errs = []
        for e in (4, 8, 16):
            p = epsilon(g, "L1", "pyramid", edges=e)
            assert p.value <= ex.upper * (1 + 1e-9)
            errs.append((ex.upper - p.value) / ex.upper)
        assert errs[2] <= errs[0] + 1e-9 and errs[2] < 0.1
        # independent check of the exact value: the ray along the thinnest direction
        ray = RayShooter(g, TaskEllipsoid(np.eye(6)), norm="l1")
        rho = ray(ex.worst_direction)
        assert ex.lower * (1 - 1e-6) <= rho <= ex.upper * (1 + 1e-6)
        exi = epsilon(g, "Linf", "exact", rtol=1e-3)
        pi = epsilon(g, "Linf", "pyramid", edges=4)
        assert pi.value <= exi.upper * (1 + 1e-9) and exi.lower >= ex.lower


def test_epsilon_polyhedral_cones_agree():
    """Planar and frictionless cones are polyhedral: the pyramid is exact."""
    rng = np.random.default_rng(11)
    P = rng.normal(size=(4, 2))
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    g = Grasp.from_contacts(P, P, "point", mu=0.5, planar=True)
    for nm in ("L1", "Linf"):
        ex = epsilon(g, nm, "exact", rtol=1e-6)
        py = epsilon(g, nm, "pyramid")
        assert ex.lower * (1 - 1e-9) <= py.value <= ex.upper * (1 + 1e-9)


def test_epsilon_degenerate_wrench_spaces():
    g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.3)
    for method in ("pyramid", "exact"):
        e = epsilon(g, "L1", method)
        assert e.value == 0.0 and not e.force_closure
    flat = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "frictionless")
    e = epsilon(flat, "Linf", "pyramid")
    assert (e.value, e.force_closure, e.full_dimensional) == (0.0, False, False)
    with pytest.raises(ValidationError, match="edges"):
        epsilon(g, "L1", "pyramid", edges=2)
    with pytest.raises(ValidationError, match="norm"):
        epsilon(g, "L2")
    with pytest.raises(ValidationError, match="max_points"):
        epsilon(Grasp.from_contacts(np.eye(3), np.eye(3), "point", mu=0.5), "Linf", "pyramid",
                edges=64, max_points=1000)

