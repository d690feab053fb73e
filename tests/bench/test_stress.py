"""The harsh-traffic stress run: report fields, exceptions counted, records reused."""

import json

import pytest

from epsilon_gym.agents import register_agent
from epsilon_gym.bench.stress import HARSH_ENV_CONFIG, bench_stress, summarize_stress

FIELDS = {"episodes", "exceptions", "first_exception", "collisions", "at_fault", "cycles",
          "fallback_rate", "budget_flagged", "decision_p99_ms", "decision_max_ms",
          "over_budget", "crashed_seeds"}


class RaisingAgent:
    """Plans nothing: every ``act`` raises."""

    def reset(self, env, seed=None):
        pass

    def act(self, observation, info):
        raise RuntimeError("planner exploded")


register_agent("test-raising", RaisingAgent)


def test_harsh_traffic_is_accepted_by_the_env():
    from epsilon_gym.agents.episode import make_env

    env = make_env("epsilon_gym/Highway-v0", {**HARSH_ENV_CONFIG, "duration": 1.0})
    try:
        env.reset(seed=1000)
        assert len(env.unwrapped.road.vehicles) == HARSH_ENV_CONFIG["vehicles_count"] + 1
    finally:
        env.close()


def test_tiny_stress_run_reports_every_field(tmp_path):
    report = bench_stress(["eudm", "eudm+ssc"], episodes=1, workers=1, duration=1.0,
                          records=tmp_path)
    assert report["budget_ms"] == 1000.0
    assert report["env_config"]["vehicles_count"] == 80
    assert set(report["agents"]) == {"eudm", "eudm+ssc"}
    for row in report["agents"].values():
        assert set(row) == FIELDS
        assert row["episodes"] == 1 and row["exceptions"] == 0
        assert row["cycles"] >= 1 and 0.0 <= row["fallback_rate"] <= 1.0
        assert 0 < row["decision_p99_ms"] <= row["decision_max_ms"]
        assert 0 <= row["over_budget"] <= row["cycles"]
    assert report["agents"]["eudm+ssc"]["cycles"] > report["agents"]["eudm"]["cycles"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eudm-1000.json",
                                                          "eudm_ssc-1000.json"]


def test_raising_agent_is_counted_and_the_run_goes_on(tmp_path):
    report = bench_stress(["test-raising"], episodes=2, workers=1, duration=1.0,
                          records=tmp_path)
    row = report["agents"]["test-raising"]
    assert row["episodes"] == 2 and row["exceptions"] == 2
    assert row["first_exception"]["seed"] == 1000
    assert "RuntimeError: planner exploded" in row["first_exception"]["traceback"]
    assert row["cycles"] == 0 and row["fallback_rate"] is None
    assert row["decision_max_ms"] is None

    again = bench_stress(["test-raising"], episodes=2, workers=1, duration=1.0,
                         records=tmp_path)
    assert again["reused_records"] == 2 and again["agents"] == report["agents"]
    with pytest.raises(ValueError, match="--records .* other settings"):
        bench_stress(["test-raising"], episodes=1, workers=1, duration=2.0, records=tmp_path)


def test_damaged_record_is_run_again(tmp_path):
    bench_stress(["test-raising"], episodes=1, workers=1, duration=1.0, records=tmp_path)
    (tmp_path / "test-raising-1000.json").write_text('{"agent": "test-rai')
    report = bench_stress(["test-raising"], episodes=1, workers=1, duration=1.0,
                          records=tmp_path)
    assert report["reused_records"] == 0
    assert json.loads((tmp_path / "test-raising-1000.json").read_text())["exception"]


def test_summary_counts_collisions_and_budget():
    ok = {"agent": "a", "seed": 1, "exception": None, "crashed": True, "at_fault": False,
          "cycles": 4, "fallback": 1, "budget_flagged": 1, "latency_ms": [10, 20, 1500, 30]}
    row = summarize_stress([ok, {**ok, "seed": 2, "crashed": False, "fallback": 3}],
                           budget=1000.0)["a"]
    assert row["collisions"] == 1 and row["at_fault"] == 0 and row["crashed_seeds"] == [1]
    assert row["fallback_rate"] == pytest.approx(4 / 8)
    assert row["over_budget"] == 2 and row["budget_flagged"] == 2
    assert row["decision_max_ms"] == 1500


@pytest.mark.parametrize("kwargs, match", [({"episodes": 0}, "--episodes"),
                                           ({"duration": 0.0}, "--duration"),
                                           ({"planner_config": {"nope": 1}}, "nope"),
                                           ({"env_config": {"vehicles_density": 0.5}},
                                            "vehicles_count.*does not fit")])
def test_bad_arguments_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        bench_stress(["eudm"], **{"episodes": 1, **kwargs})


def test_stress_command_writes_the_report_and_refuses_unknown_agents(tmp_path, capsys):
    from epsilon_gym.cli import main

    out = tmp_path / "stress.json"
    rc = main(["bench", "stress", "--agents", "test-raising", "--episodes", "1", "--workers",
               "1", "--duration", "1", "--records", str(tmp_path / "rec"), "--json", str(out)])
    printed = capsys.readouterr().out
    assert rc == 0 and "first exception (seed 1000)" in printed
    assert json.loads(out.read_text())["agents"]["test-raising"]["exceptions"] == 1
    assert main(["bench", "stress", "--agents", "eudm,nope", "--episodes", "1"]) == 2
    assert "unknown agent(s) ['nope']" in capsys.readouterr().err
