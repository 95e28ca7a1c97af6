"""The reachable wrench set ``W = G(K ∩ {phi(x) <= 1})`` of a grasp (eq. 4.11).

Its support function in closed form (blockwise cone projections and cone-section
supports, :class:`gforce.cones.ConeStack`) and the force-closure SOCP that decides
whether a point is interior to ``W`` -- the ingredients of the certified ``mu_w``
bracket and the exact epsilon metric.
"""

from __future__ import annotations

import math

import numpy as np

from .. import _conic
from ..cones import ConeStack, ContactCone, ContactModel
from ..conic_forms import conic_form
from ..errors import SolverError, ValidationError
from ..grasp import Grasp

__all__: list[str] = []

_NORMS = ("l2", "l1", "linf")


class _ReachableSet:
    """``W = G(K ∩ {phi(x) <= 1})`` with ``phi`` = ``|x|`` (eq. 4.11), ``sum f_n`` (L1) or
    ``max f_n`` (L-inf), its closed-form support function and its conic description.

    Point contacts with ``mu = 0`` transmit only ``f_n``; they are treated as frictionless
    (their tangential columns dropped) so that ``K`` has an interior.
    """

    def __init__(self, grasp: Grasp, norm: str, free: bool = False) -> None:
        if norm not in _NORMS:
            raise ValidationError("norm", f"expected one of {_NORMS}, got {norm!r}", value=norm)
        self.norm = norm
        # free: K = R^n (Prop. 4.1's assumption), L2 only -- a cross-check of eq. 4.13
        self.free = bool(free) and norm == "l2"
        cones = []
        cols = []
        offs = grasp.offsets
        for i, c in enumerate(grasp.cones):
            o = int(offs[i])
            if c.model in (ContactModel.POINT_WITH_FRICTION,
                           ContactModel.PLANAR_POINT_WITH_FRICTION) and c.mu == 0:
                m = ContactModel.PLANAR_FRICTIONLESS if c.model.planar else \
                    ContactModel.FRICTIONLESS
                cones.append(ContactCone(m, 0.0, index=i))
                cols.append(o + c.normal_index)
            else:
                cones.append(c)
                cols.extend(range(o, o + c.dim))
        self.cones = tuple(cones)
        self.cols = np.array(cols, dtype=int)
        self.n_full = grasp.n
        self.G = np.ascontiguousarray(grasp.G[:, self.cols])
        self.d, self.n = self.G.shape
        self.blocks = ConeStack(self.cones)
        self.form = conic_form(self.cones)
        U, s, Vt = np.linalg.svd(self.G, full_matrices=True)
        self.sv = s
        self.left = U
        rank_tol = 1e-12 * max(float(s[0]) if s.size else 0.0, 1e-300)
        self.full_rank = s.size == self.d and float(s[-1]) > rank_tol
        self.smin = float(s[-1]) if self.full_rank else 0.0
        self.Gpinv = np.linalg.pinv(self.G) if self.full_rank else None
        k = self.blocks.k
        # phi(x + delta) <= phi(x) + nu |delta| on K
        self.nu = {"l2": 1.0, "l1": math.sqrt(k), "linf": 1.0}[norm]

    def expand(self, x: np.ndarray) -> np.ndarray:
        """Effective forces (n_eff,) -> the grasp's force vector (n,)."""
        out = np.zeros(self.n_full)
        out[self.cols] = x
        return out

    def phi(self, X: np.ndarray) -> np.ndarray:
        """The force norm of rows X (N, n) (for forces in K)."""
        if self.norm == "l2":
            return np.linalg.norm(X, axis=-1)
        fn = X[:, self.blocks.normals]
        return fn.sum(axis=-1) if self.norm == "l1" else fn.max(axis=-1)

    def support(self, Y: np.ndarray) -> np.ndarray:
        """``h_W(y) = max { y . G x : x in K, phi(x) <= 1 }`` for rows Y (N, d), in closed form.

        L2 (eq. 4.11): ``|Pi_K(G^T y)|`` -- for a closed convex cone ``K``,
        ``max {g . x : x in K, |x| <= 1} = |Pi_K(g)|`` (Moreau decomposition); the
        projection is blockwise.  L1: ``max(0, max_i s_i)``; L-inf: ``sum_i max(0, s_i)``
        with ``s_i`` the support of contact i's cone section at ``f_n = 1``.
        """
        Gt = Y @ self.G
        if self.free:
            return np.linalg.norm(Gt, axis=-1)
        if self.norm == "l2":
            return np.linalg.norm(self.blocks.project(Gt), axis=-1)
        s = np.maximum(self.blocks.section_support(Gt)[0], 0.0)
        return s.max(axis=-1) if self.norm == "l1" else s.sum(axis=-1)

    def support_points(self, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Support values ``h_W(y)`` (N,) and maximising forces ``x`` (N, n_eff) for rows Y.

        Each ``x`` lies in ``K`` with ``phi(x) <= 1`` by construction (a cone projection
        scaled into the unit ball, or cone-section maximisers), and ``y . G x = h_W(y)``.
        """
        Gt = Y @ self.G
        if self.norm == "l2":
            if self.free:
                P, h = Gt, np.linalg.norm(Gt, axis=-1)
            else:
                P = self.blocks.project(Gt)
                h = np.linalg.norm(P, axis=-1)
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = np.where(h > 0, 1.0 / np.where(h > 0, h, 1.0), 0.0)
            return h, P * inv[:, None]
        S, P = self.blocks.section_support(Gt)
        pos = S > 0
        owner = self.blocks.owner
        if self.norm == "linf":
            return np.where(pos, S, 0.0).sum(axis=-1), P * pos[:, owner]
        j = np.argmax(S, axis=-1)
        h = np.maximum(S[np.arange(S.shape[0]), j], 0.0)
        keep = (owner[None, :] == j[:, None]) & (h > 0)[:, None]
        return h, P * keep


def _clarabel():
    try:
        import clarabel
    except ImportError as exc:  # pragma: no cover - clarabel is a hard dependency
        from .errors import BackendUnavailable
        raise BackendUnavailable("the cone-aware quality measures need clarabel "
                                 "(pip install clarabel)") from exc
    return clarabel


def _cone_rows(W: _ReachableSet, clarabel) -> tuple[np.ndarray, list]:
    """Rows ``-A_K`` (so that ``s = A_K x`` lies in the product cone) and Clarabel cones."""
    cones = []
    for kind, size in W.form.blocks:
        cones.append(clarabel.NonnegativeConeT(size) if kind == "nonneg"
                     else clarabel.SecondOrderConeT(size))
    return -W.form.A, cones


#: gap / feasibility tolerance of the quality measures' conic programs
_CONIC_TOL = 1e-10


_OK = ("Solved", "AlmostSolved")
#: ``c`` counts as interior to ``W`` if a ball of radius ``> _INTERIOR_RTOL sigma_max(G)``
#: about it is certified (``W`` is about ``sigma_max(G)`` across)
_INTERIOR_RTOL = 1e-9


def _closure(W: _ReachableSet, c: np.ndarray
             ) -> tuple[bool, np.ndarray | None, float, np.ndarray, float, int]:
    """Is ``c`` interior to ``W``?  ``(interior, x_c, r_c, y, gap, n_solves)``.

    One SOCP: ``max tau  s.t.  G x = c,  margin_i(x) >= L_i tau,  phi(x) <= 1 - tau``.
    If ``interior``: ``x_c`` (n_eff,) in ``K`` with ``G x_c = c`` and the ball ``c + r_c B``
    lies in ``W``, certified from ``x_c``'s margins (``r_c = sigma_min(G) min(margin_i /
    L_i, (1 - phi(x_c)) / nu) > 0``, ``L_i`` the Lipschitz constant of contact i's margin).
    Otherwise ``y`` (d,) is a unit certificate with ``h_W(y) - c . y = gap`` (~0): the
    hyperplane ``y`` separates ``c`` from the interior of ``W``.
    """
    d, n = W.d, W.n
    if not W.full_rank:
        y = W.left[:, -1].copy()
        if y @ c < 0:
            y = -y
        return False, None, 0.0, y, float(W.support(y[None])[0] - y @ c), 0
    if W.free:
        assert W.Gpinv is not None
        x = W.Gpinv @ c
        r_c = W.smin * (1.0 - float(np.linalg.norm(x)))
        if r_c > _INTERIOR_RTOL * float(W.sv[0]):
            return True, x, r_c, np.zeros(d), 0.0, 0
        y = np.linalg.solve(W.G @ W.G.T, c)
        y /= np.linalg.norm(y)
        return False, None, 0.0, y, float(W.support(y[None])[0] - y @ c), 0
    import scipy.sparse as sp
    cl = _clarabel()
    AK, kcones = _cone_rows(W, cl)
    nK = AK.shape[0]
    E = np.zeros(n)
    E[W.blocks.normals] = W.blocks.margin_lipschitz
    normals = W.blocks.normals
    rows = [np.hstack([W.G, np.zeros((d, 1))]), np.hstack([AK, (W.form.A @ E)[:, None]])]
    cones = [cl.ZeroConeT(d)] + kcones
    b = [c, np.zeros(nK)]
    if W.norm == "l2":
        blk = np.zeros((n + 1, n + 1))
        blk[0, n] = 1.0
        blk[1:, :n] = -np.eye(n)
        rows.append(blk)
        cones.append(cl.SecondOrderConeT(n + 1))
        bb = np.zeros(n + 1)
        bb[0] = 1.0
        b.append(bb)
    else:
        m = 1 if W.norm == "l1" else normals.size
        r = np.zeros((m, n + 1))
        if W.norm == "l1":
            r[0, normals] = 1.0
        else:
            r[np.arange(m), normals] = 1.0
        r[:, n] = 1.0
        rows.append(r)
        cones.append(cl.NonnegativeConeT(m))
        b.append(np.ones(m))
    q = np.zeros(n + 1)
    q[n] = -1.0
    solver = cl.DefaultSolver(sp.csc_matrix((n + 1, n + 1)), q, sp.csc_matrix(np.vstack(rows)),
                              np.concatenate(b), cones, _conic.settings(_CONIC_TOL))
    sol = solver.solve()
    status = str(sol.status)
    if status not in _OK:
        raise SolverError(f"force-closure SOCP failed with status {status}", solver="clarabel",
                          status=status)
    x = np.asarray(sol.x)[:n]
    x = x + W.Gpinv @ (c - W.G @ x)
    marg = W.blocks.margins(x)
    slack = 1.0 - float(W.phi(x[None])[0])
    r_c = W.smin * min(float(np.min(marg / W.blocks.margin_lipschitz)), slack / W.nu)
    # a ball below rounding level (relative to the size of W) is no interior
    if r_c > _INTERIOR_RTOL * float(W.sv[0]):
        return True, x, r_c, np.zeros(d), 0.0, 1
    ydual = np.asarray(sol.z)[:d]
    best: tuple[np.ndarray, float] | None = None
    for y in (ydual, -ydual, W.left[:, -1], -W.left[:, -1]):
        ny = float(np.linalg.norm(y))
        if ny == 0:
            continue
        y = y / ny
        gap = float(W.support(y[None])[0] - y @ c)
        if best is None or gap < best[1]:
            best = (y, gap)
    assert best is not None
    return False, None, 0.0, best[0], best[1], 1
