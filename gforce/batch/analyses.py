"""Each analysis of a problem file, run on its built :class:`~gforce.spec.Model`.

One function per analysis ``type`` (registered in :data:`RUNNERS`), each
returning an :class:`AnalysisResult`: JSON-ready ``metrics``, its files (CSV
time series and PNG plots, drawn after the computation) and a few summary lines.

* ``force_closure`` -- :meth:`gforce.grasp.Grasp.is_force_closure` (Cor. 3.1);
* ``allocate`` -- a :class:`~gforce.forces.ForceProblem` and its
  :class:`~gforce.forces.ForceAllocator` built once, solved at every tick of
  the wrench trajectory; an infeasible tick is recorded with its certificate
  and the run goes on;
* ``quality`` -- :func:`gforce.quality.mu_t`, :func:`~gforce.quality.mu_w`,
  :func:`~gforce.quality.performance_measure`, :func:`~gforce.quality.epsilon`;
* ``plan_grasp`` -- :func:`gforce.planning.plan_grasp` over the family of this
  file's grasps with the planning parameters set (the fingers follow by inverse
  kinematics, continued from the last feasible point);
* ``simulate`` (:mod:`.simulate`), ``chow`` and ``rolling_plan`` (:mod:`.rolling`),
  imported when first run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import GforceError, InfeasibleWrench
from ..spec import Model
from ..spec.analyses import (
    AllocateAnalysis,
    ForceClosureAnalysis,
    PlanGraspAnalysis,
    QualityAnalysis,
)
from ..spec.paths import expand_path, parse_path, set_value
from .figures import csv_table, heatmap_plot, line_plot, panel_plot

__all__ = ["AnalysisResult", "RUNNERS", "run_analysis", "run_force_closure", "run_allocate",
           "run_quality", "run_plan_grasp"]


@dataclass
class AnalysisResult:
    """What one analysis gives: ``metrics`` (JSON-ready), ``files`` (name -> bytes),
    ``summary`` lines for people, ``headline`` scalars for the batch table."""

    name: str
    type: str
    metrics: dict[str, Any]
    files: dict[str, bytes] = field(default_factory=dict)
    summary: list[str] = field(default_factory=list)
    headline: dict[str, Any] = field(default_factory=dict)
    elapsed: float = 0.0


Context = dict[str, Any]   # job data, base_dir, outputs flags


def run_force_closure(model: Model, a: ForceClosureAnalysis, name: str, ctx: Context
                      ) -> AnalysisResult:
    """Force closure with its margin, or the certificate wrench direction."""
    fc = model.grasp.is_force_closure(tol=a.tol)
    metrics = {"force_closure": bool(fc), "margin": float(fc.margin),
               "certificate": None if fc.certificate is None else np.asarray(fc.certificate),
               "support": getattr(fc, "support", None)}
    line = (f"force closure: yes, margin {fc.margin:.4g}" if fc else
            f"force closure: no; no admissible force pushes along "
            f"{np.round(np.asarray(fc.certificate), 4).tolist()}")
    return AnalysisResult(name, a.type, metrics, summary=[line],
                          headline={"force_closure": bool(fc), "margin": float(fc.margin)})


def _limit(v: Any) -> Any:
    return None if v is None else (np.asarray(v, dtype=float) if isinstance(v, list) else v)


def run_allocate(model: Model, a: AllocateAnalysis, name: str, ctx: Context) -> AnalysisResult:
    """Per-tick allocation along the wrench trajectory (problem and solver built once)."""
    from ..forces import ForceAllocator, ForceProblem

    g = model.grasp
    problem = ForceProblem.from_grasp(
        g, a.objective, edges=a.edges, weights=_limit(a.weights), squeeze=_limit(a.squeeze),
        f_min=_limit(a.f_min), f_max=_limit(a.f_max), tau_min=_limit(a.tau_min),
        tau_max=_limit(a.tau_max), safety=a.safety, margin=a.margin, budget=a.budget,
        regularization=a.regularization)
    alloc = ForceAllocator(problem, a.backend)
    t = a.wrench.times()
    W = a.wrench.wrenches()
    N, n, k = t.size, g.n, g.n_contacts
    X = np.full((N, n), np.nan)
    M = np.full((N, k), np.nan)
    res = np.full(N, np.nan)
    st = np.full(N, np.nan)
    its = np.full(N, np.nan)
    ok = np.zeros(N, dtype=bool)
    first_bad: dict[str, Any] | None = None
    n_bad = 0
    G, J = g.G, g.J_h
    for i in range(N):
        try:
            sol = alloc.solve(G, W[i], J)
        except InfeasibleWrench as exc:
            n_bad += 1
            if first_bad is None:
                first_bad = {"t": float(t[i]), "wrench": W[i], "message": str(exc),
                             "certificate": exc.certificate, "support": exc.support,
                             "contacts": list(exc.contacts)}
            continue
        X[i], M[i], res[i] = sol.x, sol.cone_margins, sol.wrench_residual
        st[i], its[i], ok[i] = sol.solve_time, sol.iterations, True
    solved = st[ok]
    metrics = {
        "ticks": int(N), "infeasible_ticks": int(n_bad), "first_infeasible": first_bad,
        "objective": a.objective, "backend": a.backend,
        "min_margin": float(np.min(M[ok])) if ok.any() else None,
        "min_margin_per_contact": np.min(M[ok], axis=0) if ok.any() else None,
        "max_wrench_residual": float(np.max(res[ok])) if ok.any() else None,
        "max_normal_force": float(np.max(X[ok][:, problem.normals])) if ok.any() else None,
        "solve_time_median": float(np.median(solved)) if solved.size else None,
        "solve_time_p99": float(np.percentile(solved, 99)) if solved.size else None,
    }
    files: dict[str, bytes] = {}
    out = ctx.get("outputs")
    if out is None or out.csv:
        cols = (["t"] + [f"w_{j}" for j in range(W.shape[1])] + [f"x_{j}" for j in range(n)]
                + [f"margin_{c}" for c in range(k)]
                + ["wrench_residual", "solve_time", "iterations", "feasible"])
        files[f"{name}.csv"] = csv_table(cols, np.column_stack([t, W, X, M, res, st, its,
                                                                ok.astype(float)]))
    if out is None or out.plots:
        fn = {f"f_n contact {c}": X[:, problem.normals[c]] for c in range(k)}
        mg = {f"contact {c}": M[:, c] for c in range(k)}
        files[f"{name}.png"] = panel_plot(t, [("normal force (N)", fn), ("cone margin (N)", mg)],
                                          "t (s)", f"{name}: allocated forces ({a.backend})",
                                          zero=True)
    mm = metrics["min_margin"]
    lines = [f"allocate ({a.objective}, {a.backend}): {N} ticks, {n_bad} infeasible, smallest "
             f"cone margin {'n/a' if mm is None else f'{mm:.4g} N'}, solve time median "
             f"{1e6 * (metrics['solve_time_median'] or 0):.0f} us"]
    return AnalysisResult(name, a.type, metrics, files, lines,
                          {"min_margin": mm, "infeasible_ticks": n_bad,
                           "max_normal_force": metrics["max_normal_force"]})


def run_quality(model: Model, a: QualityAnalysis, name: str, ctx: Context) -> AnalysisResult:
    """mu_t, mu_w, PM and epsilon for the named task ellipsoids."""
    from ..quality import MuWBracket, epsilon, mu_t, mu_w, pm_from

    g = model.grasp
    metrics: dict[str, Any] = {}
    lines = []
    mt = mw = None
    if "mu_t" in a.measures or "pm" in a.measures:
        mt = float(mu_t(g, model.tasks[a.twist_task]).value)  # type: ignore[index]
        metrics["mu_t"] = mt
    if "mu_w" in a.measures or "pm" in a.measures:
        r = mu_w(g, model.tasks[a.wrench_task], with_cones=a.with_cones,  # type: ignore[index]
                 rtol=a.rtol)
        if isinstance(r, MuWBracket):
            metrics.update(mu_w=r.value, mu_w_lower=r.lower, mu_w_upper=r.upper,
                           mu_w_certified=True)
            mw = r.value
        else:
            mw = float(r.value)
            metrics.update(mu_w=mw, mu_w_certified=False)
    if "pm" in a.measures and mt is not None and mw is not None:
        metrics["pm"] = float(pm_from(mt, mw, a.gamma))
        metrics["gamma"] = a.gamma
    if "epsilon" in a.measures:
        e = a.epsilon
        r = epsilon(g, e.norm, e.method, e.edges, e.rtol, torque_scale=e.torque_scale)
        metrics.update(epsilon=r.value, epsilon_lower=r.lower, epsilon_upper=r.upper,
                       epsilon_norm=r.norm, epsilon_method=r.method)
    lines.append("quality: " + ", ".join(f"{k} {metrics[k]:.4g}" for k in
                                         ("mu_t", "mu_w", "pm", "epsilon") if k in metrics))
    head = {k: metrics[k] for k in ("mu_t", "mu_w", "pm", "epsilon") if k in metrics}
    return AnalysisResult(name, a.type, metrics, summary=lines, headline=head)


def _family(model: Model, a: PlanGraspAnalysis, ctx: Context) -> Callable[[np.ndarray], Any]:
    """``q -> Grasp``: this file with the planning parameters set, rebuilt (IK continued
    from the last feasible configuration)."""
    from ..spec.build import BuildError, build_model
    from ..spec.loader import Document
    from ..spec.problem import validate_data

    data0 = ctx["data"]
    concrete = [expand_path(data0, parse_path(p.path)) for p in a.parameters]
    doc = Document("<plan_grasp>", data0)
    state = {"q": None if model.q is None else model.q.tolist()}

    def family(p: np.ndarray) -> Any:
        data = data0
        for paths, v in zip(concrete, p, strict=True):
            for c in paths:
                data = set_value(data, c, float(v))
        if state["q"] is not None and data.get("configuration", {}).get("ik"):
            data = set_value(data, ("configuration", "q"), state["q"])
        try:
            prob = validate_data(doc, data)
            m = build_model(prob, ctx["base_dir"])
        except BuildError as exc:
            raise GforceError(str(exc)) from None
        if m.q is not None:
            state["q"] = m.q.tolist()
        return m.grasp

    return family


def run_plan_grasp(model: Model, a: PlanGraspAnalysis, name: str, ctx: Context
                   ) -> AnalysisResult:
    """Algorithm 4.1 over this file's grasps with the parameters varied."""
    from ..planning import plan_grasp

    bounds = np.array([p.bounds for p in a.parameters], dtype=float)
    plan = plan_grasp(_family(model, a, ctx), bounds, model.tasks[a.wrench_task],
                      model.tasks[a.twist_task], a.gamma, objective=a.objective,
                      n_sweep=a.n_sweep, refine=a.refine, with_cones=a.with_cones,
                      rtol=a.rtol)
    labels = [p.name or p.path for p in a.parameters]
    q_opt = None if plan.grasp.q is None else np.asarray(plan.grasp.q)
    metrics = {"optimum": {lab: float(v) for lab, v in zip(labels, plan.optimum, strict=True)},
               "objective": a.objective, "value": plan.value, "pm": plan.pm,
               "mu_t": plan.mu_t, "mu_w": plan.mu_w, "gamma": plan.gamma,
               "q_at_optimum": q_opt, "refined": plan.refined,
               "n_evaluations": plan.n_evaluations,
               "infeasible_sweep_points": int(np.sum(~plan.sweep.feasible))}
    files: dict[str, bytes] = {}
    out = ctx.get("outputs")
    sw = plan.sweep
    if out is None or out.csv:
        cols = [f"p_{j}" for j in range(len(labels))] + ["mu_t", "mu_w", "pm", "feasible"]
        files[f"{name}.csv"] = csv_table(cols, np.column_stack(
            [sw.params, sw.mu_t, sw.mu_w, sw.pm, sw.feasible.astype(float)]))
    if out is None or out.plots:
        if len(labels) == 1:
            x = sw.params[:, 0]
            files[f"{name}.png"] = line_plot(
                x, {"mu_t": sw.mu_t, "mu_w": sw.mu_w, "PM": sw.pm}, labels[0], "measure",
                f"{name}: Algorithm 4.1 sweep (optimum {plan.optimum[0]:.4g})")
        elif len(labels) == 2:
            nx = ny = int(round(np.sqrt(sw.params.shape[0])))
            if nx * ny == sw.params.shape[0]:
                xs = np.unique(sw.params[:, 0])
                ys = np.unique(sw.params[:, 1])
                z = sw.pm.reshape(xs.size, ys.size).T
                files[f"{name}.png"] = heatmap_plot(xs, ys, z, labels[0], labels[1],
                                                    f"{name}: PM over the sweep")
    opt = ", ".join(f"{k} = {v:.6g}" for k, v in metrics["optimum"].items())
    lines = [f"plan_grasp: best {a.objective} {plan.value:.5g} at {opt}"
             + ("" if q_opt is None else f" (q = {np.round(q_opt, 4).tolist()})")]
    return AnalysisResult(name, a.type, metrics, files, lines,
                          {"value": plan.value, **metrics["optimum"]})


def _run_simulate(model: Model, a: Any, name: str, ctx: Context) -> AnalysisResult:
    from .simulate import run_simulate

    return run_simulate(model, a, name, ctx)


def _run_chow(model: Model, a: Any, name: str, ctx: Context) -> AnalysisResult:
    from .rolling import run_chow

    return run_chow(model, a, name, ctx)


def _run_rolling_plan(model: Model, a: Any, name: str, ctx: Context) -> AnalysisResult:
    from .rolling import run_rolling_plan

    return run_rolling_plan(model, a, name, ctx)


RUNNERS: dict[str, Callable[..., AnalysisResult]] = {
    "force_closure": run_force_closure,
    "allocate": run_allocate,
    "quality": run_quality,
    "plan_grasp": run_plan_grasp,
    "simulate": _run_simulate,
    "chow": _run_chow,
    "rolling_plan": _run_rolling_plan,
}


def run_analysis(model: Model, a: Any, name: str, ctx: Context) -> AnalysisResult:
    """Run one analysis (timed)."""
    t0 = time.perf_counter()
    r = RUNNERS[a.type](model, a, name, ctx)
    r.elapsed = time.perf_counter() - t0
    return r
