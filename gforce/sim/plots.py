"""Pictures of a run: PNG plots and an animated GIF of a planar hand (matplotlib + Pillow).

* :func:`plot_tracking` -- the true position and orientation errors against time
  (log scale), the shape of the thesis' Fig. 5.5;
* :func:`plot_internal_force` -- the internal part of the contact-force error
  (what the plant needed minus what the controller asked for) and the
  controller's own ``e_f``;
* :func:`plot_contact_forces` -- per contact the normal force, the tangential
  force against its cone bound ``mu f_n``, and the cone margin, slips shaded;
* :func:`animate_planar` -- the planar hand and block with each finger's
  force as an arrow and its friction cone, red while it slips (Figs. 5.6/5.7).

Every function takes a :class:`~gforce.sim.result.SimResult` and a path and
returns the path written.  They use matplotlib's object API (no pyplot
state), so they work under any backend, Agg included.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .. import lie
from .result import SimResult

__all__ = ["plot_tracking", "plot_internal_force", "plot_contact_forces", "animate_planar",
           "joint_points"]


def _figure(rows: int = 1, cols: int = 1, size: tuple[float, float] = (7.0, 4.0)) -> Any:
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes


def _save(fig: Any, path: str | Path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=110)
    return p


def _slip_spans(ax: Any, res: SimResult, contact: int | None = None) -> None:
    for e in res.slips:
        if contact is None or e.contact == contact:
            ax.axvline(e.t, color="tab:red", lw=0.8, ls="--")


def plot_tracking(res: SimResult, path: str | Path, *, title: str = "") -> Path:
    """Position (m) and orientation (rad) error norms against time, log scale."""
    fig, ax = _figure()
    a = ax[0, 0]
    pd = 2 if res.planar else 3
    pos = np.linalg.norm(res.error[:, :pd], axis=1)
    rot = np.linalg.norm(res.error[:, pd:], axis=1)
    a.semilogy(res.t, np.maximum(pos, 1e-16), label="|r - r_d| (m)")
    a.semilogy(res.t, np.maximum(rot, 1e-16), label="orientation error (rad)")
    _slip_spans(a, res)
    a.set_xlabel("t (s)")
    a.set_ylabel("tracking error")
    a.set_title(title or "object tracking error")
    a.legend()
    a.grid(True, which="both", alpha=0.3)
    return _save(fig, path)


def plot_internal_force(res: SimResult, path: str | Path, *, title: str = "") -> Path:
    """The internal part of ``x - x_cmd`` (N) and the controller's ``e_f`` against time."""
    fig, ax = _figure()
    a = ax[0, 0]
    fi = np.linalg.norm(res.internal_force_error, axis=1)
    if np.any(np.isfinite(fi)):
        a.semilogy(res.t, np.maximum(fi, 1e-16), label="|P_eta (x - x_cmd)| (N)")
    ef = np.linalg.norm(res.e_f, axis=1)
    if np.any(np.isfinite(ef)):
        a.semilogy(res.t, np.maximum(ef, 1e-16), label="|e_f| reported by the controller (N)")
    a.set_xlabel("t (s)")
    a.set_ylabel("internal-force error")
    a.set_title(title or "internal grasp force error")
    if a.get_legend_handles_labels()[0]:
        a.legend()
    a.grid(True, which="both", alpha=0.3)
    return _save(fig, path)


def plot_contact_forces(res: SimResult, cones: Any, offsets: Any, path: str | Path, *,
                        title: str = "") -> Path:
    """Per contact: ``f_n``, ``|f_t|`` against ``mu f_n``, and the cone margin (N).

    ``cones`` and ``offsets`` are the grasp's (``grasp.cones``, ``grasp.offsets``).
    """
    k = len(cones)
    fig, ax = _figure(2, k, size=(4.0 * k, 5.5))
    for i, cone in enumerate(cones):
        xi = res.x[:, offsets[i]:offsets[i + 1]]
        fn = xi[:, cone.normal_index]
        ft = np.linalg.norm(np.delete(xi, cone.normal_index, axis=1), axis=1)
        a = ax[0, i]
        a.plot(res.t, fn, label="f_n")
        a.plot(res.t, ft, label="|f_t|")
        a.plot(res.t, cone.mu * fn, "k--", lw=0.8, label="mu f_n (cone)")
        _slip_spans(a, res, i)
        a.set_title(f"contact {i}")
        a.set_ylabel("N")
        a.legend(fontsize=7)
        b = ax[1, i]
        b.plot(res.t, res.margins[:, i], color="tab:green")
        b.axhline(0.0, color="k", lw=0.8)
        neg = res.margins[:, i] < 0
        if np.any(neg):
            b.fill_between(res.t, res.margins[:, i], 0.0, where=neg, color="tab:red", alpha=0.3)
        b.set_xlabel("t (s)")
        b.set_ylabel("cone margin (N)")
    fig.suptitle(title or "contact forces and friction cones")
    return _save(fig, path)


def joint_points(finger: Any, q: np.ndarray) -> np.ndarray:
    """(n + 1, 3) palm-frame positions of a finger's joint axes (at the points its
    twists name) and of its tool frame: the polyline of the finger at ``q``."""
    ch = finger.chain
    pts = []
    poses = ch.link_poses(q)
    for j in range(ch.n):
        v, w = ch.twists[j, :3], ch.twists[j, 3:]
        p0 = np.cross(w, v) if ch.joint_types[j] == "R" else np.zeros(3)
        if j == 0:
            T = np.eye(4)
        else:
            T = poses[j - 1] @ lie._inverse(ch.link_frames[j - 1])
        pts.append(T[:3, :3] @ p0 + T[:3, 3])
    pts.append(ch.fk(q)[:3, 3])
    P = np.array(pts)
    return P @ finger.base[:3, :3].T + finger.base[:3, 3]


def animate_planar(res: SimResult, system: Any, path: str | Path, *, fps: int = 20,
                   frames: int = 60, force_scale: float | None = None,
                   block: tuple[float, float] | None = None, title: str = "") -> Path:
    """An animated GIF of a planar run: fingers, block, force arrows and cones.

    ``frames`` samples of the run at ``fps``; ``force_scale`` m per N of the
    arrows (default: the largest force is half the block's width); ``block``
    ``(width, height)`` m (default: a square as wide as the contacts are apart).
    Each contact's cone (half-angle ``atan mu`` about the inward normal) is
    drawn at the contact, the arrow is the force the finger applies; both
    turn red while that contact is outside its cone.
    """
    from matplotlib.animation import PillowWriter
    from matplotlib.patches import Polygon

    grasp = system.grasp()
    P = grasp.positions
    R_oc = grasp.rotations
    width = float(np.ptp(P[:, 0])) or 1.0
    w_b, h_b = block if block is not None else (width, width)
    off = grasp.offsets
    fmax = float(np.nanmax(np.abs(res.x))) if res.x.size else 1.0
    scale = force_scale if force_scale is not None else 0.5 * w_b / max(fmax, 1e-9)
    idx = np.unique(np.linspace(0, len(res.t) - 1, max(2, frames)).astype(int))
    fig, ax = _figure(size=(6.0, 5.0))
    a = ax[0, 0]
    pts_all = []
    for j in idx:
        for f, qi in zip(system.hand.fingers, system.hand.split(res.q[j]), strict=True):
            pts_all.append(joint_points(f, qi)[:, :2])
        pts_all.append(res.pose[j][:2, 3][None, :])
    allp = np.vstack(pts_all)
    lo, hi = allp.min(axis=0) - 0.8 * w_b, allp.max(axis=0) + 0.8 * w_b
    corners = np.array([[-w_b / 2, -h_b / 2], [w_b / 2, -h_b / 2], [w_b / 2, h_b / 2],
                        [-w_b / 2, h_b / 2]])
    slipping = np.zeros((len(res.t), len(grasp.cones)), dtype=bool)
    for e in res.slips:
        slipping[res.t >= e.t - 1e-12, e.contact] = True
    slipping &= res.margins < 0

    writer = PillowWriter(fps=fps)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with writer.saving(fig, str(out), dpi=80):
        for j in idx:
            a.clear()
            a.set_xlim(lo[0], hi[0])
            a.set_ylim(lo[1], hi[1])
            a.set_aspect("equal")
            a.set_title(title or f"t = {res.t[j]:.2f} s")
            g = res.pose[j]
            R, p = g[:2, :2], g[:2, 3]
            a.add_patch(Polygon(corners @ R.T + p, closed=True, fc="0.85", ec="k"))
            for f, qi in zip(system.hand.fingers, system.hand.split(res.q[j]), strict=True):
                jp = joint_points(f, qi)
                a.plot(jp[:, 0], jp[:, 1], "-o", color="tab:blue", lw=3, ms=4)
            for i, cone in enumerate(grasp.cones):
                Rc = R @ R_oc[i]
                c = R @ P[i] + p
                col = "tab:red" if slipping[j, i] else "tab:green"
                n_in, t_dir = Rc[:, 1], Rc[:, 0]
                L = 0.35 * w_b
                half = math.atan(cone.mu)
                for sgn in (-1.0, 1.0):
                    e = math.cos(half) * n_in + sgn * math.sin(half) * t_dir
                    a.plot([c[0] - L * e[0], c[0]], [c[1] - L * e[1], c[1]], color=col, lw=1)
                force = Rc @ res.x[j, off[i]:off[i + 1]]
                a.annotate("", xy=c, xytext=c - scale * force,
                           arrowprops={"arrowstyle": "->", "color": col, "lw": 2})
            writer.grab_frame()
    return out
