"""Taylor jets (gforce.rolling.jets): exact derivatives checked against finite
differences and closed forms."""

import math

import numpy as np
import pytest

from gforce.rolling import jets as jt


def fd_hessian(F, x, h=1e-4):
    n = x.size
    H = np.empty((n, n))
    E = np.eye(n) * h
    for i in range(n):
        for j in range(n):
            H[i, j] = (F(x + E[i] + E[j]) - F(x + E[i] - E[j]) - F(x - E[i] + E[j])
                       + F(x - E[i] - E[j])) / (4 * h * h)
    return H


def test_elementary_functions_match_closed_form_derivatives():
    x = jt.variables([0.7], order=4)[0]
    cases = [
        (jt.sin(x), [math.sin, math.cos, lambda a: -math.sin(a), lambda a: -math.cos(a)]),
        (jt.exp(x), [math.exp] * 4),
        (jt.log(x), [math.log, lambda a: 1 / a, lambda a: -1 / a**2, lambda a: 2 / a**3]),
        (jt.sqrt(x), [math.sqrt, lambda a: 0.5 * a**-0.5, lambda a: -0.25 * a**-1.5,
                      lambda a: 0.375 * a**-2.5]),
        (jt.arctan(x), [math.atan, lambda a: 1 / (1 + a * a), lambda a: -2 * a / (1 + a * a) ** 2,
                        lambda a: (6 * a * a - 2) / (1 + a * a) ** 3]),
    ]
    for j, ds in cases:
        d = j
        for k, f in enumerate(ds):
            assert d.value == pytest.approx(f(0.7), rel=1e-13, abs=1e-14), (k, f)
            d = d.derivative(0)


def test_multivariate_second_derivatives_against_finite_differences():
    def F(u):
        return (np.sin(u[0]) * u[1] ** 2 / (1 + u[0] * u[1]) + np.arctan(u[1] * u[2])
                + np.sqrt(u[1]) * np.exp(u[0] - u[2]))

    x0 = np.array([0.3, 0.5, -0.2])
    J = F(jt.variables(x0, 2))
    H = np.array([[J.derivative(i).derivative(j).value for j in range(3)] for i in range(3)])
    assert np.allclose(H, fd_hessian(F, x0), rtol=1e-6, atol=1e-7)
    assert np.allclose(H, H.T, atol=1e-14)  # the jet's mixed partials are exact and symmetric


def test_batched_jets_broadcast_like_numpy():
    X = jt.variables(np.array([[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]]), 2)
    f = np.cos(X[..., 0]) * X[..., 1]
    assert f.shape == (3,)
    for b, (a, c) in enumerate([(0.1, 0.2), (0.3, 0.4), (0.5, 0.6)]):
        assert f[b].derivative(0).derivative(1).value == pytest.approx(-math.sin(a))
        assert f[b].derivative(0).derivative(0).value == pytest.approx(-math.cos(a) * c)


def test_partials_and_truncation():
    x = jt.variables([1.0, 2.0], 3)
    f = x[0] ** 2 * x[1]
    D = f.partials()
    idx = f.space.index
    assert D[idx[(2, 1)]] == pytest.approx(2.0)  # d^3 f / dx0^2 dx1
    assert f.truncate(1).order == 1 and f.truncate(1).value == pytest.approx(2.0)
    with pytest.raises(ValueError):
        x[0].truncate(0).derivative(0)
