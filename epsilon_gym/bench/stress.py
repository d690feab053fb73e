"""Harsh-traffic stress run of the planner agents (``epsilon-gym bench stress``): dense,
two-lane, noisy Highway-v0 episodes through ``bench.quality``'s episode runner; an episode that
raises is counted, not fatal. Per agent: exceptions, collisions, fallback rate per planning
cycle, decision-time tail against the decision budget. Each episode's record is written
atomically to a folder, so an interrupted run resumes where it stopped."""

from __future__ import annotations

import json
import multiprocessing as mp
import traceback
from pathlib import Path

import numpy as np

from .quality import QualityTask, quality_episode

DEFAULT_AGENTS = "eudm,eudm+ssc"
DEFAULT_ENV = "epsilon_gym/Highway-v0"
HARSH_ENV_CONFIG = {"vehicles_density": 2.5, "vehicles_count": 80, "lanes_count": 2,
                    "perception_noise": {"position_std": 1.0, "speed_std": 1.0,
                                         "heading_std": 0.1}}


def stress_episode(task: QualityTask) -> dict:
    """One episode of ``task`` as a stress record: ``exception`` (the traceback, None when the
    episode ended normally), crashed, at_fault, time [s], cycles, fallback, budget_flagged
    (planning cycles) and ``latency_ms`` (wall time of each planning call)."""
    record = {"env": task.env_id, "agent": task.agent, "seed": task.seed, "exception": None,
              "task": _task_key(task)}
    try:
        r = quality_episode(task)
    except Exception:  # counted per agent; the run goes on
        return {**record, "exception": traceback.format_exc()}
    return {**record, "crashed": r["crashed"], "at_fault": r["at_fault"], "time": r["time"],
            **r["decisions"], "latency_ms": r["latency_ms"]}


def _task_key(task: QualityTask) -> dict:
    """What must match for a stored record to stand for ``task`` on resume."""
    return {"env": task.env_id, "agent": task.agent, "seed": task.seed,
            "env_config": task.env_config or {}, "planner_config": task.planner_config or {}}


def _record_path(folder: Path, task: QualityTask) -> Path:
    name = "".join(c if c.isalnum() or c in "-_" else "_" for c in task.agent)
    return folder / f"{name}-{task.seed}.json"


def _stored(folder: Path | None, task: QualityTask) -> dict | None:
    """The record of ``task`` stored in ``folder`` (None if absent or unreadable);
    ``ValueError`` when a record there was made with other settings."""
    if folder is None:
        return None
    path = _record_path(folder, task)
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if record.get("task") != _task_key(task):
        raise ValueError(f"--records {folder}: {path.name} was made with other settings "
                         f"({record.get('task')}); use another folder or the same settings")
    return record


def _check_agents(agents: list[str]) -> None:
    """``ValueError`` naming the agents that are not registered (an episode could only raise)."""
    from ..agents import available_agents

    known = set(available_agents())
    unknown = [a for a in agents if a not in known and not a.startswith("sb3:")]
    if not agents or unknown:
        raise ValueError(f"--agents: unknown agent(s) {unknown or agents}; available: "
                         f"{', '.join(sorted(known))}")


def _check_env(env_id: str, config: dict, seed: int) -> None:
    """Build and reset the env once, so that a config it refuses (its ``ValueError``) stops
    the run instead of counting as an exception in every episode."""
    from ..agents.episode import make_env

    env = make_env(env_id, config)
    try:
        env.reset(seed=seed)
    finally:
        env.close()


def budget_ms(planner_config: dict | None) -> float | None:
    """The behaviour decision budget [ms] under ``planner_config`` (None: unlimited)."""
    from ..planners.eudm import EudmConfig

    budget = EudmConfig.from_dict(planner_config or {}).budget.decision_s
    return None if budget is None else 1e3 * budget


def summarize_stress(records: list[dict], budget: float | None) -> dict:
    """Per agent: episodes, exceptions, first_exception (seed and traceback), collisions,
    at_fault, cycles, fallback_rate (per planning cycle), budget_flagged, decision_p99_ms,
    decision_max_ms (wall time of the planning calls), over_budget (calls longer than
    ``budget`` [ms]), crashed_seeds."""
    table: dict[str, dict] = {}
    for agent in sorted({r["agent"] for r in records}):
        rs = sorted((r for r in records if r["agent"] == agent), key=lambda r: r["seed"])
        failed = [r for r in rs if r["exception"] is not None]
        done = [r for r in rs if r["exception"] is None]
        lat = np.concatenate([np.asarray(r["latency_ms"], float) for r in done] or [[]])
        cycles = sum(r["cycles"] for r in done)
        table[agent] = {
            "episodes": len(rs),
            "exceptions": len(failed),
            "first_exception": ({"seed": failed[0]["seed"], "traceback": failed[0]["exception"]}
                                if failed else None),
            "collisions": sum(bool(r["crashed"]) for r in done),
            "at_fault": sum(bool(r["at_fault"]) for r in done),
            "cycles": cycles,
            "fallback_rate": sum(r["fallback"] for r in done) / cycles if cycles else None,
            "budget_flagged": sum(r["budget_flagged"] for r in done),
            "decision_p99_ms": float(np.percentile(lat, 99)) if lat.size else None,
            "decision_max_ms": float(lat.max()) if lat.size else None,
            "over_budget": int(np.sum(lat > budget)) if budget is not None else 0,
            "crashed_seeds": [r["seed"] for r in done if r["crashed"]],
        }
    return table


def bench_stress(agents: list[str], episodes: int, seed: int = 1000, workers: int = 2,
                 duration: float = 20.0, env_id: str = DEFAULT_ENV,
                 env_config: dict | None = None, planner_config: dict | None = None,
                 records: str | Path | None = None) -> dict:
    """``{"budget_ms", "env_config", "agents": summarize_stress(...)}`` of ``episodes``
    episodes (seeds ``seed`` ...) of ``duration`` [s] per agent on ``HARSH_ENV_CONFIG`` updated
    by ``env_config``, in ``workers`` spawned processes; with ``records`` (a folder) each
    episode's record is written there atomically and records already there are reused."""
    from ..atomic import writable_dir, write_json

    if episodes < 1 or workers < 1:
        raise ValueError(f"--episodes and --workers must be >= 1; got {episodes}, {workers}")
    if not duration > 0:
        raise ValueError(f"--duration must be > 0 s, got {duration}")
    budget = budget_ms(planner_config)  # ValueError naming an unknown planner config key
    _check_agents(agents)
    config = {**HARSH_ENV_CONFIG, "duration": float(duration), **(env_config or {})}
    env_id = env_id if "/" in env_id else f"epsilon_gym/{env_id}"
    _check_env(env_id, config, seed)
    folder = writable_dir(records, "--records") if records is not None else None
    tasks = [QualityTask(env_id, a, s, planner_config or None, config)
             for a in agents for s in range(seed, seed + episodes)]
    stored = [_stored(folder, t) for t in tasks]
    todo = [t for t, r in zip(tasks, stored, strict=True) if r is None]
    results = [r for r in stored if r is not None]

    def keep(task: QualityTask, record: dict) -> None:
        if folder is not None:
            write_json(_record_path(folder, task), record)
        results.append(record)

    if workers > 1 and len(todo) > 1:
        with mp.get_context("spawn").Pool(min(workers, len(todo))) as pool:
            for task, record in zip(todo, pool.imap(stress_episode, todo, chunksize=1),
                                    strict=True):
                keep(task, record)
    else:
        for task in todo:
            keep(task, stress_episode(task))
    budget = budget_ms(planner_config)
    return {"env": env_id, "env_config": config, "budget_ms": budget,
            "reused_records": len(tasks) - len(todo),
            "agents": summarize_stress(results, budget)}


def print_stress(report: dict) -> None:
    """The ``bench_stress`` table, the collision seeds and each agent's first traceback."""
    def fmt(value, spec: str) -> str:
        return f"{'-':>{spec.split('.')[0]}s}" if value is None else format(value, spec)

    print(f"{'agent':10s} {'eps':>4s} {'exc':>4s} {'collide':>8s} {'at-fault':>8s} "
          f"{'cycles':>7s} {'fallbk':>7s} {'p99 ms':>8s} {'max ms':>8s} {'>budget':>8s} "
          f"{'flagged':>8s}")
    for agent, r in report["agents"].items():
        rate = None if r["fallback_rate"] is None else 100 * r["fallback_rate"]
        print(f"{agent:10s} {r['episodes']:4d} {r['exceptions']:4d} {r['collisions']:8d} "
              f"{r['at_fault']:8d} {r['cycles']:7d} {fmt(rate, '6.1f')}% "
              f"{fmt(r['decision_p99_ms'], '8.0f')} {fmt(r['decision_max_ms'], '8.0f')} "
              f"{r['over_budget']:8d} {r['budget_flagged']:8d}")
    print(f"(decision budget {report['budget_ms']} ms; {report['reused_records']} episode "
          "records reused)")
    for agent, r in report["agents"].items():
        if r["crashed_seeds"]:
            print(f"  {agent}: collisions at seeds {r['crashed_seeds']}")
        if r["first_exception"]:
            print(f"  {agent}: first exception (seed {r['first_exception']['seed']}):\n"
                  f"{r['first_exception']['traceback']}")
