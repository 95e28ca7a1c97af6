"""Benchmark of the per-tick grasp update: ``GraspState.update(q, pose)`` against the
pre-split ``Grasp.update`` (the peer, same process).

Run from the repository root: ``python -m bench.grasp`` (or ``invoke bench --only grasp``).

The peer is a faithful copy of the algorithm ``Grasp.update`` used before the grasp
was split into structure and per-tick state (kept below as ``old_update``): validate
the pose by rebuilding the :class:`~gforce.hand.Object` (for a spatial object with an
inertia that is an ``eigvalsh`` per tick), evaluate each finger's ``fk`` and spatial
Jacobian through the public :class:`~gforce.chain.Chain` API, build each contact's
``B^T Ad^{-1}_{g_pc} J`` block with :func:`~gforce.grasp.hand_jacobian_block`, build
a new :class:`~gforce.grasp.Grasp` from 13 arguments and check the fingertips touch.

Two hands, each along a trajectory of configurations that keep the contacts (so
both paths run their touch check, as the default does):

* the thesis' planar two-finger hand (``gforce.models.two_finger_planar``) along
  Ex. 4.3's family and random reachable poses;
* a spatial hand of three 3R fingers (yaw, pitch, pitch) at 120 deg holding a
  sphere (point contacts with friction) that moves and turns a little.

Each operation is timed in ``ROUNDS`` interleaved rounds of ``N_TICKS`` ticks and
the round with the median median is reported (p99 from that round).  ``state.update``
runs the compiled chain kernel (one C call for every finger's ``J_h`` block and the
touch check's points); ``... NumPy engine`` is the same state on the NumPy path
(``GraspState(structure, engine="numpy")``), the reference it is checked against.

Targets: ``GraspState.update`` median <= 25 us (two-finger) and <= 50 us (3 x 3R).
"""

from __future__ import annotations

import math

import numpy as np

from bench.harness import Timing, measure_sequence, print_table
from gforce import lie
from gforce.chain import Chain
from gforce.grasp import Grasp, GraspState, hand_jacobian_block
from gforce.hand import Contact, Finger, Hand, Object
from gforce.models import two_finger_planar, two_link_ik
from gforce.surfaces import Sphere

__all__ = ["three_finger_sphere", "old_update", "main"]

TARGETS = {"two-finger planar": 25e-6, "3 x 3R spatial": 50e-6}
N_TICKS = 3000
ROUNDS = 5

RADIUS = 0.05            # m, the sphere
BASE_RADIUS = 0.12       # m, finger bases on a circle about the palm origin
LINKS = (0.08, 0.08)     # m


# ---------------------------------------------------------------------------
# The peer: Grasp.update before the structure/state split
# ---------------------------------------------------------------------------


def _palm_point(g_po: np.ndarray, p: np.ndarray, planar: bool) -> np.ndarray:
    p3 = np.array([p[0], p[1], 0.0]) if planar else p
    return g_po[:3, :3] @ p3 + g_po[:3, 3]


def _old_hand_jacobian(hand: Hand, g_po: np.ndarray, models: tuple, R_oc: np.ndarray,
                       p_oc: np.ndarray, qs: list[np.ndarray], planar: bool) -> np.ndarray:
    dims = [mo.dim for mo in models]
    J = np.zeros((sum(dims), hand.m))
    r0 = 0
    o = hand.joint_offsets
    R_po = g_po[:3, :3]
    for i, f in enumerate(hand.fingers):
        Js = f.jacobian(qs[i])
        if planar:
            R = R_po[:2, :2] @ R_oc[i]
            p = (_palm_point(g_po, p_oc[i], True))[:2]
            blk = hand_jacobian_block(R, p, Js[[0, 1, 5]], models[i])
        else:
            R = R_po @ R_oc[i]
            p = R_po @ p_oc[i] + g_po[:3, 3]
            blk = hand_jacobian_block(R, p, Js, models[i])
        J[r0:r0 + dims[i], o[i]:o[i + 1]] = blk
        r0 += dims[i]
    return J


def old_update(g: Grasp, q: np.ndarray, pose: np.ndarray) -> Grasp:
    """The pre-split ``Grasp.update(q, pose)`` (default touch tolerance), step by step."""
    st = g.structure
    assert st is not None and g.hand is not None and g.obj is not None
    obj = g.obj.with_pose(pose)
    qs = g.hand.split(q)
    J = _old_hand_jacobian(g.hand, obj.pose, st.models, st.rotations, st.positions, qs,
                           g.planar)
    new = Grasp(g.G, J, g.cones, g.planar, g.positions, g.rotations, g.hand, obj, g.contacts,
                np.concatenate(qs), g.contact_coordinates, st, st.cache)
    tol = st.touch_tol
    if tol is not None:
        for i, f in enumerate(g.hand.fingers):
            g_pf = f.pose(qs[i])
            p_f = g_pf[:3, :3] @ st.tip_points[i] + g_pf[:3, 3]
            p_o = _palm_point(obj.pose, st.positions[i], g.planar)
            if float(np.linalg.norm(p_f - p_o)) > tol:
                raise AssertionError(f"finger {i} lost its contact")
    return new


# ---------------------------------------------------------------------------
# The hands and their trajectories
# ---------------------------------------------------------------------------


def _yaw(i: int) -> float:
    return 2.0 * math.pi * i / 3.0


def three_finger_sphere() -> tuple[Hand, Object, list[Contact]]:
    """Three 3R fingers (yaw about z, two pitches about y) on a circle, pointing inward,
    and a 0.2 kg sphere of radius 5 cm with point contacts (mu = 0.5) at its equator."""
    l1, l2 = LINKS
    fingers = []
    for i in range(3):
        chain = Chain.revolute([[0, 0, 1], [0, 1, 0], [0, 1, 0]],
                               [[0, 0, 0], [0, 0, 0], [l1, 0, 0]],
                               lie.transform(None, [l1 + l2, 0.0, 0.0]))
        base = lie.transform(lie.rot_z(_yaw(i) + math.pi),
                             BASE_RADIUS * np.array([math.cos(_yaw(i)), math.sin(_yaw(i)), 0.0]))
        fingers.append(Finger(chain, base=base))
    obj = Object(Sphere(RADIUS), mass=0.2, inertia=0.4 * 0.2 * RADIUS ** 2 * np.eye(3))
    contacts = [Contact("point", 0.5, point=RADIUS * np.array([math.cos(_yaw(i)),
                                                              math.sin(_yaw(i)), 0.0]))
                for i in range(3)]
    return Hand(fingers), obj, contacts


def _sphere_ik(hand: Hand, contacts: list[Contact], pose: np.ndarray) -> np.ndarray:
    """Joint angles putting each (point) fingertip on its contact at object ``pose``."""
    l1, l2 = LINKS
    q = []
    for f, c in zip(hand.fingers, contacts, strict=True):
        p = pose[:3, :3] @ np.asarray(c.point) + pose[:3, 3]
        d = (lie.inverse(f.base) @ np.append(p, 1.0))[:3]
        yaw = math.atan2(d[1], d[0])
        # pitch about +y turns x towards -z: a planar 2-link problem in (r, -z)
        pitch, elbow = two_link_ik(np.array([math.hypot(d[0], d[1]), -d[2]]), l1, l2, -1.0)
        q += [yaw, pitch, -elbow]
    return np.array(q)


def _sphere_trajectory(hand: Hand, contacts: list[Contact], n: int
                       ) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for t in np.linspace(0.0, 2.0 * math.pi, n):
        p = [0.01 * math.sin(t), 0.01 * math.cos(t), 0.06 + 0.005 * math.sin(2 * t)]
        pose = lie.transform(lie.exp_so3(0.1 * np.array([math.sin(t), math.cos(t), 0.0])), p)
        out.append((_sphere_ik(hand, contacts, pose), pose))
    return out


def _planar_trajectory(n: int) -> tuple[Grasp, list[tuple[np.ndarray, np.ndarray]]]:
    model = two_finger_planar(mu=0.5)
    rng = np.random.default_rng(0)
    ticks = [model.configuration(t) for t in np.linspace(0.3, 0.9, n // 2)]
    for _ in range(n - len(ticks)):
        pose = np.array([rng.uniform(-0.2, 0.2), rng.uniform(1.0, 1.6), rng.uniform(-0.25, 0.25)])
        ticks.append((model.inverse_kinematics(pose), pose))
    order = rng.permutation(n)
    return model.grasp_at(0.47), [ticks[i] for i in order]


# ---------------------------------------------------------------------------
# Timing
# ---------------------------------------------------------------------------


def _rows(name: str, g: Grasp, ticks: list[tuple[np.ndarray, np.ndarray]]
          ) -> list[tuple[Timing, Timing | None]]:
    state = g.state()
    numpy_state = GraspState(g.structure, engine="numpy").update(g.q, g.obj.pose)
    assert state.engine == "compiled", "no C compiler and no cached chain kernel"
    poses = [g.obj.with_pose(pose).pose for _, pose in ticks]    # the form the peer gets
    for (q, pose), g4 in zip(ticks[:50], poses, strict=False):   # same answers first
        ref = old_update(g, q, g4)
        assert np.allclose(state.update(q, pose).J_h, ref.J_h, atol=1e-12)
        assert np.allclose(numpy_state.update(q, pose).J_h, state.J_h, rtol=0, atol=1e-12)
        assert np.allclose(g.update(q, pose).J_h, ref.J_h, atol=1e-12)
    n = len(ticks)
    ops = {
        f"{name}: state.update": lambda i: state.update(*ticks[i]),
        f"{name}: ... NumPy engine": lambda i: numpy_state.update(*ticks[i]),
        f"{name}: ... 4x4 pose": lambda i: state.update(ticks[i][0], poses[i]),
        f"{name}: Grasp.update": lambda i: g.update(*ticks[i]),
        "old Grasp.update": lambda i: old_update(g, ticks[i][0], poses[i]),
    }
    # ROUNDS interleaved rounds (the machine is shared): each operation's round with
    # the median median is reported
    runs: dict[str, list[Timing]] = {k: [] for k in ops}
    for _ in range(ROUNDS):
        for k, fn in ops.items():
            runs[k].append(measure_sequence(k, fn, n))
    pick = {k: sorted(v, key=lambda t: t.median)[len(v) // 2] for k, v in runs.items()}
    peer = pick.pop("old Grasp.update")
    return [(t, peer) for t in pick.values()]


def main() -> None:
    g2, planar_ticks = _planar_trajectory(N_TICKS)
    hand, obj, contacts = three_finger_sphere()
    sphere_ticks = _sphere_trajectory(hand, contacts, N_TICKS)
    q0, pose0 = sphere_ticks[0]
    g3 = Grasp.from_hand(hand, obj.with_pose(pose0), contacts, q0)
    rows = _rows("two-finger planar", g2, planar_ticks) + _rows("3 x 3R spatial", g3,
                                                                 sphere_ticks)
    print_table("per-tick grasp update (touch check on), peer: the pre-split Grasp.update", rows)
    print()
    for (ours, peer), (name, target) in zip((rows[0], rows[4]), TARGETS.items(), strict=True):
        met = "MET" if ours.median <= target else "NOT MET"
        print(f"target: {name} GraspState.update median <= {target * 1e6:.0f} us: {met} "
              f"({ours.median * 1e6:.1f} us, p99 {ours.p99 * 1e6:.1f} us; old path "
              f"{peer.median * 1e6:.1f} us, {ours.ratio_to(peer):.1f}x)")


if __name__ == "__main__":
    main()
