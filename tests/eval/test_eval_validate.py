"""Up-front checks of ``evaluate``: an env whose info cannot give a driving score is refused."""

import pytest

from epsilon_gym.agents import make_agent
from epsilon_gym.agents.episode import make_env, run_episode
from epsilon_gym.cli import main as cli_main
from epsilon_gym.eval.metrics import episode_metrics
from epsilon_gym.eval.validate import SCORE_INFO_KEYS, check_score_info, missing_score_keys

ENV = "epsilon_gym/Highway-v0"


def test_score_info_keys_are_all_the_score_reads():
    env = make_env(ENV, {"duration": 4})
    infos = []
    ep = run_episode(env, make_agent("idm"), 3, on_reset=lambda obs, info: infos.append(info),
                     on_step=lambda step: infos.append(step.info))
    env.close()
    assert not missing_score_keys(infos[0])
    full = episode_metrics(infos, ep.terminated, ep.truncated)
    only = episode_metrics([{k: i[k] for k in SCORE_INFO_KEYS} for i in infos],
                           ep.terminated, ep.truncated)
    terms = ("driving_score", "score_progress", "score_ttc", "score_speed", "score_comfort")
    assert {k: only[k] for k in terms} == {k: full[k] for k in terms}
    # and each of them counts: dropping one from an info is reported
    for key in SCORE_INFO_KEYS:
        assert missing_score_keys({k: v for k, v in infos[0].items() if k != key}) == [key]


def test_check_score_info_accepts_project_envs_and_names_what_is_missing():
    check_score_info([(ENV, [0], {"duration": 2}), (ENV, [1], {})])
    pytest.importorskip("highway_env")
    with pytest.raises(ValueError, match="'highway-fast-v0' cannot be scored") as err:
        check_score_info([("highway-fast-v0", [0], {})])
    for key in ("time", "speed_limit", "collision", "min_ttc"):
        assert key in str(err.value)


def test_evaluate_cli_refuses_an_env_without_score_keys(tmp_path, capsys):
    pytest.importorskip("highway_env")
    out = tmp_path / "ev"
    rc = cli_main(["evaluate", "--import", "highway_env", "--env", "highway-fast-v0",
                   "--seeds", "0-1", "--agent", "random", "--out", str(out), "--workers", "1",
                   "--no-plots", "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "highway-fast-v0" in err and "speed_limit" in err and "min_ttc" in err
    assert not (out / "episodes.jsonl").exists()
