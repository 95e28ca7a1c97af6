"""Simulate the thesis' §5.3.3 two-finger hand tracking its circle (Theorem 5.1),
without squeeze (the forces leave the friction cones: Fig. 5.6), with 10 N of
squeeze (Fig. 5.7) and with per-tick SOCP allocation, then write the plots,
the animation and the result files.

    python examples/sim_planar.py [output-folder]      (default: a new temporary folder)
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from gforce.control import CoordinatedController, Gains, HandObjectSystem, thesis_circle
from gforce.sim import simulate
from gforce.sim.plots import animate_planar, plot_contact_forces, plot_tracking


def main(out: Path, t_final: float = 1.0, dt: float = 2e-3) -> dict:
    system = HandObjectSystem.two_finger_planar()
    c2 = 2.0 * np.sin(np.pi / 4) - 0.1
    traj = thesis_circle(0.1, c2, 0.1)                  # x = c1 sin t, y = c2 + c1 cos t, ...
    gains = Gains.from_damping(4.0, 1.0, d=3)           # e'' + 8 e' + 16 e = 0
    pose0 = traj.at(0.0)[0].copy()
    pose0[0, 3] += 0.05                                 # start 5 cm off the trajectory
    s0 = system.initial_state(pose0=pose0)
    grasp = system.grasp()
    runs = {
        "analytic_no_squeeze": {"allocation": "analytic", "squeeze": 0.0},
        "analytic_squeeze_10": {"allocation": "analytic", "squeeze": 10.0},
        "socp_no_squeeze": {"allocation": "socp", "squeeze": 0.0, "margin": 0.5},
    }
    summary = {}
    for name, options in runs.items():
        controller = CoordinatedController(system, traj, gains, **options)
        res = simulate(system, controller, traj, t_final, dt, state0=s0)
        folder = out / name
        res.write(folder)
        plot_tracking(res, folder / "tracking.png", title=name)
        plot_contact_forces(res, grasp.cones, grasp.offsets, folder / "contact_forces.png",
                            title=name)
        animate_planar(res, system, folder / "hand.gif", frames=20, block=(2.0, 2.0))
        summary[name] = (len(res.slips), float(res.margins.min()))
        err = res.metrics["final_position_error"]
        print(f"{name:<22} slips: {len(res.slips):3d}   smallest cone margin: "
              f"{res.margins.min():7.3f} N   final error: {err:.2e} m")
    print(f"plots, animations, timeseries.csv and result.json in {out}")
    return summary


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="sim_planar_")))
