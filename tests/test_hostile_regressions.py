"""The issue's reproducers, and the scale-invariance and certificate properties.

Each reproducer of the "trustworthy at every scale and on every input" issue, as the
user met it: scale (a feasible wrench refused at 3e4 N, random grasps at 1e5 N, a
tiny wrench answered with 3.6x its true minimum), rank-deficient ``G`` (a moment about
the line through two contacts must raise :class:`InfeasibleWrench` with a verified
separating ``y``), ``gforce.lie`` (reflections, scaled matrices, non-rigid transforms,
NaN, overflow), types and options, ``mu_w`` at extreme task scales, and the smaller
bullets.  The codegen bullet's reproducers (cache without compiler, build failures,
group-readable entries) are in ``test_forces_codegen.py``.

The scale property: the same grasp over wrench magnitudes 1e-6 ... 1e6 N and lever
arms 1e-3 ... 10 m gives the same status and the same ``x / |w|`` to 1e-6 relative, on
every exact backend.  The certificate property: a wrench with a component outside
``R(G)`` raises :class:`InfeasibleWrench` whose ``y`` is checked here independently
(``y . w > 0`` and ``-G^T y`` in the dual cone of every contact), on every backend.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gforce import lie
from gforce.cones import ContactCone, ContactModel
from gforce.errors import (
    GforceError,
    InfeasibleWrench,
    NonFiniteError,
    SolverError,
    ValidationError,
)
from gforce.forces import ForceAllocator, ForceProblem, allocate, available_backends
from gforce.grasp import Grasp
from gforce.models import two_finger_planar
from gforce.planning import plan_grasp
from gforce.quality import TaskEllipsoid, epsilon, mu_t, mu_t_batch, mu_w
from gforce.subspaces import left_null_basis

EXACT = [b for b in ("clarabel", "cvxpy", "codegen", "fast") if b in available_backends()]
ALL = list(available_backends())

THREE = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0]])
FOUR = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0.3]])


def _grasp(P: np.ndarray, mu: float = 0.6, L: float = 1.0) -> Grasp:
    return Grasp.from_contacts(L * P, P, "point", mu=mu)


def _ratio(backend: str, grasp: Grasp, w: np.ndarray, objective: str = "min_norm"
           ) -> tuple[str, np.ndarray | None]:
    """Status and ``x / |w|`` of one solve."""
    alloc = ForceAllocator(ForceProblem.from_grasp(grasp, objective), backend)
    try:
        sol = alloc.solve(grasp.G, w)
    except InfeasibleWrench:
        return "infeasible", None
    sol.check()
    return "ok", sol.x / np.linalg.norm(w)


# --------------------------------------------------------------------------- #
# Scale                                                                       #
# --------------------------------------------------------------------------- #

@pytest.mark.parametrize("backend", EXACT)
def test_three_contacts_feasible_at_every_magnitude(backend: str) -> None:
    """The reproducer: w = (0,0,-2e4,...) solved, -3e4 refused (PrimalInfeasible)."""
    g = _grasp(THREE)
    _, ref = _ratio(backend, g, np.array([0, 0, -1.0, 0, 0, 0]))
    for s in (1e-7, 1e-6, 1e-3, 2e4, 3e4, 1e5, 1e6):
        status, r = _ratio(backend, g, np.array([0, 0, -s, 0, 0, 0]))
        assert status == "ok", s
        np.testing.assert_allclose(r, ref, rtol=1e-6, atol=1e-6 * np.abs(ref).max())


@pytest.mark.parametrize("backend", EXACT)
@pytest.mark.parametrize("P", [THREE, FOUR], ids=["three", "four"])
def test_tiny_wrench_reaches_the_true_minimum(backend: str, P: np.ndarray) -> None:
    """At 1e-6 / 1e-7 N the objective was 3.6x (15x, 1500x) the minimum: now s |x_1|."""
    g = _grasp(P)
    _, ref = _ratio(backend, g, np.array([0, 0, -1.0, 0, 0, 0]))
    for s in (1e-6, 1e-7):
        _, r = _ratio(backend, g, np.array([0, 0, -s, 0, 0, 0]))
        assert np.linalg.norm(r) == pytest.approx(np.linalg.norm(ref), rel=1e-6)


def _random_grasps(n: int, seed: int = 7) -> list[tuple[Grasp, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        k = int(rng.integers(3, 6))
        d = rng.normal(size=(k, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        w = rng.normal(size=6)
        out.append((Grasp.from_contacts(d, d, "point", mu=float(rng.uniform(0.3, 1.0))),
                    w / np.linalg.norm(w)))
    return out


@pytest.mark.parametrize("backend", EXACT)
def test_random_grasps_same_status_and_ratio_over_magnitudes(backend: str) -> None:
    """30 random grasps: at 1e5 N six failed; the status and x/|w| are magnitude-free."""
    for g, w in _random_grasps(30):
        status, ref = _ratio(backend, g, w)
        for s in (1e-6, 1e5, 1e6):
            st, r = _ratio(backend, g, s * w)
            assert st == status, (s, status, st)
            if ref is not None:
                np.testing.assert_allclose(r, ref, rtol=1e-6, atol=1e-6 * np.abs(ref).max())


@pytest.mark.parametrize("backend", EXACT)
@pytest.mark.parametrize("objective", ["min_norm", "track"])
def test_lever_arm_and_magnitude_invariance(backend: str, objective: str) -> None:
    """Positions scaled by L, moments by L and the whole wrench by s: the same x / |f|."""
    f = np.array([0.1, -0.2, -1.0])
    m = np.array([0.05, 0.02, -0.01])
    base = None
    for L in (1e-3, 0.04, 1.0, 10.0):
        g = _grasp(FOUR, L=L)
        for s in (1e-6, 1.0, 1e6):
            w = s * np.concatenate([f, L * m])
            alloc = ForceAllocator(ForceProblem.from_grasp(g, objective), backend)
            sol = alloc.solve(g.G, w)
            sol.check()
            r = sol.x / (s * np.linalg.norm(f))
            if base is None:
                base = r
            np.testing.assert_allclose(r, base, rtol=1e-6, atol=1e-6 * np.abs(base).max(),
                                       err_msg=f"L={L}, s={s}")


# --------------------------------------------------------------------------- #
# Certificates on rank-deficient G                                            #
# --------------------------------------------------------------------------- #

def _dual_cone_ok(grasp: Grasp, y: np.ndarray, tol: float) -> bool:
    """``-G^T y`` in every contact's dual cone: ``y . G x <= 0`` for every admissible x.

    The dual of a friction cone of coefficient mu is the cone of 1/mu; of a
    frictionless contact the half-line.  Independent of the allocator's own check.
    """
    c = -(grasp.G.T @ y)
    start = 0
    for cone in grasp.cones:
        block = c[start:start + cone.dim]
        start += cone.dim
        if cone.model is ContactModel.FRICTIONLESS:
            if block[0] < -tol:
                return False
            continue
        normal = block[cone.normal_index]
        tangent = np.delete(block, cone.normal_index)
        if cone.model in (ContactModel.POINT_WITH_FRICTION,
                          ContactModel.PLANAR_POINT_WITH_FRICTION):
            if cone.mu * np.linalg.norm(tangent) > normal + tol:
                return False
        elif np.linalg.norm(tangent) > tol:        # other models: only G^T y = 0 proves
            return False
    return True


def _assert_certified(exc: InfeasibleWrench, grasp: Grasp, w: np.ndarray) -> None:
    y = np.asarray(exc.certificate, dtype=float)
    assert y.shape == w.shape and np.all(np.isfinite(y))
    assert np.linalg.norm(y) == pytest.approx(1.0, rel=1e-6)
    assert y @ w > 1e-9 * np.linalg.norm(w)
    assert _dual_cone_ok(grasp, y, 1e-7 * np.linalg.norm(grasp.G))


REPRO_P = np.array([[0.04, 0, 0], [-0.04, 0, 0]])
REPRO_N = np.array([[1, 0.1, 0], [-1, 0, 0.1]])
REPRO_W = np.array([0, 0, -1, 0.01, 0, 0])


@pytest.mark.parametrize("backend", ALL)
@pytest.mark.parametrize("objective", ["min_norm", "track", "max_margin"])
def test_moment_about_the_contact_line_is_infeasible(backend: str, objective: str) -> None:
    """The reproducer: SolverError "no separating certificate" -> InfeasibleWrench, y = e_mx."""
    g = Grasp.from_contacts(REPRO_P, REPRO_N, "point", mu=0.6)
    with pytest.raises(InfeasibleWrench) as info:
        allocate(g, REPRO_W, objective, backend=backend,
                 **({"f_max": 10.0} if objective == "max_margin" else {}))
    _assert_certified(info.value, g, REPRO_W)
    assert abs(info.value.certificate[3]) == pytest.approx(1.0, abs=1e-6)


def _out_of_range(grasp: Grasp, rng: np.random.Generator, inside: float = 1.0
                  ) -> np.ndarray:
    """A wrench with a unit component in the left null space of G (outside R(G))."""
    N = left_null_basis(grasp.G)
    assert N.shape[1] > 0
    return inside * grasp.G @ np.abs(rng.normal(size=grasp.G.shape[1])) \
        + N @ rng.normal(size=N.shape[1])


def _generic_deficient(kind: str, rng: np.random.Generator) -> Grasp:
    if kind == "two_points":            # moment about the contact line: rank 5
        p = rng.normal(size=3)
        p /= np.linalg.norm(p)
        n = np.array([p, -p]) + 0.2 * rng.normal(size=(2, 3))
        return Grasp.from_contacts(np.array([p, -p]) * rng.uniform(0.01, 2), n, "point",
                                   mu=float(rng.uniform(0.2, 1.0)))
    if kind == "frictionless":          # three frictionless contacts: rank 3
        d = rng.normal(size=(3, 3))
        return Grasp.from_contacts(d, d + 0.3 * rng.normal(size=(3, 3)), "frictionless")
    if kind == "mixed":                 # a frictionless subset and one point contact
        d = rng.normal(size=(3, 3))
        return Grasp.from_contacts(d, d, ["frictionless", "frictionless", "point"], mu=0.5)
    if kind == "planar_frictionless":   # two frictionless planar contacts: rank 2
        d = rng.normal(size=(2, 2))
        return Grasp.from_contacts(d, d + 0.3 * rng.normal(size=(2, 2)), "frictionless",
                                   planar=True)
    # coplanar: three point contacts in one plane with normals in that plane; the
    # planar subspace is covered, a moment about the in-plane lines is not (rank < 6)
    th = rng.uniform(0, 2 * np.pi, size=2)
    d = np.array([[np.cos(t), np.sin(t), 0.0] for t in th])
    return Grasp.from_contacts(d, d, "point", mu=0.4)


@pytest.mark.parametrize("backend", ALL)
@pytest.mark.parametrize("kind", ["two_points", "frictionless", "mixed",
                                  "planar_frictionless", "coplanar"])
def test_generic_rank_deficient_grasps_certify(backend: str, kind: str) -> None:
    """Generic geometry, a wrench with a component outside R(G): a verified certificate."""
    rng = np.random.default_rng(11)
    for _ in range(4):
        g = _generic_deficient(kind, rng)
        for scale in (1e-3, 1.0, 1e4):
            w = scale * _out_of_range(g, rng)
            with pytest.raises(InfeasibleWrench) as info:
                allocate(g, w, "min_norm", backend=backend)
            _assert_certified(info.value, g, w)


@pytest.mark.parametrize("backend", ALL)
@pytest.mark.parametrize("eps", [1e-3, 1e-6, 1e-9])
def test_nearly_rank_deficient_two_contacts(backend: str, eps: float) -> None:
    """Normals a hair off antipodal: the moment about the contact line either solves
    (and checks) or raises a certified InfeasibleWrench; never SolverError."""
    g = Grasp.from_contacts(REPRO_P, [[1, eps, 0], [-1, 0, eps]], "point", mu=0.6)
    w = np.array([0, 0, -1, 0.01, 0, 0])
    try:
        sol = allocate(g, w, "min_norm", backend=backend)
    except InfeasibleWrench as exc:
        _assert_certified(exc, g, w)
    else:
        sol.check()


# --------------------------------------------------------------------------- #
# gforce.lie                                                                  #
# --------------------------------------------------------------------------- #

@pytest.mark.parametrize("R", [np.diag([1.0, 1.0, -1.0]), 2 * np.eye(3), np.zeros((3, 3)),
                               np.full((3, 3), np.nan)])
def test_log_so3_refuses_non_rotations(R: np.ndarray) -> None:
    """log_so3(diag(1,1,-1)) and log_so3(2 I) returned [0, 0, 0]."""
    with pytest.raises(ValidationError):
        lie.log_so3(R)


@pytest.mark.parametrize("fn", [lie.adjoint, lie.inverse, lie.log_se3])
@pytest.mark.parametrize("g", [2 * np.eye(4), np.diag([1.0, 1, -1, 1]),
                               np.eye(4) + np.eye(4, k=1) * 0.5])
def test_transforms_refuse_non_rigid(fn, g: np.ndarray) -> None:
    with pytest.raises(ValidationError):
        fn(g)


def test_transform_refuses_non_rigid_and_nan() -> None:
    with pytest.raises(ValidationError):
        lie.transform(2 * np.eye(3), [1.0, 2.0, 3.0])
    with pytest.raises(NonFiniteError):
        lie.transform(np.eye(3), [1.0, np.nan, 3.0])
    R = np.eye(3)
    R[0, 1] = np.nan
    with pytest.raises(NonFiniteError):
        lie.transform(R)
    with pytest.raises(NonFiniteError):
        lie.exp_so3([np.nan, 0, 0])


def test_exp_so3_huge_angle_is_a_rotation_or_an_error() -> None:
    """exp_so3([1e200,0,0]) raised a raw ValueError (math domain error)."""
    for w in ([1e200, 0, 0], [1e308, 1e308, 0], [0, 0, -1e300]):
        try:
            R = lie.exp_so3(w)
        except GforceError:
            continue
        assert lie.is_rotation(R)


def test_lie_checks_have_a_tolerance() -> None:
    R = lie.rot_z(0.3)
    lie.log_so3(R + 1e-9)                      # rounding-level error: accepted
    with pytest.raises(ValidationError):
        lie.log_so3(R + 1e-3)


# --------------------------------------------------------------------------- #
# Types and options                                                           #
# --------------------------------------------------------------------------- #

def _planar_family(q):
    p = np.array([[np.cos(q[0]), np.sin(q[0])], [-np.cos(q[0]), -np.sin(q[0])]])
    return Grasp.from_contacts(p, p, "point", mu=0.5, planar=True)


WT = TaskEllipsoid.from_axes(np.eye(3), [1.0, 2.0, 0.5])
TT = TaskEllipsoid.from_axes(np.eye(3), [1.0, 1.0, 1.0])
PLANAR = _planar_family([0.3])


@pytest.mark.parametrize("call", [
    lambda: ForceProblem.from_grasp(None),
    lambda: mu_t(None, TT),
    lambda: epsilon(None),
    lambda: mu_t_batch(PLANAR.G[None], PLANAR.J_h[None], None),
    lambda: plan_grasp(_planar_family, (0.0, 1.0), None, TT),
    lambda: ForceAllocator(None),
    lambda: ForceAllocator("problem"),
], ids=["from_grasp", "mu_t", "epsilon", "mu_t_batch", "plan_grasp", "allocator_none",
        "allocator_str"])
def test_none_and_wrong_types_are_validation_errors(call) -> None:
    """AttributeError / a bare TypeError before."""
    with pytest.raises(ValidationError):
        call()


PROBLEM = ForceProblem.from_grasp(_grasp(THREE), "min_norm")


@pytest.mark.parametrize("backend", ALL)
@pytest.mark.parametrize("option", [{"tol": "x"}, {"tol": -1}, {"tol": math.nan},
                                    {"max_iter": -5}, {"max_iter": 2.5}, {"max_iter": "x"},
                                    {"check_tol": -1}, {"check_tol": math.nan},
                                    {"check_tol": "x"}, {"check_tol": 1j}, {"check_tol": 2.0},
                                    {"nonsense": 1}])
def test_solver_options_are_checked(backend: str, option: dict) -> None:
    """tol='x', max_iter=-5 raised raw errors; tol=-1, check_tol=-1 / NaN were accepted."""
    if "tol" in option and backend == "qp":
        pytest.skip("the qp backend has no tolerance option")
    with pytest.raises(ValidationError):
        ForceAllocator(PROBLEM, backend, **option)


@pytest.mark.parametrize("bad", ["x", 0, -1, 2.5, None, 1j])
@pytest.mark.parametrize("certified", [False, True])
def test_mu_w_max_evals(bad, certified: bool) -> None:
    """max_evals='x' raised TypeError; 0 and -1 were ignored."""
    with pytest.raises(ValidationError):
        mu_w(PLANAR, WT, certified=certified, max_evals=bad)


@pytest.mark.parametrize("what", ["w", "G", "points"])
def test_complex_input_is_refused_not_truncated(what: str) -> None:
    g = _grasp(THREE)
    w = np.array([0, 0, -1.0, 0, 0, 0])
    if what == "points":
        with pytest.raises(ValidationError):
            Grasp.from_contacts(THREE + 1e-3j, THREE, "point", mu=0.6)
        return
    alloc = ForceAllocator(PROBLEM)
    with pytest.raises(ValidationError):
        alloc.solve(g.G + 1e-3j if what == "G" else g.G, w + 1e-3j if what == "w" else w)


def test_negative_link_lengths_and_string_options() -> None:
    with pytest.raises(ValidationError):
        two_finger_planar(link_lengths=(-1.0, 1.0))
    with pytest.raises(ValidationError):
        ForceProblem.from_grasp(_grasp(THREE), f_max="10")
    with pytest.raises(ValidationError):
        plan_grasp(_planar_family, (0.0, 1.0), WT, TT, n_sweep=2.7)


# --------------------------------------------------------------------------- #
# mu_w at extreme task scales                                                 #
# --------------------------------------------------------------------------- #

@pytest.mark.parametrize("scale", [1e-200, 1e-160, 1e-155, 1e-6, 1e6, 1e200])
@pytest.mark.parametrize("planar", [True, False])
@pytest.mark.parametrize("certified", [False, True])
def test_mu_w_at_extreme_task_scales(scale: float, planar: bool, certified: bool) -> None:
    """TaskEllipsoid(1e200 I) gave lower > upper; below 1e-155 OverflowError / upper=inf.

    mu_w(s A) = mu_w(A) / s: the scaled measure times s is the unit one.
    """
    g = PLANAR if planar else _grasp(FOUR)
    d = 3 if planar else 6
    unit = mu_w(g, TaskEllipsoid(np.eye(d)), certified=certified)
    task = TaskEllipsoid(scale * np.eye(d))
    res = mu_w(g, task, certified=certified)
    if certified:
        res.check(g, task)
        assert 0 <= res.lower <= res.upper < math.inf
        assert res.lower * scale == pytest.approx(unit.lower, rel=1e-9)
        assert res.upper * scale == pytest.approx(unit.upper, rel=1e-9)
    else:
        assert math.isfinite(res.value)
        assert res.value * scale == pytest.approx(unit.value, rel=1e-9)


# --------------------------------------------------------------------------- #
# The smaller bullets                                                         #
# --------------------------------------------------------------------------- #

def test_planar_point_cone_by_name() -> None:
    c = ContactCone("planar_point", mu=0.5)
    assert c.model is ContactModel.PLANAR_POINT_WITH_FRICTION and c.dim == 2


def test_huge_normal_is_normalised_not_rejected() -> None:
    """A normal [1e300, 1e300, 0] was "not finite" (its norm overflows)."""
    n = np.array([[1e300, 1e300, 0], [-1, 0, 0], [0, 1, 0]])
    ref = Grasp.from_contacts(THREE, [[1, 1, 0], [-1, 0, 0], [0, 1, 0]], "point", mu=0.6)
    g = Grasp.from_contacts(THREE, n, "point", mu=0.6)
    np.testing.assert_allclose(g.G, ref.G, atol=1e-12)


def test_numpy_scalar_options() -> None:
    """safety=np.float32(0.5) was rejected."""
    g = _grasp(THREE)
    p = ForceProblem.from_grasp(g, "track", safety=np.float32(0.5),
                                margin=np.float64(0.1), f_max=np.int64(20))
    assert p.safety == 0.5
    ForceAllocator(p).solve(g.G, [0, 0, -1.0, 0, 0, 0]).check()


def test_solver_failures_are_solver_errors_with_status() -> None:
    """An iteration limit too small to converge: SolverError carrying the solver's status."""
    alloc = ForceAllocator(ForceProblem.from_grasp(_grasp(FOUR), "min_norm"), "clarabel",
                           max_iter=1)
    try:
        alloc.solve(_grasp(FOUR).G, [0.3, 0.1, -1.0, 0.02, 0.0, 0.01])
    except SolverError as exc:
        assert exc.status
    except InfeasibleWrench:                   # pragma: no cover - would be a wrong answer
        raise AssertionError("a feasible wrench was called infeasible") from None
