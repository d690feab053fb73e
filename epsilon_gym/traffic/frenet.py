"""The one conversion between the world frame and lane Frenet frames, vectorised.

World: highway-env's frame, x forward, **y down**, heading positive toward +y. Frenet
(EPSILON's): s [m] along the lane centre, d [m] positive to the **left**, heading offset
positive counter-clockwise. For a lane along +x: ``d = -(y - y_lane)``,
``dpsi = -(psi - psi_lane)``.
"""

from __future__ import annotations

import numpy as np

from .road import Lane


def _segment_index(lane: Lane, x: np.ndarray) -> np.ndarray:
    """Segment whose x-interval holds x (clamped to the first/last segment)."""
    if lane.is_straight:
        return np.zeros(np.shape(x), dtype=np.int64)
    k = np.searchsorted(lane.points[:, 0], x, side="right") - 1
    return np.clip(k, 0, len(lane.seg_len) - 1)


def to_frenet(lane: Lane, x, y) -> tuple[np.ndarray, np.ndarray]:
    """World (x, y) [m] -> Frenet (s, d) [m] on ``lane`` (d left-positive).

    Points beyond the ends extrapolate the end segments. For curved lanes the projection is on
    the segment whose x-range holds the point's foot, refined over the neighbouring segments.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if lane.is_straight:
        p0 = lane.points[0]
        u = lane.seg_dir[0]
        rx, ry = x - p0[0], y - p0[1]
        s = rx * u[0] + ry * u[1]
        d = -(ry * u[0] - rx * u[1])  # left-positive in a y-down frame
        return s, d
    k0 = _segment_index(lane, x)
    best_s = best_d = best_e = None
    nseg = len(lane.seg_len)
    for off in (-1, 0, 1):
        k = np.clip(k0 + off, 0, nseg - 1)
        p0 = lane.points[k]
        u = lane.seg_dir[k]
        rx, ry = x - p0[..., 0], y - p0[..., 1]
        t = rx * u[..., 0] + ry * u[..., 1]
        lo = np.where(k == 0, -np.inf, 0.0)
        hi = np.where(k == nseg - 1, np.inf, lane.seg_len[k])
        tc = np.clip(t, lo, hi)
        ex, ey = rx - tc * u[..., 0], ry - tc * u[..., 1]
        err = ex * ex + ey * ey
        s = lane.s_cum[k] + tc
        d = -(ry * u[..., 0] - rx * u[..., 1])
        if best_e is None:
            best_s, best_d, best_e = s, d, err
        else:
            better = err < best_e
            best_s = np.where(better, s, best_s)
            best_d = np.where(better, d, best_d)
            best_e = np.where(better, err, best_e)
    return best_s, best_d


def lane_heading(lane: Lane, s) -> np.ndarray:
    """World heading [rad] of the lane centre line at arc length s."""
    s = np.asarray(s, dtype=float)
    if lane.is_straight:
        return np.full(s.shape, lane.heading0)
    k = np.clip(np.searchsorted(lane.s_cum, s, side="right") - 1, 0, len(lane.seg_len) - 1)
    u = lane.seg_dir[k]
    return np.arctan2(u[..., 1], u[..., 0])


def lane_curvature(lane: Lane, s) -> np.ndarray:
    """Signed curvature [1/m] of the centre line at s, positive when turning left (Frenet)."""
    s = np.asarray(s, dtype=float)
    if lane.is_straight or len(lane.seg_len) < 2:
        return np.zeros(s.shape)
    return -np.interp(s, lane.kappa_s, lane.kappa_world)


def frenet_on_lanes(lanes: tuple[Lane, ...], x, y,
                    heading) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every point on every lane: ``s``, ``d`` [m], heading offset ``dpsi`` [rad] (both
    left-positive) and lane curvature ``kappa`` [1/m] at s, shapes ``x.shape + (L,)``; the
    straight lanes are converted together, each as ``to_frenet`` / ``lane_heading`` would."""
    x, y, heading = (np.asarray(v, dtype=float) for v in (x, y, heading))
    shape = x.shape + (len(lanes),)
    s, d, dpsi, kappa = np.empty(shape), np.empty(shape), np.empty(shape), np.zeros(shape)
    straight = [k for k, ln in enumerate(lanes) if ln.is_straight]
    if straight:
        p0 = np.array([lanes[k].points[0] for k in straight])
        u = np.array([lanes[k].seg_dir[0] for k in straight])
        rx, ry = x[..., None] - p0[:, 0], y[..., None] - p0[:, 1]
        s[..., straight] = rx * u[:, 0] + ry * u[:, 1]
        d[..., straight] = -(ry * u[:, 0] - rx * u[:, 1])
        dpsi[..., straight] = -(heading[..., None] - np.array([lanes[k].heading0
                                                               for k in straight]))
    for k, ln in enumerate(lanes):
        if not ln.is_straight:
            s[..., k], d[..., k] = to_frenet(ln, x, y)
            dpsi[..., k] = -(heading - lane_heading(ln, s[..., k]))
            kappa[..., k] = lane_curvature(ln, s[..., k])
    return s, d, dpsi, kappa


def to_cartesian(lane: Lane, s, d) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frenet (s, d) [m] on ``lane`` -> world (x, y) [m] and the lane's world heading [rad]."""
    s = np.asarray(s, dtype=float)
    d = np.asarray(d, dtype=float)
    if lane.is_straight:  # one segment: the same arithmetic on its scalars
        (px, py), (ux, uy) = lane.points[0].tolist(), lane.seg_dir[0].tolist()
        t = s - lane.s_cum[0]
        x = px + t * ux + d * uy
        y = py + t * uy - d * ux
        heading = np.arctan2(lane.seg_dir[0, 1], lane.seg_dir[0, 0])
        return x, y, np.full(np.broadcast(x, y).shape, heading)
    k = np.clip(np.searchsorted(lane.s_cum, s, side="right") - 1, 0, len(lane.seg_len) - 1)
    p0 = lane.points[k]
    u = lane.seg_dir[k]
    t = s - lane.s_cum[k]
    # left normal in the y-down frame is (u_y, -u_x)
    x = p0[..., 0] + t * u[..., 0] + d * u[..., 1]
    y = p0[..., 1] + t * u[..., 1] - d * u[..., 0]
    return x, y, np.arctan2(u[..., 1], u[..., 0])


def heading_to_frenet(lane: Lane, s, heading) -> np.ndarray:
    """World heading [rad] -> heading offset from the lane [rad], left-positive, in (-pi, pi]."""
    dpsi = -(np.asarray(heading) - lane_heading(lane, s))
    return (dpsi + np.pi) % (2 * np.pi) - np.pi


def heading_to_world(lane: Lane, s, dpsi) -> np.ndarray:
    """Frenet heading offset [rad] (left-positive) -> world heading [rad]."""
    return lane_heading(lane, s) - np.asarray(dpsi)
