"""The state of one or many worlds of one scenario, stepped by one batch-generic kernel.

Vehicle arrays have shape ``batch + (N,)`` (ego = vehicle 0, padded slots inactive), per-world
arrays shape ``batch``: ``batch`` is ``()`` in the single env and ``(B,)`` in the vector env.
Random scenario events draw from a counter-based stream (``World.uniform``), so worlds stepped
together draw exactly what each would draw alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from ..traffic.neighbours import LaneFrame, lane_frame
from ..traffic.road import RoadGeometry
from ..traffic.state import Traffic

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1, _M2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)
_VEHICLE, _STREAM = np.uint64(0xD6E8FEB86659FD93), np.uint64(0xA0761D6478BD642F)


def _mix(z: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser (Steele, Lea & Flood 2014) on uint64 arrays."""
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def counter_uniform(key: np.ndarray, tick: np.ndarray, n: int, stream: int) -> np.ndarray:
    """U[0, 1) draws of shape ``key.shape + (n,)``, a pure function of (key, tick, vehicle,
    stream): key, tick have the batch shape (uint64 / int)."""
    with np.errstate(over="ignore"):
        base = _mix(np.asarray(key, dtype=np.uint64) + np.asarray(tick).astype(np.uint64) * _GOLDEN
                    + np.uint64(stream) * _STREAM)
        z = _mix(base[..., None] + np.arange(1, n + 1, dtype=np.uint64) * _VEHICLE)
    return (z >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


@dataclass
class Spawn:
    """A freshly spawned unbatched world (shapes (N,)): traffic (ego = 0), driver ``styles``
    (-1: ego), lateral ``intentions`` and the scenario's per-vehicle state (or None)."""

    traffic: Traffic
    styles: np.ndarray
    intentions: np.ndarray
    scenario: Any = None


@dataclass
class World:
    """Traffic, lane frame and scenario state of ``batch`` worlds sharing one road.

    ``styles`` (driver style index, -1: ego / padding) and ``intentions`` (KEEP / LEFT / RIGHT)
    are hidden per-vehicle truths; ``scenario`` is the scenario's own per-vehicle state (a
    dataclass of ``batch + (N,)`` arrays, or None); ``time`` [s], ``ticks`` (simulation ticks
    since reset), ``key`` (event-stream key, uint64) and ``progress`` [m] are per world.
    ``log`` collects event dicts in the single env (None: events are not recorded).
    """

    geometry: RoadGeometry
    traffic: Traffic
    frame: LaneFrame
    styles: np.ndarray
    intentions: np.ndarray
    scenario: Any
    time: np.ndarray
    ticks: np.ndarray
    key: np.ndarray
    progress: np.ndarray
    log: list[dict] | None = field(default=None, repr=False)

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return self.traffic.x.shape[:-1]

    @property
    def ego_lane(self) -> np.ndarray:
        """The ego's nearest lane id, shape ``batch``."""
        return self.frame.nearest[..., 0]

    def refresh_frame(self) -> None:
        self.frame = lane_frame(self.geometry, self.traffic, hint=self.frame)

    def uniform(self, stream: int) -> np.ndarray:
        """This tick's U[0, 1) draw of every vehicle for event ``stream`` (an int the scenario
        picks per kind of draw), shape ``batch + (N,)``."""
        return counter_uniform(self.key, self.ticks, self.traffic.n, stream)

    def record(self, kind: str, mask: np.ndarray, **values: np.ndarray) -> None:
        """Log one event per vehicle in ``mask`` (single env only; values per vehicle)."""
        if self.log is None or not np.any(mask):
            return
        for i in np.flatnonzero(mask):
            event = {"type": kind, "time": float(self.time), "vehicle": int(i)}
            event.update({k: float(np.broadcast_to(v, mask.shape)[i]) for k, v in values.items()})
            self.log.append(event)


class WorldOwner:
    """The arrays an env holding ``self.world`` shows its action and observation types."""

    world: World

    @property
    def traffic(self) -> Traffic:
        """The traffic arrays (batch + (N,)) of the current episode(s) (ego = vehicle 0)."""
        return self.world.traffic

    @property
    def _frame(self) -> LaneFrame:
        return self.world.frame

    @_frame.setter
    def _frame(self, frame: LaneFrame) -> None:
        self.world.frame = frame


def pad_vehicles(a: np.ndarray, n: int, fill: Any = 0) -> np.ndarray:
    """``a`` (…, M) padded with ``fill`` to (…, n) along its last axis (M <= n)."""
    a = np.asarray(a)
    m = a.shape[-1]
    if m > n:
        raise ValueError(f"a world of {m} vehicles does not fit {n} slots")
    if m == n:
        return a
    pad = np.full(a.shape[:-1] + (n - m,), fill, dtype=a.dtype)
    return np.concatenate([a, pad], axis=-1)


def dataclass_arrays(obj: Any) -> dict[str, np.ndarray]:
    """The array fields of a dataclass instance, by name."""
    return {f.name: getattr(obj, f.name) for f in fields(obj)}
