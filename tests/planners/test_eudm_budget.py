"""The behaviour planners on hard scenes: a noisy 80-vehicle scene decided within the time
budget, a degraded (flagged) decision past it, typed errors for non-finite scenes."""

import dataclasses
import time

import numpy as np
import pytest

from epsilon_gym.planners.behaviour import InvalidSceneError, PlanningError
from epsilon_gym.planners.eudm import EudmConfig, EudmPlanner
from epsilon_gym.planners.mpdm import MpdmPlanner
from epsilon_gym.testing import make_scene

UNLIMITED = {"budget": {"decision_s": None}}  # no wall-clock cut: load cannot change a decision


def noisy_dense_scene(seed: int, time: float = 0.0, n: int = 80):
    """``n`` vehicles on 4 lanes around the ego, with perception noise added (position 1 m,
    speed 1 m/s, heading 0.1 rad) and reported."""
    rng = np.random.default_rng(seed)
    lanes = 4
    cars = []
    per_lane = n // lanes
    for lane in range(lanes):
        ds = np.linspace(-260.0, 300.0, per_lane) + rng.uniform(-5.0, 5.0, per_lane)
        for k, s in enumerate(ds):
            if lane == 1 and abs(s) < 12.0:  # room for the ego
                s += 25.0
            cars.append(dict(lane=lane, ds=float(s), speed=float(rng.uniform(18.0, 28.0)),
                             d=float(rng.normal(0.0, 0.2)), d_dot=float(rng.normal(0.0, 0.2)),
                             id=1 + lane * per_lane + k))
    scene = make_scene(cars, ego_lane=1, ego_speed=24.0, lanes=lanes, time=time,
                       position_std=1.0, heading_std=0.1)
    m = scene.n
    return dataclasses.replace(
        scene, x=scene.x + rng.normal(0.0, 1.0, m), y=scene.y + rng.normal(0.0, 1.0, m),
        speed=np.maximum(scene.speed + rng.normal(0.0, 1.0, m), 0.0),
        heading=scene.heading + rng.normal(0.0, 0.1, m), speed_std=1.0)


def _valid(d) -> bool:
    return (0 <= d.action < 9 and len(d.sequence) == 5 and np.all(np.isfinite(d.ego.x))
            and np.all(np.isfinite(d.ego.speed)) and d.scenarios and d.timing_ms["total"] > 0)


def test_noisy_dense_scene_is_decided_within_the_budget():
    """The default budget holds a whole dense decision. Measured as this thread's CPU time, so
    a loaded machine does not fail it; the planner's own wall-clock check is off, so load never
    degrades the decision either."""
    budget_s = EudmConfig().budget.decision_s
    planner = EudmPlanner(EudmConfig.from_dict(UNLIMITED))
    for k in range(4):  # a few planning cycles: tracks and beliefs build up
        scene = noisy_dense_scene(seed=k, time=0.5 * k)
        assert scene.n == 80
        t0 = time.thread_time()
        d = planner.plan(scene)
        cpu_s = time.thread_time() - t0
        assert _valid(d)
        assert cpu_s < budget_s, (cpu_s, d.timing_ms)


def test_past_the_budget_the_decision_is_degraded_and_flagged():
    scene = noisy_dense_scene(seed=3)
    full = EudmPlanner(EudmConfig.from_dict(UNLIMITED)).plan(scene)
    tight = EudmPlanner(EudmConfig.from_dict({"budget": {"decision_s": 1e-9}})).plan(scene)
    assert len(full.scenarios) > 1 and full.fallback is None
    assert _valid(tight) and tight.fallback == "time budget: most likely scenario only"
    assert len(tight.scenarios) == 1 and tight.scenarios[0].probability == 1.0
    assert tight.scenarios[0].intentions == full.scenarios[0].intentions


@pytest.mark.parametrize("planner_cls", [EudmPlanner, MpdmPlanner])
@pytest.mark.parametrize("field, value", [("x", np.nan), ("speed", np.inf), ("heading", -np.inf)])
def test_non_finite_scene_values_raise_a_typed_error(planner_cls, field, value):
    scene = noisy_dense_scene(seed=1)
    column = getattr(scene, field).copy()
    column[5] = value
    bad = dataclasses.replace(scene, **{field: column})
    with pytest.raises(InvalidSceneError, match=f"scene.{field} must be finite.*{scene.ids[5]}"):
        planner_cls().plan(bad)
    with pytest.raises(ValueError):  # an InvalidSceneError is a ValueError
        planner_cls().plan(dataclasses.replace(scene, time=np.nan))


def test_overflow_inside_the_planner_becomes_a_planning_error(monkeypatch):
    planner = EudmPlanner()

    def overflow(*args, **kwargs):
        raise OverflowError("math range error")

    monkeypatch.setattr(planner, "_scenarios", overflow)
    with pytest.raises(PlanningError, match="OverflowError"):
        planner.plan(noisy_dense_scene(seed=2))


def test_past_the_budget_the_emergency_switches_are_not_tried():
    # a stopped car 45 m ahead of the ego at 25 m/s: every tree sequence collides
    scene = make_scene([dict(lane=1, ds=45.0, speed=0.0, id=3),
                        dict(lane=2, ds=5.0, speed=25.0, id=4)],
                       ego_lane=1, ego_speed=25.0, time=1.0)
    no_evasive = {"reactive": {"evasive": False}}
    d = EudmPlanner(EudmConfig.from_dict({**no_evasive, **UNLIMITED})).plan(scene)
    assert d.fallback is None and d.sequence[0][0] in ("LCL", "LCR")  # the emergency swerve
    tight = EudmConfig.from_dict({**no_evasive, "budget": {"decision_s": 1e-9}})
    d = EudmPlanner(tight).plan(scene)
    assert d.fallback == ("time budget: emergency switches not tried; "
                          "every sequence rejected; chose the least-bad one")
    assert d.sequence[0][0] == "LK" and np.isfinite(d.ego.x).all()
