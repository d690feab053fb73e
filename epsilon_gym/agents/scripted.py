"""Scripted baselines: ``random``, ``idm`` (IDM + MOBIL ego in the semantic action space) and the
constant policies ``keep-accelerate`` (semantic action 0) and ``zero`` (zero continuous action)."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np

from ..planners.route import lane_change_open, settles_before_end, urgency
from ..traffic.ego_control import ACCELERATE, DECELERATE, EGO_PARAMS, action_index
from ..traffic.from_scene import traffic_from_scene
from ..traffic.idm import idm_acceleration
from ..traffic.neighbours import lane_frame
from ..traffic.road import RoadGeometry
from ..traffic.route import route_lanes
from ..traffic.scene import Scene
from ..traffic.sim import driver_accelerations
from ..traffic.state import KEEP, LEFT, RIGHT

DROP_BACK_HEADWAY = 1.5  # [s] a target-lane follower this close blocks a change ...
DROP_BACK_SPEED = 3.0  # [m/s] ... unless it is faster than the ego by more than this


class RandomAgent:
    """Uniformly random actions from ``env.action_space``, seeded by ``reset``."""

    def __init__(self) -> None:
        self.space: gym.Space | None = None

    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        self.space = env.action_space
        self.space.seed(seed)

    def act(self, observation, info: dict):
        return self.space.sample()


def require_action_type(env: gym.Env, agent: str, kind: str) -> None:
    """``ValueError`` unless ``env`` uses the action type ``kind`` (e.g. "semantic")."""
    used = env.unwrapped.config["action"]["type"]
    if used != kind:
        raise ValueError(f"agent {agent!r} acts in the {kind!r} action space; this env uses "
                         f"{used!r}. Make the env with config={{'action': {{'type': {kind!r}}}}}")


class ConstantSemanticAgent:
    """Always the same semantic action (``traffic.ego_control.action_index(lateral, lon)``)."""

    def __init__(self, action: int = 0, name: str = "keep-accelerate") -> None:
        self.action, self.name = int(action), name

    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        require_action_type(env, self.name, "semantic")

    def act(self, observation, info: dict) -> int:
        return self.action


def keep_accelerate() -> ConstantSemanticAgent:
    """``keep-accelerate``: keep lane, accelerate (semantic action 0: the ego controller's IDM
    car following toward the desired speed); the constant policy learners tend to collapse to."""
    return ConstantSemanticAgent(action_index(KEEP, ACCELERATE), "keep-accelerate")


class ZeroAgent:
    """``zero``: the zero action of a ``continuous`` env (no acceleration, no steering)."""

    def __init__(self) -> None:
        self.space: gym.Space | None = None

    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        require_action_type(env, "zero", "continuous")
        self.space = env.action_space

    def act(self, observation, info: dict) -> np.ndarray:
        return np.zeros(self.space.shape, dtype=self.space.dtype)


class IdmAgent:
    """IDM car following + MOBIL lane changes for the ego, from the perceived scene.

    Longitudinal: always ``accelerate`` (the ego controller's IDM toward the reference speed).
    Lateral: MOBIL (politeness 0.5 toward the other drivers, threshold 0.2 m/s^2, safe braking
    2 m/s^2) evaluated with ``traffic.sim`` on the perceived vehicles; an ongoing lane change
    is continued until the ego reaches the target lane. With a route (``Scene.route``), a goal
    bias: the incentive of the lane one change closer to the goal gets ``route_bias_base`` +
    ``route_bias`` x urgency [m/s^2] (``planners.route.urgency``: rising as the distance left
    shrinks), a lane farther from it loses as much, and is forbidden once its urgency is above
    zero; MOBIL's safety criterion still decides whether a gap is taken, and a due change that
    is blocked makes the ego decelerate to drop back into a gap (``_route_choice``).
    """

    MOBIL = dict(politeness=0.5, lc_threshold=0.2, b_safe=2.0)

    def __init__(self, route_bias_base: float = 0.3, route_bias: float = 2.0,
                 route_lc_distance: float = 150.0, route_horizon: float = 400.0,
                 route_max_urgency: float = 3.0, gap_seek_urgency: float = 0.5) -> None:
        self.env = None
        self.route_bias_base, self.route_bias = float(route_bias_base), float(route_bias)
        self.route_lc_distance, self.route_horizon = float(route_lc_distance), float(route_horizon)
        self.route_max_urgency = float(route_max_urgency)
        self.gap_seek_urgency = float(gap_seek_urgency)
        self._one_sided: dict = {}

    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        require_action_type(env, "idm", "semantic")
        self.env = env.unwrapped
        self._one_sided.clear()

    def act(self, observation, info: dict) -> int:
        scene = self.env.perceive()
        e = scene.ego
        road = scene.road
        if e.target_lane != e.lane:  # finish the ongoing lane change
            lateral = LEFT if road.lanes[e.lane].left == e.target_lane else RIGHT
            return action_index(lateral, ACCELERATE)
        tr = traffic_from_scene(scene)
        tr.mobil[0] = True
        tr.lc_timer[0] = 0.0
        for k, v in self.MOBIL.items():
            getattr(tr, k)[0] = v
        lon = ACCELERATE
        if scene.route is None:
            choice = self._mobil(road, tr)
        else:
            choice, lon = self._route_choice(scene, tr)
        lateral = KEEP
        if choice != e.lane:
            lateral = LEFT if road.lanes[e.lane].left == choice else RIGHT
        return action_index(lateral, lon)

    @staticmethod
    def _mobil(road: RoadGeometry, tr) -> int:
        """The ego's MOBIL lane choice on ``road`` (its thresholds in ``tr``)."""
        return int(driver_accelerations(road, tr, lane_frame(road, tr)).target_lane[0])

    def _route_choice(self, scene: Scene, tr) -> tuple[int, int]:
        """(lane, longitudinal action): MOBIL with the goal bias, one side at a time (the side
        toward the goal first; the bias enters as a lower (toward) or higher (away) MOBIL
        threshold on a copy of the road whose ego lane keeps only that side's link). When the
        change toward the goal is due (urgency >= ``gap_seek_urgency``) but the ego does not fit
        behind that lane's leader, ``decelerate`` to drop back into a gap."""
        e, road = scene.ego, scene.road
        lanes = route_lanes(scene.route, road)
        dist = lanes.distance(e.x)
        here = int(lanes.changes[e.lane])
        sides = [(s, int(getattr(road.lanes[e.lane], s))) for s in ("left", "right")]
        sides = [(s, ln) for s, ln in sides
                 if ln >= 0 and lane_change_open(road, e.lane, ln, e.x)
                 and settles_before_end(lanes, e.lane, ln, e.x, e.speed)]
        sides.sort(key=lambda side: int(lanes.changes[side[1]]))
        thr = self.MOBIL["lc_threshold"]
        for side, lane in sides:
            delta = int(lanes.changes[lane]) - here  # -1 toward the goal, +1 away
            u = float(self._urgency(dist, max(here, int(lanes.changes[lane]))))
            bias = self.route_bias_base + self.route_bias * u
            if delta > 0 and u > 0:
                continue  # away from the goal near it
            tr.lc_threshold[0] = thr + delta * bias
            if self._mobil(self._one_side(road, e.lane, side), tr) == lane:
                return lane, ACCELERATE
            if delta < 0 and u >= self.gap_seek_urgency and self._drop_back(road, tr, lane):
                return e.lane, DECELERATE
        return e.lane, ACCELERATE

    @staticmethod
    def _drop_back(road: RoadGeometry, tr, lane: int) -> bool:
        """Whether slowing down opens the way into ``lane``: the ego would brake harder than its
        safe deceleration behind that lane's leader (IDM with the ego's parameters), or that
        lane's follower is within ``DROP_BACK_HEADWAY`` of it and not much faster (slowing
        lets it pass)."""
        frame = lane_frame(road, tr)
        lead, foll = int(frame.leader[0, lane]), int(frame.follower[0, lane])
        v = tr.speed[0]
        if lead >= 0:
            gap = frame.s[lead, lane] - frame.s[0, lane] - 0.5 * (tr.length[0] + tr.length[lead])
            p = EGO_PARAMS
            a = idm_acceleration(v, tr.v0[0], gap, v - tr.speed[lead], p["a"], p["b"], p["T"],
                                 p["s0"], p["delta"], p["b_max"])
            if a < -tr.b_safe[0]:
                return True
        if foll >= 0:
            gap = frame.s[0, lane] - frame.s[foll, lane] - 0.5 * (tr.length[0] + tr.length[foll])
            return bool(gap < DROP_BACK_HEADWAY * tr.speed[foll]
                        and v > tr.speed[foll] - DROP_BACK_SPEED)
        return False

    def _urgency(self, distance: float, changes: int) -> float:
        return float(urgency(distance, changes, self.route_lc_distance, self.route_horizon,
                             self.route_max_urgency))

    def _one_side(self, road: RoadGeometry, lane: int, side: str) -> RoadGeometry:
        """``road`` with lane ``lane``'s link on the other side removed (cached per road)."""
        k = (id(road), lane, side)
        if k not in self._one_sided:
            other = "right" if side == "left" else "left"
            lanes = list(road.lanes)
            lanes[lane] = dataclasses.replace(lanes[lane], **{other: -1})
            self._one_sided[k] = (road, RoadGeometry(tuple(lanes)))
        return self._one_sided[k][1]
