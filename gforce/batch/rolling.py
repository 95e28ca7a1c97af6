"""The rolling analyses: ``chow`` (Algorithm 4.2) and ``rolling_plan`` (Algorithm 4.3, or
the numerical planner) for the file's object rolling on its ``rolling.surface``, by
:mod:`gforce.rolling`.

``rolling_plan`` leaves the planned path as ``<name>.csv`` (time, the contact point on
the surface rolled on and on the object, the contact coordinates) and a PNG of both
contact paths; its metrics hold the distance to the target after **integrating**
the rolling equations (eq. 4.18) under the planned rolling velocity.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..spec import Model
from ..spec.rolling import ChowAnalysis, ContactConfiguration, RollingPlanAnalysis
from .analyses import AnalysisResult, Context
from .figures import csv_table, new_figure, png_bytes

__all__ = ["rolling_pair", "run_chow", "run_rolling_plan"]


def rolling_pair(model: Model) -> Any:
    """``RollingPair(object surface, rolled-on surface)``."""
    from ..rolling import RollingPair
    from ..surfaces import Cylinder, Ellipsoid, Plane, Sphere

    on = model.problem.rolling.surface  # type: ignore[union-attr]
    other = {"plane": lambda: Plane(), "sphere": lambda: Sphere(float(on.radius)),
             "cylinder": lambda: Cylinder(float(on.radius)),
             "ellipsoid": lambda: Ellipsoid(*(float(a) for a in on.axes))}[on.type]()
    assert model.obj.surface is not None    # the schema's relations require a curved object
    return RollingPair(model.obj.surface, other)


def _config(pair: Any, c: ContactConfiguration) -> Any:
    return pair.configuration(c.u_object, c.u_surface, c.psi, c.chart_object, c.chart_surface)


def run_chow(model: Model, a: ChowAnalysis, name: str, ctx: Context) -> AnalysisResult:
    """Algorithm 4.2 at ``a.at``: the rank of the rolling fields' brackets."""
    pair = rolling_pair(model)
    acc = pair.accessibility(_config(pair, a.at), a.depth, tol=a.tol)
    reach = acc.rank == acc.dim
    metrics = {"rank": int(acc.rank), "dim": int(acc.dim), "depth": a.depth,
               "locally_controllable": bool(reach),
               "singular_values": np.asarray(acc.singular_values),
               "brackets": [str(w) for w in acc.words]}
    line = (f"chow: rank {acc.rank} of {acc.dim} at depth {a.depth} -- "
            + ("every nearby contact configuration is reachable by rolling" if reach else
               f"rolling reaches only a {acc.rank}-dimensional set"))
    return AnalysisResult(name, a.type, metrics, summary=[line],
                          headline={"rank": int(acc.rank), "dim": int(acc.dim)})


def run_rolling_plan(model: Model, a: RollingPlanAnalysis, name: str, ctx: Context
                     ) -> AnalysisResult:
    """A rolling motion from ``a.start`` to ``a.target``."""
    from ..rolling import plan_rolling, plan_sphere_on_plane

    pair = rolling_pair(model)
    p0, pf = _config(pair, a.start), _config(pair, a.target)
    if a.method == "algorithm_4_3":
        plan = plan_sphere_on_plane(p0, pf, float(model.problem.object.shape.radius))
        t, plane, body = plan.sample(a.samples)
        starts = np.array([seg.t0 for seg in plan.segments])
        which = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1)
        steps = [plan.segments[int(k)].step for k in which]
        metrics: dict[str, Any] = {
            "method": a.method, "duration": plan.duration, "segments": len(plan.segments),
            "steps": sorted({s.step for s in plan.segments}), "x_star": list(plan.x_star),
            "delta_psi": plan.delta_psi, "error": plan.error,
            "closed_form_error": pair.configuration_error(plan.predicted, pf),
            "final": plan.final.as_vector()}
        table = np.column_stack([t, plane, body])
        cols = ["t", "surface_x", "surface_y", "object_x", "object_y", "object_z"]
    else:
        plan = plan_rolling(pair, p0, pf, duration=a.duration, harmonics=a.harmonics,
                            tol=a.tol, restarts=a.restarts, seed=a.seed)
        tr = plan.trajectory(min(a.samples, 2000))
        t = tr.t
        plane = np.array([pair.surface2.point(tr.p[i, 2:4], tr.charts[i][1])
                          for i in range(t.size)])[:, :2]
        body = np.array([pair.surface1.point(tr.p[i, :2], tr.charts[i][0])
                         for i in range(t.size)])
        steps = ["numerical"] * t.size
        metrics = {"method": a.method, "duration": plan.duration, "error": plan.error,
                   "iterations": plan.iterations, "reachable_dim": plan.reachable_dim,
                   "final": plan.final.as_vector()}
        table = np.column_stack([t, plane, body, tr.p])
        cols = ["t", "surface_x", "surface_y", "object_x", "object_y", "object_z",
                "u1", "v1", "u2", "v2", "psi"]
    files: dict[str, bytes] = {}
    out = ctx.get("outputs")
    if out is None or out.csv:
        files[f"{name}.csv"] = csv_table(cols, table)
    if out is None or out.plots:
        files[f"{name}.png"] = _paths_png(name, plane, body, steps, a)
    line = (f"rolling_plan ({a.method}): {metrics['duration']:.3g} s of rolling, distance to "
            f"the target after integrating eq. 4.18: {metrics['error']:.2e}")
    return AnalysisResult(name, a.type, metrics, files, [line],
                          {"error": metrics["error"], "duration": metrics["duration"]})


def _paths_png(name: str, plane: np.ndarray, body: np.ndarray, steps: list[str],
               a: RollingPlanAnalysis) -> bytes:
    fig, (ax,) = new_figure(1, 10.0, 5.0)
    ax.remove()
    ax1 = fig.add_subplot(1, 2, 1)
    ax2 = fig.add_subplot(1, 2, 2, projection="3d")
    labels = np.array(steps)
    for st in dict.fromkeys(steps):
        m = labels == st
        ax1.plot(plane[m, 0], plane[m, 1], ".", ms=1.5, label=f"step {st}")
        ax2.plot(body[m, 0], body[m, 1], body[m, 2], ".", ms=1.5)
    ax1.plot(*a.start.u_surface, "ko", label="start")
    ax1.plot(*a.target.u_surface, "k*", ms=12, label="target")
    ax1.set_aspect("equal")
    ax1.set_title(f"{name}: contact path on the surface")
    ax1.legend(fontsize=7)
    ax2.set_title("contact path on the object (body frame)")
    return png_bytes(fig)
