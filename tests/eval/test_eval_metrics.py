"""Episode metrics and the driving score on hand-made episode logs."""

import math

import numpy as np
import pytest

from epsilon_gym.envs.info_keys import INFO_KEYS
from epsilon_gym.eval.metrics import (
    ROUTE_INFO_KEYS,
    SCORE_WEIGHTS,
    TTC_CAP,
    driving_score,
    episode_metrics,
)


def make_log(n=10, dt=0.5, speed=20.0, limit=25.0, **per_step):
    """Reset info + ``n`` step infos at constant ``speed``; ``per_step[key]`` lists override a key
    at each step (length ``n``)."""
    base = dict.fromkeys(INFO_KEYS, 0.0)
    base.update(crashed=False, collision=False, at_fault=False, offroad=False, lane=0,
                lane_change=False, min_ttc=math.inf, time_headway=math.inf, action=1, rewards={},
                route_completed=False, route_failed=False, distance_to_goal=math.inf)
    speeds = list(np.broadcast_to(speed, n)) if n else []
    infos = [dict(base, time=0.0, speed=speeds[0] if n else speed, speed_limit=limit)]
    progress = 0.0
    for i in range(1, n + 1):
        progress += dt * speeds[i - 1]
        info = dict(base, time=i * dt, speed=speeds[i - 1], speed_limit=limit, progress=progress,
                    step_progress=dt * speeds[i - 1])
        for key, values in per_step.items():
            info[key] = values[i - 1]
        infos.append(info)
    return infos


def test_clean_episode_known_progress_and_score():
    m = episode_metrics(make_log(), terminated=False, truncated=True)
    assert m["success"] and not m["collision"] and not m["offroad"]
    assert m["steps"] == 10 and m["duration_s"] == pytest.approx(5.0)
    assert m["progress_m"] == pytest.approx(100.0)
    assert m["mean_speed"] == pytest.approx(20.0)
    assert m["speed_limit_ratio"] == pytest.approx(0.8)
    assert m["score_progress"] == pytest.approx(100.0 / (25.0 * 5.0))
    assert (m["score_ttc"], m["score_speed"], m["score_comfort"]) == (1.0, 1.0, 1.0)
    assert m["min_ttc_s"] == TTC_CAP
    assert m["driving_score"] == pytest.approx((5 * 0.8 + 5 + 4 + 2) / 16)


def test_known_collision_scores_zero():
    collision = [False] * 10
    collision[2] = True
    crashed = [i >= 2 for i in range(10)]
    log = make_log(n=3, collision=collision[:3], at_fault=[False, False, True],
                   crashed=crashed[:3])
    m = episode_metrics(log, terminated=True, truncated=False)
    assert m["collision"] and m["at_fault_collision"] and not m["success"]
    assert m["driving_score"] == 0.0
    # Not at fault: still a collision, still 0 (the rule), but not at fault.
    log = make_log(n=3, collision=[False, False, True], at_fault=[True, False, False])
    m = episode_metrics(log, terminated=True, truncated=False)
    assert m["collision"] and not m["at_fault_collision"] and m["driving_score"] == 0.0


def test_offroad_and_early_end_are_failures():
    m = episode_metrics(make_log(offroad=[False] * 9 + [True]), terminated=True, truncated=False)
    assert m["offroad"] and not m["success"] and m["driving_score"] == 0.0
    m = episode_metrics(make_log(), terminated=False, truncated=False)  # did not reach the end
    assert not m["success"] and m["driving_score"] > 0


def test_known_jerk_comfort_and_lateral_acceleration():
    jerk = [1.0, 2.0, 3.0, 4.0] * 2 + [0.0, 0.0]
    max_jerk = [1.0] * 5 + [10.0] * 5
    lat = [0.0] * 9 + [-6.0]
    m = episode_metrics(make_log(jerk=jerk, max_abs_jerk=max_jerk, lateral_acceleration=lat),
                        terminated=False, truncated=True)
    assert m["mean_abs_jerk"] == pytest.approx(np.mean(jerk))
    assert m["max_abs_jerk"] == 10.0
    assert m["max_abs_lateral_acceleration"] == 6.0
    assert m["score_comfort"] == pytest.approx(0.5)  # steps 1-5 ok, 6-10 jerky (10 also lateral)
    m = episode_metrics(make_log(lateral_acceleration=lat), False, True)
    assert m["score_comfort"] == pytest.approx(0.9)
    m = episode_metrics(make_log(acceleration=[-5.0] + [0.0] * 9), False, True)
    assert m["score_comfort"] == pytest.approx(0.9)


def test_lane_changes_speed_headway_ttc_and_latency():
    lane_change = [False, True, False, False, True, False, False, False, False, False]
    speed = [3.0, 3.0] + [20.0] * 8
    log = make_log(lane_change=lane_change, speed=speed,
                   time_headway=[0.5, 2.0, 2.0, 0.8, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0],
                   min_ttc=[5.0, 0.9] + [math.inf] * 8)
    m = episode_metrics(log, False, True, latencies_s=[0.001, 0.002, 0.003, 0.004, 0.1])
    assert m["lane_changes"] == 2
    assert m["progress_m"] == pytest.approx(0.5 * (3 + 3 + 8 * 20))
    assert m["lane_changes_per_km"] == pytest.approx(2000 / m["progress_m"])
    assert m["time_below_min_speed_s"] == pytest.approx(1.0)
    assert m["mean_speed"] == pytest.approx((3 * 2 + 20 * 8) / 10)
    assert m["headway_violation_frac"] == pytest.approx(0.2)
    assert m["min_ttc_s"] == pytest.approx(0.9) and m["score_ttc"] == 0.0
    assert m["decision_latency_ms"] == pytest.approx(3.0)
    assert m["decision_latency_p95_ms"] == pytest.approx(np.percentile([1, 2, 3, 4, 100], 95))


def test_overspeed_lowers_the_speed_term():
    m = episode_metrics(make_log(speed=31.115, limit=30.0), False, True)
    assert m["score_speed"] == pytest.approx(0.5)
    m = episode_metrics(make_log(speed=40.0, limit=30.0), False, True)
    assert m["score_speed"] == 0.0 and m["score_progress"] == 1.0
    w = SCORE_WEIGHTS
    assert m["driving_score"] == pytest.approx((w["progress"] + w["ttc"] + w["comfort"])
                                               / sum(w.values()))


def test_score_edge_cases_and_bounds():
    assert driving_score(True, False, 1, 1, 1, 1) == 0.0
    assert driving_score(False, True, 1, 1, 1, 1) == 0.0
    assert driving_score(False, False, 1, 1, 1, 1) == 1.0
    assert driving_score(False, False, 0, 0, 0, 0) == 0.0
    rng = np.random.default_rng(0)
    for _ in range(200):
        log = make_log(n=5, speed=rng.uniform(0, 40), limit=rng.uniform(5, 40),
                       max_abs_jerk=rng.uniform(0, 10, 5), min_ttc=rng.uniform(0, 5, 5))
        s = episode_metrics(log, False, True)["driving_score"]
        assert 0.0 <= s <= 1.0
    # Zero progress: the progress term floors at 0.1 m, the score stays in [0, 1].
    m = episode_metrics(make_log(speed=0.0), False, True)
    assert m["score_progress"] == pytest.approx(0.1 / 125.0) and 0 <= m["driving_score"] <= 1


def test_episode_without_steps():
    m = episode_metrics(make_log(n=0), terminated=False, truncated=True)
    assert m["steps"] == 0 and m["progress_m"] == 0.0 and 0 <= m["driving_score"] <= 1
    assert math.isnan(m["decision_latency_ms"])
    with pytest.raises(ValueError):
        episode_metrics([], False, True)


ROUTE_FIELDS = ("route_completion", "route_failure", "route_length_m", "distance_to_goal_m",
                "route_progress")


def route_log(length=150.0, completed_at=None, failed_at=None, n=10, **kw):
    """``make_log`` with a route ``length`` m ahead at reset (progress 10 m per step), completed
    or failed at step ``completed_at`` / ``failed_at`` (1-based; the log ends there)."""
    end = completed_at or failed_at or n
    log = make_log(n=end, **kw)
    for i, info in enumerate(log):
        info["distance_to_goal"] = max(length - info["progress"], 0.0)
        info["route_completed"] = completed_at is not None and i >= completed_at
        info["route_failed"] = failed_at is not None and i >= failed_at
    return log


def test_without_a_route_the_route_keys_change_nothing():
    rng = np.random.default_rng(1)
    for _ in range(20):
        log = make_log(n=6, speed=rng.uniform(0, 40), limit=rng.uniform(5, 40),
                       max_abs_jerk=rng.uniform(0, 10, 6), min_ttc=rng.uniform(0, 5, 6))
        with_keys = episode_metrics(log, False, True)
        bare = episode_metrics([{k: v for k, v in i.items() if k not in ROUTE_INFO_KEYS}
                                for i in log], False, True)
        assert repr(with_keys) == repr(bare)  # bit-identical (NaN latencies included)
        assert all(with_keys[k] is None for k in ROUTE_FIELDS)


def test_route_failure_scores_zero():
    m = episode_metrics(route_log(length=60.0, failed_at=7, speed=20.0), True, False)
    assert m["route_failure"] and not m["route_completion"] and not m["success"]
    assert m["driving_score"] == 0.0 and not m["collision"]
    assert driving_score(False, False, 1, 1, 1, 1, route_failed=True) == 0.0


def test_early_route_completion_is_not_penalised():
    # Completed at step 3 of 10 (30 m of a 150 m route): the progress term is the completion.
    m = episode_metrics(route_log(completed_at=3, speed=20.0, limit=20.0), True, False)
    assert m["route_completion"] and not m["route_failure"] and m["success"]
    assert m["terminated"] and m["score_progress"] == 1.0 and m["driving_score"] == 1.0
    assert m["route_length_m"] == 150.0 and m["distance_to_goal_m"] == pytest.approx(120.0)
    # The same route timed out before the goal: the share of the route driven.
    m = episode_metrics(route_log(n=6, speed=20.0, limit=20.0), False, True)
    assert not m["route_completion"] and not m["success"]
    assert m["score_progress"] == pytest.approx(60.0 / 150.0) == m["route_progress"]
    assert m["driving_score"] == pytest.approx((5 * 0.4 + 5 + 4 + 2) / 16)
