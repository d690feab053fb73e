"""SSC latency over (scene, decision) pairs: cold (a fresh planner per pair) and in closed-loop
order (``epsilon-gym bench ssc``, and the ``ssc`` row of ``bench planner``; see
docs/design/benchmarks.md)."""

from __future__ import annotations

import time

import numpy as np

from ..agents.episode import make_env, run_episode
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
    """{"ssc": {"median_ms", "p95_ms", "cpu_median_ms", "cpu_p95_ms", "corridor_median_ms",
    "corridor_p95_ms", "qp_median_ms", "qp_p95_ms", "grid_median_ms", "osqp_iterations_median",
    "osqp_iterations_p95", "failure_rate", "failures", "cycles"}}: cycle = grid + corridor + QP
    + conversion [ms]; failure rate over the pairs (first repeat), ``failures`` counts them by
    type. ``cpu_*``: process CPU time of the same cycles (insensitive to other processes on a
    shared machine)."""
    total, cpu, grid, corridor, qp, iters = [], [], [], [], [], []
    failures: dict[str, int] = {}
    for scene, decision in scenes_and_decisions:
        for r in range(max(1, repeats)):
            planner = SscPlanner(config)
            c0 = time.process_time()
            res = planner.plan(scene, decision)
            cpu.append(1e3 * (time.process_time() - c0))
            t = res.timing_ms
            total.append(t.total)
            grid.append(t.grid)
            corridor.append(t.corridor)
            if res.ok or (res.failure is not None and res.failure.value == "qp_failed"):
                qp.append(t.qp)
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
    return {"ssc": {"median_ms": med, "p95_ms": p95, "cpu_median_ms": cpu_med,
                    "cpu_p95_ms": cpu_p95, "corridor_median_ms": c_med,
                    "corridor_p95_ms": c_p95, "qp_median_ms": q_med, "qp_p95_ms": q_p95,
                    "grid_median_ms": g_med, "osqp_iterations_median": i_med,
                    "osqp_iterations_p95": i_p95,
                    "failure_rate": float(sum(failures.values()) / n), "failures": failures,
                    "cycles": len(total)}}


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
        total.append(res.timing_ms.total)
        qp.append(res.timing_ms.qp)
        iters.append(res.iterations)
        failed += int(not res.ok)
    med, p95 = _stats(total)
    return {"ssc_closed_loop": {"median_ms": med, "p95_ms": p95, "cpu_median_ms": _stats(cpu)[0],
                                "qp_median_ms": _stats(qp)[0],
                                "osqp_iterations_median": _stats(iters)[0],
                                "osqp_iterations_p95": _stats(iters)[1],
                                "failure_rate": failed / max(len(scenes_and_decisions), 1)}}


class _PairRecorder:
    """Wraps an agent; after each ``act`` that produced a decision, keeps (scene, decision)."""

    def __init__(self, agent) -> None:
        self.agent, self.env, self.pairs = agent, None, []

    @property
    def last_info(self):
        return self.agent.last_info

    def reset(self, env, seed: int | None = None) -> None:
        self.env = env
        self.agent.reset(env, seed=seed)

    def act(self, observation, info: dict):
        action = self.agent.act(observation, info)
        decision = getattr(self.agent.last_info, "decision", None)
        if decision is not None:
            self.pairs.append((self.env.unwrapped.perceive(), decision))
        return action


def record_pairs(env_id: str, episodes: int = 3, duration: float = 30.0, seed: int = 0,
                 env_config: dict | None = None) -> list[tuple[Scene, Decision]]:
    """(scene, decision) pairs of the ``eudm+ssc`` agent's planning cycles in ``episodes``
    episodes of ``env_id`` (seeds ``seed``, ``seed + 1``, ...; ``env_config`` overrides)."""
    from ..agents.eudm_ssc import EudmSscAgent

    pairs: list[tuple[Scene, Decision]] = []
    config = {"action": {"type": "continuous"}, "duration": duration, **(env_config or {})}
    for k in range(episodes):
        recorder = _PairRecorder(EudmSscAgent())
        env = make_env(env_id, config)
        try:
            run_episode(env, recorder, seed + k)
        finally:
            env.close()
        pairs.extend(recorder.pairs)
    return pairs


def bench_ssc_report(pairs: list[tuple[Scene, Decision]], repeats: int = 3,
                     closed_loop: bool = True) -> dict:
    """``bench_ssc`` of ``pairs`` and, when they come from closed-loop episodes
    (``closed_loop``), ``bench_ssc_sequence`` too."""
    out = bench_ssc(pairs, repeats=repeats)
    if closed_loop:
        out.update(bench_ssc_sequence(pairs))
    return out
