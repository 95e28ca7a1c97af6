"""Benchmark of gforce.chain on a 3-joint spatial arm against modern_robotics
(the peer, same process) and Pinocchio (C++, for reference).

Run from the repository root: ``python -m bench.chain`` (or ``invoke bench --only chain``).
Every call gets a fresh joint configuration from a trajectory, so no per-q cache
is reused across calls; "all four" is one control tick at one q (fk, jacobian,
mass matrix, bias forces), where gforce shares its forward pass by design.
"""

from __future__ import annotations

import numpy as np

from bench.harness import Timing, measure_sequence, print_table
from gforce import lie
from gforce.chain import Chain, spatial_inertia
from gforce.interop import SWAP, to_modern_robotics, to_pinocchio

__all__ = ["build_arm", "main"]

TARGET = 20.0  # required speed-up over modern_robotics, all four together
N_CALLS = 3000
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


def main() -> None:
    import modern_robotics as mr

    chain = build_arm()
    rng = np.random.default_rng(0)
    qs = rng.uniform(-np.pi, np.pi, size=(N_CALLS + 100, 3))
    dqs = rng.normal(size=(N_CALLS + 100, 3))
    zero = np.zeros(3)
    no_tip = np.zeros(6)
    Slist, Mlist, Glist = to_modern_robotics(chain)
    home = chain.home

    # Same answers before timing anything.
    q, dq = qs[0], dqs[0]
    assert np.allclose(chain.fk(q), mr.FKinSpace(home, Slist, q))
    assert np.allclose(chain.jacobian(q, "space"), SWAP @ mr.JacobianSpace(Slist, q))
    assert np.allclose(chain.mass_matrix(q), mr.MassMatrix(q, Mlist, Glist, Slist))
    assert np.allclose(chain.bias_forces(q, dq),
                       mr.InverseDynamics(q, dq, zero, GRAVITY, no_tip, Mlist, Glist, Slist))

    def ours_four(i: int) -> None:
        q = qs[i]
        chain.fk(q)
        chain.jacobian(q)
        chain.mass_matrix(q)
        chain.bias_forces(q, dqs[i])

    def mr_four(i: int) -> None:
        q = qs[i]
        mr.FKinSpace(home, Slist, q)
        mr.JacobianSpace(Slist, q)
        mr.MassMatrix(q, Mlist, Glist, Slist)
        mr.InverseDynamics(q, dqs[i], zero, GRAVITY, no_tip, Mlist, Glist, Slist)

    n = N_CALLS
    ours = [
        measure_sequence("gforce fk", lambda i: chain.fk(qs[i]), n),
        measure_sequence("gforce jacobian (body)", lambda i: chain.jacobian(qs[i]), n),
        measure_sequence("gforce mass_matrix", lambda i: chain.mass_matrix(qs[i]), n),
        measure_sequence("gforce bias_forces",
                         lambda i: chain.bias_forces(qs[i], dqs[i]), n),
        measure_sequence("gforce all four (one tick)", ours_four, n),
    ]
    peers = [
        measure_sequence("mr FKinSpace", lambda i: mr.FKinSpace(home, Slist, qs[i]), n),
        measure_sequence("mr JacobianSpace", lambda i: mr.JacobianSpace(Slist, qs[i]), n),
        measure_sequence("mr MassMatrix",
                         lambda i: mr.MassMatrix(qs[i], Mlist, Glist, Slist), n // 3),
        measure_sequence("mr InverseDynamics(ddq=0)",
                         lambda i: mr.InverseDynamics(qs[i], dqs[i], zero, GRAVITY, no_tip,
                                                      Mlist, Glist, Slist), n),
        measure_sequence("mr all four", mr_four, n // 3),
    ]
    print_table("gforce.chain vs modern_robotics (3R spatial arm)",
                list(zip(ours, peers, strict=True)))
    ratio = ours[-1].ratio_to(peers[-1])

    pin_rows: list[tuple[Timing, Timing | None]] = []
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

        pins = [
            measure_sequence("pin framesForwardKinematics",
                             lambda i: pin.framesForwardKinematics(model, data, qs[i]), n),
            measure_sequence("pin computeFrameJacobian",
                             lambda i: pin.computeFrameJacobian(model, data, qs[i], fid, local),
                             n),
            measure_sequence("pin crba", lambda i: pin.crba(model, data, qs[i]), n),
            measure_sequence("pin nonLinearEffects",
                             lambda i: pin.nonLinearEffects(model, data, qs[i], dqs[i]), n),
            measure_sequence("pin all four", pin_four, n),
        ]
        # Pinocchio listed first: its "speed-up" column is how far ahead the C++ floor is.
        pin_rows = list(zip(pins, ours, strict=True))
        print_table("Pinocchio (C++, reference only) vs gforce.chain", pin_rows)

    print()
    met = "MET" if ratio >= TARGET else "NOT MET"
    print(f"target: all four >= {TARGET:.0f}x faster than modern_robotics: {met} "
          f"({ratio:.1f}x; {ours[-1].median * 1e6:.1f} us vs {peers[-1].median * 1e6:.1f} us)")
    if pin_rows:
        pin_tick = pin_rows[-1][0]
        print(f"distance to Pinocchio: gforce's tick is {pin_tick.ratio_to(ours[-1]):.0f}x "
              f"slower ({pin_tick.median * 1e6:.1f} us); pure NumPy per-call overhead "
              "(~1 us per array op) is the floor, compiled code would close it.")


if __name__ == "__main__":
    main()
