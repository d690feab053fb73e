"""``epsilon-gym bench planner``: decision latency of the behaviour planners on recorded scenes.

Scenes are recorded by driving ``epsilon_gym/Highway-v0`` with the ``idm`` agent (seeded) and
keeping, every 3 s (at most 6 per episode, so that many episodes, lanes and traffic situations
are covered), the scene cut down to its n nearest perceived vehicles when it has at least n
(as if the sensor range ended at the n-th nearest vehicle); n = 10 uses the default traffic,
n = 30 denser traffic (``vehicles_count`` 80, density 1.5, sensor range 200 m). The scenes of
one episode are replayed in order to one planner object. Each planner then runs
``plan()`` on every scene, single-threaded, timed with ``time.perf_counter`` (wall clock) and
``time.process_time`` (CPU of this process; robust to other load on a shared machine).

Report: ``{"<planner>": {"<n> vehicles": {"median_ms", "p95_ms", "rollouts", "cpu_median_ms",
"scenes"}}}`` for ``eudm``, ``eudm-nocfb``, ``mpdm``; ``ssc`` (from
``epsilon_gym.bench.ssc.bench_ssc`` on the recorded scenes and eudm's decisions) and
``eudm+ssc`` (eudm plus ``SscPlanner.plan`` per scene) when the SSC package provides them.
"""

from __future__ import annotations

import importlib
import os
import time
from dataclasses import replace

import numpy as np

PLANNER_NAMES = ("eudm", "eudm-nocfb", "mpdm")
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
    import gymnasium as gym

    import epsilon_gym  # noqa: F401
    from epsilon_gym.agents import make_agent

    env = gym.make("epsilon_gym/Highway-v0", config=dict(SCENE_CONFIGS.get(n_vehicles, {})))
    agent = make_agent("idm")
    episodes, total = [], 0
    for ep in range(max_episodes):
        obs, info = env.reset(seed=seed + ep)
        agent.reset(env, seed + ep)
        scenes, done, k = [], False, 0
        while not done and total + len(scenes) < count and len(scenes) < per_episode:
            scene = env.unwrapped.perceive()
            if k >= 2 and (k - 2) % every == 0 and scene.n >= n_vehicles:
                scenes.append(trim_scene(scene, n_vehicles))
            obs, _, term, trunc, info = env.step(agent.act(obs, info))
            done = term or trunc
            k += 1
        if scenes:
            episodes.append(scenes)
            total += len(scenes)
        if total >= count:
            break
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
    raise ValueError(f"unknown planner {name!r}; choose from {list(PLANNER_NAMES) + ['ssc', 'eudm+ssc']}")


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
    ms = 1e3 * np.asarray(wall)
    return {"median_ms": float(np.median(ms)), "p95_ms": float(np.percentile(ms, 95)),
            "rollouts": int(np.median(rollouts)), "cpu_median_ms": float(1e3 * np.median(cpu)),
            "scenes": len(ms)}, pairs


def _ssc_module(name: str):
    try:
        return importlib.import_module(name)
    except ImportError:
        return None


def bench_planners(names: list[str], scenes: int = 30, seed: int = 0) -> dict:
    """Latency report (see the module docstring) for ``names`` on ``scenes`` recorded scenes
    per vehicle count (10 and 30)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    names = list(names)
    for n in names:
        if n not in PLANNER_NAMES + ("ssc", "eudm+ssc"):
            make_planner(n)  # raises with the list of names
    report: dict = {}
    need_eudm = any(n in ("ssc", "eudm+ssc") for n in names)
    for n_veh in SCENE_CONFIGS:
        label = f"{n_veh} vehicles"
        episodes = record_scenes(n_veh, scenes, seed)
        eudm_pairs = None
        for name in names:
            if name in PLANNER_NAMES:
                stats, pairs = time_planner(name, episodes)
                report.setdefault(name, {})[label] = stats
                if name == "eudm":
                    eudm_pairs = pairs
        if not need_eudm:
            continue
        if eudm_pairs is None:
            _, eudm_pairs = time_planner("eudm", episodes)
        if "ssc" in names:
            mod = _ssc_module("epsilon_gym.bench.ssc")
            if mod is None or not hasattr(mod, "bench_ssc"):
                print("note: epsilon_gym.bench.ssc.bench_ssc is not available; skipping 'ssc'")
            else:
                out = mod.bench_ssc(eudm_pairs).get("ssc", {})
                nested = any(str(k).endswith("vehicles") for k in out)
                report.setdefault("ssc", {}).update(out if nested else {label: out})
        if "eudm+ssc" in names:
            mod = _ssc_module("epsilon_gym.planners.ssc")
            if mod is None or not hasattr(mod, "SscPlanner"):
                print("note: epsilon_gym.planners.ssc.SscPlanner is not available; skipping 'eudm+ssc'")
            else:
                report.setdefault("eudm+ssc", {})[label] = _time_eudm_ssc(mod.SscPlanner, episodes)
    return report


def _time_eudm_ssc(ssc_cls, episodes: list[list]) -> dict:
    """Latency of one full cycle: EUDM decision then SSC trajectory, per scene."""
    from ..planners.eudm import EudmPlanner

    wall, cpu, rollouts = [], [], []
    for scenes in episodes:
        eudm, ssc = EudmPlanner(), ssc_cls()
        for scene in scenes:
            t0, c0 = time.perf_counter(), time.process_time()
            d = eudm.plan(scene)
            ssc.plan(scene, d)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            rollouts.append(d.rollouts)
    ms = 1e3 * np.asarray(wall)
    return {"median_ms": float(np.median(ms)), "p95_ms": float(np.percentile(ms, 95)),
            "rollouts": int(np.median(rollouts)), "cpu_median_ms": float(1e3 * np.median(cpu)),
            "scenes": len(ms)}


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
    for name, rows in report.items():
        for label, r in rows.items():
            if isinstance(r, dict):
                print(f"{name:12s} {label:12s} {_fmt(r, 'median_ms', '10.2f')} {_fmt(r, 'p95_ms', '8.2f')} "
                      f"{_fmt(r, 'cpu_median_ms', '11.2f')} {_fmt(r, 'rollouts', '9d')} {_fmt(r, 'scenes', '7d')}")
