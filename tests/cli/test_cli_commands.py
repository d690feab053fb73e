"""The ``epsilon-gym`` command line: one option vocabulary (``--env-config``, ``--hyperparams``,
``--planner-config``), ``--version``, ``python -m epsilon_gym``, and the scripted agents."""

from __future__ import annotations

import argparse
import importlib
import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import epsilon_gym
from epsilon_gym.agents import available_agents, make_agent
from epsilon_gym.cli import COMMANDS, main

# command line (after the command name) that each command needs besides its env config
REQUIRED = {
    "run": [],
    "evaluate": [],
    "collect": ["--episodes", "1", "--out", "x"],
    "train": ["ppo", "--out", "x"],
    "bench quality": [],
    "bench ssc": [],
    "bench stress": [],
}


def parse(command: str, argv: list[str]) -> argparse.Namespace:
    """Parse ``argv`` with the parser of ``command`` ("bench TARGET" for a bench target)."""
    name, *target = command.split()
    parser = argparse.ArgumentParser(prog=f"epsilon-gym {name}")
    importlib.import_module(COMMANDS[name][0]).add_arguments(parser)
    return parser.parse_args(target + argv)


@pytest.mark.parametrize("command", sorted(REQUIRED))
def test_every_command_takes_env_config_and_not_the_old_config(command, capsys):
    args = parse(command, REQUIRED[command] + ["--env-config", '{"duration": 5}'])
    assert json.loads(args.env_config) == {"duration": 5}
    with pytest.raises(SystemExit) as exc:
        parse(command, REQUIRED[command] + ["--config", '{"duration": 5}'])
    assert exc.value.code == 2
    assert "unrecognized arguments: --config" in capsys.readouterr().err


def test_train_takes_hyperparams_and_quality_takes_planner_config(tmp_path, capsys):
    assert parse("train", ["bc", "--out", "x", "--hyperparams", "h.yml"]).hyperparams == "h.yml"
    args = parse("bench quality", ["--planner-config", '{"cfb": {"branch_prob": 0.2}}'])
    assert json.loads(args.planner_config) == {"cfb": {"branch_prob": 0.2}}
    rc = main(["train", "ppo", "--out", str(tmp_path / "p"),
               "--hyperparams", str(tmp_path / "missing.yml")])
    assert rc == 2 and "--hyperparams file" in capsys.readouterr().err


def test_bad_env_config_names_the_option(capsys):
    assert main(["run", "--agent", "idm", "--env-config", "[1, 2]", "--out", ""]) == 2
    assert "--env-config must be a JSON object" in capsys.readouterr().err
    assert main(["run", "--agent", "idm", "--env-config", "nope.json", "--out", ""]) == 2
    assert "--env-config must be a JSON object or a .json file" in capsys.readouterr().err


def test_run_applies_env_config_and_writes_a_gif(tmp_path, capsys):
    out = tmp_path / "ep.gif"
    rc = main(["run", "--agent", "idm", "--duration", "2", "--out", str(out),
               "--env-config", '{"vehicles_count": 8, "policy_frequency": 2}'])
    text = capsys.readouterr().out
    assert rc == 0 and out.stat().st_size > 0
    assert "steps               4" in text  # 2 s at 2 Hz
    import imageio.v2 as imageio

    assert len(imageio.mimread(out)) == 5  # the reset frame and one per step


def _documented_commands() -> list[tuple[str, list[str]]]:
    """(file, argv after ``epsilon-gym``) of each full command line in README.md and docs/*.md:
    in code blocks (continuation lines joined) and in inline code (also when wrapped onto the
    next line); bare mentions, ``...``, alternatives (``a|b``) and placeholders left out."""
    root = Path(__file__).resolve().parents[2]
    command = re.compile(r"epsilon-gym ((?:" + "|".join(COMMANDS) + r")\b[^`#\n]*)")
    found = []
    for path in [root / "README.md", *sorted((root / "docs").glob("*.md"))]:
        parts = path.read_text().split("```")
        for k, part in enumerate(parts):
            if k % 2:  # a fenced code block
                part = re.sub(r"\\\n\s*", " ", part)
            else:
                part = re.sub(r"`[^`]+`", lambda m: m.group(0).replace("\n", " "), part)
            for m in command.finditer(part):
                if not re.search(r"\.\.\.|<|\||TARGET", m.group(1)):
                    argv = shlex.split(m.group(1))
                    if len(argv) > 1:
                        found.append((path.name, argv))
    return found


def test_documented_command_lines_parse():
    commands = _documented_commands()
    assert len(commands) >= 20
    for where, argv in commands:
        parser = argparse.ArgumentParser(prog=f"epsilon-gym {argv[0]}")
        importlib.import_module(COMMANDS[argv[0]][0]).add_arguments(parser)
        try:
            parser.parse_args(argv[1:])
        except SystemExit:
            pytest.fail(f"{where}: epsilon-gym {shlex.join(argv)} does not parse")


def test_version_prints_the_package_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"epsilon-gym {epsilon_gym.__version__}"


def test_python_dash_m_epsilon_gym_help():
    proc = subprocess.run([sys.executable, "-m", "epsilon_gym", "--help"], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    for name in COMMANDS:
        assert name in proc.stdout


def test_bench_env_runs_on_a_tiny_budget(tmp_path, capsys):
    out = tmp_path / "bench.json"
    rc = main(["bench", "env", "--seconds", "0.2", "--rounds", "1", "--vehicles", "6",
               "--lanes", "2", "--frequency", "5", "--json", str(out)])
    assert rc == 0 and "ratio vs highway-v0" in capsys.readouterr().out
    report = json.loads(out.read_text())
    ours = report["envs"]["epsilon_gym/Highway-v0"]
    assert ours["vehicles"] == 6 and ours["steps"] >= 5 and ours["sim_s_per_s"] > 0
    assert set(report["envs"]) == {"epsilon_gym/Highway-v0", "highway-v0", "highway-fast-v0"}


def test_bench_rejects_bad_budgets(capsys):
    assert main(["bench", "env", "--seconds", "0"]) == 2
    assert "seconds > 0" in capsys.readouterr().err
    assert main(["bench", "planner", "--planners", "eudm,nope"]) == 2
    assert "unknown planner 'nope'" in capsys.readouterr().err
    assert main(["bench", "calibration", "--noise", "0.2"]) == 2
    assert "--noise must be POS_STD,HDG_STD" in capsys.readouterr().err


def test_keep_accelerate_and_zero_are_registered_constant_agents():
    assert {"keep-accelerate", "zero"} <= set(available_agents())
    env = gym.make("epsilon_gym/Highway-v0", config={"duration": 2})
    obs, info = env.reset(seed=0)
    agent = make_agent("keep-accelerate")
    agent.reset(env, seed=0)
    assert agent.act(obs, info) == 0
    with pytest.raises(ValueError, match="'continuous' action space"):
        make_agent("zero").reset(env, seed=0)
    env.close()
    env = gym.make("epsilon_gym/Highway-v0",
                   config={"duration": 2, "action": {"type": "continuous"}})
    obs, info = env.reset(seed=0)
    zero = make_agent("zero")
    zero.reset(env, seed=0)
    action = zero.act(obs, info)
    assert env.action_space.contains(action) and not np.any(action)
    with pytest.raises(ValueError, match="keep-accelerate"):
        make_agent("keep-accelerate").reset(env, seed=0)
    env.close()
