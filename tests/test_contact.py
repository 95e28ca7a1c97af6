"""Tests of gforce.contact: Montana's contact equations (thesis §3.3, Theorem 3.1).

finger = the thesis' obj1, object = obj2.  The relative twist
(v_x, v_y, v_z, w_x, w_y, w_z) is the finger's contact frame relative to the
object's, in the finger's contact frame.  Both contact frames are Gauss frames
with z = outward normal; psi is defined by R_c1,c2 = [[R_psi, 0], [0, -1]].
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gforce import lie
from gforce.contact import (
    ContactCoordinates,
    R_psi,
    angle_of_contact,
    body_twist_from_contact,
    contact_coordinates_from_poses,
    contact_equations,
    contact_frame_rotation,
    contact_points,
    contact_pose,
    contact_rates,
    contact_twist_from_body,
    rechart,
    relative_body_twist,
    relative_curvature,
    rolling_rates,
    sliding_rates,
    spinning_rates,
)
from gforce.errors import (
    ContactError,
    NonFiniteError,
    NotARigidTransform,
    ShapeError,
    SingularContactGeometry,
    SurfaceError,
)
from gforce.surfaces import Cylinder, Ellipsoid, ParametricSurface, Plane, Sphere


def torus(R0, r, numeric=False):
    """Torus about the body z axis; chart (theta, phi); outer equator phi = 0."""

    def f(u):
        return np.array(
            [
                (R0 + r * np.cos(u[1])) * np.cos(u[0]),
                (R0 + r * np.cos(u[1])) * np.sin(u[0]),
                r * np.sin(u[1]),
            ]
        )

    return ParametricSurface(
        f, domain=((-math.pi, math.pi), (-math.pi, math.pi)), complex_step=not numeric
    )


def disk(r=0.2):
    """Ex. 3.7's unit disk as a thin wheel: a torus whose outer equator is the
    unit circle f(u1) = (cos u1, sin u1, 0); independent of the tube radius r."""
    return torus(1.0 - r, r)


# ---------------------------------------------------------------------------
# Small pieces
# ---------------------------------------------------------------------------


def test_R_psi_and_frame_rotation():
    for psi in (0.0, 0.4, -2.0, math.pi):
        R = R_psi(psi)
        assert np.allclose(R, R.T) and np.allclose(R @ R, np.eye(2))
        assert np.linalg.det(R) == pytest.approx(-1.0)
        Rc = contact_frame_rotation(psi)
        assert lie.is_rotation(Rc)
        assert np.allclose(Rc[:, 2], [0, 0, -1])  # opposite normals
        # a rotation of C_l1 by -psi about its own z axis aligns the x axes (§3.3)
        assert np.allclose((Rc @ lie.rot_z(-psi))[:, 0], [1.0, 0.0, 0.0])
        assert angle_of_contact(Rc, np.eye(3)) == pytest.approx(
            math.atan2(math.sin(psi), math.cos(psi))
        )


def test_contact_equations_satisfy_the_unrearranged_proof_equations():
    """Eqs. 3.24-3.27 (with 3.24 read M_f du_f + v = R_psi M_o du_o; the thesis
    prints M_1 du_2 on the right, a slip)."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        Mf = np.triu(rng.normal(size=(2, 2))) + 2 * np.eye(2)
        Mo = np.triu(rng.normal(size=(2, 2))) + 2 * np.eye(2)
        A, B = rng.normal(size=(2, 2)), rng.normal(size=(2, 2))
        Kf, Ko = A + A.T, B + B.T
        Tf, To = rng.normal(size=(1, 2)), rng.normal(size=(1, 2))
        psi = rng.uniform(-3, 3)
        xi = rng.normal(size=6)
        r = contact_equations(Mf, Kf, Tf, Mo, Ko, To, psi, xi)
        Rp = R_psi(psi)
        vx, vy, vz, wx, wy, wz = xi
        assert np.allclose(Mf @ r.du_f + [vx, vy], Rp @ Mo @ r.du_o)  # 3.24
        assert r.v_z == vz  # 3.25 / 3.11: the residual handed back
        assert np.allclose(Kf @ Mf @ r.du_f + [wy, -wx], -Rp @ Ko @ Mo @ r.du_o)  # 3.26
        assert (Tf @ Mf @ r.du_f)[0] + wz == pytest.approx(r.dpsi - (To @ Mo @ r.du_o)[0])
        assert np.allclose(relative_curvature(Kf, Ko, psi), Kf + Rp @ Ko @ Rp)


def test_contact_pose_makes_the_surfaces_touch():
    f, o = Sphere(0.3), Ellipsoid(1.0, 0.7, 0.5)
    c = ContactCoordinates([0.2, -1.0], [-0.4, 2.0], 1.1, "f_hat", "f")
    g_of = contact_pose(f, o, c)
    assert lie.is_transform(g_of)
    g_o = lie.exp_se3([0.1, 0.2, -0.3, 0.5, -0.2, 0.9])
    cp = contact_points(f, o, c, g_o @ g_of, g_o)
    assert cp.gap < 1e-14 and cp.normal_error < 1e-14
    assert cp.psi == pytest.approx(1.1)
    back = contact_coordinates_from_poses(f, o, cp.p_o, g_o @ g_of, g_o)
    # same physical contact; charts picked by locate, psi read off the frames
    assert np.allclose(f.point(back.u_f, back.chart_f), f.point(c.u_f, c.chart_f))
    assert np.allclose(contact_pose(f, o, back), g_of, atol=1e-9)


def test_relative_body_twist_against_finite_differences():
    rng = np.random.default_rng(1)
    xf, xo = rng.normal(size=6), rng.normal(size=6)
    gf0, go0 = lie.exp_se3(rng.normal(size=6)), lie.exp_se3(rng.normal(size=6))

    def g_of(t):  # body twists: g(t) = g0 exp(xi t)
        return lie.inverse(go0 @ lie.exp_se3(xo * t)) @ (gf0 @ lie.exp_se3(xf * t))

    h = 1e-6
    dg = (g_of(h) - g_of(-h)) / (2 * h)
    V = lie.twist_vee(lie.inverse(g_of(0.0)) @ dg)
    assert np.allclose(relative_body_twist(gf0, xf, go0, xo), V, atol=1e-8)


def test_twist_conversions_are_inverse():
    f = Ellipsoid(0.5, 0.3, 0.2)
    c = ContactCoordinates([0.3, 0.4], [0.0, 0.0], 0.0)
    xi = np.arange(1.0, 7.0)
    assert np.allclose(contact_twist_from_body(f, c, body_twist_from_contact(f, c, xi)), xi)


# ---------------------------------------------------------------------------
# Rolling (and sliding) simulations: contact equations vs. integrated poses
# ---------------------------------------------------------------------------


def simulate(finger, obj, c0, twist, t1=1.0, rates=None):
    """Integrate the contact coordinates and the finger pose g_of from the same
    relative twist; return final coordinates and pose."""
    g0 = contact_pose(finger, obj, c0)
    cf, co = c0.chart_f, c0.chart_o

    def rhs(t, y):
        c = ContactCoordinates.from_vector(y[:5], cf, co)
        xi = twist(t)
        deta = contact_rates(finger, obj, c, xi).as_vector() if rates is None else rates(c, xi)
        g = np.eye(4)
        g[:3, :3] = y[5:14].reshape(3, 3)
        g[:3, 3] = y[14:17]
        dg = g @ lie.twist_hat(body_twist_from_contact(finger, c, xi))
        return np.concatenate([deta, dg[:3, :3].ravel(), dg[:3, 3]])

    y0 = np.concatenate([c0.as_vector(), g0[:3, :3].ravel(), g0[:3, 3]])
    sol = solve_ivp(rhs, (0.0, t1), y0, method="DOP853", rtol=1e-11, atol=1e-12)
    assert sol.success
    y = sol.y[:, -1]
    g = np.eye(4)
    g[:3, :3] = y[5:14].reshape(3, 3)
    g[:3, 3] = y[14:17]
    return ContactCoordinates.from_vector(y[:5], cf, co), g


def roll(w):
    return lambda t: np.array([0.0, 0.0, 0.0, *w(t)])


CASES = {
    "sphere_on_sphere": (
        Sphere(0.3),
        Sphere(1.0),
        ContactCoordinates([0.2, 0.3], [0.1, -0.4], 0.3),
        roll(lambda t: (0.8 * math.cos(2 * t), 0.5 + 0.3 * math.sin(3 * t), 0.4)),
    ),
    "ellipsoid_on_plane": (
        Ellipsoid(0.5, 0.3, 0.2),
        Plane(),
        ContactCoordinates([-0.3, 0.5], [0.1, 0.2], -0.7),
        roll(lambda t: (0.6, -0.4 * math.cos(t), 0.0)),
    ),
    "sphere_on_ellipsoid": (
        Sphere(0.2),
        Ellipsoid(1.0, 0.7, 0.5),
        ContactCoordinates([0.0, 1.0], [0.3, 0.2], 2.0),
        roll(lambda t: (0.3 * math.sin(4 * t), 0.7, -0.2)),
    ),
    "ellipsoid_on_sphere_rolling_and_sliding": (
        Ellipsoid(0.4, 0.25, 0.3),
        Sphere(1.0),
        ContactCoordinates([0.3, -0.2], [-0.2, 0.6], 0.5, "f_hat", "f"),
        lambda t: np.array([0.2 * math.cos(t), -0.1, 0.0, 0.3, 0.5 * math.sin(2 * t), 0.6]),
    ),
    "disk_on_plane_ex_3_7": (
        disk(),
        Plane(),
        ContactCoordinates([0.4, 0.0], [0.1, 0.2], 0.3),
        lambda t: np.array([0.1, -0.2 * t, 0.0, 0.0, 0.9, 0.5 * math.cos(t)]),
    ),
    "numeric_torus_on_sphere": (
        torus(0.5, 0.2, numeric=True),
        Sphere(0.8),
        ContactCoordinates([0.5, 0.1], [0.2, 0.3], -1.0),
        roll(lambda t: (0.3, 0.6 * math.cos(t), 0.2)),
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_integrated_contact_coordinates_match_integrated_pose(name):
    finger, obj, c0, twist = CASES[name]
    c1, g1 = simulate(finger, obj, c0, twist)
    assert np.linalg.norm(c1.as_vector() - c0.as_vector()) > 0.2  # the contact really moved
    assert lie.is_transform(g1, tol=1e-8)
    cp = contact_points(finger, obj, c1, g1)  # object frame = common frame
    assert cp.gap <= 1e-6
    assert cp.normal_error <= 1e-6
    dpsi = math.remainder(cp.psi - c1.psi, 2 * math.pi)
    assert abs(dpsi) <= 1e-6


def test_sliding_only_leaves_no_rolling_trace():
    """Def. 3.7: with w = 0 the finger translates; its orientation is constant."""
    finger, obj = Sphere(0.3), Sphere(1.0)
    c0 = ContactCoordinates([0.2, 0.3], [0.1, -0.4], 0.3)
    c1, g1 = simulate(finger, obj, c0, lambda t: np.array([0.3, -0.2, 0.0, 0.0, 0.0, 0.0]))
    assert np.allclose(g1[:3, :3], contact_pose(finger, obj, c0)[:3, :3], atol=1e-9)
    cp = contact_points(finger, obj, c1, g1)
    assert cp.gap <= 1e-6 and cp.normal_error <= 1e-6


# ---------------------------------------------------------------------------
# Example 3.6: unit ball (object, chart f of Ex. 3.1) on the plane (finger)
# ---------------------------------------------------------------------------


def ex36_general_psi(u2, psi, v, w):
    """Theorem 3.1 worked by hand for Ex. 3.6 at any psi (K_1 = 0, M_1 = I, K_2 = I,
    M_2 = diag(1, cos u2), T_2 = [0, -tan u2])."""
    vx, vy = v
    wx, wy, wz = w
    c, s = math.cos(psi), math.sin(psi)
    du2 = -c * wy - s * wx
    dv2 = (s * wy - c * wx) / math.cos(u2)
    return np.array([-wy - vx, wx - vy, du2, dv2, wz - math.sin(u2) * dv2])


def test_example_3_6_closed_forms_follow_from_general_code():
    plane, ball = Plane(), Sphere(1.0)
    rng = np.random.default_rng(2)
    for _ in range(10):
        u1 = rng.uniform(-2, 2, size=2)
        u2 = np.array([rng.uniform(-1.2, 1.2), rng.uniform(-3, 3)])
        vx, vy, wx, wy, wz = rng.normal(size=5)
        sec, tan = 1 / math.cos(u2[0]), math.tan(u2[0])
        c0 = ContactCoordinates(u1, u2, 0.0)
        general = contact_rates(plane, ball, c0, [vx, vy, 0.0, wx, wy, wz]).as_vector()
        # eq. 3.28 as printed has the signs of the w_x terms in rows 4 and 5 slipped
        # (printed: w_x sec u2 and w_z - w_x tan u2); eq. 3.32, printed from it,
        # has them right.  The corrected 3.28:
        eq_3_28 = np.array([-wy - vx, wx - vy, -wy, -wx * sec, wz + wx * tan])
        assert np.allclose(general, eq_3_28)
        # eq. 3.30 (sliding, Def. 3.7), as printed
        sl = sliding_rates(plane, ball, c0, [vx, vy]).as_vector()
        assert np.allclose(sl, np.array([-1, 0, 0, 0, 0]) * vx + np.array([0, -1, 0, 0, 0]) * vy)
        # eq. 3.32 (rolling, Def. 3.8, no spin), as printed
        ro = rolling_rates(plane, ball, c0, [wx, wy]).as_vector()
        assert np.allclose(
            ro, np.array([0, 1, 0, -sec, tan]) * wx + np.array([-1, 0, -1, 0, 0]) * wy
        )
        # eq. 3.34 (Def. 3.9), as printed
        sp = spinning_rates(plane, ball, c0, wz)
        assert np.allclose(sp.du_f, 0) and np.allclose(sp.du_o, 0) and sp.dpsi == pytest.approx(wz)
        # and at any psi, the hand-worked Theorem 3.1
        psi = rng.uniform(-3, 3)
        c = ContactCoordinates(u1, u2, psi)
        got = contact_rates(plane, ball, c, [vx, vy, 0.0, wx, wy, wz]).as_vector()
        assert np.allclose(got, ex36_general_psi(u2[0], psi, (vx, vy), (wx, wy, wz)))


def test_example_3_6_printed_3_28_fails_to_keep_contact():
    """Integrating eq. 3.28 exactly as printed drifts off the true contact; the
    general code (and the corrected 3.28) keeps it: evidence for the slip."""
    plane, ball = Plane(), Sphere(1.0)
    c0 = ContactCoordinates([0.0, 0.0], [0.3, 0.2], 0.0)
    twist = roll(lambda t: (0.8, 0.3, 0.0))

    def printed(c, xi):
        wx, wy, wz = xi[3:]
        u2 = c.u_o[0]
        return np.array([-wy, wx, -wy, wx / math.cos(u2), wz - wx * math.tan(u2)])

    c1, g1 = simulate(plane, ball, c0, twist, rates=printed)
    assert contact_points(plane, ball, c1, g1).gap > 0.1
    c1, g1 = simulate(plane, ball, c0, twist)
    assert contact_points(plane, ball, c1, g1).gap < 1e-6


# ---------------------------------------------------------------------------
# Example 3.7: unit disk (finger) on the plane (object)
# ---------------------------------------------------------------------------


def test_example_3_7_disk_follows_from_general_code():
    """The disk is modelled as a thin wheel (torus, outer equator = unit circle);
    with w_x = 0 (the thesis' twist (0, w_y, w_z)) its tube radius drops out.

    Mapping to the printed eq. 3.35: the same (v_x, v_y, w_y, w_z) and psi, and the
    thesis' plane coordinate v_2 = -(gforce v_2): the thesis' disk frame has
    z = f'' pointing into the disk, the same side as the plane's normal, whereas
    gforce's contact frames have opposite normals, which turns the tangent map
    from a rotation into the reflection R_psi.  In the printed v_2 row the w_y
    coefficient sin(psi) is a slip for -sin(psi): as printed, rolling would move
    the contact point on the plane along (-cos psi, sin psi) while sliding along
    the disk's x axis moves it along (cos psi, sin psi); both must be the disk's
    heading.  With it corrected, (du_2, dv_2) = Rot(psi) (v_x - w_y, v_y).
    """
    plane = Plane()
    rng = np.random.default_rng(3)
    for r in (0.05, 0.2, 0.5):
        wheel = disk(r)
        for _ in range(5):
            u1 = rng.uniform(-3, 3)
            psi = rng.uniform(-3, 3)
            vx, vy, wy, wz = rng.normal(size=4)
            c = ContactCoordinates([u1, 0.0], rng.normal(size=2), psi)
            got = contact_rates(wheel, plane, c, [vx, vy, 0.0, 0.0, wy, wz])
            cs, sn = math.cos(psi), math.sin(psi)
            # eq. 3.35 with the v_2 row's w_y sign corrected
            du1 = -wy
            du2 = -cs * wy + cs * vx - sn * vy
            dv2 = -sn * wy + sn * vx + cs * vy
            dpsi = wz
            assert got.du_f[0] == pytest.approx(du1)
            assert got.du_f[1] == pytest.approx(0.0, abs=1e-12)  # stays on the rim
            assert got.du_o[0] == pytest.approx(du2)
            assert -got.du_o[1] == pytest.approx(dv2)
            assert got.dpsi == pytest.approx(dpsi)
            # the printed v_2 row is inconsistent with its own sliding part
            printed_dv2 = sn * wy + sn * vx + cs * vy
            if abs(sn * wy) > 1e-3:
                assert -got.du_o[1] != pytest.approx(printed_dv2)


# ---------------------------------------------------------------------------
# Charts
# ---------------------------------------------------------------------------


def test_rechart_keeps_the_physical_contact():
    finger, obj = Sphere(0.3), Plane()
    c = ContactCoordinates([1.5, 0.2], [0.0, 0.0], 0.4)  # near the pole of chart f
    c2 = rechart(finger, obj, c)
    assert c2.chart_f == "f_hat"
    assert np.allclose(contact_pose(finger, obj, c2), contact_pose(finger, obj, c), atol=1e-9)
    # the same body motion moves the contact point the same way in both charts
    xi = np.array([0.1, 0.2, 0.0, 0.3, -0.4, 0.5])  # v_z = 0: contact kept
    V = body_twist_from_contact(finger, c, xi)
    r1 = contact_rates(finger, obj, c, xi)
    r2 = contact_rates(finger, obj, c2, contact_twist_from_body(finger, c2, V))
    d1 = finger.derivatives(c.u_f, c.chart_f)[1] @ r1.du_f
    d2 = finger.derivatives(c2.u_f, c2.chart_f)[1] @ r2.du_f
    assert np.allclose(d1, d2) and np.linalg.norm(d1) > 0.01
    assert r2.v_z == pytest.approx(0.0, abs=1e-12)
    assert np.allclose(obj.derivatives(c.u_o)[1] @ r1.du_o, obj.derivatives(c2.u_o)[1] @ r2.du_o)


# ---------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------


def test_singular_relative_curvature():
    c = ContactCoordinates([0.1, 0.2], [0.3, 0.4], 0.5)
    with pytest.raises(SingularContactGeometry) as ei:
        contact_rates(Plane(), Plane(), c, np.ones(6))
    msg = str(ei.value)
    assert "relative curvature" in msg and "u_f = [0.1, 0.2]" in msg and "psi = 0.5" in msg
    assert isinstance(ei.value, ValueError)
    cyl = Cylinder(0.1)
    with pytest.raises(SingularContactGeometry):
        rolling_rates(cyl, Plane(), ContactCoordinates([0.0, 0.0], [0.0, 0.0], 1.0), [1.0, 0.0])
    # parallel cylinders are singular, crossed ones are not
    with pytest.raises(SingularContactGeometry):
        rolling_rates(cyl, Cylinder(0.2), ContactCoordinates([0.0, 0.0], [0.0, 0.0], 0.0), [1, 0])
    r = rolling_rates(
        cyl, Cylinder(0.2), ContactCoordinates([0.0, 0.0], [0.0, 0.0], math.pi / 2), [1.0, 0.5]
    )
    assert np.all(np.isfinite(r.as_vector()))


def test_bad_inputs_name_the_argument():
    ball, plane = Sphere(1.0), Plane()
    good = ContactCoordinates([0.1, 0.2], [0.3, 0.4], 0.5)
    with pytest.raises(SurfaceError) as ei:
        contact_rates(ball, plane, ContactCoordinates([2.0, 0.0], [0.0, 0.0], 0.0), np.zeros(6))
    assert ei.value.argument == "u_f" and "outside the domain" in str(ei.value)
    with pytest.raises(SurfaceError) as ei:
        contact_rates(plane, ball, ContactCoordinates([0.0, 0.0], [0.0, 4.0], 0.0), np.zeros(6))
    assert ei.value.argument == "u_o" and "[0.0, 4.0]" in str(ei.value)
    with pytest.raises(SurfaceError) as ei:
        contact_rates(plane, ball, ContactCoordinates([0, 0], [0, 0], 0.0, None, "x"), np.zeros(6))
    assert ei.value.argument == "chart_o"
    with pytest.raises(NonFiniteError) as ei:
        contact_rates(ball, plane, good, [0, 0, 0, np.nan, 0, 0])
    assert ei.value.argument == "twist" and ei.value.index == 3
    with pytest.raises(ShapeError) as ei:
        contact_rates(ball, plane, good, np.zeros(5))
    assert ei.value.argument == "twist" and "(6)" in str(ei.value)
    with pytest.raises(ShapeError) as ei:
        rolling_rates(ball, plane, good, np.zeros(4))
    assert ei.value.argument == "omega"
    with pytest.raises(NonFiniteError) as ei:
        ContactCoordinates([0.0, 0.0], [0.0, 0.0], float("inf"))
    assert ei.value.argument == "psi"
    with pytest.raises(ShapeError) as ei:
        ContactCoordinates([0.0, 0.0, 0.0], [0.0, 0.0], 0.0)
    assert ei.value.argument == "u_f"
    with pytest.raises(ContactError) as ei:
        contact_rates(ball, plane, (0.0, 0.0, 0.0), np.zeros(6))
    assert ei.value.argument == "coords"
    with pytest.raises(ContactError) as ei:
        contact_rates("ball", plane, good, np.zeros(6))
    assert ei.value.argument == "finger"
    with pytest.raises(NotARigidTransform) as ei:
        contact_points(ball, plane, good, 2 * np.eye(4))
    assert ei.value.argument == "g_f"
    # a point where the surfaces are not tangent
    with pytest.raises(ContactError) as ei:
        contact_coordinates_from_poses(
            ball, plane, [1.0, 0.0, 0.0], np.eye(4), lie.transform(lie.rot_y(0.3), [1.0, 0.0, 0.0])
        )
    assert ei.value.argument == "p" and "not opposite" in str(ei.value)
    # a point off one of the surfaces: the error names p, the body and the distance
    with pytest.raises(SurfaceError) as ei:
        contact_coordinates_from_poses(ball, plane, [1.0, 0.0, 0.0], np.eye(4),
                                       lie.transform(p=[0.0, 0.0, 0.25]))
    assert ei.value.argument == "p" and ei.value.value == pytest.approx(0.25)
    assert "(object)" in str(ei.value) and "0.25 m from the surface of Plane" in str(ei.value)
    with pytest.raises(SurfaceError, match=r"\(finger\).*0.1 m from the surface of Sphere"):
        contact_coordinates_from_poses(ball, plane, [1.1, 0.0, 0.0], np.eye(4),
                                       lie.transform(p=[0.0, 0.0, 0.0]))
    # zero twist is valid: no motion
    r = contact_rates(ball, plane, good, np.zeros(6))
    assert np.allclose(r.as_vector(), 0.0) and r.v_z == 0.0
