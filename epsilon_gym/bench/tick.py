"""Cost of one traffic tick and of its parts, numpy reference vs compiled kernels: lane_frame,
drivers (no decision clock firing / every clock firing), motion + collisions, the whole
``sim.step``, on Highway-v0 and Exit-v0 states of 40 vehicles, unbatched and stacked as (64, 40)
and (256, 40) (``python -m epsilon_gym.bench.tick``; docs/design/traffic.md, "Compiled tick")."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, fields

import numpy as np

DEFAULT_ENVS = ("epsilon_gym/Highway-v0", "epsilon_gym/Exit-v0")
DEFAULT_BATCHES = (None, 64, 256)  # None: one unbatched (N,) world
PARTS = ("lane_frame", "drivers", "drivers_fire", "motion", "step")
DT = 0.1  # [s] tick length


@dataclass(frozen=True)
class TickCost:
    """Median process time per call [us] of one tick part on one state, both paths."""

    env_id: str
    shape: tuple[int, ...]
    part: str
    numpy_us: float
    jit_us: float


def _median_us(fn: Callable[[], object], calls: int, repeats: int) -> float:
    """Median over ``repeats`` of the mean process time [us] of ``calls`` calls of fn."""
    fn()  # compile / load and warm the caches
    ts = []
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(calls):
            fn()
        ts.append((time.process_time() - t0) / calls)
    return float(np.median(ts)) * 1e6


@contextmanager
def _fixed_drivers(model) -> Iterator[None]:
    """``sim.driver_accelerations`` returning ``model``: times the rest of ``sim.step``."""
    from epsilon_gym.traffic import sim

    drivers = sim.driver_accelerations
    sim.driver_accelerations = lambda *args: model
    try:
        yield
    finally:
        sim.driver_accelerations = drivers


def _states(env_id: str, batches: Sequence[int | None], n: int, seeds: int):
    """The road and, per batch size, a Traffic of ``n`` vehicles: seeded episode states after
    a few policy steps, stacked world by world (cycling through the seeds)."""
    from epsilon_gym.testing import tick_snapshots
    from epsilon_gym.traffic.state import Traffic

    snaps = tick_snapshots([env_id], seeds=range(seeds), steps=7, every=6)
    late = [tr for k, (_, tr) in enumerate(snaps) if k % 2 == 1] or [tr for _, tr in snaps]
    road = snaps[0][0]
    worlds = [tr.select(np.arange(n)) for tr in late]
    out = []
    for b in batches:
        if b is None:
            out.append(worlds[0])
            continue
        out.append(Traffic(**{f.name: np.stack([np.broadcast_to(getattr(worlds[k % len(worlds)],
                                                                         f.name), (n,))
                                                for k in range(b)])
                              for f in fields(Traffic)}))
    return road, out


def _part_costs(road, tr, calls: int, repeats: int) -> dict[str, tuple[float, float]]:
    """(numpy, jit) median [us] of each of ``PARTS`` on one state."""
    from epsilon_gym.traffic import backend, neighbours, sim
    from epsilon_gym.traffic.drivers_jit import driver_accelerations_jit
    from epsilon_gym.traffic.frame_jit import lane_frame_jit
    from epsilon_gym.traffic.motion_jit import advance_jit

    quiet, firing = tr.copy(), tr.copy()
    quiet.lc_timer = np.full(tr.x.shape, 0.5)  # no decision clock fires
    firing.lc_timer = np.zeros(tr.x.shape)  # every clock fires
    with backend.numpy_reference():
        frame = neighbours.lane_frame(road, tr)
        model = sim.driver_accelerations(road, tr, frame)
    med = lambda fn: _median_us(fn, calls, repeats)  # noqa: E731
    out = {
        "lane_frame": (med(lambda: neighbours._lane_frame_numpy(road, tr)),
                       med(lambda: lane_frame_jit(road, tr))),
        "drivers": (med(lambda: sim._driver_accelerations_numpy(road, quiet, frame)),
                    med(lambda: driver_accelerations_jit(road, quiet, frame))),
        "drivers_fire": (med(lambda: sim._driver_accelerations_numpy(road, firing, frame)),
                         med(lambda: driver_accelerations_jit(road, firing, frame))),
    }
    trn, trj = tr.copy(), tr.copy()
    with _fixed_drivers(model):
        with backend.numpy_reference():
            m_np = med(lambda: sim.step(road, trn, DT, frame))
    out["motion"] = (m_np, med(lambda: advance_jit(trj, frame, model, DT)))
    trn, trj = tr.copy(), tr.copy()
    with backend.numpy_reference():
        s_np = med(lambda: sim.step(road, trn, DT))
    with backend.use_jit(True):
        out["step"] = (s_np, med(lambda: sim.step(road, trj, DT)))
    return out


def tick_costs(env_ids: Sequence[str] = DEFAULT_ENVS,
               batches: Sequence[int | None] = DEFAULT_BATCHES, n: int = 40,
               repeats: int = 7, seeds: int = 16) -> list[TickCost]:
    """Print and return numpy vs jit medians [us per call] of every tick part at each batch
    size (None: unbatched) for each env id; ``n`` vehicles per world."""
    import epsilon_gym  # noqa: F401  (registers the env ids)

    if n < 2:
        raise ValueError(f"n must be >= 2 vehicles per world, got {n}")
    rows = []
    print(f"{'env':24s} {'shape':>10s} {'part':>13s} {'numpy us':>10s} {'jit us':>9s}")
    for env_id in env_ids:
        road, states = _states(env_id, batches, n, seeds)
        for tr in states:
            calls = max(1, 2000 // tr.x.size)
            for part, (a, b) in _part_costs(road, tr, calls, repeats).items():
                rows.append(TickCost(env_id, tr.x.shape, part, a, b))
                print(f"{env_id:24s} {str(tr.x.shape):>10s} {part:>13s} {a:10.0f} {b:9.0f}",
                      flush=True)
    return rows


if __name__ == "__main__":
    tick_costs()
