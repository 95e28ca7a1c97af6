"""Fingers from a URDF file: the joint chain from the palm link to each fingertip link.

The file is parsed by yourdfpy (origins, axes, limits, inertials as plain
arrays); its XML is read once more with lxml (yourdfpy's own parser) only to give
the line of an element in messages.  The tree is checked first: every joint's
parent and child links exist, no link has two parent joints, there is no cycle,
the palm and every fingertip link exist and each fingertip hangs below the palm.

Each finger becomes a :class:`~gforce.chain.Chain` in the **palm** frame:
walking from the palm to the fingertip, the home pose accumulates the joints'
origins; a revolute (or continuous) joint with unit axis ``a`` (joint frame)
at home pose ``F`` gives the twist ``(-w x p, w)`` with ``w = R_F a``, ``p =
p_F`` (eq. 2.29), a prismatic one ``(w, 0)``; fixed joints only move the frames.
The tool frame is the fingertip link's frame shifted by the fingertip
``offset``.  Each moving body's mass properties are its link's inertial plus
those of the links fixed to it (summed about the common centre of mass); a
finger gets link inertias only if every moving body has mass.

>>> import numpy as np
>>> text = '''<robot name="one">
...   <link name="palm"/>
...   <link name="l1"/>
...   <joint name="j1" type="revolute"><parent link="palm"/><child link="l1"/>
...     <origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>
...     <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
... </robot>'''
>>> hand = read_urdf_text(text, "palm", [("l1", [0.0, 0.0, 0.05])])
>>> hand.fingers[0].chain.n, hand.joint_names, hand.lower.tolist()
(1, ('j1',), [-1.0])
>>> np.round(hand.fingers[0].chain.fk([np.pi / 2])[:3, 3], 12).tolist()
[0.05, 0.0, 0.1]
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import lie
from ..chain import Chain, prismatic_twist, revolute_twist, spatial_inertia
from ..errors import ValidationError

__all__ = ["URDFError", "URDFHandModel", "read_urdf", "read_urdf_text"]

_MOVING = ("revolute", "continuous", "prismatic")


class URDFError(ValidationError):
    """A URDF file that cannot give the fingers asked for (names the element and its line)."""

    def __init__(self, message: str, *, line: int | None = None) -> None:
        self.urdf_line = line
        super().__init__("urdf", message + (f" (URDF line {line})" if line else ""))


@dataclass(frozen=True)
class URDFHandModel:
    """What a URDF gives a hand: one :class:`~gforce.grasp.Finger` per fingertip, the
    joint names in ``q`` order, and the joints' ``lower``/``upper`` limits (rad / m;
    +-inf for continuous joints)."""

    fingers: tuple[Any, ...]
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    robot_name: str


def _lines(text: bytes) -> dict[tuple[str, str], int]:
    """``(tag, name) -> line`` of the links and joints (best effort)."""
    from lxml import etree

    out: dict[tuple[str, str], int] = {}
    try:
        root = etree.parse(io.BytesIO(text)).getroot()
    except etree.XMLSyntaxError:
        return out
    for el in root.iter("link", "joint"):
        name = el.get("name")
        if name is not None and (el.tag, name) not in out:
            out[(el.tag, name)] = int(el.sourceline or 0)
    return out


def _parse(text: bytes) -> Any:
    import yourdfpy
    from lxml import etree

    try:
        etree.fromstring(text)
    except etree.XMLSyntaxError as exc:
        line = exc.lineno if getattr(exc, "lineno", None) else None
        raise URDFError(f"not valid XML: {exc.msg}", line=line) from None
    try:
        return yourdfpy.URDF.load(io.BytesIO(text), build_scene_graph=False, load_meshes=False,
                                  build_collision_scene_graph=False,
                                  load_collision_meshes=False).robot
    except Exception as exc:  # noqa: BLE001 - the parser's own errors become URDFError
        raise URDFError(f"yourdfpy cannot read it: {exc}") from None


def _inertial_parts(link: Any) -> tuple[float, np.ndarray, np.ndarray]:
    """``(mass, com (3,), I_c (3, 3))`` of a link in its own frame (zeros if none)."""
    inert = getattr(link, "inertial", None)
    if inert is None or inert.mass is None or not inert.mass > 0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    T = np.eye(4) if inert.origin is None else np.asarray(inert.origin, dtype=float)
    Ic = np.zeros((3, 3)) if inert.inertia is None else np.asarray(inert.inertia, dtype=float)
    return float(inert.mass), T[:3, 3].copy(), T[:3, :3] @ Ic @ T[:3, :3].T


def _combine(parts: list[tuple[float, np.ndarray, np.ndarray]]
             ) -> tuple[float, np.ndarray, np.ndarray]:
    """Bodies ``(m, c, I_c)`` in one frame summed about their common centre of mass."""
    m = sum(p[0] for p in parts)
    if m <= 0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    c = sum(p[0] * p[1] for p in parts) / m
    Ic = np.zeros((3, 3))
    for mi, ci, Ii in parts:
        r = ci - c
        Ic += Ii + mi * (float(r @ r) * np.eye(3) - np.outer(r, r))
    return m, c, Ic


def read_urdf_text(text: str | bytes, palm: str, fingertips: Sequence[tuple[str, Any]],
                   tips: Sequence[Any] | None = None) -> URDFHandModel:
    """Fingers from URDF ``text``: ``palm`` link and ``(link, offset (3,) m)`` per finger;
    ``tips`` optional fingertip surfaces (one per finger, None for points)."""
    from ..grasp import Finger

    raw = text.encode("utf-8") if isinstance(text, str) else bytes(text)
    robot = _parse(raw)
    where = _lines(raw)
    links = {lk.name: lk for lk in robot.links}
    parent_of: dict[str, Any] = {}
    for j in robot.joints:
        line = where.get(("joint", j.name))
        for role, ln in (("parent", j.parent), ("child", j.child)):
            if ln not in links:
                raise URDFError(f"joint {j.name!r} names {role} link {ln!r}, which the file "
                                f"does not define", line=line)
        if j.child in parent_of:
            raise URDFError(f"link {j.child!r} has two parent joints ({parent_of[j.child].name!r}"
                            f" and {j.name!r}): a URDF must be a tree", line=line)
        parent_of[j.child] = j
    for name in links:                      # cycles: walk up from every link
        seen = {name}
        cur = name
        while cur in parent_of:
            cur = parent_of[cur].parent
            if cur in seen:
                raise URDFError(f"the joints form a cycle through link {cur!r}: a URDF must "
                                f"be a tree", line=where.get(("link", cur)))
            seen.add(cur)
    if palm not in links:
        raise URDFError(f"no link named {palm!r} (the palm); links: "
                        f"{', '.join(sorted(links))}")
    children: dict[str, list[Any]] = {}
    for j in robot.joints:
        children.setdefault(j.parent, []).append(j)

    fingers, names, lo, hi = [], [], [], []
    for i, (tip_link, offset) in enumerate(fingertips):
        if tip_link not in links:
            raise URDFError(f"fingertip {i}: no link named {tip_link!r}; links: "
                            f"{', '.join(sorted(links))}")
        path: list[Any] = []
        cur = tip_link
        while cur != palm:
            if cur not in parent_of:
                raise URDFError(f"fingertip {i}: link {tip_link!r} does not hang below the "
                                f"palm link {palm!r}", line=where.get(("link", tip_link)))
            path.append(parent_of[cur])
            cur = parent_of[cur].parent
        path.reverse()
        T = np.eye(4)
        twists, frames, bodies = [], [], []
        for j in path:
            line = where.get(("joint", j.name))
            if j.type not in (*_MOVING, "fixed"):
                raise URDFError(f"joint {j.name!r} is {j.type}: fingers have revolute, "
                                f"continuous, prismatic and fixed joints only", line=line)
            if getattr(j, "mimic", None) is not None and j.type != "fixed":
                raise URDFError(f"joint {j.name!r} mimics another joint; coupled joints are "
                                f"not supported", line=line)
            T = T @ (np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=float))
            lie.check_transform(T, f"urdf joint {j.name} origin", tol=1e-6)
            if j.type == "fixed":
                if bodies:
                    bodies[-1].append((j.child, np.linalg.solve(frames[-1], T)))
                continue
            axis = np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis, float)
            if not float(np.linalg.norm(axis)) > 1e-12:
                raise URDFError(f"joint {j.name!r} has a zero axis", line=line)
            w = T[:3, :3] @ (axis / np.linalg.norm(axis))
            twists.append(prismatic_twist(w) if j.type == "prismatic"
                          else revolute_twist(w, T[:3, 3]))
            frames.append(T.copy())
            bodies.append([(j.child, np.eye(4))])
            names.append(j.name)
            lim = getattr(j, "limit", None)
            if j.type == "continuous" or lim is None or lim.lower is None or lim.upper is None:
                lo.append(-math.inf)
                hi.append(math.inf)
            else:
                lo.append(float(lim.lower))
                hi.append(float(lim.upper))
        if not twists:
            raise URDFError(f"fingertip {i}: no moving joint between {palm!r} and "
                            f"{tip_link!r}", line=where.get(("link", tip_link)))
        # links fixed below the last body (fixed children of every body's links)
        for body in bodies:
            stack = list(body)
            while stack:
                ln, X = stack.pop()
                for cj in children.get(ln, []):
                    if cj.type == "fixed" and all(cj.child != b[0] for b in body):
                        Xc = X @ (np.eye(4) if cj.origin is None else np.asarray(cj.origin))
                        body.append((cj.child, Xc))
                        stack.append((cj.child, Xc))
        home = T @ lie.transform(None, np.asarray(offset, dtype=float))
        inertias = []
        for body in bodies:
            parts = []
            for ln, X in body:
                mass, c, Ic = _inertial_parts(links[ln])
                if mass > 0:
                    parts.append((mass, X[:3, :3] @ c + X[:3, 3], X[:3, :3] @ Ic @ X[:3, :3].T))
            inertias.append(_combine(parts))
        kwargs: dict[str, Any] = {}
        if all(m > 0 for m, _, _ in inertias):
            kwargs["link_frames"] = np.array(frames)
            kwargs["link_inertias"] = np.array([spatial_inertia(m, Ic, c)
                                                for m, c, Ic in inertias])
        chain = Chain(np.array(twists), home, **kwargs)
        tip = None if tips is None else tips[i]
        fingers.append(Finger(chain, tip=tip))
    return URDFHandModel(tuple(fingers), tuple(names), np.array(lo), np.array(hi),
                         str(getattr(robot, "name", "") or ""))


def read_urdf(path: str, palm: str, fingertips: Sequence[tuple[str, Any]],
              tips: Sequence[Any] | None = None) -> URDFHandModel:
    """:func:`read_urdf_text` of the file at ``path``."""
    try:
        raw = open(path, "rb").read()  # noqa: SIM115
    except OSError as exc:
        raise URDFError(f"cannot read {path}: {exc.strerror or exc}") from None
    return read_urdf_text(raw, palm, fingertips, tips)
