"""Tests of gforce.surfaces: Gauss frame, M, K, T (thesis §3.2, Ex. 3.1–3.5).

Conventions checked here (see the module docstring):
* Gauss frame x = f_u1/|f_u1|, z = outward normal, y = z x x (eq. 3.5);
* M = [x y]^T df (eq. 3.7 for orthogonal right-handed charts);
* II_ij = n_ui . f_uj -- the sign Example 3.3 prints.  Def. 3.4 prints
  II = -dn . df, under which Ex. 3.3 would read diag(-rho, -rho cos^2 u) and
  eq. 3.6 would give the sphere K = -I/rho, contradicting Ex. 3.5.  We follow
  the examples, so a convex body has K > 0 with the outward normal;
* K = M^-T II M^-1 (eq. 3.6), T = y^T dx M^-1 (Def. 3.6).
"""

import math

import numpy as np
import pytest

from gforce import lie
from gforce.errors import NonFiniteError, ShapeError, SurfaceError, ValidationError
from gforce.surfaces import (
    Cylinder,
    Ellipsoid,
    ParametricSurface,
    Plane,
    Sphere,
    Surface,
    richardson_derivatives,
)

# ---------------------------------------------------------------------------
# Fixtures: a torus given by user functions, with hand-derived truth
# ---------------------------------------------------------------------------

R0, RT = 2.0, 0.7  # torus: centre-circle radius, tube radius


def torus_f(u):
    t, p = u[0], u[1]
    return np.array(
        [(R0 + RT * np.cos(p)) * np.cos(t), (R0 + RT * np.cos(p)) * np.sin(t), RT * np.sin(p)]
    )


def torus_df(u):
    t, p = u
    return np.array(
        [
            [-(R0 + RT * np.cos(p)) * np.sin(t), -RT * np.sin(p) * np.cos(t)],
            [(R0 + RT * np.cos(p)) * np.cos(t), -RT * np.sin(p) * np.sin(t)],
            [0.0, RT * np.cos(p)],
        ]
    )


def torus_ddf(u):
    t, p = u
    H = np.zeros((3, 2, 2))
    H[:, 0, 0] = [-(R0 + RT * np.cos(p)) * np.cos(t), -(R0 + RT * np.cos(p)) * np.sin(t), 0.0]
    H[:, 0, 1] = H[:, 1, 0] = [RT * np.sin(p) * np.sin(t), -RT * np.sin(p) * np.cos(t), 0.0]
    H[:, 1, 1] = [-RT * np.cos(p) * np.cos(t), -RT * np.cos(p) * np.sin(t), -RT * np.sin(p)]
    return H


def torus_truth(u):
    """Hand-derived M, K, T of the torus chart (theta, phi), outward normal."""
    t, p = u
    rho = R0 + RT * math.cos(p)
    M = np.diag([rho, RT])
    K = np.diag([math.cos(p) / rho, 1.0 / RT])
    T = np.array([[math.sin(p) / rho, 0.0]])
    return M, K, T


TORUS_DOMAIN = ((-math.pi, math.pi), (-math.pi, math.pi))


def torus(kind):
    if kind == "exact":
        return ParametricSurface(torus_f, torus_df, torus_ddf, domain=TORUS_DOMAIN)
    if kind == "complex_step":
        return ParametricSurface(torus_f, domain=TORUS_DOMAIN, complex_step=True)
    return ParametricSurface(torus_f, domain=TORUS_DOMAIN)


def outward_reference(surface, p):
    """An outward direction at surface point p, from the body's shape (not the chart)."""
    if isinstance(surface, Plane):
        return np.array([0.0, 0.0, 1.0])
    if isinstance(surface, Ellipsoid):
        return p / np.array([surface.a, surface.b, surface.c]) ** 2  # gradient of the quadric
    if isinstance(surface, Cylinder):
        return np.array([p[0], p[1], 0.0])
    # torus: away from the nearest point of the centre circle
    c = R0 * np.array([p[0], p[1], 0.0]) / math.hypot(p[0], p[1])
    return p - c


SURFACES = {
    "plane": Plane(),
    "sphere": Sphere(1.3),
    "ellipsoid": Ellipsoid(1.0, 0.6, 0.4),
    "football": Ellipsoid(1.0, 1.0, 1.8),
    "cylinder": Cylinder(0.25),
    "torus_exact": torus("exact"),
    "torus_numeric": torus("numeric"),
}


def sample_points(surface, rng, n=6):
    out = []
    for chart in surface.charts:
        for _ in range(n):
            lo = np.maximum(np.array(chart.lower), -2.0)
            hi = np.minimum(np.array(chart.upper), 2.0)
            u = lo + (hi - lo) * rng.uniform(0.1, 0.9, size=2)
            out.append((chart.name, u))
    return out


# ---------------------------------------------------------------------------
# Independent finite-difference geometry (from f alone)
# ---------------------------------------------------------------------------


def fd_frame(surface, chart, u, h=1e-5):
    """Gauss frame from central differences of f, oriented by the chart's handedness."""
    e = np.eye(2)
    J = np.column_stack(
        [
            (surface.point(u + h * e[j], chart) - surface.point(u - h * e[j], chart)) / (2 * h)
            for j in range(2)
        ]
    )
    sign = surface.chart(chart).orientation
    N = np.cross(J[:, 0], J[:, 1])
    z = sign * N / np.linalg.norm(N)
    x = J[:, 0] / np.linalg.norm(J[:, 0])
    return np.column_stack([x, np.cross(z, x), z]), J


def fd_geometry(surface, chart, u, h=1e-4):
    """M, K, T from the definitions, with frames differentiated numerically."""
    F, J = fd_frame(surface, chart, u)
    e = np.eye(2)
    dF = [
        (fd_frame(surface, chart, u + h * e[j])[0] - fd_frame(surface, chart, u - h * e[j])[0])
        / (2 * h)
        for j in range(2)
    ]
    M = F[:, :2].T @ J
    dx = np.column_stack([dF[j][:, 0] for j in range(2)])
    dz = np.column_stack([dF[j][:, 2] for j in range(2)])
    Minv = np.linalg.inv(M)
    K = F[:, :2].T @ dz @ Minv
    T = (F[:, 1] @ dx @ Minv).reshape(1, 2)
    return F, M, K, T


@pytest.mark.parametrize("name", list(SURFACES))
def test_gauss_frame_orthonormal_right_handed_outward(name):
    surface = SURFACES[name]
    rng = np.random.default_rng(1)
    for chart, u in sample_points(surface, rng):
        g = surface.geometry(u, chart)
        F = g.frame
        assert np.allclose(F.T @ F, np.eye(3), atol=1e-12)
        assert np.linalg.det(F) == pytest.approx(1.0, abs=1e-12)
        assert np.allclose(F[:, 0], surface.derivatives(u, chart)[1][:, 0] / g.M[0, 0])
        ref = outward_reference(surface, g.point)
        assert g.normal @ ref > 0.99 * np.linalg.norm(ref)  # outward and normal
        # the contact-frame helper: origin f(u), axes the Gauss frame
        G = surface.contact_frame(u, chart)
        assert lie.is_transform(G)
        assert np.allclose(G[:3, 3], surface.point(u, chart))
        assert np.allclose(G[:3, :3], F)


@pytest.mark.parametrize("name", list(SURFACES))
def test_M_K_T_against_finite_differences(name):
    surface = SURFACES[name]
    rng = np.random.default_rng(2)
    for chart, u in sample_points(surface, rng, n=3):
        g = surface.geometry(u, chart)
        F, M, K, T = fd_geometry(surface, chart, u)
        assert np.allclose(g.frame, F, atol=1e-9)
        assert np.allclose(g.M, M, atol=1e-8)
        assert np.allclose(g.K, K, atol=1e-6)
        assert np.allclose(g.T, T, atol=1e-6)
        assert np.allclose(g.K, g.K.T, atol=1e-12)
        # proof of Thm 3.1 (eq. 3.20): [x y z]^T df = [M; 0]
        df = surface.derivatives(u, chart)[1]
        assert np.allclose(g.frame.T @ df, np.vstack([g.M, [0.0, 0.0]]), atol=1e-10)


@pytest.mark.parametrize("kind", ["exact", "complex_step", "numeric"])
def test_torus_parametric_surface_against_hand_derived_truth(kind):
    surface = torus(kind)
    rng = np.random.default_rng(3)
    for _ in range(10):
        u = rng.uniform(-3.0, 3.0, size=2)
        M, K, T = torus_truth(u)
        g = surface.geometry(u)
        tol = 1e-12 if kind == "exact" else 1e-9
        assert np.allclose(g.M, M, atol=tol)
        assert np.allclose(g.K, K, atol=tol)
        assert np.allclose(g.T, T, atol=tol)


def test_parametric_derivative_accuracy_as_stated():
    """The docstring of ParametricSurface / richardson_derivatives: df to ~1e-11 |f|,
    ddf to ~1e-9 |f| from f alone; ddf to ~1e-11 |f| with df or the complex step;
    complex-step df to ~1e-16 |f|."""
    rng = np.random.default_rng(4)
    cs = torus("complex_step")
    for _ in range(25):
        u = rng.uniform(-3.0, 3.0, size=2)
        F = np.linalg.norm(torus_f(u))
        J, H = richardson_derivatives(torus_f, u)
        assert np.max(np.abs(J - torus_df(u))) <= 1e-11 * F
        assert np.max(np.abs(H - torus_ddf(u))) <= 1e-9 * F
        J2, H2 = richardson_derivatives(torus_f, u, df=torus_df)
        assert np.array_equal(J2, torus_df(u))
        assert np.max(np.abs(H2 - torus_ddf(u))) <= 1e-11 * F
        _, J3, H3 = cs.derivatives(u)
        assert np.max(np.abs(J3 - torus_df(u))) <= 1e-15 * F
        assert np.max(np.abs(H3 - torus_ddf(u))) <= 1e-11 * F


# ---------------------------------------------------------------------------
# The thesis' printed values
# ---------------------------------------------------------------------------


def test_example_3_1_sphere_charts_and_partials():
    rho = 1.7
    s = Sphere(rho)
    for u, v in [(0.3, -0.8), (-1.2, 2.9), (0.0, 0.0)]:
        cu, su, cv, sv = math.cos(u), math.sin(u), math.cos(v), math.sin(v)
        f, df, _ = s.derivatives([u, v], "f")
        assert np.allclose(f, rho * np.array([cu * cv, -cu * sv, su]))  # eq. 3.1
        assert np.allclose(df[:, 0], rho * np.array([-su * cv, su * sv, cu]))
        # printed f_v = (-rho cos u sin v, -rho cos u sin v, 0): a slip; the derivative
        # of eq. 3.1 has second component -rho cos u cos v.
        assert np.allclose(df[:, 1], rho * np.array([-cu * sv, -cu * cv, 0.0]))
        fh, dfh, _ = s.derivatives([u, v], "f_hat")
        assert np.allclose(fh, rho * np.array([-cu * cv, su, cu * sv]))
        assert np.allclose(dfh[:, 0], rho * np.array([su * cv, cu, -su * sv]))
        assert np.allclose(dfh[:, 1], rho * np.array([cu * sv, 0.0, cu * cv]))
    # f_hat is left-handed w.r.t. the outward normal (f_u x f_v points inward),
    # which §3.3 excludes; gforce keeps the chart and M22 = -|f_v| (Theorem 3.1
    # stays exact with M = [x y]^T df).
    _, dfh, _ = s.derivatives([0.2, 0.3], "f_hat")
    assert np.cross(dfh[:, 0], dfh[:, 1]) @ s.point([0.2, 0.3], "f_hat") < 0
    assert s.chart("f_hat").orientation == -1
    M = s.metric([0.2, 0.3], "f_hat")
    assert np.allclose(M, np.diag([rho, -rho * math.cos(0.2)]))
    # the two charts cover the sphere: poles and the seam of f lie inside f_hat
    for p in ([0, 0, rho], [0, 0, -rho], [-rho * math.cos(0.4), 0, rho * math.sin(0.4)]):
        assert s.locate(p)[0] == "f_hat"


def test_example_3_2_football():
    c = 1.8
    foot = Ellipsoid(1.0, 1.0, c)
    u, v = 0.4, -2.0
    assert np.allclose(
        foot.point([u, v], "f"),
        [math.cos(u) * math.cos(v), -math.cos(u) * math.sin(v), c * math.sin(u)],
    )
    assert np.allclose(
        foot.point([u, v], "f_hat"),
        [-math.cos(u) * math.cos(v), math.sin(u), c * math.cos(u) * math.sin(v)],
    )
    # The thesis states (after Prop. 3.1) that both charts are orthogonal.  True
    # for f; for f_hat, f_u . f_v = (1 - c^2) sin u cos u sin v cos v != 0 -- a
    # slip.  gforce's general M (upper triangular) handles it.
    I, _ = foot.fundamental_forms([u, v], "f")
    assert abs(I[0, 1]) < 1e-14
    I, _ = foot.fundamental_forms([u, v], "f_hat")
    su, cu, sv, cv = math.sin(u), math.cos(u), math.sin(v), math.cos(v)
    assert I[0, 1] == pytest.approx((1 - c**2) * su * cu * sv * cv, rel=1e-12)
    g = foot.geometry([u, v], "f_hat")
    assert g.M[0, 1] != 0.0
    # principal curvatures are chart-independent: compare with orthogonal chart f
    p = g.point
    u_f = [math.asin(p[2] / c), math.atan2(-p[1], p[0])]
    assert np.allclose(foot.point(u_f, "f"), p)
    assert np.allclose(
        np.linalg.eigvalsh(g.K), np.linalg.eigvalsh(foot.curvature(u_f, "f")), atol=1e-12
    )


def test_ellipsoid_non_orthogonal_chart_gaussian_curvature():
    """For a != b the charts are not orthogonal; det K must still be the Gaussian
    curvature 1 / (a b c)^2 / (x^2/a^4 + y^2/b^4 + z^2/c^4)^2 (independent formula)."""
    a, b, c = 1.0, 0.6, 0.4
    e = Ellipsoid(a, b, c)
    rng = np.random.default_rng(5)
    for chart, u in sample_points(e, rng):
        x, y, z = e.point(u, chart)
        KG = 1.0 / (a * b * c) ** 2 / (x**2 / a**4 + y**2 / b**4 + z**2 / c**4) ** 2
        K = e.curvature(u, chart)
        assert np.linalg.det(K) == pytest.approx(KG, rel=1e-10)
        assert np.all(np.linalg.eigvalsh(K) > 0)
    assert abs(e.fundamental_forms([0.5, 0.7])[0][0, 1]) > 0.01  # really non-orthogonal


def test_example_3_3_fundamental_forms():
    rho = 2.5
    s = Sphere(rho)
    u = 0.6
    I, II = s.fundamental_forms([u, 1.1], "f")
    assert np.allclose(I, np.diag([rho**2, rho**2 * math.cos(u) ** 2]))
    # Ex. 3.3 prints II = diag(rho, rho cos^2 u) for the outward normal: our sign.
    # (Def. 3.4's leading minus would give diag(-rho, -rho cos^2 u).)
    assert np.allclose(II, np.diag([rho, rho * math.cos(u) ** 2]))


def test_example_3_4_plane():
    g = Plane().geometry([0.7, -3.0])
    assert np.allclose(g.frame, np.eye(3))
    assert np.allclose(g.K, 0.0) and np.allclose(g.T, 0.0) and np.allclose(g.M, np.eye(2))
    assert np.allclose(g.point, [0.7, -3.0, 0.0])


def test_example_3_5_sphere_frame_and_forms():
    rho = 0.8
    s = Sphere(rho)
    for u, v in [(0.3, 1.0), (-1.0, -2.5), (1.3, 0.2)]:
        g = s.geometry([u, v], "f")
        su, cu, sv, cv = math.sin(u), math.cos(u), math.sin(v), math.cos(v)
        assert np.allclose(g.frame[:, 0], [-su * cv, su * sv, cu])
        assert np.allclose(g.frame[:, 1], [-sv, -cv, 0.0])
        assert np.allclose(g.frame[:, 2], [cu * cv, -cu * sv, su])
        assert np.allclose(g.K, np.eye(2) / rho)
        assert np.allclose(g.T, [[0.0, -math.tan(u) / rho]])
        assert np.allclose(g.M, np.diag([rho, rho * cu]))
        # eq. 3.7: M = I_u^(1/2) for this orthogonal chart
        I, _ = s.fundamental_forms([u, v])
        assert np.allclose(g.M @ g.M, I)


def test_cylinder_forms():
    cyl = Cylinder(0.25)
    for chart in ("f", "f_hat"):
        g = cyl.geometry([1.0, 0.3], chart)
        assert np.allclose(g.M, np.diag([0.25, 1.0]))
        assert np.allclose(g.K, np.diag([4.0, 0.0]))
        assert np.allclose(g.T, 0.0)
        assert np.allclose(g.frame[:, 1], [0.0, 0.0, 1.0])


def test_non_orthogonal_user_chart_general_formula():
    """A skewed chart of the sphere: same K = I/rho, M upper triangular, frame checks."""
    rho = 1.2

    def f(u):
        a, b = u[0], u[1] + 0.5 * u[0]
        return rho * np.array([np.cos(a) * np.cos(b), -np.cos(a) * np.sin(b), np.sin(a)])

    s = ParametricSurface(f, domain=((-1.2, 1.2), (-2.0, 2.0)), complex_step=True)
    g = s.geometry([0.3, 0.4])
    assert abs(g.M[0, 1]) > 0.1 and g.M[1, 0] == 0.0
    assert np.allclose(g.K, np.eye(2) / rho, atol=1e-9)
    F, M, K, T = fd_geometry(s, "f", np.array([0.3, 0.4]))
    assert np.allclose(g.T, T, atol=1e-6) and np.allclose(g.M, M, atol=1e-8)


# ---------------------------------------------------------------------------
# locate()
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(SURFACES))
def test_locate_round_trip(name):
    surface = SURFACES[name]
    rng = np.random.default_rng(6)
    for chart, u in sample_points(surface, rng, n=4):
        p = surface.point(u, chart)
        found, u2 = surface.locate(p, tol=1e-9)
        assert np.linalg.norm(surface.point(u2, found) - p) <= 1e-9
        if found == chart:
            assert np.allclose(u2, u, atol=1e-7)


def test_locate_picks_chart_away_from_boundary():
    s = Sphere(1.0)
    chart, u = s.locate(s.point([1.5, 0.2], "f"))  # near the north pole of chart f
    assert chart == "f_hat"
    chart, u = s.locate(s.point([0.1, 0.2], "f"))
    assert chart == "f" and np.allclose(u, [0.1, 0.2])
    cyl = Cylinder(1.0)
    assert cyl.locate([-1.0, 1e-6, 0.3])[0] == "f_hat"  # seam of chart f


@pytest.mark.parametrize(
    "surface, p, dist",
    [
        (Sphere(1.0), [0.0, 1.2, 0.0], 0.2),
        (Ellipsoid(1.0, 0.6, 0.4), [0.0, 0.0, 0.5], 0.1),
        (Plane(), [1.0, 2.0, -0.03], 0.03),
        (Cylinder(0.5), [0.0, 0.2, 7.0], 0.3),
        (torus("numeric"), [R0 + RT + 0.05, 0.0, 0.0], 0.05),
    ],
)
def test_locate_rejects_off_surface_naming_distance(surface, p, dist):
    with pytest.raises(SurfaceError) as ei:
        surface.locate(p, tol=1e-6)
    assert ei.value.argument == "p"
    assert ei.value.value == pytest.approx(dist, rel=1e-6)
    assert f"{dist:.3g} m from the surface" in str(ei.value)
    # within a generous tolerance the same point is accepted
    chart, u = surface.locate(p, tol=1.01 * dist)
    assert surface.chart(chart).contains(u)


# ---------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "make, arg",
    [
        (lambda: Sphere(0.0), "radius"),
        (lambda: Sphere(-1.0), "radius"),
        (lambda: Sphere(float("nan")), "radius"),
        (lambda: Sphere("big"), "radius"),
        (lambda: Ellipsoid(1.0, -2.0, 1.0), "b"),
        (lambda: Ellipsoid(1.0, 1.0, float("inf")), "c"),
        (lambda: Cylinder(0.0), "radius"),
        (lambda: ParametricSurface(torus_f, domain=((1.0, 0.0), (0.0, 1.0))), "domain"),
        (lambda: ParametricSurface(torus_f, orientation=0), "orientation"),
        (lambda: ParametricSurface(torus_f, df=3.0), "df"),
        (lambda: ParametricSurface(torus_f, step=0.0), "step"),
    ],
)
def test_bad_construction(make, arg):
    with pytest.raises(SurfaceError) as ei:
        make()
    assert ei.value.argument == arg
    assert str(ei.value).startswith(f"{arg}:")


def test_u_outside_chart_and_bad_u():
    s = Sphere(1.0)
    with pytest.raises(SurfaceError) as ei:
        s.geometry([2.0, 0.0], "f")  # |u| < pi/2 required
    assert ei.value.argument == "u" and "outside the domain" in str(ei.value)
    assert "[2.0, 0.0]" in str(ei.value) and "'f'" in str(ei.value)
    with pytest.raises(NonFiniteError) as ei:
        s.point([np.nan, 0.0])
    assert ei.value.argument == "u"
    with pytest.raises(ShapeError):
        s.point([0.0, 0.0, 0.0])
    with pytest.raises(SurfaceError) as ei:
        s.geometry([0.0, 0.0], "north")
    assert ei.value.argument == "chart" and "north" in str(ei.value)
    with pytest.raises(SurfaceError) as ei:
        s.locate([1.0, 0.0, 0.0], tol=-1.0)
    assert ei.value.argument == "tol"
    with pytest.raises(NonFiniteError):
        s.locate([np.inf, 0.0, 0.0])
    assert issubclass(SurfaceError, ValidationError) and issubclass(SurfaceError, ValueError)


def test_singular_chart_and_bad_user_function():
    # a cone with its apex at u1 = 0: f_u1 x f_u2 = 0 there
    cone = ParametricSurface(
        lambda u: np.array([u[0] * np.cos(u[1]), u[0] * np.sin(u[1]), u[0]]),
        domain=((-1.0, 1.0), (-3.0, 3.0)),
    )
    with pytest.raises(SurfaceError) as ei:
        cone.geometry([0.0, 0.5])
    assert ei.value.argument == "u" and "singular" in str(ei.value)
    bad = ParametricSurface(lambda u: np.array([u[0], u[1]]), domain=((-1, 1), (-1, 1)))
    with pytest.raises(ShapeError) as ei:
        bad.geometry([0.0, 0.0])
    assert ei.value.argument == "f(u)"
    unbounded = ParametricSurface(lambda u: np.array([u[0], u[1], 0.0]))
    with pytest.raises(SurfaceError) as ei:
        unbounded.locate([0.0, 0.0, 0.0])
    assert "unbounded" in str(ei.value)


def test_surface_is_abstract():
    with pytest.raises(TypeError):
        Surface()
