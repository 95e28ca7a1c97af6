"""Tests of gforce.grasp (Hand, Object, Contact, Grasp) and gforce.models.

Independent references: CVXPY models of K cap R(J_h) written from the cone
definitions (support functions, minimum-norm forces), LPs (scipy linprog) for
polyhedral force closure, finite differences of the hand's inverse
kinematics for the fundamental constraint G^T V = J_h qdot, and the printed
matrices of Example 4.3 / Section 5.3.3.
"""

from __future__ import annotations

import math

import cvxpy as cp
import numpy as np
import pytest
from scipy.optimize import linprog

from gforce import lie
from gforce.chain import Chain
from gforce.closure import ForceClosure, force_closure
from gforce.cones import ContactModel
from gforce.errors import (
    ContactError,
    InfeasibleWrench,
    NonFiniteError,
    NotARigidTransform,
    ShapeError,
    SingularContactGeometry,
    ValidationError,
)
from gforce.grasp import (
    Contact,
    Finger,
    Grasp,
    GraspState,
    GraspStructure,
    Hand,
    Object,
    contact_frame,
    contact_frame_planar,
    hand_jacobian_block,
)
from gforce.models import two_finger_planar, two_link_ik
from gforce.subspaces import left_null_basis, null_basis, range_basis
from gforce.surfaces import Plane, Sphere

CM = ContactModel


# ---------------------------------------------------------------------------
# Independent CVXPY model of the admissible forces K cap R(J_h)
# ---------------------------------------------------------------------------


def cvx_admissible(grasp: Grasp, x: cp.Variable) -> list:
    cons = []
    o = grasp.offsets
    for i, c in enumerate(grasp.cones):
        z = x[o[i]:o[i + 1]]
        m = c.model
        if m in (CM.FRICTIONLESS, CM.PLANAR_FRICTIONLESS):
            cons.append(z[0] >= 0)
        elif m is CM.PLANAR_POINT_WITH_FRICTION:     # f_n >= 0 matters when mu = 0
            cons += [cp.abs(z[0]) <= c.mu * z[1], z[1] >= 0]
        elif m is CM.POINT_WITH_FRICTION:
            cons += [cp.norm(z[:2]) <= c.mu * z[2], z[2] >= 0]
        elif c.elliptic:
            cons += [cp.norm(cp.hstack([z[0] / c.mu, z[1] / c.mu, z[3] / c.gamma])) <= z[2]]
        else:
            cons += [cp.norm(z[:2]) <= c.mu * z[2], cp.abs(z[3]) <= c.gamma * z[2]]
    # x in R(J_h): x = J_h s for some s
    s = cp.Variable(grasp.J_h.shape[1])
    cons.append(x == grasp.J_h @ s)
    return cons


def normal_sum(grasp: Grasp, x: cp.Variable):
    o = grasp.offsets
    return sum(x[o[i] + c.normal_index] for i, c in enumerate(grasp.cones))


def cvx_support(grasp: Grasp, y: np.ndarray) -> float:
    """max { y . G x : x in K cap R(J_h), sum f_n <= 1 }."""
    x = cp.Variable(grasp.n)
    prob = cp.Problem(cp.Maximize(y @ (grasp.G @ x)),
                      cvx_admissible(grasp, x) + [normal_sum(grasp, x) <= 1])
    prob.solve(solver=cp.CLARABEL)
    return float(prob.value)


def cvx_min_norm(grasp: Grasp, w: np.ndarray) -> np.ndarray | None:
    x = cp.Variable(grasp.n)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(x)),
                      cvx_admissible(grasp, x) + [grasp.G @ x == w])
    prob.solve(solver=cp.CLARABEL)
    if prob.status in ("infeasible", "infeasible_inaccurate"):
        return None
    return np.asarray(x.value)


def lp_closure(W: np.ndarray) -> bool:
    """Positive spanning of R^d by the columns of W (frictionless / polyhedral closure)."""
    d, k = W.shape
    if k == 0 or np.linalg.matrix_rank(W, tol=1e-9) < d:
        return False
    res = linprog(np.zeros(k), A_eq=W, b_eq=np.zeros(d), bounds=[(1.0, None)] * k,
                  method="highs")
    return res.status == 0


def assert_certificate(grasp: Grasp, fc) -> None:
    """The certificate is a unit wrench no admissible force can push along."""
    assert not fc and fc.certificate is not None
    assert np.linalg.norm(fc.certificate) == pytest.approx(1.0)
    assert fc.support <= 1e-6
    assert cvx_support(grasp, fc.certificate) <= 1e-6
    fc.check(grasp)


def sphere_points(angles_deg, radius=1.0):
    th = np.deg2rad(np.asarray(angles_deg, dtype=float))
    return radius * np.column_stack([np.cos(th), np.sin(th), np.zeros_like(th)])


# ---------------------------------------------------------------------------
# Frames and G
# ---------------------------------------------------------------------------


def test_contact_frames_are_rotations_with_inward_axis():
    rng = np.random.default_rng(0)
    for n in rng.normal(size=(20, 3)):
        R = contact_frame(n)
        assert np.allclose(R.T @ R, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
        assert np.allclose(R[:, 2], -n / np.linalg.norm(n))
    for n in rng.normal(size=(20, 2)):
        R = contact_frame_planar(n)
        assert np.allclose(R.T @ R, np.eye(2)) and np.linalg.det(R) == pytest.approx(1.0)
        assert np.allclose(R[:, 1], -n / np.linalg.norm(n))


def test_G_is_the_wrench_of_the_contact_forces():
    """G x = sum_i (f_i, p_i x f_i) with f_i the contact force in the object frame."""
    rng = np.random.default_rng(1)
    P = rng.normal(size=(3, 3))
    N = rng.normal(size=(3, 3))
    g = Grasp.from_contacts(P, N, ["point", "soft", "frictionless"], mu=0.5, gamma=0.1)
    x = rng.normal(size=g.n)
    F = g.contact_forces_in_object(x)
    o = g.offsets
    m_n = x[o[1] + 3] * g.rotations[1][:, 2]         # the soft finger's moment about its normal
    w = np.concatenate([F.sum(axis=0), np.cross(P, F).sum(axis=0) + m_n])
    assert np.allclose(g.G @ x, w)
    # planar
    P2, N2 = rng.normal(size=(3, 2)), rng.normal(size=(3, 2))
    g2 = Grasp.from_contacts(P2, N2, "point", mu=0.3, planar=True)
    x2 = rng.normal(size=g2.n)
    F2 = g2.contact_forces_in_object(x2)
    w2 = np.array([F2[:, 0].sum(), F2[:, 1].sum(),
                   float(np.sum(P2[:, 0] * F2[:, 1] - P2[:, 1] * F2[:, 0]))])
    assert np.allclose(g2.G @ x2, w2)


# ---------------------------------------------------------------------------
# Prop. 3.2 and Fig. 3.8
# ---------------------------------------------------------------------------


def fig_3_8a() -> Grasp:
    """Planar: two one-joint fingers whose tips move along the contact normals."""
    fingers = [Finger(Chain.planar([1.0], base=lie.transform(lie.rot_z(np.pi / 2), [sx, -1, 0])))
               for sx in (1.0, -1.0)]
    contacts = [Contact("point", 0.5, point=[1, 0], normal=[1, 0]),
                Contact("point", 0.5, point=[-1, 0], normal=[-1, 0])]
    return Hand(fingers).grasp(Object(planar=True), contacts, [0.0, 0.0])


def fig_3_8b() -> Grasp:
    """Spatial: two three-joint fingers, point contacts at (0, +-1, 0) of a unit ball."""
    fingers = []
    for s in (1.0, -1.0):
        chain = Chain.from_joints("RRR", [[0, 0, 1], [1, 0, 0], [1, 0, 0]],
                                  [[0, 2 * s, -1], [0, 2 * s, -1], [0, 2 * s, 0]],
                                  lie.transform(None, [0, s, 0]))
        fingers.append(Finger(chain))
    contacts = [Contact("point", 0.5, point=[0, 1, 0]), Contact("point", 0.5, point=[0, -1, 0])]
    return Hand(fingers).grasp(Object(Sphere(1.0)), contacts, np.zeros(6))


def test_fig_3_8a_stable_but_not_manipulable():
    g = fig_3_8a()
    assert g.is_stable() and not g.is_manipulable()
    # a y-velocity of the body cannot be accommodated
    with pytest.raises(ValidationError, match="cannot be accommodated") as e:
        g.joint_velocity([0.0, 1.0, 0.0])
    assert e.value.argument == "V"
    assert g.joint_velocity([1.0, 0.0, 0.0]).residual < 1e-12
    # f_y is resisted with no joint torques
    x = np.linalg.lstsq(g.G, [0.0, 1.0, 0.0], rcond=None)[0]
    assert np.allclose(g.G @ x, [0, 1, 0]) and np.allclose(g.joint_torques(x), 0.0)
    # and the fingers can only push along the normals: no force closure
    fc = g.force_closure()
    assert fc.rank < 3
    assert_certificate(g, fc)


def test_fig_3_8b_manipulable_but_not_stable():
    g = fig_3_8b()
    for f, q in zip(g.hand.fingers, g.hand.split(g.q), strict=True):
        assert np.linalg.matrix_rank(f.jacobian(q)[:3]) == 3
    assert g.is_manipulable() and not g.is_stable()
    spin = np.array([0, 0, 0, 0, 1.0, 0])       # about the axis through the contacts
    jv = g.joint_velocity(spin)
    assert np.allclose(jv.qdot, 0.0)
    with pytest.raises(InfeasibleWrench) as e:
        g.resist(0.3 * spin)
    y = np.asarray(e.value.certificate)
    assert abs(y @ spin) == pytest.approx(np.linalg.norm(y))      # the certificate is tau_y
    assert y @ (0.3 * spin) > e.value.support + 1e-9
    assert cvx_support(g, y) <= max(e.value.support, 0.0) + 1e-6
    fc = g.force_closure()
    assert fc.rank == 5 and abs(fc.certificate @ spin) == pytest.approx(1.0)
    assert_certificate(g, fc)


# ---------------------------------------------------------------------------
# Force closure (Cor. 3.1)
# ---------------------------------------------------------------------------


def test_three_point_contacts_at_120_deg_with_friction_close():
    P = sphere_points([0, 120, 240])
    g = Grasp.from_contacts(P, P, "point", mu=0.5)
    fc = g.force_closure()
    assert fc and fc.closed and fc.margin == pytest.approx(1 / 3, abs=1e-6)  # pure squeeze
    assert fc.faces == ("interior",) * 3 and fc.certificate is None
    fc.check(g)
    # one answer under every name: the function, the method and the old aliases
    fn = force_closure(g)
    assert fn.closed and fn.margin == pytest.approx(fc.margin, abs=1e-9)
    assert g.is_force_closure().is_closure and isinstance(fc, ForceClosure)
    assert np.allclose(g.G @ fc.internal_force, 0, atol=1e-8)
    # every wrench can then be resisted (checked through the force allocator)
    rng = np.random.default_rng(2)
    for w in rng.normal(size=(5, 6)):
        assert np.allclose(g.G @ g.resist(w).x, w, atol=1e-6)


def test_three_frictionless_contacts_do_not_close():
    P = sphere_points([0, 120, 240])
    g = Grasp.from_contacts(P, P, "frictionless")
    fc = g.force_closure()
    assert fc.rank == 2                 # in-plane forces through the centre only
    assert_certificate(g, fc)


def test_two_antipodal_point_contacts_do_not_close_torque_about_axis():
    P = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    g = Grasp.from_contacts(P, P, "point", mu=0.8)
    fc = g.force_closure()
    assert_certificate(g, fc)
    assert np.allclose(np.abs(fc.certificate), [0, 0, 0, 1, 0, 0], atol=1e-9)


def test_two_antipodal_soft_fingers_close():
    P = np.array([[0, 0, 1.0], [0, 0, -1.0]])
    g = Grasp.from_contacts(P, P, "soft", mu=0.5, gamma=0.05)
    fc = g.force_closure()
    assert fc and fc.margin == pytest.approx(0.5, abs=1e-6)
    fc.check(g)
    g2 = Grasp.from_contacts(P, P, "soft", mu=0.5, gamma=0.05, elliptic=False)
    assert g2.force_closure()


def test_planar_four_frictionless_pinwheel_closes():
    P = [[1, 0.5], [-1, -0.5], [0.5, 1], [-0.5, -1]]
    N = [[1, 0], [-1, 0], [0, 1], [0, -1]]
    g = Grasp.from_contacts(P, N, "frictionless", planar=True)
    fc = g.force_closure()
    assert fc and fc.margin == pytest.approx(0.25, abs=1e-6)
    assert lp_closure(g.G)
    # two opposite pairs on parallel lines: rank 2, no closure
    g2 = Grasp.from_contacts([[1, 0.5], [-1, 0.5], [0.5, 1], [0.5, -1]], N, "frictionless",
                             planar=True)
    fc2 = g2.force_closure()
    assert not lp_closure(g2.G)
    assert_certificate(g2, fc2)


CUBE7_P = [[0.1, -1, -0.7], [-0.3, 0.6, -1], [-0.5, -0.5, -1], [1, -0.5, 0.5],
           [-0.4, 1, -0.7], [-1, 0, -0.5], [-0.2, 0.1, 1]]
CUBE7_N = [[0, -1, 0], [0, 0, -1], [0, 0, -1], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, 0, 1]]


def test_seven_frictionless_contacts_on_a_cube_close():
    g = Grasp.from_contacts(CUBE7_P, CUBE7_N, "frictionless")
    fc = g.force_closure()
    assert fc and fc.margin > 0.05
    assert lp_closure(g.G)
    fc.check(g)
    # dropping any one contact breaks closure (7 is the minimum in 3-D)
    for i in range(7):
        keep = [j for j in range(7) if j != i]
        gi = Grasp.from_contacts(np.array(CUBE7_P)[keep], np.array(CUBE7_N)[keep], "frictionless")
        assert_certificate(gi, gi.force_closure())


def test_no_six_frictionless_contacts_close_in_3d():
    rng = np.random.default_rng(3)
    for _ in range(8):
        P = rng.normal(size=(6, 3))
        N = P + 0.5 * rng.normal(size=(6, 3))
        g = Grasp.from_contacts(P, N, "frictionless")
        fc = g.force_closure()
        assert_certificate(g, fc)


def test_closure_matches_lp_on_random_planar_frictionless_grasps():
    rng = np.random.default_rng(4)
    seen = set()
    for _ in range(40):
        k = int(rng.integers(3, 7))
        th = rng.uniform(0, 2 * np.pi, k)
        P = np.column_stack([np.cos(th), 0.6 * np.sin(th)])
        N = np.column_stack([np.cos(th) / 1.0, np.sin(th) / 0.6]) + 0.8 * rng.normal(size=(k, 2))
        g = Grasp.from_contacts(P, N, "frictionless", planar=True)
        fc = g.force_closure()
        assert bool(fc) == lp_closure(g.G)
        seen.add(bool(fc))
        if not fc:
            assert fc.support <= 1e-6
    assert seen == {True, False}


def cvx_closure_margin(grasp: Grasp) -> float:
    """max t: G x = 0, x_i - t e_n in K_i, sum f_n <= 1 (full-interior case)."""
    x = cp.Variable(grasp.n)
    t = cp.Variable()
    e = np.zeros(grasp.n)
    o = grasp.offsets
    for i, c in enumerate(grasp.cones):
        e[o[i] + c.normal_index] = 1.0
    cons = cvx_admissible(grasp, x - t * e)[:-1] + [grasp.G @ x == 0,
                                                    normal_sum(grasp, x) <= 1]
    prob = cp.Problem(cp.Maximize(t), cons)
    prob.solve(solver=cp.CLARABEL)
    return float(t.value)


def test_closure_margin_matches_cvxpy_on_random_friction_grasps():
    rng = np.random.default_rng(5)
    seen = set()
    for _ in range(8):
        k = int(rng.integers(2, 5))
        P = rng.normal(size=(k, 3))
        N = P + 0.4 * rng.normal(size=(k, 3))
        model = rng.choice(["point", "soft"])
        g = Grasp.from_contacts(P, N, model, mu=float(rng.uniform(0.2, 1.0)), gamma=0.1)
        fc = g.force_closure()
        full_rank = np.linalg.matrix_rank(g.G, tol=1e-9) == 6
        if full_rank:
            assert fc.margin == pytest.approx(max(cvx_closure_margin(g), 0.0), abs=1e-5)
        seen.add(bool(fc))
        if fc:
            fc.check(g)
        else:
            assert_certificate(g, fc)
    assert seen == {True, False}


def test_closure_with_a_hand_jacobian_that_restricts_contacts_to_rays():
    """R(J_h) a proper subspace: each contact can only push along one direction (or
    not at all, or exactly along its cone's edge); compare with an LP on the rays."""
    P = [[1, 0.5], [-1, -0.5], [0.5, 1], [-0.5, -1]]
    N = [[1, 0], [-1, 0], [0, 1], [0, -1]]
    mu = 0.5
    base = Grasp.from_contacts(P, N, "point", mu=mu, planar=True)
    rng = np.random.default_rng(6)
    cases = [
        [(0.0, 1.0)] * 4,                           # pure normal pushes: the pinwheel closes
        [(0.0, 1.0)] * 3 + [(1.0, 0.0)],            # one finger can only slide: zero face
        [(0.0, 1.0)] * 3 + [(mu, 1.0)],             # one finger exactly on its cone's edge
        [(-mu, 1.0), (mu, 1.0), (0.0, 1.0), (0.0, 1.0)],
    ] + [[tuple(rng.normal(size=2)) for _ in range(4)] for _ in range(8)]
    faces_seen = set()
    for dirs in cases:
        J = np.zeros((8, 4))
        gens = []
        for i, r in enumerate(dirs):
            r = np.array(r, dtype=float)
            J[2 * i:2 * i + 2, i] = r
            for s in (r, -r):       # the admissible ray of this contact, if any
                if s[1] > 0 and abs(s[0]) <= mu * s[1] + 1e-12:
                    gens.append(base.G[:, 2 * i:2 * i + 2] @ s)
                    break
        g = base.with_hand_jacobian(J)
        fc = g.force_closure()
        W = np.array(gens).T if gens else np.zeros((3, 0))
        assert bool(fc) == lp_closure(W), dirs
        faces_seen.update(fc.faces)
        if not fc:
            assert_certificate(g, fc)
        else:
            fc.check(g)
    assert {"interior", "zero", "boundary"} <= faces_seen


def test_mu_zero_point_contacts_behave_as_frictionless():
    P = [[1, 0.5], [-1, -0.5], [0.5, 1], [-0.5, -1]]
    N = [[1, 0], [-1, 0], [0, 1], [0, -1]]
    g = Grasp.from_contacts(P, N, "point", mu=0.0, planar=True)
    fc = g.force_closure()
    assert fc and fc.margin == pytest.approx(0.25, abs=1e-6)
    assert fc.faces == ("boundary",) * 4
    P3 = sphere_points([0, 120, 240])
    assert not Grasp.from_contacts(P3, P3, "point", mu=0.0).force_closure()


def test_mu_zero_contact_in_a_closing_grasp_passes_its_check():
    """Regression: a mu = 0 point contact beside frictional ones.  The internal
    force used to carry round-off f_t ~ 1e-19 at the mu = 0 contact, whose margin
    is then -inf, so ``check()`` rejected a correct closure."""
    P = [[1, 0.5], [-1, -0.5], [0.5, 1], [-0.5, -1]]
    N = [[1, 0], [-1, 0], [0, 1], [0, -1]]
    for mus in ([0.0, 0.5, 0.5, 0.5], [0.0, 0.0, 0.3, 0.3]):
        g = Grasp.from_contacts(P, N, "point", mu=mus, planar=True)
        fc = g.force_closure()
        assert fc and fc.faces[0] == "boundary"
        fc.check(g)
        x = fc.internal_force
        o = g.offsets
        for i, c in enumerate(g.cones):
            assert c.contains(x[o[i]:o[i + 1]])
            if c.mu == 0.0:
                assert x[o[i]] == 0.0 and c.margin(x[o[i]:o[i + 1]]) > 0.2


def _pyramid_rows(cone, edges: int, outer: bool) -> np.ndarray:
    """Half-spaces {x : A x <= 0} of a pyramid inscribed in (outer=False) or
    circumscribed about (outer=True) a cone, written here from docs/conventions.md."""
    m = cone.model
    if m in (CM.FRICTIONLESS, CM.PLANAR_FRICTIONLESS):
        return np.array([[-1.0]])
    if m is CM.PLANAR_POINT_WITH_FRICTION:
        return np.array([[1.0, -cone.mu], [-1.0, -cone.mu], [0.0, -1.0]])
    th = 2 * np.pi * np.arange(edges) / edges + 0.1
    cth, sth, one = np.cos(th), np.sin(th), np.ones(edges)
    shrink = 1.0 if outer else math.cos(math.pi / edges)   # tangent lines vs chords
    if m is CM.POINT_WITH_FRICTION:
        return np.vstack([np.column_stack([cth, sth, -cone.mu * shrink * one]), [[0, 0, -1.0]]])
    # soft finger: a = |f_t|/mu, b = |m_n|/gamma; elliptic sqrt(a^2 + b^2) <= f_n
    rows = []
    if outer:
        rows.append(np.column_stack([cth, sth, -cone.mu * one, 0 * one]))      # a <= f_n
        rows.append(np.array([[0, 0, -cone.gamma, 1.0], [0, 0, -cone.gamma, -1.0]]))
        if cone.elliptic:                                                       # a + b <= sqrt2 f_n
            for s in (1.0, -1.0):
                rows.append(np.column_stack([cth / cone.mu, sth / cone.mu, -math.sqrt(2) * one,
                                             s * one / cone.gamma]))
    else:                                                                       # a + b <= f_n
        for s in (1.0, -1.0):
            rows.append(np.column_stack([cth / (cone.mu * shrink), sth / (cone.mu * shrink),
                                         -one, s * one / cone.gamma]))
    return np.vstack(rows)


def _blockdiag(blocks) -> np.ndarray:
    out = np.zeros((sum(b.shape[0] for b in blocks), sum(b.shape[1] for b in blocks)))
    r = c = 0
    for b in blocks:
        out[r:r + b.shape[0], c:c + b.shape[1]] = b
        r, c = r + b.shape[0], c + b.shape[1]
    return out


def lp_onto(G: np.ndarray, A: np.ndarray, S: np.ndarray) -> bool:
    """G({x : A x <= 0, S^T x = 0}) = R^d, decided by LPs: every +-e_j is reached."""
    d, n = G.shape
    Aeq = np.vstack([G, S.T])
    for j in range(d):
        for s in (1.0, -1.0):
            b = np.zeros(Aeq.shape[0])
            b[j] = s
            res = linprog(np.zeros(n), A_ub=A, b_ub=np.zeros(A.shape[0]), A_eq=Aeq, b_eq=b,
                          bounds=[(None, None)] * n, method="highs")
            if res.status != 0:
                return False
    return True


def test_closure_bracketed_by_inscribed_and_circumscribed_pyramids():
    """Random spatial and planar grasps (point, soft elliptic/product, frictionless,
    some mu = 0, some hand Jacobians with a proper range): closure under an
    inscribed pyramid implies closure, no closure under a circumscribed one implies
    none; every negative's certificate separates an inner-pyramid LP too."""
    rng = np.random.default_rng(11)
    outcome = {True: 0, False: 0}       # cases the bracket decided
    for _ in range(36):
        planar = rng.uniform() < 0.3
        dim = 2 if planar else 3
        k = int(rng.integers(2, 6 if planar else 9))
        P = rng.normal(size=(k, dim))
        N = P + rng.uniform(0, 0.4) * rng.normal(size=(k, dim))
        kinds = ["point", "frictionless"] + ([] if planar else ["soft"])
        models = list(rng.choice(kinds, k))
        mu = rng.uniform(0.2, 1.5, k)
        if rng.uniform() < 0.2:
            mu[0], models[0] = 0.0, "point"
        g = Grasp.from_contacts(P, N, models, mu=list(mu), gamma=list(rng.uniform(0.05, 0.5, k)),
                                planar=planar, elliptic=bool(rng.uniform() < 0.7))
        if rng.uniform() < 0.25:
            g = g.with_hand_jacobian(rng.normal(size=(g.n, g.n - int(rng.integers(1, 3)))))
        S = g.structural_force_basis()
        fc = g.force_closure()
        inner = _blockdiag([_pyramid_rows(c, 32, False) for c in g.cones])
        outer = _blockdiag([_pyramid_rows(c, 32, True) for c in g.cones])
        if lp_onto(g.G, inner, S):
            assert fc, "closure under the inscribed pyramid but not under the cone"
            outcome[True] += 1
        elif not lp_onto(g.G, outer, S):
            assert not fc, "no closure under the circumscribed pyramid, yet closure"
            outcome[False] += 1
        if fc:
            fc.check(g)
            continue
        assert_certificate(g, fc)
        budget = np.zeros(g.n)
        budget[[g.offsets[i] + c.normal_index for i, c in enumerate(g.cones)]] = 1.0
        res = linprog(-(g.G.T @ fc.certificate), A_ub=np.vstack([inner, budget]),
                      b_ub=np.r_[np.zeros(inner.shape[0]), 1.0],
                      A_eq=S.T if S.shape[1] else None,
                      b_eq=np.zeros(S.shape[1]) if S.shape[1] else None,
                      bounds=[(None, None)] * g.n, method="highs")
        assert res.status == 0 and -res.fun <= 1e-6
    assert min(outcome.values()) >= 8, outcome


# ---------------------------------------------------------------------------
# Problem 3.1(a): resist
# ---------------------------------------------------------------------------


def random_grasp(rng: np.random.Generator, planar: bool) -> Grasp:
    k = int(rng.integers(3, 5))
    dim = 2 if planar else 3
    P = rng.normal(size=(k, dim))
    N = P + 0.3 * rng.normal(size=(k, dim))
    models = ["point"] * k if planar else list(rng.choice(["point", "soft", "frictionless"], k))
    return Grasp.from_contacts(P, N, models, mu=float(rng.uniform(0.4, 1.0)), gamma=0.2,
                               planar=planar)


@pytest.mark.parametrize("planar", [False, True])
def test_resist_matches_cvxpy_min_norm(planar):
    """Random grasps (closure or not, some with a proper R(J_h)) and wrenches that
    are produced by an admissible force or perturbed off it: resist's x is CVXPY's
    minimum-norm force, and where CVXPY finds none, the certificate separates."""
    rng = np.random.default_rng(7 + planar)
    checked = {"feasible": 0, "infeasible": 0}
    for _ in range(16):
        g = random_grasp(rng, planar)
        restricted = rng.uniform() < 0.3
        if restricted:       # a hand Jacobian with a proper range
            g = g.with_hand_jacobian(rng.normal(size=(g.n, g.n - 1)))
        fc = g.force_closure()
        o = g.offsets
        if restricted:       # the internal force, moved within its margin along R(J_h)
            d = g.J_h @ rng.normal(size=g.m)
            x0 = (5.0 * fc.internal_force + 2.0 * fc.margin * d / np.linalg.norm(d)) if fc \
                else np.zeros(g.n)
        else:                # an admissible force: cone projections of a random x
            z = rng.normal(size=g.n)
            x0 = np.concatenate([c.project(z[o[i]:o[i + 1]]) for i, c in enumerate(g.cones)])
        w = g.G @ x0 + (3.0 * rng.normal(size=g.d) if rng.uniform() < 0.5 else 0.0)
        if np.abs(w).max() < 1e-9:           # nothing to resist: x = 0
            assert np.abs(g.resist(w).x).max() <= 1e-6
            continue
        ref = cvx_min_norm(g, w)
        if ref is None:
            with pytest.raises(InfeasibleWrench) as e:
                g.resist(w)
            y = np.asarray(e.value.certificate)
            assert y @ w > e.value.support
            assert cvx_support(g, y) <= max(e.value.support, 0.0) + 1e-6
            checked["infeasible"] += 1
            continue
        sol = g.resist(w)
        assert np.allclose(sol.x, ref, atol=2e-5 * (1 + np.abs(ref).max()))
        assert np.allclose(g.G @ sol.x, w, atol=1e-6)
        checked["feasible"] += 1
    assert checked["feasible"] >= 6 and checked["infeasible"] >= 2, checked


def test_resist_infeasible_certificate_separates():
    P = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    g = Grasp.from_contacts(P, P, "point", mu=0.3)
    w = np.array([0, 0, 0, 0.5, 0, 0])          # a torque about the contacts' axis
    with pytest.raises(InfeasibleWrench) as e:
        g.resist(w)
    y = np.asarray(e.value.certificate)
    assert y @ w > e.value.support + 1e-9
    assert cvx_support(g, y) <= max(e.value.support, 0.0) + 1e-6
    # pulling on a frictionless single contact
    g1 = Grasp.from_contacts([[0, 0, 1.0]], [[0, 0, 1.0]], "frictionless")
    with pytest.raises(InfeasibleWrench) as e1:
        g1.resist([0, 0, 1.0, 0, 0, 0])
    y1 = np.asarray(e1.value.certificate)
    assert y1 @ np.array([0, 0, 1.0, 0, 0, 0]) > e1.value.support
    assert cvx_support(g1, y1) <= max(e1.value.support, 0.0) + 1e-6


# ---------------------------------------------------------------------------
# The planar two-finger hand (Ex. 4.3, §5.3.3)
# ---------------------------------------------------------------------------

G_PRINTED = np.array([[-1, 0, 1, 0], [0, -1, 0, 1], [0, -1, 0, -1.0]])
# The printed frames (x = inward normal, y = tangent) are ours (x = tangent,
# y = inward normal) turned by +90 deg: x_printed = P x_ours with
# P = blockdiag(S, S), S = [[0, 1], [-1, 0]], i.e. x_printed,i = (f_n, -f_t).
S_MAP = np.array([[0, 1], [-1, 0.0]])
P_MAP = np.kron(np.eye(2), S_MAP)


def _rot(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


def _inner1(t1, t2):
    return np.array([[-math.sin(t1) - math.sin(t1 + t2), -math.sin(t1 + t2)],
                     [math.cos(t1) + math.cos(t1 + t2), math.cos(t1 + t2)]])


def _inner2(t1, t2):
    # J_2's joint matrix with the slips corrected: (1,1) is -sin t21 - sin(t21 - t22)
    # (Ex. 4.3 prints +sin t21) and (2,2) is -cos(t21 - t22) (§5.3.3 prints cos(t22 + t22))
    return np.array([[-math.sin(t1) - math.sin(t1 - t2), math.sin(t1 - t2)],
                     [math.cos(t1) + math.cos(t1 - t2), -math.cos(t1 - t2)]])


def J_printed_5_3_3(q, alpha):
    J = np.zeros((4, 4))
    J[:2, :2] = _rot(alpha) @ _inner1(q[0], q[1])
    J[2:, 2:] = -_rot(alpha) @ _inner2(q[2], q[3])   # [[-c, s], [-s, -c]] = -R(alpha)
    return J


def J_printed_4_3(q, alpha):
    J = np.zeros((4, 4))
    J[:2, :2] = _rot(alpha) @ _inner1(q[0], q[1])
    J[2:, 2:] = _rot(alpha).T @ _inner2(q[2], q[3])  # [[c, s], [-s, c]]
    return J


@pytest.fixture(scope="module")
def two_finger():
    return two_finger_planar(mu=0.5)


def test_two_finger_G_is_the_printed_G(two_finger):
    for t in (0.3, 0.475, 1.0):
        g = two_finger.grasp_at(t)
        assert np.allclose(g.G, G_PRINTED @ P_MAP)


def test_two_finger_configuration_is_ex_4_3_family(two_finger):
    t = 0.475
    q, pose = two_finger.configuration(t)
    assert np.allclose(q, [t, np.pi - 2 * t, np.pi - t, np.pi - 2 * t])
    # the corrected closure constraint theta_21 - theta_22 = pi - (theta_11 + theta_12)
    assert q[2] - q[3] == pytest.approx(np.pi - (q[0] + q[1]))
    assert np.allclose(pose, [0, 2 * math.sin(t), 0])
    assert np.allclose(two_finger.inverse_kinematics(pose), q)


def test_two_finger_J_h_is_ex_4_3s(two_finger):
    """Ex. 4.3 (alpha = 0): J_h = P^T D J_printed with D = diag(-1, -1, 1, 1) -- the
    printed J_1 has the opposite sign of what the printed G needs (printed G^T V =
    J_h qdot fails for finger 1 by a sign), J_2 agrees once its (1,1) slip is fixed."""
    D = np.diag([-1.0, -1, 1, 1])
    for t in np.linspace(0.2, 1.3, 7):
        g = two_finger.grasp_at(t)
        assert np.allclose(g.J_h, P_MAP.T @ D @ J_printed_4_3(g.q, 0.0))


def test_two_finger_J_h_is_5_3_3s_at_any_pose(two_finger):
    """§5.3.3's J_h is ours up to a global sign with alpha measured clockwise:
    J_h = -P^T J_printed(q, -alpha)."""
    rng = np.random.default_rng(8)
    for _ in range(6):
        pose = np.array([rng.uniform(-0.3, 0.3), rng.uniform(1.0, 1.7), rng.uniform(-0.3, 0.3)])
        g = two_finger.grasp_at_pose(pose)
        assert np.allclose(g.J_h, -P_MAP.T @ J_printed_5_3_3(g.q, -pose[2]))


def test_two_finger_fundamental_constraint_by_finite_differences(two_finger):
    """G^T V = J_h qdot with V the object's body twist (eq. 3.47), qdot from the IK."""
    rng = np.random.default_rng(9)
    h = 1e-6
    for _ in range(4):
        pose = np.array([rng.uniform(-0.2, 0.2), rng.uniform(1.1, 1.6), rng.uniform(-0.2, 0.2)])
        V = rng.normal(size=3)
        g0 = two_finger.obj.with_pose(pose).planar_pose
        qs = [two_finger.inverse_kinematics(g0 @ lie.exp_se2(s * h * V)) for s in (1, -1)]
        qdot = (qs[0] - qs[1]) / (2 * h)
        g = two_finger.grasp_at_pose(pose)
        assert np.allclose(g.J_h @ qdot, g.G.T @ V, atol=1e-6)
        jv = g.joint_velocity(V)
        assert np.allclose(jv.qdot, qdot, atol=1e-6)


def test_two_finger_mu_t_peaks_at_the_printed_0_475(two_finger):
    """mu_t of eq. 4.12 with Delta = diag(0.8, 0.7, 0.02) peaks near 0.475 rad (27 deg)."""
    Delta = np.diag([0.8, 0.7, 0.02])
    ts = np.linspace(0.25, 1.0, 301)
    mu_t = []
    for t in ts:
        g = two_finger.grasp_at(t)
        M = Delta @ g.G @ np.linalg.inv(g.J_h @ g.J_h.T) @ g.G.T @ Delta
        mu_t.append(np.linalg.eigvalsh(M).max() ** -0.5)
    assert ts[int(np.argmax(mu_t))] == pytest.approx(0.475, abs=0.01)


def test_two_finger_closure_torques_and_update(two_finger):
    g = two_finger.grasp_at(0.475)
    fc = g.force_closure()
    assert fc and fc.margin == pytest.approx(0.5, abs=1e-6)    # mu = 0.5 and a pure squeeze
    # joint torques against an independent static balance: tau = J_s^T (F, p x F)
    x = np.array([0.2, 3.0, -0.1, 3.0])
    tau = g.joint_torques(x)
    F = g.contact_forces_in_object(x)
    for i, (f, q) in enumerate(zip(g.hand.fingers, g.hand.split(g.q), strict=True)):
        Fp = np.append(g.obj.pose[:2, :2] @ F[i], 0.0)
        p = g.obj.pose[:3, :3] @ np.append(g.positions[i], 0.0) + g.obj.pose[:3, 3]
        W = np.concatenate([Fp, np.cross(p, Fp)])
        assert np.allclose(tau[2 * i:2 * i + 2], f.jacobian(q).T @ W)
    # update() = a fresh build at the new configuration
    q2, pose2 = two_finger.configuration(0.6)
    g2 = g.update(q2, pose2)
    ref = two_finger.grasp_at(0.6)
    assert np.allclose(g2.J_h, ref.J_h) and np.allclose(g2.G, ref.G)
    assert g2.q.tolist() == ref.q.tolist()
    with pytest.raises(ContactError, match="finger 0") as e:
        g.update(q2)            # the object did not follow the fingers
    assert e.value.index == 0 and e.value.value > 0.01
    assert g.update(q2, touch_tol=None).J_h.shape == (4, 4)


def _random_spatial_hand_grasp(rng: np.random.Generator, based: bool = True,
                               joints: int | None = None):
    """1-3 random RRR/RPR... fingers (of 2-4 joints, or all of ``joints``) touching a
    posed object at fingertip points ``tip_point`` (tool frames) with random contact
    models and normals (finger bases at random poses, or at the palm origin when not
    ``based``)."""
    pose = lie.exp_se3(0.5 * rng.normal(size=6))
    fingers, contacts, qs = [], [], []
    for _ in range(int(rng.integers(1, 4))):
        n = int(rng.integers(2, 5)) if joints is None else joints
        chain = Chain.from_joints("".join(rng.choice(["R", "R", "P"], n)),
                                  rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
                                  lie.exp_se3(rng.normal(size=6)))
        f = Finger(chain, base=lie.exp_se3(rng.normal(size=6)) if based else None)
        q = rng.normal(size=n)
        tp = 0.3 * rng.normal(size=3)
        p_obj = (lie.inverse(pose) @ f.pose(q) @ np.append(tp, 1.0))[:3]
        contacts.append(Contact(str(rng.choice(["point", "soft", "frictionless"])), 0.5,
                                gamma=0.1, point=p_obj, normal=rng.normal(size=3), tip_point=tp))
        fingers.append(f)
        qs.append(q)
    return Hand(fingers), Object(pose=pose), contacts, np.concatenate(qs)


def test_spatial_hand_jacobians_torques_and_update_against_finite_differences():
    """Random spatial hands: J_h qdot is the fingertip material point's velocity
    (and spin, for soft fingers) in the contact frame (eq. 3.41), G^T V the object
    point's for the body twist V (eq. 3.47), tau = J_h^T x the static balance
    J_s^T (F, p x F + M) per finger (eq. 3.54), power x . J_h qdot = tau . qdot,
    and update(q, pose) equals a fresh build there."""
    rng = np.random.default_rng(12)
    h = 1e-6
    for _ in range(15):
        hand, obj, cs, q = _random_spatial_hand_grasp(rng)
        g = Grasp.from_hand(hand, obj, cs, q)
        dq, V, x = rng.normal(size=hand.m), rng.normal(size=6), rng.normal(size=g.n)
        Jdq, GtV, tau = g.J_h @ dq, g.G.T @ V, g.joint_torques(x)
        assert x @ Jdq == pytest.approx(tau @ dq, rel=1e-12, abs=1e-12)
        o, oj = g.offsets, hand.joint_offsets
        for i, (f, qi, dqi) in enumerate(zip(hand.fingers, hand.split(q), hand.split(dq),
                                             strict=True)):
            B = np.eye(6)[:, {1: [2], 3: [0, 1, 2], 4: [0, 1, 2, 5]}[g.cones[i].dim]]
            R_pc = obj.pose[:3, :3] @ g.rotations[i]
            tp = cs[i].tip_point
            gp, gm = f.pose(qi + h * dqi), f.pose(qi - h * dqi)
            v = ((gp[:3, :3] - gm[:3, :3]) @ tp + gp[:3, 3] - gm[:3, 3]) / (2 * h)
            w = lie.vee((gp[:3, :3] - gm[:3, :3]) / (2 * h) @ f.pose(qi)[:3, :3].T)
            assert np.allclose(Jdq[o[i]:o[i + 1]], B.T @ np.r_[R_pc.T @ v, R_pc.T @ w],
                               atol=1e-7)
            op, om = obj.pose @ lie.exp_se3(h * V), obj.pose @ lie.exp_se3(-h * V)
            p_oc = g.positions[i]
            vo = ((op[:3, :3] - om[:3, :3]) @ p_oc + op[:3, 3] - om[:3, 3]) / (2 * h)
            wo = lie.vee((op[:3, :3] - om[:3, :3]) / (2 * h) @ obj.pose[:3, :3].T)
            assert np.allclose(GtV[o[i]:o[i + 1]], B.T @ np.r_[R_pc.T @ vo, R_pc.T @ wo],
                               atol=1e-7)
            Wc = B @ x[o[i]:o[i + 1]]
            F, M = R_pc @ Wc[:3], R_pc @ Wc[3:]
            p = obj.pose[:3, :3] @ p_oc + obj.pose[:3, 3]
            assert np.allclose(tau[oj[i]:oj[i + 1]],
                               f.chain.jacobian(qi, "space").T @ lie.adjoint(f.base).T
                               @ np.r_[F, np.cross(p, F) + M])
        q2 = q + 0.3 * rng.normal(size=q.size)
        pose2 = obj.pose @ lie.exp_se3(0.3 * rng.normal(size=6))
        gu = g.update(q2, pose2, touch_tol=None)
        gf = Grasp.from_hand(hand, obj.with_pose(pose2), cs, q2, touch_tol=None)
        assert np.allclose(gu.J_h, gf.J_h, atol=1e-12) and np.array_equal(gu.G, gf.G)
        assert np.array_equal(gu.q, q2) and np.allclose(gu.obj.pose, pose2)


def test_two_finger_update_equals_fresh_build_at_random_poses(two_finger):
    g0 = two_finger.grasp_at(0.47)
    rng = np.random.default_rng(13)
    for _ in range(10):
        pose = np.array([rng.uniform(-0.2, 0.2), rng.uniform(1.0, 1.6), rng.uniform(-0.25, 0.25)])
        q = two_finger.inverse_kinematics(pose)
        gu, gf = g0.update(q, pose), two_finger.grasp_at_pose(pose)
        assert np.allclose(gu.J_h, gf.J_h, atol=1e-12) and np.allclose(gu.G, gf.G)
        V, x = rng.normal(size=3), rng.normal(size=4)
        qdot = gu.joint_velocity(V).qdot
        # power balance: the object's power G x . V equals the joints' tau . qdot
        assert (gu.G @ x) @ V == pytest.approx(gu.joint_torques(x) @ qdot, abs=1e-10)


def test_redundant_fingers_have_internal_motions():
    """Two planar 3R fingers: eta(J_h) is 2-D and eq. 3.64's freedom keeps J_h qdot."""
    fingers = [Finger(Chain.planar([0.6, 0.6, 0.6], base=lie.transform(None, [sx, 0, 0])))
               for sx in (1.0, -1.0)]
    hand = Hand(fingers)
    q1 = np.array([1.2, 0.9, 0.6])
    tip = fingers[0].pose(q1)[:3, 3]
    q2 = np.array([np.pi - 1.2, -0.9, -0.6])
    tip2 = fingers[1].pose(q2)[:3, 3]
    obj = Object(planar=True, pose=[(tip[0] + tip2[0]) / 2, tip[1], 0.0])
    half = (tip[0] - tip2[0]) / 2
    contacts = [Contact("point", 0.5, point=[half, 0], normal=[1, 0]),
                Contact("point", 0.5, point=[-half, 0], normal=[-1, 0])]
    g = hand.grasp(obj, contacts, np.concatenate([q1, q2]))
    Nb = g.internal_motion_basis()
    assert Nb.shape == (6, 2) and np.allclose(g.J_h @ Nb, 0)
    V = np.array([0.1, -0.2, 0.3])
    jv = g.joint_velocity(V, internal=[1.0, -2.0])
    assert np.allclose(g.J_h @ jv.qdot, g.G.T @ V)
    assert np.allclose(Nb.T @ jv.particular, 0)             # the minimum-norm part
    assert np.allclose(jv.qdot - jv.particular, Nb @ [1.0, -2.0])


def test_internal_and_structural_bases():
    g = two_finger_planar().grasp_at(0.5)
    E = g.internal_force_basis()
    assert E.shape == (4, 1) and np.allclose(g.G @ E, 0)
    assert g.structural_force_basis().shape == (4, 0)    # J_h is invertible here
    J = np.zeros((4, 2))
    J[1, 0] = J[3, 1] = 1.0                               # only normal forces felt
    gs = g.with_hand_jacobian(J)
    S = gs.structural_force_basis()
    assert S.shape == (4, 2) and np.allclose(S.T @ J, 0)
    # the grasp's bases are the shared gforce.subspaces ones
    assert np.array_equal(S, left_null_basis(J)) and np.array_equal(E, null_basis(g.G))
    assert np.array_equal(gs.internal_motion_basis(), null_basis(J))
    assert range_basis(J).shape == (4, 2) and null_basis(np.eye(3)).shape == (3, 0)


# ---------------------------------------------------------------------------
# Structure and per-tick state
# ---------------------------------------------------------------------------


def _blockwise_J_h(hand: Hand, structure, q: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """eq. 3.48 finger by finger: B_i^T Ad^{-1}_{g_pc,i} (Ad_base J_s,i) (hand_jacobian_block)."""
    J = np.zeros((structure.n, hand.m))
    o, oj = structure.offsets, hand.joint_offsets
    for i, (f, qi) in enumerate(zip(hand.fingers, hand.split(q), strict=True)):
        R, p = structure.rotations[i], structure.positions[i]
        if structure.planar:
            R3, p3 = np.eye(3), np.append(p, 0.0)
            R3[:2, :2] = R
            Js = f.jacobian(qi)[[0, 1, 5]]
            blk = hand_jacobian_block((pose[:3, :3] @ R3)[:2, :2], (pose[:3, :3] @ p3
                                      + pose[:3, 3])[:2], Js, structure.models[i])
        else:
            blk = hand_jacobian_block(pose[:3, :3] @ R, pose[:3, :3] @ p + pose[:3, 3],
                                      f.jacobian(qi), structure.models[i])
        J[o[i]:o[i + 1], oj[i]:oj[i + 1]] = blk
    return J


@pytest.mark.parametrize("based, joints", [(True, None), (False, None), (True, 3)])
def test_state_update_is_the_blockwise_J_h_in_place(based, joints):
    """The batched forward pass (padded or equal fingers, prismatic joints, bases or
    none) gives hand_jacobian_block's J_h and Finger.pose's fingertip poses, in the same
    buffers."""
    rng = np.random.default_rng(21 + based + 2 * (joints or 0))
    for _ in range(12):
        hand, obj, cs, q = _random_spatial_hand_grasp(rng, based, joints)
        g = Grasp.from_hand(hand, obj, cs, q)
        st = g.state()
        assert isinstance(st, GraspState) and isinstance(g.structure, GraspStructure)
        assert np.array_equal(st.J_h, g.J_h) and np.array_equal(st.G, g.G)
        G_buf, J_buf = st.G, st.J_h
        for _ in range(3):
            q2 = q + 0.4 * rng.normal(size=q.size)
            pose2 = obj.pose @ lie.exp_se3(0.4 * rng.normal(size=6))
            assert st.update(q2, pose2, touch_tol=None) is st
            assert st.J_h is J_buf and st.G is G_buf and np.array_equal(st.G, g.G)
            ref = _blockwise_J_h(hand, g.structure, q2, pose2)
            assert np.allclose(st.J_h, ref, atol=1e-12 * (1 + np.abs(ref).max()))
            assert np.array_equal(st.q, q2) and np.array_equal(st.pose, pose2)
            tips = np.array([f.pose(qi) for f, qi in zip(hand.fingers, hand.split(q2),
                                                         strict=True)])
            assert np.allclose(st.fingertip_poses(), tips, atol=1e-12)


def test_planar_state_accepts_every_pose_form_and_checks_at_the_boundary(two_finger):
    g = two_finger.grasp_at(0.5)
    st = g.state()
    q, (x, y, a) = two_finger.configuration(0.6)
    ref = two_finger.grasp_at(0.6).J_h
    g4 = lie.transform(lie.rot_z(a), [x, y, 0.0])
    for pose in ([x, y, a], (x, y, a), np.array([x, y, a]), g4[[0, 1, 3]][:, [0, 1, 3]], g4,
                 g4.tolist()):
        st.update(q.tolist(), pose)
        assert np.allclose(st.J_h, ref, atol=1e-12) and np.allclose(st.pose, g4, atol=1e-15)
        assert np.allclose(two_finger.hand.fingers[0].pose(q[:2]),
                           st.fingertip_poses()[0], atol=1e-12)
        assert st.touch_gaps().max() < 1e-12
    before = st.J_h.copy(), st.q.copy(), st.pose.copy()
    mirror = g4 @ np.diag([1.0, -1.0, 1.0, 1.0])
    nan_corner = g4.copy()
    nan_corner[3, 3] = np.nan                     # the bottom row is checked too
    bad = [(q, mirror, NotARigidTransform, "determinant"),
           (q, g4 + 1e-3 * np.eye(4)[[1, 0, 2, 3]], NotARigidTransform, "orthonormal"),
           (q, lie.transform(lie.rot_x(0.2), [x, y, 0.0]), ValidationError, "xy-plane"),
           (q, [x, np.nan, a], NonFiniteError, "pose"),
           (q, nan_corner, NonFiniteError, "pose"),
           (q, np.ones((2, 2)), ShapeError, "pose"),
           (np.r_[q[:3], np.nan], g4, NonFiniteError, r"q\[3\]"),
           (q[:3], g4, ShapeError, "q")]
    for qq, pose, err, msg in bad:
        with pytest.raises(err, match=msg):
            st.update(qq, pose)
        # rejected before anything was written
        assert all(np.array_equal(a_, b_) for a_, b_ in zip((st.J_h, st.q, st.pose), before,
                                                            strict=True))


def test_state_touch_check_names_the_finger(two_finger):
    st = two_finger.grasp_at(0.5).state()
    q2, pose2 = two_finger.configuration(0.6)
    with pytest.raises(ContactError, match="finger 0's contact point") as e:
        st.update(q2)                             # the object did not follow the fingers
    assert e.value.index == 0 and e.value.value == pytest.approx(st.touch_gaps()[0])
    assert st.update(q2, touch_tol=None).touch_gaps().min() > 0.01
    st.update(q2, pose2)                          # default tolerance: the grasp's 1e-6 m


def _moved_contacts(rng, hand, obj, q):
    """Contacts of the same hand at new random points, normals and fingertip points."""
    cs = []
    for f, qi in zip(hand.fingers, hand.split(q), strict=True):
        tp = 0.3 * rng.normal(size=3)
        p_obj = (lie.inverse(obj.pose) @ f.pose(qi) @ np.append(tp, 1.0))[:3]
        cs.append(Contact(str(rng.choice(["point", "soft", "frictionless"])), 0.5, gamma=0.1,
                          point=p_obj, normal=rng.normal(size=3), tip_point=tp))
    return cs


def test_set_contact_moves_G_and_J_h_in_place():
    """Moving every contact of a state to another grasp's frames (as rolling does)
    gives that grasp's G and J_h, in the same buffers, with nothing rebuilt."""
    rng = np.random.default_rng(31)
    for _ in range(10):
        hand, obj, cs, q = _random_spatial_hand_grasp(rng)
        q2 = q + 0.3 * rng.normal(size=q.size)
        obj2 = obj.with_pose(obj.pose @ lie.exp_se3(0.3 * rng.normal(size=6)))
        cs2 = [Contact(c.model, 0.5, gamma=0.1, point=c2.point, normal=c2.normal,
                       tip_point=c2.tip_point)
               for c, c2 in zip(cs, _moved_contacts(rng, hand, obj2, q2), strict=True)]
        target = Grasp.from_hand(hand, obj2, cs2, q2)
        st = Grasp.from_hand(hand, obj, cs, q).state()
        G_buf, J_buf = st.G, st.J_h
        for i in range(hand.k):
            st.set_contact(i, target.rotations[i], target.positions[i],
                           target.structure.tip_points[i])
        st.update(q2, obj2.pose)                 # touching again: the default check passes
        assert st.G is G_buf and st.J_h is J_buf
        assert np.allclose(st.G, target.G, atol=1e-12)
        assert np.allclose(st.J_h, target.J_h, atol=1e-12 * (1 + np.abs(target.J_h).max()))
        snap = st.grasp()                        # an analysis grasp at the moved frames
        assert snap.structure is None and np.allclose(snap.G, target.G, atol=1e-12)
        assert np.array_equal(snap.positions, st.positions)
        with pytest.raises(ValidationError, match="contacts were not moved"):
            snap.update(q2)
    with pytest.raises(ValidationError, match=r"contact index in \[0, "):
        st.set_contact(hand.k, np.eye(3), np.zeros(3), np.zeros(3))
    with pytest.raises(NotARigidTransform):
        st.set_contact(0, 2 * np.eye(3), np.zeros(3), np.zeros(3))


def test_planar_set_contact_slides_the_contacts(two_finger):
    """The two-finger hand's contacts moved 0.1 m up the block's sides: G and J_h are
    those of a fresh build with the moved contacts (fingers at the moved points)."""
    g = two_finger.grasp_at(0.5)
    st = g.state()
    pose = np.array([0.05, 1.3, 0.1])
    moved = [Contact("point", 0.5, point=[1.0, 0.1], normal=[1.0, 0.0]),
             Contact("point", 0.5, point=[-1.0, 0.1], normal=[-1.0, 0.0])]
    obj = two_finger.obj.with_pose(pose)
    shifted = type(two_finger)(two_finger.hand, obj, tuple(moved), two_finger.link_lengths,
                               two_finger.spacing, two_finger.width)
    gpose = obj.pose
    q = np.zeros(4)
    for i, (sign, c) in enumerate(zip((1.0, -1.0), moved, strict=True)):
        p = gpose[:2, :2] @ np.asarray(c.point) + gpose[:2, 3]
        d = p - np.array([sign * two_finger.spacing / 2, 0.0])
        q[2 * i:2 * i + 2] = two_link_ik(d, 1.0, 1.0, bend=sign)
    ref = shifted.grasp(q, pose)
    for i in range(2):
        st.set_contact(i, ref.rotations[i], ref.positions[i], ref.structure.tip_points[i])
    st.update(q, pose)
    assert np.allclose(st.G, ref.G, atol=1e-12) and np.allclose(st.J_h, ref.J_h, atol=1e-12)
    assert not np.allclose(st.G, g.G)


def test_analysis_grasps_have_no_structure():
    g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.5)
    assert g.structure is None
    for call in (lambda: g.update(np.zeros(6)), g.state):
        with pytest.raises(ValidationError, match="needs a grasp built from a hand"):
            call()


# ---------------------------------------------------------------------------
# Spatial hand grasps with surfaces; rolling
# ---------------------------------------------------------------------------


def pusher(tip) -> Hand:
    """One prismatic finger (along z) above a body at the palm origin.

    A sphere tip of radius r has its centre (the tool frame) at (0, 0, r); a
    plane tip is the tool's xy-plane turned upside down (outward normal -z).
    """
    if isinstance(tip, Sphere):
        home = lie.transform(None, [0, 0, tip.radius])
    else:
        home = lie.transform(lie.rot_x(np.pi), [0, 0, 0])
    return Hand([Finger(Chain.from_joints("P", [[0, 0, 1]], home=home), tip=tip)])


def test_rolling_sphere_on_plane_records_contact_coordinates():
    hand = pusher(Sphere(0.1))
    g = hand.grasp(Object(Plane()), [Contact("point", 0.5, point=[0, 0, 0], rolling=True)],
                   [0.0])
    cc = g.contact_coordinates[0]
    assert np.allclose(Sphere(0.1).point(cc.u_f, cc.chart_f), [0, 0, -0.1])
    assert np.allclose(g.rotations[0][:, 2], [0, 0, -1])       # inward normal of the plane
    # the pusher moves along the normal only
    assert np.allclose(g.J_h[:, 0], [0, 0, -1])


def test_rolling_plane_on_plane_is_singular():
    hand = pusher(Plane())
    with pytest.raises(SingularContactGeometry, match=r"contact 0: .*Theorem 3.1") as ei:
        hand.grasp(Object(Plane()), [Contact("point", 0.5, point=[0, 0, 0], rolling=True)],
                   [0.0])
    assert ei.value.index == 0
    # the same contact, not rolling, is fine
    g = hand.grasp(Object(Plane()), [Contact("point", 0.5, point=[0, 0, 0])], [0.0])
    assert g.J_h.shape == (3, 1)
    with pytest.raises(ContactError, match="rolling contact needs surfaces"):
        fig_3_8a().hand.grasp(Object(planar=True),
                              [Contact("point", 0.5, point=[1, 0], normal=[1, 0], rolling=True),
                               Contact("point", 0.5, point=[-1, 0], normal=[-1, 0])], [0, 0])


def test_contact_by_surface_coordinates():
    ball = Sphere(1.0)
    fingers = fig_3_8b().hand.fingers
    u = [0.0, -np.pi / 2]            # chart "f": (cos u cos v, -cos u sin v, sin u) = (0, 1, 0)
    assert np.allclose(ball.point(u), [0, 1, 0])
    g = Hand(fingers).grasp(Object(ball), [Contact("point", 0.5, u=u),
                                           Contact("point", 0.5, point=[0, -1, 0])], np.zeros(6))
    R = g.rotations[0]
    assert np.allclose(g.positions[0], [0, 1, 0]) and np.allclose(R[:, 2], [0, -1, 0])
    assert np.allclose(R.T @ R, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    assert np.allclose(g.G[:, 2], [0, -1, 0, 0, 0, 0])          # the normal force pushes in
    assert np.linalg.matrix_rank(g.G) == 5
    with pytest.raises(ContactError, match=r"contacts\[0\].*outside the domain"):
        Hand(fingers).grasp(Object(ball), [Contact("point", 0.5, u=[3.0, 0.0]),
                                           Contact("point", 0.5, point=[0, -1, 0])], np.zeros(6))


# ---------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------


def test_bad_normals():
    with pytest.raises(ContactError, match=r"normals\[1\]") as e:
        Grasp.from_contacts([[1, 0, 0], [0, 1, 0]], [[1, 0, 0], [0, 0, 0]], "point", mu=0.5)
    assert e.value.index == 1 and np.allclose(e.value.value, 0)
    with pytest.raises(NonFiniteError, match="normals"):
        Grasp.from_contacts([[1, 0, 0]], [[np.nan, 0, 0]], "point", mu=0.5)
    hand = fig_3_8a().hand
    bad = [Contact("point", 0.5, point=[1, 0], normal=[1, 0]),
           Contact("point", 0.5, point=[-1, 0], normal=[0, 0])]
    with pytest.raises(ContactError, match=r"contacts\[1\]") as e:
        hand.grasp(Object(planar=True), bad, [0, 0])
    assert e.value.index == 1


def test_non_finite_points_and_normals_name_the_contact_and_value():
    P = [[1, 0, 0], [-1, 0, 0]]
    with pytest.raises(NonFiniteError, match=r"normals\[1\].*contact 1.*nan") as e:
        Grasp.from_contacts(P, [[1, 0, 0], [np.nan, 0, 0]], "point", mu=0.5)
    assert e.value.index == 1 and np.isnan(e.value.value[0])
    with pytest.raises(NonFiniteError, match=r"points\[0\].*inf") as e:
        Grasp.from_contacts([[np.inf, 0, 0], [-1, 0, 0]], P, "point", mu=0.5)
    assert e.value.index == 0
    hand = fig_3_8a().hand
    for field, bad in (("point", [np.nan, 0.0]), ("normal", [np.inf, 0.0])):
        kw = dict(point=[-1, 0], normal=[-1, 0])
        kw[field] = bad
        cs = [Contact("point", 0.5, point=[1, 0], normal=[1, 0]), Contact("point", 0.5, **kw)]
        with pytest.raises(ValidationError, match=rf"contacts\[1\].*{field}") as e:
            hand.grasp(Object(planar=True), cs, [0, 0])
        assert e.value.index == 1 and not np.all(np.isfinite(e.value.value))


def test_missing_mu_is_an_error_except_for_frictionless_contacts():
    P = [[1, 0, 0], [-1, 0, 0]]
    with pytest.raises(ContactError, match=r"mu\[1\].*needs a friction coefficient") as e:
        Grasp.from_contacts(P, P, "point", mu=[0.5, None])
    assert e.value.index == 1
    assert Grasp.from_contacts(P, P, "frictionless", mu=None).cones[0].mu == 0.0


def test_bad_friction_parameters_name_the_contact():
    P = [[1, 0, 0], [-1, 0, 0]]
    with pytest.raises(ContactError, match=r"mu\[1\]") as e:
        Grasp.from_contacts(P, P, "point", mu=[0.5, -0.2])
    assert e.value.index == 1 and e.value.value == -0.2
    with pytest.raises(ContactError, match=r"gamma\[0\]") as e:
        Grasp.from_contacts(P, P, "soft", mu=0.5)
    assert e.value.index == 0
    hand = fig_3_8a().hand
    cs = [Contact("point", -1.0, point=[1, 0], normal=[1, 0]),
          Contact("point", 0.5, point=[-1, 0], normal=[-1, 0])]
    with pytest.raises(ContactError, match=r"mu\[0\]"):
        hand.grasp(Object(planar=True), cs, [0, 0])
    with pytest.raises(ContactError, match=r"mu"):
        two_finger_planar(mu=-0.5)


def test_contact_point_not_on_the_surface():
    fingers = fig_3_8b().hand.fingers
    cs = [Contact("point", 0.5, point=[0, 1.01, 0]), Contact("point", 0.5, point=[0, -1, 0])]
    with pytest.raises(ContactError, match=r"contacts\[0\].*not on the object") as e:
        Hand(fingers).grasp(Object(Sphere(1.0)), cs, np.zeros(6))
    assert e.value.index == 0 and np.allclose(e.value.value, [0, 1.01, 0])
    cs = [Contact("point", 0.5, point=[0, 1, 0], normal=[0, 1, 0.1]),
          Contact("point", 0.5, point=[0, -1, 0])]
    with pytest.raises(ContactError, match="disagrees with the surface"):
        Hand(fingers).grasp(Object(Sphere(1.0)), cs, np.zeros(6))


def test_mismatched_counts_and_shapes():
    g = fig_3_8a()
    with pytest.raises(ShapeError, match="one contact per finger") as e:
        g.hand.grasp(Object(planar=True), g.contacts[:1], [0, 0])
    assert e.value.argument == "contacts"
    with pytest.raises(ShapeError, match="q"):
        g.hand.grasp(Object(planar=True), g.contacts, [0, 0, 0])
    with pytest.raises(ShapeError, match="normals"):
        Grasp.from_contacts([[1, 0, 0], [0, 1, 0]], [[1, 0, 0]], "point", mu=0.5)
    with pytest.raises(ShapeError, match="V"):
        g.joint_velocity([1.0, 0.0])
    with pytest.raises(ShapeError, match="x"):
        g.joint_torques(np.zeros(3))
    with pytest.raises(ContactError, match="needs a point"):
        g.hand.grasp(Object(planar=True), [Contact("point", 0.5), g.contacts[1]], [0, 0])
    spatial = fig_3_8b().hand
    with pytest.raises(ValidationError, match="planar fingers"):
        spatial.grasp(Object(planar=True), g.contacts, np.zeros(6))
    with pytest.raises(ValidationError, match="Hand"):
        Grasp.from_hand("hand", Object(), [], [0])


def test_fingertip_not_at_the_contact():
    g = fig_3_8a()
    with pytest.raises(ContactError, match="point fingertip of finger 1") as e:
        g.hand.grasp(Object(planar=True), g.contacts, [0.0, 0.2])
    assert e.value.index == 1 and e.value.value == pytest.approx(2 * math.sin(0.1), rel=1e-6)


def test_object_validation():
    with pytest.raises(ValidationError, match="mass"):
        Object(mass=0.0)
    with pytest.raises(ValidationError, match="inertia"):
        Object(inertia=-np.eye(3))
    with pytest.raises(ValidationError, match="pose"):
        Object(planar=True, pose=lie.transform(lie.rot_x(0.3)))
    o = Object(planar=True, pose=[1.0, 2.0, 0.5], inertia=0.2)
    assert np.allclose(o.planar_pose, lie.exp_se2([0, 0, 0.5]) + [[0, 0, 1], [0, 0, 2], [0, 0, 0]])


def test_zero_hand_jacobian_error_names_the_argument_and_the_grasp():
    from gforce.errors import GforceError, ZeroHandJacobian

    e = ZeroHandJacobian("J_h", index=3)
    assert isinstance(e, ValidationError) and isinstance(e, ValueError)
    assert isinstance(e, GforceError) and (e.argument, e.index) == ("J_h", 3)
    assert str(e) == "J_h[3]: hand Jacobian is zero: mu_w (eq. 4.11) divides by sigma_max(J_h)"
    assert "epsilon needs" in str(ZeroHandJacobian("grasp.J_h", "epsilon needs it"))
