"""Conic forms of a stack of friction cones: ``x in K`` as ``A x in C_1 x ... x C_p``.

What a conic solver is handed for the product cone ``K = K_1 x ... x K_k`` of a
grasp's contacts (thesis §3.4, eqs. 3.42-3.46): the exact form (second-order
and nonnegative blocks, :func:`conic_form`) or an inscribed polyhedral one
(:func:`pyramid_form`), with the rows that say which contact each block belongs
to.  The cones themselves (membership, margins, projections, pyramids) are
:mod:`gforce.cones`'.

>>> from gforce.cones import ContactCone
>>> f = conic_form([ContactCone("point", mu=0.5), ContactCone("frictionless")])
>>> f.A.shape, f.blocks, f.normals.tolist()
((4, 4), (('soc', 3), ('nonneg', 1)), [2, 3])
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._validate import as_int
from .cones import ContactCone, ContactModel
from .errors import ContactError

__all__ = ["ConicForm", "conic_form", "pyramid_form"]


@dataclass(frozen=True)
class ConicForm:
    """``x in K`` as ``A x in C_1 x ... x C_p`` for a stack of contacts.

    ``A`` has shape (rows, n); ``blocks`` lists ``(kind, size)`` with ``kind``
    ``"nonneg"`` or ``"soc"`` (first entry of a second-order block is the
    bound ``t`` in ``t >= ||rest||``), in the order of ``A``'s rows.
    ``normals`` (k,) indexes ``f_n`` of every contact within ``x``; ``offsets``
    (k + 1,) are the contacts' first indices in ``x``.  ``A @ e_n(i)``
    restricted to contact ``i``'s rows is the margin direction: the margin
    of contact ``i`` is ``>= t`` iff ``A_i (x_i - t e_n) in C_i``.
    """

    A: np.ndarray
    blocks: tuple[tuple[str, int], ...]
    normals: np.ndarray
    offsets: np.ndarray
    row_contact: np.ndarray


def _cone_rows(cone: ContactCone) -> list[tuple[str, np.ndarray]]:
    m = cone.model
    mu, g = cone.mu, cone.gamma
    if m in (ContactModel.FRICTIONLESS, ContactModel.PLANAR_FRICTIONLESS):
        return [("nonneg", np.array([[1.0]]))]
    if m is ContactModel.PLANAR_POINT_WITH_FRICTION:
        if mu == 0.0:
            # |f_t| <= 0 says nothing about f_n: add f_n >= 0 explicitly.
            return [("nonneg", np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))]
        return [("nonneg", np.array([[-1.0, mu], [1.0, mu]]))]
    if m is ContactModel.POINT_WITH_FRICTION:
        soc = ("soc", np.array([[0.0, 0.0, mu], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
        if mu == 0.0:
            # ||f_t|| <= 0 forces f_t = 0 but leaves f_n free: add f_n >= 0.
            return [soc, ("nonneg", np.array([[0.0, 0.0, 1.0]]))]
        return [soc]
    if cone.elliptic:
        # (f_n, f_t / mu, m_n / gamma) in SOC4
        return [("soc", np.array([[0, 0, 1.0, 0], [1 / mu, 0, 0, 0], [0, 1 / mu, 0, 0],
                                  [0, 0, 0, 1 / g]]))]
    return [("soc", np.array([[0, 0, mu, 0], [1.0, 0, 0, 0], [0, 1.0, 0, 0]])),
            ("nonneg", np.array([[0, 0, g, -1.0], [0, 0, g, 1.0]]))]


def _stack(cones: Sequence[ContactCone], per_cone) -> ConicForm:
    dims = [c.dim for c in cones]
    offsets = np.concatenate([[0], np.cumsum(dims)]).astype(int)
    n = int(offsets[-1])
    pieces: list[tuple[int, str, np.ndarray]] = []
    for i, c in enumerate(cones):
        for kind, rows in per_cone(c):
            pieces.append((i, kind, rows))
    total = sum(r.shape[0] for _, _, r in pieces)
    A = np.zeros((total, n))
    blocks = []
    row_contact = np.empty(total, dtype=int)
    r0 = 0
    for i, kind, rows in pieces:
        A[r0:r0 + rows.shape[0], offsets[i]:offsets[i + 1]] = rows
        row_contact[r0:r0 + rows.shape[0]] = i
        blocks.append((kind, rows.shape[0]))
        r0 += rows.shape[0]
    normals = np.array([offsets[i] + c.normal_index for i, c in enumerate(cones)], dtype=int)
    return ConicForm(A, tuple(blocks), normals, offsets, row_contact)


def _check_cones(cones: Any) -> tuple[ContactCone, ...]:
    if not isinstance(cones, (list, tuple)) or not cones or not all(
            isinstance(c, ContactCone) for c in cones):
        raise ContactError("cones", f"expected a non-empty sequence of ContactCone, got "
                           f"{cones!r:.80}", value=cones)
    return tuple(cones)


def conic_form(cones: Sequence[ContactCone]) -> ConicForm:
    """Exact conic form of the product cone ``K = K_1 x ... x K_k``."""
    return _stack(_check_cones(cones), _cone_rows)


def pyramid_form(cones: Sequence[ContactCone], edges: int = 4) -> ConicForm:
    """Inscribed polyhedral form: every block ``"nonneg"`` (``-pyramid(edges) x >= 0``)."""
    cones = _check_cones(cones)
    edges = _edges(edges)
    return _stack(cones, lambda c: [("nonneg", -c.pyramid(edges))])


def _edges(edges: Any) -> int:
    return as_int(edges, "edges", lo=3, hi=4096)
