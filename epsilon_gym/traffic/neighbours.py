"""Lane membership and leader / follower search by lane and sorted s (no all-pairs scan)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .frenet import lane_curvature, lane_heading, to_frenet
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


def _scan(occ_sorted: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """For each sorted position: the next member strictly after it and the previous strictly
    before it (positions; n / -1 when none)."""
    pos = np.arange(n)
    nxt = np.empty(occ_sorted.shape, dtype=np.int64)
    prv = np.empty(occ_sorted.shape, dtype=np.int64)
    nxt[..., -1] = n
    prv[..., 0] = -1
    after = np.where(occ_sorted, pos, n)[..., :0:-1]  # reversed, without position 0
    nxt[..., :-1] = np.minimum.accumulate(after, axis=-1)[..., ::-1]
    prv[..., 1:] = np.maximum.accumulate(np.where(occ_sorted, pos, -1)[..., :-1], axis=-1)
    return nxt, prv


def sorted_neighbours(s: np.ndarray, occ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Leader and follower of every vehicle among the occupants of one lane.

    s, occ: ``batch + (N,)`` positions along the lane [m] and membership. For each vehicle (member
    or not) returns the index of the nearest member strictly ahead / behind in sorted order, -1
    if none. O(N log N) per lane: one sort and two running min/max scans.
    """
    shape = s.shape
    n = shape[-1]
    s2 = s.reshape(-1, n)  # every batch row and lane as one row of a 2-D problem
    order = np.argsort(s2, axis=-1, kind="stable")
    rows = np.arange(s2.shape[0])[:, None]
    occ_sorted = occ.reshape(-1, n)[rows, order]
    nxt, prv = _scan(occ_sorted, n)
    lead_sorted = np.where(nxt < n, order[rows, np.minimum(nxt, n - 1)], -1)
    foll_sorted = np.where(prv >= 0, order[rows, np.maximum(prv, 0)], -1)
    leader = np.empty_like(lead_sorted)
    follower = np.empty_like(foll_sorted)
    leader[rows, order] = lead_sorted
    follower[rows, order] = foll_sorted
    return leader.reshape(shape), follower.reshape(shape)


def lane_frame(road: RoadGeometry, tr: Traffic) -> LaneFrame:
    """Project every vehicle on every lane and find its neighbours there."""
    half_w = 0.5 * np.asarray(tr.width)[..., None]
    if road.parallel_x:  # all lanes straight along +x: one fused computation for every lane
        s = tr.x[..., None] - road._x0
        d = road._y0 - tr.y[..., None]
        dpsi = np.broadcast_to(-tr.heading[..., None], s.shape)
        kappa = np.zeros(s.shape)
    else:
        parts = [to_frenet(lane, tr.x, tr.y) for lane in road.lanes]
        s = np.stack([p[0] for p in parts], axis=-1)
        d = np.stack([p[1] for p in parts], axis=-1)
        pairs = list(zip(road.lanes, parts, strict=True))
        dpsi = np.stack([-(tr.heading - lane_heading(ln, p[0])) for ln, p in pairs], axis=-1)
        kappa = np.stack([lane_curvature(ln, p[0]) for ln, p in pairs], axis=-1)
    x = tr.x[..., None]
    on = ((x >= road._x0 - 1.0) & (x <= road._x1 + np.where(road._ends, 0.0, 1.0))
          & tr.active[..., None])
    occ = on & (np.abs(d) < 0.5 * road._w + half_w - OVERLAP_MIN)
    # neighbours on every lane at once: lanes become a batch axis
    lead, foll = sorted_neighbours(np.swapaxes(s, -1, -2), np.swapaxes(occ, -1, -2))
    nearest = np.argmin(np.where(on, np.abs(d), np.inf), axis=-1)
    return LaneFrame(s, d, dpsi, kappa, occ, on, np.swapaxes(lead, -1, -2),
                     np.swapaxes(foll, -1, -2), nearest)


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


def gather_rows(table: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``table[..., idx[..., i], :]``: rows of a (…, N, K) table picked per batch (idx (…, M))."""
    if table.ndim == 2:
        return table[idx]
    if idx.shape[:-1] != table.shape[:-2]:
        return np.take_along_axis(table, idx[..., None], axis=-2)
    k = table.shape[-1]
    return table.reshape(-1, k)[idx + _offsets(table.shape[:-2], table.shape[-2])]


def take_lane(a: np.ndarray, lane: np.ndarray) -> np.ndarray:
    """``a[..., i, lane[..., i]]``: pick per vehicle one lane's entry of a (…, N, L) array."""
    if a.ndim == 2:  # unbatched fast path
        return a[np.arange(a.shape[0]), lane]
    n, lanes = a.shape[-2:]
    if lane.shape != a.shape[:-1]:
        return np.take_along_axis(a, lane[..., None], axis=-1)[..., 0]
    return gather_last(a.reshape(a.shape[:-2] + (n * lanes,)), lane + _offsets((n,), lanes)[:, 0])


def take_vehicle(a: np.ndarray, idx: np.ndarray, fill: float = 0.0) -> np.ndarray:
    """``a[..., idx]`` along the vehicle axis, ``fill`` where idx is -1.

    ``a`` is (N,) (e.g. driver parameters shared by the batch) or has idx's batch shape.
    """
    a = np.asarray(a)
    safe = np.maximum(idx, 0)
    out = gather_last(a, safe)
    return np.where(idx >= 0, out, fill)
