"""The ``fast`` backend (gforce.forces.fast): agreement with clarabel on random instances
of every objective and constraint, planar and spatial; infeasibility certificates;
warm starts; the fused per-tick path and ``solve_many``; bad input.

The sweeps run ~1,000 instances per objective (a few structures, many wrenches each:
the fast backend through ``solve_many`` -- the loop in C -- where the structure allows,
clarabel tick by tick as the reference).
"""

from __future__ import annotations

import numpy as np
import pytest

from gforce.errors import InfeasibleWrench, NonFiniteError, ShapeError, ValidationError
from gforce.forces import ForceAllocator, ForceProblem
from gforce.forces.allocator import default_backend
from gforce.forces.certificate import verify
from gforce.grasp import Grasp

fast = pytest.importorskip("gforce.forces.fast")
if not fast.library_available():       # pragma: no cover - no compiler and nothing cached
    pytest.skip("the fast backend's library cannot be built here", allow_module_level=True)

OBJECTIVES = ("min_norm", "track", "max_margin", "min_max_normal")
#: agreement with clarabel: objective and x, relative to 1 + |value|
RTOL = 1e-8


# -- random instances ---------------------------------------------------------------------

def random_grasp(rng: np.random.Generator, k: int, kind: str) -> Grasp:
    """k contacts of one kind: spatial point / soft (elliptic or product) / mixed, or planar."""
    while True:
        if kind == "planar":
            a = rng.uniform(0, 2 * np.pi, k)
            P = np.c_[np.cos(a), np.sin(a)]
            models = [str(m) for m in rng.choice(["point", "point", "frictionless"], k)]
            if all(m == "frictionless" for m in models):
                models[0] = "point"
            g = Grasp.from_contacts(P, P, models, mu=rng.uniform(0.3, 1.0, k), planar=True)
            d = 3
        else:
            P = rng.normal(size=(k, 3))
            P /= np.linalg.norm(P, axis=1)[:, None]
            if kind == "point":
                models = "point"
            elif kind in ("soft", "product"):
                models = "soft"
            else:
                models = [str(m) for m in rng.choice(["point", "soft", "frictionless"], k)]
            g = Grasp.from_contacts(P, P, models, mu=rng.uniform(0.3, 1.0, k),
                                    gamma=rng.uniform(0.05, 0.3, k),
                                    elliptic=kind != "product")
            d = 6
        if np.linalg.matrix_rank(g.G) == d:
            return g


def interior_forces(rng: np.random.Generator, g: Grasp, T: int) -> np.ndarray:
    """(T, n) forces strictly inside every contact's cone, normal forces in [0.5, 1.5] N."""
    X = np.zeros((T, g.n))
    for c, cone in enumerate(g.cones):
        lo = g.offsets[c]
        fn = rng.uniform(0.5, 1.5, T)
        X[:, lo + cone.normal_index] = fn
        t = [i for i in range(cone.dim) if i != cone.normal_index]
        if cone.mu > 0 and t:
            ft = rng.normal(size=(T, min(2, len(t))))
            ft *= (0.6 * cone.mu * fn * rng.uniform(0, 1, T) / np.linalg.norm(ft, axis=1))[:, None]
            X[:, lo + np.array(t[:ft.shape[1]])] = ft
            if len(t) == 3:                     # soft finger: the torsion
                X[:, lo + t[2]] = 0.3 * (cone.gamma or 0) * fn * rng.uniform(-1, 1, T)
    return X


def hand_jacobian(rng: np.random.Generator, n: int, m: int, rank: int | None = None
                  ) -> np.ndarray:
    J = rng.normal(size=(n, m))
    if rank is not None:               # rank-deficient: a range constraint x in R(J_h)
        U, _, Vt = np.linalg.svd(J, full_matrices=False)
        J = U[:, :rank] @ np.diag(rng.uniform(0.5, 2.0, rank)) @ Vt[:rank]
    return J


CONFIGS = {
    # name: (kind, k, options builder)
    "point": ("point", 4, lambda rng, g, X: {}),
    "soft": ("soft", 3, lambda rng, g, X: {}),
    "product": ("product", 3, lambda rng, g, X: {}),
    "mixed": ("mixed", 5, lambda rng, g, X: {}),
    "planar": ("planar", 3, lambda rng, g, X: {}),
    "limits": ("point", 4, lambda rng, g, X: {"f_min": 0.2, "f_max": 1.4}),
    "margin": ("point", 4, lambda rng, g, X: {"margin": 0.05, "safety": 0.8}),
    "planar_limits": ("planar", 4, lambda rng, g, X: {"f_max": 1.6, "margin": 0.02}),
}


def problem_for(g: Grasp, objective: str, opts: dict) -> ForceProblem:
    extra = {"track": {"squeeze": 1.0}, "max_margin": {"budget": 1.2 * g.n_contacts}
             }.get(objective, {})
    if objective == "max_margin" and "f_max" in opts:
        extra = {}
    return ForceProblem.from_grasp(g, objective, **{**opts, **extra})


def minimised(p: ForceProblem, x: np.ndarray, tick) -> float:
    """The objective the solvers minimise: ``objective_value`` plus the regularisation."""
    return p.objective_value(x, tick) + 0.5 * p.regularization * float(x @ x)


def compare(p: ForceProblem, G: np.ndarray, W: np.ndarray, x_fast: np.ndarray,
            status_fast: np.ndarray) -> dict[str, int]:
    """Clarabel tick by tick against the fast results; returns counts of each outcome."""
    ref = ForceAllocator(p, "clarabel", tol=1e-12, max_iter=200)
    unique_x = p.objective in ("min_norm", "track") or p.regularization > 0
    counts = {"both": 0, "infeasible": 0}
    for t in range(W.shape[0]):
        try:
            r = ref.solve(G, W[t])
        except InfeasibleWrench:
            assert status_fast[t] == "infeasible", (t, status_fast[t])
            counts["infeasible"] += 1
            continue
        assert status_fast[t] == "optimal", (t, status_fast[t], r.objective)
        f_ref = minimised(p, r.x, r.tick)
        f = minimised(p, x_fast[t], r.tick)
        assert abs(f - f_ref) <= RTOL * (1 + abs(f_ref)), (t, f, f_ref)
        if unique_x:
            err = np.max(np.abs(x_fast[t] - r.x))
            assert err <= RTOL * (1 + np.max(np.abs(r.x))) or _fast_better(p, r, x_fast[t]), \
                (t, err)
        counts["both"] += 1
    return counts


def _fast_better(p: ForceProblem, r, x: np.ndarray) -> bool:
    """Where clarabel's x and ours differ beyond RTOL.

    That happens on degenerate optima -- min_norm puts most contacts on their cones'
    boundary (often three of four), where an interior point's x converges like the
    square root of its gap: there clarabel (at tol 1e-12, often "AlmostSolved"), SCS
    (eps 1e-15) and QOCO (1e-13) agree with one another only to 2e-8 .. 1e-7 in x,
    while their objectives agree to 1e-13.  Then ours must be as good a point:
    admissible to 1e-9, its objective within RTOL of clarabel's, its x within 1e-4.
    """
    viol = p.violations(x, r.tick)
    admissible = max(viol.values()) <= 1e-9 * (1 + np.max(np.abs(r.tick.w)))
    f, f_ref = minimised(p, x, r.tick), minimised(p, r.x, r.tick)
    return bool(admissible and f <= f_ref + RTOL * (1 + abs(f_ref))
                and np.max(np.abs(x - r.x)) <= 1e-4 * (1 + np.max(np.abs(r.x))))


def _sweep(config: str, objective: str, structures: int, ticks: int, seed: int
           ) -> dict[str, int]:
    kind, k, opts_of = CONFIGS[config]
    rng = np.random.default_rng(seed)
    total = {"both": 0, "infeasible": 0}
    for _ in range(structures):
        g = random_grasp(rng, k, kind)
        X0 = interior_forces(rng, g, ticks)
        W = X0 @ g.G.T
        W[::17] *= 4.0                     # a few too heavy to hold within the limits
        p = problem_for(g, objective, opts_of(rng, g, X0))
        alloc = ForceAllocator(p, "fast")
        batch = alloc.solve_many(g.G, W)
        assert batch.backend == "fast"
        c = compare(p, g.G, W, batch.x, batch.status)
        for key in total:
            total[key] += c[key]
    return total


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_agrees_with_clarabel_on_random_instances(objective):
    """>= 1,000 instances per objective over every configuration (planar and spatial,
    point / soft / product / mixed contacts, normal-force limits, margin and safety)."""
    total = 0
    for i, config in enumerate(CONFIGS):
        c = _sweep(config, objective, structures=3, ticks=45, seed=100 * i + len(objective))
        total += c["both"] + c["infeasible"]
    assert total >= 1000


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_j_h_dependent_rows_agree_with_clarabel(objective):
    """Torque limits and the range constraint (J_h rank-deficient): the allocator's
    ordinary path, tick by tick."""
    rng = np.random.default_rng(7 + len(objective))
    n_total = 0
    for trial in range(6):
        g = random_grasp(rng, 3, "point")
        if trial % 2:                       # n = 9, m = 12: full row rank, torque limits
            J = hand_jacobian(rng, g.n, 12)
            X0 = interior_forces(rng, g, 40)
        else:                               # rank 7 < n: the range constraint, 2 rows
            xbar = interior_forces(rng, g, 1)[0]
            B = np.linalg.qr(np.c_[xbar, rng.normal(size=(g.n, 6))])[0]
            J = B @ rng.normal(size=(7, 10))
            X0 = xbar + 0.15 * rng.normal(size=(40, 7)) @ B.T    # in R(J_h), mostly in K
        g = g.with_hand_jacobian(J)
        W = X0 @ g.G.T
        opts: dict = {}
        if trial % 2:
            tau = X0 @ J
            opts = {"tau_min": np.percentile(tau, 5, axis=0),
                    "tau_max": np.percentile(tau, 95, axis=0)}
        if objective == "max_margin":
            opts["budget"] = 4.0
        p = ForceProblem.from_grasp(g, objective, **opts)
        assert (p.range_rank is not None) == (trial % 2 == 0)
        fast_alloc = ForceAllocator(p, "fast")
        xs, st = [], []
        for w in W:
            try:
                xs.append(fast_alloc.solve(g.G, w).x)
                st.append("optimal")
            except InfeasibleWrench as e:
                ok, _, _ = verify(p, p.tick(g.G, w), e.certificate, None)
                assert ok
                xs.append(np.full(g.n, np.nan))
                st.append("infeasible")
        c = compare(p, g.G, W, np.array(xs), np.array(st))
        n_total += c["both"] + c["infeasible"]
    assert n_total == 6 * 40


def test_regularised_lp_objectives_have_unique_x():
    rng = np.random.default_rng(3)
    for objective in ("max_margin", "min_max_normal"):
        g = random_grasp(rng, 4, "point")
        W = interior_forces(rng, g, 60) @ g.G.T
        opts = {"regularization": 1e-2}
        if objective == "max_margin":
            opts["budget"] = 5.0
        p = ForceProblem.from_grasp(g, objective, **opts)
        batch = ForceAllocator(p, "fast").solve_many(g.G, W)
        compare(p, g.G, W, batch.x, batch.status)


def test_rank_deficient_grip_two_contacts():
    """Two point contacts: G has rank 5 (no moment about the line through them)."""
    g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.5)
    assert np.linalg.matrix_rank(g.G) == 5
    for objective in OBJECTIVES:
        p = problem_for(g, objective, {})
        a, c = ForceAllocator(p, "fast"), ForceAllocator(p, "clarabel", tol=1e-12)
        for w in ([0, 0, -1.0, 0, 0, 0], [0.2, 0, -0.5, 0, 0.1, 0]):
            s1, s2 = a.solve(g.G, w), c.solve(g.G, w)
            assert abs(s1.objective - s2.objective) <= 1e-8 * (1 + abs(s2.objective))
        with pytest.raises(InfeasibleWrench) as e:     # a moment about the x axis
            a.solve(g.G, [0, 0, 0, 1.0, 0, 0])
        assert e.value.certificate @ e.value.wrench > e.value.support


# -- infeasibility ------------------------------------------------------------------------

@pytest.mark.parametrize("objective", OBJECTIVES)
def test_infeasible_ticks_raise_with_a_verified_certificate(objective):
    rng = np.random.default_rng(11)
    g = random_grasp(rng, 4, "point")
    p = ForceProblem.from_grasp(g, objective, f_max=1.0)
    alloc = ForceAllocator(p, "fast")
    w = (interior_forces(rng, g, 1) @ g.G.T)[0] * 20      # needs far more than f_max
    with pytest.raises(InfeasibleWrench) as e:
        alloc.solve(g.G, w)
    y = e.value.certificate
    assert abs(np.linalg.norm(y) - 1) < 1e-9
    ok, sigma, _ = verify(p, p.tick(g.G, w), y, None)
    assert ok and y @ w > sigma
    assert "fast" in str(e.value)
    # the next tick is solved (no stale warm start)
    sol = alloc.solve(g.G, (interior_forces(rng, g, 1) @ g.G.T)[0] * 0.5)
    assert sol.backend == "fast"


def test_solver_certificate_is_its_own():
    """The Farkas certificate comes from the solver itself (dual rows of G x = w)."""
    rng = np.random.default_rng(12)
    g = random_grasp(rng, 3, "point")
    p = ForceProblem.from_grasp(g, "min_norm", f_max=0.5)
    b = fast.FastBackend(p)
    w = (interior_forces(rng, g, 1) @ g.G.T)[0] * 10
    raw = b.solve(p.tick(g.G, w), False)
    assert raw.status == "infeasible" and raw.dual_wrench is not None
    y = -raw.dual_wrench / np.linalg.norm(raw.dual_wrench)
    assert verify(p, p.tick(g.G, w), y, None)[0]


# -- the per-tick paths -------------------------------------------------------------------

def test_fused_path_equals_the_ordinary_path():
    rng = np.random.default_rng(5)
    g = random_grasp(rng, 4, "point")
    p = ForceProblem.from_grasp(g, "track", squeeze=1.5)
    a = ForceAllocator(p, "fast")
    W = interior_forces(rng, g, 20) @ g.G.T
    for w in W:
        s = a.solve(g.G, w)                              # fused
        raw = a.backend.solve(p.tick(g.G, w), False)      # ordinary, cold
        assert np.allclose(s.x, raw.x, atol=1e-9)
        assert s.residuals == pytest.approx(p.violations(s.x, s.tick), abs=1e-14)
        assert np.allclose(s.cone_margins, p.cone_margins(s.x), atol=1e-14)
        assert np.allclose(s.tick.x_ref, p.tick(g.G, w).x_ref, atol=1e-12)
        assert s.max_residual <= s.tolerance and s.backend == "fast"
    assert a.ticks == len(W)


def test_fused_path_with_hand_jacobian_torque_limits_and_tau0():
    """A controller's tick: J_h, x_ref and tau0 given, torque limits -- the fused path
    (J_h changing, the ordinary path between) equals the ordinary path and clarabel."""
    rng = np.random.default_rng(15)
    g = random_grasp(rng, 3, "point")
    J1 = hand_jacobian(rng, g.n, 9)
    J2 = J1 * (1 + 0.02 * rng.normal(size=J1.shape))     # the hand moved a little
    X0 = interior_forces(rng, g, 24)
    tau = X0 @ J1
    p = ForceProblem.from_grasp(g.with_hand_jacobian(J1), "track", squeeze=1.0,
                                tau_min=np.percentile(tau, 10, axis=0) - 0.5,
                                tau_max=np.percentile(tau, 90, axis=0) + 0.5)
    a, ref = ForceAllocator(p, "fast"), ForceAllocator(p, "clarabel", tol=1e-12)
    called = []
    fused = a._fused
    a._fused = lambda *args: called.append(fused(*args)) or called[-1]
    n_fused = 0
    for t, x0 in enumerate(X0):
        J = (J1, J2)[t % 3 == 2]
        w, t0, xr = g.G @ x0, 0.1 * rng.normal(size=9), x0 + 0.05 * rng.normal(size=g.n)
        Gt = g.G.tolist() if t % 5 == 4 else g.G     # a list: the ordinary path
        try:
            s = a.solve(Gt, w, J, xr, t0)
        except InfeasibleWrench:
            with pytest.raises(InfeasibleWrench):
                ref.solve(g.G, w, J, xr, t0)
            continue
        r = ref.solve(g.G, w, J, xr, t0)
        n_fused += called[-1] is not None
        assert np.allclose(s.x, r.x, atol=1e-7), t
        assert s.tick.J_h is not J and np.array_equal(s.tick.J_h, J)
        assert np.array_equal(s.tick.tau0, t0) and s.tick.tau0 is not t0
        assert s.residuals == pytest.approx(p.violations(s.x, s.tick), abs=1e-12)
        assert np.allclose(s.tau, r.tau, atol=1e-6)
    assert n_fused >= 15


def test_fused_path_owns_its_arrays():
    rng = np.random.default_rng(6)
    g = random_grasp(rng, 3, "point")
    a = ForceAllocator(ForceProblem.from_grasp(g, "track", squeeze=1.0), "fast")
    G = g.G.copy()
    w = (interior_forces(rng, g, 1) @ G.T)[0]
    s = a.solve(G, w)
    x = s.x.copy()
    G[:] = 0.0
    w[:] = 7.0
    assert np.array_equal(s.x, x) and not np.array_equal(s.tick.G, G)
    assert not s.tick.G.flags.writeable
    assert s.wrench_residual < 1e-8 and abs(s.internal).max() >= 0     # lazily computed


def test_margin_check_matches_cones_module():
    """The C check's margins equal gforce.cones' on random points of every model."""
    rng = np.random.default_rng(8)
    for kind in ("point", "soft", "product", "mixed", "planar"):
        g = random_grasp(rng, 5, kind)
        p = ForceProblem.from_grasp(g, "min_norm", f_min=0.1, f_max=2.0)
        b = fast.FastBackend(p)
        S = b.structure
        for _ in range(20):
            x = rng.normal(size=g.n)
            out = np.zeros(g.n_contacts)
            b._lib.fast_margins(S.st.ctypes.data, S.cc.ctypes.data, x.ctypes.data,
                                out.ctypes.data)
            assert np.allclose(out, p.cone_margins(x), atol=1e-13)


def test_warm_start_saves_iterations_and_changes_nothing():
    rng = np.random.default_rng(9)
    g = random_grasp(rng, 4, "point")
    p = ForceProblem.from_grasp(g, "min_norm")
    X0 = interior_forces(rng, g, 1)[0]
    t = np.linspace(0, 1, 200)[:, None]
    W = (X0 * (1 + 0.2 * np.sin(6 * t))) @ g.G.T         # a smooth trajectory
    warm = ForceAllocator(p, "fast", warm_start=True).solve_many(g.G, W)
    cold = ForceAllocator(p, "fast", warm_start=False).solve_many(g.G, W)
    assert warm.solved.all() and cold.solved.all()
    assert warm.iterations.mean() < cold.iterations.mean()
    f = 0.5 * np.sum(warm.x ** 2, axis=1)
    f_cold = 0.5 * np.sum(cold.x ** 2, axis=1)
    assert np.max(np.abs(f - f_cold) / (1 + f_cold)) < 1e-9
    assert np.max(np.abs(warm.x - cold.x)) < 1e-5    # min_norm's degenerate optima


def test_solve_many_matches_solve_and_moving_grasps():
    rng = np.random.default_rng(10)
    g = random_grasp(rng, 4, "point")
    p = ForceProblem.from_grasp(g, "track", squeeze=1.0)
    W = interior_forces(rng, g, 30) @ g.G.T
    Gs = np.stack([g.G * (1 + 0.01 * i) for i in range(30)])
    one = ForceAllocator(p, "fast")
    batch = ForceAllocator(p, "fast").solve_many(Gs, W)
    for i in range(30):
        assert np.allclose(batch.x[i], one.solve(Gs[i], W[i]).x, atol=1e-8)
    assert batch.solved.all() and len(batch) == 30
    assert np.all(batch.residual <= batch.tolerance)
    # another backend: the same result record, tick by tick
    other = ForceAllocator(p, "clarabel").solve_many(Gs, W)
    assert other.backend == "clarabel" and np.allclose(other.x, batch.x, atol=1e-6)


def test_default_backend_is_fast_here_and_says_so():
    import gforce.forces
    from gforce.forces import DEFAULT_BACKEND, allocator

    assert default_backend() == "fast"
    # the constant is a registered name (callers label rows and pick backends by it)
    assert DEFAULT_BACKEND == allocator.DEFAULT_BACKEND == gforce.forces.DEFAULT_BACKEND == "fast"
    assert DEFAULT_BACKEND in allocator.available_backends()
    with pytest.raises(AttributeError, match="NO_SUCH"):
        gforce.forces.NO_SUCH  # noqa: B018
    g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0], [0, 1, 0]],
                            [[1, 0, 0], [-1, 0, 0], [0, 1, 0]], "point", mu=0.6)
    a = ForceAllocator(ForceProblem.from_grasp(g, "track"))
    assert a.backend_name == "fast"
    assert a.solve(g.G, [0, 0, -1.0, 0, 0, 0]).backend == "fast"
    assert ForceAllocator(a.problem, "clarabel").solve(g.G, [0, 0, -1.0, 0, 0, 0]
                                                       ).backend == "clarabel"


def test_no_fallback_a_failed_tick_raises():
    """An iteration limit too small for a verdict is a SolverError, never another backend."""
    from gforce.errors import SolverError

    g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0], [0, 1, 0]],
                            [[1, 0, 0], [-1, 0, 0], [0, 1, 0]], "point", mu=0.6)
    a = ForceAllocator(ForceProblem.from_grasp(g, "min_norm"), "fast", max_iter=1,
                       warm_start=False)
    with pytest.raises(SolverError, match="'fast'"):
        a.solve(g.G, [0, 0, -1.0, 0, 0, 0])


# -- bad input ---------------------------------------------------------------------------

def test_bad_input_is_named():
    g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0], [0, 1, 0]],
                            [[1, 0, 0], [-1, 0, 0], [0, 1, 0]], "point", mu=0.6)
    a = ForceAllocator(ForceProblem.from_grasp(g, "track"), "fast")
    with pytest.raises(ShapeError, match="w"):
        a.solve(g.G, np.zeros(5))
    with pytest.raises(NonFiniteError, match="w"):
        a.solve(g.G, [0, 0, np.nan, 0, 0, 0])
    G = g.G.copy()
    G[1, 2] = np.inf
    with pytest.raises(NonFiniteError, match="G"):
        a.solve(G, np.zeros(6))
    with pytest.raises(ShapeError, match="G"):
        a.solve(g.G[:, :-1], np.zeros(6))
    with pytest.raises(ShapeError, match="W"):
        a.solve_many(g.G, np.zeros((3, 5)))
    with pytest.raises(NonFiniteError, match="W"):
        a.solve_many(g.G, np.full((2, 6), np.nan))
    with pytest.raises(ShapeError, match="G"):
        a.solve_many(np.zeros((2, 6, 9)), np.zeros((3, 6)))
    for name, value in (("warm_start", "yes"), ("refine", -1), ("warm_shift", 0.0),
                        ("tol", 2.0), ("max_iter", 0)):
        with pytest.raises(ValidationError, match=name):
            ForceAllocator(a.problem, "fast", **{name: value})
    with pytest.raises(ValidationError, match="options"):
        ForceAllocator(a.problem, "fast", fallback=True)


def test_without_the_library_the_default_is_clarabel_and_says_so_once(monkeypatch):
    """No compiler and nothing cached: the default falls back to clarabel with one warning."""
    from gforce.errors import CompilerUnavailable
    from gforce.forces import allocator

    def no_library(*args, **kwargs):
        raise CompilerUnavailable("no C compiler (simulated)")

    monkeypatch.setattr(fast, "library", no_library)
    monkeypatch.setattr(fast, "_UNAVAILABLE_WARNED", False)
    monkeypatch.setattr(allocator, "_DEFAULT", None)
    with pytest.warns(RuntimeWarning, match="simulated.*default backend is clarabel"):
        assert allocator.default_backend() == "clarabel"
    assert allocator.DEFAULT_BACKEND == "clarabel"
    g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0], [0, 1, 0]],
                            [[1, 0, 0], [-1, 0, 0], [0, 1, 0]], "point", mu=0.6)
    sol = ForceAllocator(ForceProblem.from_grasp(g, "track")).solve(g.G, [0, 0, -1.0, 0, 0, 0])
    assert sol.backend == "clarabel"
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")          # said once: not again
        assert not fast.library_available()
