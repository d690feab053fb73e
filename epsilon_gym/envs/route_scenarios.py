"""The route scenarios: Exit, LaneDrop and RampMerge (docs/design/envs.md, "Route scenarios").

Each has a ``Route`` the ego must complete in dense traffic with slow trucks and cut-ins; the
road depends on the config only (vector envs share it), episodes differ by the ego's start x.
Scenario ticks are batch-generic (batch shape ``()`` or ``(B,)``), masked array updates only.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from highway_env.road.lane import CircularLane, LineType, SineLane, StraightLane
from highway_env.road.road import Road, RoadNetwork

from ..traffic.frenet import to_cartesian
from ..traffic.idm import idm_acceleration
from ..traffic.neighbours import take_lane, take_vehicle
from ..traffic.road import LANE_WIDTH, Lane, RoadGeometry, straight_highway
from ..traffic.scene import Route
from ..traffic.sim import LANE_CHANGE_REACH
from ..traffic.state import KEEP, LEFT, Traffic, make_traffic
from .population import CAR_LENGTH, Trucks, check_population_fits, spawn_population
from .scenarios import ROAD_LENGTH, CutInEnv, CutInState, MergeEnv
from .world import Spawn, World

ROOM_BEHIND = 600.0  # [m] road behind the ego's earliest start, for the traffic behind it
C, S, N = LineType.CONTINUOUS_LINE, LineType.STRIPED, LineType.NONE
# the reward pays progress to the goal, not speed or survival (docs/envs.md, "Route scenarios")
ROUTE_DEFAULTS = {"route_reward": 1.0, "route_failure_reward": -1.0, "route_progress_reward": 1.0,
                  "high_speed_reward": 0.0, "normalize_reward": False, "vehicles_density": 1.5,
                  "truck_length": [12.0, 18.0], "truck_speed": [20.0, 24.0],
                  # the default kinematics features plus the route's (docs/envs.md)
                  "observation": {"type": "kinematics", "vehicles_count": 7,
                                  "features": ["presence", "x", "y", "vx", "vy", "cos_h",
                                               "sin_h", "route_distance", "route_changes"],
                                  "x_range": 100.0, "speed_range": 40.0,
                                  "route_range": 1000.0}}


def straight_segment(net: RoadNetwork, start: str, end: str, x0: float, x1: float,
                     lines: list[tuple[LineType, LineType]], speed_limit: float) -> None:
    """Add parallel straight lanes (lane i at y = i * LANE_WIDTH) from x0 to x1 [m] between
    the network nodes ``start`` and ``end``, lane i drawn with ``lines[i]`` (left, right)."""
    for i, line_types in enumerate(lines):
        net.add_lane(start, end, StraightLane([x0, i * LANE_WIDTH], [x1, i * LANE_WIDTH],
                                              line_types=list(line_types),
                                              speed_limit=speed_limit))


def main_lines(lanes: int, right_edge: LineType = C) -> list[tuple[LineType, LineType]]:
    """Line types of ``lanes`` main lanes: continuous left edge, striped between lanes."""
    return [(C if i == 0 else N, S if i < lanes - 1 else right_edge) for i in range(lanes)]


def sample_lanes(*parts, step: float = 10.0) -> np.ndarray:
    """Centre-line points of consecutive highway-env lanes, about ``step`` [m] apart."""
    pts = [part.position(s, 0.0) for part in parts
           for s in np.linspace(0.0, part.length, max(int(part.length / step), 1) + 1)]
    pts = np.array(pts)
    return pts[np.concatenate([[True], np.diff(pts[:, 0]) > 1e-6])]


def keep_safe_changes(world: World) -> None:
    """Undo lane changes MOBIL just started (the body still within 1 m of its lane centre)
    that are unsafe on the target lane: the new follower or the changer itself would brake
    harder than the changer's ``b_safe``. Gaps are measured along the target lane for both
    vehicles; ``traffic.sim``'s MOBIL places a neighbour on its own candidate lane, which
    misjudges gaps where lanes start at different x (the exit lane)."""
    tr, frame = world.traffic, world.frame
    lane, tgt = frame.nearest, tr.target_lane
    moving = (tr.active & tr.mobil & (tgt != lane) & (np.arange(tr.n) > 0)
              & (np.abs(take_lane(frame.d, lane)) < 1.0))
    if not np.any(moving):
        return
    lanes = frame.s.shape[-1]
    s_flat = frame.s.reshape(frame.s.shape[:-2] + (-1,))
    s_me = take_lane(frame.s, tgt)

    def on_target(j: np.ndarray) -> np.ndarray:  # vehicle j's s along my target lane
        return take_vehicle(s_flat, np.where(j >= 0, j * lanes + tgt, -1))

    def accel(f: np.ndarray, gap: np.ndarray, v_lead: np.ndarray) -> np.ndarray:
        p = {k: take_vehicle(np.broadcast_to(getattr(tr, k), tr.x.shape), f)
             for k in ("speed", "v0", "a", "b", "T", "s0", "delta", "b_max", "gap_offset")}
        return idm_acceleration(p["speed"], np.maximum(p["v0"], 0.1), gap,
                                p["speed"] - v_lead, np.maximum(p["a"], 0.1),
                                np.maximum(p["b"], 0.1), p["T"], p["s0"], p["delta"],
                                p["b_max"], p["gap_offset"])

    me = np.broadcast_to(np.arange(tr.n), tr.x.shape)
    half = 0.5 * np.broadcast_to(tr.length, tr.x.shape)
    lead, foll = take_lane(frame.leader, tgt), take_lane(frame.follower, tgt)
    gap_l = on_target(lead) - s_me - half - take_vehicle(half, lead)
    gap_f = s_me - on_target(foll) - half - take_vehicle(half, foll)
    b_safe = np.broadcast_to(tr.b_safe, tr.x.shape)
    unsafe = ((lead >= 0) & (accel(me, gap_l, take_vehicle(tr.speed, lead)) < -b_safe)) | (
        (foll >= 0) & (accel(foll, gap_f, tr.speed) < -b_safe))
    tr.target_lane = np.where(moving & unsafe, lane, tgt)


def clear_crashed(world: World) -> None:
    """Take the other drivers who crashed (into each other) out of the simulation (event
    ``cleared``), so that a crash never blocks the ego's route for the rest of the episode."""
    tr = world.traffic
    gone = tr.active & tr.crashed & (np.arange(tr.n) > 0)
    if np.any(gone):
        tr.active = tr.active & ~gone
        world.record("cleared", gone)
        world.refresh_frame()


@dataclass
class RouteState(CutInState):
    """Per vehicle (``batch + (N,)``): the cut-in state, ``incident_gap`` [m], how far ahead
    of the ego the driver who stops is chosen (the same in every slot; NaN: no incident), and
    ``stopped`` (that driver, once chosen)."""

    incident_gap: np.ndarray
    stopped: np.ndarray


class RouteScenarioEnv(CutInEnv):
    """Shared parts: the population with trucks (``truck_rate`` on ``TRUCK_LANES`` from the
    right) and assertive drivers (``assertive_rate``), CutIn-v0's drift-then-commit cut-ins
    into the ego's lane by a share ``cut_in_rate`` of the cars (none into ``_no_cut_in_lane``),
    the ego start x drawn from the config's distance range ``DISTANCE_KEY`` [m] before the
    scenario's anchor x (``_anchor_x``), and with probability ``incident_rate`` an incident:
    once the ego is ``incident_distance`` behind a driver in ``_incident_zone``, it stops."""

    DISTANCE_KEY = ""
    TRUCK_LANES = 2  # trucks spawn on this many rightmost main lanes
    CUT_IN_ROOM = 10.0  # [m] bumper gap a cutter needs ahead of it, to the ego's leader
    INCIDENT_DECEL = 4.0  # [m/s^2] the stopping driver's braking to its stop
    INCIDENT_WINDOW = 30.0  # [m] the stopping driver is incident_gap to this much more ahead

    @classmethod
    def default_config(cls) -> dict:
        cfg = super().default_config()
        cfg.update(ROUTE_DEFAULTS)
        cfg.update({"truck_rate": 0.35, "assertive_rate": 0.5, "cut_in_rate": 0.2,
                    "incident_rate": 0.5,  # probability of an incident per episode
                    "incident_distance": [80.0, 170.0]})  # [m] ego behind the stopping driver
        return cfg

    def _incident_zone(self) -> tuple[int, float, float]:
        """The lane id and the world x range [m] in which a driver may stop."""
        raise NotImplementedError

    def _incident_gap(self, n: int) -> np.ndarray:
        """Per-episode draw (after the rest of the spawn; none at rate 0): ``n`` copies of the
        incident distance [m], NaN without an incident."""
        gap, rate = np.nan, float(self.config["incident_rate"])
        if rate > 0 and self.np_random.random() < rate:
            gap = self.np_random.uniform(*self.config["incident_distance"])
        return np.full(n, gap)

    def _incident(self, world: World, eligible: np.ndarray) -> None:
        """In a world with an incident not yet started, the nearest ``eligible`` driver on the
        incident lane within the zone and incident_gap to incident_gap + ``INCIDENT_WINDOW``
        ahead of the ego stops (event ``incident``, ``gap`` its x ahead of the ego [m]); a
        stopped driver brakes at ``INCIDENT_DECEL`` to 0 and stays, MOBIL off."""
        tr, frame, sc = world.traffic, world.frame, world.scenario
        lane, x_lo, x_hi = self._incident_zone()
        gap = sc.incident_gap[..., :1]
        dx = tr.x - tr.x[..., :1]
        waiting = ~np.isnan(gap) & ~np.any(sc.stopped, axis=-1, keepdims=True)
        cand = (waiting & eligible & tr.active & (np.arange(tr.n) > 0) & (frame.nearest == lane)
                & (np.abs(take_lane(frame.d, frame.nearest)) < 1.0) & (tr.x >= x_lo)
                & (tr.x <= x_hi) & (dx >= gap) & (dx <= gap + self.INCIDENT_WINDOW))
        if np.any(cand):
            first = np.argmin(np.where(cand, dx, np.inf), axis=-1)[..., None]
            start = cand & (np.arange(tr.n) == first)
            sc.stopped = sc.stopped | start
            world.record("incident", start, gap=dx)
        if np.any(sc.stopped):
            tr.accel_cmd = np.where(sc.stopped, -self.INCIDENT_DECEL * (tr.speed > 0),
                                    tr.accel_cmd)
            tr.mobil = tr.mobil & ~sc.stopped

    def _no_cut_in_lane(self) -> int:
        """The lane id no driver cuts into while the ego drives on it (-1: none)."""
        return -1

    def _cut_ins(self, tr: Traffic) -> CutInState:
        """Fresh cut-in state: each car (no truck, not the ego) carries a cut-in with
        probability ``cut_in_rate`` (drawn after the population)."""
        pending = self.np_random.random(tr.n) < float(self.config["cut_in_rate"])
        pending &= np.asarray(tr.length) <= CAR_LENGTH
        pending[0] = False
        return CutInState.fresh(pending)

    def _route_state(self, tr: Traffic) -> RouteState:
        """The cut-in state, then the incident draw."""
        cut_ins = vars(self._cut_ins(tr))
        return RouteState(**cut_ins, incident_gap=self._incident_gap(tr.n),
                          stopped=np.zeros(tr.n, dtype=bool))

    def _scenario_tick(self, world: World, dt: float) -> None:
        """CutIn-v0's cut-ins, held back while the ego is on ``_no_cut_in_lane`` and for
        drivers with less than ``CUT_IN_ROOM`` to the ego's leader (no crash into it)."""
        sc, tr, frame = world.scenario, world.traffic, world.frame
        ego_lane = world.ego_lane[..., None]
        s_on = take_lane(frame.s, np.broadcast_to(ego_lane, tr.x.shape))  # along the ego lane
        lead = take_lane(frame.leader[..., :1, :], ego_lane)  # the ego's leader, batch + (1,)
        length = np.broadcast_to(tr.length, tr.x.shape)
        room = (take_vehicle(s_on, lead, fill=np.inf) - s_on
                - 0.5 * (take_vehicle(length, lead) + length))
        held = sc.pending & ((ego_lane == self._no_cut_in_lane()) | (room < self.CUT_IN_ROOM))
        sc.pending[held] = False
        super()._scenario_tick(world, dt)
        sc.pending[held] = True
        self._incident(world, ~(sc.pending | sc.drifting | sc.cutting))
        clear_crashed(world)

    def _anchor_x(self, config: dict) -> float:
        """World x [m] the start distances are measured to (from the config only)."""
        return ROOM_BEHIND + float(config[self.DISTANCE_KEY][1])

    def _trucks(self, config: dict) -> Trucks:
        lanes = int(config["lanes_count"])
        return Trucks(rate=float(config["truck_rate"]),
                      lanes=tuple(range(max(lanes - self.TRUCK_LANES, 0), lanes)),
                      length=tuple(config["truck_length"]), speed=tuple(config["truck_speed"]))

    def _check_config(self, config: dict) -> None:
        anchor = self._anchor_x(config)
        lo, hi = config[self.DISTANCE_KEY]
        extra = self._trucks(config).mean_extra_length
        for ego_x in (anchor - hi, anchor - lo):  # the earliest and the latest start
            check_population_fits(config, ego_x, ROAD_LENGTH, extra_gap=extra)

    def _draw_start_x(self) -> float:
        lo, hi = self.config[self.DISTANCE_KEY]
        return float(self._anchor_x(self.config) - self.np_random.uniform(lo, hi))

    def _population(self, main_lanes: list[int], ego_lane: int, ego_x: float):
        cfg = self.config
        return spawn_population(
            self.np_random, self.geometry, main_lanes, cfg["vehicles_count"],
            cfg["vehicles_density"], cfg["behind_fraction"], cfg["driver_styles"], ego_lane,
            ego_x, float(cfg["ego_speed"]), float(cfg["ego_desired_speed"]),
            trucks=self._trucks(cfg), assertive_rate=float(cfg["assertive_rate"]),
            gap_speeds=True)


@dataclass
class ExitState(RouteState):
    """Per vehicle (``batch + (N,)``): the route state and ``exiting``, whether the driver
    may take the off-ramp (False: it keeps out of it; False in padded slots)."""

    exiting: np.ndarray


class ExitEnv(RouteScenarioEnv):
    """4 lanes; the ego starts in one of the two left lanes and must take the off-ramp on the
    right (lane id ``lanes_count``): a deceleration lane beside the right lane ending at the
    gore ``exit_distance`` ahead, then a curve away to +y. Dense traffic, trucks on the right.
    Incidents stop a driver of the right main lane on the exit lane's approach."""

    DISTANCE_KEY = "exit_distance"
    RADIUS = 200.0  # [m] of the off-ramp's curve
    TURN = 0.35  # [rad] the curve's angle
    TAIL = 200.0  # [m] straight off-ramp after the curve
    END_MARGIN = 15.0  # [m] vehicles this close to the off-ramp's end leave the simulation
    HOLD_BEFORE = 50.0  # [m] non-exiting drivers keep the right lane from here to the gore
    INCIDENT_BEFORE = (150.0, -50.0)  # [m] incident zone, before the exit lane's start

    @classmethod
    def default_config(cls) -> dict:
        cfg = super().default_config()
        cfg.update({
            "lanes_count": 4, "vehicles_count": 64, "duration": 80.0,
            "exit_distance": [500.0, 1200.0],  # [m] from the ego's start to the gore
            "deceleration_length": 250.0,  # [m] of the exit lane beside the right lane
            "exit_rate": 0.2,  # share of the drivers who may take the off-ramp
            "incident_rate": 0.15,  # a stop on the exit's approach fails most routes
        })
        return cfg

    @property
    def gore_x(self) -> float:
        return self._anchor_x(self.config)

    @property
    def exit_start_x(self) -> float:
        return self.gore_x - float(self.config["deceleration_length"])

    def _check_config(self, config: dict) -> None:
        lo = float(config["exit_distance"][0])
        if float(config["deceleration_length"]) > lo:
            raise ValueError(
                f"config['deceleration_length'] = {config['deceleration_length']} is invalid: "
                f"expected at most exit_distance[0] = {lo} m (the exit lane starts ahead of "
                "the ego)")
        super()._check_config(config)

    def _build_road(self):
        lanes, limit = int(self.config["lanes_count"]), float(self.config["speed_limit"])
        x0, x1 = self.exit_start_x, self.gore_x
        y = lanes * LANE_WIDTH
        net = RoadNetwork()
        straight_segment(net, "a", "b", 0.0, x0, main_lines(lanes), limit)
        straight_segment(net, "b", "c", x0, x1, main_lines(lanes, S), limit)
        straight_segment(net, "c", "d", x1, ROAD_LENGTH, main_lines(lanes), limit)
        decel = StraightLane([x0, y], [x1, y], line_types=[N, C], speed_limit=limit)
        curve = CircularLane([x1, y + self.RADIUS], self.RADIUS, -np.pi / 2,
                             -np.pi / 2 + self.TURN, clockwise=True, line_types=[C, C],
                             speed_limit=limit)
        end = curve.position(curve.length, 0.0)
        heading = curve.heading_at(curve.length)
        tail = StraightLane(end, end + self.TAIL * np.array([np.cos(heading), np.sin(heading)]),
                            line_types=[C, C], speed_limit=limit)
        net.add_lane("b", "c", decel)
        net.add_lane("c", "x", curve)
        net.add_lane("x", "y", tail)
        main = list(straight_highway(lanes, ROAD_LENGTH, speed_limit=limit).lanes)
        main[-1] = replace(main[-1], right=lanes)
        ramp = Lane(points=sample_lanes(decel, curve, tail), speed_limit=limit, left=lanes - 1)
        road = Road(network=net, np_random=self.np_random,
                    record_history=self.config["show_trajectories"])
        return RoadGeometry(tuple(main) + (ramp,)), road

    def route(self) -> Route:
        return Route(goal_lanes=(self.main_lanes_count,), start_x=self.exit_start_x,
                     end_x=self.gore_x)

    def _spawn(self) -> Spawn:
        lane = self.config["initial_lane_id"]
        ego_lane = int(self.np_random.integers(2)) if lane is None else int(lane)
        ego_x = self._draw_start_x()
        tr, styles = self._population(list(range(self.main_lanes_count)), ego_lane, ego_x)
        cut_ins = self._cut_ins(tr)
        exiting = self.np_random.random(tr.n) < float(self.config["exit_rate"])
        exiting[0] = False
        state = ExitState(**vars(cut_ins), exiting=exiting,
                          incident_gap=self._incident_gap(tr.n),
                          stopped=np.zeros(tr.n, dtype=bool))
        return Spawn(tr, styles, np.full(tr.n, KEEP, dtype=np.int64), state)

    def _no_cut_in_lane(self) -> int:
        return self.main_lanes_count  # the exit lane

    def _incident_zone(self) -> tuple[int, float, float]:
        before, after = self.INCIDENT_BEFORE
        return self.main_lanes_count - 1, self.exit_start_x - before, self.exit_start_x - after

    def _scenario_tick(self, world: World, dt: float) -> None:
        super()._scenario_tick(world, dt)  # cut-ins
        tr, frame, sc = world.traffic, world.frame, world.scenario
        ramp = self.main_lanes_count
        other = tr.active & (np.arange(tr.n) > 0)
        # the end of the off-ramp: leave the simulation (no pile-up)
        gone = other & (frame.nearest == ramp) & (
            frame.s[..., ramp] > self.geometry.lanes[ramp].length - self.END_MARGIN)
        # drivers who do not exit keep out of the exit lane alongside it
        hold = ((frame.nearest == ramp - 1) & (tr.x > self.exit_start_x - self.HOLD_BEFORE)
                & (tr.x < self.gore_x) & ~world.scenario.exiting)
        tr.mobil = np.where(other & ~(sc.drifting | sc.cutting | sc.stopped), ~hold, tr.mobil)
        keep_safe_changes(world)
        if np.any(gone):
            tr.active = tr.active & ~gone
            world.record("exited", gone)
            world.refresh_frame()



class LaneDropEnv(RouteScenarioEnv):
    """A work zone: the rightmost of 4 lanes ends ``closure_distance`` ahead (an ending lane:
    its drivers merge left, polite drivers beside them let them in), a taper drawn after it.
    The ego starts in the closing lane with probability ``start_in_closing_lane``. Incidents
    stop a driver of the lane beside the closing lane near the closure."""

    DISTANCE_KEY = "closure_distance"
    TAPER = 60.0  # [m] drawn length of the taper after the closure
    SPAWN_MARGIN = 20.0  # [m] no vehicle spawns on the closing lane closer to its end
    INCIDENT_BEFORE = (200.0, -50.0)  # [m] incident zone (beside the closing lane), before it

    @classmethod
    def default_config(cls) -> dict:
        cfg = super().default_config()
        cfg.update({
            "lanes_count": 4, "vehicles_count": 64, "duration": 80.0,
            "closure_distance": [400.0, 900.0],  # [m] from the ego's start to the closure
            "start_in_closing_lane": 0.5,  # probability that the ego starts in the closing lane
        })
        return cfg

    @property
    def closure_x(self) -> float:
        return self._anchor_x(self.config)

    def _build_road(self):
        lanes, limit = int(self.config["lanes_count"]), float(self.config["speed_limit"])
        x1 = self.closure_x
        net = RoadNetwork()
        straight_segment(net, "a", "b", 0.0, x1, main_lines(lanes), limit)
        straight_segment(net, "b", "c", x1, ROAD_LENGTH, main_lines(lanes - 1), limit)
        y = (lanes - 1.5) * LANE_WIDTH  # the taper's middle, half a lane left of the closing lane
        half = 0.5 * LANE_WIDTH
        net.add_lane("b", "t", SineLane([x1, y], [x1 + self.TAPER, y], half, np.pi / self.TAPER,
                                        np.pi / 2, line_types=[N, C], speed_limit=limit))
        main = list(straight_highway(lanes, ROAD_LENGTH, speed_limit=limit).lanes)
        start = main[-1].points[0]
        main[-1] = replace(main[-1], points=np.array([start, [x1, start[1]]]), ends=True)
        road = Road(network=net, np_random=self.np_random,
                    record_history=self.config["show_trajectories"])
        return RoadGeometry(tuple(main)), road

    def route(self) -> Route:
        return Route(goal_lanes=tuple(range(self.main_lanes_count - 1)), start_x=self.closure_x,
                     end_x=self.closure_x)

    def _spawn(self) -> Spawn:
        lanes = self.main_lanes_count
        lane = self.config["initial_lane_id"]
        if lane is None:
            closing = self.np_random.random() < float(self.config["start_in_closing_lane"])
            lane = lanes - 1 if closing else int(self.np_random.integers(lanes - 1))
        ego_x = self._draw_start_x()
        tr, styles = self._population(list(range(lanes)), int(lane), ego_x)
        # the population is drawn over the whole road: none past the closing lane's end
        keep = ~((tr.lane == lanes - 1) & (tr.x > self.closure_x - self.SPAWN_MARGIN))
        keep[0] = True
        tr = tr.select(np.flatnonzero(keep))
        return Spawn(tr, styles[keep], np.full(tr.n, KEEP, dtype=np.int64), self._route_state(tr))

    def _no_cut_in_lane(self) -> int:
        return self.main_lanes_count - 1  # the closing lane

    def _incident_zone(self) -> tuple[int, float, float]:
        before, after = self.INCIDENT_BEFORE
        return self.main_lanes_count - 2, self.closure_x - before, self.closure_x - after


@dataclass
class RampMergeState:
    """Per vehicle (``batch + (N,)``): the hidden ``yielding`` intention (False in padded
    slots) and the IDM ``T`` [s], ``s0`` [m], ``v0`` [m/s] a non-yielder returns to once no
    merger is beside it, and the incident's ``incident_gap`` and ``stopped`` (``RouteState``)."""

    yielding: np.ndarray
    T: np.ndarray
    s0: np.ndarray
    v0: np.ndarray
    incident_gap: np.ndarray
    stopped: np.ndarray


class RampMergeEnv(MergeEnv, RouteScenarioEnv):
    """Merge-v0's road; the ego starts on the ramp ``ramp_distance`` before the acceleration
    lane and must merge into dense main-road traffic before its end. Main-road drivers carry a
    hidden intention: yielders (``yield_rate``) open a gap (courtesy), the others close it.
    Incidents stop a driver of the right main lane just past the acceleration lane."""

    DISTANCE_KEY = "ramp_distance"
    TRUCK_LANES = 1
    CLOSE_T = 0.4  # [s] a non-yielder's time headway while a merger is beside it
    CLOSE_S0 = 1.0  # [m] ... its minimum gap
    CLOSE_SPEEDUP = 6.0  # [m/s] ... and how much faster it wants to go
    BESIDE = (-10.0, 40.0)  # [m] along the ramp: a merger this far behind / ahead is beside
    INCIDENT_PAST = (0.0, 100.0)  # [m] incident zone, past the acceleration lane's end

    @classmethod
    def default_config(cls) -> dict:
        cfg = super().default_config()
        cfg.update({
            "lanes_count": 3, "vehicles_count": 60, "duration": 30.0, "initial_lane_id": None,
            "ramp_vehicles_count": 1, "merge_length": 100.0, "ego_speed": 22.0,
            "assertive_rate": 0.0, "cut_in_rate": 0.0,
            "ramp_distance": [150.0, 300.0],  # [m] from the ego's start to the acceleration lane
            "yield_rate": 0.3,  # share of the main-road drivers who let a merger in
        })
        return cfg

    def _anchor_x(self, config: dict) -> float:
        return self.MERGE_X

    def _check_config(self, config: dict) -> None:
        if config["initial_lane_id"] is not None:
            raise ValueError(f"config['initial_lane_id'] = {config['initial_lane_id']!r} is "
                             "invalid: expected null (RampMerge-v0's ego starts on the ramp)")
        if float(config["cut_in_rate"]) != 0.0:
            raise ValueError(f"config['cut_in_rate'] = {config['cut_in_rate']!r} is invalid: "
                             "expected 0 (RampMerge-v0 has no cut-ins: its ego is on the ramp)")
        lo, hi = config["ramp_distance"]
        if lo <= self.TRANSITION or hi > self.MERGE_X - 10.0:
            raise ValueError(
                f"config['ramp_distance'] = {config['ramp_distance']!r} is invalid: expected "
                f"[low, high] with {self.TRANSITION:g} < low and high <= {self.MERGE_X - 10:g} "
                "m (the ego starts on the straight approach)")
        RouteScenarioEnv._check_config(self, config)

    def route(self) -> Route:
        return Route(goal_lanes=tuple(range(self.main_lanes_count)), start_x=self.MERGE_X,
                     end_x=self.MERGE_X + float(self.config["merge_length"]))

    def _spawn(self) -> Spawn:
        lanes = self.main_lanes_count
        ego_x = self._draw_start_x()
        tr, styles = self._population(list(range(lanes)), lanes, ego_x)
        n = tr.n
        yielding = self.np_random.random(n) < float(self.config["yield_rate"])
        yielding[0] = False
        politeness = np.asarray(tr.politeness)
        tr.politeness = np.where(yielding, np.maximum(politeness, 0.5), 0.0)
        tr.politeness[0] = politeness[0]
        tr = tr.concat(self._ramp_vehicles(ego_x))
        k = tr.n - n
        pad = np.zeros(k, dtype=bool)
        state = RampMergeState(np.concatenate([yielding, pad]), np.array(tr.T), np.array(tr.s0),
                               np.array(tr.v0), self._incident_gap(tr.n),
                               np.zeros(tr.n, dtype=bool))
        intentions = np.concatenate([np.full(n, KEEP), np.full(k, LEFT)]).astype(np.int64)
        return Spawn(tr, np.concatenate([styles, np.full(k, 1)]), intentions, state)

    def _ramp_vehicles(self, ego_x: float):
        """``ramp_vehicles_count`` merging drivers on the ramp ahead of the ego, 25-45 m
        apart (they take any safe gap: MOBIL threshold below any gain)."""
        k = int(self.config["ramp_vehicles_count"])
        rng = self.np_random
        ramp_id = self.main_lanes_count
        ramp = self.geometry.lanes[ramp_id]
        x = ego_x + np.cumsum(rng.uniform(25.0, 45.0, k))
        xs, ys, hs = to_cartesian(ramp, np.interp(x, ramp.points[:, 0], ramp.s_cum), 0.0)
        limit = float(self.config["speed_limit"])
        return make_traffic(
            k, x=xs, y=ys, heading=hs, speed=rng.uniform(18.0, 24.0, k), lane=ramp_id,
            target_lane=ramp_id, v0=limit * rng.uniform(0.8, 0.95, k), a=1.4, b=2.0, T=1.2,
            s0=2.0, politeness=0.0, b_safe=3.0, lookahead_time=1.2, lc_threshold=-10.0,
            lc_timer=0.5 * rng.integers(0, 2, k))

    def _scenario_tick(self, world: World, dt: float) -> None:
        tr, frame, st = world.traffic, world.frame, world.scenario
        ramp, right = self.main_lanes_count, self.main_lanes_count - 1
        reach = LANE_CHANGE_REACH * self.geometry.lanes[right].width
        s_ramp = frame.s[..., ramp]
        lo, hi = self.BESIDE

        def merger(idx: np.ndarray, lo: float, hi: float) -> np.ndarray:
            ds = take_vehicle(s_ramp, idx) - s_ramp
            d = take_vehicle(frame.d[..., right], idx)
            return (idx >= 0) & (np.abs(d) < reach) & (ds >= lo) & (ds <= hi)

        beside = merger(frame.leader[..., ramp], 0.0, hi) | merger(frame.follower[..., ramp], lo,
                                                                   0.0)
        stubborn = tr.active & ~st.yielding & (np.arange(tr.n) > 0)
        stubborn &= frame.nearest != ramp
        close = stubborn & (frame.nearest == right) & beside
        tr.T = np.where(stubborn, np.where(close, self.CLOSE_T, st.T), tr.T)
        tr.s0 = np.where(stubborn, np.where(close, self.CLOSE_S0, st.s0), tr.s0)
        tr.v0 = np.where(stubborn, np.where(close, st.v0 + self.CLOSE_SPEEDUP, st.v0), tr.v0)
        self._incident(world, np.ones(tr.x.shape, dtype=bool))
        clear_crashed(world)

    def _incident_zone(self) -> tuple[int, float, float]:
        end = self.MERGE_X + float(self.config["merge_length"])
        lo, hi = self.INCIDENT_PAST
        return self.main_lanes_count - 1, end + lo, end + hi
