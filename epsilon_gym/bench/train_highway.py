"""Reproduce the comparison in docs/training.md: expert demonstrations, a BC sweep over the number
of demonstrations, DAgger, PPO from reward (and BC -> PPO), evaluation on the dev seeds of
Highway-v0, learning-curve plots.

Every stage calls the ``epsilon-gym`` CLI (the commands are printed and logged to
``ROOT/commands.log``), skips work that is already on disk and resumes interrupted work, and
records its wall time in ``ROOT/timings.json``::

    python -m epsilon_gym.bench.train_highway --expert eudm --root runs/train_eudm
    python -m epsilon_gym.bench.train_highway --expert eudm --root runs/train_eudm \
        --stages eval,plot
    python -m epsilon_gym.bench.train_highway --expert eudm+ssc --root runs/train_ssc \
        --env-config '{"action": {"type": "continuous"}}' --refs random,zero --tag continuous \
        --stages collect,bc,dagger,eval,plot
"""

from __future__ import annotations

import argparse
import shlex
import subprocess
import sys
import time
from pathlib import Path

import yaml

from ..atomic import write_json
from .train_plots import read_timings

ENV = "epsilon_gym/Highway-v0"
SEEDS = "1000-1049"  # the dev suite's Highway-v0 seeds (config {})
STAGES = ("collect", "bc", "dagger", "ppo", "bcppo", "eval", "plot")


def run(cmd: list[str], root: Path, stage: str) -> None:
    line = " ".join(shlex.quote(c) for c in cmd)
    print(f"\n$ {line}", flush=True)
    with open(root / "commands.log", "a") as f:
        f.write(f"[{stage}] {line}\n")
    t = time.perf_counter()
    subprocess.run(cmd, check=True)
    timings = read_timings(root)
    timings.setdefault(stage, 0.0)
    timings[stage] = round(timings[stage] + time.perf_counter() - t, 1)
    write_json(root / "timings.json", timings, indent=2)


def write_cfg(root: Path, name: str, data: dict) -> str:
    path = root / "configs" / f"{name}.yml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def stage_collect(a, root):
    run(["epsilon-gym", "collect", "--agent", a.expert, "--env", ENV, "--episodes", str(a.episodes),
         "--out", str(root / "demos"), "--workers", str(a.workers), "--seed", "0", "--resume",
         "--env-config", a.env_config, "--no-progress"], root, "collect")


def stage_bc(a, root):
    for n in a.bc_sizes:
        out = root / "bc" / f"n{n:03d}"
        if (out / "model.zip").exists():
            continue
        cfg = write_cfg(root, f"bc_n{n:03d}", {"max_episodes": n})
        run(["epsilon-gym", "train", "bc", "--env", ENV, "--dataset", str(root / "demos"),
             "--hyperparams", cfg, "--out", str(out), "--seed", "0", "--no-progress"], root,
            "bc")


def stage_dagger(a, root):
    cfg = write_cfg(root, "dagger", {"rounds": a.dagger_rounds,
                                     "initial_episodes": a.dagger_initial,
                                     "episodes_per_round": a.dagger_per_round,
                                     "n_envs": a.workers})
    run(["epsilon-gym", "train", "dagger", "--env", ENV, "--dataset", str(root / "demos"),
         "--expert", a.expert, "--hyperparams", cfg, "--out", str(root / "dagger"), "--seed", "0",
         "--resume", "--no-progress"], root, "dagger")


def stage_ppo(a, root):
    cfg = write_cfg(root, "ppo", {"keep_checkpoints": 0, "checkpoint_freq": a.ppo_steps // 6,
                                  "n_envs": a.workers})
    run(["epsilon-gym", "train", "ppo", "--env", ENV, "--hyperparams", cfg,
         "--out", str(root / "ppo"),
         "--timesteps", str(a.ppo_steps), "--seed", "0", "--resume", "--no-progress"], root, "ppo")


def stage_bcppo(a, root):
    bc = root / "bc" / f"n{max(a.bc_sizes):03d}" / "model.zip"
    cfg = write_cfg(root, "bc_ppo", {"keep_checkpoints": 0, "checkpoint_freq": a.bcppo_steps // 4,
                                     "freeze_policy_steps": a.bcppo_freeze, "n_envs": a.workers,
                                     "learning_rate": 1.0e-4, "ent_coef": 0.0})
    run(["epsilon-gym", "train", "ppo", "--env", ENV, "--hyperparams", cfg,
         "--out", str(root / "bc_ppo"),
         "--init-from", str(bc), "--timesteps", str(a.bcppo_steps), "--seed", "0", "--resume",
         "--no-progress"], root, "bcppo")


def main_agents(a, root) -> dict[str, str]:
    """Display name -> agent spec of the leaderboard rows."""
    agents = {a.expert: a.expert, **{r: r for r in a.refs.split(",") if r},
              f"BC ({max(a.bc_sizes)} ep.)": f"sb3:{root}/bc/n{max(a.bc_sizes):03d}/model.zip",
              "DAgger": f"sb3:{root}/dagger/model.zip", "PPO": f"sb3:{root}/ppo/model.zip"}
    if (root / "bc_ppo" / "model.zip").exists():
        agents["BC -> PPO"] = f"sb3:{root}/bc_ppo/model.zip"
    return {k: v for k, v in agents.items() if not v.startswith("sb3:") or Path(v[4:]).exists()}


def curve_agents(a, root) -> list[str]:
    models = (sorted((root / "bc").glob("n*/model.zip"))
              + sorted((root / "dagger" / "rounds").glob("round-*/model.zip")))
    for run_dir in ("ppo", "bc_ppo"):
        models += sorted((root / run_dir / "checkpoints").glob("model_*_steps.zip"))
    return [f"sb3:{m}" for m in models]


def evaluate(agents: list[str], out: Path, root: Path, workers: int, env_config: str) -> None:
    cmd = ["epsilon-gym", "evaluate", "--env", ENV, "--seeds", SEEDS, "--out", str(out),
           "--workers", str(workers), "--resume", "--no-progress", "--no-plots",
           "--env-config", env_config]
    for ag in agents:
        cmd += ["--agent", ag]
    run(cmd, root, "eval")


def stage_eval(a, root):
    evaluate(list(main_agents(a, root).values()), root / "eval_main", root, a.workers, a.env_config)
    evaluate(curve_agents(a, root), root / "eval_curves", root, a.workers, a.env_config)


def stage_plot(a, root):
    from . import train_plots

    train_plots.make_all(root, a.expert, main_agents(a, root), Path(a.docs), a.tag, a.title)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--expert", default="eudm")
    p.add_argument("--root", required=True)
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--bc-sizes", type=lambda s: [int(x) for x in s.split(",")],
                   default=[5, 10, 20, 40, 70, 100, 200])
    p.add_argument("--dagger-rounds", type=int, default=6)
    p.add_argument("--dagger-initial", type=int, default=10)
    p.add_argument("--dagger-per-round", type=int, default=10)
    p.add_argument("--ppo-steps", type=int, default=150_000)
    p.add_argument("--bcppo-steps", type=int, default=40_000)
    p.add_argument("--bcppo-freeze", type=int, default=4096)
    p.add_argument("--env-config", default="{}", help="env config (JSON) for collect and evaluate")
    p.add_argument("--refs", default="idm,random,keep-accelerate",
                   help="reference agents on the leaderboard (e.g. keep-accelerate, zero)")
    p.add_argument("--stages", default=",".join(STAGES))
    p.add_argument("--docs", default="docs")
    p.add_argument("--tag", default="semantic", help="plot names: docs/training_<tag>_*.png")
    p.add_argument("--title", default="", help="prefix of the plot titles")
    a = p.parse_args(argv)
    root = Path(a.root)
    root.mkdir(parents=True, exist_ok=True)
    for stage in a.stages.split(","):
        if stage not in STAGES:
            raise SystemExit(f"unknown stage {stage!r}; choose from {STAGES}")
        globals()[f"stage_{stage}"](a, root)
    return 0


if __name__ == "__main__":
    sys.exit(main())
