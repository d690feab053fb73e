import pytest

from epsilon_gym.train.config import algo_file, policy_kwargs, resolve, schedule

ENV = "epsilon_gym/Highway-v0"


def test_every_algo_file_has_defaults_and_env_sections():
    import epsilon_gym

    for algo in ("bc", "dagger", "ppo", "dqn", "sac"):
        sections = algo_file(algo)
        assert "default" in sections
        assert set(epsilon_gym.ENV_IDS) <= set(sections)


def test_resolution_order_and_merging():
    cfg = resolve("ppo", ENV, {"gamma": 0.5, "policy_kwargs": {"activation_fn": "relu"}},
                  {"n_timesteps": 7})
    assert cfg["gamma"] == 0.5 and cfg["n_timesteps"] == 7
    assert cfg["policy_kwargs"] == {"net_arch": [256, 256], "activation_fn": "relu"}
    assert resolve("sac", ENV)["env_config"] == {"action": {"type": "continuous"}}
    assert resolve("ppo", "epsilon_gym/Merge-v0")["gamma"] == 0.95
    dagger = resolve("dagger", ENV, {"bc": {"epochs": 3}})
    assert dagger["bc"]["epochs"] == 3 and dagger["bc"]["batch_size"] == 256
    with pytest.raises(ValueError, match="unknown bc config key"):
        resolve("dagger", ENV, {"bc": {"epoch": 3}})
    with pytest.raises(ValueError, match="unknown algorithm"):
        resolve("a2c", ENV)


def test_schedules_and_policy_kwargs():
    import torch.nn as nn

    assert schedule("lin_0.5")(0.5) == 0.25
    assert schedule(1e-3) == 1e-3
    with pytest.raises(ValueError):
        schedule("cos_1")
    assert policy_kwargs({"activation_fn": "tanh"})["activation_fn"] is nn.Tanh
    with pytest.raises(ValueError, match="activation_fn"):
        policy_kwargs({"activation_fn": "gelu2"})
