"""The one Intelligent Driver Model (Treiber, Hennecke & Helbing 2000)."""

from __future__ import annotations

import numpy as np

NO_GAP = 1e9  # [m] gap used when there is no leader (its interaction term is < 1e-14 a)


def idm_acceleration(v, v0, gap, dv, a, b, T, s0, delta, b_max, gap_offset=0.0) -> np.ndarray:
    """IDM acceleration [m/s^2], vectorised.

    v: own speed [m/s]; v0: desired speed [m/s]; gap: bumper-to-bumper gap to the leader [m]
    (``NO_GAP`` or more when there is none); dv = v - v_leader [m/s]; a, b [m/s^2]; T [s];
    s0 [m]; delta; b_max [m/s^2]: result clipped to >= -b_max; gap_offset [m] added to both the
    desired and the actual gap (5 m with s0=5 m gives highway-env's centre-to-centre form).
    """
    v = np.maximum(v, 0.0)
    free = 1.0 - np.power(v / np.maximum(v0, 0.1), delta)
    s_star = s0 + gap_offset + np.maximum(0.0, v * T + v * dv / (2.0 * np.sqrt(a * b)))
    ratio = s_star / np.maximum(gap + gap_offset, 0.1)
    return np.minimum(np.maximum(a * (free - ratio * ratio), -b_max), a)
