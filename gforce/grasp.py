"""Grasps: the grip Jacobian ``G``, the hand Jacobian ``J_h`` and the force cone ``K``
(thesis §3.4; the grasp ``Omega = (G, K, J_h)``), built from contact points or
from the hand model of :mod:`gforce.hand` (whose classes are re-exported here).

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
* :meth:`Grasp.from_hand` (or :meth:`~gforce.hand.Hand.grasp`) -- a
  :class:`~gforce.hand.Hand` of :class:`~gforce.hand.Finger` chains, an
  :class:`~gforce.hand.Object` and one :class:`~gforce.hand.Contact` per
  finger at a joint configuration ``q``.  The structure (cones, contact
  frames on the object and the fingertips, ``G``) is built once;
  :meth:`Grasp.update` re-evaluates ``J_h`` at a new ``q`` (and object pose)
  cheaply, for a control loop.

Analysis: :meth:`Grasp.is_stable` / :meth:`Grasp.is_manipulable` (Prop. 3.2),
:meth:`Grasp.force_closure` (Cor. 3.1, a convex program with a margin and,
when it fails, a verified certificate; :mod:`gforce.closure`), :meth:`Grasp.internal_force_basis`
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
>>> fc = g.force_closure()                       # two point contacts: spin about x is free
>>> bool(fc), np.round(np.abs(fc.certificate), 6).tolist()
(False, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0])
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import closure, lie
from ._validate import as_matrix, as_vector
from .cones import ContactCone, ContactModel, wrench_basis
from .errors import (
    ContactError,
    NonFiniteError,
    ShapeError,
    ValidationError,
)
from .hand import Contact, Finger, Hand, Object, contact_frame, contact_frame_planar
from .subspaces import RANK_RTOL as _RANK_RTOL
from .subspaces import left_null_basis, null_basis, numerical_rank, range_basis

__all__ = [
    "Grasp",
    "Contact",
    "Finger",
    "Hand",
    "Object",
    "JointVelocity",
    "contact_frame",
    "contact_frame_planar",
    "grip_jacobian_block",
    "hand_jacobian_block",
]


# ---------------------------------------------------------------------------
# Small pure functions
# ---------------------------------------------------------------------------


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


def _cone_for(model: ContactModel, mu: Any, gamma: Any, elliptic: bool, i: int) -> ContactCone:
    """Contact ``i``'s cone; ``mu = None`` is allowed (as 0) only for frictionless contacts."""
    if mu is None:
        if model not in (ContactModel.FRICTIONLESS, ContactModel.PLANAR_FRICTIONLESS):
            raise ContactError("mu", f"a {model.value} contact needs a friction coefficient mu "
                               f"(got None)", index=i, value=None)
        mu = 0.0
    return ContactCone(model, mu, gamma, bool(elliptic), index=i)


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


def _cone_margins(grasp: Grasp, x: np.ndarray) -> list[float]:
    o = grasp.offsets
    return [c.margin(x[o[i]:o[i + 1]]) for i, c in enumerate(grasp.cones)]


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
        cones, models, Rs, Ps = [], [], [], []
        for i, c in enumerate(cs):
            m = ContactModel.parse(c.model, planar=planar, index=i)
            cone = _cone_for(m, c.mu, c.gamma, c.elliptic, i)
            R, p = c.object_frame(obj, i, surface_tol, normal_tol)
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
            tp = c.fingertip_point(f, g_pf, p_c, i, surface_tol, touch_tol)
            tips[i] = tp
            if c.rolling:
                coords[i] = c.rolling_coordinates(f, obj, i, g_pf, p_c, surface_tol)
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
        return numerical_rank(s, rtol, self.G.shape) == self.d

    def is_manipulable(self, rtol: float = 1e-9) -> bool:
        """Prop. 3.2(2): manipulable iff ``R(J_h) contains R(G^T)``.

        Tested as ``|(I - P_{R(J_h)}) G^T| <= rtol |G|`` (spectral norms).
        """
        Q = range_basis(self.J_h)
        Gt = self.G.T
        resid = Gt - Q @ (Q.T @ Gt)
        return float(np.linalg.norm(resid, 2)) <= rtol * max(float(np.linalg.norm(Gt, 2)), 1e-300)

    def force_closure(self, tol: float = 1e-7, cert_tol: float = 1e-6) -> closure.ForceClosure:
        """Cor. 3.1: ``G(K cap R(J_h)) = R^d``; see :func:`gforce.closure.force_closure`.

        Returns a :class:`~gforce.closure.ForceClosure` (truthy, and ``.closed``,
        iff closure) with the margin and, when not, a verified certificate
        wrench direction.
        """
        return closure.force_closure(self, tol, cert_tol)

    def is_force_closure(self, tol: float = 1e-7, cert_tol: float = 1e-6) -> closure.ForceClosure:
        """Alias of :meth:`force_closure` (its former name)."""
        return self.force_closure(tol, cert_tol)

    # -- subspaces -----------------------------------------------------------------
    def internal_force_basis(self, rtol: float = _RANK_RTOL) -> np.ndarray:
        """Orthonormal basis (n, n - rank G) of the internal grasp forces ``eta(G)`` (eq. 3.63)."""
        return null_basis(self.G, rtol)

    def structural_force_basis(self, rtol: float = _RANK_RTOL) -> np.ndarray:
        """Orthonormal basis (n, n - rank J_h) of ``N(J_h^T)``: forces the joints cannot feel.

        ``x in R(J_h)`` iff ``basis^T x = 0`` (the constraint of Cor. 3.1);
        empty (n, 0) when ``J_h`` has full row rank (e.g. the identity).
        """
        return left_null_basis(self.J_h, rtol)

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
