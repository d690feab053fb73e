"""Routes in the leaderboard: hard suites, route rates with CIs, paired differences, old
records, route info checks."""

import argparse
import json

import eval_fake_env as fake
import gymnasium as gym
import numpy as np
import pytest

from epsilon_gym.cli.evaluate import scenarios_from_args
from epsilon_gym.eval import report
from epsilon_gym.eval.runner import evaluate
from epsilon_gym.eval.store import EpisodeStore
from epsilon_gym.eval.suites import load_suite
from epsilon_gym.eval.validate import (
    ROUTE_INFO_KEYS,
    SCORE_INFO_KEYS,
    check_envs,
    check_score_info,
    missing_score_keys,
)

HARD_IDS = ("epsilon_gym/Exit-v0", "epsilon_gym/LaneDrop-v0", "epsilon_gym/RampMerge-v0")
ROUTE_FIELDS = ("route_completion", "route_failure", "route_length_m", "distance_to_goal_m",
                "route_progress")


def test_hard_suites_resolve():
    dev, test = load_suite("hard-dev"), load_suite("hard-test")
    assert tuple(s.env_id for s in dev.scenarios) == tuple(s.env_id for s in test.scenarios)
    assert tuple(s.env_id for s in dev.scenarios) == HARD_IDS
    for d, t in zip(dev.scenarios, test.scenarios, strict=True):
        assert d.seeds == tuple(range(1000, 1050)) and t.seeds == tuple(range(20000, 20200))
        assert d.config == t.config == {}
    args = argparse.Namespace(suite="hard-dev", env=[], seeds=None, env_config='{"duration": 9}')
    scen = scenarios_from_args(args)
    assert [(e, len(s), c) for e, s, c in scen] == [(e, 50, {"duration": 9}) for e in HARD_IDS]
    registered = [e for e in HARD_IDS if e in gym.registry]
    check_envs(registered)  # those that exist are accepted


def record(agent, env_id, seed, score, completed=None, failed=None, **extra):
    rec = {"agent": agent, "env_id": env_id, "seed": seed, "config_hash": "", "config": {},
           "fingerprint": "", "driving_score": score, "success": bool(completed),
           "collision": False, "at_fault_collision": False, "offroad": False,
           "route_completion": completed, "route_failure": failed}
    rec.update(extra)
    return rec


def synthetic_records():
    rng = np.random.default_rng(0)
    done = rng.random(40) < 0.7
    fail = ~done & (rng.random(40) < 0.5)
    recs = [record("a", "route/Env", i, float(d), bool(d), bool(f))
            for i, (d, f) in enumerate(zip(done, fail, strict=True))]
    recs += [record("a", "plain/Env", i, 0.9) for i in range(30)]  # no route: None
    return recs, done.mean(), fail.mean()


def test_route_rates_with_cis_count_route_episodes_only():
    recs, done, fail = synthetic_records()
    summary = report.summarize(recs, reps=500)
    rows = {r["env_id"]: r["metrics"] for r in summary["results"]}
    route, plain, overall = rows["route/Env"], rows["plain/Env"], rows[report.ALL]
    assert route["route_completion_rate"]["mean"] == pytest.approx(done)
    assert route["route_failure_rate"]["mean"] == pytest.approx(fail)
    for name in ("route_completion_rate", "route_failure_rate"):
        lo, hi = route[name]["ci95"]
        assert 0.0 <= lo < route[name]["mean"] < hi <= 1.0
        assert plain[name] == {"mean": None, "ci95": [None, None]}
        assert overall[name]["mean"] == pytest.approx(route[name]["mean"])  # plain/Env has none
    md = report.leaderboard_markdown(summary)
    route_table = md.split("## route/Env")[1]
    plain_table = md.split("## plain/Env")[1].split("## ")[0]
    assert "Route compl." in route_table and "Route fail." in route_table
    assert f"{done:.3f} [" in route_table
    assert "Route compl." not in plain_table
    header = report.leaderboard_csv(summary).splitlines()[0].split(",")
    assert {"route_completion_rate", "route_failure_rate_lo"} <= set(header)


def test_paired_differences_use_the_seeds_both_agents_ran(tmp_path):
    """b scores a's score + 0.1 on every seed of two scenarios (plus one seed a never ran):
    the paired difference is exactly 0.1 with a zero-width CI, though the unpaired CIs of
    the two agents overlap widely."""
    rng = np.random.default_rng(1)
    recs = []
    for env_id in ("x/Env", "y/Env"):
        base = rng.uniform(0.2, 0.8, 30)
        recs += [record("a", env_id, i, float(v)) for i, v in enumerate(base)]
        recs += [record("b", env_id, i, float(v) + 0.1) for i, v in enumerate(base)]
        recs.append(record("b", env_id, 99, 0.0))  # no partner: left out
    paired = report.paired_differences(recs, "a", reps=300)
    assert paired["reference"] == "a"
    rows = {r["env_id"]: r for r in paired["results"]}
    assert set(rows) == {"x/Env", "y/Env", report.ALL}
    for r in rows.values():
        assert r["agent"] == "b" and r["driving_score_diff"]["mean"] == pytest.approx(0.1)
        assert r["driving_score_diff"]["ci95"] == pytest.approx([0.1, 0.1])
    assert rows["x/Env"]["pairs"] == 30 and rows[report.ALL]["pairs"] == 60
    unpaired = {r["agent"]: r["metrics"]["driving_score"]["ci95"]
                for r in report.summarize(recs, reps=300)["results"] if r["env_id"] == "x/Env"}
    assert unpaired["b"][0] < unpaired["a"][1]  # the plain CIs overlap
    with EpisodeStore(tmp_path) as store:
        store.extend(recs)
    summary = report.write_reports(tmp_path, reps=300, plots=False, paired="a")
    assert summary["paired"]["results"] == paired["results"]
    assert "## Paired differences to a" in (tmp_path / "leaderboard.md").read_text()
    with pytest.raises(ValueError, match="'c' has no episodes here; agents: a, b"):
        report.paired_differences(recs, "c")


def test_old_records_without_route_fields_still_load(tmp_path):
    recs, _, _ = synthetic_records()
    old = [{k: v for k, v in r.items() if k not in ROUTE_FIELDS}
           for r in recs if r["env_id"] == "plain/Env"]
    (tmp_path / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in old))
    summary = report.write_reports(tmp_path, reps=100, plots=False)
    (row,) = summary["results"]
    assert row["metrics"]["route_completion_rate"]["mean"] is None
    assert row["metrics"]["driving_score"]["mean"] == pytest.approx(0.9)
    md = (tmp_path / "leaderboard.md").read_text()
    assert "Route" not in md and "| 1 | a |" in md


def test_route_keys_are_required_for_route_envs():
    base = dict.fromkeys(SCORE_INFO_KEYS, 0.0)
    assert missing_score_keys(base) == []
    assert missing_score_keys(base, route=True) == list(ROUTE_INFO_KEYS)
    # One route key present makes it a route env: the others are named.
    partial = dict(base, route_completed=False)
    assert missing_score_keys(partial) == ["route_failed", "distance_to_goal"]
    assert missing_score_keys(dict(partial, route_failed=False, distance_to_goal=5.0)) == []


def test_fake_route_episodes_end_to_end(tmp_path):
    seeds = [1, 2, 3, 5, 6, 7]  # no collisions (collide_mod 4)
    scen = [(fake.ENV_ID, seeds, {"route": [2, 30.0, 500.0]}),   # lane 2 from step 2: reached
            (fake.ENV_ID, seeds, {"route": [0, 30.0, 60.0]}),    # never in lane 0: failed
            (fake.ENV_ID, seeds, {})]                            # no route
    check_score_info(scen)
    summary = evaluate([fake.AGENT], scen, tmp_path, workers=1, imports=("eval_fake_env",),
                       progress=False, plots=True, reps=200)
    recs = EpisodeStore(tmp_path).load()
    by_route = {}
    for r in recs:
        by_route.setdefault(json.dumps(r["config"].get("route")), []).append(r)
    reached, failed, plain = (by_route[json.dumps(k)] for k in ([2, 30.0, 500.0],
                                                                 [0, 30.0, 60.0], None))
    assert all(r["route_completion"] and r["success"] and r["terminated"] for r in reached)
    assert all(r["score_progress"] == 1.0 and r["steps"] < 8 for r in reached)
    assert all(r["route_failure"] and r["driving_score"] == 0.0 for r in failed)
    assert all(r["route_completion"] is None and r["route_failure"] is None for r in plain)
    overall = next(r for r in summary["results"] if r["env_id"] == report.ALL)["metrics"]
    assert overall["route_completion_rate"]["mean"] == pytest.approx(0.5)
    assert overall["route_failure_rate"]["mean"] == pytest.approx(0.5)
    assert (tmp_path / "metrics_bars.png").stat().st_size > 0


def test_env_has_route_reads_the_scene():
    from epsilon_gym.agents.episode import make_env
    from epsilon_gym.eval.validate import env_has_route

    for env_id in ("epsilon_gym/Highway-v0", *(e for e in HARD_IDS if e in gym.registry)):
        env = make_env(env_id, {})
        env.reset(seed=1000)
        try:
            assert env_has_route(env) == (env_id in HARD_IDS), env_id
        finally:
            env.close()


class _DropRouteKeys(gym.Wrapper):
    """A route env whose infos lack the route keys."""

    def _strip(self, info):
        return {k: v for k, v in info.items() if k not in ROUTE_INFO_KEYS}

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, self._strip(info)

    def step(self, action):
        *out, info = self.env.step(action)
        return (*out, self._strip(info))


def test_route_env_scores_from_the_score_and_route_keys_and_needs_them():
    env_id = "epsilon_gym/RampMerge-v0"
    if env_id not in gym.registry:
        pytest.skip("route scenarios not registered")
    from epsilon_gym.agents import make_agent
    from epsilon_gym.agents.episode import make_env, run_episode
    from epsilon_gym.eval.metrics import episode_metrics

    env = make_env(env_id, {})
    infos = []
    ep = run_episode(env, make_agent("idm"), 1000, on_reset=lambda obs, info: infos.append(info),
                     on_step=lambda step: infos.append(step.info))
    env.close()
    keys = SCORE_INFO_KEYS + ROUTE_INFO_KEYS
    full = episode_metrics(infos, ep.terminated, ep.truncated)
    only = episode_metrics([{k: i[k] for k in keys} for i in infos], ep.terminated, ep.truncated)
    assert full["route_completion"] is not None
    terms = ("driving_score", "success", "score_progress", "score_ttc", "score_speed",
             "score_comfort", *ROUTE_FIELDS)
    assert repr({k: only[k] for k in terms}) == repr({k: full[k] for k in terms})
    bad = "eval_test/RampMergeNoRouteKeys-v0"
    if bad not in gym.registry:
        gym.register(bad, entry_point=lambda config=None: _DropRouteKeys(
            gym.make(env_id, **({"config": config} if config else {}))))
    with pytest.raises(ValueError, match="route_completed, route_failed, distance_to_goal"):
        check_score_info([(bad, [1000], {})])
