"""Hand-made scenes and EUDM-like decisions for SSC's tests and benchmark (no env, no EUDM).

``make_scene`` places the ego and other vehicles on lanes by arc length; ``make_decision``
forward-simulates the ego with a constant acceleration along its lane and an optional smooth
(quintic smoothstep) lane change, and the others at constant speed along their lanes: the same
fields and 0.2 s sampling as ``EudmPlanner.plan``'s ``Decision``.
"""

from __future__ import annotations

import numpy as np

from .planners.decision import AgentRollout, Decision, EgoRollout
from .traffic.frenet import lane_heading, to_cartesian, to_frenet
from .traffic.road import RoadGeometry, straight_highway
from .traffic.scene import EgoState, Scene


def make_scene(road: RoadGeometry | None = None, ego_lane: int = 1, ego_s: float = 100.0,
               ego_speed: float = 25.0, ego_accel: float = 0.0, ego_d: float = 0.0,
               agents: list[tuple] = (), time: float = 0.0,
               position_std: float = 0.0, speed_limit: float | None = None) -> Scene:
    """Scene with the ego at (lane, s [m], d [m]) and ``agents`` = [(lane, s [m], speed [m/s])
    or (lane, s, speed, d [m])], all heading along their lanes (d left-positive)."""
    road = road or straight_highway(4)
    lane = road.lanes[ego_lane]
    ex, ey, eh = (float(a) for a in to_cartesian(lane, ego_s, ego_d))
    xs, ys, hs, vs = [], [], [], []
    for ag in agents:
        ln, s, v = ag[:3]
        x, y, h = to_cartesian(road.lanes[ln], s, ag[3] if len(ag) > 3 else 0.0)
        xs.append(float(x))
        ys.append(float(y))
        hs.append(float(h))
        vs.append(float(v))
    m = len(xs)
    ego = EgoState(x=ex, y=ey, heading=eh, speed=ego_speed, accel=ego_accel, length=5.0, width=2.0,
                   lane=ego_lane, target_lane=ego_lane)
    return Scene(time=time, ego=ego, road=road,
                 speed_limit=speed_limit if speed_limit is not None else lane.speed_limit,
                 desired_speed=30.0, ids=np.arange(1, m + 1), x=np.array(xs), y=np.array(ys),
                 heading=np.array(hs), speed=np.array(vs), length=np.full(m, 5.0),
                 width=np.full(m, 2.0), position_std=position_std)


def _smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10 - 15 * u + 6 * u * u)


def _agent_rollout(scene: Scene, t: np.ndarray) -> dict:
    """Every perceived vehicle at constant speed along its nearest lane, at times t (K,)."""
    road = scene.road
    ag = {k: np.zeros((len(t), scene.n)) for k in ("x", "y", "heading", "speed", "s", "lane")}
    for j in range(scene.n):  # test helper, not a hot path
        dists = [abs(float(to_frenet(la, scene.x[j], scene.y[j])[1])) for la in road.lanes]
        ln_id = int(np.argmin(dists))
        ln = road.lanes[ln_id]
        sj, dj = to_frenet(ln, scene.x[j], scene.y[j])
        xa, ya, ha = to_cartesian(ln, sj + scene.speed[j] * t, np.full_like(t, dj))
        ag["x"][:, j], ag["y"][:, j], ag["heading"][:, j] = xa, ya, ha
        ag["speed"][:, j] = scene.speed[j]
        ag["lane"][:, j] = ln_id
    return ag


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
    ag = _agent_rollout(scene, t_all)
    s0, d0 = (float(a) for a in to_frenet(cur, ego.x, ego.y))
    s_ag = np.zeros_like(ag["x"])
    for j in range(scene.n):
        s_ag[:, j] = to_frenet(cur, ag["x"][:, j], ag["y"][:, j])[0]
    v = np.empty(n + 1)
    ds = np.empty(n + 1)
    v[0], ds[0] = ego.speed, 0.0
    lanes_watch = {ego.lane, tgt_id}
    for k in range(n):  # test helper: simple explicit IDM integration
        if accel is not None:
            a = accel
        else:
            ahead = [(s_ag[k, j] - (s0 + ds[k]), ag["speed"][k, j]) for j in range(scene.n)
                     if int(ag["lane"][k, j]) in lanes_watch and s_ag[k, j] > s0 + ds[k]]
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
    agents = AgentRollout(**{k: ag[k][sl] for k in ("x", "y", "heading", "speed")},
                          ids=scene.ids.copy(), length=scene.length.copy(),
                          width=scene.width.copy())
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
            if ln == ego_lane and (abs(gap) < 12.0 or (gap > 0 and gap < 15.0 + 2.5 * max(0.0, ego_v - v))
                                   or (gap < 0 and -gap < 15.0 + 2.5 * max(0.0, v - ego_v))):
                continue
            if any(p[0] == ln and abs(p[1] - s) < 14.0 + 2.0 * abs(p[2] - v) for p in placed):
                continue
            placed.append((ln, s, v))
        scene = make_scene(road, ego_lane, ego_s, ego_v, agents=placed, position_std=position_std,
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

def make_lane_scene(agents: list[dict] = (), ego_lane: int = 1, ego_s: float = 500.0, ego_speed: float = 25.0,
               lanes: int = 3, time: float = 0.0, road: RoadGeometry | None = None,
               desired_speed: float = 30.0, position_std: float = 0.0,
               ego_target_lane: int | None = None, heading_std: float = 0.0) -> Scene:
    """A scene on ``straight_highway(lanes)``. Each agent is a dict with ``lane``, ``ds`` [m]
    (centre ahead of the ego along the road), ``speed`` [m/s] and optional ``d`` [m] (offset
    from its lane centre, left-positive), ``d_dot`` [m/s] (lateral speed, left-positive),
    ``id``, ``length``, ``width``. ``position_std`` [m] and ``heading_std`` [rad] are the noise
    levels the scene reports (no noise is added)."""
    road = road or straight_highway(lanes)
    ex, ey, eh = (float(v) for v in to_cartesian(road.lanes[ego_lane], ego_s, 0.0))
    ego = EgoState(x=ex, y=ey, heading=eh, speed=ego_speed, accel=0.0, length=5.0, width=2.0,
                   lane=ego_lane, target_lane=ego_lane if ego_target_lane is None else ego_target_lane)
    xs, ys, hs, vs, ids, ls, ws = [], [], [], [], [], [], []
    for k, a in enumerate(agents):
        x, y, h = to_cartesian(road.lanes[a["lane"]], ego_s + a["ds"], a.get("d", 0.0))
        v = float(a["speed"])
        dpsi = np.arcsin(np.clip(a.get("d_dot", 0.0) / max(v, 1e-6), -1.0, 1.0))
        xs.append(float(x))
        ys.append(float(y))
        hs.append(float(h) - float(dpsi))  # world heading = lane heading - left-positive offset
        vs.append(v)
        ids.append(int(a.get("id", k + 1)))
        ls.append(float(a.get("length", 5.0)))
        ws.append(float(a.get("width", 2.0)))
    arr = lambda v, dt=float: np.array(v, dtype=dt)  # noqa: E731
    return Scene(time=time, ego=ego, road=road, speed_limit=road.lanes[ego_lane].speed_limit,
                 desired_speed=desired_speed, ids=arr(ids, np.int64), x=arr(xs), y=arr(ys),
                 heading=arr(hs), speed=arr(vs), length=arr(ls), width=arr(ws),
                 position_std=position_std, heading_std=heading_std)
