"""Spawning the driver population: positions ahead of and behind the ego, driver styles,
desired speeds. All draws come from the env's seeded generator."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..traffic.drivers import ASSERTIVE, ASSERTIVE_STYLE, STYLE_NAMES, STYLES, TRUCK
from ..traffic.ego_control import EGO_PARAMS
from ..traffic.frenet import to_cartesian
from ..traffic.road import RoadGeometry
from ..traffic.state import Traffic, make_traffic

ROAD_START_MARGIN = 10.0  # [m] vehicles spawn beyond this distance from the road's start
ROAD_END_MARGIN = 10.0  # [m] ... and at least this far before its end (on average)
CAR_LENGTH = 5.0  # [m] every vehicle's length unless it is a truck


@dataclass(frozen=True)
class Trucks:
    """Heavy vehicles: each vehicle spawned on one of ``lanes`` is a truck with probability
    ``rate``, of length U(``length``) [m] and desired speed U(``speed``) [m/s], with the
    ``traffic.drivers.TRUCK`` parameters."""

    rate: float
    lanes: tuple[int, ...]
    length: tuple[float, float] = (12.0, 18.0)
    speed: tuple[float, float] = (20.0, 24.0)

    @property
    def mean_extra_length(self) -> float:
        """Mean length [m] a vehicle of a truck lane adds to the car length."""
        return self.rate * (0.5 * (self.length[0] + self.length[1]) - CAR_LENGTH)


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


def check_population_fits(config: dict, ego_x: float, road_length: float,
                          extra_gap: float = 0.0) -> None:
    """Raise ``ValueError`` when the config's ``vehicles_count`` cannot fit the road at its
    ``vehicles_density``, ``behind_fraction`` and ``lanes_count`` (vehicles per lane times the
    mean spawn gap, plus ``extra_gap`` [m] (e.g. ``Trucks.mean_extra_length``), longer than the
    road behind or ahead of the ego at ``ego_x`` [m]). Depends on the config only, never on
    the seed."""
    count, lanes = int(config["vehicles_count"]), int(config["lanes_count"])
    h = mean_spawn_gap(float(config["speed_limit"]), float(config["vehicles_density"]))
    h += extra_gap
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
    trucks: Trucks | None = None,
    assertive_rate: float = 0.0,
    gap_speeds: bool = False,
) -> tuple[Traffic, np.ndarray]:
    """Ego (index 0) plus ``count`` vehicles spread over ``main_lanes`` around ``ego_x``.

    Per lane, gaps are drawn as h * U(0.6, 1.4) with mean gap h = ``mean_spawn_gap`` [m]; a
    fraction ``behind_fraction`` of each lane's vehicles is placed behind the ego.
    ``trucks`` and ``assertive_rate`` (the share of the other drivers given the
    ``traffic.drivers.ASSERTIVE`` parameters) draw after everything else, so that without
    them the draws are unchanged (``_heavy_and_assertive``). ``gap_speeds`` caps every initial
    speed (the ego's included) by the gap to the vehicle ahead in its lane (``_gap_speeds``),
    so that dense spawns start without emergency braking.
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
    length, width = np.full(m, CAR_LENGTH), np.full(m, 2.0)
    if trucks is not None or assertive_rate > 0:
        x, speed = _heavy_and_assertive(rng, trucks, assertive_rate, x, lane_ids, ego_x, speed,
                                        params, styles, length, width)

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
        length=with_ego(CAR_LENGTH, length), width=with_ego(2.0, width),
        **{k: with_ego(EGO_PARAMS[k] if k != "v0" else ego_desired_speed, v)
           for k, v in params.items()},
    )
    for k in ("b_max", "gap_offset", "lc_delay"):
        getattr(tr, k)[0] = EGO_PARAMS[k]
    if gap_speeds:
        tr.speed = _gap_speeds(tr)
    return tr, with_ego(-1, styles).astype(int)



def _heavy_and_assertive(rng: np.random.Generator, trucks: Trucks | None, assertive_rate: float,
                         x: np.ndarray, lane_ids: np.ndarray, ego_x: float, speed: np.ndarray,
                         params: dict[str, np.ndarray], styles: np.ndarray, length: np.ndarray,
                         width: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Turn some vehicles into trucks and some other drivers assertive (``params``, ``styles``,
    ``length``, ``width`` in place). Each lane's vehicles are pushed apart, away from the ego,
    by the trucks' extra length, so spawn gaps stay bumper gaps. Returns the new x and speed."""
    m = len(x)
    truck = np.zeros(m, dtype=bool)
    if trucks is not None and trucks.rate > 0:
        truck = (rng.random(m) < trucks.rate) & np.isin(lane_ids, trucks.lanes)
        k = int(truck.sum())
        length[truck] = rng.uniform(*trucks.length, size=k)
        params["v0"][truck] = rng.uniform(*trucks.speed, size=k)
        speed = speed.copy()
        speed[truck] = params["v0"][truck] * rng.uniform(0.85, 1.0, size=k)
        width[truck] = TRUCK["width"]
        for key, value in TRUCK.items():
            if key != "width":
                params[key][truck] = value
        extra = length - CAR_LENGTH
        x = x.copy()
        for lane in np.unique(lane_ids):
            for ahead in (True, False):
                sel = np.flatnonzero((lane_ids == lane) & ((x > ego_x) == ahead))
                order = sel[np.argsort(x[sel] if ahead else -x[sel])]
                push = np.cumsum(extra[order]) - 0.5 * extra[order]
                x[order] += push if ahead else -push
    if assertive_rate > 0:
        bold = (rng.random(m) < assertive_rate) & ~truck
        for key, value in ASSERTIVE.items():
            params[key][bold] = value
        styles[bold] = STYLE_NAMES.index(ASSERTIVE_STYLE)
    return x, speed


def _gap_speeds(tr: Traffic) -> np.ndarray:
    """Each vehicle's speed [m/s] capped, front to back along its lane, at (gap - s0) / T and
    at the speed from which it reaches its leader's (capped) speed braking at ``b`` within the
    bumper gap (gap [m] to the vehicle ahead; spawn time only)."""
    speed = np.array(tr.speed)
    for lane in np.unique(tr.lane):
        sel = np.flatnonzero(tr.lane == lane)
        order = sel[np.argsort(-tr.x[sel])]  # front first
        for lead, i in zip(order[:-1], order[1:], strict=True):
            room = max(tr.x[lead] - tr.x[i] - 0.5 * (tr.length[lead] + tr.length[i]) - tr.s0[i],
                       0.0)
            speed[i] = min(speed[i], room / tr.T[i],
                           float(np.sqrt(speed[lead] ** 2 + 2.0 * tr.b[i] * room)))
    return speed
