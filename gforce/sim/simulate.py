"""``simulate``: the closed loop of a controller and the plant (thesis §5.3.3).

The plant (:class:`~gforce.sim.plant.Plant`) is integrated with a fixed step
``dt`` (RKMK on SE(3), :mod:`gforce.sim.integrator`) by a
:class:`~gforce.sim.stepper.Stepper` -- in the compiled plant kernel
(:mod:`gforce.sim.kernel`) when there is a C compiler, one C call per step on
preallocated buffers, else with NumPy; the controller runs at
its own period ``control_dt`` (a multiple of ``dt``) and its torques are held
in between (zero-order hold).  Each tick the controller gets the measured
state -- the true state, or a noisy copy (:class:`~gforce.sim.noise.MeasurementNoise`)
-- including the contact forces a fingertip sensor would read (the plant's
constraint forces under the torques held until then).  The torques are
checked (finite), optionally saturated, and applied.

Every integration step the contact forces the fixed contacts need are checked
against the friction cones (:mod:`gforce.sim.events`); a contact leaving its
cone or needing a negative normal force is a slip event, and
``stop_on_slip=True`` ends the run there.  The run never blows up silently: a
non-finite state or torque raises :class:`~gforce.sim.errors.SimulationDiverged`
saying when, dependent constraints raise
:class:`~gforce.sim.errors.SingularConstraints` with the time, and an
allocation the controller reports infeasible ends the run with status
``"infeasible"`` and the certificate in ``result.failure`` (a controller with
the ``"saturate"`` policy goes on, and the tick is logged in
``result.allocation_events``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .._validate import as_array, as_bool, as_real, as_vector
from ..errors import InfeasibleWrench, ValidationError
from .errors import SimulationDiverged
from .events import AllocationEvent, SlipDetector
from .integrator import METHODS
from .noise import MeasurementNoise
from .plant import Plant
from .result import SimResult, tracking_errors
from .rolling import RollingPlant, RollingStepper
from .stepper import Stepper

__all__ = ["simulate", "control_periods"]


def control_periods(t_final: float, dt: float, control_dt: float | None) -> tuple[int, int]:
    """``(ticks, substeps)``: the number of control periods in ``t_final`` and the
    integration steps per period.  ``control_dt`` must be a whole multiple of ``dt``
    and ``t_final`` a whole multiple of ``control_dt`` (within 1e-9 relative).

    >>> control_periods(1.0, 1e-4, 1e-3)
    (1000, 10)
    """
    for name, v in (("t_final", t_final), ("dt", dt)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValidationError(name, f"must be a finite number > 0 s, got {v!r}", value=v)
    cdt = dt if control_dt is None else control_dt
    if not (isinstance(cdt, (int, float)) and math.isfinite(cdt) and cdt > 0):
        raise ValidationError("control_dt", f"must be a finite number > 0 s, got {cdt!r}",
                              value=cdt)
    if not (math.isfinite(cdt / dt) and math.isfinite(t_final / cdt)):
        raise ValidationError("control_dt", f"the periods overflow: t_final {t_final!r}, "
                              f"control_dt {cdt!r}, dt {dt!r}", value=cdt)
    sub = round(cdt / dt)
    if sub < 1 or abs(sub * dt - cdt) > 1e-9 * cdt:
        raise ValidationError("control_dt", f"must be a whole multiple of dt = {dt:g} s, got "
                              f"{cdt:g} s", value=cdt)
    ticks = round(t_final / cdt)
    if ticks < 1 or abs(ticks * cdt - t_final) > 1e-9 * t_final:
        raise ValidationError("t_final", f"must be a whole multiple of the control period "
                              f"{cdt:g} s, got {t_final:g} s", value=t_final)
    return ticks, sub


#: The most control periods one run records (its arrays are allocated up front).
MAX_TICKS = 10_000_000


def _check_arguments(system: Any, controller: Any, trajectory: Any, state0: Any,
                     disturbance: Any, noise: Any) -> None:
    """The objects :func:`simulate` takes, by type (a gforce error, never a crash)."""
    from ..control.state import HandObjectState
    from ..control.system import HandObjectSystem
    from ..control.trajectory import Trajectory

    if not isinstance(system, HandObjectSystem):
        raise ValidationError("system", f"expected a HandObjectSystem, got "
                              f"{type(system).__name__}", value=system)
    if not callable(controller):
        raise ValidationError("controller", f"expected a controller (t, state) -> tau, got "
                              f"{type(controller).__name__}", value=controller)
    if trajectory is not None and not (isinstance(trajectory, Trajectory)
                                       or callable(getattr(trajectory, "at", None))):
        raise ValidationError("trajectory", f"expected a Trajectory (.at(t)) or None, got "
                              f"{type(trajectory).__name__}", value=trajectory)
    if state0 is not None and not isinstance(state0, HandObjectState):
        raise ValidationError("state0", f"expected a HandObjectState or None, got "
                              f"{type(state0).__name__}", value=state0)
    if disturbance is not None and not callable(disturbance):
        raise ValidationError("disturbance", "expected a callable t -> w or None",
                              value=disturbance)
    if noise is not None and not isinstance(noise, MeasurementNoise):
        raise ValidationError("noise", f"expected a MeasurementNoise or None, got "
                              f"{type(noise).__name__}", value=noise)


def _limits(torque_limit: Any, m: int) -> np.ndarray | None:
    if torque_limit is None:
        return None
    lim = np.broadcast_to(as_array(torque_limit, "torque_limit"), (m,)).copy() \
        if np.ndim(torque_limit) == 0 else as_vector(torque_limit, "torque_limit", m)
    bad = np.flatnonzero(~(lim > 0))
    if bad.size:
        raise ValidationError("torque_limit", f"must be > 0 N m, got {lim[bad[0]]}",
                              index=int(bad[0]), value=float(lim[bad[0]]))
    return lim


def _torques(out: Any, m: int, lim: np.ndarray | None, t: float) -> np.ndarray:
    """The controller's output as checked torques (m,), clipped to ``lim``."""
    try:
        tau = np.asarray(out, dtype=float)
    except (TypeError, ValueError):
        tau = np.full(m, np.nan)
    if tau.shape != (m,) or not np.isfinite(tau).all():
        raise SimulationDiverged(f"the controller returned torques {np.ravel(tau)[:8]} "
                                 f"(expected {m} finite values)", t=t)
    return tau if lim is None else np.clip(tau, -lim, lim)


def _record_forces(j: int, stepper: Stepper, tick: Any, X: np.ndarray, XC: np.ndarray,
                   MARG: np.ndarray, RES: np.ndarray, EN: np.ndarray, detector: SlipDetector,
                   record_energy: bool) -> None:
    """Row j's contact forces, margins, residual and energy (just evaluated by the stepper)."""
    x = stepper.x
    X[j] = x
    MARG[j] = detector.margins(x)
    RES[j] = stepper.residual
    if record_energy:
        EN[j] = stepper.energy
    if tick is not None and tick.x is not None:
        XC[j] = tick.x


def simulate(
    system: Any,
    controller: Callable[[float, Any], np.ndarray],
    trajectory: Any,
    t_final: float,
    dt: float,
    *,
    control_dt: float | None = None,
    state0: Any = None,
    disturbance: Callable[[float], np.ndarray] | None = None,
    noise: MeasurementNoise | None = None,
    torque_limit: Any = None,
    stop_on_slip: bool = False,
    slip_tol: float = 1e-9,
    method: str = "rk4",
    drift_omega: float = 50.0,
    measure_forces: bool = True,
    record_energy: bool = True,
    check: bool = True,
    compiled: bool | None = None,
) -> SimResult:
    """Simulate ``controller`` on ``system`` for ``t_final`` s; returns a :class:`SimResult`.

    Parameters
    ----------
    system:
        A ``gforce.control.HandObjectSystem`` (hand with link inertias, object
        with mass and inertia, fixed point contacts with friction, gravity).
    controller:
        ``tau = controller(t, state)`` (m,) N m for a
        :class:`gforce.control.state.HandObjectState`; if it has ``.last`` (a
        :class:`~gforce.control.state.ControlTick`) its errors, asked-for
        contact forces and timing are recorded; ``.reset()`` is called first.
    trajectory:
        The object's desired motion (``.at(t) -> (pose (4, 4), twist, accel)``);
        only its pose is recorded here (the controller holds its own).  None
        for open-loop runs (the desired pose is then the initial one).
    t_final, dt:
        Run length and integration step, s.
    control_dt:
        Controller period, a multiple of ``dt`` (default ``dt``).
    state0:
        Initial state (``q``, ``dq``, ``pose``, ``twist``; default
        ``system.initial_state()``).  Its ``dq`` must keep the contacts.
    disturbance:
        ``w(t)`` (d,) external wrench on the object, palm axes, about its
        centre of mass (:class:`~gforce.sim.disturbance.WrenchPulse`).
    noise:
        :class:`~gforce.sim.noise.MeasurementNoise` on what the controller sees.
    torque_limit:
        Scalar or (m,) N m: applied torques are clipped to ``[-limit, limit]``.
    stop_on_slip:
        End the run (status ``"slip"``) at the first slip or separation.
    slip_tol:
        N, tolerance of the cone test.
    method:
        ``"rk4"`` (default), ``"midpoint"`` or ``"euler"``.
    drift_omega:
        Baumgarte rate of the constraint stabilisation, 1/s.
    measure_forces:
        Pass the contact forces to the controller (``state.contact_forces``).
    record_energy:
        Record the mechanical energy each tick.
    check:
        Before the run, check with :func:`gforce.control.check_trajectory` that
        the grasp stays stable and manipulable (for the controller's ``law``
        and orientation parametrisation) along ``trajectory`` from ``state0``;
        a failure raises its :class:`~gforce.control.errors.GraspConditionError`
        with the first failing time and condition, before anything is simulated.
    compiled:
        The plant's dynamics in the compiled kernel (:mod:`gforce.sim.kernel`):
        None (default) when a C compiler is available, True required, False
        the NumPy path (see :class:`~gforce.sim.plant.Plant`).
    """
    _check_arguments(system, controller, trajectory, state0, disturbance, noise)
    slip_tol = as_real(slip_tol, "slip_tol", lo=0.0)
    drift_omega = as_real(drift_omega, "drift_omega", lo=0.0)
    stop_on_slip, measure_forces, record_energy, check = (
        as_bool(v, name) for v, name in ((stop_on_slip, "stop_on_slip"),
                                         (measure_forces, "measure_forces"),
                                         (record_energy, "record_energy"), (check, "check")))
    if not isinstance(method, str) or method not in METHODS:
        raise ValidationError("method", f"unknown integration method {method!r}; known: "
                              f"{', '.join(METHODS)}", value=method)
    ticks, sub = control_periods(t_final, dt, control_dt)
    if ticks > MAX_TICKS:
        raise ValidationError("t_final", f"{ticks} control periods exceed the {MAX_TICKS} a "
                              f"run records (t_final / control_dt too large)", value=t_final)
    cdt = dt * sub
    s0 = system.initial_state() if state0 is None else state0
    rolling = any(getattr(system, "rolling", ()))
    if rolling:                     # contact coordinates as extra states (NumPy path)
        plant = RollingPlant.from_system(system, s0, drift_omega=drift_omega,
                                         compiled=False if compiled is None else compiled)
        s = plant.state(s0.q, s0.dq, s0.pose, s0.twist, s0.contact_coords)
    else:
        plant = Plant.from_system(system, s0, drift_omega=drift_omega, compiled=compiled)
        s = plant.state(s0.q, s0.dq, s0.pose, s0.twist)
    res0 = plant.constraint_residual(s)
    if res0[0] > 1e-6 or res0[1] > 1e-6 * (1.0 + float(np.abs(s.V).max())):
        raise ValidationError("state0", f"the initial state breaks the contacts (position "
                              f"residual {res0[0]:.3g} m, velocity residual {res0[1]:.3g} m/s)",
                              value=res0)
    lim = _limits(torque_limit, plant.m)
    if check and trajectory is not None:
        from ..control.check import check_trajectory
        from ..control.trajectory import Trajectory

        if isinstance(trajectory, Trajectory) and rolling:
            from ..control.rolling import check_rolling_trajectory

            check_rolling_trajectory(system, trajectory, t_final,
                                     orientation=getattr(controller, "param", "rpy"),
                                     state0=s0, delta=getattr(controller, "delta", None))
        elif isinstance(trajectory, Trajectory):
            check_trajectory(system, trajectory, t_final, law=getattr(controller, "law", "thm5.1"),
                             orientation=getattr(controller, "param", "rpy"), q0=s.q)
    if noise is not None:
        noise.reset()
    if hasattr(controller, "reset"):
        controller.reset()

    m, d, n, k = plant.m, plant.d, plant.n, plant.k
    rows = ticks + 1
    T = np.full(rows, np.nan)
    Q, DQ, TAU = (np.full((rows, m), np.nan) for _ in range(3))
    POSE, POSE_D = np.full((rows, 4, 4), np.nan), np.full((rows, 4, 4), np.nan)
    TW, EP, EV = (np.full((rows, d), np.nan) for _ in range(3))
    EF, X, XC = (np.full((rows, n), np.nan) for _ in range(3))
    MARG = np.full((rows, k), np.nan)
    CT = np.full(rows, np.nan)
    RES = np.full((rows, 2), np.nan)
    EN = np.full(rows, np.nan)
    COORDS = np.full((rows, k, 5), np.nan) if rolling else None
    CHARTS: list = []
    detector = SlipDetector(plant.grasp.cones, plant.grasp.offsets, slip_tol)
    alloc_events: list[AllocationEvent] = []
    status, failure = "completed", None
    g_init = s.g.copy()
    stepper = RollingStepper(plant, s, method, dt, disturbance) if rolling \
        else Stepper(plant, s, method, dt, disturbance)
    clock = time.perf_counter
    from ..control.state import HandObjectState

    wall0 = clock()
    # the fingertip sensors read the forces of the period before (zero torque at t = 0)
    x_meas = None
    if measure_forces:
        stepper.evaluate(0.0)
        x_meas = stepper.x.copy()
    last_row = -1
    for j in range(rows):
        t = j * cdt
        coords = stepper.coords if rolling else None
        meas = HandObjectState(q=stepper.q.copy(), dq=stepper.dq.copy(), pose=stepper.g.copy(),
                               twist=stepper.V.copy(), t=t, contact_coords=coords,
                               contact_forces=x_meas)
        if noise is not None:
            meas = noise.sample(meas)
        c0 = clock()
        try:
            out = controller(t, meas)
        except InfeasibleWrench as e:
            failure = AllocationEvent.from_error(t, "infeasible", e)
            alloc_events.append(failure)
            status = "infeasible"
            break
        c1 = clock()
        tau = _torques(out, m, lim, t)
        stepper.set_torques(tau)
        tick = getattr(controller, "last", None)
        if tick is not None and getattr(tick, "saturated", False):
            alloc_events.append(AllocationEvent.from_error(t, "saturated", tick.infeasible))

        # the row of tick j: the state now, the contact forces under the torques just applied
        T[j], Q[j], DQ[j], TAU[j] = t, stepper.q, stepper.dq, tau
        POSE[j], TW[j] = stepper.g, stepper.V
        if COORDS is not None:
            COORDS[j] = stepper.state().eta
            CHARTS.append(stepper.state().charts)
        gd = g_init if trajectory is None else np.asarray(trajectory.at(t)[0], dtype=float)
        POSE_D[j] = gd
        CT[j] = tick.wall_time if tick is not None else (c1 - c0)
        if tick is not None:
            EP[j], EV[j] = tick.e_p, tick.e_v
            if tick.e_f is not None:
                EF[j] = tick.e_f
        last_row = j
        stop = False
        for i in range(sub if j < ticks else 0):
            ts = t + i * dt
            stepper.advance(ts)
            if i == 0:
                _record_forces(j, stepper, tick, X, XC, MARG, RES, EN, detector,
                               record_energy)
            if detector.observe(ts, stepper.x, dt, MARG[j] if i == 0 else None) \
                    and stop_on_slip:
                stop = True
                break
        if j == ticks:
            stepper.evaluate(t)
            _record_forces(j, stepper, tick, X, XC, MARG, RES, EN, detector,
                           record_energy)
        if measure_forces:
            x_meas = X[j].copy()
        if stop:
            status = "slip"
            break

    wall = time.perf_counter() - wall0
    r = last_row + 1
    config = {"t_final": t_final, "dt": dt, "control_dt": cdt, "method": method,
              "drift_omega": drift_omega, "stop_on_slip": stop_on_slip, "slip_tol": slip_tol,
              "torque_limit": None if lim is None else lim.tolist(),
              "disturbance": disturbance is not None, "noise": noise is not None,
              "compiled": plant.compiled, "rolling": rolling,
              "controller": type(controller).__name__}
    if rolling:
        config["chart_switches"] = [[float(a), int(b)] for a, b in stepper.switches]
    fint = _internal_errors(plant, X[:r] - XC[:r], COORDS, CHARTS, s)
    return SimResult(
        planar=plant.planar, t=T[:r], q=Q[:r], dq=DQ[:r], pose=POSE[:r], twist=TW[:r],
        pose_desired=POSE_D[:r], error=tracking_errors(POSE[:r], POSE_D[:r], plant.planar),
        e_p=EP[:r], e_v=EV[:r], e_f=EF[:r], x=X[:r], x_cmd=XC[:r],
        internal_force_error=fint, margins=MARG[:r], tau=TAU[:r],
        controller_time=CT[:r], residual=RES[:r], energy=EN[:r], slips=list(detector.events),
        allocation_events=alloc_events, status=status, failure=failure,
        slip_time=detector.unsafe_time.copy(), wall_time=wall, config=config,
        contact_coords=None if COORDS is None else COORDS[:r],
        contact_charts=tuple(CHARTS[:r]) if rolling else None)


def _internal_errors(plant: Plant, dx: np.ndarray, coords: np.ndarray | None, charts: list,
                     s0: Any) -> np.ndarray:
    """The internal part (projection on ``eta(G)``) of each row of ``dx`` (N, n): ``G``
    fixed, or for rolling contacts at each row's contact coordinates."""
    if coords is None:
        Nint = plant.grasp.internal_force_basis()
        return dx @ (Nint @ Nint.T).T
    out = np.full_like(dx, np.nan)
    st = s0.copy()
    for j in range(dx.shape[0]):
        if not np.all(np.isfinite(dx[j])):
            continue
        st.eta, st.charts = coords[j], charts[j]
        G = plant.grip_jacobian(st)
        out[j] = dx[j] - G.T @ np.linalg.solve(G @ G.T, G @ dx[j])
    return out
