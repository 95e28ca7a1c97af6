"""Gain design on the error model, with python-control.

The laws of chapter 5 make the position error obey (eqs. 5.5, 5.37)

    ``e'' + K_v e' + K_p e = 0``,  ``e`` in R^d,

and the internal-force error (Theorem 5.1, ``e_f`` in R^n) obey
``e_f + K_I int e_f = 0``, i.e. ``z' = -K_I z`` for ``z = int e_f`` on
``eta(G)``.  :class:`Gains` holds ``K_p``, ``K_v`` (d, d) and ``K_I``
(scalar or (n, n)), the closed-loop poles and the LTI error models as
``control.StateSpace`` systems, so simulated errors can be compared with
python-control's responses:

* :meth:`Gains.from_damping` -- a natural frequency ``omega_n`` (rad/s) and
  damping ratio ``zeta`` per axis: ``K_p = diag(omega_n^2)``, ``K_v =
  diag(2 zeta omega_n)``;
* :meth:`Gains.from_lqr` -- LQR weights on the error model written as a
  double integrator ``e'' = u``, ``u = -[K_p K_v] (e, e')`` (``control.lqr``);
* :meth:`Gains.from_matrices` -- given ``K_p``, ``K_v``, checked.

Gains that make the error model unstable raise
:class:`~gforce.control.errors.UnstableGains` with the poles.

>>> g = Gains.from_damping(10.0, 1.0, d=3, ki=5.0)
>>> np.diag(g.Kp).tolist(), np.diag(g.Kv).tolist()
([100.0, 100.0, 100.0], [20.0, 20.0, 20.0])
>>> bool(np.allclose(g.poles, -10.0)), g.rate
(True, 10.0)
>>> g.error_model().nstates
6
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import as_array, as_int, as_real, as_vector
from ..errors import ShapeError, ValidationError
from .errors import UnstableGains

__all__ = ["Gains", "error_model", "force_error_model", "check_force_gain"]

_POLE_TOL = 1e-9


def error_model(Kp: np.ndarray, Kv: np.ndarray) -> Any:
    """The position error model ``e'' + K_v e' + K_p e = u`` as a ``control.StateSpace``.

    State ``(e, e')`` (2d,), input ``u`` (d,) an acceleration disturbance (m/s^2,
    rad/s^2), output the state: ``A = [[0, I], [-K_p, -K_v]]``, ``B = [[0], [I]]``,
    ``C = I``, ``D = 0`` (eq. 5.37).
    """
    import control

    d = Kp.shape[0]
    A = np.block([[np.zeros((d, d)), np.eye(d)], [-Kp, -Kv]])
    B = np.vstack([np.zeros((d, d)), np.eye(d)])
    return control.ss(A, B, np.eye(2 * d), np.zeros((2 * d, d)))


def force_error_model(KI: Any, n: int) -> Any:
    """The internal-force error model ``e_f + K_I int e_f = u`` as a ``control.StateSpace``.

    State ``z = int e_f`` (n,), input ``u`` (n,) a force disturbance (N), output
    ``e_f = -K_I z + u``: ``A = -K_I``, ``B = I``, ``C = -K_I``, ``D = I``.
    """
    import control

    K = _ki_matrix(KI, n)
    return control.ss(-K, np.eye(n), -K, np.eye(n))


def _ki_matrix(KI: Any, n: int) -> np.ndarray:
    if np.isscalar(KI):
        return float(KI) * np.eye(n)
    return as_array(KI, "KI", (n, n))


def check_force_gain(KI: Any, internal_basis: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Check ``K_I`` for Theorem 5.1's force loop and return it as an (n, n) matrix.

    ``internal_basis`` (n, r) is an orthonormal basis ``E`` of ``eta(G)``.
    ``K_I`` must leave ``eta(G)`` invariant (``(I - E E^T) K_I E = 0``, within
    ``tol |K_I|``; a scalar always does) and make ``z' = -K_I z`` stable on it
    (the eigenvalues of ``E^T K_I E`` have positive real parts); else
    :class:`~gforce.errors.ValidationError` / :class:`UnstableGains` naming ``KI``.
    """
    E = internal_basis
    n = E.shape[0]
    K = _ki_matrix(KI, n)
    if not np.all(np.isfinite(K)):
        raise ValidationError("KI", "must be finite", value=K)
    scale = max(float(np.abs(K).max()), 1e-300)
    leak = (K @ E) - E @ (E.T @ (K @ E))
    if E.shape[1] and float(np.abs(leak).max()) > tol * scale:
        raise ValidationError("KI", f"must leave the internal forces eta(G) invariant "
                              f"(Theorem 5.1); K_I maps eta(G) out of itself by "
                              f"{float(np.abs(leak).max()):.3g}", value=K)
    if E.shape[1]:
        ev = np.linalg.eigvals(E.T @ K @ E)
        if not np.all(ev.real > _POLE_TOL):
            raise UnstableGains("KI", f"the force loop z' = -K_I z is not stable on eta(G): "
                                f"eigenvalues of K_I there are {np.round(ev, 6).tolist()} "
                                f"(need positive real parts)", poles=-ev, value=K)
    return K


def _gain_matrix(x: Any, name: str, d: int) -> np.ndarray:
    a = as_array(x, name)
    if a.ndim == 0:
        return float(a) * np.eye(d)
    if a.ndim == 1:
        return np.diag(as_vector(a, name, d))
    return as_array(a, name, (d, d)).copy()


def _per_axis(x: Any, name: str, d: int) -> np.ndarray:
    a = as_array(x, name)
    return np.full(d, float(a)) if a.ndim == 0 else as_vector(a, name, d)


@dataclass(frozen=True, eq=False)
class Gains:
    """Position and force gains with their closed-loop poles (module docstring).

    Attributes
    ----------
    Kp, Kv:
        (d, d) position and velocity gains, 1/s^2 and 1/s.
    KI:
        Force-loop integral gain: a scalar (1/s), an (n, n) matrix, or None
        (no force loop).
    poles:
        (2d,) closed-loop poles of the position error model, 1/s (sorted by real part).
    method:
        ``"damping"``, ``"lqr"`` or ``"matrices"``.
    """

    Kp: np.ndarray
    Kv: np.ndarray
    KI: Any
    poles: np.ndarray
    method: str

    @property
    def d(self) -> int:
        """Error dimension."""
        return self.Kp.shape[0]

    @property
    def rate(self) -> float:
        """The slowest decay rate ``min(-Re(poles))`` of the position error, 1/s."""
        return float(-np.max(self.poles.real))

    def error_model(self) -> Any:
        """The LTI position error model (:func:`error_model`), a ``control.StateSpace``."""
        return error_model(self.Kp, self.Kv)

    def force_error_model(self, n: int) -> Any:
        """The LTI internal-force error model (:func:`force_error_model`) for ``n`` components."""
        if self.KI is None:
            raise ValidationError("KI", "these gains have no force loop (KI is None)")
        return force_error_model(self.KI, n)

    def predicted_error(self, e0: Any, de0: Any, times: Any) -> tuple[np.ndarray, np.ndarray]:
        """python-control's free response of the error model from ``(e0, de0)`` (d,).

        Returns ``e`` and ``e'`` at ``times`` (N,) s, each (N, d).
        """
        import control

        d = self.d
        x0 = np.concatenate([as_vector(e0, "e0", d), as_vector(de0, "de0", d)])
        T = as_vector(times, "times")
        r = control.initial_response(self.error_model(), T=T, X0=x0)
        y = np.asarray(r.outputs).reshape(2 * d, -1)
        return y[:d].T.copy(), y[d:].T.copy()

    def describe(self) -> str:
        """One line: method, gains' diagonals and the poles."""
        return (f"Gains({self.method}: Kp diag {np.round(np.diag(self.Kp), 4).tolist()}, "
                f"Kv diag {np.round(np.diag(self.Kv), 4).tolist()}, KI {self.KI!r}; poles "
                f"{np.round(self.poles, 4).tolist()}, rate {self.rate:.4g} 1/s)")

    # -- construction -------------------------------------------------------------
    @classmethod
    def from_matrices(cls, Kp: Any, Kv: Any, ki: Any = None, *, d: int | None = None,
                      method: str = "matrices") -> Gains:
        """Gains from ``K_p``, ``K_v``: scalars, (d,) diagonals or (d, d) matrices.

        ``d`` is needed when both are scalars.  Raises :class:`UnstableGains`
        (naming ``Kv``, with the poles) if some pole of the error model has a
        real part ``>= 0``.
        """
        import control

        if d is None:
            shapes = [np.shape(x) for x in (Kp, Kv) if np.ndim(x) > 0]
            if not shapes:
                raise ValidationError("d", "give d when Kp and Kv are both scalars")
            d = shapes[0][0]
        d = as_int(d, "d", lo=1)
        P = _gain_matrix(Kp, "Kp", d)
        V = _gain_matrix(Kv, "Kv", d)
        if ki is not None:
            if np.ndim(ki) == 0 and not isinstance(ki, str | bytes | dict):
                ki = as_real(ki, "ki")
                if not ki > 0:
                    raise UnstableGains("KI", f"the force-loop gain must be > 0 1/s (z' = -K_I z), "
                                        f"got {ki!r}", poles=[-float(ki)], value=ki)
            else:
                K = as_array(ki, "ki")
                if K.ndim != 2 or K.shape[0] != K.shape[1]:
                    raise ShapeError("KI", f"expected a scalar or a square matrix, got shape "
                                     f"{K.shape}")
                ki = K.copy()
        poles = np.sort_complex(control.poles(error_model(P, V)))
        if not np.all(np.isfinite(poles)):
            raise ValidationError("Kp", "the error model's poles overflow (gains too large)",
                                  value=P)
        if not np.all(poles.real < -_POLE_TOL):
            raise UnstableGains("Kv", f"the error model e'' + Kv e' + Kp e = 0 is not "
                                f"asymptotically stable: poles {np.round(poles, 6).tolist()}",
                                poles=poles)
        return cls(P, V, ki, poles, method)

    @classmethod
    def from_damping(cls, omega_n: Any, zeta: Any = 1.0, *, d: int, ki: Any = None) -> Gains:
        """``K_p = diag(omega_n^2)``, ``K_v = diag(2 zeta omega_n)`` (per axis or scalars).

        ``omega_n`` > 0 rad/s, ``zeta`` > 0; each pair of poles is
        ``-zeta omega_n +- omega_n sqrt(zeta^2 - 1)``.
        """
        d = as_int(d, "d", lo=1)
        wn = _per_axis(omega_n, "omega_n", d)
        z = _per_axis(zeta, "zeta", d)
        if np.any(wn <= 0):
            i = int(np.argmin(wn))
            raise ValidationError("omega_n", f"must be > 0 rad/s, got {wn[i]}", index=i,
                                  value=float(wn[i]))
        if np.any(z <= 0):
            i = int(np.argmin(z))
            raise UnstableGains("zeta", f"a damping ratio <= 0 does not decay, got {z[i]}",
                                poles=None, value=float(z[i]))
        return cls.from_matrices(np.diag(wn * wn), np.diag(2.0 * z * wn), ki, d=d,
                                 method="damping")

    @classmethod
    def from_lqr(cls, Q: Any, R: Any = 1.0, *, d: int, ki: Any = None) -> Gains:
        """LQR gains for ``e'' = u`` with cost ``int (x^T Q x + u^T R u)``, ``x = (e, e')``.

        ``Q``: scalar, (2d,) diagonal or (2d, 2d); ``R``: scalar, (d,) or (d, d).
        ``control.lqr`` returns ``K = [K_p K_v]`` (d, 2d).
        """
        import control

        d = as_int(d, "d", lo=1)
        Qm = _gain_matrix(Q, "Q", 2 * d)
        Rm = _gain_matrix(R, "R", d)
        A = np.block([[np.zeros((d, d)), np.eye(d)], [np.zeros((d, 2 * d))]])
        B = np.vstack([np.zeros((d, d)), np.eye(d)])
        try:
            K, _, _ = control.lqr(A, B, Qm, Rm)
        except Exception as exc:       # python-control raises its own and numpy errors
            raise ValidationError("Q", f"LQR design failed ({exc}); Q must be positive "
                                  f"semidefinite with (A, Q) detectable and R positive definite",
                                  value=Qm) from None
        K = np.asarray(K)
        return cls.from_matrices(K[:, :d], K[:, d:], ki, d=d, method="lqr")
