"""Hand-made scenes and EUDM-like decisions for the planner tests and benchmarks (no env, no EUDM).

``make_scene`` places the ego and ``Car``s on lanes of a road by arc length; ``make_decision``
forward-simulates the ego (IDM or a constant acceleration, an optional smooth lane change) and
the others at constant speed: the same fields and 0.2 s sampling as ``EudmPlanner.plan``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .planners.decision import AgentRollout, Decision, EgoRollout
from .traffic.frenet import lane_heading, to_cartesian, to_frenet
from .traffic.road import RoadGeometry, straight_highway
from .traffic.scene import EgoState, Route, Scene


@dataclass(frozen=True)
class Car:
    """A vehicle of a test scene: its ``lane`` id, ``ds`` [m] its centre ahead of the ego
    (arc length on its lane minus the ego's), ``speed`` [m/s], ``d`` [m] offset from its lane
    centre and ``d_dot`` [m/s] lateral speed (both left-positive), ``id`` (None: its 1-based
    position in the scene), ``length`` and ``width`` [m]."""

    lane: int
    ds: float
    speed: float
    d: float = 0.0
    d_dot: float = 0.0
    id: int | None = None
    length: float = 5.0
    width: float = 2.0


def _car(spec: Car | Mapping) -> Car:
    if isinstance(spec, Car):
        return spec
    if not isinstance(spec, Mapping):
        raise ValueError(f"agents: expected a Car or a mapping of its fields, got {spec!r}")
    fields = {f.name for f in dataclasses.fields(Car)}
    unknown = set(spec) - fields
    if unknown:
        raise ValueError(f"agents: unknown key(s) {sorted(unknown)}; allowed: {sorted(fields)}")
    return Car(**spec)


def make_scene(agents: Sequence[Car | Mapping] = (), ego_lane: int = 1, ego_s: float = 500.0,
               ego_speed: float = 25.0, lanes: int = 3, time: float = 0.0,
               road: RoadGeometry | None = None, desired_speed: float = 30.0,
               position_std: float = 0.0, ego_target_lane: int | None = None,
               heading_std: float = 0.0, ego_accel: float = 0.0, ego_d: float = 0.0,
               speed_limit: float | None = None, route: Route | None = None) -> Scene:
    """A scene on ``road`` (default ``straight_highway(lanes)``): the ego 5 x 2 m on lane
    ``ego_lane`` at arc length ``ego_s`` [m], offset ``ego_d`` [m] (left-positive), heading
    along it; ``agents`` are ``Car``s (or mappings of their fields), heading along their lanes
    turned by their lateral speed. ``speed_limit`` [m/s] defaults to the ego lane's;
    ``position_std`` [m] and ``heading_std`` [rad] are the noise levels the scene reports (no
    noise is added); ``route`` the ego's navigation goal (None: none)."""
    road = road or straight_highway(lanes)
    lane = road.lanes[ego_lane]
    ex, ey, eh = (float(v) for v in to_cartesian(lane, ego_s, ego_d))
    target = ego_lane if ego_target_lane is None else ego_target_lane
    ego = EgoState(x=ex, y=ey, heading=eh, speed=ego_speed, accel=ego_accel, length=5.0,
                   width=2.0, lane=ego_lane, target_lane=target)
    cars = [_car(a) for a in agents]
    xs, ys, hs = [], [], []
    for c in cars:
        x, y, h = to_cartesian(road.lanes[c.lane], ego_s + c.ds, c.d)
        dpsi = np.arcsin(np.clip(c.d_dot / max(float(c.speed), 1e-6), -1.0, 1.0))
        xs.append(float(x))
        ys.append(float(y))
        hs.append(float(h) - float(dpsi))  # world heading = lane heading - left-positive offset
    return Scene(time=time, ego=ego, road=road,
                 speed_limit=lane.speed_limit if speed_limit is None else speed_limit,
                 desired_speed=desired_speed,
                 ids=np.array([k + 1 if c.id is None else c.id for k, c in enumerate(cars)],
                              dtype=np.int64),
                 x=np.array(xs, dtype=float), y=np.array(ys, dtype=float),
                 heading=np.array(hs, dtype=float),
                 speed=np.array([c.speed for c in cars], dtype=float),
                 length=np.array([c.length for c in cars], dtype=float),
                 width=np.array([c.width for c in cars], dtype=float),
                 position_std=position_std, heading_std=heading_std, route=route)


def _smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10 - 15 * u + 6 * u * u)


def _agent_rollout(scene: Scene, t: np.ndarray) -> tuple[AgentRollout, np.ndarray]:
    """Every perceived vehicle at constant speed along its nearest lane at times t (K,), and
    those lanes' ids (K, M)."""
    road = scene.road
    x, y, heading, speed, lane = (np.zeros((len(t), scene.n)) for _ in range(5))
    for j in range(scene.n):  # test fixture, not a hot path
        dists = [abs(float(to_frenet(la, scene.x[j], scene.y[j])[1])) for la in road.lanes]
        ln_id = int(np.argmin(dists))
        ln = road.lanes[ln_id]
        sj, dj = to_frenet(ln, scene.x[j], scene.y[j])
        x[:, j], y[:, j], heading[:, j] = to_cartesian(ln, sj + scene.speed[j] * t,
                                                       np.full_like(t, dj))
        speed[:, j] = scene.speed[j]
        lane[:, j] = ln_id
    return AgentRollout(x=x, y=y, heading=heading, speed=speed, ids=scene.ids.copy(),
                        length=scene.length.copy(), width=scene.width.copy()), lane


def make_decision(scene: Scene, target_lane: int | None = None, accel: float | None = None,
                  lc_duration: float = 4.0, horizon: float = 5.0, dt: float = 0.2,
                  v_des: float | None = None, include_t0: bool = False) -> Decision:
    """An EUDM-like decision: the ego keeps its lane (``target_lane`` None or its lane) or
    changes to ``target_lane`` over ``lc_duration`` [s] (quintic smoothstep). Longitudinal:
    IDM (a = 1.5, b = 2, T = 1.5 s, s0 = 2 m) toward ``v_des`` (default: the speed limit)
    behind the nearest vehicle ahead in the current or target lane, or a constant ``accel``
    [m/s^2] when given. Agents drive at constant speed along their lanes."""
    road = scene.road
    ego = scene.ego
    cur = road.lanes[ego.lane]
    tgt_id = ego.lane if target_lane is None else target_lane
    tgt = road.lanes[tgt_id]
    v_des = scene.speed_limit if v_des is None else v_des
    k0 = 0 if include_t0 else 1
    n = int(round(horizon / dt))
    t_all = dt * np.arange(0, n + 1)
    ag, ag_lane = _agent_rollout(scene, t_all)
    s0, d0 = (float(a) for a in to_frenet(cur, ego.x, ego.y))
    s_ag = np.zeros_like(ag.x)
    for j in range(scene.n):
        s_ag[:, j] = to_frenet(cur, ag.x[:, j], ag.y[:, j])[0]
    v = np.empty(n + 1)
    ds = np.empty(n + 1)
    v[0], ds[0] = ego.speed, 0.0
    lanes_watch = {ego.lane, tgt_id}
    for k in range(n):  # test fixture: simple explicit IDM integration
        if accel is not None:
            a = accel
        else:
            ahead = [(s_ag[k, j] - (s0 + ds[k]), ag.speed[k, j]) for j in range(scene.n)
                     if int(ag_lane[k, j]) in lanes_watch and s_ag[k, j] > s0 + ds[k]]
            gap, v_l = min(ahead) if ahead else (1e9, v[k])
            gap -= 5.0
            s_star = 2.0 + max(0.0, v[k] * 1.5 + v[k] * (v[k] - v_l) / (2 * np.sqrt(3.0)))
            a = 1.5 * (1 - (v[k] / max(v_des, 0.1)) ** 4 - (s_star / max(gap, 0.1)) ** 2)
            a = max(a, -6.0)
        v[k + 1] = max(v[k] + a * dt, 0.0)
        ds[k + 1] = ds[k] + 0.5 * (v[k] + v[k + 1]) * dt
    x1, y1, _ = to_cartesian(cur, s0 + ds, np.full_like(ds, d0))
    st, _ = to_frenet(tgt, x1, y1)
    x2, y2, _ = to_cartesian(tgt, st, np.zeros_like(st))
    w = _smoothstep(t_all / lc_duration) if tgt_id != ego.lane else np.zeros_like(t_all)
    x = (1 - w) * x1 + w * x2
    y = (1 - w) * y1 + w * y2
    heading = np.unwrap(np.arctan2(np.gradient(y, t_all), np.gradient(x, t_all)))
    heading = np.where(v > 0.1, heading, lane_heading(cur, s0 + ds))
    sl = slice(k0, None)
    agents = dataclasses.replace(ag, x=ag.x[sl], y=ag.y[sl], heading=ag.heading[sl],
                                 speed=ag.speed[sl])
    lat = "LK" if tgt_id == ego.lane else ("LCL" if tgt_id < ego.lane else "LCR")
    acc = np.gradient(v, t_all)
    lon = "M" if accel is None or accel == 0 else ("A" if accel > 0 else "D")
    return Decision(sequence=[(lat, lon)] * 5, action=0, target_lane=tgt_id,
                    ego=EgoRollout(t=scene.time + t_all[sl], x=x[sl], y=y[sl],
                                   heading=heading[sl], speed=v[sl], accel=acc[sl],
                                   lane=np.full(len(t_all[sl]), tgt_id)),
                    agents=agents, dt=dt)


def random_scenes(n: int, seed: int = 0, lanes: int = 4, vehicles: int = 15,
                  position_std: float = 0.0) -> list[tuple[Scene, Decision]]:
    """``n`` random highway scenes with IDM decisions: lane keeping, or a lane change when the
    target lane's gaps look safe (what EUDM's safety check would allow), half of the time."""
    rng = np.random.default_rng(seed)
    road = straight_highway(lanes)
    out = []
    while len(out) < n:
        ego_lane = int(rng.integers(lanes))
        ego_s, ego_v = 300.0, float(rng.uniform(12.0, 30.0))
        placed: list[tuple[int, float, float]] = []
        for _ in range(vehicles):
            ln, s = int(rng.integers(lanes)), float(rng.uniform(ego_s - 90.0, ego_s + 160.0))
            v = float(rng.uniform(12.0, 30.0))
            gap = s - ego_s
            too_close = abs(gap) < 12.0 or (gap > 0 and gap < 15.0 + 2.5 * max(0.0, ego_v - v)) \
                or (gap < 0 and -gap < 15.0 + 2.5 * max(0.0, v - ego_v))
            if ln == ego_lane and too_close:
                continue
            if any(p[0] == ln and abs(p[1] - s) < 14.0 + 2.0 * abs(p[2] - v) for p in placed):
                continue
            placed.append((ln, s, v))
        cars = [Car(ln, s - ego_s, v) for ln, s, v in placed]
        scene = make_scene(cars, ego_lane, ego_s, ego_v, road=road, position_std=position_std,
                           time=float(rng.uniform(0.0, 100.0)))
        target = None
        if rng.random() < 0.5:
            cand = [c for c in (ego_lane - 1, ego_lane + 1) if 0 <= c < lanes]
            c = int(rng.choice(cand))
            behind = [(ego_s - s, v) for ln, s, v in placed if ln == c and s <= ego_s]
            ahead = [(s - ego_s, v) for ln, s, v in placed if ln == c and s > ego_s]
            ok_b = all(g - 5.0 > 10.0 + max(0.0, v - ego_v) * 4.0 for g, v in behind)
            ok_a = all(g - 5.0 > 10.0 + max(0.0, ego_v - v) * 4.0 for g, v in ahead)
            target = c if ok_b and ok_a else None
        out.append((scene, make_decision(scene, target_lane=target)))
    return out


TICK_SCENARIOS = ("Highway-v0", "CutIn-v0", "Merge-v0", "StopAndGo-v0", "Exit-v0",
                  "LaneDrop-v0", "RampMerge-v0")  # the env ids (epsilon_gym/...) tick tests use
# Traffic fields a tick changes (the vehicle state); the others are driver parameters
TICK_STATE = frozenset({"x", "y", "heading", "speed", "accel", "steer", "lane", "target_lane",
                        "lc_timer", "accel_cmd", "steer_cmd", "mobil", "crashed", "active"})


def tick_snapshots(env_ids: Sequence[str], seeds: Sequence[int] = (0, 1), steps: int = 40,
                   every: int = 4) -> list[tuple[RoadGeometry, Any]]:
    """(road, Traffic copy) pairs taken from seeded episodes of ``env_ids`` (random semantic
    actions, numpy reference tick) every ``every`` policy steps: real traffic states (lane
    changes, merges, trucks, crashes) on which the compiled and the numpy tick are compared."""
    import gymnasium as gym

    from .traffic.backend import numpy_reference

    out = []
    with numpy_reference():
        for env_id in env_ids:
            env = gym.make(env_id)
            try:
                for seed in seeds:
                    env.reset(seed=seed)
                    env.action_space.seed(seed)
                    base = env.unwrapped
                    for k in range(steps):
                        if k % every == 0:
                            out.append((base.geometry, base.traffic.copy()))
                        _, _, term, trunc, _ = env.step(env.action_space.sample())
                        if term or trunc:
                            break
            finally:
                env.close()
    return out


def stack_traffic(trs: Sequence[Any]) -> Any:
    """Unbatched ``Traffic``s of equal N stacked into one (B, N) batch (shared fields
    broadcast first)."""
    from .traffic.state import Traffic

    return Traffic(**{f.name: np.stack([np.broadcast_to(getattr(t, f.name), t.x.shape)
                                        for t in trs]) for f in dataclasses.fields(Traffic)})


def snapshot_batches(snaps: Sequence[tuple[RoadGeometry, Any]]) -> list[tuple[RoadGeometry, Any]]:
    """``tick_snapshots`` of one env grouped by vehicle count, stacked as (B, N) batches."""
    groups: dict[int, list[Any]] = {}
    for _, tr in snaps:
        groups.setdefault(tr.n, []).append(tr)
    return [(snaps[0][0], stack_traffic(g)) for g in groups.values() if len(g) > 1]
