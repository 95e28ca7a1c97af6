"""Position and orientation errors of a rigid body: roll-pitch-yaw (eq. 5.1) and SO(3).

The coordinated laws (and the Cartesian law of one chain) close their
position loop on an error ``e_p`` (d,) with ``e_p'' + K_v e_p' + K_p e_p = 0``
as the designed error dynamics (eqs. 5.5, 5.37).  What ``e_p`` is depends on
how orientation is measured; each :class:`Parametrisation` turns the measured
pose ``g`` (4, 4) and body twist ``V = (v, w)`` and the desired ``(g_d, V_d,
dV_d)`` of a trajectory into ``e_p``, ``e_v`` and the body acceleration
``dV_ref`` (d,) that realises the designed dynamics:

* :class:`RollPitchYaw` -- the thesis' choice: ``x = (r, phi)`` with ``phi``
  the roll-pitch-yaw angles of ``R = Rz(phi_1) Ry(phi_2) Rx(phi_3)`` (the
  matrix printed before eq. 5.1), ``w = U(phi) phi'`` (eq. 5.1, ``w`` the
  **body** angular velocity), ``V = U_hat x'`` (eq. 5.12) and
  ``V' = U_hat x'' + U_hat' x'`` (eq. 5.13).  ``e_p = x - x_d`` and the
  designed dynamics hold exactly; ``U(phi)`` is singular at pitch
  ``phi_2 = +-pi/2``, where :class:`~gforce.control.errors.OrientationSingularity`
  is raised (within ``singular_tol`` of ``cos phi_2 = 0``).
* :class:`ExponentialSO3` -- singularity free: ``e_p = (r - r_d, log(R_d^T R))``
  and ``e_v = (r' - r_d', w - R_e^T w_d)`` with ``R_e = R_d^T R``; the angular
  reference ``w'_ref = R_e^T w_d' - e_w x R_e^T w_d - (K_v e_v + K_p e_p)_w``
  makes the angular velocity error obey ``e_w' = -(K_v e_v + K_p e_p)_w``
  exactly, so the designed dynamics hold exactly for the position and to
  first order in ``|e_R|`` for the rotation (``d/dt log(R_e) = J_r^-1 e_w``);
  with scalar gains ``V = k_p |e_R|^2 / 2 + |e_w|^2 / 2`` decreases
  (``J_r^-1 e_R = e_R``) everywhere but at a half turn, the cut locus of
  ``log``.
* :class:`PlanarAngle` -- planar bodies, ``x = (x, y, alpha)``: both names
  (``"rpy"``, ``"so3"``) mean this one, which has no singularity.

Positions are in the palm frame: ``r' = R v`` and ``r'' = R (v' + w x v)``.

>>> import numpy as np
>>> phi = np.array([0.3, -0.2, 0.5])
>>> R = rpy_matrix(phi)
>>> bool(np.allclose(rpy_from_matrix(R), phi))
True
>>> U = rpy_rate_matrix(phi)
>>> bool(np.allclose(U, [[-np.sin(-0.2), 0, 1],
...                      [np.cos(-0.2) * np.sin(0.5), np.cos(0.5), 0],
...                      [np.cos(-0.2) * np.cos(0.5), -np.sin(0.5), 0]]))
True
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from .. import lie
from .._validate import as_real, as_vector
from .errors import OrientationSingularity

__all__ = [
    "rpy_matrix",
    "rpy_from_matrix",
    "rpy_rate_matrix",
    "rpy_rate_matrix_dot",
    "rpy_rates",
    "rpy_rate_times",
    "rpy_rate_dot_times",
    "check_rpy",
    "so3_error",
    "wrap_angle",
    "Parametrisation",
    "RollPitchYaw",
    "ExponentialSO3",
    "PlanarAngle",
    "parametrisation",
    "PARAMETRISATIONS",
]

#: Names accepted by :func:`parametrisation`.
PARAMETRISATIONS = ("rpy", "so3")

_SINGULAR_TOL = 1e-3


def _wrap_angle(a: float) -> float:
    if -math.pi <= a < math.pi:
        return a
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def wrap_angle(a: float) -> float:
    """``a`` (rad) wrapped to ``[-pi, pi)``."""
    return _wrap_angle(as_real(a, "a"))


def rpy_matrix(phi: Any) -> np.ndarray:
    """``R(phi) = Rz(phi_1) Ry(phi_2) Rx(phi_3)`` (3, 3), the matrix before eq. 5.1; rad."""
    return _rpy_matrix(as_vector(phi, "phi", 3))


def _rpy_matrix(phi: Any) -> np.ndarray:
    c1, s1 = math.cos(phi[0]), math.sin(phi[0])
    c2, s2 = math.cos(phi[1]), math.sin(phi[1])
    c3, s3 = math.cos(phi[2]), math.sin(phi[2])
    return np.array([[c1 * c2, c1 * s2 * s3 - s1 * c3, c1 * s2 * c3 + s1 * s3],
                     [s1 * c2, s1 * s2 * s3 + c1 * c3, s1 * s2 * c3 - c1 * s3],
                     [-s2, c2 * s3, c2 * c3]])


def rpy_from_matrix(R: np.ndarray) -> np.ndarray:
    """Roll-pitch-yaw angles ``phi`` (3,) rad of a rotation ``R`` (3, 3).

    ``phi_1, phi_3`` in ``(-pi, pi]``, ``phi_2`` in ``[-pi/2, pi/2]``; at
    ``cos phi_2 = 0`` only ``phi_1 -+ phi_3`` is defined (``phi_3 = 0`` is returned).
    ``R`` must be a rotation within :data:`gforce.lie.RIGID_TOL`.
    """
    return _rpy_from_matrix(lie.check_rotation(R, "R", lie.RIGID_TOL))


def _rpy_from_matrix(R: np.ndarray) -> np.ndarray:
    c2 = math.hypot(R[0][0], R[1][0])
    p2 = math.atan2(-R[2][0], c2)
    if c2 < 1e-12:
        return np.array([math.atan2(-R[0][1], R[1][1]), p2, 0.0])
    return np.array([math.atan2(R[1][0], R[0][0]), p2, math.atan2(R[2][1], R[2][2])])


def rpy_rate_matrix(phi: Any) -> np.ndarray:
    """``U(phi)`` (3, 3) of eq. 5.1: the body angular velocity ``w = U(phi) phi'``."""
    c2, s2 = math.cos(phi[1]), math.sin(phi[1])
    c3, s3 = math.cos(phi[2]), math.sin(phi[2])
    return np.array([[-s2, 0.0, 1.0], [c2 * s3, c3, 0.0], [c2 * c3, -s3, 0.0]])


def rpy_rate_matrix_dot(phi: Any, dphi: Any) -> np.ndarray:
    """``dU/dt`` (3, 3) along ``phi'`` (3,) rad/s (the ``U_hat'`` block of eq. 5.13)."""
    c2, s2 = math.cos(phi[1]), math.sin(phi[1])
    c3, s3 = math.cos(phi[2]), math.sin(phi[2])
    d2, d3 = dphi[1], dphi[2]
    return np.array([[-c2 * d2, 0.0, 0.0],
                     [-s2 * s3 * d2 + c2 * c3 * d3, -s3 * d3, 0.0],
                     [-s2 * c3 * d2 - c2 * s3 * d3, -c3 * d3, 0.0]])


def rpy_rate_times(phi: Any, x: Any) -> tuple[float, float, float]:
    """``U(phi) x`` (eq. 5.1) for a 3-vector ``x``, in scalar arithmetic (the per-tick path)."""
    c2, s2 = math.cos(phi[1]), math.sin(phi[1])
    c3, s3 = math.cos(phi[2]), math.sin(phi[2])
    return (-s2 * x[0] + x[2], c2 * s3 * x[0] + c3 * x[1], c2 * c3 * x[0] - s3 * x[1])


def rpy_rate_dot_times(phi: Any, dphi: Any) -> tuple[float, float, float]:
    """``U'(phi, phi') phi'`` (the ``U_hat' x'`` rows of eq. 5.13), scalar arithmetic."""
    c2, s2 = math.cos(phi[1]), math.sin(phi[1])
    c3, s3 = math.cos(phi[2]), math.sin(phi[2])
    d1, d2, d3 = dphi[0], dphi[1], dphi[2]
    return (-c2 * d2 * d1,
            (-s2 * s3 * d2 + c2 * c3 * d3) * d1 - s3 * d3 * d2,
            (-s2 * c3 * d2 - c2 * s3 * d3) * d1 - c3 * d3 * d2)


def _rates(phi: Any, w: Any) -> tuple[float, float, float]:
    c2, s2 = math.cos(phi[1]), math.sin(phi[1])
    c3, s3 = math.cos(phi[2]), math.sin(phi[2])
    d1 = (s3 * w[1] + c3 * w[2]) / c2
    return (d1, c3 * w[1] - s3 * w[2], w[0] + s2 * d1)


def _mv(R: Any, x: Any) -> tuple[float, float, float]:
    return (R[0][0] * x[0] + R[0][1] * x[1] + R[0][2] * x[2],
            R[1][0] * x[0] + R[1][1] * x[1] + R[1][2] * x[2],
            R[2][0] * x[0] + R[2][1] * x[1] + R[2][2] * x[2])


def _mtv(R: Any, x: Any) -> tuple[float, float, float]:
    return (R[0][0] * x[0] + R[1][0] * x[1] + R[2][0] * x[2],
            R[0][1] * x[0] + R[1][1] * x[1] + R[2][1] * x[2],
            R[0][2] * x[0] + R[1][2] * x[1] + R[2][2] * x[2])


def _cross3(a: Any, b: Any) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def check_rpy(phi: Any, tol: float = _SINGULAR_TOL, t: float | None = None,
              argument: str = "pose") -> None:
    """Raise :class:`OrientationSingularity` if ``|cos phi_2| < tol`` (``U(phi)`` singular)."""
    c2 = math.cos(phi[1])
    if abs(c2) < tol:
        when = "" if t is None else f" at t = {t:.6g} s"
        raise OrientationSingularity(
            argument, f"roll-pitch-yaw angles are singular{when}: pitch phi_2 = "
            f"{phi[1]:.6g} rad (|cos phi_2| = {abs(c2):.3g} < {tol:g}), where U(phi) of "
            f"eq. 5.1 loses rank; use orientation='so3'", t=t, value=float(phi[1]))


def rpy_rates(phi: Any, w: Any) -> np.ndarray:
    """``phi' = U(phi)^-1 w`` (3,) rad/s for the body angular velocity ``w`` (3,) (eq. 5.1).

    Closed form: ``cos phi_2 phi_1' = s3 w_2 + c3 w_3``, ``phi_2' = c3 w_2 - s3 w_3``,
    ``phi_3' = w_1 + sin phi_2 phi_1'``.  The caller checks the singularity first.
    """
    c2, s2 = math.cos(phi[1]), math.sin(phi[1])
    c3, s3 = math.cos(phi[2]), math.sin(phi[2])
    d1 = (s3 * w[1] + c3 * w[2]) / c2
    return np.array([d1, c3 * w[1] - s3 * w[2], w[0] + s2 * d1])


def so3_error(R: np.ndarray, R_d: np.ndarray) -> np.ndarray:
    """``e_R = log(R_d^T R)`` (3,) rad: the rotation from desired to actual in the body frame.

    Both must be rotations within :data:`gforce.lie.RIGID_TOL`.
    """
    return _so3_error(lie.check_rotation(R, "R", lie.RIGID_TOL),
                      lie.check_rotation(R_d, "R_d", lie.RIGID_TOL))


def _so3_error(R: np.ndarray, R_d: np.ndarray) -> np.ndarray:
    return lie._log_so3(R_d.T @ R)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


class Parametrisation(ABC):
    """How a controller measures a body's position/orientation error (module docstring)."""

    #: ``"rpy"``, ``"so3"`` or ``"planar"``.
    name: str = ""
    #: twist dimension (6 spatial, 3 planar).
    d: int = 6

    @abstractmethod
    def reference(self, g: np.ndarray, V: np.ndarray, g_d: np.ndarray, V_d: np.ndarray,
                  A_d: np.ndarray, Kp: np.ndarray, Kv: np.ndarray, t: float | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(dV_ref, e_p, e_v)``, each (d,): the body acceleration that makes the error
        obey ``e'' = -K_v e' - K_p e``, and the errors themselves.

        ``g``, ``g_d`` (4, 4) measured and desired poses; ``V``, ``V_d`` (d,) body
        twists; ``A_d`` (d,) the desired body acceleration ``dV_d/dt``; ``Kp``,
        ``Kv`` (d, d); ``t`` (s) only labels errors.
        """

    @abstractmethod
    def errors(self, g: np.ndarray, V: np.ndarray, g_d: np.ndarray, V_d: np.ndarray,
               t: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(e_p, e_v)`` (d,) only (for logs, plots and checks)."""

    def check_pose(self, g: np.ndarray, t: float | None = None,
                   argument: str = "trajectory") -> None:
        """Raise :class:`OrientationSingularity` if ``g`` is at the parametrisation's
        singularity (only roll-pitch-yaw has one)."""
        return None


class RollPitchYaw(Parametrisation):
    """The thesis' roll-pitch-yaw parametrisation (eqs. 5.1, 5.12, 5.13).

    ``singular_tol``: the least ``|cos phi_2|`` accepted (default 1e-3).
    """

    name = "rpy"
    d = 6

    def __init__(self, singular_tol: float = _SINGULAR_TOL) -> None:
        self.singular_tol = float(singular_tol)

    def _coordinates(self, g: np.ndarray, V: np.ndarray, t: float | None, argument: str
                     ) -> tuple[list, list, tuple, tuple, tuple]:
        """``(R rows, V, phi, r', phi')`` in scalar arithmetic; checks the singularity."""
        G = g.tolist()
        R = [G[0][:3], G[1][:3], G[2][:3]]
        v = V.tolist()
        c2 = math.hypot(R[0][0], R[1][0])
        p2 = math.atan2(-R[2][0], c2)
        if c2 < 1e-12:
            phi = (math.atan2(-R[0][1], R[1][1]), p2, 0.0)
        else:
            phi = (math.atan2(R[1][0], R[0][0]), p2, math.atan2(R[2][1], R[2][2]))
        if abs(math.cos(p2)) < self.singular_tol:
            check_rpy(phi, self.singular_tol, t, argument)
        return R, v, phi, _mv(R, v[:3]), _rates(phi, v[3:])

    @staticmethod
    def _e(g: np.ndarray, phi: tuple, g_d: np.ndarray, phi_d: tuple) -> np.ndarray:
        p, pd = g[:3, 3], g_d[:3, 3]
        return np.array([p[0] - pd[0], p[1] - pd[1], p[2] - pd[2], _wrap_angle(phi[0] - phi_d[0]),
                         phi[1] - phi_d[1], _wrap_angle(phi[2] - phi_d[2])])

    def errors(self, g: np.ndarray, V: np.ndarray, g_d: np.ndarray, V_d: np.ndarray,
               t: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        _, _, phi, dr, dphi = self._coordinates(g, V, t, "pose")
        _, _, phi_d, dr_d, dphi_d = self._coordinates(g_d, V_d, t, "trajectory")
        ev = np.array([dr[0] - dr_d[0], dr[1] - dr_d[1], dr[2] - dr_d[2], dphi[0] - dphi_d[0],
                       dphi[1] - dphi_d[1], dphi[2] - dphi_d[2]])
        return self._e(g, phi, g_d, phi_d), ev

    def reference(self, g: np.ndarray, V: np.ndarray, g_d: np.ndarray, V_d: np.ndarray,
                  A_d: np.ndarray, Kp: np.ndarray, Kv: np.ndarray, t: float | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        R, v, phi, dr, dphi = self._coordinates(g, V, t, "pose")
        R_d, v_d, phi_d, dr_d, dphi_d = self._coordinates(g_d, V_d, t, "trajectory")
        a_d = A_d.tolist()
        # desired x'' from the body acceleration: r'' = R (v' + w x v), phi'' = U^-1 (w' - U' phi')
        cw = _cross3(v_d[3:], v_d[:3])
        ddr_d = _mv(R_d, (a_d[0] + cw[0], a_d[1] + cw[1], a_d[2] + cw[2]))
        ud = rpy_rate_dot_times(phi_d, dphi_d)
        ddphi_d = _rates(phi_d, (a_d[3] - ud[0], a_d[4] - ud[1], a_d[5] - ud[2]))
        e = self._e(g, phi, g_d, phi_d)
        ev = np.array([dr[0] - dr_d[0], dr[1] - dr_d[1], dr[2] - dr_d[2], dphi[0] - dphi_d[0],
                       dphi[1] - dphi_d[1], dphi[2] - dphi_d[2]])
        a = Kv @ ev
        a += Kp @ e
        al = a.tolist()
        # x''_ref = x''_d - K_v e' - K_p e;  V'_ref = U_hat x''_ref + U_hat' x'  (eq. 5.13)
        lin = _mtv(R, (ddr_d[0] - al[0], ddr_d[1] - al[1], ddr_d[2] - al[2]))
        wv = _cross3(v[3:], v[:3])
        ang = rpy_rate_times(phi, (ddphi_d[0] - al[3], ddphi_d[1] - al[4], ddphi_d[2] - al[5]))
        ub = rpy_rate_dot_times(phi, dphi)
        out = np.array([lin[0] - wv[0], lin[1] - wv[1], lin[2] - wv[2], ang[0] + ub[0],
                        ang[1] + ub[1], ang[2] + ub[2]])
        return out, e, ev

    def check_pose(self, g: np.ndarray, t: float | None = None,
                   argument: str = "trajectory") -> None:
        check_rpy(_rpy_from_matrix(g[:3, :3]), self.singular_tol, t, argument)


class ExponentialSO3(Parametrisation):
    """Singularity-free orientation error ``log(R_d^T R)`` (module docstring)."""

    name = "so3"
    d = 6

    @staticmethod
    def _errors(g: np.ndarray, V: np.ndarray, g_d: np.ndarray, V_d: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(e, e_v, R_e, R_e^T w_d)``."""
        R, R_d = g[:3, :3], g_d[:3, :3]
        Re = R_d.T @ R
        Rw_d = Re.T @ V_d[3:]
        e = np.empty(6)
        e[:3] = g[:3, 3] - g_d[:3, 3]
        e[3:] = lie._log_so3(Re)
        ev = np.empty(6)
        ev[:3] = R @ V[:3] - R_d @ V_d[:3]
        ev[3:] = V[3:] - Rw_d
        return e, ev, Re, Rw_d

    def errors(self, g: np.ndarray, V: np.ndarray, g_d: np.ndarray, V_d: np.ndarray,
               t: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        e, ev, _, _ = self._errors(g, V, g_d, V_d)
        return e, ev

    def reference(self, g: np.ndarray, V: np.ndarray, g_d: np.ndarray, V_d: np.ndarray,
                  A_d: np.ndarray, Kp: np.ndarray, Kv: np.ndarray, t: float | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        e, ev, Re, Rw_d = self._errors(g, V, g_d, V_d)
        a = Kv @ ev
        a += Kp @ e
        R_d = g_d[:3, :3]
        ddr_d = R_d @ (A_d[:3] + _cross(V_d[3:], V_d[:3]))
        out = np.empty(6)
        out[:3] = g[:3, :3].T @ (ddr_d - a[:3]) - _cross(V[3:], V[:3])
        out[3:] = Re.T @ A_d[3:] - _cross(ev[3:], Rw_d) - a[3:]
        return out, e, ev


class PlanarAngle(Parametrisation):
    """Planar bodies: ``x = (x, y, alpha)``, ``r' = R v``, ``alpha' = w`` (no singularity)."""

    name = "planar"
    d = 3

    def errors(self, g: np.ndarray, V: np.ndarray, g_d: np.ndarray, V_d: np.ndarray,
               t: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        R, R_d = g[:2, :2], g_d[:2, :2]
        e = np.empty(3)
        e[:2] = g[:2, 3] - g_d[:2, 3]
        e[2] = _wrap_angle(math.atan2(R[1, 0], R[0, 0]) - math.atan2(R_d[1, 0], R_d[0, 0]))
        ev = np.empty(3)
        ev[:2] = R @ V[:2] - R_d @ V_d[:2]
        ev[2] = V[2] - V_d[2]
        return e, ev

    def reference(self, g: np.ndarray, V: np.ndarray, g_d: np.ndarray, V_d: np.ndarray,
                  A_d: np.ndarray, Kp: np.ndarray, Kv: np.ndarray, t: float | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        e, ev = self.errors(g, V, g_d, V_d, t)
        a = Kv @ ev
        a += Kp @ e
        R, R_d = g[:2, :2], g_d[:2, :2]
        w_d = V_d[2]
        # r''_d = R_d (v'_d + w_d J v_d), J the quarter turn
        ddr_d = R_d @ np.array([A_d[0] - w_d * V_d[1], A_d[1] + w_d * V_d[0]])
        acc = R.T @ (ddr_d - a[:2])
        w = V[2]
        out = np.array([acc[0] + w * V[1], acc[1] - w * V[0], A_d[2] - a[2]])
        return out, e, ev


def parametrisation(name: str | Parametrisation, planar: bool = False,
                    singular_tol: float = _SINGULAR_TOL) -> Parametrisation:
    """The :class:`Parametrisation` named ``"rpy"`` or ``"so3"`` (planar: :class:`PlanarAngle`).

    An instance is returned as is (checked against ``planar``).
    """
    from ..errors import ValidationError

    if isinstance(name, Parametrisation):
        if (name.d == 3) != bool(planar):
            raise ValidationError("orientation", f"a {name.name!r} parametrisation does not "
                                  f"fit a {'planar' if planar else 'spatial'} body", value=name)
        return name
    if name not in PARAMETRISATIONS:
        raise ValidationError("orientation", f"unknown orientation parametrisation {name!r}; "
                              f"known: {', '.join(PARAMETRISATIONS)}", value=name)
    if planar:
        return PlanarAngle()
    return RollPitchYaw(singular_tol) if name == "rpy" else ExponentialSO3()
