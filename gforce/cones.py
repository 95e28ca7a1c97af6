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

Every cone computation -- gauge and margin, Euclidean projection, membership, the
support of the cone's section ``f_n = 1`` -- is implemented once, as a vectorised kernel
on stacks ``X`` (..., dim) of contacts of one kind (:func:`gauge_point`,
:func:`project_point`, :func:`section_soft`, ...).  :class:`ContactCone` (one contact)
and :class:`ConeStack` (the product cone of a stack of contacts, built once, on stacked
forces (..., n)) both compute through them.

>>> cone = ContactCone(ContactModel.POINT_WITH_FRICTION, mu=0.5)
>>> cone.dim, cone.contains([0.3, 0.0, 1.0]), round(cone.margin([0.3, 0.0, 1.0]), 3)
(3, True, 0.4)
>>> cone.contains(cone.project([2.0, 0.0, 1.0]))
True
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._validate import as_float_array, as_real, as_vector, check_finite
from .errors import ContactError, NonFiniteError, ShapeError

__all__ = [
    "ContactModel",
    "ContactCone",
    "ConeStack",
    "gauge_point",
    "gauge_ray",
    "gauge_soft",
    "project_frictionless",
    "project_point",
    "project_soft_elliptic",
    "project_soft_product",
    "section_frictionless",
    "section_point",
    "section_soft",
    "wrench_basis",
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


# ---------------------------------------------------------------------------
# Vectorised kernels: stacks X (..., dim) of the forces of contacts of one kind
# ---------------------------------------------------------------------------
#
# Every kernel is a pure function of a stack ``X`` (..., dim) -- any leading shape: one
# contact (dim,), j contacts (j, dim), N rows of j contacts (N, j, dim) -- and of the
# coefficients ``mu`` (dimensionless) and ``gamma`` (m), scalars or arrays broadcasting
# against the leading shape (one value per contact).  Forces in N, ``m_n`` in N m.
# :class:`ContactCone` (one contact) and :class:`ConeStack` (a product of cones) both
# compute through them.


_F64 = np.dtype(np.float64)


def _tangent_norm(X: np.ndarray) -> np.ndarray:
    """``|f_t|`` (...,) of point-contact forces X (..., 2) ``(f_t, f_n)`` or (..., 3)."""
    if X.shape[-1] == 2:
        return np.abs(X[..., 0])
    return np.hypot(X[..., 0], X[..., 1])


def gauge_point(X: np.ndarray, mu: ArrayLike) -> np.ndarray:
    """Gauge ``h = |f_t| / mu`` (N) of point contacts with friction ``mu > 0`` (eq. 3.51).

    ``X`` (..., 3) ``(f_t1, f_t2, f_n)`` or (..., 2) planar ``(f_t, f_n)``; returns (...).
    A ``mu = 0`` contact is a ray: :func:`gauge_ray`.

    >>> gauge_point(np.array([[0.3, 0.4, 1.0], [0.0, 0.0, 2.0]]), 0.5).tolist()
    [1.0, 0.0]
    """
    # (_tangent_norm inlined: this is the per-tick margin of the force allocator)
    h = np.abs(X[..., 0]) if X.shape[-1] == 2 else np.hypot(X[..., 0], X[..., 1])
    h /= mu
    return h


def gauge_ray(X: np.ndarray) -> np.ndarray:
    """Gauge (N) of frictionless point contacts modelled with ``mu = 0``: the cone is the
    ray ``f_t = 0, f_n >= 0``, so ``h = 0`` for ``f_t = 0`` and ``inf`` otherwise.

    ``X`` (..., 3) or (..., 2) as for :func:`gauge_point`; returns (...).
    """
    return np.where(_tangent_norm(X) == 0, 0.0, np.inf)


def gauge_soft(X: np.ndarray, mu: ArrayLike, gamma: ArrayLike, elliptic: bool) -> np.ndarray:
    """Gauge ``h`` (N) of soft-finger forces X (..., 4) ``(f_t1, f_t2, f_n, m_n)``: (...).

    Elliptic: ``h = |(|f_t| / mu, m_n / gamma)|``; product: ``max(|f_t| / mu, |m_n| /
    gamma)`` (``mu > 0``, ``gamma > 0`` in m).
    """
    a = np.hypot(X[..., 0], X[..., 1]) / mu
    b = np.abs(X[..., 3]) / gamma
    return np.hypot(a, b) if elliptic else np.maximum(a, b)


def project_frictionless(X: np.ndarray) -> np.ndarray:
    """Euclidean projection of ``(f_n)`` stacks X (..., 1) onto ``f_n >= 0``."""
    return np.maximum(X, 0.0)


def project_point(X: np.ndarray, mu: ArrayLike) -> np.ndarray:
    """Euclidean projection onto the Lorentz cone ``|f_t| <= mu f_n`` (``mu >= 0``).

    ``X`` (..., 3) ``(f_t1, f_t2, f_n)`` or (..., 2) planar; returns the same shape.  In
    closed form: ``x`` itself inside, 0 in the polar cone ``mu |f_t| <= -f_n``, else the
    nearest point ``s (mu u, 1)``, ``s = (mu |f_t| + f_n) / (1 + mu^2)``, ``u = f_t/|f_t|``,
    of the boundary ray through ``f_t``.

    >>> project_point(np.array([2.0, 0.0, 1.0]), 0.5).tolist()
    [0.8, 0.0, 1.6]
    """
    X = np.asarray(X, dtype=float)
    n = X[..., -1]
    r = _tangent_norm(X)
    mu_r = mu * r
    inside = (r <= mu * n) & (n >= 0.0)
    polar = mu_r <= -n
    s = (mu_r + n) / (1.0 + mu * mu)
    f = np.divide(mu * s, r, out=np.zeros(np.shape(s)), where=r > 0)
    out = np.empty(np.shape(s) + X.shape[-1:])
    out[..., :-1] = X[..., :-1] * f[..., None]
    out[..., -1] = s
    out = np.where(inside[..., None], X, out)
    return np.where(polar[..., None], 0.0, out)


def project_soft_elliptic(X: np.ndarray, mu: ArrayLike, gamma: ArrayLike) -> np.ndarray:
    """Euclidean projection of X (..., 4) ``(f_t1, f_t2, f_n, m_n)`` onto the elliptic
    soft-finger cone ``|(f_t / mu, m_n / gamma)| <= f_n``; returns (..., 4).

    KKT: ``z = z0 / (1 + lam / (a^2 n))``, ``n = n0 + lam`` with ``z = (f_t, m_n)``,
    ``a = (mu, mu, gamma)``, and ``lam > max(0, -n0)`` the root of ``|v(lam)| = 1``,
    ``v_i = w_i / (b_i + lam)``, ``w_i = a_i z0_i / (1 + a_i^2)``, ``b_i = a_i^2 n0 / (1 +
    a_i^2)`` -- the trust-region secular equation: ``1 / |v|`` is concave and increasing
    there, so Newton's iteration on ``1 / |v| - 1`` from the left end increases
    monotonically to the root, quadratically (vectorised; to rounding level, with
    bisection's bracket kept as a safeguard).
    """
    X = np.asarray(X, dtype=float)
    z0 = X[..., [0, 1, 3]]
    n0 = X[..., 2]
    mu_b, gam_b = np.broadcast_arrays(np.asarray(mu, dtype=float),
                                      np.asarray(gamma, dtype=float))
    a = np.stack([mu_b, mu_b, gam_b], axis=-1)
    inside = np.linalg.norm(z0 / a, axis=-1) <= n0
    polar = np.linalg.norm(z0 * a, axis=-1) <= -n0
    c = 1.0 + a * a
    w = a * z0 / c
    b = np.broadcast_to(a * a * n0[..., None] / c, w.shape)
    lo = np.maximum(0.0, -n0)
    hi = lo + np.linalg.norm(w, axis=-1) + np.max(np.abs(b), axis=-1)   # |v(hi)| <= 1
    # at n0 = 0 every b_i vanishes and the root is |w| exactly
    lam = np.where(n0 != 0, lo, np.linalg.norm(w, axis=-1))
    live = ~(inside | polar)
    lam, hi = np.broadcast_to(lam, live.shape).copy(), np.broadcast_to(hi, live.shape)
    idx = np.flatnonzero(live.ravel())
    lam_f, hi_f = lam.reshape(-1), hi.reshape(-1)
    w_f, b_f = w.reshape(-1, 3), b.reshape(-1, 3)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for _ in range(60):
            if idx.size == 0:
                break
            x = lam_f[idx]
            den = b_f[idx] + x[:, None]
            m = den.min(axis=-1, keepdims=True)          # > 0 inside the domain
            u = w_f[idx] * (m / den)                    # v m, without overflow
            un = np.sqrt(np.einsum("ij,ij->i", u, u))
            inv = m[:, 0] / un                          # 1 / |v|
            dinv = np.einsum("ij,ij->i", u, u / den) * m[:, 0] / un ** 3    # d(1/|v|)/dlam
            step = (1.0 - inv) / dinv
            xn = np.minimum(x + np.where(np.isfinite(step), np.maximum(step, 0.0), 0.0),
                            hi_f[idx])
            lam_f[idx] = xn
            idx = idx[xn - x > 4.0 * np.finfo(float).eps * np.maximum(xn, 1e-300)]
        n = n0 + lam                                    # (0 / 0 only where inside / polar)
        z = z0 * (a * a * n[..., None]) / (a * a * n[..., None] + lam[..., None])
    out = np.stack([z[..., 0], z[..., 1], n, z[..., 2]], axis=-1)
    out = np.where(inside[..., None], X, out)
    return np.where(polar[..., None], 0.0, out)


def project_soft_product(X: np.ndarray, mu: ArrayLike, gamma: ArrayLike) -> np.ndarray:
    """Euclidean projection of X (..., 4) onto ``{|f_t| <= mu f_n, |m_n| <= gamma f_n}``.

    Exact: by symmetry in ``f_t`` the problem reduces to ``v = (r, n, m)``, ``r = |f_t|``,
    and the polyhedral cone ``{r <= mu n, |m| <= gamma n}``; its projection is the closest
    of the projections onto the spans of its faces that lies in the cone (face
    enumeration).  Returns (..., 4).
    """
    X = np.asarray(X, dtype=float)
    t = X[..., :2]
    r = np.linalg.norm(t, axis=-1)
    v = np.stack([r, X[..., 2], X[..., 3]], axis=-1)             # (..., 3)
    mu_b, gam_b = np.broadcast_arrays(np.asarray(mu, dtype=float),
                                      np.asarray(gamma, dtype=float))
    one, zero = np.ones_like(mu_b), np.zeros_like(mu_b)
    a = np.stack([np.stack([one, -mu_b, zero], -1), np.stack([zero, -gam_b, one], -1),
                  np.stack([zero, -gam_b, -one], -1)], axis=-2)  # (..., 3 faces, 3)
    cands = [v, np.zeros_like(v)]
    for f in range(3):
        af = a[..., f, :]
        cands.append(v - (np.sum(v * af, -1) / np.sum(af * af, -1))[..., None] * af)
    for f, g in ((0, 1), (0, 2), (1, 2)):
        e = np.cross(a[..., f, :], a[..., g, :])
        cands.append((np.sum(v * e, -1) / np.sum(e * e, -1))[..., None] * e)
    C = np.stack(np.broadcast_arrays(*cands), axis=-2)          # (..., 8, 3)
    viol = np.sum(C[..., :, None, :] * a[..., None, :, :], axis=-1).max(axis=-1)  # (..., 8)
    scale = 1e-12 * (1.0 + np.linalg.norm(v, axis=-1))[..., None]
    dist = np.linalg.norm(C - v[..., None, :], axis=-1)
    dist = np.where(viol <= scale, dist, np.inf)
    best = np.take_along_axis(C, np.argmin(dist, axis=-1)[..., None, None], axis=-2)[..., 0, :]
    rp = np.maximum(best[..., 0], 0.0)
    f = np.divide(rp, r, out=np.zeros_like(r), where=r > 0)
    out = np.empty(best.shape[:-1] + (4,))
    out[..., :2] = t * f[..., None]
    out[..., 2] = best[..., 1]
    out[..., 3] = best[..., 2]
    return out


def section_frictionless(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Support ``max {g . x : x in K, f_n = 1}`` of frictionless contacts: ``(g_n, 1)``.

    ``X`` (..., 1) rows ``g``; returns the values (...) and the maximisers (..., 1).
    """
    return X[..., 0].copy(), np.ones_like(X)


def section_point(X: np.ndarray, mu: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Support ``max {g . x : x in K, f_n = 1} = g_n + mu |g_t|`` of point contacts.

    ``X`` (..., 3) or (..., 2) rows ``g`` (units of ``g``: per N); returns the values
    (...) and maximisers ``x = (mu g_t / |g_t|, 1)`` (..., dim) (``f_t = 0`` where
    ``g_t = 0``).
    """
    X = np.asarray(X, dtype=float)
    r = _tangent_norm(X)
    mu_b = np.broadcast_to(np.asarray(mu, dtype=float), r.shape)
    P = np.empty(X.shape)
    P[..., :-1] = X[..., :-1] * np.divide(mu_b, r, out=np.zeros_like(r), where=r > 0)[..., None]
    P[..., -1] = 1.0
    return X[..., -1] + mu_b * r, P


def section_soft(X: np.ndarray, mu: ArrayLike, gamma: ArrayLike, elliptic: bool
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Support ``max {g . x : x in K, f_n = 1}`` of soft fingers, rows X (..., 4).

    Elliptic: ``g_n + |(mu |g_t|, gamma g_m)|``; product: ``g_n + mu |g_t| + gamma |g_m|``.
    Returns the values (...) and the maximisers (..., 4) (``f_n = 1``).
    """
    X = np.asarray(X, dtype=float)
    gt, gm = X[..., :2], X[..., 3]
    rt = np.linalg.norm(gt, axis=-1)
    mu_b, gam_b = np.broadcast_arrays(np.asarray(mu, dtype=float),
                                      np.asarray(gamma, dtype=float), rt)[:2]
    P = np.empty(X.shape)
    P[..., 2] = 1.0
    if elliptic:
        nrm = np.hypot(mu_b * rt, gam_b * gm)
        inv = np.divide(1.0, nrm, out=np.zeros_like(nrm), where=nrm > 0)
        P[..., :2] = (mu_b * mu_b * inv)[..., None] * gt
        P[..., 3] = gam_b * gam_b * inv * gm
        return X[..., 2] + nrm, P
    inv = np.divide(1.0, rt, out=np.zeros_like(rt), where=rt > 0)
    P[..., :2] = (mu_b * inv)[..., None] * gt
    P[..., 3] = gam_b * np.sign(gm)
    return X[..., 2] + mu_b * rt + gam_b * np.abs(gm), P


def _finite(v: Any, name: str) -> Any:
    """``v`` if every number in it is finite, else a :class:`NonFiniteError` (an overflow)."""
    if not np.all(np.isfinite(v)):
        raise NonFiniteError(name, "is so large that the result overflows the float range")
    return v


def _tol(tol: Any) -> float:
    return as_real(tol, "tol", lo=0.0)


def _gauge_zero(X: np.ndarray) -> np.ndarray:
    return np.zeros(X.shape[:-1])


@dataclass(frozen=True)
class _Kernels:
    """The kernels of one kind of cone and the coefficients each takes after ``X``
    (``gauge(X, *gauge_args)``; plain tuples, not partials: the per-tick margin calls
    ``gauge`` directly)."""

    gauge: Callable[..., np.ndarray]
    gauge_args: tuple
    project: Callable[..., np.ndarray]
    project_args: tuple
    section: Callable[..., tuple[np.ndarray, np.ndarray]]
    section_args: tuple


def _kernels(kind: str, mu: Any, gamma: Any) -> _Kernels:
    """The kernels of a :attr:`ContactCone.kind`, with ``mu`` and ``gamma`` (scalars or
    per-contact arrays) as their arguments."""
    if kind == "frictionless":
        return _Kernels(_gauge_zero, (), project_frictionless, (), section_frictionless, ())
    if kind in ("point", "ray"):
        return _Kernels(*((gauge_ray, ()) if kind == "ray" else (gauge_point, (mu,))),
                        project_point, (mu,), section_point, (mu,))
    ell = kind == "soft_elliptic"
    return _Kernels(gauge_soft, (mu, gamma, ell),
                    project_soft_elliptic if ell else project_soft_product, (mu, gamma),
                    section_soft, (mu, gamma, ell))


def _within(margin: np.ndarray, distance: Callable[[], np.ndarray], tol: float) -> np.ndarray:
    """Membership within ``tol`` (N): ``margin >= -tol`` or, failing that, ``distance <=
    tol`` (the margin bounds the distance: ``distance <= -margin``; the distance matters
    where the margin is ``-inf``, e.g. round-off ``f_t`` on a ``mu = 0`` contact)."""
    ok = np.asarray(margin >= -tol)
    if ok.all():
        return ok
    return ok | (distance() <= tol)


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
        model = self.model
        if isinstance(model, str):     # a planar model by its own name ("planar_point")
            planar = model.strip().lower().replace("-", "_").startswith("planar")
            model = ContactModel.parse(model, planar=planar, index=self.index)
        elif not isinstance(model, ContactModel):
            raise ContactError("model", f"expected a ContactModel or its name, got "
                               f"{model!r}", index=self.index, value=model)
        object.__setattr__(self, "model", model)
        if not isinstance(self.elliptic, bool | np.bool_):
            raise ContactError("elliptic", f"must be True or False, got {self.elliptic!r}",
                               index=self.index, value=self.elliptic)
        object.__setattr__(self, "elliptic", bool(self.elliptic))
        mu = self.mu
        if not isinstance(mu, (int, float, np.floating, np.integer)) or isinstance(mu, bool) \
                or not math.isfinite(float(mu) if abs(mu) < 1e308 else math.inf):
            raise ContactError("mu", f"friction coefficient must be a finite number, got "
                               f"{mu!r:.40}", index=self.index, value=mu)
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
                    or not math.isfinite(float(g) if abs(g) < 1e308 else math.inf) or g <= 0:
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

    @property
    def kind(self) -> str:
        """The cone's kind, which selects its kernels: ``"frictionless"``, ``"point"``
        (``mu > 0``, spatial or planar), ``"ray"`` (a point contact with ``mu = 0``:
        ``f_t = 0, f_n >= 0``), ``"soft_elliptic"`` or ``"soft_product"``."""
        m = self.model
        if m in (ContactModel.FRICTIONLESS, ContactModel.PLANAR_FRICTIONLESS):
            return "frictionless"
        if m is ContactModel.SOFT_FINGER:
            return "soft_elliptic" if self.elliptic else "soft_product"
        return "point" if self.mu > 0 else "ray"

    @property
    def margin_lipschitz(self) -> float:
        """Lipschitz constant of :meth:`margin` in the Euclidean norm of ``x``:
        ``|margin(x) - margin(y)| <= L |x - y|`` (``inf`` for a ``mu = 0`` point contact).

        ``sqrt(1 + 1/mu^2)`` for a point contact, ``sqrt(1 + max(1/mu, 1/gamma)^2)`` for a
        soft finger (``gamma`` in m: a bound in mixed units N and N m), 1 frictionless.
        """
        kind = self.kind
        if kind == "frictionless":
            return 1.0
        if kind == "ray":
            return math.inf
        kap = 1.0 / self.mu if kind == "point" else max(1.0 / self.mu, 1.0 / self.gamma)
        return math.sqrt(1.0 + kap * kap)

    # -- geometry (through the kernels above) ----------------------------
    @property
    def _name(self) -> str:
        return "x" if self.index is None else f"x (contact {self.index})"

    def _check(self, x: Sequence[float]) -> np.ndarray:
        return as_vector(x, self._name, self.dim)

    def gauge(self, x: Sequence[float]) -> float:
        """The tangential gauge ``h(x)``: the least ``f_n`` that holds ``x``'s tangential part
        (``inf`` off the ray of a ``mu = 0`` contact)."""
        x = self._check(x)
        h = self._gauge(x)
        if self.kind != "ray":
            _finite(h, self._name)
        return h

    @cached_property
    def _bound_kernels(self) -> _Kernels:
        return _kernels(self.kind, self.mu, self.gamma)

    def _gauge(self, x: np.ndarray) -> float:
        k = self._bound_kernels
        return float(k.gauge(x, *k.gauge_args))

    def margin(self, x: Sequence[float]) -> float:
        """``f_n - h(x)`` in N: positive inside, 0 on the boundary, negative outside."""
        x = self._check(x)
        m = float(x[self.normal_index]) - self._gauge(x)
        return m if self.kind == "ray" else _finite(m, self._name)

    def contains(self, x: Sequence[float], tol: float = 1e-9) -> bool:
        """True if ``x`` lies within ``tol`` (N) of the cone.

        Tested as ``margin(x) >= -tol`` or, failing that, ``distance(x) <= tol``
        (the margin bounds the distance: ``distance <= -margin``).  The second
        test matters where the margin is ``-inf``: a ``mu = 0`` contact with
        round-off ``f_t = 1e-15`` is in the cone to within ``tol``.
        """
        x = self._check(x)
        tol = _tol(tol)
        with np.errstate(over="ignore", invalid="ignore"):
            margin = float(x[self.normal_index]) - self._gauge(x)
            return bool(_within(np.float64(margin), lambda: np.float64(
                np.linalg.norm(x - self._project(x))), tol))

    def project(self, x: Sequence[float]) -> np.ndarray:
        """Euclidean projection of ``x`` onto the cone (closed form; the elliptic soft cone
        by bisection): :func:`project_point`, :func:`project_soft_elliptic`, ..."""
        x = self._check(x)
        return _finite(self._project(x), self._name)

    def _project(self, x: np.ndarray) -> np.ndarray:
        k = self._bound_kernels
        return k.project(x, *k.project_args)

    def distance(self, x: Sequence[float]) -> float:
        """Euclidean distance from ``x`` to the cone (0 inside)."""
        x = self._check(x)
        return _finite(float(np.linalg.norm(x - self.project(x))), self._name)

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
        if isinstance(edges, (bool, np.bool_)) or not isinstance(edges, (int, np.integer)) \
                or not 3 <= edges <= 4096:
            raise ContactError("edges", f"a friction pyramid needs 3 to 4096 edges, got "
                               f"{edges!r}", index=self.index, value=edges)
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


@dataclass(frozen=True, eq=False)
class _Group:
    """The contacts of one kind and dimension in a :class:`ConeStack`."""

    kernels: _Kernels
    contacts: slice | np.ndarray   # their indices (j,) (a slice when contiguous)
    columns: np.ndarray            # (j, dim) their components in the stacked force
    normal: int                    # index of f_n within a contact's components
    view: tuple[int, int, int, int] | None   # (start, stop, j, stride): evenly spaced


def _as_slice(idx: np.ndarray) -> slice | np.ndarray:
    """A slice for an evenly spaced index run (a view, not a gather), else the indices."""
    if idx.size > 1:
        step = int(idx[1] - idx[0])
        if step > 0 and np.array_equal(idx, idx[0] + step * np.arange(idx.size)):
            return slice(int(idx[0]), int(idx[-1]) + 1, step)
    return slice(int(idx[0]), int(idx[0]) + 1) if idx.size == 1 else idx


class ConeStack:
    """The product cone ``K = K_1 x ... x K_k`` of a stack of contacts, built once.

    Works on stacked contact forces ``X`` (..., n), ``n = sum_i dim_i`` (contact i at
    ``offsets[i]:offsets[i + 1]``), any leading shape, one kernel call per kind of cone:
    margins, projections, distances, membership and cone-section supports.  Forces in N
    (``m_n`` in N m).

    >>> stack = ConeStack([ContactCone(ContactModel.POINT_WITH_FRICTION, mu=0.5),
    ...                    ContactCone(ContactModel.FRICTIONLESS)])
    >>> x = np.array([0.3, 0.0, 1.0, -2.0])
    >>> stack.margins(x).tolist(), stack.contains(x).tolist(), stack.project(x).tolist()
    ([0.4, -2.0], [True, False], [0.3, 0.0, 1.0, 0.0])
    """

    def __init__(self, cones: Sequence[ContactCone]) -> None:
        self.cones = tuple(cones)
        self.k = len(self.cones)
        dims = [c.dim for c in self.cones]
        #: (k + 1,) first component of every contact in the stacked force
        self.offsets = np.concatenate([[0], np.cumsum(dims)]).astype(int)
        self.n = int(self.offsets[-1])
        #: (k,) index of every contact's f_n in the stacked force
        self.normals = np.array([int(self.offsets[i]) + c.normal_index
                                 for i, c in enumerate(self.cones)], dtype=int)
        #: (k,) Lipschitz constants of the margins (:attr:`ContactCone.margin_lipschitz`)
        self.margin_lipschitz = np.array([c.margin_lipschitz for c in self.cones])
        #: (n,) the contact every force component belongs to
        self.owner = np.repeat(np.arange(self.k), dims)
        members: dict[tuple[str, int], list[int]] = {}
        for i, c in enumerate(self.cones):
            members.setdefault((c.kind, c.dim), []).append(i)
        groups = []
        for (kind, dim), idx in members.items():
            mu = np.array([self.cones[i].mu for i in idx])
            gam = np.array([self.cones[i].gamma or 1.0 for i in idx])
            starts = self.offsets[idx]
            run = _as_slice(starts)
            view = None
            if isinstance(run, slice):
                stride = dim if len(idx) == 1 else run.step
                if starts[0] + stride * len(idx) <= self.n:
                    view = (int(starts[0]), int(starts[0] + stride * len(idx)), len(idx), stride)
            # (per-contact arrays: numpy broadcasts them faster than Python floats)
            groups.append(_Group(
                _kernels(kind, mu, gam),
                _as_slice(np.array(idx)), starts[:, None] + np.arange(dim),
                self.cones[idx[0]].normal_index, view))
        self.groups = tuple(groups)
        # a single kind: the stacked force reshapes to (..., k, dim) without a copy
        self._whole = self.groups[0] if len(self.groups) == 1 else None
        self._shape = self.groups[0].columns.shape if self.groups else (0, 0)
        #: ``tick_margins(x)``: :meth:`margins` of one stacked force ``x`` (n,), a float64
        #: array the caller has checked -- the per-tick path (a single kind: one reshape, no
        #: gathers, no conversions)
        self.tick_margins: Callable[[np.ndarray], np.ndarray] = self._margins
        self._rays = np.array([c.kind == "ray" for c in self.cones], dtype=bool)
        if self._whole is not None:
            k, normal, shape = self._whole.kernels, self._whole.normal, self._shape
            gauge, args = k.gauge, k.gauge_args

            if len(args) == 1:                  # point contacts: no *args (0.1 us a tick)
                mu = args[0]

                def tick_margins(x: np.ndarray) -> np.ndarray:
                    Y = x.reshape(shape)
                    h = gauge(Y, mu)
                    return np.subtract(Y[..., normal], h, out=h)
            else:
                def tick_margins(x: np.ndarray) -> np.ndarray:
                    Y = x.reshape(shape)
                    h = gauge(Y, *args)
                    return np.subtract(Y[..., normal], h, out=h)

            self.tick_margins = tick_margins

    @staticmethod
    def _blocks(X: np.ndarray, g: _Group) -> np.ndarray:
        """The group's forces (..., j, dim), a view where the contacts are evenly spaced."""
        if g.view is None:
            return X[..., g.columns]
        start, stop, j, stride = g.view
        Y = X[..., start:stop].reshape(X.shape[:-1] + (j, stride))
        dim = g.columns.shape[1]
        return Y if stride == dim else Y[..., :dim]

    def _input(self, X: ArrayLike) -> np.ndarray:
        """Stacked forces X (..., n): real, finite, last axis n (else a ValidationError)."""
        a = X if type(X) is np.ndarray and X.dtype is _F64 else as_float_array(X, "X")
        if a.ndim == 0 or a.shape[-1] != self.n:
            raise ShapeError("X", f"expected stacked forces of shape (..., {self.n}), got "
                             f"{a.shape}")
        if not np.isfinite(a).all():
            check_finite(a, "X")
        return a

    def margins(self, X: ArrayLike) -> np.ndarray:
        """Cone margins ``f_n - h(x_i)`` (..., k), N, of stacked forces X (..., n).

        ``-inf`` for a ``mu = 0`` contact off its ray; a margin beyond the float range
        raises :class:`~gforce.errors.NonFiniteError`.
        """
        X = self._input(X)
        with np.errstate(over="ignore", invalid="ignore"):
            out = self._margins(X)
        if not np.isfinite(out).all() and not np.isneginf(out[..., self._rays]).any():
            _finite(out, "X")
        return out

    def _margins(self, X: np.ndarray) -> np.ndarray:
        g = self._whole
        if g is not None:                        # a single kind: views, no gathers
            Y = X.reshape(X.shape[:-1] + self._shape)
            h = g.kernels.gauge(Y, *g.kernels.gauge_args)
            return np.subtract(Y[..., g.normal], h, out=h)
        out = np.empty(X.shape[:-1] + (self.k,))
        for g in self.groups:
            Y, k = self._blocks(X, g), g.kernels
            h = k.gauge(Y, *k.gauge_args)
            out[..., g.contacts] = np.subtract(Y[..., g.normal], h, out=h)
        return out

    def project(self, X: ArrayLike) -> np.ndarray:
        """Euclidean projection (..., n) of stacked forces X (..., n) onto ``K`` (blockwise)."""
        X = self._input(X)
        with np.errstate(over="ignore", invalid="ignore"):
            return _finite(self._project(X), "X")

    def _project(self, X: np.ndarray) -> np.ndarray:
        g = self._whole
        if g is not None:
            k = g.kernels
            return k.project(self._blocks(X, g), *k.project_args).reshape(X.shape)
        out = np.empty(X.shape)
        for g in self.groups:
            out[..., g.columns] = g.kernels.project(self._blocks(X, g), *g.kernels.project_args)
        return out

    def distances(self, X: ArrayLike) -> np.ndarray:
        """Euclidean distance (..., k), N, of every contact's force to its cone (0 inside)."""
        X = self._input(X)
        with np.errstate(over="ignore", invalid="ignore"):
            D = X - self._project(X)
            return _finite(np.sqrt(np.add.reduceat(D * D, self.offsets[:-1], axis=-1)), "X")

    def contains(self, X: ArrayLike, tol: float = 1e-9) -> np.ndarray:
        """(..., k) True where contact i's force lies within ``tol`` (N) of ``K_i``: the
        rule of :meth:`ContactCone.contains`."""
        X = self._input(X)
        tol = _tol(tol)
        with np.errstate(over="ignore", invalid="ignore"):
            D = lambda: np.sqrt(np.add.reduceat((X - self._project(X)) ** 2,  # noqa: E731
                                                self.offsets[:-1], axis=-1))
            return _within(self._margins(X), D, tol)

    def section_support(self, X: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """``max {g_i . x_i : x_i in K_i, f_n = 1}`` (..., k) for rows ``g`` X (..., n), and
        the maximisers (..., n) (:func:`section_point`, :func:`section_soft`, ...)."""
        X = self._input(X)
        vals = np.empty(X.shape[:-1] + (self.k,))
        P = np.empty(X.shape)
        for g in self.groups:
            v, Pg = g.kernels.section(self._blocks(X, g), *g.kernels.section_args)
            vals[..., g.contacts] = v
            P[..., g.columns] = Pg
        return vals, P
