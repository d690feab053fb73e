"""The eudm+ssc agent's loop with a stand-in env and behaviour planner (no env, no EUDM)."""

import dataclasses
import types

import numpy as np
import pytest

from epsilon_gym.agents.eudm_ssc import EudmSscAgent
from epsilon_gym.eval.video import capture_frame, draw_epsilon_info
from epsilon_gym.testing import Car, make_decision, make_scene


class _FakeEudm:
    def __init__(self, config=None):
        from epsilon_gym.planners.eudm import EudmConfig

        self.config = config or EudmConfig()  # as EudmPlanner

    def plan(self, scene):
        return make_decision(scene)


def _env(scene):
    surf = types.SimpleNamespace(origin=np.array([scene.ego.x - 20.0, scene.ego.y - 10.0]),
                                 scaling=5.0)
    config = {"action": {"type": "continuous"}, "policy_frequency": 2}
    unwrapped = types.SimpleNamespace(perceive=lambda: scene, config=config,
                                      viewer=types.SimpleNamespace(sim_surface=surf))
    return types.SimpleNamespace(unwrapped=unwrapped)


@pytest.fixture
def fake_eudm(monkeypatch):
    import epsilon_gym.planners.eudm as eudm_pkg

    monkeypatch.setattr(eudm_pkg, "EudmPlanner", _FakeEudm, raising=False)


def test_act_plans_tracks_and_reports(fake_eudm):
    scene = make_scene([Car(1, 60.0, 18.0)], ego_lane=1, ego_s=100.0, ego_speed=20.0, lanes=4)
    agent = EudmSscAgent()
    env = _env(scene)
    agent.reset(env, 0)
    action = agent.act(None, {})
    assert action.dtype == np.float32 and action.shape == (2,) and np.all(np.abs(action) <= 1)
    info = agent.last_info
    assert info.fallback is None and info.ssc.ok and info.decision is not None
    assert info.replanned and info.replan_reason == "start"
    assert info.timing_ms.total >= info.timing_ms.eudm + info.timing_ms.ssc > 0
    frame = np.zeros((60, 200, 3), dtype=np.uint8)
    out = draw_epsilon_info(frame, env, info)
    assert out.shape == frame.shape and out.any() and not frame.any()
    env.render = lambda: frame
    assert np.array_equal(capture_frame(env, agent)[:frame.shape[0]], out)  # + caption below


def test_infeasible_plan_falls_back(fake_eudm):
    scene = make_scene([Car(1, 9.0, 0.0)], ego_lane=1, ego_s=100.0, ego_speed=20.0, lanes=4)
    agent = EudmSscAgent()
    agent.reset(_env(scene), 0)
    action = agent.act(None, {})
    info = agent.last_info
    assert info.ssc_failure == "infeasible_corridor" and info.fallback == "max_brake"
    assert action[0] == pytest.approx(-1.0)


def test_wrong_action_type_is_refused(fake_eudm):
    env = _env(make_scene(lanes=4))
    env.unwrapped.config["action"] = {"type": "semantic"}
    with pytest.raises(ValueError, match="continuous"):
        EudmSscAgent().reset(env, 0)


def test_declares_10_hz_and_tracks_between_planning_cycles(fake_eudm):
    """The agent asks for 10 Hz, re-tracks its trajectory between planning cycles (every 0.5 s)
    and replans at once when a vehicle ahead now stands on the trajectory."""
    assert EudmSscAgent.env_config["policy_frequency"] == 10
    scenes = {}
    env = _env(make_scene(lanes=4))
    env.unwrapped.config["policy_frequency"] = 10
    env.unwrapped.perceive = lambda: scenes["now"]
    agent = EudmSscAgent()
    agent.reset(env, 0)
    assert agent.pipeline.tracker.config.dt == pytest.approx(0.1)
    reasons = []
    for k in range(7):
        ego_s = 100.0 + 20.0 * 0.1 * k
        scenes["now"] = make_scene([Car(1, 190.0 - ego_s, 20.0)], ego_lane=1, ego_s=ego_s,
                                   ego_speed=20.0, time=0.1 * k, lanes=4)
        agent.act(None, {})
        reasons.append(agent.last_info.replan_reason)
        assert agent.last_info.replanned == (reasons[-1] is not None)
    assert reasons == ["start", None, None, None, None, "period", None]
    # a vehicle appears 15 m ahead in the ego's lane, standing: conflict, replan now
    scenes["now"] = make_scene([Car(1, 76.0, 20.0), Car(1, 15.0, 0.0)], ego_lane=1, ego_s=114.0,
                               ego_speed=20.0, time=0.7, lanes=4)
    agent.act(None, {})
    assert agent.last_info.replan_reason == "conflict"


def test_replans_at_the_onset_of_a_cut_in(fake_eudm):
    """Between planning cycles a car in the next lane that starts drifting toward the ego's lane
    (0.2 m/s, which CFB's belief reads as a lane change) makes the agent replan at once
    (reason "intention"); one drifting away does not."""
    scenes = {}
    env = _env(make_scene([Car(1, 8.0, 22.0)], lanes=4, ego_lane=2, time=0.0))
    env.unwrapped.config["policy_frequency"] = 10
    env.unwrapped.perceive = lambda: scenes["now"]
    agent = EudmSscAgent()
    agent.reset(env, 0)
    reasons = []
    for k, d_dot in enumerate([0.0, 0.0, 0.2, -0.2]):  # left-positive: lane 1 -> lane 2 is -
        scenes["now"] = make_scene([Car(1, 8.0, 22.0, d_dot=d_dot, id=3)],
                                   lanes=4, ego_lane=2, ego_s=500.0 + 2.5 * k, time=0.1 * k)
        agent.act(None, {})
        reasons.append(agent.last_info.replan_reason)
    assert reasons == ["start", None, None, "intention"]


def _scripted_cut_in(policy_frequency: int, gap: float = 6.0, deficit: float = 3.0,
                     t_cut: float = 0.3, lat_speed: float = 1.5, brake: float = 3.0,
                     duration: float = 5.0) -> tuple[bool, float]:
    """Closed loop of the real agent (real EUDM, SSC, tracker) on a straight 3-lane road: the
    ego at 25 m/s in lane 1 (y = 4 m), a car ``gap`` [m] ahead (bumper to bumper) in lane 0 and
    ``deficit`` [m/s] slower moves into the ego's lane from ``t_cut`` [s] at ``lat_speed``
    [m/s] while braking at ``brake`` [m/s^2]. The env holds each action for 1/policy_frequency
    s (kinematic bicycle at 10 Hz). Returns (collided, least bumper gap [m] while in lane)."""
    from epsilon_gym.traffic.bicycle import ACCEL_RANGE, MAX_STEER, bicycle_step
    from epsilon_gym.traffic.collision import boxes_overlap
    from epsilon_gym.traffic.road import straight_highway
    from epsilon_gym.traffic.scene import EgoState, Scene

    road = straight_highway(3)
    ego = {"x": 100.0, "y": 4.0, "h": 0.0, "v": 25.0, "a": 0.0}
    car = {"x": 105.0 + gap, "y": 0.0, "h": 0.0, "v": 25.0 - deficit}
    clock = {"t": 0.0}

    def perceive() -> Scene:
        lane = int(np.argmin([abs(ego["y"] - 4.0 * i) for i in range(3)]))
        return Scene(time=clock["t"], ego=EgoState(ego["x"], ego["y"], ego["h"], ego["v"], ego["a"],
                                                   5.0, 2.0, lane, lane),
                     road=road, speed_limit=30.0, desired_speed=30.0, ids=np.array([7]),
                     x=np.array([car["x"]]), y=np.array([car["y"]]), heading=np.array([car["h"]]),
                     speed=np.array([car["v"]]), length=np.array([5.0]), width=np.array([2.0]))

    env = types.SimpleNamespace(unwrapped=types.SimpleNamespace(
        perceive=perceive, viewer=None,
        config={"action": {"type": "continuous"}, "policy_frequency": policy_frequency}))
    agent = EudmSscAgent()
    agent.reset(env, 0)
    hit, least_gap = False, np.inf
    while clock["t"] < duration - 1e-9 and not hit:
        action = agent.act(None, {})
        for _ in range(int(round(10 / policy_frequency))):
            ego["x"], ego["y"], ego["h"], ego["v"] = bicycle_step(
                ego["x"], ego["y"], ego["h"], ego["v"], ACCEL_RANGE * action[0],
                MAX_STEER * action[1], 5.0, 0.1)
            ego["a"] = ACCEL_RANGE * float(action[0])
            if clock["t"] >= t_cut:
                car["y"] = min(car["y"] + lat_speed * 0.1, 4.0)
                car["v"] = max(car["v"] - brake * 0.1, 0.0)
            car["h"] = float(np.arctan2(lat_speed, car["v"])) if 0.0 < car["y"] < 4.0 else 0.0
            car["x"] += car["v"] * 0.1
            clock["t"] += 0.1
            hit |= bool(boxes_overlap(ego["x"], ego["y"], ego["h"], 5.0, 2.0,
                                      car["x"], car["y"], car["h"], 5.0, 2.0))
            if abs(car["y"] - ego["y"]) < 2.0:
                least_gap = min(least_gap, car["x"] - ego["x"] - 5.0)
    return hit, float(least_gap)


def test_braking_cut_in_is_survived_at_10_hz_not_at_2_hz():
    """A car cuts in 6 m ahead, 3 m/s slower, braking at 3 m/s^2: the agent at its declared
    10 Hz keeps a gap; the same agent holding each action for 0.5 s (the env's default
    2 Hz) reacts too late and collides."""
    hit, gap = _scripted_cut_in(EudmSscAgent.env_config["policy_frequency"])
    assert not hit and gap > 1.0
    hit_2hz, gap_2hz = _scripted_cut_in(2)
    assert hit_2hz or gap_2hz < gap - 1.0


def test_behaviour_planner_sees_the_agents_own_target_lane(monkeypatch):
    """Under the continuous action the env reports the spawn lane as the ego's target lane for
    the whole episode; EUDM would read that as an unfinished lane change back to it (the
    lane-change ping-pong). The agent passes its own: the lane it is in when keeping it, SSC's
    reference lane while changing lanes."""

    import epsilon_gym.planners.eudm as eudm_pkg

    seen = []

    class _Recording(_FakeEudm):
        def plan(self, scene):  # always changes to lane 2
            seen.append(scene.ego.target_lane)
            return make_decision(scene, target_lane=2)

    stale = make_scene([Car(1, 100.0, 20.0)], ego_lane=1, ego_s=100.0, ego_speed=20.0,
                       lanes=4)
    stale = dataclasses.replace(stale, ego=dataclasses.replace(stale.ego, target_lane=0))
    monkeypatch.setattr(eudm_pkg, "EudmPlanner", _Recording, raising=False)
    agent = EudmSscAgent()
    agent.reset(_env(stale), 0)
    agent.act(None, {})
    assert seen == [1] and agent.trajectory.meta.ref_lane == 2
    later = dataclasses.replace(stale, time=0.5)  # next planning cycle, still in lane 1
    agent.env.unwrapped.perceive = lambda: later
    agent.act(None, {})
    assert seen == [1, 2]


def test_numeric_trouble_gives_a_finite_action_and_a_fallback():
    """A NaN vehicle (EUDM refuses the scene), huge perception noise, a NaN decision, an
    OverflowError from the behaviour planner, a ValueError inside SSC and a NaN ego state each
    end in a finite action, never in an exception: a fallback kind, or for the noise a retried
    plan."""
    import warnings

    from epsilon_gym.planners.epsilon import EpsilonConfig, EpsilonPipeline
    from epsilon_gym.planners.eudm import EudmPlanner

    scene = make_scene([Car(1, 30.0, 20.0), Car(2, 10.0, 22.0)], ego_lane=1, lanes=3)

    class _NanDecision(_FakeEudm):
        def plan(self, scene):
            d = make_decision(scene)
            return dataclasses.replace(d, ego=dataclasses.replace(d.ego, x=d.ego.x * np.nan))

    class _Overflow(_FakeEudm):
        def plan(self, scene):
            raise OverflowError("math range error")

    def broken_ssc(pipeline):
        def plan(scene, decision):
            raise ValueError("array must not contain infs or NaNs")
        pipeline.ssc.plan = plan
        return pipeline

    nan_vehicle = dataclasses.replace(scene, x=np.array([np.nan, scene.x[1]]))
    noisy = dataclasses.replace(scene, position_std=1e6)
    nan_ego = dataclasses.replace(scene, ego=dataclasses.replace(scene.ego, speed=np.nan))
    cases = [(EpsilonPipeline(EudmPlanner()), nan_vehicle), (EpsilonPipeline(EudmPlanner()), noisy),
             (EpsilonPipeline(_NanDecision()), scene), (EpsilonPipeline(_Overflow()), scene),
             (broken_ssc(EpsilonPipeline(_FakeEudm())), scene),
             (EpsilonPipeline(_FakeEudm()), nan_ego)]
    kinds = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for pipeline, sc in cases:
            action, info = pipeline.step(sc)
            assert action.dtype == np.float32 and np.all(np.isfinite(action)), info
            assert np.all(np.abs(action) <= 1) and info.replanned
            kinds.append(info.fallback if info.fallback or info.ssc is None else info.ssc.message)
    # the noisy scene's decision changes lanes in its second layer: SSC retries it as lane
    # keeping (the perceived start blocked: with the bare footprint), the others fall back
    assert kinds[1].startswith("lane keeping instead")
    assert None not in kinds[:1] + kinds[2:]
    assert info.numeric_error == "non-finite ego state" and info.trajectory is None
    assert np.array_equal(action, [-1.0, 0.0])
    assert cases[4][0].info.numeric_error.startswith("ValueError")
    assert cases[3][0].info.eudm_error.startswith("OverflowError")
    assert cases[2][0].info.ssc_failure == "bad_input"
    with pytest.raises(ValueError, match="infs or NaNs"):  # strict: re-raised
        strict = broken_ssc(EpsilonPipeline(_FakeEudm(), EpsilonConfig(strict=True)))
        strict.step(scene)


def test_pipeline_reset_forgets_the_episode():
    from epsilon_gym.planners.epsilon import EpsilonPipeline
    from epsilon_gym.planners.eudm import EudmPlanner

    scene = make_scene([Car(1, 60.0, 18.0)], ego_lane=1, ego_s=100.0, ego_speed=20.0, lanes=4)
    pipeline = EpsilonPipeline(EudmPlanner(), dt=0.1)
    first, info = pipeline.step(scene)
    assert info.replan_reason == "start" and pipeline.trajectory is not None
    assert pipeline.step(dataclasses.replace(scene, time=0.1))[1].replan_reason is None
    pipeline.reset()
    assert pipeline.trajectory is None and pipeline.info is None
    assert pipeline.eudm.last_time == -np.inf
    again, info = pipeline.step(scene)
    assert info.replan_reason == "start" and np.array_equal(again, first)
