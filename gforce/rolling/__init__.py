"""Rolling contact: the configuration space of contact, the rolling vector
fields and their Lie brackets, the Chow rank test, path lifting and holonomy,
and motion planning (thesis §4.4).

* :class:`RollingPair` -- two surfaces rolling on each other (eqs. 4.18–4.19);
  :class:`RollingDisk` -- Ex. 3.7/4.6; :class:`VectorFieldSystem` -- any
  driftless system given by NumPy-written vector fields.
* ``system.lie_bracket(X, Y, p)``, ``system.accessibility(p, depth)``
  (Algorithm 4.2), exact to rounding (Taylor-mode automatic differentiation,
  :mod:`gforce.rolling.jets`).
* :func:`lift_curve` (Prop. 4.3, Cor. 4.1), :func:`curvature_integral`
  (Prop. 4.4).
* :func:`plan_sphere_on_plane` (Algorithm 4.3) and :func:`plan_rolling` (a
  general numerical planner that refuses unreachable targets with the
  reachable dimension, :class:`NotReachable`).
"""

from .brackets import Accessibility, DriftlessSystem, VectorFieldSystem, hall_basis
from .errors import MissingDerivatives, NotReachable, PlanningError
from .lifting import circle_loop, curvature_integral, lift_curve, lift_rates, rolling_velocity
from .pair import RollingDisk, RollingPair, RollingTrajectory, rolling_fields, wrap_angle
from .planner import FourierControl, RollingPlan, plan_rolling
from .sphere_plane import SpherePlan, plan_sphere_on_plane

__all__ = [
    "Accessibility",
    "DriftlessSystem",
    "VectorFieldSystem",
    "hall_basis",
    "MissingDerivatives",
    "NotReachable",
    "PlanningError",
    "RollingDisk",
    "RollingPair",
    "RollingTrajectory",
    "rolling_fields",
    "wrap_angle",
    "lift_curve",
    "lift_rates",
    "rolling_velocity",
    "circle_loop",
    "curvature_integral",
    "FourierControl",
    "RollingPlan",
    "plan_rolling",
    "SpherePlan",
    "plan_sphere_on_plane",
]
