"""Bernstein / Bézier algebra against numerical differentiation and quadrature."""

import numpy as np
import pytest

from epsilon_gym.planners.ssc import bezier as bz


@pytest.fixture
def ctrl():
    return np.random.default_rng(0).normal(size=(3, 6)) * 5.0


def test_basis_is_partition_of_unity():
    u = np.linspace(0, 1, 11)
    for n in (1, 3, 5):
        assert np.allclose(bz.bernstein_basis(n, u).sum(-1), 1.0)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_derivative_control_points_match_finite_differences(ctrl, k):
    u = np.linspace(0.05, 0.95, 19)
    h = 1e-3
    f = lambda uu: bz.bezier_eval(ctrl, uu)  # noqa: E731
    num = {1: (f(u + h) - f(u - h)) / (2 * h),
           2: (f(u + h) - 2 * f(u) + f(u - h)) / h**2,
           3: (f(u + 2 * h) - 2 * f(u + h) + 2 * f(u - h) - f(u - 2 * h)) / (2 * h**3)}[k]
    exact = bz.bezier_eval(bz.derivative_control_points(ctrl, k), u)
    assert np.allclose(exact, num, rtol=1e-4, atol=1e-3 * k)
    assert np.allclose(bz.bezier_eval(ctrl, u, k), exact)


def test_bezier_to_power_basis(ctrl):
    u = np.linspace(0, 1, 13)
    coef = bz.bezier_to_power(ctrl)  # ascending powers
    poly = np.stack([np.polyval(c[::-1], u) for c in coef])
    assert np.allclose(poly, bz.bezier_eval(ctrl, u), atol=1e-9)


def test_scaled_piece_derivatives_in_time():
    rng = np.random.default_rng(1)
    x, T = rng.normal(size=6) * 10, 0.7
    t = np.linspace(0.05, 0.65, 9)
    h = 1e-4
    p = lambda tt: bz.scaled_eval(x, T, tt / T)  # noqa: E731
    # real control points are T * x
    assert np.allclose(p(t), bz.bezier_eval(T * x, t / T))
    assert np.allclose(bz.scaled_eval(x, T, t / T, 1), (p(t + h) - p(t - h)) / (2 * h),
                       rtol=1e-5, atol=1e-5)
    v = lambda tt: bz.scaled_eval(x, T, tt / T, 1)  # noqa: E731
    assert np.allclose(bz.scaled_eval(x, T, t / T, 2), (v(t + h) - v(t - h)) / (2 * h),
                       rtol=1e-5, atol=1e-4)
    rows = bz.scaled_derivative_rows(5, 2, T)
    assert np.allclose(rows @ x, bz.derivative_control_points(T * x, 2) / T**2)


def test_jerk_hessian_matches_quadrature():
    rng = np.random.default_rng(2)
    x, T = rng.normal(size=6), 0.8
    u = np.linspace(0, 1, 20001)
    jerk = bz.scaled_eval(x, T, u, 3)
    integral = np.trapezoid(jerk**2, u * T)
    assert np.isclose(x @ bz.jerk_hessian(T) @ x, integral, rtol=1e-6)
    q = bz.derivative_sq_hessian(5, 3)
    assert np.allclose(q, q.T) and np.linalg.eigvalsh(q).min() > -1e-9
