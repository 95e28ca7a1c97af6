"""A 1 kHz force-allocation loop: build once, then only numbers change per tick.

Copy this into a controller: the problem and the allocator are built when the
grasp is made; inside the loop you pass the current ``G`` (and ``J_h``) and
the wrench you want, and read the contact forces, their cone margins, the
joint torques and the time the tick took.

    python examples/force_allocation_loop.py [--backend qp]
"""

from __future__ import annotations

import argparse
import gc
import math

import numpy as np

from gforce.errors import InfeasibleWrench, SolverError
from gforce.forces import ForceAllocator, ForceProblem, available_backends
from gforce.grasp import Grasp


def main() -> None:
    ap = argparse.ArgumentParser(description="force allocation in a control loop")
    ap.add_argument("--backend", default="clarabel", choices=available_backends())
    ap.add_argument("--ticks", type=int, default=2000)
    args = ap.parse_args()

    # -- once, when the grasp is made --------------------------------------------
    points = [[1, 0, 0.1], [-1, 0, 0.1], [0, 1, -0.1], [0, -1, -0.1]]
    grasp = Grasp.from_contacts(points, points, "point", mu=0.6)   # outward normals
    problem = ForceProblem.from_grasp(
        grasp, "track",
        squeeze=2.0,          # desired internal force: 2 N along every normal
        f_min=0.2,            # keep every finger in contact
        f_max=15.0,           # N, actuator limit
        safety=0.8,           # plan with 80 % of the friction coefficient
    )
    alloc = ForceAllocator(problem, backend=args.backend)
    print(problem.describe())

    # -- every tick -----------------------------------------------------------------
    gc.collect()
    gc.disable()              # a real-time loop does not want the collector mid-tick
    worst_margin, times = math.inf, []
    try:
        for i in range(args.ticks):
            t = i / 1000.0
            # the wrench the object controller asks for: weight + a swaying force
            w = np.array([0.5 * math.sin(2 * t), 0.3 * math.cos(3 * t), 1.0,
                          0.02 * math.sin(t), 0.0, 0.01])
            try:
                sol = alloc.solve(grasp.G, w)
            except InfeasibleWrench as e:
                # y . w > sup y . G x: no admissible forces produce w; back off along y
                print(f"tick {i}: infeasible, certificate {np.round(e.certificate, 3)}, "
                      f"contacts {e.contacts}")
                continue
            except SolverError as e:
                print(f"tick {i}: solver failed ({e.status}); hold the previous forces")
                continue
            x = sol.x                             # (12,) contact forces, contact frames
            worst_margin = min(worst_margin, sol.min_margin)
            times.append(sol.total_time)
    finally:
        gc.enable()
    us = np.array(times) * 1e6
    print(f"{len(times)} ticks with {args.backend}: median {np.median(us):.1f} us, "
          f"p99 {np.percentile(us, 99):.1f} us; smallest cone margin {worst_margin:.3f} N; "
          f"last x = {np.round(x, 3).tolist()}")


if __name__ == "__main__":
    main()
