"""Lane membership and leader / follower search by lane and sorted s (no all-pairs scan)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import backend, frame_jit
from .frenet import frenet_on_lanes
from .road import RoadGeometry
from .state import Traffic

OVERLAP_MIN = 0.3  # [m] how far a body must reach into a lane to count as occupying it


@dataclass
class LaneFrame:
    """Every vehicle seen from every lane, shapes ``batch + (N, L)``.

    ``s``, ``d`` [m]: Frenet coordinates on each lane (d left-positive); ``dpsi`` [rad]: heading
    offset from each lane (left-positive); ``kappa`` [1/m]: lane curvature at s; ``occ``: the
    vehicle's body reaches into the lane; ``on``: the lane's extent covers the vehicle;
    ``leader``/``follower``: index of the nearest occupant ahead/behind on that lane, -1 if none;
    ``nearest`` (batch + (N,)): the lane whose centre line is closest.
    """

    s: np.ndarray
    d: np.ndarray
    dpsi: np.ndarray
    kappa: np.ndarray
    occ: np.ndarray
    on: np.ndarray
    leader: np.ndarray
    follower: np.ndarray
    nearest: np.ndarray
    parallel: bool = False  # all lanes straight along +x: kappa is 0, dpsi is -heading on each


def _neighbours_by_lane(s: np.ndarray, occ: np.ndarray,
                        one_order: bool) -> tuple[np.ndarray, np.ndarray]:
    """Leader and follower on every lane, ``batch + (N, L)`` in and out (see
    ``sorted_neighbours``). ``one_order``: s orders the vehicles alike on every lane (parallel
    lanes with one start), so one sort serves all lanes.

    Position-major running min / max over codes ``(k << bits) + vehicle + 1`` of the members at
    sorted positions k: the code of the next member ahead (behind) carries its index in its low
    bits, 0 there meaning none."""
    n, lanes = s.shape[-2:]
    rows = s.size // (n * lanes)
    if one_order:  # (N, rows, 1): sorted position k of every batch row
        order = np.argsort(s[..., 0].reshape(rows, n), axis=-1, kind="stable").T[..., None]
    else:  # (N, rows, L)
        order = np.argsort(s.reshape(rows, n, lanes), axis=1, kind="stable").transpose(1, 0, 2)
    # flat index of (sorted position k, row, lane) in the batch + (N, L) layout
    cell = (order + _offsets((rows,), n)) * lanes + _lane_ids(lanes)
    occ_sorted = occ.reshape(-1)[cell]
    bits = int(n + 1).bit_length()
    code = _position_codes(n, bits) + (order + 1)  # (N, rows, 1 or L)
    nxt = np.empty(occ_sorted.shape, dtype=np.int64)
    prv = np.empty(occ_sorted.shape, dtype=np.int64)
    nxt[-1] = 0
    prv[0] = 0
    # strictly ahead: running min from the front over positions k+1.., reversed
    np.minimum.accumulate(np.where(occ_sorted[:0:-1], code[:0:-1], n << bits), axis=0,
                          out=nxt[-2::-1])
    np.maximum.accumulate(np.where(occ_sorted[:-1], code[:-1], 0), axis=0, out=prv[1:])
    mask = (1 << bits) - 1
    leader = np.empty(s.size, dtype=np.int64)
    follower = np.empty(s.size, dtype=np.int64)
    leader[cell] = (nxt & mask) - 1
    follower[cell] = (prv & mask) - 1
    return leader.reshape(s.shape), follower.reshape(s.shape)


@lru_cache(maxsize=64)
def _position_codes(n: int, bits: int) -> np.ndarray:
    """``arange(n) << bits`` shaped (n, 1, 1) (read-only, cached)."""
    codes = (np.arange(n, dtype=np.int64) << bits).reshape(n, 1, 1)
    codes.flags.writeable = False
    return codes


@lru_cache(maxsize=64)
def _lane_ids(lanes: int) -> np.ndarray:
    """``arange(lanes)`` (read-only, cached)."""
    ids = np.arange(lanes)
    ids.flags.writeable = False
    return ids


def sorted_neighbours(s: np.ndarray, occ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Leader and follower of every vehicle among the occupants of one lane.

    s, occ: ``batch + (N,)`` positions along the lane [m] and membership. For each vehicle (member
    or not) returns the index of the nearest member strictly ahead / behind in sorted order, -1
    if none. O(N log N) per lane: one sort and two running min/max scans.
    """
    lead, foll = _neighbours_by_lane(s[..., None], occ[..., None], True)
    return lead[..., 0], foll[..., 0]


def lane_frame(road: RoadGeometry, tr: Traffic, hint: LaneFrame | None = None) -> LaneFrame:
    """Project every vehicle on every lane and find its neighbours there (the compiled kernel
    ``frame_jit.lane_frame_jit`` unless ``backend`` selects the numpy reference). ``hint``: the
    frame of the same vehicles a tick earlier, which makes the kernel's sort cheaper (the
    result is the same with or without it)."""
    if backend.jit_enabled():
        return frame_jit.lane_frame_jit(road, tr, hint)
    return _lane_frame_numpy(road, tr)


def _lane_frame_numpy(road: RoadGeometry, tr: Traffic) -> LaneFrame:
    """The numpy reference of ``lane_frame``."""
    half_w = 0.5 * np.asarray(tr.width)[..., None]
    x = tr.x[..., None]
    if road.parallel_x:  # all lanes straight along +x: one fused computation for every lane
        s = x - road._x0
        d = road._y0 - tr.y[..., None]
        dpsi = np.empty(s.shape)
        dpsi[...] = -tr.heading[..., None]
        kappa = np.zeros(s.shape)
    else:
        s, d, dpsi, kappa = frenet_on_lanes(road.lanes, tr.x, tr.y, tr.heading)
    on = (x >= road._on_lo) & (x <= road._on_hi) & tr.active[..., None]
    abs_d = np.abs(d)
    occ = on & (abs_d < road._half_w + half_w - OVERLAP_MIN)
    lead, foll = _neighbours_by_lane(s, occ, road._one_order)
    nearest = np.argmin(np.where(on, abs_d, np.inf), axis=-1)
    return LaneFrame(s, d, dpsi, kappa, occ, on, lead, foll, nearest,
                     parallel=road.parallel_x)


@lru_cache(maxsize=256)
def _offsets(batch: tuple[int, ...], stride: int) -> np.ndarray:
    """``arange(prod(batch)) * stride`` shaped ``batch + (1,)`` (read-only, cached)."""
    off = (np.arange(int(np.prod(batch, dtype=np.int64))) * stride).reshape(batch + (1,))
    off.flags.writeable = False
    return off


def gather_last(a: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``take_along_axis(a, idx, axis=-1)`` for ``idx`` with ``a``'s batch shape, by one flat
    fancy index (numpy's version costs several microseconds of index building per call, and the
    planner calls it thousands of times per decision)."""
    if a.ndim == 1:
        return a[idx]
    if idx.shape[:-1] != a.shape[:-1]:
        return np.take_along_axis(a, idx, axis=-1)
    return a.reshape(-1)[idx + _offsets(a.shape[:-1], a.shape[-1])]


def take_lane(a: np.ndarray, lane: np.ndarray) -> np.ndarray:
    """``a[..., i, lane[..., i]]``: pick per vehicle one lane's entry of a (…, N, L) array."""
    if lane.shape != a.shape[:-1]:
        return np.take_along_axis(a, lane[..., None], axis=-1)[..., 0]
    return a.reshape(-1)[lane + _offsets(lane.shape, a.shape[-1])[..., 0]]


def take_vehicle(a: np.ndarray, idx: np.ndarray, fill: float = 0.0) -> np.ndarray:
    """``a[..., idx]`` along the vehicle axis, ``fill`` where idx is -1.

    ``a`` is (N,) (e.g. driver parameters shared by the batch) or has idx's batch shape.
    """
    a = np.asarray(a)
    safe = np.maximum(idx, 0)
    out = gather_last(a, safe)
    return np.where(idx >= 0, out, fill)
