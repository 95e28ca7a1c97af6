"""Tests of gforce.quality.hull: degenerate wrench spaces never crash qhull (mu_w, epsilon)."""

from __future__ import annotations

import numpy as np
import pytest
from quality_helpers import IN_SUBPROCESS, check_degenerate, degenerate_grasps

from gforce.quality import TaskEllipsoid, epsilon, mu_w


@pytest.mark.parametrize("name", sorted(degenerate_grasps()))
def test_degenerate_hulls_never_crash(name):
    g = degenerate_grasps()[name]
    if name not in IN_SUBPROCESS:
        check_degenerate(name, g)
    if name in ("coplanar", "antipodal"):
        assert not mu_w(g, TaskEllipsoid(np.eye(6)), with_cones=True).force_closure
        e = epsilon(g, "L1", "pyramid")
        assert (e.value, e.force_closure, e.full_dimensional) == (0.0, False, False)
    if name in ("cube_frictionless", "duplicated", "planar_square"):      # force closure
        assert g.is_force_closure().is_closure
        b = mu_w(g, TaskEllipsoid(np.eye(g.d)), with_cones=True, rtol=0.2, max_evals=200)
        assert b.force_closure
        b.check(g, TaskEllipsoid(np.eye(g.d)))


def test_safe_hull_on_degenerate_point_sets():
    """The guarded qhull call returns a hull or None, never raises, on hostile input."""
    from gforce.quality.hull import _hull_epsilon, _safe_hull

    rng = np.random.default_rng(23)
    cube = np.array(np.meshgrid(*[[-1.0, 1.0]] * 3)).reshape(3, -1).T
    sets = {
        "coplanar": np.column_stack([rng.normal(size=(40, 2)), np.zeros(40)]),
        "duplicates": np.repeat(cube, 5, axis=0),
        "collinear": np.outer(np.linspace(-1, 1, 30), [1.0, 2.0, 3.0]) + 1e-13 * rng.normal(
            size=(30, 3)),
        "cube_and_faces": np.vstack([cube, 0.5 * cube, np.eye(3), -np.eye(3)]),
        "flat6": np.column_stack([rng.normal(size=(50, 5)), np.zeros(50)]),
        "too_few": rng.normal(size=(3, 3)),
        "nan": np.full((10, 3), np.nan),
    }
    for name, P in sets.items():
        h = _safe_hull(P, rng)
        if h is not None:
            assert np.all(np.isfinite(h.equations)), name
        eps, closure, full, direction = _hull_epsilon(P, P.shape[1])
        assert np.isfinite(eps) and eps >= 0 and direction.shape == (P.shape[1],), name
        if name in ("coplanar", "collinear", "flat6", "too_few", "nan"):
            assert (eps, closure, full) == (0.0, False, False), name
    eps, closure, full, _ = _hull_epsilon(np.vstack([cube, 0.5 * cube]), 3)
    assert closure and full and eps == pytest.approx(1.0)


def test_degenerate_hulls_in_a_subprocess():
    """A hard qhull abort (as seen once, exit code 7) would kill pytest: run the most
    adversarial cases in a child interpreter and require a clean exit."""
    import subprocess
    import sys

    code = (
        "import numpy as np\n"
        "import tests.quality_helpers as t\n"
        "for name, g in sorted(t.degenerate_grasps().items()):\n"
        "    if name in t.IN_SUBPROCESS:\n"
        "        t.check_degenerate(name, g)\n"
        "rng = np.random.default_rng(5)\n"
        "from gforce.quality import mu_w, epsilon, TaskEllipsoid\n"
        "from gforce.grasp import Grasp\n"
        "for k in range(3):\n"   # frictionless grasps on a cube's faces: exact coplanarities
        "    P = np.round(rng.uniform(-1, 1, size=(7 + k, 3)), 1)\n"
        "    i = rng.integers(0, 3, size=P.shape[0])\n"
        "    s = rng.choice([-1.0, 1.0], size=P.shape[0])\n"
        "    P[np.arange(P.shape[0]), i] = s\n"
        "    N = np.zeros_like(P); N[np.arange(P.shape[0]), i] = s\n"
        "    g = Grasp.from_contacts(P, N, 'frictionless')\n"
        "    t.check_degenerate('cube%d' % k, g)\n"
        "print('clean')\n"
    )
    import pathlib
    root = pathlib.Path(__file__).resolve().parents[1]
    r = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True,
                       timeout=240)
    assert r.returncode == 0, (r.returncode, r.stdout[-2000:], r.stderr[-4000:])
    assert "clean" in r.stdout

