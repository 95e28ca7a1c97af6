"""Shared fixtures of the gforce.quality tests: random grasps and tasks, an independent
brute force (ray-shooting SOCPs written directly in CVXPY, not through gforce.cones), and
the degenerate and symmetric grasps that stress qhull and the certified bracket."""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from gforce.cones import ContactModel
from gforce.errors import GforceError, SolverError
from gforce.grasp import Grasp
from gforce.quality import TaskEllipsoid, epsilon, mu_w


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


def cvx_force_set(grasp: Grasp, x: cp.Variable, norm: str = "l2") -> list:
    """CVXPY constraints ``x in K, phi(x) <= 1`` (``phi``: ``|x|``, ``sum f_n`` or ``max f_n``)."""
    cons = []
    offs = grasp.offsets
    fns = []
    for i, c in enumerate(grasp.cones):
        xi = x[offs[i]:offs[i + 1]]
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
        cons.append(cp.norm(x) <= 1)
    elif norm == "l1":
        cons.append(sum(fns) <= 1)
    else:
        cons += [f <= 1 for f in fns]
    return cons


class RayShooter:
    """rho(u) = max {t : G x = c + t A u, x in K, |x| <= 1}, in CVXPY (built once)."""

    def __init__(self, grasp: Grasp, task: TaskEllipsoid, norm: str = "l2"):
        self.x = cp.Variable(grasp.n)
        self.t = cp.Variable()
        self.u = cp.Parameter(grasp.d)
        cons = [grasp.G @ self.x == task.centre + self.t * (task.A @ self.u)]
        cons += cvx_force_set(grasp, self.x, norm)
        self.prob = cp.Problem(cp.Maximize(self.t), cons)

    def __call__(self, u: np.ndarray) -> float:
        self.u.value = u / np.linalg.norm(u)
        self.prob.solve(solver=cp.CLARABEL)
        assert self.prob.status == cp.OPTIMAL, self.prob.status
        return float(self.t.value)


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
        for with_cones in (True, False):                  # False: the bracket of eq. 4.13
            try:
                b = mu_w(g, task, with_cones, rtol=1e-2, certified=True, max_evals=100)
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
        for method in ("pyramid", "exact"):
            try:
                e = epsilon(g, nm, method, edges=4, rtol=0.05)
            except GforceError:
                continue
            assert np.isfinite(e.value) and 0 <= e.lower <= e.value <= e.upper, (name, e)
            if not e.full_dimensional or not e.force_closure:
                assert e.value == 0.0, (name, e)
            assert e.worst_direction.shape == (d,)


#: the most adversarial sets (exact coplanarities of polyhedral pieces, repeated columns)
#: run in the child interpreter of test_degenerate_hulls_in_a_subprocess
IN_SUBPROCESS = ("cube_frictionless", "duplicated", "tiny_mu")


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



def soft_ball_grasp(rng, radius=0.033):
    """Four elliptic soft fingertips around a ball, three fingers side by side and a thumb
    opposite, jittered (nearly but not exactly symmetric: several near-equal minima of
    the support function), with an anisotropic wrench task (forces weighted ~40x torques)."""
    az = np.deg2rad(np.r_[-30.0, 0.0, 30.0, 180.0] + rng.normal(0, [8, 8, 8, 20]))
    el = np.deg2rad(np.r_[0.0, 0.0, 0.0, -20.0] + rng.normal(0, 15, 4))
    P = radius * np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    g = Grasp.from_contacts(P, P, "soft", mu=float(rng.uniform(0.4, 0.9)),
                            gamma=float(rng.uniform(0.002, 0.02)), elliptic=True)
    w = np.r_[rng.uniform(1.0, 3.0, 3), rng.uniform(0.02, 0.1, 3)]
    return g, TaskEllipsoid(np.diag(w))


def ray_estimate(g: Grasp, task: TaskEllipsoid, worst: np.ndarray, rng, n: int = 30) -> float:
    """min over ``n`` random task directions and ``worst`` of the CVXPY ray length: an
    upper estimate of ``alpha*`` that the certified bracket must contain (before the
    division by ``sigma_max(J_h)``)."""
    ray = RayShooter(g, task)
    return min(min(ray(u) for u in rng.normal(size=(n, g.d))), ray(worst))
