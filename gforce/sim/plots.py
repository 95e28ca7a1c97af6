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

Drawing is built once and updated: :func:`reused_figure` keeps one figure per
layout (and thread) with its axes, ticks and grid, and hands it back with the
previous picture's data removed -- a figure's axes and ticks cost more than its
curves.  Margins are fixed (no layout engine runs per picture), PNGs are written
with light compression, and the animation draws its static background once and
then only the moving artists of each frame (Agg blitting), straight into Pillow.
"""

from __future__ import annotations

import io
import math
import threading
from collections.abc import Callable, Hashable
from pathlib import Path
from typing import Any

import numpy as np

from .. import lie
from .result import SimResult

__all__ = ["plot_tracking", "plot_internal_force", "plot_contact_forces", "animate_planar",
           "joint_points", "reused_figure", "png_bytes"]

#: PNG resolution (dots per inch) and zlib level (1: fast, files a little larger)
PNG_DPI = 110
PNG_COMPRESSION = 1
#: the animation's resolution: a 6 x 5 in figure is 480 x 400 pixels
GIF_DPI = 80

_LOCAL = threading.local()


def _clear(ax: Any) -> None:
    """Remove ``ax``'s data artists, legend and texts; keep its axis, ticks and grid."""
    for art in (*ax.lines, *ax.collections, *ax.patches, *ax.texts, *ax.images,
                *ax.artists):
        art.remove()
    if ax.get_legend() is not None:
        ax.get_legend().remove()
    ax.set_prop_cycle(None)
    ax.set_title("")
    ax.set_xlabel("")
    ax.set_ylabel("")
    ax.set_autoscale_on(True)
    ax.set_aspect("auto")


def reused_figure(key: Hashable, rows: int = 1, cols: int = 1,
                  size: tuple[float, float] = (7.0, 4.0), *,
                  margins: tuple[float, float, float, float] = (0.8, 0.2, 0.4, 0.55),
                  hspace: float = 0.3, wspace: float = 0.3, dpi: float = 100.0,
                  grid: bool = True, setup: Callable[[Any, np.ndarray], None] | None = None
                  ) -> tuple[Any, np.ndarray]:
    """``(figure, axes (rows, cols))``: this thread's figure for ``key``, built on the
    first call and handed back cleared of its data on the next ones.

    ``size`` (width, height) in inches; ``margins`` ``(left, right, top, bottom)``
    in inches (fixed: no layout engine); ``grid`` draws a light grid on every axes;
    ``setup(fig, axes)`` runs once, when the figure is built (scales: what every
    picture of this ``key`` shares).
    The figure has an Agg canvas and no pyplot state.

    >>> f1, a1 = reused_figure(("doc", 1), size=(4.0, 3.0))
    >>> _ = a1[0, 0].plot([0, 1], [0, 1])
    >>> f2, a2 = reused_figure(("doc", 1), size=(4.0, 3.0))
    >>> f2 is f1, len(a2[0, 0].lines)
    (True, 0)
    """
    cache = getattr(_LOCAL, "figures", None)
    if cache is None:
        cache = _LOCAL.figures = {}
    hit = cache.get(key)
    if hit is not None:
        fig, axes = hit
        for ax in axes.flat:
            _clear(ax)
        if fig._suptitle is not None:
            fig._suptitle.set_text("")
        return fig, axes
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    w, h = size
    left, right, top, bottom = margins
    fig = Figure(figsize=size, dpi=dpi)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False)
    fig.subplots_adjust(left=left / w, right=1.0 - right / w, top=1.0 - top / h,
                        bottom=bottom / h, hspace=hspace, wspace=wspace)
    if grid:
        for ax in axes.flat:
            ax.grid(True, alpha=0.3)
    if setup is not None:
        setup(fig, axes)
    cache[key] = (fig, axes)
    return fig, axes


def png_bytes(fig: Any, dpi: float = PNG_DPI) -> bytes:
    """The figure as PNG bytes (light compression: encoding is not the picture's cost)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, pil_kwargs={"compress_level": PNG_COMPRESSION})
    return buf.getvalue()


def _save(fig: Any, path: str | Path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_bytes(png_bytes(fig))
    return p


def _log_grid(fig: Any, axes: np.ndarray) -> None:
    for a in axes.flat:
        a.set_yscale("log")
        a.grid(True, which="both", alpha=0.3)


def _rescale(ax: Any) -> None:
    ax.relim()
    ax.autoscale_view()


def _slip_lines(ax: Any, res: SimResult, contact: int | None = None) -> None:
    ts = [e.t for e in res.slips if contact is None or e.contact == contact]
    if ts:
        ax.vlines(ts, 0.0, 1.0, transform=ax.get_xaxis_transform(), colors="tab:red",
                  lw=0.8, ls="--")


def plot_tracking(res: SimResult, path: str | Path, *, title: str = "") -> Path:
    """Position (m) and orientation (rad) error norms against time, log scale."""
    fig, ax = reused_figure("tracking", setup=_log_grid)
    a = ax[0, 0]
    pd = 2 if res.planar else 3
    pos = np.linalg.norm(res.error[:, :pd], axis=1)
    rot = np.linalg.norm(res.error[:, pd:], axis=1)
    a.plot(res.t, np.maximum(pos, 1e-16), label="|r - r_d| (m)")
    a.plot(res.t, np.maximum(rot, 1e-16), label="orientation error (rad)")
    _rescale(a)
    _slip_lines(a, res)
    a.set_xlabel("t (s)")
    a.set_ylabel("tracking error")
    a.set_title(title or "object tracking error")
    a.legend()
    return _save(fig, path)


def plot_internal_force(res: SimResult, path: str | Path, *, title: str = "") -> Path:
    """The internal part of ``x - x_cmd`` (N) and the controller's ``e_f`` against time."""
    fig, ax = reused_figure("internal_force", setup=_log_grid)
    a = ax[0, 0]
    fi = np.linalg.norm(res.internal_force_error, axis=1)
    if np.any(np.isfinite(fi)):
        a.plot(res.t, np.maximum(fi, 1e-16), label="|P_eta (x - x_cmd)| (N)")
    ef = np.linalg.norm(res.e_f, axis=1)
    if np.any(np.isfinite(ef)):
        a.plot(res.t, np.maximum(ef, 1e-16), label="|e_f| reported by the controller (N)")
    _rescale(a)
    a.set_xlabel("t (s)")
    a.set_ylabel("internal-force error")
    a.set_title(title or "internal grasp force error")
    if a.get_legend_handles_labels()[0]:
        a.legend()
    return _save(fig, path)


def plot_contact_forces(res: SimResult, cones: Any, offsets: Any, path: str | Path, *,
                        title: str = "") -> Path:
    """Per contact: ``f_n``, ``|f_t|`` against ``mu f_n``, and the cone margin (N).

    ``cones`` and ``offsets`` are the grasp's (``grasp.cones``, ``grasp.offsets``).
    """
    k = len(cones)
    fig, ax = reused_figure(("contact_forces", k), 2, k, (4.0 * k, 5.5),
                            margins=(0.65, 0.15, 0.6, 0.5), hspace=0.25, wspace=0.3)
    for i, cone in enumerate(cones):
        xi = res.x[:, offsets[i]:offsets[i + 1]]
        fn = xi[:, cone.normal_index]
        ft = np.linalg.norm(np.delete(xi, cone.normal_index, axis=1), axis=1)
        a = ax[0, i]
        a.plot(res.t, fn, label="f_n")
        a.plot(res.t, ft, label="|f_t|")
        a.plot(res.t, cone.mu * fn, "k--", lw=0.8, label="mu f_n (cone)")
        _rescale(a)
        _slip_lines(a, res, i)
        a.set_title(f"contact {i}")
        a.set_ylabel("N")
        a.legend(fontsize=7)
        b = ax[1, i]
        b.plot(res.t, res.margins[:, i], color="tab:green")
        b.axhline(0.0, color="k", lw=0.8)
        _rescale(b)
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


def _slipping(res: SimResult, k: int) -> np.ndarray:
    """(N, k) True where contact c slips at tick i: after a slip event, while its cone
    margin is negative."""
    out = np.zeros((len(res.t), k), dtype=bool)
    for e in res.slips:
        out[res.t >= e.t - 1e-12, e.contact] = True
    return out & (res.margins < 0)


def animate_planar(res: SimResult, system: Any, path: str | Path, *, fps: int = 20,
                   frames: int = 60, force_scale: float | None = None,
                   block: tuple[float, float] | None = None, title: str = "") -> Path:
    """An animated GIF of a planar run: fingers, block, force arrows and cones.

    ``frames`` samples of the run at ``fps``; ``force_scale`` m per N of the
    arrows (default: the largest force is half the block's width); ``block``
    ``(width, height)`` m (default: a square as wide as the contacts are apart).
    Each contact's cone (half-angle ``atan mu`` about the inward normal) is
    drawn at the contact, the arrow is the force the finger applies; both
    turn red while that contact is outside its cone.  The block's centre leaves
    a dotted trace.
    """
    from matplotlib.patches import FancyArrowPatch, Polygon
    from PIL import Image

    grasp = system.grasp()
    P = grasp.positions
    R_oc = grasp.rotations
    k = len(grasp.cones)
    width = float(np.ptp(P[:, 0])) or 1.0
    w_b, h_b = block if block is not None else (width, width)
    off = grasp.offsets
    fmax = float(np.nanmax(np.abs(res.x))) if res.x.size else 1.0
    scale = force_scale if force_scale is not None else 0.5 * w_b / max(fmax, 1e-9)
    idx = np.unique(np.linspace(0, len(res.t) - 1, max(2, frames)).astype(int))
    fingers = system.hand.fingers
    chains = [[joint_points(f, qi)[:, :2]
               for f, qi in zip(fingers, system.hand.split(res.q[j]), strict=True)]
              for j in idx]
    centres = res.pose[:, :2, 3]
    allp = np.vstack([p for c in chains for p in c] + [centres[idx]])
    lo, hi = allp.min(axis=0) - 0.8 * w_b, allp.max(axis=0) + 0.8 * w_b
    corners = np.array([[-w_b / 2, -h_b / 2], [w_b / 2, -h_b / 2], [w_b / 2, h_b / 2],
                        [-w_b / 2, h_b / 2]])
    slipping = _slipping(res, k)
    half = [math.atan(c.mu) for c in grasp.cones]
    L = 0.35 * w_b

    fig, ax = reused_figure(("planar", len(fingers), k), size=(6.0, 5.0),
                            margins=(0.5, 0.15, 0.35, 0.35), dpi=GIF_DPI, grid=False)
    a = ax[0, 0]
    a.set_xlim(lo[0], hi[0])
    a.set_ylim(lo[1], hi[1])
    a.set_aspect("equal")
    body = Polygon(corners, closed=True, fc="0.85", ec="k", animated=True)
    a.add_patch(body)
    (trace,) = a.plot([], [], ":", color="0.4", lw=1, animated=True)
    links = [a.plot([], [], "-o", color="tab:blue", lw=3, ms=4, animated=True)[0]
             for _ in fingers]
    cone_lines = [a.plot([], [], color="tab:green", lw=1, animated=True)[0] for _ in range(k)]
    arrows = [FancyArrowPatch((0.0, 0.0), (0.0, 0.0), arrowstyle="->", mutation_scale=10,
                              lw=2, color="tab:green", animated=True) for _ in range(k)]
    for arrow in arrows:
        a.add_artist(arrow)
    a.title.set_animated(True)
    moving = [body, trace, *links, *cone_lines, *arrows, a.title]
    canvas = fig.canvas
    canvas.draw()                       # the static background: axes, ticks, frame
    background = canvas.copy_from_bbox(fig.bbox)

    images = []
    for j, pts in zip(idx, chains, strict=True):
        g = res.pose[j]
        R, p = g[:2, :2], g[:2, 3]
        body.set_xy(corners @ R.T + p)
        trace.set_data(centres[: j + 1, 0], centres[: j + 1, 1])
        for line, jp in zip(links, pts, strict=True):
            line.set_data(jp[:, 0], jp[:, 1])
        for i in range(k):
            Rc = R @ R_oc[i]
            c = R @ P[i] + p
            col = "tab:red" if slipping[j, i] else "tab:green"
            n_in, t_dir = Rc[:, 1], Rc[:, 0]
            e1 = math.cos(half[i]) * n_in - math.sin(half[i]) * t_dir
            e2 = math.cos(half[i]) * n_in + math.sin(half[i]) * t_dir
            v = np.array([c - L * e1, c, c - L * e2])
            cone_lines[i].set_data(v[:, 0], v[:, 1])
            cone_lines[i].set_color(col)
            force = Rc @ res.x[j, off[i]:off[i + 1]]
            arrows[i].set_positions(tuple(c - scale * force), tuple(c))
            arrows[i].set_color(col)
        a.set_title(f"{title}  t = {res.t[j]:.2f} s".strip())
        canvas.restore_region(background)
        for art in moving:
            a.draw_artist(art)
        rgba = np.asarray(canvas.buffer_rgba())
        frame = Image.fromarray(np.ascontiguousarray(rgba[..., :3]))
        images.append(frame.quantize(colors=255, method=Image.Quantize.FASTOCTREE))
    for art in moving[:-1]:
        art.remove()
    a.title.set_animated(False)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(out, format="GIF", save_all=True, append_images=images[1:],
                   duration=max(1, round(1000 / fps)), loop=0)
    return out
