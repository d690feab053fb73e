"""Lane membership and leader / follower search by lane and sorted s (no all-pairs scan)."""

from __future__ import annotations

from dataclasses import dataclass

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


def sorted_neighbours(s: np.ndarray, occ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Leader and follower of every vehicle among the occupants of one lane.

    s, occ: ``batch + (N,)`` positions along the lane [m] and membership. For each vehicle (member
    or not) returns the index of the nearest member strictly ahead / behind in sorted order, -1
    if none. O(N log N) per lane: one sort and two running min/max scans.
    """
    n = s.shape[-1]
    order = np.argsort(s, axis=-1, kind="stable")
    occ_sorted = np.take_along_axis(occ, order, axis=-1)
    pos = np.arange(n)
    nxt = np.minimum.accumulate(np.where(occ_sorted, pos, n)[..., ::-1], axis=-1)[..., ::-1]
    prv = np.maximum.accumulate(np.where(occ_sorted, pos, -1), axis=-1)
    pad_hi = np.full(s.shape[:-1] + (1,), n)
    pad_lo = np.full(s.shape[:-1] + (1,), -1)
    nxt = np.concatenate([nxt[..., 1:], pad_hi], axis=-1)
    prv = np.concatenate([pad_lo, prv[..., :-1]], axis=-1)
    lead_sorted = np.where(nxt < n, np.take_along_axis(order, np.minimum(nxt, n - 1), -1), -1)
    foll_sorted = np.where(prv >= 0, np.take_along_axis(order, np.maximum(prv, 0), -1), -1)
    leader = np.empty_like(lead_sorted)
    follower = np.empty_like(foll_sorted)
    np.put_along_axis(leader, order, lead_sorted, axis=-1)
    np.put_along_axis(follower, order, foll_sorted, axis=-1)
    return leader, follower


def lane_frame(road: RoadGeometry, tr: Traffic) -> LaneFrame:
    """Project every vehicle on every lane and find its neighbours there."""
    ss, dd, pp, kk, oc, on, ld, fl = [], [], [], [], [], [], [], []
    half_w = 0.5 * np.asarray(tr.width)
    for lane in road.lanes:
        s, d = to_frenet(lane, tr.x, tr.y)
        x0, x1 = lane.x_range
        within = (tr.x >= x0 - 1.0) & (tr.x <= x1 + (0.0 if lane.ends else 1.0)) & tr.active
        occ = within & (np.abs(d) < 0.5 * lane.width + half_w - OVERLAP_MIN)
        dpsi = -(tr.heading - lane_heading(lane, s))
        lead, foll = sorted_neighbours(s, occ)
        ss.append(s), dd.append(d), pp.append(dpsi), oc.append(occ), on.append(within)
        kk.append(lane_curvature(lane, s))
        ld.append(lead), fl.append(foll)
    stack = lambda a: np.stack(a, axis=-1)  # noqa: E731
    d = stack(dd)
    on = stack(on)
    nearest = np.argmin(np.where(on, np.abs(d), np.inf), axis=-1)
    return LaneFrame(stack(ss), d, stack(pp), stack(kk), stack(oc), on, stack(ld), stack(fl), nearest)


def take_lane(a: np.ndarray, lane: np.ndarray) -> np.ndarray:
    """``a[..., i, lane[..., i]]``: pick per vehicle one lane's entry of a (…, N, L) array."""
    return np.take_along_axis(a, lane[..., None], axis=-1)[..., 0]


def take_vehicle(a: np.ndarray, idx: np.ndarray, fill: float = 0.0) -> np.ndarray:
    """``a[..., idx]`` along the vehicle axis, ``fill`` where idx is -1 (a: (…, N))."""
    a = np.broadcast_to(a, idx.shape[:-1] + np.shape(a)[-1:])
    out = np.take_along_axis(a, np.maximum(idx, 0), axis=-1)
    return np.where(idx >= 0, out, fill)
