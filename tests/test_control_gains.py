"""Gain design: closed forms, an independent Riccati solve, python-control's models."""

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from gforce.control import Gains, UnstableGains, error_model, force_error_model
from gforce.control.gains import check_force_gain
from gforce.errors import ValidationError


def test_damping_gains_and_poles():
    g = Gains.from_damping([2.0, 3.0], [0.5, 2.0], d=2)
    assert np.allclose(np.diag(g.Kp), [4.0, 9.0]) and np.allclose(np.diag(g.Kv), [2.0, 12.0])
    expect = np.sort_complex(np.concatenate([np.roots([1, 2.0, 4.0]), np.roots([1, 12.0, 9.0])]))
    assert np.allclose(np.sort_complex(g.poles), expect)
    assert g.rate == pytest.approx(min(-r.real for r in expect))
    assert "damping" in g.describe()


def test_lqr_matches_an_independent_riccati_solution():
    d = 3
    Q = np.diag([10.0, 20, 30, 1, 2, 3])
    R = np.diag([0.5, 1.0, 2.0])
    g = Gains.from_lqr(Q, R, d=d)
    A = np.block([[np.zeros((d, d)), np.eye(d)], [np.zeros((d, 2 * d))]])
    B = np.vstack([np.zeros((d, d)), np.eye(d)])
    P = solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    assert np.allclose(g.Kp, K[:, :d]) and np.allclose(g.Kv, K[:, d:])
    assert np.all(g.poles.real < 0) and g.method == "lqr"


def test_predicted_error_is_the_closed_form_response():
    """Critically damped: e(t) = (e0 + (de0 + wn e0) t) exp(-wn t)."""
    wn = 3.0
    g = Gains.from_damping(wn, 1.0, d=2)
    t = np.linspace(0.0, 3.0, 31)
    e0, de0 = np.array([0.1, -0.2]), np.array([0.0, 0.5])
    e, de = g.predicted_error(e0, de0, t)
    exact = (e0 + np.outer(t, de0 + wn * e0)) * np.exp(-wn * t)[:, None]
    assert np.allclose(e, exact, atol=1e-9)
    assert np.allclose(de[0], de0)


def test_error_models_are_statespace():
    import control

    g = Gains.from_damping(2.0, 0.7, d=3, ki=4.0)
    sys = g.error_model()
    assert isinstance(sys, control.StateSpace) and sys.nstates == 6 and sys.ninputs == 3
    assert np.allclose(np.sort_complex(control.poles(sys)), np.sort_complex(g.poles))
    f = g.force_error_model(5)
    assert f.nstates == 5 and np.allclose(control.poles(f), -4.0)
    assert error_model(g.Kp, g.Kv).nstates == 6
    # a unit step of force disturbance decays as exp(-K_I t) in e_f
    r = control.step_response(force_error_model(4.0, 1), T=np.linspace(0, 1, 11))
    assert np.allclose(np.asarray(r.outputs).ravel(), np.exp(-4.0 * r.time), atol=1e-6)


def test_unstable_gains_are_rejected():
    with pytest.raises(UnstableGains) as exc:
        Gains.from_matrices(np.diag([1.0, -1.0]), np.eye(2))
    assert exc.value.poles is not None and np.any(exc.value.poles.real >= 0)
    with pytest.raises(UnstableGains):
        Gains.from_matrices(1.0, -0.1, d=2)
    with pytest.raises(UnstableGains, match="zeta"):
        Gains.from_damping(1.0, 0.0, d=2)
    with pytest.raises(ValidationError, match="omega_n"):
        Gains.from_damping(-1.0, 1.0, d=2)
    with pytest.raises(UnstableGains, match="KI"):
        Gains.from_damping(1.0, 1.0, d=2, ki=-1.0)
    with pytest.raises(ValidationError, match="d"):
        Gains.from_matrices(1.0, 1.0)


def test_force_gain_must_leave_internal_forces_invariant():
    E = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])       # eta(G) = span(e1, e2)
    assert np.allclose(check_force_gain(2.0, E), 2.0 * np.eye(3))
    K = np.diag([1.0, 2.0, 3.0])
    assert np.allclose(check_force_gain(K, E), K)
    K[2, 0] = 1.0                                            # leaks e1 into e3
    with pytest.raises(ValidationError, match="invariant"):
        check_force_gain(K, E)
    with pytest.raises(UnstableGains):
        check_force_gain(np.diag([1.0, -2.0, 3.0]), E)
