"""The SDP lower bound on the inscribed radius of ``W'`` and its floating-point check.

For a centred task, ``alpha* = min_{|z|=1} f(z)`` with ``f(z) = |Pi_K(M^T z)|`` (the support
function of ``W' = M(K ∩ B)``, ``M = A^{-1} G``, eq. 4.11).  By Moreau,
``f(z)^2 = dist^2(M^T z, K°) = min { |M^T z + v|^2 : v in K* }`` and, writing the cone as
``K = {x : A_K x in C}`` (:func:`gforce.conic_forms.conic_form`, ``C`` a product of Lorentz cones
and half-lines), ``K* = A_K^T C``, so

    ``alpha*^2 = min { Q(z, s) = |M^T z + A_K^T s|^2 : |z| = 1, s in C }``.

A number ``lam`` is a lower bound on ``f(z)^2`` for every unit ``z`` of a polyhedral cone
``R = {z : l_r . z >= 0}`` as soon as the quadratic form ``Q(u) - lam |z|^2``, ``u = (z, s)``,
is nonnegative on ``R x C``.  :func:`LorentzSDP.solve` looks for a certificate of that
(a Shor relaxation with products of the cone constraints):

    ``Q(u) - lam |z|^2 = u^T S u + sum_j t_j J(s_j) + sum_{a<b} 2 p_a(u)^T N_ab p_b(u)``

with ``S ⪰ 0``, ``t_j >= 0`` (``J(s) = s_0^2 - |s_bar|^2 >= 0`` on a Lorentz cone) and, for
every pair of *items* ``p_a(u)`` -- a Lorentz block of ``s``, a half-line of ``s`` or a
region functional ``l_r . z`` -- a bilinear form ``N_ab`` that is nonnegative on the
product of their cones: a number ``>= 0`` (two half-lines), a vector in the Lorentz cone
(a half-line and a Lorentz block), or for two Lorentz blocks ``N_cd = tr(Lambda (sigma_c x
sigma_d))`` with ``Lambda ⪰ 0`` and ``sigma`` the Pauli basis: a Lorentz vector ``s`` is the
PSD 2 x 2 matrix ``sum_c s_c sigma_c``, so ``p_a^T N p_b = tr(Lambda (S_a x S_b)) >= 0``
(the Kronecker product of PSD matrices is PSD).  The region items are what make the
relaxation tight on one cell of a symmetric grasp (:mod:`.symmetry`): products
``(l_r . z) s_j`` tie the sign of ``z`` to the multipliers.

**Why the bound does not rest on the solver.**  The solver's multipliers are clipped into
their cones (``t, n >= 0``, vectors projected onto the Lorentz cone, ``Lambda`` to its PSD
part by an eigen-decomposition), the remainder ``S = H(lam) - sum terms`` is formed anew
and its smallest eigenvalue (LAPACK, error ``~ eps |S|``) must exceed
``1e-12 nt max(1, |H|, |terms|)`` -- far above the rounding of ``S`` itself.  Then
``Q(u) - lam |z|^2 >= 0`` on ``R x C`` exactly, hence ``f(z)^2 >= lam |z|^2`` on ``R``
(``C`` is closed and ``A_K^T C`` is dense in ``K*``, so the minimum over ``s`` is
``f(z)^2``).  Any margin above the threshold is returned as an increase of ``lam``
(``S - mu E ⪰ S - mu I``).  A certificate moved to another cell by a symmetry
(:meth:`Certificate.moved`) is checked the same way, against that cell's own data.

Shapes: ``z`` (d,), ``s`` (n_s,) with ``n_s`` the rows of ``A_K``; ``u`` (nt,) with
``nt = d + n_s``.  Units: ``f`` in task units (wrench per unit force norm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .reachable import _OK, _clarabel, _ReachableSet

__all__: list[str] = []

_I2 = np.eye(2)
#: Pauli basis (I, Z, X, Y): ``(t, x, y, w) -> t I + x Z + y X + w Y`` is PSD iff
#: ``t >= |(x, y, w)|``; (Z, X, Y) is a right-handed triple (``Z X = i Y``)
_PAULI = (np.eye(2, dtype=complex), np.diag([1.0, -1.0]).astype(complex),
          np.array([[0, 1], [1, 0]], dtype=complex), np.array([[0, -1j], [1j, 0]]))
_KRON = np.array([[np.kron(a, b) for b in _PAULI] for a in _PAULI])     # (4, 4, 4, 4)
#: the basis permutation of C^2 x C^2 that swaps the two factors
_SWAP = np.array([0, 2, 1, 3])
#: relative size of the smallest eigenvalue a certificate must keep
_MARGIN = 1e-12


def _svec_index(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(rows, cols, scale)`` of Clarabel's PSD-triangle vectorisation of an n x n matrix
    (upper triangle, column by column, off-diagonal entries times sqrt(2))."""
    rows, cols = np.triu_indices(n)
    order = np.lexsort((rows, cols))
    rows, cols = rows[order], cols[order]
    return rows, cols, np.where(rows == cols, 1.0, math.sqrt(2.0))


def lorentz_pairing(lam: np.ndarray, ma: int, mb: int) -> np.ndarray:
    """``N_cd = Re tr(Lambda (sigma_c x sigma_d))`` (ma, mb): the bilinear form of a PSD
    4 x 4 ``Lambda`` on two Lorentz cones of dimensions ``ma, mb <= 4``.

    ``s^T N t = tr(Lambda (S(s) x S(t))) >= 0`` for ``s, t`` in the cones.

    >>> N = lorentz_pairing(np.eye(4), 3, 3)
    >>> bool(np.allclose(N, 4 * np.diag([1.0, 0, 0])))
    True
    """
    return np.real(np.einsum("ij,cdji->cd", lam, _KRON[:ma, :mb]))


def lorentz_lift(O: np.ndarray) -> np.ndarray | None:
    """A 2 x 2 ``U`` with ``U S(s) U^H = S(diag(1, O) s)`` for an orthogonal ``O`` acting on
    the last ``m - 1`` entries of a Lorentz vector of dimension ``m`` in {3, 4} (``S(s) =
    sum s_c sigma_c``), or None (``m = 4`` with ``det O < 0``, which is no congruence).

    ``m = 3``: ``O`` a rotation by ``phi`` lifts to the real rotation by ``phi / 2``, a
    reflection ``R(phi) diag(1, -1)`` to ``R(phi / 2) Z``.  ``m = 4``: the SU(2) element
    ``cos(theta/2) I - i sin(theta/2) (n . sigma)`` of the axis-angle ``(n, theta)``.

    >>> U = lorentz_lift(np.array([[0.0, -1.0], [1.0, 0.0]]))   # a quarter turn
    >>> S = lambda s: sum(c * p for c, p in zip(s, _PAULI))
    >>> bool(np.allclose(U @ S([1.0, 0.3, 0.2]) @ U.conj().T, S([1.0, -0.2, 0.3])))
    True
    """
    k = O.shape[0]
    if k == 2:
        det = float(np.linalg.det(O))
        Rr = O if det > 0 else O @ np.diag([1.0, -1.0])
        half = 0.5 * math.atan2(Rr[1, 0], Rr[0, 0])
        U = np.array([[math.cos(half), -math.sin(half)], [math.sin(half), math.cos(half)]])
        return (U if det > 0 else U @ np.diag([1.0, -1.0])).astype(complex)
    if k == 3:
        if float(np.linalg.det(O)) < 0:
            return None
        vee = np.array([O[2, 1] - O[1, 2], O[0, 2] - O[2, 0], O[1, 0] - O[0, 1]])
        cos_t = 0.5 * (float(np.trace(O)) - 1.0)
        if np.linalg.norm(vee) > 1e-8:
            axis = vee / np.linalg.norm(vee)
            theta = math.atan2(0.5 * float(np.linalg.norm(vee)), cos_t)
        elif cos_t > 0:
            return _PAULI[0].copy()                       # the identity
        else:                                             # a half turn: O = 2 n n^T - I
            B = 0.5 * (O + np.eye(3))
            axis = B[:, int(np.argmax(np.linalg.norm(B, axis=0)))]
            axis = axis / np.linalg.norm(axis)
            theta = math.pi
        sig = np.array(_PAULI[1:])
        want = np.einsum("ba,bij->aij", O, sig)              # sum_b O_ba sigma_b
        for th in (theta, -theta):
            U = math.cos(th / 2) * _PAULI[0] - 1j * math.sin(th / 2) * np.einsum(
                "a,aij->ij", axis, sig)
            if np.max(np.abs(U @ sig @ U.conj().T - want)) <= 1e-9:
                return U
        return None
    return None


@dataclass(frozen=True)
class Item:
    """A cone-valued linear function ``p(u) = rows @ u`` of ``u = (z, s)``.

    ``kind`` is ``"soc"`` (a Lorentz block of ``s``, ``p_0 >= |p_bar|``) or ``"nn"`` (one
    number ``>= 0``: a half-line of ``s`` or a region functional ``l . z``); ``key``
    names it across cells (an int for the blocks of ``s``, ``("r", j)`` for the region
    functional of orbit point ``j``).
    """

    kind: str
    rows: np.ndarray
    key: object


@dataclass(frozen=True)
class Certificate:
    """A checked certificate ``f(z)^2 >= lam_scaled |z|^2`` on a polyhedral cone of ``z``.

    ``items`` are the region's items, ``blocks`` the multipliers: ``(a, b, value)`` with
    ``a == b`` for ``t_a J`` (a float), else a float (two half-lines), a Lorentz vector
    (``a`` a half-line, ``b`` a block) or a PSD 4 x 4 ``Lambda`` (two blocks).  ``lam`` is
    the normalised bound (``f^2 >= lam * scale |z|^2``); ``hint`` (d,) the dominant
    direction of the relaxation's moment matrix, ``spread`` (d,) its second one (the
    direction a mixed relaxation spreads along; both None for a moved certificate).
    """

    lam: float
    items: tuple[Item, ...]
    blocks: tuple[tuple[int, int, object], ...]
    hint: np.ndarray | None = None
    spread: np.ndarray | None = None

    def moved(self, target_items: tuple[Item, ...], item_map: dict, lifts: dict
              ) -> Certificate:
        """This certificate carried by a symmetry to a cell with ``target_items``.

        ``item_map`` sends an item key to its image's key, ``lifts`` a block key to
        ``(S, U)`` -- the automorphism ``s -> S s`` of its Lorentz cone and its 2 x 2 lift
        (:func:`lorentz_lift`).  Multipliers move with them: ``w -> S w`` and
        ``Lambda -> (U_a x U_b) Lambda (U_a x U_b)^H``; the result must still be checked
        (:meth:`LorentzSDP.check`).
        """
        index = {it.key: i for i, it in enumerate(target_items)}
        out = []
        for a, b, v in self.blocks:
            ka, kb = self.items[a].key, self.items[b].key
            na, nb = index[item_map[ka]], index[item_map[kb]]
            if a == b or np.isscalar(v):
                out.append((min(na, nb), max(na, nb), v))
            elif np.ndim(v) == 1:
                out.append((na, nb, lifts[kb][0] @ v if kb in lifts else v))
            else:
                Ua = lifts[ka][1] if ka in lifts else _PAULI[0]
                Ub = lifts[kb][1] if kb in lifts else _PAULI[0]
                U = (Ua[:, None, :, None] * Ub[None, :, None, :]).reshape(4, 4)   # Ua x Ub
                lam = U @ v @ U.conj().T
                if na > nb:                                   # swap the tensor factors
                    lam = lam[_SWAP][:, _SWAP]
                    na, nb = nb, na
                out.append((na, nb, lam))
        return replace(self, items=target_items, blocks=tuple(out), hint=None, spread=None)


class LorentzSDP:
    """The data of the relaxation for one reachable set and task, built once.

    ``W`` a :class:`~gforce.quality.reachable._ReachableSet` with the L2 norm, ``A_inv``
    (d, d) the inverse task structure matrix.  :meth:`solve` gives a checked
    :class:`Certificate` for a cone of directions ``{z : l . z >= 0 for l in
    functionals}`` (none: every direction).  ``hermitian=False`` restricts the ``Lambda``
    of pairs with a 4-entry Lorentz block (elliptic soft fingers) to real symmetric
    matrices: a third cheaper, and weaker (it drops the products of a torsion entry with
    the other entries); :attr:`hermitian` may be switched between solves.
    """

    def __init__(self, W: _ReachableSet, A_inv: np.ndarray, hermitian: bool = True) -> None:
        self.hermitian = hermitian
        M = A_inv @ W.G
        self.scale = float(np.linalg.norm(M, 2)) ** 2
        Mn = M / math.sqrt(self.scale) if self.scale > 0 else M
        AK = W.form.A
        self.d, self.ns = Mn.shape[0], AK.shape[0]
        self.nt = self.d + self.ns
        Lp = np.hstack([Mn.T, AK.T])
        self.H = Lp.T @ Lp
        self.Mn = Mn
        items = []
        r = 0
        for kind, size in W.form.blocks:
            if kind == "soc":
                rows = np.zeros((size, self.nt))
                rows[:, self.d + r:self.d + r + size] = np.eye(size)
                items.append(Item("soc", rows, len(items)))
            else:
                for q in range(size):
                    rows = np.zeros((1, self.nt))
                    rows[0, self.d + r + q] = 1.0
                    items.append(Item("nn", rows, len(items)))
            r += size
        self.s_items = tuple(items)
        self.has_soc = any(it.kind == "soc" for it in items)

    # -- the region's items --------------------------------------------------------------
    def items(self, functionals: dict) -> tuple[Item, ...]:
        """The items of ``s`` and of the region functionals ``{key: l (d,)}``."""
        out = list(self.s_items)
        for key, l in functionals.items():
            rows = np.zeros((1, self.nt))
            rows[0, :self.d] = l / np.linalg.norm(l)
            out.append(Item("nn", rows, ("r", key)))
        return tuple(out)

    # -- assembly ------------------------------------------------------------------------
    @staticmethod
    def _pair_matrix(ia: Item, ib: Item, v: object) -> np.ndarray:
        """``N`` (ma, mb) of a pair's multiplier."""
        ma, mb = ia.rows.shape[0], ib.rows.shape[0]
        if np.isscalar(v):
            return np.array([[float(v)]])
        if np.ndim(v) == 1:
            return np.asarray(v, dtype=float)[None, :]
        return lorentz_pairing(np.asarray(v), ma, mb)

    def terms(self, items: tuple[Item, ...], blocks) -> np.ndarray:
        """``sum t_j J(s_j) + sum_{a<b} 2 p_a^T N_ab p_b`` as an (nt, nt) matrix:
        ``R^T N R`` with ``R`` the items' rows stacked and ``N`` their multipliers."""
        sizes = np.array([it.rows.shape[0] for it in items])
        off = np.concatenate([[0], np.cumsum(sizes)])
        R = np.vstack([it.rows for it in items])
        N = np.zeros((off[-1], off[-1]))
        for a, b, v in blocks:
            if a == b:
                m = sizes[a]
                N[off[a]:off[a + 1], off[a]:off[a + 1]] += float(v) * np.diag(
                    np.r_[1.0, -np.ones(m - 1)])
            else:
                X = self._pair_matrix(items[a], items[b], v)
                N[off[a]:off[a + 1], off[b]:off[b + 1]] += X
                N[off[b]:off[b + 1], off[a]:off[a + 1]] += X.T
        return R.T @ N @ R

    def check(self, cert: Certificate) -> Certificate | None:
        """Re-derive ``cert`` in floating point: clip its multipliers into their cones,
        form ``S = H - lam E - terms`` and require ``lambda_min(S)`` above the margin;
        return it with ``lam`` raised by the spare margin, or None."""
        blocks: list = []
        lams = []
        for a, b, v in cert.blocks:
            if a == b or np.isscalar(v):
                blocks.append((a, b, max(float(v), 0.0)))
            elif np.ndim(v) == 1:
                w = np.asarray(v, dtype=float)
                nb = float(np.linalg.norm(w[1:]))
                if nb > w[0]:                        # project onto the Lorentz cone
                    t = 0.5 * (w[0] + nb)
                    w = np.r_[t, w[1:] * (t / nb)] if t > 0 else np.zeros_like(w)
                blocks.append((a, b, w))
            else:
                lams.append(len(blocks))
                blocks.append((a, b, np.asarray(v)))
        if lams:                                     # Lambda -> its PSD part, batched
            L = np.stack([blocks[i][2] for i in lams]).astype(complex)
            L = 0.5 * (L + np.conj(np.swapaxes(L, 1, 2)))
            ev, V = np.linalg.eigh(L)
            L = (V * np.maximum(ev, 0.0)[:, None, :]) @ np.conj(np.swapaxes(V, 1, 2))
            for i, Li in zip(lams, L, strict=True):
                a, b, v = blocks[i]
                blocks[i] = (a, b, Li if np.iscomplexobj(v) else np.real(Li))
        T = self.terms(cert.items, blocks)
        S = self.H - T
        S[np.arange(self.d), np.arange(self.d)] -= cert.lam
        if not np.all(np.isfinite(S)):
            return None
        margin = _MARGIN * self.nt * max(1.0, float(np.max(np.abs(self.H))),
                                         float(np.max(np.abs(T))))
        mu = float(np.linalg.eigvalsh(S)[0])
        if mu < margin:
            return None
        return replace(cert, lam=cert.lam + (mu - margin), blocks=tuple(blocks))

    def bound(self, cert: Certificate | None) -> float:
        """The lower bound on ``f`` a checked certificate gives (0 for None)."""
        if cert is None or cert.lam <= 0:
            return 0.0
        return math.sqrt(cert.lam * self.scale)

    # -- the SDP -------------------------------------------------------------------------
    def _columns(self, items: tuple[Item, ...], pairs: list[tuple[int, int]]
                 ) -> tuple[list[tuple], np.ndarray, list[int]]:
        """The multipliers' layout ``(a, b, kind, first variable, count, basis)``, the
        matrices they multiply (V, nt, nt) and the indices of the nonnegative ones, for
        the self terms of the Lorentz items among ``items[a]`` and the ``pairs``."""
        layout: list[tuple] = []
        mats: list[np.ndarray] = []
        nonneg: list[int] = []
        nv = 0

        def add(a: int, b: int, kind: str, M: np.ndarray, basis: object = None) -> None:
            nonlocal nv
            layout.append((a, b, kind, nv, M.shape[0], basis))
            if kind in ("t", "n"):
                nonneg.append(nv)
            mats.append(M)
            nv += M.shape[0]

        for a, b in pairs:
            ia, ib = items[a], items[b]
            if a == b:                                          # t_a J(s_a)
                m = ia.rows.shape[0]
                add(a, a, "t", (ia.rows.T @ (np.r_[1.0, -np.ones(m - 1)][:, None]
                                             * ia.rows))[None])
            elif ia.kind == "nn" and ib.kind == "nn":
                X = ia.rows.T @ ib.rows
                add(a, b, "n", (X + X.T)[None])
            elif ia.kind == "nn" or ib.kind == "nn":
                nn, soc = (a, b) if ia.kind == "nn" else (b, a)
                X = np.einsum("i,cj->cij", items[nn].rows[0], items[soc].rows)
                add(nn, soc, "w", X + np.swapaxes(X, 1, 2))
            else:
                ma, mb = ia.rows.shape[0], ib.rows.shape[0]
                basis, Nb, emb = _pair_basis(ma, mb, self.hermitian)
                X = np.einsum("pi,vpq,qj->vij", ia.rows, Nb, ib.rows)
                add(a, b, "L", X + np.swapaxes(X, 1, 2), (basis, emb))
        return layout, (np.concatenate(mats) if mats else np.zeros((0, self.nt, self.nt))), \
            nonneg

    def _pairs(self, items: tuple[Item, ...]) -> list[tuple[int, int]]:
        """Self terms of the Lorentz items and every pair of items, except two region
        functionals (their product adds nothing over the cell being a cone)."""
        out = [(a, a) for a, it in enumerate(items) if it.kind == "soc"]
        for a in range(len(items)):
            for b in range(a + 1, len(items)):
                if isinstance(items[a].key, tuple) and isinstance(items[b].key, tuple):
                    continue
                out.append((a, b))
        return out

    def solve(self, functionals: dict | None = None) -> Certificate | None:
        """Maximise ``lam`` over certificates for the cone ``{z : l . z >= 0}`` (one
        Clarabel solve of a ``nt``-square PSD block, one small PSD block per pair of
        Lorentz items, Lorentz and nonnegative multipliers), then :meth:`check`; None if
        the solve fails or the certificate does not survive the check."""
        import scipy.sparse as sp

        items = self.items(functionals or {})
        nt, d = self.nt, self.d
        layout, mats, nonneg = self._columns(items, self._pairs(items))
        rI, cI, sc = _svec_index(nt)
        E = np.zeros((nt, nt))
        E[:d, :d] = np.eye(d)
        # variable 0 is lam; the multipliers follow
        Apsd = np.column_stack([E[rI, cI] * sc, (mats[:, rI, cI] * sc).T])
        nv = Apsd.shape[1]
        hmax = max(1.0, float(np.max(np.abs(self.H))))
        cl = _clarabel()
        # one COO assembly: the PSD block's rows, then -I on the nonnegative multipliers,
        # -I on each Lorentz multiplier and the embedding of each pair's Lambda
        pr, pc = np.nonzero(Apsd)
        data, ri, ci = [Apsd[pr, pc]], [pr], [pc]
        nrow = Apsd.shape[0]
        cones = [cl.PSDTriangleConeT(nt)]
        if nonneg:
            idx = np.array(nonneg) + 1
            data.append(-np.ones(idx.size))
            ri.append(nrow + np.arange(idx.size))
            ci.append(idx)
            nrow += idx.size
            cones.append(cl.NonnegativeConeT(idx.size))
        for _, _, kind, first, count, basis in layout:
            if kind == "w":
                data.append(-np.ones(count))
                ri.append(nrow + np.arange(count))
                ci.append(1 + first + np.arange(count))
                nrow += count
                cones.append(cl.SecondOrderConeT(count))
            elif kind == "L":
                emb = basis[1]
                data.append(-emb.ravel())
                ri.append(nrow + np.repeat(np.arange(emb.shape[0]), emb.shape[1]))
                ci.append(np.tile(1 + first + np.arange(count), emb.shape[0]))
                nrow += emb.shape[0]
                k = int(round((math.sqrt(8 * emb.shape[0] + 1) - 1) / 2))
                cones.append(cl.PSDTriangleConeT(k))
        Acl = sp.csc_matrix((np.concatenate(data), (np.concatenate(ri), np.concatenate(ci))),
                            shape=(nrow, nv))
        Acl.eliminate_zeros()
        q = np.zeros(nv)
        q[0] = -1.0
        st = cl.DefaultSettings()
        st.verbose = False
        st.presolve_enable = False
        st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = 1e-8
        st.direct_solve_method = "faer"
        st.max_threads = 1
        # no iterative refinement of the KKT solves: 20-30 % faster on these dense PSD
        # blocks, same iterations and bounds measured -- and :meth:`check` re-derives every
        # certificate, so the bound never rests on the solver's accuracy
        st.iterative_refinement_enable = False
        for eta in (1e-7 * hmax, 1e-5 * hmax):
            b0 = (self.H - eta * np.eye(nt))[rI, cI] * sc
            b = np.concatenate([b0, np.zeros(Acl.shape[0] - b0.size)])
            try:
                sol = cl.DefaultSolver(sp.csc_matrix((nv, nv)), q, Acl, b, cones, st).solve()
            except (RuntimeError, ValueError):              # pragma: no cover
                return None
            if str(sol.status) not in _OK:
                continue
            x = np.asarray(sol.x)
            if not np.all(np.isfinite(x)):
                continue
            blocks = []
            for a, b_, kind, first, count, basis in layout:
                v = x[1 + first:1 + first + count]
                if kind in ("t", "n"):
                    blocks.append((a, b_, float(v[0])))
                elif kind == "w":
                    blocks.append((a, b_, v.copy()))
                else:
                    blocks.append((a, b_, np.tensordot(v, basis[0], axes=1)))
            X = np.zeros((nt, nt))
            zd = np.asarray(sol.z)[:rI.size]
            X[rI, cI] = zd / sc
            X[cI, rI] = zd / sc
            V = np.linalg.eigh(X[:d, :d])[1]
            cert = self.check(Certificate(float(x[0]), items, tuple(blocks), V[:, -1],
                                          V[:, -2]))
            if cert is not None:
                return cert
        return None


_BASES: dict = {}


def _pair_basis(ma: int, mb: int, hermitian: bool = True
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For a pair of Lorentz items: the ``Lambda`` basis (V, 4, 4) (complex Hermitian as
    soon as one item has 4 entries, unless ``hermitian=False``), the bilinear forms it
    gives (V, ma, mb) and the map from its parameters to the PSD-triangle vector of the
    real embedding (svec, V); cached."""
    cplx = hermitian and (ma > 3 or mb > 3)
    key = (ma, mb, cplx)
    if key not in _BASES:
        basis = np.array(_lambda_basis(cplx))
        emb = np.array([_embed(B) for B in basis])
        er, ec, es = _svec_index(emb.shape[1])
        _BASES[key] = (basis, np.array([lorentz_pairing(B, ma, mb) for B in basis]),
                       (emb[:, er, ec] * es).T)
    return _BASES[key]


def _lambda_basis(complex_: bool) -> list[np.ndarray]:
    """A basis of the 4 x 4 real symmetric (or Hermitian) matrices, orthonormal for the
    trace product, as the parameters of a pair's ``Lambda``."""
    out = []
    for i in range(4):
        for j in range(i, 4):
            B = np.zeros((4, 4), dtype=complex if complex_ else float)
            if i == j:
                B[i, i] = 1.0
            else:
                B[i, j] = B[j, i] = 1.0 / math.sqrt(2.0)
            out.append(B)
    if complex_:
        for i in range(4):
            for j in range(i + 1, 4):
                B = np.zeros((4, 4), dtype=complex)
                B[i, j], B[j, i] = 1j / math.sqrt(2.0), -1j / math.sqrt(2.0)
                out.append(B)
    return out


def _embed(B: np.ndarray) -> np.ndarray:
    """The real symmetric matrix that is PSD iff the Hermitian ``B`` is: ``B`` itself if
    real, else ``[[Re, -Im], [Im, Re]]``."""
    if not np.iscomplexobj(B):
        return B
    return np.block([[B.real, -B.imag], [B.imag, B.real]])
