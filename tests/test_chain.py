"""Tests of gforce.chain: PoE kinematics, Jacobians and dynamics of serial chains.

Cross-checks: finite differences, the thesis' closed forms (§2.4.3 3R example,
§5.3.3 two-link finger), modern_robotics and Pinocchio on random chains.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gforce import lie
from gforce.chain import Chain, joint_type, prismatic_twist, revolute_twist, spatial_inertia
from gforce.errors import (
    InvalidTwist,
    NonFiniteError,
    NotARigidTransform,
    ShapeError,
    ValidationError,
)
from gforce.interop import SWAP, to_modern_robotics, to_pinocchio

# --------------------------------------------------------------------------- #
# Fixtures and helpers                                                         #
# --------------------------------------------------------------------------- #


def random_inertia(rng):
    """A rigid-body spatial inertia with its CoM off the link frame's origin."""
    A = rng.normal(size=(3, 3))
    Ic = A @ A.T + 0.1 * np.eye(3)
    return spatial_inertia(rng.uniform(0.5, 2.0), Ic, 0.3 * rng.normal(size=3))


def random_chain(rng, n=None, types=None, inertias=True):
    n = int(rng.integers(1, 8)) if n is None else n
    types = "".join(rng.choice(["R", "P"], n)) if types is None else types
    home = lie.exp_se3(rng.normal(size=6))
    L = np.array([lie.exp_se3(rng.normal(size=6)) for _ in range(n)])
    G = np.array([random_inertia(rng) for _ in range(n)]) if inertias else None
    return Chain.from_joints(
        types, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), home,
        link_frames=L if inertias else None, link_inertias=G,
    )


@pytest.fixture
def arm3():
    """A spatial 3-joint arm (RRP) with off-CoM link frames."""
    return random_chain(np.random.default_rng(7), 3, "RRP")


def fd(f, x, h=1e-6):
    """Central differences of f (array-valued) at x along each coordinate."""
    cols = []
    for i in range(len(x)):
        e = np.zeros(len(x))
        e[i] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.stack(cols, axis=-1)


# --------------------------------------------------------------------------- #
# Twists and constructors                                                      #
# --------------------------------------------------------------------------- #


def test_joint_twists_and_types():
    xi = revolute_twist([0, 0, 2.0], [1.0, 2.0, 0.0])
    assert np.allclose(xi, [2.0, -1.0, 0, 0, 0, 1.0])
    assert joint_type(xi) == "R"
    assert joint_type(prismatic_twist([0, 0, -3.0])) == "P"
    c = Chain.from_joints("RP", [[0, 0, 1], [1, 1, 0]], [[1, 0, 0], [9, 9, 9]])
    assert c.joint_types == ("R", "P")
    assert np.allclose(c.twists[1], [1 / math.sqrt(2), 1 / math.sqrt(2), 0, 0, 0, 0])
    assert c.n == 2
    with pytest.raises(ValueError):
        c.twists[0, 0] = 1.0  # read-only


def test_body_frame_constructor_matches_space_frame():
    rng = np.random.default_rng(1)
    for _ in range(10):
        c = random_chain(rng)
        b = Chain(c.body_twists, c.home, frame="body",
                  link_frames=c.link_frames, link_inertias=c.link_inertias)
        assert np.allclose(b.twists, c.twists, atol=1e-12)
        q, dq, ddq = rng.normal(size=(3, c.n))
        assert np.allclose(b.fk(q), c.fk(q), atol=1e-12)
        for frame in ("body", "space"):
            assert np.allclose(b.jacobian(q, frame), c.jacobian(q, frame), atol=1e-12)
        assert np.allclose(b.inverse_dynamics(q, dq, ddq), c.inverse_dynamics(q, dq, ddq))


def test_thesis_example_2_7_planar_3r_jacobian():
    """Example 2.7 with the printed twists ``xi_k = (-e_z x k e_x, e_z)`` (tool frame at
    the origin, joint k at ``(4 - k) e_x``: the arm points along -x).  The Jacobian is
    checked against Algorithm 2.1's ``xi_bar_3 = xi_3`` and finite differences (the
    test above), not against Example 2.8's printed numbers (slip, docs/thesis-errata.md; its
    ``F_i`` are also printed in the passive convention)."""
    S = np.array([[0, -k, 0, 0, 0, 1.0] for k in (3, 2, 1)])
    c = Chain(S, np.eye(4))
    assert c.is_planar
    q = np.radians([0.0, 15.0, 15.0])
    g = c.fk(q)
    # Joint 1 at 3 e_x fixed, links of unit length ending at the tool.
    a2, a3 = math.pi + q[1], math.pi + q[1] + q[2]
    assert np.allclose(g[:2, 3], [2 + math.cos(a2) + math.cos(a3), math.sin(a2) + math.sin(a3)])
    J = c.jacobian(q)
    assert np.allclose(J[:, 2], S[2])  # xi_bar_3 = xi_3 (Step 3, printed)
    assert np.allclose(J[5], 1.0)
    assert np.allclose(J[[2, 3, 4]], 0.0)
    # Column 2: joint 2 sits 1 + cos(15 deg) behind the tool along its x axis.
    assert np.allclose(J[:2, 1], [-math.sin(q[2]), -1.0 - math.cos(q[2])])


# --------------------------------------------------------------------------- #
# Kinematics                                                                   #
# --------------------------------------------------------------------------- #


def test_jacobians_match_fk_finite_differences():
    rng = np.random.default_rng(2)
    for _ in range(20):
        c = random_chain(rng, inertias=False)
        q = rng.normal(size=c.n)
        g = c.fk(q)
        dg = fd(c.fk, q, 1e-6)  # (4, 4, n)
        gi = lie.inverse(g)
        Jb = np.stack([lie.twist_vee(gi @ dg[:, :, i]) for i in range(c.n)], axis=1)
        Js = np.stack([lie.twist_vee(dg[:, :, i] @ gi) for i in range(c.n)], axis=1)
        assert np.max(np.abs(Jb - c.jacobian(q, "body"))) <= 1e-7
        assert np.max(np.abs(Js - c.jacobian(q, "space"))) <= 1e-7
        # Body and space Jacobians are related by Ad_g.
        assert np.allclose(lie.adjoint(g) @ c.jacobian(q, "body"), c.jacobian(q, "space"),
                           atol=1e-12)


def test_jacobian_dot_matches_finite_differences():
    rng = np.random.default_rng(3)
    for _ in range(20):
        c = random_chain(rng, inertias=False)
        q, dq = rng.normal(size=(2, c.n))
        h = 1e-6
        for frame in ("body", "space"):
            num = (c.jacobian(q + h * dq, frame) - c.jacobian(q - h * dq, frame)) / (2 * h)
            assert np.max(np.abs(num - c.jacobian_dot(q, dq, frame))) <= 1e-7


def test_link_poses_are_subchain_fk():
    rng = np.random.default_rng(4)
    c = random_chain(rng, 5)
    q = rng.normal(size=5)
    P = c.link_poses(q)
    assert P.shape == (5, 4, 4)
    for i in range(5):
        sub = Chain(c.twists[: i + 1], c.link_frames[i])
        assert np.allclose(P[i], sub.fk(q[: i + 1]), atol=1e-12)
    assert np.allclose(c.link_poses(np.zeros(5)), c.link_frames)


def test_cache_is_keyed_on_q_and_results_are_copies(arm3):
    rng = np.random.default_rng(5)
    q1, q2 = rng.normal(size=(2, 3))
    g1, M1 = arm3.fk(q1), arm3.mass_matrix(q1)
    g2 = arm3.fk(q2)
    assert not np.allclose(g1, g2)
    M1[:] = 0.0
    g1[:] = 0.0
    assert np.allclose(arm3.fk(q1), Chain(arm3.twists, arm3.home).fk(q1))
    assert np.all(np.diag(arm3.mass_matrix(q1)) > 0.0)
    q = q1.copy()
    a = arm3.fk(q)
    q[0] += 0.3  # mutating the caller's array in place must not reuse the cache
    assert not np.allclose(arm3.fk(q), a)


# --------------------------------------------------------------------------- #
# Dynamics                                                                     #
# --------------------------------------------------------------------------- #


def test_mass_matrix_symmetric_positive_definite():
    rng = np.random.default_rng(6)
    for _ in range(20):
        c = random_chain(rng)
        M = c.mass_matrix(rng.normal(size=c.n))
        assert np.allclose(M, M.T, atol=1e-12)
        assert np.min(np.linalg.eigvalsh(M)) > 0.0


def test_inverse_and_forward_dynamics_are_inverse():
    rng = np.random.default_rng(8)
    for _ in range(20):
        c = random_chain(rng)
        q, dq, ddq = rng.normal(size=(3, c.n))
        F = rng.normal(size=6)
        grav = rng.normal(size=3)
        tau = c.inverse_dynamics(q, dq, ddq, gravity=grav, f_tip=F)
        assert np.allclose(c.forward_dynamics(q, dq, tau, gravity=grav, f_tip=F), ddq)
        # tau = M ddq + N: the split is consistent.
        assert np.allclose(tau, c.mass_matrix(q) @ ddq + c.bias_forces(q, dq, grav)
                           + c.jacobian(q).T @ F)


def test_f_tip_is_wrench_by_tool_on_environment_in_tool_frame():
    rng = np.random.default_rng(9)
    for _ in range(10):
        c = random_chain(rng)
        q, dq, ddq = rng.normal(size=(3, c.n))
        F = rng.normal(size=6)
        d = c.inverse_dynamics(q, dq, ddq, f_tip=F) - c.inverse_dynamics(q, dq, ddq)
        assert np.allclose(d, c.jacobian(q, "body").T @ F)
    # Sign: a prismatic joint along x pushing the environment with +5 N along the
    # tool's x axis needs +5 N of joint force.  Tool frame turned by 90 deg about z:
    # the tool's y axis is then -x of the base, so pushing along tool -y is also +5 N.
    home = lie.transform(lie.rot_z(math.pi / 2))
    p = Chain([[1.0, 0, 0, 0, 0, 0]], home, link_frames=[np.eye(4)],
              link_inertias=[spatial_inertia(1.0, 0.1)])
    z = np.zeros(1)
    assert np.allclose(p.inverse_dynamics(z, z, z, gravity=(0, 0, 0),
                                          f_tip=[0, -5.0, 0, 0, 0, 0]), [5.0])
    assert np.allclose(p.inverse_dynamics(z, z, z, gravity=(0, 0, 0),
                                          f_tip=[5.0, 0, 0, 0, 0, 0]), [0.0])


def test_gravity_torques_and_potential_energy():
    rng = np.random.default_rng(10)
    c = random_chain(rng, 4)
    grav = np.array([0.3, -1.0, -9.81])
    q = rng.normal(size=4)
    # N(q, 0) is the gradient of the potential energy.
    dV = fd(lambda x: np.array(c.potential_energy(x, grav)), q)
    assert np.allclose(c.gravity_torques(q, grav), dV, atol=1e-7)
    assert np.allclose(c.bias_forces(q, np.zeros(4), grav), c.gravity_torques(q, grav))


def test_passivity_mdot_minus_2c_is_skew():
    rng = np.random.default_rng(11)
    for _ in range(5):
        c = random_chain(rng)
        n = c.n
        q, dq = rng.normal(size=(2, n))
        dM = fd(c.mass_matrix, q, 1e-6)  # dM[k, j, i] = dM_kj / dq_i
        # Christoffel symbols: C_kj = sum_i 0.5 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) dq_i
        Gam = 0.5 * (dM + dM.transpose(0, 2, 1) - dM.transpose(2, 1, 0))
        C = np.einsum("kji,i->kj", Gam, dq)
        zero_g = (0.0, 0.0, 0.0)
        assert np.allclose(C @ dq, c.bias_forces(q, dq, zero_g), atol=1e-7)
        Mdot = dM @ dq
        S = Mdot - 2.0 * C
        assert np.max(np.abs(S + S.T)) <= 1e-7


def test_energy_conserved_torque_free_under_gravity(arm3):
    grav = (0.0, 0.0, -9.81)
    n = arm3.n
    zero = np.zeros(n)

    def rhs(t, y):
        q, dq = y[:n], y[n:]
        return np.concatenate([dq, arm3.forward_dynamics(q, dq, zero, grav)])

    def energy(y):
        return arm3.kinetic_energy(y[:n], y[n:]) + arm3.potential_energy(y[:n], grav)

    y0 = np.array([0.3, -0.5, 0.2, 1.0, -0.5, 0.3])
    sol = solve_ivp(rhs, (0.0, 1.0), y0, method="DOP853", rtol=1e-11, atol=1e-11)
    assert sol.success
    E = np.array([energy(y) for y in sol.y.T])
    scale = abs(energy(y0)) + arm3.kinetic_energy(y0[:n], y0[n:])
    assert np.max(np.abs(E - E[0])) / scale <= 1e-6
    assert np.ptp(sol.y[0]) > 0.1  # it really moved


# --------------------------------------------------------------------------- #
# The thesis' closed forms                                                     #
# --------------------------------------------------------------------------- #


class Thesis3R:
    """The 3R manipulator of Fig. 2.7 / §2.4.3 in the thesis' own objects.

    Unit links, link frames ``C_ir`` half way along each link, all axes along z,
    ``xi_1^1 = xi_2^2 = xi_3^3 = (-e_z x e_x / 2, e_z)``, ``xi_1^2 = (-e_z x 3 e_x / 2, e_z)``,
    ``xi_s^j = Ad_{h_ji^-1} xi_s^i`` (eq. 2.40), ``M_i = diag(m_i I, I_i)``.
    In gforce's active convention these twists put joint i at ``+e_x / 2`` from
    ``C_ir`` and force ``h_21 = h_32 = (I, -e_x)``: the arm points along -x, as in
    Example 2.7.  The printed ``h_21 = (I, e_x)`` is the passive reading (``C_1r``
    relative to ``C_2r``); with it, eq. (2.40) would contradict the printed
    ``xi_1^2``.

    Slips in the printed derivatives (§2.4.3), found by finite differences of the
    printed (and correct) ``m_ij``; the code below uses the corrected forms:

    * (2.66): the second ``ad`` argument reads ``Ad_{h_31 exp(xi_2^3 th_2)} xi_3^3 dth_3``
      (printed ``xi_2^3 dth_3``);
    * (2.67) is wrong: it omits link 2's own inertia from the ``dth_2`` term and
      doubles the wrong bracket in the ``dth_3`` term.  Correct:
      ``dm_12/dt = <xi_2^2, (M_2 + M_3^2) A_12 ad_{xi_1^1}(xi_2^1)> dth_2
      + (<xi_2^2, M_3^2 A_12 ad_{xi_1^1}(zeta_3^1)>
      + <ad_{xi_2^2}(xi_3^2), M_3^2 A_12 xi_1^1>) dth_3``
      with ``A_12 = Ad_{(h_21 exp xi_2^2 th_2)^-1}``, ``xi_2^1 = Ad_{h_21} xi_2^2``,
      ``xi_3^2 = Ad_{h_32} xi_3^3``, ``zeta_3^1 = Ad_{h_31 exp(xi_2^3 th_2)} xi_3^3``;
    * (2.68): the ``ad`` is ``ad_{xi_1^1}`` (printed ``xi_1^2``);
    * ``dm_23/dt`` lacks the ``Ad_{(h_32 exp xi_3^3 th_3)^-1}`` in front of the
      ``ad``: ``<xi_3^3, M_3 A_23 ad_{xi_2^2}(xi_3^2 dth_3)>`` (as printed it mixes
      link-2 and link-3 coordinates and vanishes for this planar arm).
    (2.69) and (2.71) are right.
    """

    def __init__(self, Ms):
        self.M1, self.M2, self.M3 = Ms
        self.xi = np.array([0.0, -0.5, 0.0, 0.0, 0.0, 1.0])
        self.h21 = self.h32 = lie.transform(p=[-1.0, 0, 0])
        self.h31 = lie.transform(p=[-2.0, 0, 0])
        self.xi23 = lie.adjoint(lie.inverse(self.h32)) @ self.xi

    def adjoints(self, th):
        xi, E = self.xi, lie.exp_se3
        A12 = lie.adjoint(lie.inverse(self.h21 @ E(xi * th[1])))
        A23 = lie.adjoint(lie.inverse(self.h32 @ E(xi * th[2])))
        A13 = lie.adjoint(lie.inverse(self.h31 @ E(self.xi23 * th[1]) @ E(xi * th[2])))
        return A12, A23, A13

    def reflected(self, th):
        A12, A23, A13 = self.adjoints(th)
        return A12.T @ self.M2 @ A12, A13.T @ self.M3 @ A13, A23.T @ self.M3 @ A23

    def mass_matrix(self, th):
        """m_ij as printed after eq. (2.62)."""
        xi, M1, M2, M3 = self.xi, self.M1, self.M2, self.M3
        A12, A23, A13 = self.adjoints(th)
        M21, M31, M32 = self.reflected(th)
        m11 = xi @ (M1 + M21 + M31) @ xi
        m22 = xi @ (M2 + M32) @ xi
        m33 = xi @ M3 @ xi
        m12 = xi @ (M2 + M32) @ A12 @ xi
        m13 = xi @ M3 @ A13 @ xi
        m23 = xi @ M3 @ A23 @ xi
        return np.array([[m11, m12, m13], [m12, m22, m23], [m13, m23, m33]])

    def mdot(self, th, dth, printed=False):
        """(dm11, dm12, dm13, dm22, dm23)/dt from (2.66)-(2.68) and the two after (2.70)."""
        xi, M2, M3, ad = self.xi, self.M2, self.M3, lie.ad
        A12, A23, A13 = self.adjoints(th)
        M21, M31, M32 = self.reflected(th)
        xi21 = lie.adjoint(self.h21) @ xi
        xi32 = lie.adjoint(self.h32) @ xi
        zeta31 = lie.adjoint(self.h31 @ lie.exp_se3(self.xi23 * th[1])) @ xi
        _, d2, d3 = dth
        dm11 = xi @ (2 * M21 @ ad(xi) @ (xi21 * d2)) + xi @ (
            2 * M31 @ ad(xi) @ (zeta31 * d3 + xi21 * d2))
        dm13 = xi @ (M3 @ A13 @ ad(xi) @ (zeta31 * d3 + xi21 * d2))
        dm22 = xi @ (M32 @ ad(xi) @ (2 * xi32 * d3))
        if printed:
            dm12 = xi @ (M32 @ A12 @ ad(xi) @ (2 * zeta31 * d3 + xi21 * d2))
            dm23 = xi @ (M3 @ ad(xi) @ (xi32 * d3))
        else:
            dm12 = (xi @ ((M2 + M32) @ A12 @ ad(xi) @ xi21) * d2
                    + (xi @ M32 @ A12 @ ad(xi) @ zeta31
                       + (ad(xi) @ xi32) @ M32 @ A12 @ xi) * d3)
            dm23 = xi @ (M3 @ A23 @ ad(xi) @ (xi32 * d3))
        return np.array([dm11, dm12, dm13, dm22, dm23])

    def bias(self, th, dth):
        """N(theta, dtheta) from (2.69)-(2.71) with the partials read off (2.66)-(2.68)."""
        e2, e3 = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
        p2, p3 = self.mdot(th, e2), self.mdot(th, e3)  # d m_ij / d theta_2, theta_3
        dm = self.mdot(th, dth)
        d1, d2, d3 = dth
        N1 = dm[0] * d1 + dm[1] * d2 + dm[2] * d3
        N2 = dm[3] * d2 + dm[4] * d3 - 0.5 * p2[0] * d1**2 + (p3[1] - p2[2]) * d1 * d3
        N3 = (p2[2] - p3[1]) * d1 * d2 - 0.5 * p3[3] * d2**2 - 0.5 * p3[0] * d1**2
        return np.array([N1, N2, N3])


@pytest.fixture
def thesis_3r():
    rng = np.random.default_rng(12)
    Ms = []
    for _ in range(3):
        Ms.append(np.diag(np.r_[np.full(3, rng.uniform(0.5, 2.0)), rng.uniform(0.05, 0.3, 3)]))
    # Joints at 0, -1, -2 on the x axis (revolute twists (k e_y, e_z)), CoMs half way.
    S = np.array([[0, k, 0, 0, 0, 1.0] for k in (0, 1, 2)])
    L = np.array([lie.transform(p=[-x, 0, 0]) for x in (0.5, 1.5, 2.5)])
    chain = Chain(S, lie.transform(p=[-3.0, 0, 0]), link_frames=L, link_inertias=np.array(Ms))
    th3r = Thesis3R(Ms)
    for i in range(3):  # the chain's own xi_i^i are the thesis' printed ones
        assert np.allclose(lie.adjoint(lie.inverse(L[i])) @ S[i], th3r.xi)
    assert np.allclose(lie.adjoint(lie.inverse(L[1])) @ S[0], [0, -1.5, 0, 0, 0, 1])
    return th3r, chain


def test_thesis_3r_lagrangian_mass_matrix_and_coriolis(thesis_3r):
    th3r, chain = thesis_3r
    rng = np.random.default_rng(13)
    for _ in range(10):
        th, dth = rng.normal(size=(2, 3))
        assert np.allclose(chain.mass_matrix(th), th3r.mass_matrix(th), atol=1e-12)
        # Gravity-free, as in eq. (2.63).
        assert np.allclose(chain.bias_forces(th, dth, (0, 0, 0)), th3r.bias(th, dth),
                           atol=1e-12)


def test_thesis_3r_printed_derivative_slips_are_real(thesis_3r):
    """The corrected dm_ij/dt match finite differences of the printed m_ij, and the
    printed (2.67) and dm_23/dt do not (so the slips documented above are real)."""
    th3r, _ = thesis_3r
    th, dth = np.array([0.3, -0.7, 0.9]), np.array([0.5, 1.1, -0.8])
    h = 1e-6
    Md = (th3r.mass_matrix(th + h * dth) - th3r.mass_matrix(th - h * dth)) / (2 * h)
    num = Md[[0, 0, 0, 1, 1], [0, 1, 2, 1, 2]]
    assert np.allclose(th3r.mdot(th, dth), num, atol=1e-8)
    printed = th3r.mdot(th, dth, printed=True)
    assert np.allclose(printed[[0, 2, 3]], num[[0, 2, 3]], atol=1e-8)
    assert abs(printed[1] - num[1]) > 1e-3
    assert abs(printed[4] - num[4]) > 1e-3


def finger_533(m1, m2, l1, h1, h2, d1, d2, g, phi, dphi, printed=False):
    """M_i, N_i of the §5.3.3 finger in absolute link angles phi = (th_1, th_1 + th_2).

    The printed ``M_i`` uses ``cos(th_i2 - th_i1)`` and has no ``m_2 (h_2^2 + d_2^2)``
    in ``m_11``, so its ``th_i2`` is link 2's absolute angle; the ``g sin th`` terms
    measure the angles from the direction of gravity.  The printed ``N_i`` has
    three slips (Lagrange's equations for the printed M and potential
    ``V = -g ((m_1 h_1 + m_2 l_1) cos phi_1 + m_2 h_2 cos phi_2)`` give):
    ``N_1 = -m_2 l_1 h_2 sin(phi_2 - phi_1) dphi_2^2 + (m_1 h_1 + m_2 l_1) g sin phi_1``
    (printed ``+`` and ``m_1 g l_1``) and
    ``N_2 = m_2 l_1 h_2 sin(phi_2 - phi_1) dphi_1^2 + m_2 g h_2 sin phi_2``
    (printed ``dphi_2^2``).
    """
    p1, p2 = phi
    w1, w2 = dphi
    k = m2 * l1 * h2
    M = np.array([[m1 * h1**2 + m1 * d1**2 + m2 * l1**2, k * math.cos(p2 - p1)],
                  [k * math.cos(p2 - p1), m2 * (h2**2 + d2**2)]])
    s = math.sin(p2 - p1)
    if printed:
        N = np.array([k * w2**2 * s + m1 * g * l1 * math.sin(p1),
                      k * w2**2 * s + m2 * g * h2 * math.sin(p2)])
    else:
        N = np.array([-k * w2**2 * s + (m1 * h1 + m2 * l1) * g * math.sin(p1),
                      k * w1**2 * s + m2 * g * h2 * math.sin(p2)])
    return M, N


def test_thesis_533_two_link_finger():
    m1, m2, l1, l2, h1, h2, d1, d2, g = 1.3, 0.8, 1.0, 0.9, 0.45, 0.35, 0.3, 0.25, 9.81
    # Links along x at home, base x axis pointing along gravity ("down").
    finger = Chain.planar([l1, l2], masses=[m1, m2], inertias=[m1 * d1**2, m2 * d2**2],
                          com=[h1, h2])
    grav = (g, 0.0, 0.0)
    T = np.array([[1.0, 0.0], [1.0, 1.0]])  # phi = T theta (absolute from relative)
    rng = np.random.default_rng(14)
    for _ in range(10):
        th, dth = rng.normal(size=(2, 2))
        M, N = finger_533(m1, m2, l1, h1, h2, d1, d2, g, T @ th, T @ dth)
        # Generalised forces transform with T^T: tau = T^T (M T ddth + N).
        assert np.allclose(finger.mass_matrix(th), T.T @ M @ T, atol=1e-12)
        assert np.allclose(finger.bias_forces(th, dth, grav), T.T @ N, atol=1e-12)
        _, Np = finger_533(m1, m2, l1, h1, h2, d1, d2, g, T @ th, T @ dth, printed=True)
        assert not np.allclose(finger.bias_forces(th, dth, grav), T.T @ Np)


# --------------------------------------------------------------------------- #
# Independent implementations                                                  #
# --------------------------------------------------------------------------- #


def test_against_modern_robotics_on_random_chains():
    mr = pytest.importorskip("modern_robotics")
    rng = np.random.default_rng(15)
    kinds = set()
    for k in range(60):
        n = 1 + k % 7
        c = random_chain(rng, n)
        kinds.update(c.joint_types)
        q, dq, ddq = rng.normal(size=(3, n))
        Slist, Mlist, Glist = to_modern_robotics(c)
        Blist = (c.body_twists @ SWAP).T
        tol = {"rtol": 1e-10, "atol": 1e-9}
        np.testing.assert_allclose(c.fk(q), mr.FKinSpace(c.home, Slist, q), **tol)
        np.testing.assert_allclose(c.fk(q), mr.FKinBody(c.home, Blist, q), **tol)
        np.testing.assert_allclose(c.jacobian(q, "space"), SWAP @ mr.JacobianSpace(Slist, q),
                                   **tol)
        np.testing.assert_allclose(c.jacobian(q, "body"), SWAP @ mr.JacobianBody(Blist, q),
                                   **tol)
        F = rng.normal(size=6)
        grav = np.array([0.0, 0.0, -9.81]) + rng.normal(size=3)
        tau_mr = mr.InverseDynamics(q, dq, ddq, grav, SWAP @ F, Mlist, Glist, Slist)
        np.testing.assert_allclose(c.inverse_dynamics(q, dq, ddq, grav, F), tau_mr, **tol)
        np.testing.assert_allclose(c.mass_matrix(q), mr.MassMatrix(q, Mlist, Glist, Slist),
                                   **tol)
    assert kinds == {"R", "P"}


def test_against_pinocchio_on_random_chains():
    pin = pytest.importorskip("pinocchio")
    rng = np.random.default_rng(16)
    for k in range(10):
        c = random_chain(rng, 1 + k % 7)
        model, fid = to_pinocchio(c)
        data = model.createData()
        q, dq, ddq = rng.normal(size=(3, c.n))
        pin.framesForwardKinematics(model, data, q)
        assert np.allclose(data.oMf[fid].homogeneous, c.fk(q), atol=1e-9)
        Jb = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL)
        Jb = np.reshape(Jb, (6, c.n))  # pinocchio returns (6,) when n = 1
        assert np.allclose(Jb, c.jacobian(q, "body"), atol=1e-9)
        tau = pin.rnea(model, data, q, dq, ddq)
        assert np.allclose(tau, c.inverse_dynamics(q, dq, ddq), atol=1e-9)
        M = np.triu(np.reshape(pin.crba(model, data, q), (c.n, c.n)))
        M = M + np.triu(M, 1).T
        assert np.allclose(M, c.mass_matrix(q), atol=1e-9)


# --------------------------------------------------------------------------- #
# Planar chains                                                                #
# --------------------------------------------------------------------------- #


def test_planar_jacobian_is_rows_015():
    base = lie.transform(lie.rot_z(0.7), [0.2, -0.4, 0.1])
    c = Chain.planar([0.5, 0.4, 0.3], base=base)
    assert c.is_planar
    rng = np.random.default_rng(17)
    for _ in range(5):
        q = rng.normal(size=3)
        for frame in ("body", "space"):
            J = c.jacobian(q, frame)
            assert np.allclose(c.planar_jacobian(q, frame), J[[0, 1, 5]])
            assert np.allclose(J[[2, 3, 4]], 0.0, atol=1e-12)
        g, g2 = c.fk(q), c.planar_fk(q)
        assert np.allclose(g2[:2, :2], g[:2, :2]) and np.allclose(g2[:2, 2], g[:2, 3])
    # Prismatic joints in the plane keep a chain planar.
    p = Chain.from_joints("RP", [[0, 0, 1], [1, 1, 0]], [[0, 0, 0], [0, 0, 0]])
    assert p.is_planar
    assert not random_chain(rng, 3, inertias=False).is_planar


def test_planar_jacobian_rejects_spatial_chain(arm3):
    with pytest.raises(ValidationError, match="planar"):
        arm3.planar_jacobian(np.zeros(3))
    with pytest.raises(ValidationError, match="planar"):
        arm3.planar_fk(np.zeros(3))


# --------------------------------------------------------------------------- #
# Bad input                                                                    #
# --------------------------------------------------------------------------- #

GOOD_S = np.array([[0, 0, 0, 0, 0, 1.0], [0, -1.0, 0, 0, 0, 1.0]])


def raises(exc, match, fn, *a, index=None, **kw):
    with pytest.raises(exc, match=match) as info:
        fn(*a, **kw)
    if index is not None:
        assert info.value.index == index
    return info.value


def test_bad_twists():
    raises(ShapeError, "twists", Chain, np.zeros((2, 5)), np.eye(4))
    raises(ShapeError, "twists", Chain, np.zeros((0, 6)), np.eye(4))
    bad = GOOD_S.copy()
    bad[1, 5] = 2.0
    raises(InvalidTwist, r"twists\[1\].*\|w\|", Chain, bad, np.eye(4), index=1)
    bad = GOOD_S.copy()
    bad[1, 2] = 0.5  # pitch
    raises(InvalidTwist, r"twists\[1\].*pitch", Chain, bad, np.eye(4), index=1)
    bad = np.array([[0, 0, 0, 0, 0, 1.0], [0, 2.0, 0, 0, 0, 0]])
    raises(InvalidTwist, r"twists\[1\].*prismatic", Chain, bad, np.eye(4), index=1)
    bad = GOOD_S.copy()
    bad[0, 0] = np.nan
    raises(NonFiniteError, "twists", Chain, bad, np.eye(4))
    raises(InvalidTwist, r"axes\[1\]", Chain.from_joints, "RR", [[0, 0, 1], [0, 0, 0]],
           index=1)
    raises(ValidationError, r"types\[0\]", Chain.from_joints, "X", [[0, 0, 1]], index=0)
    raises(ValidationError, "frame", Chain, GOOD_S, np.eye(4), frame="tool")


def test_bad_home_and_link_frames():
    raises(ShapeError, "home", Chain, GOOD_S, np.eye(3))
    g = np.eye(4)
    g[0, 0] = 1.01
    raises(NotARigidTransform, "home.*orthonormal", Chain, GOOD_S, g)
    g = np.eye(4)
    g[3, 0] = 0.1
    raises(NotARigidTransform, "home.*bottom row", Chain, GOOD_S, g)
    raises(ShapeError, "link_frames", Chain, GOOD_S, np.eye(4), link_frames=[np.eye(4)])
    L = np.array([np.eye(4), np.diag([1.0, 1.0, -1.0, 1.0])])
    raises(NotARigidTransform, r"link_frames\[1\]", Chain, GOOD_S, np.eye(4),
           link_frames=L, index=1)


def test_bad_inertias():
    L = np.array([np.eye(4)] * 2)
    G = np.array([spatial_inertia(1.0, 0.1)] * 2)
    raises(ShapeError, "link_inertias", Chain, GOOD_S, np.eye(4), link_frames=L,
           link_inertias=G[:, :, :5])
    raises(ShapeError, "link_inertias", Chain, GOOD_S, np.eye(4), link_frames=L,
           link_inertias=G[:1])
    bad = G.copy()
    bad[1, 3, 4] = 0.05  # not symmetric
    raises(ValidationError, r"link_inertias\[1\].*symmetric", Chain, GOOD_S, np.eye(4),
           link_frames=L, link_inertias=bad, index=1)
    bad = G.copy()
    bad[0, 5, 5] = -0.1  # not positive definite
    raises(ValidationError, r"link_inertias\[0\].*positive definite", Chain, GOOD_S,
           np.eye(4), link_frames=L, link_inertias=bad, index=0)
    bad = G.copy()
    bad[1, 0, 0] = 2.0  # mass block not m I3
    raises(ValidationError, r"link_inertias\[1\].*m \* I3", Chain, GOOD_S, np.eye(4),
           link_frames=L, link_inertias=bad, index=1)
    bad = G.copy()
    bad[1, 2, 3] = bad[1, 3, 2] = 0.1  # symmetric but non-skew coupling
    raises(ValidationError, r"link_inertias\[1\].*skew", Chain, GOOD_S, np.eye(4),
           link_frames=L, link_inertias=bad, index=1)
    raises(ValidationError, "masses", Chain.planar, [1.0, 1.0], masses=[1.0, -1.0], index=1)


def test_bad_call_arguments(arm3):
    raises(ShapeError, r"q: expected shape \(3,\)", arm3.fk, np.zeros(2))
    raises(ShapeError, "q", arm3.jacobian, np.zeros((3, 1)))
    raises(NonFiniteError, "q", arm3.fk, [0.0, np.inf, 0.0], index=1)
    raises(NonFiniteError, "dq", arm3.bias_forces, np.zeros(3), [0.0, 0.0, np.nan], index=2)
    raises(ShapeError, "ddq", arm3.inverse_dynamics, np.zeros(3), np.zeros(3), np.zeros(4))
    raises(ShapeError, "tau", arm3.forward_dynamics, np.zeros(3), np.zeros(3), np.zeros(1))
    raises(ShapeError, "gravity", arm3.bias_forces, np.zeros(3), np.zeros(3), (0, -9.81))
    raises(ShapeError, "f_tip", arm3.inverse_dynamics, np.zeros(3), np.zeros(3),
           np.zeros(3), f_tip=np.zeros(3))
    raises(ValidationError, "frame", arm3.jacobian, np.zeros(3), "world")
    raises(ValidationError, "frame", arm3.jacobian_dot, np.zeros(3), np.zeros(3), "world")
    kin_only = Chain(arm3.twists, arm3.home)
    for method, args in [("mass_matrix", (np.zeros(3),)),
                         ("bias_forces", (np.zeros(3), np.zeros(3))),
                         ("inverse_dynamics", (np.zeros(3),) * 3),
                         ("forward_dynamics", (np.zeros(3),) * 3)]:
        raises(ValidationError, "link_inertias", getattr(kin_only, method), *args)


def test_non_finite_stacks_name_the_joint():
    """Regression: a NaN in a per-joint stack used to be reported without the joint
    index (``twists: holds a non-finite value at index (1, 4)``)."""
    bad = GOOD_S.copy()
    bad[1, 4] = np.nan
    e = raises(NonFiniteError, r"twists\[1\]: .*entry \(4,\)", Chain, bad, np.eye(4), index=1)
    assert isinstance(e, ValueError)
    L = np.array([np.eye(4)] * 2)
    L[1, 0, 3] = np.inf
    raises(NonFiniteError, r"link_frames\[1\]", Chain, GOOD_S, np.eye(4), link_frames=L,
           index=1)
    G = np.array([spatial_inertia(1.0, 0.1)] * 2)
    G[0, 5, 5] = np.nan
    raises(NonFiniteError, r"link_inertias\[0\]", Chain, GOOD_S, np.eye(4),
           link_frames=np.array([np.eye(4)] * 2), link_inertias=G, index=0)
    raises(NonFiniteError, r"axes\[1\]", Chain.from_joints, "RR", [[0, 0, 1], [0, np.nan, 1]],
           index=1)
    raises(NonFiniteError, r"points\[0\]", Chain.revolute, [[0, 0, 1]], [[np.inf, 0, 0]],
           index=0)


def test_tolerances_of_twist_and_home_checks_are_1e_9():
    """The issue's tolerances: |w| = 1, w . v = 0, |v| = 1 and R^T R = I to 1e-9."""
    for k, d in [(5, 1e-8), (2, 1e-8)]:  # |w| - 1, then pitch w . v
        bad = GOOD_S.copy()
        bad[1, k] += d
        raises(InvalidTwist, r"twists\[1\]", Chain, bad, np.eye(4), index=1)
        ok = GOOD_S.copy()
        ok[1, k] += 1e-11
        assert Chain(ok, np.eye(4)).joint_types == ("R", "R")
    P = np.array([[0, 0, 1.0 + 1e-8, 0, 0, 0]])
    raises(InvalidTwist, r"twists\[0\].*prismatic", Chain, P, np.eye(4), index=0)
    assert Chain(P - [[0, 0, 1e-8 - 1e-11, 0, 0, 0]], np.eye(4)).joint_types == ("P",)
    g = lie.transform(lie.rot_z(0.3))
    g[:3, :3] *= 1.0 + 1e-8
    raises(NotARigidTransform, "home.*orthonormal", Chain, GOOD_S, g)
    g = lie.transform(lie.rot_z(0.3))
    g[:3, :3] *= 1.0 + 1e-11
    Chain(GOOD_S, g)
    g = np.eye(4)
    g[3, 3] = 1.0 + 1e-8
    raises(NotARigidTransform, "home.*bottom row", Chain, GOOD_S, g)


# --------------------------------------------------------------------------- #
# Edge cases: prismatic-only, one joint, planar with a base offset             #
# --------------------------------------------------------------------------- #


def test_prismatic_only_chain_is_a_translating_mass():
    """All-prismatic: FK is a translation, M = m_total-weighted Gram matrix of the axes,
    no Coriolis terms, gravity torque -sum(m) g . axis_j."""
    rng = np.random.default_rng(18)
    for n in (1, 2, 3, 5):
        axes = rng.normal(size=(n, 3))
        m = rng.uniform(0.5, 2.0, n)
        L = np.array([lie.exp_se3(rng.normal(size=6)) for _ in range(n)])
        G = np.array([spatial_inertia(m[i], np.eye(3) * 0.1, rng.normal(size=3))
                      for i in range(n)])
        home = lie.exp_se3(rng.normal(size=6))
        c = Chain.from_joints("P" * n, axes, None, home, link_frames=L, link_inertias=G)
        U = axes / np.linalg.norm(axes, axis=1, keepdims=True)
        q, dq = rng.normal(size=(2, n))
        g = c.fk(q)
        assert np.allclose(g[:3, :3], home[:3, :3], atol=1e-15)
        assert np.allclose(g[:3, 3], home[:3, 3] + U.T @ q, atol=1e-14)
        assert np.allclose(c.jacobian(q, "space"), np.vstack([U.T, np.zeros((3, n))]))
        # link i moves with joints 1..i: M_jk = sum_{i >= max(j, k)} m_i u_j . u_k
        Mw = np.array([[m[max(j, k):].sum() * U[j] @ U[k] for k in range(n)]
                       for j in range(n)])
        assert np.allclose(c.mass_matrix(q), Mw, atol=1e-13)
        grav = np.array([0.0, 0.0, -9.81])
        assert np.allclose(c.bias_forces(q, dq, (0, 0, 0)), 0.0, atol=1e-13)
        assert np.allclose(c.gravity_torques(q, grav),
                           [-m[j:].sum() * grav @ U[j] for j in range(n)], atol=1e-13)
        assert np.allclose(c.jacobian_dot(q, dq, "space"), 0.0, atol=1e-15)


def test_one_joint_pendulum():
    """A single revolute joint: M = I_zz + m h^2, gravity torque m g h cos q."""
    m, ln, h, izz = 1.7, 0.8, 0.3, 0.02
    c = Chain.planar([ln], masses=[m], inertias=[izz], com=[h])
    assert c.n == 1 and c.is_planar
    for q in (-2.0, 0.0, 0.7):
        assert c.mass_matrix([q])[0, 0] == pytest.approx(izz + m * h**2, rel=1e-14)
        assert c.gravity_torques([q], (0.0, -9.81, 0.0)) == pytest.approx(
            [m * 9.81 * h * math.cos(q)], rel=1e-13)
        assert np.allclose(c.planar_fk([q])[:2, 2], [ln * math.cos(q), ln * math.sin(q)])
        assert np.allclose(c.planar_jacobian([q], "space"), [[0.0], [0.0], [1.0]])
        assert np.allclose(c.planar_jacobian([q], "body"), [[0.0], [ln], [1.0]])
    # out-of-plane gravity (the default) does no work on a planar chain
    assert c.gravity_torques([0.7]) == pytest.approx([0.0], abs=1e-15)


PLANAR_BASES = [lie.transform(lie.rot_z(0.7), [0.2, -0.4, 0.3]),
                lie.transform(p=[0.0, 0.0, 5.0]),
                lie.transform(lie.rot_x(math.pi), [1.0, 2.0, 3.0])]  # flipped: axes along -z
PLANAR_BASE_IDS = ["rotated_shifted", "lifted", "flipped"]


@pytest.mark.parametrize("base", PLANAR_BASES, ids=PLANAR_BASE_IDS)
def test_planar_chain_with_base_offset(base):
    """Chain.planar(base=...) equals the base-frame chain seen through the base pose,
    kinematics and dynamics."""
    lengths, masses = [0.5, 0.4, 0.3], [1.0, 0.7, 0.4]
    local = Chain.planar(lengths, masses=masses)
    c = Chain.planar(lengths, masses=masses, base=base)
    assert c.is_planar
    rng = np.random.default_rng(19)
    Ad = lie.adjoint(base)
    for _ in range(5):
        q, dq, ddq = rng.normal(size=(3, 3))
        assert np.allclose(c.fk(q), base @ local.fk(q), atol=1e-14)
        assert np.allclose(c.link_poses(q), base @ local.link_poses(q), atol=1e-14)
        assert np.allclose(c.jacobian(q, "body"), local.jacobian(q, "body"), atol=1e-14)
        assert np.allclose(c.jacobian(q, "space"), Ad @ local.jacobian(q, "space"), atol=1e-14)
        grav = base[:3, :3] @ np.array([0.0, -9.81, 0.0])  # "down" in the finger's plane
        assert np.allclose(c.inverse_dynamics(q, dq, ddq, grav),
                           local.inverse_dynamics(q, dq, ddq, (0.0, -9.81, 0.0)), atol=1e-12)
        assert np.allclose(c.mass_matrix(q), local.mass_matrix(q), atol=1e-13)
        Jp = c.planar_jacobian(q, "space")
        assert np.allclose(np.abs(Jp[2]), 1.0)
        pf = c.planar_fk(q)
        assert np.allclose(pf[:2, 2], c.fk(q)[:2, 3])


@pytest.mark.parametrize("base", PLANAR_BASES, ids=PLANAR_BASE_IDS)
def test_planar_chain_with_base_offset_against_modern_robotics(base):
    """The based planar chain's inverse dynamics agree with modern_robotics."""
    mr = pytest.importorskip("modern_robotics")
    lengths, masses = [0.5, 0.4, 0.3], [1.0, 0.7, 0.4]
    c = Chain.planar(lengths, masses=masses, base=base)
    Slist, Mlist, Glist = to_modern_robotics(c)
    grav = base[:3, :3] @ np.array([0.0, -9.81, 0.0])
    rng = np.random.default_rng(19)
    for _ in range(5):
        q, dq, ddq = rng.normal(size=(3, 3))
        np.testing.assert_allclose(
            c.inverse_dynamics(q, dq, ddq, grav),
            mr.InverseDynamics(q, dq, ddq, grav, np.zeros(6), Mlist, Glist, Slist),
            rtol=1e-10, atol=1e-10)
