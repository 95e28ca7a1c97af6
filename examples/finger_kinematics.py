"""The thesis' planar 2-link finger (§5.3.3): kinematics, gravity compensation and
computed-torque control in a 1 kHz-style loop.  Run: python examples/finger_kinematics.py"""

import time

import numpy as np

from gforce import Chain

# Unit links in a vertical plane; masses (kg), CoM distances h_i and radii of gyration d_i (m).
m, h, d = np.array([1.0, 0.8]), np.array([0.5, 0.45]), np.array([0.3, 0.25])
finger = Chain.planar([1.0, 1.0], masses=m, inertias=m * d**2, com=h)
GRAVITY = (0.0, -9.81, 0.0)  # in the finger's plane: the default (-z) would do no work

q = np.array([0.4, 0.9])
g = finger.planar_fk(q)  # (3, 3): tool pose in SE(2)
J = finger.planar_jacobian(q, frame="space")  # (3, 2): rows (v_x, v_y, w_z)
print("fingertip at", g[:2, 2].round(4), "m; planar Jacobian (space):\n", J.round(4))
print("gravity compensation tau =", finger.gravity_torques(q, GRAVITY).round(4), "N m")

# Computed torque: tau = M(q) a + N(q, dq) with a = ddq_d + Kd de + Kp e.  One
# inverse_dynamics call is the same law as assembling M and N by hand.
Kp, Kd = 400.0, 40.0  # critically damped, 20 rad/s
dq = np.zeros(2)
a = Kp * (np.array([0.5, 0.8]) - q) - Kd * dq
tau = finger.inverse_dynamics(q, dq, a, GRAVITY)
assert np.allclose(tau, finger.mass_matrix(q) @ a + finger.bias_forces(q, dq, GRAVITY))
print("computed-torque step tau =", tau.round(4), "N m")

# 1 kHz loop: track q_d(t), simulate the finger with its own forward dynamics.
dt, ticks = 1e-3, 1000
q, dq = np.array([0.3, 1.0]), np.zeros(2)
times = np.empty(ticks)
for k in range(ticks):
    t = k * dt
    q_d = np.array([0.4 + 0.2 * np.sin(2 * t), 0.9 - 0.3 * np.sin(2 * t)])
    dq_d = np.array([0.4 * np.cos(2 * t), -0.6 * np.cos(2 * t)])
    ddq_d = np.array([-0.8 * np.sin(2 * t), 1.2 * np.sin(2 * t)])
    t0 = time.perf_counter()
    tip = finger.fk(q)[:2, 3]  # what a Cartesian controller would read this tick
    J = finger.planar_jacobian(q)
    tau = finger.inverse_dynamics(q, dq, ddq_d + Kd * (dq_d - dq) + Kp * (q_d - q), GRAVITY)
    times[k] = time.perf_counter() - t0
    ddq = finger.forward_dynamics(q, dq, tau, GRAVITY)  # the "plant"
    dq = dq + dt * ddq  # semi-implicit Euler
    q = q + dt * dq
err = np.abs(q - q_d).max()
print(f"after {ticks} ticks: tracking error {err:.2e} rad, tip at {tip.round(3)} m")
print(f"control work per tick: median {np.median(times) * 1e6:.0f} us, "
      f"p99 {np.percentile(times, 99) * 1e6:.0f} us (budget 1000 us)")
assert err < 1e-2
