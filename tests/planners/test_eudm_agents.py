"""The planner agents drive a few env steps through the Agent protocol."""

import gymnasium as gym
import pytest

import epsilon_gym  # noqa: F401
from epsilon_gym.agents import make_agent
from epsilon_gym.planners.decision import Decision


@pytest.mark.parametrize("name", ["eudm", "eudm-nocfb", "eudm-oracle", "mpdm"])
def test_agent_runs_a_few_steps(name):
    env = gym.make("epsilon_gym/CutIn-v0", config={"duration": 2.0})
    agent = make_agent(name)
    obs, info = env.reset(seed=3)
    agent.reset(env, seed=3)
    done, steps = False, 0
    while not done:
        action = agent.act(obs, info)
        assert env.action_space.contains(action)
        d = agent.last_info.decision
        assert isinstance(d, Decision) and d.action == action
        assert agent.last_info.decision_ms > 0
        obs, _, term, trunc, info = env.step(action)
        done = term or trunc
        steps += 1
    assert steps == 4


def test_requires_semantic_actions():
    env = gym.make("epsilon_gym/Highway-v0", config={"action": {"type": "meta"}, "duration": 1.0})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="semantic"):
        make_agent("eudm").reset(env, 0)


def test_oracle_plays_true_intentions_in_every_scenario_and_hedges_the_rest():
    """A driver the truth says changes lanes does so in every scenario of the oracle; over the
    others' lane changes, not decided yet, the oracle branches as CFB does."""
    env = gym.make("epsilon_gym/CutIn-v0")
    agent = make_agent("eudm-oracle")
    obs, info = env.reset(seed=1002)  # a cut-in near the ego within the first seconds
    agent.reset(env, 1002)
    u = env.unwrapped
    names = {0: "LK", 1: "LCL", 2: "LCR"}
    seen_cut_in = hedged = False
    for _ in range(80):
        truth = u.oracle_state().intentions
        obs, _, term, trunc, info = env.step(agent.act(obs, info))
        d = agent.last_info.decision
        hedged |= len(d.scenarios) > 1
        for sc in d.scenarios:
            for vid, lat in sc.intentions.items():
                if truth[vid] != 0:
                    assert lat == names[int(truth[vid])]
                    seen_cut_in = True
        if term or trunc or (seen_cut_in and hedged):
            break
    assert seen_cut_in and hedged


def test_agent_keeps_its_planner_and_resets_it_per_episode():
    env = gym.make("epsilon_gym/CutIn-v0", config={"duration": 2.0})
    agent = make_agent("eudm")
    obs, info = env.reset(seed=3)
    agent.reset(env, seed=3)
    planner = agent.planner
    agent.act(obs, info)
    assert len(planner.tracker.ids) and planner.memory is not None
    obs, info = env.reset(seed=4)
    agent.reset(env, seed=4)
    assert agent.planner is planner and planner.seed == 4
    assert len(planner.tracker.ids) == 0 and len(planner.belief.ids) == 0
    assert planner.memory is None and planner.lc_target == -1
