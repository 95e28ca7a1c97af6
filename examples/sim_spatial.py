"""Simulate the spatial three-finger hand: a box held by three 3-joint fingers tracking a
6-DOF circle while something pushes it down mid-run (Theorem 5.1, analytic against
per-tick SOCP allocation), and a ball held by three redundant 4-joint fingers
moving through SE(3) waypoints (Theorem 5.2, its internal motions steered to a
posture).  Writes the plots and the result files of every run.

    python examples/sim_spatial.py [output-folder]     (default: a new temporary folder)
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from gforce import lie
from gforce.control import (
    CoordinatedController,
    Gains,
    GeodesicWaypoints,
    HandObjectSystem,
    spatial_circle,
)
from gforce.sim import WrenchPulse, simulate
from gforce.sim.plots import plot_contact_forces, plot_tracking


def report(name: str, res, out: Path, grasp) -> None:
    """Files and plots of one run, and a line of numbers."""
    folder = out / name
    res.write(folder)
    plot_tracking(res, folder / "tracking.png", title=name)
    plot_contact_forces(res, grasp.cones, grasp.offsets, folder / "contact_forces.png",
                        title=name)
    m = res.metrics
    print(f"{name:<28} slips: {len(res.slips):3d}   smallest cone margin: "
          f"{res.margins.min():6.3f} N   max error: {m['max_position_error'] * 1e3:5.2f} mm, "
          f"{m['max_orientation_error']:.3f} rad   controller: "
          f"{m['controller_time_median'] * 1e6:5.0f} us/tick")


def main(out: Path, t_final: float = 2.0, dt: float = 1e-3) -> dict:
    summary = {}

    # 1. the box, three 3-joint fingers (J_h square: Theorem 5.1), pushed down at t = 1 s
    box = HandObjectSystem.three_finger_spatial("box")
    circle = spatial_circle(box.obj.pose[:3, 3], 0.01, tilt=(0.1, 0.15, 0.2), omega=2.0)
    gains = Gains.from_damping(20.0, 1.0, d=6)          # e'' + 40 e' + 400 e = 0 per axis
    push = WrenchPulse(start=1.0, duration=0.2, wrench=[0.0, 0.0, -1.5, 0.0, 0.0, 0.0])
    s0 = box.initial_state(pose0=circle.at(0.0)[0])
    for name, options in (("box_analytic_pushed", {"allocation": "analytic"}),
                          ("box_socp_pushed", {"allocation": "socp", "margin": 0.5})):
        ctl = CoordinatedController(box, circle, gains, squeeze=2.0, **options)
        res = simulate(box, ctl, circle, t_final, dt, state0=s0, disturbance=push)
        report(name, res, out, box.grasp())
        summary[name] = len(res.slips)

    # 2. the ball, three 4-joint fingers (one internal motion each: Theorem 5.2)
    ball = HandObjectSystem.three_finger_spatial("sphere", 4)
    g0 = ball.obj.pose
    tour = GeodesicWaypoints([0.0, 0.7, 1.4], [
        g0, g0 @ lie.exp_se3([0.01, 0.0, 0.005, 0.0, 0.15, 0.1]),
        g0 @ lie.exp_se3([-0.005, 0.008, 0.0, 0.1, 0.0, -0.1])])
    ctl = CoordinatedController(ball, tour, Gains.from_damping(10.0, 1.0, d=6), law="thm5.2",
                                allocation="socp", orientation="so3", squeeze=1.0, margin=0.2)
    res = simulate(ball, ctl, tour, t_final, dt)
    report("ball_thm52_socp", res, out, ball.grasp())
    print(f"{'':<28} fastest joint: {np.abs(res.dq).max():.2f} rad/s (internal motions "
          f"steered to the nominal posture)")
    summary["ball_thm52_socp"] = len(res.slips)
    print(f"plots, timeseries.csv and result.json in {out}")
    return summary


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="sim_spatial_")))
