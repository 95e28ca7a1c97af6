"""Tests for gforce.quality: task ellipsoids, mu_t, mu_w (closed form and certified), PM,
epsilon.  The certified bracket is checked against an independent brute force (ray-shooting
SOCPs written directly in CVXPY, not through gforce.cones)."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from gforce.cones import ContactModel
from gforce.errors import GforceError, ShapeError, SolverError, ValidationError
from gforce.grasp import Grasp
from gforce.quality import (
    MuWBracket,
    TaskEllipsoid,
    epsilon,
    max_norm_on_ellipsoid,
    mu_t,
    mu_t_batch,
    mu_w,
    mu_w_batch,
    peg_in_hole,
    performance_measure,
    performance_measure_batch,
    planar_peg_in_hole,
    scribing,
)

# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------


def random_grasp(rng, *, planar=None, k=None, models=None, mu=None):
    planar = bool(rng.random() < 0.4) if planar is None else planar
    dim = 2 if planar else 3
    k = int(rng.integers(3, 5) if planar else rng.integers(3, 6)) if k is None else k
    P = rng.normal(size=(k, dim))
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    N = P + 0.25 * rng.normal(size=P.shape)
    if models is None:
        pool = ["point", "frictionless"] if planar else ["point", "point", "soft", "frictionless"]
        models = [pool[i] for i in rng.integers(0, len(pool), size=k)]
    mu = float(rng.uniform(0.3, 1.0)) if mu is None else mu
    return Grasp.from_contacts(P, N, models, mu=mu, gamma=0.2, planar=planar,
                               elliptic=bool(rng.random() < 0.5))


def random_task(rng, d, centre=False, space="wrench"):
    U = np.linalg.qr(rng.normal(size=(d, d)))[0]
    c = 0.05 * rng.normal(size=d) if centre else None
    return TaskEllipsoid.from_axes(U, rng.uniform(0.5, 2.0, size=d), c, space=space)


class RayShooter:
    """rho(u) = max {t : G x = c + t A u, x in K, |x| <= 1}, in CVXPY (built once)."""

    def __init__(self, grasp: Grasp, task: TaskEllipsoid, norm: str = "l2"):
        n = grasp.n
        self.x = cp.Variable(n)
        self.t = cp.Variable()
        self.u = cp.Parameter(grasp.d)
        cons = [grasp.G @ self.x == task.centre + self.t * (task.A @ self.u)]
        offs = grasp.offsets
        fns = []
        for i, c in enumerate(grasp.cones):
            xi = self.x[offs[i]:offs[i + 1]]
            m = c.model
            if m in (ContactModel.FRICTIONLESS, ContactModel.PLANAR_FRICTIONLESS):
                cons.append(xi[0] >= 0)
                fns.append(xi[0])
            elif m is ContactModel.PLANAR_POINT_WITH_FRICTION:
                cons.append(cp.abs(xi[0]) <= c.mu * xi[1])
                fns.append(xi[1])
            elif m is ContactModel.POINT_WITH_FRICTION:
                cons.append(cp.norm(xi[:2]) <= c.mu * xi[2])
                fns.append(xi[2])
            elif c.elliptic:
                cons.append(cp.norm(cp.hstack([xi[:2] / c.mu, xi[3:] / c.gamma])) <= xi[2])
                fns.append(xi[2])
            else:
                cons += [cp.norm(xi[:2]) <= c.mu * xi[2], cp.abs(xi[3]) <= c.gamma * xi[2]]
                fns.append(xi[2])
        if norm == "l2":
            cons.append(cp.norm(self.x) <= 1)
        elif norm == "l1":
            cons.append(sum(fns) <= 1)
        else:
            cons += [f <= 1 for f in fns]
        self.prob = cp.Problem(cp.Maximize(self.t), cons)

    def __call__(self, u: np.ndarray) -> float:
        self.u.value = u / np.linalg.norm(u)
        self.prob.solve(solver=cp.CLARABEL)
        assert self.prob.status == cp.OPTIMAL, self.prob.status
        return float(self.t.value)


# ---------------------------------------------------------------------------
# task ellipsoids
# ---------------------------------------------------------------------------


def test_task_ellipsoid_structure_and_geometry():
    rng = np.random.default_rng(0)
    U = np.linalg.qr(rng.normal(size=(6, 6)))[0]
    w = np.array([1.0, 2, 3, 4, 5, 6])
    e = TaskEllipsoid.from_axes(U, w, centre=np.arange(6.0))
    np.testing.assert_allclose(e.A, U @ np.diag(w) @ U.T, atol=1e-12)
    np.testing.assert_allclose(e.weights, w)
    y = e.boundary(U[:, 2], scale=2.0)
    assert e.scale_of(y) == pytest.approx(2.0)
    assert e.contains(y, 2.0) and not e.contains(y, 1.99)
    assert e.support(U[:, 5]) == pytest.approx(U[:, 5] @ e.centre + 6.0)


@pytest.mark.parametrize("A, what", [
    (np.array([[1.0, 0.2], [0.0, 1.0]]), "symmetric"),
    (np.diag([1.0, 0.0]), "positive definite"),
    (np.diag([1.0, -2.0]), "positive definite"),
])
def test_task_ellipsoid_rejects_bad_structure_matrix(A, what):
    with pytest.raises(ValidationError, match=what) as info:
        TaskEllipsoid(A)
    assert info.value.argument == "A"


def test_task_ellipsoid_bad_inputs():
    with pytest.raises(ShapeError):
        TaskEllipsoid(np.ones((2, 3)))
    with pytest.raises(ShapeError):
        TaskEllipsoid(np.eye(3), centre=[0.0, 1.0])
    with pytest.raises(ValidationError, match="orthonormal"):
        TaskEllipsoid.from_axes([[1.0, 1.0], [0.0, 1.0]], [1.0, 1.0])
    with pytest.raises(ValidationError) as info:
        TaskEllipsoid.from_axes(np.eye(3), [1.0, 0.0, 2.0])
    assert info.value.index == 1
    with pytest.raises(GforceError):
        TaskEllipsoid(np.array([[1.0, np.nan], [np.nan, 1.0]]))
    g = Grasp.from_contacts([[1, 0], [-1, 0]], [[1, 0], [-1, 0]], "point", 0.5, planar=True)
    tw = TaskEllipsoid(np.eye(3), space="twist")
    with pytest.raises(ValidationError, match="swapped"):
        mu_w(g, tw)
    with pytest.raises(ShapeError):
        mu_w(g, TaskEllipsoid(np.eye(6)))


def test_named_tasks_follow_the_thesis():
    w, t = planar_peg_in_hole()
    np.testing.assert_allclose(np.diag(w.A), [4, 5, 2])
    np.testing.assert_allclose(np.diag(t.A), [0.8, 0.7, 0.02])
    # Delta = K^{-1} Sigma with K = diag(5, 7, 100) (eq. 4.16), rounded as printed
    np.testing.assert_allclose(np.diag(t.A), np.diag(w.A) / [5, 7, 100], atol=0.015)
    r = [6.0, 5, 4, 3, 2, 1]
    wr, tw = peg_in_hole(r, [1, 6, 2, 1, 3, 1], c1=2.0, c2=0.5)
    # eq. 4.1: (f_y + c1)^2 / r1^2 + tau_z^2 / r2^2 + tau_x^2/r3^2 + (f_z - c2)^2/r4^2 + ...
    np.testing.assert_allclose(np.diag(wr.A), [2, 6, 3, 4, 1, 5])
    np.testing.assert_allclose(wr.centre, [0, -2.0, 0.5, 0, 0, 0])
    assert wr.space == "wrench" and tw.space == "twist"
    ws, _ = scribing([5, 1, 1, 1, 1, 1], [1, 1, 1, 1, 4, 4], c=1.0)
    np.testing.assert_allclose(ws.centre, [-1.0, 0, 0, 0, 0, 0])


# ---------------------------------------------------------------------------
# closed forms (Prop. 4.1)
# ---------------------------------------------------------------------------


def test_closed_forms_match_eqs_4_12_and_4_13():
    rng = np.random.default_rng(1)
    for _ in range(20):
        g = random_grasp(rng, planar=False, models=["point"] * 4, k=4)
        J = rng.normal(size=(g.n, g.n + 2))
        gr = g.with_hand_jacobian(J)
        wt = random_task(rng, 6)
        tt = random_task(rng, 6, space="twist")
        B, A, G = tt.A, wt.A, g.G
        S = B.T @ G @ np.linalg.inv(J @ J.T) @ G.T @ B
        ref_t = np.linalg.eigvalsh(S).max() ** -0.5
        ref_w = np.linalg.eigvalsh(A.T @ np.linalg.inv(G @ G.T) @ A).max() ** -0.5 \
            / np.linalg.norm(J, 2)
        mt, mw = mu_t(gr, tt), mu_w(gr, wt)
        assert mt.value == pytest.approx(ref_t, rel=1e-9)
        assert mw.value == pytest.approx(ref_w, rel=1e-9)
        # beta_i = delta_i^{-1} <G^T U_i, (J J^T)^{-1} G^T U_i>^{-1/2}
        Ui, di = tt.directions, tt.weights
        beta = [(GtU @ np.linalg.solve(J @ J.T, GtU)) ** -0.5 / di[i]
                for i, GtU in enumerate((G.T @ Ui).T)]
        np.testing.assert_allclose(mt.per_direction, beta, rtol=1e-9)
        assert np.all(mt.per_direction >= mt.value * (1 - 1e-12))
        assert float(mt) == mt.value


def test_batched_closed_forms_equal_single():
    rng = np.random.default_rng(2)
    grasps = [random_grasp(rng, planar=False, models=["point"] * 4, k=4) for _ in range(30)]
    Gs = np.stack([g.G for g in grasps])
    fingers = np.zeros((30, 12, 12))                  # four 3-joint fingers (eq. 3.48)
    for f in range(4):
        fingers[:, 3 * f:3 * f + 3, 3 * f:3 * f + 3] = rng.normal(size=(30, 3, 3))
    uneven = np.zeros((30, 12, 12))                   # fingers of 2, 4 and 6 joints
    for a, b in ((0, 2), (2, 6), (6, 12)):
        uneven[:, a:b, a:b] = rng.normal(size=(30, b - a, b - a))
    for J in (rng.normal(size=(30, 12, 12)), rng.normal(size=(30, 12, 14)), fingers, uneven,
              None):
        wt, tt = random_task(rng, 6), random_task(rng, 6, space="twist")
        mt_b, mw_b, pm_b = performance_measure_batch(Gs, J, wt, tt, gamma=0.3)
        for i, g in enumerate(grasps):
            gi = g if J is None else g.with_hand_jacobian(J[i])
            pm = performance_measure(gi, wt, tt, 0.3)
            assert mt_b[i] == pytest.approx(pm.mu_t, rel=1e-10)
            assert mw_b[i] == pytest.approx(pm.mu_w_lower, rel=1e-10)
            assert pm_b[i] == pytest.approx(pm.value, rel=1e-10)
    # a task with a centre falls back to the exact per-grasp formula
    wc = random_task(rng, 6, centre=True)
    np.testing.assert_allclose(mu_w_batch(Gs, None, wc),
                               [mu_w(g, wc).value for g in grasps], rtol=1e-10)
    tc = random_task(rng, 6, centre=True, space="twist")
    np.testing.assert_allclose(mu_t_batch(Gs, None, tc),
                               [mu_t(g, tc).value for g in grasps], rtol=1e-10)


def test_batched_closed_forms_degenerate_finger_blocks():
    """Repeated singular values (scaled rotations), a singular finger, chunk boundaries."""
    from gforce import quality as q

    rng = np.random.default_rng(21)
    grasps = [random_grasp(rng, planar=False, models=["point"] * 4, k=4) for _ in range(12)]
    N = q._CHUNK + 7                                  # more than one chunk
    idx = rng.integers(0, 12, size=N)
    Gs = np.stack([grasps[i].G for i in idx])
    J = np.zeros((N, 12, 12))
    for f in range(4):                                # blocks 2 R: sigma = (2, 2, 2)
        J[:, 3 * f:3 * f + 3, 3 * f:3 * f + 3] = 2.0 * np.linalg.qr(
            rng.normal(size=(N, 3, 3)))[0]
    J[5, 0:3, 0:3] = np.diag([1.0, 1.0, 0.0])         # a singular finger: pseudo-inverse path
    wt, tt = random_task(rng, 6), TaskEllipsoid(np.eye(6), space="twist")
    mt, mw, _ = performance_measure_batch(Gs, J, wt, tt)
    for i in list(range(8)) + [N - 3, N - 1]:
        gi = grasps[idx[i]].with_hand_jacobian(J[i])
        assert mt[i] == pytest.approx(mu_t(gi, tt).value, rel=1e-10, abs=1e-300)
        assert mw[i] == pytest.approx(mu_w(gi, wt).value, rel=1e-10)
    assert mt[5] == pytest.approx(mu_t(grasps[idx[5]].with_hand_jacobian(J[5]), tt).value,
                                  rel=1e-10, abs=1e-14)


def test_extreme_eigenvalue_kernel_matches_lapack():
    from gforce.quality import _eig_extreme

    rng = np.random.default_rng(22)
    mats = []
    for p in (2, 3, 6, 12):
        X = rng.normal(size=(300, p, p + 3))
        mats.append(X @ np.swapaxes(X, 1, 2))               # random SPD
        Q = np.linalg.qr(rng.normal(size=(300, p, p)))[0]
        lam = np.sort(rng.choice([0.0, 1e-9, 1.0, 1.0, 3.0, 3.0], size=(300, p)), axis=1)
        mats.append((Q * lam[:, None, :]) @ np.swapaxes(Q, 1, 2))   # repeated, singular
        mats.append(np.tile(np.diag(np.linspace(1, 2, p)), (5, 1, 1)))  # already diagonal
        mats.append(np.tile(np.eye(p), (5, 1, 1)))
    for S in mats:
        ref = np.linalg.eigvalsh(S)
        scale = np.linalg.norm(S, axis=(1, 2))
        for largest, col in ((True, -1), (False, 0)):
            got = _eig_extreme(S, largest)
            assert np.all(np.abs(got - ref[:, col]) <= 1e-13 * scale + 1e-300)


def test_max_norm_on_ellipsoid_against_sampling():
    rng = np.random.default_rng(3)
    for trial in range(30):
        p, q = rng.integers(2, 6, size=2)
        M = rng.normal(size=(p, q))
        if trial % 3 == 0:                       # a repeated top singular value (hard case)
            U, s, Vt = np.linalg.svd(M, full_matrices=False)
            s[:2] = s[0]
            M = (U * s) @ Vt
        m0 = rng.normal(size=p) * (0 if trial % 5 == 0 else 1)
        X = rng.normal(size=(20000, q))
        X /= np.linalg.norm(X, axis=1, keepdims=True)
        sampled = np.linalg.norm(m0 + X @ M.T, axis=1).max()
        exact = max_norm_on_ellipsoid(m0, M)
        assert sampled <= exact * (1 + 1e-9)
        assert exact <= sampled * 1.02


def test_dual_relation_of_section_4_2_2():
    """Unit task balls, fixed G: mu_t ~ sigma_min(J_h), mu_w ~ 1/sigma_max(J_h)."""
    rng = np.random.default_rng(4)
    g = random_grasp(rng, planar=False, models=["point"] * 4, k=4, mu=0.8)
    unit_w, unit_t = TaskEllipsoid(np.eye(6)), TaskEllipsoid(np.eye(6))
    R = np.linalg.qr(rng.normal(size=(12, 12)))[0]
    base_t = mu_t(g, unit_t).value
    base_w = mu_w(g, unit_w).value
    base_c = mu_w(g, unit_w, cones=True, rtol=1e-3)
    for s in (0.5, 2.0, 7.0):
        gj = g.with_hand_jacobian(s * R)
        assert mu_t(gj, unit_t).value == pytest.approx(s * base_t, rel=1e-9)
        assert mu_w(gj, unit_w).value == pytest.approx(base_w / s, rel=1e-9)
        bc = mu_w(gj, unit_w, cones=True, rtol=1e-3)
        assert bc.lower == pytest.approx(base_c.lower / s, rel=1e-9)
        assert bc.upper == pytest.approx(base_c.upper / s, rel=1e-9)
    # holding J_h and varying G: mu_w ~ sigma_min(G), mu_t ~ 1/sigma_max(G)
    Gs = Grasp(3.0 * g.G, g.J_h, g.cones, g.planar, g.positions, g.rotations)
    assert mu_w(Gs, unit_w).value == pytest.approx(3.0 * base_w, rel=1e-9)
    assert mu_t(Gs, unit_t).value == pytest.approx(base_t / 3.0, rel=1e-9)


def test_mu_t_rank_deficient_hand_jacobian():
    g = Grasp.from_contacts([[1, 0], [-1, 0]], [[1, 0], [-1, 0]], "point", 0.5, planar=True)
    tw = TaskEllipsoid(np.eye(3), space="twist")
    flat = g.with_hand_jacobian(np.diag([1.0, 1.0, 1.0, 0.0]))
    assert mu_t(flat, tw).value == 0.0
    # a twist ellipsoid with a centre: exact, never above the centred value
    tc = TaskEllipsoid(np.eye(3), centre=[0.1, 0.0, 0.0], space="twist")
    assert 0 < mu_t(g, tc).value < mu_t(g, tw).value


# ---------------------------------------------------------------------------
# the certified bracket (eq. 4.11 with the real cones)
# ---------------------------------------------------------------------------


def test_bracket_contains_brute_force_reference_on_random_grasps():
    rng = np.random.default_rng(5)
    n_closure = 0
    trial = 0
    while n_closure < 50:
        trial += 1
        g = random_grasp(rng)
        task = random_task(rng, g.d, centre=bool(rng.random() < 0.3))
        b = mu_w(g, task, cones=True, rtol=1e-2)
        assert isinstance(b, MuWBracket)
        b.check(g, task)
        assert 0 <= b.lower <= b.upper
        closed = mu_w(g, task).value
        assert b.upper <= closed * (1 + 1e-9) + 1e-12          # cones only shrink W
        if not b.force_closure:
            assert b.lower == b.upper == 0.0
            continue
        n_closure += 1
        assert b.upper - b.lower <= 1e-2 * b.upper
        ray = RayShooter(g, task)
        U = rng.normal(size=(40 if g.d == 6 else 120, g.d))
        rhos = [ray(u) for u in U]
        # the ray along the worst direction leaves W' through the certificate's hyperplane
        rho_w = ray(b.worst_direction)
        ref = min(min(rhos), rho_w)
        assert b.lower <= ref * (1 + 1e-6), (b.lower, ref)   # every ray bounds mu_w above
        assert ref <= b.upper * (1 + 1e-6), (ref, b.upper)
    assert trial < 200


def test_bracket_without_cones_reproduces_eq_4_13():
    rng = np.random.default_rng(6)
    for planar in (True, False):
        for centre in (False, True):
            g = random_grasp(rng, planar=planar)
            J = rng.normal(size=(g.n, g.n))
            g = g.with_hand_jacobian(J)
            task = random_task(rng, g.d, centre=centre)
            b = mu_w(g, task, cones="free", rtol=3e-3)
            closed = mu_w(g, task).value
            assert b.lower <= closed * (1 + 1e-9)
            assert closed <= b.upper * (1 + 1e-9)


def test_mu_w_non_decreasing_in_mu():
    rng = np.random.default_rng(7)
    for planar in (True, False):
        P = rng.normal(size=(4, 3 - planar))
        P /= np.linalg.norm(P, axis=1, keepdims=True)
        task = random_task(rng, 3 if planar else 6)
        prev = None
        for mu in (0.2, 0.4, 0.8, 1.6):
            g = Grasp.from_contacts(P, P, "point", mu=mu, planar=planar)
            b = mu_w(g, task, cones=True, rtol=1e-3)
            if prev is not None:
                assert prev.lower <= b.upper * (1 + 1e-12)
            prev = b


def test_without_force_closure_mu_w_is_zero_with_certificate():
    g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "frictionless")
    task = TaskEllipsoid(np.eye(6))
    b = mu_w(g, task, cones=True)
    assert (b.lower, b.upper, b.force_closure) == (0.0, 0.0, False)
    assert not g.is_force_closure()
    # the certificate separates: no admissible force pushes along it
    y = b.certificate
    assert np.linalg.norm(y) == pytest.approx(1.0)
    assert b.certificate_gap <= 1e-9
    # a closure grasp whose task centre (e.g. gravity) it cannot resist
    g2 = Grasp.from_contacts([[1, 0], [-1, 0]], [[1, 0], [-1, 0]], "point", 0.5, planar=True)
    assert g2.is_force_closure()
    far = TaskEllipsoid(np.eye(3), centre=[0.0, 5.0, 0.0])
    b2 = mu_w(g2, far, cones=True)
    assert not b2.force_closure and b2.upper == 0.0
    ray = RayShooter(g2, TaskEllipsoid(np.eye(3)))
    # the separating direction: nothing in W reaches the centre's side
    assert float(b2.certificate @ far.centre) > 0
    assert ray(b2.certificate) <= float(b2.certificate @ far.centre) + 1e-6


def test_soft_fingers_and_mu_zero_point_contacts():
    rng = np.random.default_rng(8)
    P = rng.normal(size=(3, 3))
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    task = TaskEllipsoid(np.eye(6))
    soft = Grasp.from_contacts(P, P, "soft", mu=0.6, gamma=0.3)
    point = Grasp.from_contacts(P, P, "point", mu=0.6)
    bs = mu_w(soft, task, cones=True, rtol=1e-3)
    bp = mu_w(point, task, cones=True, rtol=1e-3)
    assert bs.force_closure and bs.lower > 0
    assert bp.lower <= bs.upper                 # a soft finger transmits more
    # mu = 0 point contacts are frictionless contacts
    P7 = rng.normal(size=(8, 3))
    P7 /= np.linalg.norm(P7, axis=1, keepdims=True)
    a = mu_w(Grasp.from_contacts(P7, P7, "point", mu=0.0), task, cones=True, rtol=1e-3)
    f = mu_w(Grasp.from_contacts(P7, P7, "frictionless"), task, cones=True, rtol=1e-3)
    assert a.lower <= f.upper and f.lower <= a.upper


def test_bad_arguments():
    g = Grasp.from_contacts([[1, 0], [-1, 0]], [[1, 0], [-1, 0]], "point", 0.5, planar=True)
    w, t = TaskEllipsoid(np.eye(3)), TaskEllipsoid(np.eye(3))
    for gamma in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValidationError, match="gamma"):
            performance_measure(g, w, t, gamma)
    with pytest.raises(ValidationError, match="rtol"):
        mu_w(g, w, cones=True, rtol=0.0)
    with pytest.raises(ValidationError, match="cones"):
        mu_w(g, w, cones="yes")
    with pytest.raises(ValidationError):
        mu_w(g.with_hand_jacobian(np.zeros((4, 4))), w)


def test_performance_measure_closed_and_certified():
    rng = np.random.default_rng(9)
    g = random_grasp(rng, planar=False, models=["point"] * 4, k=4, mu=1.0)
    wt, tt = random_task(rng, 6), random_task(rng, 6, space="twist")
    pm = performance_measure(g, wt, tt, 0.5)
    assert pm.value == pytest.approx(np.sqrt(pm.mu_t * pm.mu_w_lower))
    pc = performance_measure(g, wt, tt, 0.5, cones=True, rtol=1e-3)
    assert pc.certified and pc.lower <= pc.value <= pc.upper <= pm.value * (1 + 1e-9)
    assert performance_measure(g, wt, tt, 1.0).value == pytest.approx(pm.mu_t)
    assert performance_measure(g, wt, tt, 0.0).value == pytest.approx(pm.mu_w_lower)


# ---------------------------------------------------------------------------
# epsilon metric
# ---------------------------------------------------------------------------


def test_epsilon_pyramid_converges_to_exact_from_below():
    rng = np.random.default_rng(10)
    done = 0
    while done < 6:
        P = rng.normal(size=(4, 3))
        P /= np.linalg.norm(P, axis=1, keepdims=True)
        g = Grasp.from_contacts(P, P, "point", mu=0.6)
        ex = epsilon(g, "L1", "exact", rtol=1e-4)
        if not ex.force_closure:
            continue
        done += 1
        errs = []
        for e in (4, 8, 16):
            p = epsilon(g, "L1", "pyramid", edges=e)
            assert p.value <= ex.upper * (1 + 1e-9)
            errs.append((ex.upper - p.value) / ex.upper)
        assert errs[2] <= errs[0] + 1e-9 and errs[2] < 0.1
        # independent check of the exact value: the ray along the thinnest direction
        ray = RayShooter(g, TaskEllipsoid(np.eye(6)), norm="l1")
        rho = ray(ex.worst_direction)
        assert ex.lower * (1 - 1e-6) <= rho <= ex.upper * (1 + 1e-6)
        exi = epsilon(g, "Linf", "exact", rtol=1e-3)
        pi = epsilon(g, "Linf", "pyramid", edges=4)
        assert pi.value <= exi.upper * (1 + 1e-9) and exi.lower >= ex.lower


def test_epsilon_polyhedral_cones_agree():
    """Planar and frictionless cones are polyhedral: the pyramid is exact."""
    rng = np.random.default_rng(11)
    P = rng.normal(size=(4, 2))
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    g = Grasp.from_contacts(P, P, "point", mu=0.5, planar=True)
    for nm in ("L1", "Linf"):
        ex = epsilon(g, nm, "exact", rtol=1e-6)
        py = epsilon(g, nm, "pyramid")
        assert ex.lower * (1 - 1e-9) <= py.value <= ex.upper * (1 + 1e-9)


def test_epsilon_degenerate_wrench_spaces():
    g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.3)
    for cones in ("pyramid", "exact"):
        e = epsilon(g, "L1", cones)
        assert e.value == 0.0 and not e.force_closure
    flat = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "frictionless")
    e = epsilon(flat, "Linf", "pyramid")
    assert (e.value, e.force_closure, e.full_dimensional) == (0.0, False, False)
    with pytest.raises(ValidationError, match="edges"):
        epsilon(g, "L1", "pyramid", edges=2)
    with pytest.raises(ValidationError, match="norm"):
        epsilon(g, "L2")
    with pytest.raises(ValidationError, match="max_points"):
        epsilon(Grasp.from_contacts(np.eye(3), np.eye(3), "point", mu=0.5), "Linf", "pyramid",
                edges=64, max_points=1000)


# ---------------------------------------------------------------------------
# qhull robustness: degenerate wrench spaces never crash
# ---------------------------------------------------------------------------


def degenerate_grasps():
    """Grasps whose wrench-space point sets are degenerate for qhull."""
    E = np.eye(3)
    cube = np.vstack([E, -E])
    out = {
        # polyhedral W with exact coplanarities and symmetry (frictionless cube faces)
        "cube_frictionless": Grasp.from_contacts(
            np.vstack([cube, cube + 0.3 * np.roll(cube, 1, axis=1),
                       cube - 0.3 * np.roll(cube, 1, axis=1)]),
            np.vstack([cube, cube, cube]), "frictionless"),
        # all contacts in one plane, normals in it: a 3-D wrench space in R^6
        "coplanar": Grasp.from_contacts(
            [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]],
            [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], "frictionless"),
        # duplicated contacts: repeated columns of G
        "duplicated": Grasp.from_contacts(
            [[1, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, -1, 0]],
            [[1, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, -1, 0]],
            "point", mu=0.5),
        # two antipodal contacts: rank 5 (no moment about their line)
        "antipodal": Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]],
                                         [[1, 0, 0], [-1, 0, 0]], "point", mu=0.5),
        # almost no friction: nearly flat cones
        "tiny_mu": Grasp.from_contacts(cube, cube, "point", mu=1e-7),
        # planar: frictionless square (polyhedral, symmetric) and nearly collinear contacts
        "planar_square": Grasp.from_contacts(
            [[1, 0.3], [-1, -0.3], [0.3, 1], [-0.3, -1], [1, -0.3], [-1, 0.3]],
            [[1, 0], [-1, 0], [0, 1], [0, -1], [1, 0], [-1, 0]], "frictionless",
            planar=True),
        "planar_collinear": Grasp.from_contacts(
            [[-1, 0], [0, 1e-9], [1, 0]], [[-1, 0], [0, 1], [1, 0]], "point", mu=0.4,
            planar=True),
        "planar_duplicated": Grasp.from_contacts(
            [[1, 0], [1, 0], [-1, 0], [-1, 0]], [[1, 0], [1, 0], [-1, 0], [-1, 0]],
            "point", mu=0.6, planar=True),
    }
    return out


def check_degenerate(name, g):
    d = g.d
    tasks = [TaskEllipsoid(np.eye(d)), TaskEllipsoid.from_axes(np.eye(d), np.linspace(0.5, 2, d),
                                                               0.01 * np.ones(d))]
    for task in tasks:
        for cones in (True, "free"):
            try:
                b = mu_w(g, task, cones=cones, rtol=1e-2, max_evals=100)
            except SolverError as exc:                # documented: the evaluation budget
                lo, up = exc.status
                assert 0 <= lo <= up, name
                continue
            assert np.isfinite(b.lower) and np.isfinite(b.upper), name
            assert 0 <= b.lower <= b.upper, (name, b.lower, b.upper)
            if not b.force_closure:
                assert b.lower == b.upper == 0.0, name
            else:
                assert b.upper - b.lower <= 1e-2 * b.upper * (1 + 1e-9), name
    for nm in ("L1", "Linf"):
        for cones in ("pyramid", "exact"):
            try:
                e = epsilon(g, nm, cones, edges=4, rtol=0.05)
            except GforceError:
                continue
            assert np.isfinite(e.value) and 0 <= e.lower <= e.value <= e.upper, (name, e)
            if not e.full_dimensional or not e.force_closure:
                assert e.value == 0.0, (name, e)
            assert e.worst_direction.shape == (d,)


#: the most adversarial sets (exact coplanarities of polyhedral pieces, repeated columns)
#: run in the child interpreter of test_degenerate_hulls_in_a_subprocess
IN_SUBPROCESS = ("cube_frictionless", "duplicated", "tiny_mu")


@pytest.mark.parametrize("name", sorted(degenerate_grasps()))
def test_degenerate_hulls_never_crash(name):
    g = degenerate_grasps()[name]
    if name not in IN_SUBPROCESS:
        check_degenerate(name, g)
    if name in ("coplanar", "antipodal"):
        assert not mu_w(g, TaskEllipsoid(np.eye(6)), cones=True).force_closure
        e = epsilon(g, "L1", "pyramid")
        assert (e.value, e.force_closure, e.full_dimensional) == (0.0, False, False)
    if name in ("cube_frictionless", "duplicated", "planar_square"):      # force closure
        assert g.is_force_closure().is_closure
        b = mu_w(g, TaskEllipsoid(np.eye(g.d)), cones=True, rtol=0.2, max_evals=200)
        assert b.force_closure
        b.check(g, TaskEllipsoid(np.eye(g.d)))


def test_safe_hull_on_degenerate_point_sets():
    """The guarded qhull call returns a hull or None, never raises, on hostile input."""
    from gforce.quality import _hull_epsilon, _safe_hull

    rng = np.random.default_rng(23)
    cube = np.array(np.meshgrid(*[[-1.0, 1.0]] * 3)).reshape(3, -1).T
    sets = {
        "coplanar": np.column_stack([rng.normal(size=(40, 2)), np.zeros(40)]),
        "duplicates": np.repeat(cube, 5, axis=0),
        "collinear": np.outer(np.linspace(-1, 1, 30), [1.0, 2.0, 3.0]) + 1e-13 * rng.normal(
            size=(30, 3)),
        "cube_and_faces": np.vstack([cube, 0.5 * cube, np.eye(3), -np.eye(3)]),
        "flat6": np.column_stack([rng.normal(size=(50, 5)), np.zeros(50)]),
        "too_few": rng.normal(size=(3, 3)),
        "nan": np.full((10, 3), np.nan),
    }
    for name, P in sets.items():
        h = _safe_hull(P, rng)
        if h is not None:
            assert np.all(np.isfinite(h.equations)), name
        eps, closure, full, direction = _hull_epsilon(P, P.shape[1])
        assert np.isfinite(eps) and eps >= 0 and direction.shape == (P.shape[1],), name
        if name in ("coplanar", "collinear", "flat6", "too_few", "nan"):
            assert (eps, closure, full) == (0.0, False, False), name
    eps, closure, full, _ = _hull_epsilon(np.vstack([cube, 0.5 * cube]), 3)
    assert closure and full and eps == pytest.approx(1.0)


def test_degenerate_hulls_in_a_subprocess():
    """A hard qhull abort (as seen once, exit code 7) would kill pytest: run the most
    adversarial cases in a child interpreter and require a clean exit."""
    import subprocess
    import sys

    code = (
        "import numpy as np\n"
        "import tests.test_quality as t\n"
        "for name, g in sorted(t.degenerate_grasps().items()):\n"
        "    if name in t.IN_SUBPROCESS:\n"
        "        t.check_degenerate(name, g)\n"
        "rng = np.random.default_rng(5)\n"
        "from gforce.quality import mu_w, epsilon, TaskEllipsoid\n"
        "from gforce.grasp import Grasp\n"
        "for k in range(3):\n"   # frictionless grasps on a cube's faces: exact coplanarities
        "    P = np.round(rng.uniform(-1, 1, size=(7 + k, 3)), 1)\n"
        "    i = rng.integers(0, 3, size=P.shape[0])\n"
        "    s = rng.choice([-1.0, 1.0], size=P.shape[0])\n"
        "    P[np.arange(P.shape[0]), i] = s\n"
        "    N = np.zeros_like(P); N[np.arange(P.shape[0]), i] = s\n"
        "    g = Grasp.from_contacts(P, N, 'frictionless')\n"
        "    t.check_degenerate('cube%d' % k, g)\n"
        "print('clean')\n"
    )
    import pathlib
    root = pathlib.Path(__file__).resolve().parents[1]
    r = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True,
                       timeout=240)
    assert r.returncode == 0, (r.returncode, r.stdout[-2000:], r.stderr[-4000:])
    assert "clean" in r.stdout


# ---------------------------------------------------------------------------
# polyhedral, symmetric wrench spaces: the SDP lower bound and the time budget
# ---------------------------------------------------------------------------


def symmetric_polyhedral_grasps():
    """Polyhedral-cone grasps whose inscribed ball touches W' on large symmetric sets."""
    th = 2 * np.pi * np.arange(3) / 3
    D = np.column_stack([np.cos(th), np.sin(th)])
    normals7 = [[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [1, 0, 0]]
    return {
        # 18 frictionless contacts, 3 per cube face: f is constant on the pure-moment
        # 2-sphere, where the old inner polytope stalled ([0.414, 0.424] after 800 evals)
        "cube18": degenerate_grasps()["cube_frictionless"],
        # 7 frictionless contacts on the cube's faces (the minimum for spatial closure)
        "cube7": Grasp.from_contacts(
            [[1.0, 0.5, 0.0], [-1.0, 0.0, 0.0], [0.5, 1.0, 0.0], [-0.5, -1.0, 0.5],
             [-0.5, -0.5, 1.0], [0.5, 0.0, -1.0], [1.0, -0.5, -0.5]], normals7, "frictionless"),
        "planar_square": degenerate_grasps()["planar_square"],
        # three fingers with friction at 120 degrees on a disc (planar: polyhedral cones)
        "disc3": Grasp.from_contacts(D, D, "point", mu=0.4, planar=True),
    }


@pytest.mark.parametrize("name", sorted(symmetric_polyhedral_grasps()))
def test_symmetric_polyhedral_grasps_reach_rtol_quickly(name):
    g = symmetric_polyhedral_grasps()[name]
    rng = np.random.default_rng(30)
    for task in (TaskEllipsoid(np.eye(g.d)),
                 TaskEllipsoid.from_axes(np.eye(g.d), np.linspace(0.5, 2.0, g.d))):
        b = mu_w(g, task, cones=True, rtol=1e-2, max_evals=200)
        assert b.force_closure and b.upper - b.lower <= 1e-2 * b.upper
        assert b.n_solves <= 100, b.n_solves
        assert b.elapsed < 2.0
        b.check(g, task)
        ray = RayShooter(g, task)
        U = rng.normal(size=(20, g.d))
        ref = min(min(ray(u) for u in U), ray(b.worst_direction))
        assert b.lower <= ref * (1 + 1e-6) and ref <= b.upper * (1 + 1e-6), (b, ref)


def test_cube18_bracket_is_tight_around_the_known_value():
    """f = 0.3 sqrt(2) on every pure moment of unit length (by symmetry and by hand)."""
    g = symmetric_polyhedral_grasps()["cube18"]
    b = mu_w(g, TaskEllipsoid(np.eye(6)), cones=True, rtol=1e-2)
    exact = 0.3 * np.sqrt(2.0)
    assert b.lower <= exact * (1 + 1e-12) and exact <= b.upper * (1 + 1e-12)
    assert b.upper - b.lower <= 1e-6 * b.upper          # the SDP bound is exact here
    assert b.n_facets == 0                              # no qhull call at all


def test_sdp_lower_bound_below_brute_force_on_random_polyhedral_grasps():
    from gforce.quality import _dnn_lower, _ReachableSet

    rng = np.random.default_rng(31)
    done = 0
    while done < 6:
        planar = done % 2 == 0
        k = int(rng.integers(3, 5)) if planar else int(rng.integers(7, 11))
        g = random_grasp(rng, planar=planar, k=k,
                         models=None if planar else ["frictionless"] * k)
        if not g.is_force_closure().is_closure:
            continue
        done += 1
        task = random_task(rng, g.d)
        res = _dnn_lower(_ReachableSet(g, "l2"), np.linalg.inv(task.A))
        assert res is not None
        ray = RayShooter(g, task)
        U = rng.normal(size=(60, g.d))
        b = mu_w(g, task, cones=True, rtol=1e-3)
        ref = min(min(ray(u) for u in U), ray(b.worst_direction))
        assert res[0] <= ref * (1 + 1e-6), (res[0], ref)
        assert res[0] >= 0.98 * ref          # and it is tight on these grasps


def test_time_budget_raises_with_a_certified_bracket():
    th = 2 * np.pi * np.arange(3) / 3
    P = np.column_stack([np.cos(th), np.sin(th), np.zeros(3)])
    g = Grasp.from_contacts(P, P, "soft", mu=0.5, gamma=0.2)     # second-order cones: no SDP
    task = TaskEllipsoid(np.eye(6))
    with pytest.raises(SolverError, match="max_time") as info:
        mu_w(g, task, cones=True, rtol=1e-3, max_time=0.05)
    lo, up = info.value.status
    assert 0 < lo <= up
    ray = RayShooter(g, task)
    rng = np.random.default_rng(32)
    ref = min(ray(u) for u in rng.normal(size=(30, 6)))
    assert lo <= ref * (1 + 1e-6)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValidationError, match="max_time"):
            mu_w(g, task, cones=True, max_time=bad)
