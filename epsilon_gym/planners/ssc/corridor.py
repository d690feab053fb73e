"""Spatio-temporal semantic corridor: free s-d-t cubes around the behaviour planner's seeds.

Seeds are the ego's (s [m], d [m]) at t_k = k t_res [s], seed 0 the measured start. Each cube
grows in +t first (up to ``max_t_cells`` layers), then round-robin in s and d on summed-area
tables; consecutive cubes share a seed. Growth order, seed repair, relaxation and the semantic
bounds: docs/design/ssc.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .grid import SdtGrid


@dataclass(frozen=True)
class CorridorConfig:
    """Inflation steps [cells], time growth [layers], reachability accelerations [m/s^2],
    relaxation margins [m], lateral-speed scheduling, the shortest horizon [s] the corridor
    may be truncated to when a later seed is blocked (rather than failing), and the shortest
    last piece [s] kept (a shorter one is dropped when the horizon allows)."""

    step_s: int = 4
    step_d: int = 3
    max_t_cells: int = 5
    a_max: float = 2.5
    a_min: float = -5.0
    cap_margin: float = 1.0
    relax_margin_s: float = 8.0
    relax_margin_d: float = 1.0
    d_dot_max: float = 2.5
    d_dot_ratio: float = 0.3
    d_dot_min: float = 0.3
    min_horizon: float = 3.0
    min_last_piece: float = 0.6
    seed_shift_max: float = 1.0
    lateral_motion: float = 0.2
    lateral_room: float = 4.0


@dataclass(frozen=True)
class Cube:
    """An axis-aligned free box: t in [t_lo, t_hi] [s] (relative), s in [s_lo, s_hi] [m]
    (absolute reference-lane arc length), d in [d_lo, d_hi] [m]; its semantic bounds
    ``v_max`` (s-dot) and ``d_dot_max`` [m/s]; ``cells`` = (i0, i1, j0, j1, k0, k1) with
    inclusive s/d cells and layers k0..k1-1; ``seeds`` = (first, last) seed index."""

    t_lo: float
    t_hi: float
    s_lo: float
    s_hi: float
    d_lo: float
    d_hi: float
    v_max: float
    d_dot_max: float
    cells: tuple[int, int, int, int, int, int]
    seeds: tuple[int, int]


@dataclass(frozen=True)
class CorridorResult:
    """The cubes, or a failure reason (and the index of the first seed of the blocked pair);
    whether the horizon was truncated; how many seeds were moved sideways out of blocked
    cells."""

    cubes: list[Cube]
    failure: str | None = None
    truncated: bool = False
    repaired: int = 0
    failed_seed: int | None = None


def _count(sat: np.ndarray, i0: int, i1: int, j0: int, j1: int) -> int:
    it = sat.item
    return it(i1 + 1, j1 + 1) - it(i0, j1 + 1) - it(i1 + 1, j0) + it(i0, j0)


def _grow(sat: np.ndarray, box: list[int], axis: int, sign: int, limit: int,
          step: int) -> tuple[int, bool]:
    """Advance one face of ``box`` [i0, i1, j0, j1] by up to ``step`` free planes, not beyond
    ``limit``. Returns (planes added, face still open)."""
    i0, i1, j0, j1 = box
    face = (i1 if sign > 0 else i0) if axis == 0 else (j1 if sign > 0 else j0)
    room = (limit - face) * sign
    e = min(step, room)
    if e <= 0:
        return 0, False

    def free(m: int) -> bool:
        if axis == 0:
            a, b = (i1 + 1, i1 + m) if sign > 0 else (i0 - m, i0 - 1)
            return _count(sat, a, b, j0, j1) == 0
        a, b = (j1 + 1, j1 + m) if sign > 0 else (j0 - m, j0 - 1)
        return _count(sat, i0, i1, a, b) == 0

    if free(e):
        return e, e < room
    lo, hi = 0, e  # free(lo), not free(hi)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if free(mid):
            lo = mid
        else:
            hi = mid
    return lo, False


def inflate_rect(sat: np.ndarray, box: list[int], caps: tuple[int, int, int, int],
                 step_s: int, step_d: int, lateral_first: int = 0) -> list[int]:
    """Round-robin inflation of box [i0, i1, j0, j1] (inclusive cells, free in ``sat``) in
    +s, -s, +d, -d until every face is blocked or at its cap (inclusive cell limits).
    ``lateral_first`` > 0: first grow +d and -d alone by up to that many cells (lane changes
    need lateral room more than longitudinal room)."""
    box = list(box)
    if lateral_first > 0:
        for sign, slot, limit in ((1, 3, caps[3]), (-1, 2, caps[2])):
            reach = sign * min(sign * limit, sign * box[slot] + lateral_first)
            m, _ = _grow(sat, box, 1, sign, reach, lateral_first)
            box[slot] += sign * m
    faces = [(0, 1, caps[1], step_s, 1), (0, -1, caps[0], step_s, 0),
             (1, 1, caps[3], step_d, 3), (1, -1, caps[2], step_d, 2)]
    open_ = [True] * 4
    while any(open_):
        for f, (axis, sign, limit, step, slot) in enumerate(faces):
            if not open_[f]:
                continue
            m, open_[f] = _grow(sat, box, axis, sign, limit, step)
            box[slot] += sign * m
    return box


def _reach(v0: float, t: float, v_top: float, a_max: float, a_min: float) -> tuple[float, float]:
    """Ego s-displacement bounds [m] at time t [s] under s-dot in [0, v_top], s-ddot in
    [a_min, a_max], from s-dot = v0."""
    t_acc = max(0.0, (v_top - v0) / a_max)
    if t <= t_acc:
        up = v0 * t + 0.5 * a_max * t * t
    else:
        up = v0 * t_acc + 0.5 * a_max * t_acc * t_acc + v_top * (t - t_acc)
    t_stop = v0 / -a_min
    lo = v0 * t + 0.5 * a_min * t * t if t < t_stop else 0.5 * v0 * t_stop
    return lo, up


def _strip(c: list[int], slot: int, sign: int, m: int) -> list[int]:
    """The m planes just outside face ``slot`` of cube c (cells [i0, i1, j0, j1, k0, k1])."""
    box = list(c)
    if sign > 0:
        box[slot - 1], box[slot] = c[slot] + 1, c[slot] + m
    else:
        box[slot], box[slot + 1] = c[slot] - m, c[slot] - 1
    return box


def _grow_face(free, c: list[int], slot: int, sign: int, room: int) -> None:
    """Move face ``slot`` of cube c (in place) outward by up to ``room`` planes while the added
    strip is ``free`` (binary search)."""
    if free(_strip(c, slot, sign, room)):
        c[slot] += sign * room
        return
    lo, hi = 0, room
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if free(_strip(c, slot, sign, mid)):
            lo = mid
        else:
            hi = mid
    c[slot] += sign * lo


def _relax(grid: SdtGrid, cubes: list[list[int]], margin_s: int, margin_d: int) -> None:
    """Grow neighbouring cubes (cells [i0, i1, j0, j1, k0, k1], in place) toward each other where
    their s or d overlap is below the margin, as far as the grid is free over each cube's
    layers."""
    def free(box: list[int]) -> bool:
        return grid.box_free(box[4], box[5], box[0], box[1], box[2], box[3])

    for a, b in zip(cubes[:-1], cubes[1:], strict=True):
        for lo_slot, hi_slot, margin in ((0, 1, margin_s), (2, 3, margin_d)):
            need = margin - (min(a[hi_slot], b[hi_slot]) - max(a[lo_slot], b[lo_slot]) + 1)
            if need <= 0:
                continue
            for c, other in ((a, b), (b, a)):
                for slot, sign in ((hi_slot, 1), (lo_slot, -1)):
                    room = min(need, (other[slot] - c[slot]) * sign)
                    if room > 0:
                        _grow_face(free, c, slot, sign, room)


def _repair_seed(grid: SdtGrid, si: np.ndarray, di: np.ndarray, i: int, cfg: CorridorConfig,
                 prev_box: list[int] | None) -> bool:
    """Move seed i+1 sideways (in place, nearest first, at most ``seed_shift_max``) so that the
    box from seed i to it is free in layer i; if that fails, move seeds i and i+1 together,
    provided seed i stays inside the previous cube ``prev_box``. False if neither works."""
    n_d = grid.occ.shape[2]
    sat = grid.sat(i)
    a, b = int(min(si[i], si[i + 1])), int(max(si[i], si[i + 1]))
    if a < 0 or b >= grid.occ.shape[1]:
        return False
    d0, d1 = int(di[i]), int(di[i + 1])
    for both in (False, True):
        if both and prev_box is None:
            break
        for m in range(1, int(round(cfg.seed_shift_max / grid.d_res)) + 1):
            for sign in (1, -1):
                j1 = d1 + sign * m
                j0 = d0 + sign * m if both else d0
                if not (0 <= j1 < n_d and 0 <= j0 < n_d):
                    continue
                if both and not (prev_box[2] <= j0 <= prev_box[3]):
                    continue
                if _count(sat, a, b, min(j0, j1), max(j0, j1)) == 0:
                    di[i], di[i + 1] = j0, j1
                    return True
    return False


def _time_span(grid: SdtGrid, si: np.ndarray, di: np.ndarray, i: int, n_seeds: int,
               max_t_cells: int) -> tuple[int, list[int] | None, str]:
    """The most layers m (<= ``max_t_cells``) for which the cell box of seeds i..i+m is free in
    every layer, that box [i0, i1, j0, j1], and why it stops ("is blocked", "leaves the grid")."""
    _, n_s, n_d = grid.occ.shape
    m_best, box, what = 0, None, "is blocked"
    b = [int(si[i]), int(si[i]), int(di[i]), int(di[i])]
    for m in range(1, min(max_t_cells, n_seeds - 1 - i) + 1):
        b = [min(b[0], int(si[i + m])), max(b[1], int(si[i + m])),
             min(b[2], int(di[i + m])), max(b[3], int(di[i + m]))]
        if b[0] < 0 or b[1] >= n_s or b[2] < 0 or b[3] >= n_d:
            what = "leaves the grid"
            break
        if not grid.box_free(i, i + m, *b):
            break
        m_best, box = m, list(b)
    return m_best, box, what


def _inflate_span(grid: SdtGrid, seeds: np.ndarray, box: list[int], i: int, j: int, v0: float,
                  v_top: float, cfg: CorridorConfig) -> list[int]:
    """The seed box of layers i..j-1 inflated within the longitudinal reachability caps (and
    first sideways when the seeds move laterally)."""
    _, n_s, n_d = grid.occ.shape
    dt = grid.t_res
    s0 = float(seeds[0, 0])
    lo, _ = _reach(v0, i * dt, v_top, cfg.a_max, cfg.a_min)
    _, up = _reach(v0, j * dt, v_top, cfg.a_max, cfg.a_min)
    cap_lo = int(grid.s_cell(s0 + lo - cfg.cap_margin))
    cap_hi = int(grid.s_cell(s0 + up + cfg.cap_margin))
    caps = (max(0, min(cap_lo, box[0])), min(n_s - 1, max(cap_hi, box[1])), 0, n_d - 1)
    lateral = abs(float(seeds[j, 1] - seeds[i, 1])) > cfg.lateral_motion
    return inflate_rect(grid.slab_sat(i, j), box, caps, cfg.step_s, cfg.step_d,
                        int(round(cfg.lateral_room / grid.d_res)) if lateral else 0)


def _cube(grid: SdtGrid, cells: list[int], span: tuple[int, int], seed_speed: np.ndarray,
          v_limit: np.ndarray, v0: float, cfg: CorridorConfig) -> Cube:
    """The cube of ``cells`` (i0, i1, j0, j1, k0, k1) with its semantic speed bounds."""
    i0, i1, j0, j1, k0, k1 = cells
    a, b = span
    dt = grid.t_res
    v_seed = float(np.min(seed_speed[a:b + 1]))
    d_dot = min(cfg.d_dot_max, max(cfg.d_dot_min, cfg.d_dot_ratio * v_seed))
    v_floor = v0 + cfg.a_min * k0 * dt  # what the start speed can brake down to
    return Cube(
        t_lo=k0 * dt, t_hi=k1 * dt,
        s_lo=grid.s_origin + i0 * grid.s_res, s_hi=grid.s_origin + (i1 + 1) * grid.s_res,
        d_lo=grid.d_origin + j0 * grid.d_res, d_hi=grid.d_origin + (j1 + 1) * grid.d_res,
        v_max=max(float(v_limit[a]), v_floor + 0.1), d_dot_max=d_dot,
        cells=(i0, i1, j0, j1, k0, k1), seeds=(a, b))


def build_corridor(grid: SdtGrid, seeds: np.ndarray, seed_speed: np.ndarray,
                   v_limit: np.ndarray, v0: float,
                   cfg: CorridorConfig = CorridorConfig()) -> CorridorResult:
    """Cubes along ``seeds`` (K+1, 2) = (s, d) at t_k = k * grid.t_res.

    ``seed_speed`` (K+1,) [m/s] the seed's s-dot (lateral-speed scheduling), ``v_limit`` (K+1,)
    [m/s] the speed limit at each seed, ``v0`` [m/s] the start s-dot (reachability caps).
    A blocked seed pair fails the corridor (``failure`` set) unless it lies beyond
    ``cfg.min_horizon``, where the corridor is truncated instead.
    """
    n_layers = grid.occ.shape[0]
    n_seeds = min(len(seeds), n_layers + 1)
    si = grid.s_cell(seeds[:n_seeds, 0])
    di = grid.d_cell(seeds[:n_seeds, 1]).copy()
    repaired = 0
    dt = grid.t_res
    v_top = max(float(np.max(v_limit)), v0)
    boxes: list[list[int]] = []
    spans: list[tuple[int, int]] = []
    failure, failed_seed, truncated = None, None, False
    i = 0
    while i < n_seeds - 1:
        m_best, box, what = _time_span(grid, si, di, i, n_seeds, cfg.max_t_cells)
        if m_best == 0 and what == "is blocked" and repaired < n_seeds \
                and _repair_seed(grid, si, di, i, cfg, boxes[-1] if boxes else None):
            repaired += 1
            continue  # retry from seed i with seed i+1 moved sideways
        if m_best == 0:
            if i > 0 and i * dt >= cfg.min_horizon:
                truncated = True
                break
            failure = f"seeds {i}-{i + 1} (t={i * dt:.1f}-{(i + 1) * dt:.1f} s) {what}"
            failed_seed = i
            break
        j = i + m_best
        boxes.append(_inflate_span(grid, seeds, box, i, j, v0, v_top, cfg) + [i, j])
        spans.append((i, j))
        i = j
    if len(boxes) > 1 and (spans[-1][1] - spans[-1][0]) * dt < cfg.min_last_piece - 1e-9 and \
            spans[-2][1] * dt >= cfg.min_horizon:
        boxes.pop()  # a short last piece is stiff for the QP and adds little: drop it
        spans.pop()
        truncated = True
    if failure is not None or not boxes:
        return CorridorResult([], failure or "no seeds inside the grid", truncated,
                              failed_seed=failed_seed)
    _relax(grid, boxes, int(round(cfg.relax_margin_s / grid.s_res)),
           int(round(cfg.relax_margin_d / grid.d_res)))
    cubes = [_cube(grid, c, span, seed_speed, v_limit, v0, cfg)
             for c, span in zip(boxes, spans, strict=True)]
    return CorridorResult(cubes, None, truncated, repaired)
