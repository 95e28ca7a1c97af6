"""Benchmark of gforce.chain on a 3-joint spatial arm: the compiled engine against the
NumPy engine (the reference), modern_robotics (the peer) and Pinocchio (C++), all in the
same process.

Run from the repository root: ``python -m bench.chain`` (or ``invoke bench --only chain``).
Every call gets a fresh joint configuration from a trajectory, so no per-q cache
is reused across calls; "all four" is one control tick at one q (fk, jacobian,
mass matrix, bias forces), where gforce shares its forward pass by design; "one
call" is ``Chain.kinematics(q, dq, out=...)``, the same four in one C call into
preallocated buffers.  The machine is shared: every operation is timed in
``ROUNDS`` interleaved rounds and the round with the median median is reported.

Targets: all four >= 20x faster than modern_robotics; the compiled engine's all
four within 4x of Pinocchio's (issue 13).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bench.harness import Timing, machine_probe, measure_sequence, print_table
from gforce import lie
from gforce.chain import Chain, spatial_inertia
from gforce.interop import SWAP, to_modern_robotics, to_pinocchio

__all__ = ["build_arm", "main"]

TARGET = 20.0  # required speed-up over modern_robotics, all four together
PIN_TARGET = 4.0  # the compiled all four within this factor of Pinocchio's
N_CALLS = 3000
ROUNDS = 5
GRAVITY = np.array([0.0, 0.0, -9.81])



def build_arm() -> Chain:
    """A 3R arm: yaw about z, then two pitch joints about y, 0.4 m and 0.3 m links."""
    axes = [[0, 0, 1], [0, 1, 0], [0, 1, 0]]
    points = [[0, 0, 0.1], [0, 0, 0.1], [0.4, 0, 0.1]]
    home = lie.transform(lie.rot_x(0.3), [0.7, 0.0, 0.1])
    L = np.array([lie.transform(p=p) for p in ([0, 0, 0.05], [0.2, 0, 0.1], [0.55, 0, 0.1])])
    G = np.array([
        spatial_inertia(2.0, np.diag([0.02, 0.02, 0.01])),
        spatial_inertia(1.5, np.diag([0.005, 0.03, 0.03])),
        spatial_inertia(0.8, np.diag([0.002, 0.01, 0.01]), com=[0.02, 0.0, 0.0]),
    ])
    return Chain.revolute(axes, points, home, link_frames=L, link_inertias=G)


def _rounds(ops: dict[str, tuple[Callable[[int], object], int]]) -> dict[str, Timing]:
    """Each operation timed in ROUNDS interleaved rounds; the round with the median median."""
    runs: dict[str, list[Timing]] = {k: [] for k in ops}
    for _ in range(ROUNDS):
        for k, (fn, n) in ops.items():
            runs[k].append(measure_sequence(k, fn, n))
    return {k: sorted(v, key=lambda t: t.median)[len(v) // 2] for k, v in runs.items()}


def main() -> None:
    import modern_robotics as mr

    print(f"== {machine_probe()}")
    chain = build_arm()
    assert chain.engine == "compiled", "no C compiler and no cached chain kernel"
    ref = build_arm().set_engine("numpy")
    rng = np.random.default_rng(0)
    qs = rng.uniform(-np.pi, np.pi, size=(N_CALLS + 100, 3))
    dqs = rng.normal(size=(N_CALLS + 100, 3))
    zero = np.zeros(3)
    no_tip = np.zeros(6)
    Slist, Mlist, Glist = to_modern_robotics(chain)
    home = chain.home
    out = chain.kinematics(qs[0], dqs[0])

    # Same answers before timing anything: compiled == NumPy (1e-12) == modern_robotics.
    worst = 0.0
    for q, dq in zip(qs[:200], dqs[:200], strict=True):
        k = chain.kinematics(q, dq, out=out)
        for a, b in ((chain.fk(q), ref.fk(q)), (chain.jacobian(q), ref.jacobian(q)),
                     (chain.mass_matrix(q), ref.mass_matrix(q)),
                     (chain.bias_forces(q, dq), ref.bias_forces(q, dq)), (k.M, ref.mass_matrix(q)),
                     (k.N, ref.bias_forces(q, dq)), (k.J_body, ref.jacobian(q))):
            worst = max(worst, float(np.max(np.abs(a - b))) / max(1.0, float(np.max(np.abs(b)))))
    assert worst <= 1e-12, worst
    q, dq = qs[0], dqs[0]
    assert np.allclose(chain.fk(q), mr.FKinSpace(home, Slist, q))
    assert np.allclose(chain.jacobian(q, "space"), SWAP @ mr.JacobianSpace(Slist, q))
    assert np.allclose(chain.mass_matrix(q), mr.MassMatrix(q, Mlist, Glist, Slist))
    assert np.allclose(chain.bias_forces(q, dq),
                       mr.InverseDynamics(q, dq, zero, GRAVITY, no_tip, Mlist, Glist, Slist))

    def four(c: Chain) -> Callable[[int], None]:
        def tick(i: int) -> None:
            q = qs[i]
            c.fk(q)
            c.jacobian(q)
            c.mass_matrix(q)
            c.bias_forces(q, dqs[i])
        return tick

    def mr_four(i: int) -> None:
        q = qs[i]
        mr.FKinSpace(home, Slist, q)
        mr.JacobianSpace(Slist, q)
        mr.MassMatrix(q, Mlist, Glist, Slist)
        mr.InverseDynamics(q, dqs[i], zero, GRAVITY, no_tip, Mlist, Glist, Slist)

    n = N_CALLS
    ops: dict[str, tuple[Callable[[int], object], int]] = {
        "gforce fk": (lambda i: chain.fk(qs[i]), n),
        "gforce jacobian (body)": (lambda i: chain.jacobian(qs[i]), n),
        "gforce mass_matrix": (lambda i: chain.mass_matrix(qs[i]), n),
        "gforce bias_forces": (lambda i: chain.bias_forces(qs[i], dqs[i]), n),
        "gforce all four (one tick)": (four(chain), n),
        "gforce kinematics() one call": (lambda i: chain.kinematics(qs[i], dqs[i], out=out), n),
        "NumPy engine all four": (four(ref), n // 3),
        "mr FKinSpace": (lambda i: mr.FKinSpace(home, Slist, qs[i]), n),
        "mr JacobianSpace": (lambda i: mr.JacobianSpace(Slist, qs[i]), n),
        "mr MassMatrix": (lambda i: mr.MassMatrix(qs[i], Mlist, Glist, Slist), n // 3),
        "mr InverseDynamics(ddq=0)": (lambda i: mr.InverseDynamics(
            qs[i], dqs[i], zero, GRAVITY, no_tip, Mlist, Glist, Slist), n),
        "mr all four": (mr_four, n // 3),
    }
    try:
        import pinocchio as pin

        model, fid = to_pinocchio(chain)
        data = model.createData()
    except ImportError:
        pin = None
    if pin is not None:
        pin.framesForwardKinematics(model, data, q)
        assert np.allclose(data.oMf[fid].homogeneous, chain.fk(q))
        M = np.triu(pin.crba(model, data, q))
        assert np.allclose(M + np.triu(M, 1).T, chain.mass_matrix(q))
        assert np.allclose(pin.nonLinearEffects(model, data, q, dq), chain.bias_forces(q, dq))
        local = pin.ReferenceFrame.LOCAL

        def pin_four(i: int) -> None:
            q = qs[i]
            pin.framesForwardKinematics(model, data, q)
            pin.computeFrameJacobian(model, data, q, fid, local)
            pin.crba(model, data, q)
            pin.nonLinearEffects(model, data, q, dqs[i])

        ops.update({
            "pin framesForwardKinematics": (
                lambda i: pin.framesForwardKinematics(model, data, qs[i]), n),
            "pin computeFrameJacobian": (
                lambda i: pin.computeFrameJacobian(model, data, qs[i], fid, local), n),
            "pin crba": (lambda i: pin.crba(model, data, qs[i]), n),
            "pin nonLinearEffects": (lambda i: pin.nonLinearEffects(model, data, qs[i], dqs[i]),
                                     n),
            "pin all four": (pin_four, n),
        })
    t = _rounds(ops)
    ours = [t[k] for k in ("gforce fk", "gforce jacobian (body)", "gforce mass_matrix",
                           "gforce bias_forces", "gforce all four (one tick)")]
    peers = [t[k] for k in ("mr FKinSpace", "mr JacobianSpace", "mr MassMatrix",
                            "mr InverseDynamics(ddq=0)", "mr all four")]
    print(f"compiled == NumPy engine on 200 ticks: largest relative difference {worst:.1e}; "
          f"{ROUNDS} interleaved rounds, the median one reported")
    print_table("gforce.chain (compiled engine) vs modern_robotics (3R spatial arm)",
                list(zip(ours, peers, strict=True)))
    tick, fast = t["gforce all four (one tick)"], t["gforce kinematics() one call"]
    print_table("compiled engine vs the NumPy engine (the reference)",
                [(tick, t["NumPy engine all four"]), (fast, t["NumPy engine all four"])])
    ratio = tick.ratio_to(t["mr all four"])
    pin_tick = None
    if pin is not None:
        pins = [t[k] for k in ("pin framesForwardKinematics", "pin computeFrameJacobian",
                               "pin crba", "pin nonLinearEffects", "pin all four")]
        pin_tick = pins[-1]
        # Pinocchio listed first: its "speed-up" column is how far ahead the C++ floor is.
        print_table("Pinocchio (C++) vs gforce.chain (compiled engine)",
                    list(zip(pins, ours, strict=True)) + [(pin_tick, fast)])

    print()
    met = "MET" if ratio >= TARGET else "NOT MET"
    print(f"target: all four >= {TARGET:.0f}x faster than modern_robotics: {met} "
          f"({ratio:.1f}x; {tick.median * 1e6:.1f} us vs {t['mr all four'].median * 1e6:.1f} us)")
    if pin_tick is not None:
        f = pin_tick.ratio_to(tick)
        met = "MET" if f <= PIN_TARGET else "NOT MET"
        print(f"target: all four within {PIN_TARGET:.0f}x of Pinocchio: {met} ({f:.2f}x; "
              f"{tick.median * 1e6:.2f} us vs {pin_tick.median * 1e6:.2f} us; the one-call "
              f"fast path {fast.median * 1e6:.2f} us, {pin_tick.ratio_to(fast):.2f}x)")


if __name__ == "__main__":
    main()
