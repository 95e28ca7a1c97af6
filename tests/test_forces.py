"""Tests of gforce.forces: per-tick force allocation, its backends and certificates.

Independent references used here:
* a second conic solver (QOCO through CVXPY) for optimality;
* supports ``sup y . G x`` over the admissible set written directly in CVXPY
  in this file (not through gforce's layout) to check infeasibility certificates;
* closed-form answers for symmetric grasps.
"""

from __future__ import annotations

import math
import warnings
import zlib

import cvxpy as cp
import numpy as np
import pytest

from gforce.cones import ContactModel
from gforce.errors import (
    BackendUnavailable,
    GforceError,
    InfeasibleWrench,
    NonFiniteError,
    ShapeError,
    SingularContactGeometry,
    SolverError,
    UnknownBackend,
    ValidationError,
)
from gforce.forces import (
    BACKENDS,
    ForceAllocator,
    ForceProblem,
    allocate,
    available_backends,
    backend_class,
)
from gforce.forces.backend import FAILED, Backend, RawResult
from gforce.grasp import Grasp

# codegen hands a tick it cannot finish to clarabel and warns once per backend (the
# warning itself is tested in test_forces_codegen.py)
pytestmark = pytest.mark.filterwarnings("ignore:codegen. the compiled solver gave no verdict")

AVAILABLE = available_backends()
EXACT = [b for b in AVAILABLE if backend_class(b).exact]


# ---------------------------------------------------------------------------
# random structures and feasible numbers
# ---------------------------------------------------------------------------
STRUCTURES = {
    # name: (models per contact, planar, mu, gamma, elliptic, hand columns m or None)
    "point2": (["point"] * 2, False, 0.7, None, True, None),
    "point3": (["point"] * 3, False, 0.6, None, True, None),
    "point4": (["point"] * 4, False, 0.5, None, True, None),
    "soft3": (["soft"] * 3, False, 0.6, 0.05, True, None),
    "softprod2": (["soft"] * 2, False, 0.6, 0.05, False, None),
    "mixed3": (["frictionless", "point", "point"], False, 0.8, None, True, None),
    "planar2": (["point"] * 2, True, 0.6, None, True, None),
    "planar3": (["point", "frictionless", "point"], True, 0.5, None, True, None),
    "hand3": (["point"] * 3, False, 0.7, None, True, 7),   # n = 9 > m = 7: range rows
}


def random_grasp(rng: np.random.Generator, name: str) -> Grasp:
    models, planar, mu, gamma, elliptic, _ = STRUCTURES[name]
    k = len(models)
    dim = 2 if planar else 3
    P = rng.normal(size=(k, dim))
    P /= np.linalg.norm(P, axis=1)[:, None]
    Nrm = P + 0.3 * rng.normal(size=(k, dim))
    return Grasp.from_contacts(P, Nrm, models, mu=mu, gamma=gamma, planar=planar,
                               elliptic=elliptic)


def interior_force(rng: np.random.Generator, grasp: Grasp, frac: float = 0.5) -> np.ndarray:
    """A force strictly inside every cone: tangential part at ``frac`` of the friction limit."""
    x = np.zeros(grasp.n)
    off = grasp.offsets
    for i, c in enumerate(grasp.cones):
        fn = rng.uniform(0.5, 2.0)
        xi = np.zeros(c.dim)
        xi[c.normal_index] = fn
        m = c.model
        if m is ContactModel.POINT_WITH_FRICTION:
            a = rng.uniform(0, 2 * np.pi)
            r = frac * c.mu * fn * rng.uniform(0, 1)
            xi[:2] = r * np.cos(a), r * np.sin(a)
        elif m is ContactModel.PLANAR_POINT_WITH_FRICTION:
            xi[0] = frac * c.mu * fn * rng.uniform(-1, 1)
        elif m is ContactModel.SOFT_FINGER:
            a = rng.uniform(0, 2 * np.pi)
            r = 0.5 * frac * c.mu * fn * rng.uniform(0, 1)
            xi[:2] = r * np.cos(a), r * np.sin(a)
            xi[3] = 0.5 * frac * c.gamma * fn * rng.uniform(-1, 1)
        x[off[i]:off[i + 1]] = xi
    return x


def hand_jacobian_through(rng: np.random.Generator, x: np.ndarray, m: int) -> np.ndarray:
    """A random (n, m) J_h whose range contains ``x``."""
    J = rng.normal(size=(x.size, m)) * 0.3
    J[:, 0] = x / np.linalg.norm(x)
    return J


OPTIONS = {
    "min_norm": {},
    "track": {"squeeze": 1.0},
    "max_margin": {"budget": None},          # set per structure
    "min_max_normal": {},
}


def build(name: str, objective: str, rng: np.random.Generator, **extra):
    """(problem, grasp, first instance) for a structure and objective."""
    g = random_grasp(rng, name)
    m = STRUCTURES[name][5]
    x = interior_force(rng, g)
    if m is not None:
        g = g.with_hand_jacobian(hand_jacobian_through(rng, x, m))
    opts = dict(OPTIONS[objective])
    if objective == "max_margin":
        opts["budget"] = 2.5 * g.n_contacts
    opts.update(extra)
    return ForceProblem.from_grasp(g, objective, **opts), g, x


def instance(rng, problem, name):
    """A fresh (G, w, J_h) of the same structure, feasible by construction."""
    g = random_grasp(rng, name)
    x = interior_force(rng, g)
    m = STRUCTURES[name][5]
    J = hand_jacobian_through(rng, x, m) if m is not None else None
    return g.G, g.G @ x, J, x


# ---------------------------------------------------------------------------
# independent references (CVXPY written here, not gforce's layout)
# ---------------------------------------------------------------------------
def admissible_constraints(problem: ForceProblem, x, J=None, edges=None, tau0=None):
    """The admissible set X (everything but G x = w), written from the definitions."""
    cons = []
    off = problem.offsets
    for i, c in enumerate(problem.cones):
        xi = x[off[i]:off[i + 1]]
        fn = xi[c.normal_index] - problem.margin
        if c.model in (ContactModel.FRICTIONLESS, ContactModel.PLANAR_FRICTIONLESS):
            cons.append(fn >= 0)
        elif c.model is ContactModel.PLANAR_POINT_WITH_FRICTION:
            cons.append(cp.abs(xi[0]) <= c.mu * fn)
        elif edges is not None:
            A = c.pyramid(edges)
            e = np.zeros(c.dim)
            e[c.normal_index] = problem.margin
            cons.append(A @ xi <= A @ e)
        elif c.model is ContactModel.POINT_WITH_FRICTION:
            cons.append(cp.norm(xi[:2]) <= c.mu * fn)
        elif c.elliptic:
            cons.append(cp.norm(cp.hstack([xi[0] / c.mu, xi[1] / c.mu, xi[3] / c.gamma])) <= fn)
        else:
            cons += [cp.norm(xi[:2]) <= c.mu * fn, cp.abs(xi[3]) <= c.gamma * fn]
    fn = x[problem.normals]
    if problem.f_min is not None:
        cons.append(fn >= problem.f_min)
    if problem.f_max is not None:
        cons.append(fn <= problem.f_max)
    if problem.budget is not None:
        cons.append(cp.sum(fn) <= problem.budget)
    J = problem.J_h if J is None else J
    if problem.range_rank is not None:
        # x = J lam: the range written as a parametrisation, not as N^T x = 0
        lam = cp.Variable(J.shape[1])
        cons.append(x == J @ lam)
    if problem.has_torque_limits:
        tau = J.T @ x + (np.zeros(problem.m) if tau0 is None else tau0)
        if problem.tau_min is not None:
            cons.append(tau >= problem.tau_min)
        if problem.tau_max is not None:
            cons.append(tau <= problem.tau_max)
    return cons


def reference_support(problem, G, y, J=None, edges=None, solver="CLARABEL"):
    x = cp.Variable(problem.n)
    pr = cp.Problem(cp.Maximize((G.T @ y) @ x), admissible_constraints(problem, x, J, edges))
    pr.solve(solver=solver)
    if pr.status == cp.UNBOUNDED:
        return math.inf
    assert pr.status == cp.OPTIMAL, pr.status
    return float(pr.value)


def reference_distance(problem, G, w, J=None, edges=None):
    x = cp.Variable(problem.n)
    pr = cp.Problem(cp.Minimize(cp.norm(G @ x - w)), admissible_constraints(problem, x, J, edges))
    pr.solve(solver="QOCO")
    assert pr.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE), pr.status
    return float(pr.value)


def reference_objective(problem, G, w, J=None, x_ref=None, tau0=None):
    """The optimum by a second solver (QOCO), formulated from the definitions."""
    x = cp.Variable(problem.n)
    cons = [G @ x == w] + admissible_constraints(problem, x, J, tau0=tau0)
    W = problem.weights
    o = problem.objective
    if o == "min_norm":
        obj = 0.5 * cp.sum(cp.multiply(W, cp.square(x)))
    elif o == "track":
        obj = 0.5 * cp.sum(cp.multiply(W, cp.square(x - x_ref)))
    elif o == "max_margin":
        t = cp.Variable()
        for i, c in enumerate(problem.cones):
            xi = x[problem.offsets[i]:problem.offsets[i + 1]]
            fn = xi[c.normal_index] - problem.margin - t
            if c.model is ContactModel.POINT_WITH_FRICTION:
                cons.append(cp.norm(xi[:2]) <= c.mu * fn)
            elif c.model is ContactModel.PLANAR_POINT_WITH_FRICTION:
                cons.append(cp.abs(xi[0]) <= c.mu * fn)
            elif c.model is ContactModel.SOFT_FINGER and c.elliptic:
                cons.append(cp.norm(cp.hstack([xi[0] / c.mu, xi[1] / c.mu,
                                               xi[3] / c.gamma])) <= fn)
            elif c.model is ContactModel.SOFT_FINGER:
                cons += [cp.norm(xi[:2]) <= c.mu * fn, cp.abs(xi[3]) <= c.gamma * fn]
            else:
                cons.append(fn >= 0)
        cons.append(t >= 0)
        obj = -t
    else:
        obj = cp.max(x[problem.normals])
    pr = cp.Problem(cp.Minimize(obj), cons)
    with warnings.catch_warnings():          # QOCO at 1e-10 may flag "inaccurate"; the
        warnings.simplefilter("ignore")      # comparison below is at 1e-6
        pr.solve(solver="QOCO", abstol=1e-10, reltol=1e-10, feastol=1e-10)
    assert pr.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE), pr.status
    return float(pr.value)


def close(a, b, rtol):
    return abs(a - b) <= rtol * (1.0 + max(abs(a), abs(b)))


# ---------------------------------------------------------------------------
# the registry
# ---------------------------------------------------------------------------
def test_registry_lists_backends_and_core_ones_are_available():
    assert {"clarabel", "cvxpy", "qp", "codegen"} <= set(BACKENDS)
    assert {"clarabel", "cvxpy", "qp"} <= set(AVAILABLE)
    assert issubclass(backend_class("clarabel"), Backend)


def test_unknown_backend_lists_the_registered_names():
    g = random_grasp(np.random.default_rng(0), "point3")
    p = ForceProblem.from_grasp(g, "min_norm")
    with pytest.raises(UnknownBackend) as e:
        ForceAllocator(p, backend="gurobi-fast")
    for name in BACKENDS:
        assert name in str(e.value)
    assert isinstance(e.value, ValueError)


def test_unavailable_backend_is_reported_not_import_error(monkeypatch):
    import gforce.forces.allocator as al

    monkeypatch.setitem(al.BACKENDS, "ghost", "gforce.forces._no_such_module")
    with pytest.raises(BackendUnavailable, match="ghost"):
        backend_class("ghost")
    assert "ghost" not in available_backends()


PLUGIN = """
import numpy as np

from gforce.forces.backend import OPTIMAL, Backend, RawResult


class PinvBackend(Backend):
    name = "pinv"
    objectives = frozenset({"min_norm"})
    defaults = {"scale": 1.0}

    def solve(self, tick, warm_start=True):
        x = self.options["scale"] * (np.linalg.pinv(tick.G) @ tick.w)
        return RawResult(OPTIMAL, x=x, solver_status="lstsq")


BACKEND = PinvBackend
"""


def test_a_new_backend_is_one_file_and_one_registry_line(monkeypatch, tmp_path):
    """The base does the option check, the availability check and the objective check."""
    import gforce.forces.allocator as al

    (tmp_path / "pinv_plugin.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(al.BACKENDS, "pinv", "pinv_plugin")          # the one line
    g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.5)
    p = ForceProblem.from_grasp(g, "min_norm")
    w = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert ForceAllocator(p, "pinv").solve(g.G, w).backend == "pinv"
    assert ForceAllocator(p, "pinv", scale=2.0).backend.options == {"scale": 2.0}
    with pytest.raises(ValidationError, match="unknown option.*known: scale"):
        ForceAllocator(p, "pinv", tol=1e-3)
    with pytest.raises(ValidationError, match="does not solve 'track'"):
        ForceAllocator(ForceProblem.from_grasp(g, "track"), "pinv")

    class NeedsGhost(Backend):
        name = "needs-ghost"
        requires = ("gforce_no_such_solver",)

        def solve(self, tick, warm_start=True):
            raise AssertionError("never reached")

    with pytest.raises(BackendUnavailable, match="pip install gforce_no_such_solver"):
        NeedsGhost(p)


# ---------------------------------------------------------------------------
# agreement of the exact backends, and a second solver
# ---------------------------------------------------------------------------
AGREE_CASES = [(s, o) for s in STRUCTURES for o in ("min_norm", "track", "max_margin",
                                                      "min_max_normal")]


@pytest.mark.parametrize("structure,objective", AGREE_CASES)
def test_exact_backends_agree(structure, objective):
    """>= 200 instances in all (36 structure/objective pairs x 6 ticks), each built once."""
    rng = np.random.default_rng(zlib.crc32(f"{structure}/{objective}".encode()))
    problem, g, _ = build(structure, objective, rng)
    allocs = {b: ForceAllocator(problem, b) for b in EXACT}
    for _ in range(6):
        G, w, J, _ = instance(rng, problem, structure)
        sols = {b: a.solve(G, w, J) for b, a in allocs.items()}
        ref = sols["clarabel"]
        for b, s in sols.items():
            assert s.max_residual <= 1e-6, (b, s.residuals)
            assert close(s.objective, ref.objective, 1e-6), (b, s.objective, ref.objective)
            if objective in ("min_norm", "track"):     # strictly convex: x unique
                assert np.linalg.norm(s.x - ref.x) <= 1e-6 * (1 + np.linalg.norm(ref.x)), b


@pytest.mark.parametrize("structure", ["point3", "soft3", "planar3", "hand3", "mixed3"])
@pytest.mark.parametrize("objective", ["min_norm", "track", "max_margin", "min_max_normal"])
def test_optimum_matches_a_second_solver(structure, objective):
    rng = np.random.default_rng(7)
    problem, g, _ = build(structure, objective, rng, f_max=4.0 if objective != "max_margin"
                          else None)
    alloc = ForceAllocator(problem)
    for _ in range(2):
        G, w, J, _ = instance(rng, problem, structure)
        s = alloc.solve(G, w, J)
        ref = reference_objective(problem, G, w, J, s.tick.x_ref)
        assert close(s.objective, ref, 1e-6), (s.objective, ref)


def test_limits_margin_and_safety_agree_and_hold():
    rng = np.random.default_rng(3)
    problem, g, _ = build("point4", "track", rng, f_min=0.2, f_max=5.0, margin=0.05,
                          safety=0.8)
    assert problem.cones[0].mu == pytest.approx(0.8 * 0.5)
    allocs = [ForceAllocator(problem, b) for b in EXACT]
    for _ in range(5):
        G, w, J, _ = instance(rng, problem, "point4")
        sols = [a.solve(G, w) for a in allocs]
        for s in sols:
            fn = s.x[problem.normals]
            assert np.all(fn >= 0.2 - 1e-7) and np.all(fn <= 5.0 + 1e-7)
            assert s.min_margin >= 0.05 - 1e-7
            np.testing.assert_allclose(s.x, sols[0].x, rtol=0, atol=1e-6)
        ref = reference_objective(problem, G, w, None, sols[0].tick.x_ref)
        assert close(sols[0].objective, ref, 1e-6)


def test_torque_limits_bind_and_agree():
    rng = np.random.default_rng(11)
    g = random_grasp(rng, "point4")
    x = interior_force(rng, g)
    g = g.with_hand_jacobian(np.eye(12) + 0.3 * rng.normal(size=(12, 12)))   # square, full rank
    w = g.G @ x
    free = ForceAllocator(ForceProblem.from_grasp(g, "track", squeeze=1.0)).solve(g.G, w)
    tmax = 0.95 * float(np.max(np.abs(free.tau)))
    problem = ForceProblem.from_grasp(g, "track", squeeze=1.0, tau_min=-tmax, tau_max=tmax)
    assert problem.range_rank is None and problem.has_torque_limits
    tau0 = 0.01 * np.ones(problem.m)
    sols = [ForceAllocator(problem, b).solve(g.G, w, g.J_h, tau0=tau0) for b in AVAILABLE]
    for s in sols:
        assert np.max(np.abs(s.tau)) <= tmax + 1e-6
        assert np.max(np.abs(s.tau)) >= tmax - 1e-5        # a limit is active
        if s.backend != "qp":
            np.testing.assert_allclose(s.x, sols[0].x, atol=1e-6)
    ref = reference_objective(problem, g.G, w, g.J_h, sols[0].tick.x_ref, tau0)
    assert close(sols[0].objective, ref, 1e-6)


def test_range_constraint_holds():
    rng = np.random.default_rng(5)
    problem, g, x = build("hand3", "track", rng)
    assert problem.n_range == problem.n - 7
    for b in AVAILABLE if "qp" in AVAILABLE else EXACT:
        s = ForceAllocator(problem, b).solve(g.G, g.G @ x, g.J_h)
        lam = np.linalg.lstsq(g.J_h, s.x, rcond=None)[0]
        assert np.linalg.norm(g.J_h @ lam - s.x) <= 1e-6, b


# ---------------------------------------------------------------------------
# the linearised backend
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("structure", ["point2", "point3", "point4", "soft3", "hand3", "planar2"])
@pytest.mark.parametrize("objective", ["min_norm", "track", "max_margin", "min_max_normal"])
def test_linearised_backend_is_feasible_and_never_better(structure, objective):
    rng = np.random.default_rng(17)
    problem, g, _ = build(structure, objective, rng)
    exact = ForceAllocator(problem, "clarabel")
    for solver in ("daqp", "quadprog"):
        qp = ForceAllocator(problem, "qp", solver=solver)
        for _ in range(4):
            G, w, J, _ = instance(rng, problem, structure)
            e = exact.solve(G, w, J)
            try:
                s = qp.solve(G, w, J)
            except InfeasibleWrench as exc:        # only possible if x_int leaves the pyramid
                assert exc.support < float(exc.certificate @ w)
                continue
            assert s.min_margin >= -1e-7                    # exact cones hold
            assert s.wrench_residual <= 1e-6
            assert s.objective >= e.objective - 1e-7 * (1 + abs(e.objective))


def test_pyramid_problem_agrees_across_backends():
    rng = np.random.default_rng(23)
    problem, g, _ = build("point4", "track", rng, edges=8)
    allocs = [ForceAllocator(problem, b) for b in AVAILABLE if b != "codegen"]
    for _ in range(4):
        G, w, _, _ = instance(rng, problem, "point4")
        xs = [a.solve(G, w).x for a in allocs]
        for x in xs[1:]:
            np.testing.assert_allclose(x, xs[0], atol=1e-6)


# ---------------------------------------------------------------------------
# infeasible wrenches and their certificates
# ---------------------------------------------------------------------------
def infeasible_instances():
    """(label, problem, G, w, J) with w outside G X by construction."""
    rng = np.random.default_rng(29)
    out = []
    # too much load for the normal-force limits
    problem, g, x = build("point4", "min_norm", rng, f_max=2.0)
    out.append(("f_max", problem, g.G, 20 * g.G @ x, None))
    # two point contacts cannot resist a moment about the line through them
    g2 = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.5)
    p2 = ForceProblem.from_grasp(g2, "track", squeeze=1.0)
    out.append(("axis moment", p2, g2.G, np.array([0, 0, 0, 0.3, 0, 0.0]), None))
    # frictionless contacts cannot push tangentially
    g3 = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0], [0, 1, 0]],
                             [[1, 0, 0], [-1, 0, 0], [0, 1, 0]], "frictionless")
    p3 = ForceProblem.from_grasp(g3, "min_norm")
    out.append(("frictionless", p3, g3.G, np.array([0, 0, 1.0, 0, 0, 0]), None))
    # a pulling wrench on a planar two-finger grasp
    g4 = Grasp.from_contacts([[-1, 0], [1, 0]], [[-1, 0], [1, 0]], "point", mu=0.3, planar=True)
    p4 = ForceProblem.from_grasp(g4, "max_margin", budget=10.0)
    out.append(("planar lift", p4, g4.G, np.array([0, 4.0, 0]), None))
    # the margin cannot be met within the budget
    p5 = ForceProblem.from_grasp(g4, "min_max_normal", margin=2.0, f_max=2.5)
    out.append(("margin", p5, g4.G, np.array([0, 2.0, 0]), None))
    # random wrenches on random grasps, kept when a reference says they are far outside
    for name in ("point3", "soft3", "hand3", "mixed3"):
        problem, g, x = build(name, "track", rng, f_max=3.0, tau_max=2.0)
        for _ in range(6):
            w = rng.normal(size=g.d) * 2.0
            if reference_distance(problem, g.G, w, g.J_h) > 1e-3:
                out.append((name, problem, g.G, w, g.J_h))
    return out


INFEASIBLE = infeasible_instances()


@pytest.mark.parametrize("backend", AVAILABLE)
def test_every_infeasible_instance_raises_with_a_separating_certificate(backend):
    assert len(INFEASIBLE) >= 12
    for label, problem, G, w, J in INFEASIBLE:
        alloc = ForceAllocator(problem, backend)
        with pytest.raises(InfeasibleWrench) as e:
            alloc.solve(G, w, J)
        err = e.value
        y = err.certificate
        assert y.shape == (problem.d,) and abs(np.linalg.norm(y) - 1) < 1e-9, label
        edges = alloc.edges
        sigma = reference_support(problem, G, y, J, edges)
        assert float(y @ w) > sigma + 1e-7, (label, float(y @ w), sigma)
        assert err.support == pytest.approx(sigma, abs=1e-5 * (1 + abs(sigma)))
        assert err.problem is problem and np.array_equal(err.wrench, w)
        assert all(0 <= i < problem.k for i in err.contacts) and err.contacts, label
        assert "cannot be resisted" in str(err)


def test_certificate_names_the_constraining_contact():
    # contact 2 is frictionless and alone can resist +z; make it the bottleneck
    g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0], [0, 0, -1]],
                            [[1, 0, 0], [-1, 0, 0], [0, 0, -1]], "point", mu=0.2)
    p = ForceProblem.from_grasp(g, "min_norm", f_max=1.0)
    with pytest.raises(InfeasibleWrench) as e:
        ForceAllocator(p).solve(g.G, [0, 0, 5.0, 0, 0, 0])
    assert 2 in e.value.contacts


def test_unverifiable_infeasibility_is_a_solver_error():
    """A backend claiming infeasibility for a feasible wrench gets no certificate."""
    from gforce.forces.certificate import infeasible_wrench

    rng = np.random.default_rng(2)
    problem, g, x = build("point3", "min_norm", rng)
    tick = problem.tick(g.G, g.G @ x)
    raw = RawResult("infeasible", solver_status="bogus", dual_wrench=np.ones(6))
    with pytest.raises(SolverError) as e:
        raise infeasible_wrench(problem, tick, raw, "test", None)
    assert e.value.status == "bogus"


def test_solver_failure_raises_with_the_solver_status():
    rng = np.random.default_rng(4)
    problem, g, x = build("point3", "min_norm", rng)
    alloc = ForceAllocator(problem, "clarabel")

    class Broken(Backend):
        name = "broken"

        def solve(self, tick, warm_start=True):
            return RawResult(FAILED, solver_status="MaxIterations", iterations=100)

    alloc.backend = Broken(problem)
    with pytest.raises(SolverError) as e:
        alloc.solve(g.G, g.G @ x)
    assert e.value.status == "MaxIterations"


def test_a_wrong_claimed_optimum_is_rejected():
    rng = np.random.default_rng(4)
    problem, g, x = build("point3", "min_norm", rng)
    alloc = ForceAllocator(problem, "clarabel")

    class Liar(Backend):
        name = "liar"

        def solve(self, tick, warm_start=True):
            return RawResult("optimal", x=np.zeros(problem.n), solver_status="Solved")

    alloc.backend = Liar(problem)
    with pytest.raises(SolverError, match="wrench"):
        alloc.solve(g.G, g.G @ x)


@pytest.mark.parametrize("bad", ["nan", "inf", "short", "huge", "list"])
def test_a_non_finite_or_misshapen_claimed_optimum_is_rejected(bad):
    """The cheap per-tick check still rejects any x that is not a finite (n,) array."""
    rng = np.random.default_rng(4)
    problem, g, x = build("point3", "min_norm", rng)
    good = ForceAllocator(problem, "clarabel").solve(g.G, g.G @ x).x

    class Liar(Backend):
        name = "liar"

        def solve(self, tick, warm_start=True):
            z = good.copy()
            if bad == "nan":
                z[4] = np.nan
            elif bad == "inf":
                z[0] = np.inf
            elif bad == "short":
                z = z[:-1]
            elif bad == "huge":
                z[2] = 1e300            # finite, but its square overflows
            else:
                return RawResult("optimal", x=z.tolist(), solver_status="Solved")
            return RawResult("optimal", x=z, solver_status="Solved")

    alloc = ForceAllocator(problem, "clarabel")
    alloc.backend = Liar(problem)
    if bad == "list":       # a list of the right numbers is converted, checked and accepted
        s = alloc.solve(g.G, g.G @ x)
        np.testing.assert_allclose(s.x, good)
        return
    with pytest.raises(SolverError):
        alloc.solve(g.G, g.G @ x)


def test_per_tick_caches_follow_changing_numbers():
    """G^+ and the range basis are reused only while G (J_h) are bit for bit unchanged."""
    rng = np.random.default_rng(8)
    problem, g, x = build("hand3", "track", rng)
    alloc = ForceAllocator(problem, "clarabel")
    G0 = g.G.copy()
    for i in range(6):
        G = G0 if i % 2 == 0 else G0 + 1e-3 * rng.normal(size=G0.shape)
        w = G @ x
        s = alloc.solve(G, w)
        np.testing.assert_allclose(s.tick.x_ref, np.linalg.pinv(G) @ w + problem.squeeze,
                                   atol=1e-10)
        np.testing.assert_allclose(s.internal, s.x - np.linalg.pinv(G) @ w, atol=1e-10)
        assert s.max_residual <= 1e-6
    Gin = g.G.copy()                          # in-place change of the same array
    alloc.solve(Gin, g.G @ x)
    Gin[1, 2] = np.nan
    with pytest.raises(NonFiniteError, match=r"G: .*\(1, 2\)"):
        alloc.solve(Gin, g.G @ x)
    J = g.J_h.copy()
    s = alloc.solve(g.G, g.G @ x, J)
    assert s.residuals["range"] <= 1e-6
    J[:, 1] = J[:, 0]                         # same array, now rank deficient
    with pytest.raises(SingularContactGeometry):
        alloc.solve(g.G, g.G @ x, J)
    # non-track objectives compute G^+ w only when asked (ForceSolution.internal)
    p2, g2, x2 = build("point3", "min_norm", rng)
    s2 = ForceAllocator(p2).solve(g2.G, g2.G @ x2)
    np.testing.assert_allclose(s2.tick.Gpw, np.linalg.pinv(g2.G) @ (g2.G @ x2), atol=1e-12)


@pytest.mark.parametrize("backend", AVAILABLE)
@pytest.mark.parametrize("objective, own_ref", [
    ("min_norm", False), ("track", False), ("track", True), ("max_margin", False),
    ("min_max_normal", False)])
def test_solution_is_self_contained_when_the_caller_reuses_its_buffers(backend, objective,
                                                                      own_ref):
    """A controller overwrites G, w, J_h, x_ref, tau0 in place every tick: a solution
    already returned (its lazy internal / objective / tau included) must not change."""
    from gforce.forces.problem import TickData
    from gforce.subspaces import left_null_basis

    rng = np.random.default_rng(zlib.crc32(f"{backend}{objective}{own_ref}".encode()))
    problem, g, x = build("hand3", objective, rng, tau_min=-50.0, tau_max=50.0)
    alloc = ForceAllocator(problem, backend)
    # the caller's buffers, reused every tick
    G_buf, J_buf = g.G.copy(), g.J_h.copy()
    w_buf, tau_buf = g.G @ x, 0.1 * rng.normal(size=problem.m)
    ref_buf = x + 0.2 * rng.normal(size=problem.n) if own_ref else None
    sol = alloc.solve(G_buf, w_buf, J_buf, ref_buf, tau_buf)
    # what sol must say, from private copies (none of sol's lazy fields touched yet)
    G0, w0, J0, t0 = G_buf.copy(), w_buf.copy(), J_buf.copy(), tau_buf.copy()
    x0, res0 = sol.x.copy(), dict(sol.residuals)
    xr0 = (ref_buf.copy() if own_ref else np.linalg.pinv(G0) @ w0 + problem.squeeze
           ) if objective == "track" else None
    internal0 = x0 - np.linalg.pinv(G0) @ w0
    tau_0 = J0.T @ x0 + t0
    ref_tick = TickData(G0, w0, J0, left_null_basis(J0, 1e-10, problem.range_rank), xr0, t0)
    margins = problem.cone_margins(x0)
    objective0 = {"min_norm": 0.5 * float(x0 @ x0),
                  "track": 0.5 * float((x0 - xr0) @ (x0 - xr0)) if xr0 is not None else None,
                  "max_margin": -float(margins.min()),
                  "min_max_normal": float(x0[problem.normals].max())}[objective]
    # the next tick: new numbers written into the same arrays, solved
    for _ in range(2):
        G_buf += 0.05 * rng.normal(size=G_buf.shape)
        x1 = interior_force(rng, g)
        J_buf[...] = hand_jacobian_through(rng, x1, problem.m)
        w_buf[...] = G_buf @ x1
        tau_buf[...] = 0.1 * rng.normal(size=problem.m)
        if own_ref:
            ref_buf[...] = x1
        sol1 = alloc.solve(G_buf, w_buf, J_buf, ref_buf, tau_buf)
        # ... which is right for the new numbers (the caches saw the in-place change)
        np.testing.assert_allclose(sol1.internal, sol1.x - np.linalg.pinv(G_buf) @ w_buf,
                                   atol=1e-9)
        np.testing.assert_allclose(sol1.tau, J_buf.T @ sol1.x + tau_buf, atol=1e-12)
        assert sol1.max_residual <= 1e-6
    # the first solution is unchanged and still right
    np.testing.assert_array_equal(sol.x, x0)
    assert sol.residuals == res0
    np.testing.assert_allclose(sol.internal, internal0, rtol=0, atol=1e-9)
    assert sol.objective == pytest.approx(objective0, rel=1e-12, abs=1e-12)
    np.testing.assert_allclose(sol.tau, tau_0, rtol=0, atol=1e-12)
    for key, v in problem.violations(x0, ref_tick).items():
        assert sol.residuals[key] == pytest.approx(v, rel=1e-9, abs=1e-12), key
    np.testing.assert_array_equal(sol.tick.G, G0)
    np.testing.assert_array_equal(sol.tick.w, w0)
    np.testing.assert_array_equal(sol.tick.J_h, J0)
    # the tick's shared copies are read-only: nobody can change them behind the cache
    with pytest.raises(ValueError):
        sol1.tick.G[0, 0] = 1.0
    with pytest.raises(ValueError):
        sol1.tick.J_h[0, 0] = 1.0


def test_iteration_limit_is_a_solver_error():
    rng = np.random.default_rng(4)
    problem, g, x = build("point4", "track", rng)
    with pytest.raises(SolverError) as e:
        ForceAllocator(problem, "clarabel", max_iter=1).solve(g.G, g.G @ x)
    assert "MaxIterations" in str(e.value.status)


# ---------------------------------------------------------------------------
# a long smooth trajectory
# ---------------------------------------------------------------------------
def trajectory(T: int):
    """A 4-finger grasp whose contacts drift and a wrench that rotates with the object."""
    base = np.array([[1, 0, 0.1], [-1, 0, 0.1], [0, 1, -0.1], [0, -1, -0.1]], dtype=float)
    Gs, ws = [], []
    for i in range(T):
        s = 2 * np.pi * i / T
        P = base + 0.05 * np.array([[np.sin(s + j), np.cos(2 * s + j), np.sin(3 * s)]
                                    for j in range(4)])
        g = Grasp.from_contacts(P, P, "point", mu=0.7)
        Gs.append(g.G)
        ws.append(np.array([0.3 * np.sin(s), 0.3 * np.cos(s), -1.0 + 0.2 * np.sin(2 * s),
                            0.05 * np.sin(5 * s), 0.05 * np.cos(3 * s), 0.02]))
    return g, Gs, ws


@pytest.fixture(scope="module")
def traj():
    return trajectory(10_000)


@pytest.mark.parametrize("backend", ["clarabel", "qp"])
def test_ten_thousand_ticks_without_failure(backend, traj):
    T = 10_000
    g, Gs, ws = traj
    problem = ForceProblem.from_grasp(g, "track", squeeze=2.0, f_max=10.0, safety=0.9)
    alloc = ForceAllocator(problem, backend)
    worst = 0.0
    for G, w in zip(Gs, ws, strict=True):
        s = alloc.solve(G, w)
        worst = max(worst, s.max_residual)
    assert alloc.ticks == T
    assert worst <= 1e-6


# ---------------------------------------------------------------------------
# closed forms and the planar hand
# ---------------------------------------------------------------------------
def test_symmetric_squeeze_closed_form():
    g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.5)
    for b in AVAILABLE:
        # weight -1 N along z: each finger carries 0.5 N of friction, so f_n >= 1 N
        s = ForceAllocator(ForceProblem.from_grasp(g, "min_norm"), b).solve(
            g.G, [0, 0, -1.0, 0, 0, 0])
        assert s.x[[2, 5]] == pytest.approx([1.0, 1.0], abs=1e-5), b
        assert s.cone_margins == pytest.approx([0.0, 0.0], abs=1e-5)
        assert s.internal == pytest.approx(s.x - np.linalg.pinv(g.G) @ [0, 0, -1.0, 0, 0, 0])


def test_max_margin_closed_form_planar_two_fingers():
    # planar fingers at x = -1, +1; budget 4 N; no load: f_n = 2 each, margin 2
    g = Grasp.from_contacts([[-1, 0], [1, 0]], [[-1, 0], [1, 0]], "point", mu=0.4, planar=True)
    p = ForceProblem.from_grasp(g, "max_margin", budget=4.0)
    for b in EXACT:
        s = ForceAllocator(p, b).solve(g.G, [0, 0, 0])
        assert s.objective == pytest.approx(-2.0, abs=1e-6)
    # load 0.4 N along y: friction carries it, margin = f_n - |f_t|/mu = 2 - 0.2/0.4 = 1.5
    s = ForceAllocator(p).solve(g.G, [0, 0.4, 0])
    assert s.min_margin == pytest.approx(1.5, abs=1e-6)


def planar_hand_grasp() -> Grasp:
    """The thesis' planar two-finger hand (Figs. 4.6, 5.4) at one configuration."""
    g = Grasp.from_contacts([[-1, 0], [1, 0]], [[-1, 0], [1, 0]], "point", mu=0.5, planar=True)
    J = np.array([[0.8, 0.3, 0, 0], [-0.6, 0.9, 0, 0], [0, 0, 0.8, -0.3], [0, 0, 0.6, 0.9]])
    return g.with_hand_jacobian(J)


def test_planar_hand_torques():
    g = planar_hand_grasp()
    p = ForceProblem.from_grasp(g, "track", squeeze=1.0, tau_min=-2.0, tau_max=2.0)
    assert p.range_rank is None               # square, invertible J_h: no range rows
    for b in AVAILABLE:
        s = ForceAllocator(p, b).solve(g.G, [0.0, -0.5, 0.05], g.J_h)
        assert s.wrench_residual < 1e-6
        np.testing.assert_allclose(s.tau, g.J_h.T @ s.x)
        assert np.all(np.abs(s.tau) <= 2.0 + 1e-6)


def test_allocate_one_shot_and_warm_start_consistency():
    g = planar_hand_grasp()
    s = allocate(g, [0.0, -0.5, 0.0], "min_norm", backend="qp")
    assert s.backend == "qp" and s.status == "optimal"
    alloc = ForceAllocator(ForceProblem.from_grasp(g, "min_norm"), "qp")
    a = alloc.solve(g.G, [0.0, -0.5, 0.0])
    b = alloc.solve(g.G, [0.0, -0.5, 0.0])         # warm
    np.testing.assert_allclose(a.x, b.x, atol=1e-9)
    np.testing.assert_allclose(a.x, s.x, atol=1e-9)


def test_solution_checks_itself_and_reports_timing():
    g = planar_hand_grasp()
    s = ForceAllocator(ForceProblem.from_grasp(g, "track", squeeze=1.0)).solve(g.G, [0, -0.3, 0])
    assert s.check() is s
    assert 0 < s.solve_time <= s.total_time
    assert s.iterations > 0
    with pytest.raises(SolverError, match="cone"):
        s.check(tol=-1.0)


# ---------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------
@pytest.fixture
def point3():
    rng = np.random.default_rng(0)
    problem, g, x = build("point3", "track", rng)
    return problem, g, x, ForceAllocator(problem)


def test_shapes_that_do_not_match_the_structure(point3):
    problem, g, x, alloc = point3
    with pytest.raises(ShapeError, match=r"G: expected shape \(6, 9\)"):
        alloc.solve(g.G[:, :6], g.G @ x)
    with pytest.raises(ShapeError, match=r"^w:"):
        alloc.solve(g.G, np.zeros(5))
    with pytest.raises(ShapeError, match="x_ref"):
        alloc.solve(g.G, g.G @ x, x_ref=np.zeros(3))
    with pytest.raises(ShapeError, match="J_h"):
        alloc.solve(g.G, g.G @ x, J_h=np.eye(3))
    with pytest.raises(ShapeError, match="tau0"):
        alloc.solve(g.G, g.G @ x, tau0=[1.0])


def test_non_finite_numbers(point3):
    problem, g, x, alloc = point3
    G = g.G.copy()
    G[2, 4] = np.nan
    with pytest.raises(NonFiniteError, match=r"G: .*\(2, 4\)"):
        alloc.solve(G, g.G @ x)
    w = g.G @ x
    w[3] = np.inf
    with pytest.raises(NonFiniteError, match=r"w\[3\]"):
        alloc.solve(g.G, w)


@pytest.mark.parametrize("opts,match", [
    ({"f_min": -1.0}, "f_min"),
    ({"f_max": -2.0}, "f_max"),
    ({"f_min": 3.0, "f_max": 2.0}, "f_min.*exceeds f_max"),
    ({"f_max": [1.0, np.nan, 1.0]}, "f_max"),
    ({"tau_min": 1.0, "tau_max": -1.0}, "tau_min.*exceeds"),
    ({"safety": 1.5}, "safety"),
    ({"margin": -0.1}, "margin"),
    ({"weights": 0.0}, "weights"),
    ({"edges": 2}, "edges"),
    ({"budget": 3.0}, "budget"),                 # budget with a non-max_margin objective
    ({"f_max": [1.0, 2.0]}, "f_max"),            # wrong length
])
def test_bad_options(opts, match):
    g = random_grasp(np.random.default_rng(0), "point3")
    with pytest.raises(ValidationError, match=match):
        ForceProblem.from_grasp(g, "min_norm", **opts)


def test_bad_objective_and_missing_budget():
    g = random_grasp(np.random.default_rng(0), "point3")
    with pytest.raises(ValidationError, match="min_norm, track, max_margin, min_max_normal"):
        ForceProblem.from_grasp(g, "fastest")
    with pytest.raises(ValidationError, match="budget"):
        ForceProblem.from_grasp(g, "max_margin")
    p = ForceProblem.from_grasp(g, "min_norm")
    with pytest.raises(ValidationError, match="x_ref"):
        ForceAllocator(p).solve(g.G, np.zeros(6), x_ref=np.zeros(9))


def test_bad_backend_options():
    g = random_grasp(np.random.default_rng(0), "point3")
    p = ForceProblem.from_grasp(g, "min_norm")
    with pytest.raises(ValidationError, match="unknown option"):
        ForceAllocator(p, "clarabel", tolerance=1e-3)
    with pytest.raises(ValidationError, match="not installed"):
        ForceAllocator(p, "qp", solver="gurobi")
    with pytest.raises(ValidationError, match="not installed"):
        ForceAllocator(p, "cvxpy", solver="MOSEK_NOT_HERE")


@pytest.mark.parametrize("backend", [b for b in AVAILABLE if b != "codegen"])
def test_one_tolerance_option_in_every_backend(backend):
    """``tol`` reaches each solver; the old names are rejected naming ``tol``; bad values too."""
    g = random_grasp(np.random.default_rng(0), "point3")
    p = ForceProblem.from_grasp(g, "min_norm", **({"edges": 4} if backend == "qp" else {}))
    a = ForceAllocator(p, backend, tol=1e-7)
    b = a.backend
    if backend == "clarabel":
        st = b.settings
        assert st.tol_gap_abs == st.tol_gap_rel == st.tol_feas == 1e-7
    elif backend == "cvxpy":
        assert b.solver_options == {"tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7, "tol_feas": 1e-7}
    elif backend == "fast":         # gap (absolute, relative) and feasibility
        assert b.structure.settings[1:4].tolist() == [1e-7] * 3
    else:
        a.solve(g.G, np.zeros(6))
        assert b.tol == 1e-7 and b._model.settings["primal_tol"] == 1e-7   # daqp's own
    for old in ("solver_tol", "primal_tol"):
        with pytest.raises(ValidationError, match=f"{old}: the option is now called 'tol'"):
            ForceAllocator(p, backend, **{old: 1e-7})
    for bad in (-1.0, 0.0, 1.5, math.nan, math.inf, "x", True, [1e-7]):
        with pytest.raises(ValidationError, match="tol: the solver tolerance"):
            ForceAllocator(p, backend, tol=bad)


def test_tolerance_option_maps_to_each_solvers_names():
    g = random_grasp(np.random.default_rng(0), "point3")
    p = ForceProblem.from_grasp(g, "min_norm", edges=4)
    a = ForceAllocator(p, "cvxpy", solver="QOCO", tol=1e-9)
    assert a.backend.solver_options == {"abstol": 1e-9, "reltol": 1e-9, "feastol": 1e-9}
    assert a.solve(g.G, np.zeros(6)).status == "optimal"
    assert ForceAllocator(p, "cvxpy", solver="QOCO").backend.solver_options == {}
    with pytest.raises(ValidationError, match="tol: applies to the daqp solver"):
        ForceAllocator(p, "qp", solver="quadprog", tol=1e-9)
    with pytest.raises(ValidationError, match="max_iter: the iteration limit"):
        ForceAllocator(p, "clarabel", max_iter=-5)


def test_zero_friction_point_contact_is_rejected():
    g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.0)
    with pytest.raises(ValidationError, match=r"mu\[0\].*frictionless"):
        ForceProblem.from_grasp(g, "min_norm")


def test_hand_jacobian_losing_rank_is_reported():
    rng = np.random.default_rng(5)
    problem, g, x = build("hand3", "track", rng)
    J = g.J_h.copy()
    J[:, 1] = J[:, 0]
    with pytest.raises(SingularContactGeometry, match="rank"):
        ForceAllocator(problem).solve(g.G, g.G @ x, J)


def test_errors_are_gforce_errors():
    assert issubclass(InfeasibleWrench, GforceError) and issubclass(SolverError, GforceError)
    p = ForceProblem.from_grasp(planar_hand_grasp(), "min_norm")
    assert "ForceProblem(min_norm" in p.describe() and "planar" in p.describe()
