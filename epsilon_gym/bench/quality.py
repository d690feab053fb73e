"""Driving quality of the behaviour planners: seeded episodes per (env, agent), 2 workers.

    python -m epsilon_gym.bench.quality                      # 50 episodes, seeds 1000-1049
    python -m epsilon_gym.bench.quality --episodes 10 --agents eudm,idm --envs CutIn-v0

Prints one row per (env, agent): collision rate (episodes that end in a collision), at-fault
collision rate, mean speed [m/s] (over all policy steps), lane changes per km, the share of
steps with a time-to-collision below 1.5 s, hard brakes (runs of steps below -4 m/s^2) per
km, the mean absolute jerk [m/s^3] (the env's ``info["jerk"]``, averaged over policy steps),
the median / p95 decision latency [ms] (wall clock of ``act`` on the steps that plan: an
agent such as ``eudm+ssc`` that tracks between planning cycles reports
``last_info["replanned"]``; measured inside the worker) and the compute load [ms/s] (total
``act`` wall clock per simulated second, tracking-only steps included). For agents that
report SSC diagnostics in ``last_info`` (``eudm+ssc``) also the share of planning cycles
whose SSC QP failed, whose SSC failed for any reason (corridor, QP, ...), and that drove a
fallback trajectory. Default env settings plus the agent's own ``env_config`` (merged by
``with_agent_config``, as the runners do), updated by ``--env-config`` if given. Does not
depend on ``epsilon_gym.eval``.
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
    from epsilon_gym.agents.base import planned_this_step, with_agent_config

    kwargs = {}
    if overrides and agent_name in ("eudm", "eudm-nocfb", "eudm-oracle", "mpdm", "eudm+ssc"):
        from epsilon_gym.planners.eudm import EudmConfig

        kwargs["eudm_config" if agent_name == "eudm+ssc" else "config"] = EudmConfig(**overrides)
    agent = make_agent(agent_name, **kwargs)
    env = gym.make(env_id, config=with_agent_config(agent, env_config))
    obs, info = env.reset(seed=seed)
    agent.reset(env, seed)
    speeds, lat_ms, ttc, accel, jerk, lane_changes, act_s = [], [], [], [], [], 0, 0.0
    ssc = {"cycles": 0, "qp_failed": 0, "ssc_failed": 0, "fallback": 0}
    done = False
    while not done:
        t0 = time.perf_counter()
        action = agent.act(obs, info)
        dt_act = time.perf_counter() - t0
        act_s += dt_act
        last = getattr(agent, "last_info", None) or {}
        planned = planned_this_step(agent)  # not a tracking-only step of an agent that plans less often
        if planned:
            lat_ms.append(1e3 * dt_act)
        if "ssc_failure" in last and planned:
            ssc["cycles"] += 1
            ssc["qp_failed"] += last["ssc_failure"] == "qp_failed"
            ssc["ssc_failed"] += last["ssc_failure"] is not None or last.get("ssc") is None
            ssc["fallback"] += last.get("fallback") is not None
        obs, _, term, trunc, info = env.step(action)
        speeds.append(info["speed"])
        ttc.append(info["min_ttc"])
        accel.append(info["acceleration"])
        jerk.append(info["jerk"])
        lane_changes += int(info["lane_change"])
        done = term or trunc
    events = [e for e in env.unwrapped.events if e["type"] == "collision"]
    env.close()
    return {"env": env_id, "agent": agent_name, "seed": seed, "crashed": bool(info["crashed"]),
            "at_fault": bool(events and events[0]["at_fault"]), "time": info["time"],
            "progress_m": info["progress"], "speeds": speeds, "lane_changes": lane_changes,
            "latency_ms": lat_ms, "min_ttc": ttc, "accel": accel, "jerk": jerk, "ssc": ssc,
            "act_s": act_s}


def _onsets(flags: np.ndarray) -> int:
    """Number of runs of True in a step sequence (events, whatever the policy frequency)."""
    return int(np.sum(flags[1:] & ~flags[:-1]) + (flags[0] if len(flags) else 0))


def summarize(results: list[dict]) -> dict:
    """Per "env / agent": collision_rate, at_fault_rate, mean_speed, lane_changes_per_km,
    latency_median_ms, latency_p95_ms, compute_ms_per_s, ttc_below_1_5s (fraction of policy steps whose
    time-to-collision to the leader drops below 1.5 s), hard_brakes_per_km (hard brakes:
    runs of consecutive steps ending with a deceleration beyond 4 m/s^2, counted once each so
    that agents acting at 10 Hz compare with 2 Hz ones), mean_abs_jerk, episodes, crashed_seeds; for agents with
    SSC diagnostics also qp_failure_rate, ssc_failure_rate and fallback_rate (per cycle)."""
    table: dict[str, dict] = {}
    keys = sorted({(r["env"], r["agent"]) for r in results})
    for env_id, agent in keys:
        rs = [r for r in results if r["env"] == env_id and r["agent"] == agent]
        lat = np.concatenate([r["latency_ms"] for r in rs])
        km = sum(r["progress_m"] for r in rs) / 1000.0
        cycles = sum(r["ssc"]["cycles"] for r in rs)
        row = table[f"{env_id} / {agent}"] = {
            "episodes": len(rs),
            "collision_rate": float(np.mean([r["crashed"] for r in rs])),
            "at_fault_rate": float(np.mean([r["at_fault"] for r in rs])),
            "mean_speed": float(np.mean(np.concatenate([r["speeds"] for r in rs]))),
            "lane_changes_per_km": float(sum(r["lane_changes"] for r in rs) / max(km, 1e-9)),
            "latency_median_ms": float(np.median(lat)),
            "latency_p95_ms": float(np.percentile(lat, 95)),
            "compute_ms_per_s": float(1e3 * sum(r["act_s"] for r in rs) / max(sum(r["time"] for r in rs), 1e-9)),
            "ttc_below_1_5s": float(np.mean(np.concatenate([r["min_ttc"] for r in rs]) < 1.5)),
            "hard_brakes_per_km": float(sum(_onsets(np.asarray(r["accel"]) < -4.0) for r in rs)
                                        / max(km, 1e-9)),
            "mean_abs_jerk": float(np.mean(np.concatenate([r["jerk"] for r in rs]))),
            "crashed_seeds": [r["seed"] for r in rs if r["crashed"]],
        }
        if cycles:
            for key in ("qp_failed", "ssc_failed", "fallback"):
                name = {"qp_failed": "qp_failure_rate", "ssc_failed": "ssc_failure_rate",
                        "fallback": "fallback_rate"}[key]
                row[name] = float(sum(r["ssc"][key] for r in rs) / cycles)
    return table


def print_table(table: dict) -> None:
    print(f"{'env / agent':34s} {'eps':>4s} {'collide':>8s} {'at-fault':>8s} {'speed':>7s} "
          f"{'LC/km':>6s} {'TTC<1.5':>8s} {'brk/km':>7s} {'|jerk|':>7s} {'lat med':>8s} {'lat p95':>8s} {'ms/s':>6s} "
          f"{'QP fail':>8s} {'SSC fail':>8s} {'fallbk':>8s}")
    for name, r in table.items():
        print(f"{name:34s} {r['episodes']:4d} {100 * r['collision_rate']:7.1f}% "
              f"{100 * r['at_fault_rate']:7.1f}% {r['mean_speed']:7.2f} {r['lane_changes_per_km']:6.2f} "
              f"{100 * r['ttc_below_1_5s']:7.2f}% {r['hard_brakes_per_km']:7.2f} {r['mean_abs_jerk']:7.2f} "
              f"{r['latency_median_ms']:8.1f} {r['latency_p95_ms']:8.1f} {r['compute_ms_per_s']:6.0f} "
              + " ".join(f"{100 * r[k]:7.2f}%" if k in r else f"{'-':>8s}"
                         for k in ("qp_failure_rate", "ssc_failure_rate", "fallback_rate")))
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
