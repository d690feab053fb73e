"""Runner, resume, reports, backends, suites and CLI errors, on the fake env (fast)."""

import json
import sys
import types

import eval_fake_env as fake
import numpy as np
import pytest

from epsilon_gym import cli
from epsilon_gym.eval import report
from epsilon_gym.eval.backends import RayBackend, make_backend
from epsilon_gym.eval.runner import EpisodeSpec, evaluate, make_specs, run_spec, run_specs
from epsilon_gym.eval.store import EpisodeStore, canonical_config
from epsilon_gym.eval.suites import available_suites, load_suite, parse_seeds

IMPORTS = ("eval_fake_env",)
TIMING = {"wall_time_s", *report.TIMING_METRICS}
SEEDS = list(range(8))


def scenarios(seeds=SEEDS, config=None):
    return [(fake.ENV_ID, seeds, config or {})]


def run(out, seeds=SEEDS, workers=1, resume=False, **kw):
    return evaluate([fake.AGENT], scenarios(seeds), out, workers=workers, resume=resume,
                    imports=IMPORTS, progress=False, plots=False, reps=300, **kw)


def without_timing(summary):
    summary = json.loads(json.dumps(summary))
    for r in summary["results"]:
        for k in report.TIMING_METRICS:
            r["metrics"].pop(k)
    return summary


def records(out):
    return {r["seed"]: {k: v for k, v in r.items() if k not in TIMING}
            for r in EpisodeStore(out).load()}


def test_run_episode_record_and_determinism():
    spec = EpisodeSpec(fake.AGENT, fake.ENV_ID, 4, "{}", IMPORTS)
    a, b = run_spec(spec), run_spec(spec)
    assert {k: v for k, v in a.items() if k not in TIMING} == \
        {k: v for k, v in b.items() if k not in TIMING}
    assert a["collision"] and a["at_fault_collision"] and a["driving_score"] == 0  # seed 4
    assert a["steps"] == fake.DEFAULTS["collide_step"] and a["decision_latency_ms"] >= 0
    assert a["package_version"] and len(a["config_hash"]) == 12


def test_same_metrics_with_one_and_two_workers(tmp_path):
    run(tmp_path / "w1", workers=1)
    run(tmp_path / "w2", workers=2)
    assert records(tmp_path / "w1") == records(tmp_path / "w2")
    assert len(records(tmp_path / "w1")) == len(SEEDS)


def test_resume_after_kill_gives_the_same_summary(tmp_path):
    full = without_timing(run(tmp_path / "full"))
    # Kill after 3 episodes, mid-write of the 4th: a truncated last line.
    part = tmp_path / "part"
    run(part, seeds=SEEDS[:3])
    lines = (tmp_path / "full" / "episodes.jsonl").read_text().splitlines()
    with open(part / "episodes.jsonl", "a") as f:
        f.write(lines[5][:40])
    resumed = without_timing(run(part, resume=True))
    assert resumed == full
    stored = (part / "episodes.jsonl").read_text().splitlines()
    assert len(stored) == len(SEEDS) and all(json.loads(line) for line in stored)
    # Resuming a finished run runs nothing and counts nothing twice.
    store = EpisodeStore(part)
    specs = make_specs([fake.AGENT], scenarios(), IMPORTS)
    assert run_specs(specs, store, progress=False) == 0
    assert without_timing(report.summarize(store.load(), reps=300)) == full


def test_non_empty_out_dir_needs_resume(tmp_path):
    run(tmp_path, seeds=[1])
    with pytest.raises(ValueError, match="--resume"):
        run(tmp_path, seeds=[1])


def test_summary_shape_and_leaderboards(tmp_path):
    config = {"duration": 6}
    summary = evaluate([fake.AGENT, fake.AGENT + "-2"], scenarios(config=config) + scenarios(),
                       tmp_path, workers=1, imports=IMPORTS, progress=False, plots=False, reps=200)
    rows = {(r["agent"], r["env_id"], r["config_hash"]): r for r in summary["results"]}
    assert len(rows) == 6  # 2 agents x 2 configs + 2 "all" rows
    needed = {"success_rate", "collision_rate", "at_fault_collision_rate", "mean_speed",
              "progress_m", "mean_abs_jerk", "lane_changes_per_km", "driving_score",
              "driving_score_iqm", "decision_latency_ms"}
    for r in summary["results"]:
        assert needed <= set(r["metrics"])
        for m in r["metrics"].values():
            assert set(m) == {"mean", "ci95"} and len(m["ci95"]) == 2
        ds = r["metrics"]["driving_score"]
        assert ds["ci95"][0] <= ds["mean"] <= ds["ci95"][1]
    one = next(r for r in summary["results"] if r["env_id"] == fake.ENV_ID)
    assert one["episodes"] == len(SEEDS)
    assert one["metrics"]["collision_rate"]["mean"] == pytest.approx(2 / 8)  # seeds 0 and 4
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk == summary
    md = (tmp_path / "leaderboard.md").read_text()
    assert "## Overall" in md and "| 1 |" in md and "Driving score" in md
    csv_lines = (tmp_path / "leaderboard.csv").read_text().splitlines()
    assert csv_lines[0].startswith("scenario,rank,agent") and len(csv_lines) == 7


@pytest.fixture(autouse=True, scope="module")
def second_agent():
    from epsilon_gym.agents import register_agent

    register_agent(fake.AGENT + "-2", fake.FakeAgent)


def test_bad_agent_env_suite_list_what_exists(tmp_path):
    with pytest.raises(ValueError, match=r"unknown agent 'nope'.*available:.*idm"):
        evaluate(["nope"], scenarios(), tmp_path / "a", imports=IMPORTS, progress=False)
    with pytest.raises(ValueError, match=r"unknown env id 'Nope-v9'.*eval_test/FakeDriving-v0"):
        evaluate([fake.AGENT], [("Nope-v9", [1], {})], tmp_path / "b", imports=IMPORTS)
    with pytest.raises(ValueError, match=r"unknown suite 'nope'; available: dev"):
        load_suite("nope")
    with pytest.raises(ValueError, match="unknown backend"):
        make_backend("dask")
    with pytest.raises(ValueError, match=r"--paired 'eudm' is not one of the agents evaluated"):
        evaluate([fake.AGENT], scenarios(), tmp_path / "c", imports=IMPORTS, paired="eudm")
    assert not (tmp_path / "a").exists() and not (tmp_path / "c").exists()


def test_cli_errors_are_clear(capsys):
    assert cli.main(["evaluate", "--agent", "nope", "--suite", "dev", "--out", "/tmp/x"]) == 2
    err = capsys.readouterr().err
    assert "unknown" in err and "available" in err
    assert cli.main(["evaluate", "--agent", "idm", "--suite", "nope"]) == 2
    assert "available: dev" in capsys.readouterr().err
    assert cli.main(["evaluate", "--agent", "idm", "--env", "x"]) == 2  # no --seeds
    assert "--seeds" in capsys.readouterr().err


def test_cli_end_to_end_with_plots_and_video(tmp_path, capsys):
    out = tmp_path / "run"
    rc = cli.main(["evaluate", "--import", "eval_fake_env", "--agent", fake.AGENT,
                   "--env", fake.ENV_ID, "--seeds", "0-3", "--env-config", '{"duration": 4}',
                   "--workers", "1", "--out", str(out), "--video", "1", "--video-format", "gif",
                   "--bootstrap-reps", "200", "--no-progress"])
    assert rc == 0 and "# Leaderboard" in capsys.readouterr().out
    for name in ("episodes.jsonl", "summary.json", "leaderboard.md", "leaderboard.csv",
                 "metrics_bars.png", "speed_vs_safety.png"):
        assert (out / name).stat().st_size > 0, name
    videos = sorted((out / "videos").iterdir())
    chash = json.loads((out / "summary.json").read_text())["results"][0]["config_hash"]
    assert [v.name for v in videos] == [f"eval-fake__eval_test-FakeDriving-v0__seed0__{chash}.gif"]
    import imageio.v2 as imageio

    frames = imageio.mimread(videos[0])
    assert len(frames) == 4  # seed 0 collides at step 3: reset + 3 steps
    assert tuple(frames[0][0, 0, :3]) == (255, 0, 0)  # the agent's overlay
    assert not list(out.glob(".*tmp*"))  # atomic writes leave no temporaries
    # --report-only rewrites the same summary.
    before = (out / "summary.json").read_text()
    assert cli.main(["evaluate", "--out", str(out), "--report-only", "--no-plots",
                     "--bootstrap-reps", "200"]) == 0
    assert (out / "summary.json").read_text() == before


def test_mp4_video(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    path = tmp_path / "v.mp4"
    spec = EpisodeSpec(fake.AGENT, fake.ENV_ID, 1, "{}", IMPORTS, str(path))
    assert run_spec(spec)["video"] == "v.mp4" and path.stat().st_size > 0


def test_ray_backend_missing_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ValueError, match=r"pip install 'epsilon-gym\[ray\]'"):
        make_backend("ray", 2)


def fake_ray_module():
    """A synchronous stand-in for the few Ray calls the backend makes."""
    ray = types.ModuleType("ray")
    ray.is_initialized = lambda: False
    ray.init = lambda **kw: None
    ray.remote = lambda **opts: (lambda fn: types.SimpleNamespace(remote=lambda x: fn(x)))
    ray.wait = lambda refs, num_returns=1: (refs[:1], refs[1:])
    ray.get = lambda ref: ref
    ray.cancel = lambda ref: None
    return ray


def test_ray_backend_gives_identical_records(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", fake_ray_module())
    assert isinstance(make_backend("ray", 2), RayBackend)
    run(tmp_path / "ray", backend="ray")
    run(tmp_path / "local")
    assert records(tmp_path / "ray") == records(tmp_path / "local")


def test_suites_and_seed_specs():
    assert {"dev", "test"} <= set(available_suites())
    dev, test = load_suite("dev"), load_suite("test")
    scenario_ids = {"epsilon_gym/Highway-v0", "epsilon_gym/CutIn-v0", "epsilon_gym/Merge-v0",
                    "epsilon_gym/StopAndGo-v0"}
    assert {s.env_id for s in dev.scenarios} == {s.env_id for s in test.scenarios} == scenario_ids
    for d, t in zip(dev.scenarios, test.scenarios, strict=True):
        assert len(d.seeds) >= 50 and len(t.seeds) > len(d.seeds)
        assert not set(d.seeds) & set(t.seeds)
    assert parse_seeds("1000-1049") == list(range(1000, 1050))
    assert parse_seeds("3,7,9") == [3, 7, 9] and parse_seeds("0-2,2,9") == [0, 1, 2, 9]
    for bad in ("a", "5-3", "-1", ""):
        with pytest.raises(ValueError, match="seed"):
            parse_seeds(bad)


def test_store_skips_bad_lines_and_duplicates(tmp_path):
    store = EpisodeStore(tmp_path)
    rec = {"agent": "a", "env_id": "e", "seed": 1, "config_hash": "h", "x": float("nan"),
           "y": np.float32(2.5)}
    store.append(rec)
    store.append(dict(rec, x=1.0))  # same key: the first one wins
    store.close()
    with open(store.path, "a") as f:
        f.write('{"agent": "a", "env_')
    loaded = store.load(repair=True)
    assert loaded == [{"agent": "a", "env_id": "e", "seed": 1, "config_hash": "h", "x": None,
                       "y": 2.5}]
    assert store.path.read_text().endswith("}\n") and len(store.path.read_text().splitlines()) == 1
    assert canonical_config({"b": 1, "a": {"d": 2, "c": 3}}) == '{"a":{"c":3,"d":2},"b":1}'


def test_resume_after_a_real_kill(tmp_path):
    """SIGKILL a CLI run mid-way, resume it: same summary as an uninterrupted run."""
    import os
    import subprocess
    import time
    from pathlib import Path

    seeds = list(range(12))
    full = without_timing(run(tmp_path / "full", seeds=seeds))
    out = tmp_path / "killed"
    env = dict(os.environ, EVAL_FAKE_STEP_SLEEP="0.02",
               PYTHONPATH=os.pathsep.join([str(Path(__file__).parent), *sys.path]))
    proc = subprocess.Popen([sys.executable, "-m", "epsilon_gym.cli", "evaluate", "--import",
                             "eval_fake_env", "--agent", fake.AGENT, "--env", fake.ENV_ID,
                             "--seeds", "0-11", "--workers", "1", "--out", str(out),
                             "--no-progress", "--no-plots"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    path, deadline = out / "episodes.jsonl", time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if path.exists() and len(path.read_text().splitlines()) >= 3:
            break
        time.sleep(0.01)
    proc.kill()
    proc.wait()
    done = len(path.read_text().splitlines())
    assert 3 <= done < len(seeds), "the run should be killed part-way"
    assert not (out / "summary.json").exists()
    assert without_timing(run(out, seeds=seeds, resume=True)) == full
    assert len(EpisodeStore(out).load()) == len(path.read_text().splitlines()) == len(seeds)


def test_a_failing_episode_stops_the_run_with_a_clear_error(tmp_path, capsys):
    out = tmp_path / "broken"
    rc = cli.main(["evaluate", "--import", "eval_fake_env", "--agent", fake.AGENT + "-broken",
                   "--env", fake.ENV_ID, "--seeds", "0-7", "--workers", "2", "--out", str(out),
                   "--no-progress", "--no-plots"])
    err = capsys.readouterr().err
    assert rc == 1 and "seed=5" in err and "ZeroDivisionError" in err and "--resume" in err
    assert 5 not in {r["seed"] for r in EpisodeStore(out).load()}


def test_fingerprint_sees_model_file_and_scenario_defaults(tmp_path, monkeypatch):
    """A retrained model at the same path, or changed scenario defaults, must not be mistaken for
    the stored episodes on --resume."""
    from epsilon_gym.envs.scenarios import CutInEnv
    from epsilon_gym.eval.runner import fingerprint

    model = tmp_path / "m.zip"
    model.write_bytes(b"first model")
    a = fingerprint(f"sb3:{model}", "epsilon_gym/CutIn-v0", {})
    model.write_bytes(b"retrained model")
    b = fingerprint(f"sb3:{model}", "epsilon_gym/CutIn-v0", {})
    assert a != b
    assert fingerprint(f"sb3:{tmp_path / 'm'}", "epsilon_gym/CutIn-v0", {}) == b  # .zip implied
    base = fingerprint("idm", "epsilon_gym/CutIn-v0", {})
    assert fingerprint("idm", "epsilon_gym/CutIn-v0", {}) == base
    assert fingerprint("idm", "epsilon_gym/CutIn-v0", {"cut_in_rate": 0.2}) != base
    defaults = CutInEnv.default_config()
    monkeypatch.setattr(CutInEnv, "default_config",
                        classmethod(lambda cls: {**defaults, "cut_in_hazard": 2.0}))
    assert fingerprint("idm", "epsilon_gym/CutIn-v0", {}) != base


class _TrackingAgent:
    """Plans (20 ms) every 4th call and only tracks (no wait) in between, like eudm+ssc."""

    def reset(self, env, seed=None):
        self.space, self.calls, self.last_info = env.action_space, 0, {}

    def act(self, observation, info):
        import time

        plan = self.calls % 4 == 0
        self.calls += 1
        if plan:
            time.sleep(0.02)
        self.last_info = {"replanned": plan}
        return self.space.sample()


def test_decision_latency_counts_planning_calls_only():
    from epsilon_gym.agents import register_agent

    register_agent("test-tracking", _TrackingAgent)
    rec = run_spec(EpisodeSpec("test-tracking", fake.ENV_ID, 1, "{}", IMPORTS))
    assert rec["steps"] >= 8
    assert rec["decision_latency_ms"] >= 15.0  # the median over all calls would be ~0
