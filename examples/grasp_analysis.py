"""Grasp analysis (thesis §3.4): force closure, resisting a wrench, a certificate for
an impossible one, and the thesis' planar two-finger hand (Ex. 4.3).
Run: python examples/grasp_analysis.py"""

import numpy as np

from gforce import Grasp, InfeasibleWrench
from gforce.models import two_finger_planar

np.set_printoptions(precision=4, suppress=True)

# Three point contacts with friction (mu = 0.5) at 120 deg on a ball's equator.
# Normals are the ball's outward normals (radius 0.05 m): the contact frames' z
# axes point inward, so a finger that pushes has f_n >= 0.
th = np.deg2rad([0.0, 120.0, 240.0])
normals = np.column_stack([np.cos(th), np.sin(th), np.zeros(3)])
ball = Grasp.from_contacts(0.05 * normals, normals, "point", mu=0.5)
fc = ball.force_closure()
print(f"3 point contacts, mu = 0.5: force closure {bool(fc)}, margin {fc.margin:.4f} "
      "(N of cone margin per N of total squeeze)")

# Hold a 0.2 kg ball against gravity and a small twisting moment: the wrench the
# contacts must apply, (f, m) in N and N m in the ball's frame.
w = np.array([0.0, 0.0, 0.2 * 9.81, 0.0, 0.0, 0.01])
sol = ball.resist(w)
print("resist w =", w, "-> x =", sol.x)
print("  per-contact cone margins (N):", sol.cone_margins,
      f"| residual |Gx - w| = {np.abs(ball.G @ sol.x - w).max():.1e}")
# The minimum-norm force sits on the friction cones' boundary (margin 0): about to
# slip.  Adding an internal squeeze (G x_int = 0) buys margin at no wrench cost.
x = sol.x + 6.0 * fc.internal_force                       # a 2 N squeeze per finger
o = ball.offsets
print("  with a 2 N squeeze per finger: margins (N)",
      np.array([c.margin(x[o[i]:o[i + 1]]) for i, c in enumerate(ball.cones)]),
      f"| |Gx - w| = {np.abs(ball.G @ x - w).max():.1e}")

# Without friction the same contacts cannot push the ball along z: resist() raises
# with a certificate y -- no admissible contact force has y . G x > 0, yet y . w > 0.
slippery = Grasp.from_contacts(0.05 * normals, normals, "frictionless")
try:
    slippery.resist(w)
except InfeasibleWrench as e:
    y = np.asarray(e.certificate) + 0.0                 # (+ 0.0: no "-0." printed)
    print("frictionless: cannot resist w; certificate y =", y,
          f"(y . w = {y @ w:.4f} > support {e.support:.1e})")

# The thesis' planar two-finger hand (Figs. 4.6, 5.4) at theta_11 = 0.47 rad.
hand = two_finger_planar(mu=0.5)
g = hand.grasp_at(0.47)
print("\ntwo-finger hand at theta_11 = 0.47 rad, q =", g.q, "rad")
print("G (wrench (f_x, f_y, m_z) from x = (f_t1, f_n1, f_t2, f_n2)):\n", g.G)
print("J_h (contact velocities from joint rates):\n", g.J_h)
print(f"stable {g.is_stable()}, manipulable {g.is_manipulable()}, "
      f"force closure {bool(g.force_closure())}")
squeeze = np.array([0.0, 5.0, 0.0, 5.0])                  # 5 N inward at each contact
assert np.allclose(g.G @ squeeze, 0.0)                    # an internal force (eta(G))
print("joint torques for a 5 N squeeze tau = J_h^T x =", g.joint_torques(squeeze), "N m")

# In a control loop: build the grasp once, keep one GraspState and update its numbers
# every tick (q and the object pose); G and J_h are buffers rewritten in place.
state = g.state()
for theta11 in np.linspace(0.47, 0.60, 5):
    q, pose = hand.configuration(theta11)               # e.g. measured joints, estimated pose
    state.update(q, pose)                               # checks q, pose and the touch
    tau = state.J_h.T @ squeeze                         # the same 5 N squeeze, eq. 3.54
    print(f"theta_11 = {theta11:.3f}: tau = {tau} N m")
print("analysis of the last tick: force closure", bool(state.grasp().force_closure()))
