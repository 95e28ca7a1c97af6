"""Benchmark of gforce.sim: 10 s of the §5.3.3 planar system under Theorem 5.1 (analytic
allocation, 10 N squeeze) tracking the thesis' circle from an initial error, the
controller at 1 kHz, against the same closed loop integrated by scipy's ``solve_ivp``.

* **ours**: :func:`gforce.sim.simulate`, RK4 (RKMK on SE(3)) with a 1 ms step, the
  compiled plant kernel (:mod:`gforce.sim.kernel`), everything recorded except the
  energy;
* **peer**: ``solve_ivp`` (RK45, rtol 1e-8, atol 1e-10) on the same equations (the
  plant's accelerations, the pose as ``(x, y, alpha)``), one call per control period
  with the torques held -- the straightforward way to write it -- twice: on the
  compiled accelerations (the same evaluation cost as ours: what the integrator
  and loop cost) and on the NumPy plant (the chains' own methods: what a plain
  NumPy stack costs; one run, ``--numpy-seconds`` of it, scaled to the run length).

Both start from the same state ``s0`` and are driven by the same controller
(reset before each run); the final states must agree (printed, m and rad).
Per-operation rows (median and p99, :mod:`bench.harness`): one plant evaluation
and one RK4 step, compiled kernel against the NumPy plant.

Run from the repository root: ``python -m bench.sim [--seconds 10] [--repeat 3]``
(or ``invoke bench --only sim``).  The issue's target: 10 s simulated in at
most 2 s of wall time.  Whole runs are interleaved (ours, peer, ours, ...) and
the medians reported; the machine is shared, so run it a few times.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bench.harness import measure, print_table
from gforce import lie
from gforce.control import CoordinatedController, Gains, HandObjectSystem, thesis_circle
from gforce.control.state import HandObjectState
from gforce.sim import simulate
from gforce.sim.integrator import rkmk_step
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


def peer_solve_ivp(system, controller, s0, t_final: float, compiled: bool) -> np.ndarray:
    """The same closed loop with ``scipy.integrate.solve_ivp``; returns the final
    state ``(q, dq, x, y, alpha, V)``."""
    from scipy.integrate import solve_ivp

    plant = Plant.from_system(system, s0, compiled=compiled)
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
    for j in range(round(t_final / CONTROL_DT)):
        t = j * CONTROL_DT
        st = unpack(y)
        tau = controller(t, HandObjectState(st.q, st.dq, st.g, st.V, t))
        sol = solve_ivp(rhs, (t, t + CONTROL_DT), y, args=(tau,), rtol=1e-8, atol=1e-10)
        y = sol.y[:, -1]
    return y


def _final_gap(res, y: np.ndarray, m: int) -> float:
    """Largest difference of the final joints, position and angle (m, rad)."""
    g = res.pose[-1]
    ours = np.concatenate([res.q[-1], g[:2, 3], [np.arctan2(g[1, 0], g[0, 0])]])
    return float(np.abs(ours - np.concatenate([y[:m], y[2 * m:2 * m + 3]])).max())


def _operation_rows(system, s0) -> list:
    """One plant evaluation and one RK4 step: the kernel against the NumPy plant."""
    rows = []
    tau = np.array([0.3, -0.2, 0.1, 0.25])
    fast = Plant.from_system(system, s0, compiled=True)
    slow = Plant.from_system(system, s0, compiled=False)
    s = slow.state(s0.q, s0.dq, s0.pose, s0.twist)
    kr = fast.kernel
    kr.q[:], kr.dq[:], kr.g[:], kr.V[:] = s.q, s.dq, s.g, s.V
    kr.tau[:] = tau
    y0 = kr.y.copy()
    rows.append((measure("plant evaluation (kernel)", kr.evaluate, n=20000),
                 measure("plant evaluation (NumPy)", lambda: slow.accelerations(s, tau), n=500)))

    def kernel_step():
        kr.y[:] = y0
        kr.step("rk4", CONTROL_DT)

    def f(t, y):
        st = PlantState(*y)
        acc = slow.accelerations(st, tau)
        return st.dq, acc.ddq, st.V, acc.dV

    rows.append((measure("RK4 step (kernel)", kernel_step, n=20000),
                 measure("RK4 step (NumPy plant)",
                         lambda: rkmk_step(f, 0.0, (s.q, s.dq, s.g, s.V), CONTROL_DT), n=200)))
    return rows


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated time, s")
    ap.add_argument("--repeat", type=int, default=3, help="runs of each (median reported)")
    ap.add_argument("--numpy-seconds", type=float, default=1.0,
                    help="simulated time of the NumPy-plant peer's single run, s")
    args = ap.parse_args(argv)
    system, traj, gains, s0 = _setup()
    ctl = CoordinatedController(system, traj, gains, allocation="analytic", squeeze=10.0)
    m = system.m
    ours, peer, ctl_times, gaps = [], [], [], []
    for _ in range(args.repeat):
        w0 = time.perf_counter()
        res = simulate(system, ctl, traj, args.seconds, CONTROL_DT, state0=s0,
                       measure_forces=False, record_energy=False, check=False)
        ours.append(time.perf_counter() - w0)
        assert res.config["compiled"], "the benchmark needs a C compiler (the plant kernel)"
        ctl_times.append(float(np.sum(res.controller_time)))
        w0 = time.perf_counter()
        y_peer = peer_solve_ivp(system, ctl, s0, args.seconds, compiled=True)
        peer.append(time.perf_counter() - w0)
        gaps.append(_final_gap(res, y_peer, m))
    res_np = simulate(system, ctl, traj, args.numpy_seconds, CONTROL_DT, state0=s0,
                      measure_forces=False, record_energy=False, check=False)
    w0 = time.perf_counter()
    y_np = peer_solve_ivp(system, ctl, s0, args.numpy_seconds, compiled=False)
    numpy_peer = (time.perf_counter() - w0) * args.seconds / args.numpy_seconds
    gap_np = _final_gap(res_np, y_np, m)

    print_table("gforce.sim: plant kernel against the NumPy plant (planar §5.3.3 system)",
                _operation_rows(system, s0))
    o, p, c = float(np.median(ours)), float(np.median(peer)), float(np.median(ctl_times))
    n = round(args.seconds / CONTROL_DT)
    print(f"\n== gforce.sim: {args.seconds:g} s of the planar system, controller at 1 kHz "
          f"(median of {args.repeat})")
    print(f"{'runner':<52}{'wall s':>10}{'per tick us':>14}{'speed-up':>10}")
    print(f"{'gforce.sim simulate (RK4, dt 1 ms, kernel)':<52}{o:10.3f}{o / n * 1e6:14.1f}")
    print(f"{'  of which the controller':<52}{c:10.3f}{c / n * 1e6:14.1f}")
    print(f"{'peer: solve_ivp RK45 per period, kernel accelerations':<52}{p:10.3f}"
          f"{p / n * 1e6:14.1f}{p / o:9.3g}x")
    print(f"{'peer: solve_ivp RK45 per period, NumPy plant (scaled)':<52}{numpy_peer:10.3f}"
          f"{numpy_peer / n * 1e6:14.1f}{numpy_peer / o:9.3g}x")
    print(f"final states, ours against the peer (m, rad): {max(gaps):.2e} over {args.seconds:g} s "
          f"(kernel peer), {gap_np:.2e} over {args.numpy_seconds:g} s (NumPy peer)")
    scaled = o * 10.0 / args.seconds
    verdict = "meets" if scaled <= TARGET else "misses"
    print(f"target: 10 s simulated in <= {TARGET:g} s wall; this run scales to {scaled:.2f} s "
          f"({verdict} it)")


if __name__ == "__main__":
    main()
