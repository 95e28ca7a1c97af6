"""One tick of the coordinated control law (Theorem 5.1) with per-tick force allocation.

Build the controller once -- the hand-object model, the trajectory, the gains,
the allocator -- check the grasp along the trajectory before running, then
call it every tick with the measured state from your robot (or from
``gforce.sim``): it returns the joint torques and reports what it computed.

    python examples/control_tick.py
"""

from __future__ import annotations

import numpy as np

from gforce.control import (
    CoordinatedController,
    Gains,
    HandObjectSystem,
    check_trajectory,
    thesis_circle,
)


def main() -> None:
    # -- once ---------------------------------------------------------------------
    system = HandObjectSystem.two_finger_planar()            # the thesis' Fig. 5.4 hand
    trajectory = thesis_circle(c1=0.2, c2=1.2, c3=0.2)        # §5.3.3's circle
    gains = Gains.from_damping(omega_n=5.0, zeta=1.0, d=3)

    report = check_trajectory(system, trajectory, t_final=2 * np.pi, forces=True,
                              squeeze=10.0)                   # raises if the grasp fails
    print(f"grasp checked on {len(report.times)} samples: worst J_h measure "
          f"{report.min_jacobian_measure:.3f}, worst cone margin "
          f"{report.cone_margin.min():.2f} N")

    analytic = CoordinatedController(system, trajectory, gains, squeeze=0.0)
    socp = CoordinatedController(system, trajectory, gains, squeeze=0.0,
                                 allocation="socp", margin=1.0, torque_limit=60.0,
                                 backend="clarabel")

    # -- every tick: the measured state (here: the start of the trajectory, 1 cm off) -----
    state = system.initial_state(pose0=[0.01, 1.41, 0.0])
    for name, ctl in (("analytic", analytic), ("socp", socp)):
        tau = ctl(0.0, state)
        tick = ctl.last
        margins = [c.margin(tick.x[2 * i:2 * i + 2]) for i, c in enumerate(system.grasp().cones)]
        print(f"{name:>8}: tau = {np.round(tau, 3)} N m, x = {np.round(tick.x, 3)} N, "
              f"cone margins {np.round(margins, 3)} N, e_p = {np.round(tick.e_p, 4)}, "
              f"{tick.wall_time * 1e6:.0f} us")
    print("without a squeeze the thesis' x = G^+ w leaves the cones (negative margin);")
    print("the allocation keeps every contact inside with its 1 N margin (Figs. 5.6/5.7).")


if __name__ == "__main__":
    main()
