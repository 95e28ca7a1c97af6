"""Grasps: the grip Jacobian ``G``, the hand Jacobian ``J_h`` and the force cone ``K``
(thesis §3.4; the grasp ``Omega = (G, K, J_h)``).

``G`` (d x n, eq. 3.53) maps the stacked contact forces ``x = (x_1, ..., x_k)``
(each in its contact frame, see :mod:`gforce.cones`) to the object wrench in
the object frame; ``d = 6`` (``(f, m)``) spatially, ``d = 3``
(``(f_x, f_y, m_z)``) for planar grasps.

>>> import numpy as np
>>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "point", mu=0.5)
>>> g.G.shape, g.n_contacts, g.n
((6, 6), 2, 6)
>>> w = g.G @ np.array([0, 0, 1.0, 0, 0, 1.0])   # equal squeeze: no net wrench
>>> bool(np.allclose(w, 0))
True
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._validate import as_array, as_matrix
from .cones import ContactCone, ContactModel, wrench_basis
from .errors import ContactError, ShapeError
from .lie import hat

__all__ = ["Grasp", "contact_frame", "contact_frame_planar", "grip_jacobian_block"]


def contact_frame(normal: np.ndarray, index: int | None = None) -> np.ndarray:
    """Rotation (3, 3) of a contact frame whose z axis is ``-normal`` (inward).

    ``normal`` (3,) is the object's outward surface normal at the contact; its
    length does not matter but must be non-zero.  The x axis is the
    projection of the coordinate axis least aligned with z (deterministic).
    """
    n = np.asarray(normal, dtype=float)
    r = float(np.linalg.norm(n))
    if not np.isfinite(r) or r < 1e-12:
        raise ContactError("normals", f"normal must be non-zero and finite, got {n.tolist()}",
                           index=index, value=n)
    z = -n / r
    a = np.zeros(3)
    a[int(np.argmin(np.abs(z)))] = 1.0
    x = a - (a @ z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def contact_frame_planar(normal: np.ndarray, index: int | None = None) -> np.ndarray:
    """Rotation (2, 2) of a planar contact frame: y axis ``-normal`` (inward), x the tangent.

    The frame is right-handed: ``x = (n_y, -n_x) / |n|`` for the outward normal ``n``.
    """
    n = np.asarray(normal, dtype=float)
    r = float(np.linalg.norm(n))
    if not np.isfinite(r) or r < 1e-12:
        raise ContactError("normals", f"normal must be non-zero and finite, got {n.tolist()}",
                           index=index, value=n)
    y = -n / r
    x = np.array([-y[1], y[0]])
    return np.column_stack([x, y])


def grip_jacobian_block(R: np.ndarray, p: np.ndarray, model: ContactModel) -> np.ndarray:
    """``G_i = Ad^T_{g_oc^{-1}} B_i`` (eq. 3.52): contact force -> object wrench.

    Spatial: ``R`` (3, 3), ``p`` (3,) the contact frame in the object frame;
    returns (6, dim).  Planar: ``R`` (2, 2), ``p`` (2,); returns (3, dim) for
    wrenches ``(f_x, f_y, m_z)``.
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
    T[3:, :3] = hat(p) @ R
    return T @ B


def _per_contact(value: Any, k: int, name: str) -> list:
    if isinstance(value, (str, ContactModel)) or value is None or np.isscalar(value):
        return [value] * k
    vals = list(value)
    if len(vals) != k:
        raise ShapeError(name, f"expected one value per contact ({k}), got {len(vals)}")
    return vals


@dataclass(frozen=True, eq=False)
class Grasp:
    """A grasp ``Omega = (G, K, J_h)``.

    Attributes
    ----------
    G:
        Grip Jacobian (d, n): contact forces -> object wrench in the object frame.
    J_h:
        Hand Jacobian (n, m): joint velocities -> contact-frame velocities of
        the fingers relative to the object's contact points (eqs. 3.41, 3.48);
        the identity (n, n) for an analysis grasp without a hand.
    cones:
        One :class:`~gforce.cones.ContactCone` per contact.
    planar:
        True for planar grasps (d = 3).
    positions:
        Contact points in the object frame, (k, 3) or (k, 2), m.
    rotations:
        Contact frames' rotations in the object frame, (k, 3, 3) or (k, 2, 2).
    """

    G: np.ndarray
    J_h: np.ndarray
    cones: tuple[ContactCone, ...]
    planar: bool
    positions: np.ndarray
    rotations: np.ndarray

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
    def offsets(self) -> np.ndarray:
        """(k + 1,) start index of each contact's force components in ``x``."""
        return np.concatenate([[0], np.cumsum([c.dim for c in self.cones])]).astype(int)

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
        """
        dim = 2 if planar else 3
        P = as_array(points, "points", (None, dim))
        N = as_array(normals, "normals", (None, dim))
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
            cones.append(ContactCone(m, mus[i] if mus[i] is not None else 0.0, gammas[i],
                                     elliptic, index=i))
        Rs = np.array([(contact_frame_planar if planar else contact_frame)(N[i], i)
                       for i in range(k)])
        G = np.hstack([grip_jacobian_block(Rs[i], P[i], cones[i].model) for i in range(k)])
        return cls(G=G, J_h=np.eye(G.shape[1]), cones=tuple(cones), planar=planar,
                   positions=P, rotations=Rs)

    def with_hand_jacobian(self, J_h: Any) -> Grasp:
        """The same contacts with a hand Jacobian ``J_h`` (n, m)."""
        J = as_matrix(J_h, "J_h", self.n, None)
        return Grasp(self.G, J, self.cones, self.planar, self.positions, self.rotations)
