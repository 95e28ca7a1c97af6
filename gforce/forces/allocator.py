"""Build once, solve per tick: :class:`ForceAllocator` and the backend registry.

``BACKENDS`` maps a name to the module that implements it (imported lazily,
see :mod:`gforce.forces.backend` for the protocol).  Per tick,
:meth:`ForceAllocator.solve` checks the numbers against the structure
(:meth:`~gforce.forces.problem.ForceProblem.tick`), calls the backend, and
either returns a checked :class:`~gforce.forces.solution.ForceSolution` or
raises: :class:`~gforce.errors.InfeasibleWrench` with a verified certificate
(:mod:`gforce.forces.certificate`), or :class:`~gforce.errors.SolverError`
with the solver's own status.  It never returns None or an unchecked ``x``.

>>> import numpy as np
>>> from gforce.grasp import Grasp
>>> from gforce.forces.problem import ForceProblem
>>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.5)
>>> alloc = ForceAllocator(ForceProblem.from_grasp(g, "min_norm"))
>>> sol = alloc.solve(g.G, [0, 0, -1.0, 0, 0, 0])      # hold 1 N along -z: needs friction
>>> bool(abs(sol.x[[2, 5]].sum()) < 1e-6), bool(sol.min_margin >= -1e-7)
(False, True)
>>> try:
...     ForceAllocator(alloc.problem, backend="nope")
... except ValueError as e:
...     print(e)
unknown force-allocation backend 'nope'; registered: clarabel, cvxpy, qp, codegen, fast
"""

from __future__ import annotations

import importlib
import time
from typing import Any

import numpy as np

from .._validate import as_real
from ..errors import BackendUnavailable, GforceError, SolverError, UnknownBackend, ValidationError
from .backend import FAILED, INFEASIBLE, Backend
from .certificate import find_certificate, infeasible_wrench
from .problem import _F64, ForceProblem
from .scaling import Scaling
from .solution import ForceSolution

__all__ = ["AUTO", "BACKENDS", "ForceAllocator", "available_backends",
           "backend_class", "allocate", "default_backend"]

#: Registered backends: name -> module (each module's ``BACKEND`` is the class).
BACKENDS: dict[str, str] = {
    "clarabel": "gforce.forces.clarabel_backend",
    "cvxpy": "gforce.forces.cvxpy_backend",
    "qp": "gforce.forces.qp_backend",
    "codegen": "gforce.forces.codegen",
    "fast": "gforce.forces.fast",
}

#: The name :class:`ForceAllocator` takes when no backend is named: :func:`default_backend`.
AUTO = "auto"


def __getattr__(name: str) -> str:
    """``DEFAULT_BACKEND``: the backend :class:`ForceAllocator` uses when none is named,
    a registered name -- ``"fast"`` where its compiled library loads (a C compiler, or a
    cached build), else ``"clarabel"`` (:func:`default_backend`, decided when first read)."""
    if name == "DEFAULT_BACKEND":
        return default_backend()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def default_backend() -> str:
    """The backend ``"auto"`` means: ``"fast"`` if its library loads or builds here, else
    ``"clarabel"`` (decided once per process; a solution's ``backend`` says which ran)."""
    global _DEFAULT
    if _DEFAULT is None:
        from .fast import library_available

        _DEFAULT = "fast" if library_available() else "clarabel"
    return _DEFAULT


_DEFAULT: str | None = None


def backend_class(name: str) -> type[Backend]:
    """The backend class registered as ``name``, checked :meth:`~Backend.available`.

    Raises :class:`~gforce.errors.UnknownBackend` (listing the registered
    names) or :class:`~gforce.errors.BackendUnavailable` (the module or its
    optional dependency is missing; the message says what to install).
    """
    cls = _registered(name)
    cls.available()
    return cls


def _registered(name: str) -> type[Backend]:
    """The class registered as ``name``, imported but not checked for availability
    (its constructor checks, knowing its options)."""
    if name == AUTO:
        name = default_backend()
    if not isinstance(name, str) or name not in BACKENDS:
        raise UnknownBackend(f"unknown force-allocation backend {name!r}; registered: "
                             f"{', '.join(BACKENDS)}")
    modname = BACKENDS[name]
    try:
        mod = importlib.import_module(modname)
    except ModuleNotFoundError as exc:
        raise BackendUnavailable(f"the {name!r} backend cannot be imported: {exc} "
                                 f"(module {modname})") from None
    cls = getattr(mod, "BACKEND", None)
    if cls is None:
        raise BackendUnavailable(f"module {modname} defines no BACKEND class")
    return cls


def available_backends() -> list[str]:
    """Names of the registered backends that can run here (their dependencies import)."""
    out = []
    for name in BACKENDS:
        try:
            backend_class(name)
        except BackendUnavailable:
            continue
        out.append(name)
    return out


class ForceAllocator:
    """Per-tick force allocation for one :class:`~gforce.forces.problem.ForceProblem`.

    Parameters
    ----------
    problem:
        The structure and options (:meth:`ForceProblem.from_grasp`).
    backend:
        A registered name (``"clarabel"``, ``"cvxpy"``, ``"qp"``, ``"codegen"``,
        ``"fast"``) -- see :func:`available_backends` -- or ``"auto"`` (default:
        :func:`default_backend`, ``"fast"`` where it can run, else ``"clarabel"``).
    check_tol:
        Relative tolerance of the per-tick check, in (0, 1): a solution whose
        wrench, range, cone or limit residual exceeds ``check_tol`` times the
        tick's own scale (:meth:`Scaling.tolerance_scale
        <gforce.forces.scaling.Scaling.tolerance_scale>`: its force magnitude in N,
        times the lever arm if that exceeds 1 m) raises
        :class:`~gforce.errors.SolverError`.
    **options:
        Passed to the backend (each backend's docstring lists its options).
    """

    def __init__(self, problem: ForceProblem, backend: str = AUTO, *,
                 check_tol: float = 1e-6, **options: Any) -> None:
        if not isinstance(problem, ForceProblem):
            raise ValidationError("problem", f"expected a ForceProblem (ForceProblem.from_grasp"
                                  f"), got {type(problem).__name__}", value=problem)
        if backend == AUTO:
            backend = default_backend()
        cls = _registered(backend)
        self.problem = problem
        self.backend_name = backend
        self.tol = as_real(check_tol, "check_tol", lo=0.0, hi=1.0, lo_open=True, hi_open=True)
        self.scaling = sc = Scaling(problem)
        self._cls, self._options = cls, options
        # the backend of the band a first tick is most likely in (the problem's own
        # force scale, else 1 N); a problem with limits builds others as ticks need them
        j0, _ = sc.band(max(sc.floor, 1.0))
        self._j0 = j0
        self.backend: Backend = cls(sc.problem_for(j0), **options)
        self._backends: dict[int, Backend] = {j0: self.backend}
        self._warm = False
        self.ticks = 0
        # a backend's one-call tick (checks, solve and check together), tried first on
        # unit geometry (L = 1): it answers ticks in band 0 (F = 1: |w|, |x_ref| and the
        # floor within [1, 256) N, or all zero) and, for a homogeneous problem (one
        # backend for every F), the bands next to it; track without x_ref: the default
        # reference G^+ w + x_o^d, at least |x_o^d|
        fused_tick = getattr(self.backend, "fused_tick", None)
        self._fused = None
        if fused_tick is not None and sc.unit_geometry and j0 == 0:
            sq = np.asarray(problem.squeeze, dtype=float) if sc.track else np.zeros(0)
            floor_ref = max(sc.floor, float(np.max(np.abs(sq), initial=0.0)))
            self._fused = fused_tick(self.tol, sc.floor, floor_ref, sc.homogeneous)

    @property
    def edges(self) -> int | None:
        """The cones the backend solves with: None (exact) or the pyramid edge count."""
        return getattr(self.backend, "edges", self.problem.edges)

    def _backend_for(self, j: int) -> Backend:
        """The backend of force band ``j`` (the homogeneous problem's one backend, else built
        on the first tick in the band and kept)."""
        if self.scaling.homogeneous:
            return self.backend
        b = self._backends.get(j)
        if b is None:
            b = self._backends[j] = self._cls(self.scaling.problem_for(j), **self._options)
            self._warm = False
        return b

    def solve(self, G: Any, w: Any, J_h: Any = None, x_ref: Any = None, tau0: Any = None
              ) -> ForceSolution:
        """Contact forces for one tick.

        ``G`` (d, n), ``w`` (d,) in N / N m, ``J_h`` (n, m) (default: the
        grasp's), ``x_ref`` (n,) (``track``; default ``G^+ w + x_o^d``),
        ``tau0`` (m,) N m.  Returns a checked :class:`ForceSolution`; raises
        :class:`~gforce.errors.InfeasibleWrench` (with a verified certificate),
        :class:`~gforce.errors.SolverError`, or a
        :class:`~gforce.errors.ValidationError` for numbers that do not fit the structure.

        The backend solves in scaled units (:mod:`gforce.forces.scaling`): ``w / F``
        with ``F`` a power of two chosen from the tick's magnitude, moments divided by
        the grasp's lever arm; ``x`` is reported in N (N m), checked to within
        ``check_tol`` of the tick's own scale.
        """
        fused = self._fused
        if fused is not None:
            sol = fused(G, w, J_h, x_ref, tau0)
            if sol is not None:
                self._warm = True
                self.ticks += 1
                return sol
        clock = time.perf_counter
        t_start = clock()
        p = self.problem
        tick = p.tick(G, w, J_h, x_ref, tau0)
        sc = self.scaling
        stick, j, F, S = sc.prepare(tick)
        backend = self.backend if (j == self._j0 or sc.homogeneous) else self._backend_for(j)
        t0 = clock()
        try:
            raw = backend.solve(stick, self._warm)
        except GforceError:
            self._warm = False
            raise
        except Exception as exc:   # a solver's own exception: never past the public call
            self._warm = False
            raise SolverError(f"the {self.backend_name!r} backend raised "
                              f"{type(exc).__name__}: {exc}", solver=self.backend_name,
                              status=type(exc).__name__) from None
        t1 = clock()
        status = raw.status
        x = raw.x
        ran = raw.backend or self.backend_name       # a fallback names the one that ran
        if status == INFEASIBLE:
            self._warm = False
            raise infeasible_wrench(
                backend.problem, stick, raw, ran, self.edges,
                unscale=lambda y, sig: (*sc.unscale_certificate(y, sig, F), tick.w, p))
        if status == FAILED or x is None:
            self._warm = False
            # a solver that gives up on an infeasible tick (inconsistent G x = w rows of a
            # rank-deficient G stall interior-point methods): a certificate still proves it
            found = find_certificate(backend.problem, stick, raw, self.edges)
            if found is not None:
                raise infeasible_wrench(
                    backend.problem, stick, raw, ran, self.edges, found=found,
                    unscale=lambda y, sig: (*sc.unscale_certificate(y, sig, F), tick.w, p))
            raise SolverError(
                f"the {ran!r} backend failed on this tick (solver status "
                f"{raw.solver_status!r}, {raw.iterations} iterations)",
                solver=ran, status=raw.solver_status)
        if type(x) is not np.ndarray or x.dtype is not _F64:
            try:
                x = np.asarray(x, dtype=float)
            except (TypeError, ValueError):
                x = np.empty(0)          # not numbers: the check below rejects it
        if (F != 1.0 or not sc.unit_col) and x.shape == (p.n,):
            x = sc.unscale_x(x, F)      # (F = 1 with D = I: x as it is)
        aux = raw.aux if raw.aux is None else raw.aux * F
        # the check: wrench, range, cone and limit residuals at x (inf if x is not a
        # finite (n,) array), all in one pass over precomputed index arrays
        margins, res, worst = p.check_point(x, tick)
        tol = self.tol * S
        sol = ForceSolution._make(
            x, margins, res, raw.iterations, t1 - t0, clock() - t_start, ran,
            raw.solver_status, tol, aux, p, tick)
        if not worst <= tol:
            self._warm = False
            sol.check()
            raise SolverError(   # unreachable unless check() and check_point disagree
                f"the {ran!r} backend's solution failed the check "
                f"(largest violation {worst!r}, tolerance {tol:.3g})",
                solver=ran, status=raw.solver_status)
        self._warm = True
        self.ticks += 1
        return sol

    def reset_warm_start(self) -> None:
        """Forget the last tick: the next solve starts cold, as the first one did (every
        backend's own warm start too, e.g. the ``fast`` backend's last active set)."""
        self._warm = False
        for b in self._backends.values():      # (self.backend among them)
            reset = getattr(b, "reset_warm_start", None)
            if reset is not None:
                reset()

    def solve_many(self, G: Any, W: Any) -> Any:
        """Solve ``T`` ticks at once: ``G`` (d, n) or (T, d, n), ``W`` (T, d).

        Returns a :class:`~gforce.forces.batch.ForceBatch` (forces, per-tick
        status, iterations, residuals); the ``fast`` backend runs the whole loop
        in C.  See :mod:`gforce.forces.batch`.
        """
        from .batch import solve_many

        return solve_many(self, G, W)

    def __repr__(self) -> str:
        return f"ForceAllocator({self.backend_name!r}, {self.problem.describe()})"


def allocate(grasp: Any, w: Any, objective: str = "track", *, backend: str = AUTO,
             x_ref: Any = None, tau0: Any = None, backend_options: dict | None = None,
             **problem_options: Any) -> ForceSolution:
    """One-shot convenience: build the problem and allocator for ``grasp`` and solve once.

    For a control loop build a :class:`ForceAllocator` once and call its
    ``solve`` every tick instead; this rebuilds everything on each call.
    ``problem_options`` go to :meth:`ForceProblem.from_grasp`.
    """
    problem = ForceProblem.from_grasp(grasp, objective, **problem_options)
    alloc = ForceAllocator(problem, backend, **(backend_options or {}))
    return alloc.solve(grasp.G, w, grasp.J_h, x_ref, tau0)
