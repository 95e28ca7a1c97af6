"""Truncated multivariate Taylor series ("jets"): exact derivatives by forward-mode
automatic differentiation, for the Lie brackets of the rolling vector fields.

A :class:`Jet` holds the Taylor coefficients, up to total degree ``order``, of
an array of smooth functions of ``nvars`` variables about a base point:
``c[..., k]`` is the coefficient of the ``k``-th monomial ``x^alpha / 1`` (the
*Taylor* coefficient ``D^alpha f / alpha!``), monomials sorted by degree so
that truncation to a lower order is a prefix.  Arithmetic and the elementary
functions (:func:`sin`, :func:`cos`, :func:`sqrt`, :func:`exp`, :func:`log`,
:func:`arctan`, powers) propagate the coefficients exactly; the only error is
floating-point rounding (about ``1e-15`` relative per operation, so the
third-order brackets of the rolling vector fields come out to ``1e-13``
relative in practice; ``tests/test_rolling_jets.py`` checks this against
finite differences and closed forms).

Leading array dimensions broadcast as in NumPy, so one jet can carry a batch of
base points (the planners use order-0 and order-1 jets over whole batches).
NumPy ufuncs (``np.sin(jet)``, ``jet * array``) dispatch here, so a chart
written with NumPy functions, such as a
:class:`~gforce.surfaces.ParametricSurface`'s ``f``, can usually be evaluated on
jets unchanged.

>>> import numpy as np
>>> x = variables([0.3, 0.5], order=3)       # x0 = 0.3 + dx0, x1 = 0.5 + dx1
>>> f = np.sin(x[0]) * x[1] ** 2
>>> bool(np.isclose(f.derivative(0).derivative(0).value, -np.sin(0.3) * 0.25))
True
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from itertools import combinations_with_replacement
from typing import Any

import numpy as np

__all__ = [
    "JetSpace",
    "Jet",
    "jet_space",
    "variables",
    "constant",
    "as_jet",
    "stack",
    "sin",
    "cos",
    "exp",
    "log",
    "sqrt",
    "power",
    "arctan",
    "cross",
    "dot",
]


class JetSpace:
    """Monomials of degree <= ``order`` in ``nvars`` variables and the tables
    for multiplying and differentiating their coefficient vectors.

    Built once per ``(nvars, order)`` (:func:`jet_space` caches it).
    ``monomials`` (ncoef, nvars) holds the exponents, graded by degree.
    """

    def __init__(self, nvars: int, order: int) -> None:
        self.nvars = int(nvars)
        self.order = int(order)
        monos: list[tuple[int, ...]] = []
        for d in range(self.order + 1):
            for combo in combinations_with_replacement(range(self.nvars), d):
                e = [0] * self.nvars
                for v in combo:
                    e[v] += 1
                monos.append(tuple(e))
        self.monomials = np.array(monos, dtype=int).reshape(len(monos), self.nvars)
        self.ncoef = len(monos)
        self.index = {m: i for i, m in enumerate(monos)}
        self.degree = self.monomials.sum(axis=1)
        # products: pairs (i, j) with deg i + deg j <= order, grouped by the product k
        trip = []
        for i, a in enumerate(monos):
            for j, b in enumerate(monos):
                if self.degree[i] + self.degree[j] <= self.order:
                    k = self.index[tuple(x + y for x, y in zip(a, b, strict=True))]
                    trip.append((k, i, j))
        trip.sort()
        t = np.array(trip, dtype=int)
        self._mul_i = t[:, 1].copy()
        self._mul_j = t[:, 2].copy()
        ks = t[:, 0]
        self._mul_starts = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])
        self._deriv: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def derivative_table(self, var: int) -> tuple[np.ndarray, np.ndarray]:
        """Source indices and factors taking coefficients to those of ``d/dx_var``
        (in the space of order ``order - 1``)."""
        if var not in self._deriv:
            lower = jet_space(self.nvars, self.order - 1)
            src = np.empty(lower.ncoef, dtype=int)
            fac = np.empty(lower.ncoef)
            for k, m in enumerate(lower.monomials):
                e = m.copy()
                e[var] += 1
                src[k] = self.index[tuple(int(x) for x in e)]
                fac[k] = e[var]
            self._deriv[var] = (src, fac)
        return self._deriv[var]

    def multiply(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Coefficients of the truncated product of coefficient arrays ``a``, ``b``."""
        if self.order == 0:
            return a * b
        prod = a[..., self._mul_i] * b[..., self._mul_j]
        return np.add.reduceat(prod, self._mul_starts, axis=-1)

    def __repr__(self) -> str:
        return f"JetSpace(nvars={self.nvars}, order={self.order})"


@lru_cache(maxsize=64)
def jet_space(nvars: int, order: int) -> JetSpace:
    """The cached :class:`JetSpace` of ``nvars`` variables to degree ``order``."""
    if nvars < 1 or order < 0:
        raise ValueError(f"need nvars >= 1 and order >= 0, got {nvars}, {order}")
    return JetSpace(nvars, order)


class Jet:
    """An array of truncated Taylor series in :attr:`space` (see the module doc).

    ``c`` (*shape, ncoef): coefficients; ``shape`` the array shape;
    ``value`` (*shape) the function values at the base point.
    """

    __slots__ = ("c", "space")
    __array_ufunc__ = None  # set below, after the functions exist

    def __init__(self, c: np.ndarray, space: JetSpace) -> None:
        self.c = c
        self.space = space

    # -- array behaviour --------------------------------------------------------
    @property
    def shape(self) -> tuple[int, ...]:
        return self.c.shape[:-1]

    @property
    def ndim(self) -> int:
        return self.c.ndim - 1

    @property
    def order(self) -> int:
        return self.space.order

    @property
    def value(self) -> np.ndarray:
        """Values at the base point, shape ``self.shape``."""
        return self.c[..., 0]

    def __len__(self) -> int:
        if self.ndim == 0:
            raise TypeError("a scalar Jet has no length")
        return self.c.shape[0]

    def __getitem__(self, key: Any) -> Jet:
        if not isinstance(key, tuple):
            key = (key,)
        return Jet(self.c[key + (slice(None),)], self.space)

    def __iter__(self):
        if self.ndim == 0:
            raise TypeError("a scalar Jet is not iterable")
        return (self[i] for i in range(self.c.shape[0]))

    def sum(self, axis: int) -> Jet:
        """Sum over array axis ``axis``."""
        return Jet(self.c.sum(axis=_axis(axis, self.ndim)), self.space)

    def reshape(self, *shape: int) -> Jet:
        return Jet(self.c.reshape(*shape, self.space.ncoef), self.space)

    def __repr__(self) -> str:
        return f"Jet(shape={self.shape}, nvars={self.space.nvars}, order={self.order})"

    # -- calculus ---------------------------------------------------------------
    def truncate(self, order: int) -> Jet:
        """The same series to degree ``order`` (<= ``self.order``)."""
        if order == self.order:
            return self
        sp = jet_space(self.space.nvars, order)
        return Jet(self.c[..., : sp.ncoef], sp)

    def derivative(self, var: int) -> Jet:
        """``d/dx_var`` as a jet of order ``order - 1`` (exact)."""
        if self.order == 0:
            raise ValueError("cannot differentiate an order-0 jet")
        src, fac = self.space.derivative_table(var)
        return Jet(self.c[..., src] * fac, jet_space(self.space.nvars, self.order - 1))

    def gradient(self) -> Jet:
        """All first derivatives, shape ``(*shape, nvars)``, order ``order - 1``."""
        parts = [self.derivative(i).c for i in range(self.space.nvars)]
        return Jet(np.stack(parts, axis=-2), jet_space(self.space.nvars, self.order - 1))

    def partials(self) -> np.ndarray:
        """The derivative tensors at the base point: ``D^alpha f = alpha! c_alpha``,
        as an array (*shape, ncoef) ordered like :attr:`JetSpace.monomials`."""
        fact = np.array([math.prod(math.factorial(int(e)) for e in m)
                         for m in self.space.monomials])
        return self.c * fact

    # -- arithmetic ---------------------------------------------------------------
    def _coerce(self, other: Any) -> Jet | None:
        if isinstance(other, Jet):
            return other
        try:
            a = np.asarray(other, dtype=float)
        except (TypeError, ValueError):
            return None
        return constant(a, self.space)

    def _pair(self, other: Any) -> tuple[np.ndarray, np.ndarray, JetSpace] | None:
        o = self._coerce(other)
        if o is None:
            return None
        if o.space.nvars != self.space.nvars:
            raise ValueError(f"jets over {self.space.nvars} and {o.space.nvars} variables")
        if o.order == self.order:
            return self.c, o.c, self.space
        k = min(o.order, self.order)
        a, b = self.truncate(k), o.truncate(k)
        return a.c, b.c, a.space

    def __add__(self, other: Any) -> Jet:
        if isinstance(other, (int, float)):
            c = self.c.copy()
            c[..., 0] += other
            return Jet(c, self.space)
        p = self._pair(other)
        if p is None:
            return NotImplemented
        return Jet(p[0] + p[1], p[2])

    __radd__ = __add__

    def __neg__(self) -> Jet:
        return Jet(-self.c, self.space)

    def __sub__(self, other: Any) -> Jet:
        if isinstance(other, (int, float)):
            return self + (-other)
        p = self._pair(other)
        if p is None:
            return NotImplemented
        return Jet(p[0] - p[1], p[2])

    def __rsub__(self, other: Any) -> Jet:
        return (-self) + other

    def __mul__(self, other: Any) -> Jet:
        if isinstance(other, (int, float)):
            return Jet(self.c * other, self.space)
        if not isinstance(other, Jet):
            try:
                a = np.asarray(other, dtype=float)
            except (TypeError, ValueError):
                return NotImplemented
            return Jet(self.c * a[..., None], self.space)
        p = self._pair(other)
        return Jet(p[2].multiply(p[0], p[1]), p[2])

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> Jet:
        if isinstance(other, (int, float)):
            return Jet(self.c / other, self.space)
        if not isinstance(other, Jet):
            try:
                a = np.asarray(other, dtype=float)
            except (TypeError, ValueError):
                return NotImplemented
            return Jet(self.c / a[..., None], self.space)
        return self * power(other, -1.0)

    def __rtruediv__(self, other: Any) -> Jet:
        return power(self, -1.0) * other

    def __pow__(self, q: Any) -> Jet:
        if isinstance(q, int) and 0 <= q <= 4:
            out = constant(np.ones(self.shape), self.space)
            for _ in range(q):
                out = out * self
            return out
        return power(self, float(q))


def _axis(axis: int, ndim: int) -> int:
    """An array axis of a jet as an axis of its coefficient array."""
    return axis - 1 if axis < 0 else axis


def constant(a: Any, space: JetSpace) -> Jet:
    """The jet of the constant array ``a`` in ``space``."""
    a = np.asarray(a, dtype=float)
    c = np.zeros(a.shape + (space.ncoef,))
    c[..., 0] = a
    return Jet(c, space)


def variables(x0: Sequence[float] | np.ndarray, order: int) -> Jet:
    """The coordinate functions ``x_i = x0_i + dx_i`` about ``x0`` (n,) as a
    jet of shape (n,) in ``n`` variables to degree ``order``.

    ``x0`` may carry leading batch dimensions, shape (*batch, n).
    """
    x = np.asarray(x0, dtype=float)
    n = x.shape[-1]
    sp = jet_space(n, order)
    c = np.zeros(x.shape + (sp.ncoef,))
    c[..., 0] = x
    if order >= 1:
        for i in range(n):
            c[..., i, 1 + i] = 1.0  # degree-1 monomials follow the constant, in variable order
    return Jet(c, sp)


def as_jet(x: Any, space: JetSpace) -> Jet:
    """``x`` if it is a jet, else the constant jet of ``x``."""
    return x if isinstance(x, Jet) else constant(x, space)


def stack(items: Sequence[Any], axis: int = 0) -> Jet:
    """Stack jets (and constants, promoted) along a new array axis."""
    space = None
    for it in items:
        if isinstance(it, Jet) and (space is None or it.order < space.order):
            space = it.space
    if space is None:
        raise ValueError("stack needs at least one Jet")
    cs = [as_jet(it, space).truncate(space.order).c for it in items]
    ndim = cs[0].ndim - 1
    return Jet(np.stack(cs, axis=_axis(axis, ndim + 1)), space)


# ---------------------------------------------------------------------------
# Elementary functions: f(a0 + h) = sum_k f^(k)(a0)/k! h^k with h nilpotent
# ---------------------------------------------------------------------------


def _compose(x: Jet, coeffs: list[np.ndarray]) -> Jet:
    """``sum_k coeffs[k] h^k`` with ``h = x - x.value`` (Horner); ``coeffs[k]``
    has shape ``x.shape``."""
    N = x.order
    out_c = np.zeros_like(x.c)
    out_c[..., 0] = coeffs[N]
    if N == 0:
        return Jet(out_c, x.space)
    h = x.c.copy()
    h[..., 0] = 0.0
    out = Jet(out_c, x.space)
    for k in range(N - 1, -1, -1):
        out = Jet(x.space.multiply(out.c, h), x.space)
        out.c[..., 0] += coeffs[k]
    return out


def _as_jet_arg(x: Any) -> Jet:
    if not isinstance(x, Jet):
        raise TypeError(f"expected a Jet, got {type(x).__name__}")
    return x


def sin(x: Jet) -> Jet:
    """``sin`` of a jet."""
    x = _as_jet_arg(x)
    a = x.value
    s, c = np.sin(a), np.cos(a)
    cyc = [s, c, -s, -c]
    return _compose(x, [cyc[k % 4] / math.factorial(k) for k in range(x.order + 1)])


def cos(x: Jet) -> Jet:
    """``cos`` of a jet."""
    x = _as_jet_arg(x)
    a = x.value
    s, c = np.sin(a), np.cos(a)
    cyc = [c, -s, -c, s]
    return _compose(x, [cyc[k % 4] / math.factorial(k) for k in range(x.order + 1)])


def exp(x: Jet) -> Jet:
    """``exp`` of a jet."""
    x = _as_jet_arg(x)
    e = np.exp(x.value)
    return _compose(x, [e / math.factorial(k) for k in range(x.order + 1)])


def log(x: Jet) -> Jet:
    """Natural ``log`` of a jet (positive value)."""
    x = _as_jet_arg(x)
    a = x.value
    co = [np.log(a)] + [(-1.0) ** (k + 1) / (k * a**k) for k in range(1, x.order + 1)]
    return _compose(x, co)


def power(x: Jet, q: float) -> Jet:
    """``x ** q`` for real ``q`` (positive value unless ``q`` is an integer)."""
    x = _as_jet_arg(x)
    a = x.value
    co = []
    binom = 1.0
    for k in range(x.order + 1):
        co.append(binom * a ** (q - k))
        binom *= (q - k) / (k + 1)
    return _compose(x, co)


def sqrt(x: Jet) -> Jet:
    """``sqrt`` of a jet (positive value)."""
    return power(x, 0.5)


def arctan(x: Jet) -> Jet:
    """``arctan`` of a jet: the series of ``1 / (1 + (a + s)^2)``, integrated."""
    x = _as_jet_arg(x)
    a = x.value
    N = x.order
    # d(s) = 1 / (q0 + q1 s + s^2), q0 = 1 + a^2, q1 = 2 a: d_0 = 1/q0,
    # d_k = -(q1 d_{k-1} + d_{k-2}) / q0
    q0, q1 = 1.0 + a * a, 2.0 * a
    d = [1.0 / q0]
    for k in range(1, N):
        prev2 = d[k - 2] if k >= 2 else 0.0
        d.append(-(q1 * d[k - 1] + prev2) / q0)
    co = [np.arctan(a)] + [d[k - 1] / k for k in range(1, N + 1)]
    return _compose(x, co)


def cross(a: Jet, b: Jet) -> Jet:
    """Cross product of jets of shape (*, 3) along the last array axis."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def dot(a: Jet, b: Any) -> Jet:
    """Inner product along the last array axis."""
    return (a * b).sum(axis=-1)


_UFUNCS = {
    np.sin: sin,
    np.cos: cos,
    np.exp: exp,
    np.log: log,
    np.sqrt: sqrt,
    np.arctan: arctan,
    np.tan: lambda x: sin(x) / cos(x),
    np.negative: lambda x: -x,
    np.square: lambda x: x * x,
    np.add: lambda x, y: x + y if isinstance(x, Jet) else y + x,
    np.subtract: lambda x, y: x - y if isinstance(x, Jet) else (-y) + x,
    np.multiply: lambda x, y: x * y if isinstance(x, Jet) else y * x,
    np.true_divide: lambda x, y: x / y if isinstance(x, Jet) else power(y, -1.0) * x,
    np.power: lambda x, q: x**q,
}


def _array_ufunc(self: Jet, ufunc: Any, method: str, *inputs: Any, **kwargs: Any) -> Any:
    if method != "__call__" or kwargs or ufunc not in _UFUNCS:
        return NotImplemented
    return _UFUNCS[ufunc](*inputs)


Jet.__array_ufunc__ = _array_ufunc  # type: ignore[assignment]
