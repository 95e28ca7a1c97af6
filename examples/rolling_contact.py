"""A spherical fingertip rolling on an ellipsoidal object (Montana's contact
equations, thesis Theorem 3.1).  Run: python examples/rolling_contact.py

The contact coordinates (u_f, u_o, psi) are integrated with the contact equations
while the fingertip pose is integrated from the same relative twist; at the end the
contact point computed from each body must coincide (the gap) and the normals must
be opposite."""

import numpy as np
from scipy.integrate import solve_ivp

from gforce import lie
from gforce.contact import (
    ContactCoordinates,
    body_twist_from_contact,
    contact_points,
    contact_pose,
    contact_rates,
)
from gforce.surfaces import Ellipsoid, Sphere

tip, obj = Sphere(0.02), Ellipsoid(0.06, 0.04, 0.03)  # m: a fingertip on an egg
c0 = ContactCoordinates(u_f=[0.1, 0.5], u_o=[0.2, -0.3], psi=0.4)


def twist(t):
    """Pure rolling (v = 0, no spin) in the fingertip's contact frame, rad/s."""
    return np.array([0.0, 0.0, 0.0, 0.6 * np.cos(3.0 * t), 0.8, 0.0])


def rhs(t, y):
    c = ContactCoordinates.from_vector(y[:5])
    g = np.eye(4)
    g[:3, :4] = y[5:].reshape(3, 4)
    rates = contact_rates(tip, obj, c, twist(t))  # (du_f, du_o, dpsi) and v_z
    dg = g @ lie.twist_hat(body_twist_from_contact(tip, c, twist(t)))  # g^-1 dg = V^b
    return np.concatenate([rates.as_vector(), dg[:3].ravel()])


g0 = contact_pose(tip, obj, c0)  # fingertip pose in the object frame, touching at c0
y0 = np.concatenate([c0.as_vector(), g0[:3].ravel()])
sol = solve_ivp(rhs, (0.0, 1.0), y0, method="DOP853", rtol=1e-10, atol=1e-12)
c1 = ContactCoordinates.from_vector(sol.y[:5, -1])
g1 = np.eye(4)
g1[:3, :4] = sol.y[5:, -1].reshape(3, 4)
cp = contact_points(tip, obj, c1, g1)  # object frame is the common frame

print(f"integrated {sol.t.size} steps ({sol.nfev} contact-equation evaluations)")
print(f"contact on the fingertip moved {np.linalg.norm(c1.u_f - c0.u_f):.3f} rad, "
      f"on the object {np.linalg.norm(c1.u_o - c0.u_o):.3f} rad, psi {c0.psi:.3f} -> {c1.psi:.3f}")
print(f"contact point now at {cp.p_o.round(5)} m on the object")
print(f"contact-point gap {cp.gap:.2e} m, normal error {cp.normal_error:.2e}")
assert cp.gap < 1e-6 and cp.normal_error < 1e-6
