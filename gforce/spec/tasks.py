"""The ``tasks:`` section (task ellipsoids, §4.2.1) and wrench trajectories.

``tasks`` maps a name to a task ellipsoid ``{s A x + centre : |x| <= 1}`` with
``A = U diag(weights) U^T`` (eqs. 4.5-4.8): ``space`` (``wrench`` or ``twist``),
``weights`` (> 0; wrench ``(f, m)`` N / N m, twist ``(v, w)`` m/s / rad/s; three
for planar problems, six spatial), ``directions`` (the orthonormal columns ``U``,
default the identity) and ``centre``.

A :class:`WrenchTrajectory` is the object wrench an ``allocate`` analysis asks for
at each tick ``t = 0, dt, ..., t_final``: ``offset + amplitude sin(2 pi frequency t +
phase)`` componentwise, or linear interpolation of ``samples`` rows ``[t, w...]``.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from .types import Positive, Spec, model_validator

__all__ = ["TaskSpec", "WrenchTrajectory"]


class TaskSpec(Spec):
    """A task ellipsoid (module docstring)."""

    space: Literal["wrench", "twist"]
    weights: Annotated[list[Positive], Field(min_length=3, max_length=6)]
    directions: list[list[float]] | None = None
    centre: list[float] | None = None

    @model_validator(mode="after")
    def _dims(self) -> TaskSpec:
        d = len(self.weights)
        if d not in (3, 6):
            raise ValueError(f"a task has 3 (planar) or 6 (spatial) weights, got {d}")
        if self.centre is not None and len(self.centre) != d:
            raise ValueError(f"centre has {len(self.centre)} entries, weights {d}")
        if self.directions is not None:
            U = np.array(self.directions, dtype=float) if all(
                len(r) == d for r in self.directions) else None
            if U is None or U.shape != (d, d):
                raise ValueError(f"directions must be a {d}x{d} matrix (orthonormal columns)")
            err = float(np.max(np.abs(U.T @ U - np.eye(d))))
            if err > 1e-8:
                raise ValueError(f"directions must be orthonormal columns (max |U^T U - I| "
                                 f"= {err:.3g})")
        return self


class WrenchTrajectory(Spec):
    """The wrench to allocate per tick (module docstring); N and N m, object frame."""

    t_final: Positive = Field(description="s")
    dt: Positive = Field(description="s")
    offset: list[float] | None = None
    amplitude: list[float] | None = None
    frequency: Positive | None = Field(None, description="Hz")
    phase: float = 0.0
    samples: list[list[float]] | None = None

    @model_validator(mode="after")
    def _form(self) -> WrenchTrajectory:
        if self.samples is not None:
            if self.offset is not None or self.amplitude is not None:
                raise ValueError("give samples or offset/amplitude, not both")
            if len(self.samples) < 1:
                raise ValueError("samples needs at least one row [t, w...]")
            widths = {len(r) for r in self.samples}
            if len(widths) != 1 or widths.pop() not in (4, 7):
                raise ValueError("each sample row is [t, w_1 .. w_d] with d = 3 (planar) or 6")
            ts = [r[0] for r in self.samples]
            if any(b <= a for a, b in zip(ts, ts[1:], strict=False)):
                raise ValueError("sample times must increase")
        else:
            if self.offset is None:
                raise ValueError("a wrench trajectory needs offset (and optionally amplitude "
                                 "and frequency) or samples")
            if self.amplitude is not None:
                if len(self.amplitude) != len(self.offset):
                    raise ValueError("amplitude and offset need the same length")
                if self.frequency is None:
                    raise ValueError("an amplitude needs a frequency (Hz)")
            if len(self.offset) not in (3, 6):
                raise ValueError("a wrench has 3 (planar) or 6 (spatial) components")
        if self.dt > self.t_final:
            raise ValueError(f"dt = {self.dt} s exceeds t_final = {self.t_final} s")
        if self.t_final / self.dt > 1e6:
            raise ValueError("more than a million ticks; raise dt or lower t_final")
        return self

    @property
    def dim(self) -> int:
        """The wrench dimension d."""
        return len(self.samples[0]) - 1 if self.samples is not None else len(self.offset or [])

    def times(self) -> np.ndarray:
        """The ticks ``0, dt, ..., t_final`` (s)."""
        n = int(math.floor(self.t_final / self.dt + 1e-9))
        return np.arange(n + 1) * self.dt

    def wrenches(self) -> np.ndarray:
        """(N, d) the wrench at each tick."""
        t = self.times()
        if self.samples is not None:
            S = np.array(self.samples, dtype=float)
            return np.column_stack([np.interp(t, S[:, 0], S[:, j])
                                    for j in range(1, S.shape[1])])
        w = np.tile(np.array(self.offset, dtype=float), (t.size, 1))
        if self.amplitude is not None and self.frequency is not None:
            w = w + np.outer(np.sin(2.0 * math.pi * self.frequency * t + self.phase),
                             np.array(self.amplitude, dtype=float))
        return w
