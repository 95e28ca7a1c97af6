"""Tests of the ``codegen`` force-allocation backend (gforce/forces/codegen.py).

Every compiled structure goes to one module-scoped temporary cache, so each
structure is compiled once per session (~1 s each).
"""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from gforce.errors import (
    BackendError,
    CompilerUnavailable,
    InfeasibleWrench,
    NonFiniteError,
    ShapeError,
    SolverError,
    ValidationError,
)
from gforce.forces import ForceAllocator, ForceProblem, available_backends
from gforce.forces import codegen as cg
from gforce.forces.certificate import support
from gforce.grasp import Grasp

pytestmark = [
    pytest.mark.skipif(
        not any(shutil.which(c) for c in ("cc", "gcc", "clang")) and not os.environ.get("CC"),
        reason="no C compiler"),
    # a tick handed over to clarabel warns once per backend; asserted where it matters
    pytest.mark.filterwarnings("ignore:codegen. the compiled solver gave no verdict"),
]

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("codegen-cache")


def ring_grasp(k: int, model: str = "point", mu: float = 0.6, seed: int = 0) -> Grasp:
    """k contacts around a 5 cm object, outward normals, slightly out of plane."""
    rng = np.random.default_rng(seed)
    th = np.linspace(0, 2 * np.pi, k, endpoint=False) + 0.1 * rng.normal(size=k)
    pts = np.c_[np.cos(th), np.sin(th), 0.3 * rng.normal(size=k)] * 0.05
    return Grasp.from_contacts(pts, pts, model, mu, gamma=0.01 if model == "soft" else None)


def wrenches(count: int, seed: int, force: float = 2.0, moment: float = 0.02) -> list:
    rng = np.random.default_rng(seed)
    return [np.r_[force * rng.normal(size=3), moment * rng.normal(size=3)]
            for _ in range(count)]


def pair(problem: ForceProblem, cache: Path, **codegen_options):
    """A codegen allocator and a clarabel one with Clarabel's tolerances at 1e-10."""
    a = ForceAllocator(problem, "codegen", cache_dir=cache, **codegen_options)
    c = ForceAllocator(problem, "clarabel")
    st = c.backend.settings
    st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = 1e-10
    return a, c


# Why x is compared to 1e-5 (relative): Clarabel returns points that leave the cones by up
# to its feasibility tolerance (1e-10..1e-11 N measured here), while the codegen iterates
# stay strictly inside.  Where a contact's optimum lies on its cone's boundary the optimal x
# moves like the square root of such a violation, so the two x can differ by ~1e-6 of |x|
# although the objectives agree to ~1e-10 (1e-6 asserted: a solve that stalls on
# numerical trouble is accepted at the reduced tolerance, "almost_solved").
X_RTOL = 1e-5
OBJ_RTOL = 1e-6


def _both(a: ForceAllocator, c: ForceAllocator, G, w):
    """Solutions of both, or None for both if clarabel says the wrench is infeasible."""
    try:
        sc = c.solve(G, w)
    except InfeasibleWrench:
        with pytest.raises(InfeasibleWrench):
            a.solve(G, w)
        return None, None
    return a.solve(G, w), sc


# -- agreement with the clarabel backend ---------------------------------------------------

@pytest.mark.parametrize("model,k,objective,opts", [
    ("point", 4, "track", {"squeeze": 3.0}),
    ("point", 3, "min_norm", {}),
    ("soft", 3, "track", {"squeeze": 2.0}),
    ("point", 4, "track", {"squeeze": 3.0, "f_min": 0.5, "f_max": 15.0}),
    ("point", 4, "track", {"squeeze": 2.0, "edges": 4, "safety": 0.8}),
    ("point", 6, "track", {"squeeze": 2.0, "margin": 0.2}),
])
def test_strictly_convex_objectives_agree_with_clarabel(cache, model, k, objective, opts):
    g = ring_grasp(k, model)
    p = ForceProblem.from_grasp(g, objective, **opts)
    a, c = pair(p, cache)
    solved = 0
    for w in wrenches(30, seed=k):
        sa, sc = _both(a, c, g.G, w)
        if sa is None or sc.solver_status != "Solved":     # compare with full accuracy only
            continue
        solved += 1
        scale = max(1.0, float(np.max(np.abs(sc.x))))
        assert np.max(np.abs(sa.x - sc.x)) <= X_RTOL * scale, (w, sa.x, sc.x)
        assert abs(sa.objective - sc.objective) <= OBJ_RTOL * max(1.0, abs(sc.objective))
        assert sa.min_margin >= p.margin - 1e-9          # inside the (margin-shifted) cones
        assert sa.backend == "codegen" and sa.wrench_residual <= 1e-8 * (1 + np.abs(w).max())
    assert solved >= 20


@pytest.mark.parametrize("model,objective,opts", [
    ("point", "max_margin", {"budget": 40.0}),
    ("soft", "max_margin", {"budget": 30.0, "f_max": 12.0}),
    ("point", "min_max_normal", {}),
])
def test_lp_like_objectives_agree_with_clarabel(cache, model, objective, opts):
    """``x`` need not be unique here: compare the objective (and admissibility)."""
    g = ring_grasp(4, model)
    p = ForceProblem.from_grasp(g, objective, **opts)
    a, c = pair(p, cache)
    solved = 0
    for w in wrenches(25, seed=7):
        sa, sc = _both(a, c, g.G, w)
        if sa is None:
            continue
        solved += 1
        assert abs(sa.objective - sc.objective) <= OBJ_RTOL * max(1.0, abs(sc.objective))
        assert sa.max_residual <= sa.tolerance
    assert solved >= 15


def test_hand_jacobian_range_and_torque_limits(cache):
    """A hand with fewer joints than force components: x in R(J_h) and torque limits."""
    g0 = ring_grasp(3)
    rng = np.random.default_rng(4)
    J = rng.normal(size=(g0.n, 8))
    g = g0.with_hand_jacobian(J)
    p = ForceProblem.from_grasp(g, "track", squeeze=2.0, tau_min=-4.0, tau_max=4.0,
                                f_max=20.0)
    assert p.n_range == g.n - 8
    a, c = pair(p, cache)
    solved = active = 0
    for i, w in enumerate(wrenches(20, seed=11, force=0.5)):
        Ji = J + 0.05 * np.random.default_rng(i).normal(size=J.shape)
        tau0 = 0.3 * np.random.default_rng(100 + i).normal(size=8)
        try:
            sc = c.solve(g.G, w, J_h=Ji, tau0=tau0)
        except InfeasibleWrench:
            with pytest.raises(InfeasibleWrench):
                a.solve(g.G, w, J_h=Ji, tau0=tau0)
            continue
        sa = a.solve(g.G, w, J_h=Ji, tau0=tau0)
        solved += 1
        assert np.max(np.abs(sa.x - sc.x)) <= X_RTOL * max(1.0, float(np.max(np.abs(sc.x))))
        assert abs(sa.objective - sc.objective) <= OBJ_RTOL * max(1.0, abs(sc.objective))
        assert sa.residuals["range"] <= 1e-8 and sa.residuals["torque"] <= 1e-8
        active += bool(np.max(np.abs(sa.tau)) > 4.0 - 1e-6)
    assert solved >= 5 and active >= 3                  # the torque limits do bind


def test_only_numbers_change_per_tick(cache):
    """The data buffer is the only thing written per tick; the library is shared."""
    g = ring_grasp(4)
    p1 = ForceProblem.from_grasp(g, "track", squeeze=3.0)
    p2 = ForceProblem.from_grasp(ring_grasp(4, mu=0.3, seed=5), "min_norm")
    a1 = ForceAllocator(p1, "codegen", cache_dir=cache)
    a2 = ForceAllocator(p2, "codegen", cache_dir=cache)
    # same dimensions and cones -> the same compiled library, separate workspaces
    assert a1.backend.build.key == a2.backend.build.key
    lib, data = a1.backend.solver.lib, a1.backend.solver._data
    for w in wrenches(5, seed=2, force=0.5):
        a1.solve(g.G, w)
        assert a1.backend.solver.lib is lib and a1.backend.solver._data is data


# -- infeasibility -------------------------------------------------------------------------

def test_infeasible_wrench_has_a_separating_certificate(cache):
    g = ring_grasp(4)
    p = ForceProblem.from_grasp(g, "track", squeeze=1.0, f_max=2.0)
    a = ForceAllocator(p, "codegen", cache_dir=cache)
    w = np.array([0.0, 0.0, -30.0, 0.0, 0.0, 0.0])     # far more than 4 x 2 N can hold
    with warnings.catch_warnings(record=True) as handed_over:
        warnings.simplefilter("always")
        with pytest.raises(InfeasibleWrench) as info:
            a.solve(g.G, w)
    e = info.value
    y = e.certificate
    assert abs(np.linalg.norm(y) - 1) < 1e-9
    sigma, _ = support(p, p.tick(g.G, w), y, None)     # recomputed independently
    assert float(y @ w) > sigma + 1e-6 and abs(sigma - e.support) < 1e-6
    # the message names the backend that proved it: codegen, or clarabel (with a warning)
    # when the compiled solver stopped without a verdict and handed the tick over
    ran = "clarabel" if handed_over else "codegen"
    assert f"backend {ran!r}" in str(e) and e.contacts


def test_unresistible_moment_two_point_contacts(cache):
    """Two point contacts cannot resist a moment about the line joining them."""
    g = Grasp.from_contacts([[0.05, 0, 0], [-0.05, 0, 0]], [[1, 0, 0], [-1, 0, 0]],
                            "point", 0.5)
    p = ForceProblem.from_grasp(g, "track", squeeze=1.0)
    a = ForceAllocator(p, "codegen", cache_dir=cache)
    w = np.array([0.0, 0.0, -0.5, 0.1, 0.0, 0.0])      # m_x about the contact axis
    with pytest.raises(InfeasibleWrench) as info:
        a.solve(g.G, w)
    y = info.value.certificate
    assert float(y @ w) > info.value.support
    assert a.solve(g.G, [0, 0, -0.5, 0, 0, 0]).wrench_residual < 1e-9   # still solves


@pytest.mark.parametrize("objective,opts", [
    ("track", {"squeeze": 2.0}), ("min_norm", {}), ("max_margin", {"budget": 6.0}),
    ("min_max_normal", {})])
def test_two_point_contacts_solve_on_independent_rows(cache, objective, opts):
    """rank G = 5 < 6: the solver is compiled for 5 independent rows U_r^T G x = U_r^T w,
    agrees with clarabel along a moving trajectory, and rarely needs the fallback."""
    rng = np.random.default_rng(11)
    base = np.array([[0.05, 0.0, 0.0], [-0.05, 0.0, 0.0]])
    p = ForceProblem.from_grasp(Grasp.from_contacts(base, base, "point", 0.6), objective,
                                **opts)
    assert p.G_rank == 5
    a, c = pair(p, cache)
    assert a.backend.solver.n_eq == 5
    fallbacks = 0
    for i in range(40):
        P = base + 0.01 * np.array([[np.sin(0.1 * i), np.cos(0.2 * i), 0.3],
                                    [-0.5, np.sin(0.3 * i), np.cos(0.1 * i)]])
        g = Grasp.from_contacts(P, P, "point", 0.6)
        x = np.zeros(6)
        x[[2, 5]] = 1.0 + 0.5 * rng.uniform(size=2)
        x[[0, 1, 3, 4]] = 0.2 * rng.uniform(-1, 1, size=4)
        sa, sc = a.solve(g.G, g.G @ x), c.solve(g.G, g.G @ x)
        fallbacks += "-> clarabel" in sa.solver_status
        assert sa.wrench_residual <= 1e-9
        assert sa.objective == pytest.approx(sc.objective, rel=OBJ_RTOL, abs=1e-8)
        if objective in ("track", "min_norm"):
            np.testing.assert_allclose(sa.x, sc.x, rtol=X_RTOL, atol=1e-7)
    assert fallbacks <= 2


def test_two_point_contacts_certificates_map_back_from_the_reduced_rows(cache):
    """Infeasible within R(G) (the C solver's Farkas certificate, mapped back through U_r)
    and outside R(G) (the moment about the contact axis): both certificates separate."""
    g = Grasp.from_contacts([[0.05, 0, 0], [-0.05, 0, 0]], [[1, 0, 0], [-1, 0, 0]],
                            "point", 0.5)
    p = ForceProblem.from_grasp(g, "track", squeeze=1.0, f_max=2.0)
    a = ForceAllocator(p, "codegen", cache_dir=cache, fallback=False)
    assert a.backend.solver.n_eq == 5
    w_cone = np.array([0.0, 0.0, -8.0, 0.0, 0.0, 0.0])     # more than 2 x 2 x 0.5 N
    raw = a.backend.solve(p.tick(g.G, w_cone))
    assert raw.solver_status == "primal_infeasible" and raw.dual_wrench.shape == (6,)
    for w, source in ((w_cone, "from the dual"),
                      (np.array([0.0, 0.0, -0.5, 0.1, 0.0, 0.0]), "")):   # m_x about the axis
        with pytest.raises(InfeasibleWrench) as info:
            a.solve(g.G, w)
        assert source in str(info.value)
        y = info.value.certificate
        sigma, _ = support(p, p.tick(g.G, w), y, None)
        assert float(y @ w) > sigma + 1e-6


def test_a_stop_without_verdict_returns_the_best_iterate(cache):
    """With a tight iteration limit the solver hands back its best iterate: the reported
    relative residual/gap measure never grows when more iterations are allowed."""
    g = ring_grasp(4)
    p = ForceProblem.from_grasp(g, "max_margin", budget=12.0)
    a = ForceAllocator(p, "codegen", cache_dir=cache, fallback=False)
    S = a.backend.solver
    tick = p.tick(g.G, wrenches(1, seed=5, force=0.5, moment=0.005)[0])

    def measure():
        i = S.info
        nb = max(np.abs(S.b).max(), np.abs(S.h).max())
        sc = max(1.0, min(abs(i[2]), abs(i[3])))
        return max(i[4] / (1 + nb), i[5] / (1 + np.abs(S.q).max()), i[6] / sc,
                   abs(i[2] - i[3]) / sc)

    prev = np.inf
    for it in range(1, 16):
        S.set_tolerances(1e-15, it)
        a.backend.solve(tick)
        m = measure()
        assert m <= prev * (1 + 1e-12)
        prev = m
    assert prev <= 1e-8


# -- failures and fallback -----------------------------------------------------------------

def test_fallback_and_failure(cache):
    """A tick the compiled solver hands over says so: backend, status, one warning."""
    g = ring_grasp(4)
    p = ForceProblem.from_grasp(g, "track", squeeze=3.0)
    w, w2 = wrenches(2, seed=3)
    a = ForceAllocator(p, "codegen", cache_dir=cache, max_iter=2)
    with pytest.warns(RuntimeWarning, match="the clarabel backend solved it"):
        sol = a.solve(g.G, w)
    assert sol.solver_status.startswith("codegen max_iterations -> clarabel")
    assert sol.backend == "clarabel"
    with warnings.catch_warnings():
        warnings.simplefilter("error")                  # once per backend instance
        assert a.solve(g.G, w2).backend == "clarabel"
        assert ForceAllocator(p, "codegen", cache_dir=cache).solve(g.G, w).backend == "codegen"
    b = ForceAllocator(p, "codegen", cache_dir=cache, max_iter=2, fallback=False)
    with pytest.raises(SolverError) as info:
        b.solve(g.G, w)
    assert info.value.status == "max_iterations" and info.value.solver == "codegen"


# -- cache -----------------------------------------------------------------------------------

def test_cache_reused_across_processes(cache):
    g = ring_grasp(5)
    p = ForceProblem.from_grasp(g, "track", squeeze=2.0)
    a = ForceAllocator(p, "codegen", cache_dir=cache)
    here = a.backend.build
    assert here.library.exists() and (here.library.parent / "build.json").exists()
    code = (
        "import sys, numpy as np\n"
        "from gforce.grasp import Grasp\n"
        "from gforce.forces import ForceProblem, ForceAllocator\n"
        "k = 5\n"
        "rng = np.random.default_rng(0)\n"
        "th = np.linspace(0, 2*np.pi, k, endpoint=False) + 0.1*rng.normal(size=k)\n"
        "pts = np.c_[np.cos(th), np.sin(th), 0.3*rng.normal(size=k)] * 0.05\n"
        "g = Grasp.from_contacts(pts, pts, 'point', 0.6)\n"
        "p = ForceProblem.from_grasp(g, 'track', squeeze=2.0)\n"
        "a = ForceAllocator(p, 'codegen', cache_dir=sys.argv[1])\n"
        "s = a.solve(g.G, [0, 0, -1.0, 0, 0, 0])\n"
        "print(a.backend.build.compiled, a.backend.build.key, s.status)\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, "-c", code, str(cache)], capture_output=True,
                         text=True, env=env, timeout=120, check=True).stdout.split()
    assert out == ["False", here.key, "optimal"]


def test_corrupt_cache_entry_is_rebuilt(tmp_path):
    blocks = (("nonneg", 2),)
    key = cg.structure_key(cg.c_source(2, 1, blocks))
    bad = tmp_path / key
    bad.mkdir()
    (bad / "libgforce_codegen.so").write_bytes(b"not a library")   # e.g. a crashed copy
    (bad / "build.json").write_text("{}")
    S = cg.CompiledSolver(2, 1, blocks, cache_dir=tmp_path)
    assert S.build.compiled and S.build.key == key
    S.P[:] = np.eye(2)
    S.A[:] = [[1.0, 1.0]]
    S.b[:] = [1.0]
    S.G[:] = -np.eye(2)
    assert S.solve() == "solved" and np.allclose(S.x, 0.5)
    assert cg.CompiledSolver(2, 1, blocks, cache_dir=tmp_path).build.compiled is False


def test_concurrent_builders_share_one_entry(tmp_path):
    results, errors = [], []

    def build():
        try:
            results.append(cg.CompiledSolver(3, 1, (("soc", 3),), cache_dir=tmp_path).build)
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=build) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len({b.key for b in results}) == 1
    entries = [q for q in tmp_path.iterdir() if not q.name.startswith(".")]
    assert len(entries) == 1 and not [q for q in tmp_path.iterdir() if ".tmp-" in q.name]


def test_cache_root_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("GFORCE_CACHE_DIR", str(tmp_path))
    assert cg.cache_root() == tmp_path / "codegen"
    monkeypatch.delenv("GFORCE_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cg.cache_root() == tmp_path / "xdg" / "gforce" / "codegen"
    assert cg.cache_root(tmp_path / "x") == tmp_path / "x"


# -- packaging -------------------------------------------------------------------------------

@pytest.mark.slow
def test_the_built_wheel_ships_the_c_solver(tmp_path):
    """A non-editable wheel contains codegen_solver.c, and the installed copy compiles from it."""
    from wheel_helpers import installed_wheel, run_installed

    names, site = installed_wheel(tmp_path)
    assert "gforce/forces/codegen_solver.c" in names
    code = ("import sys, numpy as np\n"
            "import gforce.forces.codegen as cg\n"
            "S = cg.CompiledSolver(2, 1, (('nonneg', 2),), cache_dir=sys.argv[1])\n"
            "S.P[:] = np.eye(2); S.A[:] = [[1.0, 1.0]]; S.b[:] = [1.0]; S.G[:] = -np.eye(2)\n"
            "print(cg.__file__, S.solve(), np.round(S.x, 9).tolist())\n")
    out = run_installed(site, code, str(tmp_path / "cache")).split(maxsplit=1)
    assert out[1].strip() == "solved [0.5, 0.5]"


# -- no compiler -----------------------------------------------------------------------------

def test_no_compiler_on_path(monkeypatch, tmp_path):
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))          # an empty directory
    p = ForceProblem.from_grasp(ring_grasp(3), "track")
    with pytest.raises(CompilerUnavailable, match="apt-get install gcc.*backend='clarabel'"):
        ForceAllocator(p, "codegen", cache_dir=tmp_path)


@pytest.mark.parametrize("cc", ["/nonexistent/cc", "false"])
def test_broken_cc(monkeypatch, tmp_path, cc):
    monkeypatch.setenv("CC", cc)
    monkeypatch.setenv("GFORCE_CACHE_DIR", str(tmp_path))     # an empty default cache
    with pytest.raises(CompilerUnavailable) as info:
        cg.CodegenBackend.available()
    assert "C compiler" in str(info.value)


def _script(path: Path, body: str, mode: int = 0o755) -> Path:
    """A fake compiler: a shell script."""
    path.write_text("#!/bin/sh\n" + body)
    path.chmod(mode)
    return path


def test_a_cached_library_loads_without_a_compiler(cache, monkeypatch, tmp_path):
    """issue reproducer: a populated cache, no compiler on PATH -> it loads and solves."""
    g = ring_grasp(3)
    p = ForceProblem.from_grasp(g, "track", squeeze=2.0)
    key = ForceAllocator(p, "codegen", cache_dir=cache).backend.build.key   # built or cached
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))                # an empty directory
    with pytest.raises(CompilerUnavailable):
        cg.find_compiler()
    a = ForceAllocator(p, "codegen", cache_dir=cache)
    assert not a.backend.build.compiled and a.backend.build.key == key
    assert a.backend.build.compiler                          # from the entry's build.json
    s = a.solve(g.G, [0, 0, -1.0, 0, 0, 0])
    assert s.backend == "codegen" and s.wrench_residual < 1e-9
    monkeypatch.setenv("CC", str(_script(tmp_path / "cc", "exit 1\n")))   # a broken CC
    assert not ForceAllocator(p, "codegen", cache_dir=cache).backend.build.compiled


def test_available_without_a_compiler_when_the_default_cache_has_structures(
        cache, monkeypatch, tmp_path):
    """available() asks for a compiler only when nothing is cached; an entry copied into a
    fresh default cache (another user's, say) is loaded from there."""
    g = ring_grasp(3)
    p = ForceProblem.from_grasp(g, "track", squeeze=2.0)
    entry = ForceAllocator(p, "codegen", cache_dir=cache).backend.build.library.parent
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path / "bin"))
    monkeypatch.setenv("GFORCE_CACHE_DIR", str(tmp_path / "shared"))
    with pytest.raises(CompilerUnavailable, match="apt-get install gcc"):
        cg.CodegenBackend.available()
    assert "codegen" not in available_backends()
    shutil.copytree(entry, tmp_path / "shared" / "codegen" / entry.name)
    cg.CodegenBackend.available()
    assert "codegen" in available_backends()
    a = ForceAllocator(p, "codegen")
    assert a.backend.build.library.parent == tmp_path / "shared" / "codegen" / entry.name
    assert a.solve(g.G, [0, 0, -1.0, 0, 0, 0]).status == "optimal"
    with pytest.raises(CompilerUnavailable):                 # an uncached structure
        ForceAllocator(ForceProblem.from_grasp(ring_grasp(7), "track"), "codegen")


# a structure compiled by no other test, so every build below is a cache miss
FRESH = (3, 2, (("nonneg", 1), ("soc", 3)))


@pytest.mark.parametrize("kind", ["missing", "not_executable", "bad_interpreter", "exit",
                                  "timeout"])
def test_every_build_failure_is_a_backend_error(monkeypatch, tmp_path, kind):
    """issue reproducers: no raw FileNotFoundError / PermissionError / TimeoutExpired; the
    compiler's stderr tail in the message; no temporary directory left behind."""
    cc = tmp_path / "fake-cc"
    timeout = 300.0
    if kind == "not_executable":
        _script(cc, "exec cc \"$@\"\n", mode=0o644)
    elif kind == "bad_interpreter":                         # executable, but exec fails
        cc.write_text("#!/nonexistent/interpreter\n")
        cc.chmod(0o755)
    elif kind == "exit":
        _script(cc, "i=0; while [ $i -lt 400 ]; do echo \"note: line $i\" >&2; "
                    "i=$((i+1)); done\necho 'fake-cc: error: the disk is on fire' >&2\n"
                    "exit 3\n")
    elif kind == "timeout":
        _script(cc, "sleep 30\n")
        timeout = 0.5
    monkeypatch.setenv("CC", str(cc))
    root = tmp_path / "cache"
    t0 = time.perf_counter()
    with pytest.raises(BackendError) as info:
        cg.CompiledSolver(*FRESH, cache_dir=root, compile_timeout=timeout)
    e = info.value
    if kind in ("missing", "not_executable"):
        assert isinstance(e, CompilerUnavailable) and "not an executable" in str(e)
    elif kind == "bad_interpreter":
        assert isinstance(e, CompilerUnavailable) and "cannot be executed" in str(e)
    elif kind == "exit":
        assert isinstance(e, cg.BuildError) and e.reason == "exit" and e.returncode == 3
        assert str(e).endswith("the disk is on fire") and "note: line 399" in e.stderr
        assert len(str(e)) < 3000                           # the tail, not all of it
    else:
        assert isinstance(e, cg.BuildError) and e.reason == "timeout"
        assert "did not finish within 0.5 s" in str(e) and time.perf_counter() - t0 < 20
    assert not [q for q in root.iterdir() if ".tmp-" in q.name] if root.exists() else True


def test_a_failed_build_through_the_allocator(monkeypatch, tmp_path):
    monkeypatch.setenv("CC", str(_script(tmp_path / "cc", "echo 'cc: out of memory' >&2\n"
                                                          "exit 1\n")))
    p = ForceProblem.from_grasp(ring_grasp(9), "track")
    with pytest.raises(cg.BuildError, match="out of memory"):
        ForceAllocator(p, "codegen", cache_dir=tmp_path / "cache")
    with pytest.raises(ValidationError, match="compile_timeout"):
        ForceAllocator(p, "codegen", cache_dir=tmp_path / "cache", compile_timeout=-1)


@pytest.mark.parametrize("umask,dmode,fmode", [(0o027, 0o750, 0o640), (0o022, 0o755, 0o644),
                                               (0o002, 0o775, 0o664)])
def test_cache_entries_follow_the_umask(tmp_path, umask, dmode, fmode):
    """Directories 0o777 and files 0o666 less the umask: umask 027 gives a group-readable
    0o750 / 0o640 entry (not the private 0o700 of a temporary directory)."""
    old = os.umask(umask)
    try:
        S = cg.CompiledSolver(2, 1, (("nonneg", 2),), cache_dir=tmp_path / "c")
    finally:
        os.umask(old)
    entry = S.build.library.parent
    assert S.build.compiled
    for d in (tmp_path / "c", entry):
        assert stat.S_IMODE(d.stat().st_mode) == dmode, d
    for f in ("build.json", "libgforce_codegen.c"):
        assert stat.S_IMODE((entry / f).stat().st_mode) == fmode, f
    assert stat.S_IMODE(S.build.library.stat().st_mode) & 0o777 == dmode   # rwx less umask


def test_build_library_for_another_component(tmp_path):
    """The private build module as a second compiled component would use it: its own cache
    directory, its own check of the loaded library (a failing check is a BuildError)."""
    import ctypes

    from gforce import _cbuild

    src = "int gf_answer(void) { return 42; }\n"

    def check(lib):
        lib.gf_answer.restype = ctypes.c_int
        if lib.gf_answer() != 42:
            raise OSError("wrong answer")

    lib, info = _cbuild.build_library(src, component="kinematics", lib_name="libk.so", abi=1,
                                      cache_dir=tmp_path / "k", check=check, meta={"m": 3})
    assert info.compiled and lib.gf_answer() == 42
    assert _cbuild.cached_entries("kinematics", tmp_path / "k") == [info.library.parent]
    again = _cbuild.build_library(src, component="kinematics", lib_name="libk.so", abi=1,
                                  cache_dir=tmp_path / "k", check=check)[1]
    assert not again.compiled and again.key == info.key

    def refuse(lib):
        raise OSError("not the library I wanted")

    with pytest.raises(_cbuild.BuildError, match="not the library I wanted") as e:
        _cbuild.build_library(src + "\n", component="kinematics", lib_name="libk.so", abi=1,
                              cache_dir=tmp_path / "k", check=refuse)
    assert e.value.reason == "load"


def test_cache_key_depends_on_what_the_library_depends_on(monkeypatch):
    from gforce import _cbuild

    monkeypatch.delenv("CC", raising=False)
    src = cg.c_source(2, 1, (("nonneg", 2),))
    key = cg.structure_key(src)
    monkeypatch.setenv("CC", "/opt/another/compiler")        # the compiler: not in the key
    assert cg.structure_key(src) == key
    monkeypatch.setenv("CC", "gcc -m32")                     # its flags: in the key
    assert cg.structure_key(src) != key
    monkeypatch.delenv("CC")
    assert cg.structure_key(cg.c_source(2, 1, (("soc", 2),))) != key      # the structure
    assert _cbuild.cache_key(src, abi=cg.ABI_VERSION + 1) != key           # the C interface
    assert _cbuild.cache_key(src, abi=cg.ABI_VERSION, flags=("-O0",)) != key
    assert _cbuild.cache_key(src, abi=cg.ABI_VERSION) == key


# -- bad input -------------------------------------------------------------------------------

def test_bad_options_and_input(cache):
    g = ring_grasp(4)
    p = ForceProblem.from_grasp(g, "track", squeeze=3.0)
    with pytest.raises(ValidationError, match="unknown option"):
        ForceAllocator(p, "codegen", cache_dir=cache, warm=True)
    with pytest.raises(ValidationError, match="tol"):
        ForceAllocator(p, "codegen", cache_dir=cache, tol=-1.0)
    with pytest.raises(ValidationError, match=r"tol.*\[1e-15, 1e-3\]"):
        ForceAllocator(p, "codegen", cache_dir=cache, tol=1e-2)
    with pytest.raises(ValidationError, match="now called 'tol'"):
        ForceAllocator(p, "codegen", cache_dir=cache, solver_tol=1e-10)
    assert ForceAllocator(p, "codegen", cache_dir=cache, tol=1e-9).backend.solver.settings[1] \
        == 1e-9
    with pytest.raises(ValidationError, match="max_iter"):
        ForceAllocator(p, "codegen", cache_dir=cache, max_iter=0)
    with pytest.raises(ValidationError, match="fallback"):
        ForceAllocator(p, "codegen", cache_dir=cache, fallback="yes")
    a = ForceAllocator(p, "codegen", cache_dir=cache)
    with pytest.raises(ShapeError, match="G"):
        a.solve(g.G[:, :-1], np.zeros(6))
    w = np.zeros(6)
    w[2] = np.nan
    with pytest.raises(NonFiniteError, match="w"):
        a.solve(g.G, w)
    with pytest.raises(ValidationError, match="blocks"):
        cg.c_source(3, 1, (("psd", 3),))


def test_unwritable_cache_dir(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(cg.BackendError, match="cache directory"):
        cg.CompiledSolver(2, 1, (("nonneg", 2),), cache_dir=blocker / "sub")
