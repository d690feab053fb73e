"""The one Intelligent Driver Model (Treiber, Hennecke & Helbing 2000), vectorised, and the same
functions compiled for scalars (``*_jit``, called from the compiled traffic kernels)."""

from __future__ import annotations

import numpy as np
from numba import njit

NO_GAP = 1e9  # [m] gap used when there is no leader (its interaction term is < 1e-14 a)


def idm_acceleration(v, v0, gap, dv, a, b, T, s0, delta, b_max, gap_offset=0.0) -> np.ndarray:
    """IDM acceleration [m/s^2], vectorised.

    v: own speed [m/s]; v0: desired speed [m/s]; gap: bumper-to-bumper gap to the leader [m]
    (``NO_GAP`` or more when there is none); dv = v - v_leader [m/s]; a, b [m/s^2]; T [s];
    s0 [m]; delta; b_max [m/s^2]: result clipped to >= -b_max; gap_offset [m] added to both the
    desired and the actual gap (5 m with s0=5 m gives highway-env's centre-to-centre form).
    """
    v = np.maximum(v, 0.0)
    return idm_interaction(v, idm_free_term(v, v0, delta), gap, dv, a, 2.0 * np.sqrt(a * b), T,
                           s0 + gap_offset, b_max, gap_offset)


def idm_free_term(v, v0, delta):
    """The follower's free-road term 1 - (v / max(v0, 0.1))^delta of a speed v >= 0 [m/s]."""
    return 1.0 - np.power(v / np.maximum(v0, 0.1), delta)


def idm_interaction(v, free, gap, dv, a, two_sqrt_ab, T, s_base, b_max, gap_offset):
    """``idm_acceleration`` [m/s^2] from the follower's parts: speed v >= 0 [m/s], free term,
    two_sqrt_ab = 2 sqrt(a b) [m/s^2], s_base = s0 + gap_offset [m] (so a kernel computes
    them once per vehicle, not once per leader; same operations, same bits)."""
    s_star = s_base + np.maximum(0.0, v * T + v * dv / two_sqrt_ab)
    ratio = s_star / np.maximum(gap + gap_offset, 0.1)
    return np.minimum(np.maximum(a * (free - ratio * ratio), -b_max), a)


# Compiled for scalars (the compiled traffic kernels): the same operations in the same order;
# min / max propagate NaN as numpy's do (numba's scalar np.maximum / np.minimum cost ~10x more),
# and the numpy error model divides by zero into inf / nan.
def _maximum(x, y):
    """``np.maximum`` of two floats."""
    return x if (x >= y or x != x) else y


def _minimum(x, y):
    """``np.minimum`` of two floats."""
    return x if (x <= y or x != x) else y


def _free_term(v, v0, delta):
    return 1.0 - (v / maximum_jit(v0, 0.1)) ** delta


def _interaction(v, free, gap, dv, a, two_sqrt_ab, T, s_base, b_max, gap_offset):
    s_star = s_base + maximum_jit(0.0, v * T + v * dv / two_sqrt_ab)
    ratio = s_star / maximum_jit(gap + gap_offset, 0.1)
    return minimum_jit(maximum_jit(a * (free - ratio * ratio), -b_max), a)


_scalar = njit(cache=True, _nrt=False, error_model="numpy")
maximum_jit, minimum_jit = _scalar(_maximum), _scalar(_minimum)
idm_free_term_jit = _scalar(_free_term)  # idm_free_term of scalars
idm_interaction_jit = _scalar(_interaction)  # idm_interaction of scalars
