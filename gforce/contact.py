"""Kinematics of contact: Montana's contact equations (thesis §3.3, Theorem 3.1).

Two bodies touch at one point: the **finger** (the thesis' obj1) and the
**object** (obj2), each with a :class:`~gforce.surfaces.Surface` in its own
body frame.  The contact is described by the five **contact coordinates**
:class:`ContactCoordinates` ``(u_f, u_o, psi)``:

* ``u_f`` (2,), ``u_o`` (2,): the contact point on each surface, in chart
  coordinates (units of the chart);
* ``psi`` (rad), the **angle of contact** between the x axes of the two
  contact frames (Gauss frames, z = outward normal).  The finger's contact
  frame, seen from the object's, is ``R_c1,c2 = [[R_psi, 0], [0, -1]]`` with
  ``R_psi = [[cos psi, -sin psi], [-sin psi, -cos psi]]``: its x axis is
  ``(cos psi, -sin psi, 0)`` in the object's contact frame and its z axis is
  the opposite normal.  (A rotation of the finger frame by ``-psi`` about its
  own z axis aligns the x axes, as §3.3 says.)

The **relative twist** ``(v_x, v_y, v_z, w_x, w_y, w_z)`` is the velocity of the
finger's local frame ``C_l1`` relative to the object's local frame ``C_l2``,
in ``C_l1`` coordinates, translation first: if ``g_of`` (4x4) is the finger's
pose in the object's body frame and ``V = g_of^-1 d/dt g_of`` its body twist,
the relative twist is ``Ad_{G_f^-1} V`` with ``G_f`` the finger's contact
frame pose at ``u_f`` (see :func:`contact_twist_from_body`).

Theorem 3.1 (eqs. 3.8–3.11), with ``K~_o = R_psi K_o R_psi``::

    du_f = M_f^-1 (K_f + K~_o)^-1 ([-w_y, w_x] - K~_o [v_x, v_y])
    du_o = M_o^-1 R_psi (K_f + K~_o)^-1 ([-w_y, w_x] + K_f [v_x, v_y])
    dpsi = w_z + T_f M_f du_f + T_o M_o du_o
    0    = v_z

>>> import numpy as np
>>> from gforce.surfaces import Plane, Sphere
>>> c = ContactCoordinates([0.0, 0.0], [0.2, 0.1], 0.0)
>>> r = rolling_rates(Plane(), Sphere(1.0), c, [0.5, 0.0])   # Ex. 3.6, w_x only
>>> bool(np.allclose(r.du_o, [0.0, -0.5 / np.cos(0.2)])), round(r.dpsi, 6)
(True, 0.101355)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from . import lie
from ._validate import as_array, as_real, as_vector
from .errors import (
    ContactError,
    NonFiniteError,
    SingularContactGeometry,
    SurfaceError,
)
from .surfaces import Surface, SurfaceGeometry

__all__ = [
    "ContactCoordinates",
    "ContactRates",
    "ContactPoints",
    "R_psi",
    "relative_curvature",
    "contact_equations",
    "contact_rates",
    "sliding_rates",
    "rolling_rates",
    "spinning_rates",
    "contact_frame_rotation",
    "angle_of_contact",
    "contact_pose",
    "contact_twist_from_body",
    "body_twist_from_contact",
    "relative_body_twist",
    "contact_points",
    "contact_coordinates_from_poses",
    "rechart",
]


@dataclass(frozen=True, eq=False)
class ContactCoordinates:
    """Contact coordinates ``(u_f, u_o, psi)`` (thesis §3.3) and the charts they use.

    ``u_f`` (2,) on the finger's chart ``chart_f``, ``u_o`` (2,) on the object's
    chart ``chart_o`` (None: the surface's first chart), ``psi`` the angle of
    contact in rad.
    """

    u_f: np.ndarray
    u_o: np.ndarray
    psi: float
    chart_f: str | None = None
    chart_o: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "u_f", as_vector(self.u_f, "u_f", 2))
        object.__setattr__(self, "u_o", as_vector(self.u_o, "u_o", 2))
        object.__setattr__(self, "psi", _scalar(self.psi, "psi"))

    def as_vector(self) -> np.ndarray:
        """``[u_f, u_o, psi]`` (5,)."""
        return np.concatenate([self.u_f, self.u_o, [self.psi]])

    @classmethod
    def from_vector(
        cls, eta: Any, chart_f: str | None = None, chart_o: str | None = None
    ) -> ContactCoordinates:
        """From ``eta = [u_f, u_o, psi]`` (5,)."""
        e = as_vector(eta, "eta", 5)
        return cls(e[0:2], e[2:4], float(e[4]), chart_f, chart_o)

    def __repr__(self) -> str:
        return (
            f"ContactCoordinates(u_f={self.u_f.tolist()}, u_o={self.u_o.tolist()}, "
            f"psi={self.psi!r}, chart_f={self.chart_f!r}, chart_o={self.chart_o!r})"
        )


class ContactRates(NamedTuple):
    """Rates of the contact coordinates (eqs. 3.8–3.10) and the constraint residual.

    ``du_f`` (2,), ``du_o`` (2,) in chart units per second, ``dpsi`` rad/s;
    ``v_z`` m/s is the normal relative velocity, which must be 0 for the bodies
    to stay in contact (eq. 3.11).
    """

    du_f: np.ndarray
    du_o: np.ndarray
    dpsi: float
    v_z: float

    def as_vector(self) -> np.ndarray:
        """``[du_f, du_o, dpsi]`` (5,), to integrate ``ContactCoordinates.as_vector()``."""
        return np.concatenate([self.du_f, self.du_o, [self.dpsi]])


class ContactPoints(NamedTuple):
    """The contact as seen from the two bodies, in a common frame (m, unit vectors).

    ``p_f``/``p_o`` (3,): the contact point computed from the finger's/object's
    pose; ``n_f``/``n_o`` (3,): their outward normals; ``frame_f``/``frame_o``
    (3, 3): their contact frames (columns x, y, z).
    """

    p_f: np.ndarray
    p_o: np.ndarray
    n_f: np.ndarray
    n_o: np.ndarray
    frame_f: np.ndarray
    frame_o: np.ndarray

    @property
    def gap(self) -> float:
        """``|p_f - p_o|`` m; 0 when the coordinates match the poses."""
        return float(np.linalg.norm(self.p_f - self.p_o))

    @property
    def normal_error(self) -> float:
        """``|n_f + n_o|``; 0 when the normals are opposite."""
        return float(np.linalg.norm(self.n_f + self.n_o))

    @property
    def psi(self) -> float:
        """The angle of contact (rad) read off the two frames."""
        return angle_of_contact(self.frame_f, self.frame_o)


def _scalar(x: Any, name: str) -> float:
    """``x`` as a finite real float, else a gforce error naming ``name``."""
    return as_real(x, name)


def _finite_out(a: np.ndarray, name: str) -> np.ndarray:
    if not np.all(np.isfinite(a)):
        raise NonFiniteError(name, "is so large that the result overflows the float range")
    return a


# ---------------------------------------------------------------------------
# The mathematics (pure functions)
# ---------------------------------------------------------------------------


def R_psi(psi: float) -> np.ndarray:
    """``R_psi = [[cos psi, -sin psi], [-sin psi, -cos psi]]`` (2, 2) (thesis §3.3).

    The tangential block of ``R_c1,c2``: it maps tangent components in the
    finger's contact frame to the object's.  A reflection: symmetric,
    ``R_psi^2 = I``, ``det = -1``.
    """
    psi = _scalar(psi, "psi")
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s], [-s, -c]])


def contact_frame_rotation(psi: float) -> np.ndarray:
    """``R_c1,c2 = [[R_psi, 0], [0, -1]]`` (3, 3): the finger's contact frame
    in the object's contact frame coordinates (proof of Theorem 3.1)."""
    R = np.zeros((3, 3))
    R[:2, :2] = R_psi(psi)
    R[2, 2] = -1.0
    return R


def angle_of_contact(frame_f: Any, frame_o: Any) -> float:
    """The angle of contact psi (rad, in (-pi, pi]) of two contact frames
    (3, 3) (columns x, y, z) given in a common frame: ``x_f = cos psi x_o -
    sin psi y_o``."""
    Ff = lie.check_rotation(frame_f, "frame_f", lie.RIGID_TOL)
    Fo = lie.check_rotation(frame_o, "frame_o", lie.RIGID_TOL)
    xf = Ff[:, 0]
    return math.atan2(-float(xf @ Fo[:, 1]), float(xf @ Fo[:, 0]))


def relative_curvature(K_f: Any, K_o: Any, psi: float) -> np.ndarray:
    """Relative curvature form ``K_f + R_psi K_o R_psi`` (2, 2), 1/m (§3.3).

    ``R_psi K_o R_psi`` (the thesis' ``K~_2 = R_psi^T K_2 R_psi``) is the
    object's curvature expressed on the x, y axes of the finger's contact frame.
    """
    Rp = R_psi(psi)
    Kf = as_array(K_f, "K_f", (2, 2))
    Ko = as_array(K_o, "K_o", (2, 2))
    with np.errstate(over="ignore", invalid="ignore"):
        return _finite_out(Kf + Rp @ Ko @ Rp, "K_o")


def _check_invertible(Krel: np.ndarray, rtol: float, atol: float, where: str) -> None:
    s = np.linalg.svd(Krel, compute_uv=False)
    if not s[-1] > max(rtol * s[0], atol):
        raise SingularContactGeometry(
            "relative curvature form K_f + R_psi K_o R_psi = "
            f"{np.array2string(Krel, precision=4)} is singular (singular values "
            f"{s[0]:.3g}, {s[-1]:.3g} 1/m){where}; Theorem 3.1 needs it invertible "
            "(e.g. plane on plane, cylinder on plane)"
        )


def contact_equations(
    M_f: Any,
    K_f: Any,
    T_f: Any,
    M_o: Any,
    K_o: Any,
    T_o: Any,
    psi: float,
    twist: Any,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-9,
) -> ContactRates:
    """Montana's contact equations (Theorem 3.1, eqs. 3.8–3.11).

    Parameters: the finger's and object's metric ``M`` (2, 2) m, curvature form
    ``K`` (2, 2) 1/m and torsion form ``T`` (1, 2) 1/m at the contact point;
    the angle of contact ``psi`` rad; the relative twist
    ``(v_x, v_y, v_z, w_x, w_y, w_z)`` (6,) (m/s, rad/s) of the finger's
    contact frame relative to the object's, in the finger's contact frame.

    Returns :class:`ContactRates`.  Raises :class:`SingularContactGeometry` if
    the smallest singular value of the relative curvature form is
    ``<= max(rtol * largest, atol)`` (atol in 1/m).
    """
    Mf = as_array(M_f, "M_f", (2, 2))
    Kf = as_array(K_f, "K_f", (2, 2))
    Tf = as_array(T_f, "T_f", (1, 2))
    Mo = as_array(M_o, "M_o", (2, 2))
    Ko = as_array(K_o, "K_o", (2, 2))
    To = as_array(T_o, "T_o", (1, 2))
    p = _scalar(psi, "psi")
    xi = as_vector(twist, "twist", 6)
    return _montana(Mf, Kf, Tf, Mo, Ko, To, p, xi, rtol, atol, f" at psi = {p:.6g}")


def _montana(Mf, Kf, Tf, Mo, Ko, To, p, xi, rtol, atol, where) -> ContactRates:
    Rp = R_psi(p)
    Kt = Rp @ Ko @ Rp
    Krel = Kf + Kt
    _check_invertible(Krel, rtol, atol, where)
    vt = xi[0:2]
    wt = np.array([-xi[4], xi[3]])
    du_f = np.linalg.solve(Mf, np.linalg.solve(Krel, wt - Kt @ vt))
    du_o = np.linalg.solve(Mo, Rp @ np.linalg.solve(Krel, wt + Kf @ vt))
    dpsi = float(xi[5] + (Tf @ Mf @ du_f)[0] + (To @ Mo @ du_o)[0])
    return ContactRates(du_f, du_o, dpsi, float(xi[2]))


# ---------------------------------------------------------------------------
# On surfaces
# ---------------------------------------------------------------------------


def _geometries(
    finger: Surface, obj: Surface, coords: ContactCoordinates
) -> tuple[SurfaceGeometry, SurfaceGeometry]:
    if not isinstance(coords, ContactCoordinates):
        raise ContactError(
            "coords", f"expected ContactCoordinates, got {type(coords).__name__}", value=coords
        )
    for name, s in (("finger", finger), ("obj", obj)):
        if not isinstance(s, Surface):
            raise ContactError(name, f"expected a Surface, got {type(s).__name__}", value=s)
    return (
        _geometry_of(finger, coords.u_f, coords.chart_f, "finger", "u_f", "chart_f"),
        _geometry_of(obj, coords.u_o, coords.chart_o, "object", "u_o", "chart_o"),
    )


def _geometry_of(s: Surface, u, chart, who: str, u_name: str, chart_name: str) -> SurfaceGeometry:
    """Surface geometry, with errors renamed to the contact coordinate at fault."""
    try:
        return s.geometry(u, chart)
    except SurfaceError as e:
        name = {"u": u_name, "chart": chart_name}.get(e.argument, e.argument)
        msg = str(e).split(": ", 1)[-1]
        raise SurfaceError(name, f"({who} {type(s).__name__}) {msg}", value=e.value) from None


def contact_rates(
    finger: Surface,
    obj: Surface,
    coords: ContactCoordinates,
    twist: Any,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-9,
) -> ContactRates:
    """Rates ``(du_f, du_o, dpsi)`` and residual ``v_z`` for the relative
    ``twist`` (6,) ``(v_x, v_y, v_z, w_x, w_y, w_z)`` (m/s, rad/s) of the finger
    w.r.t. the object in the finger's contact frame (Theorem 3.1).

    Raises :class:`SingularContactGeometry` for a singular relative curvature
    form and :class:`~gforce.errors.SurfaceError` (argument ``u_f``/``u_o``) for
    coordinates outside their charts.
    """
    gf, go = _geometries(finger, obj, coords)
    where = f" at u_f = {coords.u_f.tolist()}, u_o = {coords.u_o.tolist()}, psi = {coords.psi:.6g}"
    xi = as_vector(twist, "twist", 6)
    return _montana(gf.M, gf.K, gf.T, go.M, go.K, go.T, coords.psi, xi, rtol, atol, where)


def sliding_rates(
    finger: Surface, obj: Surface, coords: ContactCoordinates, v: Any
) -> ContactRates:
    """Sliding contact (Def. 3.7, ``w = 0``): rates for ``v = (v_x, v_y)`` (2,)
    or ``(v_x, v_y, v_z)`` (3,) m/s in the finger's contact frame."""
    vv = np.asarray(v, dtype=float)
    vv = as_vector(vv, "v", 3 if vv.size == 3 else 2)
    return contact_rates(finger, obj, coords, np.concatenate([vv, np.zeros(6 - vv.size)]))


def rolling_rates(
    finger: Surface, obj: Surface, coords: ContactCoordinates, omega: Any
) -> ContactRates:
    """Rolling contact (Def. 3.8, ``v = 0``): rates for the relative angular
    velocity ``omega`` rad/s in the finger's contact frame.

    ``omega = (w_x, w_y)`` (2,) is pure rolling (no spin, ``w_z = 0``);
    ``(w_x, w_y, w_z)`` (3,) is rolling with spin.
    """
    w = np.asarray(omega, dtype=float)
    w = as_vector(w, "omega", 3 if w.size == 3 else 2)
    return contact_rates(
        finger, obj, coords, np.concatenate([np.zeros(3), w, np.zeros(3 - w.size)])
    )


def spinning_rates(
    finger: Surface, obj: Surface, coords: ContactCoordinates, w_z: float
) -> ContactRates:
    """Rotation about the common normal (Def. 3.9): twist ``(0, 0, 0, 0, 0, w_z)``;
    eq. 3.34 says ``du_f = du_o = 0``, ``dpsi = w_z``."""
    wz = _scalar(w_z, "w_z")
    return contact_rates(finger, obj, coords, [0.0, 0.0, 0.0, 0.0, 0.0, wz])


def contact_pose(finger: Surface, obj: Surface, coords: ContactCoordinates) -> np.ndarray:
    """Pose ``g_of`` (4, 4) of the finger's body frame in the object's body
    frame for which the surfaces touch at ``coords``:
    ``g_of = G_o(u_o) [R_c1,c2, 0; 0, 1] G_f(u_f)^-1`` with ``G`` the contact
    frame poses (normals opposite, x axes at angle psi)."""
    gf, go = _geometries(finger, obj, coords)
    H = lie.transform(contact_frame_rotation(coords.psi))
    return go.pose @ H @ lie._inverse(gf.pose)


def _finger_frame(finger: Surface, coords: ContactCoordinates) -> np.ndarray:
    if not isinstance(coords, ContactCoordinates):
        raise ContactError(
            "coords", f"expected ContactCoordinates, got {type(coords).__name__}", value=coords
        )
    if not isinstance(finger, Surface):
        raise ContactError("finger", f"expected a Surface, got {type(finger).__name__}")
    return _geometry_of(finger, coords.u_f, coords.chart_f, "finger", "u_f", "chart_f").pose


def contact_twist_from_body(finger: Surface, coords: ContactCoordinates, V: Any) -> np.ndarray:
    """Relative twist (6,) in the finger's contact frame from the finger's body
    twist ``V = g_of^-1 d/dt g_of`` (6,) relative to the object (body frame of
    the finger, translation first): ``Ad_{G_f^-1} V``."""
    Vb = as_vector(V, "V", 6)
    G = _finger_frame(finger, coords)
    return lie._adjoint(lie._inverse(G)) @ Vb


def body_twist_from_contact(finger: Surface, coords: ContactCoordinates, twist: Any) -> np.ndarray:
    """The finger's body twist ``g_of^-1 d/dt g_of`` (6,) relative to the object
    from the relative twist (6,) in its contact frame: ``Ad_{G_f} twist``."""
    xi = as_vector(twist, "twist", 6)
    G = _finger_frame(finger, coords)
    return lie._adjoint(G) @ xi


def relative_body_twist(g_f: Any, V_f: Any, g_o: Any, V_o: Any) -> np.ndarray:
    """Body twist (6,) of the finger relative to the object,
    ``g_of^-1 d/dt g_of = V_f - Ad_{g_f^-1 g_o} V_o``, from the spatial poses
    ``g_f``, ``g_o`` (4, 4) and body twists ``V_f``, ``V_o`` (6,) of both bodies."""
    gf = lie.check_transform(g_f, "g_f")
    go = lie.check_transform(g_o, "g_o")
    Vf = as_vector(V_f, "V_f", 6)
    Vo = as_vector(V_o, "V_o", 6)
    return Vf - lie._adjoint(lie._inverse(gf) @ go) @ Vo


def contact_points(
    finger: Surface,
    obj: Surface,
    coords: ContactCoordinates,
    g_f: Any,
    g_o: Any | None = None,
) -> ContactPoints:
    """The contact point, normal and contact frame from each body's pose.

    ``g_f``, ``g_o`` (4, 4): poses of the finger and object body frames in a
    common (e.g. spatial) frame; ``g_o = None`` means the identity (``g_f`` is
    then ``g_of``).  They are checked to be rigid within 1e-6 (not 1e-9), so
    that poses integrated by an ODE solver are accepted.  If the poses and
    ``coords`` agree, ``p_f = p_o``, ``n_f = -n_o`` and
    ``ContactPoints.psi = coords.psi``.
    """
    gf_pose = lie.check_transform(g_f, "g_f", tol=1e-6)
    go_pose = np.eye(4) if g_o is None else lie.check_transform(g_o, "g_o", tol=1e-6)
    gf, go = _geometries(finger, obj, coords)
    Rf, Ro = gf_pose[:3, :3], go_pose[:3, :3]
    Ff, Fo = Rf @ gf.frame, Ro @ go.frame
    return ContactPoints(
        Rf @ gf.point + gf_pose[:3, 3],
        Ro @ go.point + go_pose[:3, 3],
        Ff[:, 2],
        Fo[:, 2],
        Ff,
        Fo,
    )


def contact_coordinates_from_poses(
    finger: Surface,
    obj: Surface,
    p: Any,
    g_f: Any,
    g_o: Any | None = None,
    *,
    tol: float = 1e-9,
) -> ContactCoordinates:
    """Contact coordinates of the spatial contact point ``p`` (3,) m between
    bodies at poses ``g_f``, ``g_o`` (4, 4) (``None``: identity).

    Locates ``p`` on each surface (:meth:`Surface.locate`, ``tol`` m; a miss
    raises :class:`~gforce.errors.SurfaceError` naming ``p``, the body and the
    distance), checks
    that the normals are opposite (within ``sqrt(tol)``; else
    :class:`~gforce.errors.ContactError`) and reads psi off the frames.
    """
    pp = as_vector(p, "p", 3)
    gfp = lie.check_transform(g_f, "g_f", tol=1e-6)
    gop = np.eye(4) if g_o is None else lie.check_transform(g_o, "g_o", tol=1e-6)
    pf = lie._inverse(gfp) @ np.append(pp, 1.0)
    po = lie._inverse(gop) @ np.append(pp, 1.0)
    chart_f, u_f = _locate(finger, pf[:3], tol, "finger")
    chart_o, u_o = _locate(obj, po[:3], tol, "object")
    c = ContactCoordinates(u_f, u_o, 0.0, chart_f, chart_o)
    cp = contact_points(finger, obj, c, gfp, gop)
    if cp.normal_error > math.sqrt(tol):
        raise ContactError(
            "p",
            f"the normals at {pp.tolist()} are not opposite (|n_f + n_o| = "
            f"{cp.normal_error:.3g}); the surfaces are not tangent there",
            value=cp.normal_error,
        )
    return ContactCoordinates(u_f, u_o, cp.psi, chart_f, chart_o)


def _locate(s: Surface, p: np.ndarray, tol: float, who: str) -> tuple[str, np.ndarray]:
    """:meth:`Surface.locate` with errors saying which body's surface ``p`` misses."""
    try:
        return s.locate(p, tol)
    except SurfaceError as e:
        msg = str(e).split(": ", 1)[-1]
        raise SurfaceError(e.argument, f"({who}) {msg}", value=e.value) from None


def rechart(finger: Surface, obj: Surface, coords: ContactCoordinates) -> ContactCoordinates:
    """The same contact on the best charts (the ones :meth:`Surface.locate`
    picks: farthest from a chart boundary), with psi recomputed for the new
    frames.  Call it when a coordinate nears its chart's boundary."""
    g_of = contact_pose(finger, obj, coords)
    p = obj.point(coords.u_o, coords.chart_o)
    return contact_coordinates_from_poses(finger, obj, p, g_of, None, tol=1e-7)
