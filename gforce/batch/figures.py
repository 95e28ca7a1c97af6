"""Figures and tables as bytes: PNG plots (matplotlib's object API, no pyplot state)
and CSV tables, drawn from a run's arrays after the run, never inside it.

Line and panel plots draw on a figure built once per layout and reused
(:func:`gforce.sim.plots.reused_figure`): a batch's jobs draw the same picture
with new numbers, and a figure's axes and ticks cost more than its curves.

>>> t = csv_table(["t", "x"], np.array([[0.0, 1.0], [0.1, np.nan]]))
>>> t.decode().splitlines()
['t,x', '0.0,1.0', '0.1,']
>>> png = line_plot(np.arange(3.0), {"x": np.arange(3.0)}, "t (s)", "x", "demo")
>>> png[:8] == b"\\x89PNG\\r\\n\\x1a\\n"
True
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import numpy as np

from ..sim.plots import png_bytes, reused_figure

__all__ = ["csv_table", "line_plot", "panel_plot", "heatmap_plot", "new_figure", "png_bytes"]


def csv_table(columns: Sequence[str], rows: np.ndarray) -> bytes:
    """CSV text: a header of ``columns`` and one line per row (empty for NaN)."""
    out = io.StringIO()
    out.write(",".join(columns) + "\n")
    for row in np.atleast_2d(rows):
        out.write(",".join("" if not np.isfinite(v) else repr(float(v)) for v in row) + "\n")
    return out.getvalue().encode()


def new_figure(rows: int = 1, width: float = 7.0, height: float = 3.0):
    """A matplotlib ``Figure`` with ``rows`` stacked axes (no pyplot, no global state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height * rows))      # fixed margins: a layout engine
    FigureCanvasAgg(fig)                              # costs more than the drawing
    fig.subplots_adjust(left=0.11, right=0.97, top=1.0 - 0.3 / (height * rows),
                        bottom=0.5 / (height * rows), hspace=0.35)
    axes = [fig.add_subplot(rows, 1, i + 1) for i in range(rows)]
    return fig, axes


def line_plot(x: np.ndarray, series: Mapping[str, np.ndarray], xlabel: str, ylabel: str,
              title: str, *, zero: bool = False) -> bytes:
    """One axes of labelled curves as PNG bytes."""
    return panel_plot(x, [(ylabel, series)], xlabel, title, zero=zero)


def panel_plot(x: np.ndarray, panels: Sequence[tuple[str, Mapping[str, np.ndarray]]],
               xlabel: str, title: str, *, zero: bool = False) -> bytes:
    """Stacked axes, one per ``(ylabel, {label: y})`` panel, sharing ``x``; PNG bytes."""
    rows = len(panels)
    fig, grid = reused_figure(("panels", rows), rows, 1, (7.0, 3.0 * rows),
                              margins=(0.77, 0.21, 0.3, 0.5), hspace=0.35)
    axes = grid[:, 0]
    for ax, (ylabel, series) in zip(axes, panels, strict=True):
        for label, y in series.items():
            ax.plot(x, y, label=label, lw=1.2)
        if zero:
            ax.axhline(0.0, color="0.5", lw=0.8, ls="--")
        ax.relim()
        ax.autoscale_view()
        ax.set_ylabel(ylabel)
        if 1 < len(series) <= 12:
            ax.legend(fontsize=7, ncol=min(len(series), 4))
    axes[-1].set_xlabel(xlabel)
    axes[0].set_title(title)
    return png_bytes(fig)


def heatmap_plot(x: np.ndarray, y: np.ndarray, z: np.ndarray, xlabel: str, ylabel: str,
                 title: str) -> bytes:
    """``z`` (len(y), len(x)) as a colour map over the grid; PNG bytes."""
    fig, (ax,) = new_figure(1, 6.0, 4.5)
    m = ax.pcolormesh(x, y, z, shading="nearest")
    fig.colorbar(m, ax=ax)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    return png_bytes(fig)
