"""Export a :class:`~gforce.chain.Chain` to other robotics libraries.

For users who want to check gforce against, or hand a chain over to,
modern_robotics (Lynch & Park) or Pinocchio.  Both are optional: neither is
imported until it is asked for, and a missing one raises
:class:`~gforce.errors.BackendUnavailable`.

Conventions differ: modern_robotics orders twists and spatial inertias
angular part first, ``(w, v)``; gforce orders them ``(v, w)``
(docs/conventions.md).  :data:`SWAP` converts between the two.

>>> from gforce.chain import Chain
>>> c = Chain.planar([1.0, 1.0], masses=[1.0, 1.0])
>>> Slist, Mlist, Glist = to_modern_robotics(c)
>>> Slist.shape, len(Mlist), len(Glist)
((6, 2), 3, 2)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import lie
from .chain import Chain
from .errors import BackendUnavailable, ValidationError

__all__ = ["SWAP", "to_modern_robotics", "to_pinocchio"]

#: (6, 6) permutation ``(v, w) <-> (w, v)``; its own inverse.
SWAP = np.block([[np.zeros((3, 3)), np.eye(3)], [np.eye(3), np.zeros((3, 3))]])


def _need_inertias(chain: Chain, what: str) -> None:
    if not chain.has_inertias:
        raise ValidationError("chain", f"{what} needs link_inertias; the chain has none")


def to_modern_robotics(chain: Chain) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """modern_robotics' ``Slist`` (6, n), ``Mlist`` (n + 1 of (4, 4)) and ``Glist``.

    ``Slist`` columns are the space twists in ``(w, v)`` order; ``Mlist[i]``
    is link i's centre-of-mass frame relative to link i-1's at home (the last
    entry the tool frame relative to link n's); ``Glist[i]`` link i's spatial
    inertia in ``(w, v)`` order.  The ``home`` pose is ``chain.home``.
    """
    _need_inertias(chain, "modern_robotics export")
    L = chain.link_frames
    Mlist = [L[0]] + [lie.inverse(L[i - 1]) @ L[i] for i in range(1, chain.n)]
    Mlist.append(lie.inverse(L[-1]) @ chain.home)
    Glist = [SWAP @ G @ SWAP for G in chain.link_inertias]
    return (chain.twists @ SWAP).T, Mlist, Glist


def to_pinocchio(chain: Chain) -> tuple[Any, int]:
    """A ``pinocchio.Model`` of the chain and the id of its ``"tool"`` frame.

    Each joint frame is base-aligned at a point of its axis (revolute) or at
    the previous joint's origin (prismatic), so ``q`` means the same in both
    libraries; the tool frame is ``chain.home`` at ``q = 0``.
    """
    _need_inertias(chain, "Pinocchio export")
    try:
        import pinocchio as pin
    except ImportError:
        raise BackendUnavailable(
            "Pinocchio is not installed (pip install pin)"
        ) from None
    model = pin.Model()
    parent, o_prev = 0, np.zeros(3)
    for i in range(chain.n):
        v, w = chain.twists[i, :3], chain.twists[i, 3:]
        if chain.joint_types[i] == "R":
            o, jm = np.cross(w, v), pin.JointModelRevoluteUnaligned(w)
        else:
            o, jm = o_prev, pin.JointModelPrismaticUnaligned(v)
        parent = model.addJoint(parent, jm, pin.SE3(np.eye(3), o - o_prev), f"j{i}")
        G = chain.link_inertias[i]
        m = G[0, 0]
        com = lie.vee(G[3:, :3]) / m
        Ic = G[3:, 3:] + m * lie.hat(com) @ lie.hat(com)
        place = lie.transform(p=-o) @ chain.link_frames[i]
        model.appendBodyToJoint(parent, pin.Inertia(m, com, Ic),
                                pin.SE3(place[:3, :3], place[:3, 3]))
        o_prev = o
    tip = lie.transform(p=-o_prev) @ chain.home
    fid = model.addFrame(pin.Frame("tool", parent, 0, pin.SE3(tip[:3, :3], tip[:3, 3]),
                                   pin.FrameType.OP_FRAME))
    return model, fid
