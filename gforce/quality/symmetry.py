"""Symmetries of a spatial grasp and task, and the SDP bound over one cell of their orbit.

A rotation or reflection ``Q`` of the object frame that maps every contact (point, inward
normal, model, ``mu``, ``gamma``) onto a contact ``pi(i)`` maps wrenches by ``R_w =
diag(Q, det(Q) Q)`` (moments are pseudovectors) and contact forces by orthogonal
contact-frame maps ``Q_i`` that preserve the cones: ``R_w G_i = G_pi(i) Q_i``.  If ``R_w``
also preserves the task (``R_w A R_w^T = A``, a centred task), then ``T = R_w`` is an
orthogonal map of task coordinates with ``f(T z) = f(z)`` (``f`` the support function of
``W'``, :mod:`.sdp_bound`), and the cone coordinates ``s`` of the relaxation move by Lorentz
automorphisms ``S`` (``A_K'^T S = Q_i A_K^T`` blockwise).

**How the symmetry is used -- and why the bound does not depend on it being exact.**  The
orbit ``{c_k = T_k c}`` of a generic direction ``c`` (near a minimiser of ``f``) splits the
directions into the Voronoi cells ``V_k = {z : z . c_k >= z . c_j for all j}``, which cover
``R^d`` whatever the numbers ``c_k`` are.  Each cell is relaxed to a cone with a few of its
facets (``(c_k - c_j) . z >= 0`` for the nearest ``c_j``): a superset, so a bound on it
holds on ``V_k``.  One SDP (:meth:`~.sdp_bound.LorentzSDP.solve`) certifies the cell of
``c``; its certificate is carried to every other cell by the symmetry
(:meth:`~.sdp_bound.Certificate.moved`) and **checked there in floating point against that
cell's own data**, exactly like a solver's output; a cell whose moved certificate fails is
solved on its own.  The symmetry only proposes certificates; the lower bound is the least
of the checked ones.  On one cell the relaxation is as tight as on a grasp without
symmetry (a single minimiser per cell), whereas on all directions at once it mixes the
orbit of minimisers and can be 2-8 % low (three fingers at 120 deg or four soft fingers at
90 deg on a sphere's equator).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .reachable import _ReachableSet
from .sdp_bound import LorentzSDP, lorentz_lift

__all__: list[str] = []

#: relative tolerance of the symmetry search (positions, normals, G blocks)
_TOL = 1e-9
#: facets of a Voronoi cell kept in its SDP (the nearest orbit points)
_CELL_FACETS = 6


@dataclass(frozen=True)
class Symmetry:
    """``T`` (d, d) orthogonal with ``f(T z) = f(z)``; ``item_map`` sends an s-item of
    :class:`~.sdp_bound.LorentzSDP` to its image, ``lifts`` a Lorentz s-item to ``(S, U)``
    (its automorphism and the 2 x 2 lift)."""

    T: np.ndarray
    item_map: dict
    lifts: dict


def _contact_geometry(W: _ReachableSet) -> tuple[np.ndarray, np.ndarray]:
    """Points (k, 3) and inward normals (k, 3) of the contacts, read off ``G``.

    With an orthonormal contact frame the moment columns are ``p x f_c``, so
    ``p = 1/2 sum_c f_c x m_c``; a frictionless contact (one column ``(n, p x n)``) gets
    the point of its line of action nearest the origin, ``n x m``.
    """
    P, N = [], []
    offs = W.form.offsets
    for i, c in enumerate(W.cones):
        Gi = W.G[:, offs[i]:offs[i + 1]]
        f = Gi[:3, c.normal_index]
        if c.dim == 1:
            P.append(np.cross(f, Gi[3:, 0]) / float(f @ f))
        else:
            P.append(0.5 * sum(np.cross(Gi[:3, j], Gi[3:, j]) for j in range(3)))
        N.append(f / np.linalg.norm(f))
    return np.array(P), np.array(N)


def _procrustes(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """The orthogonal ``Q`` (reflections allowed) minimising ``|Q X - Y|``."""
    U, _, Vt = np.linalg.svd(Y @ X.T)
    return U @ Vt


def _rigid_maps(W: _ReachableSet) -> list[tuple[np.ndarray, list[int]]]:
    """Every ``(Q, pi)``: ``Q`` in O(3) mapping each contact ``i`` onto contact ``pi(i)``
    of the same model and parameters (points and normals to ``_TOL`` relative)."""
    P, N = _contact_geometry(W)
    k = len(W.cones)
    key = [(c.model, c.mu, c.gamma, c.elliptic) for c in W.cones]
    scale = max(1.0, float(np.max(np.abs(P))))
    tol = _TOL * scale

    def vecs(ids: list[int] | tuple[int, ...]) -> np.ndarray:
        return np.column_stack([v for i in ids for v in (P[i], N[i])])

    base = [0]                           # contacts whose points and normals span the most
    for i in range(1, k):
        if np.linalg.matrix_rank(vecs(base + [i]), tol) > np.linalg.matrix_rank(vecs(base),
                                                                                  tol):
            base.append(i)
        if np.linalg.matrix_rank(vecs(base), tol) == 3:
            break
    X = vecs(base)
    U, s, _ = np.linalg.svd(X)
    rank = int(np.sum(s > tol))
    out: list[tuple[np.ndarray, list[int]]] = []
    for images in itertools.permutations(range(k), len(base)):
        if any(key[j] != key[b] for j, b in zip(images, base, strict=True)):
            continue
        Y = vecs(images)
        Q0 = _procrustes(X, Y)
        cands = [Q0]
        if rank == 2:                    # a planar base: the mirror in its plane too
            u = U[:, 2]
            cands.append(Q0 @ (np.eye(3) - 2.0 * np.outer(u, u)))
        for Q in cands:
            if np.linalg.norm(Q @ X - Y) > tol:
                continue
            perm = []
            for i in range(k):
                dist = np.linalg.norm(P - Q @ P[i], axis=1) + np.linalg.norm(N - Q @ N[i],
                                                                             axis=1)
                j = int(np.argmin(dist))
                if dist[j] > tol or key[j] != key[i]:
                    break
                perm.append(j)
            else:
                if len(set(perm)) == k and not any(float(np.max(np.abs(Q - Q2))) < 1e-10
                                                   for Q2, _ in out):
                    out.append((Q, perm))
    return out


def symmetries(W: _ReachableSet, A: np.ndarray, sdp: LorentzSDP) -> list[Symmetry]:
    """The symmetries of a spatial grasp and centred task (the identity first), with their
    action on ``sdp``'s cone coordinates; ``[]`` for a planar grasp or when nothing but
    the identity was found.  A candidate is kept only if every relation holds to
    ``_TOL``: ``R_w A R_w^T = A``, ``R_w G_i = G_pi(i) Q_i`` with ``Q_i`` orthogonal, and
    each cone block of contact ``i`` maps onto one of ``pi(i)`` by a Lorentz automorphism
    (or a half-line onto a half-line) with a lift."""
    if W.d != 6:
        return []
    offs = W.form.offsets
    AK = W.form.A
    # the x-rows of every s-item, and the contact it belongs to
    info = []
    for it in sdp.s_items:
        cols = np.flatnonzero(np.any(it.rows != 0, axis=0)) - sdp.d
        i = int(W.form.row_contact[cols[0]])
        info.append((i, AK[cols][:, offs[i]:offs[i + 1]]))
    out: list[Symmetry] = []
    Anorm = float(np.linalg.norm(A))
    for Q, perm in _rigid_maps(W):
        Rw = np.zeros((6, 6))
        Rw[:3, :3] = Q
        Rw[3:, 3:] = np.linalg.det(Q) * Q
        if np.linalg.norm(Rw @ A @ Rw.T - A) > _TOL * Anorm:
            continue
        Qc = []
        for i in range(len(W.cones)):
            Gi, Gj = W.G[:, offs[i]:offs[i + 1]], W.G[:, offs[perm[i]]:offs[perm[i] + 1]]
            Qi = np.linalg.lstsq(Gj, Rw @ Gi, rcond=None)[0]
            ok = np.linalg.norm(Gj @ Qi - Rw @ Gi) <= _TOL * max(1.0, np.linalg.norm(Gi)) and \
                float(np.max(np.abs(Qi.T @ Qi - np.eye(Qi.shape[0])))) <= 1e-8
            if not ok:
                break
            Qc.append(Qi)
        else:
            sym = _item_action(sdp, info, perm, Qc, Rw)
            if sym is not None:
                out.append(sym)
    out.sort(key=lambda s: float(np.linalg.norm(s.T - np.eye(6))))
    return out if len(out) > 1 else []


def _item_action(sdp: LorentzSDP, info: list, perm: list[int], Qc: list[np.ndarray],
                 T: np.ndarray) -> Symmetry | None:
    """The images and automorphisms of ``sdp``'s s-items under one symmetry, or None."""
    item_map: dict = {}
    lifts: dict = {}
    by_contact: dict[int, list[int]] = {}
    for b, (i2, _) in enumerate(info):
        by_contact.setdefault(i2, []).append(b)
    for it, (i, R) in zip(sdp.s_items, info, strict=True):
        target = R @ Qc[i].T                             # rows r Q_i^T
        best = None
        for b in by_contact[perm[i]]:
            it2, R2 = sdp.s_items[b], info[b][1]
            if it2.kind != it.kind or R2.shape != R.shape:
                continue
            if it.kind == "nn":
                if np.linalg.norm(R2 - target) <= _TOL * max(1.0, np.linalg.norm(R)):
                    best = (b, None)
                    break
                continue
            S = np.linalg.solve(R2 @ R2.T, R2 @ target.T)   # R2^T S = Q_i R^T
            if np.linalg.norm(R2.T @ S - target.T) > 1e-8 * max(1.0, np.linalg.norm(R)) or \
                    abs(S[0, 0] - 1.0) > 1e-8 or np.linalg.norm(S[0, 1:]) + \
                    np.linalg.norm(S[1:, 0]) > 1e-8:
                continue
            u, _, vt = np.linalg.svd(S[1:, 1:])
            O = u @ vt
            U = lorentz_lift(O)
            if U is None:
                continue
            Sx = np.eye(S.shape[0])
            Sx[1:, 1:] = O
            best = (b, (Sx, U))
            break
        if best is None:
            return None
        item_map[it.key] = sdp.s_items[best[0]].key
        if best[1] is not None:
            lifts[it.key] = best[1]
    return Symmetry(T, item_map, lifts)


def _orbit(syms: list[Symmetry], c: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """Distinct orbit points (N, d) of ``c`` and, per symmetry, the index of its image."""
    pts: list[np.ndarray] = []
    index = []
    for s in syms:
        p = s.T @ c
        for j, q in enumerate(pts):
            if np.linalg.norm(p - q) <= 1e-6:
                index.append(j)
                break
        else:
            index.append(len(pts))
            pts.append(p)
    return np.array(pts), index


def cell_bound(sdp: LorentzSDP, syms: list[Symmetry], c: np.ndarray
               ) -> tuple[float, np.ndarray | None, int]:
    """A checked lower bound on ``f`` over all directions from the Voronoi cells of the
    orbit of ``c`` (unit, (d,)): ``(bound, hint, n_solves)`` -- 0 if some cell could not be
    certified.  ``hint`` is the first cell's relaxation's dominant direction."""
    pts, index = _orbit(syms, c)
    if pts.shape[0] == 1:                     # c is fixed by every symmetry: one cell
        cert = sdp.solve()
        return sdp.bound(cert), None if cert is None else cert.hint, 1
    dist = np.linalg.norm(pts - pts[0], axis=1)
    near = [int(j) for j in np.argsort(dist)[1:1 + _CELL_FACETS]]
    cert = sdp.solve({j: pts[0] - pts[j] for j in near})
    n_solves = 1
    if cert is None:
        return 0.0, None, n_solves
    bound = sdp.bound(cert)
    done = {0}
    for s, k in zip(syms, index, strict=True):
        if k in done:
            continue
        done.add(k)
        # the images of the first cell's facets: nearest orbit points to T c_j
        imgs = {}
        for j in near:
            img = int(np.argmin(np.linalg.norm(pts - s.T @ pts[j], axis=1)))
            imgs[j] = img
        if len(set(imgs.values())) < len(imgs) or k in imgs.values():
            moved = None
            functionals = {j: pts[k] - pts[j] for j in np.argsort(
                np.linalg.norm(pts - pts[k], axis=1))[1:1 + _CELL_FACETS]}
        else:
            functionals = {imgs[j]: pts[k] - pts[imgs[j]] for j in near}
            items = sdp.items(functionals)
            item_map = dict(s.item_map)
            item_map.update({("r", j): ("r", imgs[j]) for j in near})
            moved = sdp.check(cert.moved(items, item_map, s.lifts))
        if moved is None:
            moved = sdp.solve(functionals)
            n_solves += 1
            if moved is None:
                return 0.0, cert.hint, n_solves
        bound = min(bound, sdp.bound(moved))
    return bound, cert.hint, n_solves
