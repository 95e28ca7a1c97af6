"""Driftless control systems ``p_dot = sum_i X_i(p) w_i``, their Lie brackets
with exact derivatives, and the Chow rank test (thesis Algorithm 4.2).

The Lie bracket is the thesis' eq. 4.20,
``[X, Y] = (dY/dp) X - (dX/dp) Y``.  A bracket is named by a **word**: an
integer ``i`` (1-based, the thesis' ``X_i``) or a pair ``(a, b)`` of words for
``[a, b]``; so ``(1, 2)`` is ``X_3 = [X_1, X_2]`` and ``(1, (1, 2))`` is
``X_4 = [X_1, X_3]``.  Brackets are computed on Taylor jets
(:mod:`gforce.rolling.jets`): the fields are evaluated once as jets of order
``L - 1`` (``L`` the longest word) and differentiated exactly, so brackets are
exact to rounding.

:meth:`DriftlessSystem.accessibility` is Algorithm 4.2: the rank of
``{X_1, X_2, [X_1, X_2], ...}`` at ``p``, over a Lyndon (Hall) basis of the
free Lie algebra up to the given depth (depth 3: the thesis' ``X_1 ... X_5``).
By Chow's theorem (analytic fields, constant rank) rank ``n`` means every
configuration near ``p`` is reachable; a lower rank ``k`` is the dimension of
the orbit through ``p``.

>>> import numpy as np
>>> from gforce.rolling import VectorFieldSystem
>>> car = VectorFieldSystem(lambda p: [[np.cos(p[2]), 0.0], [np.sin(p[2]), 0.0], [0.0, 1.0]], 3)
>>> car.lie_bracket(1, 2, [0.0, 0.0, 0.0]).round(12).tolist()
[0.0, -1.0, 0.0]
>>> car.accessibility_rank([0.0, 0.0, 0.3], depth=2)
3
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Union

import numpy as np

from .._validate import as_vector
from ..errors import ValidationError
from . import jets as jt
from .jets import Jet

__all__ = [
    "Word",
    "Accessibility",
    "DriftlessSystem",
    "VectorFieldSystem",
    "lyndon_words",
    "hall_basis",
    "word_length",
    "bracket_jets",
]

Word = Union[int, tuple["Word", "Word"]]  # noqa: UP007 (a recursive alias needs Union)


def word_length(w: Word) -> int:
    """Number of generators in the bracket word ``w``."""
    if isinstance(w, tuple):
        return word_length(w[0]) + word_length(w[1])
    return 1


def lyndon_words(m: int, depth: int) -> list[tuple[int, ...]]:
    """Lyndon words over ``1..m`` of length <= ``depth``, by length then
    lexicographically (Duval's algorithm)."""
    out: list[tuple[int, ...]] = []
    w = [0]
    while w:
        out.append(tuple(x + 1 for x in w))
        k = len(w)
        w = [w[i % k] for i in range(depth)]
        while w and w[-1] == m - 1:
            w.pop()
        if w:
            w[-1] += 1
    out.sort(key=lambda t: (len(t), t))
    return out


def _standard_bracket(word: tuple[int, ...], lyndon: set[tuple[int, ...]]) -> Word:
    if len(word) == 1:
        return word[0]
    for i in range(1, len(word)):  # longest proper Lyndon suffix
        if word[i:] in lyndon:
            return (_standard_bracket(word[:i], lyndon), _standard_bracket(word[i:], lyndon))
    raise AssertionError("a Lyndon word of length > 1 has a proper Lyndon suffix")


def hall_basis(m: int, depth: int) -> list[Word]:
    """Bracket words of the Lyndon basis of the free Lie algebra on ``m``
    generators, up to length ``depth`` (2 generators, depth 3:
    ``1, 2, (1, 2), (1, (1, 2)), ((1, 2), 2)``)."""
    ws = lyndon_words(m, depth)
    s = set(ws)
    return [_standard_bracket(w, s) for w in ws]


def bracket_jets(fields: Jet, words: Sequence[Word]) -> dict[Word, Jet]:
    """Every bracket in ``words`` (and its sub-brackets) as a jet.

    ``fields`` (*batch, n, m): the vector fields as jets in the ``n``
    coordinates, of order ``>= L - 1`` for the longest word length ``L``.
    A bracket of length ``l`` comes out with order ``order - l + 1``.
    """
    memo: dict[Word, Jet] = {}

    def ev(w: Word) -> Jet:
        if w in memo:
            return memo[w]
        if isinstance(w, tuple):
            A, B = ev(w[0]), ev(w[1])
            k = min(A.order, B.order) - 1
            A1, B1 = A.truncate(k), B.truncate(k)
            # [A, B] = (dB/dp) A - (dA/dp) B   (eq. 4.20)
            dB = B.truncate(k + 1).gradient()
            dA = A.truncate(k + 1).gradient()
            r = (dB * A1[..., None, :]).sum(-1) - (dA * B1[..., None, :]).sum(-1)
        else:
            r = fields[..., w - 1]
        memo[w] = r
        return r

    for w in words:
        ev(w)
    return memo


@dataclass(frozen=True)
class Accessibility:
    """Result of the Chow rank test (Algorithm 4.2) at one configuration.

    ``matrix`` (n, k): the brackets ``words`` as columns (the thesis'
    ``nabla(p)``); ``singular_values`` of the matrix with columns scaled to
    unit length (zero columns dropped); ``rank`` the number of those above
    ``tol`` times the largest.
    """

    dim: int
    depth: int
    words: tuple[Word, ...]
    matrix: np.ndarray
    singular_values: np.ndarray
    rank: int
    tol: float

    @property
    def full(self) -> bool:
        """True if the brackets span the whole tangent space (rank = dim)."""
        return self.rank == self.dim


def _numerical_rank(A: np.ndarray, tol: float) -> tuple[np.ndarray, int]:
    norms = np.linalg.norm(A, axis=0)
    scale = norms.max(initial=0.0)
    keep = norms > 1e-14 * max(scale, 1.0)
    if not keep.any():
        return np.zeros(0), 0
    s = np.linalg.svd(A[:, keep] / norms[keep], compute_uv=False)
    return s, int(np.count_nonzero(s > tol * s[0]))


class DriftlessSystem(ABC):
    """A driftless control-affine system ``p_dot = X(p) w`` on ``R^dim``
    (``X`` (dim, inputs)), with exact Lie brackets and the Chow rank test.

    Subclasses implement :meth:`fields_jet` (the vector fields on a jet of
    configurations) and may override :meth:`_base` to accept richer
    configuration objects (a :class:`RollingPair` takes
    :class:`~gforce.contact.ContactCoordinates`).
    """

    dim: int
    inputs: int

    @abstractmethod
    def fields_jet(self, P: Jet, context: Any = None) -> Jet:
        """The vector fields (*batch, dim, inputs) on the configuration jet ``P``
        (*batch, dim) in ``dim`` variables."""

    def _base(self, p: Any) -> tuple[np.ndarray, Any]:
        """``(coordinates (dim,), context)`` of a configuration."""
        return as_vector(p, "p", self.dim), None

    # -- public API ---------------------------------------------------------------
    def vector_fields(self, p: Any) -> np.ndarray:
        """``X(p)`` (dim, inputs): column ``i`` is ``X_{i+1}`` (eq. 4.18)."""
        x, ctx = self._base(p)
        return self.fields_jet(jt.variables(x, 0), ctx).value

    def rates(self, p: Any, w: Any) -> np.ndarray:
        """``p_dot = X(p) w`` (dim,) for the inputs ``w`` (inputs,)."""
        ww = as_vector(w, "w", self.inputs)
        return self.vector_fields(p) @ ww

    def _check_word(self, w: Any, name: str) -> Word:
        if isinstance(w, tuple) and len(w) == 2:
            return (self._check_word(w[0], name), self._check_word(w[1], name))
        if isinstance(w, (int, np.integer)) and not isinstance(w, bool):
            if 1 <= int(w) <= self.inputs:
                return int(w)
        raise ValidationError(
            name,
            f"a bracket word is an input index 1..{self.inputs} or a pair of words, got {w!r}",
            value=w,
        )

    def brackets(self, p: Any, words: Sequence[Any]) -> np.ndarray:
        """The brackets ``words`` at ``p`` as columns, shape (dim, len(words))."""
        ws = [self._check_word(w, f"words[{i}]") for i, w in enumerate(words)]
        if not ws:
            return np.zeros((self.dim, 0))
        x, ctx = self._base(p)
        L = max(word_length(w) for w in ws)
        F = self.fields_jet(jt.variables(x, L - 1), ctx)
        memo = bracket_jets(F, ws)
        return np.stack([memo[w].value for w in ws], axis=-1)

    def lie_bracket(self, X: Any, Y: Any, p: Any) -> np.ndarray:
        """``[X, Y](p)`` (dim,) for bracket words ``X``, ``Y`` (eq. 4.20)."""
        wx = self._check_word(X, "X")
        wy = self._check_word(Y, "Y")
        return self.brackets(p, [(wx, wy)])[:, 0]

    def accessibility(self, p: Any, depth: int = 3, *, tol: float = 1e-9) -> Accessibility:
        """Algorithm 4.2 at ``p``: the brackets of a Hall basis up to length
        ``depth`` and their rank (see :class:`Accessibility`)."""
        if not isinstance(depth, (int, np.integer)) or isinstance(depth, bool) or depth < 1:
            raise ValidationError("depth", f"must be an integer >= 1, got {depth!r}", value=depth)
        if not (0.0 < tol < 1.0):
            raise ValidationError("tol", f"must lie in (0, 1), got {tol!r}", value=tol)
        words = tuple(hall_basis(self.inputs, int(depth)))
        A = self.brackets(p, words)
        s, r = _numerical_rank(A, tol)
        return Accessibility(self.dim, int(depth), words, A, s, r, tol)

    def accessibility_rank(self, p: Any, depth: int = 3) -> int:
        """Rank of the Lie algebra of the fields at ``p`` up to ``depth`` (Algorithm 4.2)."""
        return self.accessibility(p, depth).rank


class VectorFieldSystem(DriftlessSystem):
    """A driftless system from a function ``fields(p) -> (dim, inputs)``
    written with NumPy operations (it is evaluated on Taylor jets; entries may be
    plain numbers).

    ``fields`` takes ``p`` (dim,) and returns a nested sequence or array of shape
    (dim, inputs).
    """

    def __init__(self, fields: Callable[[Any], Any], dim: int, inputs: int | None = None) -> None:
        if not callable(fields):
            raise ValidationError("fields", f"must be callable, got {type(fields).__name__}")
        if not isinstance(dim, (int, np.integer)) or dim < 1:
            raise ValidationError("dim", f"must be a positive integer, got {dim!r}", value=dim)
        self._fields = fields
        self.dim = int(dim)
        probe = self._evaluate(jt.variables(np.zeros(self.dim), 0))
        m = probe.shape[-1]
        if inputs is not None and inputs != m:
            raise ValidationError("inputs", f"fields give {m} inputs, not {inputs}", value=inputs)
        self.inputs = int(m)

    def _evaluate(self, P: Jet) -> Jet:
        try:
            r = self._fields(P)
            rows = [[jt.as_jet(e, P.space) for e in row] for row in r]
            F = jt.stack([jt.stack(row, axis=-1) for row in rows], axis=-2)
        except (TypeError, ValueError) as exc:
            raise ValidationError(
                "fields",
                f"could not evaluate the vector fields on Taylor jets ({exc}); write them with "
                "NumPy functions and return a (dim, inputs) nested sequence",
            ) from None
        if F.shape[-2] != self.dim:
            raise ValidationError("fields", f"returned {F.shape[-2]} rows, expected {self.dim}")
        return F

    def fields_jet(self, P: Jet, context: Any = None) -> Jet:
        if P.ndim != 1:
            return jt.stack([self.fields_jet(P[i]) for i in range(P.shape[0])], axis=0)
        return self._evaluate(P)
