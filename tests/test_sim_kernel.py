"""The compiled plant kernel (gforce.sim.kernel) against the NumPy plant it re-implements:
accelerations, contact forces, residuals and energy at random states of every
named system, one RKMK step against gforce.sim.integrator.rkmk_step, the
stepper's two paths over a disturbed run, and the fallback without a compiler."""

from __future__ import annotations

import numpy as np
import pytest

from gforce.control import HandObjectSystem
from gforce.errors import CompilerUnavailable, ValidationError
from gforce.sim import Plant, PlantState, Stepper, WrenchPulse, rkmk_step
from gforce.sim.disturbance import to_body_wrench
from gforce.sim.kernel import PlantKernel, pack_structure

SYSTEMS = {
    "planar": lambda: HandObjectSystem.two_finger_planar(),
    "sphere3": lambda: HandObjectSystem.three_finger_spatial("sphere"),
    "box3": lambda: HandObjectSystem.three_finger_spatial("box"),
    "sphere4": lambda: HandObjectSystem.three_finger_spatial("sphere", 4),
}


@pytest.fixture(scope="module", params=sorted(SYSTEMS))
def plants(request):
    system = SYSTEMS[request.param]()
    s0 = system.initial_state()
    return (system, s0, Plant.from_system(system, s0, compiled=False),
            Plant.from_system(system, s0, compiled=True))


def random_state(plant, s0, rng, scale=1.0):
    """A state near s0 with the contacts kept to first order, plus some drift."""
    V = scale * 0.3 * rng.standard_normal(plant.d)
    s = plant.state(s0.q + 0.02 * rng.standard_normal(plant.m), None, s0.pose, V)
    s.dq = s.dq + 0.05 * rng.standard_normal(plant.m)   # breaks the velocity constraint a bit
    return s


def test_kernel_equals_the_numpy_plant(plants):
    system, s0, pn, pc = plants
    rng = np.random.default_rng(7)
    for _ in range(5):
        s = random_state(pn, s0, rng)
        tau = rng.standard_normal(pn.m)
        w = rng.standard_normal(pn.d)
        for wrench in (None, w):
            a, b = pc.accelerations(s, tau, wrench), pn.accelerations(s, tau, wrench)
            for name in ("ddq", "dV", "lam", "x", "contact_wrench"):
                ref = getattr(b, name)
                np.testing.assert_allclose(getattr(a, name), ref,
                                           atol=1e-12 * (1.0 + np.abs(ref).max()), err_msg=name)
        kr = pc.kernel
        kr.q[:], kr.dq[:], kr.g[:], kr.V[:] = s.q, s.dq, s.g, s.V
        assert kr.evaluate() == 0
        np.testing.assert_allclose(kr.aux[:2], pn.constraint_residual(s), rtol=1e-9, atol=1e-15)
        assert kr.aux[2] + kr.aux[3] == pytest.approx(pn.energy(s), rel=1e-12, abs=1e-12)
        assert kr.aux[2] == pytest.approx(pn.kinetic_energy(s), rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("method", ["euler", "midpoint", "rk4"])
def test_one_kernel_step_equals_rkmk_step(plants, method):
    system, s0, pn, pc = plants
    rng = np.random.default_rng(11)
    s = random_state(pn, s0, rng, scale=3.0)
    tau = rng.standard_normal(pn.m)
    w = rng.standard_normal(pn.d)
    h = 2e-3

    def f(t, y):
        st = PlantState(*y)
        acc = pn.accelerations(st, tau, to_body_wrench(w, st.g))
        return st.dq, acc.ddq, st.V, acc.dV

    ref = rkmk_step(f, 0.0, (s.q, s.dq, s.g, s.V), h, method)
    kr = pc.kernel
    kr.q[:], kr.dq[:], kr.g[:], kr.V[:] = s.q, s.dq, s.g, s.V
    kr.tau[:] = tau
    kr.wrench[:] = w
    assert kr.step(method, h, True) == 0
    for got, want in zip((kr.q, kr.dq, kr.g, kr.V), ref, strict=True):
        np.testing.assert_allclose(got, want, atol=1e-12 * (1.0 + np.abs(want).max()))
    # the outputs are those at the start state
    np.testing.assert_allclose(kr.x, pn.accelerations(s, tau, to_body_wrench(w, s.g)).x,
                               atol=1e-10)


def test_the_stepper_paths_agree_over_a_disturbed_run(plants):
    """Both stepper paths under the same time-varying wrench (a pulse that starts and
    ends inside steps, evaluated per Runge-Kutta stage) for 100 steps; the plant's own
    evaluations in between do not touch the stepper's state."""
    system, s0, pn, pc = plants
    tau = np.zeros(pn.m)
    d = pn.d
    w = np.zeros(d)
    w[0], w[-1] = 0.5, 0.02
    pulse = WrenchPulse(0.0105, 0.0302, w)
    runs = []
    for plant in (pn, pc):
        st = Stepper(plant, plant.state(s0.q, s0.dq, s0.pose, s0.twist), "rk4", 1e-3, pulse)
        st.set_torques(tau)
        xs = []
        other = random_state(plant, s0, np.random.default_rng(1))
        for i in range(100):
            st.advance(i * 1e-3)
            xs.append(st.x.copy())
            plant.accelerations(other, np.ones(plant.m))
        runs.append((st.state(), np.array(xs), st.residual.copy(), st.energy))
    (a, xa, ra, ea), (b, xb, rb, eb) = runs
    for u, v in zip((a.q, a.dq, a.g, a.V), (b.q, b.dq, b.g, b.V), strict=True):
        np.testing.assert_allclose(u, v, atol=1e-10)
    np.testing.assert_allclose(xa, xb, atol=1e-8 * (1.0 + np.abs(xa).max()))
    np.testing.assert_allclose(ra, rb, atol=1e-12)
    assert ea == pytest.approx(eb, rel=1e-10)


def test_without_a_compiler_the_plant_stays_on_numpy(monkeypatch, tmp_path):
    monkeypatch.setenv("GFORCE_CACHE_DIR", str(tmp_path))          # nothing cached there
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    system = HandObjectSystem.two_finger_planar()
    s0 = system.initial_state()
    assert not Plant.from_system(system, s0).compiled
    with pytest.raises(CompilerUnavailable, match="compiler"):
        Plant.from_system(system, s0, compiled=True)


def test_a_cached_kernel_loads_without_a_compiler(monkeypatch, tmp_path):
    monkeypatch.setenv("GFORCE_CACHE_DIR", str(tmp_path))
    system = HandObjectSystem.two_finger_planar()
    s0 = system.initial_state()
    assert Plant.from_system(system, s0, compiled=True).compiled   # built into tmp_path
    assert (tmp_path / "sim").is_dir()
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    plant = Plant.from_system(system, s0, compiled=True)
    acc = plant.accelerations(plant.state(s0.q, s0.dq, s0.pose, s0.twist), np.zeros(4))
    assert np.all(np.isfinite(acc.x))


def test_structure_limits_are_named(plants):
    system, s0, pn, pc = plants

    class Many:                      # a plant-like structure with too many fingers
        hand, k, m, d, planar = pn.hand, 9, pn.m, pn.d, pn.planar

    with pytest.raises(ValidationError, match="at most 8 fingers"):
        pack_structure(Many)
    ip, dp = pack_structure(pn)
    assert ip.dtype == np.intc and dp.dtype == np.float64
    assert isinstance(pc.kernel, PlantKernel)
