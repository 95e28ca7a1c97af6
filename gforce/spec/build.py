"""From a validated :class:`~gforce.spec.problem.Problem` to gforce's own objects.

:func:`build_model` makes the hand (:class:`~gforce.grasp.Hand` of
:class:`~gforce.grasp.Finger` chains, from the builders or a URDF file), the
:class:`~gforce.grasp.Object`, the :class:`~gforce.grasp.Contact` s, the joint
configuration (given, or by inverse kinematics), the
:class:`~gforce.grasp.Grasp` and the task ellipsoids, once.  Anything the core
rejects while doing so (a fingertip that does not touch its contact, a contact
out of reach, a URDF with a missing link, ...) is raised as a :class:`BuildError`
naming the field of the file it comes from.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import lie
from ..chain import Chain, prismatic_twist, revolute_twist, spatial_inertia
from ..errors import GforceError
from ..grasp import Contact, Finger, Grasp, Hand, Object
from ..quality import TaskEllipsoid
from ..surfaces import Cylinder, Ellipsoid, Sphere, Surface
from .body import ContactSpec, ObjectSpec
from .hand import FingerSpec, LinkInertia, Tip
from .problem import Problem
from .types import inertia_matrix

__all__ = ["BuildError", "Model", "build_model", "object_inertia", "solve_ik"]

Path_ = tuple[str | int, ...]


class BuildError(GforceError, ValueError):
    """A problem the file's model cannot be built with: ``path`` is the field, ``message``
    what is wrong."""

    def __init__(self, path: Path_, message: str) -> None:
        self.path = tuple(path)
        self.message = message
        super().__init__(message)


@dataclass
class Model:
    """A problem's objects, built once (:func:`build_model`)."""

    problem: Problem
    hand: Hand | None
    obj: Object
    contacts: tuple[Contact, ...]
    q: np.ndarray | None
    grasp: Grasp
    finger_names: tuple[str, ...]
    joint_names: tuple[str, ...]
    tasks: dict[str, TaskEllipsoid]
    joint_lower: np.ndarray | None = None
    joint_upper: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def planar(self) -> bool:
        """True for a planar problem."""
        return self.problem.planar


# --------------------------------------------------------------------------- #
# Pieces                                                                       #
# --------------------------------------------------------------------------- #

def _tip_surface(tip: Tip) -> Surface | None:
    return Sphere(float(tip.radius)) if tip.shape == "sphere" else None


def _links(links: list[LinkInertia] | None) -> dict[str, Any]:
    if links is None:
        return {}
    frames = np.array([np.eye(4) if lk.frame is None else lk.frame.matrix4() for lk in links])
    G = np.array([spatial_inertia(lk.mass, inertia_matrix(lk.inertia), lk.com) for lk in links])
    return {"link_frames": frames, "link_inertias": G}


def _chain(f: FingerSpec) -> Chain:
    """The finger's chain in its base frame."""
    if f.planar is not None:
        pf = f.planar
        L = np.array(pf.lengths, dtype=float)
        x = np.concatenate([[0.0], np.cumsum(L)])
        signs = np.ones(L.size) if pf.axes is None else np.array(pf.axes, dtype=float)
        ez = np.array([0.0, 0.0, 1.0])
        S = np.array([revolute_twist(signs[i] * ez, [x[i], 0.0, 0.0]) for i in range(L.size)])
        home = lie.transform(None, [x[-1], 0.0, 0.0])
        if pf.masses is None:
            return Chain(S, home)
        m = np.array(pf.masses, dtype=float)
        h = 0.5 * L if pf.com is None else np.array(pf.com, dtype=float)
        izz = m * L**2 / 12.0 if pf.inertias is None else np.array(pf.inertias, dtype=float)
        frames = np.array([lie.transform(None, [x[i] + h[i], 0.0, 0.0]) for i in range(L.size)])
        G = np.array([spatial_inertia(m[i], izz[i]) for i in range(L.size)])
        return Chain(S, home, link_frames=frames, link_inertias=G)
    if f.spatial is not None:
        sf = f.spatial
        S = np.array([revolute_twist(j.axis, j.point) if j.type == "revolute"
                      else prismatic_twist(j.axis) for j in sf.joints])
        return Chain(S, sf.home.matrix4(), **_links(sf.links))
    assert f.poe is not None
    return Chain(np.array(f.poe.twists, dtype=float), f.poe.home.matrix4(), frame=f.poe.frame,
                 **_links(f.poe.links))


def object_inertia(spec: ObjectSpec) -> Any:
    """The object's inertia (kg m^2): as given, else a uniform solid of its shape
    (planar: ``I_zz``), else None."""
    if spec.inertia is not None:
        return float(spec.inertia) if spec.planar else inertia_matrix(spec.inertia)
    s, m = spec.shape, spec.mass
    if s.type == "sphere":
        r = float(s.radius)  # type: ignore[arg-type]
        return 0.5 * m * r * r if spec.planar else 0.4 * m * r * r * np.eye(3)
    if s.type == "box":
        a = list(s.size or []) + [0.0] * (3 - len(s.size or []))
        if spec.planar:
            return m * (a[0] ** 2 + a[1] ** 2) / 12.0
        return np.diag([m * (a[1] ** 2 + a[2] ** 2), m * (a[0] ** 2 + a[2] ** 2),
                        m * (a[0] ** 2 + a[1] ** 2)]) / 12.0
    if s.type == "ellipsoid":
        a, b, c = s.axes  # type: ignore[misc]
        return np.diag([m * (b * b + c * c), m * (a * a + c * c), m * (a * a + b * b)]) / 5.0
    if s.type == "cylinder" and s.length is not None:
        r, h = float(s.radius), float(s.length)  # type: ignore[arg-type]
        return np.diag([m * (3 * r * r + h * h) / 12.0] * 2 + [0.5 * m * r * r])
    return None


def _surface(spec: ObjectSpec) -> Surface | None:
    s = spec.shape
    if spec.planar:
        return None
    if s.type == "sphere":
        return Sphere(float(s.radius))  # type: ignore[arg-type]
    if s.type == "ellipsoid":
        return Ellipsoid(*(float(v) for v in s.axes))  # type: ignore[union-attr]
    if s.type == "cylinder":
        return Cylinder(float(s.radius))  # type: ignore[arg-type]
    return None


def _tip_position(f: Finger, q: np.ndarray) -> np.ndarray:
    """The fingertip (tool frame origin) in the palm frame (3,)."""
    return f.pose(q)[:3, 3]


def solve_ik(f: Finger, target: np.ndarray, guess: np.ndarray, lower: np.ndarray | None,
             upper: np.ndarray | None, tol: float) -> tuple[np.ndarray, float]:
    """Joint values putting ``f``'s tool origin at ``target`` (3,) palm frame, from
    ``guess``: damped least squares on the position (scipy's ``least_squares``, the
    finger's Jacobian).  Returns ``(q, gap)`` with ``gap`` the remaining distance (m)."""
    from scipy.optimize import least_squares

    def res(q: np.ndarray) -> np.ndarray:
        return _tip_position(f, q) - target

    def jac(q: np.ndarray) -> np.ndarray:
        J = f.jacobian(q)                 # spatial, palm frame: v_point = v + w x p
        return J[:3] + np.cross(J[3:].T, _tip_position(f, q)).T

    lo = np.full(f.n, -np.inf) if lower is None else lower
    hi = np.full(f.n, np.inf) if upper is None else upper
    x0 = np.clip(guess, np.where(np.isfinite(lo), lo, -1e9), np.where(np.isfinite(hi), hi, 1e9))
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        try:
            r = least_squares(res, x0, jac=jac, bounds=(lo, hi), xtol=1e-15, ftol=1e-15,
                              gtol=1e-15, max_nfev=200)
        except (GforceError, ValueError, FloatingPointError):
            return np.asarray(guess, dtype=float), math.inf
    q = np.asarray(r.x, dtype=float)
    if not np.all(np.isfinite(q)):
        return np.asarray(guess, dtype=float), math.inf
    gap = float(np.linalg.norm(res(q)))
    return q, gap


# --------------------------------------------------------------------------- #
# The model                                                                    #
# --------------------------------------------------------------------------- #

def _hand(p: Problem, base_dir: str) -> tuple[Hand, tuple[str, ...], tuple[str, ...],
                                                np.ndarray | None, np.ndarray | None]:
    assert p.hand is not None
    if p.hand.fingers is not None:
        fingers, fnames, jnames = [], [], []
        for i, fs in enumerate(p.hand.fingers):
            try:
                chain = _chain(fs)
                base = None if fs.base is None else fs.base.matrix4()
                fingers.append(Finger(chain, base=base, tip=_tip_surface(fs.tip)))
            except GforceError as exc:
                raise BuildError(("hand", "fingers", i), str(exc)) from None
            name = fs.name or f"finger{i}"
            fnames.append(name)
            jnames.extend(f"{name}_{j}" for j in range(fs.n))
        return Hand(tuple(fingers)), tuple(fnames), tuple(jnames), None, None
    from .urdf import read_urdf

    u = p.hand.urdf
    assert u is not None
    path = u.file if os.path.isabs(u.file) else os.path.join(base_dir, u.file)
    try:
        model = read_urdf(path, u.palm, [(t.link, t.offset) for t in u.fingertips],
                          [_tip_surface(t.tip) for t in u.fingertips])
    except GforceError as exc:
        raise BuildError(("hand", "urdf", "file"), f"{u.file}: {exc}") from None
    fnames = tuple(t.name or t.link for t in u.fingertips)
    return Hand(model.fingers), fnames, model.joint_names, model.lower, model.upper


def _contact(c: ContactSpec, i: int, point: Any, normal: Any, tip_point: Any) -> Contact:
    return Contact(c.model, mu=c.mu if c.mu is not None else 0.0, gamma=c.gamma, point=point,
                   normal=normal, u=c.u, chart=c.chart, tip_point=tip_point,
                   elliptic=c.elliptic, rolling=c.rolling)


def build_model(p: Problem, base_dir: str = ".") -> Model:
    """Build the problem's objects once (module docstring); raises :class:`BuildError`."""
    try:
        return _build(p, base_dir)
    except BuildError:
        raise
    except GforceError as exc:      # anything the core rejects, located as well as it can be
        raise _located(exc, ("configuration",) if p.hand is not None else ("contacts",)) \
            from None


def _build(p: Problem, base_dir: str) -> Model:
    planar = p.planar
    notes: list[str] = []
    try:
        obj = Object(_surface(p.object), p.object.mass, object_inertia(p.object),
                     p.object.pose.matrix4(), planar)
    except GforceError as exc:
        raise BuildError(("object",), str(exc)) from None
    tasks = {}
    for name, t in p.tasks.items():
        try:
            U = np.eye(len(t.weights)) if t.directions is None else np.array(t.directions)
            tasks[name] = TaskEllipsoid.from_axes(U, t.weights, t.centre, space=t.space,
                                                  name=name)
        except GforceError as exc:
            raise BuildError(("tasks", name), str(exc)) from None

    if p.hand is None:
        pts = np.array([c.point for c in p.contacts], dtype=float)
        nrm = [c.normal for c in p.contacts]
        if any(n is None for n in nrm):
            if obj.surface is None:
                raise BuildError(("contacts",), "contacts without a normal need an object "
                                 "surface")
            nrm = [n if n is not None else _surface_normal(obj.surface, pts[i], i)
                   for i, n in enumerate(nrm)]
        ell = {c.elliptic for c in p.contacts}
        if len(ell) > 1:
            raise BuildError(("contacts",), "without a hand every contact needs the same "
                             "elliptic setting")
        try:
            grasp = Grasp.from_contacts(pts, np.array(nrm, dtype=float),
                                        [c.model for c in p.contacts],
                                        [c.mu if c.mu is not None else 0.0 for c in p.contacts],
                                        [c.gamma for c in p.contacts], planar=planar,
                                        elliptic=ell.pop())
        except GforceError as exc:
            raise _located(exc, ("contacts",)) from None
        contacts = tuple(_contact(c, i, c.point, nrm[i], None) for i, c in enumerate(p.contacts))
        return Model(p, None, obj, contacts, None, grasp,
                     tuple(f"contact{i}" for i in range(len(contacts))), (), tasks, notes=notes)

    hand, fnames, jnames, lower, upper = _hand(p, base_dir)
    if len(p.contacts) != hand.k:
        raise BuildError(("contacts",), f"one contact per finger: the hand has {hand.k} "
                         f"fingers, the file {len(p.contacts)} contacts")
    cfg = p.configuration
    if cfg.q is not None and len(cfg.q) != hand.m:
        raise BuildError(("configuration", "q"), f"the hand has {hand.m} joints "
                         f"({', '.join(jnames)}), q has {len(cfg.q)}")
    q = np.zeros(hand.m) if cfg.q is None else np.array(cfg.q, dtype=float)
    if lower is not None and upper is not None and cfg.q is not None:
        bad = np.flatnonzero((q < lower - 1e-9) | (q > upper + 1e-9))
        if bad.size:
            j = int(bad[0])
            raise BuildError(("configuration", "q", j), f"joint {jnames[j]!r} at {q[j]:.6g} is "
                             f"outside its URDF limits [{lower[j]:.6g}, {upper[j]:.6g}]")
    g_po = obj.pose
    qs = hand.split(q)
    offs = hand.joint_offsets
    points: list[Any] = []
    normals: list[Any] = []
    tip_points: list[Any] = []
    for i, (f, c) in enumerate(zip(hand.fingers, p.contacts, strict=True)):
        radius = float(f.tip.radius) if isinstance(f.tip, Sphere) else 0.0
        if c.at == "fingertip":
            centre = _tip_position(f, qs[i])
            co = (lie.inverse(g_po) @ np.append(centre, 1.0))[:3]
            n = np.array(c.normal, dtype=float) if c.normal is not None else co.copy()
            if planar:
                n = n[:2] if n.size == 3 else n
                co2 = co[:2]
            if float(np.linalg.norm(n)) < 1e-12:
                raise BuildError(("contacts", i, "at"), "the fingertip is at the object's "
                                 "origin: no radial normal; give the normal")
            n = n / np.linalg.norm(n)
            pt = (co2 if planar else co) - radius * n
            points.append(pt)
            normals.append(n)
            tip_points.append(None if radius == 0.0 else
                              _tool_point(f, qs[i], g_po, pt, planar))
            continue
        points.append(c.point)
        normals.append(c.normal)
        tip_points.append(None)
    if cfg.ik:
        for i, (f, c) in enumerate(zip(hand.fingers, p.contacts, strict=True)):
            radius = float(f.tip.radius) if isinstance(f.tip, Sphere) else 0.0
            pt, n = _object_point(obj, c, i, planar)
            target = (g_po @ np.append(_pad(pt) + radius * _pad(n), 1.0))[:3]
            lo = None if lower is None else lower[offs[i]:offs[i + 1]]
            hi = None if upper is None else upper[offs[i]:offs[i + 1]]
            qi, gap = solve_ik(f, target, qs[i], lo, hi, cfg.touch_tol)
            if not math.isfinite(gap):
                raise BuildError(("configuration", "q"), f"inverse kinematics of finger "
                                 f"{fnames[i]!r} diverged from this initial guess")
            if gap > cfg.touch_tol:
                raise BuildError(("contacts", i), f"finger {fnames[i]!r} cannot reach contact "
                                 f"{i} at {np.round(target, 9).tolist()} in the palm frame "
                                 f"(closest {gap:.3g} m away)")
            q[offs[i]:offs[i + 1]] = qi
            qs = hand.split(q)
            if radius > 0.0:
                tip_points[i] = _tool_point(f, qi, g_po, pt, planar)
                points[i], normals[i] = pt, n
    contacts = tuple(_contact(c, i, points[i], normals[i], tip_points[i])
                     for i, c in enumerate(p.contacts))
    try:
        grasp = Grasp.from_hand(hand, obj, contacts, q, touch_tol=cfg.touch_tol)
    except GforceError as exc:
        raise _located(exc, ("contacts",)) from None
    return Model(p, hand, obj, contacts, q, grasp, fnames, jnames, tasks, lower, upper, notes)


def _pad(v: Any) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    return np.append(a, 0.0) if a.size == 2 else a


def _tool_point(f: Finger, qi: np.ndarray, g_po: np.ndarray, pt: Any, planar: bool
                ) -> np.ndarray:
    g_pf = f.pose(qi)
    return (lie.inverse(g_pf) @ g_po @ np.append(_pad(pt), 1.0))[:3]


def _surface_normal(surface: Surface, p: np.ndarray, i: int) -> np.ndarray:
    try:
        chart, u = surface.locate(p)
        return surface.geometry(u, chart).normal
    except GforceError as exc:
        raise BuildError(("contacts", i, "point"), str(exc)) from None


def _object_point(obj: Object, c: ContactSpec, i: int, planar: bool
                  ) -> tuple[np.ndarray, np.ndarray]:
    """A contact's point and outward normal in the object frame."""
    if c.point is not None:
        pt = np.array(c.point, dtype=float)
        if c.normal is not None:
            return pt, np.array(c.normal, dtype=float) / np.linalg.norm(c.normal)
        if obj.surface is None:
            raise BuildError(("contacts", i, "normal"), "required without an object surface")
        return pt, _surface_normal(obj.surface, pt, i)
    if c.u is not None and obj.surface is not None:
        try:
            chart = c.chart or obj.surface.charts[0].name
            geo = obj.surface.geometry(np.array(c.u, dtype=float), chart)
        except GforceError as exc:
            raise BuildError(("contacts", i, "u"), str(exc)) from None
        except (IndexError, AttributeError, KeyError):
            raise BuildError(("contacts", i, "chart"), f"no chart {c.chart!r}") from None
        return np.asarray(geo.point), np.asarray(geo.normal)
    raise BuildError(("contacts", i), "the contact has no point to put the fingertip on")


def _located(exc: GforceError, default: Path_) -> BuildError:
    """A core error raised while building the grasp, located by its argument and index."""
    arg = getattr(exc, "argument", None)
    idx = getattr(exc, "index", None)
    path: Path_ = default
    if arg == "q" and "non-finite" in str(exc):
        path = ("configuration", "q")
    elif idx is not None:
        if arg in ("q",):
            path = ("contacts", int(idx))
        elif arg in ("mu", "gamma", "model", "point", "normal", "u", "chart", "tip_point",
                     "points", "normals"):
            key = {"points": "point", "normals": "normal"}.get(arg, arg)
            path = ("contacts", int(idx), key)
        else:
            path = ("contacts", int(idx))
    msg = str(exc)
    if msg.startswith(f"{arg}[{idx}]: "):
        msg = msg[len(f"{arg}[{idx}]: "):]
    return BuildError(path, msg)
