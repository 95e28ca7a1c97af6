"""Contact models and their force cones (thesis §3.4, eqs. 3.49–3.51).

A contact transmits a force ``x_i`` expressed in its **contact frame**, whose
z axis is the object's *inward* normal (docs/conventions.md), so a finger that pushes
has ``f_n >= 0``:

=========================  ======================  =========================================
model                      ``x_i``                 cone ``K_i``
=========================  ======================  =========================================
FRICTIONLESS               ``(f_n)``               ``f_n >= 0``
POINT_WITH_FRICTION        ``(f_t1, f_t2, f_n)``   ``||f_t|| <= mu f_n``
SOFT_FINGER (elliptic)     ``(f_t1, f_t2, f_n,     ``sqrt(||f_t||^2/mu^2 + m_n^2/gamma^2)
                           m_n)``                  <= f_n``
SOFT_FINGER (product)      same                    ``||f_t|| <= mu f_n, |m_n| <= gamma f_n``
PLANAR_FRICTIONLESS        ``(f_n)``               ``f_n >= 0``
PLANAR_POINT_WITH_FRICTION ``(f_t, f_n)``          ``|f_t| <= mu f_n``
=========================  ======================  =========================================

Units: forces in N, ``m_n`` in N m, ``mu`` dimensionless, ``gamma`` in m
(torsional friction coefficient: moment per unit normal force).

The **margin** of a force in its cone is ``f_n - h(x)`` with ``h`` the cone's
gauge of the tangential part (``||f_t||/mu`` for a point contact): the amount
by which the normal force could drop before the contact slips, in N.  It is
``>= 0`` exactly inside the cone, and equals ``sup {t : x - t e_n in K}``, so
maximising it is a second-order cone program.

>>> cone = ContactCone(ContactModel.POINT_WITH_FRICTION, mu=0.5)
>>> cone.dim, cone.contains([0.3, 0.0, 1.0]), round(cone.margin([0.3, 0.0, 1.0]), 3)
(3, True, 0.4)
>>> cone.contains(cone.project([2.0, 0.0, 1.0]))
True
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from ._validate import as_vector
from .errors import ContactError

__all__ = [
    "ContactModel",
    "ContactCone",
    "ConicForm",
    "wrench_basis",
    "conic_form",
    "pyramid_form",
]


class ContactModel(Enum):
    """The contact models of §3.4 and their planar counterparts."""

    FRICTIONLESS = "frictionless"
    POINT_WITH_FRICTION = "point"
    SOFT_FINGER = "soft"
    PLANAR_FRICTIONLESS = "planar_frictionless"
    PLANAR_POINT_WITH_FRICTION = "planar_point"

    @property
    def dim(self) -> int:
        """Number of force components ``x_i`` the contact transmits."""
        return _DIMS[self]

    @property
    def planar(self) -> bool:
        """True for the planar models (wrenches ``(f_x, f_y, m_z)``)."""
        return self in (ContactModel.PLANAR_FRICTIONLESS, ContactModel.PLANAR_POINT_WITH_FRICTION)

    @property
    def normal_index(self) -> int:
        """Index of ``f_n`` within ``x_i``."""
        return {1: 0, 2: 1, 3: 2, 4: 2}[self.dim]

    @classmethod
    def parse(cls, model: ContactModel | str, planar: bool = False, index: int | None = None
              ) -> ContactModel:
        """A member from a member or its name (``"frictionless"``, ``"point"``, ``"soft"``).

        With ``planar=True`` the spatial names map to their planar counterparts.
        """
        if isinstance(model, str):
            key = model.strip().lower().replace("-", "_").replace(" ", "_")
            aliases = {
                "frictionless": cls.FRICTIONLESS,
                "point": cls.POINT_WITH_FRICTION,
                "point_with_friction": cls.POINT_WITH_FRICTION,
                "pcwf": cls.POINT_WITH_FRICTION,
                "soft": cls.SOFT_FINGER,
                "soft_finger": cls.SOFT_FINGER,
                "planar_frictionless": cls.PLANAR_FRICTIONLESS,
                "planar_point": cls.PLANAR_POINT_WITH_FRICTION,
                "planar_point_with_friction": cls.PLANAR_POINT_WITH_FRICTION,
            }
            if key not in aliases:
                raise ContactError(
                    "model",
                    f"unknown contact model {model!r}; known: frictionless, point, soft",
                    index=index,
                    value=model,
                )
            model = aliases[key]
        if not isinstance(model, ContactModel):
            raise ContactError("model", f"expected a ContactModel or its name, got {model!r}",
                               index=index)
        if planar and not model.planar:
            if model is cls.SOFT_FINGER:
                raise ContactError(
                    "model",
                    "a soft-finger contact has no planar counterpart (its normal moment "
                    "acts out of the plane)",
                    index=index,
                )
            model = {cls.FRICTIONLESS: cls.PLANAR_FRICTIONLESS,
                     cls.POINT_WITH_FRICTION: cls.PLANAR_POINT_WITH_FRICTION}[model]
        if not planar and model.planar:
            raise ContactError("model", f"{model.name} is planar but the grasp is spatial",
                               index=index)
        return model


_DIMS = {
    ContactModel.FRICTIONLESS: 1,
    ContactModel.POINT_WITH_FRICTION: 3,
    ContactModel.SOFT_FINGER: 4,
    ContactModel.PLANAR_FRICTIONLESS: 1,
    ContactModel.PLANAR_POINT_WITH_FRICTION: 2,
}


def wrench_basis(model: ContactModel) -> np.ndarray:
    """The contact's wrench basis ``B_i`` (eq. 3.50) in its contact frame.

    Shape (6, dim) for spatial models (wrench ``(f, m)``), (3, dim) for planar
    models (wrench ``(f_t, f_n, m_z)`` in the planar contact frame whose x axis
    is the tangent and y axis the inward normal).
    """
    if model is ContactModel.FRICTIONLESS:
        B = np.zeros((6, 1))
        B[2, 0] = 1.0
    elif model is ContactModel.POINT_WITH_FRICTION:
        B = np.zeros((6, 3))
        B[:3, :3] = np.eye(3)
    elif model is ContactModel.SOFT_FINGER:
        B = np.zeros((6, 4))
        B[:3, :3] = np.eye(3)
        B[5, 3] = 1.0
    elif model is ContactModel.PLANAR_FRICTIONLESS:
        B = np.array([[0.0], [1.0], [0.0]])
    else:
        B = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    return B


@dataclass(frozen=True)
class ContactCone:
    """The force cone ``K_i`` of one contact.

    Parameters
    ----------
    model:
        A :class:`ContactModel` (or its name).
    mu:
        Coulomb friction coefficient, ``0 <= mu < inf`` (ignored, may be 0, for
        frictionless contacts).
    gamma:
        Torsional friction coefficient in m, required (``> 0``) for soft fingers.
    elliptic:
        Soft fingers only: the elliptic cone (default) or the product model.
    index:
        Contact index, used in error messages.
    """

    model: ContactModel
    mu: float = 0.0
    gamma: float | None = None
    elliptic: bool = True
    index: int | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        model = ContactModel.parse(self.model, planar=False, index=self.index) \
            if isinstance(self.model, str) else self.model
        object.__setattr__(self, "model", model)
        mu = self.mu
        if not isinstance(mu, (int, float, np.floating, np.integer)) or isinstance(mu, bool) \
                or not math.isfinite(mu):
            raise ContactError("mu", f"friction coefficient must be a finite number, got {mu!r}",
                               index=self.index, value=mu)
        if mu < 0:
            raise ContactError("mu", f"friction coefficient must be >= 0, got {mu}",
                               index=self.index, value=mu)
        object.__setattr__(self, "mu", float(mu))
        if model is ContactModel.SOFT_FINGER:
            g = self.gamma
            if g is None:
                raise ContactError("gamma", "a soft-finger contact needs the torsional friction "
                                   "coefficient gamma", index=self.index)
            if not isinstance(g, (int, float, np.floating, np.integer)) or isinstance(g, bool) \
                    or not math.isfinite(g) or g <= 0:
                raise ContactError("gamma", f"torsional friction coefficient must be finite and "
                                   f"> 0, got {g!r}", index=self.index, value=g)
            if self.mu <= 0:
                raise ContactError("mu", "a soft-finger contact needs mu > 0", index=self.index,
                                   value=mu)
            object.__setattr__(self, "gamma", float(g))

    # -- structure -------------------------------------------------------
    @property
    def dim(self) -> int:
        """Number of force components."""
        return self.model.dim

    @property
    def normal_index(self) -> int:
        """Index of ``f_n`` in ``x_i``."""
        return self.model.normal_index

    def scaled(self, s: float) -> ContactCone:
        """The same cone with ``mu`` (and ``gamma``) multiplied by a safety factor ``s``."""
        if not (math.isfinite(s) and 0 < s <= 1):
            raise ContactError("safety", f"friction safety factor must lie in (0, 1], got {s}",
                               index=self.index, value=s)
        return ContactCone(self.model, self.mu * s,
                           None if self.gamma is None else self.gamma * s,
                           self.elliptic, self.index)

    # -- geometry --------------------------------------------------------
    def _check(self, x: Sequence[float]) -> np.ndarray:
        return as_vector(x, "x" if self.index is None else f"x (contact {self.index})", self.dim)

    def gauge(self, x: Sequence[float]) -> float:
        """The tangential gauge ``h(x)``: the least ``f_n`` that holds ``x``'s tangential part."""
        x = self._check(x)
        return self._gauge(x)

    def _gauge(self, x: np.ndarray) -> float:
        m = self.model
        if m in (ContactModel.FRICTIONLESS, ContactModel.PLANAR_FRICTIONLESS):
            return 0.0
        if m is ContactModel.PLANAR_POINT_WITH_FRICTION:
            t = abs(x[0])
            return 0.0 if t == 0 else (math.inf if self.mu == 0 else t / self.mu)
        t = math.hypot(x[0], x[1])
        ht = 0.0 if t == 0 else (math.inf if self.mu == 0 else t / self.mu)
        if m is ContactModel.POINT_WITH_FRICTION:
            return ht
        hm = abs(x[3]) / self.gamma
        return math.hypot(ht, hm) if self.elliptic else max(ht, hm)

    def margin(self, x: Sequence[float]) -> float:
        """``f_n - h(x)`` in N: positive inside, 0 on the boundary, negative outside."""
        x = self._check(x)
        return float(x[self.normal_index]) - self._gauge(x)

    def contains(self, x: Sequence[float], tol: float = 1e-9) -> bool:
        """True if ``x`` lies within ``tol`` (N) of the cone.

        Tested as ``margin(x) >= -tol`` or, failing that, ``distance(x) <= tol``
        (the margin bounds the distance: ``distance <= -margin``).  The second
        test matters where the margin is ``-inf``: a ``mu = 0`` contact with
        round-off ``f_t = 1e-15`` is in the cone to within ``tol``.
        """
        x = self._check(x)
        if float(x[self.normal_index]) - self._gauge(x) >= -tol:
            return True
        return self.distance(x) <= tol

    def project(self, x: Sequence[float]) -> np.ndarray:
        """Euclidean projection of ``x`` onto the cone (closed form; soft fingers by bisection)."""
        x = self._check(x).copy()
        m = self.model
        k = self.normal_index
        if m in (ContactModel.FRICTIONLESS, ContactModel.PLANAR_FRICTIONLESS):
            return np.maximum(x, 0.0)
        if m is ContactModel.PLANAR_POINT_WITH_FRICTION:
            return _project_soc(x[:1], x[1], self.mu, planar=True)
        if m is ContactModel.POINT_WITH_FRICTION:
            return _project_soc(x[:2], x[2], self.mu)
        if not self.elliptic:
            return _project_product(x, self.mu, self.gamma)
        # elliptic soft cone: scale to a unit Lorentz cone in a weighted norm.
        return _project_elliptic(x, np.array([self.mu, self.mu, self.gamma]), k)

    def distance(self, x: Sequence[float]) -> float:
        """Euclidean distance from ``x`` to the cone (0 inside)."""
        x = self._check(x)
        return float(np.linalg.norm(x - self.project(x)))

    # -- linearisation ---------------------------------------------------
    def pyramid(self, edges: int = 4) -> np.ndarray:
        """Half-spaces ``A`` with ``{x : A x <= 0}`` an **inscribed** polyhedral cone.

        Point contacts: a regular ``edges``-gon in the tangent plane, its
        vertices on the friction circle (``edges >= 3``).  Soft fingers: the
        ``edges``-gon combined with ``|m_n|/gamma`` in the 1-norm (inscribed in
        both the elliptic and the product cone) or, for the product model, the
        ``edges``-gon and ``|m_n| <= gamma f_n`` separately.  Planar and
        frictionless cones are polyhedral already and returned exactly.
        """
        m = self.model
        if m in (ContactModel.FRICTIONLESS, ContactModel.PLANAR_FRICTIONLESS):
            return np.array([[-1.0]])
        if m is ContactModel.PLANAR_POINT_WITH_FRICTION:
            rows = np.array([[1.0, -self.mu], [-1.0, -self.mu]])
            # with mu = 0 the two rows only say f_t = 0: add -f_n <= 0
            return np.vstack([rows, [[0.0, -1.0]]]) if self.mu == 0.0 else rows
        if not isinstance(edges, (int, np.integer)) or edges < 3:
            raise ContactError("edges", f"a friction pyramid needs >= 3 edges, got {edges}",
                               index=self.index, value=edges)
        th = 2 * np.pi * (np.arange(edges) + 0.5) / edges
        c = math.cos(math.pi / edges)
        poly = np.column_stack([np.cos(th), np.sin(th), -self.mu * c * np.ones(edges)])
        if m is ContactModel.POINT_WITH_FRICTION:
            # with mu = 0 the polygon rows only say f_t = 0: add -f_n <= 0
            return np.vstack([poly, [[0.0, 0.0, -1.0]]]) if self.mu == 0.0 else poly
        if not self.elliptic:
            rows = np.column_stack([poly, np.zeros(edges)])
            return np.vstack([rows, [[0, 0, -self.gamma, 1.0], [0, 0, -self.gamma, -1.0]]])
        # ||f_t||/mu + |m_n|/gamma <= f_n, with ||f_t|| replaced by the polygon.
        rows = []
        for s in (1.0, -1.0):
            rows.append(np.column_stack([np.cos(th) / (self.mu * c), np.sin(th) / (self.mu * c),
                                         -np.ones(edges), s * np.ones(edges) / self.gamma]))
        return np.vstack(rows)


def _project_soc(t: np.ndarray, n: float, mu: float, planar: bool = False) -> np.ndarray:
    """Project ``(t, n)`` on ``{||t|| <= mu n}``; returns ``(t, n)`` concatenated."""
    r = float(np.linalg.norm(t))
    if r <= mu * n and n >= 0.0:        # (n >= 0: with mu = 0, r = 0 <= 0 also for n < 0)
        return np.concatenate([t, [n]])
    if mu * r <= -n:
        return np.zeros(t.size + 1)
    # onto the boundary ray (mu u, 1)/sqrt(1 + mu^2), u = t/|t|
    s = (mu * r + n) / (1.0 + mu * mu)
    u = t / r if r > 0 else np.zeros_like(t)
    return np.concatenate([mu * s * u, [s]])


def _project_product(x: np.ndarray, mu: float, gamma: float) -> np.ndarray:
    """Project onto ``{||f_t|| <= mu f_n, |m_n| <= gamma f_n}`` by Dykstra's algorithm."""
    y = x.copy()
    p = np.zeros(4)
    q = np.zeros(4)
    for _ in range(500):
        z = y + p
        a = z.copy()
        a[:3] = _project_soc(z[:2], z[2], mu)
        p = z - a
        z = a + q
        b = z.copy()
        b[[3, 2]] = _project_soc(z[3:4], z[2], gamma, planar=True)
        q = z - b
        if np.max(np.abs(b - y)) < 1e-14 * (1 + np.max(np.abs(x))):
            y = b
            break
        y = b
    return y


def _project_elliptic(x: np.ndarray, a: np.ndarray, k: int) -> np.ndarray:
    """Project ``x = (f_t1, f_t2, f_n, m_n)`` onto ``{||z / a|| <= f_n}``, ``z = (f_t, m_n)``.

    KKT: ``z_j = z0_j / (1 + lam / (a_j^2 n))``, ``n = n0 + lam``; ``lam`` by bisection.
    """
    z0 = np.array([x[0], x[1], x[3]])
    n0 = float(x[k])
    if float(np.linalg.norm(z0 / a)) <= n0:
        return x
    # polar cone {||a z|| <= -n}: projection is 0
    if float(np.linalg.norm(a * z0)) <= -n0:
        return np.zeros(4)

    def resid(lam: float) -> float:
        n = n0 + lam
        z = z0 * (a * a * n) / (a * a * n + lam)
        return float(np.linalg.norm(z / a)) - n

    lo, hi = max(0.0, -n0), max(1.0, abs(n0)) + float(np.linalg.norm(z0 / a))
    while resid(hi) > 0:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if resid(mid) > 0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-15 * max(1.0, hi):
            break
    lam = 0.5 * (lo + hi)
    n = n0 + lam
    z = z0 * (a * a * n) / (a * a * n + lam)
    return np.array([z[0], z[1], n, z[2]])


@dataclass(frozen=True)
class ConicForm:
    """``x in K`` as ``A x in C_1 x ... x C_p`` for a stack of contacts.

    ``A`` has shape (rows, n); ``blocks`` lists ``(kind, size)`` with ``kind``
    ``"nonneg"`` or ``"soc"`` (first entry of a second-order block is the
    bound ``t`` in ``t >= ||rest||``), in the order of ``A``'s rows.
    ``normals`` (k,) indexes ``f_n`` of every contact within ``x``; ``offsets``
    (k + 1,) are the contacts' first indices in ``x``.  ``A @ e_n(i)``
    restricted to contact ``i``'s rows is the margin direction: the margin
    of contact ``i`` is ``>= t`` iff ``A_i (x_i - t e_n) in C_i``.
    """

    A: np.ndarray
    blocks: tuple[tuple[str, int], ...]
    normals: np.ndarray
    offsets: np.ndarray
    row_contact: np.ndarray


def _cone_rows(cone: ContactCone) -> list[tuple[str, np.ndarray]]:
    m = cone.model
    mu, g = cone.mu, cone.gamma
    if m in (ContactModel.FRICTIONLESS, ContactModel.PLANAR_FRICTIONLESS):
        return [("nonneg", np.array([[1.0]]))]
    if m is ContactModel.PLANAR_POINT_WITH_FRICTION:
        if mu == 0.0:
            # |f_t| <= 0 says nothing about f_n: add f_n >= 0 explicitly.
            return [("nonneg", np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))]
        return [("nonneg", np.array([[-1.0, mu], [1.0, mu]]))]
    if m is ContactModel.POINT_WITH_FRICTION:
        soc = ("soc", np.array([[0.0, 0.0, mu], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
        if mu == 0.0:
            # ||f_t|| <= 0 forces f_t = 0 but leaves f_n free: add f_n >= 0.
            return [soc, ("nonneg", np.array([[0.0, 0.0, 1.0]]))]
        return [soc]
    if cone.elliptic:
        # (f_n, f_t / mu, m_n / gamma) in SOC4
        return [("soc", np.array([[0, 0, 1.0, 0], [1 / mu, 0, 0, 0], [0, 1 / mu, 0, 0],
                                  [0, 0, 0, 1 / g]]))]
    return [("soc", np.array([[0, 0, mu, 0], [1.0, 0, 0, 0], [0, 1.0, 0, 0]])),
            ("nonneg", np.array([[0, 0, g, -1.0], [0, 0, g, 1.0]]))]


def _stack(cones: Sequence[ContactCone], per_cone) -> ConicForm:
    dims = [c.dim for c in cones]
    offsets = np.concatenate([[0], np.cumsum(dims)]).astype(int)
    n = int(offsets[-1])
    pieces: list[tuple[int, str, np.ndarray]] = []
    for i, c in enumerate(cones):
        for kind, rows in per_cone(c):
            pieces.append((i, kind, rows))
    total = sum(r.shape[0] for _, _, r in pieces)
    A = np.zeros((total, n))
    blocks = []
    row_contact = np.empty(total, dtype=int)
    r0 = 0
    for i, kind, rows in pieces:
        A[r0:r0 + rows.shape[0], offsets[i]:offsets[i + 1]] = rows
        row_contact[r0:r0 + rows.shape[0]] = i
        blocks.append((kind, rows.shape[0]))
        r0 += rows.shape[0]
    normals = np.array([offsets[i] + c.normal_index for i, c in enumerate(cones)], dtype=int)
    return ConicForm(A, tuple(blocks), normals, offsets, row_contact)


def conic_form(cones: Sequence[ContactCone]) -> ConicForm:
    """Exact conic form of the product cone ``K = K_1 x ... x K_k``."""
    return _stack(cones, _cone_rows)


def pyramid_form(cones: Sequence[ContactCone], edges: int = 4) -> ConicForm:
    """Inscribed polyhedral form: every block ``"nonneg"`` (``-pyramid(edges) x >= 0``)."""
    return _stack(cones, lambda c: [("nonneg", -c.pyramid(edges))])
