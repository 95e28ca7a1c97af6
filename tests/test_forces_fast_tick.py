"""The fast backend's one-call tick in its CPython extension (``fast_tick.c``) against the
same tick from Python (option ``tick_extension=False``): bit for bit the same solution on
every kind of tick -- each objective, torque limits, given and default inputs, every force
band, a new ``G`` every tick, non-contiguous arrays, input it declines -- and the same
state shared with the backend's other paths (the ``G`` in the buffer, the warm start)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from gforce._cbuild import BuildError
from gforce.errors import GforceError, ValidationError
from gforce.forces import ForceAllocator, ForceProblem
from gforce.grasp import Grasp

fast = pytest.importorskip("gforce.forces.fast")
if not fast.library_available():       # pragma: no cover - no compiler and nothing cached
    pytest.skip("the fast backend's library cannot be built here", allow_module_level=True)
if fast._tick_module() is None:        # pragma: no cover - no Python headers
    pytest.skip("the tick extension cannot be built here", allow_module_level=True)

PROBLEMS = {
    "track": {"squeeze": 1.5},
    "min_norm": {},
    "max_margin": {"budget": 40.0},
    "min_max_normal": {},
    "track_limits": {"squeeze": 1.5, "tau_min": -3.0, "tau_max": 3.0},
    "min_norm_fmax": {"f_max": 30.0},
}


def _grasp(seed: int) -> Grasp:
    rng = np.random.default_rng(seed)
    while True:
        P = rng.normal(size=(4, 3))
        P /= np.linalg.norm(P, axis=1)[:, None]
        g = Grasp.from_contacts(P, P, "point", mu=0.8)
        if np.linalg.matrix_rank(g.G) == 6:
            return g


def _problem(name: str, g: Grasp) -> ForceProblem:
    return ForceProblem.from_grasp(g, name.split("_limits")[0].split("_fmax")[0],
                                   **PROBLEMS[name])


def _same(a, b) -> None:
    """Two solutions equal in every field, bit for bit (NaN-free numbers)."""
    assert type(a) is type(b)
    assert np.array_equal(a.x, b.x)
    for name in ("iterations", "backend", "solver_status", "status", "tolerance", "aux",
                 "residuals"):
        assert getattr(a, name) == getattr(b, name), name
    assert np.array_equal(a.cone_margins, b.cone_margins)
    assert np.array_equal(a.tau, b.tau)
    for name in ("G", "w", "J_h", "x_ref", "tau0"):
        u, v = getattr(a.tick, name), getattr(b.tick, name)
        assert (u is None) == (v is None), name
        if u is not None:
            assert np.array_equal(u, v), name
    assert a.tick.G.flags.writeable is False and a.tick.J_h.flags.writeable is False
    assert a.objective == b.objective


def _pair(name: str, seed: int):
    g = _grasp(seed)
    p = _problem(name, g)
    return g, p, ForceAllocator(p, "fast", tick_extension=True), \
        ForceAllocator(p, "fast", tick_extension=False)


def _outcome(alloc, *args, **kw):
    try:
        return alloc.solve(*args, **kw)
    except GforceError as exc:
        return exc


@pytest.mark.parametrize("name", list(PROBLEMS))
@pytest.mark.parametrize("seed", [1, 2])
def test_the_extension_tick_is_the_python_tick_bit_for_bit(name, seed):
    """Random ticks of every kind through both allocators, in the same order: the same
    solution (or the same error) every tick."""
    g, p, ext, py = _pair(name, seed)
    n, m = p.J_h.shape
    rng = np.random.default_rng(seed)
    Gp = np.linalg.pinv(g.G)
    track = p.objective == "track"
    answered = 0
    for t in range(60):
        X = np.zeros(n)
        X[2::3] = rng.uniform(2.0, 4.0, n // 3)
        X[0::3], X[1::3] = rng.uniform(-0.5, 0.5, (2, n // 3))
        scale = rng.choice([1.0, 1.0, 1.0, 1e-3, 2.0 ** -9, 300.0, 3e4, 1e7])
        G = g.G * (1 + 1e-3 * (t % 7)) if t % 3 else g.G
        w = (G @ X) * scale
        kw = {}
        if rng.random() < 0.5:
            J = p.J_h + 0.05 * rng.normal(size=(n, m))
            kw["J_h"] = np.asfortranarray(J) if t % 5 == 0 else J
        if rng.random() < 0.5:
            kw["tau0"] = 0.1 * rng.normal(size=m)
        if track and rng.random() < 0.5:
            kw["x_ref"] = (Gp @ w) * (1 + 0.01 * t)
        if t % 11 == 0:
            G = np.asfortranarray(G)            # non-contiguous: copied, still answered
        a, b = _outcome(ext, G, w, **kw), _outcome(py, G, w, **kw)
        if isinstance(a, Exception):
            assert type(a) is type(b) and str(a) == str(b)
            continue
        _same(a, b)
        answered += a._lazy is not None if "_lazy" in a.__dict__ else 0
    assert answered >= 20, "the fused tick hardly ever answered"


def test_declined_input_takes_the_ordinary_path_with_the_same_answer():
    """Lists, float32, wrong shapes and non-finite numbers: the extension declines them and
    the ordinary path answers or names the argument, as without the fused tick."""
    g, p, ext, py = _pair("track", 3)
    plain = ForceAllocator(p, "fast")
    plain._fused = None
    w = g.G @ np.tile([0.1, -0.2, 3.0], 4)
    for args, kw in (((g.G.tolist(), w), {}), ((g.G, w.astype(np.float32)), {}),
                     ((g.G, w.tolist()), {}), ((g.G, w), {"x_ref": np.ones((12, 1))}),
                     ((g.G, w), {"tau0": np.zeros(p.J_h.shape[1]).tolist()})):
        a, r = _outcome(ext, *args, **kw), _outcome(plain, *args, **kw)
        if isinstance(r, Exception):                # (12, 1) x_ref: a ShapeError
            assert type(a) is type(r) and str(a) == str(r)
            continue
        assert "_lazy" not in a.__dict__            # the ordinary path's solution
        assert np.allclose(a.x, r.x, rtol=0, atol=1e-9)
    for bad in ("G", "w", "J_h", "tau0", "x_ref"):
        args = {"G": g.G.copy(), "w": w.copy(), "J_h": p.J_h.copy(),
                "tau0": np.zeros(p.J_h.shape[1]), "x_ref": np.linalg.pinv(g.G) @ w}
        args[bad].flat[1] = np.nan
        with pytest.raises(ValidationError) as e1:
            ext.solve(**args)
        with pytest.raises(ValidationError) as e2:
            plain.solve(**args)
        assert str(e1.value) == str(e2.value) and bad in str(e1.value)
        _same(ext.solve(g.G, w), py.solve(g.G, w))     # and the next tick is fused again


def test_the_buffer_state_is_shared_with_the_ordinary_path_and_the_batch():
    """A tick of the ordinary path or a batch overwrites the buffer's G: the next fused
    tick with the earlier G writes it again (not a stale cache)."""
    g, p, ext, py = _pair("min_norm", 4)
    plain = ForceAllocator(p, "fast")
    plain._fused = None
    X = np.tile([0.2, -0.1, 3.0], 4)
    G1, G2 = g.G, g.G * 1.01
    for step in range(6):
        for alloc in (ext, py):
            if step % 3 == 1:
                alloc.solve(G2.tolist(), (G2 @ X).tolist())     # ordinary path: G2
            elif step % 3 == 2:
                alloc.solve_many(G2, np.tile(G2 @ X, (3, 1)))    # the batch: G2
        s = ext.solve(G1, G1 @ X)
        _same(s, py.solve(G1, G1 @ X))
        assert "_lazy" in s.__dict__
        # a stale G2 in the buffer would miss G1 x = w by ~1 %, and C's own check with it
        assert np.abs(G1 @ s.x - G1 @ X).max() <= 1e-9
        assert np.allclose(s.x, plain.solve(G1, G1 @ X).x, rtol=0, atol=1e-6)


def test_a_build_failure_warns_once_and_ticks_from_python(monkeypatch):
    """No Python headers (any build failure): one RuntimeWarning, then the Python tick."""
    tries = []

    def broken(*args):
        tries.append(args)
        raise BuildError("fast_tick: Python.h: No such file or directory")

    monkeypatch.setattr(fast, "_TICK", None)
    monkeypatch.setattr(fast, "_TICK_WARNED", False)
    monkeypatch.setattr(fast, "_build_tick_module", broken)
    g = _grasp(5)
    p = _problem("track", g)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        a = ForceAllocator(p, "fast")
        b = ForceAllocator(p, "fast")
    msgs = [str(c.message) for c in caught if issubclass(c.category, RuntimeWarning)]
    assert len(msgs) == 1 and "Python.h" in msgs[0] and "from Python" in msgs[0]
    assert len(tries) == 1                  # not compiled again for the second allocator
    w = g.G @ np.tile([0.1, 0.2, 3.0], 4)
    s = a.solve(g.G, w)
    assert "_lazy" in s.__dict__ and s.wrench_residual <= 1e-9
    _same(s, b.solve(g.G, w))


def test_the_option_is_checked():
    g = _grasp(6)
    with pytest.raises(ValidationError, match="tick_extension"):
        ForceAllocator(_problem("track", g), "fast", tick_extension="yes")


@pytest.mark.parametrize("extension", [True, False])
@pytest.mark.parametrize("name", ["min_norm", "track", "max_margin"])
def test_reset_warm_start_makes_the_next_tick_a_first_tick(name, extension):
    """After ``reset_warm_start`` the next tick is solved as by a new allocator: the same
    iterations and the same x, bit for bit (the fast backend's last active set and
    interior-point warm start are forgotten too)."""
    g = _grasp(7)
    p = _problem(name, g)
    X = np.tile([0.2, -0.1, 3.0], 4)
    a = ForceAllocator(p, "fast", tick_extension=extension)
    for t in range(5):
        a.solve(g.G, g.G @ (X * (1 + 0.05 * t)))
    w = g.G @ (X * 1.3)
    warm = ForceAllocator(p, "fast", tick_extension=extension)
    for t in range(5):
        warm.solve(g.G, g.G @ (X * (1 + 0.05 * t)))
    a.reset_warm_start()
    first, fresh, kept = a.solve(g.G, w), ForceAllocator(p, "fast").solve(g.G, w), \
        warm.solve(g.G, w)
    assert first.iterations == fresh.iterations and np.array_equal(first.x, fresh.x)
    if name != "track":                           # (track's tick: stage 0, 1 iteration)
        assert kept.iterations < fresh.iterations     # not reset: the warm start is used
    ForceAllocator(p, "clarabel").reset_warm_start()      # every backend takes the call
