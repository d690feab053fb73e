import json

import gymnasium as gym
import pytest
from stable_baselines3 import PPO

from epsilon_gym.agents import make_agent
from epsilon_gym.cli import main as cli_main
from epsilon_gym.train.bc import run_bc
from epsilon_gym.train.callbacks import checkpoints, episode_success
from epsilon_gym.train.config import resolve
from epsilon_gym.train.rl import run_rl

from .conftest import ENV, TINY

SHORT = {"n_steps": 64, "batch_size": 64, "n_epochs": 2, "checkpoint_freq": 128,
         "env_config": {"duration": 5}, "n_envs": 2}


def test_ppo_runs_checkpoints_resumes_and_loads_as_agent(tmp_path):
    cfg = resolve("ppo", ENV, SHORT, {"n_timesteps": 256})
    m = run_rl("ppo", ENV, cfg, tmp_path, seed=1, progress=False)
    assert m["timesteps"] == 256
    assert [s for s, _ in checkpoints(tmp_path / "checkpoints")] == [128, 256]
    assert (tmp_path / "config.yml").is_file() and (tmp_path / "tb").is_dir()
    assert (tmp_path / "episodes.jsonl").read_text().strip()
    with pytest.raises(ValueError, match="--resume"):
        run_rl("ppo", ENV, cfg, tmp_path, progress=False)
    cfg2 = resolve("ppo", ENV, SHORT, {"n_timesteps": 384})
    m = run_rl("ppo", ENV, cfg2, tmp_path, resume=True, progress=False)
    assert m["timesteps"] == 384 and m["timesteps_this_session"] == 128
    agent = make_agent(f"sb3:{tmp_path}/model.zip")
    env = gym.make(ENV, config={"duration": 5})
    obs, info = env.reset(seed=0)
    agent.reset(env, seed=0)
    assert env.action_space.contains(agent.act(obs, info))
    bad = gym.make(ENV, config={"action": {"type": "continuous"}})
    with pytest.raises(ValueError, match="does not fit this env"):
        agent.reset(bad, seed=0)


def test_bc_to_ppo_handoff(tiny_root, tmp_path):
    run_bc(ENV, resolve("bc", ENV, {"epochs": 3}), str(tiny_root), str(tmp_path / "bc"),
           progress=False)
    bc = PPO.load(tmp_path / "bc" / "model.zip")
    cfg = resolve("ppo", ENV, {**SHORT, "n_envs": 1, "vec_env": "dummy",
                               "freeze_policy_steps": 10_000}, {"n_timesteps": 128})
    ppo_dir = tmp_path / "ppo"
    run_rl("ppo", ENV, cfg, ppo_dir, init_from=str(tmp_path / "bc" / "model.zip"), progress=False)
    tuned = PPO.load(ppo_dir / "model.zip")
    bc_state, tuned_state = bc.policy.state_dict(), tuned.policy.state_dict()
    assert bc_state.keys() == tuned_state.keys()
    # frozen for all 128 steps: the actor is exactly the BC one, the critic has been trained
    for key in bc_state:
        same = bool((bc_state[key] == tuned_state[key]).all())
        assert same == (not key.startswith(("value_net", "mlp_extractor.value_net"))), key
    with pytest.raises(FileNotFoundError, match="does not exist"):
        run_rl("ppo", ENV, cfg, tmp_path / "x", init_from=str(tmp_path / "none.zip"),
               progress=False)
    small = resolve("ppo", ENV, {**SHORT, "n_envs": 1, "vec_env": "dummy",
                                 "policy_kwargs": {"net_arch": [32]}}, {"n_timesteps": 64})
    with pytest.raises(ValueError, match="net_arch"):
        run_rl("ppo", ENV, small, tmp_path / "y", init_from=str(tmp_path / "bc" / "model.zip"),
               progress=False)


def test_space_mismatches_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="dqn needs a Discrete action space"):
        run_rl("dqn", ENV, resolve("dqn", ENV, {"env_config": {"action": {"type": "continuous"}}}),
               tmp_path, progress=False)
    with pytest.raises(ValueError, match="sac needs a Box action space"):
        run_rl("sac", ENV, resolve("sac", ENV, {"env_config": {"action": {"type": "semantic"}}}),
               tmp_path, progress=False)


def test_train_cli_end_to_end(tiny_root, tmp_path, capsys):
    out = tmp_path / "bc"
    rc = cli_main(["train", "bc", "--env", ENV, "--dataset", str(tiny_root), "--out", str(out),
                   "--no-progress"])
    assert rc == 0
    meta = json.loads((out / "model.json").read_text())
    assert meta["algo"] == "ppo" and meta["trained_by"] == "bc"
    rc = cli_main(["evaluate", "--agent", f"sb3:{out}/model.zip", "--env", ENV, "--seeds", "1000",
                   "--env-config", json.dumps(TINY), "--out", str(tmp_path / "eval"),
                   "--workers", "1", "--no-progress", "--no-plots", "--bootstrap-reps", "10"])
    assert rc == 0 and "sb3:" in capsys.readouterr().out
    # clear errors
    rc = cli_main(["train", "bc", "--dataset", str(tmp_path / "missing"),
                   "--out", str(tmp_path / "b2")])
    assert rc == 2 and "does not exist" in capsys.readouterr().err
    rc = cli_main(["train", "bc", "--dataset", str(tiny_root), "--out", str(tmp_path / "b3"),
                   "--env-config", '{"action": {"type": "continuous"}}'])
    assert rc == 2 and "action space" in capsys.readouterr().err
    rc = cli_main(["train", "ppo", "--out", str(tmp_path / "p"),
                   "--hyperparams", str(tmp_path / "no.yml")])
    assert rc == 2 and "does not exist" in capsys.readouterr().err
    (tmp_path / "typo.yml").write_text("n_stepz: 3\n")
    rc = cli_main(["train", "ppo", "--out", str(tmp_path / "p"),
                   "--hyperparams", str(tmp_path / "typo.yml")])
    assert rc == 2 and "unknown ppo config key(s) ['n_stepz']" in capsys.readouterr().err
    rc = cli_main(["train", "bc", "--out", str(tmp_path / "p"), "--timesteps", "5"])
    assert rc == 2 and "--timesteps does not apply" in capsys.readouterr().err
    with pytest.raises(FileNotFoundError, match="does not exist"):
        make_agent(f"sb3:{tmp_path}/nope.zip")
    (tmp_path / "junk.zip").write_text("not a zip")
    with pytest.raises(ValueError, match="not an SB3 model"):
        make_agent(f"sb3:{tmp_path}/junk.zip")


@pytest.mark.parametrize("algo,extra", [
    ("dqn", {"learning_starts": 32, "buffer_size": 1000, "batch_size": 16}),
    ("sac", {"learning_starts": 32, "buffer_size": 1000, "batch_size": 16,
             "policy_kwargs": {"net_arch": [32, 32]}}),
])
def test_off_policy_runs_and_resumes_with_replay_buffer(tmp_path, algo, extra):
    env_config = {"duration": 5, **({"action": {"type": "continuous"}} if algo == "sac" else {})}
    user = {"n_envs": 1, "vec_env": "dummy", "checkpoint_freq": 64, "env_config": env_config,
            **extra}
    run_rl(algo, ENV, resolve(algo, ENV, user, {"n_timesteps": 64}), tmp_path, progress=False)
    assert (tmp_path / "checkpoints" / "model_replay_buffer_64_steps.pkl").is_file()
    m = run_rl(algo, ENV, resolve(algo, ENV, user, {"n_timesteps": 128}), tmp_path, resume=True,
               progress=False)
    assert m["timesteps"] == 128
    agent = make_agent(f"sb3:{tmp_path}/model.zip")
    assert agent.algo == algo
    env = gym.make(ENV, config=env_config)
    obs, info = env.reset(seed=0)
    agent.reset(env, seed=0)
    assert env.action_space.contains(agent.act(obs, info))


def test_episode_success_is_the_route_when_there_is_one():
    timeout = {"TimeLimit.truncated": True, "crashed": False}
    assert episode_success(timeout)  # no route: surviving the time limit
    assert not episode_success({**timeout, "crashed": True})
    assert not episode_success({**timeout, "route_completed": False, "route_failed": True})
    assert episode_success({"route_completed": True, "route_failed": False, "crashed": False})
    assert not episode_success({"route_completed": False, "route_failed": True})  # passed end
    assert not episode_success({"crashed": True})
