import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO

from epsilon_gym.train.bc import _split, make_policy_model, prepare_dataset, run_bc, train_bc
from epsilon_gym.train.config import resolve
from epsilon_gym.train.datasets import Demonstrations

from .conftest import ENV

OBS = gym.spaces.Box(-1.0, 1.0, (7, 7), np.float32)


def _synthetic(n=3000, seed=0):
    """States around 9 prototypes; the "expert" acts by prototype (a learnable rule)."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-0.8, 0.8, (9, 7, 7))
    acts = rng.integers(0, 9, n)
    obs = np.clip(centres[acts] + rng.normal(0, 0.1, (n, 7, 7)), -1, 1).astype(np.float32)
    return Demonstrations(obs, acts, np.arange(n) // 30)


def _cfg(**kw):
    return {**resolve("bc", ENV), "epochs": 40, "patience": 40, **kw}


def test_bc_fits_a_synthetic_expert_discrete():
    demos = _synthetic()
    model = make_policy_model(OBS, gym.spaces.Discrete(9), _cfg(), seed=0)
    history = train_bc(model, demos, _cfg(), seed=0, progress=False)
    assert history[-1]["train_loss"] < 0.25 * history[0]["train_loss"]  # the loss really falls
    best = next(r for r in history if r["best"])
    assert best["val_accuracy"] >= 0.95
    assert best["train_samples"] + best["val_samples"] == len(demos)


def test_bc_fits_a_synthetic_expert_continuous():
    demos = _synthetic(2000)
    acts = np.stack([np.tanh(demos.obs[:, 0, 0] + demos.obs[:, 0, 1]), 0.5 * demos.obs[:, 1, 0]], 1)
    demos = Demonstrations(demos.obs, acts.astype(np.float32), demos.episode)
    space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    model = make_policy_model(OBS, space, _cfg(), seed=0)
    history = train_bc(model, demos, _cfg(), seed=0, progress=False)
    best = next(r for r in history if r["best"])
    assert best["val_mse"] < 0.02
    assert history[-1]["train_loss"] < history[0]["train_loss"] - 0.5  # NLL falls as std shrinks


def test_early_stopping_keeps_the_best_epoch():
    demos = _synthetic(600)
    cfg = _cfg(patience=2, epochs=200, learning_rate=3e-3)
    model = make_policy_model(OBS, gym.spaces.Discrete(9), cfg, seed=0)
    history = train_bc(model, demos, cfg, seed=0, progress=False)
    assert len(history) < 200  # stopped early on the validation loss
    best = next(r for r in history if r["best"])
    assert best["val_loss"] == min(r["val_loss"] for r in history)


def test_a_split_seed_keeps_held_out_episodes_held_out_as_the_data_grow():
    demos = _synthetic(3000)  # 100 episodes of 30 steps
    grown = demos.append(demos.obs[:600], demos.acts[:600], demos.episode[:600] + 100)
    val = [set(d.episode[_split(d, 0.1, np.random.default_rng(r), split_seed=7)[1]].tolist())
           for d, r in ((demos, 0), (grown, 1))]
    assert 3 <= len(val[0]) <= 20 and val[0] == val[1] - set(range(100, 120))
    assert val[1] & set(range(100, 120))  # new episodes are held out too, by their own draws
    # without it, the split is drawn afresh: another round validates on trained episodes
    plain = [set(d.episode[_split(d, 0.1, np.random.default_rng(r))[1]].tolist())
             for d, r in ((demos, 0), (grown, 1))]
    assert plain[0] != plain[1] - set(range(100, 120))


def test_run_bc_saves_a_ppo_model(tiny_root, tmp_path):
    metrics = run_bc(ENV, resolve("bc", ENV), str(tiny_root), str(tmp_path), progress=False)
    assert metrics["episodes"] == 3
    model = PPO.load(tmp_path / "model.zip")
    assert model.action_space == gym.spaces.Discrete(9)
    assert (tmp_path / "config.yml").is_file()
    with pytest.raises(ValueError, match="already holds a model"):
        run_bc(ENV, resolve("bc", ENV), str(tiny_root), str(tmp_path), progress=False)


def test_dataset_env_space_mismatch_is_a_clear_error(tiny_root):
    with pytest.raises(ValueError, match=r"action space Discrete\(9\) vs the env's Box"):
        prepare_dataset(str(tiny_root), ENV, {"action": {"type": "continuous"}})
    with pytest.raises(FileNotFoundError, match="does not exist"):
        prepare_dataset(str(tiny_root / "missing"), ENV, None)
