"""Spawning the driver population: positions ahead of and behind the ego, driver styles,
desired speeds. All draws come from the env's seeded generator."""

from __future__ import annotations

import math

import numpy as np

from ..traffic.drivers import STYLE_NAMES, STYLES
from ..traffic.ego_control import EGO_PARAMS
from ..traffic.frenet import to_cartesian
from ..traffic.road import RoadGeometry
from ..traffic.state import Traffic, make_traffic

ROAD_START_MARGIN = 10.0  # [m] vehicles spawn beyond this distance from the road's start
ROAD_END_MARGIN = 10.0  # [m] ... and at least this far before its end (on average)


def mean_spawn_gap(speed_limit: float, density: float) -> float:
    """Mean spawn gap h [m] between consecutive vehicles of a lane: (10 + 0.9 v_lim) / density."""
    return (10.0 + 0.9 * speed_limit) / density


def _fits(count: int, lanes: int, h: float, behind_fraction: float, room_behind: float,
          room_ahead: float) -> bool:
    """Whether ``count`` vehicles spread evenly over ``lanes`` lanes, at mean gap ``h`` [m],
    fit in ``room_behind`` / ``room_ahead`` [m] of road behind / ahead of the ego."""
    n = math.ceil(count / lanes)
    n_back = int(round(behind_fraction * n))
    return h * n_back <= room_behind and h * (n - n_back) <= room_ahead


def check_population_fits(config: dict, ego_x: float, road_length: float) -> None:
    """Raise ``ValueError`` when the config's ``vehicles_count`` cannot fit the road at its
    ``vehicles_density``, ``behind_fraction`` and ``lanes_count`` (vehicles per lane times the
    mean spawn gap longer than the road behind or ahead of the ego at ``ego_x`` [m]). Depends
    on the config only, never on the seed."""
    count, lanes = int(config["vehicles_count"]), int(config["lanes_count"])
    h = mean_spawn_gap(float(config["speed_limit"]), float(config["vehicles_density"]))
    bf = float(config["behind_fraction"])
    room = (ego_x - ROAD_START_MARGIN, road_length - ego_x - ROAD_END_MARGIN)
    if _fits(count, lanes, h, bf, *room):
        return
    most = next(k for k in range(count, -1, -1) if _fits(k, lanes, h, bf, *room))
    raise ValueError(
        f"config['vehicles_count'] = {count} does not fit the road: with vehicles_density = "
        f"{config['vehicles_density']}, behind_fraction = {bf}, lanes_count = {lanes} and "
        f"speed_limit = {config['speed_limit']} (mean spawn gap {h:.0f} m) at most {most} "
        f"vehicles fit; lower vehicles_count or behind_fraction, or raise vehicles_density or "
        f"lanes_count")


def _lane_positions(rng: np.random.Generator, n: int, h: float, behind_fraction: float,
                    own_lane: bool, ego_x: float) -> np.ndarray:
    """x [m] of the ``n`` vehicles of one lane: gaps h * U(0.6, 1.4), a fraction
    ``behind_fraction`` behind the ego. Vehicles that would start before the road's start are
    placed ahead instead (same draws), so every lane gets its ``n`` vehicles."""
    n_back = int(round(behind_fraction * n))
    gaps = h * rng.uniform(0.6, 1.4, size=n)
    first = h * (0.8 if own_lane else rng.uniform(0.0, 1.0))
    back = ego_x - (first + np.cumsum(gaps[:n_back]) - gaps[0])
    if not own_lane:
        back = back - rng.uniform(0.0, 0.5) * h
    fit = int(np.sum(back > ROAD_START_MARGIN))  # back is decreasing: its first ``fit`` fit
    if fit < n_back:
        n_back, back = fit, back[:fit]
    front = ego_x + first + np.cumsum(gaps[n_back:]) - gaps[n_back] if n > n_back else np.zeros(0)
    return np.concatenate([back, front])


def spawn_population(
    rng: np.random.Generator,
    road: RoadGeometry,
    main_lanes: list[int],
    count: int,
    density: float,
    behind_fraction: float,
    style_weights: dict[str, float],
    ego_lane: int,
    ego_x: float,
    ego_speed: float,
    ego_desired_speed: float,
) -> tuple[Traffic, np.ndarray]:
    """Ego (index 0) plus ``count`` vehicles spread over ``main_lanes`` around ``ego_x``.

    Per lane, gaps are drawn as h * U(0.6, 1.4) with mean gap h = ``mean_spawn_gap`` [m]; a
    fraction ``behind_fraction`` of each lane's vehicles is placed behind the ego.
    Returns the traffic and each vehicle's style index into ``STYLE_NAMES`` (-1 for the ego).
    """
    v_lim = road.lanes[main_lanes[0]].speed_limit
    h = mean_spawn_gap(v_lim, density)
    lanes = rng.choice(main_lanes, size=count) if count else np.zeros(0, dtype=int)
    xs, ls = [], []
    for lane in main_lanes:
        n = int(np.sum(lanes == lane))
        if n == 0:
            continue
        xs.append(_lane_positions(rng, n, h, behind_fraction, lane == ego_lane, ego_x))
        ls.append(np.full(n, lane))
    x = np.concatenate(xs) if xs else np.zeros(0)
    lane_ids = np.concatenate(ls).astype(int) if ls else np.zeros(0, dtype=int)
    m = len(x)

    weights = np.array([style_weights.get(s, 0.0) for s in STYLE_NAMES], dtype=float)
    styles = rng.choice(len(STYLE_NAMES), size=m, p=weights / weights.sum())
    params = {k: np.empty(m) for k in ("v0", "a", "b", "T", "s0", "delta", "politeness",
                                       "b_safe", "lc_threshold", "lookahead_time")}
    for i, name in enumerate(STYLE_NAMES):
        sel = styles == i
        st = STYLES[name]
        for k in params:
            if k == "v0":
                lo, hi = st["v0_factor"]
                params[k][sel] = v_lim * rng.uniform(lo, hi, size=sel.sum())
            else:
                params[k][sel] = st[k]
    speed = params["v0"] * rng.uniform(0.85, 1.0, size=m)
    # MOBIL decisions every lc_delay (1 s) on two phases, 0.5 s apart (see traffic.sim)
    lc_timer = 0.5 * rng.integers(0, 2, size=m)

    def with_ego(ego_value, arr):
        return np.concatenate([[ego_value], arr])

    ys = np.empty(m)
    heading = np.empty(m)
    for lane in set(lane_ids.tolist()):
        sel = lane_ids == lane
        xx, yy, hh = to_cartesian(road.lanes[lane], x[sel] - road.lanes[lane].points[0, 0], 0.0)
        ys[sel], heading[sel] = yy, hh
    ex, ey, eh = to_cartesian(road.lanes[ego_lane], ego_x - road.lanes[ego_lane].points[0, 0], 0.0)
    tr = make_traffic(
        m + 1,
        x=with_ego(ego_x, x), y=with_ego(float(ey), ys), heading=with_ego(float(eh), heading),
        speed=with_ego(ego_speed, speed), lane=with_ego(ego_lane, lane_ids),
        target_lane=with_ego(ego_lane, lane_ids), lc_timer=with_ego(0.0, lc_timer),
        mobil=with_ego(False, np.ones(m, dtype=bool)),
        **{k: with_ego(EGO_PARAMS[k] if k != "v0" else ego_desired_speed, v)
           for k, v in params.items()},
    )
    for k in ("b_max", "gap_offset", "lc_delay"):
        getattr(tr, k)[0] = EGO_PARAMS[k]
    return tr, with_ego(-1, styles).astype(int)

