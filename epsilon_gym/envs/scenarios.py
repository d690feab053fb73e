"""The four scenarios: Highway, CutIn, Merge and StopAndGo (docs/design/envs.md).

``_spawn`` returns one unbatched ``Spawn``; ``_scenario_tick`` is batch-generic (batch shape
``()`` or ``(B,)``), masked array updates only, drawing from ``World.uniform``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import IntEnum

import numpy as np
from highway_env.road.lane import LineType, SineLane, StraightLane
from highway_env.road.road import Road, RoadNetwork

from ..traffic.frenet import to_cartesian
from ..traffic.neighbours import take_lane
from ..traffic.road import Lane, RoadGeometry, straight_highway
from ..traffic.state import KEEP, LEFT, RIGHT, make_traffic
from .base import EpsilonEnv
from .population import check_population_fits, spawn_population
from .world import Spawn, World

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

    def _spawn(self) -> Spawn:
        cfg = self.config
        ego_lane = self._ego_lane_choice()
        traffic, styles = spawn_population(
            self.np_random, self.geometry, list(range(self.main_lanes_count)),
            cfg["vehicles_count"], cfg["vehicles_density"], cfg["behind_fraction"],
            cfg["driver_styles"], ego_lane, self.EGO_X, float(cfg["ego_speed"]),
            float(cfg["ego_desired_speed"]),
        )
        return Spawn(traffic, styles, np.full(traffic.n, KEEP, dtype=np.int64))


class Stream(IntEnum):
    """The counter-based event streams (``World.uniform``) of the scenarios' random draws."""

    CUT_IN_HAZARD = 1
    DRIFT_DURATION = 2
    DRIFT_SPEED = 3
    BRAKE_HAZARD = 4
    BRAKE_DECEL = 5
    BRAKE_DURATION = 6


@dataclass
class CutInState:
    """Per-vehicle cut-in state, shapes ``batch + (N,)`` (a zero / False slot is inert):
    ``pending`` (carries a cut-in not yet tried), ``drifting`` / ``cutting`` (in the drift /
    commit phase), ``drift_left`` [s] drift time left, ``drift_speed`` [m/s] signed lateral
    drift speed (left-positive), ``drift_lane`` the ego lane the drift aims at."""

    pending: np.ndarray
    drifting: np.ndarray
    cutting: np.ndarray
    drift_left: np.ndarray
    drift_speed: np.ndarray
    drift_lane: np.ndarray

    @classmethod
    def fresh(cls, pending: np.ndarray) -> CutInState:
        n = pending.shape[-1]
        return cls(pending=pending.astype(bool), drifting=np.zeros(n, dtype=bool),
                   cutting=np.zeros(n, dtype=bool), drift_left=np.zeros(n),
                   drift_speed=np.zeros(n), drift_lane=np.zeros(n, dtype=np.int64))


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

    def _spawn(self) -> Spawn:
        spawn = super()._spawn()
        pending = self.np_random.random(spawn.traffic.n) < self.config["cut_in_rate"]
        pending[0] = False
        return replace(spawn, scenario=CutInState.fresh(pending))

    def _scenario_tick(self, world: World, dt: float) -> None:
        tr, frame, cfg, sc = world.traffic, world.frame, self.config, world.scenario
        g = world.geometry
        lane = frame.nearest
        ego_lane = np.broadcast_to(world.ego_lane[..., None], lane.shape)
        # finished cut-ins: hand back to MOBIL
        done = sc.cutting & (lane == tr.target_lane)
        if np.any(done):
            tr.mobil[done] = True
            tr.lc_timer[done] = 5.0
            tr.lookahead_time[done] = 1.2
            world.intentions[done] = KEEP
            sc.cutting[done] = False
        s_ego_lane = take_lane(frame.s, ego_lane)
        ahead = s_ego_lane - s_ego_lane[..., :1] - 0.5 * (tr.length + tr.length[..., :1])
        self._drift(world, dt, ahead, ego_lane)
        left = g.left_ids[lane] == ego_lane
        gap_lo, gap_hi = cfg["cut_in_gap"]
        ready = (sc.pending & tr.active & (left | (g.right_ids[lane] == ego_lane))
                 & (lane == tr.target_lane) & ~tr.crashed & (ahead > gap_lo) & (ahead < gap_hi)
                 & (tr.speed > tr.speed[..., :1] - cfg["cut_in_max_speed_deficit"]))
        if not np.any(ready):
            return
        ready &= world.uniform(Stream.CUT_IN_HAZARD) < cfg["cut_in_hazard"] * dt
        if not np.any(ready):
            return
        sc.pending[ready] = False
        world.intentions[ready] = np.where(left, LEFT, RIGHT)[ready]
        lo, hi = cfg["cut_in_drift"]
        duration = lo + (hi - lo) * world.uniform(Stream.DRIFT_DURATION) if hi > 0 else 0.0
        drift = ready & (duration > 0)
        if np.any(drift):
            u_lo, u_hi = cfg["cut_in_drift_speed"]
            speed = u_lo + (u_hi - u_lo) * world.uniform(Stream.DRIFT_SPEED)
            sc.drifting[drift] = True
            sc.drift_left[drift] = np.broadcast_to(duration, drift.shape)[drift]
            sc.drift_speed[drift] = np.where(left, speed, -speed)[drift]
            sc.drift_lane[drift] = ego_lane[drift]
            tr.mobil[drift] = False
            world.record("cut_in_drift", drift, gap=ahead, duration=duration)
        self._commit(world, ready & ~drift, ego_lane, ahead)

    def _drift(self, world: World, dt: float, ahead: np.ndarray, ego_lane: np.ndarray) -> None:
        """Advance the drifting drivers: heading control toward the drift's lateral speed,
        then commit (or give up) when the drift time is over."""
        sc = world.scenario
        drifting = sc.drifting
        if not np.any(drifting):
            return
        tr, frame, g = world.traffic, world.frame, world.geometry
        own = frame.nearest
        d = take_lane(frame.d, own)
        dpsi = take_lane(frame.dpsi, own)
        # stop drifting sideways once the body would reach the lane line
        room = 0.5 * g.widths[own] - 0.5 * tr.width - np.abs(d)
        u = np.where(room > 0.05, sc.drift_speed, 0.0)
        v = np.maximum(tr.speed, 1.0)
        psi_goal = np.arcsin(np.clip(u / v, -0.3, 0.3))
        steer_left = np.arctan(tr.length * (psi_goal - dpsi) / (v * self.DRIFT_TAU))
        # world frame (y down): positive turns toward +y
        tr.steer_cmd[drifting] = -steer_left[drifting]
        sc.drift_left[drifting] -= dt
        over = drifting & (sc.drift_left < 0)
        if not np.any(over):
            return
        sc.drifting[over] = False
        tr.steer_cmd[over] = np.nan
        commit = (over & (sc.drift_lane == ego_lane) & ~tr.crashed & (ahead > 0.0)
                  & (ahead < self.config["cut_in_gap"][1] + 10.0))
        give_up = over & ~commit  # the ego is gone: give up, keep the lane
        world.intentions[give_up] = KEEP
        tr.mobil[give_up] = True
        world.record("cut_in_abandoned", give_up)
        self._commit(world, commit, ego_lane, ahead)

    def _commit(self, world: World, mask: np.ndarray, ego_lane: np.ndarray,
                gap: np.ndarray) -> None:
        """The drivers in ``mask`` steer sharply into the ego's lane ``ego_lane`` (per
        vehicle); ``gap`` [m] their bumper gap ahead of the ego."""
        if not np.any(mask):
            return
        tr = world.traffic
        world.record("cut_in", mask, gap=gap)
        tr.target_lane[mask] = ego_lane[mask]
        tr.mobil[mask] = False
        tr.lookahead_time[mask] = self.COMMIT_LOOKAHEAD
        world.scenario.cutting[mask] = True


@dataclass
class StopAndGoState:
    """Per-vehicle braking-wave state, shapes ``batch + (N,)`` (a zero / False slot is inert):
    ``wave_maker`` (brakes hard at random moments), ``brake_left`` [s] of the current hard
    braking, ``cooldown`` [s] until the next one may start."""

    wave_maker: np.ndarray
    brake_left: np.ndarray
    cooldown: np.ndarray


class StopAndGoEnv(HighwayScenarioEnv):
    """Congestion waves: a fraction ``braking_rate`` of the drivers brake hard at random
    moments (hazard 0.1 /s, -4 to -6 m/s^2 for 1.5-3 s, when faster than 10 m/s), then recover
    with their IDM; the followers' reactions propagate the wave backward."""

    HAZARD = 0.1  # [1/s]
    COOLDOWN = 8.0  # [s]
    DECEL = (4.0, 6.0)  # [m/s^2]
    DURATION = (1.5, 3.0)  # [s]

    @classmethod
    def default_config(cls) -> dict:
        cfg = super().default_config()
        cfg.update({"braking_rate": 0.3, "lanes_count": 3, "vehicles_count": 40,
                    "vehicles_density": 1.5})
        return cfg

    def _spawn(self) -> Spawn:
        spawn = super()._spawn()
        n = spawn.traffic.n
        wave_maker = self.np_random.random(n) < self.config["braking_rate"]
        wave_maker[0] = False
        cooldown = self.np_random.uniform(0.0, self.COOLDOWN, n)
        return replace(spawn, scenario=StopAndGoState(wave_maker, np.zeros(n), cooldown))

    def _scenario_tick(self, world: World, dt: float) -> None:
        tr, sc = world.traffic, world.scenario
        braking = sc.brake_left > 0
        sc.brake_left[...] = np.maximum(sc.brake_left - dt, 0.0)
        released = braking & (sc.brake_left <= 0)
        tr.accel_cmd[released] = np.nan
        sc.cooldown[...] = np.maximum(sc.cooldown - dt, 0.0)
        start = (sc.wave_maker & ~braking & (sc.cooldown <= 0) & (tr.speed > 10.0)
                 & ~tr.crashed & tr.active)
        if not np.any(start):
            return
        start &= world.uniform(Stream.BRAKE_HAZARD) < self.HAZARD * dt
        if not np.any(start):
            return
        (d_lo, d_hi), (t_lo, t_hi) = self.DECEL, self.DURATION
        decel = d_lo + (d_hi - d_lo) * world.uniform(Stream.BRAKE_DECEL)
        tr.accel_cmd[start] = -decel[start]
        sc.brake_left[start] = (t_lo + (t_hi - t_lo) * world.uniform(Stream.BRAKE_DURATION))[start]
        sc.cooldown[start] = self.COOLDOWN
        world.record("hard_brake", start, decel=decel)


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

    def _spawn(self) -> Spawn:
        spawn = super()._spawn()
        tr = spawn.traffic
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
        for i in range(1, k):  # keep 15 m+ between ramp vehicles (spawn only, k is small)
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
        self.ramp_vehicles = np.arange(tr.n, tr.n + k)
        return Spawn(
            tr.concat(add), np.concatenate([spawn.styles, np.full(k, 1)]),
            np.concatenate([np.full(tr.n, KEEP), np.full(k, LEFT)]).astype(np.int64))
