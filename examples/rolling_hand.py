"""Rolling fingertips in the hand: Theorem 5.3 on the thesis' planar two-finger hand.

Two 0.2 m balls at the fingertips hold the §5.3.3 block (1 kg, 2 m wide) and roll on
its sides while the hand turns it by 0.25 rad and lifts it 6 cm (a rest-to-rest
minimum-jerk motion, starting 3.6 cm off it).  The contacts move along the block
and round the balls, so ``G`` and ``J_h`` change every tick; the controller reads
the contact coordinates ``(u_f, u_o, psi)`` from the state (what tactile sensors
would give) and runs eq. 5.45 with the force loop ``delta``.

What a controller author copies:

1. a :class:`~gforce.control.HandObjectSystem` whose contacts roll (fingertip and
   object surfaces, ``Contact(..., rolling=True)``; here the named system with
   ``tip_radius``);
2. :func:`~gforce.control.rolling.check_rolling_trajectory` before running: the
   grasp's kinematics along the trajectory (stable, manipulable, curvature,
   charts) and Lemma 5.1's guaranteed decay rate ``delta - max ||G^+ G_dot||``;
3. ``CoordinatedController(system, trajectory, gains, law="thm5.3", delta=...)``
   called every tick with a :class:`~gforce.control.HandObjectState` carrying
   ``contact_coords`` (and ``contact_forces`` for the force loop) -- here by
   :func:`gforce.sim.simulate`, on a real hand by your own loop.

The figure (``rolling_hand.png``): the tracking error against eq. 5.50's designed
response, the internal-force error against Lemma 5.1's envelope, where the contacts
are on the block and on the balls, and the hand at five instants.

    python examples/rolling_hand.py [output-folder]      (default: a new temporary folder)
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from gforce.control import (
    CoordinatedController,
    Gains,
    HandObjectSystem,
    MinimumJerkPath,
    PlanarTrajectory,
)
from gforce.control.rolling import check_rolling_trajectory
from gforce.sim import simulate
from gforce.sim.plots import joint_points

DELTA = 8.0            # 1/s: the force loop of eqs. 5.45, 5.51
SQUEEZE = 10.0         # N along each inward normal (projected on eta(G) every tick)


def main(out: Path, t_final: float = 1.6, dt: float = 2e-3) -> dict:
    system = HandObjectSystem.two_finger_planar(tip_radius=0.2)
    y0 = system.obj.pose[1, 3]
    traj = PlanarTrajectory(MinimumJerkPath([0.02, y0 + 0.03, 0.0], [0.06, y0 + 0.06, 0.25],
                                            1.0))
    gains = Gains.from_damping(4.0, 1.0, d=3)                     # e'' + 8 e' + 16 e = 0

    check = check_rolling_trajectory(system, traj, t_final, delta=DELTA)
    rate = DELTA - check.max_Gp_Gdot
    print(f"check: the grasp stays stable and manipulable; max ||G^+ G_dot|| = "
          f"{check.max_Gp_Gdot:.3f} 1/s, so e_f decays at least at {rate:.3f} 1/s (Lemma 5.1)")

    controller = CoordinatedController(system, traj, gains, law="thm5.3", delta=DELTA,
                                       squeeze=SQUEEZE)
    res = simulate(system, controller, traj, t_final, dt, record_energy=False)
    res.write(out)

    e_model, _ = gains.predicted_error(res.e_p[0], res.e_v[0], res.t)
    ef = np.linalg.norm(res.e_f, axis=1)
    u_o = res.contact_coords[:, :, 2]                  # along each side of the block, m
    u_f = res.contact_coords[:, :, 1]                  # round each ball (longitude), rad
    print(f"final tracking error {np.abs(res.e_p[-1]).max():.2e} (from "
          f"{np.abs(res.e_p[0]).max():.2e}); |e_f| {ef[0]:.2f} N -> {ef[-1]:.2e} N")
    print(f"the contacts rolled {np.ptp(u_o, axis=0).round(4).tolist()} m along the block and "
          f"{np.ptp(u_f, axis=0).round(3).tolist()} rad round the balls")
    figure(system, res, e_model, ef, rate, out / "rolling_hand.png")
    print(f"rolling_hand.png, timeseries.csv and result.json in {out}")
    return {"final_error": float(np.abs(res.e_p[-1]).max()), "e_f": (float(ef[0]),
            float(ef[-1])), "rate_bound": rate}


def figure(system, res, e_model, ef, rate, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon

    t = res.t
    fig, ax = plt.subplots(2, 2, figsize=(11, 8))
    a = ax[0, 0]
    for k, name in enumerate(("x", "y", "alpha")):
        a.plot(t, res.e_p[:, k], label=f"e_p {name}")
        a.plot(t, e_model[:, k], "k:", lw=1)
    a.set(xlabel="t (s)", ylabel="m, rad", title="tracking error (dotted: eq. 5.50)")
    a.legend()
    a = ax[0, 1]
    a.semilogy(t, ef, label="|e_f|")
    a.semilogy(t, ef[0] * np.exp(-rate * t), "k:", label="Lemma 5.1 envelope")
    a.set(xlabel="t (s)", ylabel="N", title="internal-force error")
    a.legend()
    a = ax[1, 0]
    for i in range(system.k):
        a.plot(t, res.contact_coords[:, i, 2], label=f"contact {i}: u_o on the block (m)")
        a.plot(t, res.contact_coords[:, i, 1] - res.contact_coords[0, i, 1], "--",
               label=f"contact {i}: u_f round the ball (rad, from start)")
    a.set(xlabel="t (s)", title="contact coordinates")
    a.legend(fontsize=8)
    a = ax[1, 1]
    box = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    for j, shade in zip(np.linspace(0, len(t) - 1, 5).astype(int), np.linspace(0.8, 0.2, 5),
                        strict=True):
        g = res.pose[j]
        a.add_patch(Polygon(box @ g[:2, :2].T + g[:2, 3], closed=True, fill=False,
                            ec=str(shade)))
        for f, qi in zip(system.hand.fingers, system.hand.split(res.q[j]), strict=True):
            jp = joint_points(f, qi)
            a.plot(jp[:, 0], jp[:, 1], "-o", color=str(shade), ms=3)
            a.add_patch(Circle(jp[-1, :2], 0.2, fill=False, ec=str(shade)))
    a.set_aspect("equal")
    a.autoscale_view()
    a.set(title="the hand at five instants (light to dark)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="rolling_")))
