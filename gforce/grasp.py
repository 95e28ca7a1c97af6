"""Grasps: the grip Jacobian ``G``, the hand Jacobian ``J_h`` and the force cone ``K``
(thesis §3.4; the grasp ``Omega = (G, K, J_h)``), and the hand, object and
contacts they are built from.

``G`` (d x n, eq. 3.53) maps the stacked contact forces ``x = (x_1, ..., x_k)``
(each in its contact frame, see :mod:`gforce.cones`) to the object wrench in
the object's body frame; ``d = 6`` (``(f, m)``) spatially, ``d = 3``
(``(f_x, f_y, m_z)``) for planar grasps.  ``J_h`` (n x m, eqs. 3.41, 3.48)
maps the finger joint rates to the contact-frame velocities of the
fingertips, so that the fundamental constraint (eq. 3.47) reads
``G^T V = J_h qdot`` with ``V`` the object's **body** twist, and the joint
torques that hold ``x`` are ``tau = J_h^T x`` (eq. 3.54).

Two ways to build a grasp:

* :meth:`Grasp.from_contacts` -- points and outward normals, for analysis
  without a hand (``J_h`` is the identity);
* :meth:`Grasp.from_hand` (or :meth:`Hand.grasp`) -- a :class:`Hand` of
  :class:`Finger` chains, an :class:`Object` and one :class:`Contact` per
  finger at a joint configuration ``q``.  The structure (cones, contact
  frames on the object and the fingertips, ``G``) is built once;
  :meth:`Grasp.update` re-evaluates ``J_h`` at a new ``q`` (and object pose)
  cheaply, for a control loop.

Analysis: :meth:`Grasp.is_stable` / :meth:`Grasp.is_manipulable` (Prop. 3.2),
:meth:`Grasp.is_force_closure` (Cor. 3.1, a convex program with a margin and,
when it fails, a verified certificate), :meth:`Grasp.internal_force_basis`
(``eta(G)``), :meth:`Grasp.structural_force_basis` (``N(J_h^T)``),
:meth:`Grasp.resist` (Problem 3.1a), :meth:`Grasp.joint_velocity`
(Problem 3.1b, eq. 3.64) and :meth:`Grasp.joint_torques` (eq. 3.54).

>>> import numpy as np
>>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.5)
>>> g.G.shape, g.n_contacts, g.n
((6, 6), 2, 6)
>>> w = g.G @ np.array([0, 0, 1.0, 0, 0, 1.0])   # equal squeeze: no net wrench
>>> bool(np.allclose(w, 0))
True
>>> fc = g.is_force_closure()                    # two point contacts: spin about x is free
>>> bool(fc), np.round(np.abs(fc.certificate), 6).tolist()
(False, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0])
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from . import lie
from ._validate import as_array, as_matrix, as_vector
from .chain import Chain
from .cones import ConeStack, ContactCone, ContactModel, conic_form, wrench_basis
from .errors import (
    ContactError,
    NonFiniteError,
    ShapeError,
    SingularContactGeometry,
    SolverError,
    SurfaceError,
    ValidationError,
)
from .surfaces import Surface

__all__ = [
    "Grasp",
    "Contact",
    "Finger",
    "Hand",
    "Object",
    "ForceClosure",
    "JointVelocity",
    "contact_frame",
    "contact_frame_planar",
    "grip_jacobian_block",
    "hand_jacobian_block",
    "null_basis",
    "range_basis",
    "force_closure",
]

_RANK_RTOL = 1e-9


# ---------------------------------------------------------------------------
# Small pure functions
# ---------------------------------------------------------------------------


def contact_frame(normal: np.ndarray, index: int | None = None) -> np.ndarray:
    """Rotation (3, 3) of a contact frame whose z axis is ``-normal`` (inward).

    ``normal`` (3,) is the object's outward surface normal at the contact; its
    length does not matter but must be non-zero.  The x axis is the
    projection of the coordinate axis least aligned with z (deterministic).
    """
    n = np.asarray(normal, dtype=float)
    r = float(np.linalg.norm(n)) if n.shape == (3,) else float("nan")
    if not np.isfinite(r) or r < 1e-12:
        raise ContactError("normals", f"normal must be a non-zero finite 3-vector, got "
                           f"{n.tolist()}", index=index, value=n)
    z = -n / r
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
    n = np.asarray(normal, dtype=float)
    r = float(np.linalg.norm(n)) if n.shape == (2,) else float("nan")
    if not np.isfinite(r) or r < 1e-12:
        raise ContactError("normals", f"normal must be a non-zero finite 2-vector, got "
                           f"{n.tolist()}", index=index, value=n)
    y = -n / r
    x = np.array([y[1], -y[0]])
    return np.column_stack([x, y])


def grip_jacobian_block(R: np.ndarray, p: np.ndarray, model: ContactModel) -> np.ndarray:
    """``G_i = Ad^T_{g_oc^{-1}} B_i`` (eqs. 3.51, 3.53): contact force -> object wrench.

    Spatial: ``R`` (3, 3), ``p`` (3,) m, the contact frame in the object frame;
    returns (6, dim).  Planar: ``R`` (2, 2), ``p`` (2,); returns (3, dim) for
    wrenches ``(f_x, f_y, m_z)`` (N, N m).
    """
    B = wrench_basis(model)
    if model.planar:
        T = np.zeros((3, 3))
        T[:2, :2] = R
        # m_z = p_x f_y - p_y f_x of the force R f_c
        T[2, :2] = p[0] * R[1] - p[1] * R[0]
        T[2, 2] = 1.0
        return T @ B
    T = np.zeros((6, 6))
    T[:3, :3] = R
    T[3:, 3:] = R
    T[3:, :3] = lie.hat(p) @ R
    return T @ B


def hand_jacobian_block(R: np.ndarray, p: np.ndarray, J: np.ndarray,
                        model: ContactModel) -> np.ndarray:
    """``J_h,i = B_i^T Ad^{-1}_{g_pc} J_i`` (eqs. 3.41, 3.48): joint rates -> contact velocity.

    ``R``, ``p``: the contact frame in the palm frame ((3, 3), (3,) m; planar
    (2, 2), (2,)); ``J``: the finger's spatial Jacobian in the palm frame
    ((6, m_i), twists ``(v, w)``; planar (3, m_i), rows ``(v_x, v_y, w_z)``).
    Returns (dim, m_i): the velocity (m/s, rad/s) of the fingertip's material
    point at the contact, in the contact frame, selected by ``B_i`` -- the same
    components ``G_i^T V`` gives for the object's point, so the contact is
    kept when they are equal (eq. 3.47).
    """
    B = wrench_basis(model)
    if model.planar:
        T = np.zeros((3, 3))
        T[:2, :2] = R.T
        T[:2, 2] = R.T @ np.array([-p[1], p[0]])
        T[2, 2] = 1.0
        return B.T @ (T @ J)
    Rt = R.T
    T = np.zeros((6, 6))
    T[:3, :3] = Rt
    T[3:, 3:] = Rt
    T[:3, 3:] = -Rt @ lie.hat(p)
    return B.T @ (T @ J)


def _svd_rank(s: np.ndarray, rtol: float) -> int:
    if s.size == 0 or s[0] <= 0.0:
        return 0
    return int(np.sum(s > rtol * s[0]))


def null_basis(A: np.ndarray, rtol: float = _RANK_RTOL) -> np.ndarray:
    """Orthonormal basis (n, n - rank) of the null space of ``A`` (r, n).

    The rank counts singular values above ``rtol`` times the largest.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[1]
    if A.shape[0] == 0:
        return np.eye(n)
    _, s, Vt = np.linalg.svd(A, full_matrices=True)
    r = _svd_rank(s, rtol)
    return Vt[r:].T.copy()


def range_basis(A: np.ndarray, rtol: float = _RANK_RTOL) -> np.ndarray:
    """Orthonormal basis (r, rank) of the range of ``A`` (r, n)."""
    A = np.asarray(A, dtype=float)
    if A.shape[1] == 0:
        return np.zeros((A.shape[0], 0))
    U, s, _ = np.linalg.svd(A, full_matrices=False)
    return U[:, :_svd_rank(s, rtol)].copy()


def _per_contact(value: Any, k: int, name: str) -> list:
    if isinstance(value, (str, ContactModel)) or value is None or np.isscalar(value):
        return [value] * k
    vals = list(value)
    if len(vals) != k:
        raise ShapeError(name, f"expected one value per contact ({k}), got {len(vals)}")
    return vals


def _contact_rows(x: Any, name: str, dim: int) -> np.ndarray:
    """(k, dim) per-contact rows; a non-finite row raises naming the contact and the row."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(name, f"cannot be read as a numeric array ({exc})") from None
    if a.ndim != 2 or a.shape[1] != dim:
        raise ShapeError(name, f"expected shape (k, {dim}) (one row per contact), got {a.shape}")
    for i, row in enumerate(a):
        if not np.all(np.isfinite(row)):
            raise NonFiniteError(name, f"contact {i} has a non-finite entry: {row.tolist()}",
                                 index=i, value=row.copy())
    return a


def _contact_vector(x: Any, i: int, what: str, dim: int) -> np.ndarray:
    """Contact ``i``'s ``what`` (point, normal, tip_point) as a finite (dim,) vector."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError("contacts", f"{what}: cannot be read as a numeric vector ({exc})",
                         index=i, value=x) from None
    if a.shape != (dim,):
        raise ShapeError("contacts", f"{what}: expected shape ({dim},), got {a.shape}",
                         index=i, value=a)
    if not np.all(np.isfinite(a)):
        raise NonFiniteError("contacts", f"{what} must be finite, got {a.tolist()}", index=i,
                             value=a)
    return a


def _cone_for(model: ContactModel, mu: Any, gamma: Any, elliptic: bool, i: int) -> ContactCone:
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


def _pose_from(x: Any, name: str, planar: bool) -> np.ndarray:
    """A (4, 4) pose from (4, 4), or for planar use (3, 3) SE(2) or ``(x, y, theta)``."""
    if x is None:
        return np.eye(4)
    a = np.asarray(x, dtype=float) if not isinstance(x, np.ndarray) else x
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


# ---------------------------------------------------------------------------
# Hand, object, contacts
# ---------------------------------------------------------------------------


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
        m = self.mass
        if not isinstance(m, (int, float, np.floating, np.integer)) or isinstance(m, bool) \
                or not math.isfinite(m) or m <= 0:
            raise ValidationError("mass", f"must be a finite number > 0 kg, got {m!r}", value=m)
        object.__setattr__(self, "mass", float(m))
        object.__setattr__(self, "planar", bool(self.planar))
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
        object.__setattr__(self, "pose", _pose_from(self.pose, "pose", self.planar))

    def with_pose(self, pose: Any) -> Object:
        """The same object at another pose (same forms as the ``pose`` parameter)."""
        return Object(self.surface, self.mass, self.inertia, pose, self.planar)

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
        object.__setattr__(self, "_Ad_base", lie.adjoint(g))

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
        """The grasp of ``obj`` at ``q``: see :meth:`Grasp.from_hand`."""
        return Grasp.from_hand(self, obj, contacts, q, **kwargs)


@dataclass(frozen=True, eq=False)
class Contact:
    """One contact of a finger with the object (thesis §3.4, eqs. 3.42-3.45).

    Located on the object either by ``point`` and ``normal`` (object frame;
    ``normal`` is the object's **outward** normal, as for
    :meth:`Grasp.from_contacts`; it may be omitted when the object has a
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


@dataclass(frozen=True, eq=False)
class _HandStructure:
    """What :meth:`Grasp.update` needs, fixed at build time."""

    models: tuple[ContactModel, ...]
    R_oc: np.ndarray        # (k, 3, 3) / (k, 2, 2) contact frames in the object frame
    p_oc: np.ndarray        # (k, 3) / (k, 2)
    tip_points: np.ndarray  # (k, 3) contact points on the fingertips, tool frames
    touch_tol: float | None


# ---------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ForceClosure:
    """Result of the force-closure test (Cor. 3.1): ``G(K cap R(J_h)) = R^d``?

    Attributes
    ----------
    is_closure:
        The answer; also the truth value of the result.
    margin:
        The largest ``t`` such that some internal force ``x`` (``G x = 0``,
        ``x in R(J_h)``, ``sum f_n <= 1``) has every contact cone margin
        ``>= t`` (dimensionless: N of margin per N of total normal force; for
        contacts whose admissible forces are confined to a face of their cone,
        the margin is measured within that face).  ``> tol`` iff closure when
        ``G`` is onto the span of the admissible forces; 0 when it is not.
    certificate:
        When not closure: a unit wrench direction ``y`` (d,) with
        ``y . G x <= support`` for every admissible ``x`` with ``sum f_n <= 1``
        -- no admissible contact force can push the object along ``y``.
        None when closure.
    support:
        ``max {y . G x : x in K cap R(J_h), sum f_n <= 1}`` of the certificate,
        from an independent solve (``<= cert_tol``); None when closure.
    internal_force:
        (n,) the internal force achieving ``margin`` (zeros if none).
    rank:
        Rank of ``G`` on the span of ``K cap R(J_h)`` (``d`` is needed).
    faces:
        Per contact: ``"interior"`` (admissible forces reach the cone's
        interior), ``"boundary"`` (confined to a face: a ray, or a face of a
        product cone) or ``"zero"`` (``R(J_h)`` lets the contact transmit nothing).
    tol:
        The tolerance on ``margin`` used for the decision.
    """

    is_closure: bool
    margin: float
    certificate: np.ndarray | None
    support: float | None
    internal_force: np.ndarray
    rank: int
    d: int
    faces: tuple[str, ...]
    tol: float

    def __bool__(self) -> bool:
        return self.is_closure

    def check(self, grasp: Grasp, tol: float = 1e-6) -> ForceClosure:
        """Re-verify against ``grasp``; returns self or raises :class:`SolverError`.

        Closure: the internal force has ``G x = 0``, lies in ``R(J_h)`` and in
        every cone with margin ``>= margin - tol``.  Not closure: the
        certificate's support, solved again, is ``<= tol``.
        """
        if self.is_closure:
            x = self.internal_force
            S = grasp.structural_force_basis()
            res = max(float(np.abs(grasp.G @ x).max()), float(np.abs(S.T @ x).max(initial=0.0)))
            cones = ConeStack(grasp.cones)
            margins = cones.margins(x)
            interior = [i for i, f in enumerate(self.faces) if f == "interior"]
            worst = min((margins[i] for i in interior), default=self.margin)
            outside = np.flatnonzero(~cones.contains(x, tol)).tolist()
            if res > tol or worst < self.margin - tol or outside:
                raise SolverError(f"force-closure internal force fails its check (residual "
                                  f"{res:.3g}, margin {worst:.3g} vs {self.margin:.3g}, "
                                  f"outside the cones of contacts {outside})",
                                  solver="clarabel")
            return self
        h = _support(grasp, self.certificate)
        if not h <= tol:
            raise SolverError(f"force-closure certificate fails its check: support {h:.3g} > "
                              f"{tol:g}", solver="clarabel")
        return self


@dataclass(frozen=True, eq=False)
class JointVelocity:
    """Solution of Problem 3.1(b): ``J_h qdot = G^T V`` (eq. 3.60).

    ``qdot`` (m,) = ``particular + internal_basis @ c`` (eq. 3.64) with
    ``particular`` the minimum-norm solution and ``internal_basis`` (m, r) an
    orthonormal basis of the internal-motion space ``eta(J_h)``;
    ``residual`` = ``|J_h qdot - G^T V|`` (m/s, rad/s).
    """

    qdot: np.ndarray
    particular: np.ndarray
    internal_basis: np.ndarray
    residual: float


# ---------------------------------------------------------------------------
# A tiny conic-program builder on Clarabel (s = b - A v in cone)
# ---------------------------------------------------------------------------


class _Program:
    def __init__(self, nv: int) -> None:
        self.nv = nv
        self.parts: dict[str, list[tuple[np.ndarray, np.ndarray, str | None]]] = {
            "zero": [], "nonneg": [], "soc": []}

    def add(self, kind: str, A: np.ndarray, b: np.ndarray | float = 0.0,
            tag: str | None = None) -> None:
        A = np.atleast_2d(np.asarray(A, dtype=float))
        if A.shape[0] == 0:
            return
        bb = np.broadcast_to(np.asarray(b, dtype=float), (A.shape[0],)).copy()
        self.parts[kind].append((A, bb, tag))

    def solve(self, q: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        import clarabel

        rows, bs, cones, tags = [], [], [], []
        r0 = 0
        for kind in ("zero", "nonneg"):
            size = 0
            for A, b, tag in self.parts[kind]:
                rows.append(A)
                bs.append(b)
                tags.append((tag, r0, r0 + A.shape[0]))
                r0 += A.shape[0]
                size += A.shape[0]
            if size:
                cones.append(clarabel.ZeroConeT(size) if kind == "zero"
                             else clarabel.NonnegativeConeT(size))
        for A, b, tag in self.parts["soc"]:
            rows.append(A)
            bs.append(b)
            tags.append((tag, r0, r0 + A.shape[0]))
            r0 += A.shape[0]
            cones.append(clarabel.SecondOrderConeT(A.shape[0]))
        A = sp.csc_matrix(np.vstack(rows))
        b = np.concatenate(bs)
        P = sp.csc_matrix((self.nv, self.nv))
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.tol_gap_abs = 1e-10
        settings.tol_gap_rel = 1e-10
        settings.tol_feas = 1e-10
        settings.max_iter = 200
        sol = clarabel.DefaultSolver(P, np.asarray(q, dtype=float), A, b, cones,
                                     settings).solve()
        ok = (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)
        if sol.status not in ok:
            raise SolverError(f"Clarabel could not solve a force-closure subproblem "
                              f"(status {sol.status})", solver="clarabel", status=str(sol.status))
        z = np.asarray(sol.z)
        duals: dict[str, np.ndarray] = {}
        for tag, a, c in tags:
            if tag is not None:
                duals[tag] = np.concatenate([duals.get(tag, np.zeros(0)), z[a:c]])
        return np.asarray(sol.x), duals


def _atoms(cones: Sequence[ContactCone]) -> list[tuple[str, np.ndarray, int]]:
    """The conic form's constraints as atoms: one per nonneg row, one per SOC block."""
    cf = conic_form(cones)
    out = []
    r0 = 0
    for kind, size in cf.blocks:
        rows = cf.A[r0:r0 + size]
        contact = int(cf.row_contact[r0])
        if kind == "nonneg":
            out.extend(("nonneg", rows[j:j + 1], contact) for j in range(size))
        else:
            out.append(("soc", rows, contact))
        r0 += size
    return out


def _admissible_rows(prog: _Program, atoms: list, n: int, nv: int) -> None:
    """x in K (unshifted), on the first n of nv variables."""
    for kind, R, _ in atoms:
        A = np.zeros((R.shape[0], nv))
        A[:, :n] = -R
        prog.add(kind, A, 0.0)


def _support(grasp: Grasp, y: np.ndarray) -> float:
    """``max {y . G x : x in K, x in R(J_h), sum f_n <= 1}``, solved on its own."""
    n = grasp.n
    atoms = _atoms(grasp.cones)
    prog = _Program(n)
    S = grasp.structural_force_basis()
    prog.add("zero", S.T, 0.0)
    budget = np.zeros((1, n))
    budget[0, _normals(grasp)] = 1.0
    prog.add("nonneg", budget, 1.0)
    _admissible_rows(prog, atoms, n, n)
    x, _ = prog.solve(-(grasp.G.T @ np.asarray(y, dtype=float)))
    return float(y @ (grasp.G @ x))


def _normals(grasp: Grasp) -> np.ndarray:
    o = grasp.offsets
    return np.array([o[i] + c.normal_index for i, c in enumerate(grasp.cones)], dtype=int)


def force_closure(grasp: Grasp, tol: float = 1e-7, cert_tol: float = 1e-6) -> ForceClosure:
    """Decide Cor. 3.1's ``G(K cap R(J_h)) = R^d`` by convex programs (Clarabel, exact cones).

    Let ``A = K cap R(J_h)`` (the admissible contact forces, a closed convex
    cone).  ``G(A) = R^d`` iff (i) ``G`` maps the span of ``A`` onto ``R^d``
    and (ii) some ``x`` in the relative interior of ``A`` has ``G x = 0``
    (if ``x0 in ri A`` and ``G x0 = 0``, any ``w = G z``, ``z in span A``, is
    ``G(x0 + eps z) / eps`` with ``x0 + eps z in A``; conversely
    ``G(ri A) = ri G(A) = R^d`` contains 0).  The relative interior is found
    first -- this is where the edge cases live:

    1. *Faces.* One SOCP maximises, for every cone constraint (a linear row
       or a second-order block of :func:`gforce.cones.conic_form`), a capped
       slack ``tau <= 1`` (and, for second-order blocks, the capped bound
       ``sigma <= 1``) over ``A``.  The slacks are superadditive on the cone
       ``A``, so the optimum is 1 for every constraint that *can* be strict
       on ``A`` and 0 for the others, all at once.  A constraint that cannot
       be strict confines ``A`` to a face: a linear row becomes an equality;
       a second-order block becomes a ray (its point at the optimum gives the
       direction) or, if its bound is 0 too, zero.  This covers ``R(J_h)`` a
       proper subspace (a finger that can push only along some directions,
       or not at all), ``mu = 0`` point contacts (a ray) and product soft
       cones.  ``ri A`` is then "every remaining constraint strict" within
       the subspace ``L'`` cut out by ``R(J_h)`` and those equalities, and
       ``span A = L'``.
    2. *Rank.* If ``G`` restricted to ``L'`` is not onto, ``G(A)`` lies in a
       hyperplane: the certificate is a unit normal ``y`` of it
       (``y . G x = 0`` on ``A``) and the margin is reported as 0.
    3. *Margin.* Otherwise maximise ``t`` subject to ``G x = 0``, ``x in L'``,
       ``sum_i f_n,i <= 1`` and every strict-capable constraint holding for
       ``x - t e_n`` (contact by contact: ``x_i - t e_n in K_i``, the cone
       margin of :class:`~gforce.cones.ContactCone` is ``>= t``), rays with
       bound ``>= t``.  ``t* > tol`` iff (ii).  When ``t* <= tol``, the dual
       multiplier ``y`` of ``G x = 0`` satisfies ``y . G x <= t*`` on the
       normalised admissible set (from the dual's stationarity with the cone
       multipliers in ``K*``); it is non-zero because a relative-interior
       point of ``A`` exists.  It is normalised and **verified** by an
       independent solve of its support (``<= cert_tol``), else
       :class:`~gforce.errors.SolverError`.

    ``grasp`` supplies ``G``, ``J_h`` and the cones; contacts are unisense
    and friction finite, as the corollary assumes.
    """
    G = grasp.G
    d, n = G.shape
    k = grasp.n_contacts
    atoms = _atoms(grasp.cones)
    S = grasp.structural_force_basis()
    normals = _normals(grasp)
    e_n = np.zeros((k, n))
    e_n[np.arange(k), normals] = 1.0

    # -- 1. faces ---------------------------------------------------------
    na = len(atoms)
    soc_ids = [a for a, (kind, _, _) in enumerate(atoms) if kind == "soc"]
    ns = len(soc_ids)
    nv = n + na + ns
    prog = _Program(nv)
    if S.shape[1]:
        A = np.zeros((S.shape[1], nv))
        A[:, :n] = S.T
        prog.add("zero", A, 0.0)
    caps = np.zeros((na + ns, nv))
    caps[:, n:] = np.eye(na + ns)
    prog.add("nonneg", caps, 1.0)                       # tau, sigma <= 1
    pos = np.zeros((na, nv))
    pos[:, n:n + na] = -np.eye(na)
    prog.add("nonneg", pos, 0.0)                        # tau >= 0
    for a, (kind, R, _) in enumerate(atoms):
        A = np.zeros((R.shape[0], nv))
        A[:, :n] = -R
        A[0, n + a] = 1.0                               # first row (the bound) minus tau
        prog.add(kind, A, 0.0)
    for j, a in enumerate(soc_ids):
        A = np.zeros((1, nv))
        A[0, :n] = -atoms[a][1][0]
        A[0, n + na + j] = 1.0                          # sigma <= bound
        prog.add("nonneg", A, 0.0)
    qv = np.zeros(nv)
    qv[n:] = -1.0
    v, _ = prog.solve(qv)
    x1 = v[:n]
    tau = v[n:n + na]
    sigma = dict(zip(soc_ids, v[n + na:], strict=True))
    state = []            # per atom: "strict", "ray", "zero"
    eq_rows = [S.T] if S.shape[1] else []
    for a, (kind, R, _) in enumerate(atoms):
        if tau[a] > 0.5:
            state.append("strict")
            continue
        if kind == "nonneg":
            state.append("zero")
            eq_rows.append(R)
            continue
        if sigma[a] > 0.5:
            u = float(R[0] @ x1)
            wv = R[1:] @ x1
            state.append("ray")
            eq_rows.append(R[1:] - np.outer(wv / u, R[0]))
        else:
            state.append("zero")
            eq_rows.append(R)
    faces = []
    for i in range(k):
        st = [state[a] for a, (_, _, c) in enumerate(atoms) if c == i]
        faces.append("interior" if all(s == "strict" for s in st)
                     else "zero" if all(s == "zero" for s in st) else "boundary")
    E = np.vstack(eq_rows) if eq_rows else np.zeros((0, n))
    BA = null_basis(E) if E.shape[0] else np.eye(n)

    # -- 2. rank ------------------------------------------------------------
    GB = G @ BA
    if BA.shape[1] == 0:
        rank = 0
        U = np.eye(d)
    else:
        U, s, _ = np.linalg.svd(GB, full_matrices=True)
        rank = _svd_rank(s, _RANK_RTOL) if np.abs(GB).max() > 1e-12 else 0
    if rank < d:
        y = U[:, -1].copy()
        y = y * (1.0 if y[np.argmax(np.abs(y))] > 0 else -1.0)
        h = _support(grasp, y)
        if not h <= cert_tol:
            raise SolverError(f"force closure: the rank certificate fails its check "
                              f"(support {h:.3g})", solver="clarabel")
        return ForceClosure(False, 0.0, y, h, np.zeros(n), rank, d, tuple(faces), tol)

    # -- 3. margin ------------------------------------------------------------
    nv = n + 1
    prog = _Program(nv)
    Ag = np.zeros((d, nv))
    Ag[:, :n] = G
    prog.add("zero", Ag, 0.0, tag="G")
    if E.shape[0]:
        Ae = np.zeros((E.shape[0], nv))
        Ae[:, :n] = E
        prog.add("zero", Ae, 0.0)
    Ab = np.zeros((1, nv))
    Ab[0, normals] = 1.0
    prog.add("nonneg", Ab, 1.0, tag="budget")
    for a, (kind, R, c) in enumerate(atoms):
        A = np.zeros((R.shape[0], nv))
        A[:, :n] = -R
        if state[a] == "strict":
            shift = R @ e_n[c]
            if kind == "nonneg" and shift[0] <= 0:
                shift = np.ones(1)
            A[:, n] = shift
        prog.add(kind, A, 0.0)
        if state[a] == "ray":
            Ar = np.zeros((1, nv))
            Ar[0, :n] = -R[0]
            c0 = float(R[0] @ e_n[c])
            Ar[0, n] = c0 if c0 > 0 else 1.0
            prog.add("nonneg", Ar, 0.0)
    qv = np.zeros(nv)
    qv[n] = -1.0
    v, duals = prog.solve(qv)
    t = float(v[n])
    # clean x onto span A = L': components the faces fix at zero (f_t of a mu = 0
    # contact, a contact that can transmit nothing) become exactly 0, not round-off.
    x = BA @ (BA.T @ v[:n])
    x[np.all(np.abs(BA) <= 1e-12, axis=1)] = 0.0
    if t > tol:
        return ForceClosure(True, t, None, None, x, rank, d, tuple(faces), tol)
    y = -duals["G"]
    ny = float(np.linalg.norm(y))
    if not ny > 1e-12:
        raise SolverError("force closure: the dual certificate vanished (numerically "
                          "degenerate grasp)", solver="clarabel")
    y = y / ny
    h = _support(grasp, y)
    if not h <= cert_tol:
        raise SolverError(f"force closure is numerically borderline: margin {t:.3g} <= tol "
                          f"{tol:g} but the certificate's support is {h:.3g} > {cert_tol:g}",
                          solver="clarabel")
    return ForceClosure(False, max(t, 0.0), y, h, x, rank, d, tuple(faces), tol)


# ---------------------------------------------------------------------------
# The grasp
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Grasp:
    """A grasp ``Omega = (G, K, J_h)`` (thesis §3.4).

    Attributes
    ----------
    G:
        Grip Jacobian (d, n): contact forces -> object wrench in the object frame.
    J_h:
        Hand Jacobian (n, m): joint velocities -> contact-frame velocities of
        the fingers at the contact points (eqs. 3.41, 3.48); the identity
        (n, n) for an analysis grasp without a hand.
    cones:
        One :class:`~gforce.cones.ContactCone` per contact.
    planar:
        True for planar grasps (d = 3).
    positions:
        Contact points in the object frame, (k, 3) or (k, 2), m.
    rotations:
        Contact frames' rotations in the object frame, (k, 3, 3) or (k, 2, 2).
    hand, obj, contacts, q:
        For a grasp built by :meth:`from_hand`: the hand, the object (at its
        pose), the contacts and the joint configuration (m,); else None.
    contact_coordinates:
        For rolling contacts of a hand grasp: the
        :class:`~gforce.contact.ContactCoordinates` ``(u_f, u_o, psi)`` per
        contact (None for the others); else None.
    """

    G: np.ndarray
    J_h: np.ndarray
    cones: tuple[ContactCone, ...]
    planar: bool
    positions: np.ndarray
    rotations: np.ndarray
    hand: Hand | None = None
    obj: Object | None = None
    contacts: tuple[Contact, ...] | None = None
    q: np.ndarray | None = None
    contact_coordinates: tuple | None = None
    _structure: _HandStructure | None = field(default=None, repr=False)
    _cache: dict = field(default_factory=dict, repr=False)

    # -- structure -------------------------------------------------------------
    @property
    def n_contacts(self) -> int:
        """Number of contacts k."""
        return len(self.cones)

    @property
    def n(self) -> int:
        """Number of contact force components."""
        return self.G.shape[1]

    @property
    def d(self) -> int:
        """Wrench dimension: 6 spatial, 3 planar."""
        return self.G.shape[0]

    @property
    def m(self) -> int:
        """Number of joints (columns of ``J_h``)."""
        return self.J_h.shape[1]

    @property
    def offsets(self) -> np.ndarray:
        """(k + 1,) start index of each contact's force components in ``x``."""
        return np.concatenate([[0], np.cumsum([c.dim for c in self.cones])]).astype(int)

    # -- construction ------------------------------------------------------------
    @classmethod
    def from_contacts(
        cls,
        points: Any,
        normals: Any,
        model: ContactModel | str | Sequence[ContactModel | str] = "point",
        mu: float | Sequence[float] = 0.0,
        gamma: float | Sequence[float] | None = None,
        *,
        planar: bool = False,
        elliptic: bool = True,
    ) -> Grasp:
        """A grasp for analysis without a hand (``J_h`` is the identity).

        Parameters
        ----------
        points:
            (k, 3) contact points in the object frame, m ((k, 2) if ``planar``).
        normals:
            (k, 3) / (k, 2) the object's **outward** surface normals at the
            points; each contact frame's z (planar: y) axis is their negative.
        model:
            A :class:`ContactModel` member or name (``"frictionless"``,
            ``"point"``, ``"soft"``), or one per contact.
        mu, gamma:
            Friction coefficient(s) and, for soft fingers, the torsional
            coefficient(s) in m; scalars or one per contact.
        planar:
            Planar grasp: wrenches ``(f_x, f_y, m_z)`` and planar contacts.
        elliptic:
            Soft fingers: elliptic (default) or product cone.

        Bad input raises a :class:`~gforce.errors.ValidationError` subclass
        naming the argument, the contact index and the value: a non-finite
        point or normal (``NonFiniteError``), a zero normal, ``mu < 0`` or
        non-finite, ``mu`` None for a contact with friction, ``gamma`` missing
        for a soft finger, an unknown model (``ContactError``).
        """
        dim = 2 if planar else 3
        P = _contact_rows(points, "points", dim)
        N = _contact_rows(normals, "normals", dim)
        k = P.shape[0]
        if k == 0:
            raise ShapeError("points", "a grasp needs at least one contact")
        if N.shape[0] != k:
            raise ShapeError("normals", f"expected {k} normals (one per point), got {N.shape[0]}")
        models = _per_contact(model, k, "model")
        mus = _per_contact(mu, k, "mu")
        gammas = _per_contact(gamma, k, "gamma")
        cones = []
        for i in range(k):
            m = ContactModel.parse(models[i], planar=planar, index=i)
            cones.append(_cone_for(m, mus[i], gammas[i], elliptic, i))
        Rs = np.array([(contact_frame_planar if planar else contact_frame)(N[i], i)
                       for i in range(k)])
        G = np.hstack([grip_jacobian_block(Rs[i], P[i], cones[i].model) for i in range(k)])
        return cls(G=G, J_h=np.eye(G.shape[1]), cones=tuple(cones), planar=planar,
                   positions=P, rotations=Rs)

    def with_hand_jacobian(self, J_h: Any) -> Grasp:
        """The same contacts with a hand Jacobian ``J_h`` (n, m) (an analysis grasp)."""
        J = as_matrix(J_h, "J_h", self.n, None)
        return Grasp(self.G, J, self.cones, self.planar, self.positions, self.rotations)

    @classmethod
    def from_hand(
        cls,
        hand: Hand,
        obj: Object,
        contacts: Sequence[Contact],
        q: Any,
        *,
        touch_tol: float | None = 1e-6,
        surface_tol: float = 1e-6,
        normal_tol: float = 1e-6,
    ) -> Grasp:
        """The grasp of ``obj`` by ``hand`` at joint configuration ``q`` (m,).

        One :class:`Contact` per finger (finger i touches at contact i).  The
        contact frames on the object (z = inward normal) give ``G`` (eq. 3.53,
        constant for fixed contacts); ``J_h = blockdiag(B_i^T Ad^{-1}_{g_pc,i}
        J_i(q_i))`` (eqs. 3.41, 3.48) with ``J_i`` the finger's spatial
        Jacobian in the palm frame and ``g_pc,i = g_po g_oc,i`` the contact
        frame in the palm frame.  Planar objects need planar fingers and use
        rows ``(v_x, v_y, w_z)``.

        Checks (each error names the contact index and the value):
        one contact per finger; a contact point on the object's surface
        (within ``surface_tol`` m) and its normal agreeing with the surface's
        (within ``normal_tol``, as ``|n - n_surface|``); the fingertip at
        the contact point (within ``touch_tol`` m; None skips it); for
        rolling contacts an invertible relative curvature form (Theorem 3.1).
        """
        if not isinstance(hand, Hand):
            raise ValidationError("hand", f"expected a Hand, got {type(hand).__name__}")
        if not isinstance(obj, Object):
            raise ValidationError("obj", f"expected an Object, got {type(obj).__name__}")
        try:
            cs = tuple(contacts)
        except TypeError:
            raise ValidationError("contacts", "expected a sequence of Contact") from None
        if len(cs) != hand.k:
            raise ShapeError("contacts", f"expected one contact per finger ({hand.k} fingers), "
                             f"got {len(cs)} contacts", value=len(cs))
        for i, c in enumerate(cs):
            if not isinstance(c, Contact):
                raise ValidationError("contacts", f"expected a Contact, got {type(c).__name__}",
                                      index=i, value=c)
        planar = obj.planar
        if planar:
            for i, f in enumerate(hand.fingers):
                if not f.is_planar:
                    raise ValidationError("hand", "a planar object needs planar fingers (axes "
                                          "along z, base in the xy-plane)", index=i)
        qs = hand.split(q)
        dim = 2 if planar else 3
        cones, models, Rs, Ps = [], [], [], []
        for i, c in enumerate(cs):
            m = ContactModel.parse(c.model, planar=planar, index=i)
            cone = _cone_for(m, c.mu, c.gamma, c.elliptic, i)
            R, p = _locate_on_object(obj, c, i, dim, surface_tol, normal_tol)
            cones.append(cone)
            models.append(m)
            Rs.append(R)
            Ps.append(p)
        Rs_a, Ps_a = np.array(Rs), np.array(Ps)
        G = np.hstack([grip_jacobian_block(Rs_a[i], Ps_a[i], models[i]) for i in range(hand.k)])

        # contact points on the fingertips (tool frames), fixed from here on
        g_po = obj.pose
        tips = np.zeros((hand.k, 3))
        coords: list = [None] * hand.k
        for i, (f, c) in enumerate(zip(hand.fingers, cs, strict=True)):
            g_pf = f.pose(qs[i])
            p_c = _palm_point(g_po, Ps_a[i], planar)
            if c.tip_point is not None:
                tp = _contact_vector(c.tip_point, i, "tip_point", 3)
                if f.tip is not None:
                    _on_surface(f.tip, tp, surface_tol, i, "tip_point", "fingertip")
            else:
                tp = (lie.inverse(g_pf) @ np.append(p_c, 1.0))[:3]
                if f.tip is not None:
                    _on_surface(f.tip, tp, touch_tol if touch_tol is not None else surface_tol,
                                i, "q", "fingertip")
                elif touch_tol is not None and float(np.linalg.norm(tp)) > touch_tol:
                    gap = float(np.linalg.norm(tp))
                    raise ContactError("q", f"the point fingertip of finger {i} is {gap:.3g} m "
                                       f"from contact {i} at {p_c.tolist()} (tol {touch_tol:g} m)",
                                       index=i, value=gap)
            tips[i] = tp
            if c.rolling:
                coords[i] = _rolling_coordinates(f, obj, c, i, g_pf, p_c, surface_tol)
        struct = _HandStructure(tuple(models), Rs_a, Ps_a, tips, touch_tol)
        qq = np.concatenate(qs) if qs else np.zeros(0)
        J = _hand_jacobian(hand, obj.pose, struct, qs, planar)
        grasp = cls(G=G, J_h=J, cones=tuple(cones), planar=planar, positions=Ps_a,
                    rotations=Rs_a, hand=hand, obj=obj, contacts=cs, q=qq,
                    contact_coordinates=tuple(coords) if any(c.rolling for c in cs) else None,
                    _structure=struct)
        if touch_tol is not None:
            grasp._check_touch(qs, obj.pose, touch_tol)
        return grasp

    def update(self, q: Any, pose: Any = None, *, touch_tol: float | None = ...) -> Grasp:
        """The same hand grasp at joints ``q`` (m,) and object ``pose`` (default unchanged).

        Contacts stay fixed on the object and on the fingertips (fixed contact,
        eq. 3.57), so ``G`` and the cones are reused and only ``J_h`` is
        re-evaluated -- cheap enough for every control tick.  ``touch_tol``
        (m; default: the one the grasp was built with, None skips) checks
        that each fingertip point is still at its contact point.  For rolling
        contacts, whose points move, build a new grasp at the new contact
        coordinates instead.
        """
        st = self._structure
        if st is None or self.hand is None or self.obj is None:
            raise ValidationError("grasp", "update() needs a grasp built from a hand "
                                  "(Grasp.from_hand)")
        obj = self.obj if pose is None else self.obj.with_pose(pose)
        qs = self.hand.split(q)
        J = _hand_jacobian(self.hand, obj.pose, st, qs, self.planar)
        tol = st.touch_tol if touch_tol is ... else touch_tol
        g = Grasp(self.G, J, self.cones, self.planar, self.positions, self.rotations,
                  self.hand, obj, self.contacts, np.concatenate(qs), self.contact_coordinates,
                  st, self._cache)
        if tol is not None:
            g._check_touch(qs, obj.pose, tol)
        return g

    def _check_touch(self, qs: list[np.ndarray], g_po: np.ndarray, tol: float) -> None:
        st = self._structure
        assert st is not None and self.hand is not None
        for i, f in enumerate(self.hand.fingers):
            g_pf = f.pose(qs[i])
            p_f = g_pf[:3, :3] @ st.tip_points[i] + g_pf[:3, 3]
            p_o = _palm_point(g_po, st.p_oc[i], self.planar)
            gap = float(np.linalg.norm(p_f - p_o))
            if gap > tol:
                raise ContactError("q", f"finger {i}'s contact point is {gap:.3g} m from contact "
                                   f"{i} on the object at {p_o.tolist()} (tol {tol:g} m)",
                                   index=i, value=gap)

    # -- Prop. 3.2 -----------------------------------------------------------------
    def is_stable(self, rtol: float = _RANK_RTOL) -> bool:
        """Prop. 3.2(1) (``K = R^n``): the grasp is stable iff ``G`` is onto (rank d)."""
        s = np.linalg.svd(self.G, compute_uv=False)
        return _svd_rank(s, rtol) == self.d

    def is_manipulable(self, rtol: float = 1e-9) -> bool:
        """Prop. 3.2(2): manipulable iff ``R(J_h) contains R(G^T)``.

        Tested as ``|(I - P_{R(J_h)}) G^T| <= rtol |G|`` (spectral norms).
        """
        Q = range_basis(self.J_h)
        Gt = self.G.T
        resid = Gt - Q @ (Q.T @ Gt)
        return float(np.linalg.norm(resid, 2)) <= rtol * max(float(np.linalg.norm(Gt, 2)), 1e-300)

    def is_force_closure(self, tol: float = 1e-7, cert_tol: float = 1e-6) -> ForceClosure:
        """Cor. 3.1: ``G(K cap R(J_h)) = R^d``; see :func:`force_closure`.

        Returns a :class:`ForceClosure` (truthy iff closure) with the margin
        and, when false, a verified certificate wrench direction.
        """
        return force_closure(self, tol, cert_tol)

    # -- subspaces -----------------------------------------------------------------
    def internal_force_basis(self, rtol: float = _RANK_RTOL) -> np.ndarray:
        """Orthonormal basis (n, n - rank G) of the internal grasp forces ``eta(G)`` (eq. 3.63)."""
        return null_basis(self.G, rtol)

    def structural_force_basis(self, rtol: float = _RANK_RTOL) -> np.ndarray:
        """Orthonormal basis (n, n - rank J_h) of ``N(J_h^T)``: forces the joints cannot feel.

        ``x in R(J_h)`` iff ``basis^T x = 0`` (the constraint of Cor. 3.1);
        empty (n, 0) when ``J_h`` has full row rank (e.g. the identity).
        """
        return null_basis(self.J_h.T, rtol)

    def internal_motion_basis(self, rtol: float = _RANK_RTOL) -> np.ndarray:
        """Orthonormal basis (m, m - rank J_h) of the internal motions ``eta(J_h)`` (eq. 3.64)."""
        return null_basis(self.J_h, rtol)

    # -- Problem 3.1 -----------------------------------------------------------------
    def resist(self, w: Any, *, backend: str = "clarabel") -> Any:
        """Problem 3.1(a): the minimum-norm ``x`` in ``K cap R(J_h)`` with ``G x = w``.

        ``w`` (d,) N / N m, in the object frame.  Solved by
        :class:`gforce.forces.ForceAllocator` (objective ``"min_norm"``),
        whose problem is built once per grasp structure and reused (also by
        grasps from :meth:`update`).  Returns its
        :class:`~gforce.forces.ForceSolution` (``.x`` (n,)); raises
        :class:`~gforce.errors.InfeasibleWrench` with a verified certificate
        when no admissible ``x`` produces ``w``.
        """
        from .forces import ForceAllocator, ForceProblem

        r = int(np.linalg.matrix_rank(self.J_h))
        key = ("resist", backend, r)
        alloc = self._cache.get(key)
        if alloc is None:
            problem = ForceProblem.from_grasp(self, "min_norm")
            alloc = ForceAllocator(problem, backend)
            self._cache[key] = alloc
        return alloc.solve(self.G, w, self.J_h)

    def joint_velocity(self, V: Any, internal: Any = None, *, tol: float = 1e-9
                       ) -> JointVelocity:
        """Problem 3.1(b): joint rates ``qdot`` (m,) with ``J_h qdot = G^T V`` (eqs. 3.60, 3.64).

        ``V`` (d,) is the object's body twist (m/s, rad/s); ``internal`` (r,)
        optional coefficients on :meth:`internal_motion_basis`.  The
        particular solution is the minimum-norm one (``J_h^+ G^T V``, which is
        eq. 3.64's ``J_h^T (J_h J_h^T)^{-1} G^T V`` when ``J_h`` is onto).
        Raises :class:`~gforce.errors.ValidationError` naming ``V`` if the
        fingers cannot accommodate it (residual above ``tol (1 + |G^T V|)``).
        """
        Vv = as_vector(V, "V", self.d)
        lam = self.G.T @ Vv
        part = np.linalg.lstsq(self.J_h, lam, rcond=None)[0]
        Nb = self.internal_motion_basis()
        qdot = part.copy()
        if internal is not None:
            c = as_vector(internal, "internal", Nb.shape[1])
            qdot = qdot + Nb @ c
        res = float(np.linalg.norm(self.J_h @ qdot - lam))
        if res > tol * (1.0 + float(np.linalg.norm(lam))):
            raise ValidationError("V", f"the object twist {Vv.tolist()} cannot be accommodated "
                                  f"by the fingers (|J_h qdot - G^T V| = {res:.3g}; the grasp "
                                  f"is not manipulable along it)", value=Vv)
        return JointVelocity(qdot, part, Nb, res)

    def joint_torques(self, x: Any) -> np.ndarray:
        """``tau = J_h^T x`` (m,) N m (eq. 3.54): the joint torques that hold forces ``x`` (n,)."""
        return self.J_h.T @ as_vector(x, "x", self.n)

    def contact_forces_in_object(self, x: Any) -> np.ndarray:
        """Each contact's force ``R_oc f_i`` in the object frame, (k, 3) / (k, 2), N."""
        xx = as_vector(x, "x", self.n)
        o = self.offsets
        out = np.zeros((self.n_contacts, 2 if self.planar else 3))
        for i, c in enumerate(self.cones):
            B = wrench_basis(c.model)
            f = B[:out.shape[1]] @ xx[o[i]:o[i + 1]]
            out[i] = self.rotations[i] @ f
        return out


# ---------------------------------------------------------------------------
# Hand-grasp helpers
# ---------------------------------------------------------------------------


def _palm_point(g_po: np.ndarray, p: np.ndarray, planar: bool) -> np.ndarray:
    p3 = np.array([p[0], p[1], 0.0]) if planar else p
    return g_po[:3, :3] @ p3 + g_po[:3, 3]


def _on_surface(surface: Surface, p: np.ndarray, tol: float, i: int, arg: str,
                what: str) -> tuple[str, np.ndarray]:
    try:
        return surface.locate(p, tol)
    except SurfaceError as e:
        raise ContactError(arg, f"point {np.round(p, 9).tolist()} is not on the {what}'s "
                           f"surface ({e})", index=i, value=p) from None


def _locate_on_object(obj: Object, c: Contact, i: int, dim: int, surface_tol: float,
                      normal_tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Contact frame (R_oc, p_oc) on the object for contact i."""
    surf = obj.surface
    if c.u is not None:
        if obj.planar:
            raise ContactError("contacts", "surface coordinates u need a spatial object with a "
                               "surface", index=i)
        if surf is None:
            raise ContactError("contacts", "surface coordinates u given but the object has no "
                               "surface", index=i, value=c.u)
        try:
            geo = surf.geometry(c.u, c.chart)
        except SurfaceError as e:
            raise ContactError("contacts", f"surface coordinates: {e}", index=i,
                               value=c.u) from None
        x, y, nz = geo.frame[:, 0], geo.frame[:, 1], geo.frame[:, 2]
        return np.column_stack([x, -y, -nz]), geo.point.copy()
    if c.point is None:
        raise ContactError("contacts", "needs a point (and normal) or surface coordinates u",
                           index=i)
    p = _contact_vector(c.point, i, "point", dim)
    n_surf = None
    if surf is not None and not obj.planar:
        chart, u = _on_surface(surf, p, surface_tol, i, "contacts", "object")
        n_surf = surf.normal(u, chart)
    if c.normal is None:
        if n_surf is None:
            raise ContactError("contacts", "a contact given by a point needs its outward normal "
                               "(the object has no surface to take it from)", index=i)
        normal = n_surf
    else:
        normal = _contact_vector(c.normal, i, "normal", dim)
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


def _rolling_coordinates(f: Finger, obj: Object, c: Contact, i: int, g_pf: np.ndarray,
                         p_c: np.ndarray, tol: float) -> Any:
    from .contact import contact_coordinates_from_poses, relative_curvature

    if obj.planar or f.tip is None or obj.surface is None:
        raise ContactError("contacts", "a rolling contact needs surfaces on both the object and "
                           "the fingertip (spatial grasp)", index=i)
    try:
        cc = contact_coordinates_from_poses(f.tip, obj.surface, p_c, g_pf, obj.pose,
                                            tol=max(tol, 1e-12))
    except (SurfaceError, ContactError) as e:
        raise ContactError("contacts", f"rolling contact: {e}", index=i, value=p_c) from None
    Kf = f.tip.curvature(cc.u_f, cc.chart_f)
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


def _hand_jacobian(hand: Hand, g_po: np.ndarray, st: _HandStructure, qs: list[np.ndarray],
                   planar: bool) -> np.ndarray:
    """blockdiag_i ``B_i^T Ad^{-1}_{g_pc,i} J_i(q_i)`` (eq. 3.48)."""
    dims = [mo.dim for mo in st.models]
    n = sum(dims)
    J = np.zeros((n, hand.m))
    r0 = 0
    o = hand.joint_offsets
    R_po = g_po[:3, :3]
    for i, f in enumerate(hand.fingers):
        Js = f.jacobian(qs[i])
        if planar:
            R = R_po[:2, :2] @ st.R_oc[i]
            p = (_palm_point(g_po, st.p_oc[i], True))[:2]
            blk = hand_jacobian_block(R, p, Js[[0, 1, 5]], st.models[i])
        else:
            R = R_po @ st.R_oc[i]
            p = R_po @ st.p_oc[i] + g_po[:3, 3]
            blk = hand_jacobian_block(R, p, Js, st.models[i])
        J[r0:r0 + dims[i], o[i]:o[i + 1]] = blk
        r0 += dims[i]
    return J
