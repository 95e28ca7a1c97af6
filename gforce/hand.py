"""The hand model (thesis Def. 3.10, §3.4): fingers on a palm, the grasped object
and the contacts between them.

* :class:`Finger` -- a :class:`~gforce.chain.Chain`, its base in the palm and
  its fingertip surface (or a point fingertip);
* :class:`Hand` -- fingers on a common palm; ``q`` stacks their joints;
* :class:`Object` -- the grasped body: surface, mass, inertia (validated
  once, here), pose in the palm;
* :class:`Contact` -- where finger ``i`` touches the object, its contact model
  and cone parameters; :meth:`Contact.object_frame`,
  :meth:`Contact.fingertip_point` and :meth:`Contact.rolling_coordinates`
  locate it on both bodies.

:func:`gforce.grasp.Grasp.from_hand` (or :meth:`Hand.grasp`) builds the grasp
``(G, K, J_h)`` from these.

>>> h = Hand([Finger(Chain.planar([1.0, 1.0])), Finger(Chain.planar([1.0]))])
>>> box = Object(mass=0.5, inertia=0.01, pose=[0.0, 1.0, 0.0], planar=True)
>>> h.m, box.pose[:2, 3].tolist()
(3, [0.0, 1.0])
>>> Contact("point", mu=0.5, point=[1.0, 0.0], normal=[1.0, 0.0]).object_frame(box, 0)[0]
array([[-0., -1.],
       [ 1., -0.]])
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from . import lie
from ._validate import (
    as_array,
    as_bool,
    as_float_array,
    as_matrix,
    as_real,
    as_vector,
    vector_norm,
)
from .chain import Chain
from .cones import ContactCone, ContactModel
from .contact import ContactCoordinates, contact_coordinates_from_poses, relative_curvature
from .errors import (
    ContactError,
    NonFiniteError,
    ShapeError,
    SingularContactGeometry,
    SurfaceError,
    ValidationError,
)
from .surfaces import Surface

if TYPE_CHECKING:
    from .grasp import Grasp

__all__ = ["Finger", "Hand", "Object", "Contact", "as_pose", "write_pose", "cone_of",
           "contact_frame", "contact_frame_planar"]


def _inward(normal: np.ndarray, dim: int, index: int | None) -> np.ndarray:
    """``-normal / |normal|`` (dim,), or :class:`ContactError` naming the contact."""
    n = as_float_array(normal, "normals")
    finite = n.shape == (dim,) and bool(np.all(np.isfinite(n)))
    big = float(np.max(np.abs(n))) if finite else float("nan")
    if not finite or not big > 0.0:
        raise ContactError("normals", f"normal must be a non-zero finite {dim}-vector, got "
                           f"{n.tolist()}", index=index, value=n)
    u = n / big                        # scaled first: |n| may overflow (1e300) or underflow
    r = vector_norm(u)
    if r * big < 1e-12:
        raise ContactError("normals", f"normal must be a non-zero finite {dim}-vector, got "
                           f"{n.tolist()}", index=index, value=n)
    return -u / r


def contact_frame(normal: np.ndarray, index: int | None = None) -> np.ndarray:
    """Rotation (3, 3) of a contact frame whose z axis is ``-normal`` (inward).

    ``normal`` (3,) is the object's outward surface normal at the contact; its
    length does not matter but must be non-zero.  The x axis is the
    projection of the coordinate axis least aligned with z (deterministic).
    """
    z = _inward(normal, 3, index)
    a = np.zeros(3)
    a[int(np.argmin(np.abs(z)))] = 1.0
    x = a - (a @ z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def contact_frame_planar(normal: np.ndarray, index: int | None = None) -> np.ndarray:
    """Rotation (2, 2) of a planar contact frame: y axis ``-normal`` (inward), x the tangent.

    The frame is right-handed (``x`` is ``y`` turned by -90 deg): for the
    outward normal ``n``, ``y = -n/|n|`` and ``x = (y_2, -y_1) = (-n_y, n_x)/|n|``,
    so ``det [x y] = +1`` and the frame is a rotation in SO(2).
    """
    y = _inward(normal, 2, index)
    x = np.array([y[1], -y[0]])
    return np.column_stack([x, y])


def _contact_vector(x: Any, i: int, what: str, dim: int) -> np.ndarray:
    """Contact ``i``'s ``what`` (point, normal, tip_point) as a finite (dim,) vector."""
    try:
        a = as_float_array(x, what)
    except ValidationError as exc:
        raise ShapeError("contacts", f"{what}: {exc}", index=i, value=x) from None
    if a.shape != (dim,):
        raise ShapeError("contacts", f"{what}: expected shape ({dim},), got {a.shape}",
                         index=i, value=a)
    if not np.all(np.isfinite(a)):
        raise NonFiniteError("contacts", f"{what} must be finite, got {a.tolist()}", index=i,
                             value=a)
    return a


def cone_of(model: ContactModel, mu: Any, gamma: Any, elliptic: bool, i: int) -> ContactCone:
    """Contact ``i``'s cone; ``mu = None`` is allowed (as 0) only for frictionless contacts."""
    if mu is None:
        if model not in (ContactModel.FRICTIONLESS, ContactModel.PLANAR_FRICTIONLESS):
            raise ContactError("mu", f"a {model.value} contact needs a friction coefficient mu "
                               f"(got None)", index=i, value=None)
        mu = 0.0
    return ContactCone(model, mu, gamma, bool(elliptic), index=i)


def _planar_pose(g: np.ndarray, name: str, index: int | None = None) -> np.ndarray:
    """Check that a (4, 4) pose keeps the xy-plane (rotation about z, no z shift)."""
    if (abs(g[2, 2] - 1.0) > 1e-9 or np.any(np.abs(g[2, :2]) > 1e-9)
            or np.any(np.abs(g[:2, 2]) > 1e-9) or abs(g[2, 3]) > 1e-9):
        raise ValidationError(name, "a planar grasp needs a pose that is a rotation about z "
                              "and a shift in the xy-plane", index=index)
    return g


def as_pose(x: Any, planar: bool, name: str = "pose") -> np.ndarray:
    """A checked (4, 4) pose from (4, 4), or for planar use (3, 3) SE(2) or ``(x, y, theta)``.

    ``None`` is the identity.  Planar poses must keep the xy-plane (a rotation
    about z, no z shift); m, rad.  Raises a :class:`~gforce.errors.ValidationError`
    subclass naming ``name``.
    """
    if x is None:
        return np.eye(4)
    a = as_float_array(x, name)
    if planar and a.shape == (3,):
        v = as_vector(a, name, 3)
        g = lie.transform(lie.rot_z(float(v[2])), [v[0], v[1], 0.0])
        return g
    if planar and a.shape == (3, 3):
        m = as_matrix(a, name, 3, 3)
        g = np.eye(4)
        g[:2, :2] = m[:2, :2]
        g[:2, 3] = m[:2, 2]
        lie.check_transform(g, name, tol=1e-6)
        return g
    g = lie.check_transform(as_matrix(a, name, 4, 4), name, tol=1e-6)
    return _planar_pose(g, name) if planar else g


_F64 = np.dtype(np.float64)
_POSE_TOL = 1e-6      # as_pose's tolerance on R^T R - I and the bottom row
_PLANE_TOL = 1e-9     # ... and on a planar pose leaving the xy-plane


def write_pose(pose: Any, planar: bool, out: np.ndarray, out_inv: np.ndarray) -> None:
    """Write the pose :func:`as_pose` accepts into ``out`` (4, 4) and its inverse into
    ``out_inv`` (4, 4), or raise as it does -- cheaply (no array built) for a float
    (4, 4) array and for a planar ``(x, y, theta)`` array, the per-tick forms.
    ``out`` and ``out_inv`` must be C-contiguous."""
    if type(pose) is np.ndarray and pose.dtype is _F64:
        if pose.shape == (4, 4) and _rigid_inverse(pose.tolist(), planar, out_inv):
            np.copyto(out, pose)
            return
        if planar and pose.shape == (3,):
            x, y, th = pose.tolist()
            if math.isfinite(x + y + th):
                c, s = math.cos(th), math.sin(th)
                out.reshape(-1)[:12] = (c, -s, 0.0, x, s, c, 0.0, y, 0.0, 0.0, 1.0, 0.0)
                out_inv.reshape(-1)[:12] = (c, s, 0.0, -(c * x + s * y), -s, c, 0.0,
                                            s * x - c * y, 0.0, 0.0, 1.0, 0.0)
                return
    g = as_pose(pose, planar)
    np.copyto(out, g)
    np.copyto(out_inv, lie._inverse(g))


def _rigid_inverse(r: list, planar: bool, out_inv: np.ndarray) -> bool:
    """Write the inverse of the pose ``r`` (4 x 4 nested list) if it passes
    :func:`as_pose`'s checks; False when in doubt (then check it the slow way)."""
    (a, b, c, x), (d, e, f, y), (g, h, i, z), (w0, w1, w2, w3) = r
    if not math.isfinite(a + b + c + d + e + f + g + h + i + x + y + z + w0 + w1 + w2 + w3):
        return False
    t = _POSE_TOL
    if (abs(w0) > t or abs(w1) > t or abs(w2) > t or abs(w3 - 1.0) > t
            or abs(a * a + d * d + g * g - 1.0) > t or abs(b * b + e * e + h * h - 1.0) > t
            or abs(c * c + f * f + i * i - 1.0) > t or abs(a * b + d * e + g * h) > t
            or abs(a * c + d * f + g * i) > t or abs(b * c + e * f + h * i) > t
            or a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) <= 0.0):
        return False
    if planar and (abs(i - 1.0) > _PLANE_TOL or abs(g) > _PLANE_TOL or abs(h) > _PLANE_TOL
                   or abs(c) > _PLANE_TOL or abs(f) > _PLANE_TOL or abs(z) > _PLANE_TOL):
        return False
    out_inv.reshape(-1)[:12] = (a, d, g, -(a * x + d * y + g * z), b, e, h,
                                -(b * x + e * y + h * z), c, f, i, -(c * x + f * y + i * z))
    return True


def _on_surface(surface: Surface, p: np.ndarray, tol: float, i: int, arg: str,
                what: str) -> tuple[str, np.ndarray]:
    try:
        return surface.locate(p, tol)
    except SurfaceError as e:
        raise ContactError(arg, f"point {np.round(p, 9).tolist()} is not on the {what}'s "
                           f"surface ({e})", index=i, value=p) from None


@dataclass(frozen=True, eq=False)
class Object:
    """The grasped body (thesis §3.4: the object with body frame ``C_b``).

    Parameters
    ----------
    surface:
        Its :class:`~gforce.surfaces.Surface` in the body frame, or None (then
        contacts are given by points and normals and are not checked against a
        surface).
    mass:
        kg, > 0.
    inertia:
        Rotational inertia about the centre of mass in the body frame:
        (3, 3) symmetric positive definite kg m^2, or for a planar object the
        scalar ``I_zz``; None if unknown (kinematics only).
    pose:
        The body frame in the palm frame: (4, 4); for a planar object also
        (3, 3) SE(2) or ``(x, y, theta)`` (m, rad).  Default identity.
    planar:
        A planar object: contacts are 2-D points with 2-D normals and the
        grasp uses wrenches ``(f_x, f_y, m_z)``.

    >>> from gforce.surfaces import Sphere
    >>> ball = Object(Sphere(0.05), mass=0.2)
    >>> ball.planar, ball.pose.shape
    (False, (4, 4))
    """

    surface: Surface | None = None
    mass: float = 1.0
    inertia: Any = None
    pose: Any = None
    planar: bool = False

    def __post_init__(self) -> None:
        if self.surface is not None and not isinstance(self.surface, Surface):
            raise ValidationError("surface", f"expected a gforce Surface or None, got "
                                  f"{type(self.surface).__name__}", value=self.surface)
        object.__setattr__(self, "mass", as_real(self.mass, "mass", lo=0.0, lo_open=True))
        object.__setattr__(self, "planar", as_bool(self.planar, "planar"))
        if self.inertia is not None:
            if self.planar:
                izz = as_array(self.inertia, "inertia", ())
                if not float(izz) > 0:
                    raise ValidationError("inertia", f"I_zz must be > 0 kg m^2, got {float(izz)}",
                                          value=float(izz))
                object.__setattr__(self, "inertia", float(izz))
            else:
                Ic = as_matrix(self.inertia, "inertia", 3, 3)
                if not np.allclose(Ic, Ic.T, atol=1e-12 * (1 + np.abs(Ic).max())) or \
                        np.linalg.eigvalsh(0.5 * (Ic + Ic.T))[0] <= 0:
                    raise ValidationError("inertia", "must be symmetric positive definite",
                                          value=Ic)
                object.__setattr__(self, "inertia", Ic.copy())
        object.__setattr__(self, "pose", as_pose(self.pose, self.planar))

    def with_pose(self, pose: Any, *, validate: bool = True) -> Object:
        """The same object at another pose (same forms as the ``pose`` parameter).

        ``validate=False`` skips every check (the surface, mass and inertia were
        checked when this object was built): ``pose`` must then be a (4, 4)
        rigid transform (planar: keeping the xy-plane) that the caller owns and
        has checked -- the per-tick path of :class:`gforce.grasp.GraspState`.
        """
        if validate:
            return Object(self.surface, self.mass, self.inertia, pose, self.planar)
        new = object.__new__(Object)
        new.__dict__.update(self.__dict__)
        new.__dict__["pose"] = pose
        return new

    @property
    def planar_pose(self) -> np.ndarray:
        """(3, 3) SE(2) pose of a planar object."""
        g = self.pose
        return np.array([[g[0, 0], g[0, 1], g[0, 3]], [g[1, 0], g[1, 1], g[1, 3]],
                         [0.0, 0.0, 1.0]])


@dataclass(frozen=True, eq=False)
class Finger:
    """One finger: a :class:`~gforce.chain.Chain`, its base in the palm and its fingertip.

    Parameters
    ----------
    chain:
        The finger's kinematic chain; its tool frame is the fingertip frame
        ``C_fi`` (the last link).
    base:
        (4, 4) pose of the chain's base frame in the palm frame (default identity).
    tip:
        The fingertip :class:`~gforce.surfaces.Surface` in the tool frame, or
        None for a point fingertip at the tool frame's origin.

    >>> f = Finger(Chain.planar([1.0, 1.0]))
    >>> f.n, f.pose([0.0, 0.0])[:2, 3].tolist()
    (2, [2.0, 0.0])
    """

    chain: Chain
    base: Any = None
    tip: Surface | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.chain, Chain):
            raise ValidationError("chain", f"expected a gforce Chain, got "
                                  f"{type(self.chain).__name__}", value=self.chain)
        if self.tip is not None and not isinstance(self.tip, Surface):
            raise ValidationError("tip", f"expected a gforce Surface or None, got "
                                  f"{type(self.tip).__name__}", value=self.tip)
        g = np.eye(4) if self.base is None else lie.check_transform(
            as_matrix(self.base, "base", 4, 4), "base", tol=1e-6)
        object.__setattr__(self, "base", g.copy())
        object.__setattr__(self, "_Ad_base", lie._adjoint(g))

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.chain.n

    @property
    def is_planar(self) -> bool:
        """True if the chain is planar and its base keeps the xy-plane."""
        if not self.chain.is_planar:
            return False
        try:
            _planar_pose(self.base, "base")
        except ValidationError:
            return False
        return True

    @property
    def base_adjoint(self) -> np.ndarray:
        """``Ad_base`` (6, 6): maps twists in the chain's base frame to the palm frame (a copy)."""
        return self._Ad_base.copy()  # type: ignore[attr-defined]

    def pose(self, q: Any) -> np.ndarray:
        """Fingertip (tool) frame in the palm frame (4, 4) at ``q`` (m_i,)."""
        return self.base @ self.chain.fk(q)

    def jacobian(self, q: Any) -> np.ndarray:
        """Spatial Jacobian (6, m_i) in the palm frame, ``Ad_base J_s`` (eq. 3.36)."""
        return self._Ad_base @ self.chain.jacobian(q, "space")  # type: ignore[attr-defined]


@dataclass(frozen=True, eq=False)
class Hand:
    """A robot hand (thesis Def. 3.10): fingers on a common palm.

    ``q`` for the hand stacks the fingers' joint vectors in order (m = sum m_i).

    >>> h = Hand([Finger(Chain.planar([1.0, 1.0])), Finger(Chain.planar([1.0]))])
    >>> h.m, [s.tolist() for s in h.split([1, 2, 3])]
    (3, [[1.0, 2.0], [3.0]])
    """

    fingers: tuple[Finger, ...]

    def __post_init__(self) -> None:
        try:
            fs = tuple(self.fingers)
        except TypeError:
            raise ValidationError("fingers", "expected a sequence of Finger") from None
        if not fs:
            raise ShapeError("fingers", "a hand needs at least one finger")
        for i, f in enumerate(fs):
            if not isinstance(f, Finger):
                raise ValidationError("fingers", f"expected a Finger, got {type(f).__name__}",
                                      index=i, value=f)
        object.__setattr__(self, "fingers", fs)

    @property
    def k(self) -> int:
        """Number of fingers."""
        return len(self.fingers)

    @property
    def m(self) -> int:
        """Total number of joints."""
        return sum(f.n for f in self.fingers)

    @property
    def joint_offsets(self) -> np.ndarray:
        """(k + 1,) first index of each finger's joints in ``q``."""
        return np.concatenate([[0], np.cumsum([f.n for f in self.fingers])]).astype(int)

    @property
    def is_planar(self) -> bool:
        """True if every finger is planar."""
        return all(f.is_planar for f in self.fingers)

    def split(self, q: Any) -> list[np.ndarray]:
        """Per-finger joint vectors of the stacked ``q`` (m,)."""
        qq = as_vector(q, "q", self.m)
        o = self.joint_offsets
        return [qq[o[i]:o[i + 1]] for i in range(self.k)]

    def grasp(self, obj: Object, contacts: Sequence[Contact], q: Any, **kwargs: Any) -> Grasp:
        """The grasp of ``obj`` at ``q``: see :meth:`gforce.grasp.Grasp.from_hand`."""
        from .grasp import Grasp

        return Grasp.from_hand(self, obj, contacts, q, **kwargs)


@dataclass(frozen=True, eq=False)
class Contact:
    """One contact of a finger with the object (thesis §3.4, eqs. 3.42-3.45).

    Located on the object either by ``point`` and ``normal`` (object frame;
    ``normal`` is the object's **outward** normal, as for
    :meth:`gforce.grasp.Grasp.from_contacts`; it may be omitted when the object has a
    surface) or by surface coordinates ``u`` (2,) on ``chart`` of the object's
    surface.  On the fingertip it is ``tip_point`` (3,) in the finger's tool
    frame, or -- by default -- wherever the object's contact point is at the
    configuration the grasp is built at (checked to lie on the fingertip).

    Parameters
    ----------
    model, mu, gamma, elliptic:
        The contact model and its cone (:class:`~gforce.cones.ContactCone`).
    rolling:
        A rolling contact (eq. 3.56): the grasp then checks that the relative
        curvature form is invertible, as Theorem 3.1 needs, and records the
        contact coordinates.  Needs surfaces on the object and the fingertip.

    >>> c = Contact("point", mu=0.5, point=[1.0, 0.0], normal=[1.0, 0.0])
    >>> c.model, c.mu
    ('point', 0.5)
    """

    model: ContactModel | str = "point"
    mu: float | None = 0.0
    gamma: float | None = None
    point: Any = None
    normal: Any = None
    u: Any = None
    chart: str | None = None
    tip_point: Any = None
    elliptic: bool = True
    rolling: bool = False

    def __post_init__(self) -> None:
        m = self.model
        if isinstance(m, str):
            ContactModel.parse(m, planar=m.strip().lower().startswith("planar"))
        elif not isinstance(m, ContactModel):
            raise ContactError("model", f"expected a ContactModel or its name, got {m!r:.60}",
                               value=m)
        # real numbers (their ranges are checked where the grasp is built, naming the
        # contact's index)
        for name in ("mu", "gamma"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, as_real(v, name))
        # real vectors of the right length; their finiteness is checked where the grasp is
        # built, which names the contact's index
        for name in ("point", "normal", "tip_point", "u"):
            v = getattr(self, name)
            if v is not None:
                a = as_float_array(v, name)
                if a.shape not in (((2,),) if name == "u" else ((2,), (3,))):
                    raise ShapeError(name, f"expected a {'2-' if name == 'u' else '2- or 3-'}"
                                     f"vector, got shape {a.shape}")
                object.__setattr__(self, name, a.copy())
        if self.chart is not None and not isinstance(self.chart, str):
            raise ValidationError("chart", f"expected a chart name or None, got "
                                  f"{self.chart!r:.60}", value=self.chart)
        object.__setattr__(self, "elliptic", as_bool(self.elliptic, "elliptic"))
        object.__setattr__(self, "rolling", as_bool(self.rolling, "rolling"))

    # -- its cone and where it is --------------------------------------------------
    def cone(self, planar: bool, i: int) -> ContactCone:
        """Contact ``i``'s :class:`~gforce.cones.ContactCone` (planar or spatial model).

        ``mu = None`` is allowed (as 0) only for frictionless contacts; bad
        parameters raise :class:`~gforce.errors.ContactError` naming contact ``i``.
        """
        model = ContactModel.parse(self.model, planar=planar, index=i)
        return cone_of(model, self.mu, self.gamma, self.elliptic, i)

    def object_frame(self, obj: Object, i: int, surface_tol: float = 1e-6,
                     normal_tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
        """The contact frame ``(R_oc, p_oc)`` on ``obj`` (object frame) of contact ``i``.

        ``R_oc`` (3, 3) has z along the inward normal (planar: (2, 2), y
        inward); ``p_oc`` (3,) / (2,) m.  From ``u`` on the object's surface,
        or from ``point`` (on the surface within ``surface_tol`` m, if it has
        one) and ``normal`` (agreeing with the surface's within
        ``normal_tol``; taken from the surface if omitted).
        """
        dim = 2 if obj.planar else 3
        surf = obj.surface
        if self.u is not None:
            if obj.planar:
                raise ContactError("contacts", "surface coordinates u need a spatial object "
                                   "with a surface", index=i)
            if surf is None:
                raise ContactError("contacts", "surface coordinates u given but the object has "
                                   "no surface", index=i, value=self.u)
            try:
                geo = surf.geometry(self.u, self.chart)
            except SurfaceError as e:
                raise ContactError("contacts", f"surface coordinates: {e}", index=i,
                                   value=self.u) from None
            x, y, nz = geo.frame[:, 0], geo.frame[:, 1], geo.frame[:, 2]
            return np.column_stack([x, -y, -nz]), geo.point.copy()
        if self.point is None:
            raise ContactError("contacts", "needs a point (and normal) or surface coordinates u",
                               index=i)
        p = _contact_vector(self.point, i, "point", dim)
        n_surf = None
        if surf is not None and not obj.planar:
            chart, u = _on_surface(surf, p, surface_tol, i, "contacts", "object")
            n_surf = surf.normal(u, chart)
        if self.normal is None:
            if n_surf is None:
                raise ContactError("contacts", "a contact given by a point needs its outward "
                                   "normal (the object has no surface to take it from)", index=i)
            normal = n_surf
        else:
            normal = _contact_vector(self.normal, i, "normal", dim)
            r = float(np.linalg.norm(normal))
            if not math.isfinite(r) or r < 1e-12:
                raise ContactError("contacts", f"normal must be non-zero and finite, got "
                                   f"{normal.tolist()}", index=i, value=normal)
            if n_surf is not None and float(np.linalg.norm(normal / r - n_surf)) > normal_tol:
                raise ContactError("contacts", f"normal {normal.tolist()} disagrees with the "
                                   f"surface's outward normal {np.round(n_surf, 9).tolist()}",
                                   index=i, value=normal)
        R = (contact_frame_planar if obj.planar else contact_frame)(normal, i)
        return R, p.copy()

    def fingertip_point(self, finger: Finger, g_pf: np.ndarray, p_c: np.ndarray, i: int,
                        surface_tol: float = 1e-6, touch_tol: float | None = 1e-6
                        ) -> np.ndarray:
        """Contact ``i``'s point (3,) on the fingertip, in the finger's tool frame (m).

        ``tip_point`` if given (on the fingertip surface within ``surface_tol``),
        else where the object's contact point ``p_c`` (3,) (palm frame) is for
        the fingertip pose ``g_pf`` (4, 4): on the fingertip surface, or for a
        point fingertip at the tool origin, within ``touch_tol`` m (None: no check).
        """
        if self.tip_point is not None:
            tp = _contact_vector(self.tip_point, i, "tip_point", 3)
            if finger.tip is not None:
                _on_surface(finger.tip, tp, surface_tol, i, "tip_point", "fingertip")
            return tp
        tp = (lie._inverse(g_pf) @ np.append(p_c, 1.0))[:3]
        if finger.tip is not None:
            _on_surface(finger.tip, tp, touch_tol if touch_tol is not None else surface_tol,
                        i, "q", "fingertip")
        elif touch_tol is not None and float(np.linalg.norm(tp)) > touch_tol:
            gap = float(np.linalg.norm(tp))
            raise ContactError("q", f"the point fingertip of finger {i} is {gap:.3g} m "
                               f"from contact {i} at {p_c.tolist()} (tol {touch_tol:g} m)",
                               index=i, value=gap)
        return tp

    def rolling_coordinates(self, finger: Finger, obj: Object, i: int, g_pf: np.ndarray,
                            p_c: np.ndarray, tol: float = 1e-6) -> ContactCoordinates:
        """The contact coordinates ``(u_f, u_o, psi)`` of rolling contact ``i`` (eq. 3.56).

        From the fingertip pose ``g_pf`` and the object's pose, at the palm
        point ``p_c`` (3,); raises :class:`~gforce.errors.SingularContactGeometry`
        if the relative curvature form is not invertible (Theorem 3.1).  A
        planar grasp uses the same (spatial) surfaces, cut by the plane of
        motion: the contact must lie in it with both normals in it (e.g. a
        spherical fingertip on a :class:`~gforce.surfaces.Box` face).
        """
        if finger.tip is None or obj.surface is None:
            raise ContactError("contacts", "a rolling contact needs surfaces on both the object "
                               "(Object(surface=...)) and the fingertip (Finger(tip=...))",
                               index=i)
        try:
            cc = contact_coordinates_from_poses(finger.tip, obj.surface, p_c, g_pf, obj.pose,
                                                tol=max(tol, 1e-12))
        except (SurfaceError, ContactError) as e:
            raise ContactError("contacts", f"rolling contact: {e}", index=i, value=p_c) from None
        if obj.planar:
            n_o = obj.pose[:3, :3] @ obj.surface.normal(cc.u_o, cc.chart_o)
            if abs(float(n_o[2])) > 1e-9:
                raise ContactError("contacts", f"a planar rolling contact needs the surfaces' "
                                   f"normals in the plane of motion, got the object's "
                                   f"{np.round(n_o, 9).tolist()}", index=i, value=n_o)
        Kf = finger.tip.curvature(cc.u_f, cc.chart_f)
        Ko = obj.surface.curvature(cc.u_o, cc.chart_o)
        Krel = relative_curvature(Kf, Ko, cc.psi)
        s = np.linalg.svd(Krel, compute_uv=False)
        if not s[-1] > max(1e-10 * s[0], 1e-9):
            raise SingularContactGeometry(
                f"the relative curvature form K_f + R_psi K_o R_psi = "
                f"{np.round(Krel, 6).tolist()} (singular values {s[0]:.3g}, {s[-1]:.3g} 1/m) "
                f"at u_f = {cc.u_f.tolist()}, u_o = {cc.u_o.tolist()}, psi = {cc.psi:.6g} is "
                f"singular; Theorem 3.1 needs it invertible for a rolling contact", index=i)
        return cc
