"""gforce.rolling: the rolling vector fields (eqs. 4.18-4.19), exact Lie brackets,
the Chow rank test (Algorithm 4.2) and the thesis' Examples 4.4-4.6.

The vector fields are checked against gforce.contact's Montana equations (an
independent implementation), the brackets against central differences of those,
and the examples against the thesis' closed forms as corrected in
docs/thesis-errata.md (each correction also pinned by its own test).
"""

import math

import numpy as np
import pytest

from gforce import lie
from gforce.contact import ContactCoordinates, contact_points, rolling_rates
from gforce.errors import NonFiniteError, ShapeError, SingularContactGeometry, SurfaceError
from gforce.errors import ValidationError as GValidationError
from gforce.rolling import (
    MissingDerivatives,
    RollingDisk,
    RollingPair,
    VectorFieldSystem,
    circle_loop,
    curvature_integral,
    hall_basis,
    lift_curve,
)
from gforce.rolling.plain_fields import forms_batch_closed, plain_geometry
from gforce.rolling.surface_jets import forms_batch
from gforce.surfaces import Box, Cylinder, Ellipsoid, ParametricSurface, Plane, Sphere

rng = np.random.default_rng(20261216)


def torus(R0=2.0, r=0.5):
    def f(u):
        return np.array([(R0 + r * np.cos(u[1])) * np.cos(u[0]),
                         (R0 + r * np.cos(u[1])) * np.sin(u[0]), r * np.sin(u[1])])

    return ParametricSurface(f, domain=((-3.0, 3.0), (-3.0, 3.0)), complex_step=True)


PAIRS = {
    "ball-plane": (Sphere(1.0), Plane(), ("f", "f")),
    "ball-plane-fhat": (Sphere(0.7), Plane(), ("f_hat", "f")),
    "ball-ball": (Sphere(1.0), Sphere(2.0), ("f", "f_hat")),
    "ellipsoid-plane": (Ellipsoid(1.0, 0.8, 0.6), Plane(), ("f", "f")),
    "ball-ellipsoid": (Sphere(0.3), Ellipsoid(1.0, 0.7, 0.5), ("f_hat", "f")),
    "ball-cylinder": (Sphere(0.4), Cylinder(1.0), ("f", "f")),
    "torus-ball": (torus(), Sphere(1.5), ("f", "f")),
}


def random_p(charts, scale=0.8):
    u = rng.uniform(-scale, scale, 4)
    return ContactCoordinates(u[:2], u[2:], rng.uniform(-3, 3), *charts)


def montana_fields(pair, p):
    """X1, X2 from gforce.contact (rolling with w = e_x, e_y)."""
    return np.column_stack([
        rolling_rates(pair.surface1, pair.surface2, p, w).as_vector() for w in ([1, 0], [0, 1])])


def fd_bracket(F, G, x, h=1e-5):
    """[F, G] = DG F - DF G by central differences."""
    return ((G(x + h * F(x)) - G(x - h * F(x))) - (F(x + h * G(x)) - F(x - h * G(x)))) / (2 * h)


# ---------------------------------------------------------------------------
# Vector fields
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(PAIRS))
def test_vector_fields_are_montanas_equations(name):
    s1, s2, charts = PAIRS[name]
    pair = RollingPair(s1, s2)
    for _ in range(5):
        p = random_p(charts)
        X = pair.vector_fields(p)
        assert X.shape == (5, 2)
        assert np.allclose(X, montana_fields(pair, p), rtol=1e-9, atol=1e-10)
        ctx = pair._base(p)[1]
        assert np.allclose(pair.fields_value(p.as_vector(), ctx), X, rtol=1e-9, atol=1e-10)
        assert np.allclose(pair.fields_batch(p.as_vector()[None], ctx)[0], X, atol=1e-10)


@pytest.mark.parametrize("surface", [Plane(), Sphere(0.7), Ellipsoid(1.0, 0.8, 0.6),
                                     Cylinder(0.5), Box(1.0, 0.5, 0.25), torus()],
                         ids=repr)
def test_plain_geometry_and_batched_forms_are_the_surface_geometry(surface):
    """The float path (closed forms or the general formulas on floats) and the
    batched closed forms agree with Surface.geometry and the per-point loop."""
    for chart in surface.charts[:2]:
        lo, hi = np.maximum(chart.lower, -0.8), np.minimum(chart.upper, 0.8)
        U = rng.uniform(lo, hi, (6, 2))
        for u in U:
            g, ref = plain_geometry(surface, chart, u), surface.geometry(u, chart.name)
            for a, b in ((g.frame, ref.frame), (g.M, ref.M), (g.K, ref.K), (g.T, ref.T)):
                assert np.allclose(a, b, rtol=1e-12, atol=1e-12)
        F = forms_batch_closed(surface, chart, U)
        if isinstance(surface, ParametricSurface):
            assert F is None
            continue
        G = forms_batch(surface, chart, U)
        for a, b in zip(F, G, strict=True):
            assert a.shape == b.shape and np.allclose(a, b, rtol=1e-12, atol=1e-12)


def test_eq_4_22_ball_on_plane_and_the_R_psi_of_eq_4_19():
    """Ex. 4.4's eq. 4.22, and the correction of eq. 4.19: without R_psi in its
    middle block, u2_dot would not depend on psi."""
    pair = RollingPair(Sphere(1.0), Plane())
    for _ in range(5):
        u, v, a, b, psi = rng.uniform(-1.2, 1.2, 5)
        X = pair.vector_fields([u, v, a, b, psi])
        c, s = math.cos(psi), math.sin(psi)
        assert np.allclose(X[:, 0], [0, 1 / math.cos(u), -s, -c, -math.tan(u)], atol=1e-12)
        assert np.allclose(X[:, 1], [-1, 0, -c, s, 0], atol=1e-12)
        # eq. 4.19 as printed (M2^-1 instead of M2^-1 R_psi) gives u2_dot = [0, 1] / [-1, 0]
        assert not np.allclose(X[2:4, 0], [0.0, 1.0])


# ---------------------------------------------------------------------------
# Lie brackets
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["ball-ball", "ellipsoid-plane", "torus-ball", "ball-cylinder"])
def test_brackets_match_finite_differences_of_an_independent_implementation(name):
    s1, s2, charts = PAIRS[name]
    pair = RollingPair(s1, s2)
    p = random_p(charts, 0.6)

    def field(i):
        return lambda x: montana_fields(pair, ContactCoordinates.from_vector(x, *charts))[:, i]

    X1, X2 = field(0), field(1)

    def X3(x):
        return fd_bracket(X1, X2, x, 1e-4)

    x = p.as_vector()
    B = pair.brackets(p, [(1, 2), (1, (1, 2)), (2, (1, 2))])
    assert np.allclose(B[:, 0], fd_bracket(X1, X2, x), rtol=1e-7, atol=1e-8)
    assert np.allclose(B[:, 1], fd_bracket(X1, X3, x, 1e-3), rtol=1e-4, atol=1e-5)
    assert np.allclose(B[:, 2], fd_bracket(X2, X3, x, 1e-3), rtol=1e-4, atol=1e-5)
    assert np.allclose(pair.lie_bracket(1, 2, p), B[:, 0], atol=1e-15)
    # antisymmetry and the Jacobi identity hold to rounding (exact derivatives)
    assert np.allclose(pair.lie_bracket(2, 1, p), -B[:, 0], atol=1e-13)
    J = (pair.lie_bracket(1, (2, (1, 2)), p) + pair.lie_bracket(2, ((1, 2), 1), p)
         + pair.lie_bracket((1, 2), (1, 2), p))
    assert np.abs(J).max() < 1e-11


def test_hall_basis_dimensions():
    # dimensions of the free Lie algebra on 2 generators, by length: 2, 1, 2, 3, 6, 9
    lengths = [len(hall_basis(2, d)) for d in range(1, 7)]
    assert lengths == [2, 3, 5, 8, 14, 23]
    assert hall_basis(2, 3) == [1, 2, (1, 2), (1, (1, 2)), ((1, 2), 2)]


def test_example_4_4_brackets_and_determinant_corrected():
    """Ex. 4.4 (unit ball on the plane).  Corrected: X3_2 = +sec u1 tan u1 (printed
    with a minus), X3_4 = -cos(psi) tan u1 (printed -cos(u1) tan u1), X5_2 =
    -(1 + sin^2 u1) sec^3 u1 (printed +), and det(X1..X5) = sec u1 (printed
    'identically 1'); still nonzero on the chart: rank 5 everywhere."""
    pair = RollingPair(Sphere(1.0), Plane())
    for _ in range(6):
        u, v, a, b, psi = rng.uniform(-1.3, 1.3, 5)
        p = [u, v, a, b, psi]
        B = pair.brackets(p, [1, 2, (1, 2), (1, (1, 2)), (2, (1, 2))])
        c, s, sec, t = math.cos(psi), math.sin(psi), 1 / math.cos(u), math.tan(u)
        assert np.allclose(B[:, 2], [0, sec * t, -s * t, -c * t, -sec**2], atol=1e-11)
        assert np.allclose(B[:, 3], [0, 0, -c, s, 0], atol=1e-11)
        X5 = [0, -(1 + math.sin(u) ** 2) * sec**3, 2 * s * sec**2, 2 * c * sec**2, 2 * sec**2 * t]
        assert np.allclose(B[:, 4], X5, rtol=1e-11, atol=1e-11)
        assert np.linalg.det(B) == pytest.approx(sec, rel=1e-11)
        assert pair.accessibility_rank(p) == 5
    # the second coordinate system (chart f_hat) is nonsingular too
    q = ContactCoordinates([0.3, -0.4], [0.1, 0.2], 0.5, "f_hat", "f")
    A = pair.accessibility(q)
    assert A.rank == 5 and abs(np.linalg.det(A.matrix)) > 0.5


def test_example_4_5_determinant_as_printed_and_brackets_corrected():
    """Ex. 4.5 (unit ball on a ball of radius rho): the printed determinant
    -(beta-1)^2 beta^2 (2 beta-1)^3 / (cos u1 cos u2) is exact (with X5 = [X2, X3]);
    the printed bracket entries X3_2..X3_5, X4_4 and X5_5 are not (corrected
    forms below)."""
    for rho in (0.5, 2.0, 3.0):
        pair = RollingPair(Sphere(1.0), Sphere(rho))
        be = 1.0 / (1.0 + rho)
        for _ in range(3):
            u1, v1, u2, v2, psi = rng.uniform(-1.2, 1.2, 5)
            p = [u1, v1, u2, v2, psi]
            B = pair.brackets(p, [1, 2, (1, 2), (1, (1, 2)), (2, (1, 2))])
            det = -(be - 1) ** 2 * be**2 * (2 * be - 1) ** 3 / (math.cos(u1) * math.cos(u2))
            assert np.linalg.det(B) == pytest.approx(det, rel=1e-9)
            c, s = math.cos(psi), math.sin(psi)
            c1, s1, c2, s2 = math.cos(u1), math.sin(u1), math.cos(u2), math.sin(u2)
            t1, t2 = s1 / c1, s2 / c2
            X3 = [0, (1 - be) ** 2 * t1 / c1, -be * (1 - be) * s * t1,
                  -be * (1 - be) * c * t1 / c2,
                  -(-be * (1 - be) * c * c1 * s1 * s2 + ((1 - be) ** 2 - be**2 * c1**2) * c2)
                  / (c1**2 * c2)]
            X4 = [0, 0, be * (2 * be - 1) * c, -be * (2 * be - 1) * s / c2,
                  be * (2 * be - 1) * s * t2]
            alpha = (be**2 * (1 - be) * c1**2 - 2 * (1 - be) ** 3) * s1 * c2
            X55 = ((be**3 * c * c1**3 - 2 * be * (1 - be) ** 2 * c * c1) * s2 - alpha) / (
                c1**3 * c2)
            assert np.allclose(B[:, 2], X3, rtol=1e-10, atol=1e-12)
            assert np.allclose(B[:, 3], X4, rtol=1e-10, atol=1e-12)
            assert B[4, 4] == pytest.approx(X55, rel=1e-10, abs=1e-12)
            # X5's first four entries are printed correctly
            X5 = [0, (1 - be) ** 3 * (c1**2 - 2) / c1**3,
                  -(be**3 * s * c1**2 - 2 * be * (1 - be) ** 2 * s) / c1**2,
                  -(be**3 * c * c1**2 - 2 * be * (1 - be) ** 2 * c) / (c1**2 * c2)]
            assert np.allclose(B[:4, 4], X5, rtol=1e-10, atol=1e-12)
            assert pair.accessibility_rank(p) == 5


@pytest.mark.parametrize("depth", [2, 3, 4, 5, 6])
def test_equal_balls_have_rank_two_at_every_depth(depth):
    """Ex. 4.5 at rho = 1: the reachable set has dimension 2, however deep the brackets."""
    pair = RollingPair(Sphere(1.0), Sphere(1.0))
    for _ in range(3):
        p = rng.uniform(-1.0, 1.0, 5)
        A = pair.accessibility(p, depth=depth)
        assert A.rank == 2, A.singular_values
        assert A.singular_values[2:].max(initial=0.0) < 1e-12
    # ... and full rank as soon as the radii differ
    assert RollingPair(Sphere(1.0), Sphere(1.05)).accessibility(p, depth=depth).rank == min(
        5, {2: 3, 3: 5}.get(depth, 5))


def test_example_4_6_disk_on_plane():
    disk = RollingDisk()
    for _ in range(5):
        p = rng.uniform(-2, 2, 4)
        psi = p[3]
        B = disk.brackets(p, [1, 2, (1, 2), (2, (1, 2)), (1, (1, 2))])
        assert np.allclose(B[:, 0], [-1, -math.cos(psi), math.sin(psi), 0])
        assert np.allclose(B[:, 1], [0, 0, 0, 1])
        assert np.allclose(B[:, 2], [0, -math.sin(psi), -math.cos(psi), 0])  # "wriggling"
        assert np.allclose(B[:, 3], [0, -math.cos(psi), math.sin(psi), 0])  # "sliding"
        assert np.allclose(B[:, 4], 0.0)  # [X1, X3] = 0
        assert disk.accessibility_rank(p) == 4


def test_vector_field_system_from_user_functions():
    car = VectorFieldSystem(lambda p: [[np.cos(p[2]), 0.0], [np.sin(p[2]), 0.0], [0.0, 1.0]], 3)
    assert car.inputs == 2
    assert np.allclose(car.lie_bracket(1, 2, [0, 0, 0.5]), [math.sin(0.5), -math.cos(0.5), 0])
    assert car.accessibility_rank([0.3, 0.1, 0.2], depth=2) == 3
    flat = VectorFieldSystem(lambda p: [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]], 3)
    A = flat.accessibility([0, 0, 0], depth=4)
    assert A.rank == 2 and not A.full


# ---------------------------------------------------------------------------
# Path lifting and holonomy (Prop. 4.3, Cor. 4.1, Prop. 4.4)
# ---------------------------------------------------------------------------


def _pose_along(pair, tr):
    """Integrate obj1's pose in obj2's frame from the lifted rolling velocities."""
    from scipy.integrate import solve_ivp

    from gforce.contact import body_twist_from_contact

    def w_at(t):
        i = min(np.searchsorted(tr.t, t), tr.t.size - 1)
        return i

    # rolling velocity from eq. 4.23 at the samples; interpolate the lifted state
    from scipy.interpolate import CubicSpline

    S = CubicSpline(tr.t, tr.p, axis=0)

    def rhs(t, y):
        x = S(t)
        c = ContactCoordinates.from_vector(x, *tr.charts[0])
        X = pair.vector_fields(c)
        w = np.linalg.lstsq(X, S(t, 1), rcond=None)[0]
        g = y.reshape(4, 4)
        V = body_twist_from_contact(pair.surface1, c, [0, 0, 0, w[0], w[1], 0])
        return (g @ lie.twist_hat(V)).ravel()

    g0 = pair.contact_pose(tr.configuration(0))
    sol = solve_ivp(rhs, (tr.t[0], tr.t[-1]), g0.ravel(), rtol=1e-10, atol=1e-12,
                    t_eval=tr.t)
    return [sol.y[:, i].reshape(4, 4) for i in range(tr.t.size)]


@pytest.mark.parametrize("on", [1, 2])
def test_lifted_paths_keep_the_bodies_in_contact(on):
    """Prop. 4.3 / Cor. 4.1: the contact points computed from both bodies' poses coincide."""
    pair = RollingPair(Ellipsoid(1.0, 0.8, 0.6), Sphere(2.0))
    p0 = ContactCoordinates([0.2, 0.1], [0.3, -0.2], 0.4)
    centre = (p0.u_f if on == 1 else p0.u_o) - np.array([0.25, 0.0])
    tr = lift_curve(pair, circle_loop(centre, 0.25), p0, (0.0, 2.0), on=on, n_out=41)
    assert np.allclose(tr.p[:, 0:2] if on == 1 else tr.p[:, 2:4],
                       [circle_loop(centre, 0.25)(t)[0] for t in tr.t])
    for i, g in enumerate(_pose_along(pair, tr)):
        cp = contact_points(pair.surface1, pair.surface2, tr.configuration(i), g)
        assert cp.gap < 1e-6 and cp.normal_error < 1e-6
        assert abs(cp.psi - tr.p[i, 4] + 2 * math.pi * round((tr.p[i, 4] - cp.psi) / 6.283185307)) \
            < 1e-6


@pytest.mark.parametrize("surface,centre,radius", [
    (Sphere(1.0), [0.4, 0.2], 0.5),
    (Sphere(0.5), [-0.3, 1.0], 0.8),
    (Ellipsoid(1.0, 0.7, 0.4), [0.2, -0.3], 0.6),
])
def test_holonomy_is_the_enclosed_curvature(surface, centre, radius):
    """Prop. 4.4 (obj2 flat): -delta psi = iint_R k dA modulo 2 pi, R to the left of the loop."""
    pair = RollingPair(surface, Plane())
    c = np.array(centre)
    p0 = ContactCoordinates(c + [radius, 0.0], [0.0, 0.0], 0.3)
    k = curvature_integral(surface, c, lambda th: radius + 0 * th)
    for clockwise, sign in ((False, 1.0), (True, -1.0)):
        tr = lift_curve(pair, circle_loop(c, radius, clockwise=clockwise), p0,
                        (0.0, 2 * math.pi))
        dpsi = tr.p[-1, 4] - tr.p[0, 4]
        diff = np.remainder(-dpsi - sign * k + math.pi, 2 * math.pi) - math.pi
        assert abs(diff) < 1e-8
        assert abs(k) > 0.1  # a loop with real curvature inside


def test_thesis_latitude_loop_does_not_close_on_the_plane():
    """Step 3' of Algorithm 4.3: the latitude loop changes psi by -2 pi sin u1 (as
    printed) but its plane image is an open arc of a circle, so the thesis' Step 3
    does not return u2 to u2^f (docs/thesis-errata.md)."""
    pair = RollingPair(Sphere(1.0), Plane())
    u0, v0, T = 0.5, -math.pi + 0.01, 2 * math.pi - 0.02  # (chart f ends at v = +-pi)
    p0 = ContactCoordinates([u0, v0], [0.0, 0.0], 0.2)

    def lat(t):
        return np.array([u0, v0 + t]), np.array([0.0, 1.0])

    tr = lift_curve(pair, lat, p0, (0.0, T))
    assert tr.p[-1, 4] - tr.p[0, 4] == pytest.approx(-math.sin(u0) * T, abs=1e-9)
    gap = np.linalg.norm(tr.p[-1, 2:4] - tr.p[0, 2:4])
    radius = math.cos(u0) / math.sin(u0)  # the plane circle: radius cot u1
    assert gap == pytest.approx(2 * radius * abs(math.sin(0.5 * math.sin(u0) * T)), rel=1e-8)
    assert gap > 0.5


def test_holonomy_is_the_enclosed_curvature_only_modulo_2_pi_round_a_chart_pole():
    """Prop. 4.4 holds exactly for a loop that bounds its region inside one chart, and
    only modulo 2 pi otherwise: the latitude circle u1 = u0 rolled eastwards (the north
    cap A = 2 pi (1 - sin u0) on its left) gives -delta psi = A in chart f_hat (the north
    pole is an interior point there) but -delta psi = A - 2 pi in chart f, whose frames
    turn once round the pole -- the -2 pi sin u0 of Step 3' (docs/thesis-errata.md)."""
    pair = RollingPair(Sphere(1.0), Plane())
    u0 = 0.5
    c0, s0 = math.cos(u0), math.sin(u0)
    area = 2 * math.pi * (1 - s0)  # k = 1

    def east_hat(t):  # (c0 cos t, c0 sin t, s0) in f_hat = (-cos u cos v, sin u, cos u sin v)
        u, v = math.asin(c0 * math.sin(t)), math.atan2(s0, -c0 * math.cos(t))
        du = c0 * math.cos(t) / math.sqrt(1 - (c0 * math.sin(t)) ** 2)
        dv = -s0 * c0 * math.sin(t) / ((c0 * math.cos(t)) ** 2 + s0**2)
        return np.array([u, v]), np.array([du, dv])

    p_hat = ContactCoordinates(east_hat(0.0)[0], [0.0, 0.0], 0.2, "f_hat", "f")
    tr = lift_curve(pair, east_hat, p_hat, (0.0, 2 * math.pi))
    assert np.allclose(tr.p[-1, :2], tr.p[0, :2], atol=1e-12)  # closed on the sphere
    assert -(tr.p[-1, 4] - tr.p[0, 4]) == pytest.approx(area, rel=1e-9)

    # the same motion in chart f = (cos u cos v, -cos u sin v, sin u): eastwards is v
    # decreasing; the chart ends at v = -pi, so the last eps of the loop is added at the
    # constant rate psi_dot = sin u0 of the latitude loop (Step 3')
    eps, v0 = 0.02, math.pi - 0.01

    def east(t):
        return np.array([u0, v0 - t]), np.array([0.0, -1.0])

    tr = lift_curve(pair, east, ContactCoordinates([u0, v0], [0.0, 0.0], 0.2),
                    (0.0, 2 * math.pi - eps))
    dpsi = tr.p[-1, 4] - tr.p[0, 4] + s0 * eps
    assert dpsi == pytest.approx(2 * math.pi * s0, rel=1e-9)
    assert -dpsi == pytest.approx(area - 2 * math.pi, rel=1e-9)  # equal only modulo 2 pi


# ---------------------------------------------------------------------------
# Chart switching and integration
# ---------------------------------------------------------------------------


def test_integrate_switches_charts_and_agrees_with_contact_equations():
    pair = RollingPair(Sphere(1.0), Plane())
    p0 = ContactCoordinates([1.2, 0.0], [0.0, 0.0], 0.0)
    omega = np.array([0.0, 1.0, 0.0])  # body-frame: rolls the contact over the pole of chart f
    tr = pair.integrate(p0, lambda t: omega, (0.0, 1.5), body=True)
    assert tr.switches and tr.charts[-1][0] == "f_hat"
    # the same motion in poses: the ball turns at constant body rate omega
    g0 = pair.contact_pose(p0)
    g1 = g0.copy()
    g1[:3, :3] = g0[:3, :3] @ lie.exp_so3(omega * 1.5)
    cp = contact_points(pair.surface1, pair.surface2, tr.final, pair.contact_pose(tr.final))
    assert cp.gap < 1e-12
    assert np.allclose(pair.contact_pose(tr.final)[:3, :3], g1[:3, :3], atol=1e-8)
    # rolling without slipping: the centre moved by r * (omega_world x e_z)... i.e. the
    # contact point on the plane is where the rotated ball touches
    q = g1[:3, :3] @ pair.surface1.point(tr.final.u_f, tr.final.chart_f)
    assert abs(q[2] + 1.0) < 1e-8


# ---------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------


def test_bad_input_raises_gforce_errors():
    pair = RollingPair(Sphere(1.0), Plane())
    with pytest.raises(SurfaceError) as e:
        pair.vector_fields([2.0, 0.0, 0.0, 0.0, 0.0])  # latitude beyond pi/2: off chart f
    assert e.value.argument == "p" and e.value.index == 0
    with pytest.raises(SurfaceError) as e:
        pair.vector_fields(ContactCoordinates([0.1, 0.2], [0, 0], 0.0, "nope", None))
    assert e.value.argument == "chart1"
    with pytest.raises(ShapeError):
        pair.vector_fields([0.0, 0.0, 0.0])
    with pytest.raises(NonFiniteError):
        pair.accessibility([0.0, np.nan, 0.0, 0.0, 0.0])
    with pytest.raises(GValidationError) as e:
        pair.lie_bracket(3, 1, [0.0] * 5)
    assert e.value.argument == "X"
    with pytest.raises(GValidationError):
        pair.lie_bracket((1, 2, 3), 1, [0.0] * 5)
    with pytest.raises(GValidationError):
        pair.accessibility([0.0] * 5, depth=0)
    with pytest.raises(SurfaceError):
        RollingPair(Sphere(1.0), "plane")


def test_singular_relative_curvature():
    flat = RollingPair(Plane(), Plane())
    with pytest.raises(SingularContactGeometry):
        flat.vector_fields([0.0, 0.0, 1.0, 2.0, 0.3])
    ctx = (Plane().charts[0],) * 2
    for fast in (lambda: flat.fields_value(np.array([0.0, 0.0, 1.0, 2.0, 0.3]), ctx),
                 lambda: flat.fields_batch(np.zeros((3, 5)), ctx)):
        with pytest.raises(SingularContactGeometry):
            fast()
    # a cylinder on a plane, aligned: K1 + K~2 = diag(1/r, 0) is singular too
    cyl = RollingPair(Cylinder(1.0), Plane())
    with pytest.raises(SingularContactGeometry):
        cyl.accessibility([0.1, 0.2, 0.0, 0.0, 0.0])


def test_surface_without_jet_derivatives():
    """A chart written with math (not NumPy) has no Taylor jets: values work,
    brackets raise MissingDerivatives naming the order needed."""
    def f(u):
        return np.array([math.cos(u[0]) * math.cos(u[1]), -math.cos(u[0]) * math.sin(u[1]),
                         math.sin(u[0])])

    ball = ParametricSurface(f, domain=((-1.5, 1.5), (-3.0, 3.0)))
    pair = RollingPair(ball, Plane())
    p = [0.2, 0.1, 0.0, 0.0, 0.3]
    assert np.allclose(pair.vector_fields(p), RollingPair(Sphere(1.0), Plane()).vector_fields(p),
                       atol=1e-7)
    with pytest.raises(MissingDerivatives) as e:
        pair.accessibility(p)
    assert e.value.order == 4
