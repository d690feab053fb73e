"""``epsilon-gym bench``: env throughput side by side with highway-env, and planner latency.

``bench env`` steps each env with seeded random actions (auto-reset on episode end, resets
included in the time) for ``--seconds`` of wall time and reports simulated seconds per wall
second for ``epsilon_gym/Highway-v0``, for highway-env's ``highway-v0`` configured to the same
vehicle count, lanes and simulation frequency, and for ``highway-fast-v0`` at its defaults.
``bench planner`` measures decision latency on recorded scenes (see ``planner_bench``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import gymnasium as gym


def measure_env(env_id: str, config: dict | None, seconds: float, seed: int = 0) -> dict:
    """Simulated seconds per wall-clock second of ``env_id`` under random actions."""
    import highway_env  # noqa: F401  (registers highway-env ids)

    import epsilon_gym  # noqa: F401

    env = gym.make(env_id, config=config or {})
    u = env.unwrapped
    env.action_space.seed(seed)
    env.reset(seed=seed)
    sim_time = 0.0
    steps = 0
    episode = 0
    chunk_times = []
    start = time.perf_counter()
    while time.perf_counter() - start < seconds or steps < 5:
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        chunk_times.append(time.perf_counter() - t0)
        steps += 1
        sim_time += 1.0 / u.config["policy_frequency"]
        if term or trunc:
            episode += 1
            env.reset(seed=seed + episode)
    wall = time.perf_counter() - start
    n_vehicles = len(u.road.vehicles) if env_id.startswith("highway") else int(u.traffic.n)
    env.close()
    return {
        "sim_s_per_s": sim_time / wall,
        "vehicles": n_vehicles,
        "simulation_frequency": int(u.config["simulation_frequency"]),
        "policy_frequency": float(u.config["policy_frequency"]),
        "median_step_ms": 1000 * statistics.median(chunk_times),
        "steps": steps,
        "episodes": episode + 1,
        "wall_s": wall,
    }


def bench_env(vehicles: int = 50, lanes: int = 4, frequency: int = 15, seconds: float = 20.0,
              seed: int = 0, rounds: int = 3) -> dict:
    """Measure the three envs in one run and return the JSON-ready report.

    The envs are measured in ``rounds`` interleaved rounds of ``seconds / rounds`` each, and the
    median round is kept, so background load hits all of them alike.
    """
    # vehicles_count counts the other vehicles in both packages: + the ego = `vehicles` in total
    common = {"vehicles_count": vehicles - 1, "lanes_count": lanes, "simulation_frequency": frequency,
              "policy_frequency": 1, "duration": 40}
    setups = {
        "epsilon_gym/Highway-v0": common,
        "highway-v0": common,
        "highway-fast-v0": None,
    }
    runs: dict[str, list[dict]] = {k: [] for k in setups}
    for r in range(rounds):
        for env_id, cfg in setups.items():
            runs[env_id].append(measure_env(env_id, cfg, seconds / rounds, seed + 1000 * r))
    results = {}
    for env_id, rs in runs.items():
        rs = sorted(rs, key=lambda x: x["sim_s_per_s"])
        results[env_id] = dict(rs[len(rs) // 2], rounds=[x["sim_s_per_s"] for x in runs[env_id]])
    ours = results["epsilon_gym/Highway-v0"]["sim_s_per_s"]
    return {
        "envs": results,
        "ratio_vs_highway_v0": ours / results["highway-v0"]["sim_s_per_s"],
        "ratio_vs_highway_fast_v0": ours / results["highway-fast-v0"]["sim_s_per_s"],
    }


def _print_env(report: dict) -> None:
    print(f"{'env':28s} {'vehicles':>8s} {'sim Hz':>6s} {'sim s / s':>10s} {'median step ms':>15s}")
    for env_id, r in report["envs"].items():
        print(f"{env_id:28s} {r['vehicles']:8d} {r['simulation_frequency']:6d} "
              f"{r['sim_s_per_s']:10.2f} {r['median_step_ms']:15.2f}")
    print(f"ratio vs highway-v0:      {report['ratio_vs_highway_v0']:.1f}x")
    print(f"ratio vs highway-fast-v0: {report['ratio_vs_highway_fast_v0']:.1f}x")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="target", metavar="TARGET")
    sub.required = True
    p = sub.add_parser("env", help="env throughput vs highway-env (simulated s per wall s)")
    p.add_argument("--vehicles", type=int, default=50, help="total vehicles incl. the ego (default 50)")
    p.add_argument("--lanes", type=int, default=4)
    p.add_argument("--frequency", type=int, default=15, help="simulation frequency [Hz]")
    p.add_argument("--seconds", type=float, default=20.0, help="wall seconds per env (default 20)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rounds", type=int, default=3, help="interleaved rounds (median kept)")
    p.add_argument("--json", metavar="PATH", help="write the report as JSON")
    q = sub.add_parser("planner", help="planner decision latency on recorded scenes")
    q.add_argument("--planners", default="eudm,eudm-nocfb,mpdm,ssc,eudm+ssc",
                   help="comma-separated planners to measure")
    q.add_argument("--scenes", type=int, default=30, help="recorded scenes per vehicle count")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--json", metavar="PATH", help="write the report as JSON")


def _write_json(path: str, report: dict) -> None:
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump(report, f, indent=2, default=float)
    os.replace(tmp, path)


def main(args: argparse.Namespace) -> int:
    if args.target == "env":
        if args.vehicles < 2 or args.lanes < 2 or args.frequency < 1 or args.seconds <= 0 or args.rounds < 1:
            raise ValueError("--vehicles >= 2, --lanes >= 2, --frequency >= 1, --seconds > 0 and --rounds >= 1 are required")
        report = bench_env(args.vehicles, args.lanes, args.frequency, args.seconds, args.seed, args.rounds)
        _print_env(report)
    else:
        from .planner import bench_planners, print_planner_report

        report = bench_planners([p.strip() for p in args.planners.split(",") if p.strip()],
                                scenes=args.scenes, seed=args.seed)
        print_planner_report(report)
    if args.json:
        _write_json(args.json, report)
        print(f"wrote {args.json}")
    return 0
