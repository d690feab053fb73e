"""Driving quality of the behaviour planners: seeded episodes per (env, agent), 2 workers.

    python benchmarks/eudm_quality.py                      # 50 episodes, seeds 1000-1049
    python benchmarks/eudm_quality.py --episodes 10 --agents eudm,idm --envs CutIn-v0

Prints one row per (env, agent): collision rate (episodes that end in a collision), at-fault
collision rate, mean speed [m/s] (over all policy steps), lane changes per km, and the median /
p95 decision latency [ms] (wall clock of ``act``, measured inside the worker), the share of
steps with a time-to-collision below 1.5 s and hard brakes (< -4 m/s^2) per km. Default env
settings unless ``--env-config`` is given. Does not depend on ``epsilon_gym.eval``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

DEFAULT_ENVS = "Highway-v0,CutIn-v0"
DEFAULT_AGENTS = "eudm,eudm-nocfb,mpdm,idm"


def run_episode(task: tuple) -> dict:
    """One episode of ``agent`` on ``env_id`` with ``seed`` (and optional ``EudmConfig``
    overrides for the planner agents); returns its metrics."""
    env_id, agent_name, seed, overrides = task[:4]
    env_config = task[4] if len(task) > 4 else None
    import gymnasium as gym

    import epsilon_gym  # noqa: F401
    from epsilon_gym.agents import make_agent

    env = gym.make(env_id, config=env_config or {})
    kwargs = {}
    if overrides and agent_name in ("eudm", "eudm-nocfb", "eudm-oracle", "mpdm"):
        from epsilon_gym.planners.eudm import EudmConfig

        kwargs["config"] = EudmConfig(**overrides)
    agent = make_agent(agent_name, **kwargs)
    obs, info = env.reset(seed=seed)
    agent.reset(env, seed)
    speeds, lat_ms, ttc, accel, lane_changes = [], [], [], [], 0
    done = False
    while not done:
        t0 = time.perf_counter()
        action = agent.act(obs, info)
        lat_ms.append(1e3 * (time.perf_counter() - t0))
        obs, _, term, trunc, info = env.step(action)
        speeds.append(info["speed"])
        ttc.append(info["min_ttc"])
        accel.append(info["acceleration"])
        lane_changes += int(info["lane_change"])
        done = term or trunc
    events = [e for e in env.unwrapped.events if e["type"] == "collision"]
    env.close()
    return {"env": env_id, "agent": agent_name, "seed": seed, "crashed": bool(info["crashed"]),
            "at_fault": bool(events and events[0]["at_fault"]), "time": info["time"],
            "progress_m": info["progress"], "speeds": speeds, "lane_changes": lane_changes,
            "latency_ms": lat_ms, "min_ttc": ttc, "accel": accel}


def summarize(results: list[dict]) -> dict:
    """Per "env / agent": collision_rate, at_fault_rate, mean_speed, lane_changes_per_km,
    latency_median_ms, latency_p95_ms, ttc_below_1_5s (fraction of policy steps whose
    time-to-collision to the leader drops below 1.5 s), hard_brakes_per_km (steps ending
    with a deceleration beyond 4 m/s^2), episodes, crashed_seeds."""
    table: dict[str, dict] = {}
    keys = sorted({(r["env"], r["agent"]) for r in results})
    for env_id, agent in keys:
        rs = [r for r in results if r["env"] == env_id and r["agent"] == agent]
        lat = np.concatenate([r["latency_ms"] for r in rs])
        km = sum(r["progress_m"] for r in rs) / 1000.0
        table[f"{env_id} / {agent}"] = {
            "episodes": len(rs),
            "collision_rate": float(np.mean([r["crashed"] for r in rs])),
            "at_fault_rate": float(np.mean([r["at_fault"] for r in rs])),
            "mean_speed": float(np.mean(np.concatenate([r["speeds"] for r in rs]))),
            "lane_changes_per_km": float(sum(r["lane_changes"] for r in rs) / max(km, 1e-9)),
            "latency_median_ms": float(np.median(lat)),
            "latency_p95_ms": float(np.percentile(lat, 95)),
            "ttc_below_1_5s": float(np.mean(np.concatenate([r["min_ttc"] for r in rs]) < 1.5)),
            "hard_brakes_per_km": float(sum(int(np.sum(np.asarray(r["accel"]) < -4.0)) for r in rs)
                                        / max(km, 1e-9)),
            "crashed_seeds": [r["seed"] for r in rs if r["crashed"]],
        }
    return table


def print_table(table: dict) -> None:
    print(f"{'env / agent':34s} {'eps':>4s} {'collide':>8s} {'at-fault':>8s} {'speed':>7s} "
          f"{'LC/km':>6s} {'TTC<1.5':>8s} {'brk/km':>7s} {'lat med':>8s} {'lat p95':>8s}")
    for name, r in table.items():
        print(f"{name:34s} {r['episodes']:4d} {100 * r['collision_rate']:7.1f}% "
              f"{100 * r['at_fault_rate']:7.1f}% {r['mean_speed']:7.2f} {r['lane_changes_per_km']:6.2f} "
              f"{100 * r['ttc_below_1_5s']:7.2f}% {r['hard_brakes_per_km']:7.2f} "
              f"{r['latency_median_ms']:8.1f} {r['latency_p95_ms']:8.1f}")
    for name, r in table.items():
        if r["crashed_seeds"]:
            print(f"  {name}: collisions at seeds {r['crashed_seeds']}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", default=DEFAULT_ENVS, help="comma-separated env ids (epsilon_gym/ optional)")
    ap.add_argument("--agents", default=DEFAULT_AGENTS)
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--seed", type=int, default=1000, help="first seed")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", metavar="PATH", help="also write the table as JSON")
    ap.add_argument("--config", default="", help="JSON dict of EudmConfig overrides (experiments)")
    ap.add_argument("--env-config", default="", help="JSON dict of env config overrides (experiments)")
    args = ap.parse_args(argv)
    overrides = json.loads(args.config) if args.config else None
    env_config = json.loads(args.env_config) if args.env_config else None
    envs = [e if "/" in e else f"epsilon_gym/{e}" for e in args.envs.split(",") if e]
    agents = [a for a in args.agents.split(",") if a]
    tasks = [(e, a, s, overrides, env_config) for e in envs for a in agents for s in range(args.seed, args.seed + args.episodes)]
    t0 = time.perf_counter()
    if args.workers > 1:
        with mp.get_context("spawn").Pool(args.workers) as pool:
            results = pool.map(run_episode, tasks, chunksize=1)
    else:
        results = [run_episode(t) for t in tasks]
    table = summarize(results)
    print_table(table)
    print(f"({len(tasks)} episodes in {time.perf_counter() - t0:.0f} s, {args.workers} workers)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(table, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
