"""The plant's state advanced in place, one integration step at a time.

A :class:`Stepper` owns the state of one run, ``(q, dq, g, V)``, and the
torques held on it.  Each :meth:`~Stepper.advance` evaluates the dynamics at
the current state -- the contact forces ``x``, the constraint residual and the
mechanical energy there, which the simulator records -- and then takes one
RKMK step of ``dt`` (:mod:`gforce.sim.integrator`).  With a compiled plant
(:attr:`gforce.sim.plant.Plant.compiled`) both happen in one call of the C
kernel (:mod:`gforce.sim.kernel`) on preallocated buffers; otherwise the same
steps run through :meth:`~gforce.sim.plant.Plant.accelerations` and
:func:`~gforce.sim.integrator.rkmk_step`.  Both paths raise
:class:`~gforce.sim.errors.SingularConstraints` or
:class:`~gforce.sim.errors.SimulationDiverged` with the time of the step.

External wrenches (``disturbance(t)``, palm axes, about the centre of mass)
are evaluated at each Runge-Kutta stage time and turned into the body frame
at that stage's pose.

>>> import numpy as np
>>> from gforce.control import HandObjectSystem
>>> from gforce.sim.plant import Plant
>>> system = HandObjectSystem.two_finger_planar()
>>> plant = Plant.from_system(system)
>>> st = Stepper(plant, plant.state(system.initial_state().q), "rk4", 1e-3)
>>> st.advance(0.0)                       # no torques: hand and block fall
>>> bool(st.V[1] < 0.0), st.residual.shape
(True, (2,))
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .disturbance import to_body_wrench
from .errors import SimulationDiverged, SingularConstraints
from .integrator import METHODS, rkmk_step
from .kernel import PlantKernel
from .plant import Accelerations, Plant, PlantState, raise_status

__all__ = ["Stepper"]


class Stepper:
    """One run's plant state, advanced in place by fixed steps.

    Parameters
    ----------
    plant:
        The :class:`~gforce.sim.plant.Plant`.
    state:
        The initial :class:`~gforce.sim.plant.PlantState` (copied).
    method:
        A key of :data:`gforce.sim.integrator.METHODS`.
    dt:
        The step, s.
    disturbance:
        ``w(t)`` (d,) external wrench on the object (palm axes, N, N m), or None.

    After :meth:`evaluate` or :meth:`advance`: :attr:`x` (n,) the contact
    forces (contact frames, N), :attr:`residual` (2,) ``(max |p_f - p_o|,
    max |v_f - v_o|)`` (m, m/s) and :attr:`energy` (J) at the state *before*
    the step.  :attr:`q`, :attr:`dq` (m,), :attr:`g` (4, 4), :attr:`V` (d,) are
    the current state (views: read, do not write; :meth:`state` copies).
    """

    def __init__(self, plant: Plant, state: PlantState, method: str, dt: float,
                 disturbance: Callable[[float], np.ndarray] | None = None) -> None:
        self.plant = plant
        self.method = method
        self.dt = float(dt)
        self.disturbance = disturbance
        self._c = METHODS[method][2]
        # buffers of its own (the plant's kernel serves Plant.accelerations)
        self._kr = kr = None if plant.kernel is None else PlantKernel(plant, plant.kernel.lib)
        if kr is not None:
            kr.q[:], kr.dq[:], kr.g[:], kr.V[:] = state.q, state.dq, state.g, state.V
            kr.tau[:] = 0.0
            self.tau = kr.tau
            self.x = kr.x
            self.residual = kr.aux[:2]
            self._aux = kr.aux
            kr.tableau(method, self.dt)
        else:
            self._s = state.copy()
            self.tau = np.zeros(plant.m)
            self.x = np.zeros(plant.n)
            self.residual = np.zeros(2)
            self._energy = 0.0

    # -- state ---------------------------------------------------------------------
    @property
    def q(self) -> np.ndarray:
        """(m,) joints, rad."""
        return self._kr.q if self._kr is not None else self._s.q

    @property
    def dq(self) -> np.ndarray:
        """(m,) joint rates, rad/s."""
        return self._kr.dq if self._kr is not None else self._s.dq

    @property
    def g(self) -> np.ndarray:
        """(4, 4) the object pose ``g_po``."""
        return self._kr.g if self._kr is not None else self._s.g

    @property
    def V(self) -> np.ndarray:
        """(d,) the object's body twist."""
        return self._kr.V if self._kr is not None else self._s.V

    @property
    def energy(self) -> float:
        """Mechanical energy (kinetic + gravitational, J) at the last evaluated state."""
        if self._kr is not None:
            return float(self._aux[2] + self._aux[3])
        return self._energy

    def state(self) -> PlantState:
        """A copy of the current state."""
        return PlantState(self.q.copy(), self.dq.copy(), self.g.copy(), self.V.copy())

    def set_torques(self, tau: np.ndarray) -> None:
        """Hold the joint torques ``tau`` (m,) N m from now on."""
        self.tau[:] = tau

    # -- stepping -----------------------------------------------------------------------
    def _wrench(self, t: float) -> np.ndarray:
        w = np.asarray(self.disturbance(t), dtype=float)    # type: ignore[misc]
        d = self.plant.d
        if w.shape != (d,) or not np.all(np.isfinite(w)):
            raise SimulationDiverged(f"the disturbance returned {np.ravel(w).tolist()[:8]} "
                                     f"(expected a finite ({d},) wrench)", t=t)
        return w

    def evaluate(self, t: float) -> Accelerations | None:
        """Contact forces, residual and energy at the current state (time ``t``, s).

        Returns the :class:`~gforce.sim.plant.Accelerations` on the NumPy path
        (None with the kernel, whose outputs are in its buffers)."""
        kr = self._kr
        if kr is not None:
            has_w = self.disturbance is not None
            if has_w:
                kr.wrench[0] = self._wrench(t)
            status = kr.evaluate(has_w)
            if status:
                raise_status(status, kr.q, t)
            return None
        acc = self._dynamics(t, self._s)
        self.x[:] = acc.x
        self.residual[:] = self.plant.constraint_residual(self._s)
        self._energy = self.plant.energy(self._s)
        return acc

    def advance(self, t: float) -> None:
        """Evaluate at the current state (time ``t``, s), then step to ``t + dt``."""
        kr = self._kr
        if kr is not None:
            has_w = self.disturbance is not None
            if has_w:
                prev = None
                for i, c in enumerate(self._c):
                    if c != prev:
                        w = self._wrench(t + c * self.dt)
                        prev = c
                    kr.wrench[i] = w
            status = kr.step(self.method, self.dt, has_w)
            if status:
                raise_status(status, kr.q, t)
            return
        acc = self.evaluate(t)
        s = self._s
        with np.errstate(all="ignore"):
            y = rkmk_step(self._rhs, t, (s.q, s.dq, s.g, s.V), self.dt, self.method,
                          k1=(s.dq, acc.ddq, s.V, acc.dV))          # type: ignore[union-attr]
        self._s = PlantState(*y)
        if not self._s.is_finite():
            raise SimulationDiverged("the state is no longer finite (q, dq, pose or twist)",
                                     t=t + self.dt)

    # -- the NumPy path -------------------------------------------------------------------
    def _dynamics(self, t: float, st: PlantState) -> Accelerations:
        if not st.is_finite():
            raise SimulationDiverged("the state is no longer finite (q, dq, pose or twist)", t=t)
        w = None if self.disturbance is None else to_body_wrench(self._wrench(t), st.g)
        try:
            with np.errstate(all="ignore"):
                acc = self.plant.accelerations(st, self.tau, w)
        except SingularConstraints as e:
            raise SingularConstraints(str(e), t=t, q=st.q.copy()) from None
        except (ValueError, FloatingPointError, OverflowError, np.linalg.LinAlgError) as e:
            raise SimulationDiverged(f"the state has left any physical (finite) range: the "
                                     f"dynamics could not be evaluated ({e})", t=t) from None
        if not (np.all(np.isfinite(acc.ddq)) and np.all(np.isfinite(acc.dV))):
            raise SimulationDiverged("the accelerations are no longer finite", t=t)
        return acc

    def _rhs(self, t: float, y: tuple) -> tuple:
        st = PlantState(*y)
        acc = self._dynamics(t, st)
        return st.dq, acc.ddq, st.V, acc.dV
