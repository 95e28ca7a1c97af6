"""Rolling-contact benchmarks: the Chow rank test, Algorithm 4.3 and the general
planner against scipy's boundary-value solver on the same problems.

    python -m bench.rolling            # all rows
    python -m bench.rolling --quick    # fewer repetitions

Rows (median and p99 per operation, ratio to the peer in the same run):

* rank test (Algorithm 4.2, depth 3) at one point, exact brackets from Taylor
  jets, against the same five brackets by nested central differences of
  gforce.contact's Montana equations (the way without derivatives);
* an Algorithm 4.3 plan for a sphere on a plane (random start and target), and
  the integration of eq. 4.18 that checks it;
* the general planner (Fourier controls + Levenberg-Marquardt) to a random
  reachable target of an ellipsoid rolling on a plane, against
  ``scipy.integrate.solve_bvp`` on the minimum-energy two-point problem
  (Pontryagin: ``w = X^T lambda``) with the same start and target;
* rolling in the hand (the plant's NumPy path, :mod:`gforce.sim.rolling`): one
  evaluation of the rolling plant (the planar hand of §5.3.3 with 0.2 m balls at
  its fingertips) against the fixed-contact plant of the same hand (NumPy and
  compiled kernel), and 1 s of Theorem 5.3 (analytic allocation, control at
  500 Hz) against 1 s of Theorem 5.1 on the fixed-contact hand, both with
  :func:`gforce.sim.simulate`.
"""

from __future__ import annotations

import argparse
import math
import time
import warnings

import numpy as np
from scipy.integrate import solve_bvp

from bench.harness import Timing, measure, print_table
from gforce.contact import ContactCoordinates, rolling_rates
from gforce.errors import GforceError
from gforce.rolling import RollingPair
from gforce.rolling import jets as jt
from gforce.rolling.planner import plan_rolling
from gforce.rolling.sphere_plane import plan_sphere_on_plane
from gforce.surfaces import Ellipsoid, Plane, Sphere


def fd_brackets(pair: RollingPair, x: np.ndarray) -> np.ndarray:
    """X1..X5 by nested central differences of gforce.contact (the peer)."""
    def field(i):
        w = [1.0, 0.0] if i == 0 else [0.0, 1.0]
        return lambda y: rolling_rates(pair.surface1, pair.surface2,
                                       ContactCoordinates.from_vector(y), w).as_vector()

    def br(F, G, h):
        return lambda y: ((G(y + h * F(y)) - G(y - h * F(y)))
                          - (F(y + h * G(y)) - F(y - h * G(y)))) / (2 * h)

    X1, X2 = field(0), field(1)
    X3 = br(X1, X2, 1e-4)
    return np.column_stack([X1(x), X2(x), X3(x), br(X1, X3, 1e-3)(x), br(X2, X3, 1e-3)(x)])


def timed(fn, n: int) -> tuple[list[float], list]:
    out, ts = [], []
    for _ in range(n):
        t0 = time.perf_counter()
        out.append(fn())
        ts.append(time.perf_counter() - t0)
    return ts, out


def as_timing(name: str, ts: list[float]) -> Timing:
    a = np.asarray(ts)
    return Timing(name, float(np.median(a)), float(np.percentile(a, 99)), a.size)


def bvp_plan(pair: RollingPair, x0: np.ndarray, xf: np.ndarray, T: float = 1.0):
    """Minimum-energy rolling by solve_bvp: y = (p, lambda) (10,), w = X^T lambda."""
    ctx = pair._base(x0)[1]

    def fun(t, y):
        P = y[:5].T  # (m, 5)
        L = y[5:].T
        Xj = pair.fields_jet(jt.variables(P, 1), ctx)  # (m, 5, 2) order-1 jets
        X = Xj.value
        dX = Xj.c[..., 1:6]  # (m, 5, 2, 5): d X_ij / d p_k
        w = np.einsum("mij,mi->mj", X, L)
        dp = np.einsum("mij,mj->mi", X, w)
        dl = -np.einsum("mijk,mi,mj->mk", dX, L, w)
        return np.vstack([dp.T, dl.T])

    def bc(ya, yb):
        r = np.r_[ya[:5] - x0, yb[:5] - xf]
        return r

    t = np.linspace(0.0, T, 11)
    y = np.zeros((10, t.size))
    y[:5] = x0[:, None] + (xf - x0)[:, None] * t[None, :] / T
    y[5:] = 0.1
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sol = solve_bvp(fun, bc, t, y, tol=1e-8, max_nodes=2000)
    except GforceError:  # the Newton iterates left the charts / hit a singularity
        return None, math.inf
    if not sol.success:
        return sol, math.inf

    def w(tt):
        yy = sol.sol(tt)
        X = pair.fields_batch(yy[:5][None, :], ctx)[0]
        return X.T @ yy[5:]

    try:
        tr = pair.integrate(x0, w, (0.0, T))
    except GforceError:
        return sol, math.inf
    return sol, float(np.linalg.norm(tr.final.as_vector() - xf))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    rng = np.random.default_rng(0)

    # -- rank test --------------------------------------------------------------
    rows = []
    for name, pair in (("ball on ball rho=2", RollingPair(Sphere(1.0), Sphere(2.0))),
                       ("ellipsoid on plane", RollingPair(Ellipsoid(1.0, 0.8, 0.6), Plane()))):
        x = np.array([0.2, 0.1, 0.3, -0.4, 0.7])
        pair.accessibility(x)  # the first call builds the jet tables
        ours = measure(f"rank test, {name}", lambda p=pair, x=x: p.accessibility(x),
                       n=50 if args.quick else 200, warmup=5)
        peer = measure("nested central differences", lambda p=pair, x=x: fd_brackets(p, x),
                       n=20 if args.quick else 50, warmup=2)
        err = np.abs(pair.brackets(x, [1, 2, (1, 2), (1, (1, 2)), (2, (1, 2))])
                     - fd_brackets(pair, x)).max()
        rows.append((ours, peer))
        print(f"{name}: |jets - central differences| = {err:.1e} (difference error)")
    print_table("Chow rank test (Algorithm 4.2, depth 3)", rows)

    # -- Algorithm 4.3 ------------------------------------------------------------
    def rand_p():
        u = np.array([rng.uniform(-1.3, 1.3), rng.uniform(-3, 3)])
        return ContactCoordinates(u, rng.uniform(-2, 2, 2), rng.uniform(-3, 3))

    pairs = [(rand_p(), rand_p()) for _ in range(30 if args.quick else 100)]
    it = iter(pairs * 3)
    plan_sphere_on_plane(*pairs[0])
    ts, plans = timed(lambda: plan_sphere_on_plane(*next(it)), len(pairs))
    t_plan = as_timing("Algorithm 4.3 plan", ts)
    nv = 3 if args.quick else 8
    tv, errs = [], []
    for p in plans[:nv]:
        t0 = time.perf_counter()
        errs.append(p.error)
        tv.append(time.perf_counter() - t0)
    t_ver = as_timing("its eq. 4.18 integration", tv)
    print_table("Algorithm 4.3, sphere on plane", [(t_plan, None), (t_ver, None)])
    print(f"integrated endpoint error: max {max(errs):.1e} over {nv} plans (limit 1e-6)")

    # -- general planner vs solve_bvp ------------------------------------------------
    pair = RollingPair(Ellipsoid(1.0, 0.8, 0.6), Plane())
    n = 3 if args.quick else 6
    ours_t, peer_t, ours_ok, peer_ok = [], [], 0, 0
    for _ in range(n):
        x0 = np.r_[rng.uniform(-0.5, 0.5, 4), rng.uniform(-1, 1)]
        xf = x0 + np.r_[rng.uniform(-0.3, 0.3, 4), rng.uniform(-0.5, 0.5)]
        t0 = time.perf_counter()
        try:
            plan = plan_rolling(pair, x0, xf)
            ours_ok += plan.error < 1e-8
        except Exception as e:  # noqa: BLE001 - a benchmark records failures
            print("planner failed:", type(e).__name__)
        ours_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        _, err = bvp_plan(pair, x0, xf)
        peer_t.append(time.perf_counter() - t0)
        peer_ok += err < 1e-6
    print_table("General planner, ellipsoid on plane, random reachable targets",
                [(as_timing("plan_rolling", ours_t), as_timing("scipy solve_bvp (PMP)", peer_t))])
    print(f"reached: plan_rolling {ours_ok}/{n} (error < 1e-8), "
          f"solve_bvp {peer_ok}/{n} (endpoint error < 1e-6 after integration)")
    hand_rows(args.quick)


def hand_rows(quick: bool) -> None:
    """Rolling in the hand: the plant and whole closed-loop runs (see the module doc)."""
    from gforce.control import (
        CoordinatedController,
        Gains,
        HandObjectSystem,
        MinimumJerkPath,
        PlanarTrajectory,
    )
    from gforce.sim import simulate
    from gforce.sim.plant import Plant
    from gforce.sim.rolling import RollingPlant

    rolling = HandObjectSystem.two_finger_planar(tip_radius=0.2)
    fixed = HandObjectSystem.two_finger_planar()
    tau = np.array([0.3, -0.2, 0.1, 0.25])
    rows = []
    s0 = rolling.initial_state()
    rp = RollingPlant.from_system(rolling, s0)
    rs = rp.state(s0.q, s0.dq, s0.pose, s0.twist, s0.contact_coords)
    ours = measure("rolling plant evaluation (NumPy)", lambda: rp.rates(rs, tau),
                   n=200 if quick else 1000)
    f0 = fixed.initial_state()
    for compiled, name in ((False, "fixed-contact plant (NumPy)"),
                           (True, "fixed-contact plant (kernel)")):
        fp = Plant.from_system(fixed, f0, compiled=compiled)
        fs = fp.state(f0.q, f0.dq, f0.pose, f0.twist)
        rows.append((ours, measure(name, lambda fp=fp, fs=fs: fp.accelerations(fs, tau),
                                   n=200 if quick else 1000)))
    print_table("Rolling in the hand: one plant evaluation (planar two-finger hand)", rows)

    gains = Gains.from_damping(4.0, 1.0, d=3)
    runs = []
    for name, system, law in (("thm5.3, rolling balls (NumPy plant)", rolling, "thm5.3"),
                              ("thm5.1, fixed contacts (kernel)", fixed, "thm5.1")):
        y0 = system.obj.pose[1, 3]
        traj = PlanarTrajectory(MinimumJerkPath([0.02, y0 + 0.03, 0.0],
                                                [0.06, y0 + 0.06, 0.25], 1.0))
        opts = {"delta": 8.0} if law == "thm5.3" else {}
        ts = []
        for _ in range(1 if quick else 3):
            ctl = CoordinatedController(system, traj, gains, law=law, squeeze=10.0, **opts)
            t0 = time.perf_counter()
            res = simulate(system, ctl, traj, 1.0, 2e-3, record_energy=False, check=False)
            ts.append(time.perf_counter() - t0)
            assert res.status == "completed", res.status
        runs.append((name, float(np.median(ts)), float(np.median(ts)) / res.t.size * 1e6))
    print("\n== Rolling in the hand: 1 s simulated, control at 500 Hz (median of "
          f"{1 if quick else 3})")
    print(f"{'run':<42}{'wall s':>10}{'per tick us':>14}")
    for name, wall, tick in runs:
        print(f"{name:<42}{wall:10.3f}{tick:14.1f}")
    print(f"rolling / fixed: {runs[0][1] / runs[1][1]:.3g}x the wall time")


if __name__ == "__main__":
    main()
