"""Theorem 5.3 in closed loop (issue 11, item 5): rolling fingertips, planar and spatial.

Systems: §5.3.3's planar hand with 0.2 m balls at its fingertips rolling on the
block's sides (:meth:`HandObjectSystem.two_finger_planar` with ``tip_radius``), and
the three-finger hand with 12 mm balls rolling on a 4 cm box or sphere
(:meth:`HandObjectSystem.three_finger_spatial` with ``tip_radius``).  Each run starts
off a rest-to-rest trajectory that turns and shifts the object (so the contacts roll
along both surfaces) and then holds; the plant (:mod:`gforce.sim.rolling`) integrates
the contact coordinates with the bodies.

**Position.**  Eq. 5.50: ``e_p'' + K_v e_p' + K_p e_p = 0``; the simulated ``e_p`` is
compared with python-control's free response of the error model from the same
initial errors (``Gains.predicted_error``), within the zero-order hold's first-order
deviation (the laws' own tests: 1-6 %); at the end ``e_p`` has gone to zero.

**Internal force.**  Eq. 5.51 with Lemma 5.1: ``|e_f(t)| <= |e_f(0)| exp(-(delta -
max ||G^+ G_dot||) t)``.  The initial error is real: the fingertip sensors' first
reading is the force under zero torque (no squeeze), ~10 N (planar) or ~3 N short of
the wanted one.  ``e_f`` is read off the plant's own contact forces and ``G`` (its
contact frames at the integrated coordinates, not the controller's): for the
analytic law ``e_f = P_eta(G(t)) (x(t) - x_s)`` with ``x_s`` the squeeze along the
normals; for the SOCP law (whose wanted internal force is the allocator's) the law's
own ``e_f``, which it reads from the plant's forces.  ``max ||G^+ G_dot||`` is taken
over the run's states.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gforce import lie
from gforce.contact import ContactCoordinates
from gforce.control import (
    CoordinatedController,
    Gains,
    GeodesicMinimumJerk,
    HandObjectSystem,
    MinimumJerkPath,
    PlanarTrajectory,
    Trajectory,
    TrajectoryPoint,
)
from gforce.control.rolling import RollingDynamics
from gforce.sim import simulate
from gforce.sim.rolling import RollingPlant, RollingPlantState

pytestmark = pytest.mark.slow

DELTA = 8.0           # 1/s, the force loop


def planar_case():
    system = HandObjectSystem.two_finger_planar(tip_radius=0.2)
    y0 = system.obj.pose[1, 3]
    traj = PlanarTrajectory(MinimumJerkPath([0.02, y0 + 0.03, 0.0], [0.06, y0 + 0.06, 0.25], 1.0))
    return system, traj, Gains.from_damping(4.0, 1.0, d=3), 10.0, 2e-3, 2.0


def spatial_case(shape: str):
    system = HandObjectSystem.three_finger_spatial(shape, tip_radius=0.012)
    g0 = system.obj.pose
    start = g0 @ lie.exp_se3([0.002, -0.001, 0.002, 0.0, 0.0, 0.0])
    goal = start @ lie.exp_se3([0.003, 0.002, 0.0, 0.1, -0.08, 0.15])
    traj = GeodesicMinimumJerk(start, goal, 0.8)
    return system, traj, Gains.from_damping(10.0, 1.0, d=6), 3.0, 1e-3, 1.4


CASES = {"planar": planar_case, "box": lambda: spatial_case("box"),
         "sphere": lambda: spatial_case("sphere")}


def plant_internal_error(system, res, squeeze: float) -> np.ndarray:
    """``P_eta(G(t)) (x(t) - x_s)`` (N, n) from the plant's forces and contact frames."""
    plant = RollingPlant.from_system(system)
    cones, offs = plant.grasp.cones, plant.grasp.offsets
    xs = np.zeros(plant.n)
    for i, c in enumerate(cones):
        xs[offs[i] + c.normal_index] = squeeze
    out = np.zeros_like(res.x)
    s = RollingPlantState(res.q[0], res.dq[0], res.pose[0], res.twist[0], res.contact_coords[0],
                          res.contact_charts[0])
    for j in range(len(res.t)):
        s.eta, s.charts = res.contact_coords[j], res.contact_charts[j]
        G = plant.grip_jacobian(s)
        d = res.x[j] - xs
        out[j] = d - G.T @ np.linalg.solve(G @ G.T, G @ d)
    return out


def max_Gp_Gdot(system, res) -> float:
    """``max_t ||G^+ G_dot||`` (1/s) over the run's rows."""
    rd = RollingDynamics(system, compiled=False)
    worst = 0.0
    for j in range(0, len(res.t), 5):
        coords = tuple(None if ch is None else
                       ContactCoordinates.from_vector(res.contact_coords[j, i], *ch)
                       for i, ch in enumerate(res.contact_charts[j]))
        r = rd.update(res.q[j], res.dq[j], res.pose[j], res.twist[j], coords)
        worst = max(worst, float(np.linalg.norm(r.Gp_Gdot, 2)))
    return worst


def run(name: str, allocation: str, dt: float | None = None, t_final: float | None = None):
    system, traj, gains, squeeze, dt0, t0 = CASES[name]()
    options = {} if allocation == "analytic" else {"margin": 0.1}
    ctl = CoordinatedController(system, traj, gains, law="thm5.3", delta=DELTA, squeeze=squeeze,
                                allocation=allocation, **options)
    res = simulate(system, ctl, traj, t0 if t_final is None else t_final,
                   dt0 if dt is None else dt, state0=system.initial_state(),
                   record_energy=False)
    return system, gains, squeeze, res


def position_deviation(system, gains, res) -> tuple[np.ndarray, float]:
    """``(|e_p - e_model|`` max per part (position, orientation), ``|e_p(0)|`` position)."""
    e, _ = gains.predicted_error(res.e_p[0], res.e_v[0], res.t)
    dev = np.abs(res.e_p - e)
    pd = 2 if system.planar else 3
    return np.array([dev[:, :pd].max(), dev[:, pd:].max()]), float(np.abs(res.e_p[0, :pd]).max())


@pytest.mark.parametrize("name, allocation", [("planar", "analytic"), ("planar", "socp"),
                                              ("box", "analytic"), ("sphere", "socp")])
def test_theorem_5_3_tracks_and_the_force_error_decays_at_lemma_5_1s_rate(name, allocation):
    system, gains, squeeze, res = run(name, allocation)
    assert res.status == "completed"
    assert res.residual[:, 0].max() < 1e-9 and res.residual[:, 1].max() < 1e-7
    # the contacts rolled: each moved along the object's surface and the fingertip's
    du_o = np.abs(res.contact_coords[-1, :, 2:4] - res.contact_coords[0, :, 2:4]).max(axis=1)
    du_f = np.abs(res.contact_coords[-1, :, 0:2] - res.contact_coords[0, :, 0:2]).max(axis=1)
    assert du_o.min() > (0.05 if system.planar else 2e-3) and du_f.min() > 0.05

    # position: the designed second-order response (eq. 5.50) within the hold's
    # deviation (planar 1.7 %; spatial position 0.9 %, orientation 3 mrad while turning
    # 0.2 rad: it halves with the period, test_the_deviation_is_the_zero_order_hold)
    dev, e0 = position_deviation(system, gains, res)
    assert dev[0] < 0.03 * e0
    assert dev[1] < (0.03 * e0 if system.planar else 5e-3)
    pd = 2 if system.planar else 3
    assert np.abs(res.e_p[-1, :pd]).max() < 0.01 * e0                  # then zero
    assert np.abs(res.e_p[-1, pd:]).max() < (0.01 * e0 if system.planar else 1e-4)

    # internal force: Lemma 5.1's rate, on the plant's forces
    ef = plant_internal_error(system, res, squeeze) if allocation == "analytic" else res.e_f
    nrm = np.linalg.norm(ef, axis=1)
    bound = DELTA - max_Gp_Gdot(system, res)
    assert 0.5 * DELTA < bound < DELTA
    assert nrm[0] > 1.0                                        # N: a real initial error
    t = res.t
    assert np.all(nrm <= nrm[0] * np.exp(-bound * t) * (1 + 1e-3) + 1e-6)
    j = np.searchsorted(t, 1.0)
    rate = -math.log(nrm[j] / nrm[0]) / t[j]
    assert bound <= rate <= 2.0 * DELTA - bound
    if allocation == "analytic":                               # the law's e_f is the plant's
        assert np.abs(res.e_f - ef).max() < 1e-6 * nrm[0]


def test_the_deviation_is_the_zero_order_hold():
    """Halving the control period halves the deviation from eq. 5.50 (ratio 1.8-2.2):
    it is the hold's, not a modelling error of the rolling terms."""
    devs = []
    for dt in (1e-3, 5e-4):
        system, gains, _, res = run("sphere", "analytic", dt, 0.8)
        devs.append(position_deviation(system, gains, res)[0])
    ratio = devs[0] / devs[1]
    assert np.all((1.8 < ratio) & (ratio < 2.2)), ratio


class _AsPrinted(Trajectory):
    """Eq. 5.45 as printed feeds the desired orientation's *rate* ``phi_dot^d`` where the
    acceleration ``phi_ddot^d`` belongs: the same trajectory with its angular
    acceleration replaced by its angular rate."""

    planar = True

    def __init__(self, traj: Trajectory) -> None:
        self.traj = traj
        self.duration = traj.duration

    def at(self, t: float) -> TrajectoryPoint:
        p = self.traj.at(t)
        accel = p.accel.copy()
        accel[2] = p.twist[2]
        return TrajectoryPoint(p.pose, p.twist, accel)


def test_eq_5_45_as_printed_with_phi_dot_d_does_not_track():
    """With ``phi_dot^d`` in the feed-forward (as printed) the orientation error leaves
    eq. 5.50's response by tens of times what the corrected law's hold leaves."""
    system, traj, gains, squeeze, dt, _ = planar_case()
    devs = []
    for tr in (traj, _AsPrinted(traj)):
        ctl = CoordinatedController(system, tr, gains, law="thm5.3", delta=DELTA,
                                    squeeze=squeeze)
        res = simulate(system, ctl, traj, 1.0, dt, record_energy=False, check=False)
        devs.append(position_deviation(system, gains, res)[0][1])
    assert devs[1] > 20.0 * devs[0] and devs[1] > 0.01         # rad
