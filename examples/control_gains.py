"""Gain design for the coordinated laws with python-control.

The laws of chapter 5 make the object's position error obey
``e'' + K_v e' + K_p e = 0``.  Design K_p, K_v from a natural frequency and
damping ratio or from LQR weights, read the closed-loop poles, and get the
error model as a ``control.StateSpace`` to compare a simulation with.

    python examples/control_gains.py
"""

from __future__ import annotations

import numpy as np

from gforce.control import Gains, UnstableGains


def main() -> None:
    # 1. natural frequency and damping ratio, per axis of (x, y, alpha) of a planar object
    g = Gains.from_damping(omega_n=[4.0, 4.0, 6.0], zeta=1.0, d=3, ki=10.0)
    print(g.describe())

    # 2. LQR weights on the double integrator e'' = u: position errors cost 100, velocity 1
    lqr = Gains.from_lqr(Q=np.r_[100.0 * np.ones(6), np.ones(6)], R=1.0, d=6)
    print("LQR:", np.round(np.diag(lqr.Kp), 3), np.round(np.diag(lqr.Kv), 3),
          "slowest decay", round(lqr.rate, 3), "1/s")

    # 3. the LTI error model and the error it predicts from an initial offset
    sys = g.error_model()                       # a control.StateSpace, state (e, e')
    print("error model:", sys.nstates, "states, poles", np.round(sorted(sys.poles().real), 3))
    t = np.linspace(0.0, 2.0, 5)
    e, _ = g.predicted_error(e0=[0.1, -0.05, 0.2], de0=[0, 0, 0], times=t)
    for ti, ei in zip(t, e, strict=True):
        print(f"  t = {ti:.1f} s  e = {np.round(ei, 5)}")

    # 4. the internal-force loop e_f + K_I int e_f = 0, also as a StateSpace
    print("force loop:", g.force_error_model(4).nstates, "states, K_I =", g.KI, "1/s")

    # 5. gains that would make the error grow are refused
    try:
        Gains.from_matrices(Kp=np.diag([4.0, 4.0, -1.0]), Kv=np.eye(3))
    except UnstableGains as err:
        print("refused:", str(err)[:90], "...")


if __name__ == "__main__":
    main()
