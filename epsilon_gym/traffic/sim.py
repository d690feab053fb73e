"""One tick of the traffic world: IDM + MOBIL + pure pursuit + kinematic bicycle + collisions.

The same function steps the env's traffic (unbatched, shape (N,)), the vector env's worlds and
the planner's imagined futures (shape (B, N)). Vehicle 0 is the ego by convention: it is checked
for collisions against every vehicle; other vehicles are checked against their leaders. A tick
works on flat vehicle indices, only on the vehicles a rule applies to, and evaluates all its
IDM (follower, leader, lane) pairs in one call (docs/design/traffic.md, "Tick cost").
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from functools import lru_cache

import numpy as np

from . import backend, motion_jit
from .bicycle import MAX_STEER, bicycle_step
from .collision import boxes_overlap
from .idm import NO_GAP, idm_acceleration
from .neighbours import LaneFrame, lane_frame, take_lane
from .road import RoadGeometry
from .state import Traffic

MIN_LOOKAHEAD, MAX_LOOKAHEAD = 6.0, 60.0  # [m] pure-pursuit look-ahead bounds
LANE_CHANGE_REACH = 1.5  # a lane is a lane-change candidate within 1.5 lane widths


class IdmColumn(IntEnum):
    """Rows of a tick's IDM table (``_Tick.table``, one column per vehicle)."""

    V = 0  # [m/s] speed along the vehicle's nearest lane
    HALF_LENGTH = 1  # [m]
    V0 = 2  # [m/s] IDM desired speed
    A = 3  # [m/s^2] IDM maximum acceleration
    B = 4  # [m/s^2] IDM comfortable deceleration
    T = 5  # [s] IDM time headway
    S0 = 6  # [m] IDM minimum gap
    DELTA = 7  # IDM acceleration exponent
    B_MAX = 8  # [m/s^2] hardest braking
    GAP_OFFSET = 9  # [m] added to desired and actual gap


# ``Traffic`` fields stored in the rows V0 .. GAP_OFFSET, in row order
IDM_FIELDS = ("v0", "a", "b", "T", "s0", "delta", "b_max", "gap_offset")
C = IdmColumn


@dataclass
class TickResult:
    """What happened during one tick: the pre-tick lane frame and the ego's collision partner
    (index, -1 if none), shape ``batch``."""

    frame: LaneFrame
    ego_hit: np.ndarray


@dataclass(frozen=True)
class DriverDecision:
    """The traffic model's choices for one tick, shapes ``batch + (N,)``.

    ``accel`` [m/s^2]: model acceleration (min over current and target lane while changing);
    ``target_lane``: lane ids after MOBIL; ``fire``: vehicles whose decision clock fired (every
    ``lc_delay`` seconds on a fixed phase); ``due``: those that took a MOBIL decision.
    """

    accel: np.ndarray
    target_lane: np.ndarray
    fire: np.ndarray
    due: np.ndarray


@lru_cache(maxsize=256)
def _layout(p: int, n: int, lanes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For p flat vehicles (worlds of n): each one's index, the flat index of its world's
    vehicle 0 and of its first lane-frame entry (p * lanes); read-only, cached."""
    me = np.arange(p)
    out = (me, me // n * n, me * lanes)
    for a in out:
        a.flags.writeable = False
    return out


def _nonzero(mask: np.ndarray) -> np.ndarray:
    """Indices where a 1-D mask is set."""
    return mask.nonzero()[0]


def _flat(a, shape: tuple[int, ...]) -> np.ndarray:
    """``a`` (shape or broadcastable to it, e.g. (N,) driver parameters) as a flat array."""
    a = np.asarray(a)
    return a.reshape(-1) if a.shape == shape else np.broadcast_to(a, shape).reshape(-1)


class _Tick:
    """One tick's flat view of a batch: vehicle p = world * N + i, its lane-frame entry on lane
    l at p * L + l, neighbours as flat vehicle indices (-1: none)."""

    def __init__(self, road: RoadGeometry, tr: Traffic, frame: LaneFrame):
        self.road, self.tr, self.frame = road, tr, frame
        self.shape = shape = tr.x.shape
        self.lanes = frame.s.shape[-1]
        self.lane = frame.nearest.reshape(-1)
        self.me, self.base, self.cell = _layout(self.lane.size, shape[-1], self.lanes)
        self.s = frame.s.reshape(-1)
        self.d = frame.d.reshape(-1)
        self._table = None

    def leader(self, p: np.ndarray | None, lane: np.ndarray) -> np.ndarray:
        """Flat index of the leader of vehicles ``p`` (None: all) on ``lane``, -1 if none."""
        return self._neighbour(self.frame.leader, p, lane)

    def follower(self, p: np.ndarray | None, lane: np.ndarray) -> np.ndarray:
        return self._neighbour(self.frame.follower, p, lane)

    def _neighbour(self, table: np.ndarray, p: np.ndarray | None,
                   lane: np.ndarray) -> np.ndarray:
        cell, base = (self.cell, self.base) if p is None else (self.cell[p], self.base[p])
        i = table.reshape(-1)[cell + lane]
        return np.where(i >= 0, i + base, -1)

    @property
    def table(self) -> np.ndarray:
        """(len(IdmColumn), P): speed along the nearest lane, half length, IDM parameters."""
        if self._table is None:
            tr, frame = self.tr, self.frame
            dpsi = -tr.heading if frame.parallel else take_lane(frame.dpsi, frame.nearest)
            rows = (tr.speed * np.cos(dpsi), 0.5 * np.asarray(tr.length),
                    *(getattr(tr, k) for k in IDM_FIELDS))
            table = np.empty((len(rows),) + self.shape)
            for k, v in enumerate(rows):
                table[k] = v
            self._table = table.reshape(len(rows), -1)
        return self._table

    def param(self, name: str) -> np.ndarray:
        return _flat(getattr(self.tr, name), self.shape)

    def idm(self, req: _Requests) -> np.ndarray:
        """IDM accelerations [m/s^2] of every request (0 where the follower is -1)."""
        f, lead, s_f, s_l, lane, end = req.arrays()
        tab = self.table
        p = self.lane.size
        if not req.everyone_first:
            q = np.take(tab, np.maximum(f, 0), axis=1)
        elif f.size > p:  # every vehicle in order, then the others: gather only the others
            q = np.concatenate([tab, np.take(tab, np.maximum(f[p:], 0), axis=1)], axis=1)
        else:
            q = tab
        ls = np.maximum(lead, 0)
        gap = np.where(lead >= 0, s_l - s_f - q[C.HALF_LENGTH] - tab[C.HALF_LENGTH][ls], NO_GAP)
        v, v_lead = q[C.V], tab[C.V][ls]
        if end is not None:
            # an ending lane's end is a standing obstacle once closer than the comfortable
            # stopping distance v^2 / (2 b) + s0 + 10 m
            to_end = self.road.lengths[lane] - s_f - q[C.HALF_LENGTH]
            near = end & self.road._ends[lane] & (to_end < v * v / (2.0 * q[C.B]) + q[C.S0]
                                                 + 10.0)
            end_gap = np.where(near, to_end, NO_GAP)
            at_end = end_gap < gap
            gap = np.where(at_end, end_gap, gap)
            v_lead = np.where(at_end, 0.0, v_lead)
        dv = np.where(gap < NO_GAP, v - v_lead, 0.0)
        a = idm_acceleration(v, q[C.V0], gap, dv, q[C.A], q[C.B], q[C.T], q[C.S0], q[C.DELTA],
                             q[C.B_MAX], q[C.GAP_OFFSET])
        return np.where(f >= 0, a, 0.0)


class _Requests:
    """IDM (follower, leader) requests of one tick as flat vehicle indices (-1: none), each
    along a *table* of per-vehicle lanes (P,): follower and leader are placed at their own
    entry of it (their s on their own table lane); ``end``: the follower's table lane's end
    counts as an obstacle."""

    def __init__(self, t: _Tick):
        self.t = t
        self.parts: list[tuple] = []
        self.size = 0
        self.any_end = bool(t.road._ends.any())
        self._s_tab: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.everyone_first = False  # the first request has every vehicle as follower, in order

    def add(self, f: np.ndarray, lead: np.ndarray, table: np.ndarray, end: bool) -> slice:
        t = self.t
        held = self._s_tab.get(id(table))  # the table is held, so its id stays its own
        if held is None:
            held = self._s_tab[id(table)] = (table, t.s[t.cell + table])
        s_tab = held[1]
        sl = slice(self.size, self.size + len(f))
        s_l = s_tab[np.maximum(lead, 0)]
        if f is t.me:
            self.everyone_first |= not self.parts
            self.parts.append((f, lead, s_tab, s_l, table, end))
        else:
            fs = np.maximum(f, 0)
            self.parts.append((f, lead, s_tab[fs], s_l, table[fs], end))
        self.size = sl.stop
        return sl

    def arrays(self) -> tuple:
        """Concatenated (f, lead, s_f, s_l, follower table lane, end mask); the last two None
        when the road has no ending lane."""
        parts = self.parts
        cols = [np.concatenate([p[k] for p in parts]) if len(parts) > 1 else parts[0][k]
                for k in range(4 + self.any_end)]  # (f, lead, s_f, s_l[, table lane])
        if not self.any_end:
            return (*cols, None, None)
        end = np.concatenate([np.full(len(p[0]), p[5]) for p in parts])
        return (*cols, end)


@dataclass
class _Rules:
    """Which vehicles each rule of one tick applies to, and their requests' slices."""

    changing: np.ndarray  # flat indices of vehicles changing lanes
    tgt: slice | None = None  # their IDM behind the target lane's leader
    abort: np.ndarray | None = None  # changing vehicles at their MOBIL clock
    abort_req: slice | None = None
    merge: tuple[np.ndarray, slice] | None = None
    yields: tuple[tuple[np.ndarray, slice], ...] = ()
    due: np.ndarray | None = None  # flat indices of MOBIL decisions
    mobil: tuple | None = None


def driver_accelerations(road: RoadGeometry, tr: Traffic, frame: LaneFrame) -> DriverDecision:
    """IDM accelerations [m/s^2] in the current and target lanes, and MOBIL lane choices (the
    compiled kernel ``drivers_jit.driver_accelerations_jit`` unless ``backend`` selects the
    numpy reference)."""
    if backend.jit_enabled():
        from .drivers_jit import driver_accelerations_jit  # compiles or loads on first use

        return driver_accelerations_jit(road, tr, frame)
    return _driver_accelerations_numpy(road, tr, frame)


def _driver_accelerations_numpy(road: RoadGeometry, tr: Traffic,
                                frame: LaneFrame) -> DriverDecision:
    """The numpy reference of ``driver_accelerations``."""
    t = _Tick(road, tr, frame)
    shape, lane = t.shape, t.lane
    tgt = tr.target_lane.reshape(-1)
    changing = tgt != lane
    fire = tr.lc_timer <= 1e-9  # MOBIL decision clocks (every lc_delay, fixed phase)
    fire_mobil = (fire & tr.mobil).reshape(-1)
    any_fire = bool(fire_mobil.any())
    # 1. every IDM pair of the tick: own lane, then the rules' extra pairs
    req = _Requests(t)
    cur = req.add(t.me, t.leader(None, lane), lane, True)
    rules = _Rules(_nonzero(changing))
    _target_lane_requests(t, req, rules, tgt, changing & fire_mobil if any_fire else None)
    _merge_requests(t, req, rules, changing)
    _yield_requests(t, req, rules, changing)
    due = np.zeros(lane.size, dtype=bool)
    if any_fire:
        due = (fire_mobil & t.param("active") & ~t.param("crashed") & ~changing
               & ((tr.speed.reshape(-1) > 1.0) | road._ends[lane]))
        if due.any():
            rules.due = _nonzero(due)
            rules.mobil = _mobil_requests(t, req, rules.due)
    a = t.idm(req)
    # 2. accelerations: the min over the pairs each rule adds, in rule order
    a_cur = a[cur]
    accel = a_cur.copy()
    if rules.tgt is not None:
        ch = rules.changing
        accel[ch] = np.minimum(accel[ch], a[rules.tgt])
    for idx, sl in ((rules.merge,) if rules.merge else ()) + rules.yields:
        accel[idx] = np.minimum(accel[idx], a[sl])
    # 3. target lanes: MOBIL, aborted changes, conflicts
    new_tgt = tgt
    if rules.due is not None:
        new_tgt = tgt.copy()
        new_tgt[rules.due] = _mobil_choice(t, a, a_cur, tgt, rules.due, rules.mobil)
    if rules.abort is not None:
        abort = np.zeros(lane.size, dtype=bool)
        abort[rules.abort] = a[rules.abort_req] < -1.5 * t.param("b_safe")[rules.abort]
        new_tgt = np.where(abort, lane, new_tgt)
    if any_fire:
        new_tgt = _resolve_conflicts(t, new_tgt)
    return DriverDecision(accel=accel.reshape(shape), target_lane=new_tgt.reshape(shape),
                          fire=fire, due=due.reshape(shape))


def _target_lane_requests(t: _Tick, req: _Requests, rules: _Rules, tgt: np.ndarray,
                          abort_check: np.ndarray | None) -> None:
    """Vehicles changing lanes follow the leaders of both lanes (min of the two accelerations);
    at its decision clock a MOBIL driver aborts a lane change that became unsafe for the new
    follower (its deceleration would exceed 1.5 b_safe), as drivers do when someone closes the
    gap."""
    ch = rules.changing
    if not ch.size:
        return
    rules.tgt = req.add(ch, t.leader(ch, tgt[ch]), tgt, True)
    if abort_check is None:
        return
    idx = _nonzero(abort_check)
    if idx.size:
        rules.abort = idx
        rules.abort_req = req.add(t.follower(idx, tgt[idx]), idx, tgt, False)


def _merge_requests(t: _Tick, req: _Requests, rules: _Rules, changing: np.ndarray) -> None:
    """Vehicles on an ending lane beside the lane they must merge into also follow that lane's
    leader (they slot in behind a gap instead of racing the main-road traffic)."""
    road, lane = t.road, t.lane
    on_ending_lane = road._ends[lane]
    if not on_ending_lane.any():
        return
    merge_to = road.left_ids[lane]
    c = np.maximum(merge_to, 0)
    beside = on_ending_lane & (merge_to >= 0) & ~changing & (
        np.abs(t.d[t.cell + c]) < LANE_CHANGE_REACH * road.widths[c])
    idx = _nonzero(beside)
    if idx.size:
        rules.merge = (idx, req.add(idx, t.leader(idx, c[idx]), c, False))


def _yield_requests(t: _Tick, req: _Requests, rules: _Rules, changing: np.ndarray) -> None:
    """Courtesy: polite drivers (politeness >= 0.5) on a lane that an ending lane merges into
    also follow the merging vehicle ahead of them, opening a gap for it."""
    road = t.road
    out = []
    for k in _nonzero(road._ends & (road.left_ids >= 0)):
        m = road.left_ids[k]
        polite = (t.lane == m) & (t.param("politeness") >= 0.5) & ~changing
        idx = _nonzero(polite)
        if not idx.size:
            continue
        ramp_lead = t.leader(idx, k)
        d_m = t.d[t.cell[np.maximum(ramp_lead, 0)] + m]
        merging = (ramp_lead >= 0) & (np.abs(d_m) < LANE_CHANGE_REACH * road.widths[m])
        if merging.any():
            idx = idx[merging]
            out.append((idx, req.add(idx, ramp_lead[merging], np.full(t.lane.size, k), False)))
    rules.yields = tuple(out)


def _mobil_requests(t: _Tick, req: _Requests, due: np.ndarray) -> tuple:
    """The IDM pairs MOBIL needs for the ``due`` vehicles: their old follower behind their
    leader and behind themselves, and per side (left, right) the candidate lane's pairs."""
    road = t.road
    lane = t.lane[due]
    cell = t.cell[due]
    foll = t.follower(due, lane)
    old = (req.add(foll, t.leader(due, lane), t.lane, False),
           req.add(foll, due, t.lane, False))
    sides = []
    for ids in (road.left_ids, road.right_ids):
        table = np.maximum(ids[t.lane], 0)  # every vehicle's candidate lane on this side
        cand = ids[lane]
        c = table[due]
        ok = (cand >= 0) & t.frame.on.reshape(-1)[cell + c] & (
            np.abs(t.d[cell + c]) < LANE_CHANGE_REACH * road.widths[c])
        k = _nonzero(ok)
        if not k.size:
            continue
        v, c = due[k], c[k]
        lead, foll = t.leader(v, c), t.follower(v, c)
        sides.append((k, cand[k], req.add(v, lead, table, True),
                      req.add(foll, v, table, False), req.add(foll, lead, table, False)))
    return old, sides


def _mobil_choice(t: _Tick, a: np.ndarray, a_cur: np.ndarray, tgt: np.ndarray,
                  due: np.ndarray, plan: tuple) -> np.ndarray:
    """MOBIL (Kesting, Treiber & Helbing 2007) target lanes for the ``due`` vehicles: the
    adjacent lane with the best safe incentive above the threshold, else the current target."""
    (old_lead, old_me), sides = plan
    # old follower: behind me now, behind my leader once I leave
    d_old = a[old_lead] - a[old_me]
    new_tgt = tgt[due]
    best_gain = np.full(due.size, -np.inf)
    b_safe, pol, thr = (t.param(k)[due] for k in ("b_safe", "politeness", "lc_threshold"))
    a_cur = a_cur[due]
    for k, cand, s_self, s_fn_after, s_fn_lead in sides:
        a_self, a_fn_after = a[s_self], a[s_fn_after]
        d_new = a_fn_after - a[s_fn_lead]
        safe = (a_fn_after >= -b_safe[k]) & (a_self >= -b_safe[k])
        gain = a_self - a_cur[k] + pol[k] * (d_new + d_old[k])
        choose = safe & (gain > thr[k]) & (gain > best_gain[k])
        new_tgt[k] = np.where(choose, cand, new_tgt[k])
        best_gain[k] = np.where(choose, gain, best_gain[k])
    return new_tgt


def _resolve_conflicts(t: _Tick, tgt: np.ndarray) -> np.ndarray:
    """Two MOBIL drivers changing into the same lane side by side: the rear one stays. Pairs
    are formed only among the movers of one world (no N x N matrix)."""
    moving = _nonzero((tgt != t.lane) & t.param("mobil"))
    if moving.size < 2:
        return tgt
    world = t.base[moving]
    first = np.r_[True, world[1:] != world[:-1]]
    group = np.cumsum(first) - 1
    start = _nonzero(first)
    size = np.diff(np.r_[start, moving.size])[group]  # movers in each mover's world
    i = np.repeat(np.arange(moving.size), size)  # every mover against every mover of its world
    j = start[group][i] + np.arange(i.size) - np.repeat(np.cumsum(size) - size, size)
    pi, pj = moving[i], moving[j]
    s_t = t.s[t.cell[moving] + tgt[moving]]
    length, s0, v = (t.param(k) for k in ("length", "s0", "speed"))
    ds = s_t[j] - s_t[i]  # j ahead of i when > 0
    clearance = 0.5 * (length[pi] + length[pj]) + s0[pi] + 0.5 * v[pi]
    conflict = (tgt[pi] == tgt[pj]) & (i != j) & (ds >= 0) & (ds < clearance)
    if not conflict.any():
        return tgt
    stays = np.zeros(moving.size, dtype=bool)
    stays[i[conflict]] = True
    yield_ = moving[stays]
    out = tgt.copy()
    out[yield_] = t.lane[yield_]
    return out


def pure_pursuit_steer(tr: Traffic, frame: LaneFrame, lane: np.ndarray) -> np.ndarray:
    """World-frame front-wheel angle [rad] steering each vehicle onto the centre of ``lane``.

    Look-ahead distance L = clip(lookahead_time * v, 6, 60) m; the goal point is on the lane
    centre L ahead (curvature-corrected); delta = atan(2 * length * sin(alpha) / L).
    """
    d = take_lane(frame.d, lane)
    dpsi = -tr.heading if frame.parallel else take_lane(frame.dpsi, lane)
    # min / max equal clip here (bounds are nonzero) and skip its Python wrapper
    look = np.minimum(np.maximum(tr.lookahead_time * tr.speed, MIN_LOOKAHEAD), MAX_LOOKAHEAD)
    lateral = -d
    if not frame.parallel and np.any(frame.kappa):
        lateral = lateral + 0.5 * take_lane(frame.kappa, lane) * look * look
    alpha = np.arctan2(lateral, look) - dpsi  # left-positive
    delta_left = np.arctan(2.0 * tr.length * np.sin(alpha) / look)
    # world frame: positive turns toward +y
    return -np.minimum(np.maximum(delta_left, -MAX_STEER), MAX_STEER)


def step(road: RoadGeometry, tr: Traffic, dt: float,
         frame: LaneFrame | None = None) -> TickResult:
    """Advance ``tr`` in place by dt [s]; ``frame`` is ``lane_frame(road, tr)`` if already known.
    Returns the pre-tick frame and the ego's collision partner."""
    if frame is None:
        frame = lane_frame(road, tr)
    model = driver_accelerations(road, tr, frame)
    if backend.jit_enabled():  # the rest of the tick by the compiled kernel
        return TickResult(frame, motion_jit.advance_jit(tr, frame, model, dt))
    tr.target_lane = model.target_lane
    # each vehicle's MOBIL clock fires every lc_delay seconds, keeping its phase
    timer = tr.lc_timer
    if model.fire.any():
        timer = np.where(model.fire, timer + tr.lc_delay, timer)
    tr.lc_timer = timer - dt
    tr.lane = frame.nearest
    accel = np.where(np.isnan(tr.accel_cmd), model.accel, tr.accel_cmd)
    steer = np.where(np.isnan(tr.steer_cmd), pure_pursuit_steer(tr, frame, tr.target_lane),
                     tr.steer_cmd)
    if tr.crashed.any():
        accel = np.where(tr.crashed, -np.asarray(tr.b_max) * (tr.speed > 0), accel)
        steer = np.where(tr.crashed, 0.0, steer)
    active = tr.active
    if active.all():
        tr.accel, tr.steer = accel, steer
        tr.x, tr.y, tr.heading, tr.speed = bicycle_step(tr.x, tr.y, tr.heading, tr.speed,
                                                        accel, steer, tr.length, dt)
    else:
        tr.accel = np.where(active, accel, 0.0)
        tr.steer = np.where(active, steer, 0.0)
        x, y, h, v = bicycle_step(tr.x, tr.y, tr.heading, tr.speed, tr.accel, tr.steer,
                                  tr.length, dt)
        tr.x = np.where(active, x, tr.x)
        tr.y = np.where(active, y, tr.y)
        tr.heading = np.where(active, h, tr.heading)
        tr.speed = np.where(active, v, tr.speed)
    return TickResult(frame, check_collisions(tr, frame))


def check_collisions(tr: Traffic, frame: LaneFrame) -> np.ndarray:
    """Mark crashed vehicles in place: the ego (vehicle 0) against all, every other vehicle
    against its leaders in its lane and its target lane. Returns the ego's partner or -1.

    Candidate pairs are gathered first; a circle pre-check keeps the separating-axis test to
    the pairs that are close."""
    shape = tr.x.shape
    n = shape[-1]
    me, base, _ = _layout(tr.x.size, n, frame.s.shape[-1])
    valid = tr.active.reshape(-1) & (me != base)
    lead_cur = take_lane(frame.leader, frame.nearest).reshape(-1)
    lead_tgt = take_lane(frame.leader, tr.target_lane).reshape(-1)
    ego_j = _nonzero(valid)
    cur = _nonzero(valid & (lead_cur > 0))
    tgt = _nonzero(valid & (lead_tgt > 0) & (lead_tgt != lead_cur))  # no repeated pair
    i = np.concatenate([base[ego_j], cur, tgt])
    j = np.concatenate([ego_j, base[cur] + lead_cur[cur], base[tgt] + lead_tgt[tgt]])
    x, y = tr.x.reshape(-1), tr.y.reshape(-1)
    length, width = _flat(tr.length, shape), _flat(tr.width, shape)
    radius = np.hypot(length, width)
    r = 0.5 * (radius[i] + radius[j])
    near = _nonzero((x[i] - x[j]) ** 2 + (y[i] - y[j]) ** 2 < r * r)
    ego_hit = np.full(shape[:-1], -1, dtype=np.int64)
    if not near.size:
        return ego_hit
    i, j = i[near], j[near]
    h = tr.heading.reshape(-1)
    hit = boxes_overlap(x[i], y[i], h[i], length[i], width[i],
                        x[j], y[j], h[j], length[j], width[j])
    if not hit.any():
        return ego_hit
    crashed = tr.crashed.reshape(-1).copy()
    crashed[i[hit]] = True
    crashed[j[hit]] = True
    tr.crashed = crashed.reshape(shape)
    ego = hit & (near < ego_j.size)  # pairs of the ego block
    if ego.any():
        first = np.full(ego_hit.size, n)
        np.minimum.at(first, base[j[ego]] // n, j[ego] - base[j[ego]])
        ego_hit = np.where(first < n, first, -1).reshape(shape[:-1])
    return ego_hit
