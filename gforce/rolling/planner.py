"""A general numerical rolling planner (thesis §4.4.2, Problem 4.5, "as a
nonlinear control problem").

For any :class:`RollingPair` the rolling velocity on ``[0, T]`` is written in a
truncated Fourier basis (sinusoidal steering)::

    w_j(t) = a_j0 + sum_{k=1..K} (a_jk cos(2 pi k t / T) + b_jk sin(2 pi k t / T))

and the endpoint map ``E(a) = p(T; a)`` of eq. 4.18 is driven to the target by
a damped Gauss–Newton iteration with minimum-norm steps
``da = -J^+ (E(a) - p_f)`` (the endpoint-map continuation of Sussmann /
Divelbiss–Wen).  ``E`` is evaluated by an accurate integration
(:func:`scipy.integrate.solve_ivp`, DOP853); its Jacobian ``J`` by
finite differences of a batched fixed-step RK4 integration (all perturbed
trajectories in one vectorised evaluation of the fields), which is enough for
Newton's direction; the accepted residual is always the accurate one.

Before planning, the Chow rank test (Algorithm 4.2) at ``p0`` gives the
dimension of the orbit through ``p0``.  A target is refused with
:class:`~gforce.rolling.errors.NotReachable` (carrying that dimension, the
singular values and the nearest configuration reached) when the rank is
deficient and the least-squares iteration stalls away from it; a full-rank
problem that does not converge raises
:class:`~gforce.rolling.errors.PlanningError` instead (it is reachable, the
planner failed).

>>> from gforce.surfaces import Plane, Ellipsoid
>>> from gforce.rolling import RollingPair
>>> pair = RollingPair(Ellipsoid(1.0, 0.8, 0.6), Plane())
>>> plan = plan_rolling(pair, [0.1, 0.2, 0.0, 0.0, 0.0], [0.3, -0.1, 0.2, 0.1, 0.4])
>>> bool(plan.error < 1e-8), plan.reachable_dim
(True, 5)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import as_int, as_positive
from ..contact import ContactCoordinates
from ..errors import SingularContactGeometry, SurfaceError, ValidationError
from .errors import NotReachable, PlanningError
from .pair import RollingPair, wrap_angle

__all__ = ["FourierControl", "RollingPlan", "plan_rolling", "endpoint"]


@dataclass(frozen=True, eq=False)
class FourierControl:
    """A rolling velocity ``w(t)`` (2,) rad/s on ``[0, duration]`` s from
    Fourier coefficients ``coef`` (2, 2K + 1): ``[a_0, a_1, b_1, ..., a_K, b_K]``
    per input."""

    coef: np.ndarray
    duration: float

    @staticmethod
    def basis(t: Any, harmonics: int, duration: float) -> np.ndarray:
        """The basis functions (..., 2K + 1) at times ``t``."""
        t = np.asarray(t, dtype=float)
        cols = [np.ones_like(t)]
        for k in range(1, harmonics + 1):
            a = 2.0 * math.pi * k * t / duration
            cols += [np.cos(a), np.sin(a)]
        return np.stack(cols, axis=-1)

    @property
    def harmonics(self) -> int:
        return (self.coef.shape[1] - 1) // 2

    def __call__(self, t: float) -> np.ndarray:
        return self.coef @ self.basis(t, self.harmonics, self.duration)


@dataclass(frozen=True, eq=False)
class RollingPlan:
    """A planned rolling motion: ``control`` (contact-frame rolling velocity on
    ``start``'s charts), the configuration ``final`` its accurate integration
    reaches, ``error`` = :meth:`RollingPair.configuration_error` to ``target``,
    the Newton ``iterations`` and the orbit dimension ``reachable_dim``."""

    pair: RollingPair
    start: ContactCoordinates
    target: ContactCoordinates
    control: FourierControl
    final: ContactCoordinates
    error: float
    iterations: int
    reachable_dim: int

    @property
    def duration(self) -> float:
        return self.control.duration

    def rolling_velocity(self, t: float) -> np.ndarray:
        """``(w_x, w_y)`` rad/s at ``t`` s."""
        return self.control(t)

    def trajectory(self, n: int = 200):
        """The planned motion sampled at ``n`` times (:class:`RollingTrajectory`)."""
        return self.pair.integrate(self.start, self.control, (0.0, self.duration),
                                   rtol=1e-10, atol=1e-11)


def endpoint(pair: RollingPair, p0: ContactCoordinates, control: FourierControl,
             *, rtol: float = 1e-10, atol: float = 1e-11, budget: int = 20_000) -> np.ndarray:
    """``p(T)`` (5,) of eq. 4.18 from ``p0`` under ``control`` (accurate, no chart switch)."""
    tr = pair.integrate(p0, control, (0.0, control.duration), rtol=rtol, atol=atol,
                        max_evaluations=budget)
    return tr.p[-1]


def _residual(x: np.ndarray, xf: np.ndarray) -> np.ndarray:
    r = x - xf
    r[4] = float(wrap_angle(r[4]))
    return r


def _rk4_batch(pair: RollingPair, ctx, x0: np.ndarray, C: np.ndarray, harmonics: int,
               duration: float, steps: int) -> np.ndarray:
    """Endpoints (B, 5) for the coefficient batch ``C`` (B, 2, nb), RK4."""
    B = C.shape[0]
    X = np.repeat(x0[None, :], B, axis=0)
    h = duration / steps
    for i in range(steps):
        t = i * h
        phi = FourierControl.basis(np.array([t, t + h / 2, t + h]), harmonics, duration)
        w = np.einsum("bjn,sn->sbj", C, phi)  # (3, B, 2)

        k1 = _vel(pair, ctx, X, w[0])
        k2 = _vel(pair, ctx, X + 0.5 * h * k1, w[1])
        k3 = _vel(pair, ctx, X + 0.5 * h * k2, w[1])
        k4 = _vel(pair, ctx, X + h * k3, w[2])
        X = X + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return X


def _vel(pair: RollingPair, ctx, Y: np.ndarray, w: np.ndarray) -> np.ndarray:
    return np.einsum("bij,bj->bi", pair.fields_batch(Y, ctx), w)


def _jacobian(pair, ctx, x0, coef, harmonics, duration, steps, eps=1e-6) -> np.ndarray:
    n = coef.size
    C = np.repeat(coef[None], n + 1, axis=0)
    for i in range(n):
        C[i + 1].flat[i] += eps
    E = _rk4_batch(pair, ctx, x0, C, harmonics, duration, steps)
    D = (E[1:] - E[0]) / eps  # (n, 5)
    D[:, 4] = (np.remainder(E[1:, 4] - E[0, 4] + math.pi, 2 * math.pi) - math.pi) / eps
    return D.T


def plan_rolling(
    pair: RollingPair,
    p0: Any,
    pf: Any,
    *,
    duration: float = 1.0,
    harmonics: int = 2,
    tol: float = 1e-9,
    max_iter: int = 40,
    restarts: int = 3,
    rk_steps: int = 40,
    seed: int = 0,
    max_step: float = 1.0,
) -> RollingPlan:
    """Plan a rolling motion of ``pair`` from ``p0`` to ``pf`` (see the module doc).

    ``p0``, ``pf``: configurations on the same charts.  ``duration`` s of the
    motion; ``harmonics`` ``K`` of the Fourier basis; ``tol`` the accepted
    endpoint error (coordinates, wrapped psi); ``restarts`` random restarts
    (seeded by ``seed``).  Raises :class:`NotReachable` or
    :class:`PlanningError` (see the module doc), and the surface errors of
    :class:`RollingPair` for configurations off their charts.
    """
    if not isinstance(pair, RollingPair):
        raise ValidationError("pair", f"expected a RollingPair, got {type(pair).__name__}")
    start = pair.as_coordinates(p0)
    target = pair.as_coordinates(pf)
    if (start.chart_f, start.chart_o) != (target.chart_f, target.chart_o):
        raise ValidationError(
            "pf", f"must be on p0's charts {(start.chart_f, start.chart_o)}, got "
            f"{(target.chart_f, target.chart_o)} (use pair.rechart to move p0)", value=pf)
    duration = as_positive(duration, "duration")
    tol = as_positive(tol, "tol")
    max_step = as_positive(max_step, "max_step")
    harmonics = as_int(harmonics, "harmonics", lo=1, hi=16)
    max_iter = as_int(max_iter, "max_iter", lo=1, hi=100_000)
    restarts = as_int(restarts, "restarts", lo=0, hi=1000)
    rk_steps = as_int(rk_steps, "rk_steps", lo=1, hi=100_000)
    seed = as_int(seed, "seed", lo=0)
    acc = pair.accessibility(start, depth=4)
    x0, ctx = pair._base(start)
    xf = target.as_vector()
    rng = np.random.default_rng(seed)
    nb = 2 * harmonics + 1
    best: tuple[float, np.ndarray | None, np.ndarray | None] = (math.inf, None, None)
    total_it = 0
    for attempt in range(restarts + 1):
        coef = 0.3 * rng.standard_normal((2, nb)) if attempt else _straight_start(pair, ctx, x0,
                                                                                    xf, nb)
        try:
            x = endpoint(pair, start, FourierControl(coef, duration))
        except (SurfaceError, SingularContactGeometry):
            continue
        r = _residual(x, xf)
        mu = None
        for _ in range(max_iter):
            total_it += 1
            nr = float(np.linalg.norm(r))
            if nr < best[0]:
                best = (nr, coef.copy(), x.copy())
            if nr <= tol:
                break
            J = _jacobian(pair, ctx, x0, coef, harmonics, duration, rk_steps)
            JJ = J @ J.T
            if mu is None:
                mu = 1e-6 * float(np.trace(JJ))
            accepted = False
            for _ls in range(12):  # Levenberg-Marquardt: damp until the step helps
                try:
                    step = -(J.T @ np.linalg.solve(JJ + mu * np.eye(5), r)).reshape(coef.shape)
                except np.linalg.LinAlgError:      # J = 0 (a vanishing duration): no step
                    break
                sn = float(np.linalg.norm(step))
                if not math.isfinite(sn):
                    break
                if sn > max_step:  # a trust region on the coefficients
                    step *= max_step / sn
                c2 = coef + step
                try:
                    x2 = endpoint(pair, start, FourierControl(c2, duration))
                except (SurfaceError, SingularContactGeometry):
                    mu *= 10.0
                    continue
                r2 = _residual(x2, xf)
                if np.linalg.norm(r2) < nr:
                    coef, x, r, accepted = c2, x2, r2, True
                    mu = max(mu / 10.0, 1e-15 * float(np.trace(JJ)))
                    break
                mu *= 10.0
            if not accepted:
                break
        if best[0] <= tol:
            break
    err, coef_best, x_best = best
    if coef_best is None or err > tol:
        nearest = x_best if x_best is not None else x0
        if not acc.full:
            raise NotReachable(
                f"p_f = {xf.tolist()} is not reachable by rolling from p0 = {x0.tolist()}: "
                f"the Lie algebra of the rolling fields has rank {acc.rank} < 5 there (orbit "
                f"dimension {acc.rank}), and the nearest configuration reached on the orbit is "
                f"{err:.3g} away",
                reachable_dim=acc.rank, dim=5, distance=err, nearest=nearest,
                singular_values=acc.singular_values,
            )
        raise PlanningError(
            f"no rolling path found from {x0.tolist()} to {xf.tolist()} (best endpoint error "
            f"{err:.3g} after {total_it} Newton iterations, {restarts} restarts); the target "
            "is reachable (rank 5): try a longer duration or more harmonics",
            residual=err,
        )
    final = ContactCoordinates.from_vector(x_best, start.chart_f, start.chart_o)
    return RollingPlan(pair, start, target, FourierControl(coef_best, duration), final,
                       pair.configuration_error(final, target), total_it, acc.rank)


def _straight_start(
    pair: RollingPair, ctx, x0: np.ndarray, xf: np.ndarray, nb: int
) -> np.ndarray:
    """A first guess: the constant rolling velocity that best points at the target,
    plus a small fixed excitation so that the Jacobian has full rank."""
    X = pair.fields_batch(x0[None, :], ctx)[0]
    d = _residual(xf.copy(), x0)
    w = np.linalg.lstsq(X, d, rcond=None)[0]
    coef = np.zeros((2, nb))
    coef[:, 0] = w
    coef[0, 1] += 0.2
    coef[1, 2] += 0.2
    return coef

