"""Benchmark of gforce.sim: the §5.3.3 planar system under Theorem 5.1 (analytic
allocation) tracking the thesis' circle, the controller at 1 kHz, against the
same closed loop integrated by scipy's ``solve_ivp`` (RK45, rtol 1e-8) on the
same equations (the plant's accelerations, the pose as ``(x, y, alpha)``), one
``solve_ivp`` call per control period with the torques held -- the
straightforward way to write it.

Run from the repository root: ``python -m bench.sim [--seconds 10] [--repeat 3]``
(or ``invoke bench --only sim``).  The issue's target: 10 s simulated in at
most 2 s of wall time.  Prints the median wall time of ``--repeat`` runs of
each, the ratio, and how far the two final states are apart.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gforce import lie
from gforce.control import CoordinatedController, Gains, HandObjectSystem, thesis_circle
from gforce.control.state import HandObjectState
from gforce.sim import simulate
from gforce.sim.plant import Plant, PlantState

__all__ = ["main", "peer_solve_ivp"]

TARGET = 2.0          # s of wall time for 10 s simulated
CONTROL_DT = 1e-3


def _setup():
    system = HandObjectSystem.two_finger_planar()
    traj = thesis_circle(0.1, 2.0 * np.sin(np.pi / 4) - 0.1, 0.1)
    gains = Gains.from_damping(4.0, 1.0, d=3)
    pose0 = traj.at(0.0)[0].copy()
    pose0[0, 3] += 0.05
    s0 = system.initial_state(pose0=pose0)
    return system, traj, gains, s0


def peer_solve_ivp(system, controller, s0, t_final: float) -> np.ndarray:
    """The same closed loop with ``scipy.integrate.solve_ivp``; returns the final
    state ``(q, dq, x, y, alpha, V)``."""
    from scipy.integrate import solve_ivp

    plant = Plant.from_system(system, s0)
    m = plant.m

    def unpack(y):
        g = lie.transform(lie.rot_z(y[2 * m + 2]), [y[2 * m], y[2 * m + 1], 0.0])
        return PlantState(y[:m], y[m:2 * m], g, y[2 * m + 3:])

    def rhs(t, y, tau):
        st = unpack(y)
        acc = plant.accelerations(st, tau)
        R = st.g[:2, :2]
        return np.concatenate([st.dq, acc.ddq, R @ st.V[:2], st.V[2:], acc.dV])

    y = np.concatenate([s0.q, s0.dq, s0.pose[:2, 3], [np.arctan2(s0.pose[1, 0], s0.pose[0, 0])],
                        s0.twist])
    controller.reset()
    ticks = round(t_final / CONTROL_DT)
    for j in range(ticks):
        t = j * CONTROL_DT
        st = unpack(y)
        tau = controller(t, HandObjectState(st.q, st.dq, st.g, st.V, t))
        sol = solve_ivp(rhs, (t, t + CONTROL_DT), y, args=(tau,), rtol=1e-8, atol=1e-10)
        y = sol.y[:, -1]
    return y


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated time, s")
    ap.add_argument("--repeat", type=int, default=3, help="runs of each (median reported)")
    ap.add_argument("--method", default="rk4", help="gforce.sim integration method")
    args = ap.parse_args(argv)
    system, traj, gains, s0 = _setup()
    ctl = CoordinatedController(system, traj, gains, allocation="analytic", squeeze=10.0)
    ours, peer = [], []
    res = y_peer = None
    for _ in range(args.repeat):
        w0 = time.perf_counter()
        res = simulate(system, ctl, traj, args.seconds, CONTROL_DT, method=args.method, state0=s0,
                       measure_forces=False, record_energy=False, check=False)
        ours.append(time.perf_counter() - w0)
        w0 = time.perf_counter()
        y_peer = peer_solve_ivp(system, ctl, s0, args.seconds)
        peer.append(time.perf_counter() - w0)
    ctl_time = float(np.sum(res.controller_time))
    m = system.m
    gap = max(float(np.abs(res.q[-1] - y_peer[:m]).max()),
              float(np.abs(res.pose[-1][:2, 3] - y_peer[2 * m:2 * m + 2]).max()))
    o, p = float(np.median(ours)), float(np.median(peer))
    print(f"\n== gforce.sim: {args.seconds:g} s of the planar system, controller at 1 kHz")
    print(f"{'runner':<44}{'wall s (median)':>16}{'per tick us':>14}")
    n = round(args.seconds / CONTROL_DT)
    print(f"{'gforce.sim simulate (' + args.method + ', dt 1 ms)':<44}{o:16.3f}{o / n * 1e6:14.1f}")
    print(f"{'  of which the controller':<44}{ctl_time:16.3f}{ctl_time / n * 1e6:14.1f}")
    print(f"{'scipy solve_ivp RK45 per period (peer)':<44}{p:16.3f}{p / n * 1e6:14.1f}")
    print(f"speed-up over the peer: {p / o:.3g}x; final states differ by {gap:.2e} (m, rad)")
    scaled = o * 10.0 / args.seconds
    verdict = "meets" if scaled <= TARGET else "misses"
    print(f"target: 10 s simulated in <= {TARGET:g} s wall; this run scales to {scaled:.2f} s "
          f"({verdict} it)")


if __name__ == "__main__":
    main()
