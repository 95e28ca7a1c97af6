"""Tests of gforce.cones: membership, margin, projection, pyramids, conic forms, bad input.

Independent references: the cone definitions written out here by hand
(docs/conventions.md), and Euclidean projections computed by CVXPY.
"""

from __future__ import annotations

import math

import cvxpy as cp
import numpy as np
import pytest

from gforce.cones import (
    ConeStack,
    ContactCone,
    ContactModel,
    wrench_basis,
)
from gforce.conic_forms import conic_form, pyramid_form
from gforce.errors import ContactError, GforceError, NonFiniteError, ShapeError

CM = ContactModel

# (label, cone) -- every model, with and without friction where allowed
CONES = [
    ("frictionless", ContactCone(CM.FRICTIONLESS)),
    ("point", ContactCone(CM.POINT_WITH_FRICTION, mu=0.6)),
    ("point_mu0", ContactCone(CM.POINT_WITH_FRICTION, mu=0.0)),
    ("soft_elliptic", ContactCone(CM.SOFT_FINGER, mu=0.5, gamma=0.2)),
    ("soft_product", ContactCone(CM.SOFT_FINGER, mu=0.5, gamma=0.2, elliptic=False)),
    ("planar_frictionless", ContactCone(CM.PLANAR_FRICTIONLESS)),
    ("planar_point", ContactCone(CM.PLANAR_POINT_WITH_FRICTION, mu=0.4)),
    ("planar_point_mu0", ContactCone(CM.PLANAR_POINT_WITH_FRICTION, mu=0.0)),
]
IDS = [c[0] for c in CONES]


def by_definition(cone: ContactCone, x: np.ndarray, tol: float = 1e-12) -> bool:
    """Membership written from docs/conventions.md, independently of the module."""
    m, mu, g = cone.model, cone.mu, cone.gamma
    if m in (CM.FRICTIONLESS, CM.PLANAR_FRICTIONLESS):
        return x[0] >= -tol
    if m is CM.PLANAR_POINT_WITH_FRICTION:
        return abs(x[0]) <= mu * x[1] + tol
    ft = math.hypot(x[0], x[1])
    if m is CM.POINT_WITH_FRICTION:
        return ft <= mu * x[2] + tol and x[2] >= -tol
    if cone.elliptic:
        return math.sqrt(ft**2 / mu**2 + x[3] ** 2 / g**2) <= x[2] + tol
    return ft <= mu * x[2] + tol and abs(x[3]) <= g * x[2] + tol


def cvx_membership(cone: ContactCone, z: cp.Variable) -> list:
    m, mu, g = cone.model, cone.mu, cone.gamma
    if m in (CM.FRICTIONLESS, CM.PLANAR_FRICTIONLESS):
        return [z[0] >= 0]
    if m is CM.PLANAR_POINT_WITH_FRICTION:
        return [cp.abs(z[0]) <= mu * z[1], z[1] >= 0]
    if m is CM.POINT_WITH_FRICTION:
        return [cp.norm(z[:2]) <= mu * z[2], z[2] >= 0]
    if cone.elliptic:
        return [cp.norm(cp.hstack([z[0] / mu, z[1] / mu, z[3] / g])) <= z[2]]
    return [cp.norm(z[:2]) <= mu * z[2], cp.abs(z[3]) <= g * z[2]]


def cvx_project(cone: ContactCone, x: np.ndarray) -> np.ndarray:
    z = cp.Variable(cone.dim)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(z - x)), cvx_membership(cone, z))
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    return np.asarray(z.value)


def assert_projection_matches_cvxpy(cone: ContactCone, x: np.ndarray, p: np.ndarray) -> None:
    """``p`` is the projection of ``x``: in the cone, no farther than CVXPY's, the same point."""
    ref = cvx_project(cone, x)
    assert by_definition(cone, p, tol=1e-9)
    assert np.linalg.norm(p - x) <= np.linalg.norm(ref - x) + 1e-8
    assert np.allclose(p, ref, atol=1e-5)


def random_points(cone: ContactCone, rng: np.random.Generator, k: int) -> np.ndarray:
    """A mix of points inside, outside and in the polar cone."""
    X = rng.normal(size=(k, cone.dim)) * 2.0
    X[: k // 3, cone.normal_index] = np.abs(X[: k // 3, cone.normal_index]) + 3.0
    return X


@pytest.mark.parametrize("label,cone", CONES, ids=IDS)
def test_membership_matches_definition(label, cone):
    rng = np.random.default_rng(1)
    for x in random_points(cone, rng, 300):
        assert cone.contains(x, tol=0.0) == by_definition(cone, x, tol=0.0) or abs(
            cone.margin(x)) < 1e-12
    # the apex and the normal direction are in every cone
    assert cone.contains(np.zeros(cone.dim))
    e = np.zeros(cone.dim)
    e[cone.normal_index] = 1.0
    assert cone.contains(e) and cone.margin(e) == pytest.approx(1.0)
    assert not cone.contains(-e)


@pytest.mark.parametrize("label,cone", CONES, ids=IDS)
def test_margin_is_sup_of_normal_shift(label, cone):
    """margin(x) = sup{t : x - t e_n in K}, and f_n - h(x) by its formula."""
    rng = np.random.default_rng(2)
    e = np.zeros(cone.dim)
    e[cone.normal_index] = 1.0
    for x in random_points(cone, rng, 200):
        t = cone.margin(x)
        assert t == pytest.approx(x[cone.normal_index] - cone.gauge(x))
        if not math.isfinite(t):
            # mu = 0 and a tangential component: no shift along e_n helps
            assert t == -math.inf and not by_definition(cone, x - 1e6 * e)
            continue
        assert by_definition(cone, x - t * e, tol=1e-9)
        assert not by_definition(cone, x - (t + 1e-6) * e, tol=0.0)
        assert cone.contains(x) == (t >= -1e-9)


@pytest.mark.parametrize("label,cone", CONES, ids=IDS)
def test_projection_is_optimal_against_cvxpy(label, cone):
    rng = np.random.default_rng(3)
    for x in random_points(cone, rng, 12):
        assert_projection_matches_cvxpy(cone, x, cone.project(x))


@pytest.mark.parametrize("label,cone", CONES, ids=IDS)
def test_projection_moreau_properties(label, cone):
    """P(x) in K, x - P(x) in the polar cone, <P(x), x - P(x)> = 0, P idempotent."""
    rng = np.random.default_rng(4)
    inside = [random_points(cone, rng, 30)]
    for x in np.vstack(inside):
        p = cone.project(x)
        r = x - p
        assert abs(p @ r) < 1e-7 * (1 + np.linalg.norm(x) ** 2)
        assert np.allclose(cone.project(p), p, atol=1e-9)
        assert cone.distance(x) == pytest.approx(np.linalg.norm(r), abs=1e-12)
        # polar: <r, k> <= 0 for cone generators k sampled on the boundary and the axis
        for k in _boundary_samples(cone, rng, 20):
            assert r @ k <= 1e-7 * (1 + np.linalg.norm(r))
        if cone.contains(x, tol=0.0):
            assert np.allclose(p, x) and cone.distance(x) == 0.0


def _boundary_samples(cone: ContactCone, rng: np.random.Generator, k: int) -> list[np.ndarray]:
    m, mu, g = cone.model, cone.mu, cone.gamma
    out = []
    for _ in range(k):
        if m in (CM.FRICTIONLESS, CM.PLANAR_FRICTIONLESS):
            out.append(np.ones(1))
        elif m is CM.PLANAR_POINT_WITH_FRICTION:
            out.append(np.array([rng.choice([-1, 1]) * mu, 1.0]))
        else:
            a = rng.uniform(0, 2 * np.pi)
            ft = mu * np.array([math.cos(a), math.sin(a)])
            if m is CM.POINT_WITH_FRICTION:
                out.append(np.array([ft[0], ft[1], 1.0]))
            elif cone.elliptic:
                s = rng.uniform(0, 1)
                out.append(np.array([ft[0] * math.sqrt(1 - s * s), ft[1] * math.sqrt(1 - s * s),
                                     1.0, rng.choice([-1, 1]) * g * s]))
            else:
                out.append(np.array([ft[0], ft[1], 1.0, rng.choice([-1, 1]) * g]))
    return out


@pytest.mark.parametrize("label,cone", CONES, ids=IDS)
@pytest.mark.parametrize("edges", [3, 4, 8])
def test_pyramid_is_inscribed_and_touches(label, cone, edges):
    A = cone.pyramid(edges)
    rng = np.random.default_rng(5)
    X = np.vstack([random_points(cone, rng, 200), _near_cone(cone, rng, 400)])
    inside = X[np.all(X @ A.T <= 0, axis=1)]
    assert len(inside) > 20
    for x in inside:
        assert by_definition(cone, x, tol=1e-9)       # inscribed
    assert np.all(A @ np.eye(cone.dim)[cone.normal_index] <= 0)   # the normal is inside
    if cone.model is CM.POINT_WITH_FRICTION and cone.mu > 0:
        # the pyramid's edges lie on the friction circle: |f_t| = mu f_n
        th = 2 * np.pi * np.arange(edges) / edges
        for t in th:
            v = np.array([cone.mu * math.cos(t), cone.mu * math.sin(t), 1.0])
            assert np.all(A @ v <= 1e-12) and abs(cone.margin(v)) < 1e-12
    if cone.model in (CM.PLANAR_POINT_WITH_FRICTION, CM.FRICTIONLESS, CM.PLANAR_FRICTIONLESS):
        # polyhedral cones are reproduced exactly
        for x in X:
            assert bool(np.all(A @ x <= 1e-12)) == by_definition(cone, x, tol=1e-12)


def _near_cone(cone: ContactCone, rng: np.random.Generator, k: int) -> np.ndarray:
    """Points with f_n > 0 and tangential parts up to 1.2 times the friction limits."""
    X = np.zeros((k, cone.dim))
    fn = rng.uniform(0.1, 3.0, size=k)
    X[:, cone.normal_index] = fn
    tang = [j for j in range(min(cone.dim, 3)) if j != cone.normal_index]
    for j in tang:
        X[:, j] = rng.uniform(-1.2, 1.2, size=k) * cone.mu * fn
    if cone.dim == 4:
        X[:, 3] = rng.uniform(-1.2, 1.2, size=k) * cone.gamma * fn
    return X


def _in_form(form, x: np.ndarray, tol: float = 1e-12) -> bool:
    y = form.A @ x
    r = 0
    for kind, size in form.blocks:
        blk = y[r:r + size]
        if kind == "nonneg":
            if np.any(blk < -tol):
                return False
        elif blk[0] < np.linalg.norm(blk[1:]) - tol:
            return False
        r += size
    return True


def test_conic_form_equivalent_to_membership():
    cones = [c for _, c in CONES if not c.model.planar]
    form = conic_form(cones)
    dims = [c.dim for c in cones]
    offsets = np.concatenate([[0], np.cumsum(dims)])
    assert np.array_equal(form.offsets, offsets)
    assert np.array_equal(form.normals, offsets[:-1] + [c.normal_index for c in cones])
    assert form.A.shape == (sum(s for _, s in form.blocks), offsets[-1])
    rng = np.random.default_rng(6)
    for _ in range(400):
        x = np.concatenate([random_points(c, rng, 3)[rng.integers(3)] for c in cones])
        member = all(by_definition(c, x[offsets[i]:offsets[i + 1]], 0.0)
                     for i, c in enumerate(cones))
        assert _in_form(form, x, 1e-12) == member or min(
            abs(c.margin(x[offsets[i]:offsets[i + 1]])) for i, c in enumerate(cones)) < 1e-9
    # each block's rows belong to one contact
    r = 0
    for _, size in form.blocks:
        i = form.row_contact[r]
        assert np.all(form.row_contact[r:r + size] == i)
        cols = np.nonzero(np.any(form.A[r:r + size] != 0, axis=0))[0]
        assert np.all((cols >= offsets[i]) & (cols < offsets[i + 1]))
        r += size


def test_planar_conic_and_pyramid_forms():
    cones = [c for _, c in CONES if c.model.planar]
    for form in (conic_form(cones), pyramid_form(cones, 4)):
        rng = np.random.default_rng(7)
        offsets = form.offsets
        for _ in range(300):
            x = np.concatenate([random_points(c, rng, 3)[rng.integers(3)] for c in cones])
            member = all(by_definition(c, x[offsets[i]:offsets[i + 1]], 0.0)
                         for i, c in enumerate(cones))
            assert _in_form(form, x, 1e-12) == member


def test_mu_zero_forms_keep_the_normal_force_unisense():
    """Regression: with mu = 0, |f_t| <= mu f_n alone leaves f_n free."""
    for cone, x in ((ContactCone(CM.POINT_WITH_FRICTION, 0.0), [0, 0, -1.0]),
                    (ContactCone(CM.PLANAR_POINT_WITH_FRICTION, 0.0), [0, -1.0])):
        x = np.array(x)
        assert not cone.contains(x)
        assert not _in_form(conic_form([cone]), x)
        assert not np.all(cone.pyramid(4) @ x <= 0)
        assert _in_form(conic_form([cone]), -x)


@pytest.mark.parametrize("label,cone", CONES, ids=IDS)
def test_contains_with_tolerance_is_distance_within_tol(label, cone):
    """contains(x, tol) iff x is within tol (N) of the cone -- also where the margin
    is -inf: regression for mu = 0 cones, which rejected round-off f_t = 1e-15."""
    rng = np.random.default_rng(9)
    for x in np.vstack([random_points(cone, rng, 100), _near_cone(cone, rng, 100)]):
        p = cone.project(x)
        for tol in (1e-9, 1e-3):
            y = p + (x - p) * min(1.0, 0.5 * tol / max(np.linalg.norm(x - p), 1e-300))
            assert cone.contains(y, tol)                         # within tol/2 of K
            z = p + (x - p) * (2.0 * tol / np.linalg.norm(x - p)) if cone.distance(x) else p
            assert cone.contains(z, tol) == (cone.distance(z) <= tol)
    e = np.zeros(cone.dim)
    e[cone.normal_index] = 1.0
    noise = np.full(cone.dim, 1e-15)
    assert cone.contains(e + noise) and not cone.contains(-e + noise)


@pytest.mark.parametrize("label,cone", CONES, ids=IDS)
def test_projection_of_a_pull_is_the_apex(label, cone):
    """Regression: x = -e_n (a pull along the normal, no tangential part) projects to
    0.  With mu = 0 the test ||f_t|| <= mu f_n read 0 <= 0 and kept x as 'inside'."""
    e = np.zeros(cone.dim)
    e[cone.normal_index] = 1.0
    assert np.array_equal(cone.project(-2.0 * e), np.zeros(cone.dim))
    assert cone.distance(-2.0 * e) == pytest.approx(2.0)
    assert not cone.contains(-2.0 * e)
    assert np.allclose(cone.project(3.0 * e), 3.0 * e)


def test_pyramid_form_matches_pyramids():
    cones = [ContactCone(CM.POINT_WITH_FRICTION, 0.7), ContactCone(CM.SOFT_FINGER, 0.5, 0.1),
             ContactCone(CM.FRICTIONLESS)]
    form = pyramid_form(cones, 6)
    assert all(kind == "nonneg" for kind, _ in form.blocks)
    rng = np.random.default_rng(8)
    for _ in range(200):
        x = rng.normal(size=form.offsets[-1])
        expect = all(np.all(c.pyramid(6) @ x[form.offsets[i]:form.offsets[i + 1]] <= 0)
                     for i, c in enumerate(cones))
        assert _in_form(form, x, 0.0) == expect


def test_wrench_basis_eq_3_50():
    assert wrench_basis(CM.FRICTIONLESS).T.tolist() == [[0, 0, 1, 0, 0, 0]]
    assert np.array_equal(wrench_basis(CM.POINT_WITH_FRICTION), np.eye(6)[:, :3])
    assert np.array_equal(wrench_basis(CM.SOFT_FINGER), np.eye(6)[:, [0, 1, 2, 5]])
    assert np.array_equal(wrench_basis(CM.PLANAR_POINT_WITH_FRICTION), np.eye(3)[:, :2])
    assert np.array_equal(wrench_basis(CM.PLANAR_FRICTIONLESS), np.eye(3)[:, [1]])


def test_scaled_cone_is_smaller():
    c = ContactCone(CM.SOFT_FINGER, 0.8, 0.3)
    s = c.scaled(0.5)
    assert (s.mu, s.gamma) == (0.4, 0.15)
    x = np.array([0.5, 0.0, 1.0, 0.0])
    assert c.contains(x) and not s.contains(x)


def test_parse_names_and_planar_mapping():
    assert ContactModel.parse("Point-With-Friction") is CM.POINT_WITH_FRICTION
    assert ContactModel.parse("point", planar=True) is CM.PLANAR_POINT_WITH_FRICTION
    assert ContactModel.parse("frictionless", planar=True) is CM.PLANAR_FRICTIONLESS
    assert CM.SOFT_FINGER.dim == 4 and CM.SOFT_FINGER.normal_index == 2


@pytest.mark.parametrize(
    "kwargs,argument",
    [
        (dict(model=CM.POINT_WITH_FRICTION, mu=-0.1), "mu"),
        (dict(model=CM.POINT_WITH_FRICTION, mu=float("nan")), "mu"),
        (dict(model=CM.POINT_WITH_FRICTION, mu=float("inf")), "mu"),
        (dict(model=CM.POINT_WITH_FRICTION, mu="0.5"), "mu"),
        (dict(model=CM.SOFT_FINGER, mu=0.5), "gamma"),
        (dict(model=CM.SOFT_FINGER, mu=0.5, gamma=0.0), "gamma"),
        (dict(model=CM.SOFT_FINGER, mu=0.5, gamma=float("nan")), "gamma"),
        (dict(model=CM.SOFT_FINGER, mu=0.5, gamma="a"), "gamma"),
        (dict(model=CM.SOFT_FINGER, mu=0.0, gamma=0.1), "mu"),
        (dict(model="sticky", mu=0.5), "model"),
    ],
)
def test_bad_cone_parameters_raise_contact_error(kwargs, argument):
    with pytest.raises(ContactError) as e:
        ContactCone(**kwargs, index=3)
    assert e.value.argument == argument and e.value.index == 3
    assert f"{argument}[3]" in str(e.value)


def test_bad_cone_inputs():
    c = ContactCone(CM.POINT_WITH_FRICTION, 0.5, index=2)
    with pytest.raises(ShapeError, match="contact 2"):
        c.margin([1.0, 2.0])
    with pytest.raises(NonFiniteError):
        c.project([0.0, np.nan, 1.0])
    with pytest.raises(ContactError, match="edges"):
        c.pyramid(2)
    with pytest.raises(ContactError, match="safety"):
        c.scaled(1.5)
    with pytest.raises(ContactError, match="planar"):
        ContactModel.parse("soft", planar=True, index=0)
    with pytest.raises(ContactError, match="spatial"):
        ContactModel.parse(CM.PLANAR_POINT_WITH_FRICTION, planar=False)
    with pytest.raises(GforceError):
        ContactModel.parse(3.0)


# ---------------------------------------------------------------------------
# vectorised kernels and ConeStack: against the scalar methods and CVXPY
# ---------------------------------------------------------------------------

SPATIAL = [c for _, c in CONES if not c.model.planar]
PLANAR = [c for _, c in CONES if c.model.planar]
STACKS = {
    "spatial_mixed": SPATIAL,
    "planar_mixed": PLANAR,
    "points": [ContactCone(CM.POINT_WITH_FRICTION, mu) for mu in (0.6, 0.3, 0.9, 0.6)],
    "planar_points": [ContactCone(CM.PLANAR_POINT_WITH_FRICTION, 0.4)] * 3,
    "interleaved": SPATIAL[::-1] + SPATIAL + [ContactCone(CM.FRICTIONLESS)],
    "everything": [c for _, c in CONES],
}


def stacked_points(cones, rng, rows: int) -> np.ndarray:
    """Rows (rows, n) of stacked forces: inside, outside, polar and near the boundary."""
    out = []
    for _ in range(rows):
        parts = []
        for c in cones:
            pool = np.vstack([random_points(c, rng, 3), _near_cone(c, rng, 2)])
            parts.append(pool[rng.integers(len(pool))])
        out.append(np.concatenate(parts))
    return np.array(out)


@pytest.mark.parametrize("name", sorted(STACKS))
def test_cone_stack_matches_the_scalar_cone_methods(name):
    cones = STACKS[name]
    stack = ConeStack(cones)
    o = stack.offsets
    assert stack.k == len(cones) and stack.n == sum(c.dim for c in cones)
    assert np.array_equal(stack.normals, o[:-1] + [c.normal_index for c in cones])
    assert np.array_equal(stack.owner, np.repeat(np.arange(len(cones)), np.diff(o)))
    rng = np.random.default_rng(10)
    X = stacked_points(cones, rng, 60)
    M, P = stack.margins(X), stack.project(X)
    D, C = stack.distances(X), stack.contains(X, 1e-9)
    assert M.shape == D.shape == C.shape == (60, len(cones)) and P.shape == X.shape
    for r, x in enumerate(X):
        for i, c in enumerate(cones):
            xi = x[o[i]:o[i + 1]]
            np.testing.assert_allclose(M[r, i], c.margin(xi), rtol=1e-15, atol=0)
            np.testing.assert_allclose(P[r, o[i]:o[i + 1]], c.project(xi), rtol=0, atol=1e-12)
            assert D[r, i] == pytest.approx(c.distance(xi), abs=1e-12)
            assert C[r, i] == c.contains(xi, 1e-9)
    # any leading shape: one row, and the rows as a (3, 20) batch, give the same numbers
    np.testing.assert_allclose(stack.margins(X[7]), M[7], rtol=1e-15, atol=0)
    for r in (0, 7):                                           # the per-tick entry point
        np.testing.assert_array_equal(stack.tick_margins(X[r].copy()), stack.margins(X[r]))
    np.testing.assert_allclose(stack.project(X[7]), P[7], rtol=0, atol=1e-15)
    np.testing.assert_allclose(stack.margins(X.reshape(3, 20, -1)).reshape(M.shape), M,
                               rtol=1e-15, atol=0)
    np.testing.assert_allclose(stack.project(X.reshape(3, 20, -1)).reshape(P.shape), P,
                               rtol=0, atol=1e-15)
    assert stack.margins(X.tolist()).shape == M.shape          # lists are accepted


def test_vectorised_projection_against_cvxpy():
    """All contact models in one stack, several rows at once, against CVXPY per contact."""
    cones = STACKS["everything"]
    stack = ConeStack(cones)
    o = stack.offsets
    X = stacked_points(cones, np.random.default_rng(11), 5)
    P = stack.project(X)
    for x, p in zip(X, P, strict=True):
        for i, c in enumerate(cones):
            assert_projection_matches_cvxpy(c, x[o[i]:o[i + 1]], p[o[i]:o[i + 1]])


@pytest.mark.parametrize("label,cone", CONES, ids=IDS)
def test_section_support_against_cvxpy(label, cone):
    """max {g . x : x in K, f_n = 1} in closed form, and its maximiser, against CVXPY."""
    rng = np.random.default_rng(12)
    Gs = rng.normal(size=(6, cone.dim))
    Gs[0, :] = 0.0
    Gs[0, cone.normal_index] = 1.0                   # no tangential part: f_t = 0
    vals, Xs = ConeStack([cone]).section_support(Gs)
    z = cp.Variable(cone.dim)
    g = cp.Parameter(cone.dim)
    prob = cp.Problem(cp.Maximize(g @ z), cvx_membership(cone, z) + [z[cone.normal_index] == 1])
    for gi, v, x in zip(Gs, vals[:, 0], Xs, strict=True):
        g.value = gi
        prob.solve(solver=cp.CLARABEL)
        assert v == pytest.approx(prob.value, abs=1e-6)
        assert x[cone.normal_index] == 1.0 and by_definition(cone, x, tol=1e-12)
        assert gi @ x == pytest.approx(v, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("label,cone", [c for c in CONES if c[1].kind != "ray"],
                         ids=[c[0] for c in CONES if c[1].kind != "ray"])
def test_margin_lipschitz_constant(label, cone):
    """|margin(x) - margin(y)| <= L |x - y|, and L is the largest gradient norm."""
    L = cone.margin_lipschitz
    rng = np.random.default_rng(13)
    X, Y = random_points(cone, rng, 300), random_points(cone, rng, 300)
    for x, y in zip(X, Y, strict=True):
        assert abs(cone.margin(x) - cone.margin(y)) <= L * np.linalg.norm(x - y) * (1 + 1e-12)
    h, best = 1e-7, 0.0
    for x in random_points(cone, rng, 400):
        grad = [(cone.margin(x + h * e) - cone.margin(x - h * e)) / (2 * h)
                for e in np.eye(cone.dim)]
        best = max(best, float(np.linalg.norm(grad)))
    assert 0.8 * L <= best <= L * (1 + 1e-6)


def test_kinds_and_mu_zero_rays():
    kinds = {label: cone.kind for label, cone in CONES}
    assert kinds == {"frictionless": "frictionless", "point": "point", "point_mu0": "ray",
                     "soft_elliptic": "soft_elliptic", "soft_product": "soft_product",
                     "planar_frictionless": "frictionless", "planar_point": "point",
                     "planar_point_mu0": "ray"}
    ray = ContactCone(CM.POINT_WITH_FRICTION, 0.0)
    assert ray.margin_lipschitz == math.inf
    stack = ConeStack([ray, ray])
    X = np.array([[0.0, 0.0, 2.0, 1e-15, 0.0, 1.0]])
    np.testing.assert_array_equal(stack.margins(X), [[2.0, -math.inf]])
    # within tol by the distance although the margin is -inf
    np.testing.assert_array_equal(stack.contains(X, 1e-9), [[True, True]])
    np.testing.assert_array_equal(stack.contains(X, 0.0), [[True, False]])


@pytest.mark.parametrize("mu,gamma", [(0.5, 0.1), (1e-3, 5.0), (4.0, 1e-3)])
def test_elliptic_projection_edge_rows_against_cvxpy(mu, gamma):
    """The secular-equation Newton iteration of the elliptic soft-finger projection on the
    rows that stress it: f_n = 0 exactly, f_n << 0 (near the polar cone), f_n tiny,
    tangential part tiny, and far-apart axes ``mu``, ``gamma``."""
    cone = ContactCone(CM.SOFT_FINGER, mu=mu, gamma=gamma)
    rng = np.random.default_rng(13)
    X = rng.normal(size=(12, 4)) * 3.0
    X[0:3, 2] = 0.0
    X[3:6, 2] = -np.abs(X[3:6, 2]) * 40.0
    X[6:8, 2] = 1e-200
    X[8:10, :2] *= 1e-12
    P = ConeStack([cone]).project(X)
    for x, p in zip(X, P, strict=True):
        assert_projection_matches_cvxpy(cone, x, p)
        np.testing.assert_allclose(cone.project(x), p, rtol=0, atol=1e-12)
