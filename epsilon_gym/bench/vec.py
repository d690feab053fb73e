"""Policy steps per second of the native vector env through SB3's ``VecEnv`` interface, side by
side with ``SubprocVecEnv`` (2 workers) of the single env and of highway-env's
``highway-fast-v0``: seeded random actions, resets included (``epsilon-gym bench vec``;
docs/design/benchmarks.md)."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

DEFAULT_ENVS = ("epsilon_gym/Highway-v0", "epsilon_gym/CutIn-v0")
DEFAULT_NUM_ENVS = (1, 16, 64, 256)
SUBPROC_WORKERS = 2
HIGHWAY_FAST = "highway-fast-v0"


@dataclass(frozen=True)
class VecSetup:
    """One measured vec env: ``label`` (report key), env id, kind (``native``, ``subproc`` or
    ``dummy``) and number of worlds."""

    label: str
    env_id: str
    kind: str
    num_envs: int


@dataclass(frozen=True)
class HighwayEnvFactory:
    """Picklable constructor of a highway-env id at its default config (a worker process
    registers highway-env's ids first)."""

    env_id: str

    def __call__(self):
        import gymnasium as gym
        import highway_env  # noqa: F401  (registers highway-env ids)

        return gym.make(self.env_id)


def _make(setup: VecSetup):
    """The SB3 ``VecEnv`` of ``setup`` (default env config, no monitor)."""
    if setup.kind == "native":
        from ..train.vec_env import make_sb3_vec_env

        return make_sb3_vec_env(setup.env_id, None, setup.num_envs, monitor=False)
    if setup.env_id.startswith("epsilon_gym/"):
        from ..train.rl import make_vec_env

        return make_vec_env(setup.env_id, {}, setup.num_envs, setup.kind, 0, monitor=False)
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    fns = [HighwayEnvFactory(setup.env_id)] * setup.num_envs
    if setup.kind == "subproc":
        return SubprocVecEnv(fns, start_method="spawn")
    return DummyVecEnv(fns)


def random_actions(space, n: int, rng: np.random.Generator) -> Callable[[], np.ndarray]:
    """A sampler of ``n`` uniformly random actions of ``space`` (Discrete or Box) at once."""
    import gymnasium as gym

    if isinstance(space, gym.spaces.Discrete):
        return lambda: space.start + rng.integers(0, space.n, size=n)
    if isinstance(space, gym.spaces.Box):
        low, high = np.broadcast_to(space.low, space.shape), np.broadcast_to(space.high,
                                                                              space.shape)
        return lambda: rng.uniform(low, high, size=(n,) + space.shape).astype(space.dtype)
    raise ValueError(f"bench vec samples Discrete or Box action spaces, got {space}")


def measure_vec(setup: VecSetup, steps: int, seed: int = 0) -> dict:
    """Policy steps (worlds x vector steps) per wall-clock second over ``steps`` vector steps
    after a seeded reset (worlds ``seed + i``), autoresets included; the env's construction
    and first reset are not timed."""
    import highway_env  # noqa: F401  (registers highway-env ids)

    if steps < 1:
        raise ValueError(f"--steps must be >= 1, got {steps}")
    venv = _make(setup)
    try:
        venv.seed(seed)
        venv.reset()
        sample = random_actions(venv.action_space, venv.num_envs, np.random.default_rng(seed))
        dones = 0
        start = time.perf_counter()
        for _ in range(steps):
            _, _, done, _ = venv.step(sample())
            dones += int(np.count_nonzero(done))
        wall = time.perf_counter() - start
    finally:
        venv.close()
    policy_steps = steps * setup.num_envs
    return {"steps_per_s": policy_steps / wall, "policy_steps": policy_steps,
            "episodes_ended": dones, "wall_s": wall}


def vec_setups(env_ids: list[str], num_envs: list[int],
               baseline: str = "subproc") -> list[VecSetup]:
    """Native ``env_id`` at each of ``num_envs``, then the baselines: its single env and
    ``highway-fast-v0`` in a ``SubprocVecEnv`` of 2 workers (``baseline="dummy"``: a
    ``DummyVecEnv`` of 2, no worker processes)."""
    if baseline not in ("subproc", "dummy"):
        raise ValueError(f"baseline must be 'subproc' or 'dummy', got {baseline!r}")
    setups = [VecSetup(f"{e} native x{n}", e, "native", n) for e in env_ids for n in num_envs]
    setups += [VecSetup(f"{e} {baseline} x{SUBPROC_WORKERS}", e, baseline, SUBPROC_WORKERS)
               for e in [*env_ids, HIGHWAY_FAST]]
    return setups


def bench_vec(env_ids: list[str] | tuple[str, ...] = DEFAULT_ENVS,
              num_envs: list[int] | tuple[int, ...] = DEFAULT_NUM_ENVS, steps: int = 100,
              rounds: int = 3, seed: int = 0, baseline: str = "subproc",
              progress: Callable[[str], None] | None = None) -> dict:
    """``measure_vec`` of every ``vec_setups`` entry in ``rounds`` interleaved rounds (round
    ``r`` seeded ``seed + 1000 r``), keeping the median; ratios of each native setup to its
    single env's and to ``highway-fast-v0``'s baseline. One thread per process."""
    if rounds < 1 or steps < 1 or not env_ids or not num_envs or min(num_envs) < 1:
        raise ValueError("bench vec needs rounds >= 1, steps >= 1, at least one env id and "
                         f"num_envs >= 1; got {rounds=}, {steps=}, {env_ids=}, {num_envs=}")
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # the subprocess workers inherit it
    from ..train.common import set_torch_threads

    set_torch_threads(1)
    setups = vec_setups(list(env_ids), list(num_envs), baseline)
    runs: dict[str, list[dict]] = {s.label: [] for s in setups}
    for r in range(rounds):
        for s in setups:
            if progress is not None:
                progress(f"round {r + 1}/{rounds}: {s.label}")
            runs[s.label].append(measure_vec(s, steps, seed + 1000 * r))
    results = {}
    for s in setups:
        rs = runs[s.label]
        med = sorted(rs, key=lambda x: x["steps_per_s"])[len(rs) // 2]
        results[s.label] = {"env_id": s.env_id, "kind": s.kind, "num_envs": s.num_envs,
                            **med, "rounds": [x["steps_per_s"] for x in rs]}
    fast = results[f"{HIGHWAY_FAST} {baseline} x{SUBPROC_WORKERS}"]["steps_per_s"]
    for s in setups:
        if s.kind == "native":
            row = results[s.label]
            single = results[f"{s.env_id} {baseline} x{SUBPROC_WORKERS}"]["steps_per_s"]
            row["ratio_vs_single_env"] = row["steps_per_s"] / single
            row["ratio_vs_highway_fast"] = row["steps_per_s"] / fast
    return {"steps": steps, "rounds": rounds, "seed": seed, "baseline": baseline,
            "cpu_count": os.cpu_count(),
            "load_average": os.getloadavg()[0], "setups": results,
            "median_of": "rounds", "steps_per_s": "policy steps (worlds x vector steps) per s"}


def print_vec_report(report: dict) -> None:
    """The ``bench_vec`` report as a table."""
    print(f"{'setup':42s} {'steps/s':>10s} {'x single':>10s} {'x hw-fast':>10s} "
          f"{'episodes':>9s}")
    for label, r in report["setups"].items():
        ratios = (f"{r['ratio_vs_single_env']:10.2f} {r['ratio_vs_highway_fast']:10.2f}"
                  if "ratio_vs_single_env" in r else f"{'':10s} {'':10s}")
        print(f"{label:42s} {r['steps_per_s']:10.1f} {ratios} {r['episodes_ended']:9d}")
    print(f"(x single: vs the single env, x hw-fast: vs highway-fast-v0, each in a "
          f"{report['baseline']} vec env of {SUBPROC_WORKERS}; {report['steps']} vector steps per "
          f"measurement, median of {report['rounds']} rounds, load average "
          f"{report['load_average']:.1f})")
