"""The four scenarios: Highway, CutIn, Merge and StopAndGo (docs/design/envs.md)."""

from __future__ import annotations

import numpy as np
from highway_env.road.lane import LineType, SineLane, StraightLane
from highway_env.road.road import Road, RoadNetwork

from ..traffic.frenet import to_cartesian
from ..traffic.road import Lane, RoadGeometry, straight_highway
from ..traffic.state import KEEP, LEFT, RIGHT, make_traffic
from .base import EpsilonEnv
from .population import check_population_fits, spawn_population

ROAD_LENGTH = 10000.0  # [m]


class HighwayScenarioEnv(EpsilonEnv):
    """Straight multi-lane highway (default 4 lanes) with dense heterogeneous traffic spawned
    ahead of and behind the ego."""

    EGO_X = 600.0  # [m] ego start, leaving room for traffic behind

    def _check_config(self, config: dict) -> None:
        check_population_fits(config, self.EGO_X, ROAD_LENGTH)

    def _build_road(self):
        lanes = self.config["lanes_count"]
        limit = float(self.config["speed_limit"])
        geometry = straight_highway(lanes, ROAD_LENGTH, speed_limit=limit)
        net = RoadNetwork.straight_road_network(lanes, length=ROAD_LENGTH, speed_limit=limit)
        road = Road(network=net, np_random=self.np_random,
                    record_history=self.config["show_trajectories"])
        return geometry, road

    def _ego_lane_choice(self) -> int:
        lane = self.config["initial_lane_id"]
        return int(self.np_random.integers(self.main_lanes_count)) if lane is None else int(lane)

    def _spawn(self) -> None:
        cfg = self.config
        ego_lane = self._ego_lane_choice()
        self.traffic, self.styles = spawn_population(
            self.np_random, self.geometry, list(range(self.main_lanes_count)),
            cfg["vehicles_count"], cfg["vehicles_density"], cfg["behind_fraction"],
            cfg["driver_styles"], ego_lane, self.EGO_X, float(cfg["ego_speed"]),
            float(cfg["ego_desired_speed"]),
        )
        self.intentions = np.full(self.traffic.n, KEEP, dtype=np.int64)


class CutInEnv(HighwayScenarioEnv):
    """Highway plus drivers (a fraction ``cut_in_rate``) who cut into the ego's lane with
    small gaps: an unannounced slow drift toward the ego's lane, then a sharp commit ignoring
    MOBIL's safety criterion. Mechanics and config keys: docs/design/envs.md."""

    COMMIT_LOOKAHEAD = 0.8  # [s]
    DRIFT_TAU = 0.4  # [s] heading time constant of the drift controller

    @classmethod
    def default_config(cls) -> dict:
        cfg = super().default_config()
        cfg.update({
            "cut_in_rate": 0.5, "lanes_count": 3, "vehicles_count": 30,
            "cut_in_gap": [3.0, 15.0],  # [m] bumper gap ahead of the ego that allows a cut-in
            "cut_in_hazard": 0.8,  # [1/s] rate of starting a cut-in once it is allowed
            "cut_in_max_speed_deficit": 6.0,  # [m/s] the cutter is at most this much slower
            "cut_in_drift": [0.5, 2.0],  # [s] drift duration range before the commit
            "cut_in_drift_speed": [0.2, 0.5],  # [m/s] lateral drift speed range
        })
        return cfg

    def _spawn(self) -> None:
        super()._spawn()
        n = self.traffic.n
        draw = self.np_random.random(n) < self.config["cut_in_rate"]
        draw[0] = False
        self._cut_in_pending = draw
        self.intentions = np.full(n, KEEP, dtype=np.int64)
        self._cutting = np.zeros(n, dtype=bool)
        self._drift_left = np.full(n, -1.0)  # [s] drift time left, < 0 when not drifting
        self._drift_speed = np.zeros(n)  # [m/s] signed lateral speed (left-positive)
        self._drift_lane = np.full(n, -1, dtype=np.int64)  # the ego lane the drift aims at

    def _scenario_tick(self, dt: float) -> None:
        tr, frame, cfg = self.traffic, self._frame, self.config
        ego_lane = self.ego_lane
        lane = frame.nearest
        g = self.geometry
        # finished cut-ins: hand back to MOBIL
        done = self._cutting & (lane == tr.target_lane)
        if np.any(done):
            tr.mobil[done] = True
            tr.lc_timer[done] = 5.0
            tr.lookahead_time[done] = 1.2
            self.intentions[done] = KEEP
            self._cutting[done] = False
        ahead = frame.s[:, ego_lane] - frame.s[0, ego_lane] - 0.5 * (tr.length + tr.length[0])
        self._drift(dt, ahead)
        adjacent = (g.left_ids[lane] == ego_lane) | (g.right_ids[lane] == ego_lane)
        gap_lo, gap_hi = cfg["cut_in_gap"]
        ready = (self._cut_in_pending & adjacent & (lane == tr.target_lane) & ~tr.crashed
                 & (ahead > gap_lo) & (ahead < gap_hi)
                 & (tr.speed > tr.speed[0] - cfg["cut_in_max_speed_deficit"]))
        ready &= self._event_rng.random(tr.n) < cfg["cut_in_hazard"] * dt
        for i in np.flatnonzero(ready):
            self._cut_in_pending[i] = False
            direction = LEFT if g.left_ids[lane[i]] == ego_lane else RIGHT
            self.intentions[i] = direction
            lo, hi = cfg["cut_in_drift"]
            duration = float(self._event_rng.uniform(lo, hi)) if hi > 0 else 0.0
            if duration > 0:
                u_lo, u_hi = cfg["cut_in_drift_speed"]
                self._drift_left[i] = duration
                sign = 1 if direction == LEFT else -1
                self._drift_speed[i] = sign * self._event_rng.uniform(u_lo, u_hi)
                self._drift_lane[i] = ego_lane
                self.traffic.mobil[i] = False
                self.events.append({"type": "cut_in_drift", "time": float(self.time),
                                    "vehicle": int(i), "gap": float(ahead[i]),
                                    "duration": duration})
            else:
                self._commit(i, ego_lane, float(ahead[i]))

    def _drift(self, dt: float, ahead: np.ndarray) -> None:
        """Advance the drifting drivers: heading control toward the drift's lateral speed,
        then commit (or give up) when the drift time is over."""
        drifting = self._drift_left >= 0
        if not np.any(drifting):
            return
        tr, frame, g = self.traffic, self._frame, self.geometry
        idx = np.flatnonzero(drifting)
        own = frame.nearest[idx]
        d = frame.d[idx, own]
        dpsi = frame.dpsi[idx, own]
        u = self._drift_speed[idx]
        # stop drifting sideways once the body would reach the lane line
        room = 0.5 * g.widths[own] - 0.5 * tr.width[idx] - np.abs(d)
        u = np.where(room > 0.05, u, 0.0)
        v = np.maximum(tr.speed[idx], 1.0)
        psi_goal = np.arcsin(np.clip(u / v, -0.3, 0.3))
        steer_left = np.arctan(tr.length[idx] * (psi_goal - dpsi) / (v * self.DRIFT_TAU))
        tr.steer_cmd[idx] = -steer_left  # world frame (y down): positive turns toward +y
        self._drift_left[idx] -= dt
        for i in idx[self._drift_left[idx] < 0]:
            tr.steer_cmd[i] = np.nan
            if (self._drift_lane[i] == self.ego_lane and not tr.crashed[i]
                    and 0.0 < ahead[i] < self.config["cut_in_gap"][1] + 10.0):
                self._commit(i, int(self._drift_lane[i]), float(ahead[i]))
            else:  # the ego is gone: give up, keep the lane
                self.intentions[i] = KEEP
                tr.mobil[i] = True
                self.events.append({"type": "cut_in_abandoned", "time": float(self.time),
                                    "vehicle": int(i)})

    def _commit(self, i: int, ego_lane: int, gap: float) -> None:
        tr = self.traffic
        self.events.append({"type": "cut_in", "time": float(self.time), "vehicle": int(i),
                            "gap": gap})
        tr.target_lane[i] = ego_lane
        tr.mobil[i] = False
        tr.lookahead_time[i] = self.COMMIT_LOOKAHEAD
        self._cutting[i] = True


class StopAndGoEnv(HighwayScenarioEnv):
    """Congestion waves: a fraction ``braking_rate`` of the drivers brake hard at random
    moments (hazard 0.1 /s, -4 to -6 m/s^2 for 1.5-3 s, when faster than 10 m/s), then recover
    with their IDM; the followers' reactions propagate the wave backward."""

    HAZARD = 0.1  # [1/s]
    COOLDOWN = 8.0  # [s]

    @classmethod
    def default_config(cls) -> dict:
        cfg = super().default_config()
        cfg.update({"braking_rate": 0.3, "lanes_count": 3, "vehicles_count": 40,
                    "vehicles_density": 1.5})
        return cfg

    def _spawn(self) -> None:
        super()._spawn()
        n = self.traffic.n
        self._wave_maker = self.np_random.random(n) < self.config["braking_rate"]
        self._wave_maker[0] = False
        self._brake_left = np.zeros(n)
        self._cooldown = self.np_random.uniform(0.0, self.COOLDOWN, n)

    def _scenario_tick(self, dt: float) -> None:
        tr = self.traffic
        braking = self._brake_left > 0
        self._brake_left = np.maximum(self._brake_left - dt, 0.0)
        released = braking & (self._brake_left <= 0)
        tr.accel_cmd[released] = np.nan
        self._cooldown = np.maximum(self._cooldown - dt, 0.0)
        start = (self._wave_maker & ~braking & (self._cooldown <= 0) & (tr.speed > 10.0)
                 & ~tr.crashed & (self._event_rng.random(tr.n) < self.HAZARD * dt))
        if np.any(start):
            k = int(start.sum())
            tr.accel_cmd[start] = -self._event_rng.uniform(4.0, 6.0, k)
            self._brake_left[start] = self._event_rng.uniform(1.5, 3.0, k)
            self._cooldown[start] = self.COOLDOWN
            for i in np.flatnonzero(start):
                self.events.append({"type": "hard_brake", "time": float(self.time),
                                    "vehicle": int(i), "decel": float(-tr.accel_cmd[i])})


class MergeEnv(HighwayScenarioEnv):
    """An on-ramp (lane id ``lanes_count``) whose acceleration lane ends alongside the right
    main lane; ramp vehicles must merge, main-road drivers yield by car following and MOBIL.
    Road geometry: docs/design/envs.md."""

    MERGE_X = 780.0  # [m] start of the acceleration lane
    TRANSITION = 80.0  # [m]
    OFFSET = 6.5  # [m] ramp approach distance from the acceleration lane
    AMPLITUDE = 3.25  # [m]

    @classmethod
    def default_config(cls) -> dict:
        cfg = super().default_config()
        cfg.update({
            "lanes_count": 3, "vehicles_count": 30, "initial_lane_id": 2, "duration": 25.0,
            "ramp_vehicles_count": 5,  # vehicles spawned on the ramp
            "merge_length": 120.0,  # [m] length of the acceleration lane
        })
        return cfg

    def _build_road(self):
        lanes = self.config["lanes_count"]
        limit = float(self.config["speed_limit"])
        w = StraightLane.DEFAULT_WIDTH
        geometry = straight_highway(lanes, ROAD_LENGTH, speed_limit=limit)
        net = RoadNetwork.straight_road_network(lanes, length=ROAD_LENGTH, speed_limit=limit)
        c, s = LineType.CONTINUOUS_LINE, LineType.STRIPED
        y_acc = lanes * w
        x_sine = self.MERGE_X - self.TRANSITION
        x_end = self.MERGE_X + float(self.config["merge_length"])
        approach = StraightLane([0, y_acc + self.OFFSET], [x_sine, y_acc + self.OFFSET],
                                line_types=[c, c], forbidden=True, speed_limit=limit)
        sine = SineLane(approach.position(x_sine, -self.AMPLITUDE),
                        approach.position(self.MERGE_X, -self.AMPLITUDE), self.AMPLITUDE,
                        np.pi / self.TRANSITION, np.pi / 2, line_types=[c, c], forbidden=True,
                        speed_limit=limit)
        accel = StraightLane([self.MERGE_X, y_acc], [x_end, y_acc], line_types=[s, c],
                             speed_limit=limit)
        net.add_lane("j", "k", approach)
        net.add_lane("k", "b", sine)
        net.add_lane("b", "c", accel)
        pts = [approach.position(s_, 0) for s_ in np.arange(0.0, x_sine, 50.0)]
        pts += [sine.position(s_, 0) for s_ in np.linspace(0.0, sine.length, 41)]
        pts += [accel.position(s_, 0) for s_ in np.linspace(0.0, accel.length, 5)[1:]]
        pts = np.array(pts)
        keep = np.concatenate([[True], np.diff(pts[:, 0]) > 1e-6])
        ramp = Lane(points=pts[keep], speed_limit=limit, left=lanes - 1, right=-1, ends=True)
        geometry = RoadGeometry(geometry.lanes + (ramp,))
        road = Road(network=net, np_random=self.np_random,
                    record_history=self.config["show_trajectories"])
        self.merge_end_x = x_end
        return geometry, road

    def _spawn(self) -> None:
        super()._spawn()
        tr = self.traffic
        ramp_id = self.main_lanes_count
        ramp = self.geometry.lanes[ramp_id]
        k = int(self.config["ramp_vehicles_count"])
        rng = self.np_random
        # staggered so that they reach the merge zone around when the ego does (~7 s)
        arrival = rng.uniform(3.0, 14.0, k)
        speed = rng.uniform(18.0, 24.0, k)
        x_start = self.MERGE_X - speed * arrival
        order = np.argsort(x_start)
        x_start = x_start[order]
        for i in range(1, k):  # keep 15 m+ between ramp vehicles
            x_start[i] = max(x_start[i], x_start[i - 1] + 15.0 + rng.uniform(0, 10))
        s_on_ramp = np.interp(x_start, ramp.points[:, 0], ramp.s_cum)
        x, y, h = to_cartesian(ramp, s_on_ramp, 0.0)
        add = make_traffic(
            k, x=x, y=y, heading=h, speed=speed[order], lane=ramp_id, target_lane=ramp_id,
            v0=float(self.config["speed_limit"]) * rng.uniform(0.8, 0.95, k), a=1.4, b=2.0, T=1.2,
            s0=2.0, politeness=0.0, b_safe=3.0, lookahead_time=1.2,
            # merging drivers take any safe gap (MOBIL threshold below any gain)
            lc_threshold=-10.0, lc_timer=0.5 * rng.integers(0, 2, k),
        )
        self.traffic = tr.concat(add)
        self.styles = np.concatenate([self.styles, np.full(k, 1)])
        self.intentions = np.concatenate([np.full(tr.n, KEEP), np.full(k, LEFT)]).astype(np.int64)
        self.ramp_vehicles = np.arange(tr.n, tr.n + k)
