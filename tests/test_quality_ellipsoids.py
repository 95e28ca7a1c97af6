"""Tests of gforce.quality.ellipsoids: task ellipsoids and the thesis' example tasks."""

from __future__ import annotations

import numpy as np
import pytest

from gforce.errors import GforceError, ShapeError, ValidationError
from gforce.grasp import Grasp
from gforce.quality import TaskEllipsoid, mu_w, peg_in_hole, planar_peg_in_hole, scribing


def test_task_ellipsoid_structure_and_geometry():
    rng = np.random.default_rng(0)
    U = np.linalg.qr(rng.normal(size=(6, 6)))[0]
    w = np.array([1.0, 2, 3, 4, 5, 6])
    e = TaskEllipsoid.from_axes(U, w, centre=np.arange(6.0))
    np.testing.assert_allclose(e.A, U @ np.diag(w) @ U.T, atol=1e-12)
    np.testing.assert_allclose(e.weights, w)
    y = e.boundary(U[:, 2], scale=2.0)
    assert e.scale_of(y) == pytest.approx(2.0)
    assert e.contains(y, 2.0) and not e.contains(y, 1.99)
    assert e.support(U[:, 5]) == pytest.approx(U[:, 5] @ e.centre + 6.0)


@pytest.mark.parametrize("A, what", [
    (np.array([[1.0, 0.2], [0.0, 1.0]]), "symmetric"),
    (np.diag([1.0, 0.0]), "positive definite"),
    (np.diag([1.0, -2.0]), "positive definite"),
])
def test_task_ellipsoid_rejects_bad_structure_matrix(A, what):
    with pytest.raises(ValidationError, match=what) as info:
        TaskEllipsoid(A)
    assert info.value.argument == "A"


def test_task_ellipsoid_bad_inputs():
    with pytest.raises(ShapeError):
        TaskEllipsoid(np.ones((2, 3)))
    with pytest.raises(ShapeError):
        TaskEllipsoid(np.eye(3), centre=[0.0, 1.0])
    with pytest.raises(ValidationError, match="orthonormal"):
        TaskEllipsoid.from_axes([[1.0, 1.0], [0.0, 1.0]], [1.0, 1.0])
    with pytest.raises(ValidationError) as info:
        TaskEllipsoid.from_axes(np.eye(3), [1.0, 0.0, 2.0])
    assert info.value.index == 1
    with pytest.raises(GforceError):
        TaskEllipsoid(np.array([[1.0, np.nan], [np.nan, 1.0]]))
    g = Grasp.from_contacts([[1, 0], [-1, 0]], [[1, 0], [-1, 0]], "point", 0.5, planar=True)
    tw = TaskEllipsoid(np.eye(3), space="twist")
    with pytest.raises(ValidationError, match="swapped"):
        mu_w(g, tw)
    with pytest.raises(ShapeError):
        mu_w(g, TaskEllipsoid(np.eye(6)))


def test_named_tasks_follow_the_thesis():
    w, t = planar_peg_in_hole()
    np.testing.assert_allclose(np.diag(w.A), [4, 5, 2])
    np.testing.assert_allclose(np.diag(t.A), [0.8, 0.7, 0.02])
    # Delta = K^{-1} Sigma with K = diag(5, 7, 100) (eq. 4.16), rounded as printed
    np.testing.assert_allclose(np.diag(t.A), np.diag(w.A) / [5, 7, 100], atol=0.015)
    r = [6.0, 5, 4, 3, 2, 1]
    wr, tw = peg_in_hole(r, [1, 6, 2, 1, 3, 1], c1=2.0, c2=0.5)
    # eq. 4.1: (f_y + c1)^2 / r1^2 + tau_z^2 / r2^2 + tau_x^2/r3^2 + (f_z - c2)^2/r4^2 + ...
    np.testing.assert_allclose(np.diag(wr.A), [2, 6, 3, 4, 1, 5])
    np.testing.assert_allclose(wr.centre, [0, -2.0, 0.5, 0, 0, 0])
    assert wr.space == "wrench" and tw.space == "twist"
    ws, _ = scribing([5, 1, 1, 1, 1, 1], [1, 1, 1, 1, 4, 4], c=1.0)
    np.testing.assert_allclose(ws.centre, [-1.0, 0, 0, 0, 0, 0])

