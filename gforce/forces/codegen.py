"""The ``codegen`` backend: an interior-point solver compiled for one problem structure.

At construction the backend takes a small C program -- a primal-dual
interior-point method for the conic QP of the problem's
:class:`~gforce.forces.layout.ConicLayout`, shipped as package data in
``gforce/forces/codegen_solver.c`` -- prepends every dimension and the cone
layout of the structure as compile-time constants, compiles it with the system C
compiler into a shared library, caches the library on disk and loads it with
:mod:`ctypes` (standard library only: no code generator or binding package).
Every tick only numbers are written into a preallocated buffer and one C
function is called.

The method (after Boyd & Wegbreit, "Fast computation of optimal contact
forces", IEEE T-RO 23(6), 2007, and Vandenberghe's CVXOPT ``coneqp``):
Nesterov-Todd scaling, Mehrotra predictor-corrector, the scaled KKT system
reduced to ``[P + G^T W^-2 G, A^T; A, 0]`` (``n_var + d + n_r`` square) and
factored by an *envelope* LDL^T that finds the block-diagonal structure of
the cones (and a diagonal ``P``) from exact zeros at run time, so its cost
grows with the contacts, not their cube; static and dynamic regularisation,
iterative refinement of the corrector on the unregularised system.
Infeasibility is detected by a Farkas certificate ``A^T z = 0, b^T z < 0,
z in C*`` (checked in C); its wrench part goes to the allocator, which
verifies it independently (:mod:`gforce.forces.certificate`).

Supported: all four objectives (``min_norm``, ``track``, ``max_margin``,
``min_max_normal``), exact cones and pyramids (``edges``), ``G x = w``,
``x in R(J_h)``, normal-force limits, torque limits, the budget, the cone
margin and the friction safety factor -- everything the layout encodes.
Interior-point methods gain nothing from a warm start; ``warm_start`` is
accepted and ignored.  One backend instance must not be used by two threads
at once (each instance owns its workspace; separate instances are independent).

Failure handling: if the compiled solver stops without a verdict (iteration
limit, numerical trouble) the tick is re-solved by the ``clarabel`` backend
(option ``fallback=True``, default), so a hard tick costs time, never a wrong
answer.  Such a tick says so: its ``ForceSolution.backend`` is ``"clarabel"``
(``"codegen"`` on every tick the compiled solver answered), its
``solver_status`` ``"codegen <why> -> clarabel <status>"``, and the first
one of each backend instance issues a :class:`RuntimeWarning`.  With
``fallback=False`` such a tick is reported as failed.

Cache: ``$GFORCE_CACHE_DIR/codegen/<key>/`` (default
``~/.cache/gforce/codegen/<key>/``, or the option ``cache_dir``) holds the
generated source, the library and ``build.json``.  ``<key>`` is a SHA-256 of
what the library depends on -- the generated C source (dimensions, cone
sizes), the ABI version, the compile flags, the platform -- and not of the
compiler, so problems that share a structure share a library (``mu``,
``gamma``, limits and weights are run-time numbers) and **a cached library
loads without a compiler**.  Builds go to a temporary directory renamed
into place (concurrent builders never see a half-written library); a
corrupt entry is set aside and rebuilt; directories and files are created
with the process' umask (``umask 027``: ``0o750`` / ``0o640``, readable by
the group; ``umask 002`` lets a group share one cache).  See
:mod:`gforce._cbuild`.

Compiler: looked for only when a structure must be built: ``$CC`` if set (it
may carry arguments), else ``cc``, ``gcc`` or ``clang`` on ``PATH``.  No
compiler, or one that cannot be executed, raises
:class:`~gforce.errors.CompilerUnavailable` (saying what to install); a
failed, timed-out or unusable build :class:`~gforce.forces.codegen.BuildError`
with the compiler's stderr tail -- both :class:`~gforce.errors.BackendError`.
The first build of a structure takes ~1 s.

Options: ``cache_dir`` (path), ``tol`` (gap and feasibility tolerance,
relative and absolute, in [1e-15, 1e-3], default 1e-12), ``max_iter`` (50),
``fallback`` (True), ``compile_timeout`` (s, 300).

>>> import tempfile
>>> import numpy as np
>>> from gforce.grasp import Grasp
>>> from gforce.forces import ForceProblem, ForceAllocator
>>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0], [0, 1, 0]],
...                         [[1, 0, 0], [-1, 0, 0], [0, 1, 0]], "point", mu=0.6)
>>> p = ForceProblem.from_grasp(g, "track", squeeze=3.0)
>>> alloc = ForceAllocator(p, backend="codegen", cache_dir=tempfile.mkdtemp())
>>> sol = alloc.solve(g.G, [0, 0, -1.0, 0, 0, 0])
>>> sol.status, bool(sol.wrench_residual < 1e-9), alloc.backend.build.compiled
('optimal', True, True)
"""

from __future__ import annotations

import ctypes
import functools
import logging
import os
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .. import _cbuild
from .._cbuild import BuildError, BuildInfo, find_compiler
from ..errors import BackendError, CompilerUnavailable, ValidationError
from .backend import FAILED, INFEASIBLE, OPTIMAL, Backend, RawResult
from .problem import TickData

__all__ = [
    "ABI_VERSION",
    "BACKEND",
    "BuildError",
    "BuildInfo",
    "CodegenBackend",
    "CompiledSolver",
    "c_source",
    "cache_root",
    "find_compiler",
    "structure_key",
]

log = logging.getLogger(__name__)

#: Version of the C interface (``gf_dims`` returns it); part of the cache key.
ABI_VERSION = 1

_STATUS = {1: "solved", 2: "primal_infeasible", 3: "max_iterations", 4: "numerical_error"}
_INFO = 8
#: Reduced tolerance at which a solve stopped early still counts (``"almost_solved"``).
_REDUCED_TOL = 1e-8

#: The solver's C source (package data), after the structure's header that ``c_source``
#: prepends (GF_N, GF_NP, GF_M, GF_NB, GF_DEG, GF_ABI and the cone block tables).
_C_FILE = "codegen_solver.c"


@functools.cache
def _c_body() -> str:
    """The shared cone kernels (:data:`gforce.forces.fast.SOC_KERNELS`), then the solver."""
    return _cbuild.package_source(__package__, "soc_kernels.c", _C_FILE)


def c_source(n: int, n_eq: int, blocks: tuple[tuple[str, int], ...]) -> str:
    """The C source of the solver for one structure.

    ``n`` variables, ``n_eq`` equality rows, and ``blocks`` the inequality
    cones in row order, each ``("nonneg", size)`` or ``("soc", size)`` (the
    first entry of a second-order block is the bound).
    """
    if n < 1:
        raise ValidationError("n", f"a conic program needs at least one variable, got {n}")
    starts, kinds, sizes = [], [], []
    r = 0
    for i, (kind, size) in enumerate(blocks):
        if kind not in ("nonneg", "soc") or int(size) < 1 or (kind == "soc" and size < 2):
            raise ValidationError("blocks", f"unsupported cone block {(kind, size)!r}",
                                  index=i, value=(kind, size))
        starts.append(r)
        kinds.append(0 if kind == "nonneg" else 1)
        sizes.append(int(size))
        r += int(size)
    deg = sum(s if k == 0 else 1 for k, s in zip(kinds, sizes, strict=True))

    def arr(v: list[int]) -> str:
        return "{" + ", ".join(str(i) for i in (v or [0])) + "}"

    head = (f"/* generated by gforce.forces.codegen: n = {n}, equalities = {n_eq}, "
            f"cones = {list(blocks)} */\n"
            f"#define GF_ABI {ABI_VERSION}\n#define GF_N {n}\n#define GF_NP {n_eq}\n"
            f"#define GF_M {r}\n#define GF_NB {len(blocks)}\n#define GF_DEG {deg}\n"
            f"static const int GF_BLK_KIND[] = {arr(kinds)};\n"
            f"static const int GF_BLK_SIZE[] = {arr(sizes)};\n"
            f"static const int GF_BLK_START[] = {arr(starts)};\n")
    return head + _c_body()


# -- build ------------------------------------------------------------------------------

_COMPONENT = "codegen"
_LIB = "libgforce_codegen.so"


def cache_root(cache_dir: str | os.PathLike | None = None) -> Path:
    """Directory that holds one sub-directory per compiled structure.

    ``cache_dir`` if given, else ``$GFORCE_CACHE_DIR/codegen``, else
    ``$XDG_CACHE_HOME/gforce/codegen`` (``~/.cache/gforce/codegen``).
    """
    return _cbuild.cache_root(_COMPONENT, cache_dir)


def structure_key(source: str) -> str:
    """The cache key (24 hex digits) of a solver source (:func:`gforce._cbuild.cache_key`)."""
    return _cbuild.cache_key(source, abi=ABI_VERSION)


def _build(source: str, dims: tuple[int, ...], cache_dir: str | os.PathLike | None,
           timeout: float) -> tuple[ctypes.CDLL, BuildInfo]:
    def check(lib: ctypes.CDLL) -> None:
        out = (ctypes.c_int * 5)()
        lib.gf_dims.restype = ctypes.c_int
        lib.gf_dims.argtypes = [ctypes.c_void_p]
        abi = lib.gf_dims(out)
        if abi != ABI_VERSION or tuple(out) != dims:
            raise OSError(f"the library has ABI {abi} and dimensions {tuple(out)}, "
                          f"expected ABI {ABI_VERSION} and {dims}")

    return _cbuild.build_library(source, component=_COMPONENT, lib_name=_LIB, abi=ABI_VERSION,
                                 cache_dir=cache_dir, check=check, meta={"dims": list(dims)},
                                 timeout=timeout)


# -- the compiled solver ----------------------------------------------------------------

class CompiledSolver:
    """A compiled interior-point solver for one conic-QP structure (dense data).

    Solves ``min 1/2 x^T P x + q^T x`` s.t. ``A x = b``, ``h - G x in K`` with
    ``K`` the product of ``blocks`` (``("nonneg", r)`` / ``("soc", q)``).  Write
    the numbers into the views :attr:`P` (n, n), :attr:`q` (n,), :attr:`A`
    (n_eq, n), :attr:`b` (n_eq,), :attr:`G` (m, n), :attr:`h` (m,) and call
    :meth:`solve`; the results are in the views :attr:`x`, :attr:`y`, :attr:`z`,
    :attr:`s` (overwritten by the next call) and :attr:`info`.

    >>> import tempfile
    >>> S = CompiledSolver(2, 1, (("nonneg", 2),), cache_dir=tempfile.mkdtemp())
    >>> S.P[:] = np.eye(2); S.A[:] = [[1.0, 1.0]]; S.b[:] = [1.0]; S.G[:] = -np.eye(2)
    >>> S.solve(), np.round(S.x, 6).tolist()       # min |x|^2/2, x1 + x2 = 1, x >= 0
    ('solved', [0.5, 0.5])
    """

    def __init__(self, n: int, n_eq: int, blocks: tuple[tuple[str, int], ...], *,
                 cache_dir: str | os.PathLike | None = None, tol: float = 1e-12,
                 max_iter: int = 50, compile_timeout: float = _cbuild.DEFAULT_TIMEOUT
                 ) -> None:
        if (isinstance(compile_timeout, bool)
                or not isinstance(compile_timeout, (int, float, np.integer, np.floating))
                or not 0 < compile_timeout < float("inf")):
            raise ValidationError("compile_timeout", f"must be a positive number of seconds, "
                                  f"got {compile_timeout!r}", value=compile_timeout)
        self.source = c_source(n, n_eq, tuple(blocks))
        self.blocks = tuple((str(k), int(s)) for k, s in blocks)
        m = sum(s for _, s in self.blocks)
        deg = sum(s if k == "nonneg" else 1 for k, s in self.blocks)
        self.n, self.n_eq, self.m = n, n_eq, m
        self.lib, self.build = _build(self.source, (n, n_eq, m, len(self.blocks), deg),
                                      cache_dir, compile_timeout)
        nw = (int(self.lib.gf_work_size()) + 7) // 8
        self._work = np.zeros(nw)
        self._data = np.zeros(n * n + n + n_eq * n + n_eq + m * n + m)
        self._out = np.zeros(n + n_eq + 2 * m + _INFO)
        sizes = [(n, n), (n,), (n_eq, n), (n_eq,), (m, n), (m,)]
        views, o = [], 0
        for shp in sizes:
            size = int(np.prod(shp))
            views.append(self._data[o:o + size].reshape(shp))
            o += size
        self.P, self.q, self.A, self.b, self.G, self.h = views
        o = 0
        outs = []
        for size in (n, n_eq, m, m, _INFO):
            outs.append(self._out[o:o + size])
            o += size
        self.x, self.y, self.z, self.s, self.info = outs
        self.settings = np.zeros(6)
        self.set_tolerances(tol, max_iter)
        fn = self.lib.gf_solve
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.c_void_p] * 4
        self._fn = fn
        self._args = tuple(a.ctypes.data for a in (self._work, self._data, self.settings,
                                                   self._out))

    def set_tolerances(self, tol: float = 1e-12, max_iter: int = 50) -> None:
        """Gap/feasibility tolerance (relative and absolute) and the iteration limit."""
        if not (isinstance(tol, (int, float)) and 1e-15 <= tol <= 1e-3):
            raise ValidationError("tol", f"must be a number in [1e-15, 1e-3], got {tol!r}",
                                  value=tol)
        if not (isinstance(max_iter, (int, np.integer)) and 1 <= max_iter <= 10000):
            raise ValidationError("max_iter", f"must be an integer in [1, 10000], got "
                                  f"{max_iter!r}", value=max_iter)
        # max_iter, eps_abs, eps_rel, eps_feas, eps_inf, static regularisation
        self.settings[:] = (max_iter, tol, tol, tol, 1e-9, 1e-9)

    def solve(self) -> str:
        """Run the solver on the current data; returns its status name.

        ``"solved"``, ``"primal_infeasible"`` (then ``y, z`` hold a Farkas
        certificate: ``A^T y + G^T z = 0``, ``b.y + h.z = -1``, ``z in K``),
        ``"max_iterations"`` or ``"numerical_error"``.
        """
        return _STATUS[self._fn(*self._args)]

    def solve_code(self) -> int:
        """:meth:`solve` returning the raw status code (1..4), for the per-tick path."""
        return self._fn(*self._args)

    def almost_solved(self, tol: float = _REDUCED_TOL) -> bool:
        """Whether the last iterate meets the reduced tolerance ``tol`` (relative).

        For a solve that stopped at the iteration limit or on numerical
        trouble: primal and dual residuals and the duality gap within ``tol``
        (relative to the data and the objective), the last iterate finite.
        """
        i = self.info
        if not np.all(np.isfinite(self._out)):
            return False
        nb = max(float(np.max(np.abs(self.b), initial=0.0)),
                 float(np.max(np.abs(self.h), initial=0.0)))
        nq = float(np.max(np.abs(self.q), initial=0.0))
        pobj, dobj = float(i[2]), float(i[3])
        scale = max(1.0, min(abs(pobj), abs(dobj)))
        return bool(i[4] <= tol * (1.0 + nb) and i[5] <= tol * (1.0 + nq)
                    and i[6] <= tol * scale and abs(pobj - dobj) <= tol * scale)

    @property
    def iterations(self) -> int:
        """Iterations of the last solve."""
        return int(self.info[1])

    def residuals(self) -> dict[str, float]:
        """The last solve's ``primal`` and ``dual`` residuals (inf-norm) and ``gap`` (s.z)."""
        return {"primal": float(self.info[4]), "dual": float(self.info[5]),
                "gap": float(self.info[6])}


# -- the backend ------------------------------------------------------------------------

class CodegenBackend(Backend):
    """Force allocation by a solver compiled for the problem's structure (module docstring).

    Attributes
    ----------
    layout:
        The problem's :class:`~gforce.forces.layout.ConicLayout`.
    solver:
        The :class:`CompiledSolver`.
    build:
        Its :class:`BuildInfo` (``build.compiled`` is False when it came from the cache).
    """

    name = "codegen"
    exact = True
    defaults = {"cache_dir": None, "tol": 1e-12, "max_iter": 50, "fallback": True,
                "compile_timeout": _cbuild.DEFAULT_TIMEOUT}

    @classmethod
    def available(cls) -> None:
        """Raise :class:`~gforce.errors.CompilerUnavailable` if the backend cannot run here.

        It can when the default cache holds compiled structures (they load
        without a compiler) or when a C compiler builds a probe library.
        """
        if not _cbuild.cached_entries(_COMPONENT):
            find_compiler()

    def _check_available(self) -> None:
        """Nothing before the build: a cached structure needs no compiler, and a build
        that does reports a missing or broken one itself."""

    def __init__(self, problem: Any, **options: Any) -> None:
        super().__init__(problem, **options)
        options = self.options
        fallback = options["fallback"]
        if not isinstance(fallback, bool):
            raise ValidationError("fallback", f"must be True or False, got {fallback!r}",
                                  value=fallback)
        self.fallback = fallback
        lay = self.layout = problem.layout()
        cones = lay.cones
        n_eq = lay.n_eq
        blocks = tuple(c for c in cones if c[0] != "zero")
        if sum(s for kind, s in cones if kind == "zero") != n_eq or (
                n_eq and cones[0] != ("zero", n_eq)):
            raise BackendError(f"codegen: unexpected layout cones {cones} (the equality rows "
                               f"must come first)")
        wr, rr, tr = lay.wrench_rows, lay.range_rows, lay.torque_rows
        d = wr.stop - wr.start
        # a G without full row rank (two point contacts: rank 5) gives linearly dependent
        # equality rows, which make the reduced KKT system singular and the LP-like
        # objectives fragile: the solver is compiled for r = rank G independent rows
        # U_r^T G x = U_r^T w instead (U_r: G's left singular vectors, per G)
        self._rank = r = (problem.G_rank if d and problem.G_rank < d and wr.start == 0
                          else d)
        self._drop = d - r
        try:
            self.solver = S = CompiledSolver(lay.n_var, n_eq - self._drop, blocks,
                                             cache_dir=options["cache_dir"],
                                             tol=options["tol"],
                                             max_iter=options["max_iter"],
                                             compile_timeout=options["compile_timeout"])
        except CompilerUnavailable as exc:
            raise CompilerUnavailable(
                f"codegen: this problem's structure is not in the cache and cannot be built: "
                f"{exc}; meanwhile use backend='clarabel'") from None
        self.build = S.build
        # constant data, once
        P = lay.P.toarray()
        S.P[:] = P + P.T - np.diag(np.diag(P))
        S.q[:] = lay.q_base
        A = lay.dense_A(lay.A.data)
        S.A[:r] = A[:r]                 # the wrench rows: zeros, written per tick
        S.A[r:] = A[d:n_eq]
        S.G[:] = A[n_eq:]
        S.b[:r] = lay.b_base[:r]
        S.b[r:] = lay.b_base[d:n_eq]
        S.h[:] = lay.b_base[n_eq:]
        # per-tick views into the data buffer
        n, m = lay.n_x, problem.m
        self._n = n
        self._G = S.A[:r, :n] if d else None
        self._w = S.b[:r] if d else None
        self._N = (S.A[rr.start - self._drop:rr.stop - self._drop, :n] if rr.stop > rr.start
                   else None)
        self._red_key: bytes | None = None     # G's bytes of the cached U_r, U_perp
        self._Ur = self._Up = None
        self._red_ok = True
        t0 = tr.start - n_eq
        self._jp = self._jm = None
        if problem.tau_max is not None:
            self._jp = (S.G[t0:t0 + m, :n], S.h[t0:t0 + m], problem.tau_max.copy())
            t0 += m
        if problem.tau_min is not None:
            self._jm = (S.G[t0:t0 + m, :n], S.h[t0:t0 + m], problem.tau_min.copy())
        self._track = lay.objective == "track"
        self._q = S.q[:n]
        self._negw = -problem.weights
        self._aux = lay.n_var > n
        self._b_full = np.zeros(lay.n_rows)
        self._it = S.n + S.n_eq + 2 * S.m + 1      # index of info[1] (iterations) in _out
        self._clarabel: Backend | None = None
        self._warned = False
        self._check_mapping()

    def _row_basis(self, G: np.ndarray) -> None:
        """``U_r`` (d, r) and ``U_perp`` (d, d - r) of ``G``'s SVD, cached on ``G``'s bytes.

        ``_red_ok`` is False when ``G``'s numerical rank exceeds ``r`` (the reduced rows
        would drop part of ``G x = w``: such a tick goes to the fallback).
        """
        key = G.tobytes()
        if key != self._red_key:
            U, sv, _ = np.linalg.svd(G)
            rank = int(np.sum(sv > sv[0] * 1e-10)) if sv.size and sv[0] > 0 else 0
            self._Ur, self._Up = U[:, :self._rank], U[:, self._rank:]
            self._red_ok = rank <= self._rank
            self._red_key = key

    def _write(self, tick: TickData) -> None:
        """Write one tick's numbers into the solver's data (no allocation of problem data)."""
        if self._G is not None:
            if self._drop:
                self._row_basis(tick.G)
                Urt = self._Ur.T
                self._G[...] = Urt @ tick.G
                self._w[...] = Urt @ tick.w
            else:
                self._G[...] = tick.G
                self._w[...] = tick.w
        if self._N is not None:
            self._N[...] = tick.N.T
        if self._jp is not None:
            J, h, tmax = self._jp
            J[...] = tick.J_h.T
            np.subtract(tmax, tick.tau0, out=h)
        if self._jm is not None:
            J, h, tmin = self._jm
            np.negative(tick.J_h.T, out=J)
            np.subtract(tick.tau0, tmin, out=h)
        if self._track:
            np.multiply(self._negw, tick.x_ref, out=self._q)

    def _check_mapping(self) -> None:
        """Check, once, that :meth:`_write` reproduces the layout's own ``fill_dense``."""
        p, lay, S = self.problem, self.layout, self.solver
        rng = np.random.default_rng(0)
        n, m, d = p.n, p.m, p.d
        N = rng.normal(size=(n, p.n_range)) if p.n_range else None
        tick = TickData(G=rng.normal(size=(d, n)), w=rng.normal(size=d),
                        J_h=rng.normal(size=(n, m)), N=N,
                        x_ref=rng.normal(size=n) if self._track else None,
                        tau0=rng.normal(size=m), Gpw=np.zeros(n))
        saved = S._data.copy()
        key = self._red_key
        self._write(tick)
        q, A, b = lay.fill_dense(tick)
        r, d, ne = self._rank, self._rank + self._drop, lay.n_eq
        if self._drop:            # the reduced wrench rows U_r^T [G, 0] and U_r^T w
            A = np.vstack([self._Ur.T @ A[:d], A[d:]])
            b = np.concatenate([self._Ur.T @ b[:d], b[d:]])
            ne -= self._drop
        ok = (np.array_equal(S.q, q) and np.array_equal(S.A[:r], A[:r])
              and np.array_equal(S.A[r:], A[r:ne]) and np.array_equal(S.G, A[ne:])
              and np.array_equal(S.b, b[:ne]) and np.array_equal(S.h, b[ne:]))
        S._data[:] = saved
        self._red_key = None if key is None else key
        if not ok:
            raise BackendError("codegen: the per-tick data mapping disagrees with the layout's "
                               "fill_dense (the layout's row order changed); please report")

    def solve(self, tick: TickData, warm_start: bool = True) -> RawResult:
        """Solve one tick (never raises for infeasibility; see the backend protocol)."""
        S = self.solver
        self._write(tick)
        if self._drop:
            wp = self._Up.T @ tick.w
            if float(wp @ wp) > (1e-9 * (1.0 + float(np.linalg.norm(tick.w)))) ** 2:
                # w has a part outside R(G): y = U_perp wp / |wp| separates (y . G x = 0)
                return RawResult(INFEASIBLE, solver_status="w has a component outside R(G)",
                                 dual_wrench=-(self._Up @ wp), dual_bound=0.0)
            if not self._red_ok:
                return self._fallback(tick, warm_start, "rank_exceeds_structure", 0, 0.0)
        t0 = time.perf_counter()
        code = S._fn(*S._args)
        elapsed = time.perf_counter() - t0
        if code == 1:
            out = S._out
            n = self._n
            return RawResult(OPTIMAL, out[:n].copy(), float(out[n]) if self._aux else None,
                             "solved", int(out[self._it]), elapsed)
        status = _STATUS[code]
        if code != 2 and S.almost_solved():
            n = self._n
            out = S._out
            return RawResult(OPTIMAL, x=out[:n].copy(),
                             aux=float(out[n]) if self._aux else None,
                             solver_status=f"almost_solved ({status})",
                             iterations=int(S.info[1]), solve_time=elapsed)
        if code == 2:
            from .clarabel_backend import farkas_parts

            # the certificate in the layout's rows: (y, z) with the wrench part mapped
            # back from the reduced rows (u = U_r y_r: A^T u-part is unchanged)
            b = self._b_full
            r, drop = self._rank, self._drop
            d = r + drop
            ne = S.n_eq + drop
            b[:d] = tick.w
            b[d:ne] = S.b[r:]
            b[ne:] = S.h
            yw = self._Ur @ S.y[:r] if drop else S.y[:r]
            zeta = np.concatenate([yw, S.y[r:], S.z])
            return RawResult(INFEASIBLE, solver_status=status, iterations=int(S.info[1]),
                             solve_time=elapsed,
                             **farkas_parts(zeta, b, self.layout.wrench_rows,
                                            self.layout.row_contact, self.problem.k))
        return self._fallback(tick, warm_start, status, int(S.info[1]), elapsed)

    def _fallback(self, tick: TickData, warm_start: bool, status: str, iterations: int,
                  elapsed: float) -> RawResult:
        """The tick re-solved by clarabel (``fallback=True``), else reported failed."""
        if not self.fallback:
            return RawResult(FAILED, solver_status=status, iterations=iterations,
                             solve_time=elapsed)
        if self._clarabel is None:
            from .clarabel_backend import ClarabelBackend

            self._clarabel = ClarabelBackend(self.problem)
        raw = self._clarabel.solve(tick, warm_start)
        log.info("codegen: %s after %d iterations; clarabel says %s", status,
                 iterations, raw.solver_status)
        if not self._warned:
            self._warned = True
            warnings.warn(
                f"codegen: the compiled solver gave no verdict on a tick ({status}); the "
                f"clarabel backend solved it instead -- such ticks report "
                f"ForceSolution.backend == 'clarabel' (warned once per backend instance)",
                RuntimeWarning, stacklevel=4)
        raw.backend = "clarabel"
        raw.solver_status = f"codegen {status} -> clarabel {raw.solver_status}"
        raw.iterations += iterations
        raw.solve_time = elapsed + (raw.solve_time or 0.0)
        return raw


BACKEND = CodegenBackend
