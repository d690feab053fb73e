"""Spawning the driver population: positions ahead of and behind the ego, driver styles,
desired speeds. All draws come from the env's seeded generator."""

from __future__ import annotations

import numpy as np

from ..traffic.drivers import STYLE_NAMES, STYLES
from ..traffic.ego_control import EGO_PARAMS
from ..traffic.frenet import to_cartesian
from ..traffic.road import RoadGeometry
from ..traffic.state import KEEP, Traffic, make_traffic

MIN_HEADWAY = 1.0  # [s] spawn gaps are at least 10 m + MIN_HEADWAY * v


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

    Per lane, gaps are drawn as h * U(0.6, 1.4) with mean headway h = (10 + 0.9 v_lim) / density
    [m]; a fraction ``behind_fraction`` of each lane's vehicles is placed behind the ego.
    Returns the traffic and each vehicle's style index into ``STYLE_NAMES`` (-1 for the ego).
    """
    v_lim = road.lanes[main_lanes[0]].speed_limit
    h = (10.0 + 0.9 * v_lim) / density
    lanes = rng.choice(main_lanes, size=count) if count else np.zeros(0, dtype=int)
    xs, ls = [], []
    for lane in main_lanes:
        n = int(np.sum(lanes == lane))
        if n == 0:
            continue
        n_back = int(round(behind_fraction * n))
        gaps = h * rng.uniform(0.6, 1.4, size=n)
        first = h * (0.8 if lane == ego_lane else rng.uniform(0.0, 1.0))
        back = ego_x - (first + np.cumsum(gaps[:n_back]) - gaps[0])
        front = ego_x + first + np.cumsum(gaps[n_back:]) - gaps[n_back] if n > n_back else np.zeros(0)
        if lane != ego_lane:
            back = back - rng.uniform(0.0, 0.5) * h
        xs += [back, front]
        ls += [np.full(len(back), lane), np.full(len(front), lane)]
    x = np.concatenate(xs) if xs else np.zeros(0)
    lane_ids = np.concatenate(ls).astype(int) if ls else np.zeros(0, dtype=int)
    keep = x > 10.0
    x, lane_ids = x[keep], lane_ids[keep]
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
        **{k: with_ego(EGO_PARAMS[k] if k != "v0" else ego_desired_speed, v) for k, v in params.items()},
    )
    for k in ("b_max", "gap_offset", "lc_delay"):
        getattr(tr, k)[0] = EGO_PARAMS[k]
    return tr, with_ego(-1, styles).astype(int)


def intentions_none(n: int) -> np.ndarray:
    return np.full(n, KEEP, dtype=np.int64)
