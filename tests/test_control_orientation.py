"""Roll-pitch-yaw (eq. 5.1) and SO(3) errors: against SciPy's rotations and finite differences."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gforce import lie
from gforce.control import ExponentialSO3, OrientationSingularity, PlanarAngle, RollPitchYaw
from gforce.control.orientation import (
    check_rpy,
    parametrisation,
    rpy_from_matrix,
    rpy_matrix,
    rpy_rate_matrix,
    rpy_rate_matrix_dot,
    rpy_rates,
    so3_error,
    wrap_angle,
)
from gforce.errors import ValidationError

rng = np.random.default_rng(5)
ANGLES = [np.array([rng.uniform(-3, 3), rng.uniform(-1.4, 1.4), rng.uniform(-3, 3)])
          for _ in range(10)]


@pytest.mark.parametrize("phi", ANGLES)
def test_rpy_matrix_is_scipy_intrinsic_zyx(phi):
    R = Rotation.from_euler("ZYX", phi).as_matrix()
    assert np.allclose(rpy_matrix(phi), R, atol=1e-14)
    assert np.allclose(rpy_from_matrix(R), phi, atol=1e-12)


@pytest.mark.parametrize("phi", ANGLES)
def test_U_maps_rpy_rates_to_body_angular_velocity(phi):
    """eq. 5.1: w_body = U(phi) phi', against R^T R' by finite differences."""
    dphi = rng.standard_normal(3)
    h = 1e-6
    Rd = (rpy_matrix(phi + h * dphi) - rpy_matrix(phi - h * dphi)) / (2 * h)
    w = lie.vee(rpy_matrix(phi).T @ Rd)
    assert np.allclose(rpy_rate_matrix(phi) @ dphi, w, atol=1e-8)
    assert np.allclose(rpy_rates(phi, w), dphi, atol=1e-7)
    Ud = (rpy_rate_matrix(phi + h * dphi) - rpy_rate_matrix(phi - h * dphi)) / (2 * h)
    assert np.allclose(rpy_rate_matrix_dot(phi, dphi), Ud, atol=1e-8)


def test_rpy_singularity_is_reported():
    with pytest.raises(OrientationSingularity) as exc:
        check_rpy([0.1, math.pi / 2 - 1e-5, 0.2], t=1.5)
    assert exc.value.t == 1.5 and exc.value.value == pytest.approx(math.pi / 2 - 1e-5)
    assert "so3" in str(exc.value) and isinstance(exc.value, ValueError)
    g = lie.transform(rpy_matrix([0.0, -math.pi / 2, 0.0]))
    with pytest.raises(OrientationSingularity):
        RollPitchYaw().errors(g, np.zeros(6), np.eye(4), np.zeros(6))
    ExponentialSO3().errors(g, np.zeros(6), np.eye(4), np.zeros(6))   # no singularity


def test_so3_error_and_wrap():
    R_d = Rotation.from_rotvec([0.1, 0.2, -0.3]).as_matrix()
    w = np.array([0.3, -0.1, 0.4])
    R = R_d @ lie.exp_so3(w)
    assert np.allclose(so3_error(R, R_d), w)
    assert wrap_angle(3 * math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(0.5) == 0.5
    assert wrap_angle(-3.5) == pytest.approx(-3.5 + 2 * math.pi)


def test_rpy_errors_wrap_yaw_across_pi():
    g = lie.transform(rpy_matrix([math.pi - 0.01, 0.0, 0.0]))
    g_d = lie.transform(rpy_matrix([-math.pi + 0.01, 0.0, 0.0]))
    e, _ = RollPitchYaw().errors(g, np.zeros(6), g_d, np.zeros(6))
    assert e[3] == pytest.approx(-0.02)


def test_parametrisation_factory():
    assert isinstance(parametrisation("rpy"), RollPitchYaw)
    assert isinstance(parametrisation("so3"), ExponentialSO3)
    assert isinstance(parametrisation("rpy", planar=True), PlanarAngle)
    with pytest.raises(ValidationError, match="orientation"):
        parametrisation("euler")
    with pytest.raises(ValidationError, match="planar"):
        parametrisation(RollPitchYaw(), planar=True)


def _curve(g, V, A, s):
    return g @ lie.exp_se3(s * V + 0.5 * s * s * A)


@pytest.mark.parametrize("param", [RollPitchYaw(), ExponentialSO3()], ids=["rpy", "so3"])
def test_reference_realises_the_designed_error_dynamics(param):
    """A body accelerating at dV_ref has e'' = -Kv e' - Kp e (RPY exactly; SO(3): the
    position part and the angular-velocity error e_w' exactly)."""
    g = lie.exp_se3(np.array([0.1, -0.2, 0.3, 0.4, -0.3, 0.2]))
    V = np.array([0.1, 0.2, -0.1, 0.3, -0.2, 0.1])
    g_d = lie.exp_se3(np.array([0.0, -0.1, 0.25, 0.35, -0.2, 0.25]))
    V_d = np.array([0.05, 0.1, 0.0, 0.2, 0.1, -0.1])
    A_d = np.array([0.3, -0.2, 0.1, 0.5, 0.2, -0.4])
    Kp = np.diag([4.0, 5, 6, 7, 8, 9])
    Kv = np.diag([3.0, 3, 4, 4, 5, 5])
    dV, e, ev = param.reference(g, V, g_d, V_d, A_d, Kp, Kv)
    h = 1e-4
    es = [param.errors(_curve(g, V, dV, s), V + s * dV, _curve(g_d, V_d, A_d, s), V_d + s * A_d)
          for s in (-h, 0.0, h)]
    assert np.allclose(es[1][0], e) and np.allclose(es[1][1], ev)
    edd = (es[0][0] - 2 * es[1][0] + es[2][0]) / h ** 2
    evd = (es[2][1] - es[0][1]) / (2 * h)
    target = -Kv @ ev - Kp @ e
    assert np.allclose(evd, target, atol=1e-6)
    if param.name == "rpy":
        assert np.allclose(edd, target, atol=1e-5)
    else:
        assert np.allclose(edd[:3], target[:3], atol=1e-5)


def test_planar_reference_realises_the_designed_error_dynamics():
    def g2(x, y, a):
        return lie.transform(lie.rot_z(a), [x, y, 0.0])

    def curve(x, V, A, s):
        xi = s * V + 0.5 * s * s * A
        return x @ lie.exp_se3(np.array([xi[0], xi[1], 0, 0, 0, xi[2]]))

    p = PlanarAngle()
    g, g_d = g2(0.1, 1.3, 0.2), g2(0.0, 1.4, 0.1)
    V, V_d, A_d = np.array([0.2, -0.1, 0.3]), np.array([0.1, 0.0, 0.2]), np.array([0.0, 0.3, -0.1])
    Kp, Kv = np.diag([4.0, 5, 6]), np.diag([3.0, 4, 5])
    dV, e, ev = p.reference(g, V, g_d, V_d, A_d, Kp, Kv)
    h = 1e-4
    es = [p.errors(curve(g, V, dV, s), V + s * dV, curve(g_d, V_d, A_d, s), V_d + s * A_d)[0]
          for s in (-h, 0.0, h)]
    edd = (es[0] - 2 * es[1] + es[2]) / h ** 2
    assert np.allclose(edd, -Kv @ ev - Kp @ e, atol=1e-5)
