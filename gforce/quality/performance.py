"""The performance measure ``PM = mu_t^gamma mu_w^(1 - gamma)`` (thesis eq. 4.15)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ValidationError
from ..grasp import Grasp
from .bracket import MuWBracket, _renamed, mu_w
from .closed_forms import mu_t
from .ellipsoids import TaskEllipsoid

__all__ = ["PerformanceMeasure", "performance_measure", "check_gamma", "pm_from"]


def check_gamma(gamma: float) -> float:
    """The selection parameter ``gamma`` of eq. 4.15, validated: a float in [0, 1].

    ``gamma > 0.5`` favours dexterity (``mu_t``), ``gamma < 0.5`` power (``mu_w``).
    Raises :class:`~gforce.errors.ValidationError` (argument ``gamma``) otherwise.

    >>> check_gamma(1)
    1.0
    """
    if not (isinstance(gamma, (int, float, np.floating, np.integer)) and math.isfinite(gamma)
            and 0.0 <= gamma <= 1.0):
        raise ValidationError("gamma", f"selection parameter must lie in [0, 1] (eq. 4.15), got "
                              f"{gamma!r}", value=gamma)
    return float(gamma)


def pm_from(mt: Any, mw: Any, gamma: float) -> Any:
    """``PM = mu_t^gamma mu_w^(1 - gamma)`` (eq. 4.15) of given measures, elementwise.

    ``mt`` (twist per unit joint velocity) and ``mw`` (wrench per unit joint torque) are
    scalars or arrays of one shape; ``gamma`` a checked selection parameter
    (:func:`check_gamma`).  ``0^0 = 1``: ``gamma = 1`` gives ``PM = mu_t`` even where
    ``mu_w = 0`` (and vice versa).

    >>> float(pm_from(4.0, 1.0, 0.5)), float(pm_from(2.0, 0.0, 1.0))
    (2.0, 2.0)
    """
    return np.power(mt, gamma) * np.power(mw, 1.0 - gamma)


@dataclass(frozen=True)
class PerformanceMeasure:
    """``PM = mu_t^gamma mu_w^(1 - gamma)`` (eq. 4.15) with its ingredients.

    ``lower``/``upper`` bracket PM when ``mu_w`` is cone-aware (``certified``); for the
    closed form they equal ``value``.
    """

    value: float
    lower: float
    upper: float
    mu_t: float
    mu_w_lower: float
    mu_w_upper: float
    gamma: float
    certified: bool
    force_closure: bool = True

    def __float__(self) -> float:
        return float(self.value)


def performance_measure(grasp: Grasp, wrench_task: TaskEllipsoid, twist_task: TaskEllipsoid,
                        gamma: float = 0.5, *, with_cones: bool = False, rtol: float = 1e-2,
                        cones: bool | None = None) -> PerformanceMeasure:
    """The performance measure ``PM = mu_t^gamma mu_w^(1 - gamma)`` (eq. 4.15).

    ``gamma`` in [0, 1] is the selection parameter (> 0.5 dexterity, < 0.5 power).
    ``mu_t`` is eq. 4.12; ``mu_w`` the closed form eq. 4.13 or, with ``with_cones=True``,
    the certified bracket of :func:`mu_w` (then PM is bracketed too, since PM is
    increasing in ``mu_w``).  ``cones`` is the deprecated name of ``with_cones``.
    """
    g = check_gamma(gamma)
    if cones is not None:
        _renamed("performance_measure", "cones", "with_cones")
        with_cones = cones
    mt = float(mu_t(grasp, twist_task).value)
    res = mu_w(grasp, wrench_task, with_cones, rtol)
    if isinstance(res, MuWBracket):
        lo, hi = pm_from(mt, res.lower, g), pm_from(mt, res.upper, g)
        return PerformanceMeasure(float(pm_from(mt, res.value, g)), float(lo), float(hi), mt,
                                  res.lower, res.upper, g, True, res.force_closure)
    v = float(pm_from(mt, res.value, g))
    return PerformanceMeasure(v, v, v, mt, res.value, res.value, g, False, res.value > 0)
