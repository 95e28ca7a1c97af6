"""Tests of gforce.quality.symmetry and the certified mu_w on symmetric spatial grasps with
second-order cones -- three point fingers at 120 deg and four soft fingers at 90 deg on a
sphere's equator and 0.2 below it -- against an independent CVXPY ray-shooting estimate."""

from __future__ import annotations

import numpy as np
import pytest
from quality_helpers import RayShooter, random_grasp
from scipy.optimize import minimize

from gforce.grasp import Grasp
from gforce.quality import TaskEllipsoid, mu_w
from gforce.quality.reachable import _ReachableSet
from gforce.quality.sdp_bound import LorentzSDP
from gforce.quality.symmetry import Symmetry, cell_bound, symmetries

UNIT = TaskEllipsoid(np.eye(6))
ANISO = TaskEllipsoid.from_axes(np.eye(6), [1.0, 1.0, 2.0, 0.3, 0.3, 0.2], space="wrench")


def ring(k: int, z: float = 0.0) -> np.ndarray:
    th = 2 * np.pi * np.arange(k) / k
    P = np.column_stack([np.cos(th), np.sin(th), np.full(k, z)])
    return P / np.linalg.norm(P, axis=1, keepdims=True)


def hard_grasps() -> dict[str, Grasp]:
    return {
        "point3": Grasp.from_contacts(ring(3), ring(3), "point", mu=0.5),
        "soft4": Grasp.from_contacts(ring(4), ring(4), "soft", mu=0.5, gamma=0.1),
        "point3_low": Grasp.from_contacts(ring(3, -0.2), ring(3, -0.2), "point", mu=0.5),
        "soft4_low": Grasp.from_contacts(ring(4, -0.2), ring(4, -0.2), "soft", mu=0.5,
                                         gamma=0.1),
    }


class Rays(RayShooter):
    """rho(u) = max {t : G x = t A u, |x| <= 1, x in K}: the ray from 0 along A u leaves
    W = G(K ∩ B) at t = rho(u), so min_u rho(u) = alpha* (eq. 4.11 without the divisor).
    The cones are written out in CVXPY (:func:`quality_helpers.cvx_force_set`): point
    ``|f_t| <= mu f_n``, elliptic soft ``|(f_t / mu, m_n / gamma)| <= f_n``."""

    def estimate(self, start: np.ndarray, rng: np.random.Generator) -> float:
        """min of rho over 30 random rays and a local search from ``start``."""
        best = min(self(u) for u in rng.normal(size=(30, 6)))
        res = minimize(self, start, method="Nelder-Mead",
                       options={"maxfev": 150, "xatol": 1e-4, "fatol": 1e-7})
        return min(best, float(res.fun), self(start))


@pytest.mark.parametrize("task_name", ["unit", "aniso"])
@pytest.mark.parametrize("name", sorted(hard_grasps()))
def test_hard_symmetric_grasps_bracket_contains_the_ray_shooting_estimate(name, task_name):
    """rtol 1e-2 with no inner polytope (the cell certificates alone), and the bracket holds
    an independent estimate of alpha* (rays, refined by a local search)."""
    g = hard_grasps()[name]
    task = UNIT if task_name == "unit" else ANISO
    b = mu_w(g, task, with_cones=True, rtol=1e-2)
    b.check(g, task)
    assert b.force_closure and b.upper - b.lower <= 1e-2 * b.upper
    assert b.n_facets == 0                      # no qhull call: the SDP closed it
    est = Rays(g, task).estimate(b.worst_direction, np.random.default_rng(50))
    assert b.lower <= est * (1 + 1e-6), (b.lower, est)
    assert est <= b.upper * (1 + 1e-6), (est, b.upper)


@pytest.mark.parametrize("name,order", [("point3", 12), ("soft4", 16), ("point3_low", 6),
                                        ("soft4_low", 8)])
def test_symmetry_groups_of_the_ring_grasps(name, order):
    """D3h, D4h on the equator, C3v, C4v below it; each T orthogonal with f(T z) = f(z),
    and T permutes the contacts' cone coordinates by Lorentz automorphisms."""
    g = hard_grasps()[name]
    W = _ReachableSet(g, "l2")
    sdp = LorentzSDP(W, np.eye(6))
    syms = symmetries(W, np.eye(6), sdp)
    assert len(syms) == order
    assert np.allclose(syms[0].T, np.eye(6))
    Z = np.random.default_rng(51).normal(size=(20, 6))
    f = W.support(Z)
    for s in syms:
        assert np.allclose(s.T.T @ s.T, np.eye(6), atol=1e-12)
        assert np.allclose(W.support(Z @ s.T.T), f, rtol=1e-12, atol=1e-14)
        assert sorted(s.item_map.values()) == sorted(s.item_map)       # a permutation
    # a task that tells x from y keeps only the symmetries that fix the x and y axes
    skew = TaskEllipsoid.from_axes(np.eye(6), [1.0, 1.5, 2.0, 0.3, 0.4, 0.2])
    kept = symmetries(W, skew.A, LorentzSDP(W, np.linalg.inv(skew.A)))
    assert 0 < len(kept) < order
    for s in kept:
        assert np.allclose(np.abs(np.diag(s.T)), 1.0)


def test_no_symmetry_on_a_random_grasp():
    rng = np.random.default_rng(52)
    g = random_grasp(rng, planar=False, k=4, models=["point"] * 4)
    W = _ReachableSet(g, "l2")
    assert symmetries(W, np.eye(6), LorentzSDP(W, np.eye(6))) == []


def test_moved_certificates_are_checked_not_trusted():
    """Every cell of the orbit is covered: the carried certificate passes the check in
    each (one SDP), and with a wrong 'symmetry' the check rejects it and the cell is
    solved on its own -- the bound stays below the ray-shooting estimate either way."""
    g = hard_grasps()["point3"]
    W = _ReachableSet(g, "l2")
    sdp = LorentzSDP(W, np.eye(6))
    syms = symmetries(W, np.eye(6), sdp)
    rays = Rays(g, UNIT)
    b = mu_w(g, UNIT, with_cones=True)
    c = b.worst_direction + 0.03 * np.random.default_rng(53).normal(size=6)
    c /= np.linalg.norm(c)
    low, hint, n_solves = cell_bound(sdp, syms, c)
    assert n_solves == 1 and low >= 0.99 * b.upper
    est = rays.estimate(b.worst_direction, np.random.default_rng(54))
    assert low <= est * (1 + 1e-6)
    # a rotation about z by 10 deg is no symmetry of three fingers at 120 deg
    th = np.deg2rad(10.0)
    R = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
    fake = Symmetry(np.kron(np.eye(2), R), syms[1].item_map, syms[1].lifts)
    low2, _, n2 = cell_bound(sdp, [syms[0], fake], c)
    assert n2 == 2                                # the carried certificate was rejected
    assert 0 < low2 <= est * (1 + 1e-6)
