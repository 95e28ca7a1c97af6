"""The backend protocol: what a force-allocation solver module must provide.

A backend is one module under ``gforce/forces/`` registered by name in
:data:`gforce.forces.allocator.BACKENDS` (``name -> module path``).  The
module defines a subclass of :class:`Backend` and exposes it as the module
attribute ``BACKEND``; it is imported only when first asked for, so an
optional solver that is not installed costs nothing at ``import gforce``.

What the base does
------------------

The boilerplate every backend needs lives here, so a backend module holds
only what is its own (its solver, its options' meaning):

* ``requires`` -- the optional packages it imports; the default
  :meth:`Backend.available` imports each and raises
  :class:`~gforce.errors.BackendUnavailable` saying what to ``pip install``;
* ``defaults`` -- the options it accepts and their defaults; the base
  rejects an unknown option with a :class:`~gforce.errors.ValidationError`
  listing the known ones and leaves the complete dict in ``self.options``;
* :meth:`Backend.require` -- the lazy import itself (``self.require("clarabel")``
  returns the module), never at module top level, so an optional solver that
  is not installed costs nothing at ``import gforce``;
* the objective check (``objectives``).

Options every backend spells the same way (the base checks their values):

``tol``
    The solver's own tolerance -- the one name for it in every backend: the
    gap and feasibility tolerance of an interior-point solver (``clarabel``,
    ``codegen``, and ``cvxpy`` mapped onto its solver's names), the primal
    feasibility tolerance of the active-set ``qp`` solver (daqp).  A finite
    number in (0, 1); each backend's default is in its ``defaults``.  It is
    not the allocator's acceptance test of the answer, which is
    ``ForceAllocator(..., check_tol=...)``.  The former names ``solver_tol``
    (codegen) and ``primal_tol`` (qp) are rejected with a
    :class:`~gforce.errors.ValidationError` that names ``tol``.
``max_iter``
    The iteration limit, an integer >= 1 (where the solver has one).

Adding a solver is one module (a subclass with ``name``, ``requires``,
``defaults``, ``__init__`` building its structure and ``solve``) and one line
in the registry.

The contract
------------

``Backend.available() -> None`` (classmethod)
    Raise :class:`~gforce.errors.BackendUnavailable` (or
    :class:`~gforce.errors.CompilerUnavailable`) with an actionable message
    if the solver cannot run here (package missing, no C compiler).  The
    default imports ``requires``; override it for anything else.

``Backend(problem, **options)``
    Build **all structure once** from the
    :class:`~gforce.forces.problem.ForceProblem`: solver workspaces,
    sparsity patterns, compiled code.  ``super().__init__(problem, **options)``
    first: it raises :class:`~gforce.errors.ValidationError` for an objective
    the backend cannot solve (the message says which it can) or an unknown
    option, then checks :meth:`available`, and sets ``self.problem`` and
    ``self.options`` (``defaults`` updated by ``options``).
    Typical exact-cone backends take ``problem.layout()`` (a
    :class:`~gforce.forces.layout.ConicLayout`: ``P``, ``A`` patterns,
    ``cones``) and keep it.

``Backend.solve(tick, warm_start) -> RawResult``
    Solve for one :class:`~gforce.forces.problem.TickData` (already checked
    against the structure).  Only numbers change: an exact-cone backend calls
    ``layout.fill(tick)`` for ``(q, A_data, b)`` -- new arrays in the fixed
    pattern -- and updates its workspace.  ``warm_start`` is True when the
    previous call's solution may be used as a starting point.  It must not
    raise for an infeasible problem or a solver failure: it reports them in
    :class:`RawResult` (``status``), and the allocator turns them into
    :class:`~gforce.errors.InfeasibleWrench` / :class:`~gforce.errors.SolverError`.
    It never checks the solution itself; the allocator does (residuals,
    cone margins, limits) and raises if a claimed optimum fails.

Class attributes: ``name`` (the registry name), ``exact`` (True if it
solves the problem's own cones; False for a linearised backend, whose
infeasibility is with respect to its pyramids), ``objectives`` (the
objectives it supports).  A linearised backend also sets the instance
attribute ``edges`` (its pyramid edge count): the allocator builds the
infeasibility certificate for the cones the backend actually solved.

Statuses (``RawResult.status``): :data:`OPTIMAL`, :data:`INFEASIBLE` (the
wrench cannot be resisted), :data:`FAILED` (anything else: iteration limit,
numerical trouble); ``RawResult.solver_status`` carries the solver's own.

>>> RawResult(OPTIMAL, x=np.zeros(3), solver_status="Solved").status
'optimal'
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from types import ModuleType
from typing import Any, ClassVar

import numpy as np

from .._validate import as_bool, as_real
from ..errors import BackendUnavailable, ValidationError

__all__ = ["Backend", "RawResult", "OPTIMAL", "INFEASIBLE", "FAILED", "RENAMED_OPTIONS"]

#: Option names that were renamed, old -> new (rejected with a message naming the new one).
RENAMED_OPTIONS = {"solver_tol": "tol", "primal_tol": "tol"}

#: The solver found a solution it claims optimal (the allocator checks it).
OPTIMAL = "optimal"
#: The solver proved the problem infeasible (the allocator builds the certificate).
INFEASIBLE = "infeasible"
#: Anything else; ``solver_status`` says what.
FAILED = "failed"


@dataclass(slots=True)
class RawResult:
    """What :meth:`Backend.solve` returns.

    Attributes
    ----------
    status:
        :data:`OPTIMAL`, :data:`INFEASIBLE` or :data:`FAILED`.
    x:
        Contact forces (n,) when ``status`` is optimal, else None.
    aux:
        The auxiliary variable (``t`` of ``max_margin``, ``s`` of
        ``min_max_normal``) if the backend has it, else None.
    solver_status:
        The solver's own status (string or code).
    iterations:
        Solver iterations (0 if unknown).
    solve_time:
        The solver's own time for the call in s, if it reports one, else None
        (the allocator measures wall-clock time around ``solve`` regardless).
    dual_wrench:
        When infeasible: the dual of the ``G x = w`` rows, ``u`` (d,), of a
        Farkas certificate in Clarabel's convention (``A^T z = 0``,
        ``b^T z < 0``, ``z in C*``); the allocator proposes ``y = -u/|u|``.
        None if the solver gives none (a fallback certificate is computed).
    dual_bound:
        When infeasible: ``z_o . b_o / |u|``, the dual's bound on
        ``sup y . G x`` (None if unknown).
    contact_weights:
        When infeasible: (k,) dual weight of each contact's rows, or None.
    backend:
        The registry name of the backend that produced the result when it is
        not this one (a fallback), else None; the allocator reports it as
        ``ForceSolution.backend``.
    """

    status: str
    x: np.ndarray | None = None
    aux: float | None = None
    solver_status: Any = None
    iterations: int = 0
    solve_time: float | None = None
    dual_wrench: np.ndarray | None = None
    dual_bound: float | None = None
    contact_weights: np.ndarray | None = None
    backend: str | None = None


class Backend(ABC):
    """Base class of force-allocation backends (see the module docstring for the contract).

    >>> class Nothing(Backend):
    ...     name = "nothing"
    ...     requires = ("no_such_solver_package",)
    ...     def solve(self, tick, warm_start=True):
    ...         return RawResult(FAILED)
    >>> try:
    ...     Nothing.available()
    ... except BackendUnavailable as e:
    ...     print(str(e).split(" (")[0])
    the 'nothing' backend needs the no_such_solver_package package
    """

    name: ClassVar[str] = ""
    exact: ClassVar[bool] = True
    objectives: ClassVar[frozenset[str]] = frozenset(
        {"min_norm", "track", "max_margin", "min_max_normal"})
    #: Import names of the optional packages the backend needs (all of them).
    requires: ClassVar[tuple[str, ...]] = ()
    #: The options the backend accepts, name -> default.
    defaults: ClassVar[Mapping[str, Any]] = {}

    @classmethod
    def available(cls) -> None:
        """Raise :class:`~gforce.errors.BackendUnavailable` if the solver cannot run here.

        The default imports every package in ``requires``.
        """
        for module in cls.requires:
            cls.require(module)

    @classmethod
    def require(cls, module: str, advice: str = "") -> ModuleType:
        """Import the optional dependency ``module`` now (the lazy import of a backend).

        Raises :class:`~gforce.errors.BackendUnavailable` naming the backend,
        the package and the install command (``advice`` appended).
        """
        try:
            return importlib.import_module(module)
        except ImportError as exc:
            raise BackendUnavailable(
                f"the {cls.name!r} backend needs the {module} package ({exc}); install it "
                f"with `pip install {module}`{advice}") from None

    def __init__(self, problem: Any, **options: Any) -> None:
        if problem.objective not in self.objectives:
            raise ValidationError(
                "objective", f"the {self.name!r} backend does not solve {problem.objective!r} "
                f"(it solves {', '.join(sorted(self.objectives))})", value=problem.objective)
        bad = sorted(set(options) - set(self.defaults))
        for old in bad:
            new = RENAMED_OPTIONS.get(old)
            if new in self.defaults:
                raise ValidationError(
                    old, f"the option is now called {new!r} in every backend; pass "
                    f"{new}={options[old]!r} to the {self.name!r} backend", value=options[old])
        if bad:
            raise ValidationError(
                "options", f"unknown option(s) {', '.join(bad)} for the {self.name!r} backend; "
                f"known: {', '.join(self.defaults) or 'none'}", value=bad)
        for name, value in options.items():
            _check_option(name, value, self.defaults[name])
        self._check_available()
        self.problem = problem
        self.options: dict[str, Any] = {**self.defaults, **options}

    def _check_available(self) -> None:
        """The availability check at construction (default: :meth:`available`)."""
        self.available()

    @abstractmethod
    def solve(self, tick: Any, warm_start: bool = True) -> RawResult:
        """Solve one tick (see the module docstring); never raises for infeasibility."""


def _check_tol(name: str, value: Any) -> None:
    if (isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating))
            or not 0.0 < float(value) < 1.0):
        raise ValidationError(name, f"the solver tolerance must be a number in (0, 1), got "
                              f"{value!r}", value=value)


def _check_max_iter(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValidationError(name, f"the iteration limit must be an integer >= 1, got "
                              f"{value!r}", value=value)


#: The options whose values the base checks, for every backend that declares them.
_COMMON_OPTIONS = {"tol": _check_tol, "max_iter": _check_max_iter}


def _check_option(name: str, value: Any, default: Any) -> None:
    """An option's value, checked by its name (``tol``, ``max_iter``) or else by the type
    of its default: a bool option takes a bool, a number a finite real >= 0, a string a
    string; ``None`` only where the default is None."""
    if value is None:
        if default is not None:
            raise ValidationError(name, f"must not be None (default {default!r})", value=value)
        return
    check = _COMMON_OPTIONS.get(name)
    if check is not None:
        check(name, value)
    elif isinstance(default, bool):
        as_bool(value, name)
    elif isinstance(default, (int, float)):
        as_real(value, name, lo=0.0)
    elif isinstance(default, str) and not isinstance(value, str):
        raise ValidationError(name, f"expected a string, got {value!r:.60}", value=value)
