"""Per-episode driving metrics and the driving score, computed from the env's per-step ``info``.

``infos[0]`` is the reset info, ``infos[i]`` the info after step ``i`` (SI units); per-step
quantities are weighted by the step's duration [s]. Score (nuPlan style, in [0, 1]):
``no_collision * no_offroad * no_route_failure * (5*progress + 5*ttc + 4*speed + 2*comfort) / 16``
(with a route, ``progress`` is the route completion); each term's definition and its departures
from nuPlan: docs/design/eval.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

MIN_PROGRESS_SPEED = 5.0      # [m/s] below this the ego counts as not making progress
HEADWAY_MIN = 1.0             # [s] time headway below this is a violation
TTC_BOUND = 0.95              # [s] nuPlan's time-to-collision bound
TTC_CAP = 10.0                # [s] reported min TTC is capped here (inf: no closing leader)
OVERSPEED_THRESHOLD = 2.23    # [m/s] nuPlan's max_overspeed_value_threshold
LON_ACC_BOUNDS = (-4.05, 2.40)  # [m/s^2] nuPlan comfort bounds
LAT_ACC_MAX = 4.89            # [m/s^2]
LON_JERK_MAX = 4.13           # [m/s^3]
SCORE_WEIGHTS = {"progress": 5.0, "ttc": 5.0, "speed": 4.0, "comfort": 2.0}
MIN_LANE_CHANGE_DISTANCE = 1.0  # [m] progress floor when normalising lane changes per km
# The info keys ``episode_metrics`` reads to compute the driving score (a subset of
# envs/info_keys.INFO_KEYS); an env whose info lacks one would be scored from defaults.
SCORE_INFO_KEYS = ("time", "speed", "speed_limit", "collision", "offroad", "progress",
                   "acceleration", "lateral_acceleration", "max_abs_jerk", "min_ttc")
# The route keys it also reads in an env with a route (without them: no route).
ROUTE_INFO_KEYS = ("route_completed", "route_failed", "distance_to_goal")
MIN_ROUTE_LENGTH = 0.1  # [m] floor of the route length when normalising route progress


def _arr(steps: Sequence[dict], key: str, default: float = 0.0) -> np.ndarray:
    return np.array([float(s.get(key, default)) for s in steps], dtype=float)


def _finite(x: float) -> float:
    return float(x) if math.isfinite(x) else float("nan")


def driving_score(collision: bool, offroad: bool, progress: float, ttc: float,
                  speed: float, comfort: float, route_failed: bool = False) -> float:
    """The episode's driving score in [0, 1] from its multipliers and terms (module docstring)."""
    if collision or offroad or route_failed:
        return 0.0
    w = SCORE_WEIGHTS
    total = (w["progress"] * progress + w["ttc"] * ttc + w["speed"] * speed
             + w["comfort"] * comfort)
    return float(np.clip(total / sum(w.values()), 0.0, 1.0))


def has_route(infos: Sequence[dict]) -> bool:
    """Whether the episode has a route: a finite ``distance_to_goal`` at reset, or a step that
    completed or failed one."""
    d0 = float(infos[0].get("distance_to_goal", math.inf)) if infos else math.inf
    return math.isfinite(d0) or any(s.get("route_completed") or s.get("route_failed")
                                    for s in infos[1:])


def route_metrics(infos: Sequence[dict]) -> dict[str, float | bool | None]:
    """``route_completion`` / ``route_failure`` (bool: the route was completed / failed at some
    step), ``route_length_m`` (distance to goal at reset [m]), ``distance_to_goal_m`` (at the
    end [m]) and ``route_progress`` (share of the route length driven, in [0, 1]). All None
    when the episode has no route."""
    if not has_route(infos):
        return dict.fromkeys(("route_completion", "route_failure", "route_length_m",
                              "distance_to_goal_m", "route_progress"))
    steps = infos[1:]
    length = _finite(float(infos[0].get("distance_to_goal", math.nan)))
    left = _finite(float(infos[-1].get("distance_to_goal", math.nan)))
    driven = (length - left) / max(length, MIN_ROUTE_LENGTH)
    return {
        "route_completion": bool(any(s.get("route_completed") for s in steps)),
        "route_failure": bool(any(s.get("route_failed") for s in steps)),
        "route_length_m": length,
        "distance_to_goal_m": left,
        "route_progress": float(np.clip(np.nan_to_num(driven, nan=0.0), 0.0, 1.0)),
    }


def episode_metrics(infos: Sequence[dict], terminated: bool, truncated: bool,
                    latencies_s: Sequence[float] = ()) -> dict[str, float | int | bool]:
    """All metrics of one episode (units in the key names; see the module docstring).

    ``infos``: reset info then one info per step. ``latencies_s``: ``agent.act`` wall times [s].
    """
    if not infos:
        raise ValueError("an episode needs at least the reset info")
    steps = list(infos[1:])
    n = len(steps)
    times = _arr(infos, "time")
    dt = np.diff(times) if n else np.zeros(0)
    duration = float(times[-1] - times[0]) if n else 0.0
    w = dt / dt.sum() if n and dt.sum() > 0 else (np.full(n, 1.0 / n) if n else np.zeros(0))

    collision = bool(any(s.get("collision") for s in steps) or infos[-1].get("crashed", False))
    at_fault = bool(any(s.get("collision") and s.get("at_fault") for s in steps))
    offroad = bool(any(s.get("offroad") for s in steps))
    route = route_metrics(infos)
    if route["route_completion"] is None:
        success = bool(truncated and not terminated and not collision and not offroad)
    else:
        success = bool(route["route_completion"] and not route["route_failure"]
                       and not collision and not offroad)

    speed = _arr(steps, "speed")
    limit = _arr(steps, "speed_limit", default=float("nan"))
    progress = float(infos[-1].get("progress", 0.0)) if n else 0.0
    lane_changes = int(sum(bool(s.get("lane_change")) for s in steps))
    jerk = np.abs(_arr(steps, "jerk"))
    max_jerk = np.abs(_arr(steps, "max_abs_jerk"))
    lat_acc = np.abs(_arr(steps, "lateral_acceleration"))
    acc = _arr(steps, "acceleration")
    ttc = _arr(steps, "min_ttc", default=float("inf"))
    headway = _arr(steps, "time_headway", default=float("inf"))
    min_ttc = float(np.min(ttc)) if n else float("inf")

    # Score terms.
    reference = float(np.nansum(limit * dt)) if n else 0.0
    progress_term = min(1.0, max(progress, 0.1) / max(reference, 0.1))
    if route["route_completion"] is not None:  # with a route: how much of it was driven
        progress_term = 1.0 if route["route_completion"] else route["route_progress"]
    ttc_term = 1.0 if min_ttc >= TTC_BOUND else 0.0
    overspeed = np.maximum(0.0, np.nan_to_num(speed - limit, nan=0.0))
    speed_term = max(0.0, 1.0 - float(np.sum(w * overspeed)) / OVERSPEED_THRESHOLD) if n else 1.0
    comfy = ((acc >= LON_ACC_BOUNDS[0]) & (acc <= LON_ACC_BOUNDS[1])
             & (lat_acc <= LAT_ACC_MAX) & (max_jerk <= LON_JERK_MAX))
    comfort_term = float(np.sum(w * comfy)) if n else 1.0

    lat_ms = np.asarray(latencies_s, dtype=float) * 1e3
    return {
        "success": success,
        "collision": collision,
        "at_fault_collision": at_fault,
        "offroad": offroad,
        "terminated": bool(terminated),
        "truncated": bool(truncated),
        "steps": n,
        "duration_s": duration,
        "progress_m": progress,
        "mean_speed": float(np.sum(w * speed)) if n else 0.0,
        "speed_limit_ratio": float(np.nansum(w * speed / limit)) if n else float("nan"),
        "time_below_min_speed_s": float(np.sum(dt * (speed < MIN_PROGRESS_SPEED))),
        "mean_abs_jerk": float(np.sum(w * jerk)) if n else 0.0,
        "max_abs_jerk": float(np.max(max_jerk)) if n else 0.0,
        "max_abs_lateral_acceleration": float(np.max(lat_acc)) if n else 0.0,
        "lane_changes": lane_changes,
        "lane_changes_per_km": 1000.0 * lane_changes / max(progress, MIN_LANE_CHANGE_DISTANCE),
        "min_ttc_s": min(min_ttc, TTC_CAP),
        "headway_violation_frac": float(np.sum(w * (headway < HEADWAY_MIN))) if n else 0.0,
        "decision_latency_ms": _finite(float(np.median(lat_ms))) if lat_ms.size else float("nan"),
        "decision_latency_p95_ms": (_finite(float(np.percentile(lat_ms, 95)))
                                    if lat_ms.size else float("nan")),
        **route,
        "score_progress": progress_term,
        "score_ttc": ttc_term,
        "score_speed": speed_term,
        "score_comfort": comfort_term,
        "driving_score": driving_score(collision, offroad, progress_term, ttc_term,
                                       speed_term, comfort_term,
                                       route_failed=bool(route["route_failure"])),
    }
