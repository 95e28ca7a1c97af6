"""Open-loop torques that hold a grasped object still: the simplest input a run can take.

At a configuration ``q`` with the object at rest, the contact forces

    ``x = G^+ (-F_g) + P_eta x_o``                                    (eq. 5.19 at rest)

balance the object's weight ``F_g`` (body frame, no moment about the centre
of mass) with the least-squares part and add the internal force ``x_o`` (a
squeeze, projected onto ``eta(G)``), and the joint torques

    ``tau = J_h^T x + N_g(q)``                                       (eq. 5.23 at rest)

apply them while carrying the fingers' own weight ``N_g`` (each chain's
gravity torques, gravity turned into its base frame).  Held constant they
keep hand and object in equilibrium (until anything moves): the tests and
the MuJoCo cross-check drive the plant with them, and a controller author
can use them as a feed-forward term.

>>> import numpy as np
>>> from gforce.control import HandObjectSystem
>>> system = HandObjectSystem.two_finger_planar()
>>> s0 = system.initial_state()
>>> tau, x = static_hold(system.grasp(s0.q, s0.pose), system.hand, s0.q, system.gravity, 10.0)
>>> np.round(x, 6).tolist()                    # 4.905 N of the block's weight on each side
[4.905, 10.0, -4.905, 10.0]
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import as_vector
from ..grasp import Grasp, Hand

__all__ = ["static_hold"]


def static_hold(grasp: Grasp, hand: Hand, q: Any, gravity: Any, squeeze: Any = 0.0
                ) -> tuple[np.ndarray, np.ndarray]:
    """``(tau, x)``: joint torques (m,) N m and contact forces (n,) N holding the object still.

    ``grasp`` is the grasp at ``q`` (m,) (its object carries the pose and
    mass), ``hand`` its hand, ``gravity`` (3,) m/s^2 in the palm frame;
    ``squeeze`` the wanted internal force: a scalar (N along every contact
    normal) or an (n,) vector, projected onto ``eta(G)`` (module docstring).
    """
    obj = grasp.obj
    g = as_vector(gravity, "gravity", 3)
    pd = 2 if grasp.planar else 3
    F = np.zeros(grasp.d)
    F[:pd] = (obj.mass * (obj.pose[:3, :3].T @ g))[:pd]
    E = grasp.internal_force_basis()
    if np.ndim(squeeze) == 0:
        xo = np.zeros(grasp.n)
        o = grasp.offsets
        for i, cone in enumerate(grasp.cones):
            xo[o[i] + cone.normal_index] = float(squeeze)
    else:
        xo = as_vector(squeeze, "squeeze", grasp.n)
    x = np.linalg.pinv(grasp.G) @ (-F) + E @ (E.T @ xo)
    tau_g = np.concatenate([f.chain.gravity_torques(qi, f.base[:3, :3].T @ g)
                            for f, qi in zip(hand.fingers, hand.split(q), strict=True)])
    return grasp.J_h.T @ x + tau_g, x
