"""EPSILON's EUDM cost, vectorised over the rollout batch: efficiency, RSS safety and
navigation (lane-change costs and, with a route, the route's goal lanes) per layer, discounted,
plus a tail cost; a strict collision check rejects a sequence (weights in ``EudmConfig.cost``;
docs/design/eudm.md, "Cost" and "Route")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...traffic.collision import boxes_overlap
from ...traffic.route import RouteLanes
from ..route import urgency
from .config import EudmConfig
from .rollout import Rollout


@dataclass
class Costs:
    """Per batch row (B,): ``total`` discounted cost, its ``efficiency`` (incl. the tail),
    ``safety`` and ``navigation`` parts, ``collision_step`` (first sample index with a
    strict-check overlap, -1 if none), ``collision_with`` (agent index in the world, -1),
    ``collision_time`` [s] (inf if none), ``rss_violations`` (count of unsafe samples x
    agents) and ``route`` (the route's share of ``navigation``, 0 without a route)."""

    total: np.ndarray
    efficiency: np.ndarray
    safety: np.ndarray
    navigation: np.ndarray
    collision_step: np.ndarray
    collision_with: np.ndarray
    collision_time: np.ndarray
    rss_violations: np.ndarray
    route: np.ndarray


def layer_weights(durations: np.ndarray, discount: float) -> np.ndarray:
    """w_i = t_i * discount^i."""
    return np.asarray(durations) * discount ** np.arange(len(durations))


def efficiency_cost(v: np.ndarray, v_d: float, lead_gap: np.ndarray, lead_speed: np.ndarray,
                    c: EudmConfig) -> np.ndarray:
    """E = (E1 + E2) / 2 for ego speeds ``v`` [m/s] and leader gap [m] / speed (same shapes)."""
    e1 = np.where(v < v_d, c.cost.lack_speed * (v_d - v),
                  np.where(v > v_d + c.cost.speed_tolerate_gap,
                           c.cost.over_speed * (v - v_d - c.cost.speed_tolerate_gap), 0.0))
    vl = np.nan_to_num(lead_speed, nan=np.inf)
    blocked = (lead_gap < c.cost.leading_distance_th) & (v < v_d) & (vl < v_d)
    th = c.cost.leading_distance_th
    ratio = np.maximum(c.cost.min_distance_ratio, (th - lead_gap) / th)
    vl = np.where(blocked, vl, 0.0)
    e2 = np.where(blocked, ratio * (c.cost.blocked_by_leader * np.maximum(v - vl, 0.0)
                                    + c.cost.leader_blocked_desired * (v_d - vl)), 0.0)
    return 0.5 * (e1 + e2)


def _closure(u: np.ndarray, c: EudmConfig) -> np.ndarray:
    """Worst-case lateral distance [m] covered toward the other vehicle by one moving toward it
    at u [m/s]: accelerate a_lat,max for rho, then brake at b_lat,min (RSS)."""
    u_rho = u + c.rss.rho * c.rss.a_lat_max
    return 0.5 * (u + u_rho) * c.rss.rho + np.sign(u_rho) * u_rho * u_rho / (2.0 * c.rss.b_lat_min)


def rss_step_cost(ro: Rollout, c: EudmConfig) -> tuple[np.ndarray, np.ndarray]:
    """RSS cost of every sample 1..T summed over agents, (T, B), and the violation count (T, B)."""
    s, d, dpsi, v = ro.s[1:], ro.d[1:], ro.dpsi[1:], ro.speed[1:]
    v_lon = v * np.cos(dpsi)
    v_lat = v * np.sin(dpsi)
    se, de, ve, ue = s[..., :1], d[..., :1], v_lon[..., :1], v_lat[..., :1]
    so, do, vo, uo = s[..., 1:], d[..., 1:], v_lon[..., 1:], v_lat[..., 1:]
    le, lo = ro.length[0], ro.length[1:]
    we, wo = ro.width[0], ro.width[1:]
    dd = do - de
    toward = np.where(dd >= 0, 1.0, -1.0)  # unit vector from ego to agent (lateral)
    d_safe = c.rss.mu + np.maximum(0.0, _closure(ue * toward, c) + _closure(-uo * toward, c))
    lat_unsafe = np.abs(dd) - 0.5 * (we + wo) <= d_safe
    ahead = so >= se
    gap = np.where(ahead, so - se, se - so) - 0.5 * (le + lo)
    rho, amax, bmin, bmax = c.rss.rho, c.rss.a_lon_max, c.rss.b_lon_min, c.rss.b_lon_max
    # agent ahead: largest ego speed whose RSS distance fits the gap
    qa = 1.0 / (2.0 * bmin)
    qb = rho + amax * rho / bmin
    qc = 0.5 * (amax + amax * amax / bmin) * rho * rho - vo * vo / (2.0 * bmax) - gap
    disc = qb * qb - 4.0 * qa * qc
    v_up = np.where(disc >= 0, (-qb + np.sqrt(np.maximum(disc, 0.0))) / (2.0 * qa), 0.0)
    v_up = np.where(gap < 0, 0.0, np.maximum(v_up, 0.0))
    # agent behind: smallest ego speed that lets it stop behind us
    d_other = vo * rho + 0.5 * amax * rho * rho + (vo + rho * amax) ** 2 / (2.0 * bmin)
    v_low = np.sqrt(2.0 * bmax * np.maximum(d_other - gap, 0.0))
    too_fast = lat_unsafe & ahead & (ve > v_up)
    too_slow = lat_unsafe & ~ahead & (ve < v_low)
    cap = c.cost.rss_max_excess
    off = c.cost.rss_cost_offset
    cost = np.where(too_fast, c.cost.rss_too_fast * ve
                    * (10.0 ** (c.cost.rss_too_fast_exp * np.minimum(np.abs(ve - v_up), cap))
                       - off), 0.0)
    cost += np.where(too_slow, c.cost.rss_too_slow * ve
                     * (10.0 ** (c.cost.rss_too_slow_exp * np.minimum(np.abs(ve - v_low), cap))
                        - off), 0.0)
    return cost.sum(axis=-1), (too_fast | too_slow).sum(axis=-1)


def strict_collisions(ro: Rollout, c: EudmConfig) -> tuple[np.ndarray, np.ndarray]:
    """First sample index (B,) at which the ego's inflated box overlaps an agent's (-1 if
    never) and that agent's world index (-1)."""
    x, y, h = ro.x[1:], ro.y[1:], ro.heading[1:]
    steps, b, n = x.shape
    first = np.full(b, -1, dtype=np.int64)
    partner = np.full(b, -1, dtype=np.int64)
    if n < 2:
        return first, partner
    le, lo = ro.length[0] + c.collision.inflation, ro.length[1:] + c.collision.inflation
    we, wo = ro.width[0] + c.collision.inflation, ro.width[1:] + c.collision.inflation
    r = 0.5 * (np.hypot(le, we) + np.hypot(lo, wo))
    dx = x[..., 1:] - x[..., :1]
    dy = y[..., 1:] - y[..., :1]
    k, bi, j = np.nonzero(dx * dx + dy * dy < r * r)
    if len(k) == 0:
        return first, partner
    hit = boxes_overlap(x[k, bi, 0], y[k, bi, 0], h[k, bi, 0], le, we,
                        x[k, bi, j + 1], y[k, bi, j + 1], h[k, bi, j + 1], lo[j], wo[j])
    k, bi, j = k[hit], bi[hit], j[hit]
    if len(k) == 0:
        return first, partner
    order = np.lexsort((k, bi))  # per row, earliest sample first
    k, bi, j = k[order], bi[order], j[order]
    firsts = np.r_[True, bi[1:] != bi[:-1]]
    first[bi[firsts]] = k[firsts] + 1
    partner[bi[firsts]] = j[firsts] + 1
    return first, partner


def navigation_cost(v: np.ndarray, direction: np.ndarray, cancel: np.ndarray,
                    c: EudmConfig) -> np.ndarray:
    """N1 per layer end (H, B): ego speeds ``v``; per row lane-change ``direction`` (0 none,
    1 left, 2 right) and ``cancel`` flags (B,)."""
    unit = np.where(cancel, c.cost.cancel,
                    np.where(direction == 1, c.cost.lc_left,
                             np.where(direction == 2, c.cost.lc_right, 0.0)))
    return np.maximum(c.cost.lc_cost_speed_floor, v) * unit


def route_cost(ro: Rollout, targets: np.ndarray, ends: np.ndarray, lanes: RouteLanes,
               c: EudmConfig) -> tuple[np.ndarray, np.ndarray]:
    """The route terms: per layer (H, B) the lane changes left from the lane the layer tracks
    (``targets`` (H, B)), or, where the ego is slower than ``route_progress_speed`` at the
    layer's end (sample ``ends`` (H,)), from its nearest lane if that is more (a lane change
    makes no progress without speed), times
    ``route_base`` + ``route_lane`` x urgency (from the distance left at the plan start, the
    same for every row: slowing down earns nothing), and per row (B,) ``route_miss`` where the
    rollout first passes the route's end off the goal lanes."""
    cc = c.cost
    x0 = float(ro.x[0, 0, 0])
    moving = ro.speed[ends, :, 0] >= cc.route_progress_speed
    n = np.where(moving, lanes.changes[targets],
                 np.maximum(lanes.changes[targets], lanes.changes[ro.ego_lane[ends]]))
    u = urgency(lanes.distance(x0), n, cc.route_lc_distance, cc.route_horizon,
                cc.route_max_urgency)
    per_layer = n * (cc.route_base + cc.route_lane * u)
    end_x = lanes.route.end_x
    past = ro.x[:, :, 0] >= end_x  # (T+1, B)
    first = np.argmax(past, axis=0)
    lane_then = ro.ego_lane[first, np.arange(past.shape[1])]
    missed = past.any(axis=0) & (x0 < end_x) & (lanes.changes[lane_then] > 0)
    return per_layer, np.where(missed, cc.route_miss, 0.0)


def evaluate(ro: Rollout, durations: np.ndarray, v_d: float, direction: np.ndarray,
             cancel: np.ndarray, c: EudmConfig, route: RouteLanes | None = None,
             targets: np.ndarray | None = None) -> Costs:
    """All cost terms of a rollout batch; ``direction``/``cancel`` per row (B,); with a
    ``route``, ``targets`` (H, B) the lane each row tracks in each layer."""
    layer = ro.layer
    ends = np.flatnonzero(np.r_[layer[1:] != layer[:-1], True]) + 1  # sample index of layer ends
    starts = np.r_[0, ends[:-1]]  # first step of each layer (step index = sample index - 1)
    v_end = ro.speed[ends, :, 0]
    w = layer_weights(durations, c.cost.discount)[:, None]
    eff = efficiency_cost(v_end, v_d, ro.lead_gap, ro.lead_speed, c)
    rss, viol = rss_step_cost(ro, c)
    s1 = np.add.reduceat(rss, starts, axis=0)
    safety = 0.5 * s1
    nav = navigation_cost(v_end, direction, cancel, c)
    first, partner = strict_collisions(ro, c)
    t_col = np.where(first >= 0, ro.t[np.maximum(first, 0)], np.inf)
    eff_t, saf_t, nav_t = (eff * w).sum(0), (safety * w).sum(0), (nav * w).sum(0)
    eff_t = eff_t + c.cost.tail_speed * np.maximum(v_d - v_end[-1], 0.0)
    route_t = np.zeros_like(nav_t)
    if route is not None:
        per_layer, miss = route_cost(ro, targets, ends, route, c)
        route_t = (per_layer * w).sum(0) + miss
        nav_t = nav_t + route_t
    return Costs(total=eff_t + saf_t + nav_t, efficiency=eff_t, safety=saf_t, navigation=nav_t,
                 collision_step=first, collision_with=partner, collision_time=t_col,
                 rss_violations=viol.sum(0), route=route_t)
