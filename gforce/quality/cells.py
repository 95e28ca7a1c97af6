"""Checked SDP bounds over the Voronoi cells of a grasp's local minimisers (no symmetry).

On a grasp whose ``f(z) = h_{W'}(z)`` (the support function of ``W' = A^{-1} W``, see
:mod:`.sdp_bound`) has several local minima of nearly the same value -- four fingers
around a ball, not exactly symmetric -- one relaxation over all directions mixes them and
falls several per cent short, and no symmetry carries one cell's certificate to the
others (:mod:`.symmetry`).  :func:`voronoi_bound` instead splits the directions into the
Voronoi cells of the local minimisers ``c_k`` (found by the caller's descent) and
certifies each cell on its own:

* the region of cell ``k`` is the polyhedral cone ``R_k = {z : (c_k - c_j) . z >= 0, j in
  N_k}`` with ``N_k`` the ``_CELL_FACETS`` nearest other centres -- a superset of the Voronoi
  cell ``V_k = {z : c_k . z >= c_j . z for all j}``; every ``z`` lies in the ``V_k`` of its
  nearest centre, so the regions cover every direction whatever the centres are;
* every cell's relaxation hint is probed for an upper bound (where the relaxation is
  tight it is the cell's minimiser; the descent alone stalls on thin torsion cones);
* branch and bound: while the smallest cell bound is below ``(1 - rtol)`` times the upper
  bound, that cell ``R`` (centre ``c``) is split and its parts certified again -- in two
  by the relaxation's hint ``m`` if it lies away from ``c`` (``{z in R : (c - m) . z >=
  0}`` and ``{z in R : (m - c) . z >= 0}``), else in three across the moment matrix's
  second direction ``e`` (made orthogonal to ``c``): ``{e . z <= 0}``, ``{e . z >= 0,
  (c - e) . z >= 0}`` and ``{(e - c) . z >= 0}`` within ``R``.  Either family covers
  ``R``.  It stops at the solve budget, or when a split closes less than a tenth of the
  smallest bound's gap (a relaxation gap the cells cannot close: the caller's inner
  polytope goes on);
* the bound is the smallest certified bound over the leaves -- a lower bound on ``f``
  over every unit ``z`` because the leaves cover the sphere and each certificate is
  re-checked in floating point (:meth:`LorentzSDP.check`).

Nothing depends on the centres being exact minimisers: they only shape the cells.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from typing import Any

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


def voronoi_bound(sdp: LorentzSDP, centres: np.ndarray, probe: Callable[[np.ndarray], float],
                  rtol: float, max_solves: int) -> tuple[float, int]:
    """A checked lower bound on ``f`` over all directions from the cells of ``centres``
    (m, d) (unit rows, m >= 1): ``(bound, n_solves)`` in the units of ``f``.

    ``probe(h)`` evaluates ``f`` at ``h`` and ``-h`` (upper bounds) and returns the best
    upper bound so far: every cell's relaxation hint is probed -- on a cell where the
    relaxation is tight it is the cell's minimiser -- and a cell whose bound stays below
    ``(1 - rtol)`` times that upper bound is split by its hint (at most ``max_solves``
    SDP solves in all).  The result is the smallest leaf bound (0 if a cell could not be
    certified at all, or the budget ran out before every cell was).
    """
    hermitian = sdp.hermitian
    try:
        return _leaves(sdp, centres, probe, rtol, max_solves)
    finally:
        sdp.hermitian = hermitian


def _leaves(sdp: LorentzSDP, centres: np.ndarray, probe: Callable[[np.ndarray], float],
            rtol: float, max_solves: int) -> tuple[float, int]:
    """Branch and bound over the cells: solve every cell, then split the leaf with the
    smallest bound until it reaches ``(1 - rtol)`` times the upper bound."""
    m = centres.shape[0]
    n_solves = 0
    up = math.inf
    # leaves: (bound, tie, centre, functionals, certificate)
    leaves: list[tuple[float, int, np.ndarray, dict, Any]] = []

    def certify(c: np.ndarray, functionals: dict) -> None:
        nonlocal n_solves, up
        b, cert = 0.0, None
        # the real-symmetric pairings first (a third cheaper), the full Hermitian ones
        # if that falls short
        for herm in (False, True):
            sdp.hermitian = herm
            cert = sdp.solve(functionals)
            n_solves += 1
            b = sdp.bound(cert)
            up = probe(cert.hint if cert is not None and cert.hint is not None else c)
            if b >= (1.0 - rtol) * up:
                break
        heapq.heappush(leaves, (b, n_solves, c, functionals, cert))

    for k in range(m):
        if n_solves >= max_solves:
            return 0.0, n_solves
        dist = np.linalg.norm(centres - centres[k], axis=1)
        near = [int(j) for j in np.argsort(dist)[1:1 + _CELL_FACETS]]
        certify(centres[k], {j: centres[k] - centres[j] for j in near})
    n_split = 0
    stalled, last = 0, -math.inf
    while True:
        b, _, c, functionals, cert = leaves[0]
        # a split that closes less than a tenth of the smallest bound's gap: the
        # relaxation's gap is not one the cells can close
        stalled = stalled + 1 if b <= last + 0.1 * ((1.0 - rtol) * up - last) else 0
        last = b
        if b >= (1.0 - rtol) * up or cert is None or cert.hint is None or \
                n_solves >= max_solves or stalled >= 1:
            return b, n_solves
        heapq.heappop(leaves)
        # the relaxation's dominant direction, with the sign that lies in the region
        h = cert.hint
        if functionals:
            L = np.array(list(functionals.values()))
            h = h if np.sum(L @ h >= 0) >= np.sum(L @ -h) else -h
        elif h @ c < 0:
            h = -h
        n_split += 1
        key_a, key_b = ("s", n_split, 0), ("s", n_split, 1)
        if math.acos(min(1.0, abs(float(h @ c)))) >= _SPLIT_MIN_ANGLE:
            # the relaxation found a second minimiser in the cell: one part each
            certify(c, {**functionals, key_a: c - h})
            certify(h, {**functionals, key_b: h - c})
        else:
            # the relaxation mixes the centre with points along its second moment
            # direction e (orthogonal to c): three parts, {e . z <= 0}, {e . z >= 0,
            # (c - e) . z >= 0} and {(e - c) . z >= 0}, which cover the cell
            e = cert.spread - (cert.spread @ c) * c
            e /= np.linalg.norm(e)
            if functionals:
                e = e if np.sum(L @ e >= 0) >= np.sum(L @ -e) else -e
            key_c = ("s", n_split, 2)
            certify(c, {**functionals, key_a: -e})
            certify(c, {**functionals, key_b: e, key_c: c - e})
            certify(e, {**functionals, key_c: e - c})
