"""Coordinated control: one full control tick for the spatial 3x3 hand, against a peer stack.

**Row 1: one control tick** of :class:`gforce.control.CoordinatedController`
(Theorem 5.1, ``allocation="socp"``) for the spatial hand of three 3-joint
fingers holding a 0.2 kg ball under gravity
(:meth:`gforce.control.HandObjectSystem.three_finger_spatial`), tracking a
6-DOF circle (roll-pitch-yaw parametrisation): kinematics, dynamics, the
grasp update (``J_h``, ``(d/dt J_h) q'``), the position loop, the allocation
(track ``G^+ w + x_o^d`` with a 2 N squeeze, cones with a 0.1 N margin, joint
torques within +-0.5 N m) and the torques.  The states are 2000 consistent
hand-object states along the trajectory, 1 ms apart, with a small tracking
error (precomputed; only the tick is timed).

Peer (same states, same trajectory, same gains, same problem): the tick built
from a straightforward stack -- modern_robotics ``FKinSpace``,
``JacobianSpace``, ``MassMatrix`` and ``InverseDynamics`` per finger, the
Jacobian rate from ``mr.ad`` products, ``J_h`` and ``c_h`` assembled with
NumPy, and a CVXPY problem built once with parameters (DPP) and re-solved by
Clarabel every tick.  The peer reuses gforce's trajectory and roll-pitch-yaw
error (both stacks pay the same for them).  Its torques are checked against
ours (the largest difference is printed).

Targets (issue 10): median <= 300 us with the default backend, <= 120 us
with the fastest; the ratio to the peer is printed.

**Row 2: the 16-joint tick** (issue 13): the same tick (Theorem 5.2 -- the
fingers are redundant -- with the same allocation) for four Allegro-like
fingers of 4 joints holding a ball
(:meth:`gforce.control.HandObjectSystem.four_finger_hand`) along the same kind
of trajectory, with every allocation (analytic, and socp with each backend:
clarabel, qp, codegen, fast), against the same peer stack built for that hand
(modern_robotics per finger, ``J_h^+`` by ``numpy.linalg.pinv`` with the same
posture term, CVXPY DPP) in the same rounds.  Also: the tick with the NumPy
reference law (``compiled=False``) and with NumPy law and dynamics (the whole
reference path), the dynamics update alone, and where the tick's time goes --
``Trajectory.at_into``, the one C call (dynamics, position loop, law), the
allocation (its solutions' ``total_time``) and the rest -- each part timed
alone in the same rounds.  The controllers screen the torque limits (the
default ``torque_screening=True``: the allocation without the torque rows
first, kept when its torques are within the limits); the rows "no tau limits"
drop the limits altogether.  Target: median <= 60 us with the fast path (the
fastest backend).  The machine is shared,
so every row is timed in ``--rounds`` interleaved rounds (ours over all
``--ticks`` states, the peer over ``--peer-ticks`` of them) and the round with
the median median is reported (p99 from that round).  The garbage collector
is collected and disabled while a round is timed, for ours and the peer alike.

    python -m bench.control [--ticks 2000] [--rounds 5] [--peer-ticks 200]
"""

from __future__ import annotations

import argparse
import gc
import math

import cvxpy as cp
import modern_robotics as mr
import numpy as np

from bench.harness import Timing, machine_probe, measure_sequence, print_table
from gforce import lie
from gforce.control import (
    CoordinatedController,
    Gains,
    HandObjectDynamics,
    HandObjectState,
    HandObjectSystem,
)
from gforce.control.trajectory import spatial_circle
from gforce.forces import available_backends
from gforce.forces.allocator import default_backend

SQUEEZE = 2.0       # N along each normal (projected onto eta(G))
MARGIN = 0.1        # N
TORQUE_LIMIT = 0.5  # N m
DT = 1e-3           # s


def setup(ticks: int, system: HandObjectSystem | None = None):
    """The system (default the 3x3 hand), the trajectory, the gains and ``ticks``
    consistent states along it."""
    system = HandObjectSystem.three_finger_spatial() if system is None else system
    traj = spatial_circle(system.obj.pose[:3, 3], 0.01, tilt=(0.1, 0.1, 0.15), omega=2.0)
    gains = Gains.from_damping(20.0, 1.0, d=6)
    rng = np.random.default_rng(0)
    states = []
    q = system.q_nominal
    for i in range(ticks):
        t = i * DT
        ref = traj.at(t)
        off = np.concatenate([0.0005 * np.sin([t, 2 * t, 3 * t]),
                              0.01 * np.cos([t, 2 * t, 3 * t])])
        pose = ref.pose @ lie.exp_se3(off)
        q = system.inverse_kinematics(pose, q)
        V = ref.twist + 0.01 * rng.standard_normal(6)
        g = system.grasp(q, pose)
        dq = g.joint_velocity(V).qdot
        states.append(HandObjectState(q.copy(), dq, pose, V, t))
    return system, traj, gains, states


# ---------------------------------------------------------------------------
# The peer: modern_robotics + CVXPY (DPP)
# ---------------------------------------------------------------------------

class PeerTick:
    """The same tick from modern_robotics, NumPy and a parametrised CVXPY problem."""

    def __init__(self, system: HandObjectSystem, ctl: CoordinatedController) -> None:
        self.system, self.ctl = system, ctl
        # Theorem 5.2 (redundant fingers): J_h^+ from NumPy's pinv and the same posture
        # term as ours, z = -K_nv q' - K_np (q - q_nominal)
        self.redundant = ctl.law == "thm5.2"
        self.posture = (25.0, 10.0, system.q_nominal)
        self.param, self.traj, self.gains = ctl.param, ctl.trajectory, ctl.gains
        grasp = system.grasp()
        self.G = grasp.G
        self.Gp = np.linalg.pinv(self.G)
        self.R_oc, self.p_oc = grasp.rotations, grasp.positions
        self.g = np.asarray(system.gravity)
        self.fingers = []
        for f in system.hand.fingers:
            ch = f.chain
            S = (lie.adjoint(f.base) @ ch.twists.T)               # (6, n) (v, w)
            Slist = np.vstack([S[3:], S[:3]])                     # mr: (w, v)
            home = f.base @ ch.home
            frames, Glist = [], []
            for j in range(ch.n):
                G6 = ch.link_inertias[j]
                m = G6[0, 0]
                c = lie.vee(G6[3:, :3]) / m
                Ic = G6[3:, 3:] + m * lie.hat(c) @ lie.hat(c)
                L = (f.base @ ch.link_frames[j]).copy()
                L[:3, 3] = L[:3, :3] @ c + L[:3, 3]
                frames.append(L)
                Gm = np.zeros((6, 6))
                Gm[:3, :3] = Ic
                Gm[3:, 3:] = m * np.eye(3)
                Glist.append(Gm)
            Mlist = [frames[0]] + [mr.TransInv(frames[j - 1]) @ frames[j]
                                   for j in range(1, ch.n)] + [mr.TransInv(frames[-1]) @ home]
            self.fingers.append((Slist, home, Mlist, Glist, ch.n))
        obj = system.obj
        self.Mo = np.zeros((6, 6))
        self.Mo[:3, :3] = obj.mass * np.eye(3)
        self.Mo[3:, 3:] = obj.inertia
        self.mass, self.Io = obj.mass, obj.inertia
        n, m = self.G.shape[1], system.m
        self.x = cp.Variable(n)
        self.w = cp.Parameter(6)
        self.xref = cp.Parameter(n)
        self.JT = cp.Parameter((m, n))
        self.tau0 = cp.Parameter(m)
        cons = [self.G @ self.x == self.w]
        for i, cone in enumerate(grasp.cones):
            xi = self.x[3 * i:3 * i + 3]
            cons.append(cp.SOC(cone.mu * (xi[2] - MARGIN), xi[:2]))
        tau = self.JT @ self.x + self.tau0
        cons += [tau <= TORQUE_LIMIT, tau >= -TORQUE_LIMIT]
        self.prob = cp.Problem(cp.Minimize(cp.sum_squares(self.x - self.xref)), cons)
        assert self.prob.is_dpp()
        e = np.zeros(n)
        for i, cone in enumerate(grasp.cones):
            e[3 * i + cone.normal_index] = SQUEEZE
        E = ctl.internal_force_basis
        self.xod = E @ (E.T @ e)

    def __call__(self, t: float, s: HandObjectState) -> np.ndarray:
        m = self.system.m
        M = np.zeros((m, m))
        N = np.zeros(m)
        n = self.G.shape[1]
        J = np.zeros((n, m))
        ch = np.zeros(n)
        R_po, p_po = s.pose[:3, :3], s.pose[:3, 3]
        wo = R_po @ s.twist[3:]
        o = 0
        for i, (Slist, home, Mlist, Glist, nj) in enumerate(self.fingers):
            q, dq = s.q[o:o + nj], s.dq[o:o + nj]
            mr.FKinSpace(home, Slist, q)
            Js = mr.JacobianSpace(Slist, q)                        # (w, v) rows
            M[o:o + nj, o:o + nj] = mr.MassMatrix(q, Mlist, Glist, Slist)
            N[o:o + nj] = mr.InverseDynamics(q, dq, np.zeros(nj), self.g, np.zeros(6),
                                             Mlist, Glist, Slist)
            V = np.zeros(6)
            A = np.zeros(6)
            for j in range(nj):                                    # J_s' q' = sum ad_V xi dq
                V = V + Js[:, j] * dq[j]
                A = A + mr.ad(V) @ Js[:, j] * dq[j]
            Jw, Jv = Js[:3], Js[3:]
            R = R_po @ self.R_oc[i]
            p = R_po @ self.p_oc[i] + p_po
            J[3 * i:3 * i + 3, o:o + nj] = R.T @ (Jv - mr.VecToso3(p) @ Jw)
            wt, vt = V[:3], V[3:]
            pdot = vt + np.cross(wt, p)
            acc = A[3:] + np.cross(A[:3], p) + np.cross(wt - wo, pdot)
            ch[3 * i:3 * i + 3] = R.T @ acc
            o += nj
        ref = self.traj.at(t)
        dV, _, _ = self.param.reference(s.pose, s.twist, ref.pose, ref.twist, ref.accel,
                                        self.gains.Kp, self.gains.Kv, t)
        v, w_ = s.twist[:3], s.twist[3:]
        bo = np.concatenate([self.mass * (np.cross(w_, v) - R_po.T @ self.g),
                             np.cross(w_, self.Io @ w_)])
        wrench = self.Mo @ dV + bo
        if self.redundant:
            Jp = np.linalg.pinv(J)
            kp, kv, qr = self.posture
            z = -kv * s.dq - kp * (s.q - qr)
            qdd = Jp @ (self.G.T @ dV - ch) + z - Jp @ (J @ z)
        else:
            qdd = np.linalg.solve(J, self.G.T @ dV - ch)
        tau0 = M @ qdd + N
        self.w.value = wrench
        self.xref.value = self.Gp @ wrench + self.xod
        self.JT.value = J.T
        self.tau0.value = tau0
        self.prob.solve(solver=cp.CLARABEL)
        return tau0 + J.T @ self.x.value


def time_round(name: str, fn, states, ticks: int,
               alloc: list[float] | None = None) -> tuple[Timing, list[np.ndarray]]:
    """One timed pass of ``fn(t, state)`` over ``ticks`` states (after 20 untimed ones);
    a controller's allocation times (its solutions' ``total_time``) go to ``alloc``."""
    taus: list[np.ndarray] = []

    def tick(i: int) -> None:
        s = states[i % len(states)]
        taus.append(fn(s.t, s))
        if alloc is not None and fn.last.solution is not None:
            alloc.append(fn.last.solution.total_time)

    gc.collect()
    gc.disable()
    try:
        timing = measure_sequence(name, tick, ticks, warmup=20)
    finally:
        gc.enable()
    return timing, taus[20:]


def median_round(rounds: list[Timing]) -> Timing:
    """The round whose median is the median of the rounds' medians."""
    return sorted(rounds, key=lambda r: r.median)[len(rounds) // 2]


def section_rows(ctl: CoordinatedController, states) -> dict[str, object]:
    """The one C call of the 16-joint tick, timed alone: the state copied in, the
    desired motion (evaluated by the kernel itself for the sinusoid trajectory used
    here), dynamics, position loop and law."""
    law = ctl._law
    traj = ctl.trajectory
    hk = law.hand
    assert traj is ctl._traj_compiled, "the benchmark's trajectory is evaluated in C"

    def c_call(t: float, s: HandObjectState) -> int:
        hk._q[:] = s.q
        hk._dq[:] = s.dq
        hk._pose[:] = s.pose
        hk._tw[:] = s.twist
        law.t[0] = t
        return law.run()

    def trajectory_at_into(t: float, s: HandObjectState) -> None:
        traj.at_into(t, law.desired)

    return {"  C call": c_call, "  trajectory.at_into (Python)": trajectory_at_into}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--peer-ticks", type=int, default=200)
    args = ap.parse_args()
    print(f"== {machine_probe()}")
    system, traj, gains, states = setup(args.ticks)
    sys16, traj16, gains16, states16 = setup(args.ticks, HandObjectSystem.four_finger_hand())
    opts = dict(allocation="socp", squeeze=SQUEEZE, margin=MARGIN, torque_limit=TORQUE_LIMIT)
    backends = [b for b in available_backends() if b != "cvxpy"]
    default_be = default_backend()
    rows = {f"tick socp {be}": CoordinatedController(system, traj, gains, backend=be, **opts)
            for be in backends}
    an = CoordinatedController(system, traj, gains, squeeze=SQUEEZE)
    rows["tick analytic (no allocation)"] = an
    rows16 = {f"16-joint socp {be}": CoordinatedController(sys16, traj16, gains16, backend=be,
                                                           law="thm5.2", **opts)
              for be in backends}
    rows16["16-joint analytic"] = CoordinatedController(sys16, traj16, gains16, law="thm5.2",
                                                        squeeze=SQUEEZE)
    # without torque limits: what the exact-cone solvers cost without the 2 m torque rows
    # (the fast solver keeps them in its Schur complement)
    no_limits = {k: v for k, v in opts.items() if k != "torque_limit"}
    for be in ("qp", "fast"):
        if be in backends:
            rows16[f"16-joint socp {be}, no tau limits"] = CoordinatedController(
                sys16, traj16, gains16, backend=be, law="thm5.2", **no_limits)
    fast16 = "qp" if "qp" in backends else backends[0]          # the fastest on main
    # the NumPy reference law (compiled=False) on the compiled dynamics, and on the NumPy
    # dynamics too (the whole reference path)
    rows16[f"16-joint socp {fast16}, NumPy law"] = CoordinatedController(
        sys16, traj16, gains16, backend=fast16, law="thm5.2", compiled=False, **opts)
    ref16 = CoordinatedController(sys16, traj16, gains16, backend=fast16, law="thm5.2",
                                  compiled=False, **opts)
    ref16.dynamics = HandObjectDynamics(sys16, compiled=False)
    rows16[f"16-joint socp {fast16}, all NumPy"] = ref16
    dyn16 = rows16["16-joint analytic"].dynamics
    assert dyn16.compiled, "no C compiler and no cached control kernel"
    assert all(c.compiled for n, c in rows16.items() if "NumPy" not in n)

    def dyn_update(t: float, s: HandObjectState) -> np.ndarray:
        return dyn16.update(s.q, s.dq, s.pose, s.twist).N
    peer_ctl = CoordinatedController(system, traj, gains, backend=default_be, **opts)
    peer_fn = PeerTick(system, peer_ctl)
    peer16_fn = PeerTick(sys16, rows16[f"16-joint socp {default_be}"])
    sections = section_rows(rows16["16-joint analytic"], states16)
    timings: dict[str, list[Timing]] = {name: [] for name in (*rows, *rows16, "dyn16",
                                                               *sections)}
    alloc16: dict[str, list[Timing]] = {name: [] for name in rows16}
    peer_rounds: list[Timing] = []
    peer16_rounds: list[Timing] = []
    ours_taus: list[np.ndarray] = []
    peer_taus: list[np.ndarray] = []
    peer16_taus: list[np.ndarray] = []
    taus16: dict[str, list[np.ndarray]] = {}
    for r in range(args.rounds):
        for name, ctl in rows.items():
            tm, taus = time_round(name, ctl, states, args.ticks)
            timings[name].append(tm)
            if r == 0 and name == f"tick socp {default_be}":
                ours_taus = taus
        for name, ctl in rows16.items():
            at: list[float] = []
            tm, taus = time_round(name, ctl, states16, args.ticks, at)
            timings[name].append(tm)
            if at:
                alloc16[name].append(Timing("  allocation (allocator.solve)",
                                            float(np.median(at)),
                                            float(np.percentile(at, 99)), len(at)))
            if r == 0:
                taus16[name] = taus
        for name, fn in sections.items():
            timings[name].append(time_round(name, fn, states16, args.ticks)[0])
        timings["dyn16"].append(time_round("16-joint dynamics.update", dyn_update, states16,
                                           args.ticks)[0])
        tm, taus = time_round("mr + CVXPY DPP", peer_fn, states, args.peer_ticks)
        peer_rounds.append(tm)
        if r == 0:
            peer_taus = taus
        tm, taus = time_round("mr + CVXPY DPP, 16 joints", peer16_fn, states16,
                              args.peer_ticks)
        peer16_rounds.append(tm)
        if r == 0:
            peer16_taus = taus
    best = {name: median_round(ts) for name, ts in timings.items()}
    peer = median_round(peer_rounds)
    peer16 = median_round(peer16_rounds)
    default = best[f"tick socp {default_be}"]
    fastest_be = min(backends, key=lambda b: best[f"tick socp {b}"].median)
    fastest = best[f"tick socp {fastest_be}"]
    print(f"system: {system.name} (m = {system.m}, n = {system.hand.k * 3}), compiled "
          f"kernel: {an.dynamics.compiled}, compiled law: {an.compiled}; {args.rounds} "
          f"interleaved rounds of {args.ticks} ticks (peer: {args.peer_ticks}); the round "
          f"with the median median is shown")
    print_table("one control tick, 3x3 spatial hand (Theorem 5.1, socp allocation)",
                [(best[f"tick socp {b}"], peer) for b in backends]
                + [(best["tick analytic (no allocation)"], peer)])
    dmax = max(float(np.abs(a - b).max()) for a, b in zip(ours_taus, peer_taus, strict=False))
    print(f"largest |tau_ours - tau_peer| over {len(peer_taus)} ticks: {dmax:.2e} N m")
    print(f"default backend ({default_be}): median {default.median * 1e6:.1f} us "
          f"(target <= 300 us) -> {'met' if default.median <= 300e-6 else 'MISSED'}; "
          f"{default.ratio_to(peer):.3g}x the peer")
    print(f"fastest backend ({fastest_be}): median {fastest.median * 1e6:.1f} us "
          f"(target <= 120 us) -> {'met' if fastest.median <= 120e-6 else 'MISSED'}; "
          f"{fastest.ratio_to(peer):.3g}x the peer")
    assert math.isfinite(dmax)

    # -- the 16-joint hand --------------------------------------------------------
    print(f"\nsystem: {sys16.name} (m = {sys16.m}, n = {sys16.n}, law thm5.2), compiled "
          f"kernel: {dyn16.compiled}")
    pairs = [(best[f"16-joint socp {b}"], peer16) for b in backends]
    pairs += [(best[name], peer16) for name in rows16 if name.endswith("no tau limits")]
    pairs += [(best["16-joint analytic"], peer16),
              (best[f"16-joint socp {fast16}, NumPy law"], best[f"16-joint socp {fast16}"]),
              (best[f"16-joint socp {fast16}, all NumPy"], best[f"16-joint socp {fast16}"]),
              (best["dyn16"], None)]
    print_table("one control tick, 16-joint hand (peer: mr + CVXPY DPP on the same hand; "
                "NumPy rows: against the compiled tick of the same backend)", pairs)
    d16p = max(float(np.abs(a - b).max()) for a, b in
               zip(taus16[f"16-joint socp {default_be}"], peer16_taus, strict=False))
    print(f"largest |tau_ours - tau_peer| over {len(peer16_taus)} ticks: {d16p:.2e} N m")
    a, b = taus16[f"16-joint socp {fast16}"], taus16[f"16-joint socp {fast16}, all NumPy"]
    d16 = max(float(np.abs(x - y).max()) for x, y in zip(a, b, strict=True))
    a2 = taus16[f"16-joint socp {fast16}, NumPy law"]
    d16l = max(float(np.abs(x - y).max()) for x, y in zip(a, a2, strict=True))
    print(f"largest |tau_compiled - tau_NumPy| over {len(a)} ticks: law {d16l:.2e} N m, "
          f"law and dynamics {d16:.2e} N m")
    fastest16_be = min(backends, key=lambda b: best[f"16-joint socp {b}"].median)
    t16 = best[f"16-joint socp {fastest16_be}"]
    t_c = best["  C call"]
    print(f"the trajectory in Python (Trajectory.at_into, not on the tick's path: the kernel "
          f"evaluates this one): {best['  trajectory.at_into (Python)'].median * 1e6:.1f} us")
    for be in dict.fromkeys((fastest16_be, default_be)):
        name = f"16-joint socp {be}"
        tk, al = best[name], median_round(alloc16[name])
        parts = [("  C call (traj., dyn., loop, law)", t_c.median),
                 ("  allocation (allocator.solve)", al.median)]
        print(f"\nwhere the 16-joint tick ({be}, median {tk.median * 1e6:.1f} us) goes "
              f"(medians, each part timed alone in the same rounds):")
        for label, v in parts:
            print(f"{label:<34}{v * 1e6:10.1f}")
        print(f"{'  the rest (Python glue, checks)':<34}"
              f"{(tk.median - sum(v for _, v in parts)) * 1e6:10.1f}")
    print(f"\n16-joint tick, fastest backend ({fastest16_be}): median {t16.median * 1e6:.1f} us "
          f"(target <= 60 us) -> {'met' if t16.median <= 60e-6 else 'MISSED'}; analytic "
          f"{best['16-joint analytic'].median * 1e6:.1f} us; "
          f"{t16.ratio_to(peer16):.3g}x the peer; "
          f"{t16.median / best[f'tick socp {fastest16_be}'].median:.2f}x the 3x3 tick")
    assert math.isfinite(d16) and d16 < 1e-8 and d16l < 1e-8 and math.isfinite(d16p)


if __name__ == "__main__":
    main()
