"""Shared fixtures: a tiny idm dataset recorded by ``collect`` (3 episodes of 3 s) and an idm
that can be 'interrupted' on chosen seeds."""

import pytest

TINY = {"duration": 3}
ENV = "epsilon_gym/Highway-v0"


@pytest.fixture(scope="session")
def tiny_root(tmp_path_factory):
    from epsilon_gym.train.collect import CollectSpec, collect

    root = tmp_path_factory.mktemp("demos")
    collect(CollectSpec(agent="idm", env_id=ENV, episodes=3, seed=0, env_config=TINY,
                        chunk_size=2), root, progress=False)
    return root


class FlakyIdm:
    """idm that is 'interrupted' (KeyboardInterrupt) on the episodes seeded in FAIL_SEEDS."""

    FAIL_SEEDS: set = set()
    EPISODES: list = []

    def __init__(self):
        from epsilon_gym.agents import make_agent

        self.inner = make_agent("idm")

    def reset(self, env, seed=None):
        FlakyIdm.EPISODES.append(seed)
        if seed in FlakyIdm.FAIL_SEEDS:
            raise KeyboardInterrupt
        self.inner.reset(env, seed)

    def act(self, obs, info):
        return self.inner.act(obs, info)
