"""The fast backend's two short cuts before its interior point (``fast_solver.c``).

* stage 0, the equality-constrained optimum: when the minimiser of the objective
  subject to ``G x = w`` alone lies strictly inside every cone (track's usual tick),
  it is the optimum, answered by one Newton step (``iterations == 1``);
* stage 1, Newton's method on the last tick's active set (point contacts whose only
  constraint is the friction cone): accepted only when it ends at a KKT point.

Both must give the optimum the interior point gives, to the same tolerances as the
agreement tests of ``test_forces_fast.py`` (clarabel the reference), and a tick they
cannot answer must still be solved (or proved infeasible) by the interior point.
"""

from __future__ import annotations

import numpy as np
import pytest

from gforce.errors import InfeasibleWrench, SolverError
from gforce.forces import ForceAllocator, ForceProblem
from gforce.forces.certificate import verify
from gforce.grasp import Grasp

fast = pytest.importorskip("gforce.forces.fast")
if not fast.library_available():       # pragma: no cover - no compiler and nothing cached
    pytest.skip("the fast backend's library cannot be built here", allow_module_level=True)

RTOL = 1e-8


def sphere_grasp(rng: np.random.Generator, k: int, model: str = "point",
                 planar: bool = False) -> Grasp:
    while True:
        if planar:
            a = rng.uniform(0, 2 * np.pi, k)
            P = np.c_[np.cos(a), np.sin(a)]
        else:
            P = rng.normal(size=(k, 3))
            P /= np.linalg.norm(P, axis=1)[:, None]
        g = Grasp.from_contacts(P, P, model, mu=rng.uniform(0.3, 1.0, k),
                                gamma=None if planar or model == "point" else 0.2,
                                planar=planar)
        if np.linalg.matrix_rank(g.G) == g.G.shape[0]:
            return g


def interior_force(rng: np.random.Generator, g: Grasp) -> np.ndarray:
    """(n,) a force strictly inside every contact's cone (normal forces 0.5-1.5 N)."""
    x = np.zeros(g.n)
    for c, cone in enumerate(g.cones):
        lo, ni = g.offsets[c], cone.normal_index
        fn = rng.uniform(0.5, 1.5)
        x[lo + ni] = fn
        t = [i for i in range(cone.dim) if i != ni][:2]
        ft = rng.normal(size=len(t))
        x[lo + np.array(t)] = 0.7 * cone.mu * fn * rng.uniform(0, 1) * ft / np.linalg.norm(ft)
    return x


def smooth_wrenches(rng: np.random.Generator, g: Grasp, T: int) -> np.ndarray:
    """(T, d) wrenches of a smooth path of interior forces (so every tick is feasible):
    ``G x(t)``, ``x(t)`` moving between three interior forces (a convex combination)."""
    A, B, C = (interior_force(rng, g) for _ in range(3))
    t = np.linspace(0.0, 2 * np.pi, T)[:, None]
    la, lb = 0.5 * (1 + np.cos(t)) * 0.7, 0.5 * (1 + np.sin(t)) * 0.3
    return ((1 - la - lb) * A + la * B + lb * C) @ g.G.T


def reference(p: ForceProblem, G: np.ndarray, w: np.ndarray):
    """Clarabel's optimum at tol 1e-12 (1e-10 where it stalls at 1e-12)."""
    try:
        return ForceAllocator(p, "clarabel", tol=1e-12, max_iter=200).solve(G, w)
    except SolverError:
        return ForceAllocator(p, "clarabel", tol=1e-10, max_iter=200).solve(G, w)


def minimised(p: ForceProblem, x: np.ndarray, tick) -> float:
    return p.objective_value(x, tick) + 0.5 * p.regularization * float(x @ x)


def assert_optimal(p: ForceProblem, sol, ref) -> None:
    """``sol`` is as good as clarabel's optimum: admissible, objective within RTOL, x
    within RTOL (or, at min_norm's degenerate optima where interior points' x agree
    only to ~1e-7, within 1e-4 with the objective no worse)."""
    f, f_ref = minimised(p, sol.x, ref.tick), minimised(p, ref.x, ref.tick)
    scale = 1 + np.max(np.abs(ref.tick.w))
    assert max(p.violations(sol.x, ref.tick).values()) <= 1e-9 * scale
    assert f - f_ref <= RTOL * (1 + abs(f_ref)), (f, f_ref)     # never worse; better
    err = np.max(np.abs(sol.x - ref.x))
    assert err <= 1e-4 * (1 + np.max(np.abs(ref.x))), err


@pytest.mark.parametrize("model, planar, opts", [
    ("point", False, {}), ("soft", False, {}), ("point", True, {}),
    ("point", False, {"f_min": 0.05, "f_max": 20.0}), ("point", False, {"margin": 0.01}),
])
def test_an_interior_optimum_takes_one_step_and_is_the_optimum(model, planar, opts):
    """Track with a firm squeeze: most optima are strictly inside the cones; those
    that follow a tick whose optimum was inside too are answered by stage 0 (one step)
    and equal clarabel's (after a tick with a cone on its boundary stage 1 is tried
    first), the others by Newton's steps or the iterations."""
    rng = np.random.default_rng(1 + len(opts) + 7 * planar + 3 * (model == "soft"))
    interior = total = 0
    for _ in range(4):
        g = sphere_grasp(rng, 4 if not planar else 3, model, planar)
        p = ForceProblem.from_grasp(g, "track", squeeze=4.0, **opts)
        alloc = ForceAllocator(p, "fast")
        was_inside = False
        for w in smooth_wrenches(rng, g, 40):
            sol = alloc.solve(g.G, w)
            ref = reference(p, g.G, w)
            assert_optimal(p, sol, ref)
            inside = bool(np.min(ref.cone_margins) > 1e-3)
            if inside and was_inside:
                assert sol.iterations == 1, sol.iterations
                np.testing.assert_allclose(sol.x, ref.x, rtol=0, atol=RTOL * (1 + np.max(
                    np.abs(ref.x))))
                interior += 1
            was_inside = bool(np.min(ref.cone_margins) > 1e-6)
            total += 1
    assert interior >= total // 4, (interior, total)     # the case is exercised


def min_norm_path(seed: int, k: int, T: int):
    """A min_norm problem on a random k-contact grasp, a smooth path of T wrenches, and a
    warm fast allocator beside a cold one."""
    rng = np.random.default_rng(seed)
    g = sphere_grasp(rng, k)
    p = ForceProblem.from_grasp(g, "min_norm")
    W = smooth_wrenches(rng, g, T)
    return g, p, W, ForceAllocator(p, "fast"), ForceAllocator(p, "fast", warm_start=False)


def assert_same_objective(p: ForceProblem, a, b, i: int) -> None:
    fa, fb = minimised(p, a.x, a.tick), minimised(p, b.x, b.tick)
    assert abs(fa - fb) <= 1e-9 * (1 + abs(fb)), (i, fa, fb)


@pytest.mark.parametrize("k", [3, 4, 6])
def test_active_set_newton_follows_a_smooth_trajectory(k):
    """min_norm holds most contacts on their cones' boundary: tick after tick the warm
    solver answers in a few Newton steps what the cold interior point needs many
    iterations for, with the same optimum (and clarabel's)."""
    g, p, W, warm, cold = min_norm_path(20 + k, k, 200)
    it_warm, it_cold = [], []
    for i, w in enumerate(W):
        a, b = warm.solve(g.G, w), cold.solve(g.G, w)
        it_warm.append(a.iterations)
        it_cold.append(b.iterations)
        assert_same_objective(p, a, b, i)
        if i % 10 == 0:
            assert_optimal(p, a, reference(p, g.G, w))
    assert np.median(it_warm) <= 3 < np.median(it_cold), (np.median(it_warm),
                                                         np.median(it_cold))


@pytest.mark.parametrize("k", [4, 8])
def test_the_predictor_saves_a_step_and_never_misleads(k):
    """On a smooth path stage 1 starts from the extrapolation of the last two solutions:
    most ticks take 2 Newton steps (3 from the last solution alone).  A tick that breaks
    the pattern -- a jump back along the path, a tick through the ordinary path between
    fused ones, a warm-start reset -- still gets the optimum (cold solver and clarabel)."""
    g, p, W, warm, cold = min_norm_path(40 + k, k, 300)
    its = []
    for i, w in enumerate(W):
        if i in (100, 101, 150):
            w = W[i - 60]                          # jumps back: the extrapolation is wrong
        if i == 200:
            a = warm.solve(g.G.tolist(), w.tolist())   # the ordinary path rewrites prev
        else:
            if i == 250:
                warm.reset_warm_start()
            a = warm.solve(g.G, w)
        assert_same_objective(p, a, cold.solve(g.G, w), i)
        if i % 25 == 0 or i in (100, 101, 102, 150, 151, 200, 201, 250, 251):
            assert_optimal(p, a, reference(p, g.G, w))
        its.append(a.iterations)
    assert np.median(its) <= 2, np.bincount(its)


def cap_grasp(rng: np.random.Generator, k: int) -> Grasp:
    """k point contacts on the sphere's upper cap (z > 0.6): not force closure, so some
    wrenches cannot be held with friction cones alone."""
    while True:
        P = rng.normal(size=(k, 3))
        P[:, 2] = np.abs(P[:, 2]) + 2.0
        P /= np.linalg.norm(P, axis=1)[:, None]
        g = Grasp.from_contacts(P, P, "point", mu=0.5)
        if np.linalg.matrix_rank(g.G) == 6:
            return g


def test_a_changed_active_set_and_an_infeasible_tick_still_get_the_interior_point():
    """Jumps between unrelated wrenches (the last active set is wrong) and a wrench no
    force in the cones can hold, between smooth ticks: every answer is the optimum, the
    infeasible tick raises with a verified certificate, and the next tick is right."""
    rng = np.random.default_rng(5)
    g = cap_grasp(rng, 4)
    p = ForceProblem.from_grasp(g, "min_norm")
    X = np.zeros((60, g.n))
    for c in range(4):                  # smooth feasible forces: pushing in, some friction
        t = np.linspace(0, 3, 60) + c
        X[:, 3 * c + 2] = 1.0 + 0.3 * np.sin(t)
        X[:, 3 * c] = 0.45 * np.cos(2 * t) * X[:, 3 * c + 2]
    W = X @ g.G.T
    fn = rng.uniform(0.5, 4.0, size=(5, 4, 1))                 # jumps: other interior forces
    J = np.concatenate([0.3 * fn * rng.uniform(-1, 1, size=(5, 4, 2)), fn], axis=2)
    W[20:25] = J.reshape(5, g.n) @ g.G.T
    bad = [s * np.r_[0, 0, 5.0, 0, 0, 0] for s in (1, -1)]
    bad = [w for w in bad if _infeasible(p, g, w)]
    assert bad, "the cap grasp resists every vertical push"
    W[40] = bad[0]
    alloc = ForceAllocator(p, "fast")
    infeasible = 0
    for i, w in enumerate(W):
        try:
            sol = alloc.solve(g.G, w)
        except InfeasibleWrench as exc:
            infeasible += 1
            assert i == 40
            y = exc.certificate
            ok, sigma, _ = verify(p, p.tick(g.G, w), y, None)
            assert ok and y @ w > sigma
            continue
        assert_optimal(p, sol, reference(p, g.G, w))
    assert infeasible == 1


def _infeasible(p: ForceProblem, g: Grasp, w: np.ndarray) -> bool:
    try:
        reference(p, g.G, w)
    except InfeasibleWrench:
        return True
    return False
