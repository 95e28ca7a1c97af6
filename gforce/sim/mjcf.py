"""The same planar hand and object written as a MuJoCo model (MJCF), for an
independent cross-check of the plant.

:func:`planar_mjcf` writes the model of a planar ``HandObjectSystem`` (every
finger a chain of revolute joints about +-z, the object planar): one body per
link with its hinge, mass, centre of mass and inertia taken from the finger's
:class:`gforce.Chain` (link frames and spatial inertias), the object as a
body on two slide joints and a hinge (``qpos = (x, y, alpha)``, so its frame
is ``T(x, y) R(alpha)`` exactly as ``g_po``), and each fingertip pinned to
the object by an ``equality/connect`` between two sites that coincide at the
initial state.  One ``motor`` actuator (gear 1, unlimited) per joint takes
the joint torque.  Nothing here imports MuJoCo; the tests do.

MuJoCo enforces the connect constraints softly: ``solref = (timeconst,
dampratio)`` and ``solimp = (d0, d_width, width, ...)`` make each constraint
a critically damped spring-damper in constraint space whose reference
acceleration is ``-b v - k r`` with ``b = 2 / (d_width timeconst)`` and
``k = d / (d_width^2 timeconst^2)`` -- so the smaller ``timeconst`` (at least
two time steps) and the closer ``d`` to 1, the stiffer the pin.

>>> from gforce.control.system import HandObjectSystem
>>> xml = planar_mjcf(HandObjectSystem.two_finger_planar(), HandObjectSystem.two_finger_planar(
... ).initial_state())
>>> xml.count("<joint"), xml.count("<connect"), xml.count("<motor")
(7, 2, 4)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import ValidationError

__all__ = ["planar_mjcf", "object_qpos", "object_qvel"]


def _fmt(v: Any) -> str:
    return " ".join(f"{float(c):.17g}" for c in np.ravel(v))


def _rigid_parts(G: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass (3,) and rotational inertia about it (3, 3) of a spatial
    inertia ``[[m I, -m hat(c)], [m hat(c), I_c - m hat(c)^2]]`` (6, 6)."""
    m = float(G[0, 0])
    H = G[3:, :3] / m                      # hat(c)
    c = np.array([H[2, 1], H[0, 2], H[1, 0]])
    Ic = G[3:, 3:] + m * H @ H
    return m, c, 0.5 * (Ic + Ic.T)


def object_qpos(pose: np.ndarray) -> np.ndarray:
    """The object's ``qpos = (x, y, alpha)`` (m, m, rad) for a planar pose (4, 4)."""
    return np.array([pose[0, 3], pose[1, 3], np.arctan2(pose[1, 0], pose[0, 0])])


def object_qvel(pose: np.ndarray, twist: np.ndarray) -> np.ndarray:
    """The object's ``qvel`` (palm-frame velocity of its centre, ``w_z``) from its
    body twist ``(v_x, v_y, w_z)`` at ``pose`` (4, 4)."""
    return np.concatenate([pose[:2, :2] @ twist[:2], twist[2:]])


def planar_mjcf(system: Any, state0: Any, *, timestep: float = 1e-4,
                solref: tuple[float, float] = (4e-4, 1.0),
                solimp: tuple[float, ...] = (0.9999, 0.9999, 0.001, 0.5, 2.0),
                integrator: str = "RK4") -> str:
    """MJCF (str) of a planar ``system`` (``gforce.control.HandObjectSystem``) at
    ``state0`` (``q``, ``pose``): see the module docstring.

    ``timestep`` s, ``solref`` / ``solimp`` of the connect constraints (the
    defaults are stiff: ``timeconst`` = 4 time steps, ``d`` = 0.9999),
    ``integrator`` MuJoCo's (``"RK4"``, ``"Euler"``, ``"implicitfast"``).
    """
    if not system.planar:
        raise ValidationError("system", "planar_mjcf writes planar systems only")
    q0 = np.asarray(state0.q, dtype=float)
    grasp = system.grasp(q0, state0.pose)
    g = np.array([float(v) for v in system.gravity])
    lines = [
        '<mujoco model="gforce_planar_hand">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{timestep:.17g}" gravity="{_fmt(g)}" integrator="{integrator}" '
        'tolerance="1e-12" iterations="200" ls_tolerance="1e-12">',
        '    <flag contact="disable"/>',
        '  </option>',
        '  <worldbody>',
    ]
    act = []
    for i, f in enumerate(system.hand.fingers):
        ch = f.chain
        if not ch.is_planar or not np.allclose(f.base, np.eye(4)):
            raise ValidationError("system", "planar_mjcf needs planar chains with their base "
                                  "at the palm origin", index=i)
        S = ch.twists
        Lf = ch.link_frames
        Gi = ch.link_inertias
        prev = np.zeros(3)
        depth = 0
        for j in range(ch.n):
            v, w = S[j, :3], S[j, 3:]
            pt = np.cross(w, v)                       # the axis' point nearest the origin
            lines.append("  " * (depth + 2) + f'<body name="f{i}_l{j}" pos="{_fmt(pt - prev)}">')
            m, c, Ic = _rigid_parts(Gi[j])
            R = Lf[j][:3, :3]
            com = Lf[j][:3, :3] @ c + Lf[j][:3, 3] - pt
            I = R @ Ic @ R.T
            lines.append("  " * (depth + 3) + f'<joint name="f{i}_j{j}" type="hinge" '
                         f'axis="{_fmt(w)}" damping="0" armature="0" limited="false"/>')
            full = _fmt([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])
            lines.append("  " * (depth + 3) + f'<inertial pos="{_fmt(com)}" mass="{m:.17g}" '
                         f'fullinertia="{full}"/>')
            act.append(f'    <motor name="m{i}_{j}" joint="f{i}_j{j}" gear="1" '
                       'ctrllimited="false"/>')
            prev = pt
            depth += 1
        # the fingertip point, in the last body's frame at home: home @ tip point - joint point
        g_tip0 = ch.home
        tp = system.tip_points[i]
        p_home = g_tip0[:3, :3] @ tp + g_tip0[:3, 3]
        lines.append("  " * (depth + 2) + f'<site name="tip{i}" pos="{_fmt(p_home - prev)}"/>')
        for dd in range(depth, 0, -1):
            lines.append("  " * (dd + 1) + "</body>")
    obj = system.obj
    izz = float(obj.inertia)
    lines += [
        '    <body name="object" pos="0 0 0">',
        '      <joint name="obj_x" type="slide" axis="1 0 0" limited="false"/>',
        '      <joint name="obj_y" type="slide" axis="0 1 0" limited="false"/>',
        '      <joint name="obj_a" type="hinge" axis="0 0 1" limited="false"/>',
        f'      <inertial pos="0 0 0" mass="{obj.mass:.17g}" diaginertia="{_fmt([izz] * 3)}"/>',
    ]
    for i in range(system.k):
        p = grasp.positions[i]
        lines.append(f'      <site name="c{i}" pos="{_fmt([p[0], p[1], 0.0])}"/>')
    lines += ['    </body>', '  </worldbody>', '  <equality>']
    for i in range(system.k):
        lines.append(f'    <connect site1="tip{i}" site2="c{i}" solref="{_fmt(solref)}" '
                     f'solimp="{_fmt(solimp)}"/>')
    lines += ['  </equality>', '  <actuator>'] + act + ['  </actuator>', '</mujoco>']
    return "\n".join(lines) + "\n"
