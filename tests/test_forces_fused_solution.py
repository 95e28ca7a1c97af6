"""The fused per-tick path's :class:`ForceSolution` (``ForceSolution._make_lazy``): its
lazily read fields (``cone_margins``, ``residuals``, ``tolerance``, ``tick``) are those
of the tick it solved -- the same values as the ordinary path's solution, whatever the
later ticks and the caller's buffers do -- and the object behaves as any solution
(``repr``, ``dataclasses``, ``copy``, ``pickle``, ``check``, unknown attributes)."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest

from gforce.errors import SolverError
from gforce.forces import ForceAllocator, ForceProblem, ForceSolution
from gforce.grasp import Grasp

fast = pytest.importorskip("gforce.forces.fast")
if not fast.library_available():       # pragma: no cover - no compiler and nothing cached
    pytest.skip("the fast backend's library cannot be built here", allow_module_level=True)

LAZY = ("cone_margins", "residuals", "tolerance", "tick")


@pytest.fixture(autouse=True, params=["extension", "python"])
def tick_extension(request, monkeypatch):
    """Every test twice: the one-call tick in the CPython extension, and from Python."""
    ext = request.param == "extension"
    if ext and fast._tick_module() is None:     # pragma: no cover - no Python headers
        pytest.skip("the tick extension cannot be built here")
    monkeypatch.setitem(fast.FastBackend.defaults, "tick_extension", ext)
    return ext


def _grasp(k: int = 4, seed: int = 4) -> Grasp:
    rng = np.random.default_rng(seed)
    while True:
        P = rng.normal(size=(k, 3))
        P /= np.linalg.norm(P, axis=1)[:, None]
        g = Grasp.from_contacts(P, P, "point", mu=0.8)
        if np.linalg.matrix_rank(g.G) == 6:
            return g


def _wrenches(g: Grasp, T: int, seed: int = 1) -> np.ndarray:
    """Wrenches of interior forces (normal components 2..4 N, small tangential)."""
    rng = np.random.default_rng(seed)
    X = np.zeros((T, g.n))
    X[:, 2::3] = rng.uniform(2.0, 4.0, (T, g.n // 3))
    X[:, 0::3] = rng.uniform(-0.5, 0.5, (T, g.n // 3))
    X[:, 1::3] = rng.uniform(-0.5, 0.5, (T, g.n // 3))
    return X @ g.G.T


def _fused_solutions(objective: str, x_ref: bool = False):
    g = _grasp()
    kw = {"track": {"squeeze": 1.5}, "max_margin": {"budget": 40.0}}.get(objective, {})
    p = ForceProblem.from_grasp(g, objective, **kw)
    a = ForceAllocator(p, "fast")
    calls = []
    fused = a._fused
    a._fused = lambda *args: calls.append(fused(*args)) or calls[-1]
    G = g.G.copy()
    w = np.empty(6)
    xr = np.empty(g.n)
    sols, ticks = [], []
    for t, wt in enumerate(_wrenches(g, 12)):
        w[:] = wt                               # the caller's buffers, reused every tick
        xr[:] = np.linalg.pinv(g.G) @ wt + 0.1 * t
        G[:] = g.G * (1 + 1e-3 * t)             # G new every tick
        s = a.solve(G, w, x_ref=xr if x_ref else None)
        assert calls[-1] is s, "the fused path did not answer the tick"
        sols.append(s)
        ticks.append(p.tick(G, w, None, xr if x_ref else None))
    return p, sols, ticks


@pytest.mark.parametrize("objective,x_ref", [("track", False), ("track", True),
                                             ("min_norm", False), ("max_margin", False)])
def test_lazy_fields_are_those_of_their_own_tick(objective, x_ref):
    p, sols, ticks = _fused_solutions(objective, x_ref)
    G_last = sols[-1].tick.G
    for s, tick in zip(sols, ticks, strict=True):      # read after all the ticks ran
        assert type(s) is ForceSolution
        assert np.array_equal(s.tick.G, tick.G) and np.array_equal(s.tick.w, tick.w)
        assert s.tick.G is not G_last or s is sols[-1]
        if objective == "track":
            assert np.allclose(s.tick.x_ref, tick.x_ref, atol=1e-12)
        else:
            assert s.tick.x_ref is None
        assert np.array_equal(s.tick.J_h, tick.J_h) and np.array_equal(s.tick.tau0, tick.tau0)
        assert s.residuals == pytest.approx(p.violations(s.x, tick), abs=1e-13)
        assert list(s.residuals) == ["wrench", "range", "cone", "normal", "torque", "budget"]
        assert all(type(v) is float for v in s.residuals.values())
        assert np.allclose(s.cone_margins, p.cone_margins(s.x), atol=1e-13)
        assert type(s.tolerance) is float and s.max_residual <= s.tolerance
        assert s.tolerance == pytest.approx(1e-6 * (1 + np.abs(tick.w).max()), rel=1e-15)
        assert type(s.iterations) is int and s.iterations > 0
        assert s.objective == pytest.approx(p.objective_value(s.x, tick, s.cone_margins))
        assert np.allclose(s.internal, s.x - tick.Gpw, atol=1e-10)
        for name in LAZY:                       # computed once, then kept
            assert getattr(s, name) is getattr(s, name)
        assert s.check() is s


def test_fused_solution_behaves_as_any_solution():
    p, sols, _ = _fused_solutions("track")
    s = sols[3]
    r = repr(s)
    assert r.startswith("ForceSolution(x=array(") and "residuals={'wrench'" in r
    fields = {f.name for f in dataclasses.fields(s)}
    assert set(LAZY) <= fields
    d = {f: getattr(s, f) for f in fields}
    for other in (copy.copy(s), copy.deepcopy(s), pickle.loads(pickle.dumps(s))):
        assert type(other) is ForceSolution
        assert np.array_equal(other.x, s.x)
        assert other.residuals == d["residuals"] and other.tolerance == d["tolerance"]
        assert np.array_equal(other.cone_margins, d["cone_margins"])
        assert np.array_equal(other.tick.w, d["tick"].w)
    fresh = sols[4]                             # copied before any lazy field was read
    c = pickle.loads(pickle.dumps(fresh))
    assert c.residuals == fresh.residuals and np.array_equal(c.tick.G, fresh.tick.G)
    assert not hasattr(s, "no_such_field") and not hasattr(s, "_no_such")
    with pytest.raises(AttributeError, match="no_such_field"):
        s.no_such_field                          # noqa: B018
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.tolerance = 1.0
    with pytest.raises(SolverError, match="wrench"):
        s.check(tol=-1.0)
    # the ordinary constructor still works, every field given or defaulted
    plain = ForceSolution(x=s.x, status="optimal", cone_margins=s.cone_margins,
                          residuals=dict(s.residuals), iterations=1, solve_time=0.0,
                          total_time=0.0, backend="fast", solver_status="solved",
                          tolerance=1.0)
    assert plain.tick is None and plain.aux is None and plain.problem is None
    assert not hasattr(plain, "_lazy")
    assert plain.check() is plain


def _pair(objective: str, **kw):
    """The fast allocator (its fused calls recorded) and one without the fused tick."""
    g = _grasp(seed=7)
    p = ForceProblem.from_grasp(g, objective, **kw)
    a, ordinary = ForceAllocator(p, "fast"), ForceAllocator(p, "fast")
    ordinary._fused = None
    calls = []
    fused = a._fused
    a._fused = lambda *args: calls.append((args, fused(*args))) or calls[-1][1]
    return g, p, a, ordinary, calls


@pytest.mark.parametrize("scale", [2.0 ** -12, 1e-3, 0.3, 300.0, 1e4, 1e5])
@pytest.mark.parametrize("objective", ["min_norm", "track", "min_max_normal"])
def test_scaled_bands_of_a_homogeneous_problem_take_the_fused_tick(objective, scale):
    """|w| outside [1, 256) N: the fused tick solves w / F and x_ref / F and reports in N,
    agreeing with the ordinary (scaled) path: x, residuals, margins, aux, the tick."""
    g, p, a, ordinary, calls = _pair(objective)
    Gp = np.linalg.pinv(g.G)
    for t, wt in enumerate(_wrenches(g, 8, seed=3) * scale):
        xr = Gp @ wt * (1 + 0.01 * t) if objective == "track" else None
        s, r = a.solve(g.G, wt, x_ref=xr), ordinary.solve(g.G, wt, x_ref=xr)
        args, answer = calls[-1]
        assert answer is s, "the fused path did not answer the tick"
        mag = np.abs(np.r_[wt, [] if xr is None else xr]).max()
        F = 1.0 if 1.0 <= mag < 256 else 2.0 ** (8 * ((np.frexp(mag)[1] - 1) // 8))
        assert np.allclose(s.x, r.x, rtol=0, atol=1e-8 * scale)
        assert s.objective == pytest.approx(r.objective, rel=1e-8, abs=1e-12 * scale ** 2)
        assert s.tick.w is not wt and np.array_equal(s.tick.w, wt)
        if xr is not None:
            assert s.tick.x_ref is not xr and np.array_equal(s.tick.x_ref, xr)
        assert s.residuals == pytest.approx(p.violations(s.x, s.tick), abs=1e-13 * scale)
        assert np.allclose(s.cone_margins, p.cone_margins(s.x), rtol=0, atol=1e-13 * scale)
        assert s.tolerance == pytest.approx(1e-6 * (F + np.abs(wt).max()), rel=1e-15)
        assert s.max_residual <= s.tolerance and s.check() is s
        if objective == "min_max_normal":
            assert s.aux == pytest.approx(r.aux, rel=1e-7)


def test_scaled_bands_the_fused_tick_leaves_to_the_ordinary_path():
    """F != 1 with track's default reference, or a problem with absolute constants (a
    margin): the ordinary path solves (and gives the same answer as without the fused
    tick)."""
    for objective, kw in (("track", {"squeeze": 1e-3}), ("min_norm", {"margin": 1e-4})):
        g, p, a, ordinary, calls = _pair(objective, **kw)
        for wt in _wrenches(g, 4, seed=4) * 1e-3:
            s, r = a.solve(g.G, wt), ordinary.solve(g.G, wt)
            assert not calls or calls[-1][1] is None
            assert np.allclose(s.x, r.x, rtol=0, atol=1e-12)


@pytest.mark.parametrize("limits", [False, True])
def test_given_inputs_in_reused_buffers_are_each_ticks_own(limits):
    """``x_ref``, ``J_h`` and ``tau0`` in the caller's buffers, overwritten every tick
    (a controller's pattern): the fused tick answers -- copying and checking them in C
    without torque limits, in Python with them -- and every solution's tick holds its
    own tick's values, its ``x`` that of the ordinary path."""
    g = _grasp(seed=5)
    kw = {"squeeze": 1.5, **({"tau_min": -40.0, "tau_max": 40.0} if limits else {})}
    g, p, a, ordinary, calls = _pair("track", **kw)
    rng = np.random.default_rng(9)
    Gp = np.linalg.pinv(g.G)
    n, m = p.J_h.shape
    J, tau0, xr = np.empty((n, m)), np.empty(m), np.empty(n)
    sols, own = [], []
    for wt in _wrenches(g, 10, seed=6):
        J[:] = p.J_h + 0.05 * rng.normal(size=(n, m))
        tau0[:] = 0.1 * rng.normal(size=m)
        xr[:] = Gp @ wt + 0.2 * rng.normal(size=n)
        s = a.solve(g.G, wt, J, xr, tau0)
        assert calls[-1][1] is s, "the fused path did not answer the tick"
        r = ordinary.solve(g.G, wt, J, xr, tau0)
        assert np.allclose(s.x, r.x, rtol=0, atol=1e-9)
        sols.append(s)
        own.append((J.copy(), tau0.copy(), xr.copy()))
    for s, (Jt, tt, xt) in zip(sols, own, strict=True):    # read after every tick ran
        assert np.array_equal(s.tick.J_h, Jt) and not s.tick.J_h.flags.writeable
        assert np.array_equal(s.tick.tau0, tt) and np.array_equal(s.tick.x_ref, xt)
        # J_h^T x + tau0 (formed in C without limits), first read after every tick ran
        assert np.allclose(s.tau, Jt.T @ s.x + tt, rtol=0, atol=1e-12)
        assert s.residuals == pytest.approx(p.violations(s.x, s.tick), abs=1e-12)
        assert s.check() is s


@pytest.mark.parametrize("where", ["J_h", "tau0", "x_ref"])
def test_a_non_finite_given_input_is_named_by_the_ordinary_path(where):
    """A NaN or inf in a given ``J_h``, ``tau0`` or ``x_ref``: the fused tick declines
    (C finds it before writing anything) and the allocator names the argument; the
    next, finite tick is answered by the fused tick again, correctly."""
    from gforce.errors import ValidationError

    g, p, a, ordinary, calls = _pair("track", squeeze=1.5)
    n, m = p.J_h.shape
    wt = _wrenches(g, 1, seed=8)[0]
    args = {"J_h": p.J_h.copy(), "tau0": np.zeros(m), "x_ref": np.linalg.pinv(g.G) @ wt}
    a.solve(g.G, wt, **args)
    ref = ordinary.solve(g.G, wt, **args).x
    for bad in (np.nan, np.inf):
        broken = {k: v.copy() for k, v in args.items()}
        broken[where].flat[1] = bad
        before = len(calls)
        with pytest.raises(ValidationError, match=where):
            a.solve(g.G, wt, **broken)
        assert all(answer is None for _, answer in calls[before:])
        s = a.solve(g.G, wt, **args)
        assert calls[-1][1] is s
        # the same optimum, to the solver's tolerance (a cold and a warm solve of it)
        assert np.allclose(s.x, ref, rtol=0, atol=1e-6 * (1 + np.abs(ref).max()))
        assert s.check() is s
