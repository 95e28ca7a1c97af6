"""Tests of gforce.lie: identities of SO(3)/SE(3) and their algebras."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gforce import lie
from gforce.errors import NotARigidTransform, ShapeError, ValidationError

finite = st.floats(-3.0, 3.0, allow_nan=False)
vec3 = st.tuples(finite, finite, finite).map(np.array)
vec6 = st.tuples(*([finite] * 6)).map(np.array)


def random_transform(rng):
    return lie.exp_se3(rng.normal(size=6) * 1.5)


def test_hat_vee_roundtrip_and_cross():
    rng = np.random.default_rng(0)
    for _ in range(20):
        w, q = rng.normal(size=3), rng.normal(size=3)
        assert np.allclose(lie.hat(w) @ q, np.cross(w, q))
        assert np.allclose(lie.vee(lie.hat(w)), w)
        xi = rng.normal(size=6)
        assert np.allclose(lie.twist_vee(lie.twist_hat(xi)), xi)


@settings(max_examples=200, deadline=None)
@given(vec3)
def test_exp_so3_is_rotation_and_log_inverts(w):
    R = lie.exp_so3(w)
    assert lie.is_rotation(R, tol=1e-12)
    t = np.linalg.norm(w)
    if t < np.pi - 1e-6:
        assert np.allclose(lie.log_so3(R), w, atol=1e-10)
    assert np.allclose(lie.exp_so3(lie.log_so3(R)), R, atol=1e-10)


def test_exp_so3_matches_scipy_expm():
    from scipy.linalg import expm

    rng = np.random.default_rng(1)
    for _ in range(50):
        w = rng.normal(size=3) * 2
        assert np.allclose(lie.exp_so3(w), expm(lie.hat(w)), atol=1e-12)
        xi = rng.normal(size=6) * 2
        assert np.allclose(lie.exp_se3(xi), expm(lie.twist_hat(xi)), atol=1e-11)


@pytest.mark.parametrize("t", [0.0, 1e-12, 1e-8, 1e-5, 1e-3, np.pi - 1e-3, np.pi - 1e-7, np.pi])
def test_log_exp_near_zero_and_pi(t):
    rng = np.random.default_rng(2)
    for _ in range(10):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R = lie.exp_so3(t * axis)
        w = lie.log_so3(R)
        assert np.allclose(lie.exp_so3(w), R, atol=1e-12)
        assert abs(np.linalg.norm(w) - t) < 1e-9
        g = lie.transform(R, rng.normal(size=3))
        assert np.max(np.abs(lie.exp_se3(lie.log_se3(g)) - g)) <= 1e-13


@pytest.mark.parametrize("t", [1e-6, 9.9e-5, 1e-4, 1.01e-4, 3e-4, 1e-3, 1e-2, 0.0999, 0.1,
                               0.2999, 0.3, 0.5])
def test_exp_log_se3_small_angles_to_rounding(t):
    """Regression: the closed forms of (t - sin t)/t^3, (1 - cos t)/t^2 and
    (1 - (t/2) cot(t/2))/t^2 cancel for small t; log_se3 was wrong by 1e-8 at
    t = 1e-4 (and exp_se3 by 6e-13) before they were replaced by series there."""
    from scipy.linalg import expm

    rng = np.random.default_rng(8)
    for _ in range(20):
        axis = rng.normal(size=3)
        xi = np.concatenate([rng.normal(size=3), t * axis / np.linalg.norm(axis)])
        g = expm(lie.twist_hat(xi))  # Pade: accurate to rounding for this small norm
        assert np.max(np.abs(lie.exp_se3(xi) - g)) <= 5e-15
        assert np.max(np.abs(lie.log_se3(g) - xi)) <= 5e-15


@settings(max_examples=300, deadline=None)
@given(
    st.floats(0.0, 1e-9),
    st.tuples(finite, finite, finite).filter(lambda a: np.linalg.norm(a) > 1e-3),
    vec3,
)
def test_log_near_pi_random(d, axis, p):
    """Angles pi - 1e-9 .. pi: log inverts exp to rounding, |w| = angle, and the
    axis is right up to the sign that a half turn leaves free."""
    axis = np.array(axis) / np.linalg.norm(axis)
    t = np.pi - d
    R = lie.exp_so3(t * axis)
    w = lie.log_so3(R)
    assert abs(np.linalg.norm(w) - t) <= 1e-14
    assert min(np.linalg.norm(w - t * axis), np.linalg.norm(w + t * axis)) <= 1e-8
    assert np.max(np.abs(lie.exp_so3(w) - R)) <= 1e-14
    g = lie.transform(R, p)
    xi = lie.log_se3(g)
    assert np.linalg.norm(xi[3:]) <= np.pi + 1e-15  # |w| <= pi up to rounding
    assert np.max(np.abs(lie.exp_se3(xi) - g)) <= 1e-13


def test_adjoint_homomorphism_and_inverse():
    rng = np.random.default_rng(3)
    for _ in range(20):
        g, h = random_transform(rng), random_transform(rng)
        assert np.allclose(lie.adjoint(g @ h), lie.adjoint(g) @ lie.adjoint(h))
        assert np.allclose(lie.adjoint(lie.inverse(g)), np.linalg.inv(lie.adjoint(g)))
        assert np.allclose(lie.inverse(g) @ g, np.eye(4))


def test_adjoint_conjugates_twists():
    rng = np.random.default_rng(4)
    for _ in range(20):
        g, xi = random_transform(rng), rng.normal(size=6)
        lhs = g @ lie.twist_hat(xi) @ lie.inverse(g)
        assert np.allclose(lie.twist_vee(lhs), lie.adjoint(g) @ xi)


def test_ad_is_derivative_of_Ad():
    rng = np.random.default_rng(5)
    for _ in range(10):
        xi = rng.normal(size=6)
        h = 1e-6
        dAd = (lie.adjoint(lie.exp_se3(h * xi)) - lie.adjoint(lie.exp_se3(-h * xi))) / (2 * h)
        assert np.allclose(dAd, lie.ad(xi), atol=1e-8)
        eta = rng.normal(size=6)
        br = lie.twist_hat(xi) @ lie.twist_hat(eta) - lie.twist_hat(eta) @ lie.twist_hat(xi)
        assert np.allclose(lie.twist_vee(br), lie.ad(xi) @ eta)


def test_wrench_power_invariant_under_change_of_frame():
    rng = np.random.default_rng(6)
    g, xi_b, F_a = random_transform(rng), rng.normal(size=6), rng.normal(size=6)
    xi_a = lie.adjoint(g) @ xi_b
    F_b = lie.adjoint(g).T @ F_a
    assert np.isclose(F_a @ xi_a, F_b @ xi_b)


def test_planar_exp_and_adjoint_match_spatial():
    rng = np.random.default_rng(7)
    for _ in range(20):
        v = rng.normal(size=3)
        g2 = lie.exp_se2(v)
        g3 = lie.exp_se3(np.array([v[0], v[1], 0, 0, 0, v[2]]))
        assert np.allclose(g2[:2, :2], g3[:2, :2]) and np.allclose(g2[:2, 2], g3[:2, 3])
        Ad3 = lie.adjoint(g3)[np.ix_([0, 1, 5], [0, 1, 5])]
        assert np.allclose(lie.adjoint_se2(g2), Ad3)


def test_validity_checks():
    assert lie.is_transform(np.eye(4))
    bad = np.eye(4)
    bad[0, 0] = 1.1
    assert not lie.is_transform(bad)
    with pytest.raises(NotARigidTransform, match="orthonormal"):
        lie.check_transform(bad, "home")
    bad = np.eye(4)
    bad[3, 0] = 0.5
    with pytest.raises(NotARigidTransform, match="bottom row"):
        lie.check_transform(bad, "home")
    refl = np.diag([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(NotARigidTransform, match="reflection"):
        lie.check_transform(refl)
    with pytest.raises(ShapeError, match=r"home: expected shape \(4, 4\)"):
        lie.check_transform(np.eye(3), "home")
    nan = np.eye(4)
    nan[0, 3] = np.nan
    with pytest.raises(ValidationError, match="non-finite"):
        lie.check_transform(nan, "home")
    assert not lie.is_rotation(np.full((3, 3), np.inf))
