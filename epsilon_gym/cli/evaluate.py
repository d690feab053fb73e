"""``epsilon-gym evaluate``: run agents on seed suites and write a leaderboard.

Examples::

    epsilon-gym evaluate --agent idm --env epsilon_gym/Highway-v0 --seeds 1000-1049 --out runs/idm
    epsilon-gym evaluate --agent random --agent idm --suite dev --out runs/dev --video 1
    epsilon-gym evaluate --agent eudm+ssc --suite hard-dev --out runs/hard   # route scenarios
    epsilon-gym evaluate --agent sb3:models/ppo.zip --env epsilon_gym/Merge-v0 --seeds 3,7,9 \\
        --env-config '{"duration": 20}' --out runs/ppo
    epsilon-gym evaluate --out runs/dev --resume ...      # continue an interrupted run
    epsilon-gym evaluate --out runs/dev --report-only     # rewrite summary/leaderboard/plots
    epsilon-gym evaluate --out runs/dev --report-only --paired eudm   # differences to eudm
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .options import add_env_config, env_config

DEFAULT_OUT = "eval_results"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``evaluate`` options to ``parser``."""
    from ..eval.backends import available_cores

    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = "examples:" + __doc__.split("Examples::", 1)[1]
    parser.add_argument("--agent", action="append", default=[], metavar="NAME",
                        help="agent name (repeat to compare several); sb3:<model.zip> loads SB3")
    parser.add_argument("--env", action="append", default=[], metavar="ID",
                        help="env id (repeatable), with --seeds")
    parser.add_argument("--seeds", metavar="SPEC", help="seeds: 1000-1049, 3,7,9 or a mix")
    parser.add_argument("--suite", metavar="NAME", help="a named seed suite (all its scenarios)")
    add_env_config(parser)
    parser.add_argument("--workers", type=int, default=available_cores(),
                        help="parallel episodes (default: one per core)")
    parser.add_argument("--backend", default="local", choices=("local", "ray"),
                        help="local processes (default) or Ray tasks (optional extra)")
    parser.add_argument("--out", default=DEFAULT_OUT, metavar="DIR",
                        help=f"output folder (default: {DEFAULT_OUT})")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run stored in a non-empty --out")
    parser.add_argument("--video", type=int, default=0, metavar="N",
                        help="record the first N seeds of each agent on each scenario")
    parser.add_argument("--video-format", default="mp4", choices=("mp4", "gif"))
    parser.add_argument("--import", dest="imports", action="append", default=[],
                        metavar="MODULE", help="import MODULE first (plugins registering envs "
                        "or agents); also done in every worker")
    parser.add_argument("--bootstrap-reps", type=int, default=2000, metavar="N",
                        help="bootstrap resamples per confidence interval (default: 2000)")
    parser.add_argument("--paired", metavar="AGENT",
                        help="also report every other agent's driving-score difference to "
                        "AGENT on the same episodes (mean, 95 %% CI)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--report-only", action="store_true",
                        help="only recompute the reports from --out/episodes.jsonl")
    parser.add_argument("--list", action="store_true",
                        help="list the available agents, env ids and suites, then exit")


def scenarios_from_args(args: argparse.Namespace) -> list[tuple[str, list[int], dict]]:
    """(env_id, seeds, config) for each scenario chosen by --suite or --env/--seeds."""
    from ..eval.suites import load_suite, parse_seeds

    override = env_config(args)
    if args.suite:
        if args.env or args.seeds:
            raise ValueError("give either --suite or --env/--seeds, not both")
        return [(s.env_id, list(s.seeds), {**s.config, **override})
                for s in load_suite(args.suite).scenarios]
    if not args.env or not args.seeds:
        raise ValueError("give --suite NAME, or --env ID with --seeds SPEC")
    seeds = parse_seeds(args.seeds)
    return [(env_id, seeds, dict(override)) for env_id in dict.fromkeys(args.env)]


def _print_lists(imports: list[str]) -> None:
    from ..agents import available_agents
    from ..eval.runner import import_plugins
    from ..eval.suites import available_suites, load_suite
    from ..eval.validate import available_envs

    import_plugins(imports)
    print("agents:", ", ".join(available_agents()))
    print("envs:  ", ", ".join(available_envs()))
    for name in available_suites():
        suite = load_suite(name)
        sizes = ", ".join(f"{s.env_id} x{len(s.seeds)}" for s in suite.scenarios)
        print(f"suite {name}: {suite.description} [{sizes}]")


def main(args: argparse.Namespace) -> int:
    """Run ``epsilon-gym evaluate``; 0 on success."""
    from ..eval.report import write_reports
    from ..eval.runner import EpisodeError, evaluate

    if args.list:
        _print_lists(args.imports)
        return 0
    if args.report_only:
        summary = write_reports(args.out, args.bootstrap_reps, plots=not args.no_plots,
                                paired=args.paired)
    else:
        if args.workers < 1:
            raise ValueError("--workers must be >= 1")
        if args.video < 0:
            raise ValueError("--video must be >= 0")
        try:
            summary = evaluate(args.agent, scenarios_from_args(args), args.out,
                               workers=args.workers, backend=args.backend, resume=args.resume,
                               video=args.video, video_format=args.video_format,
                               imports=args.imports, progress=not args.no_progress,
                               reps=args.bootstrap_reps, plots=not args.no_plots,
                               paired=args.paired)
        except EpisodeError as exc:
            print(f"epsilon-gym evaluate: {exc}\nThe episodes that finished are in "
                  f"{args.out}/episodes.jsonl; fix the cause (or drop that agent) and rerun with "
                  "--resume.", file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            print(f"\ninterrupted: finished episodes are in {args.out}/episodes.jsonl; rerun the "
                  "same command with --resume to continue", file=sys.stderr)
            return 130
    print((Path(args.out) / "leaderboard.md").read_text())
    n = sum(r["episodes"] for r in summary["results"] if r["env_id"] != "all")
    print(f"{n} episodes; wrote {args.out}/episodes.jsonl, summary.json, leaderboard.md, "
          "leaderboard.csv" + ("" if args.no_plots else ", metrics_bars.png, speed_vs_safety.png"))
    return 0
