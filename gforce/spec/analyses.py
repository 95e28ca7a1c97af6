"""The ``analyses:`` section: what to compute for the grasp, each entry with a ``type``.

* ``force_closure`` -- Cor. 3.1 with its margin, or a certificate wrench direction;
* ``allocate`` -- per-tick force allocation (Problem 3.1(a), eq. 3.63) along a
  :class:`~gforce.spec.tasks.WrenchTrajectory`, with the force problem's options
  (``objective``, ``backend``, ``squeeze``, limits, ``safety``, ``margin``,
  ``edges``);
* ``quality`` -- ``mu_t`` (eq. 4.12), ``mu_w`` (eq. 4.13, or the certified bracket of
  eq. 4.11 with ``with_cones: true``), PM (eq. 4.15) and the epsilon metric, for the
  named ``tasks``;
* ``plan_grasp`` -- Algorithm 4.1: PM (or ``mu_t``, ``mu_w``) maximised over the
  grasps obtained by varying numeric fields of this very file (``parameters``:
  dotted paths such as ``object.pose.position[1]``, each with ``bounds``); the
  hand's configuration follows by inverse kinematics;
* ``simulate`` -- a closed-loop run of a named controller along a named trajectory
  (:mod:`gforce.spec.simulation`);
* ``chow``, ``rolling_plan`` -- the Chow test (Alg. 4.2) and rolling motions (Alg.
  4.3) of the object rolling on the ``rolling`` section's surface
  (:mod:`gforce.spec.rolling`).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from .rolling import ChowAnalysis, RollingPlanAnalysis
from .simulation import SimulationSpec
from .tasks import WrenchTrajectory
from .types import NonNegative, Positive, Spec, model_validator

__all__ = ["ForceClosureAnalysis", "AllocateAnalysis", "EpsilonOptions", "QualityAnalysis",
           "PlanParameter", "PlanGraspAnalysis", "SimulateAnalysis", "Analysis",
           "ANALYSIS_TYPES"]

Limit = float | list[float]


class ForceClosureAnalysis(Spec):
    """Force closure (Cor. 3.1): margin, or a certificate."""

    type: Literal["force_closure"]
    name: str | None = None
    tol: Positive = 1e-7


class AllocateAnalysis(Spec):
    """Force allocation along a wrench trajectory, built once, solved per tick."""

    type: Literal["allocate"]
    name: str | None = None
    wrench: WrenchTrajectory
    objective: Literal["min_norm", "track", "max_margin", "min_max_normal"] = "track"
    backend: Literal["clarabel", "cvxpy", "qp", "codegen"] = "clarabel"
    squeeze: Limit | None = Field(None, description="desired internal force: N along every "
                                  "inward normal, or (n,) in contact coordinates")
    weights: Limit | None = None
    f_min: Limit | None = None
    f_max: Limit | None = None
    tau_min: Limit | None = None
    tau_max: Limit | None = None
    safety: Annotated[float, Field(gt=0, le=1)] = 1.0
    margin: NonNegative = 0.0
    budget: Positive | None = None
    edges: Annotated[int, Field(ge=3)] | None = None
    regularization: NonNegative = 0.0


class EpsilonOptions(Spec):
    """Options of the epsilon metric (Ferrari-Canny)."""

    norm: Literal["L1", "Linf"] = "L1"
    method: Literal["exact", "pyramid"] = "exact"
    edges: Annotated[int, Field(ge=3)] = 8
    torque_scale: Positive = 1.0
    rtol: Annotated[float, Field(gt=0, lt=1)] = 1e-3


class QualityAnalysis(Spec):
    """Grasp quality for the named task ellipsoids."""

    type: Literal["quality"]
    name: str | None = None
    wrench_task: str | None = None
    twist_task: str | None = None
    gamma: Annotated[float, Field(ge=0, le=1)] = 0.5
    with_cones: bool = False
    rtol: Annotated[float, Field(gt=0, lt=1)] = 1e-2
    measures: Annotated[list[Literal["mu_t", "mu_w", "pm", "epsilon"]], Field(min_length=1)] = \
        Field(default_factory=lambda: ["mu_t", "mu_w", "pm", "epsilon"])
    epsilon: EpsilonOptions = Field(default_factory=EpsilonOptions)

    @model_validator(mode="after")
    def _tasks(self) -> QualityAnalysis:
        need_w = any(m in self.measures for m in ("mu_w", "pm"))
        need_t = any(m in self.measures for m in ("mu_t", "pm"))
        if need_w and self.wrench_task is None:
            raise ValueError("mu_w and pm need a wrench_task (a name from tasks)")
        if need_t and self.twist_task is None:
            raise ValueError("mu_t and pm need a twist_task (a name from tasks)")
        return self


class PlanParameter(Spec):
    """One planning parameter: a numeric field of the file (dotted ``path``) and its
    ``bounds`` ``[lower, upper]``."""

    path: str = Field(min_length=1)
    bounds: Annotated[list[float], Field(min_length=2, max_length=2)]
    name: str | None = None

    @model_validator(mode="after")
    def _order(self) -> PlanParameter:
        if not self.bounds[0] < self.bounds[1]:
            raise ValueError(f"bounds must be [lower, upper] with lower < upper, got "
                             f"{self.bounds}")
        return self


class PlanGraspAnalysis(Spec):
    """Algorithm 4.1 over the grasps of this file with ``parameters`` varied."""

    type: Literal["plan_grasp"]
    name: str | None = None
    parameters: Annotated[list[PlanParameter], Field(min_length=1, max_length=4)]
    wrench_task: str
    twist_task: str
    gamma: Annotated[float, Field(ge=0, le=1)] = 0.5
    objective: Literal["pm", "mu_t", "mu_w"] = "pm"
    n_sweep: Annotated[int, Field(ge=2, le=2001)] = 101
    refine: bool = True
    with_cones: bool = False
    rtol: Annotated[float, Field(gt=0, lt=1)] = 1e-2


class SimulateAnalysis(Spec):
    """A closed-loop simulation (§5.3.3): the named ``trajectory`` and ``controller``,
    run with ``simulation`` (default: the file's ``simulation`` section)."""

    type: Literal["simulate"]
    name: str | None = None
    trajectory: str
    controller: str
    simulation: SimulationSpec | None = None


Analysis = Annotated[
    ForceClosureAnalysis | AllocateAnalysis | QualityAnalysis | PlanGraspAnalysis
    | SimulateAnalysis | ChowAnalysis | RollingPlanAnalysis,
    Field(discriminator="type"),
]

#: the ``type`` names the schema knows
ANALYSIS_TYPES = ("force_closure", "allocate", "quality", "plan_grasp", "simulate", "chow",
                  "rolling_plan")
