"""Benchmark of gforce.quality: certified mu_w, vectorised closed forms, epsilon metric.

Run from the repository root: ``python -m bench.quality`` (or ``invoke bench --only quality``).

* certified ``mu_w`` (eq. 4.11 with the friction cones, rtol = 1e-2) on the symmetric
  spatial grasps with second-order cones -- three point fingers at 120 deg on a sphere's
  equator (mu 0.5), four soft fingers at 90 deg (mu 0.5, gamma 0.1), and both 0.2 below
  the equator -- with the unit and an anisotropic task (target: median <= 200 ms; the
  inner polytope alone took 5-40 s there); then on 4-contact random spatial grasps with
  friction.  The peer is the brute force a user would write without it -- CVXPY
  ray-shooting SOCPs over 200 sampled task directions (parametrised, built once), which
  gives no lower bound at all.  Medians and p99 over every call of three rounds;
* certified ``mu_w`` on the four-soft-finger URDF hand's grasp of
  ``problems/four_finger_urdf.yaml`` (asymmetric: no proven symmetry; 24 force variables,
  soft-finger cones with gamma 0.005, an anisotropic task) and on that hand at jittered
  joint angles (target: <= 1 s at rtol 1e-2), against the previous path -- the inner
  polytope alone after the global SDP, ~60 s on the file's grasp -- in the same run;
* certified ``mu_w`` on the 18-contact frictionless cube grasp (symmetric, polyhedral
  cones; before the SDP lower bound: no rtol = 1e-2 bracket after 800 support evaluations
  and 48 s);
* the vectorised closed forms ``mu_t`` (eq. 4.12) and ``mu_w`` (eq. 4.13) over 10^5
  four-contact spatial grasps with a hand Jacobian of four 3-joint fingers (block-diagonal
  12 x 12, eq. 3.48) (target: >= 5 x 10^5 grasps/s, median of five runs), and with a
  dense 12 x 12 ``J_h``; the peer is the per-grasp NumPy formula;
* the batched extreme-eigenvalue kernels of those closed forms against NumPy's batched
  ``np.linalg.eigvalsh`` in the same run: Householder tridiagonalisation and Laguerre's
  iteration (batch-last) on 10^5 6 x 6 and 4 x 10^5 3 x 3 symmetric matrices, the
  trigonometric 3 x 3 solution of the finger blocks, and the closed-form rate with
  either kernel;
* the Ferrari–Canny L1 epsilon metric with exact cones (certified, rtol = 1e-3) against
  the qhull pyramid version (GraspIt!/Dex-Net style) with 4, 8 and 16 edges, in the same
  run: time and the pyramid's relative error.
"""

from __future__ import annotations

import time
from pathlib import Path

import cvxpy as cp
import numpy as np

from bench.harness import Timing, measure, measure_sequence, print_table
from gforce.grasp import Grasp
from gforce.quality import TaskEllipsoid, epsilon, mu_w, performance_measure_batch
from gforce.quality.bracket import _bracket
from gforce.quality.reachable import _ReachableSet

__all__ = ["grasps_4_spatial", "hand_grasps", "ring_grasp", "main"]

TARGET_MU_W = 0.200          # s, median
TARGET_RATE = 5e5            # grasps per second


def grasps_4_spatial(n: int, seed: int = 0, mu: float = 0.5) -> list[Grasp]:
    """``n`` force-closure grasps with 4 point contacts with friction on a unit sphere."""
    rng = np.random.default_rng(seed)
    out: list[Grasp] = []
    while len(out) < n:
        P = rng.normal(size=(4, 3))
        P /= np.linalg.norm(P, axis=1, keepdims=True)
        g = Grasp.from_contacts(P, P, "point", mu=mu)
        if g.is_force_closure():
            out.append(g)
    return out


def ring_grasp(k: int, model: str, z: float = 0.0, **params: float) -> Grasp:
    """``k`` contacts at equal angles on the unit sphere at height ``z``, radial normals."""
    th = 2 * np.pi * np.arange(k) / k
    P = np.column_stack([np.cos(th), np.sin(th), np.full(k, z)])
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    return Grasp.from_contacts(P, P, model, **params)


def _ray_peer(g: Grasp, task: TaskEllipsoid, n_dirs: int = 200):
    x = cp.Variable(g.n)
    t = cp.Variable()
    u = cp.Parameter(6)
    cons = [g.G @ x == task.centre + t * (task.A @ u), cp.norm(x) <= 1]
    o = g.offsets
    for i, c in enumerate(g.cones):
        xi = x[o[i]:o[i + 1]]
        if c.dim == 3:                                   # point contact with friction
            cons.append(cp.norm(xi[:2]) <= c.mu * xi[2])
        else:                                            # elliptic soft finger
            cons.append(cp.norm(cp.hstack([xi[:2] / c.mu, xi[3:] / c.gamma])) <= xi[2])
    prob = cp.Problem(cp.Maximize(t), cons)
    U = np.random.default_rng(1).normal(size=(n_dirs, 6))
    U /= np.linalg.norm(U, axis=1, keepdims=True)

    def run() -> float:
        best = np.inf
        for ui in U:
            u.value = ui
            prob.solve(solver=cp.CLARABEL)
            best = min(best, float(t.value))
        return best
    return run


def bench_mu_w() -> None:
    grasps = grasps_4_spatial(40)
    task = TaskEllipsoid.from_axes(np.eye(6), [1.0, 1.0, 2.0, 0.3, 0.3, 0.2], space="wrench")
    res = []

    def ours(i: int) -> None:
        res.append(mu_w(grasps[i % len(grasps)], task, with_cones=True, rtol=1e-2))

    t_ours = measure_sequence("certified mu_w (rtol 1e-2)", ours, n=len(grasps), warmup=3)
    peers = [_ray_peer(grasps[i], task) for i in range(3)]
    t_peer = measure_sequence("CVXPY 200 rays (no bound)", lambda i: peers[i % 3](), n=3,
                              warmup=0)
    print_table("certified mu_w, 4 point contacts with friction (spatial)", [(t_ours, t_peer)])
    gaps = [(r.upper - r.lower) / r.upper for r in res[-len(grasps):]]
    evals = [r.n_solves for r in res[-len(grasps):]]
    print(f"   median {t_ours.median * 1e3:.1f} ms (target <= {TARGET_MU_W * 1e3:.0f} ms): "
          f"{'PASS' if t_ours.median <= TARGET_MU_W else 'FAIL'};  max relative gap "
          f"{max(gaps):.2e};  support evaluations median {int(np.median(evals))}, "
          f"max {max(evals)}")
    brute = peers[0]()
    r0 = mu_w(grasps[0], task, with_cones=True, rtol=1e-2)
    print(f"   grasp 0: bracket [{r0.lower:.5f}, {r0.upper:.5f}], 200-ray brute force "
          f"{brute:.5f} (an upper estimate only)")


def bench_mu_w_symmetric(rounds: int = 3, calls: int = 8) -> None:
    """The symmetric spatial grasps with second-order cones (the hard cases)."""
    unit = TaskEllipsoid(np.eye(6), space="wrench")
    aniso = TaskEllipsoid.from_axes(np.eye(6), [1.0, 1.0, 2.0, 0.3, 0.3, 0.2], space="wrench")
    cases = [("3 point, 120 deg, equator", ring_grasp(3, "point", mu=0.5)),
             ("4 soft, 90 deg, equator", ring_grasp(4, "soft", mu=0.5, gamma=0.1)),
             ("3 point, 0.2 below", ring_grasp(3, "point", z=-0.2, mu=0.5)),
             ("4 soft, 0.2 below", ring_grasp(4, "soft", z=-0.2, mu=0.5, gamma=0.1))]
    rows = []
    notes = []
    for name, g in cases:
        for tname, task in (("unit", unit), ("aniso", aniso)):
            times, cpus, res = [], [], []
            for _ in range(rounds):
                mu_w(g, task, with_cones=True, rtol=1e-2)          # warm
                for _ in range(calls):
                    t0, c0 = time.perf_counter(), time.process_time()
                    res.append(mu_w(g, task, with_cones=True, rtol=1e-2))
                    times.append(time.perf_counter() - t0)
                    cpus.append(time.process_time() - c0)
            ours = Timing(f"{name}, {tname}", float(np.median(times)),
                          float(np.percentile(times, 99)), len(times))
            peer_run = _ray_peer(g, task)
            t0 = time.perf_counter()
            brute = peer_run()
            peer = Timing("CVXPY 200 rays (no bound)", time.perf_counter() - t0,
                          time.perf_counter() - t0, 1)
            rows.append((ours, peer))
            r = res[-1]
            notes.append(f"   {name}, {tname}: median {ours.median * 1e3:.0f} ms "
                         f"({'PASS' if ours.median <= TARGET_MU_W else 'FAIL'}; CPU time "
                         f"{float(np.median(cpus)) * 1e3:.0f} ms);  bracket "
                         f"[{r.lower:.5f}, {r.upper:.5f}], gap "
                         f"{max((b.upper - b.lower) / b.upper for b in res):.1e}, hull "
                         f"{'none' if all(b.n_facets == 0 for b in res) else 'used'};  "
                         f"200 rays {brute:.5f}")
    print_table("certified mu_w (rtol 1e-2), symmetric grasps with second-order cones",
                rows)
    for line in notes:
        print(line)


HAND_PROBLEM = Path(__file__).resolve().parents[1] / "problems" / "four_finger_urdf.yaml"


def hand_grasps(n: int, seed: int = 0, spread: float = 0.08
                ) -> list[tuple[Grasp, TaskEllipsoid]]:
    """The four-soft-finger URDF hand's grasp of ``problems/four_finger_urdf.yaml`` (first)
    and ``n - 1`` more at joint angles jittered by ``spread`` rad (those within the URDF
    limits): 16 joints, 24 force variables, elliptic soft fingers (gamma 0.005) and the
    file's anisotropic wrench task."""
    from gforce.spec.issues import SpecErrors
    from gforce.spec.jobs import load_problem

    base = load_problem(str(HAND_PROBLEM)).jobs[0]
    q0 = np.asarray(base.problem.configuration.q, dtype=float)
    rng = np.random.default_rng(seed)
    out = []
    m = base.build()
    out.append((m.grasp, m.tasks["wrench"]))
    while len(out) < n:
        q = q0 + spread * rng.normal(size=q0.size)
        try:
            job = load_problem(str(HAND_PROBLEM),
                               overrides={"configuration.q": [float(x) for x in q]}).jobs[0]
        except SpecErrors:                       # outside the joint limits
            continue
        m = job.build()
        out.append((m.grasp, m.tasks["wrench"]))
    return out


def _previous_path(g: Grasp, task: TaskEllipsoid) -> float:
    """Seconds of the certified bracket without the cell stage (the inner polytope alone
    after the global SDP: the path before it), at rtol 1e-2."""
    W = _ReachableSet(g, "l2")
    u = task.unit
    t0 = time.perf_counter()
    _bracket(W, u.A, u.centre, 1e-2, 10 ** 6, "mu_w", None, False)
    return time.perf_counter() - t0


def bench_mu_w_hand(rounds: int = 3, n: int = 12, n_previous: int = 4) -> None:
    """Certified mu_w on the URDF hand's (asymmetric) grasps: the cell stage against the
    previous path in the same run (once per grasp: it takes seconds to a minute)."""
    cases = hand_grasps(n)
    rows = []
    times: list[list[float]] = [[] for _ in cases]
    cpus: list[list[float]] = [[] for _ in cases]
    res = []
    mu_w(*cases[0], with_cones=True, rtol=1e-2)          # warm: imports, kernel builds
    for _ in range(rounds):
        for i, (g, task) in enumerate(cases):
            t0, c0 = time.perf_counter(), time.process_time()
            res.append(mu_w(g, task, with_cones=True, rtol=1e-2))
            times[i].append(time.perf_counter() - t0)
            cpus[i].append(time.process_time() - c0)
    prev = [_previous_path(g, task) for g, task in cases[:n_previous]]
    first = Timing("URDF hand grasp (the file's q)", float(np.median(times[0])),
                   float(np.max(times[0])), rounds)
    rows.append((first, Timing("previous path (1 call)", prev[0], prev[0], 1)))
    med = [float(np.median(t)) for t in times]
    allt = [x for t in times for x in t]
    jit = Timing(f"{n} hand grasps (file's + jittered)", float(np.median(allt)),
                 float(np.percentile(allt, 99)), len(allt))
    pm = [med[i] for i in range(len(prev))]
    rows.append((jit, Timing(f"previous path, first {len(prev)}", float(np.median(prev)),
                             float(np.max(prev)), len(prev))))
    print_table("certified mu_w (rtol 1e-2), four soft fingers of a URDF hand (asymmetric)",
                rows)
    gaps = max((r.upper - r.lower) / r.upper for r in res)
    ups = ", ".join(f"{p / m:.2g}x" for p, m in zip(prev, pm, strict=True))
    print(f"   the file's grasp: median {first.median * 1e3:.0f} ms (CPU "
          f"{float(np.median(cpus[0])) * 1e3:.0f} ms; target <= 1000 ms: "
          f"{'PASS' if first.median <= 1.0 else 'FAIL'}), previous path {prev[0]:.1f} s;  "
          f"bracket [{res[0].lower:.5f}, {res[0].upper:.5f}]")
    print(f"   jittered grasps: median {jit.median * 1e3:.0f} ms, max "
          f"{max(allt) * 1e3:.0f} ms (CPU median "
          f"{float(np.median([x for c in cpus for x in c])) * 1e3:.0f} ms);  per-grasp "
          f"speed-up over the previous path {ups};"
          f"  max relative gap {gaps:.1e};  inner polytope facets max "
          f"{max(r.n_facets for r in res)}")


def cube_frictionless_18() -> Grasp:
    """18 frictionless contacts, three per face of the cube [-1, 1]^3 (symmetric, polyhedral
    cones): the inscribed ball touches ``W'`` along the whole 2-sphere of pure moments."""
    E = np.eye(3)
    faces = np.vstack([E, -E])
    P = np.vstack([faces, faces + 0.3 * np.roll(faces, 1, axis=1),
                   faces - 0.3 * np.roll(faces, 1, axis=1)])
    return Grasp.from_contacts(P, np.vstack([faces] * 3), "frictionless")


def bench_mu_w_cube() -> None:
    g = cube_frictionless_18()
    tasks = [TaskEllipsoid(np.eye(6), space="wrench"),
             TaskEllipsoid.from_axes(np.eye(6), [1.0, 1.0, 2.0, 0.3, 0.3, 0.2], space="wrench")]
    res = []

    def ours(i: int) -> None:
        res.append(mu_w(g, tasks[i % 2], with_cones=True, rtol=1e-2))

    t = measure_sequence("certified mu_w, 18-contact cube", ours, n=20, warmup=2)
    print_table("certified mu_w, 18 frictionless contacts on a cube (rtol 1e-2)", [(t, None)])
    last = res[-20:]
    gaps = [(r.upper - r.lower) / r.upper for r in last]
    print(f"   median {t.median * 1e3:.1f} ms;  max relative gap {max(gaps):.1e};  support "
          f"evaluations max {max(r.n_solves for r in last)};  unit task: "
          f"[{last[0].lower:.7f}, {last[0].upper:.7f}] (0.3 sqrt 2 = {0.3 * 2 ** 0.5:.7f})")


def _closed_form_stack(n: int):
    """``n`` four-contact spatial grasps with four 3-joint fingers, the two tasks, and the
    random generator (for more data from the same stream)."""
    rng = np.random.default_rng(2)
    base = grasps_4_spatial(64, seed=3)
    G = np.stack([base[i % 64].G for i in range(n)])
    G = G * rng.uniform(0.8, 1.2, size=(n, 1, 1))
    # a hand Jacobian is block-diagonal by finger (eq. 3.48): four 3-joint fingers
    J = np.zeros((n, 12, 12))
    for f in range(4):
        J[:, 3 * f:3 * f + 3, 3 * f:3 * f + 3] = rng.normal(size=(n, 3, 3)) + 2 * np.eye(3)
    wt = TaskEllipsoid.from_axes(np.eye(6), [1.0, 1.0, 2.0, 0.3, 0.3, 0.2])
    tt = TaskEllipsoid.from_axes(np.eye(6), [0.5, 0.5, 0.5, 2.0, 2.0, 2.0])
    return G, J, wt, tt, rng


def bench_closed_forms(n: int = 100_000) -> None:
    G, J, wt, tt, rng = _closed_form_stack(n)

    def loop_peer(i: int) -> None:
        Gi, Ji = G[i], J[i]
        S = tt.A @ Gi @ np.linalg.inv(Ji @ Ji.T) @ Gi.T @ tt.A
        np.linalg.eigvalsh(S)[-1] ** -0.5
        M = wt.A @ np.linalg.inv(Gi @ Gi.T) @ wt.A
        np.linalg.eigvalsh(M)[-1] ** -0.5 / np.linalg.norm(Ji, 2)

    from gforce.quality import _closed_kernel, batched

    engine = "C kernel" if _closed_kernel.kernel() is not None else "NumPy (no compiler)"
    dts, cpus, dts_np = [], [], []
    for _ in range(5):                       # median of five, interleaved (a shared machine)
        t0, c0 = time.perf_counter(), time.process_time()
        mt, mw, _ = performance_measure_batch(G, J, wt, tt)
        dts.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        batched._KERNEL = False
        try:
            t0 = time.perf_counter()
            mt_np, mw_np, _ = performance_measure_batch(G, J, wt, tt)
            dts_np.append(time.perf_counter() - t0)
        finally:
            batched._KERNEL = True
    Jd = rng.normal(size=(n // 10, 12, 12)) + 4 * np.eye(12)
    dt_dense = np.inf
    for _ in range(3):                       # best of three
        t0 = time.perf_counter()
        performance_measure_batch(G[: n // 10], Jd, wt, tt)
        dt_dense = min(dt_dense, time.perf_counter() - t0)
    rate_dense = (n // 10) / dt_dense
    dt, dt_np = float(np.median(dts)), float(np.median(dts_np))
    ours = Timing(f"mu_t + mu_w, batch of {n} ({engine})", dt / n, max(dts) / n, 5)
    numpy_path = Timing("the NumPy batch path", dt_np / n, max(dts_np) / n, 5)
    peer = measure_sequence("per-grasp numpy", loop_peer, n=2000)
    print_table("vectorised closed forms (eqs. 4.12, 4.13, 4.15), per grasp",
                [(ours, peer), (ours, numpy_path)])
    rate = n / dt
    dev = max(float(np.max(np.abs(mt / mt_np - 1))), float(np.max(np.abs(mw / mw_np - 1))))
    print(f"   {rate:,.0f} four-contact spatial grasps/s, wall-clock median of five (best "
          f"{n / min(dts):,.0f}; CPU time {n / float(np.median(cpus)):,.0f}/s; target >= "
          f"{TARGET_RATE:,.0f}): {'PASS' if rate >= TARGET_RATE else 'FAIL'};  NumPy batch "
          f"path {n / dt_np:,.0f}/s, max relative difference {dev:.1e};  finite: "
          f"{bool(np.all(np.isfinite(mt)) and np.all(np.isfinite(mw)))};  with a dense "
          f"12 x 12 J_h: {rate_dense:,.0f} grasps/s")


def _timed(name: str, fn, n_items: int, repeats: int = 7) -> Timing:
    """Median and worst (as p99) of ``repeats`` calls of ``fn``, per item."""
    t = measure(name, fn, n=repeats, warmup=1)
    return Timing(name, t.median / n_items, t.p99 / n_items, repeats)


def bench_eigensolver(n: int = 100_000) -> None:
    from gforce.quality import batched

    rng = np.random.default_rng(5)
    rows = []
    errs = []
    for p, N in ((6, n), (3, 4 * n)):
        X = rng.normal(size=(N, p, p + 3))
        S = X @ np.swapaxes(X, 1, 2)                     # Gram matrices, as in eqs. 4.12-4.13
        ref = np.linalg.eigvalsh(S)
        scale = np.linalg.norm(S, axis=(1, 2))
        for largest, col in ((True, -1), (False, 0)):
            errs.append(float(np.max(np.abs(batched._eig_extreme(S, largest) - ref[:, col])
                                     / scale)))
        ours = _timed(f"Laguerre lambda_max, {N} {p}x{p}",
                      lambda S=S: batched._eig_extreme(S, True), N)
        peer = _timed("np.linalg.eigvalsh", lambda S=S: np.linalg.eigvalsh(S), N)
        rows.append((ours, peer))
        if p == 3:                                       # the finger blocks' closed form
            E = [S[:, i, j] for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))]
            errs.append(float(np.max(np.abs(batched._sym3_max(*E) - ref[:, -1]) / scale)))
            rows.append((_timed(f"trigonometric 3x3, {N}", lambda E=E: batched._sym3_max(*E),
                                N), peer))
    print_table("batched extreme eigenvalues, per matrix", rows)
    print(f"   max |error| / |S|_F against eigvalsh: {max(errs):.1e}")
    # the closed forms with either kernel (the same grasps as bench_closed_forms)
    G, J, wt, tt, _ = _closed_form_stack(n)

    def eigvalsh_soa(S: np.ndarray, sign, orig=None) -> np.ndarray:
        w = np.linalg.eigvalsh(np.moveaxis(S, -1, 0))
        sg = np.broadcast_to(sign, w.shape[:1])
        return np.where(sg > 0, w[:, -1], w[:, 0])

    kernel = batched._eig_extreme_soa
    batched._KERNEL = False                  # the NumPy batch path (not the C kernel)
    try:
        ours = _timed(f"mu_t + mu_w, {n} grasps",
                      lambda: performance_measure_batch(G, J, wt, tt), n, repeats=5)
        batched._eig_extreme_soa = eigvalsh_soa
        peer = _timed("the same with eigvalsh", lambda: performance_measure_batch(G, J, wt, tt),
                      n, repeats=5)
    finally:
        batched._eig_extreme_soa = kernel
        batched._KERNEL = True
    print_table("NumPy batch path of the closed forms: Laguerre kernel vs eigvalsh, per grasp",
                [(ours, peer)])
    print(f"   {1 / ours.median:,.0f} grasps/s with the Laguerre kernel, {1 / peer.median:,.0f} "
          f"with eigvalsh")


def bench_epsilon() -> None:
    grasps = grasps_4_spatial(12, seed=4)
    rows = []
    exact = []
    t_ex = measure_sequence("epsilon L1 exact (rtol 1e-3)",
                            lambda i: exact.append(epsilon(grasps[i % 12], "L1", "exact",
                                                           rtol=1e-3)), n=12, warmup=1)
    ex = {id(grasps[i]): e for i, e in enumerate(exact[-12:])}
    errs = {}
    for edges in (4, 8, 16):
        vals = []

        def run(i: int, e: int = edges, out: list = vals) -> None:
            out.append(epsilon(grasps[i % 12], "L1", "pyramid", edges=e))

        t = measure_sequence(f"qhull pyramid, {edges} edges", run, n=12, warmup=1)
        rows.append((t_ex, t))
        rel = [(ex[id(grasps[i])].upper - v.value) / ex[id(grasps[i])].upper
               for i, v in enumerate(vals[-12:])]
        errs[edges] = (float(np.median(rel)), float(np.max(rel)))
    print_table("Ferrari-Canny L1 epsilon: exact cones vs qhull pyramid (peer)", rows)
    for edges, (med, mx) in errs.items():
        print(f"   pyramid {edges:2d} edges: relative error median {med:.2%}, max {mx:.2%} "
              "(always below the exact value)")
    gaps = [(e.upper - e.lower) / e.upper for e in exact[-12:]]
    print(f"   exact: certified relative gap <= {max(gaps):.1e}")
    li = [epsilon(g, "Linf", "exact", rtol=1e-3) for g in grasps[:3]]
    t0 = time.perf_counter()
    lp = [epsilon(g, "Linf", "pyramid", edges=4) for g in grasps[:3]]
    dt = (time.perf_counter() - t0) / 3
    rel = [(a.upper - b.value) / a.upper for a, b in zip(li, lp, strict=True)]
    print(f"   L-inf: exact {np.mean([e.elapsed for e in li]) * 1e3:.1f} ms vs qhull 4-edge "
          f"Minkowski sum ({lp[0].n_points} points) {dt * 1e3:.1f} ms, its error "
          f"{np.median(rel):.2%}; 8 edges would take ~{9 ** 4} points, 16 edges {17 ** 4}")


def main() -> None:
    bench_mu_w_hand()
    bench_mu_w_symmetric()
    bench_mu_w()
    bench_mu_w_cube()
    bench_closed_forms()
    bench_eigensolver()
    bench_epsilon()


if __name__ == "__main__":
    main()
