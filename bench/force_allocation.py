"""Per-tick force allocation: every backend against the two CVXPY peers, in one run.

Grasps: random spatial grasps with k = 2, 3, 4, 6, 8, 12, 16 point contacts
with friction (mu = 0.6, contacts on the unit sphere), and the thesis'
planar two-finger hand (Figs. 4.6, 5.4).  Objective ``track`` (squeeze 2 N
per contact).  Each tick solves for the next wrench of a smooth trajectory
``w(t) = G x(t)``, ``x(t)`` a slowly rotating interior force, so every tick is
feasible and only numbers change.  Timed: the full ``ForceAllocator.solve``
call (input checks, the backend, the solution's residual and cone checks).

Peers (same grasps, same trajectories, same objective):
* ``cvxpy rebuilt``: a new ``cp.Problem`` with the numbers as constants every
  tick, solved by Clarabel (the obvious way);
* ``cvxpy DPP``: a parametrised problem built once, values assigned and
  re-solved every tick.

Targets at k = 4, spatial, ``track`` (the design card): default backend
median >= 6x faster than CVXPY DPP; fastest backend median <= 30 us, p99 <=
100 us, >= 30x faster than DPP; time growing at most linearly in k from 4 to
16 (``t(16) / t(4) <= 4``).

Moving grasp (``k = 4 moving G`` rows): the rows above hold ``G`` fixed (a
fixed grasp, varying wrench), so every per-structure cache hits (``G^+``,
daqp's factorisation of the constraint matrix).  These rows rotate the whole
contact set a little every tick (about a slowly turning axis, by up to
~0.2 rad over the trajectory, ~0.6 mrad per tick), so ``G`` is a new array
with new numbers on every tick -- for every backend and the CVXPY DPP peer
(``G`` a ``cp.Parameter``).  The rebuilt peer is not repeated: it rebuilds
everything every tick anyway.

    python -m bench.force_allocation [--ticks 2000] [--ks 2,3,4,6,8,12,16]
    python -m bench.force_allocation --robustness [--ticks 1000] [--ks 2,3,4,6,8]
    python -m bench.force_allocation --scaling-overhead [--ticks 1000] [--runs 3]

``--scaling-overhead`` times the scaling's own cost per tick (:func:`scaling_overhead`):
the allocator's scaling steps around ``backend.solve`` against the raw ``backend.solve``
on the same ticks, interleaved, for qp, codegen, clarabel and fast (and the fast fused
tick's magnitude test), k = 4 and 16, G fixed and new, band 0 and band 1, a 2^-6 m
lever arm, with the CVXPY DPP peer from the same run.

Writes ``bench/out/force_allocation.png`` (time against k).  The garbage
collector is collected and disabled while each row is timed (as a real-time
loop runs), for ours and the peers alike.

``--robustness`` times nothing: for every backend, objective (``track``,
``min_norm``, ``max_margin`` with budget ``3 k`` N, ``min_max_normal``) and
``k`` it runs the wrench trajectory and prints how the ticks ended -- the
solver's own verdict grouped as ``solved`` / ``almost`` (a reduced-accuracy
stop that still passed the allocator's check) / ``fallback`` (codegen handed
the tick to clarabel) / ``failed`` (``SolverError``) / ``infeasible`` -- in
per cent of the ticks.
"""

from __future__ import annotations

import argparse
import gc
import math
import time
import warnings
from pathlib import Path

import cvxpy as cp
import numpy as np

from bench.harness import Timing, machine_probe, measure_sequence, print_table
from gforce.errors import GforceError
from gforce.forces import ForceAllocator, ForceProblem, available_backends
from gforce.grasp import Grasp

OUT = Path(__file__).parent / "out"
MU = 0.6
SQUEEZE = 2.0


def random_grasp(k: int, seed: int) -> Grasp:
    """k point contacts with friction on the unit sphere, outward normals radial."""
    rng = np.random.default_rng(seed)
    while True:
        P = rng.normal(size=(k, 3))
        P /= np.linalg.norm(P, axis=1)[:, None]
        g = Grasp.from_contacts(P, P, "point", mu=MU)
        if k == 2 or np.linalg.matrix_rank(g.G) == 6:
            return g


def planar_hand() -> tuple[Grasp, str]:
    """The planar two-finger hand: from ``gforce.models`` if present, else built here."""
    try:
        from gforce.models import two_finger_planar
    except ImportError:
        pass
    else:
        return (two_finger_planar(mu=MU).grasp_at(0.475),
                "gforce.models.two_finger_planar(mu=0.6).grasp_at(0.475) (Ex. 4.3's optimum)")
    # two 2R fingers, unit links, bases at x = -1, +1 below an object of width 2;
    # fingertips at (-1, 0) and (1, 0).  theta2 = 120 deg gives reach 1.
    g = Grasp.from_contacts([[-1, 0], [1, 0]], [[-1, 0], [1, 0]], "point", mu=MU, planar=True)
    blocks = []
    for i, (base, side) in enumerate((((-1.0, -1.0), 1.0), ((1.0, -1.0), -1.0))):
        t2 = side * 2 * math.pi / 3
        t1 = math.pi / 2 - t2 / 2
        J = np.array([[-math.sin(t1) - math.sin(t1 + t2), -math.sin(t1 + t2)],
                      [math.cos(t1) + math.cos(t1 + t2), math.cos(t1 + t2)]])
        tip = np.array(base) + [math.cos(t1) + math.cos(t1 + t2),
                                math.sin(t1) + math.sin(t1 + t2)]
        assert np.allclose(tip, g.positions[i]), tip
        blocks.append(g.rotations[i].T @ J)       # contact-frame fingertip velocity
    Jh = np.zeros((4, 4))
    Jh[:2, :2], Jh[2:, 2:] = blocks
    return g.with_hand_jacobian(Jh), "built in the benchmark (gforce.models not found)"


def trajectory(g: Grasp, T: int, seed: int) -> list[np.ndarray]:
    """Wrenches ``G x(t)`` for a smooth interior force trajectory ``x(t)``."""
    return [g.G @ x for x in _interior_forces(g, T, seed)]


def _interior_forces(g: Grasp, T: int, seed: int) -> list[np.ndarray]:
    """A smooth trajectory ``x(t)`` of contact forces strictly inside the cones."""
    rng = np.random.default_rng(seed)
    off = g.offsets
    phase = rng.uniform(0, 2 * np.pi, size=g.n_contacts)
    xs = []
    for i in range(T):
        s = 2 * np.pi * i / 1000.0            # one period per 1000 ticks (1 s at 1 kHz)
        x = np.zeros(g.n)
        for c, cone in enumerate(g.cones):
            fn = 1.0 + 0.5 * math.sin(s + phase[c])
            r = 0.5 * cone.mu * fn
            xi = x[off[c]:off[c + 1]]
            xi[cone.normal_index] = fn
            if cone.dim == 3:
                xi[0], xi[1] = r * math.cos(s + phase[c]), r * math.sin(2 * s + phase[c])
            elif cone.dim == 2:
                xi[0] = r * math.sin(s + phase[c])
        xs.append(x)
    return xs


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' formula: the rotation by ``angle`` about the unit ``axis``."""
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


def moving_grasp(g: Grasp, T: int, seed: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """``(Gs, ws)``: a new ``G`` every tick (the contact set rotating slowly) and its wrenches.

    The contact points and normals of the spatial grasp ``g`` are rotated by
    ``R(t)`` (angle ``0.2 sin(2 pi t / 1000)`` rad about an axis that turns
    slowly), the grasp rebuilt, and ``w(t) = G(t) x(t)`` with the interior
    force trajectory of :func:`trajectory`, so every tick stays feasible.
    """
    rng = np.random.default_rng(seed)
    a0 = rng.normal(size=3)
    a0 /= np.linalg.norm(a0)
    b0 = np.cross(a0, rng.normal(size=3))
    b0 /= np.linalg.norm(b0)
    P0 = g.positions
    xs = _interior_forces(g, T, seed)
    Gs, ws = [], []
    for i in range(T):
        s = 2 * np.pi * i / 1000.0
        ax = math.cos(0.3 * s) * a0 + math.sin(0.3 * s) * b0
        R = _rotation(ax, 0.2 * math.sin(s))
        P = P0 @ R.T
        G = Grasp.from_contacts(P, P, "point", mu=MU).G
        Gs.append(np.ascontiguousarray(G))
        ws.append(G @ xs[i])
    return Gs, ws


# ---------------------------------------------------------------------------
# the peers
# ---------------------------------------------------------------------------
def _cvx_cones(g: Grasp, x):
    cons = []
    off = g.offsets
    for i, c in enumerate(g.cones):
        xi = x[off[i]:off[i + 1]]
        if c.dim == 3:
            cons.append(cp.SOC(c.mu * xi[2], xi[:2]))
        else:
            cons.append(cp.abs(xi[0]) <= c.mu * xi[1])
    return cons


def _x_ref(g: Grasp, G: np.ndarray, w: np.ndarray) -> np.ndarray:
    xo = np.zeros(g.n)
    xo[g.offsets[:-1] + np.array([c.normal_index for c in g.cones])] = SQUEEZE
    return np.linalg.pinv(G) @ w + xo


def peer_rebuilt(g: Grasp):
    def solve(G, w):
        x = cp.Variable(g.n)
        pr = cp.Problem(cp.Minimize(0.5 * cp.sum_squares(x - _x_ref(g, G, w))),
                        [G @ x == w] + _cvx_cones(g, x))
        pr.solve(solver="CLARABEL")
        return x.value
    return solve


def peer_dpp(g: Grasp, objective: str = "track"):
    x = cp.Variable(g.n)
    Gp, wp, rp = cp.Parameter((g.d, g.n)), cp.Parameter(g.d), cp.Parameter(g.n)
    pr = cp.Problem(cp.Minimize(0.5 * cp.sum_squares(x - rp)), [Gp @ x == wp] + _cvx_cones(g, x))
    track = objective == "track"
    rp.value = np.zeros(g.n)

    def solve(G, w):
        Gp.value, wp.value = G, w
        if track:
            rp.value = _x_ref(g, G, w)
        pr.solve(solver="CLARABEL")
        return x.value
    return solve


def _squeeze(g: Grasp) -> np.ndarray:
    xo = np.zeros(g.n)
    xo[g.offsets[:-1] + np.array([c.normal_index for c in g.cones])] = SQUEEZE
    return xo


def peer_cvxpygen(g: Grasp, objective: str, workdir: str, name: str,
                  tol: float | None = None):
    """CVXPYgen + QOCOGEN: C generated for the same problem family, called directly.

    The code goes to ``workdir`` (a temporary directory, never the repository) and is
    compiled and imported as a Python extension; per tick only ``G`` (when it changed)
    and ``w`` are written into its parameter struct and its ``solve`` is called.
    ``track`` is generated as ``1/2 ||x - x_o^d||^2``, which on ``G x = w`` differs from
    ``1/2 ||x - G^+ w - x_o^d||^2`` by a constant (``x . G^+ w = w . (G G^T)^-1 w``), so
    the generated solver needs no pseudo-inverse per tick and has the same minimiser.
    Returns ``(solve, note)`` or ``(None, why)``.
    """
    try:
        from cvxpygen import cpg
    except ImportError as exc:
        return None, f"cvxpygen not installed ({exc})"
    import importlib
    import os
    import sys

    x = cp.Variable(g.n, name="x")
    Gp, wp = cp.Parameter((g.d, g.n), name="G"), cp.Parameter(g.d, name="w")
    xo = _squeeze(g) if objective == "track" else np.zeros(g.n)
    pr = cp.Problem(cp.Minimize(0.5 * cp.sum_squares(x - xo)), [Gp @ x == wp] + _cvx_cones(g, x))
    cwd = os.getcwd()
    t0 = time.perf_counter()
    try:
        os.chdir(workdir)
        cpg.generate_code(pr, code_dir=name, solver="QOCO", prefix=name, wrapper=True)
    except Exception as exc:      # a failed generation or build: no peer row
        return None, f"cvxpygen failed ({type(exc).__name__}: {exc})"
    finally:
        os.chdir(cwd)
    if workdir not in sys.path:
        sys.path.insert(0, workdir)
    mod = importlib.import_module(f"{name}.cpg_module")
    note = f"generated and built in {time.perf_counter() - t0:.0f} s"
    try:
        if tol is None:
            raise AttributeError
        mod.set_solver_abstol(tol)
        mod.set_solver_reltol(tol)
        note += f", QOCO abstol = reltol = {tol:g}"
    except AttributeError:
        note += ", QOCO's default tolerances"
    upd = getattr(mod, f"{name}_cpg_updated")()
    par = getattr(mod, f"{name}_cpg_params")()
    last = [None]

    def solve(G, w):
        if G is not last[0]:
            par.G = G.ravel(order="F").tolist()
            upd.G = True
            last[0] = G
        else:
            upd.G = False
        par.w = w.tolist()
        upd.w = True
        return np.array(mod.solve(upd, par).cpg_prim.x)
    return solve, note


# ---------------------------------------------------------------------------
def timed(name: str, fn, T: int) -> Timing:
    """``measure_sequence`` with the garbage collector collected and paused."""
    gc.collect()
    gc.disable()
    try:
        return measure_sequence(name, fn, T)
    finally:
        gc.enable()


def run_case(label: str, g: Grasp, T: int, seed: int, backends: list[str],
             peers_too: bool = True, moving: bool = False) -> dict[str, Timing]:
    """Time every backend and the peers along one trajectory.

    ``moving``: ``G`` changes every tick (:func:`moving_grasp`); only the DPP
    peer is run then (the rebuilt one does not care whether ``G`` moves).
    """
    problem = ForceProblem.from_grasp(g, "track", squeeze=SQUEEZE)
    if moving:
        Gs, ws = moving_grasp(g, T + 50, seed)
    else:
        ws = trajectory(g, T + 50, seed)
        Gs = [g.G] * len(ws)
    out: dict[str, Timing] = {}
    check = {}
    for b in backends:
        try:
            alloc = ForceAllocator(problem, b)
        except GforceError as exc:
            print(f"  {b}: unavailable ({exc})")
            continue
        out[b] = timed(f"{label} {b}", lambda i, a=alloc: a.solve(Gs[i], ws[i]), T)
        check[b] = alloc.solve(Gs[7], ws[7]).x
    if peers_too:
        peers = (("cvxpy DPP", peer_dpp),) if moving else (
            ("cvxpy DPP", peer_dpp), ("cvxpy rebuilt", peer_rebuilt))
        for name, make in peers:
            fn = make(g)
            out[name] = timed(f"{label} {name}", lambda i, f=fn: f(Gs[i], ws[i]), T)
            check[name] = fn(Gs[7], ws[7])
    ref = check.get("clarabel")
    if ref is not None:
        for name, x in check.items():
            err = float(np.max(np.abs(x - ref)))
            tolx = 1e-2 if name == "qp" else 1e-5       # qp: linearised cones
            if err > tolx:
                print(f"  note: {name} differs from clarabel by {err:.2e} at tick 7")
    return out


# ---------------------------------------------------------------------------
# robustness: how the ticks end, per backend, objective and k
# ---------------------------------------------------------------------------
STATUS_CLASSES = ("solved", "almost", "fallback", "failed", "infeasible")


def status_class(solver_status: object) -> str:
    """Group a returned solution's ``solver_status`` (see the module docstring)."""
    st = str(solver_status)
    if "-> clarabel" in st:
        return "fallback"
    low = st.lower()
    if "almost" in low or "inaccurate" in low or low.endswith("exitflag 2"):
        return "almost"
    return "solved"


def robustness_problem(g: Grasp, objective: str) -> ForceProblem:
    """The problem the robustness mode runs (``max_margin``: budget ``3 k`` N)."""
    opts: dict = {"track": {"squeeze": SQUEEZE}, "max_margin": {"budget": 3.0 * g.n_contacts}
                  }.get(objective, {})
    return ForceProblem.from_grasp(g, objective, **opts)


def robustness(T: int, ks: list[int], backends: list[str], objectives: list[str],
               moving: bool = False, reference: bool = False
               ) -> dict[tuple[str, str, int], dict[str, float]]:
    """Per cent of ticks in each :data:`STATUS_CLASSES` entry, keyed ``(backend, objective, k)``.

    ``reference``: also solve every tick with clarabel (tol 1e-12, no equilibration: the
    most accurate setting on these problems) and count the ticks on which the backend's
    objective is within 1e-9 (1 + |f|) of clarabel's, or below it with every residual
    <= 1e-9 (1 + ||w||) (a better admissible point than clarabel's "AlmostSolved" one);
    both infeasible counts as agreement -- the column ``1e-9 agree``.
    """
    from gforce.errors import InfeasibleWrench, SolverError

    out: dict[tuple[str, str, int], dict[str, float]] = {}
    print(f"\n== robustness: how {T} ticks end ({'moving' if moving else 'fixed'} G), "
          f"per cent; max_margin budget 3k N")
    print(f"{'backend':<10}{'objective':<16}{'k':>3}" + "".join(f"{c:>11}" for c in
                                                                   STATUS_CLASSES)
          + f"{'iters med':>11}" + (f"{'1e-9 agree':>12}" if reference else ""))
    for b in backends:
        for obj in objectives:
            for k in ks:
                g = random_grasp(k, seed=k)
                if moving:
                    Gs, ws = moving_grasp(g, T, 100 + k)
                else:
                    ws = trajectory(g, T, 100 + k)
                    Gs = [g.G] * T
                try:
                    alloc = ForceAllocator(robustness_problem(g, obj), b)
                except GforceError as exc:
                    print(f"{b:<10}{obj:<16}{k:>3}  unavailable ({exc})")
                    continue
                counts = dict.fromkeys(STATUS_CLASSES, 0)
                its = []
                ref = (ForceAllocator(alloc.problem, "clarabel", tol=1e-12, max_iter=200,
                                      equilibrate=False) if reference else None)
                agree = 0
                for G, w in zip(Gs, ws, strict=True):
                    f_ref = None
                    if ref is not None:
                        try:
                            f_ref = ref.solve(G, w).objective
                        except InfeasibleWrench:
                            f_ref = "infeasible"
                        except SolverError:
                            f_ref = "failed"
                    try:
                        sol = alloc.solve(G, w)
                    except InfeasibleWrench:
                        counts["infeasible"] += 1
                        agree += f_ref == "infeasible"
                        continue
                    except SolverError:
                        counts["failed"] += 1
                        continue
                    if isinstance(f_ref, float):
                        f, scale = sol.objective, 1 + float(np.max(np.abs(w)))
                        agree += (abs(f - f_ref) <= 1e-9 * (1 + abs(f_ref))
                                  or (f < f_ref and sol.max_residual <= 1e-9 * scale))
                    # a tick another backend solved (codegen's fallback) says so in .backend
                    counts["fallback" if sol.backend != b
                           else status_class(sol.solver_status)] += 1
                    its.append(sol.iterations)
                pct = {c: 100.0 * v / T for c, v in counts.items()}
                out[(b, obj, k)] = pct
                print(f"{b:<10}{obj:<16}{k:>3}" + "".join(f"{pct[c]:10.1f}%" for c in
                                                          STATUS_CLASSES)
                      + f"{float(np.median(its)) if its else float('nan'):11.0f}"
                      + (f"{100.0 * agree / T:11.2f}%" if reference else ""))
    return out


# ---------------------------------------------------------------------------
# the fast path: the fast backend against CVXPY DPP and CVXPYgen + QOCOGEN, several runs
# ---------------------------------------------------------------------------
def _summary(name: str, ts: list[Timing]) -> Timing:
    """The median of several runs' medians and of their p99s."""
    return Timing(name, float(np.median([t.median for t in ts])),
                  float(np.median([t.p99 for t in ts])), sum(t.n for t in ts))


def _runs_timing(name: str, fn, T: int, runs: int) -> tuple[Timing, list[Timing]]:
    """Median over ``runs`` of the per-run medians and p99s (each run: ``timed``)."""
    ts = [timed(name, fn, T) for _ in range(runs)]
    return _summary(name, ts), ts


def _interleaved_timing(label: str, contenders: list, T: int, runs: int
                        ) -> dict[str, Timing]:
    """:func:`_runs_timing` for several contenders, their runs interleaved (round r
    times each contender once), so that a drift of the machine's speed hits all alike."""
    per: dict[str, list[Timing]] = {cname: [] for cname, _ in contenders}
    for _ in range(runs):
        for cname, fn in contenders:
            per[cname].append(timed(f"{label} {cname}", fn, T))
    return {cname: _summary(f"{label} {cname}", ts) for cname, ts in per.items()}


def fast_path(T: int, runs: int, ks: list[int], batch_ticks: int) -> None:
    """The fast backend's rows: k = ks (track), the planar hand, k = 4 min_norm, k = 4
    with G new every tick (track and min_norm), and the batch throughput -- each against
    CVXPY DPP and CVXPYgen + QOCOGEN generated for the same problem in this run."""
    import tempfile

    workdir = tempfile.mkdtemp(prefix="gforce-cvxpygen-")
    g_planar, _ = planar_hand()
    cases = [(f"k={k} track", random_grasp(k, seed=k), "track", False, 100 + k) for k in ks]
    cases += [("planar hand track", g_planar, "track", False, 7)]
    if 4 in ks:
        g4 = random_grasp(4, seed=4)
        cases += [("k=4 min_norm", g4, "min_norm", False, 104),
                  ("k=4 moving G track", g4, "track", True, 104),
                  ("k=4 moving G min_norm", g4, "min_norm", True, 104)]
    if 16 in ks:
        cases += [("k=16 min_norm", random_grasp(16, seed=16), "min_norm", False, 116)]
    print(f"\n== {machine_probe()}")
    print(f"\n== fast path: median / p99 over {runs} runs of {T} ticks each (each figure the "
          f"median of the runs' medians / p99s; the contenders' runs interleaved); code "
          f"generated in {workdir}")
    peers_of: dict[tuple, tuple] = {}
    results: dict[str, dict[str, Timing]] = {}
    agree: dict[str, float] = {}
    rows = []
    for label, g, objective, moving, seed in cases:     # every peer generated before timing
        problem = ForceProblem.from_grasp(g, objective, **({"squeeze": SQUEEZE}
                                                           if objective == "track" else {}))
        if moving:
            Gs, ws = moving_grasp(g, T + 50, seed)
        else:
            ws = trajectory(g, T + 50, seed)
            Gs = [g.G] * len(ws)
        key = (g.G.tobytes(), objective)      # one generated peer per grasp and objective
        if key not in peers_of:
            name = f"gf_{len(peers_of)}"
            cg, note = peer_cvxpygen(g, objective, workdir, name)
            print(f"  {label}: CVXPYgen + QOCOGEN {note}")
            peers_of[key] = (cg, peer_dpp(g, objective))
        rows.append((label, problem, Gs, ws, *peers_of[key]))
    for label, problem, Gs, ws, cg, dpp in rows:
        alloc = ForceAllocator(problem, "fast")
        contenders = [("fast", lambda i, a=alloc, G=Gs, W=ws: a.solve(G[i], W[i]))]
        if cg is not None:
            contenders.append(("cvxpygen+qocogen", lambda i, f=cg, G=Gs, W=ws: f(G[i], W[i])))
        contenders.append(("cvxpy DPP", lambda i, f=dpp, G=Gs, W=ws: f(G[i], W[i])))
        results[label] = _interleaved_timing(label, contenders, T, runs)
        sol = alloc.solve(Gs[7], ws[7])
        assert sol.backend == "fast", sol.backend
        if cg is not None:
            agree[label] = float(np.max(np.abs(cg(Gs[7], ws[7]) - sol.x)))
    for label, res in results.items():
        peer = res.get("cvxpygen+qocogen") or res["cvxpy DPP"]
        print_table(f"{label} (speed-up against {peer.name.split(' ', 2)[-1]})",
                    [(t, peer if t is not peer else None) for t in res.values()])
        if label in agree:
            print(f"  |x_fast - x_cvxpygen|_inf at tick 7: {agree[label]:.1e}")

    # -- batch throughput at k = 4 ------------------------------------------------------
    g = random_grasp(4, seed=4)
    W = np.array(trajectory(g, batch_ticks, 104))
    batch_rates = {}
    for objective in ("track", "min_norm"):
        problem = ForceProblem.from_grasp(g, objective, **({"squeeze": SQUEEZE}
                                                           if objective == "track" else {}))
        alloc = ForceAllocator(problem, "fast")
        rates = []
        for _ in range(runs):
            batch = alloc.solve_many(g.G, W)
            assert batch.solved.all()
            rates.append(batch_ticks / batch.elapsed)
        batch_rates[objective] = float(np.median(rates))
    rate = batch_rates["track"]
    cg = peers_of.get((g4.G.tobytes(), "track"), (None,))[0] if 4 in ks else None
    peer_rate = None
    if cg is not None:
        n_peer = min(batch_ticks, 5000)
        prates = []
        for _ in range(runs):
            t0 = time.perf_counter()
            for w in W[:n_peer]:
                cg(g4.G, w)
            prates.append(n_peer / (time.perf_counter() - t0))
        peer_rate = float(np.median(prates))
    print(f"\n== batch (k = 4, track, {batch_ticks} ticks, loop in C): fast solve_many "
          f"{rate:,.0f} solves/s (median of {runs} runs; target >= 200,000)"
          + (f"; CVXPYgen + QOCOGEN in a Python loop {peer_rate:,.0f} solves/s "
             f"({rate / peer_rate:.1f}x)" if peer_rate else ""))
    print(f"   min_norm: fast solve_many {batch_rates['min_norm']:,.0f} solves/s")

    # -- targets ------------------------------------------------------------------------
    print("\n== targets (k = 4: median <= 10 us, p99 <= 25 us, from Python, checks included)")
    for label in ("k=4 track", "k=4 min_norm", "k=4 moving G track", "k=4 moving G min_norm"):
        if label in results:
            t = results[label]["fast"]
            ok = t.median <= 10e-6 and t.p99 <= 25e-6
            print(f"  {label:<24} median {t.median * 1e6:6.1f} us, p99 {t.p99 * 1e6:6.1f} us: "
                  f"{'MET' if ok else 'NOT MET'}")
    for obj in ("track", "min_norm"):
        if f"k=4 {obj}" in results and f"k=16 {obj}" in results:
            r = results[f"k=16 {obj}"]["fast"].median / results[f"k=4 {obj}"]["fast"].median
            print(f"  t(16)/t(4) {obj} = {r:.2f} (target <= 3): "
                  f"{'MET' if r <= 3 else 'NOT MET'}")
    print(f"  batch {rate:,.0f} solves/s (target >= 200,000): "
          f"{'MET' if rate >= 2e5 else 'NOT MET'}")


# ---------------------------------------------------------------------------
# the scaling's own cost: the allocator's scaled solve against the raw backend.solve
# ---------------------------------------------------------------------------
def _small_grasp(k: int, seed: int, radius: float) -> Grasp:
    """:func:`random_grasp` shrunk to contacts at ``radius`` m (a lever arm other than 1)."""
    g = random_grasp(k, seed)
    P = g.positions * radius
    return Grasp.from_contacts(P, g.positions, "point", mu=MU)


def _scaled_step(alloc: ForceAllocator, tick):
    """What :meth:`ForceAllocator.solve` does around ``backend.solve`` to scale a tick:
    magnitude and band, the band's backend, the scaled tick, the solve, ``x`` back in N
    and the check's tolerance scale."""
    sc = alloc.scaling
    stick, j, F, S = sc.prepare(tick)
    backend = alloc.backend if (j == alloc._j0 or sc.homogeneous) else alloc._backend_for(j)
    raw = backend.solve(stick, True)
    return sc.unscale_x(raw.x, F), S


def _scaling_alone(sc, tick):
    stick, j, F, S = sc.prepare(tick)
    return sc.unscale_x(stick.w, F), S


def _fused_overhead(T: int, runs: int, ks: list[int]) -> None:
    """The fast backend's fused tick (band 0, L = 1): ``ForceAllocator.solve`` (its
    magnitude test, then ``fused_solve``) against ``fused_solve`` called directly, two
    allocators on the same ticks, interleaved; ``overhead`` as in :func:`scaling_overhead`."""
    clock = time.perf_counter
    for k in ks:
        for moving in (False, True):
            g = random_grasp(k, seed=k)
            problem = ForceProblem.from_grasp(g, "track", squeeze=SQUEEZE)
            if moving:
                Gs, ws = moving_grasp(g, T + 50, 100 + k)
            else:
                ws = trajectory(g, T + 50, 100 + k)
                Gs = [g.G] * len(ws)
            a_raw, a_sc = ForceAllocator(problem, "fast"), ForceAllocator(problem, "fast")
            fused, tol = a_raw.backend.fused_solve, a_raw.tol
            per_run = []
            for _ in range(runs):
                ta, tb = np.empty(T), np.empty(T)
                gc.collect()
                gc.disable()
                try:
                    for i in range(T + 50):
                        t0 = clock()
                        fused(Gs[i], ws[i], None, None, None, tol)
                        t1 = clock()
                        a_sc.solve(Gs[i], ws[i])
                        t2 = clock()
                        if i >= 50:
                            ta[i - 50], tb[i - 50] = t1 - t0, t2 - t1
                finally:
                    gc.enable()
                d = tb - ta
                per_run.append((np.median(ta), np.median(tb), np.median(d), np.percentile(d, 99)))
            assert a_sc.solve(Gs[7], ws[7]).backend == "fast"
            med = np.median(np.array(per_run), axis=0) * 1e6
            label = f"fast fused k={k} {'G new' if moving else 'G fixed'} |w|x1"
            print(f"{label:<38}{med[0]:8.2f}{med[1]:9.2f}{med[2]:10.2f}{med[3]:10.2f}"
                  f"{'':>8}{0:>6d}")


def scaling_overhead(T: int, runs: int, backends: list[str], ks: list[int]) -> None:
    """The scaling's cost per tick (``scaling overhead`` rows), with the CVXPY DPP peer.

    Per case (backend, k, G fixed or new every tick, the wrench trajectory in band 0 or
    times 1e3 N -- band 1 -- and a 1/64 m grasp, lever arm 2^-6): two allocators on the
    same problem follow the same ticks (``ForceProblem.tick`` done outside the clocks),
    interleaved tick by tick: ``raw`` = one allocator's ``backend.solve`` on the tick
    already in scaled units, ``scaled`` = the other's scaling steps around its own
    ``backend.solve`` (:func:`_scaled_step`, the allocator's lines), ``alone`` = the
    scaling steps without a solve on a third :class:`~gforce.forces.scaling.Scaling`.
    Each figure: the median over ``runs`` runs of the per-run median (us);
    ``overhead`` = median of the per-tick differences ``scaled - raw``.
    """
    from gforce.forces.scaling import Scaling

    cases = []
    for b in backends:
        for k in ks:
            for moving in (False, True):
                for s in (1.0, 1e3):
                    cases.append((b, k, moving, s, 1.0))
        cases.append((b, 4, False, 1.0, 1 / 64))
        cases.append((b, 4, True, 1e3, 1 / 64))
    print(f"\n== scaling overhead: track, {T} ticks x {runs} runs per row, interleaved; "
          f"medians of the runs' medians (us)")
    print(f"{'row':<38}{'raw':>8}{'scaled':>9}{'overhead':>10}{'p99 diff':>10}{'alone':>8}"
          f"{'band':>6}")
    for b, k, moving, s, radius in cases:
        g = random_grasp(k, seed=k) if radius == 1.0 else _small_grasp(k, k, radius)
        problem = ForceProblem.from_grasp(g, "track", squeeze=SQUEEZE * (s if s > 1 else 1))
        if moving:
            Gs, ws = moving_grasp(g, T + 50, 100 + k)
        else:
            ws = trajectory(g, T + 50, 100 + k)
            Gs = [g.G] * len(ws)
        ws = [w * s for w in ws]
        try:
            a_raw, a_sc = ForceAllocator(problem, b), ForceAllocator(problem, b)
        except GforceError as exc:
            print(f"  {b}: unavailable ({exc})")
            break
        ticks = [problem.tick(G, w) for G, w in zip(Gs, ws, strict=True)]
        pre = Scaling(problem)
        bands, sticks = [], []
        for t in ticks:
            st, j, _, _ = pre.prepare(t)
            bands.append(j)
            sticks.append(st)
        raw_b = a_raw.backend if (bands[0] == a_raw._j0 or a_raw.scaling.homogeneous) \
            else a_raw._backend_for(bands[0])
        alone_sc = Scaling(problem)
        clock = time.perf_counter
        per_run = []
        for _ in range(runs):
            ta, tb, tc = np.empty(T), np.empty(T), np.empty(T)
            gc.collect()
            gc.disable()
            try:
                for i in range(T + 50):
                    t0 = clock()
                    raw_b.solve(sticks[i], True)
                    t1 = clock()
                    _scaled_step(a_sc, ticks[i])
                    t2 = clock()
                    _scaling_alone(alone_sc, ticks[i])
                    t3 = clock()
                    if i >= 50:
                        ta[i - 50], tb[i - 50], tc[i - 50] = t1 - t0, t2 - t1, t3 - t2
            finally:
                gc.enable()
            d = tb - ta
            per_run.append((np.median(ta), np.median(tb), np.median(d),
                            np.percentile(d, 99), np.median(tc)))
        med = np.median(np.array(per_run), axis=0) * 1e6
        geo = "" if radius == 1.0 else " L=2^-6"
        label = (f"{b} k={k} {'G new' if moving else 'G fixed'} |w|x{s:g}{geo}")
        print(f"{label:<38}{med[0]:8.2f}{med[1]:9.2f}{med[2]:10.2f}{med[3]:10.2f}"
              f"{med[4]:8.2f}{bands[0]:>6d}")
    if "fast" in backends:
        _fused_overhead(T, runs, ks)
    for k in ks:
        g = random_grasp(k, seed=k)
        ws = trajectory(g, T + 50, 100 + k)
        dpp = peer_dpp(g)
        t, _ = _runs_timing(f"k={k} G fixed cvxpy DPP (peer)", lambda i, f=dpp, G=g.G, W=ws:
                            f(G, W[i]), T, runs)
        print(f"{t.name:<38}{t.median * 1e6:8.2f}   (p99 {t.p99 * 1e6:.2f})")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=None,
                    help="ticks per row (default 2000; 1000 with --robustness)")
    ap.add_argument("--ks", default=None,
                    help="contact counts (default 2,3,4,6,8,12,16; 2,3,4,6,8 with --robustness)")
    ap.add_argument("--moving-ks", default="4",
                    help="contact counts of the moving-G rows ('' for none; default 4)")
    ap.add_argument("--robustness", action="store_true",
                    help="print how the ticks end (status rates) instead of timing")
    ap.add_argument("--objectives", default="track,min_norm,max_margin,min_max_normal",
                    help="--robustness: the objectives to run")
    ap.add_argument("--backends", default=None,
                    help="backends to run (default: every available one)")
    ap.add_argument("--moving", action="store_true",
                    help="--robustness: a new G every tick (the moving grasp)")
    ap.add_argument("--reference", action="store_true",
                    help="--robustness: compare every tick's objective with clarabel's")
    ap.add_argument("--fast-path", action="store_true",
                    help="only the fast backend's rows against CVXPY DPP and CVXPYgen + "
                         "QOCOGEN (k = 2, 4, 8, 16, planar, moving G, batch), --runs times")
    ap.add_argument("--runs", type=int, default=3, help="--fast-path: runs per row (3)")
    ap.add_argument("--scaling-overhead", action="store_true",
                    help="only the scaling overhead rows (qp, codegen, clarabel, fast; k = 4, 16; "
                         "--runs runs) with the CVXPY DPP peer")
    ap.add_argument("--batch-ticks", type=int, default=20000,
                    help="--fast-path: ticks of the batch throughput row (20000)")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    avail = available_backends()
    backends = [b for b in (args.backends.split(",") if args.backends else
                            ("clarabel", "cvxpy", "qp", "codegen", "fast")) if b in avail]
    if args.scaling_overhead:
        t_start = time.perf_counter()
        scaling_overhead(args.ticks or 1000, args.runs,
                         [b for b in (args.backends or "qp,codegen,clarabel,fast").split(",")
                          if b in avail], [int(k) for k in (args.ks or "4,16").split(",")])
        print(f"total benchmark time {time.perf_counter() - t_start:.0f} s")
        return
    if args.fast_path:
        t_start = time.perf_counter()
        fast_path(args.ticks or 2000, args.runs,
                  [int(k) for k in (args.ks or "2,4,8,16").split(",")], args.batch_ticks)
        print(f"total benchmark time {time.perf_counter() - t_start:.0f} s")
        return
    if args.robustness:
        T = args.ticks or 1000
        ks = [int(k) for k in (args.ks or "2,3,4,6,8").split(",")]
        t_start = time.perf_counter()
        robustness(T, ks, backends, args.objectives.split(","), moving=args.moving,
                   reference=args.reference)
        print(f"total time {time.perf_counter() - t_start:.0f} s")
        return
    T = args.ticks or 2000
    ks = [int(k) for k in (args.ks or "2,3,4,6,8,12,16").split(",")]
    moving_ks = [int(k) for k in args.moving_ks.split(",") if k.strip()]
    print(f"force allocation, track objective, {T} ticks per row; backends: "
          f"{', '.join(backends)}")
    t_start = time.perf_counter()
    results: dict[int, dict[str, Timing]] = {}
    moving: dict[int, dict[str, Timing]] = {}
    for k in sorted(set(ks) | set(moving_ks)):
        if k in ks:
            results[k] = run_case(f"k={k:<2d}", random_grasp(k, seed=k), T, 100 + k, backends)
        if k in moving_ks:        # right after the fixed-G rows, in the same process state
            moving[k] = run_case(f"k={k:<2d} moving G", random_grasp(k, seed=k), T, 100 + k,
                                 backends, moving=True)
    g_planar, source = planar_hand()
    print(f"planar two-finger hand: {source}")
    planar = run_case("planar hand", g_planar, T, 7, backends)

    for k, res in list(results.items()) + [("planar", planar)]:
        peer = res.get("cvxpy DPP")
        rows = [(t, peer) for name, t in res.items() if name != "cvxpy DPP"]
        print_table(f"k = {k} (speed-up against CVXPY DPP re-solve)", rows)
    for k, res in moving.items():
        peer = res.get("cvxpy DPP")
        rows = [(t, peer) for name, t in res.items() if name != "cvxpy DPP"] + [(peer, None)]
        print_table(f"k = {k}, G changing every tick (speed-up against CVXPY DPP re-solve, "
                    f"G a Parameter)", rows)

    # -- targets at k = 4 -------------------------------------------------------
    if 4 in results:
        r4 = results[4]
        dpp = r4["cvxpy DPP"].median
        ours = {b: r4[b] for b in backends if b in r4}
        fastest = min(ours, key=lambda b: ours[b].median)
        print("\n== targets (k = 4, spatial, track)")
        d = r4["clarabel"]
        print(f"default backend (clarabel) {dpp / d.median:6.1f}x faster than CVXPY DPP "
              f"(target >= 6x): {'MET' if dpp / d.median >= 6 else 'NOT MET'}")
        f = ours[fastest]
        ok = f.median <= 30e-6 and f.p99 <= 100e-6 and dpp / f.median >= 30
        print(f"fastest backend ({fastest}) median {f.median * 1e6:.1f} us, p99 "
              f"{f.p99 * 1e6:.1f} us, {dpp / f.median:.1f}x faster than DPP (targets <= 30 us, "
              f"<= 100 us, >= 30x): {'MET' if ok else 'NOT MET'}")
        if 4 in moving:
            m4 = moving[4]
            mdpp = m4["cvxpy DPP"].median
            print("-- the same with G changing every tick (no cache hits):")
            for b in backends:
                if b in m4:
                    t, tf = m4[b], r4.get(b)
                    extra = (f", {t.median / tf.median:4.2f}x its fixed-G median"
                             if tf is not None else "")
                    print(f"{b:>10}: median {t.median * 1e6:7.1f} us, p99 {t.p99 * 1e6:7.1f} "
                          f"us, {mdpp / t.median:6.1f}x faster than DPP{extra}")
            print(f"{'cvxpy DPP':>10}: median {mdpp * 1e6:7.1f} us, p99 "
                  f"{m4['cvxpy DPP'].p99 * 1e6:7.1f} us ({mdpp / dpp:4.2f}x its fixed-G median)")
        if 16 in results:
            for b in ours:
                if b in results[16]:
                    ratio = results[16][b].median / r4[b].median
                    print(f"{b:>10}: t(16)/t(4) = {ratio:4.2f} (linear bound 4.00): "
                          f"{'MET' if ratio <= 4 else 'NOT MET'}")

    # -- plot -------------------------------------------------------------------------
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plot")
    else:
        OUT.mkdir(exist_ok=True)
        fig, ax = plt.subplots(figsize=(7, 4.5))
        names = list(next(iter(results.values())).keys())
        for name in names:
            kk = [k for k in ks if name in results[k]]
            ax.plot(kk, [results[k][name].median * 1e6 for k in kk], "o-", label=f"{name} median")
            ax.plot(kk, [results[k][name].p99 * 1e6 for k in kk], ":", alpha=0.5,
                    color=ax.lines[-1].get_color())
        ax.set_xlabel("contacts k (point with friction)")
        ax.set_ylabel("time per tick [us] (solid median, dotted p99)")
        ax.set_yscale("log")
        ax.set_title("per-tick force allocation, track objective")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = OUT / "force_allocation.png"
        fig.savefig(path, dpi=120)
        print(f"\nplot: {path}")
    print(f"total benchmark time {time.perf_counter() - t_start:.0f} s")


if __name__ == "__main__":
    main()
