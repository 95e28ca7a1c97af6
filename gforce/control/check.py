"""Before a run: is the grasp stable and manipulable all along the trajectory?

:func:`check_trajectory` walks a trajectory at sample times, follows the
fingers by inverse kinematics (each sample starting from the last), and
checks what the coordinated laws assume (Assumption 5.2 and the theorems'
hypotheses), reporting the **first** failure with its time and condition as
a :class:`~gforce.control.errors.GraspConditionError`:

``"orientation"``
    the desired orientation meets the parametrisation's singularity
    (roll-pitch-yaw: pitch ``+-pi/2``, ``U(phi)`` of eq. 5.1 singular);
``"stable"``
    ``G`` is not onto (Prop. 3.2(1)), checked once (``G`` is constant);
``"reachable"``
    a finger cannot put its contact point on the object's;
``"manipulable"``
    ``R(J_h)`` does not contain ``R(G^T)`` (Prop. 3.2(2));
``"J_h"``
    a finger's block of ``J_h`` is singular (its normalised determinant,
    :func:`~gforce.control.dynamics.jacobian_measure`, below ``singular_tol``)
    -- the law would divide by it;
``"force"`` (with ``forces=True``)
    the wrench the desired motion needs, ``M_o V'_d + C_o + N_o``, cannot be
    produced inside the friction cones with the given margin, safety factor
    and torque limits (the allocator's certificate is attached as ``__cause__``).

On success it returns a :class:`TrajectoryCheck` with the sampled
configurations and the worst margins met.

>>> from gforce.control import HandObjectSystem, thesis_circle
>>> sys = HandObjectSystem.two_finger_planar()
>>> rep = check_trajectory(sys, thesis_circle(0.2, 1.2, 0.2), 6.3, samples=64)
>>> rep.ok, rep.q.shape, bool(rep.min_jacobian_measure > 0.1)
(True, (64, 4), True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InfeasibleWrench, ValidationError
from .dynamics import jacobian_measure, object_bias
from .errors import GraspConditionError, OrientationSingularity
from .orientation import parametrisation
from .system import HandObjectSystem
from .trajectory import Trajectory

__all__ = ["check_trajectory", "TrajectoryCheck"]


@dataclass(frozen=True)
class TrajectoryCheck:
    """What :func:`check_trajectory` found along a trajectory that passed.

    Attributes
    ----------
    times:
        (N,) sample times, s.
    q:
        (N, m) the fingers' configurations (inverse kinematics), rad.
    jacobian_measure:
        (N,) the smallest finger-block normalised determinant of ``J_h`` at each sample.
    min_jacobian_measure:
        Its minimum over the samples.
    cone_margin:
        (N,) the smallest cone margin (N) of the allocated forces at each sample
        (``forces=True``), else None.
    ok:
        True (a failing trajectory raises instead).
    """

    times: np.ndarray
    q: np.ndarray
    jacobian_measure: np.ndarray
    min_jacobian_measure: float
    cone_margin: np.ndarray | None
    ok: bool = True


def check_trajectory(system: HandObjectSystem, trajectory: Trajectory, t_final: float, *,
                     samples: int = 200, law: str = "thm5.1", orientation: str = "rpy",
                     q0: Any = None, singular_tol: float = 1e-6, forces: bool = False,
                     squeeze: float = 0.0, margin: float = 0.0, safety: float = 1.0,
                     torque_limit: float | None = None, f_max: float | None = None,
                     backend: str | None = None) -> TrajectoryCheck:
    """Check the grasp along ``trajectory`` on ``[0, t_final]`` (s) at ``samples`` times.

    ``law`` (``"thm5.1"``: finger blocks of ``J_h`` square and invertible;
    ``"thm5.2"``: onto) and ``orientation`` as for
    :class:`~gforce.control.coordinated.CoordinatedController`; ``q0`` (m,) the
    configuration at ``t = 0`` (default: inverse kinematics from the system's
    ``q_nominal``).  ``forces=True`` also allocates, at each sample, the wrench
    of the desired motion (objective ``track`` with the desired ``squeeze``
    along the normals, ``margin``, ``safety``, ``torque_limit`` (N m) on the
    torques that hold it, ``f_max`` (N) on the normal forces, ``backend``).
    The orientation is checked over all samples first (it does not depend on
    the hand); then, sample by sample, the other conditions.  Raises
    :class:`~gforce.control.errors.GraspConditionError` at the first failure.
    """
    if not isinstance(system, HandObjectSystem):
        raise ValidationError("system", f"expected a HandObjectSystem, got "
                              f"{type(system).__name__}", value=system)
    if not isinstance(trajectory, Trajectory) or trajectory.planar != system.planar:
        raise ValidationError("trajectory", "expected a Trajectory matching the system "
                              "(planar or spatial)", value=trajectory)
    if not (math.isfinite(t_final) and t_final >= 0):
        raise ValidationError("t_final", f"must be finite and >= 0 s, got {t_final!r}",
                              value=t_final)
    if not (isinstance(samples, int) and samples >= 2):
        raise ValidationError("samples", f"need an integer >= 2, got {samples!r}", value=samples)
    if law not in ("thm5.1", "thm5.2"):
        raise ValidationError("law", f"unknown law {law!r}; known: thm5.1, thm5.2", value=law)
    param = parametrisation(orientation, system.planar)
    times = np.linspace(0.0, float(t_final), samples)
    g0 = system.grasp()
    if not g0.is_stable():
        raise GraspConditionError("trajectory", "G is not onto: the grasp is not stable "
                                  "(Prop. 3.2(1)); no contact force can balance every wrench",
                                  t=0.0, condition="stable")
    from .dynamics import HandObjectDynamics

    dyn = HandObjectDynamics(system)
    square = law == "thm5.1"
    alloc = None
    if forces:
        from ..forces import DEFAULT_BACKEND, ForceAllocator, ForceProblem

        lim = None if torque_limit is None else float(torque_limit)
        problem = ForceProblem.from_grasp(g0, "track", squeeze=squeeze, margin=margin,
                                          safety=safety, tau_min=None if lim is None else -lim,
                                          tau_max=lim, f_max=f_max, range_constraint=False)
        alloc = ForceAllocator(problem, backend or DEFAULT_BACKEND)
    q_prev = None if q0 is None else np.asarray(q0, dtype=float)
    Q = np.zeros((samples, system.m))
    measure = np.zeros(samples)
    margins = np.zeros(samples) if forces else None
    refs = [trajectory.at(float(t)) for t in times]
    for t, ref in zip(times, refs, strict=True):
        try:
            param.check_pose(ref.pose, float(t), "trajectory")
        except OrientationSingularity as exc:
            raise GraspConditionError("trajectory", str(exc), t=float(t),
                                      condition="orientation", value=exc.value) from None
    for s, t in enumerate(times):
        ref = refs[s]
        try:
            q = system.inverse_kinematics(ref.pose, q_prev)
        except ValidationError as exc:
            raise GraspConditionError("trajectory", f"t = {t:.6g} s: {exc}", t=float(t),
                                      condition="reachable", index=exc.index,
                                      value=exc.value) from None
        grasp = system.grasp(q, ref.pose)
        if not grasp.is_manipulable():
            raise GraspConditionError("trajectory", f"t = {t:.6g} s: the grasp is not "
                                      f"manipulable (R(J_h) does not contain R(G^T), Prop. "
                                      f"3.2(2))", t=float(t), condition="manipulable")
        J = grasp.J_h
        worst = math.inf
        for i in range(system.k):
            B = J[dyn.finger_rows[i], dyn.finger_cols[i]]
            if square and B.shape[0] != B.shape[1]:
                raise GraspConditionError("trajectory", f"finger {i} has {B.shape[1]} joints "
                                          f"for {B.shape[0]} contact-force components: "
                                          f"Theorem 5.1 needs J_h square (use thm5.2)",
                                          t=float(t), condition="J_h", index=i,
                                          value=B.shape)
            r = float(jacobian_measure(B))
            if not r >= singular_tol:
                raise GraspConditionError("trajectory", f"t = {t:.6g} s: finger {i}'s block "
                                          f"of J_h is singular (normalised determinant {r:.3g} < "
                                          f"{singular_tol:g})", t=float(t), condition="J_h",
                                          index=i, value=r)
            worst = min(worst, r)
        measure[s] = worst
        if alloc is not None:
            obj = system.obj
            w = dyn.M_o @ ref.accel + object_bias(obj.mass, obj.inertia, ref.twist,
                                                  ref.pose[:3, :3], system.gravity,
                                                  system.planar)
            try:
                sol = alloc.solve(grasp.G, w, J)
            except InfeasibleWrench as exc:
                cert = None if exc.certificate is None else np.round(exc.certificate, 6).tolist()
                raise GraspConditionError(
                    "trajectory", f"t = {t:.6g} s: the wrench {np.round(w, 6).tolist()} the "
                    f"trajectory needs cannot be resisted inside the friction cones (margin "
                    f"{margin:g} N, safety {safety:g}); certificate {cert}",
                    t=float(t), condition="force", value=w) from exc
            margins[s] = sol.min_margin
        Q[s] = q
        q_prev = q
    return TrajectoryCheck(times, Q, measure, float(measure.min()), margins)
