"""The compiled hand-object kernel equals the NumPy path; without a compiler, NumPy runs."""

import numpy as np
import pytest
from test_control_plant import consistent_state

from gforce.control import HandObjectDynamics, HandObjectSystem
from gforce.control.kernel import C_SOURCE, KERNEL_ABI, load_kernel
from gforce.errors import CompilerUnavailable

SYSTEMS = {
    "planar": HandObjectSystem.two_finger_planar,
    "sphere3": HandObjectSystem.three_finger_spatial,
    "box4": lambda: HandObjectSystem.three_finger_spatial("box", 4),
    "four16": HandObjectSystem.four_finger_hand,
}


@pytest.mark.parametrize("name", sorted(SYSTEMS))
def test_compiled_equals_numpy(name):
    system = SYSTEMS[name]()
    c = HandObjectDynamics(system, compiled=True)
    p = HandObjectDynamics(system, compiled=False)
    assert c.compiled and not p.compiled
    rng = np.random.default_rng(0)
    for k in range(4):
        if k < 2:
            s = consistent_state(system, rng)
            args = (s.q, s.dq, s.pose, s.twist)
        else:                       # off the constraint: arbitrary numbers
            args = (system.q_nominal + 0.2 * rng.standard_normal(system.m),
                    rng.standard_normal(system.m), system.obj.pose,
                    rng.standard_normal(system.d))
        tc, tp = c.update(*args), p.update(*args)
        for field in ("M", "N", "J_h", "c_h", "b_o", "measure"):
            a, b = getattr(tc, field), getattr(tp, field)
            assert np.allclose(a, b, rtol=1e-12, atol=1e-13 * (1 + np.abs(b).max())), field


def test_measure_detects_a_stretched_finger():
    system = HandObjectSystem.two_finger_planar()
    up = np.eye(4)
    up[1, 3] = 2.0
    q = np.array([np.pi / 2, 0.0, np.pi / 2, 0.0])
    for compiled in (True, False):
        t = HandObjectDynamics(system, compiled=compiled).update(q, np.zeros(4), up, np.zeros(3))
        assert np.all(t.measure < 1e-12)


def test_without_a_compiler_numpy_runs(tmp_path, monkeypatch):
    monkeypatch.setenv("GFORCE_CACHE_DIR", str(tmp_path))      # nothing cached
    monkeypatch.setenv("CC", "/nonexistent/cc")
    system = HandObjectSystem.two_finger_planar()
    assert not HandObjectDynamics(system).compiled
    with pytest.raises(CompilerUnavailable):
        HandObjectDynamics(system, compiled=True)


def test_a_cached_kernel_loads_without_a_compiler(tmp_path, monkeypatch):
    monkeypatch.setenv("GFORCE_CACHE_DIR", str(tmp_path))
    _, path = load_kernel()                                      # built with the compiler
    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    lib, path2 = load_kernel()
    assert path2 == path and lib.gfk_abi() == KERNEL_ABI
    assert HandObjectDynamics(HandObjectSystem.two_finger_planar()).compiled


def test_kernel_is_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("GFORCE_CACHE_DIR", str(tmp_path))
    lib, path = load_kernel()
    assert path.exists() and str(tmp_path) in str(path) and lib.gfk_abi() == KERNEL_ABI
    lib2, path2 = load_kernel()
    assert path2 == path
    assert (path.parent / "build.json").exists()
    assert "gfk_update" in C_SOURCE
