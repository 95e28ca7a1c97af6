"""The reachable wrench set ``W = G(K ∩ {phi(x) <= 1})`` of a grasp (eq. 4.11).

Its support function in closed form (blockwise cone projections and cone-section
supports) and the force-closure SOCP that decides whether a point is interior to ``W``
-- the ingredients of the certified ``mu_w`` bracket and the exact epsilon metric.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..cones import ContactCone, ContactModel, conic_form
from ..errors import SolverError, ValidationError
from ..grasp import Grasp

__all__: list[str] = []


class _Blocks:
    """Per-contact index sets of a stacked force ``x`` (n,), grouped by cone kind.

    Every method takes ``X`` (N, n) and works on all N rows at once.
    """

    def __init__(self, cones: Sequence[ContactCone]) -> None:
        self.k = len(cones)
        offs = np.concatenate([[0], np.cumsum([c.dim for c in cones])]).astype(int)
        self.n = int(offs[-1])
        groups: dict[str, list] = {"fl": [], "lo": [], "se": [], "sp": []}
        lip = np.empty(self.k)
        for i, c in enumerate(cones):
            o = int(offs[i])
            m = c.model
            if m in (ContactModel.FRICTIONLESS, ContactModel.PLANAR_FRICTIONLESS):
                groups["fl"].append((i, [o]))
                lip[i] = 1.0
            elif m is ContactModel.PLANAR_POINT_WITH_FRICTION:
                groups["lo"].append((i, [o, -1, o + 1], c.mu))
                lip[i] = math.sqrt(1 + 1 / c.mu ** 2)
            elif m is ContactModel.POINT_WITH_FRICTION:
                groups["lo"].append((i, [o, o + 1, o + 2], c.mu))
                lip[i] = math.sqrt(1 + 1 / c.mu ** 2)
            else:
                key = "se" if c.elliptic else "sp"
                groups[key].append((i, [o, o + 1, o + 2, o + 3], c.mu, c.gamma))
                kap = max(1 / c.mu, 1 / c.gamma)
                lip[i] = math.sqrt(1 + kap * kap)
        self.lip = lip
        self.normals = np.array([int(offs[i]) + c.normal_index for i, c in enumerate(cones)])
        self.fl = (np.array([g[0] for g in groups["fl"]], dtype=int),
                   np.array([g[1][0] for g in groups["fl"]], dtype=int))
        lo = groups["lo"]
        # planar point contacts have one tangential component: pad with a zero column
        self.lo = (np.array([g[0] for g in lo], dtype=int),
                   np.array([g[1] for g in lo], dtype=int).reshape(-1, 3),
                   np.array([g[2] for g in lo], dtype=float))
        self.se = self._soft(groups["se"])
        self.sp = self._soft(groups["sp"])

    @staticmethod
    def _soft(g: list) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return (np.array([x[0] for x in g], dtype=int),
                np.array([x[1] for x in g], dtype=int).reshape(-1, 4),
                np.array([x[2] for x in g], dtype=float),
                np.array([x[3] for x in g], dtype=float))

    @staticmethod
    def _tang(X: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """Tangential parts (N, j, 2) of the contacts ``idx`` (j, 3); column -1 means 0."""
        T = np.zeros(X.shape[:1] + (idx.shape[0], 2))
        T[:, :, 0] = X[:, idx[:, 0]]
        has2 = idx[:, 1] >= 0
        if np.any(has2):
            T[:, has2, 1] = X[:, idx[has2, 1]]
        return T

    # -- projections -----------------------------------------------------
    def project(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Euclidean projection of every row onto ``K``; also the per-contact norms (N, k)."""
        P = np.zeros_like(X)
        norms = np.zeros((X.shape[0], self.k))
        ci, ni = self.fl
        if ci.size:
            v = np.maximum(X[:, ni], 0.0)
            P[:, ni] = v
            norms[:, ci] = v
        ci, idx, mu = self.lo
        if ci.size:
            T = self._tang(X, idx)
            nn = X[:, idx[:, 2]]
            Tp, npj, nrm = _proj_lorentz(T, nn, mu)
            P[:, idx[:, 0]] = Tp[:, :, 0]
            has2 = idx[:, 1] >= 0
            if np.any(has2):
                P[:, idx[has2, 1]] = Tp[:, has2, 1]
            P[:, idx[:, 2]] = npj
            norms[:, ci] = nrm
        for grp, fn in ((self.se, _proj_soft_elliptic), (self.sp, _proj_soft_product)):
            ci, idx, mu, gam = grp
            if ci.size:
                Y = fn(X[:, idx], mu, gam)
                P[:, idx] = Y
                norms[:, ci] = np.linalg.norm(Y, axis=-1)
        return P, norms

    def margins(self, X: np.ndarray) -> np.ndarray:
        """Cone margins ``f_n - h(x_i)`` (N, k), N."""
        out = np.zeros((X.shape[0], self.k))
        ci, ni = self.fl
        if ci.size:
            out[:, ci] = X[:, ni]
        ci, idx, mu = self.lo
        if ci.size:
            r = np.linalg.norm(self._tang(X, idx), axis=-1)
            out[:, ci] = X[:, idx[:, 2]] - r / mu
        for grp, ell in ((self.se, True), (self.sp, False)):
            ci, idx, mu, gam = grp
            if ci.size:
                Y = X[:, idx]
                a = np.linalg.norm(Y[..., :2], axis=-1) / mu
                b = np.abs(Y[..., 3]) / gam
                h = np.hypot(a, b) if ell else np.maximum(a, b)
                out[:, ci] = Y[..., 2] - h
        return out

    def section(self, X: np.ndarray) -> np.ndarray:
        """``max { g_i . x_i : x_i in K_i, f_n = 1 }`` for rows ``g`` (N, k) (L1/L-inf support)."""
        out = np.zeros((X.shape[0], self.k))
        ci, ni = self.fl
        if ci.size:
            out[:, ci] = X[:, ni]
        ci, idx, mu = self.lo
        if ci.size:
            r = np.linalg.norm(self._tang(X, idx), axis=-1)
            out[:, ci] = X[:, idx[:, 2]] + mu * r
        for grp, ell in ((self.se, True), (self.sp, False)):
            ci, idx, mu, gam = grp
            if ci.size:
                Y = X[:, idx]
                a = mu * np.linalg.norm(Y[..., :2], axis=-1)
                b = gam * np.abs(Y[..., 3])
                out[:, ci] = Y[..., 2] + (np.hypot(a, b) if ell else a + b)
        return out


    def section_points(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-contact section supports (N, k) and their maximisers (N, n) at ``f_n = 1``."""
        out = np.zeros((X.shape[0], self.k))
        P = np.zeros_like(X)
        ci, ni = self.fl
        if ci.size:
            out[:, ci] = X[:, ni]
            P[:, ni] = 1.0
        ci, idx, mu = self.lo
        if ci.size:
            T = self._tang(X, idx)
            r = np.linalg.norm(T, axis=-1)
            out[:, ci] = X[:, idx[:, 2]] + mu * r
            with np.errstate(divide="ignore", invalid="ignore"):
                Tu = np.where(r[..., None] > 0, T / np.where(r > 0, r, 1.0)[..., None], 0.0)
            P[:, idx[:, 0]] = mu * Tu[:, :, 0]
            has2 = idx[:, 1] >= 0
            if np.any(has2):
                P[:, idx[has2, 1]] = (mu * Tu[:, :, 1])[:, has2]
            P[:, idx[:, 2]] = 1.0
        for grp, ell in ((self.se, True), (self.sp, False)):
            ci, idx, mu, gam = grp
            if ci.size:
                Y = X[:, idx]
                gt = Y[..., :2]
                gm = Y[..., 3]
                rt = np.linalg.norm(gt, axis=-1)
                Xi = np.zeros_like(Y)
                Xi[..., 2] = 1.0
                if ell:
                    nrm = np.hypot(mu * rt, gam * gm)
                    out[:, ci] = Y[..., 2] + nrm
                    with np.errstate(divide="ignore", invalid="ignore"):
                        inv = np.where(nrm > 0, 1.0 / np.where(nrm > 0, nrm, 1.0), 0.0)
                    Xi[..., :2] = (mu * mu * inv)[..., None] * gt
                    Xi[..., 3] = gam * gam * inv * gm
                else:
                    out[:, ci] = Y[..., 2] + mu * rt + gam * np.abs(gm)
                    with np.errstate(divide="ignore", invalid="ignore"):
                        inv = np.where(rt > 0, 1.0 / np.where(rt > 0, rt, 1.0), 0.0)
                    Xi[..., :2] = (mu * inv)[..., None] * gt
                    Xi[..., 3] = gam * np.sign(gm)
                P[:, idx] = Xi
        return out, P


def _proj_lorentz(T: np.ndarray, nn: np.ndarray, mu: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project ``(t, n)`` onto ``{|t| <= mu n}``: T (N, j, 2), nn (N, j) -> (Tp, np, norm)."""
    r = np.linalg.norm(T, axis=-1)
    inside = r <= mu * nn
    polar = mu * r <= -nn
    s = (mu * r + nn) / (1.0 + mu * mu)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(r > 0, mu * s / np.where(r > 0, r, 1.0), 0.0)
    Tp = T * f[..., None]
    npj = s.copy()
    nrm = s * np.sqrt(1.0 + mu * mu)
    Tp = np.where(inside[..., None], T, Tp)
    npj = np.where(inside, nn, npj)
    nrm = np.where(inside, np.hypot(r, nn), nrm)
    Tp = np.where(polar[..., None], 0.0, Tp)
    npj = np.where(polar, 0.0, npj)
    nrm = np.where(polar, 0.0, nrm)
    return Tp, npj, nrm


def _proj_soft_elliptic(Y: np.ndarray, mu: np.ndarray, gam: np.ndarray) -> np.ndarray:
    """Project ``(f_t1, f_t2, f_n, m_n)`` rows (N, j, 4) onto ``|(f_t/mu, m_n/gamma)| <= f_n``.

    KKT: ``z = z0 / (1 + lam / (a^2 n))``, ``n = n0 + lam`` with ``a = (mu, mu, gamma)``;
    ``|z/a| / n`` decreases in ``lam``, so ``lam`` is found by bisection (vectorised).
    """
    z0 = Y[..., [0, 1, 3]]
    n0 = Y[..., 2]
    a = np.stack([mu, mu, gam], axis=-1)[None]
    inside = np.linalg.norm(z0 / a, axis=-1) <= n0
    polar = np.linalg.norm(z0 * a, axis=-1) <= -n0
    lo = np.maximum(0.0, -n0)
    hi = np.maximum(1.0, np.abs(n0)) + np.linalg.norm(z0 / a, axis=-1)

    def f_minus_1(lam: np.ndarray) -> np.ndarray:
        n = n0 + lam
        den = a * a * n[..., None] + lam[..., None]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.linalg.norm(a * z0 / den, axis=-1) - 1.0

    for _ in range(110):
        mid = 0.5 * (lo + hi)
        pos = f_minus_1(mid) > 0
        lo = np.where(pos, mid, lo)
        hi = np.where(pos, hi, mid)
    lam = hi
    n = n0 + lam
    z = z0 * (a * a * n[..., None]) / (a * a * n[..., None] + lam[..., None])
    out = np.stack([z[..., 0], z[..., 1], n, z[..., 2]], axis=-1)
    out = np.where(inside[..., None], Y, out)
    return np.where(polar[..., None], 0.0, out)


def _proj_soft_product(Y: np.ndarray, mu: np.ndarray, gam: np.ndarray) -> np.ndarray:
    """Project rows (N, j, 4) onto ``{|f_t| <= mu f_n, |m_n| <= gamma f_n}`` exactly.

    By symmetry in ``f_t`` the problem reduces to ``v = (r, n, m)``, ``r = |f_t|``, and the
    polyhedral cone ``{r <= mu n, |m| <= gamma n}``; its projection is the closest of the
    projections onto the spans of its faces that lies in the cone (face enumeration).
    """
    t = Y[..., :2]
    r = np.linalg.norm(t, axis=-1)
    v = np.stack([r, Y[..., 2], Y[..., 3]], axis=-1)            # (N, j, 3)
    one = np.ones_like(mu)
    zero = np.zeros_like(mu)
    a = np.stack([np.stack([one, -mu, zero], -1), np.stack([zero, -gam, one], -1),
                  np.stack([zero, -gam, -one], -1)], axis=-2)    # (j, 3 faces, 3)
    cands = [v, np.zeros_like(v)]
    for f in range(3):
        af = a[:, f]
        cands.append(v - (np.sum(v * af, -1) / np.sum(af * af, -1))[..., None] * af)
    for f, g in ((0, 1), (0, 2), (1, 2)):
        e = np.cross(a[:, f], a[:, g])
        cands.append((np.sum(v * e, -1) / np.sum(e * e, -1))[..., None] * e)
    C = np.stack(cands, axis=-2)                                 # (N, j, 8, 3)
    viol = np.einsum("jfc,njkc->njkf", a, C).max(axis=-1)        # (N, j, 8)
    scale = 1e-12 * (1.0 + np.linalg.norm(v, axis=-1))[..., None]
    dist = np.linalg.norm(C - v[..., None, :], axis=-1)
    dist = np.where(viol <= scale, dist, np.inf)
    best = np.take_along_axis(C, np.argmin(dist, axis=-1)[..., None, None], axis=-2)[..., 0, :]
    rp = np.maximum(best[..., 0], 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(r > 0, rp / np.where(r > 0, r, 1.0), 0.0)
    out = np.empty_like(Y)
    out[..., :2] = t * f[..., None]
    out[..., 2] = best[..., 1]
    out[..., 3] = best[..., 2]
    return out


# =============================================================================
# The reachable wrench set W = G(K ∩ {phi(x) <= 1}) and its inscribed ellipsoid
# =============================================================================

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
        self.blocks = _Blocks(self.cones)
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
        # owner[j]: the contact that force component j belongs to
        self.owner = np.repeat(np.arange(k), [c.dim for c in self.cones])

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
            _, nr = self.blocks.project(Gt)
            return np.sqrt(np.sum(nr * nr, axis=-1))
        s = np.maximum(self.blocks.section(Gt), 0.0)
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
                P, nr = self.blocks.project(Gt)
                h = np.sqrt(np.sum(nr * nr, axis=-1))
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = np.where(h > 0, 1.0 / np.where(h > 0, h, 1.0), 0.0)
            return h, P * inv[:, None]
        S, P = self.blocks.section_points(Gt)
        pos = S > 0
        owner = self.owner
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


def _settings(clarabel):
    st = clarabel.DefaultSettings()
    st.verbose = False
    st.tol_gap_abs = 1e-10
    st.tol_gap_rel = 1e-10
    st.tol_feas = 1e-10
    st.presolve_enable = False
    return st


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
    E[W.blocks.normals] = W.blocks.lip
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
                              np.concatenate(b), cones, _settings(cl))
    sol = solver.solve()
    status = str(sol.status)
    if status not in _OK:
        raise SolverError(f"force-closure SOCP failed with status {status}", solver="clarabel",
                          status=status)
    x = np.asarray(sol.x)[:n]
    x = x + W.Gpinv @ (c - W.G @ x)
    marg = W.blocks.margins(x[None])[0]
    slack = 1.0 - float(W.phi(x[None])[0])
    r_c = W.smin * min(float(np.min(marg / W.blocks.lip)), slack / W.nu)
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
