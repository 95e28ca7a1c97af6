"""Checked SDP bounds over the Voronoi cells of a grasp's local minimisers (no symmetry).

On a grasp whose ``f(z) = h_{W'}(z)`` (the support function of ``W' = A^{-1} W``, see
:mod:`.sdp_bound`) has several local minima of nearly the same value -- four fingers
around a ball, not exactly symmetric -- one relaxation over all directions mixes them and
falls several per cent short, and no symmetry carries one cell's certificate to the
others (:mod:`.symmetry`).  :func:`voronoi_bound` instead splits the directions into the
Voronoi cells of the local minimisers ``c_k`` (found by the caller's descent) and
certifies each cell on its own:

* the region of cell ``k`` is the polyhedral cone ``R_k = {z : (c_k - c_j) . z >= 0, j in
  N_k}`` with ``N_k`` the ``n_facets`` nearest other centres -- a superset of the Voronoi
  cell ``V_k = {z : c_k . z >= c_j . z for all j}``; every ``z`` lies in the ``V_k`` of its
  nearest centre, so the regions cover every direction whatever the centres are;
* a region whose bound stays below ``target`` is split in two by the relaxation's own
  hint ``m`` (its dominant direction): ``{z in R : (c - m) . z >= 0}`` and ``{z in R :
  (m - c) . z >= 0}`` cover ``R``, and each part is certified again;
* the bound is the smallest certified bound over the leaves -- a lower bound on ``f``
  over every unit ``z`` because the leaves cover the sphere and each certificate is
  re-checked in floating point (:meth:`LorentzSDP.check`).

Nothing depends on the centres being exact minimisers: they only shape the cells.
"""

from __future__ import annotations

import math

import numpy as np

from .sdp_bound import LorentzSDP

__all__: list[str] = []

#: facets of a cell kept in its SDP (the nearest other centres)
_CELL_FACETS = 10
#: a hint closer than this (radians) to its cell's centre does not split the cell
_SPLIT_MIN_ANGLE = 0.05


def distinct_directions(Z: np.ndarray, F: np.ndarray, min_angle: float) -> np.ndarray:
    """The rows of Z (N, d) (unit) taken by increasing value F (N,), each kept if it is
    more than ``min_angle`` radians from every row kept before: (m, d).

    >>> Z = np.array([[1.0, 0.0], [0.999, 0.0447], [0.0, 1.0]])
    >>> distinct_directions(Z, np.array([1.0, 0.9, 2.0]), 0.1).round(3).tolist()
    [[0.999, 0.045], [0.0, 1.0]]
    """
    cos = math.cos(min_angle)
    kept: list[np.ndarray] = []
    for j in np.argsort(F, kind="stable"):
        if all(float(Z[j] @ c) < cos for c in kept):
            kept.append(Z[j])
    return np.array(kept) if kept else np.zeros((0, Z.shape[1]))


def voronoi_bound(sdp: LorentzSDP, centres: np.ndarray, target: float, max_solves: int
                  ) -> tuple[float, int]:
    """A checked lower bound on ``f`` over all directions from the cells of ``centres``
    (m, d) (unit rows, m >= 1): ``(bound, n_solves)`` in the units of ``f``.

    Cells whose bound is below ``target`` are split by their relaxation's hint (at most
    ``max_solves`` SDP solves in all); the result is the smallest leaf bound (0 if a cell
    could not be certified at all, or the budget ran out before every cell was).
    """
    hermitian = sdp.hermitian
    try:
        return _leaves(sdp, centres, target, max_solves)
    finally:
        sdp.hermitian = hermitian


def _leaves(sdp: LorentzSDP, centres: np.ndarray, target: float, max_solves: int
            ) -> tuple[float, int]:
    m = centres.shape[0]
    if m == 1:
        cert = sdp.solve()
        return sdp.bound(cert), 1
    work: list[tuple[np.ndarray, dict]] = []
    for k in range(m):
        dist = np.linalg.norm(centres - centres[k], axis=1)
        near = [int(j) for j in np.argsort(dist)[1:1 + _CELL_FACETS]]
        work.append((centres[k], {j: centres[k] - centres[j] for j in near}))
    bound = math.inf
    n_solves = 0
    n_split = 0
    while work:
        if n_solves >= max_solves:
            return 0.0, n_solves
        c, functionals = work.pop()
        # the real-symmetric pairings first (a third cheaper), the full Hermitian ones
        # if that falls short
        b, cert = 0.0, None
        for herm in (False, True):
            sdp.hermitian = herm
            cert = sdp.solve(functionals)
            n_solves += 1
            b = sdp.bound(cert)
            if b >= target:
                break
        if b >= target or cert is None or cert.hint is None:
            bound = min(bound, b)
            continue
        # the relaxation's dominant direction, with the sign that lies in the region
        h = cert.hint
        L = np.array(list(functionals.values()))
        h = h if np.sum(L @ h >= 0) >= np.sum(L @ -h) else -h
        if math.acos(min(1.0, abs(float(h @ c)))) < _SPLIT_MIN_ANGLE:
            bound = min(bound, b)             # a split would not separate anything
            continue
        n_split += 1
        key_c, key_h = ("s", n_split, 0), ("s", n_split, 1)
        work.append((c, {**functionals, key_c: c - h}))
        work.append((h, {**functionals, key_h: h - c}))
    return (0.0 if not math.isfinite(bound) else bound), n_solves
