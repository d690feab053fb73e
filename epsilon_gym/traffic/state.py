"""Vehicle state and driver parameters as a struct of arrays.

Every field has shape ``batch_shape + (N,)``: the env uses one batch row, the planner stacks
hundreds of imagined futures on the leading axis. Driver-parameter fields may instead have shape
``(N,)`` and broadcast over the batch. Units are SI; positions and headings are in the world
frame (highway-env's: x forward, y down, heading positive toward +y).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from functools import lru_cache
from typing import Any

import numpy as np

# Lateral intentions (hidden in the env, estimated by the planner).
KEEP, LEFT, RIGHT = 0, 1, 2


@dataclass
class Traffic:
    """All vehicles of one (batched) world.

    State: ``x, y`` [m], ``heading`` [rad], ``speed`` [m/s], ``accel`` [m/s^2] and ``steer``
    [rad] (last applied commands), ``lane``/``target_lane`` (lane ids, int), ``lc_timer`` [s]
    until the next MOBIL decision, ``accel_cmd``/``steer_cmd`` (NaN: let IDM / pure pursuit
    decide; a number overrides the model for that vehicle), ``mobil`` (bool: MOBIL may choose
    the target lane), ``crashed`` and ``active`` (bool; inactive slots are ignored).

    Driver parameters: ``length``, ``width`` [m]; IDM ``v0`` desired speed [m/s], ``a`` max
    acceleration, ``b`` comfortable deceleration [m/s^2], ``T`` time headway [s], ``s0`` minimum
    bumper gap [m], ``delta`` exponent, ``b_max`` hardest braking [m/s^2], ``gap_offset`` [m]
    added to desired and actual gap (0: Treiber's IDM; 5 with s0=5 reproduces highway-env's
    centre-to-centre gap); MOBIL ``politeness``, ``lc_threshold`` [m/s^2], ``b_safe`` [m/s^2];
    pure-pursuit ``lookahead_time`` [s]; ``lc_delay`` [s] between MOBIL decisions.
    """

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    steer: np.ndarray
    lane: np.ndarray
    target_lane: np.ndarray
    lc_timer: np.ndarray
    accel_cmd: np.ndarray
    steer_cmd: np.ndarray
    mobil: np.ndarray
    crashed: np.ndarray
    active: np.ndarray
    length: np.ndarray
    width: np.ndarray
    v0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    T: np.ndarray
    s0: np.ndarray
    delta: np.ndarray
    b_max: np.ndarray
    gap_offset: np.ndarray
    politeness: np.ndarray
    lc_threshold: np.ndarray
    b_safe: np.ndarray
    lookahead_time: np.ndarray
    lc_delay: np.ndarray

    @property
    def n(self) -> int:
        return self.x.shape[-1]

    def copy(self) -> Traffic:
        return replace(self, **{f.name: np.array(getattr(self, f.name)) for f in fields(self)})

    def tile(self, batch: int) -> Traffic:
        """A batch of ``batch`` identical copies of an unbatched (N,) world: shapes (batch, N)."""
        out = {}
        for f in fields(self):
            v = np.asarray(getattr(self, f.name))
            out[f.name] = np.array(np.broadcast_to(v, (batch,) + v.shape[-1:]))
        return Traffic(**out)

    def concat(self, other: Traffic) -> Traffic:
        """An unbatched world of ``self``'s vehicles followed by ``other``'s."""
        def full(tr: Traffic, name: str) -> np.ndarray:
            v = np.asarray(getattr(tr, name))
            return v if v.shape == tr.x.shape else np.broadcast_to(v, tr.x.shape)

        return Traffic(**{f.name: np.concatenate([full(self, f.name), full(other, f.name)])
                          for f in fields(self)})

    def select(self, idx) -> Traffic:
        """The vehicles ``idx`` (last axis) of every field."""
        return Traffic(**{f.name: np.asarray(getattr(self, f.name))[..., idx]
                          for f in fields(self)})


def take_rows(obj: Any, rows: np.ndarray, min_ndim: int = 2) -> Any:
    """A copy of the dataclass ``obj`` (or None) whose batch arrays hold only the batch rows
    ``rows`` (one batch axis, first): array fields of ``min_ndim`` or more dimensions are
    indexed (2 for per-vehicle arrays ``(B, N, ...)``, whose ``(N,)`` fields are shared by the
    batch; 1 for per-world ``(B,)`` arrays); the other fields are kept."""
    if obj is None:
        return None
    return replace(obj, **{f.name: getattr(obj, f.name)[rows] for f in fields(obj)
                           if isinstance(getattr(obj, f.name), np.ndarray)
                           and getattr(obj, f.name).ndim >= min_ndim})


_DEFAULTS = dict(
    x=0.0, y=0.0, heading=0.0, speed=0.0, accel=0.0, steer=0.0, lane=0, target_lane=0,
    lc_timer=0.0, accel_cmd=np.nan, steer_cmd=np.nan, mobil=True, crashed=False, active=True,
    length=5.0, width=2.0, v0=30.0, a=1.4, b=2.0, T=1.5, s0=2.0, delta=4.0, b_max=6.0,
    gap_offset=0.0, politeness=0.5, lc_threshold=0.1, b_safe=2.0, lookahead_time=1.2,
    lc_delay=1.0,
)
_INTS, _BOOLS = ("lane", "target_lane"), ("mobil", "crashed", "active")
_DTYPES = {k: np.dtype(np.int64 if k in _INTS else bool if k in _BOOLS else float)
           for k in _DEFAULTS}


@lru_cache(maxsize=64)
def _default_arrays(n: int) -> dict[str, np.ndarray]:
    """Every field's default for n vehicles (read-only; ``make_traffic`` copies them)."""
    out = {k: np.full(n, np.asarray(v, dtype=_DTYPES[k])) for k, v in _DEFAULTS.items()}
    for arr in out.values():
        arr.flags.writeable = False
    return out


def make_traffic(n: int, **values) -> Traffic:
    """An unbatched world of n vehicles with neutral defaults, overridden by ``values``
    (scalars fill the n slots; an array of shape ``(..., n)`` or ``(..., 1)`` is copied,
    broadcast along its last axis)."""
    unknown = values.keys() - _DEFAULTS.keys()
    if unknown:
        raise ValueError(f"unknown Traffic fields {sorted(unknown)}; allowed: {sorted(_DEFAULTS)}")
    out = {}
    for k, default in _default_arrays(n).items():
        if k not in values:
            out[k] = default.copy()
            continue
        v, dtype = values[k], _DTYPES[k]
        if isinstance(v, np.ndarray) and v.shape == (n,):
            out[k] = v.astype(dtype)  # always a copy
            continue
        arr = np.asarray(v, dtype=dtype)
        out[k] = np.array(np.broadcast_to(arr, arr.shape[:-1] + (n,)) if arr.ndim
                          else np.full(n, arr))
    return Traffic(**out)
