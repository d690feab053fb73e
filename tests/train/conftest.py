"""Shared fixtures: a tiny idm dataset recorded by ``collect`` (3 episodes of 3 s)."""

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
