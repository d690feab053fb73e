"""SSC latency benchmark over recorded (scene, decision) pairs, for ``epsilon-gym bench planner``.

Each pair is planned ``repeats`` times by a fresh planner (cold: no warm start from another
scene, no cached OSQP solver), so the numbers are an upper bound for closed-loop cycles, which
warm-start from the previous one. Pin the process to one core (``taskset -c 0``) and set
``OMP_NUM_THREADS=1`` for the one-core figure.
"""

from __future__ import annotations

import time

import numpy as np

from ..planners.decision import Decision
from ..planners.ssc.planner import SscConfig, SscPlanner
from ..traffic.scene import Scene


def _stats(values: list[float]) -> tuple[float, float]:
    if not values:
        return float("nan"), float("nan")
    a = np.asarray(values, float)
    return float(np.median(a)), float(np.percentile(a, 95))


def bench_ssc(scenes_and_decisions: list[tuple[Scene, Decision]], repeats: int = 5,
              config: SscConfig | None = None) -> dict:
    """{"ssc": {"median_ms", "p95_ms", "cpu_median_ms", "cpu_p95_ms", "corridor_median_ms", "corridor_p95_ms", "qp_median_ms",
    "qp_p95_ms", "grid_median_ms", "osqp_iterations_median", "osqp_iterations_p95",
    "failure_rate", "failures", "cycles"}}: cycle = grid + corridor + QP + conversion [ms];
    failure rate over the pairs (first repeat), ``failures`` counts them by type. ``cpu_*``:
    process CPU time of the same cycles (insensitive to other processes on a shared machine)."""
    total, cpu, grid, corridor, qp, iters = [], [], [], [], [], []
    failures: dict[str, int] = {}
    for scene, decision in scenes_and_decisions:
        for r in range(max(1, repeats)):
            planner = SscPlanner(config)
            c0 = time.process_time()
            res = planner.plan(scene, decision)
            cpu.append(1e3 * (time.process_time() - c0))
            t = res.timing_ms
            total.append(t["total"])
            grid.append(t["grid"])
            corridor.append(t["corridor"])
            if res.ok or (res.failure is not None and res.failure.value == "qp_failed"):
                qp.append(t["qp"])
                iters.append(res.iterations)
            if r == 0 and not res.ok:
                key = res.failure.value if res.failure is not None else "unknown"
                failures[key] = failures.get(key, 0) + 1
    n = max(len(scenes_and_decisions), 1)
    med, p95 = _stats(total)
    c_med, c_p95 = _stats(corridor)
    q_med, q_p95 = _stats(qp)
    g_med, _ = _stats(grid)
    i_med, i_p95 = _stats(iters)
    cpu_med, cpu_p95 = _stats(cpu)
    return {"ssc": {"median_ms": med, "p95_ms": p95, "cpu_median_ms": cpu_med, "cpu_p95_ms": cpu_p95, "corridor_median_ms": c_med,
                    "corridor_p95_ms": c_p95, "qp_median_ms": q_med, "qp_p95_ms": q_p95,
                    "grid_median_ms": g_med, "osqp_iterations_median": i_med,
                    "osqp_iterations_p95": i_p95,
                    "failure_rate": float(sum(failures.values()) / n), "failures": failures,
                    "cycles": len(total)}}


def bench_eudm_ssc(scenes: list[Scene], repeats: int = 3, eudm_config=None,
                   config: SscConfig | None = None) -> dict:
    """{"eudm+ssc": {"median_ms", "p95_ms", "eudm_median_ms", "ssc_median_ms", "failure_rate"}}:
    the full expert cycle (EUDM decision + SSC plan) per scene; needs ``planners.eudm``."""
    from ..planners.eudm import EudmPlanner

    total, eudm_t, ssc_t = [], [], []
    failed = 0
    for scene in scenes:
        for r in range(max(1, repeats)):
            eudm, ssc = EudmPlanner(eudm_config), SscPlanner(config)
            t0 = time.perf_counter()
            decision = eudm.plan(scene)
            t1 = time.perf_counter()
            res = ssc.plan(scene, decision)
            t2 = time.perf_counter()
            total.append(1e3 * (t2 - t0))
            eudm_t.append(1e3 * (t1 - t0))
            ssc_t.append(1e3 * (t2 - t1))
            failed += int(r == 0 and not res.ok)
    med, p95 = _stats(total)
    return {"eudm+ssc": {"median_ms": med, "p95_ms": p95, "eudm_median_ms": _stats(eudm_t)[0],
                         "ssc_median_ms": _stats(ssc_t)[0],
                         "failure_rate": float(failed / max(len(scenes), 1))}}


def bench_ssc_sequence(scenes_and_decisions: list[tuple[Scene, Decision]],
                       config: SscConfig | None = None) -> dict:
    """The same statistics for one planner fed the pairs in order, as in closed loop (solver
    re-use and warm start from the previous cycle): {"ssc_closed_loop": {...}}."""
    planner = SscPlanner(config)
    total, cpu, qp, iters = [], [], [], []
    failed = 0
    for scene, decision in scenes_and_decisions:
        c0 = time.process_time()
        res = planner.plan(scene, decision)
        cpu.append(1e3 * (time.process_time() - c0))
        total.append(res.timing_ms["total"])
        qp.append(res.timing_ms["qp"])
        iters.append(res.iterations)
        failed += int(not res.ok)
    med, p95 = _stats(total)
    return {"ssc_closed_loop": {"median_ms": med, "p95_ms": p95, "cpu_median_ms": _stats(cpu)[0],
                                "qp_median_ms": _stats(qp)[0], "osqp_iterations_median": _stats(iters)[0],
                                "osqp_iterations_p95": _stats(iters)[1],
                                "failure_rate": failed / max(len(scenes_and_decisions), 1)}}


def record_pairs(env_id: str, episodes: int = 3, duration: float = 30.0, seed: int = 0) -> list:
    """(scene, decision) pairs recorded by running the ``eudm+ssc`` agent in ``env_id``."""
    import gymnasium as gym

    import epsilon_gym  # noqa: F401  (registers the envs)
    from epsilon_gym.agents.eudm_ssc import EudmSscAgent

    pairs = []
    for k in range(episodes):
        env = gym.make(env_id, config={"action": {"type": "continuous"}, "duration": duration})
        agent = EudmSscAgent()
        obs, info = env.reset(seed=seed + k)
        agent.reset(env, seed + k)
        done = False
        while not done:
            action = agent.act(obs, info)
            if agent.last_info.get("decision") is not None:
                pairs.append((env.unwrapped.perceive(), agent.last_info["decision"]))
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        env.close()
    return pairs


if __name__ == "__main__":
    # python -m epsilon_gym.bench.ssc [--env ID --episodes N | --random N]
    import argparse
    import json

    from ..testing import random_scenes

    ap = argparse.ArgumentParser(description="SSC latency on recorded or synthetic scenes")
    ap.add_argument("--env", action="append", help="record scenes from this env id (repeatable)")
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--random", type=int, default=100, help="synthetic scenes when no --env")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    if args.env:
        pairs = [p for e in args.env for p in record_pairs(e, args.episodes)]
    else:
        pairs = random_scenes(args.random, seed=0)
    out = bench_ssc(pairs, repeats=args.repeats)
    if args.env:
        out.update(bench_ssc_sequence(pairs))
    print(json.dumps(out, indent=2))
