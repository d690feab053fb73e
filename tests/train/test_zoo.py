"""The ppo/dqn/sac hyperparameter files are rl-zoo3 files: rl-zoo3 trains from them unchanged,
and ``epsilon-gym train`` resolves the same values from them."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import epsilon_gym
from epsilon_gym.train.config import (
    PROJECT_SECTION,
    ZOO_ALGOS,
    algo_file,
    parse_policy_kwargs,
    resolve,
)

HYPERPARAMS = Path(epsilon_gym.__file__).parent / "train" / "hyperparams"


@pytest.mark.parametrize("algo", ZOO_ALGOS)
def test_zoo_sections_are_complete_and_resolve_to_the_same_values(algo):
    sections = algo_file(algo)
    default = sections["default"]
    for env_id in epsilon_gym.ENV_IDS:
        zoo = sections[env_id]
        # rl-zoo3 reads one section and does not merge it with `default`: each must be whole
        assert set(zoo) == set(default), env_id
        cfg = resolve(algo, env_id)
        assert cfg["env_config"] == zoo["env_kwargs"]["config"]
        assert cfg["policy_kwargs"] == parse_policy_kwargs(zoo["policy_kwargs"])
        for key, value in zoo.items():
            if key not in ("env_kwargs", "policy_kwargs"):
                assert cfg[key] == value, (env_id, key)
        assert "env_kwargs" not in cfg
    project = sections[PROJECT_SECTION]["default"]
    assert not set(project) & set(default)
    assert resolve(algo, "epsilon_gym/Highway-v0")["checkpoint_freq"] == project["checkpoint_freq"]


def test_policy_kwargs_strings_are_parsed_without_evaluation():
    assert parse_policy_kwargs("dict(net_arch=dict(pi=[64], vf=[32]), activation_fn=nn.ReLU)") \
        == {"net_arch": {"pi": [64], "vf": [32]}, "activation_fn": "relu"}
    with pytest.raises(ValueError, match="only literals"):
        parse_policy_kwargs("dict(net_arch=__import__('os').getcwd())")
    with pytest.raises(ValueError, match="nn.GELU is not one of"):
        parse_policy_kwargs("dict(activation_fn=nn.GELU)")
    with pytest.raises(ValueError, match="env_kwargs may only hold 'config'"):
        resolve("ppo", "epsilon_gym/Highway-v0", {"env_kwargs": {"render_mode": "human"}})
    cfg = resolve("ppo", "epsilon_gym/Highway-v0",
                  {"env_kwargs": {"config": {"duration": 5}},
                   "policy_kwargs": "dict(activation_fn=nn.ReLU)"})
    assert cfg["env_config"] == {"duration": 5}
    assert cfg["policy_kwargs"] == {"net_arch": [256, 256], "activation_fn": "relu"}


def test_rl_zoo3_trains_from_the_ppo_file_unchanged(tmp_path):
    pytest.importorskip("rl_zoo3")
    import torch.nn as nn
    from stable_baselines3 import PPO

    conf = HYPERPARAMS / "ppo.yml"
    before = conf.read_text()
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo",
           "--env", "epsilon_gym/Highway-v0", "--gym-packages", "epsilon_gym",
           "--conf-file", str(conf), "-n", "256", "-f", str(tmp_path), "--seed", "0",
           "--eval-freq", "-1", "--num-threads", "1",
           "--hyperparams", "n_envs:1", "n_steps:128"]
    env = {**os.environ, "TMPDIR": str(tmp_path)}  # SB3's logger folder lands in tmp_path
    done = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600,
                          env=env)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert conf.read_text() == before
    run = tmp_path / "ppo" / "epsilon_gym-Highway-v0_1"
    model = PPO.load(run / "epsilon_gym-Highway-v0.zip", device="cpu")
    assert model.num_timesteps >= 256
    assert model.policy.net_arch == [256, 256] and model.policy.activation_fn is nn.Tanh
