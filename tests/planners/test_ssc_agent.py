"""The eudm+ssc agent's loop with a stand-in env and behaviour planner (no env, no EUDM)."""

import types

import numpy as np
import pytest

from epsilon_gym.agents.eudm_ssc import EudmSscAgent
from epsilon_gym.planners.ssc.testing import make_decision, make_scene


class _FakeEudm:
    def __init__(self, config=None):
        self.config = config

    def plan(self, scene):
        return make_decision(scene)


def _env(scene):
    surf = types.SimpleNamespace(origin=np.array([scene.ego.x - 20.0, scene.ego.y - 10.0]), scaling=5.0)
    unwrapped = types.SimpleNamespace(perceive=lambda: scene, config={"action": {"type": "continuous"},
                                                                      "policy_frequency": 2},
                                      viewer=types.SimpleNamespace(sim_surface=surf))
    return types.SimpleNamespace(unwrapped=unwrapped)


@pytest.fixture
def fake_eudm(monkeypatch):
    import epsilon_gym.planners.eudm as eudm_pkg

    monkeypatch.setattr(eudm_pkg, "EudmPlanner", _FakeEudm, raising=False)


def test_act_plans_tracks_and_reports(fake_eudm):
    scene = make_scene(ego_lane=1, ego_s=100.0, ego_speed=20.0, agents=[(1, 160.0, 18.0)])
    agent = EudmSscAgent()
    env = _env(scene)
    agent.reset(env, 0)
    action = agent.act(None, {})
    assert action.dtype == np.float32 and action.shape == (2,) and np.all(np.abs(action) <= 1)
    info = agent.last_info
    assert info["fallback"] is None and info["ssc"].ok and info["decision"] is not None
    assert set(info["timing_ms"]) >= {"eudm", "ssc", "total"}
    frame = np.zeros((60, 200, 3), dtype=np.uint8)
    out = agent.render_overlay(frame, env)
    assert out.shape == frame.shape and out.any() and not frame.any()


def test_infeasible_plan_falls_back(fake_eudm):
    scene = make_scene(ego_lane=1, ego_s=100.0, ego_speed=20.0, agents=[(1, 109.0, 0.0)])
    agent = EudmSscAgent()
    agent.reset(_env(scene), 0)
    action = agent.act(None, {})
    info = agent.last_info
    assert info["ssc_failure"] == "infeasible_corridor" and info["fallback"] == "max_brake"
    assert action[0] == pytest.approx(-1.0)


def test_wrong_action_type_is_refused(fake_eudm):
    env = _env(make_scene())
    env.unwrapped.config["action"] = {"type": "semantic"}
    with pytest.raises(ValueError, match="continuous"):
        EudmSscAgent().reset(env, 0)


def test_declares_10_hz_and_tracks_between_planning_cycles(fake_eudm):
    """The agent asks for 10 Hz, re-tracks its trajectory between planning cycles (every 0.5 s)
    and replans at once when a vehicle ahead now stands on the trajectory."""
    assert EudmSscAgent.env_config["policy_frequency"] == 10
    scenes = {}
    env = _env(make_scene())
    env.unwrapped.config["policy_frequency"] = 10
    env.unwrapped.perceive = lambda: scenes["now"]
    agent = EudmSscAgent()
    agent.reset(env, 0)
    assert agent.tracker.config.dt == pytest.approx(0.1)
    reasons = []
    for k in range(7):
        scenes["now"] = make_scene(ego_lane=1, ego_s=100.0 + 20.0 * 0.1 * k, ego_speed=20.0,
                                   agents=[(1, 190.0, 20.0)], time=0.1 * k)
        agent.act(None, {})
        reasons.append(agent.last_info["replan_reason"])
        assert agent.last_info["replanned"] == (reasons[-1] is not None)
    assert reasons == ["start", None, None, None, None, "period", None]
    # a vehicle appears 15 m ahead in the ego's lane, standing: conflict, replan now
    scenes["now"] = make_scene(ego_lane=1, ego_s=114.0, ego_speed=20.0,
                               agents=[(1, 190.0, 20.0), (1, 129.0, 0.0)], time=0.7)
    agent.act(None, {})
    assert agent.last_info["replan_reason"] == "conflict"
