"""The ``epsilon-gym`` console script.

Subcommands: ``run`` (a short episode with a built-in agent, summary and GIF), ``bench``
(``env``, ``planner``, ``ssc``, ``calibration``, ``quality``), ``evaluate`` (leaderboard runs),
``collect`` (expert demonstrations), ``train`` (bc, dagger, ppo, dqn, sac) and ``study`` (a
training study's runs and report). Each lives in its own module, which defines
``add_arguments(parser)`` and ``main(args) -> int``; they are imported only when used.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .. import __version__

COMMANDS = {
    "run": ("epsilon_gym.cli.run",
            "run a short episode with a built-in agent; print a summary, write a GIF"),
    "bench": ("epsilon_gym.cli.bench",
              "benchmarks and experiments: env, planner, ssc, calibration, quality"),
    "evaluate": ("epsilon_gym.cli.evaluate", "evaluate agents on seed suites; write a leaderboard"),
    "collect": ("epsilon_gym.cli.collect", "collect expert demonstrations as a Minari dataset"),
    "train": ("epsilon_gym.cli.train", "train bc, dagger, ppo, dqn or sac agents"),
    "study": ("epsilon_gym.cli.study",
              "a training study of learners vs the expert: run it, then report on it"),
}


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` (default ``sys.argv[1:]``), run the chosen command; its exit status (2 and
    a one-line message for a ``ValueError`` or ``FileNotFoundError``)."""
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog="epsilon-gym", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"epsilon-gym {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    # Build only the chosen subcommand's parser (keeps `--help` of one command cheap).
    chosen = next((a for a in argv if not a.startswith("-")), None)
    modules = {}
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == chosen:
            modules[name] = importlib.import_module(module)
            modules[name].add_arguments(p)
    args = parser.parse_args(argv)
    try:
        return int(modules[args.command].main(args) or 0)
    except (ValueError, FileNotFoundError) as exc:
        print(f"epsilon-gym {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
