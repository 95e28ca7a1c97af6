"""The units the backends solve in: force scale ``F``, lever arm ``L`` (scale invariance).

An interior-point or active-set solver stops on absolute tolerances (gaps,
residuals ~1e-11 of order-one data), so a problem posed in N and m is solved
well only when its numbers are near 1: at ``|w| = 1e-6`` N an "optimal" answer
can be several times the true minimum, at ``|w| = 3e4`` N a feasible cone can be
reported infeasible, and a 1 mm lever arm makes the moment rows of ``G x = w``
a thousand times smaller than the force rows.  Every backend is therefore
handed the problem in **scaled units** and the allocator reports in the user's:

    x = F D x^,    w = F E w^,    G^ = E^-1 G D,    J^ = D J,    N^ = D N,

with ``E = diag(1, 1, 1, L, L, L)`` on the wrench rows (planar: ``(1, 1, L)``),
``D`` = 1 on force components and ``L`` on the soft fingers' torsional moments,
and (scaled problem, built once per band) limits ``f/F``, torque limits
``tau/F``, margin and budget ``/F``, ``gamma/L``, weights ``W D^2``,
regularisation ``eps F``.  Nothing else changes: friction coefficients are
dimensionless, cones are cones.

* ``L`` (m) is fixed at problem build from the grasp's geometry
  (:func:`lever_arm`: the size of ``G``'s moment rows relative to its force
  rows), rounded to a power of two so that the scaling is exact in floating
  point.
* ``F`` (N) is chosen per tick from the tick's own magnitudes -- ``|w|`` (force
  part and moment part / L), ``|x_ref|`` (``track``) and the problem's constant
  force scale (:func:`force_floor`: ``f_min``, the margin, a ``max_margin``
  budget) -- as a power of two ``2^(8 j)``: the backends see magnitudes between
  1 and 256, where their tolerances are met best (measured: Clarabel's ``x`` is
  within ~1e-7 of the optimum there, ~1e-5 at magnitudes of 1/64), and ``F = 1``
  (nothing scaled) for magnitudes in ``[1, 256)`` N.

A problem without absolute constants (no force or torque limits, no margin,
no budget, no regularisation) is *homogeneous*: one scaled problem, one
backend serves every ``F``, and a tick costs two multiplies (``w / F`` in,
``F x^`` out).  A problem with limits is not: its scaled limits depend on
``F``, so the allocator keeps one backend per band ``j`` it meets (built on
the first tick in that band, a factor-256 range of magnitudes, then reused).

Per tick the allocator makes one call, :meth:`Scaling.prepare` (magnitude, band,
scaled tick and tolerance scale together); with ``L = 1`` and ``F = 1`` it does
nothing but the magnitude test and hands the backend the user's tick.

Tolerances follow the same scale: the allocator accepts a solution whose
residuals are within ``check_tol * S`` with ``S = max(a, F) max(1, L)``
(``a`` the tick's magnitude in N), never ``1 + |w|``.

>>> import numpy as np
>>> from gforce.grasp import Grasp
>>> from gforce.forces.problem import ForceProblem
>>> g = Grasp.from_contacts([[.004, 0, 0], [-.004, 0, 0], [0, .004, 0]],
...                         [[1, 0, 0], [-1, 0, 0], [0, 1, 0]], "point", mu=0.6)
>>> s = Scaling(ForceProblem.from_grasp(g, "min_norm"))
>>> s.lever_arm, s.homogeneous                       # 4 mm contacts: L = 2^-8 m
(0.00390625, True)
>>> s.band(3e4)                                      # F = 2^8 N for |w| = 3e4 N
(1, 256.0)
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..cones import ContactCone, ContactModel

__all__ = ["Scaling", "lever_arm", "force_floor", "BAND_BITS"]

#: Width of a force band in powers of two (a band spans magnitudes ``[1, 2^8) F``).
BAND_BITS = 8
_L_MIN, _L_MAX = 2.0 ** -5, 2.0 ** 2   # lever arms solved as posed
_BAND0_TOP = float(2 ** BAND_BITS)  # band 0: magnitudes [1, 2^8) N, F = 1
_J_MAX = 1016 // BAND_BITS          # F within 2^+-1016: F x^ cannot overflow for |x^| < 2^7


def _pow2(v: float) -> float:
    """The power of two nearest to ``v > 0`` (in the log), exponent clipped to [-200, 200]."""
    m, e = math.frexp(v)            # v = m 2^e, m in [0.5, 1)
    if m < math.sqrt(0.5):
        e -= 1
    return math.ldexp(1.0, max(-200, min(200, e)))


def _band_of_exponent(e: int) -> tuple[int, float]:
    """``(j, 2^(8 j))`` for magnitudes ``m 2^e`` (``m`` in ``[0.5, 1)``), ``|j| <= _J_MAX``."""
    j = max(-_J_MAX, min(_J_MAX, (e - 1) // BAND_BITS))
    return j, math.ldexp(1.0, BAND_BITS * j)


#: :func:`_band_of_exponent` of every exponent ``math.frexp`` gives a positive float
#: (subnormals to inf), looked up per tick instead of computed.
_BANDS = {e: _band_of_exponent(e) for e in range(-1080, 1030)}


def _inf_norm(v: list[float]) -> float:
    """``max |v_i|`` of a non-empty list of finite floats (sorted in place: timsort's float
    comparison is about twice as fast as ``max`` plus ``min`` on a few dozen numbers)."""
    v.sort()
    hi, lo = v[-1], -v[0]
    return hi if hi > lo else lo


def lever_arm(G: np.ndarray, planar: bool, force_cols: np.ndarray) -> float:
    """The grasp's lever arm ``L`` (m), a power of two: ``|G_m| / |G_f|`` on force columns.

    ``G`` (d, n); ``G_f`` its force rows (3, or 2 planar), ``G_m`` its moment rows,
    both restricted to the force components ``force_cols`` (the torsional
    moments of soft fingers excluded); Frobenius norms, the ratio rounded to a
    power of two.  ``L = 1`` when either is zero (all contacts at the reference
    point) or not finite, and when the ratio is within ``[2^-5, 2^2]`` (3 cm to
    4 m): moment rows that close to the force rows are absorbed by the solvers'
    own equilibration, and a grasp of ordinary size is solved exactly as posed
    (measured on random 4-contact grasps: the same ``x / |w|`` within 1e-6 from
    1 mm to 10 m with the scaling outside that range; Clarabel drifts to ~2e-6
    at 10 m without it).
    """
    nf = 2 if planar else 3
    Gc = G[:, force_cols]
    f = float(np.linalg.norm(Gc[:nf]))
    m = float(np.linalg.norm(Gc[nf:]))
    if not (f > 0 and m > 0 and math.isfinite(f) and math.isfinite(m)):
        return 1.0
    L = _pow2(m / f)
    return 1.0 if _L_MIN <= L <= _L_MAX else L


def force_floor(problem: Any) -> float:
    """The problem's own constant force scale (N): what ``x`` is at least of the order of.

    The largest of ``f_min``, the cone margin, and for ``max_margin`` the budget
    (else its largest ``f_max``); 0 when none applies.
    """
    p = problem
    v = p.margin
    if p.f_min is not None:
        v = max(v, float(np.max(p.f_min)))
    if p.objective == "max_margin":
        if p.budget is not None:
            v = max(v, p.budget)
        elif p.f_max is not None:
            v = max(v, float(np.max(p.f_max)))
    return v


def _scaled_cone(c: ContactCone, L: float) -> ContactCone:
    if c.model is not ContactModel.SOFT_FINGER or L == 1.0:
        return c
    return ContactCone(c.model, c.mu, c.gamma / L, c.elliptic, c.index)


class Scaling:
    """The scaling of one :class:`~gforce.forces.problem.ForceProblem` (module docstring).

    Attributes
    ----------
    lever_arm:
        ``L`` (m), a power of two (the problem's :attr:`~ForceProblem.lever_arm`).
    row:
        (d,) ``E^-1``: 1 on force rows, ``1/L`` on moment rows.
    col:
        (n,) ``D``: 1 on force components, ``L`` on torsional moments.
    unit_geometry:
        True when ``E = D = I`` (``L = 1`` or nothing to scale): ``G^ = G``.
    homogeneous:
        True when the problem has no absolute constants (one backend for every ``F``).
    floor:
        :func:`force_floor` (N).
    """

    def __init__(self, problem: Any) -> None:
        p = problem
        self.problem = p
        L = float(getattr(p, "lever_arm", 1.0))
        self.lever_arm = L
        nf = 2 if p.planar else 3
        row = np.ones(p.d)
        row[nf:] = 1.0 / L
        col = np.ones(p.n)
        offs = p.offsets
        for i, c in enumerate(p.cones):
            if c.model is ContactModel.SOFT_FINGER:
                col[offs[i] + 3] = L
        self.row, self.col = row, col
        self.unit_row = bool(np.all(row == 1.0))
        self.unit_col = bool(np.all(col == 1.0))
        self.unit_geometry = self.unit_row and self.unit_col
        self._inv_col = 1.0 / col
        self._GE = row[:, None] * col[None, :]          # G^ = G * _GE (elementwise)
        self.floor = force_floor(p)
        self.homogeneous = (p.f_min is None and p.f_max is None and p.tau_min is None
                            and p.tau_max is None and p.budget is None and p.margin == 0.0
                            and p.regularization == 0.0)
        self.track = p.objective == "track"
        self.moment_rows = slice(nf, p.d)
        self.max_L = max(1.0, L)
        self._problems: dict[int, Any] = {}
        from .problem import TickData  # problem imports this module: bound once here

        self._TickData = TickData
        self._nf = nf
        self._inv_L = 1.0 / L
        # per force scale F: (E^-1 / F on w, D^-1 / F on x_ref, 1 / F on tau0, F D on x),
        # arrays (0-d where uniform: numpy multiplies by a 0-d array faster than by a
        # Python float, with the same products), made on the first tick at that F
        self._factors: dict[float, tuple[np.ndarray, ...]] = {}
        # per-tick memory of the scaled G, J_h, N and tau0 (recomputed when the tick's
        # arrays change: tau0 is the problem's shared zeros unless the user gives one)
        self._t0_in: Any = None
        self._t0_F = 0.0
        self._t0_out: Any = None
        if self.unit_geometry:       # L = 1: the common case, a leaner prepare (same answers)
            self.prepare = self._unit_prepare()
        self._G_in: Any = None
        self._G_out: Any = None
        self._J_in: Any = None
        self._J_out: Any = None
        self._N_in: Any = None
        self._N_out: Any = None

    def _unit_prepare(self) -> Any:
        """:meth:`prepare` for unit geometry (``L = 1``, ``E = D = I``), its constants bound
        in a closure: ``w`` and ``x_ref`` in one list of Python floats, sorted (timsort's
        float comparison beats ``max`` plus ``min``; its ends are the same extremes, so
        the same inf-norm as :meth:`magnitude`), and in band 0 nothing else."""
        floor, track, scale_tick = self.floor, self.track, self.scale_tick
        top, bands, frexp = _BAND0_TOP, _BANDS, math.frexp

        def prepare(tick: Any) -> tuple[Any, int, float, float]:
            vals = tick.w.tolist()
            if track:
                xr = tick.x_ref
                if xr is not None:
                    vals += xr.tolist()
            vals.sort()
            hi, lo = vals[-1], -vals[0]
            a = hi if hi > lo else lo
            if a < floor:
                a = floor
            if 1.0 <= a < top:
                return tick, 0, 1.0, a
            if not a > 0.0:
                return tick, 0, 1.0, 1.0     # all zero: F = 1, S = F
            j, F = bands[frexp(a)[1]]
            return scale_tick(tick, F), j, F, (a if a > F else F)

        prepare.__doc__ = Scaling.prepare.__doc__
        return prepare

    # -- the force band ------------------------------------------------------------
    @staticmethod
    def band(a: float) -> tuple[int, float]:
        """``(j, F = 2^(8 j))`` for a magnitude ``a >= 0`` (N): ``a / F`` in ``[1, 2^8)``."""
        if not a > 0.0:
            return 0, 1.0
        return _BANDS[math.frexp(a)[1]]

    def magnitude(self, tick: Any) -> float:
        """The tick's force magnitude ``a`` (N): ``|w_f|``, ``|w_m| / L``, ``|x_ref / D|``
        (``track``) and :attr:`floor`, whichever is largest (inf-norms).

        Over Python floats (``tolist``): on arrays of a few dozen numbers that beats
        numpy's reductions, and ``max |w_m| / L`` equals ``max |w_m / L|`` exactly
        (``1 / L`` is a power of two and rounding is monotone)."""
        wl = tick.w.tolist()
        if self.unit_row:
            a = _inf_norm(wl)
        else:
            nf = self._nf
            a = _inf_norm(wl[:nf])
            m = _inf_norm(wl[nf:]) * self._inv_L
            if m > a:
                a = m
        if self.track:
            xr = tick.x_ref
            if xr is not None and xr.size:
                m = _inf_norm((xr if self.unit_col else xr * self._inv_col).tolist())
                if m > a:
                    a = m
        return a if a >= self.floor else self.floor

    def prepare(self, tick: Any) -> tuple[Any, int, float, float]:
        """One tick's scaling in one call: ``(scaled tick, j, F, S)``.

        The magnitude ``a`` (:meth:`magnitude`), its band ``(j, F)`` (:meth:`band`),
        the tick in scaled units (:meth:`scale_tick`; the user's tick itself when
        ``L = 1`` and ``F = 1``, where nothing else is done) and the check's scale
        ``S = max(a, F) max(1, L)`` (:meth:`tolerance_scale`).

        >>> import numpy as np
        >>> from gforce.grasp import Grasp
        >>> from gforce.forces.problem import ForceProblem
        >>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]],
        ...                         "point", mu=0.5)
        >>> p = ForceProblem.from_grasp(g, "min_norm")
        >>> s = Scaling(p)
        >>> tick = p.tick(g.G, [0, 0, -3e4, 0, 0, 0])
        >>> stick, j, F, S = s.prepare(tick)
        >>> j, F, S, float(stick.w[2])           # 3e4 N solved as 117.19 N at F = 256 N
        (1, 256.0, 30000.0, -117.1875)
        >>> t0 = p.tick(g.G, [0, 0, -3.0, 0, 0, 0])
        >>> s.prepare(t0)[0] is t0, s.prepare(t0)[1:]   # band 0, L = 1: the tick as given
        (True, (0, 1.0, 3.0))
        """
        a = self.magnitude(tick)
        if 1.0 <= a < _BAND0_TOP:
            if self.unit_geometry:
                return tick, 0, 1.0, a * self.max_L
            return self.scale_tick(tick, 1.0), 0, 1.0, a * self.max_L
        j, F = self.band(a)
        return self.scale_tick(tick, F), j, F, (a if a > F else F) * self.max_L

    def tolerance_scale(self, a: float, F: float) -> float:
        """``S = max(a, F) max(1, L)``: what the allocator's ``check_tol`` is relative to
        (``a`` the tick's magnitude, ``F`` its band's scale; ``a >= F`` but for ``a = 0``
        or beyond the extreme bands)."""
        s = a if a > F else F
        return s * self.max_L

    # -- the scaled problem ----------------------------------------------------------
    def problem_for(self, j: int) -> Any:
        """The scaled :class:`~gforce.forces.problem.ForceProblem` of band ``j`` (cached;
        the same object for every band of a homogeneous problem)."""
        key = 0 if self.homogeneous else j
        sp = self._problems.get(key)
        if sp is None:
            sp = self._problems[key] = self._scaled_problem(math.ldexp(1.0, BAND_BITS * key))
        return sp

    def _scaled_problem(self, F: float) -> Any:
        p = self.problem
        if self.unit_geometry and F == 1.0:
            return p
        L, col = self.lever_arm, self.col

        def div(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a / F

        return dataclasses.replace(
            p, cones=tuple(_scaled_cone(c, L) for c in p.cones),
            weights=p.weights * col * col, squeeze=p.squeeze / (F * col),
            f_min=div(p.f_min), f_max=div(p.f_max), tau_min=div(p.tau_min),
            tau_max=div(p.tau_max), margin=p.margin / F,
            budget=None if p.budget is None else p.budget / F,
            regularization=p.regularization * F, J_h=col[:, None] * p.J_h, lever_arm=1.0,
            _cache={})

    # -- per tick --------------------------------------------------------------------
    def scale_tick(self, tick: Any, F: float) -> Any:
        """The tick in scaled units (a new :class:`~gforce.forces.problem.TickData`; the
        user's tick itself when nothing is scaled).  ``G^``, ``J^``, ``N^`` are computed
        when the tick's ``G``, ``J_h``, ``N`` objects change (the problem's tick cache
        shares them while their values do not), ``tau0 / F`` when ``tau0`` or ``F`` does,
        the factors ``E^-1 / F`` and ``D^-1 / F`` once per ``F``."""
        if self.unit_geometry:
            if F == 1.0:
                return tick
            fw = (self._factors.get(F) or self._factors_of(F))[0]
            xr = tick.x_ref
            return self._TickData(tick.G, tick.w * fw, tick.J_h, tick.N,
                                  None if xr is None else xr * fw, self._tau0(tick.tau0, F))
        G = tick.G
        if G is not self._G_in:
            self._G_out = G * self._GE
            self._G_in = G
        J = tick.J_h
        if J is not self._J_in:
            self._J_out = self.col[:, None] * J
            self._J_in = J
        N = tick.N
        if N is None:
            Ns = None
        else:
            if N is not self._N_in:
                self._N_out = self.col[:, None] * N
                self._N_in = N
            Ns = self._N_out
        fac = self._factors.get(F) or self._factors_of(F)
        xr = tick.x_ref
        if F == 1.0:             # tau0, and x_ref with D = I, as they are (x 1 is exact)
            return self._TickData(self._G_out, tick.w * fac[0], self._J_out, Ns,
                                  xr if xr is None or self.unit_col else xr * fac[1],
                                  tick.tau0)
        return self._TickData(self._G_out, tick.w * fac[0], self._J_out, Ns,
                              None if xr is None else xr * fac[1], self._tau0(tick.tau0, F))

    def _factors_of(self, F: float) -> tuple[np.ndarray, ...]:
        """The factors of force scale ``F`` (see ``__init__``), made once and kept."""
        inv = 1.0 / F
        fac = self._factors[F] = (
            np.array(inv) if self.unit_row else self.row * inv,
            np.array(inv) if self.unit_col else self._inv_col * inv,
            np.array(inv), np.array(F) if self.unit_col else F * self.col)
        return fac

    def _tau0(self, t0: np.ndarray, F: float) -> np.ndarray:
        """``tau0 / F`` (m,), kept while ``tau0`` (the problem's zeros by default) and ``F``
        do not change."""
        if t0 is self._t0_in and F == self._t0_F:
            return self._t0_out
        out = t0 * (self._factors.get(F) or self._factors_of(F))[2]
        self._t0_in, self._t0_F, self._t0_out = t0, F, out
        return out

    def unscale_x(self, x: np.ndarray, F: float) -> np.ndarray:
        """``x = F D x^`` (n,) in the user's units (a new array unless ``F = 1, D = I``)."""
        if F == 1.0 and self.unit_col:
            return x
        return x * (self._factors.get(F) or self._factors_of(F))[3]

    def unscale_certificate(self, y: np.ndarray, support: float, F: float
                            ) -> tuple[np.ndarray, float]:
        """A certificate ``(y^, sigma^)`` for ``w^`` as one for ``w``: ``y = E^-1 y^ / c``,
        ``sigma = F sigma^ / c`` with ``c = |E^-1 y^|`` (so ``y . w - sigma`` keeps its sign)."""
        if self.unit_row:
            return y, support * F
        v = self.row * y
        c = float(np.linalg.norm(v))
        return v / c, support * F / c
