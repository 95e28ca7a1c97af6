"""The ``fast`` backend: a structure-exploiting interior point in C, one library for all problems.

The method (after Boyd & Wegbreit, "Fast computation of optimal contact
forces", IEEE T-RO 23(6), 2007) solves the problem's conic QP
(:class:`~gforce.forces.layout.ConicLayout`, Clarabel's standard form) by a
homogeneous self-dual interior point with Nesterov-Todd scaling and a
Mehrotra predictor-corrector.  Its Newton systems are never formed whole:

* every contact's cone rows (its friction cone, margin, normal-force limits,
  and the auxiliary variable of ``max_margin`` / ``min_max_normal``) are
  eliminated first through the Cholesky factor of that contact's own
  ``dim x dim`` block ``B_i = P_i + C_i^T W_i^-2 C_i`` (block-diagonal cone
  scaling);
* what couples contacts -- the equalities ``G x = w`` (and ``N^T x = 0``),
  the torque-limit and budget rows, the auxiliary variable -- is left in a
  small quasi-definite Schur complement of ``d + n_r + (torque and budget
  rows) + (0 or 1)`` rows, factored densely.

So an iteration costs ``O(k)`` small kernels plus one ``6 x 6`` (spatial) or
``3 x 3`` (planar) factorisation -- larger with coupling rows: torque limits add
``2 m`` rows to the Schur complement (a cubic cost in ``m``), and ``max_margin`` /
``min_max_normal`` factor their whole KKT system densely (cubic in ``k``; the
per-contact elimination loses too much accuracy there, see ``fast_solver.c``).
The source (``fast_solver.c``, package
data, after the cone kernels of ``soc_kernels.c`` it shares with the codegen
backend) reads the problem's structure at run time: **one** library, compiled
once through :mod:`gforce._cbuild` and cached, serves every problem (no
per-structure build).

Two exact short cuts come before the interior point, each accepted only when
its answer satisfies the problem's KKT conditions to the solver's tolerance
(stage 1 is tried first -- it returns at once unless the last optimum held a
cone on its boundary -- so a ``min_norm`` tick does not pay for stage 0):

* **stage 0** (``P`` positive definite, no auxiliary variable): the minimiser
  of the objective subject to ``G x = w`` alone -- one ``d x d`` Cholesky
  factorisation of ``G P^-1 G^T`` and a refinement step -- is the optimum when
  every cone row and limit holds it strictly inside (all cone multipliers
  zero).  This is ``track``'s usual tick, a reference force well inside the
  cones; reported with ``iterations == 1``;
* **stage 1** (point contacts whose only constraint is the friction cone, a
  warm start): Newton's method on the last tick's active set -- each active
  cone's force on its boundary with the multiplier on the opposite ray,
  inactive cones' multipliers zero, contacts at the apex held there -- from the
  last solution (or, after a tick that kept its active set, from the linear
  extrapolation of the last two: on a smooth path one step closer), each
  contact's block eliminated down to a ``d x d`` system.
  Accepted at a KKT point (active multipliers positive, inactive forces
  strictly inside, the apex multipliers in the cone); a cone that left or
  entered the set changes sides once.  ``min_norm``'s usual tick, in 2 steps.

Anything else -- a changed active set, soft or planar contacts with active
cones, limits that bind, ``max_margin`` / ``min_max_normal``, an infeasible
tick -- takes the interior point, warm-started as before.

Infeasibility is detected by the solver itself: the self-dual embedding ends
with a Farkas certificate ``A^T z = 0, b^T z < 0, z in C*``, whose wrench
part the allocator turns into a checked :class:`~gforce.errors.InfeasibleWrench`
(:mod:`gforce.forces.certificate`).  There is **no fallback** to another
backend: a tick without a verdict raises :class:`~gforce.errors.SolverError`.

Per tick the allocator calls its one-call tick first (:meth:`FastBackend.fused_tick`):
input checks, the default ``track`` reference ``G^+ w + x_o^d``, the solve and the
allocator's residual check (wrench, range, cone margins, limits, with the
allocator's tolerance) all happen in one C call.  Around it, the argument checks,
the tick's force band, the copies of ``G``, ``w``, ``J_h``, ``tau0``, ``x_ref`` into
preallocated buffers (and ``J_h``, ``tau0`` into the torque-limit rows) and the
:class:`ForceSolution` -- built around one copy of the C check's output, ``x`` a view
into it, margins, residuals, tolerance and the tick's data read from it on first
access -- run in a small CPython extension (``fast_tick.c``, compiled and cached like
the solver), or, where that cannot be built, in Python with the same answers
(:meth:`FastBackend.fused_solve`).  Ticks in band 0 of the scaling take this path,
and for a homogeneous problem (no absolute constants) those in the bands next
to it too (``w / F`` solved, the answer reported in N).  Any tick it does not answer
(other argument types, a range constraint, an infeasible or failed tick)
takes the allocator's ordinary path, which checks and explains.
:meth:`FastBackend.solve_many` runs a whole batch of ticks in one C loop
(:meth:`~gforce.forces.allocator.ForceAllocator.solve_many`).

One backend instance owns its workspace and must not be used by two threads at
once (separate instances are independent).

Warm start (option ``warm_start``, default True): the next tick starts from
the previous tick's solution pushed back into the interior of the cones
(by ``warm_shift (1 + ||b||)`` times the identity), instead of the cold-start least-squares
point.

Options: ``tol`` (gap and feasibility tolerance, relative, default 1e-11),
``max_iter`` (60), ``warm_start`` (True), ``warm_shift`` (1e-4, relative to
``1 + ||b||``), ``refine`` (at most this many iterative-refinement steps per
solve, 4), ``static_reg`` (1e-8, relative), ``cache_dir`` (path),
``compile_timeout`` (s), ``tick_extension`` (True: the one-call tick in a CPython
extension where it builds, see :meth:`FastBackend.fused_tick`; False: from Python).

Statuses: ``"solved"``; ``"solved_reduced"`` when the iterations stalled (an
iteration limit, or no further progress in floating point) with the best
iterate within 1e3 times ``tol`` -- still checked by the allocator like any
answer; ``"primal_infeasible"``; otherwise the tick fails
(:class:`~gforce.errors.SolverError`).

>>> import tempfile
>>> import numpy as np
>>> from gforce.grasp import Grasp
>>> from gforce.forces import ForceProblem, ForceAllocator
>>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0], [0, 1, 0]],
...                         [[1, 0, 0], [-1, 0, 0], [0, 1, 0]], "point", mu=0.6)
>>> alloc = ForceAllocator(ForceProblem.from_grasp(g, "track", squeeze=3.0), backend="fast")
>>> sol = alloc.solve(g.G, [0, 0, -1.0, 0, 0, 0])
>>> sol.backend, bool(sol.wrench_residual < 1e-9)
('fast', True)
"""

from __future__ import annotations

import ctypes
import functools
import importlib.machinery
import importlib.util
import math
import os
import sys
import sysconfig
import time
import warnings
from typing import Any

import numpy as np

from .. import _cbuild
from ..cones import ContactModel
from ..errors import BackendError, ValidationError
from .backend import FAILED, INFEASIBLE, OPTIMAL, Backend, RawResult
from .problem import _F64, TickData
from .scaling import _BAND0_TOP, _BANDS, BAND_BITS
from .solution import ForceSolution

__all__ = ["ABI_VERSION", "BACKEND", "FastBackend", "FastStructure", "library",
           "library_available"]

#: Version of the C interface (``gf_fast_abi``); part of the cache key.
ABI_VERSION = 3
_C_FILE = "fast_solver.c"
#: The second-order-cone kernels shared with the codegen backend (package data, prepended).
SOC_KERNELS = "soc_kernels.c"
_COMPONENT = "fast"
_LIB = "libgforce_fast.so"
_STATUS = {1: "solved", 2: "primal_infeasible", 3: "max_iterations", 4: "numerical_error",
           5: "no_default_reference", 6: "solved_reduced"}
#: Codes of a returned solution: solved, or stalled within 1e3 times the tolerance.
_SOLVED = (1, 6)
_INFO = 8
_MAXD = 8
_MODEL_CODE = {ContactModel.FRICTIONLESS: 0, ContactModel.PLANAR_FRICTIONLESS: 0,
               ContactModel.PLANAR_POINT_WITH_FRICTION: 1,
               ContactModel.POINT_WITH_FRICTION: 2}
#: The solver's infeasibility test ||A^T z|| <= eps |b^T z| (a loose test is safe: the
#: allocator verifies every certificate independently before it raises).
_EPS_INF = 1e-7
_P = ctypes.c_void_p
#: magnitudes of the fused tick of a homogeneous problem outside band 0: bands -2..2
#: (F = 2^-16 .. 2^16 N), where w / F cannot underflow but for |w_i| < 2^-1006 N
_FUSED_LO, _FUSED_HI = 2.0 ** (-2 * BAND_BITS), 2.0 ** (3 * BAND_BITS)
#: The one-call tick's CPython extension (package data) and its interface version.
_TICK_C_FILE = "fast_tick.c"
_TICK_ABI = 2
_TICK_MODULE = "_gforce_fast_tick"


@functools.cache
def _source() -> str:
    """The solver's C source: the shared cone kernels, then ``fast_solver.c``."""
    return _cbuild.package_source(__package__, SOC_KERNELS, _C_FILE)


class _Lib:
    """The loaded library's entry points (ctypes, argument types set once)."""

    def __init__(self, cache_dir: str | os.PathLike | None, timeout: float) -> None:
        def check(lib: ctypes.CDLL) -> None:
            lib.gf_fast_abi.restype = ctypes.c_int
            if lib.gf_fast_abi() != ABI_VERSION:
                raise OSError(f"the library has ABI {lib.gf_fast_abi()}, expected {ABI_VERSION}")

        self.lib, self.build = _cbuild.build_library(
            _source(), component=_COMPONENT, lib_name=_LIB, abi=ABI_VERSION,
            cache_dir=cache_dir, check=check, timeout=timeout)
        L = self.lib
        for name, args, res in (
                ("gf_fast_work_size", [_P], ctypes.c_int),
                ("gf_fast_data_size", [_P], ctypes.c_int),
                ("gf_fast_solve", [_P] * 6, ctypes.c_int),
                ("gf_fast_tick", [_P] * 8 + [ctypes.c_int], ctypes.c_int),
                ("gf_fast_many", [_P] * 8 + [ctypes.c_int] * 2 + [_P, ctypes.c_int] + [_P] * 3,
                 None),
                ("gf_fast_check", [_P] * 7, ctypes.c_double),
                ("gf_fast_margins", [_P] * 4, None),
                ("gf_fast_reset", [_P] * 2, None),
                ("gf_fast_tick_packed", [_P], ctypes.c_int)):
            fn = getattr(L, name)
            fn.argtypes = args
            fn.restype = res
            setattr(self, name[3:], fn)


_LIBS: dict[str | None, _Lib] = {}


def library(cache_dir: str | os.PathLike | None = None,
            timeout: float = _cbuild.DEFAULT_TIMEOUT) -> _Lib:
    """The compiled solver library (built once per cache, then loaded from it).

    Raises :class:`~gforce.errors.CompilerUnavailable` (nothing cached and no
    compiler) or :class:`~gforce._cbuild.BuildError`.
    """
    key = None if cache_dir is None else os.fspath(cache_dir)
    lib = _LIBS.get(key)
    if lib is None:
        lib = _LIBS[key] = _Lib(cache_dir, timeout)
    return lib


def library_available() -> bool:
    """Whether the library loads here (from the default cache, or built now by a compiler).

    The first time it cannot, a :class:`RuntimeWarning` says why (once per process);
    the allocator's default then is ``clarabel``.
    """
    global _UNAVAILABLE_WARNED
    try:
        library()
    except BackendError as exc:
        if not _UNAVAILABLE_WARNED:
            _UNAVAILABLE_WARNED = True
            warnings.warn(f"the fast force-allocation backend is unavailable ({exc}); "
                          f"the default backend is clarabel", RuntimeWarning, stacklevel=2)
        return False
    return True


_UNAVAILABLE_WARNED = False


def _tick_module(cache_dir: str | os.PathLike | None = None,
                 timeout: float = _cbuild.DEFAULT_TIMEOUT) -> Any:
    """The one-call tick's extension module, built once per cache (keyed by the Python
    and NumPy it is built against), or None where it cannot be built or loaded -- no
    compiler, no Python headers -- which a :class:`RuntimeWarning` says once per process
    (the fast backend then runs its tick from Python, with the same answers)."""
    global _TICK, _TICK_WARNED
    if _TICK is not None or _TICK_WARNED:
        return _TICK            # built, or failed once in this process (not tried again)
    try:
        _TICK = _build_tick_module(cache_dir, timeout)
    except (BackendError, ImportError, OSError, RuntimeError) as exc:
        _TICK_WARNED = True
        warnings.warn(f"the fast backend's one-call tick extension is unavailable ({exc}); "
                      f"its ticks run from Python (same answers, a few us slower)",
                      RuntimeWarning, stacklevel=3)
        return None
    return _TICK


def _build_tick_module(cache_dir: str | os.PathLike | None, timeout: float) -> Any:
    """Compile (or load from the cache) and import ``fast_tick.c``."""
    def check(lib: ctypes.CDLL) -> None:
        lib.gf_tick_abi.restype = ctypes.c_int
        if lib.gf_tick_abi() != _TICK_ABI:
            raise OSError(f"the extension has ABI {lib.gf_tick_abi()}, expected {_TICK_ABI}")

    text = _cbuild.package_source(__package__, _TICK_C_FILE)
    # the key: the interpreter and NumPy the extension is compiled against
    source = (f"/* built for Python {sys.version.split()[0]} ({sys.implementation.cache_tag}"
              f"), NumPy {np.__version__} */\n" + text)
    includes = (f"-I{sysconfig.get_paths()['include']}", f"-I{np.get_include()}")
    _, build = _cbuild.build_library(
        source, component="fast_tick", lib_name=_TICK_MODULE + ".so", abi=_TICK_ABI,
        flags=(*_cbuild.DEFAULT_FLAGS, *includes), libs=(), cache_dir=cache_dir, check=check,
        timeout=timeout)
    loader = importlib.machinery.ExtensionFileLoader(_TICK_MODULE, str(build.library))
    spec = importlib.util.spec_from_loader(_TICK_MODULE, loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


_TICK: Any = None
_TICK_WARNED = False


class FastStructure:
    """One problem's structure in the C solver's arrays, and the per-tick buffers.

    Built once from a :class:`~gforce.forces.layout.ConicLayout`: ``st``
    (int32: dimensions, contacts, cone blocks, row classes), ``cst`` (the
    constant cone-row coefficients), ``cc`` (margin, squeeze, ``mu``/``gamma``
    for the check) and ``data`` (one buffer with the views ``E`` (p, n),
    ``bE`` (p,), ``q`` (nv,), ``Pd`` (nv,), ``Ug`` (ng, n), ``hg`` (ng,),
    ``hl`` (ml,)).  ``perm`` maps the solver's cone rows back to the layout's
    rows (for certificates).
    """

    def __init__(self, problem: Any, layout: Any, lib: _Lib) -> None:
        p, lay = problem, layout
        n, k, d = p.n, p.k, p.d
        if lay.wrench_rows != slice(0, d):
            raise BackendError("fast: the layout has no wrench rows first")
        nv = lay.n_var
        naux = nv - n
        A = lay.dense_A(lay.A.data)
        pattern = np.zeros(A.shape, dtype=bool)
        pattern[lay.rows, lay.cols] = True
        b = lay.b_base
        n_eq = lay.n_eq
        offs = p.offsets
        contact_of = np.repeat(np.arange(k), np.diff(offs))
        # cone rows of the layout: nonneg rows one by one, soc blocks whole
        blocks: list[tuple[int, int, int, list[int], int]] = []  # kind, q, contact, rows, cls
        globals_: list[tuple[int, int]] = []                    # layout row, class
        r = n_eq
        nlin_end = lay.torque_rows.start - k * ((p.f_min is not None) + (p.f_max is not None))
        fnorm = set(range(nlin_end, lay.torque_rows.start))
        torque = set(range(lay.torque_rows.start, lay.torque_rows.stop))
        for kind, size in lay.cones:
            if kind == "zero":
                continue
            if kind == "nonneg":
                for row in range(r, r + size):
                    cols = np.flatnonzero(pattern[row])
                    xc = cols[cols < n]
                    if xc.size == 0:
                        blocks.append((0, 1, -1, [row], 0))
                    elif np.all(contact_of[xc] == contact_of[xc[0]]):
                        blocks.append((0, 1, int(contact_of[xc[0]]), [row],
                                       1 if row in fnorm else 0))
                    else:
                        if naux and pattern[row, n]:
                            raise BackendError("fast: a coupling row involves the auxiliary "
                                               "variable")
                        globals_.append((row, 3 if row in torque else 4))
            else:
                rows = list(range(r, r + size))
                cs = {int(contact_of[c]) for row in rows for c in np.flatnonzero(pattern[row])
                      if c < n}
                if len(cs) != 1:
                    raise BackendError("fast: a second-order cone spans several contacts")
                blocks.append((1, size, cs.pop(), rows, 0))
            r += size
        dims = np.diff(offs)
        if dims.max(initial=1) > _MAXD:
            raise BackendError(f"fast: contacts of more than {_MAXD} components")
        ml = sum(q for _, q, _, _, _ in blocks)
        ng = len(globals_)
        pe = n_eq
        rows_of = np.zeros(k, dtype=int)
        for _, q, ct, _, _ in blocks:
            if ct >= 0:
                rows_of[ct] += q
        # objectives without curvature in x take the dense path (see fast_solver.c)
        dense = int(bool(np.any(lay.P.diagonal()[:n] == 0.0)) if lay.P.nnz else True)
        st = [n, naux, pe, len(blocks), ng, k, d, ml, int((rows_of + np.diff(offs)).max()),
              dense]
        for i, cone in enumerate(p.cones):
            model = _MODEL_CODE.get(cone.model)
            if model is None:
                model = 3 if cone.elliptic else 4
            st += [int(offs[i]), int(dims[i]), model, int(p.normals[i])]
        cst: list[float] = []
        perm = []
        hl = []
        r0 = 0
        for kind, q, ct, rows, cls in blocks:
            st += [kind, q, ct, r0, len(cst), cls]
            cols = (list(range(int(offs[ct]), int(offs[ct + 1]))) if ct >= 0 else [])
            blk = A[np.ix_(rows, cols)] if cols else np.zeros((q, 0))
            cst += blk.ravel().tolist()
            cst += (A[rows, n].tolist() if naux else [0.0] * q)
            perm += rows
            hl += b[rows].tolist()
            r0 += q
        for row, cls in globals_:
            st.append(cls)
            perm.append(row)
        self.st = np.array(st, dtype=np.int32)
        self.cst = np.array(cst if cst else [0.0])
        self.perm = np.array(perm, dtype=int)
        self.n, self.nv, self.p, self.ml, self.ng, self.k, self.d = n, nv, pe, ml, ng, k, d
        self.mc = ml + ng
        cc = [p.margin, 0.0] + p.squeeze.tolist()
        for cone in p.cones:
            cc += [cone.mu, cone.gamma if cone.gamma is not None else 0.0]
        self.cc = np.array(cc)
        self.data = np.zeros(lib.fast_data_size(self.st.ctypes.data))
        o = 0
        views = []
        for shape in ((pe, n), (pe,), (nv,), (nv,), (ng, n), (ng,), (ml,)):
            size = int(np.prod(shape))
            views.append(self.data[o:o + size].reshape(shape))
            o += size
        self.E, self.bE, self.q, self.Pd, self.Ug, self.hg, self.hl = views
        # constant data
        self.E[...] = A[:n_eq, :n]
        self.bE[...] = b[:n_eq]
        self.q[...] = lay.q_base
        P = lay.P.diagonal()
        self.Pd[...] = P
        g_rows = [row for row, _ in globals_]
        self.Ug[...] = A[g_rows, :n] if ng else np.zeros((0, n))
        self.hg[...] = b[g_rows] if ng else np.zeros(0)
        self.hl[...] = hl
        self.g_rows = g_rows
        self.work = np.zeros(lib.fast_work_size(self.st.ctypes.data))
        self.out = np.zeros(nv + pe + 2 * self.mc + _INFO + d * d + d)
        m = p.m
        self.chk = np.zeros(8 + k + 2 * n + d + 2 * m + n * m)   # see gf_fast_tick_packed
        self.inp = np.zeros(2 * n + m + n * m)   # negw | x_ref | tau0 | J_h (idem)
        # [12]: the owner of the G in the data buffer (1 the extension's tick, 2 the
        # Python tick, 0 neither), [13]: whether the last solve ended solved (the warm start)
        self.settings = np.zeros(14)


class FastBackend(Backend):
    """Force allocation by the structure-exploiting interior point (module docstring).

    Attributes
    ----------
    layout:
        The problem's :class:`~gforce.forces.layout.ConicLayout`.
    structure:
        Its :class:`FastStructure`.
    build:
        The library's :class:`~gforce._cbuild.BuildInfo`.
    """

    name = "fast"
    exact = True
    defaults = {"tol": 1e-11, "max_iter": 60, "warm_start": True, "warm_shift": 1e-4,
                "refine": 4, "static_reg": 1e-8, "cache_dir": None,
                "compile_timeout": _cbuild.DEFAULT_TIMEOUT, "tick_extension": True}

    @classmethod
    def available(cls) -> None:
        """Raise :class:`~gforce.errors.BackendError` unless the library loads or builds here."""
        library()

    def _check_available(self) -> None:
        """Nothing before the build (the constructor loads or builds the library)."""

    def __init__(self, problem: Any, **options: Any) -> None:
        super().__init__(problem, **options)
        o = self.options
        for name in ("warm_start", "tick_extension"):
            if not isinstance(o[name], bool):
                raise ValidationError(name, f"must be True or False, got {o[name]!r}",
                                      value=o[name])
        ws = o["warm_shift"]
        if (isinstance(ws, bool) or not isinstance(ws, (int, float)) or not math.isfinite(ws)
                or not 0 < ws < 1e3):
            raise ValidationError("warm_shift", f"must be a number in (0, 1e3), got {ws!r}",
                                  value=ws)
        rf = o["refine"]
        if isinstance(rf, bool) or not isinstance(rf, (int, np.integer)) or not 0 <= rf <= 10:
            raise ValidationError("refine", f"must be an integer in [0, 10], got {rf!r}",
                                  value=rf)
        self._lib = lib = library(o["cache_dir"], o["compile_timeout"])
        self.build = lib.build
        self.layout = lay = problem.layout()
        self.structure = S = FastStructure(problem, lay, lib)
        tol = float(o["tol"])
        S.settings[:] = (o["max_iter"], tol, tol, tol, _EPS_INF, o["static_reg"], rf, 0.0, ws,
                         0.0, 0.0, problem.m, 0.0, 0.0)
        self._warm_opt = o["warm_start"]
        self._shift = float(ws)
        ptr = lambda a: a.ctypes.data  # noqa: E731
        self._ptrs = (ptr(S.st), ptr(S.cst), ptr(S.cc), ptr(S.data), ptr(S.work),
                      ptr(S.settings), ptr(S.out), ptr(S.chk), ptr(S.inp))
        self._packed = (ctypes.c_void_p * 9)(*self._ptrs)
        self._packed_fn = lib.fast_tick_packed
        self._packed_arg = ctypes.cast(self._packed, ctypes.c_void_p)
        self._solve_fn = lib.fast_solve
        n, m, d = problem.n, problem.m, problem.d
        self._n, self._d, self._k = n, d, problem.k
        self._G = S.E[:d]
        self._w = S.bE[:d]
        self._N = S.E[d:] if S.p > d else None
        self._track = lay.objective == "track"
        self._negw = -problem.weights
        S.inp[:n] = self._negw
        # the fused tick's inputs copied in C (gf_fast_tick_packed): x_ref, tau0, J_h
        self._x_in, self._t_in = S.inp[n:2 * n], S.inp[2 * n:2 * n + m]
        self._J_in = S.inp[2 * n + m:].reshape(n, m)
        self._aux = S.nv > n
        self._info_at = S.nv + S.p + 2 * S.mc
        self._it_at = self._info_at + 1
        # torque rows: +J^T (tau_max) and -J^T (tau_min) in the global rows, in layout order
        self._jp = self._jm = None
        gpos = {row: i for i, row in enumerate(S.g_rows)}
        if problem.tau_max is not None:
            rows = [gpos[r] for r in range(lay._tmax_rows.start, lay._tmax_rows.stop)]
            self._jp = (slice(rows[0], rows[-1] + 1), problem.tau_max.copy())
        if problem.tau_min is not None:
            rows = [gpos[r] for r in range(lay._tmin_rows.start, lay._tmin_rows.stop)]
            self._jm = (slice(rows[0], rows[-1] + 1), problem.tau_min.copy())
        # the fused per-tick path: the problem's own G^+ is formed in C when G G^T is
        # positive definite; a given J_h and tau0 are checked here and written into the
        # torque rows; no range constraint (its basis of N(J_h^T) is the ordinary path's)
        self._fused_ok = problem.range_rank is None
        # ... and at any force scale F when nothing in the problem is absolute
        self._scalable = (problem.f_min is None and problem.f_max is None
                          and not problem.has_torque_limits and problem.budget is None
                          and problem.margin == 0.0 and problem.regularization == 0.0)
        # the batch loop: the structure's J_h and tau0 = 0 for every tick
        self._batch_ok = self._fused_ok and not problem.has_torque_limits
        self._G_key: bytes | None = None
        self._G_copy: np.ndarray | None = None
        self._J_default = problem.J_h
        self._shape_J, self._shape_t = (n, m), (m,)
        self._shape_G, self._shape_w, self._shape_x = (d, n), (d,), (n,)
        self._xr_at = 8 + self._k
        # what a fused tick's lazy fields need besides its numbers (see _fused_field)
        self._lazy_meta = (self._xr_at, n, problem.G_full_row_rank, self._track, d)
        self._zeros_m = np.zeros(m)
        self._check_mapping()
        self._fused_fn = self.fused_solve = self._fused_closure()

    # -- per-tick data -----------------------------------------------------------------
    def _write(self, tick: TickData) -> None:
        """Write one tick's numbers into the solver's data buffer."""
        self._G[...] = tick.G
        self._w[...] = tick.w
        if self._N is not None:
            self._N[...] = tick.N.T
        S = self.structure
        if self._jp is not None:
            rows, tmax = self._jp
            S.Ug[rows] = tick.J_h.T
            np.subtract(tmax, tick.tau0, out=S.hg[rows])
        if self._jm is not None:
            rows, tmin = self._jm
            np.negative(tick.J_h.T, out=S.Ug[rows])
            np.subtract(tick.tau0, tmin, out=S.hg[rows])
        if self._track:
            np.multiply(self._negw, tick.x_ref, out=S.q[:self._n])

    def _write_torque_rows(self, J: np.ndarray, tau0: np.ndarray) -> None:
        """The torque-limit rows' numbers: ``+-J_h^T`` and the bounds less ``tau0``."""
        S = self.structure
        if self._jp is not None:
            rows, tmax = self._jp
            S.Ug[rows] = J.T
            np.subtract(tmax, tau0, out=S.hg[rows])
        if self._jm is not None:
            rows, tmin = self._jm
            np.negative(J.T, out=S.Ug[rows])
            np.subtract(tau0, tmin, out=S.hg[rows])

    def _check_mapping(self) -> None:
        """Check, once, that :meth:`_write` reproduces the layout's own ``fill_dense``."""
        p, lay, S = self.problem, self.layout, self.structure
        rng = np.random.default_rng(0)
        n, m, d = p.n, p.m, p.d
        tick = TickData(G=rng.normal(size=(d, n)), w=rng.normal(size=d),
                        J_h=rng.normal(size=(n, m)),
                        N=rng.normal(size=(n, p.n_range)) if p.n_range else None,
                        x_ref=rng.normal(size=n) if self._track else None,
                        tau0=rng.normal(size=m), Gpw=np.zeros(n))
        saved = S.data.copy()
        self._write(tick)
        q, A, b = lay.fill_dense(tick)
        ne = lay.n_eq
        ok = (np.array_equal(S.q, q) and np.array_equal(S.E, A[:ne, :n])
              and np.array_equal(S.bE, b[:ne])
              and np.array_equal(S.Ug, A[S.g_rows, :n] if S.ng else np.zeros((0, n)))
              and np.array_equal(S.hg, b[S.g_rows] if S.ng else np.zeros(0))
              and np.array_equal(S.hl, b[S.perm[:S.ml]]))
        S.data[:] = saved
        if not ok:
            raise BackendError("fast: the per-tick data mapping disagrees with the layout's "
                               "fill_dense (the layout's row order changed); please report")

    # -- the backend protocol --------------------------------------------------------
    def solve(self, tick: TickData, warm_start: bool = True) -> RawResult:
        """Solve one tick (never raises for infeasibility; see the backend protocol)."""
        S = self.structure
        self._write(tick)
        settings = S.settings
        settings[12] = 0.0          # the fused ticks' G is no longer in the buffer
        settings[7] = 1.0 if (warm_start and self._warm_opt and settings[13]) else 0.0
        t0 = time.perf_counter()
        code = self._solve_fn(*self._ptrs[:2], self._ptrs[3], self._ptrs[4], self._ptrs[5],
                              self._ptrs[6])
        elapsed = time.perf_counter() - t0
        out = S.out
        it = int(out[self._info_at + 1])
        n = self._n
        settings[13] = 1.0 if code == 1 else 0.0
        if code in _SOLVED:
            return RawResult(OPTIMAL, out[:n].copy(), float(out[n]) if self._aux else None,
                             _STATUS[code], it, elapsed)
        status = _STATUS[code]
        if code == 2:
            return RawResult(INFEASIBLE, solver_status=status, iterations=it,
                             solve_time=elapsed, **self._farkas(tick))
        return RawResult(FAILED, solver_status=status, iterations=it, solve_time=elapsed)

    def fused_tick(self, check_tol: float, floor: float, floor_ref: float,
                   homogeneous: bool) -> Any:
        """The allocator's one-call tick: ``tick(G, w, J_h, x_ref, tau0)``, a checked
        :class:`ForceSolution` or None (:meth:`ForceAllocator.solve
        <gforce.forces.allocator.ForceAllocator.solve>` then takes its ordinary path).

        It finds the tick's force band as :meth:`Scaling.prepare
        <gforce.forces.scaling.Scaling.prepare>` does -- the inf-norm of ``w`` (and a
        given ``x_ref``), at least ``floor`` (``floor_ref`` for ``track``'s default
        reference) -- and answers ticks in band 0 (magnitudes in [1, 256) N, or 0), and
        for a ``homogeneous`` problem those in the bands next to it, by
        :meth:`fused_solve`; others return None.  ``check_tol`` is the allocator's
        relative tolerance.  With option ``tick_extension`` (default True) the whole tick
        runs in a CPython extension (``fast_tick.c``, built and cached like the solver;
        where it cannot be built a :class:`RuntimeWarning` says so once and this
        Python function runs instead, with the same answers).  None if the problem has
        a range constraint (no fused tick).
        """
        if not self._fused_ok:
            return None
        scaled = bool(homogeneous) and self._scalable
        if self.options["tick_extension"]:
            mod = _tick_module(self.options["cache_dir"], self.options["compile_timeout"])
            if mod is not None:
                return self._tick_object(mod, check_tol, floor, floor_ref, scaled).tick
        return self._python_tick(check_tol, floor, floor_ref, scaled)

    def _tick_object(self, mod: Any, check_tol: float, floor: float, floor_ref: float,
                     scaled: bool) -> Any:
        """The extension's ``Tick`` over this backend's buffers and constants."""
        S, p = self.structure, self.problem
        J_default = self._J_default
        jp = -1 if self._jp is None else self._jp[0].start
        jm = -1 if self._jm is None else self._jm[0].start
        arrays = (S.settings, S.chk, S.out, self._G, self._w, self._x_in, self._t_in,
                  S.inp[2 * self._n + p.m:], S.Ug, S.hg,
                  None if self._jp is None else self._jp[1],
                  None if self._jm is None else self._jm[1],
                  np.ascontiguousarray(J_default, dtype=float))
        ints = (self._n, self._d, p.m, self._k, int(self._aux), self._it_at, self._xr_at,
                int(self._track), int(self._warm_opt), int(scaled), jp, jm, BAND_BITS)
        # the scaling's bands: band 0 is [1, _BAND0_TOP) N, band j has F = 2^(BAND_BITS j)
        doubles = (float(check_tol), float(floor), float(floor_ref), _FUSED_LO, _FUSED_HI,
                   _BAND0_TOP)
        status = tuple(_STATUS.get(code, "unknown") for code in range(9))
        objects = (ForceSolution, _fused_field, p, self._lazy_meta, J_default, self._zeros_m,
                   status, "fast")
        fn = ctypes.cast(self._packed_fn, ctypes.c_void_p).value
        return mod.Tick(fn, self._packed_arg.value, (self._packed, self._lib), arrays, ints,
                        doubles, objects)

    def _python_tick(self, check_tol: float, floor0: float, floor_ref: float,
                     scaled: bool) -> Any:
        """:meth:`fused_tick` in Python: the band of the tick's magnitude, then
        :meth:`fused_solve`."""
        fused, track, shape = self._fused_fn, self._track, self._shape_w
        ndarray, f64, frexp, bands = np.ndarray, _F64, math.frexp, _BANDS

        def tick(G: Any, w: Any, J_h: Any, x_ref: Any, tau0: Any) -> ForceSolution | None:
            if type(w) is not ndarray or w.dtype is not f64 or w.shape != shape:
                return None
            # the inf-norm of w (and a given x_ref) over Python floats, sorted (faster than
            # numpy's reductions on a few dozen numbers); a NaN, which sorting may pass
            # over, is caught in C and the tick goes to the ordinary path (that names it)
            vals = w.tolist()
            floor = floor0
            default_ref = False
            if track:
                if type(x_ref) is ndarray and x_ref.dtype is f64 and x_ref.size:
                    vals += x_ref.tolist() if x_ref.ndim == 1 else x_ref.ravel().tolist()
                elif x_ref is None:
                    default_ref = True
                    floor = floor_ref
            vals.sort()
            hi, lo = vals[-1], -vals[0]
            a = hi if hi > lo else lo
            if floor > a:
                a = floor
            if a == 0.0 or 1.0 <= a < _BAND0_TOP:
                return fused(G, w, J_h, x_ref, tau0, check_tol)
            if scaled and not default_ref and _FUSED_LO <= a < _FUSED_HI:
                # a homogeneous problem in another band: the same backend, w and x_ref / F
                return fused(G, w, J_h, x_ref, tau0, check_tol, bands[frexp(a)[1]][1])
            return None

        return tick

    def fused_solve(self, G: Any, w: Any, J_h: Any, x_ref: Any, tau0: Any, check_tol: float,
                    F: float = 1.0) -> ForceSolution | None:
        """One tick in one C call: checks, default reference, solve and the allocator's check.

        The Python half of :meth:`fused_tick` (which chooses ``F``).  Returns the checked
        :class:`ForceSolution`, or None for any tick it does not answer itself --
        arguments other than float64 arrays of the right shapes, non-finite numbers, a
        structure with a range constraint, an infeasible or failed solve, a check that
        does not pass -- which the ordinary path then checks, solves and explains.  At
        ``F = 1`` a given ``x_ref`` (n,), ``J_h`` (n, m) and ``tau0`` (m,) are written
        into the structure's input buffer, checked finite and copied into the tick's
        record in C (and with torque limits, written into the torque rows here);
        ``check_tol`` is the allocator's relative tolerance: the check is
        ``check_tol (F + ||w||_inf)``.

        ``F`` (a power of two, N) is the force scale of the tick's band
        (:mod:`~gforce.forces.scaling`), 1 in band 0; another ``F`` is taken by a
        homogeneous problem (no absolute constants: limits, margin, budget,
        regularisation) with ``x_ref`` given or not ``track``: the solve sees
        ``w / F`` and ``x_ref / F`` and the solution is reported in N (``x``,
        residuals, margins, tolerance and ``aux`` times ``F``, exact in floating
        point).
        """
        return self._fused_fn(G, w, J_h, x_ref, tau0, check_tol, F)

    def _fused_closure(self) -> Any:
        """:meth:`fused_solve` as a closure over the structure's constants (buffers,
        shapes, entry point: read as cell variables, not attributes, per tick); the
        state shared with :meth:`solve`, :meth:`solve_many` and the extension's tick
        (the owner of the buffer's ``G``, the warm flag) is in the settings buffer."""
        S = self.structure
        fused_ok, scalable, track, warm_opt = (self._fused_ok, self._scalable, self._track,
                                               self._warm_opt)
        shape_G, shape_w, shape_x = self._shape_G, self._shape_w, self._shape_x
        shape_J, shape_t = self._shape_J, self._shape_t
        Gbuf, wbuf = self._G, self._w
        J_default, zeros_m = self._J_default, self._zeros_m
        torque = self._jp is not None or self._jm is not None
        settings, chk, out = S.settings, S.chk, S.out
        packed_fn, packed_arg = self._packed_fn, self._packed_arg
        n, has_aux, it_at = self._n, self._aux, self._it_at
        xr_at = self._xr_at
        x_at = xr_at + n
        x_end = x_at + n
        t_at = x_end + self._d          # chk: ... x (n), w (d), tau0 (m), J_h (n m)
        J_at = t_at + shape_t[0]
        J_end = J_at + n * shape_t[0]
        tq_end = J_end + shape_t[0]     # ... tau = J_h^T x + tau0 (m), with J_h given
        x_in, t_in, J_in = self._x_in, self._t_in, self._J_in
        problem, meta = self.problem, self._lazy_meta
        make = ForceSolution._make_lazy
        ndarray, f64, isfinite, multiply = np.ndarray, _F64, math.isfinite, np.multiply
        clock = time.perf_counter
        status_of = _STATUS
        owner = 2.0                     # settings[12]: this closure's G is in the buffer

        def fused_solve(G: Any, w: Any, J_h: Any, x_ref: Any, tau0: Any, check_tol: float,
                        F: float = 1.0) -> ForceSolution | None:
            if not fused_ok or (F != 1.0 and not scalable):
                return None
            if (type(G) is not ndarray or G.dtype is not f64 or G.shape != shape_G
                    or type(w) is not ndarray or w.dtype is not f64 or w.shape != shape_w):
                return None
            t_start = clock()
            key = G.tobytes()
            if key != self._G_key or settings[12] != owner:   # finiteness: checked in C
                Gc = G.copy()
                Gc.setflags(write=False)
                Gbuf[...] = Gc
                self._G_copy, self._G_key = Gc, key
                settings[12] = owner
            direct = F == 1.0           # x_ref, tau0, J_h checked and copied in C
            flags = 0
            J = J_default
            if J_h is not None:
                if type(J_h) is not ndarray or J_h.dtype is not f64 or J_h.shape != shape_J:
                    return None
                if direct:
                    J_in[...] = J_h
                    J = J_in
                    flags = 8
                else:
                    v = J_h.reshape(-1)
                    if not isfinite(v @ v):
                        return None
                    J = J_h.copy()
                    J.setflags(write=False)
            tau = zeros_m
            if tau0 is not None:
                if (type(tau0) is not ndarray or tau0.dtype is not f64
                        or tau0.shape != shape_t):
                    return None
                if direct:
                    t_in[...] = tau0
                    tau = t_in
                    flags += 4
                else:
                    tau = tau0.copy()
                    if not isfinite(tau @ tau):
                        return None
            if torque:                  # (F = 1: limits make a problem not homogeneous)
                self._write_torque_rows(J, tau)
            wc = None          # F != 1: the tick's own w (R holds w / F)
            if direct:
                wbuf[...] = w
            else:
                wc = w.copy()
                multiply(wc, 1.0 / F, out=wbuf)
            xr = None          # F != 1: a given x_ref's own copy (R holds x_ref / F)
            if track:
                if x_ref is None:
                    if not direct:
                        return None     # the default reference is formed at F = 1 only
                    flags += 1
                else:
                    if (type(x_ref) is not ndarray or x_ref.dtype is not f64
                            or x_ref.shape != shape_x):
                        return None
                    if direct:
                        x_in[...] = x_ref
                    else:
                        xr = x_ref.copy()
                        if not isfinite(xr @ xr):
                            return None
                        multiply(xr, 1.0 / F, out=x_in)
                    flags += 2
            elif x_ref is not None:
                return None
            settings[7] = 1.0 if (warm_opt and settings[13]) else 0.0
            settings[9] = flags
            settings[10] = check_tol
            t0 = clock()
            code = packed_fn(packed_arg)
            t1 = clock()
            if code != 1 and code != 6:
                settings[13] = 0.0
                if code == 7:
                    settings[12] = 0.0  # not finite: the ordinary path names the argument
                return None
            settings[13] = 1.0 if code == 1 else 0.0
            # one copy holds the tick's results: res, worst, tol, margins, xref, x, w (C
            # side); x is a view into it, the rest is read from it on first access
            # (only as far as the inputs C copied: the J_h and tau tail is n m + 2 m long)
            R = chk[:tq_end if flags & 8 else (J_at if flags & 4 else t_at)].copy()
            tq = None
            if flags & 8:       # the tick's given inputs, as C copied them into chk
                J = R[J_at:J_end].reshape(shape_J)
                J.flags.writeable = False
                tq = R[J_end:tq_end]
            if flags & 4:
                tau = R[t_at:J_at]
            if flags & 2 and direct:
                xr = R[xr_at:x_at]
            aux = out.item(n) if has_aux else None
            if not direct:
                R *= F              # x, residuals, tolerance, margins in N (w: wc)
                if aux is not None:
                    aux *= F
            return make(R[x_at:x_end], (
                _fused_field, int(out.item(it_at)), t1 - t0, clock() - t_start, "fast",
                status_of[code], aux, problem, R, meta, self._G_copy, J, tau, xr, wc, tq))

        fused_solve.__doc__ = FastBackend.fused_solve.__doc__
        return fused_solve

    def reset_warm_start(self) -> None:
        """Forget the last solution: the next tick (any path) starts cold."""
        self.structure.settings[13] = 0.0
        self._lib.fast_reset(self._ptrs[0], self._ptrs[4])

    def solve_many(self, G: np.ndarray, W: np.ndarray, check_tol: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Solve a batch of ticks in one C loop (checked arrays, see
        :meth:`ForceAllocator.solve_many <gforce.forces.allocator.ForceAllocator.solve_many>`).

        ``G`` (d, n) for every tick or (T, d, n), ``W`` (T, d), both C-contiguous
        float64 and finite.  Returns ``(X (T, n), code (T,), iterations (T,),
        worst residual (T,), tolerance (T,))``; a tick whose code is not 1
        (solved) or whose residual exceeds its tolerance has NaN forces.
        """
        if not self._batch_ok:
            raise ValidationError(
                "backend", "the fast backend's batch loop needs a structure without J_h-"
                "dependent rows (range constraint, torque limits)")
        T = W.shape[0]
        S = self.structure
        X = np.empty((T, self._n))
        stat = np.empty((T, 3))
        gstride = self._d * self._n if G.ndim == 3 else 0
        S.settings[7] = 1.0 if self._warm_opt else 0.0
        self._lib.fast_reset(self._ptrs[0], self._ptrs[4])
        self._lib.fast_many(*self._ptrs[:8], 1 if self._track else 0, T, G.ctypes.data, gstride,
                            W.ctypes.data, X.ctypes.data, stat.ctypes.data)
        S.settings[13] = 0.0
        S.settings[12] = 0.0        # the loop overwrote the data buffer's G
        code = stat[:, 0].astype(int)
        tol = check_tol * (1.0 + np.abs(W).max(axis=1))
        bad = ~np.isin(code, _SOLVED) | ~(stat[:, 2] <= tol)
        X[bad] = np.nan
        return X, code, stat[:, 1].astype(int), stat[:, 2], tol

    def _farkas(self, tick: TickData) -> dict:
        """The certificate in the layout's rows, split for the allocator."""
        from .clarabel_backend import farkas_parts

        S, lay = self.structure, self.layout
        out = S.out
        nv, pe, mc = S.nv, S.p, S.mc
        zeta = np.zeros(lay.n_rows)
        zeta[:pe] = out[nv:nv + pe]
        zeta[S.perm] = out[nv + pe:nv + pe + mc]
        q, A_data, b = lay.fill(tick)
        return farkas_parts(zeta, b, lay.wrench_rows, lay.row_contact, self.problem.k)


def _fused_field(name: str, R: np.ndarray, meta: tuple, G: np.ndarray, J: np.ndarray,
                 tau: np.ndarray, xr: np.ndarray | None, w: np.ndarray | None,
                 tq: np.ndarray | None = None) -> Any:
    """A lazy field of a fused tick's :class:`ForceSolution` (``_make_lazy``).

    ``R`` is the tick's copy of the C check's output: residuals (6), worst,
    tolerance, cone margins (k), the reference x_ref (n), x (n), w (d), then the
    given tau0 (m) and J_h (n m) when C copied them;
    ``meta`` = (offset of x_ref, n, G full row rank, track, d); ``G``, ``J``,
    ``tau`` the tick's private arrays, ``xr`` a given x_ref's copy (None: track's
    default reference, in ``R``), ``w`` the tick's own ``w`` when it was scaled
    (None: in ``R``), ``tq`` the torques ``J_h^T x + tau0`` C formed (None: not
    formed, the solution computes them; field ``"tau"``).
    """
    if name == "tau":
        return tq           # R is the solution's own: its slice needs no copy
    if name == "residuals":
        r = R[:6].tolist()
        return {"wrench": r[0], "range": r[1], "cone": r[2], "normal": r[3], "torque": r[4],
                "budget": r[5]}
    if name == "tolerance":
        return R.item(7)
    a, n, frr, track, d = meta
    if name == "cone_margins":
        return R[8:a]
    if name == "tick":
        if track and xr is None:
            xr = R[a:a + n]
        if w is None:
            w = R[a + 2 * n:a + 2 * n + d]
        return TickData(G, w, J, None, xr, tau, None, frr, None)
    raise AttributeError(name)


BACKEND = FastBackend
