"""gforce.sim.simulate with hand-written torque laws: conservation, constraint
drift, slip detection, files, bad input and the never-silent failure modes."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from gforce.control.system import HandObjectSystem
from gforce.errors import InfeasibleWrench, ValidationError
from gforce.sim import (
    MeasurementNoise,
    SimulationDiverged,
    WrenchPulse,
    simulate,
    static_hold,
)


class Hold:
    """Hold the object where it is (:func:`gforce.sim.static_hold` at every tick), a
    plain callable with a ``last``-less interface."""

    def __init__(self, system: HandObjectSystem, squeeze: float) -> None:
        self.system, self.squeeze = system, squeeze

    def __call__(self, t, state):
        sys = self.system
        return static_hold(sys.grasp(state.q, state.pose), sys.hand, state.q, sys.gravity,
                           self.squeeze)[0]


def zero_torque(t, state):
    return np.zeros(state.q.shape[0])


@pytest.fixture(scope="module")
def planar():
    return HandObjectSystem.two_finger_planar()


@pytest.fixture(scope="module")
def free_planar():
    return HandObjectSystem.two_finger_planar(gravity=(0.0, 0.0, 0.0))


@pytest.fixture(scope="module")
def free_run(free_planar):
    """10 s of the unforced system (no gravity, no control) from a moving start, at the
    benchmark's settings (RK4, 1 ms, the compiled plant when there is a compiler)."""
    s0 = free_planar.initial_state(twist0=[0.02, -0.03, 0.05])
    return simulate(free_planar, zero_torque, None, 10.0, 1e-3, state0=s0)


def test_unforced_energy_is_conserved_over_10_s(free_run):
    E = free_run.energy
    assert E[0] > 1e-4
    assert np.abs(E - E[0]).max() <= 1e-6 * E[0]


def test_constraint_residual_stays_below_1e_8_over_10_s(free_run):
    assert free_run.t[-1] == pytest.approx(10.0)
    assert free_run.residual.max() <= 1e-8
    assert not free_run.slipped or all(e.kind for e in free_run.slips)


def test_safe_hold_never_slips_and_stays_put(planar):
    res = simulate(planar, Hold(planar, squeeze=10.0), None, 1.0, 1e-3)
    assert res.status == "completed" and res.slips == []
    assert res.margins.min() > 0.0
    assert np.abs(res.error).max() < 1e-9          # an exact hold: nothing moves
    assert res.residual.max() < 1e-10


def test_a_hold_without_squeeze_slips_at_once(planar):
    """No squeeze: the block's weight needs friction with zero normal force."""
    res = simulate(planar, Hold(planar, squeeze=0.0), None, 0.5, 1e-3, stop_on_slip=True)
    assert res.status == "slip"
    assert [e.contact for e in res.slips] == [0, 1] and res.slips[0].t == 0.0
    assert all(e.kind == "slip" and e.margin < 0 for e in res.slips)
    assert len(res.t) == 1                          # stopped in the first period


def test_disturbance_makes_a_marginal_grasp_slip_when_it_comes(planar):
    pulse = WrenchPulse(start=0.2, duration=0.05, wrench=[0.0, -40.0, 0.0])
    res = simulate(planar, Hold(planar, squeeze=10.0), None, 0.4, 1e-3, disturbance=pulse)
    assert res.slips, "a 40 N downward push on a 10 N squeeze with mu = 0.8 must slip"
    assert res.slips[0].t == pytest.approx(0.2, abs=1.5e-3)
    calm = res.t < 0.2
    assert res.margins[calm].min() > 0.0


def test_files_are_written_with_the_documented_header(planar, tmp_path):
    res = simulate(planar, Hold(planar, squeeze=10.0), None, 0.05, 1e-3)
    csv_path, json_path = res.write(tmp_path / "run")
    with csv_path.open() as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert header[:2] == ["t", "q_0"] and "margin_1" in header and header[-1] == "energy"
    assert len(rows) == len(res.t) + 1 and len(rows[1]) == len(header)
    col = header.index("x_1")                       # contact 0's normal force
    assert float(rows[1][col]) == pytest.approx(res.x[0, 1])
    data = json.loads(json_path.read_text())
    assert data["status"] == "completed" and data["metrics"]["slips"] == 0
    assert data["config"]["dt"] == 1e-3


def test_torque_limit_clips_and_noise_reaches_the_controller(planar):
    seen = []

    def spy(t, state):
        seen.append(state.q.copy())
        return np.full(4, 100.0)

    res = simulate(planar, spy, None, 0.005, 1e-3, torque_limit=3.0,
                   noise=MeasurementNoise(q=1e-3, seed=2))
    assert np.all(res.tau == 3.0)
    assert np.abs(seen[0] - res.q[0]).max() > 0      # the controller saw a noisy q
    assert np.abs(seen[0] - res.q[0]).max() < 1e-2


def test_controller_at_its_own_rate_with_zero_order_hold(planar):
    calls = []

    def law(t, state):
        calls.append(t)
        return Hold(planar, 10.0)(t, state)

    res = simulate(planar, law, None, 0.1, 1e-4, control_dt=1e-2)
    assert len(calls) == 11 and len(res.t) == 11
    np.testing.assert_allclose(np.diff(calls), 1e-2)


def test_non_finite_torques_stop_the_run_saying_when(planar):
    def bad(t, state):
        return np.full(4, np.nan) if t >= 0.003 else Hold(planar, 10.0)(t, state)

    with pytest.raises(SimulationDiverged, match=r"t = 0\.003 s.*torques"):
        simulate(planar, bad, None, 0.01, 1e-3)


def test_diverging_state_is_reported_with_the_time(planar):
    def huge(t, state):
        return np.full(4, 1e300)

    with pytest.raises(SimulationDiverged,
                       match=r"t = [0-9.e-]+ s: the (state|accelerations) .*finite"):
        simulate(planar, huge, None, 0.01, 1e-3)


def test_infeasible_allocation_stops_with_time_and_certificate(planar):
    def law(t, state):
        if t >= 0.002:
            raise InfeasibleWrench("cannot resist", wrench=np.array([0.0, -100.0, 0.0]),
                                   certificate=np.array([0.0, -1.0, 0.0]), support=8.0,
                                   contacts=(0, 1))
        return Hold(planar, 10.0)(t, state)

    res = simulate(planar, law, None, 0.01, 1e-3)
    assert res.status == "infeasible"
    assert res.failure.t == pytest.approx(0.002)
    assert res.failure.certificate == (0.0, -1.0, 0.0) and res.failure.contacts == (0, 1)
    assert len(res.t) == 2
    assert res.as_dict()["failure"]["support"] == 8.0


def test_bad_arguments_are_named(planar):
    hold = Hold(planar, 10.0)
    with pytest.raises(ValidationError, match="control_dt"):
        simulate(planar, hold, None, 0.1, 1e-3, control_dt=1.5e-3)
    with pytest.raises(ValidationError, match="t_final"):
        simulate(planar, hold, None, -1.0, 1e-3)
    with pytest.raises(ValidationError, match="method"):
        simulate(planar, hold, None, 0.1, 1e-3, method="verlet")
    with pytest.raises(ValidationError, match=r"torque_limit\[2\]"):
        simulate(planar, hold, None, 0.1, 1e-3, torque_limit=[1.0, 1.0, -1.0, 1.0])
    s0 = planar.initial_state()
    s0.dq = s0.dq + 0.1                                 # breaks the contacts
    with pytest.raises(ValidationError, match="state0"):
        simulate(planar, hold, None, 0.1, 1e-3, state0=s0)


def test_stacked_tracking_errors_equal_the_single_ones():
    from gforce import lie
    from gforce.sim.result import tracking_error, tracking_errors

    rng = np.random.default_rng(5)
    for planar in (True, False):
        if planar:      # angles near +-pi, where the difference wraps
            G = [lie.transform(lie.rot_z(a), [*rng.standard_normal(2), 0.0])
                 for a in rng.uniform(-np.pi, np.pi, 20) * 0.999 + np.r_[np.pi * 0.998, [0] * 19]]
        else:
            G = [lie.exp_se3(rng.standard_normal(6)) for _ in range(20)]
        Gd = G[::-1]
        want = np.array([tracking_error(g, gd, planar) for g, gd in zip(G, Gd, strict=True)])
        np.testing.assert_allclose(tracking_errors(np.array(G), np.array(Gd), planar), want,
                                   atol=1e-14)
