"""Grasp planning by the performance measure (thesis Algorithm 4.1, §4.2.2).

Algorithm 4.1: (1) describe object and hand, (2) write ``G`` and ``J_h``, (3) model the
task by its two ellipsoids and choose the selection parameter ``gamma``, (4) take the
performance measure ``PM = mu_t^gamma mu_w^(1 - gamma)`` (eq. 4.15) as the objective,
(5) solve the optimisation.  Steps 1–2 are a **grasp family**: a callable mapping a
parameter vector ``q`` (contact locations on the object, finger configurations with the
kinematic closure solved -- for instance :meth:`gforce.models.TwoFingerPlanar.grasp_at`)
to a :class:`~gforce.grasp.Grasp`; a parameter the hand cannot realise (outside the
finger workspace) makes it raise a :class:`~gforce.errors.GforceError`.  Step 5 is
:func:`plan_grasp`: a sweep over the parameter box scored by the vectorised closed forms
(:func:`score_grasps`), then a bounded local optimisation from the best sweep point.

>>> import numpy as np
>>> from gforce.grasp import Grasp
>>> from gforce.quality import TaskEllipsoid
>>> def family(q):                      # two antipodal fingers at angle q on a unit disc
...     p = np.array([[np.cos(q[0]), np.sin(q[0])], [-np.cos(q[0]), -np.sin(q[0])]])
...     return Grasp.from_contacts(p, p, "point", mu=0.5, planar=True)
>>> w = TaskEllipsoid.from_axes(np.eye(3), [1.0, 2.0, 0.5])
>>> t = TaskEllipsoid.from_axes(np.eye(3), [1.0, 1.0, 1.0])
>>> plan = plan_grasp(family, (0.0, np.pi / 2), w, t, gamma=0.5, n_sweep=31)
>>> plan.sweep.params.shape, bool(plan.sweep.feasible.all()), bool(plan.pm >= plan.sweep.pm.max())
((31, 1), True, True)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._validate import as_array, as_bool, as_int, as_real
from .errors import GforceError, ShapeError, ValidationError
from .grasp import Grasp
from .quality import (
    MuWBracket,
    TaskEllipsoid,
    check_gamma,
    mu_t,
    mu_t_batch,
    mu_w,
    mu_w_batch,
    pm_from,
)

__all__ = ["SweepCurves", "GraspPlan", "score_grasps", "plan_grasp"]

GraspFamily = Callable[[np.ndarray], Grasp]

_OBJECTIVES = ("pm", "mu_t", "mu_w")


@dataclass(frozen=True)
class SweepCurves:
    """The quality measures along a parameter sweep (the curves of Fig. 4.7).

    ``params`` (N, p); ``mu_t``, ``mu_w``, ``pm`` (N,); ``feasible`` (N,) is False where
    the family raised (the measures are 0 there, never NaN) and ``reasons`` holds the
    error messages of those points (empty strings elsewhere).
    """

    params: np.ndarray
    mu_t: np.ndarray
    mu_w: np.ndarray
    pm: np.ndarray
    feasible: np.ndarray
    reasons: tuple[str, ...]

    def argmax(self, which: str = "pm") -> np.ndarray:
        """Parameters (p,) of the best feasible sweep point for ``pm``, ``mu_t`` or ``mu_w``."""
        vals = self._values(which)
        return self.params[int(np.argmax(np.where(self.feasible, vals, -np.inf)))].copy()

    def _values(self, which: str) -> np.ndarray:
        if which not in _OBJECTIVES:
            raise ValidationError("which", f"expected one of {_OBJECTIVES}, got {which!r}",
                                  value=which)
        return {"pm": self.pm, "mu_t": self.mu_t, "mu_w": self.mu_w}[which]


@dataclass(frozen=True)
class GraspPlan:
    """The result of Algorithm 4.1.

    Attributes
    ----------
    optimum:
        (p,) the best parameters found (after local refinement).
    value:
        The objective there (``pm``, ``mu_t`` or ``mu_w``).
    pm, mu_t, mu_w:
        The three measures at ``optimum``.
    grasp:
        The family's grasp at ``optimum``.
    sweep:
        The :class:`SweepCurves` of the sweep.
    objective, gamma, with_cones:
        What was maximised and how.
    refined:
        True if the local optimisation improved on the best sweep point.
    n_evaluations:
        Grasps built and scored.
    elapsed:
        Wall-clock seconds.
    """

    optimum: np.ndarray
    value: float
    pm: float
    mu_t: float
    mu_w: float
    grasp: Grasp
    sweep: SweepCurves
    objective: str
    gamma: float
    with_cones: bool
    refined: bool
    n_evaluations: int
    elapsed: float


def _stackable(grasps: Sequence[Grasp]) -> bool:
    g0 = grasps[0]
    return all(g.G.shape == g0.G.shape and g.J_h.shape == g0.J_h.shape for g in grasps)


def score_grasps(grasps: Sequence[Grasp], wrench_task: TaskEllipsoid,
                 twist_task: TaskEllipsoid, gamma: float = 0.5, *, with_cones: bool = False,
                 rtol: float = 1e-2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(mu_t, mu_w, PM)`` of N candidate grasps, each (N,).

    Closed forms (eqs. 4.12, 4.13, 4.15), vectorised over the stack when the grasps share
    shapes (:func:`gforce.quality.mu_t_batch`, :func:`~gforce.quality.mu_w_batch`).  With
    ``with_cones=True`` ``mu_w`` is the midpoint of each grasp's certified bracket (one at a
    time: the brackets are not vectorised).
    """
    g = check_gamma(gamma)
    with_cones = as_bool(with_cones, "with_cones")
    _tasks(wrench_task, twist_task)
    if not isinstance(grasps, (list, tuple)):
        raise ValidationError("grasps", f"expected a sequence of Grasp, got "
                              f"{type(grasps).__name__}", value=grasps)
    if len(grasps) == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    for i, gr in enumerate(grasps):
        if not isinstance(gr, Grasp):
            raise ValidationError("grasps", f"expected a Grasp, got {type(gr).__name__}",
                                  index=i)
    if _stackable(grasps):
        G = np.stack([gr.G for gr in grasps])
        J = np.stack([gr.J_h for gr in grasps])
        mt = mu_t_batch(G, J, twist_task)
        mw = None if with_cones else mu_w_batch(G, J, wrench_task)
    else:
        mt = np.array([float(mu_t(gr, twist_task).value) for gr in grasps])
        mw = None if with_cones else np.array([float(mu_w(gr, wrench_task).value) for gr in grasps])
    if mw is None:
        mw = np.empty(len(grasps))
        for i, gr in enumerate(grasps):
            res = mu_w(gr, wrench_task, with_cones=True, rtol=rtol)
            assert isinstance(res, MuWBracket)
            mw[i] = res.value
    return mt, mw, pm_from(mt, mw, g)


def _bounds(bounds: Any) -> np.ndarray:
    B = as_array(bounds, "bounds")
    if B.ndim == 1:
        B = B[None]
    if B.ndim != 2 or B.shape[1] != 2:
        raise ShapeError("bounds", f"expected (lower, upper) or a (p, 2) array, got shape "
                         f"{B.shape}")
    for i, (lo, hi) in enumerate(B):
        if not math.isfinite(hi - lo):
            raise ValidationError("bounds", f"the interval ({lo}, {hi}) is too wide for a "
                                  f"float", index=i, value=(float(lo), float(hi)))
        if not lo < hi:
            raise ValidationError("bounds", f"lower bound {lo} must be < upper bound {hi}",
                                  index=i, value=(float(lo), float(hi)))
    return B


#: The largest sweep :func:`plan_grasp` builds (grid points over all parameters).
MAX_SWEEP = 10 ** 6


def _sweep_counts(n_sweep: Any, p: int) -> np.ndarray:
    """``n_sweep`` (an int, or one per parameter) as (p,) integers >= 2."""
    if isinstance(n_sweep, (list, tuple, np.ndarray)):
        if len(n_sweep) != p:
            raise ShapeError("n_sweep", f"expected one count per parameter ({p}), got "
                             f"{len(n_sweep)}")
        ns = [as_int(n, "n_sweep", lo=2, index=i) for i, n in enumerate(n_sweep)]
    else:
        ns = [as_int(n_sweep, "n_sweep", lo=2)] * p
    if math.prod(ns) > MAX_SWEEP:
        raise ValidationError("n_sweep", f"the sweep would have {math.prod(ns)} grid points "
                              f"(> {MAX_SWEEP})", value=n_sweep)
    return np.array(ns, dtype=int)


def _tasks(wrench_task: Any, twist_task: Any) -> None:
    for name, task in (("wrench_task", wrench_task), ("twist_task", twist_task)):
        if not isinstance(task, TaskEllipsoid):
            raise ValidationError(name, f"expected a TaskEllipsoid, got {type(task).__name__}",
                                  value=task)


def _grid(B: np.ndarray, n_sweep: Any) -> np.ndarray:
    p = B.shape[0]
    ns = _sweep_counts(n_sweep, p)
    axes = [np.linspace(B[i, 0], B[i, 1], int(ns[i])) for i in range(p)]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.column_stack([m.ravel() for m in mesh])


def plan_grasp(family: GraspFamily, bounds: Any, wrench_task: TaskEllipsoid,
               twist_task: TaskEllipsoid, gamma: float = 0.5, *, objective: str = "pm",
               n_sweep: int | Sequence[int] = 101, refine: bool = True, with_cones: bool = False,
               rtol: float = 1e-2, xtol: float = 1e-6) -> GraspPlan:
    """Algorithm 4.1: maximise PM (or ``mu_t``, ``mu_w``) over a family of grasps.

    Parameters
    ----------
    family:
        ``q (p,) -> Grasp`` (contact locations and finger configurations with the
        kinematic closure solved); raising a :class:`~gforce.errors.GforceError` marks a
        parameter outside the finger workspace (flagged in the sweep, never NaN).
    bounds:
        ``(lower, upper)`` for one parameter or a (p, 2) box.
    wrench_task, twist_task:
        The task ellipsoids (§4.2.1).
    gamma:
        Selection parameter in [0, 1] (eq. 4.15).
    objective:
        ``"pm"`` (default), ``"mu_t"`` or ``"mu_w"``.
    n_sweep:
        Grid points per parameter.
    refine:
        Local optimisation (bounded Brent for one parameter, bounded Nelder–Mead
        otherwise) inside the grid cell around the best sweep point.
    with_cones:
        Score ``mu_w`` by the certified cone-aware bracket (midpoint) instead of eq. 4.13.
    rtol:
        Bracket tolerance when ``with_cones``.
    xtol:
        Parameter tolerance of the local optimisation.

    Raises :class:`~gforce.errors.ValidationError` if no sweep point is feasible.
    """
    t0 = time.perf_counter()
    g = check_gamma(gamma)
    _tasks(wrench_task, twist_task)
    refine = as_bool(refine, "refine")
    with_cones = as_bool(with_cones, "with_cones")
    rtol = as_real(rtol, "rtol", lo=0.0, hi=1.0, lo_open=True, hi_open=True)
    xtol = as_real(xtol, "xtol", lo=0.0, lo_open=True)
    if not isinstance(objective, str) or objective not in _OBJECTIVES:
        raise ValidationError("objective", f"expected one of {_OBJECTIVES}, got {objective!r}",
                              value=objective)
    if not callable(family):
        raise ValidationError("family", "expected a callable q -> Grasp")
    B = _bounds(bounds)
    Q = _grid(B, n_sweep)
    n_eval = 0
    grasps: list[Grasp] = []
    ok = np.zeros(Q.shape[0], dtype=bool)
    reasons = [""] * Q.shape[0]
    for i, q in enumerate(Q):
        n_eval += 1
        try:
            gr = family(q.copy())
        except GforceError as exc:
            reasons[i] = str(exc)
            continue
        if not isinstance(gr, Grasp):
            raise ValidationError("family", f"returned {type(gr).__name__}, expected a Grasp",
                                  value=q.tolist())
        grasps.append(gr)
        ok[i] = True
    if not ok.any():
        raise ValidationError("family", f"no parameter in the sweep gives a feasible grasp "
                              f"(first error: {reasons[0]})", value=Q[0].tolist())
    mt = np.zeros(Q.shape[0])
    mw = np.zeros(Q.shape[0])
    pm = np.zeros(Q.shape[0])
    mt[ok], mw[ok], pm[ok] = score_grasps(grasps, wrench_task, twist_task, g, with_cones=with_cones,
                                          rtol=rtol)
    sweep = SweepCurves(Q, mt, mw, pm, ok, tuple(reasons))
    vals = sweep._values(objective)
    ib = int(np.argmax(np.where(ok, vals, -np.inf)))
    best_q, best_v = Q[ib].copy(), float(vals[ib])

    def score(q: np.ndarray) -> tuple[float, float, float, Grasp | None]:
        try:
            gr = family(np.asarray(q, dtype=float).copy())
        except GforceError:
            return 0.0, 0.0, 0.0, None
        a, b, c = score_grasps([gr], wrench_task, twist_task, g, with_cones=with_cones, rtol=rtol)
        return float(a[0]), float(b[0]), float(c[0]), gr

    def obj(q: np.ndarray) -> float:
        nonlocal n_eval
        n_eval += 1
        a, b, c, _ = score(np.clip(q, lo_box, hi_box))
        return -{"pm": c, "mu_t": a, "mu_w": b}[objective]

    refined = False
    if refine:
        from scipy.optimize import minimize, minimize_scalar
        step = (B[:, 1] - B[:, 0]) / np.maximum(_sweep_counts(n_sweep, B.shape[0]) - 1, 1)
        lo_box = np.maximum(B[:, 0], best_q - step)
        hi_box = np.minimum(B[:, 1], best_q + step)
        if B.shape[0] == 1:
            r = minimize_scalar(lambda s: obj(np.array([s])), bounds=(lo_box[0], hi_box[0]),
                                method="bounded", options={"xatol": xtol})
            cand = np.array([float(r.x)])
        else:
            r = minimize(obj, best_q, method="Nelder-Mead",
                         bounds=list(zip(lo_box, hi_box, strict=True)),
                         options={"xatol": xtol, "fatol": 1e-12, "maxiter": 400 * B.shape[0]})
            cand = np.clip(np.asarray(r.x, dtype=float), lo_box, hi_box)
        if -float(r.fun) > best_v:
            best_q, best_v, refined = cand, -float(r.fun), True
    a, b, c, gr = score(best_q)
    if gr is None:  # pragma: no cover - best_q came from a feasible evaluation
        raise ValidationError("family", "the optimum is infeasible", value=best_q.tolist())
    n_eval += 1
    value = {"pm": c, "mu_t": a, "mu_w": b}[objective]
    if not math.isfinite(value):
        raise ValidationError("family", f"the {objective} at the optimum is not finite",
                              value=best_q.tolist())
    return GraspPlan(best_q, value, c, a, b, gr, sweep, objective, g, with_cones, refined, n_eval,
                     time.perf_counter() - t0)
