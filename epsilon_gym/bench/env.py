"""Env throughput side by side with highway-env: simulated seconds per wall-clock second under
seeded random actions, resets included (``epsilon-gym bench env``; docs/design/benchmarks.md)."""

from __future__ import annotations

import statistics
import time

from ..agents.episode import Step, make_env, run_episode
from ..agents.scripted import RandomAgent

MIN_STEPS = 5  # every measurement times at least this many env steps


def measure_env(env_id: str, config: dict | None, seconds: float, seed: int = 0) -> dict:
    """Simulated seconds per wall-clock second of ``env_id`` under random actions, resets and
    action sampling included: episodes with seeds ``seed``, ``seed + 1``, ... for ``seconds``
    [s] of wall time (and at least ``MIN_STEPS`` steps). ``median_step_ms``: ``env.step`` only."""
    import highway_env  # noqa: F401  (registers highway-env ids)

    env = make_env(env_id, config)
    u = env.unwrapped
    step_times: list[float] = []
    sim_time, episodes = 0.0, 0

    def on_step(step: Step) -> bool:
        nonlocal sim_time
        step_times.append(step.step_s)
        sim_time += 1.0 / u.config["policy_frequency"]
        return time.perf_counter() - start >= seconds and len(step_times) >= MIN_STEPS

    start = time.perf_counter()
    try:
        stopped = False
        while not stopped:
            stopped = run_episode(env, RandomAgent(), seed + episodes, on_step=on_step).stopped
            episodes += 1
        wall = time.perf_counter() - start
        n_vehicles = len(u.road.vehicles) if env_id.startswith("highway") else int(u.traffic.n)
    finally:
        env.close()
    return {
        "sim_s_per_s": sim_time / wall,
        "vehicles": n_vehicles,
        "simulation_frequency": int(u.config["simulation_frequency"]),
        "policy_frequency": float(u.config["policy_frequency"]),
        "median_step_ms": 1000 * statistics.median(step_times),
        "steps": len(step_times),
        "episodes": episodes,
        "wall_s": wall,
    }


def bench_env(vehicles: int = 50, lanes: int = 4, frequency: int = 15, seconds: float = 20.0,
              seed: int = 0, rounds: int = 3) -> dict:
    """``measure_env`` of ``epsilon_gym/Highway-v0``, ``highway-v0`` (same vehicles, lanes and
    simulation frequency) and ``highway-fast-v0`` (defaults) in ``rounds`` interleaved rounds of
    ``seconds / rounds`` each, keeping the median round; the JSON-ready report."""
    if vehicles < 2 or lanes < 2 or frequency < 1 or seconds <= 0 or rounds < 1:
        raise ValueError("bench env needs vehicles >= 2, lanes >= 2, frequency >= 1, "
                         f"seconds > 0 and rounds >= 1; got {vehicles=}, {lanes=}, "
                         f"{frequency=}, {seconds=}, {rounds=}")
    # vehicles_count counts the other vehicles in both packages: + the ego = `vehicles` in total
    common = {"vehicles_count": vehicles - 1, "lanes_count": lanes,
              "simulation_frequency": frequency, "policy_frequency": 1, "duration": 40}
    setups = {"epsilon_gym/Highway-v0": common, "highway-v0": common, "highway-fast-v0": None}
    runs: dict[str, list[dict]] = {k: [] for k in setups}
    for r in range(rounds):
        for env_id, cfg in setups.items():
            runs[env_id].append(measure_env(env_id, cfg, seconds / rounds, seed + 1000 * r))
    results = {}
    for env_id, rs in runs.items():
        ranked = sorted(rs, key=lambda x: x["sim_s_per_s"])
        results[env_id] = dict(ranked[len(ranked) // 2], rounds=[x["sim_s_per_s"] for x in rs])
    ours = results["epsilon_gym/Highway-v0"]["sim_s_per_s"]
    return {
        "envs": results,
        "ratio_vs_highway_v0": ours / results["highway-v0"]["sim_s_per_s"],
        "ratio_vs_highway_fast_v0": ours / results["highway-fast-v0"]["sim_s_per_s"],
    }


def print_env_report(report: dict) -> None:
    """The ``bench_env`` report as a table."""
    print(f"{'env':28s} {'vehicles':>8s} {'sim Hz':>6s} {'sim s / s':>10s} {'median step ms':>15s}")
    for env_id, r in report["envs"].items():
        print(f"{env_id:28s} {r['vehicles']:8d} {r['simulation_frequency']:6d} "
              f"{r['sim_s_per_s']:10.2f} {r['median_step_ms']:15.2f}")
    print(f"ratio vs highway-v0:      {report['ratio_vs_highway_v0']:.1f}x")
    print(f"ratio vs highway-fast-v0: {report['ratio_vs_highway_fast_v0']:.1f}x")
