import json

import numpy as np
import pytest
import yaml

from epsilon_gym.cli.study import RESULT_KEYS, curves, report, table
from epsilon_gym.eval.store import EpisodeStore
from epsilon_gym.train.study import (
    DONE_FILE,
    Plan,
    StudyRun,
    check_study_dir,
    read_points,
    run_finished,
    run_study,
)

from .conftest import ENV, TINY

TINY_PLAN = {
    "name": "tiny",
    "envs": {ENV: ["semantic"]},
    "methods": ["bc", "dagger", "ppo", "bc+ppo"],
    "experts": {"semantic": "idm"},
    "seeds": [0, 1],
    "budgets": {"demo_episodes": 2, "dagger_rounds": 1, "dagger_episodes_per_round": 1,
                "ppo_steps": 32, "eval_interval": 16},
    "curve_seeds": "1000-1001",
    "eval_seeds": "2000-2002",
    "env_config": TINY,
    "hyperparams": {"bc": {"epochs": 2},
                    "dagger": {"n_envs": 1, "vec_env": "dummy", "bc": {"epochs": 2}},
                    "ppo": {"n_envs": 2, "n_steps": 8, "batch_size": 16, "n_epochs": 1}},
}


def _plan(**changes) -> dict:
    return {**json.loads(json.dumps(TINY_PLAN)), **changes}


def in_process(calls=None):
    """A study runner that runs ``epsilon-gym`` in this process (no child start-up cost)."""
    from epsilon_gym.cli import main

    def run(args, log):
        if calls is not None:
            calls.append(list(args))
        assert main(list(args)) == 0, f"epsilon-gym {args} failed"

    return run


@pytest.mark.parametrize("change, match", [
    ({"methods": ["bc", "sac"]}, "unknown method.*sac"),
    ({"methods": ["bc+ppo"]}, "list bc too"),
    ({"methods": []}, "methods must be a non-empty list"),
    ({"envs": {ENV: ["steering"]}}, "envs.epsilon_gym/Highway-v0: unknown action type"),
    ({"envs": {"epsilon_gym/Nowhere-v0": ["semantic"]}}, "Nowhere"),
    ({"envs": [ENV]}, "envs must be a mapping"),
    ({"experts": {"continuous": "eudm+ssc"}}, "no agent for action type.*semantic"),
    ({"experts": {"semantic": "oracle-9000"}}, "experts.semantic: unknown agent"),
    ({"seeds": [0, -1]}, "seeds must be a non-empty list of non-negative integers"),
    ({"seeds": "0-4"}, "seeds must be a non-empty list"),
    ({"budgets": {"demo_episodes": 2}}, "budgets.dagger_rounds is needed"),
    ({"budgets": {**TINY_PLAN["budgets"], "ppo_steps": 0}}, "budgets.ppo_steps must be"),
    ({"budgets": {**TINY_PLAN["budgets"], "epochs": 3}}, "unknown budgets key.*epochs"),
    ({"budgets": {**TINY_PLAN["budgets"], "eval_interval": 64}}, "eval_interval .* at most"),
    ({"curve_seeds": ""}, "curve_seeds must be a seed spec"),
    ({"env_config": {"action": {"type": "continuous"}}}, "env_config may not set 'action'"),
    ({"demo_noise": {"semantic": 0.1}}, "demo_noise.semantic: DART noise applies"),
    ({"demo_noise": {"continuous": -1}}, "demo_noise.continuous must be a number >= 0"),
    ({"hyperparams": {"sac": {}}}, "unknown hyperparams method"),
    ({"hyperparams": {"bc": {"epoch": 3}}}, "unknown bc config key.*epoch"),
    ({"budget": {}}, "unknown key.*budget"),
])
def test_plan_validation_names_the_key(change, match):
    with pytest.raises(ValueError, match=match):
        Plan.from_dict(_plan(**change))


def test_plan_missing_keys_and_bad_yaml():
    data = _plan()
    del data["eval_seeds"]
    with pytest.raises(ValueError, match=r"missing key\(s\) \['eval_seeds'\]"):
        Plan.from_dict(data)
    with pytest.raises(ValueError, match="not valid YAML"):
        Plan.from_yaml("envs: [unclosed")
    with pytest.raises(ValueError, match="must be a YAML mapping"):
        Plan.from_yaml("- just a list")


def test_bad_seed_spec_is_refused_by_the_cli(tmp_path):
    from epsilon_gym.cli import main

    path = tmp_path / "plan.yml"
    path.write_text(yaml.safe_dump(_plan(eval_seeds="20000-19999")))
    assert main(["study", "run", str(path), "--out", str(tmp_path / "s")]) == 2
    assert not (tmp_path / "s").exists()


def test_packaged_plan_parses_and_orders_runs():
    from importlib import resources

    text = (resources.files("epsilon_gym.train") / "plans" / "hard_routes.yml").read_text()
    plan = Plan.from_yaml(text)
    assert plan.methods == ("bc", "dagger", "ppo", "bc+ppo") and len(plan.seeds) == 5
    assert ("epsilon_gym/Exit-v0", "continuous") in plan.groups()
    runs = plan.runs()
    assert len(runs) == len(plan.groups()) * 5 * 4
    first = runs[:4]
    assert [r.method for r in first] == ["bc", "dagger", "ppo", "bc+ppo"]
    assert len({(r.env_id, r.action_type, r.seed) for r in first}) == 1
    assert Plan.from_dict(plan.to_dict()) == plan
    small = Plan.from_yaml((resources.files("epsilon_gym.train") / "plans"
                            / "hard_routes_imitation.yml").read_text())
    assert small.methods == ("bc", "dagger") and len(small.runs()) == 3 * 5 * 2
    ppo = Plan.from_yaml((resources.files("epsilon_gym.train") / "plans"
                          / "hard_routes_ppo_exit.yml").read_text())
    assert [r.method for r in ppo.runs()] == ["bc", "ppo", "bc+ppo"]
    assert {r.env_id for r in ppo.runs()} == {"epsilon_gym/Exit-v0"}
    assert ppo.budgets.ppo_steps == 1_000_000
    for name, env, methods, seeds, steps in (
            ("hard_routes_ppo_lanedrop_seeds.yml", "LaneDrop", {"ppo"}, 5, 2_000_000),
            ("hard_routes_ppo_rampmerge_seeds.yml", "RampMerge", {"ppo"}, 5, 1_000_000),
            ("hard_routes_ppo_exit_seeds.yml", "Exit", {"ppo"}, 5, 1_000_000),
            ("hard_routes_dagger_lanedrop.yml", "LaneDrop", {"bc", "dagger"}, 3, 0),
            ("hard_routes_lane_change_lanedrop.yml", "LaneDrop", {"bc", "dagger"}, 1, 0),
            ("hard_routes_continuous_lanedrop.yml", "LaneDrop", {"bc", "dagger"}, 3, 0),
            ("hard_routes_continuous_history_lanedrop.yml", "LaneDrop",
             {"bc", "dagger", "ppo", "bc+ppo"}, 5, 1_000_000)):
        more = Plan.from_yaml((resources.files("epsilon_gym.train") / "plans" / name).read_text())
        assert {r.env_id for r in more.runs()} == {f"epsilon_gym/{env}-v0"}
        assert {r.method for r in more.runs()} == methods and len(more.seeds) == seeds
        assert more.budgets.ppo_steps == steps
    bc_ppo = Plan.from_yaml((resources.files("epsilon_gym.train") / "plans"
                             / "hard_routes_bc_ppo_seeds.yml").read_text())
    assert [r.method for r in bc_ppo.runs()].count("bc+ppo") == 3 * 5
    assert len(bc_ppo.groups()) == 3 and bc_ppo.budgets.ppo_steps == 300_000
    history = Plan.from_yaml((resources.files("epsilon_gym.train") / "plans"
                              / "hard_routes_continuous_history_lanedrop.yml").read_text())
    assert {"accel", "steer"} <= set(history.env_config["observation"]["features"])
    assert {r.action_type for r in history.runs()} == {"continuous"}
    lane_change = Plan.from_yaml((resources.files("epsilon_gym.train") / "plans"
                                  / "hard_routes_lane_change_lanedrop.yml").read_text())
    assert "lane_change" in lane_change.env_config["observation"]["features"]
    assert lane_change.budgets.dagger_rounds == 6


@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory):
    """The tiny plan trained to the end (2 seeds x 4 methods), in this process."""
    root = tmp_path_factory.mktemp("study")
    calls = []
    plan = Plan.from_dict(_plan())
    run_study(plan, root, progress=False, runner=in_process(calls))
    return root, plan, calls


@pytest.mark.slow
def test_study_runs_are_train_run_dirs_with_curves(tiny_study):
    root, plan, calls = tiny_study
    assert sum(c[:2] == ["collect", "--agent"] for c in calls) == 1  # demos shared
    for run in plan.runs():
        out = run.path(root)
        assert (out / DONE_FILE).is_file() and (out / "model.zip").is_file()
        assert (out / "config.yml").is_file() and (out / "metrics.json").is_file()
        points = read_points(out)
        agents = {json.loads(ln)["agent"] for ln in
                  (out / "curve" / "episodes.jsonl").read_text().splitlines()}
        assert agents == {p.agent for p in points}
        if run.method == "ppo":
            assert [p.env_steps for p in points] == [16, 32]
        if run.method == "bc+ppo":
            assert [p.env_steps for p in points] == [0, 16, 32]
            assert points[0].agent.endswith(f"runs/bc/Highway-v0/semantic/seed-{run.seed}/"
                                            "model.zip")
        if run.method == "dagger":
            labels = [p.expert_labels for p in points]
            assert len(points) == 2 and labels[1] > labels[0] > 0
    bc_ppo = yaml.safe_load((StudyRun("bc+ppo", ENV, "semantic", 1).path(root)
                             / "config.yml").read_text())
    assert bc_ppo["init_from"].endswith("runs/bc/Highway-v0/semantic/seed-1/model.zip")


@pytest.mark.slow
def test_resume_skips_finished_runs(tiny_study):
    root, plan, _ = tiny_study
    with pytest.raises(ValueError, match="--resume"):
        run_study(plan, root, progress=False, runner=in_process())
    other = Plan.from_dict(_plan(curve_seeds="1000-1003"))
    with pytest.raises(ValueError, match="curve_seeds"):
        run_study(other, root, resume=True, progress=False, runner=in_process())
    calls = []
    run_study(plan, root, resume=True, progress=False, runner=in_process(calls))
    assert calls == []
    # an interrupted run (trained, not marked finished) is finished without retraining
    ppo = StudyRun("ppo", ENV, "semantic", 1).path(root)
    (ppo / DONE_FILE).unlink()
    run_study(plan, root, resume=True, progress=False, runner=in_process(calls))
    assert [c[0] for c in calls] == ["evaluate"] and (ppo / DONE_FILE).is_file()


def test_resume_may_grow_ppo_steps_and_dagger_rounds_only(tmp_path):
    check_study_dir(tmp_path, Plan.from_dict(_plan()), resume=False)
    longer = Plan.from_dict(_plan(budgets={**TINY_PLAN["budgets"], "ppo_steps": 48,
                                           "dagger_rounds": 2}))
    check_study_dir(tmp_path, longer, resume=True)
    assert Plan.from_file(tmp_path / "plan.yml") == longer
    for budgets in ({**TINY_PLAN["budgets"], "ppo_steps": 16, "dagger_rounds": 2},
                    {**TINY_PLAN["budgets"], "ppo_steps": 64},
                    {**TINY_PLAN["budgets"], "ppo_steps": 64, "dagger_rounds": 2,
                     "demo_episodes": 3}):
        with pytest.raises(ValueError, match="budgets.*dagger_rounds may grow"):
            check_study_dir(tmp_path, Plan.from_dict(_plan(budgets=budgets)), resume=True)


@pytest.mark.slow
def test_an_extended_study_trains_its_ppo_and_dagger_runs_on(tmp_path):
    small = {"methods": ["bc", "dagger", "ppo"], "seeds": [0]}
    run_study(Plan.from_dict(_plan(**small)), tmp_path, progress=False, runner=in_process())
    longer = Plan.from_dict(_plan(**small, budgets={**TINY_PLAN["budgets"], "ppo_steps": 48,
                                                    "dagger_rounds": 2}))
    root = tmp_path
    assert [r.method for r in longer.runs() if not run_finished(longer, root, r)] == [
        "dagger", "ppo"]
    calls = []
    run_study(longer, root, resume=True, progress=False, runner=in_process(calls))
    trained = [c for c in calls if c[0] == "train"]
    assert [c[1] for c in trained] == ["dagger", "ppo"]
    assert all("--resume" in c for c in trained)
    for run in longer.runs():
        assert run_finished(longer, root, run)
        points = read_points(run.path(root))
        if "ppo" in run.method:
            assert [p.env_steps for p in points][-3:] == [16, 32, 48]
        if run.method == "dagger":
            assert len(points) == 3 and points[2].expert_labels > points[1].expert_labels


def test_a_curve_point_counts_only_the_model_scored_last_at_its_path(tmp_path):
    """An extended run's final model.zip was scored at fewer steps under the same name: its
    older episodes (another fingerprint) must not enter the curve."""
    run = StudyRun("ppo", ENV, "semantic", 0)
    out = run.path(tmp_path) / "curve"
    out.mkdir(parents=True)
    agent = f"sb3:{out.parent / 'model.zip'}"
    (out / "points.json").write_text(json.dumps(
        [{"agent": agent, "env_steps": 48, "expert_labels": 0}]))
    with EpisodeStore(out) as store:
        for fp, score in (("older-model", 0.0), ("newer-model", 1.0)):
            for seed in (1000, 1001):
                store.append({"agent": agent, "env_id": ENV, "seed": seed, "config_hash": "",
                              "fingerprint": fp, "driving_score": score,
                              "route_completion": score})
    assert curves(tmp_path, run) == [(48, 0, 1.0, 1.0)]


@pytest.mark.slow
def test_report_json_schema_markdown_and_curves(tiny_study, tmp_path):
    root, plan, _ = tiny_study
    paths = report(root, tmp_path, reps=50, progress=False)
    data = json.loads((tmp_path / "training_results.json").read_text())
    assert list(data) == ["results"] and len(data["results"]) == 4
    for row in data["results"]:
        assert tuple(row) == RESULT_KEYS
        assert row["seeds"] == 2 and row["env_id"] == ENV
        lo, hi = row["iqm_ci95"]
        assert 0.0 <= lo <= row["iqm"] <= hi <= 1.0
        assert 0.0 <= row["mean"] <= 1.0 and 0.0 <= row["expert_score"] <= 1.0
        assert row["route_completion"] is None  # Highway-v0 has no route
        assert 0.0 <= row["at_fault_collision_rate"] <= 1.0
    by = {r["method"]: r for r in data["results"]}
    assert by["ppo"]["env_steps"] == 32 and by["ppo"]["expert_labels"] == 0
    assert by["bc"]["env_steps"] == 0 and by["bc"]["expert_labels"] > 0
    assert by["dagger"]["expert_labels"] > by["bc"]["expert_labels"]
    assert by["bc+ppo"]["expert_labels"] == by["bc"]["expert_labels"]
    # the expert ran on the same episodes, and every final model on every eval seed
    evaluated = [json.loads(ln) for ln in (root / "eval" / "episodes.jsonl").read_text()
                 .splitlines()]
    assert sum(r["agent"] == "idm" for r in evaluated) == 2 * 3  # the expert and the baseline
    assert sum(r["agent"].startswith("sb3:") for r in evaluated) == 8 * 3
    md = (tmp_path / "training_results.md").read_text()
    assert md.count("| Highway-v0 |") == 4
    png = tmp_path / "training_curves_Highway-v0_semantic.png"
    assert png in paths and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # resumable: a second report runs no episode again
    n = len(evaluated)
    report(root, tmp_path, reps=50, progress=False)
    assert len((root / "eval" / "episodes.jsonl").read_text().splitlines()) == n
    # one table over several studies: their rows in order, nothing evaluated again
    table([root, root], tmp_path / "all.json", reps=50, progress=False)
    rows = json.loads((tmp_path / "all.json").read_text())["results"]
    assert rows == data["results"] * 2
    assert len((root / "eval" / "episodes.jsonl").read_text().splitlines()) == n
    assert (tmp_path / "all.md").read_text().count("| tiny | ") == 8


def test_table_needs_a_json_path(tmp_path):
    with pytest.raises(ValueError, match="--out must be a .json"):
        table([tmp_path], tmp_path / "all.md")


def test_report_needs_a_study(tmp_path):
    with pytest.raises(FileNotFoundError, match="holds no study"):
        report(tmp_path, tmp_path / "out", progress=False)


def test_study_out_must_be_empty_or_a_study(tmp_path):
    (tmp_path / "something").write_text("x")
    with pytest.raises(ValueError, match="not empty and holds no study"):
        run_study(Plan.from_dict(_plan()), tmp_path, progress=False, runner=in_process())


# ---- DART noise ----------------------------------------------------------------------------
CONT = {**TINY, "action": {"type": "continuous"}}


def _collect(root, noise, seed=0):
    from epsilon_gym.train.collect import CollectSpec, collect
    from epsilon_gym.train.datasets import load_dataset, to_demonstrations

    collect(CollectSpec(agent="zero", env_id=ENV, episodes=2, seed=seed, env_config=CONT,
                        noise=noise), root, progress=False)
    ds = load_dataset(root)
    return ds, to_demonstrations(ds)


def test_noise_changes_executed_actions_not_labels(tmp_path):
    from epsilon_gym.train.collect import ActionNoise
    from epsilon_gym.train.common import make_env

    clean_ds, clean = _collect(tmp_path / "clean", 0.0)
    noisy_ds, noisy = _collect(tmp_path / "noisy", 0.5)
    again_ds, again = _collect(tmp_path / "again", 0.5)
    assert np.all(noisy.acts == 0.0) and np.all(clean.acts == 0.0)  # the clean labels
    n = min(len(clean), len(noisy))
    assert not np.allclose(clean.obs[:n], noisy.obs[:n])  # other actions were executed
    np.testing.assert_array_equal(noisy.obs, again.obs)  # seeded
    meta = noisy_ds.storage.metadata
    assert json.loads(meta["epsilon_gym_collect"])["noise"] == 0.5
    assert "noise" not in json.loads(clean_ds.storage.metadata["epsilon_gym_collect"])
    assert noisy_ds.spec.env_spec.additional_wrappers == ()  # the eval env has no noise
    env = ActionNoise(make_env(ENV, CONT), 5.0)
    env.reset(seed=3)
    env.step(np.zeros(env.action_space.shape))
    executed = env.executed[-1]
    assert np.any(executed != 0.0)
    assert np.all(executed >= env.action_space.low) and np.all(executed <= env.action_space.high)
    env.close()


def test_noise_needs_continuous_actions(tmp_path):
    from epsilon_gym.train.collect import CollectSpec, collect

    with pytest.raises(ValueError, match="--noise needs a continuous"):
        collect(CollectSpec(agent="idm", env_id=ENV, episodes=1, env_config=TINY, noise=0.1),
                tmp_path, progress=False)
    with pytest.raises(ValueError, match="--noise must be >= 0"):
        CollectSpec(agent="zero", env_id=ENV, episodes=1, noise=-0.1)


def test_study_workers_must_be_positive(tmp_path):
    with pytest.raises(ValueError, match="workers must be >= 1"):
        run_study(Plan.from_dict(_plan()), tmp_path / "s", progress=False, workers=0)


@pytest.mark.slow
def test_study_trains_runs_in_parallel_child_processes(tmp_path):
    from epsilon_gym.train.study import run_cli

    calls = []

    def runner(args, log):
        calls.append(list(args))
        run_cli(args, log)

    plan = Plan.from_dict(_plan(methods=["bc", "bc+ppo"]))
    run_study(plan, tmp_path, progress=False, runner=runner, workers=2)
    assert all((r.path(tmp_path) / DONE_FILE).is_file() for r in plan.runs())
    trains = [c[:2] for c in calls if c[0] in ("collect", "train")]
    assert trains[0] == ["collect", "--agent"] and trains.count(["collect", "--agent"]) == 1
    assert trains[1:] == [["train", "bc"]] * 2 + [["train", "ppo"]] * 2  # bc+ppo after bc
