"""Task-oriented grasp quality (thesis §4.2): task ellipsoids, ``mu_t``, ``mu_w``, PM, epsilon.

A task is modelled by two ellipsoids (eqs. 4.5–4.8): ``A_alpha = {alpha A x + c : |x| <= 1}``
in the wrench space and ``B_beta = {beta B x + d : |x| <= 1}`` in the twist space, with
structure matrices ``A = U Sigma U^T`` and ``B = U Delta U^T`` (task directions ``U``,
weights ``Sigma``, ``Delta``).  A grasp ``Omega = (G, K, J_h)`` (:class:`gforce.grasp.Grasp`)
is scored by

* ``mu_t`` (Definition 4.1, eq. 4.10): the largest ``beta`` with ``G^T(B_beta)`` inside the
  image ``J_h(O^m)`` of the unit joint-velocity ball -- closed form eq. 4.12;
* ``mu_w`` (Definition 4.2, eq. 4.11): the largest ``alpha`` with ``A_alpha`` inside
  ``W = G(O^n ∩ K)``, divided by ``sigma_max(J_h)`` -- closed form eq. 4.13 when
  ``K = R^n``, and a **certified bracket** with the real cones ``K`` (:func:`mu_w`
  with ``with_cones=True``);
* ``PM = mu_t^gamma mu_w^(1 - gamma)`` (eq. 4.15);
* the Ferrari–Canny epsilon metric (L1 / L-infinity), with linearised cones through qhull
  or with the exact cones.

Units: wrenches ``(f, m)`` in N and N m (planar ``(f_x, f_y, m_z)``), twists ``(v, w)``
in m/s and rad/s; ``mu_w`` is in wrench units per unit joint torque, ``mu_t`` in twist units
per unit joint velocity.

>>> import numpy as np
>>> from gforce.grasp import Grasp
>>> g = Grasp.from_contacts([[1, 0], [-1, 0]], [[1, 0], [-1, 0]], "point", mu=0.5, planar=True)
>>> task = TaskEllipsoid.from_axes(np.eye(3), [1.0, 1.0, 0.5])
>>> closed = mu_w(g, task)                          # eq. 4.13, K = R^n
>>> exact = mu_w(g, task, with_cones=True, rtol=1e-3)   # eq. 4.11 with the cones
>>> bool(exact.lower <= exact.upper <= closed.value + 1e-12)
True
>>> round(float(mu_t(g, TaskEllipsoid(np.eye(3)))), 4)     # 1 / sigma_max(G), eq. 4.12
0.7071
"""

from __future__ import annotations

from .batched import mu_t_batch, mu_w_batch, performance_measure_batch
from .bracket import MuWBracket, mu_w
from .closed_forms import ClosedFormMeasure, max_norm_on_ellipsoid, mu_t
from .ellipsoids import TaskEllipsoid, peg_in_hole, planar_peg_in_hole, scribing
from .epsilon_metric import EpsilonResult, epsilon
from .performance import PerformanceMeasure, check_gamma, performance_measure, pm_from

__all__ = [
    "TaskEllipsoid",
    "peg_in_hole",
    "scribing",
    "planar_peg_in_hole",
    "ClosedFormMeasure",
    "MuWBracket",
    "PerformanceMeasure",
    "EpsilonResult",
    "mu_t",
    "mu_w",
    "performance_measure",
    "epsilon",
    "mu_t_batch",
    "mu_w_batch",
    "performance_measure_batch",
    "max_norm_on_ellipsoid",
    "check_gamma",
    "pm_from",
]
