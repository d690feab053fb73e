"""Compiled ``neighbours.lane_frame``: Frenet coordinates on every lane, lane membership,
leaders / followers by stable sort of s and the nearest lane, one numba kernel looping over
batch rows, vehicles and lanes. Same model as the numpy reference (docs/design/traffic.md,
"Compiled tick"); polylines are packed into flat arrays once per ``RoadGeometry``."""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from . import neighbours
from .road import RoadGeometry
from .state import Traffic

# rows of ``PackedLanes.lane_f`` / ``lane_i`` (per lane) and ``seg`` (per polyline point)
X0, Y0, ON_LO, ON_HI, HALF_W, HEADING0 = range(6)
STRAIGHT, PT_OFF = 0, 1
PX, PY, UX, UY, SEG_LEN, S_CUM, SEG_HEAD, KAPPA_S, KAPPA_W, KAPPA_SLOPE = range(10)


@dataclass(frozen=True)
class PackedLanes:
    """A road's lanes as flat arrays for the kernels.

    ``lane_f`` (6, L): x0, y0 [m], "on" extent lo / hi [m], half width [m], heading of segment
    0 [rad]; ``lane_i`` (2, L + 1): straight flag, offset of each lane's points in ``seg`` (the
    last column holds the total; column L of row 0 is the road's ``parallel_x``); ``seg``
    (10, K): point x, y [m] and, per segment starting there, direction x, y, length [m], arc
    length at the point [m], heading [rad], curvature sample s [m], curvature [1/m, +y-positive]
    and the slope to the next sample."""

    lane_f: np.ndarray
    lane_i: np.ndarray
    seg: np.ndarray
    one_order: bool


def packed_lanes(road: RoadGeometry) -> PackedLanes:
    """The road's ``PackedLanes``, built on first use and kept on the road."""
    packed = road.__dict__.get("_packed_lanes")
    if packed is None:
        packed = _pack(road)
        object.__setattr__(road, "_packed_lanes", packed)  # cache on the frozen road
    return packed


def _pack(road: RoadGeometry) -> PackedLanes:
    lanes = road.lanes
    n_lanes = len(lanes)
    lane_f = np.zeros((6, n_lanes))
    lane_f[X0], lane_f[Y0] = road._x0, road._y0
    lane_f[ON_LO], lane_f[ON_HI], lane_f[HALF_W] = road._on_lo, road._on_hi, road._half_w
    lane_f[HEADING0] = [ln.heading0 for ln in lanes]
    sizes = [len(ln.points) for ln in lanes]
    lane_i = np.zeros((2, n_lanes + 1), dtype=np.int64)
    lane_i[STRAIGHT, :n_lanes] = [ln.is_straight for ln in lanes]
    lane_i[STRAIGHT, n_lanes] = road.parallel_x
    lane_i[PT_OFF, 1:] = np.cumsum(sizes)
    seg = np.zeros((10, int(np.sum(sizes))))
    for k, ln in enumerate(lanes):
        o, m = lane_i[PT_OFF, k], len(ln.seg_len)
        seg[PX, o:o + m + 1], seg[PY, o:o + m + 1] = ln.points[:, 0], ln.points[:, 1]
        seg[S_CUM, o:o + m + 1] = ln.s_cum
        seg[UX, o:o + m], seg[UY, o:o + m] = ln.seg_dir[:, 0], ln.seg_dir[:, 1]
        seg[SEG_LEN, o:o + m] = ln.seg_len
        seg[SEG_HEAD, o:o + m] = np.arctan2(ln.seg_dir[:, 1], ln.seg_dir[:, 0])
        seg[KAPPA_S, o:o + m], seg[KAPPA_W, o:o + m] = ln.kappa_s, ln.kappa_world
        # np.interp's slope between samples (same expression, same rounding)
        seg[KAPPA_SLOPE, o:o + m - 1] = np.diff(ln.kappa_world) / np.diff(ln.kappa_s)
    for a in (lane_f, lane_i, seg):
        a.flags.writeable = False
    return PackedLanes(lane_f, lane_i, seg, bool(road._one_order))


def lane_frame_jit(road: RoadGeometry, tr: Traffic,
                   hint: neighbours.LaneFrame | None = None) -> neighbours.LaneFrame:
    """``neighbours.lane_frame`` by the compiled kernel: the same fields, dtypes and shapes.
    ``hint``: the same vehicles' frame of an earlier tick; each row's sort then starts from its
    order there (nearly sorted), not from the previous row's (another world in a batch). The
    result does not depend on it: the sort is by (s, index)."""
    pk = packed_lanes(road)
    shape = tr.x.shape
    n = shape[-1]
    full = shape + (pk.lane_f.shape[1],)
    # three output blocks (one allocation each; numba boxes returned arrays slowly)
    f = np.empty((4,) + full)
    b = np.empty((2,) + full, dtype=np.bool_)
    i = np.empty((2,) + full, dtype=np.int64)
    nearest = np.empty(shape, dtype=np.int64)
    previous = getattr(hint, "_order", None)
    rows = tr.x.size // n
    known = previous is not None and previous.shape == (rows, n)
    order = previous.copy() if known else np.empty((rows, n), dtype=np.int64)
    _frame_kernel(tr.x.reshape(-1, n), tr.y.reshape(-1, n), tr.heading.reshape(-1, n),
                  np.asarray(tr.width).reshape(-1, n), tr.active.reshape(-1, n),
                  pk.lane_f, pk.lane_i, pk.seg, pk.one_order, f, b, i, nearest, order, known)
    frame = neighbours.LaneFrame(f[0], f[1], f[2], f[3], b[0], b[1], i[0], i[1], nearest,
                                 parallel=road.parallel_x)
    frame._order = order  # each row's order on its first lane: the next tick's hint
    return frame


@numba.njit(cache=True)
def _right_of(a: np.ndarray, lo: int, hi: int, v: float) -> int:
    """``searchsorted(a[lo:hi], v, side="right") - 1``: the last k with a[lo + k] <= v, or -1."""
    left, right = 0, hi - lo
    while left < right:
        mid = (left + right) >> 1
        if a[lo + mid] <= v:
            left = mid + 1
        else:
            right = mid
    return left - 1


@numba.njit(cache=True)
def _curved(seg, o, m, x, y, heading):
    """``frenet.to_frenet`` / ``lane_heading`` / ``lane_curvature`` on a polyline of m segments
    whose points start at column o of ``seg``: (s, d, dpsi, kappa)."""
    k0 = min(max(_right_of(seg[PX], o, o + m + 1, x), 0), m - 1)
    best_s = best_d = best_e = 0.0
    for off in range(-1, 2):
        k = min(max(k0 + off, 0), m - 1)
        c = o + k
        ux, uy = seg[UX, c], seg[UY, c]
        rx, ry = x - seg[PX, c], y - seg[PY, c]
        t = rx * ux + ry * uy
        tc = t
        if k > 0 and tc < 0.0:
            tc = 0.0
        if k < m - 1 and tc > seg[SEG_LEN, c]:
            tc = seg[SEG_LEN, c]
        ex, ey = rx - tc * ux, ry - tc * uy
        err = ex * ex + ey * ey
        if off == -1 or err < best_e:
            best_s = seg[S_CUM, c] + tc
            best_d = -(ry * ux - rx * uy)
            best_e = err
    s = best_s
    kh = min(max(_right_of(seg[S_CUM], o, o + m + 1, s), 0), m - 1)
    dpsi = -(heading - seg[SEG_HEAD, o + kh])
    # np.interp(s, kappa_s, kappa_world), negated
    j = _right_of(seg[KAPPA_S], o, o + m, s)
    if j < 0:
        kw = seg[KAPPA_W, o]
    elif j >= m - 1 or seg[KAPPA_S, o + j] == s:
        kw = seg[KAPPA_W, o + j]
    else:
        c = o + j
        slope = seg[KAPPA_SLOPE, c]
        kw = slope * (s - seg[KAPPA_S, c]) + seg[KAPPA_W, c]
        if np.isnan(kw):
            kw = slope * (s - seg[KAPPA_S, c + 1]) + seg[KAPPA_W, c + 1]
            if np.isnan(kw) and seg[KAPPA_W, c] == seg[KAPPA_W, c + 1]:
                kw = seg[KAPPA_W, c]
    return best_s, best_d, dpsi, -kw


@numba.njit(cache=True)
def _project(x, y, heading, width, active, lane_f, lane_i, seg, s, d, dpsi, kappa, occ, on,
             nearest):
    """Frenet coordinates, ``on``, ``occ`` and the nearest lane of every (row, vehicle)."""
    rows, n = x.shape
    lanes = lane_f.shape[1]
    parallel = lane_i[STRAIGHT, lanes] != 0
    w_shared = width.shape[0] == 1
    a_shared = active.shape[0] == 1
    for r in range(rows):
        for i in range(n):
            xi, yi, hi = x[r, i], y[r, i], heading[r, i]
            half_w = 0.5 * width[0 if w_shared else r, i]
            act = active[0 if a_shared else r, i]
            best, near = np.inf, 0
            for k in range(lanes):
                if parallel:
                    sk, dk, pk, kk = xi - lane_f[X0, k], lane_f[Y0, k] - yi, -hi, 0.0
                elif lane_i[STRAIGHT, k]:
                    o = lane_i[PT_OFF, k]
                    ux, uy = seg[UX, o], seg[UY, o]
                    rx, ry = xi - seg[PX, o], yi - seg[PY, o]
                    sk, dk = rx * ux + ry * uy, -(ry * ux - rx * uy)
                    pk, kk = -(hi - lane_f[HEADING0, k]), 0.0
                else:
                    o = lane_i[PT_OFF, k]
                    m = lane_i[PT_OFF, k + 1] - o - 1
                    sk, dk, pk, kk = _curved(seg, o, m, xi, yi, hi)
                s[r, i, k], d[r, i, k], dpsi[r, i, k], kappa[r, i, k] = sk, dk, pk, kk
                ok = act and xi >= lane_f[ON_LO, k] and xi <= lane_f[ON_HI, k]
                ad = abs(dk)
                on[r, i, k] = ok
                occ[r, i, k] = ok and ad < lane_f[HALF_W, k] + half_w - neighbours.OVERLAP_MIN
                if ok and ad < best:
                    best, near = ad, k
            nearest[r, i] = near


@numba.njit(cache=True)
def _before(sa: float, ia: int, sb: float, ib: int) -> bool:
    """Whether (sa, ia) sorts before (sb, ib): by s (NaN last, as numpy), ties by index."""
    if sa < sb:
        return True
    if sa > sb:
        return False
    if sa == sb:
        return ia < ib
    a_nan, b_nan = np.isnan(sa), np.isnan(sb)
    return ia < ib if a_nan and b_nan else b_nan


@numba.njit(cache=True)
def _sort_lane(s, r, k, order):
    """Insertion sort of ``order`` (a permutation of the vehicles, e.g. the previous lane's
    order, so nearly sorted) by s on lane k of row r, ties by index: the stable argsort."""
    for a in range(1, order.size):
        v = order[a]
        sv = s[r, v, k]
        b = a - 1
        while b >= 0 and _before(sv, v, s[r, order[b], k], order[b]):
            order[b + 1] = order[b]
            b -= 1
        order[b + 1] = v


@numba.njit(cache=True)
def _neighbours(s, occ, one_order, leader, follower, first, known):
    """Per (row, lane): the nearest occupant strictly ahead / behind in sorted order, -1 if
    none, for every vehicle (``neighbours._neighbours_by_lane``). ``first`` (rows, N): each
    row's order on lane 0, written here; it starts from ``first[r]`` where ``known``, else
    from the previous row's order (rows of one world in a rollout) or the index order."""
    rows, n, lanes = s.shape
    order = np.arange(n)
    for r in range(rows):
        if known:
            order[:] = first[r]
        _sort_lane(s, r, 0, order)
        first[r] = order
        for k in range(lanes):
            if k > 0 and not one_order:
                _sort_lane(s, r, k, order)
            ahead = -1
            for a in range(n - 1, -1, -1):
                v = order[a]
                leader[r, v, k] = ahead
                if occ[r, v, k]:
                    ahead = v
            behind = -1
            for a in range(n):
                v = order[a]
                follower[r, v, k] = behind
                if occ[r, v, k]:
                    behind = v


@numba.njit(cache=True)
def _frame_kernel(x, y, heading, width, active, lane_f, lane_i, seg, one_order, f, b, i,
                  nearest, order, known):
    """The lane frame of (rows, N) vehicles (``width`` / ``active`` may be (1, N), shared)
    into the C-contiguous blocks f = (s, d, dpsi, kappa), b = (occ, on), i = (leader,
    follower), each ``(k,) + batch + (N, L)``, and ``nearest`` (batch + (N,)); ``order``
    (rows, N): each row's sort order on lane 0 (in: the start where ``known``)."""
    rows, n = x.shape
    lanes = lane_f.shape[1]
    f4 = f.reshape((4, rows, n, lanes))
    b2 = b.reshape((2, rows, n, lanes))
    i2 = i.reshape((2, rows, n, lanes))
    _project(x, y, heading, width, active, lane_f, lane_i, seg, f4[0], f4[1], f4[2], f4[3],
             b2[0], b2[1], nearest.reshape((rows, n)))
    _neighbours(f4[0], b2[0], one_order, i2[0], i2[1], order, known)
