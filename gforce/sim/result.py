"""What a run returns: :class:`SimResult` (arrays, metrics, events) and its files.

One row per control tick (the controller's rate), ``N`` rows; ``m`` joints,
``d`` twist components (6, planar 3), ``n`` contact-force components, ``k``
contacts.  :meth:`SimResult.write` puts two files in a folder:

``timeseries.csv`` -- one row per tick, comma-separated, a header line of
column names (indices from 0):

==========================  =====================================================
column                      meaning (unit)
==========================  =====================================================
``t``                       time (s)
``q_j``, ``dq_j``           joint j position and rate (rad, rad/s)
``pos_x pos_y [pos_z]``     object position in the palm frame (m)
``rot_x rot_y rot_z``       object orientation as a rotation vector ``log R`` (rad);
                            planar: ``alpha`` (rad) instead
``V_i``                     object body twist ``(v, w)`` (m/s, rad/s)
``des_*``                   the desired position and orientation, same columns
``err_i``                   true tracking error: position ``r - r_d`` (palm, m) and
                            orientation ``log(R_d^T R)`` (rad); planar ``(dx, dy,
                            dalpha)``
``e_p_i``, ``e_v_i``        the controller's own errors (its parametrisation)
``e_f_i``                   the controller's internal-force error (N; empty if none)
``x_i``                     contact forces the plant needed (contact frames, N)
``x_cmd_i``                 contact forces the controller asked for (N; empty if none)
``fint_err_i``              internal part of ``x - x_cmd`` (projection on eta(G), N)
``margin_c``                cone margin ``f_n - h(x)`` of contact c (N; < 0: slipping)
``tau_j``                   applied joint torque (N m), after any saturation
``ctrl_time``               wall time of the controller call (s)
``res_pos``, ``res_vel``    contact constraint residual (m, m/s)
``energy``                  mechanical energy of hand + object (J)
==========================  =====================================================

``result.json`` -- ``status``, ``metrics``, ``slips``, ``allocation_events``,
``failure`` and the run's ``config``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import lie
from .events import AllocationEvent, SlipEvent

__all__ = ["SimResult", "tracking_error", "tracking_errors", "pose_coordinates"]


def tracking_error(g: np.ndarray, g_d: np.ndarray, planar: bool) -> np.ndarray:
    """True pose error (d,): ``r - r_d`` (palm, m) and ``log(R_d^T R)`` (rad);
    planar ``(x - x_d, y - y_d, alpha - alpha_d)`` with the angle wrapped to (-pi, pi]."""
    dp = g[:3, 3] - g_d[:3, 3]
    if planar:
        da = math.atan2(g[1, 0], g[0, 0]) - math.atan2(g_d[1, 0], g_d[0, 0])
        da = (da + math.pi) % (2.0 * math.pi) - math.pi
        return np.array([dp[0], dp[1], da])
    return np.concatenate([dp, lie._log_so3(g_d[:3, :3].T @ g[:3, :3])])


def tracking_errors(poses: np.ndarray, desired: np.ndarray, planar: bool) -> np.ndarray:
    """:func:`tracking_error` of stacked poses ``(N, 4, 4)`` against ``desired`` (N, 4, 4):
    (N, d); the planar case in one vectorised pass."""
    if not planar:
        return np.array([tracking_error(g, gd, False) for g, gd in zip(poses, desired,
                                                                      strict=True)]
                        ).reshape(len(poses), 6)
    dp = poses[:, :2, 3] - desired[:, :2, 3]
    da = np.arctan2(poses[:, 1, 0], poses[:, 0, 0]) - np.arctan2(desired[:, 1, 0],
                                                                 desired[:, 0, 0])
    return np.column_stack([dp, (da + math.pi) % (2.0 * math.pi) - math.pi])


def pose_coordinates(g: np.ndarray, planar: bool) -> np.ndarray:
    """``(x, y, alpha)`` (planar) or ``(p, log R)`` (6,) of a pose (4, 4)."""
    if planar:
        return np.array([g[0, 3], g[1, 3], math.atan2(g[1, 0], g[0, 0])])
    return np.concatenate([g[:3, 3], lie._log_so3(g[:3, :3])])


@dataclass
class SimResult:
    """A simulated run (one row per control tick; shapes in the module docstring).

    Arrays: ``t`` (N,), ``q``, ``dq``, ``tau`` (N, m), ``pose``,
    ``pose_desired`` (N, 4, 4), ``twist`` (N, d), ``error`` (N, d) the true
    tracking error (:func:`tracking_error`), ``e_p``, ``e_v`` (N, d) and
    ``e_f`` (N, n) as the controller reported them (NaN where it reported
    none), ``x``, ``x_cmd``, ``internal_force_error`` (N, n), ``margins``
    (N, k), ``controller_time`` (N,) s, ``residual`` (N, 2) (m, m/s),
    ``energy`` (N,) J.

    With rolling contacts, ``contact_coords`` (N, k, 5) holds each row's contact
    coordinates ``(u_f, u_o, psi)`` (NaN for fixed contacts) and
    ``contact_charts`` their charts per row and contact (``(chart_f,
    chart_o)``, None for fixed); ``internal_force_error`` then projects on
    ``eta(G)`` of each row.

    ``slips`` lists the :class:`~gforce.sim.events.SlipEvent` s, ``allocation_events``
    the saturated or infeasible allocations, ``status`` is ``"completed"``,
    ``"slip"`` (stopped at the first slip) or ``"infeasible"`` (stopped on an
    infeasible allocation, described by ``failure``).  ``metrics`` is a dict
    of summary numbers (:meth:`summary`).
    """

    planar: bool
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    pose: np.ndarray
    twist: np.ndarray
    pose_desired: np.ndarray
    error: np.ndarray
    e_p: np.ndarray
    e_v: np.ndarray
    e_f: np.ndarray
    x: np.ndarray
    x_cmd: np.ndarray
    internal_force_error: np.ndarray
    margins: np.ndarray
    tau: np.ndarray
    controller_time: np.ndarray
    residual: np.ndarray
    energy: np.ndarray
    slips: list[SlipEvent] = field(default_factory=list)
    allocation_events: list[AllocationEvent] = field(default_factory=list)
    status: str = "completed"
    failure: AllocationEvent | None = None
    slip_time: np.ndarray | None = None
    wall_time: float = 0.0
    config: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    contact_coords: np.ndarray | None = None
    contact_charts: tuple | None = None

    def __post_init__(self) -> None:
        if not self.metrics:
            self.metrics = self.summary()

    # -- summaries ---------------------------------------------------------------
    @property
    def slipped(self) -> bool:
        """True if any contact slipped or separated during the run."""
        return bool(self.slips)

    def summary(self) -> dict[str, Any]:
        """Summary metrics (plain floats and lists, JSON-ready)."""
        def fin(a: np.ndarray) -> float | None:
            a = a[np.isfinite(a)]
            return float(a.max()) if a.size else None

        err = self.error
        pd = 2 if self.planar else 3
        pos = np.linalg.norm(err[:, :pd], axis=1) if len(err) else np.zeros(0)
        rot = np.linalg.norm(err[:, pd:], axis=1) if len(err) else np.zeros(0)
        ct = self.controller_time[np.isfinite(self.controller_time)]
        out: dict[str, Any] = {
            "ticks": int(len(self.t)),
            "t_end": float(self.t[-1]) if len(self.t) else 0.0,
            "max_position_error": float(pos.max()) if pos.size else 0.0,
            "final_position_error": float(pos[-1]) if pos.size else 0.0,
            "max_orientation_error": float(rot.max()) if rot.size else 0.0,
            "final_orientation_error": float(rot[-1]) if rot.size else 0.0,
            "max_internal_force_error": fin(np.linalg.norm(self.internal_force_error, axis=1))
            if len(self.t) else None,
            "min_margin": [float(v) for v in np.min(self.margins, axis=0)]
            if len(self.t) else [],
            "slips": len(self.slips),
            "slip_time": None if self.slip_time is None else
            [float(v) for v in self.slip_time],
            "allocation_events": len(self.allocation_events),
            "max_residual_position": float(self.residual[:, 0].max()) if len(self.t) else 0.0,
            "max_residual_velocity": float(self.residual[:, 1].max()) if len(self.t) else 0.0,
            "controller_time_median": float(np.median(ct)) if ct.size else None,
            "controller_time_p99": float(np.percentile(ct, 99)) if ct.size else None,
            "wall_time": float(self.wall_time),
            "status": self.status,
        }
        return out

    # -- files ---------------------------------------------------------------------
    def columns(self) -> list[str]:
        """The column names of ``timeseries.csv`` (module docstring)."""
        m, d, n, k = self.q.shape[1], self.twist.shape[1], self.x.shape[1], self.margins.shape[1]
        pose_cols = ["pos_x", "pos_y", "alpha"] if self.planar else \
            ["pos_x", "pos_y", "pos_z", "rot_x", "rot_y", "rot_z"]
        cols = ["t"]
        cols += [f"q_{j}" for j in range(m)] + [f"dq_{j}" for j in range(m)]
        cols += pose_cols + [f"V_{i}" for i in range(d)]
        cols += ["des_" + c for c in pose_cols]
        cols += [f"err_{i}" for i in range(d)]
        cols += [f"e_p_{i}" for i in range(d)] + [f"e_v_{i}" for i in range(d)]
        cols += [f"e_f_{i}" for i in range(n)]
        cols += [f"x_{i}" for i in range(n)] + [f"x_cmd_{i}" for i in range(n)]
        cols += [f"fint_err_{i}" for i in range(n)]
        cols += [f"margin_{c}" for c in range(k)]
        cols += [f"tau_{j}" for j in range(m)]
        cols += ["ctrl_time", "res_pos", "res_vel", "energy"]
        return cols

    def table(self) -> np.ndarray:
        """The rows of ``timeseries.csv`` as an (N, columns) array."""
        P = np.array([pose_coordinates(g, self.planar) for g in self.pose]).reshape(len(self.t), -1)
        Pd = np.array([pose_coordinates(g, self.planar)
                       for g in self.pose_desired]).reshape(len(self.t), -1)
        return np.column_stack([
            self.t, self.q, self.dq, P, self.twist, Pd, self.error, self.e_p, self.e_v,
            self.e_f, self.x, self.x_cmd, self.internal_force_error, self.margins, self.tau,
            self.controller_time, self.residual, self.energy])

    def write(self, folder: str | Path) -> tuple[Path, Path]:
        """Write ``timeseries.csv`` and ``result.json`` into ``folder`` (created if
        needed); returns their paths."""
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        csv = out / "timeseries.csv"
        with csv.open("w") as fh:
            fh.write(",".join(self.columns()) + "\n")
            for row in self.table():
                fh.write(",".join("" if not np.isfinite(v) else repr(float(v)) for v in row)
                         + "\n")
        js = out / "result.json"
        js.write_text(json.dumps(self.as_dict(), indent=2, allow_nan=False))
        return csv, js

    def as_dict(self) -> dict[str, Any]:
        """``status``, ``metrics``, ``slips``, ``allocation_events``, ``failure``, ``config``."""
        return {
            "status": self.status,
            "metrics": self.metrics,
            "slips": [e.as_dict() for e in self.slips],
            "allocation_events": [e.as_dict() for e in self.allocation_events],
            "failure": None if self.failure is None else self.failure.as_dict(),
            "config": self.config,
        }
