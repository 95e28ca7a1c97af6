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
  finger at a joint configuration ``q``.

A hand grasp is split into what is fixed and what changes every tick: its
:class:`GraspStructure` (cones, contact frames on the object and the
fingertips, ``G``, the block layout of ``J_h``; validated once) and a
:class:`GraspState` (``q``, the object pose, ``G`` and ``J_h`` as buffers)
whose :meth:`GraspState.update` re-evaluates ``J_h`` in place -- the path for
a control loop (``state = grasp.state()`` once, then ``state.update(q, pose)``
per tick).  :meth:`Grasp.update` is the same as a new :class:`Grasp`.

Analysis: :meth:`Grasp.is_stable` / :meth:`Grasp.is_manipulable` (Prop. 3.2),
:meth:`Grasp.force_closure` (Cor. 3.1, a convex program with a margin and,
when it fails, a verified certificate; :mod:`gforce.closure`),
:meth:`Grasp.internal_force_basis` (``eta(G)``),
:meth:`Grasp.structural_force_basis` (``N(J_h^T)``),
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

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _chain_kernel, closure, lie
from ._validate import as_float_array, as_matrix, as_vector, check_finite
from .cones import ContactCone, ContactModel, wrench_basis
from .contact import ContactCoordinates
from .errors import (
    ContactError,
    NonFiniteError,
    ShapeError,
    SurfaceError,
    ValidationError,
)
from .hand import (
    Contact,
    Finger,
    Hand,
    Object,
    cone_of,
    contact_frame,
    contact_frame_planar,
    write_pose,
)
from .jacobians import (
    grip_jacobian_block,
    grip_jacobian_rate,
    hand_jacobian_block,
    rolling_contact_frame,
)
from .subspaces import RANK_RTOL as _RANK_RTOL
from .subspaces import left_null_basis, null_basis, numerical_rank, range_basis
from .surfaces import Chart

__all__ = [
    "Grasp",
    "GraspStructure",
    "GraspState",
    "Contact",
    "Finger",
    "Hand",
    "Object",
    "JointVelocity",
    "contact_frame",
    "contact_frame_planar",
    "grip_jacobian_block",
    "grip_jacobian_rate",
    "hand_jacobian_block",
    "rolling_contact_frame",
]


# ---------------------------------------------------------------------------
# Small pure functions
# ---------------------------------------------------------------------------


def _per_contact(value: Any, k: int, name: str) -> list:
    if isinstance(value, (str, ContactModel)) or value is None or np.isscalar(value):
        return [value] * k
    if not isinstance(value, (list, tuple, np.ndarray)):
        raise ValidationError(name, f"expected one value or one per contact, got "
                              f"{type(value).__name__}", value=value)
    vals = list(value)
    if len(vals) != k:
        raise ShapeError(name, f"expected one value per contact ({k}), got {len(vals)}")
    return vals


def _contact_rows(x: Any, name: str, dim: int) -> np.ndarray:
    """(k, dim) per-contact rows; a non-finite row raises naming the contact and the row."""
    a = as_float_array(x, name)
    if a.ndim != 2 or a.shape[1] != dim:
        raise ShapeError(name, f"expected shape (k, {dim}) (one row per contact), got {a.shape}")
    for i, row in enumerate(a):
        if not np.all(np.isfinite(row)):
            raise NonFiniteError(name, f"contact {i} has a non-finite entry: {row.tolist()}",
                                 index=i, value=row.copy())
    return a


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


# ---------------------------------------------------------------------------
# Structure and per-tick state of a hand grasp
# ---------------------------------------------------------------------------

# hat(p) = reshape(p @ _HAT9, (3, 3)) for p of shape (..., 3)
_HAT9 = np.stack([lie._hat(e).ravel() for e in np.eye(3)])
_F64 = np.dtype(np.float64)


def _selected_rows(model: ContactModel) -> list[int]:
    """Rows of the contact-frame twist ``(v, w)`` (6,) that ``B_i^T`` selects (eq. 3.48)."""
    B = wrench_basis(model)
    rows = [int(np.argmax(B[:, a])) for a in range(B.shape[1])]
    assert np.array_equal(B[rows, np.arange(len(rows))], np.ones(len(rows)))
    return [(0, 1, 5)[r] for r in rows] if model.planar else rows


def _frame4(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """A contact frame ``g_oc`` (4, 4) from ``R`` (3, 3) / (2, 2) and ``p`` (3,) / (2,)."""
    g = np.eye(4)
    n = R.shape[0]
    g[:n, :n] = R
    g[:n, 3] = p
    return g


class GraspStructure:
    """What is fixed for a hand grasp, validated once (built by :meth:`Grasp.from_hand`).

    The hand, the object (its surface, mass and inertia checked when it was
    made), the contacts and their cones and models, the contact frames on the
    object (``rotations`` (k, 3, 3) / (k, 2, 2), ``positions`` (k, 3) / (k, 2)
    m, object frame) and the contact points on the fingertips (``tip_points``
    (k, 3) m, tool frames), ``G`` (d, n) for those frames (eq. 3.53), the
    index offsets (``offsets`` (k + 1,) into ``x``, ``joint_offsets`` (k + 1,)
    into ``q``) and the block layout of ``J_h`` -- plus the fixed arrays of
    one batched forward pass over all fingers.  All arrays are read-only.

    A tick only changes numbers: :meth:`state` makes a :class:`GraspState`
    whose :meth:`GraspState.update` writes ``J_h`` for new joints and object
    pose into its own buffers.
    """

    def __init__(self, hand: Hand, obj: Object, contacts: tuple[Contact, ...],
                 cones: tuple[ContactCone, ...], rotations: np.ndarray, positions: np.ndarray,
                 tip_points: np.ndarray, touch_tol: float | None,
                 contact_coordinates: tuple | None) -> None:
        self.hand, self.obj, self.contacts, self.cones = hand, obj, contacts, cones
        self.planar = bool(obj.planar)
        self.models = tuple(c.model for c in cones)
        self.k, self.m, self.d = hand.k, hand.m, 3 if self.planar else 6
        self.offsets = np.concatenate([[0], np.cumsum([c.dim for c in cones])]).astype(int)
        self.n = int(self.offsets[-1])
        self.joint_offsets = hand.joint_offsets
        self.touch_tol = touch_tol
        self.contact_coordinates = contact_coordinates
        # rolling contacts: (fingertip surface, object surface) and their charts by name
        self.rolling = tuple(bool(c.rolling) for c in contacts)
        self.rolling_surfaces = tuple(
            (hand.fingers[i].tip, obj.surface) if c.rolling else None
            for i, c in enumerate(contacts))
        self._charts = tuple(
            None if sf is None else tuple({ch.name: ch for ch in x.charts} for x in sf)
            for sf in self.rolling_surfaces)
        self.rotations, self.positions = rotations.copy(), positions.copy()
        self.tip_points = tip_points.copy()
        self.G = np.hstack([grip_jacobian_block(rotations[i], positions[i], self.models[i])
                            for i in range(self.k)])
        for a in (self.rotations, self.positions, self.tip_points, self.G, self.offsets):
            a.setflags(write=False)
        self.cache: dict = {}      # solvers built for this structure (Grasp.resist)
        # -- the batched forward pass: fingers padded to n_max joints (identity exponentials)
        k, m = self.k, self.m
        nm = self.n_max = max(f.n for f in hand.fingers)
        # exp(xi q)[:3] = (1, sin q, cos q, q) @ B with chain's (1, sin q, 1 - cos q, q) rows
        # folded: B = [B_0 + B_2, B_1, -B_2, B_3]; padding joints are the identity
        self._B = np.zeros((nm, k, 4, 12))
        self._B[:, :, 0, [0, 5, 10]] = 1.0
        self._VW = np.zeros((nm, k, 3, 2))
        self._qidx = np.zeros((nm, k), dtype=np.intp)
        self._home = np.empty((k, 4, 4))
        for i, f in enumerate(hand.fingers):
            B, VW, home = f.chain._poe_structure()
            self._B[:f.n, i] = np.stack([B[:, 0] + B[:, 2], B[:, 1], -B[:, 2], B[:, 3]], 1)
            self._VW[:f.n, i], self._home[i] = VW, home
            self._qidx[:f.n, i] = self.joint_offsets[i] + np.arange(f.n)
        self._dense = all(f.n == nm for f in hand.fingers)
        self._prismatic = any(t != "R" for f in hand.fingers for t in f.chain.joint_types)
        self._base = np.array([f.base for f in hand.fingers])
        self._base_free = bool(np.all(self._base == np.eye(4)))
        # J_h[r, c] = F[j, i, row % 3, row // 3] (F's columns: R v + p x R w, R w, p x R w)
        # for contact i's selected rows and finger i's joints j
        src, dst = [], []
        for i in range(k):
            for a, row in enumerate(_selected_rows(self.models[i])):
                for j in range(hand.fingers[i].n):
                    src.append(((j * k + i) * 3 + row % 3) * 3 + row // 3)
                    dst.append((self.offsets[i] + a) * m + self.joint_offsets[i] + j)
        self._src, self._dst = np.array(src, dtype=np.intp), np.array(dst, dtype=np.intp)
        self._scratch: GraspState | None = None

    def state(self, q: Any, pose: Any = None, *, touch_tol: float | None = ...) -> GraspState:
        """A new :class:`GraspState` at joints ``q`` (m,) and object ``pose``.

        ``pose`` as for :class:`~gforce.hand.Object` (default: the pose the
        grasp was built at); ``touch_tol`` as for :meth:`GraspState.update`.
        """
        return GraspState(self).update(q, self.obj.pose if pose is None else pose,
                                       touch_tol=touch_tol)


class GraspState:
    """The numbers of a hand grasp at one tick: ``q``, the object pose, ``G`` and ``J_h``.

    Made by :meth:`GraspStructure.state` (or :meth:`Grasp.state`).  Every
    array is a buffer owned by the state and overwritten in place:

    * :meth:`update` ``(q, pose)`` -- the per-tick path: checks ``q`` and
      ``pose`` (cheaply), then one batched forward pass over all fingers
      writes ``J_h`` (n, m) (eq. 3.48) without building any matrix anew;
      ``G`` is unchanged (fixed contacts, eq. 3.57);
    * :meth:`set_contact` -- moves one contact's frames (rolling contacts,
      eq. 3.58): rewrites that contact's block of ``G`` and of ``J_h`` in place;
    * :meth:`set_coordinates` -- the same from contact coordinates ``(u_f, u_o,
      psi)`` through the two surfaces (:attr:`coordinates` holds them);
    * :meth:`grasp` -- a :class:`Grasp` snapshot (copies) for analysis.

    Copy ``J_h`` (or take :meth:`grasp`) to keep a tick's value past the next
    update.  How ``J_h`` is evaluated: with ``T_0 = g_oc^{-1} g_po^{-1}
    g_base`` each finger's product of exponentials ``T_j = T_0 exp(xi_1 q_1)
    ... exp(xi_j q_j)`` is expressed in its contact frame, so the columns
    ``Ad_{T_{j-1}} xi_j`` are the contact-frame Jacobian ``Ad^{-1}_{g_pc}
    J_i`` directly and ``B_i^T`` is a row selection.  With ``engine="auto"`` (the
    default) one call of the compiled chain kernel (:mod:`gforce._chain_kernel`)
    evaluates it when every finger's chain runs compiled
    (:attr:`gforce.chain.Chain.engine`); ``engine="numpy"`` keeps the NumPy path
    (the reference; both agree to round-off).  :attr:`engine` says which runs.

    >>> from gforce.models import two_finger_planar
    >>> hand = two_finger_planar()
    >>> s = hand.grasp_at(0.5).state()
    >>> q, pose = hand.configuration(0.6)
    >>> s = s.update(q, pose)                        # J_h rewritten in place
    >>> bool(np.allclose(s.J_h, hand.grasp_at(0.6).J_h))
    True
    """

    __slots__ = ("structure", "q", "pose", "G", "J_h", "rotations", "positions", "tip_points",
                 "coordinates",
                 "_moved", "_Ginv", "_qT", "_C", "_tip", "_coef", "_q3",
                 "_sin", "_cos", "_E3", "_Tk", "_Ek", "_X", "_TR", "_Tp", "_P9", "_P33", "_F",
                 "_Fvw", "_Fv", "_Fw", "_Fc", "_Fc0", "_Fflat", "_Jflat", "_vals", "_tipc",
                 "_tipflat", "_T", "_kernel")

    def __init__(self, structure: GraspStructure, *, engine: str = "auto") -> None:
        s = self.structure = structure
        k, nm = s.k, s.n_max
        self.q = np.zeros(s.m)
        self.pose = np.eye(4)
        self.G = s.G.copy()
        self.J_h = np.zeros((s.n, s.m))
        self.rotations = s.rotations.copy()
        self.positions = s.positions.copy()
        self.tip_points = s.tip_points.copy()
        self.coordinates = s.contact_coordinates
        self._moved = False
        self._Ginv = np.eye(4)
        self._C = np.array([lie._inverse(_frame4(s.rotations[i], s.positions[i]))
                            for i in range(k)])
        self._tip = s._home @ np.concatenate([s.tip_points, np.ones((k, 1))], axis=1)[:, :, None]
        # buffers of the forward pass, and views into them made once
        self._coef = np.ones((nm, k, 1, 4))                # (1, sin q, cos q, q)
        self._q3, self._sin, self._cos = (self._coef[..., 0, c] for c in (3, 1, 2))
        self._qT = self.q.reshape(k, nm).T if s._dense else None
        E = np.zeros((nm, k, 4, 4))
        E[..., 3, 3] = 1.0
        self._E3 = E.reshape(nm, k, 16)[..., None, :12]    # the top 3 x 4 of each exponential
        self._Ek = list(E)
        T = self._T = np.zeros((nm + 1, k, 4, 4))
        self._Tk = list(T)
        self._TR, self._Tp = T[:-1, :, :3, :3], T[:-1, :, :3, 3]
        self._X = np.empty((k, 4, 4))
        self._P9 = np.empty((nm, k, 9))
        self._P33 = self._P9.reshape(nm, k, 3, 3)
        F = self._F = np.empty((nm, k, 3, 3))
        self._Fvw, self._Fv, self._Fw = F[..., :2], F[..., 0], F[..., 1:2]
        self._Fc, self._Fc0 = F[..., 2:], F[..., 2]
        self._Fflat = F.reshape(-1)
        self._Jflat = self.J_h.reshape(-1)
        self._vals = np.empty(s._src.size)
        self._tipc = np.empty((k, 3, 1))
        self._tipflat = self._tipc.reshape(-1)
        if engine not in ("auto", "numpy"):
            raise ValidationError("engine", f"must be 'auto' or 'numpy', got {engine!r}",
                                  value=engine)
        self._kernel = self._compiled_kernel() if engine == "auto" else None

    def _compiled_kernel(self) -> _chain_kernel.GraspKernel | None:
        """The compiled ``J_h`` evaluation bound to this state's buffers, or None (NumPy)."""
        s = self.structure
        chains = [f.chain for f in s.hand.fingers]
        if any(c.engine != "compiled" for c in chains):
            return None
        lib = _chain_kernel.library()
        if lib is None:
            return None
        return _chain_kernel.GraspKernel(
            lib, chains, s._base, [int(o) for o in s.joint_offsets[:-1]],
            [int(o) for o in s.offsets[:-1]], [_selected_rows(mo) for mo in s.models], s.m,
            self.q, self._Ginv, self._C, self._tip, self.J_h, self._T[-1], self._tipc)

    @property
    def engine(self) -> str:
        """``"compiled"`` or ``"numpy"``: how :meth:`update` evaluates ``J_h``."""
        return "numpy" if self._kernel is None else "compiled"

    # -- the per-tick path -----------------------------------------------------
    def update(self, q: Any, pose: Any = None, *, touch_tol: float | None = ...
               ) -> GraspState:
        """Joints ``q`` (m,) and object ``pose`` (default: unchanged); returns ``self``.

        ``pose``: (4, 4), or for planar grasps ``(x, y, theta)`` or (3, 3) SE(2)
        (m, rad).  ``touch_tol`` (m; default the structure's, None skips)
        checks each fingertip's contact point is at its contact on the object,
        raising :class:`~gforce.errors.ContactError` naming the finger (the
        state then holds the rejected ``q`` and pose).  Bad ``q`` or ``pose``
        raise before anything is written.
        """
        s = self.structure
        if type(q) is np.ndarray and q.dtype is _F64 and q.shape == self.q.shape:
            if not math.isfinite(float(q @ q)):
                check_finite(q, "q")
        else:
            q = as_vector(q, "q", s.m)
        if pose is not None:
            write_pose(pose, s.planar, self.pose, self._Ginv)
        np.copyto(self.q, q)
        self._evaluate()
        tol = s.touch_tol if touch_tol is ... else touch_tol
        if tol is not None:
            self._check_touch(tol)
        return self

    def _evaluate(self) -> None:
        """``J_h`` at the stored ``q`` and pose: one forward pass of every finger at once."""
        if self._kernel is not None:                       # also the touch check's points
            self._kernel.run()
            return
        s = self.structure
        if s._dense:                                       # every finger has n_max joints
            np.sin(self._qT, out=self._sin)
            np.cos(self._qT, out=self._cos)
            if s._prismatic:
                np.copyto(self._q3, self._qT)
        else:
            np.take(self.q, s._qidx, out=self._q3)
            np.sin(self._q3, out=self._sin)
            np.cos(self._q3, out=self._cos)
        np.matmul(self._coef, s._B, out=self._E3)         # exp(xi_j q_j), (n_max, k, 4, 4)
        T = self._Tk
        if s._base_free:                                   # T_0 = g_oc^-1 g_po^-1 (g_base)
            np.matmul(self._C, self._Ginv, out=T[0])
        else:
            np.matmul(self._C, np.matmul(self._Ginv, s._base, out=self._X), out=T[0])
        for j, Ej in enumerate(self._Ek):
            np.matmul(T[j], Ej, out=T[j + 1])
        # Ad_{T_{j-1}} xi_j = (R v + p x R w, R w), the contact-frame Jacobian's columns
        np.matmul(self._TR, s._VW, out=self._Fvw)
        np.matmul(self._Tp, _HAT9, out=self._P9)
        np.matmul(self._P33, self._Fw, out=self._Fc)
        np.add(self._Fv, self._Fc0, out=self._Fv)
        np.take(self._Fflat, s._src, out=self._vals)
        self._Jflat[s._dst] = self._vals

    def _check_touch(self, tol: float) -> None:
        if self._kernel is None:                           # (the kernel wrote them)
            np.matmul(self._T[-1, :, :3], self._tip, out=self._tipc)  # tips, contact frames
        v = self._tipflat
        if float(v @ v) > tol * tol:                       # else every gap is below tol
            gaps = self.touch_gaps()
            if float(gaps.max()) > tol:
                i = int(np.argmax(gaps > tol))
                p = self.positions[i]
                p_o = self.pose[:3, :3] @ (np.append(p, 0.0) if p.size == 2 else p) \
                    + self.pose[:3, 3]
                raise ContactError("q", f"finger {i}'s contact point is {gaps[i]:.3g} m from "
                                   f"contact {i} on the object at {p_o.tolist()} (tol "
                                   f"{tol:g} m)", index=i, value=float(gaps[i]))

    # -- moving contacts (rolling) --------------------------------------------------
    def set_contact(self, i: int, rotation: Any, position: Any, tip_point: Any) -> None:
        """Move contact ``i``: its frame on the object and its point on the fingertip.

        ``rotation`` (3, 3) / (2, 2) and ``position`` (3,) / (2,) m: the contact
        frame in the object frame (z -- planar: y -- along the inward normal);
        ``tip_point`` (3,) m in finger ``i``'s tool frame.  Rewrites contact
        ``i``'s columns of ``G`` (eq. 3.53) and its rows of ``J_h`` (at the
        current ``q`` and pose) in place -- the update a rolling contact needs
        along the contact equations (eq. 3.58), with nothing rebuilt.
        """
        s = self.structure
        if not isinstance(i, (int, np.integer)) or not 0 <= i < s.k:
            raise ValidationError("i", f"expected a contact index in [0, {s.k}), got {i!r}",
                                  value=i)
        dim = 2 if s.planar else 3
        R = as_matrix(rotation, "rotation", dim, dim)
        if s.planar:
            lie.check_rotation(_frame4(R, np.zeros(2))[:3, :3], "rotation", 1e-6)
        else:
            lie.check_rotation(R, "rotation", 1e-6)
        p = as_vector(position, "position", dim)
        tp = as_vector(tip_point, "tip_point", 3)
        self._place(i, R, p, tp)
        self._evaluate()

    def _place(self, i: int, R: np.ndarray, p: np.ndarray, tp: np.ndarray) -> None:
        """Write contact ``i``'s frame, its block of ``G`` and its tip point (no checks)."""
        s = self.structure
        self.rotations[i], self.positions[i], self.tip_points[i] = R, p, tp
        o = s.offsets
        self.G[:, o[i]:o[i + 1]] = grip_jacobian_block(R, p, s.models[i])
        self._C[i] = lie._inverse(_frame4(R, p))
        self._tip[i, :3, 0] = s._home[i, :3, :3] @ tp + s._home[i, :3, 3]
        self._moved = True

    def set_coordinates(self, coords: Sequence[ContactCoordinates | None]) -> GraspState:
        """Move the rolling contacts to their contact coordinates; returns ``self``.

        ``coords``: one entry per contact -- a
        :class:`~gforce.contact.ContactCoordinates` ``(u_f, u_o, psi)`` for a
        rolling contact (None leaves it where it is), None for a fixed one.
        Each rolling contact's frame on the object comes from the object's
        surface at ``u_o`` (:func:`rolling_contact_frame`) and its point on the
        fingertip from the fingertip's surface at ``u_f`` (tool frame); then
        ``G`` (eq. 3.53) and ``J_h`` (eq. 3.48, at the current ``q`` and pose)
        are rewritten in place, as :meth:`set_contact` does -- the per-tick
        update of a grasp whose contacts roll (eq. 3.58).  :attr:`coordinates`
        holds what was set.  A coordinate outside its chart raises
        :class:`~gforce.errors.SurfaceError` naming the contact (a chart that
        ran out); coordinates for a fixed contact raise
        :class:`~gforce.errors.ContactError`.
        """
        s = self.structure
        if len(coords) != s.k:
            raise ShapeError("coords", f"expected one entry per contact ({s.k}), got "
                             f"{len(coords)}", value=len(coords))
        new = list(self.coordinates) if self.coordinates is not None else [None] * s.k
        for i, c in enumerate(coords):
            if c is None:
                continue
            if not s.rolling[i]:
                raise ContactError("coords", "contact coordinates for a fixed contact (only "
                                   "rolling contacts move)", index=i, value=c)
            if not isinstance(c, ContactCoordinates):
                raise ContactError("coords", f"expected ContactCoordinates, got "
                                   f"{type(c).__name__}", index=i, value=c)
            ch_f, ch_o = self._rolling_charts(i, c)
            sf, so = s.rolling_surfaces[i]
            geo_o = so.local_geometry(ch_o, c.u_o)
            R, p = rolling_contact_frame(geo_o, s.planar)
            tp = sf.local_geometry(ch_f, c.u_f).point
            if s.planar and not (abs(geo_o.point[2]) <= 1e-9 and abs(geo_o.frame[2, 2]) <= 1e-9):
                raise SurfaceError("coords", f"u_o = {c.u_o.tolist()} on chart {ch_o.name!r} "
                                   f"is off the plane of motion (point z = "
                                   f"{geo_o.point[2]:.3g} m, normal z = {geo_o.frame[2, 2]:.3g})",
                                   index=i, value=c.u_o)
            self._place(i, R, p, tp)
            new[i] = c
        self.coordinates = tuple(new)
        self._evaluate()
        return self

    def _rolling_charts(self, i: int, c: ContactCoordinates) -> tuple[Chart, Chart]:
        """The charts of rolling contact ``i``'s coordinates, checked to hold them."""
        s = self.structure
        out = []
        for who, table, name, u in (("u_f", s._charts[i][0], c.chart_f, c.u_f),
                                    ("u_o", s._charts[i][1], c.chart_o, c.u_o)):
            surf = s.rolling_surfaces[i][0 if who == "u_f" else 1]
            ch = surf.charts[0] if name is None else table.get(name)
            if ch is None:
                raise SurfaceError("coords", f"{who}: unknown chart {name!r} of "
                                   f"{type(surf).__name__}; known: {list(table)}",
                                   index=i, value=name)
            if not ch.contains(u):
                raise SurfaceError("coords", f"{who} = {u.tolist()} left the domain "
                                   f"{list(ch.lower)} < u < {list(ch.upper)} of chart "
                                   f"{ch.name!r} of {type(surf).__name__} (the chart ran out)",
                                   index=i, value=u)
            out.append(ch)
        return out[0], out[1]

    # -- reading it ------------------------------------------------------------------
    def fingertip_poses(self) -> np.ndarray:
        """(k, 4, 4) the fingers' tool frames in the palm frame at the current ``q``."""
        Cinv = np.linalg.inv(self._C)
        return self.pose @ Cinv @ self._T[-1] @ self.structure._home

    def touch_gaps(self) -> np.ndarray:
        """(k,) m: each fingertip contact point's distance from its contact on the object."""
        c = np.matmul(self._T[-1, :, :3], self._tip)[:, :, 0]
        return np.sqrt(np.sum(c * c, axis=1))

    def grasp(self) -> Grasp:
        """A :class:`Grasp` of the current numbers (its own copies of ``J_h``, ``q``, pose).

        While no contact was moved it shares the structure's read-only ``G``
        and frames and can :meth:`Grasp.update`; after :meth:`set_contact` it
        is an analysis grasp at the moved frames (no structure).
        """
        s = self.structure
        obj = s.obj.with_pose(self.pose.copy(), validate=False)
        if self._moved:
            G, P, R = self.G.copy(), self.positions.copy(), self.rotations.copy()
            return Grasp(G, self.J_h.copy(), s.cones, s.planar, P, R, s.hand, obj,
                         s.contacts, self.q.copy(), self.coordinates, None, s.cache)
        return Grasp(s.G, self.J_h.copy(), s.cones, s.planar, s.positions, s.rotations, s.hand,
                     obj, s.contacts, self.q.copy(), s.contact_coordinates, s, s.cache)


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
    _structure: GraspStructure | None = field(default=None, repr=False)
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
            cones.append(cone_of(m, mus[i], gammas[i], elliptic, i))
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
        cones = tuple(c.cone(planar, i) for i, c in enumerate(cs))
        frames = [c.object_frame(obj, i, surface_tol, normal_tol) for i, c in enumerate(cs)]
        Rs, Ps = np.array([f[0] for f in frames]), np.array([f[1] for f in frames])
        # contact points on the fingertips (tool frames), fixed from here on
        tips = np.zeros((hand.k, 3))
        coords: list = [None] * hand.k
        for i, (f, c) in enumerate(zip(hand.fingers, cs, strict=True)):
            g_pf = f.pose(qs[i])
            p = Ps[i]
            p_c = obj.pose[:3, :3] @ (np.array([p[0], p[1], 0.0]) if planar else p) \
                + obj.pose[:3, 3]
            tips[i] = c.fingertip_point(f, g_pf, p_c, i, surface_tol, touch_tol)
            if c.rolling:
                cc = coords[i] = c.rolling_coordinates(f, obj, i, g_pf, p_c, surface_tol)
                # the frame a rolling contact keeps as it rolls: from the surfaces (Gauss frame)
                assert f.tip is not None and obj.surface is not None
                geo = obj.surface.geometry(cc.u_o, cc.chart_o)
                Rs[i], Ps[i] = rolling_contact_frame(geo, planar)
                tips[i] = f.tip.point(cc.u_f, cc.chart_f)
        structure = GraspStructure(hand, obj, cs, cones, Rs, Ps, tips, touch_tol,
                                   tuple(coords) if any(c.rolling for c in cs) else None)
        return structure.state(np.concatenate(qs), obj.pose, touch_tol=touch_tol).grasp()

    def update(self, q: Any, pose: Any = None, *, touch_tol: float | None = ...) -> Grasp:
        """The same hand grasp at joints ``q`` (m,) and object ``pose`` (default unchanged).

        Contacts stay fixed on the object and on the fingertips (fixed contact,
        eq. 3.57), so ``G`` and the cones are reused and only ``J_h`` is
        re-evaluated.  ``touch_tol`` (m; default: the one the grasp was built
        with, None skips) checks that each fingertip point is still at its
        contact point.  A convenience over :class:`GraspState` that returns a
        new :class:`Grasp`; a control loop keeps one state (:meth:`state`) and
        calls its :meth:`GraspState.update` instead.  For rolling contacts,
        whose points move, see :meth:`GraspState.set_contact`.
        """
        st = self._hand_structure("update()")
        state = st._scratch
        if state is None:
            state = st._scratch = GraspState(st)
        assert self.obj is not None
        state.update(q, self.obj.pose if pose is None else pose, touch_tol=touch_tol)
        return state.grasp()

    @property
    def structure(self) -> GraspStructure | None:
        """The fixed :class:`GraspStructure` of a hand grasp (None for analysis grasps)."""
        return self._structure

    def state(self) -> GraspState:
        """A new :class:`GraspState` at this grasp's ``q`` and object pose (hand grasps)."""
        st = self._hand_structure("state()")
        assert self.obj is not None
        return st.state(self.q, self.obj.pose, touch_tol=None)

    def _hand_structure(self, what: str) -> GraspStructure:
        if self._structure is None:
            raise ValidationError("grasp", f"{what} needs a grasp built from a hand "
                                  "(Grasp.from_hand) whose contacts were not moved")
        return self._structure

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
