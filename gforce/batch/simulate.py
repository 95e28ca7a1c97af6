"""The ``simulate`` analysis: a problem file's hand, object and contacts as a
:class:`gforce.control.HandObjectSystem`, its named controller and trajectory, run by
:func:`gforce.sim.simulate`.

What a run leaves: ``result.json`` metrics (tracking error, smallest cone margin,
slip events, controller time per tick, status), ``<name>.csv`` (the simulator's
time series, :class:`gforce.sim.SimResult` columns), PNG plots of the tracking
error, the internal-force error and the contact forces against their cones, and an
animated GIF (the planar hand with force arrows and cones, or the spatial hand
in 3-D).
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ..spec import Model
from ..spec.analyses import SimulateAnalysis
from ..spec.simulation import ControllerSpec, GainsSpec, SimulationSpec
from .analyses import AnalysisResult, Context
from .figures import csv_table

__all__ = ["run_simulate", "make_trajectory", "make_gains", "make_system", "animate_spatial"]


def make_system(model: Model, sim: SimulationSpec) -> Any:
    """The model as a :class:`~gforce.control.HandObjectSystem` under ``sim.gravity``."""
    from ..control import HandObjectSystem

    return HandObjectSystem(model.hand, model.obj, model.contacts, gravity=sim.gravity,
                            q_nominal=model.q, name=model.problem.name or "")


def _coords(g: np.ndarray, planar: bool) -> np.ndarray:
    """``(x, y, alpha)`` or ``(x, y, z, roll, pitch, yaw)`` of a pose (4, 4)."""
    if planar:
        return np.array([g[0, 3], g[1, 3], math.atan2(g[1, 0], g[0, 0])])
    R = g[:3, :3]
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    return np.concatenate([g[:3, 3], [roll, pitch, yaw]])


def make_trajectory(model: Model, name: str) -> Any:
    """The named trajectory of the file as a :class:`gforce.control.Trajectory`."""
    from ..control import trajectory as traj_mod

    spec = model.problem.trajectories[name]
    planar = model.planar
    g0 = model.obj.pose
    wrap = traj_mod.PlanarTrajectory if planar else traj_mod.RPYTrajectory
    if spec.type == "hold":
        return traj_mod.hold(g0 if spec.pose is None else spec.pose.matrix4(), planar=planar)
    if spec.type == "circle":
        return traj_mod.thesis_circle(spec.c1, spec.c2, spec.c3, spec.omega)
    if spec.type == "spatial_circle":
        return traj_mod.spatial_circle(spec.center, spec.radius, spec.tilt, spec.omega, spec.rpy0)
    if spec.type == "sinusoid":
        return wrap(traj_mod.SinusoidPath(spec.offset, spec.a, spec.b, spec.omega, spec.phase))
    if spec.type == "minimum_jerk":
        start = g0 if spec.start is None else spec.start.matrix4()
        goal = spec.goal.matrix4()
        if planar:
            return wrap(traj_mod.MinimumJerkPath(_coords(start, True), _coords(goal, True),
                                          spec.duration, spec.t0))
        return traj_mod.GeodesicMinimumJerk(start, goal, spec.duration, spec.t0)
    return wrap(traj_mod.WaypointPath(spec.times, spec.points, spec.mode))


def make_gains(spec: GainsSpec, d: int) -> Any:
    """The controller's :class:`gforce.control.Gains` for wrench/twist dimension ``d``."""
    from ..control import Gains

    if spec.omega is not None:
        return Gains.from_damping(spec.omega, spec.zeta, d=d, ki=spec.ki)
    if spec.lqr is not None:
        return Gains.from_lqr(np.diag(spec.lqr.q), spec.lqr.r, d=d, ki=spec.ki)

    def mat(v: Any) -> np.ndarray:
        a = np.asarray(v, dtype=float)
        return np.diag(a) if a.ndim == 1 else a

    return Gains.from_matrices(mat(spec.kp), mat(spec.kv), spec.ki, d=d)


def make_controller(model: Model, system: Any, trajectory: Any, spec: ControllerSpec) -> Any:
    """The :class:`gforce.control.CoordinatedController` of ``spec``."""
    from ..control import CoordinatedController

    def arr(v: Any) -> Any:
        return np.asarray(v, dtype=float) if isinstance(v, list) else v

    return CoordinatedController(
        system, trajectory, make_gains(spec.gains, system.d), law=spec.law,
        allocation=spec.allocation, orientation=spec.orientation, squeeze=arr(spec.squeeze),
        backend=spec.backend, margin=spec.margin, safety=spec.safety,
        torque_limit=arr(spec.torque_limit), f_max=arr(spec.f_max),
        on_infeasible=spec.on_infeasible,
        null_space=None if spec.null_space is None else tuple(spec.null_space))


def _files_from(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def animate_spatial(res: Any, system: Any, path: str | Path, *, frames: int = 40,
                    fps: int = 20, title: str = "") -> Path:
    """An animated GIF of a spatial run: the fingers as polylines, the object's frame
    and its contact points, the contact force arrows (red while slipping)."""
    from matplotlib.animation import PillowWriter
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..sim.plots import joint_points

    grasp = system.grasp()
    P, R_oc, off = grasp.positions, grasp.rotations, grasp.offsets
    idx = np.unique(np.linspace(0, len(res.t) - 1, max(2, frames)).astype(int))
    pts = [joint_points(f, qi) for j in idx
           for f, qi in zip(system.hand.fingers, system.hand.split(res.q[j]), strict=True)]
    allp = np.vstack(pts + [res.pose[idx][:, :3, 3]])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = float(np.max(hi - lo)) or 1.0
    centre = 0.5 * (lo + hi)
    fmax = float(np.nanmax(np.abs(res.x))) if res.x.size else 1.0
    scale = 0.25 * span / max(fmax, 1e-9)
    slipping = np.zeros((len(res.t), len(grasp.cones)), dtype=bool)
    for e in res.slips:
        slipping[res.t >= e.t - 1e-12, e.contact] = True
    slipping &= res.margins < 0
    surf = system.obj.surface
    axes = (surf.a, surf.b, surf.c) if all(hasattr(surf, k) for k in "abc") else None
    U, V = np.meshgrid(np.linspace(0.0, 2.0 * np.pi, 17), np.linspace(0.0, np.pi, 9))
    fig = Figure(figsize=(5.5, 5.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(111, projection="3d")
    out = Path(path)
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(out), dpi=80):
        for j in idx:
            ax.clear()
            for k in range(3):
                getattr(ax, "set_" + "xyz"[k] + "lim")(centre[k] - 0.6 * span,
                                                       centre[k] + 0.6 * span)
            ax.set_title(f"{title}  t = {res.t[j]:.2f} s".strip())
            g = res.pose[j]
            if axes is not None:            # the ellipsoid or sphere, as a wireframe
                W = np.stack([axes[0] * np.cos(U) * np.sin(V), axes[1] * np.sin(U) * np.sin(V),
                              axes[2] * np.cos(V)], axis=-1) @ g[:3, :3].T + g[:3, 3]
                ax.plot_wireframe(W[..., 0], W[..., 1], W[..., 2], color="0.6", lw=0.4)
            for f, qi in zip(system.hand.fingers, system.hand.split(res.q[j]), strict=True):
                jp = joint_points(f, qi)
                ax.plot(jp[:, 0], jp[:, 1], jp[:, 2], "-o", color="tab:blue", lw=2, ms=3)
            o = g[:3, 3]
            for k, col in enumerate(("r", "g", "b")):
                e = o + 0.15 * span * g[:3, k]
                ax.plot([o[0], e[0]], [o[1], e[1]], [o[2], e[2]], color=col, lw=1.5)
            for i in range(len(grasp.cones)):
                c = g[:3, :3] @ P[i] + o
                xi = res.x[j, off[i]:off[i + 1]]
                f_c = np.zeros(3)
                f_c[:min(3, xi.size)] = xi[:3] if xi.size >= 3 else [0.0, 0.0, xi[0]]
                fw = g[:3, :3] @ R_oc[i] @ f_c * scale
                col = "red" if slipping[j, i] else "tab:green"
                ax.scatter([c[0]], [c[1]], [c[2]], color="k", s=8)
                ax.quiver(c[0] - fw[0], c[1] - fw[1], c[2] - fw[2], fw[0], fw[1], fw[2],
                          color=col, lw=1.5)
            writer.grab_frame()
    return out


def run_simulate(model: Model, a: SimulateAnalysis, name: str, ctx: Context) -> AnalysisResult:
    """The closed loop of the named controller along the named trajectory."""
    from ..sim import MeasurementNoise, WrenchPulse, simulate

    sim = a.simulation or model.problem.simulation
    assert sim is not None
    system = make_system(model, sim)
    traj = make_trajectory(model, a.trajectory)
    cspec = model.problem.controllers[a.controller]
    controller = make_controller(model, system, traj, cspec)
    pose0 = np.array(traj.at(0.0)[0], dtype=float)
    if sim.start_offset is not None:
        pose0[: len(sim.start_offset), 3] += np.asarray(sim.start_offset, dtype=float)
    s0 = system.initial_state(pose0=pose0)
    dist = None if sim.disturbance is None else WrenchPulse(
        sim.disturbance.start, sim.disturbance.duration, np.asarray(sim.disturbance.wrench))
    noise = None if sim.noise is None else MeasurementNoise(**sim.noise.model_dump())
    res = simulate(system, controller, traj, sim.t_final, sim.dt, control_dt=sim.control_dt,
                   state0=s0, disturbance=dist, noise=noise,
                   torque_limit=None if sim.torque_limit is None else np.broadcast_to(
                       np.asarray(sim.torque_limit, dtype=float), (system.m,)).copy(),
                   stop_on_slip=sim.stop_on_slip, slip_tol=sim.slip_tol, method=sim.method)
    mt = dict(res.metrics)
    margins = res.margins[np.isfinite(res.margins).all(axis=1)] if len(res.t) else res.margins
    mt["smallest_cone_margin"] = float(margins.min()) if margins.size else None
    mt.update(law=cspec.law, allocation=cspec.allocation, squeeze=cspec.squeeze,
              first_slip=None if not res.slips else res.slips[0].as_dict(),
              failure=None if res.failure is None else res.failure.as_dict())
    files: dict[str, bytes] = {}
    out = ctx.get("outputs")
    if out is None or out.csv:
        files[f"{name}.csv"] = csv_table(res.columns(), res.table())
    if out is None or out.plots or out.animation:
        files.update(_pictures(res, system, name, sim, out, _block(model)))
    ct = mt.get("controller_time_median")
    lines = [f"simulate ({cspec.law}, {cspec.allocation}, squeeze {cspec.squeeze} N): "
             f"{res.status}; tracking error {mt['final_position_error']:.3g} m at the end "
             f"(max {mt['max_position_error']:.3g} m), smallest cone margin "
             f"{mt['smallest_cone_margin']:.3g} N, {len(res.slips)} slip events, "
             f"{'n/a' if ct is None else f'{1e6 * ct:.0f} us'} per control tick"]
    head = {"final_position_error": mt["final_position_error"],
            "max_position_error": mt["max_position_error"],
            "smallest_cone_margin": mt["smallest_cone_margin"], "slips": len(res.slips),
            "time_per_tick": ct, "status": res.status}
    return AnalysisResult(name, a.type, mt, files, lines, head)


def _pictures(res: Any, system: Any, name: str, sim: SimulationSpec, out: Any,
              block: tuple[float, float] | None) -> dict[str, bytes]:
    from ..sim.plots import (
        animate_planar,
        plot_contact_forces,
        plot_internal_force,
        plot_tracking,
    )

    grasp = system.grasp()
    with tempfile.TemporaryDirectory(prefix="gforce-sim-") as tmp:
        d = Path(tmp)
        if out is None or out.plots:
            plot_tracking(res, d / f"{name}_tracking.png", title=name)
            plot_internal_force(res, d / f"{name}_internal_force.png", title=name)
            plot_contact_forces(res, grasp.cones, grasp.offsets,
                                d / f"{name}_contact_forces.png", title=name)
        if out is None or out.animation:
            if system.planar:
                animate_planar(res, system, d / f"{name}.gif", frames=sim.frames, block=block)
            else:
                animate_spatial(res, system, d / f"{name}.gif", frames=sim.frames, title=name)
        return _files_from(d)


def _block(model: Model) -> tuple[float, float] | None:
    """The planar object's drawn ``(width, height)``: its box, or its disc's diameter."""
    s = model.problem.object.shape
    if s.type == "box" and s.size is not None:
        return (float(s.size[0]), float(s.size[1]))
    if s.type == "sphere" and s.radius is not None:
        return (2.0 * float(s.radius), 2.0 * float(s.radius))
    return None
