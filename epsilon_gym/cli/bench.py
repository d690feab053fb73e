"""``epsilon-gym bench TARGET``: the benchmarks and experiments of ``epsilon_gym.bench``
(``env``, ``vec``, ``planner``, ``ssc``, ``calibration``, ``quality``, ``stress``;
docs/design/benchmarks.md).

Examples::

    epsilon-gym bench env --seconds 20 --json docs/bench_env.json
    epsilon-gym bench vec --num-envs 1,16,64,256 --steps 100 --json docs/bench_vec.json
    epsilon-gym bench planner --planners eudm,mpdm --json docs/bench_planner.json
    OMP_NUM_THREADS=1 taskset -c 0 epsilon-gym bench ssc --env epsilon_gym/Highway-v0
    epsilon-gym bench stress --agents eudm,eudm+ssc --episodes 24 --records stress_records
"""

from __future__ import annotations

import argparse

from .options import add_env_config, env_config, parse_json_config, write_report

TARGETS = {
    "env": "env throughput vs highway-env (simulated s per s of env.step)",
    "vec": "policy steps/s of the native vector env vs SubprocVecEnv and highway-fast-v0",
    "planner": "planner decision latency on recorded scenes",
    "ssc": "SSC latency on recorded (or synthetic) scenes and decisions",
    "calibration": "CFB belief against CutIn-v0 ground truth",
    "quality": "driving quality of the behaviour planners on seeded episodes",
    "stress": "planner agents in harsh traffic: exceptions, collisions, fallbacks, budget",
}


def _comma_list(text: str) -> list[str]:
    return [p.strip() for p in text.split(",") if p.strip()]


def _add_env(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vehicles", type=int, default=50,
                   help="total vehicles incl. the ego (default 50)")
    p.add_argument("--lanes", type=int, default=4)
    p.add_argument("--frequency", type=int, default=15, help="simulation frequency [Hz]")
    p.add_argument("--seconds", type=float, default=20.0,
                   help="seconds of env.step time per env (default 20)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rounds", type=int, default=3, help="interleaved rounds (median kept)")


def _add_vec(p: argparse.ArgumentParser) -> None:
    from ..bench.vec import DEFAULT_ENVS, DEFAULT_NUM_ENVS

    p.add_argument("--envs", default=",".join(DEFAULT_ENVS),
                   help=f"comma-separated env ids (default {','.join(DEFAULT_ENVS)})")
    p.add_argument("--num-envs", default=",".join(map(str, DEFAULT_NUM_ENVS)), metavar="N,N,...",
                   help="worlds of the native vector env, one measurement each "
                        f"(default {','.join(map(str, DEFAULT_NUM_ENVS))})")
    p.add_argument("--steps", type=int, default=100, metavar="K",
                   help="vector steps per measurement (default 100)")
    p.add_argument("--rounds", type=int, default=3, help="interleaved rounds (median kept)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--baseline", choices=("subproc", "dummy"), default="subproc",
                   help="the single-env baselines' vec env of 2: SubprocVecEnv (default) or "
                        "DummyVecEnv (in this process)")


def _add_planner(p: argparse.ArgumentParser) -> None:
    p.add_argument("--planners", default="eudm,eudm-nocfb,mpdm,ssc,eudm+ssc",
                   help="comma-separated planners to measure")
    p.add_argument("--scenes", type=int, default=30, help="recorded scenes per vehicle count")
    p.add_argument("--seed", type=int, default=0)


def _add_ssc(p: argparse.ArgumentParser) -> None:
    p.add_argument("--env", action="append", default=[], metavar="ID",
                   help="record pairs from this env id (repeatable; default: synthetic scenes)")
    p.add_argument("--episodes", type=int, default=3, help="recorded episodes per env")
    p.add_argument("--duration", type=float, default=30.0, help="recorded episode length [s]")
    p.add_argument("--random", type=int, default=100, metavar="N",
                   help="synthetic scenes when no --env (default 100)")
    p.add_argument("--repeats", type=int, default=3, help="cold plans per pair")
    add_env_config(p)


def _add_calibration(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seeds", default="7000-7029", help="CutIn-v0 seeds: 7000-7029, 3,7,9 ...")
    p.add_argument("--noise", default=None, metavar="POS_STD,HDG_STD",
                   help="perception noise: position std [m], heading std [rad]")


def _add_quality(p: argparse.ArgumentParser) -> None:
    from ..bench.quality import DEFAULT_AGENTS, DEFAULT_ENVS

    p.add_argument("--envs", default=DEFAULT_ENVS,
                   help=f"comma-separated env ids, epsilon_gym/ optional (default {DEFAULT_ENVS})")
    p.add_argument("--agents", default=DEFAULT_AGENTS, help=f"default {DEFAULT_AGENTS}")
    p.add_argument("--episodes", type=int, default=50, help="episodes per (env, agent)")
    p.add_argument("--seed", type=int, default=1000, help="first seed (default 1000)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--planner-config", default="{}", metavar="JSON",
                   help="EudmConfig overrides for the planner agents (JSON object or file)")
    add_env_config(p)


def _add_stress(p: argparse.ArgumentParser) -> None:
    from ..bench.stress import DEFAULT_AGENTS, DEFAULT_ENV

    p.add_argument("--agents", default=DEFAULT_AGENTS, help=f"default {DEFAULT_AGENTS}")
    p.add_argument("--env", default=DEFAULT_ENV, help=f"env id (default {DEFAULT_ENV})")
    p.add_argument("--episodes", type=int, default=24, help="episodes per agent (default 24)")
    p.add_argument("--duration", type=float, default=20.0, help="episode length [s]")
    p.add_argument("--seed", type=int, default=1000, help="first seed (default 1000)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--records", metavar="DIR",
                   help="write each episode's record here (atomically); reuse those found")
    p.add_argument("--planner-config", default="{}", metavar="JSON",
                   help="EudmConfig overrides for the planner agents (JSON object or file)")
    add_env_config(p, "env config overrides over the harsh traffic (JSON object or file)")


ADDERS = {"env": _add_env, "vec": _add_vec, "planner": _add_planner, "ssc": _add_ssc,
          "calibration": _add_calibration, "quality": _add_quality, "stress": _add_stress}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``bench`` targets and their options to ``parser``."""
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = "examples:" + __doc__.split("Examples::", 1)[1]
    sub = parser.add_subparsers(dest="target", metavar="TARGET")
    sub.required = True
    for name, help_text in TARGETS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        ADDERS[name](p)
        p.add_argument("--json", metavar="PATH", help="also write the report as JSON")


def _env(args: argparse.Namespace) -> dict:
    from ..bench.env import bench_env, print_env_report

    report = bench_env(args.vehicles, args.lanes, args.frequency, args.seconds, args.seed,
                       args.rounds)
    print_env_report(report)
    return report


def _int_list(text: str, option: str) -> list[int]:
    try:
        return [int(p) for p in _comma_list(text)]
    except ValueError:
        raise ValueError(f"{option} must be comma-separated integers, got {text!r}") from None


def _vec(args: argparse.Namespace) -> dict:
    import sys

    from ..bench.vec import bench_vec, print_vec_report

    report = bench_vec(_comma_list(args.envs), _int_list(args.num_envs, "--num-envs"),
                       steps=args.steps, rounds=args.rounds, seed=args.seed,
                       baseline=args.baseline,
                       progress=lambda line: print(line, file=sys.stderr, flush=True))
    print_vec_report(report)
    return report


def _planner(args: argparse.Namespace) -> dict:
    from ..bench.planner import bench_planners, print_planner_report

    report = bench_planners(_comma_list(args.planners), scenes=args.scenes, seed=args.seed)
    print_planner_report(report)
    return report


def _ssc(args: argparse.Namespace) -> dict:
    import json

    from ..bench.ssc import bench_ssc_report, record_pairs

    overrides = env_config(args)
    if args.env:
        pairs = [p for e in args.env
                 for p in record_pairs(e, args.episodes, args.duration, env_config=overrides)]
    else:
        from ..testing import random_scenes

        pairs = random_scenes(args.random, seed=0)
    report = bench_ssc_report(pairs, repeats=args.repeats, closed_loop=bool(args.env))
    print(json.dumps(report, indent=2))
    return report


def _noise(text: str | None) -> dict | None:
    if not text:
        return None
    try:
        pos, hdg = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"--noise must be POS_STD,HDG_STD (two numbers), got {text!r}") from None
    return {"position_std": pos, "heading_std": hdg}


def _calibration(args: argparse.Namespace) -> dict:
    from ..eval.suites import parse_seeds

    seeds, noise = parse_seeds(args.seeds), _noise(args.noise)
    from ..bench.calibration import calibration_report, print_calibration_report

    report = calibration_report(seeds, noise)
    print_calibration_report(report)
    return report


def _quality(args: argparse.Namespace) -> dict:
    import time

    from ..bench.quality import bench_quality, print_table

    n = len(_comma_list(args.envs)) * len(_comma_list(args.agents)) * args.episodes
    t0 = time.perf_counter()
    table = bench_quality(_comma_list(args.envs), _comma_list(args.agents), args.episodes,
                          seed=args.seed, workers=args.workers,
                          planner_config=parse_json_config(args.planner_config,
                                                           "--planner-config") or None,
                          env_config=env_config(args) or None)
    print_table(table)
    print(f"({n} episodes in {time.perf_counter() - t0:.0f} s, {args.workers} workers)")
    return table


def _stress(args: argparse.Namespace) -> dict:
    import time

    from ..bench.stress import bench_stress, print_stress

    t0 = time.perf_counter()
    report = bench_stress(_comma_list(args.agents), args.episodes, seed=args.seed,
                          workers=args.workers, duration=args.duration, env_id=args.env,
                          env_config=env_config(args) or None,
                          planner_config=parse_json_config(args.planner_config,
                                                           "--planner-config") or None,
                          records=args.records)
    print_stress(report)
    print(f"({time.perf_counter() - t0:.0f} s, {args.workers} workers)")
    return report


RUNNERS = {"env": _env, "vec": _vec, "planner": _planner, "ssc": _ssc, "calibration": _calibration,
           "quality": _quality, "stress": _stress}


def main(args: argparse.Namespace) -> int:
    """Run ``epsilon-gym bench TARGET``; 0 on success."""
    write_report(args.json, RUNNERS[args.target](args))
    return 0
