"""Bernstein / Bézier algebra on the unit parameter u in [0, 1], and the scaled piece form.

A Bézier piece of degree n over t in [t0, t0 + T] is p(t) = sum_j B_j(u) c_j with u = (t - t0)/T.
SSC optimises *scaled* control points x_j = c_j / T (Ding et al.; EPSILON's ``bezier.h``), for
which every derivative reads p^(k)(t) = T^(1-k) sum_j B^(k)_j(u) x_j, where B^(k)_j is the k-th
u-derivative of the Bernstein basis. ``control points`` below are always along the last axis.
"""

from __future__ import annotations

from functools import cache
from math import comb

import numpy as np


def bernstein_basis(n: int, u) -> np.ndarray:
    """Bernstein basis of degree n at parameters u (any shape): array ``u.shape + (n+1,)``."""
    u = np.asarray(u, dtype=float)[..., None]
    j = np.arange(n + 1)
    binom = np.array([comb(n, k) for k in range(n + 1)], dtype=float)
    return binom * u**j * (1.0 - u) ** (n - j)


@cache
def derivative_matrix(n: int, k: int = 1) -> np.ndarray:
    """(n-k+1, n+1) matrix mapping degree-n control points to those of the k-th u-derivative
    (the hodograph): one step is c'_j = n (c_{j+1} - c_j)."""
    m = np.eye(n + 1)
    for deg in range(n, n - k, -1):
        step = np.zeros((deg, deg + 1))
        idx = np.arange(deg)
        step[idx, idx] = -deg
        step[idx, idx + 1] = deg
        m = step @ m
    m.setflags(write=False)
    return m


def derivative_control_points(ctrl, k: int = 1) -> np.ndarray:
    """Control points of the k-th u-derivative of the Bézier curve with control points ``ctrl``."""
    ctrl = np.asarray(ctrl, dtype=float)
    return ctrl @ derivative_matrix(ctrl.shape[-1] - 1, k).T


def bezier_eval(ctrl, u, k: int = 0) -> np.ndarray:
    """k-th u-derivative of the curve(s) ``ctrl`` (..., n+1) at parameters u (m,): (..., m)."""
    ctrl = np.asarray(ctrl, dtype=float)
    n = ctrl.shape[-1] - 1
    if k > n:
        return np.zeros(ctrl.shape[:-1] + np.shape(u))
    dc = derivative_control_points(ctrl, k) if k else ctrl
    return dc @ bernstein_basis(n - k, u).T


@cache
def bernstein_to_power_matrix(n: int) -> np.ndarray:
    """(n+1, n+1) matrix M with power coefficients a = M c, p(u) = sum_i a_i u^i (ascending):
    M[i, j] = C(n, j) C(n-j, i-j) (-1)^(i-j) for i >= j."""
    m = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        for j in range(i + 1):
            m[i, j] = comb(n, j) * comb(n - j, i - j) * (-1) ** (i - j)
    m.setflags(write=False)
    return m


def bezier_to_power(ctrl) -> np.ndarray:
    """Power-basis coefficients (ascending in u) of the Bézier curve(s) ``ctrl`` (..., n+1)."""
    ctrl = np.asarray(ctrl, dtype=float)
    return ctrl @ bernstein_to_power_matrix(ctrl.shape[-1] - 1).T


@cache
def bernstein_gram(m: int) -> np.ndarray:
    """G[a, b] = int_0^1 B^m_a(u) B^m_b(u) du = C(m,a) C(m,b) / ((2m+1) C(2m, a+b))."""
    g = np.empty((m + 1, m + 1))
    for a in range(m + 1):
        for b in range(m + 1):
            g[a, b] = comb(m, a) * comb(m, b) / ((2 * m + 1) * comb(2 * m, a + b))
    g.setflags(write=False)
    return g


@cache
def derivative_sq_hessian(n: int = 5, k: int = 3) -> np.ndarray:
    """Q (n+1, n+1) with int_0^1 (d^k p/du^k)^2 du = c^T Q c for degree-n control points c."""
    d = derivative_matrix(n, k)
    q = d.T @ bernstein_gram(n - k) @ d
    q.setflags(write=False)
    return q


def jerk_hessian(duration: float, n: int = 5) -> np.ndarray:
    """Hessian H of the integrated squared jerk of one scaled piece: int_0^T (p''')^2 dt = x^T H x
    with x the scaled control points (x_j = c_j / T). Since p''' = T^-2 sum B'''_j x_j and
    dt = T du, H = Q / T^3 with Q = ``derivative_sq_hessian(n, 3)``."""
    return derivative_sq_hessian(n, 3) / duration**3


def scaled_eval(x, duration: float, u, k: int = 0) -> np.ndarray:
    """k-th time derivative at u of the scaled piece(s) x (..., n+1) of duration T [s]:
    p^(k)(t) = T^(1-k) sum_j B^(k)_j(u) x_j."""
    return duration ** (1 - k) * bezier_eval(x, u, k)


def scaled_derivative_rows(n: int, k: int, duration: float) -> np.ndarray:
    """(n-k+1, n+1) rows mapping scaled control points to the control points of p^(k)(t)
    (position k=0: T I; velocity k=1: n Δx; acceleration k=2: n(n-1) Δ²x / T; ...)."""
    return duration ** (1 - k) * derivative_matrix(n, k)
