"""Decision latency of the behaviour planners (and SSC, EUDM + SSC) on scenes recorded from
``epsilon_gym/Highway-v0`` (``epsilon-gym bench planner``; see docs/design/benchmarks.md)."""

from __future__ import annotations

import os
import time
from dataclasses import replace

import numpy as np

from ..agents.episode import Step, make_env, run_episode

PLANNER_NAMES = ("eudm", "eudm-nocfb", "mpdm")  # behaviour planners made by ``make_planner``
BENCH_NAMES = PLANNER_NAMES + ("ssc", "eudm+ssc")
SCENE_CONFIGS = {
    10: {},
    30: {"vehicles_count": 80, "vehicles_density": 1.5, "sensor_range": 200.0},
}


def trim_scene(scene, n: int):
    """The scene with only its n nearest perceived vehicles (scene order kept)."""
    d = np.hypot(scene.x - scene.ego.x, scene.y - scene.ego.y)
    keep = np.sort(np.argsort(d, kind="stable")[:n])
    return replace(scene, ids=scene.ids[keep], x=scene.x[keep], y=scene.y[keep],
                   heading=scene.heading[keep], speed=scene.speed[keep],
                   length=scene.length[keep], width=scene.width[keep])


def record_scenes(n_vehicles: int, count: int, seed: int, max_episodes: int = 100,
                  every: int = 6, per_episode: int = 6) -> list[list]:
    """Episodes (lists, in time order) of scenes with exactly ``n_vehicles`` perceived
    vehicles, ``count`` scenes in all: every ``every``-th policy step (from step 2), at most
    ``per_episode`` per episode, so that the scenes cover many lanes and traffic situations."""
    from ..agents import make_agent

    env = make_env("epsilon_gym/Highway-v0", dict(SCENE_CONFIGS.get(n_vehicles, {})))
    agent = make_agent("idm")
    episodes: list[list] = []
    total = 0
    try:
        for ep in range(max_episodes):
            scenes: list = []

            def on_step(step: Step, scenes: list = scenes, before: int = total) -> bool:
                k = step.index + 1  # policy steps taken: the scene the next action sees
                if step.terminated or step.truncated:
                    return False
                scene = env.unwrapped.perceive()
                if k >= 2 and (k - 2) % every == 0 and scene.n >= n_vehicles:
                    scenes.append(trim_scene(scene, n_vehicles))
                return before + len(scenes) >= count or len(scenes) >= per_episode

            run_episode(env, agent, seed + ep, on_step=on_step)
            if scenes:
                episodes.append(scenes)
                total += len(scenes)
            if total >= count:
                break
    finally:
        env.close()
    if total == 0:
        raise RuntimeError(f"no scene with {n_vehicles} perceived vehicles was recorded")
    return episodes


def make_planner(name: str):
    """A fresh planner object for a bench name."""
    if name == "eudm":
        from ..planners.eudm import EudmPlanner

        return EudmPlanner(use_cfb=True)
    if name == "eudm-nocfb":
        from ..planners.eudm import EudmPlanner

        return EudmPlanner(use_cfb=False)
    if name == "mpdm":
        from ..planners.mpdm import MpdmPlanner

        return MpdmPlanner()
    raise ValueError(f"unknown planner {name!r}; choose from {list(PLANNER_NAMES)}")


def _latency_stats(wall: list[float], cpu: list[float], rollouts: list[int]) -> dict:
    """Median / p95 wall clock [ms], median CPU time [ms] and rollouts of timed ``plan`` calls."""
    ms = 1e3 * np.asarray(wall)
    return {"median_ms": float(np.median(ms)), "p95_ms": float(np.percentile(ms, 95)),
            "rollouts": int(np.median(rollouts)), "cpu_median_ms": float(1e3 * np.median(cpu)),
            "scenes": len(ms)}


def time_planner(name: str, episodes: list[list]) -> tuple[dict, list]:
    """Latency stats of ``name`` over the episodes' scenes, and the (scene, decision) pairs."""
    wall, cpu, rollouts, pairs = [], [], [], []
    warm = make_planner(name)
    warm.plan(episodes[0][0])  # first call pays imports and allocations
    for scenes in episodes:
        planner = make_planner(name)
        for scene in scenes:
            t0, c0 = time.perf_counter(), time.process_time()
            d = planner.plan(scene)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            rollouts.append(d.rollouts)
            pairs.append((scene, d))
    return _latency_stats(wall, cpu, rollouts), pairs


def time_eudm_ssc(episodes: list[list]) -> dict:
    """Latency of one full expert cycle per scene: EUDM decision then SSC trajectory."""
    from ..planners.eudm import EudmPlanner
    from ..planners.ssc import SscPlanner

    wall, cpu, rollouts = [], [], []
    for scenes in episodes:
        eudm, ssc = EudmPlanner(), SscPlanner()
        for scene in scenes:
            t0, c0 = time.perf_counter(), time.process_time()
            d = eudm.plan(scene)
            ssc.plan(scene, d)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            rollouts.append(d.rollouts)
    return _latency_stats(wall, cpu, rollouts)


def check_planner_names(names: list[str]) -> None:
    """``ValueError`` naming the allowed planners if one of ``names`` is unknown."""
    for name in names:
        if name not in BENCH_NAMES:
            raise ValueError(f"unknown planner {name!r}; choose from {list(BENCH_NAMES)}")


def bench_scene_set(names: list[str], episodes: list[list]) -> dict:
    """``{planner: stats}`` of ``names`` on one set of recorded scene episodes."""
    from .ssc import bench_ssc

    rows: dict = {}
    eudm_pairs = None
    for name in names:
        if name in PLANNER_NAMES:
            rows[name], pairs = time_planner(name, episodes)
            if name == "eudm":
                eudm_pairs = pairs
    if "ssc" in names:
        if eudm_pairs is None:
            _, eudm_pairs = time_planner("eudm", episodes)
        rows["ssc"] = bench_ssc(eudm_pairs)["ssc"]
    if "eudm+ssc" in names:
        rows["eudm+ssc"] = time_eudm_ssc(episodes)
    return rows


def bench_planners(names: list[str], scenes: int = 30, seed: int = 0) -> dict:
    """``{planner: {"<n> vehicles": stats}}`` for ``names`` on ``scenes`` recorded scenes per
    vehicle count of ``SCENE_CONFIGS`` (see docs/design/benchmarks.md)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    names = list(names)
    check_planner_names(names)
    report: dict = {}
    for n_veh in SCENE_CONFIGS:
        rows = bench_scene_set(names, record_scenes(n_veh, scenes, seed))
        for name, stats in rows.items():
            report.setdefault(name, {})[f"{n_veh} vehicles"] = stats
    return report


def _fmt(r: dict, key: str, spec: str) -> str:
    v = r.get(key)
    try:
        return format(v, spec)
    except (TypeError, ValueError):
        return format("-" if v is None else str(v), spec.rstrip("dfg").split(".")[0] + "s")


def print_planner_report(report: dict) -> None:
    """The report as a table: planner x vehicle count."""
    print(f"{'planner':12s} {'scene':12s} {'median ms':>10s} {'p95 ms':>8s} {'cpu med ms':>11s} "
          f"{'rollouts':>9s} {'scenes':>7s}")
    columns = (("median_ms", "10.2f"), ("p95_ms", "8.2f"), ("cpu_median_ms", "11.2f"),
               ("rollouts", "9d"), ("scenes", "7d"))
    for name, rows in report.items():
        for label, r in rows.items():
            if isinstance(r, dict):
                cells = " ".join(_fmt(r, key, spec) for key, spec in columns)
                print(f"{name:12s} {label:12s} {cells}")
