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


# each style's parameters as one (P, styles) table; v0 (row 0) is drawn per style
_STYLE_KEYS = ("v0", "a", "b", "T", "s0", "delta", "politeness", "b_safe", "lc_threshold",
               "lookahead_time")
_STYLE_TABLE = np.array([[0.0] * len(STYLE_NAMES)]
                        + [[STYLES[name][k] for name in STYLE_NAMES] for k in _STYLE_KEYS[1:]])
_V0_FACTORS = np.array([STYLES[name]["v0_factor"] for name in STYLE_NAMES]).T  # lo, hi
for _a in (_STYLE_TABLE, _V0_FACTORS):
    _a.flags.writeable = False


def _lane_positions(rng: np.random.Generator, n: int, h: float, behind_fraction: float,
                    own_lane: bool, ego_x: float) -> np.ndarray:
    """x [m] of the ``n`` vehicles of one lane: gaps h * U(0.6, 1.4), a fraction
    ``behind_fraction`` behind the ego. Vehicles that would start before the road's start are
    placed ahead instead (same draws), so every lane gets its ``n`` vehicles."""
    # Python floats: the same IEEE operations as numpy's elementwise ones and its sequential
    # cumsum, without their per-call cost on a dozen values
    n_back = int(round(behind_fraction * n))
    gaps = (h * rng.uniform(0.6, 1.4, size=n)).tolist()
    first = h * (0.8 if own_lane else rng.uniform(0.0, 1.0))
    shift = 0.0 if own_lane else rng.uniform(0.0, 0.5) * h
    back, total = [], 0.0
    for g in gaps[:n_back]:
        total += g
        x = ego_x - (first + total - gaps[0])
        if not own_lane:
            x = x - shift
        back.append(x)
    fit = sum(x > ROAD_START_MARGIN for x in back)  # back is decreasing: its first ``fit`` fit
    if fit < n_back:
        n_back, back = fit, back[:fit]
    front, total = [], 0.0
    for g in gaps[n_back:]:
        total += g
        front.append(ego_x + first + total - gaps[n_back])
    return np.array(back + front, dtype=float)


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
    # rng.choice(main_lanes, size=count), rng.choice(styles, p=...) and the per-style
    # rng.uniform below are drawn the way Generator draws them (same draws, same values),
    # without its argument checks
    lane_idx = (rng.integers(0, len(main_lanes), size=count) if count
                else np.zeros(0, dtype=np.int64))
    counts = np.bincount(lane_idx, minlength=len(main_lanes)).tolist()
    xs = [_lane_positions(rng, n, h, behind_fraction, lane == ego_lane, ego_x)
          for lane, n in zip(main_lanes, counts, strict=True) if n]
    x = np.concatenate(xs) if xs else np.zeros(0)
    lane_ids = np.repeat(np.asarray(main_lanes, dtype=int), counts)  # grouped by lane
    m = len(x)

    weights = np.array([style_weights.get(s, 0.0) for s in STYLE_NAMES], dtype=float)
    if not (weights.min() >= 0 and weights.sum() > 0):
        raise ValueError(f"style_weights = {style_weights!r}: weights >= 0, not all 0, over "
                         f"{list(STYLE_NAMES)} expected")
    cdf = np.cumsum(weights / weights.sum())
    cdf /= cdf[-1]
    styles = cdf.searchsorted(rng.random(m), side="right")
    params = dict(zip(_STYLE_KEYS, _STYLE_TABLE[:, styles], strict=True))  # rows of (P, m)
    lo, hi = _V0_FACTORS
    order = np.argsort(styles, kind="stable")  # style by style: one U(lo, hi) draw per style
    by_style = styles[order]
    params["v0"][order] = v_lim * (lo[by_style] + (hi - lo)[by_style] * rng.random(m))
    speed = params["v0"] * rng.uniform(0.85, 1.0, size=m)
    # MOBIL decisions every lc_delay (1 s) on two phases, 0.5 s apart (see traffic.sim)
    lc_timer = 0.5 * rng.integers(0, 2, size=m)
    length, width = np.full(m, CAR_LENGTH), np.full(m, 2.0)
    if trucks is not None or assertive_rate > 0:
        x, speed = _heavy_and_assertive(rng, trucks, assertive_rate, x, lane_ids, ego_x, speed,
                                        params, styles, length, width)

    ys = np.empty(m)
    heading = np.empty(m)
    end = 0
    for lane, n in zip(main_lanes, counts, strict=True):
        end += n
        if n:
            sel = slice(end - n, end)
            xx, yy, hh = to_cartesian(road.lanes[lane], x[sel] - road.lanes[lane].points[0, 0],
                                      0.0)
            ys[sel], heading[sel] = yy, hh
    ex, ey, eh = to_cartesian(road.lanes[ego_lane], ego_x - road.lanes[ego_lane].points[0, 0], 0.0)
    tr = make_traffic(m + 1)  # the ego at 0, then the others; the rest keeps the defaults
    ego = dict(x=ego_x, y=float(ey), heading=float(eh), speed=ego_speed, lane=ego_lane,
               target_lane=ego_lane, lc_timer=0.0, mobil=False, length=CAR_LENGTH, width=2.0,
               **{k: EGO_PARAMS[k] if k != "v0" else ego_desired_speed for k in params},
               **{k: EGO_PARAMS[k] for k in ("b_max", "gap_offset", "lc_delay")})
    others = dict(x=x, y=ys, heading=heading, speed=speed, lane=lane_ids, target_lane=lane_ids,
                  lc_timer=lc_timer, length=length, width=width, **params)
    for k, v in ego.items():
        getattr(tr, k)[0] = v
    for k, v in others.items():
        getattr(tr, k)[1:] = v
    if gap_speeds:
        tr.speed = _gap_speeds(tr)
    return tr, np.concatenate([[-1], styles]).astype(int)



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
    speed = np.array(tr.speed).tolist()  # Python floats: the loop is sequential
    x, length, s0, T, b, lane = (np.asarray(a).tolist()
                                 for a in (tr.x, tr.length, tr.s0, tr.T, tr.b, tr.lane))
    order = np.lexsort((-np.asarray(tr.x), tr.lane)).tolist()  # by lane, front first
    for lead, i in zip(order[:-1], order[1:], strict=True):
        if lane[lead] != lane[i]:
            continue
        room = max(x[lead] - x[i] - 0.5 * (length[lead] + length[i]) - s0[i], 0.0)
        speed[i] = min(speed[i], room / T[i], math.sqrt(speed[lead] ** 2 + 2.0 * b[i] * room))
    return np.array(speed, dtype=float)
