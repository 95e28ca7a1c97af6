"""An independent constrained plant for the control tests (not the simulator).

Given joint torques, it solves the hand + object + fixed-contact dynamics for
the accelerations and the contact forces (Lagrange multipliers) with the
finger dynamics of :class:`gforce.chain.Chain`, the hand Jacobian of
:meth:`gforce.grasp.Grasp.update`, ``(d/dt J_h) q'`` by central finite
differences along the constrained motion, and the object's Newton-Euler
equations written out here -- nothing from :mod:`gforce.control.dynamics`.
"""

from __future__ import annotations

import numpy as np
import pytest

from gforce import lie
from gforce.control import HandObjectSystem


def object_wrench_bias(system, pose, V):
    """``C_o + N_o`` of the object (body frame), written independently."""
    m = system.obj.mass
    R = pose[:3, :3]
    gb = R.T @ np.asarray(system.gravity)
    if system.planar:
        v = np.array([V[0], V[1], 0.0])
        w = np.array([0.0, 0.0, V[2]])
        f = m * np.cross(w, v) - m * gb
        return np.array([f[0], f[1], 0.0])
    v, w = V[:3], V[3:]
    I = system.obj.inertia
    return np.concatenate([m * np.cross(w, v) - m * gb, np.cross(w, I @ w)])


def object_inertia(system):
    m = system.obj.mass
    if system.planar:
        return np.diag([m, m, system.obj.inertia])
    Mo = np.zeros((6, 6))
    Mo[:3, :3] = m * np.eye(3)
    Mo[3:, 3:] = system.obj.inertia
    return Mo


def twist6(system, V):
    if system.planar:
        return np.array([V[0], V[1], 0.0, 0.0, 0.0, V[2]])
    return np.asarray(V, dtype=float)


def hand_bias(system, q, dq, pose, V, h=1e-6):
    """``(d/dt J_h) q'`` by central differences of ``J_h(q + s q', g exp(s V)) q'``."""
    def Jq(s):
        return system.grasp(q + s * dq, pose @ lie.exp_se3(s * twist6(system, V))).J_h @ dq
    return (Jq(h) - Jq(-h)) / (2 * h)


def finger_terms(system, q, dq):
    hand = system.hand
    m = hand.m
    M = np.zeros((m, m))
    N = np.zeros(m)
    qs, dqs = hand.split(q), hand.split(dq)
    o = hand.joint_offsets
    for i, f in enumerate(hand.fingers):
        g = f.base[:3, :3].T @ np.asarray(system.gravity)
        sl = slice(o[i], o[i + 1])
        M[sl, sl] = f.chain.mass_matrix(qs[i])
        N[sl] = f.chain.bias_forces(qs[i], dqs[i], g)
    return M, N


def respond(system, q, dq, pose, V, tau):
    """``(ddq, dV, x)``: the plant's accelerations and contact forces under ``tau``."""
    J = system.grasp(q, pose).J_h
    G = system.grasp(q, pose).G
    M, N = finger_terms(system, q, dq)
    Mo = object_inertia(system)
    bo = object_wrench_bias(system, pose, V)
    ch = hand_bias(system, q, dq, pose, V)
    m, d, n = M.shape[0], Mo.shape[0], G.shape[1]
    K = np.zeros((m + d + n, m + d + n))
    K[:m, :m] = M
    K[:m, m + d:] = J.T
    K[m:m + d, m:m + d] = Mo
    K[m:m + d, m + d:] = -G
    K[m + d:, :m] = J
    K[m + d:, m:m + d] = -G.T
    rhs = np.concatenate([tau - N, -bo, -ch])
    sol = np.linalg.solve(K, rhs)
    return sol[:m], sol[m:m + d], sol[m + d:]


def curve_pose(system, pose, V, A, s):
    """``g exp(s V + s^2/2 A)``: second-order curve with body velocity V, acceleration A."""
    return pose @ lie.exp_se3(twist6(system, s * np.asarray(V) + 0.5 * s * s * np.asarray(A)))


def consistent_state(system, rng, rotation=0.05, twist_scale=0.2):
    """A random state near the nominal grasp that satisfies the contact constraint.

    The object is shifted by ~5 % of the hand's size (planar: 0.05 m; spatial:
    5 mm) and turned by ~``rotation`` rad.
    """
    s0 = system.initial_state()
    if system.planar:
        d = np.array([0.05, 0.05, rotation]) * rng.standard_normal(3)
        p = s0.pose @ lie.exp_se3(np.array([d[0], d[1], 0.0, 0.0, 0.0, d[2]]))
    else:
        d = np.concatenate([0.005 * rng.standard_normal(3), rotation * rng.standard_normal(3)])
        p = s0.pose @ lie.exp_se3(d)
    V = twist_scale * rng.standard_normal(system.d)
    return system.initial_state(pose0=p, twist0=V)


def total_energy(system, q, dq, pose, V):
    """Kinetic plus gravitational potential energy of hand and object, J."""
    M, _ = finger_terms(system, q, dq)
    Mo = object_inertia(system)
    g = np.asarray(system.gravity)
    pe = -system.obj.mass * float(g @ pose[:3, 3])
    qs = system.hand.split(q)
    for i, f in enumerate(system.hand.fingers):
        pe += f.chain.potential_energy(qs[i], f.base[:3, :3].T @ g) - \
            float(g @ f.base[:3, 3]) * float(np.sum([f.chain.link_inertias[j][0, 0]
                                                    for j in range(f.n)]))
    return 0.5 * float(dq @ M @ dq) + 0.5 * float(V @ Mo @ V) + pe


@pytest.mark.parametrize("make", [HandObjectSystem.two_finger_planar,
                                  HandObjectSystem.three_finger_spatial,
                                  lambda: HandObjectSystem.three_finger_spatial("box", 4)],
                         ids=["planar", "sphere3", "box4"])
def test_plant_power_balance(make):
    """The plant is right: d/dt (kinetic + potential energy) = tau . q' (contacts do no work)."""
    system = make()
    rng = np.random.default_rng(3)
    s = consistent_state(system, rng)
    tau = rng.standard_normal(system.m) * (1.0 if system.planar else 0.01)   # N m
    ddq, dV, _ = respond(system, s.q, s.dq, s.pose, s.twist, tau)

    def energy(t):
        return total_energy(system, s.q + t * s.dq + 0.5 * t * t * ddq, s.dq + t * ddq,
                            curve_pose(system, s.pose, s.twist, dV, t), s.twist + t * dV)

    def central(h):
        return (energy(h) - energy(-h)) / (2 * h)

    dE = (4.0 * central(5e-5) - central(1e-4)) / 3.0       # Richardson: O(h^4)
    assert dE == pytest.approx(float(tau @ s.dq), rel=1e-6, abs=1e-9)
