"""Driving quality of the behaviour planners: seeded episodes per (env, agent) in worker
processes, one row of safety, comfort and latency metrics each (``epsilon-gym bench quality``;
the metrics are defined in docs/design/benchmarks.md). Does not depend on ``epsilon_gym.eval``."""

from __future__ import annotations

import multiprocessing as mp
import os
from dataclasses import dataclass

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

DEFAULT_ENVS = "Highway-v0,CutIn-v0"
DEFAULT_AGENTS = "eudm,eudm-nocfb,mpdm,idm"
PLANNER_AGENTS = ("eudm", "eudm-nocfb", "eudm-oracle", "mpdm", "eudm+ssc")  # take an EudmConfig


@dataclass(frozen=True)
class QualityTask:
    """One episode to run: ``planner_config`` are ``EudmConfig`` overrides (planner agents
    only), ``env_config`` env config overrides (over the agent's own ``env_config``)."""

    env_id: str
    agent: str
    seed: int
    planner_config: dict | None = None
    env_config: dict | None = None


def _make_agent(task: QualityTask):
    from ..agents import make_agent

    kwargs = {}
    if task.planner_config and task.agent in PLANNER_AGENTS:
        from ..planners.eudm import EudmConfig

        key = "eudm_config" if task.agent == "eudm+ssc" else "config"
        kwargs[key] = EudmConfig.from_dict(task.planner_config)
    return make_agent(task.agent, **kwargs)


def quality_episode(task: QualityTask) -> dict:
    """Run one episode of ``task``; its per-step series and counts (see ``summarize``)."""
    from ..agents.base import with_agent_config
    from ..agents.episode import Step, make_env, run_episode
    from ..planners.epsilon import EpsilonInfo

    agent = _make_agent(task)
    env = make_env(task.env_id, with_agent_config(agent, task.env_config))
    speeds, lat_ms, ttc, accel, jerk = [], [], [], [], []
    ssc = {"cycles": 0, "qp_failed": 0, "ssc_failed": 0, "fallback": 0}
    decisions = {"cycles": 0, "fallback": 0, "budget_flagged": 0}
    lane_changes = 0

    def on_step(step: Step) -> None:
        nonlocal lane_changes
        last = getattr(agent, "last_info", None)
        if step.planned:  # not a tracking-only step of an agent that plans less often
            lat_ms.append(1e3 * step.act_s)
            _count_decision(decisions, last)
            if isinstance(last, EpsilonInfo):
                ssc["cycles"] += 1
                ssc["qp_failed"] += last.ssc_failure == "qp_failed"
                ssc["ssc_failed"] += last.ssc_failure is not None or last.ssc is None
                ssc["fallback"] += last.fallback is not None
        info = step.info
        speeds.append(info["speed"])
        ttc.append(info["min_ttc"])
        accel.append(info["acceleration"])
        jerk.append(info["jerk"])
        lane_changes += int(info["lane_change"])

    try:
        ep = run_episode(env, agent, task.seed, on_step=on_step)
        events = [e for e in env.unwrapped.events if e["type"] == "collision"]
    finally:
        env.close()
    info = ep.info
    return {"env": task.env_id, "agent": task.agent, "seed": task.seed,
            "crashed": bool(info["crashed"]), "at_fault": bool(events and events[0]["at_fault"]),
            "time": info["time"], "progress_m": info["progress"], "speeds": speeds,
            "lane_changes": lane_changes, "latency_ms": lat_ms, "min_ttc": ttc, "accel": accel,
            "jerk": jerk, "ssc": ssc, "decisions": decisions, "act_s": ep.act_s}


def _count_decision(counts: dict, last) -> None:
    """Count one planning cycle of a planner agent in ``counts``: ``fallback`` when the cycle
    was degraded (``EpsilonInfo.fallback`` for eudm+ssc, ``Decision.fallback`` otherwise),
    ``budget_flagged`` when the behaviour decision was cut short by its time budget."""
    from ..agents.eudm_agents import PlannerStep
    from ..planners.epsilon import EpsilonInfo
    from ..planners.eudm.planner import BUDGET_EMERGENCY, BUDGET_SCENARIOS

    if isinstance(last, EpsilonInfo):
        decision, fallback = last.decision, last.fallback
    elif isinstance(last, PlannerStep):
        decision, fallback = last.decision, last.decision.fallback
    else:
        return
    note = (decision.fallback if decision is not None else None) or ""
    counts["cycles"] += 1
    counts["fallback"] += fallback is not None
    counts["budget_flagged"] += BUDGET_SCENARIOS in note or BUDGET_EMERGENCY in note


def _onsets(flags: np.ndarray) -> int:
    """Number of runs of True in a step sequence (events, whatever the policy frequency)."""
    return int(np.sum(flags[1:] & ~flags[:-1]) + (flags[0] if len(flags) else 0))


def summarize(results: list[dict]) -> dict:
    """Per "env / agent": collision_rate, at_fault_rate, mean_speed, lane_changes_per_km,
    latency_median_ms, latency_p95_ms, compute_ms_per_s, ttc_below_1_5s, hard_brakes_per_km,
    mean_abs_jerk, episodes, crashed_seeds; for agents with SSC diagnostics also
    qp_failure_rate, ssc_failure_rate and fallback_rate (per planning cycle)."""
    table: dict[str, dict] = {}
    for env_id, agent in sorted({(r["env"], r["agent"]) for r in results}):
        rs = [r for r in results if r["env"] == env_id and r["agent"] == agent]
        table[f"{env_id} / {agent}"] = _row(rs)
    return table


def _row(rs: list[dict]) -> dict:
    lat = np.concatenate([r["latency_ms"] for r in rs])
    km = max(sum(r["progress_m"] for r in rs) / 1000.0, 1e-9)
    sim_s = max(sum(r["time"] for r in rs), 1e-9)
    row = {
        "episodes": len(rs),
        "collision_rate": float(np.mean([r["crashed"] for r in rs])),
        "at_fault_rate": float(np.mean([r["at_fault"] for r in rs])),
        "mean_speed": float(np.mean(np.concatenate([r["speeds"] for r in rs]))),
        "lane_changes_per_km": float(sum(r["lane_changes"] for r in rs) / km),
        "latency_median_ms": float(np.median(lat)),
        "latency_p95_ms": float(np.percentile(lat, 95)),
        "compute_ms_per_s": float(1e3 * sum(r["act_s"] for r in rs) / sim_s),
        "ttc_below_1_5s": float(np.mean(np.concatenate([r["min_ttc"] for r in rs]) < 1.5)),
        "hard_brakes_per_km": float(sum(_onsets(np.asarray(r["accel"]) < -4.0) for r in rs) / km),
        "mean_abs_jerk": float(np.mean(np.concatenate([r["jerk"] for r in rs]))),
        "crashed_seeds": [r["seed"] for r in rs if r["crashed"]],
    }
    cycles = sum(r["ssc"]["cycles"] for r in rs)
    if cycles:
        for key, name in SSC_RATES.items():
            row[name] = float(sum(r["ssc"][key] for r in rs) / cycles)
    return row


SSC_RATES = {"qp_failed": "qp_failure_rate", "ssc_failed": "ssc_failure_rate",
             "fallback": "fallback_rate"}


def print_table(table: dict) -> None:
    """The ``summarize`` table, then the seeds of the collisions."""
    print(f"{'env / agent':34s} {'eps':>4s} {'collide':>8s} {'at-fault':>8s} {'speed':>7s} "
          f"{'LC/km':>6s} {'TTC<1.5':>8s} {'brk/km':>7s} {'|jerk|':>7s} {'lat med':>8s} "
          f"{'lat p95':>8s} {'ms/s':>6s} {'QP fail':>8s} {'SSC fail':>8s} {'fallbk':>8s}")
    for name, r in table.items():
        rates = " ".join(f"{100 * r[k]:7.2f}%" if k in r else f"{'-':>8s}"
                         for k in SSC_RATES.values())
        print(f"{name:34s} {r['episodes']:4d} {100 * r['collision_rate']:7.1f}% "
              f"{100 * r['at_fault_rate']:7.1f}% {r['mean_speed']:7.2f} "
              f"{r['lane_changes_per_km']:6.2f} {100 * r['ttc_below_1_5s']:7.2f}% "
              f"{r['hard_brakes_per_km']:7.2f} {r['mean_abs_jerk']:7.2f} "
              f"{r['latency_median_ms']:8.1f} {r['latency_p95_ms']:8.1f} "
              f"{r['compute_ms_per_s']:6.0f} {rates}")
    for name, r in table.items():
        if r["crashed_seeds"]:
            print(f"  {name}: collisions at seeds {r['crashed_seeds']}")


def bench_quality(envs: list[str], agents: list[str], episodes: int, seed: int = 1000,
                  workers: int = 2, planner_config: dict | None = None,
                  env_config: dict | None = None) -> dict:
    """``summarize`` of ``episodes`` episodes (seeds ``seed`` ...) per (env, agent), run in
    ``workers`` spawned processes; env ids may leave out ``epsilon_gym/``."""
    if episodes < 1 or workers < 1:
        raise ValueError(f"--episodes and --workers must be >= 1; got {episodes}, {workers}")
    if planner_config:
        from ..planners.eudm import EudmConfig

        EudmConfig.from_dict(planner_config)  # ValueError naming an unknown section or key
    env_ids = [e if "/" in e else f"epsilon_gym/{e}" for e in envs]
    tasks = [QualityTask(e, a, s, planner_config, env_config)
             for e in env_ids for a in agents for s in range(seed, seed + episodes)]
    if workers > 1:
        with mp.get_context("spawn").Pool(workers) as pool:
            results = pool.map(quality_episode, tasks, chunksize=1)
    else:
        results = [quality_episode(t) for t in tasks]
    return summarize(results)
