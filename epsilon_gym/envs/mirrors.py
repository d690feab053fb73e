"""highway-env ``Road`` and ``Vehicle`` objects that read the env's traffic arrays.

``EpsilonEnv.road`` is a ``TrafficRoad`` whose ``vehicles`` are ``TrafficVehicle`` views of the
active vehicles of ``env.traffic``: position, heading, speed, crashed and lane are read from the
arrays on every access (never stale, nothing synced on the step's hot path) and are read-only.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from highway_env.road.road import Road
from highway_env.vehicle.graphics import VehicleGraphics
from highway_env.vehicle.kinematics import Vehicle

# render colour of each driver style (traffic.drivers.STYLE_NAMES: timid, normal, aggressive)
STYLE_COLORS = {0: (190, 150, 255), 1: VehicleGraphics.BLUE, 2: (255, 140, 50)}


def _read_only(name: str, field: str):
    def setter(self, value) -> None:
        raise AttributeError(
            f"TrafficVehicle.{name} is read-only: it reads env.traffic.{field}[{self.index}]; "
            "the traffic arrays are the env's state")
    return setter


class TrafficVehicle(Vehicle):
    """Vehicle ``index`` of ``env.traffic`` as a highway-env ``Vehicle`` (what highway-env's
    renderer, rl-agents and user code read). ``position`` [m] (world frame), ``heading``
    [rad], ``speed`` [m/s], ``crashed``, ``lane_index``/``lane`` (highway-env's closest lane)
    and ``color`` (ego, driver style, or red once crashed) come from the arrays on access."""

    def __init__(self, road: TrafficRoad, index: int) -> None:
        # Vehicle.__init__ would assign the state attributes, which are array views here.
        self.road, self.env, self.index = road, road.env, int(index)
        tr = road.env.traffic
        self.LENGTH, self.WIDTH = float(tr.length[index]), float(tr.width[index])
        self.diagonal = float(np.hypot(self.LENGTH, self.WIDTH))
        self.prediction_type = "constant_steering"
        self.action = {"steering": 0.0, "acceleration": 0.0}
        self.collidable = self.solid = self.check_collisions = True
        self.hit = False
        self.impact = None
        self.log: list = []
        self.history: deque = deque(maxlen=self.HISTORY_SIZE)
        self.goal = None

    position = property(
        lambda self: np.array([self.env.traffic.x[self.index], self.env.traffic.y[self.index]],
                              dtype=np.float64), _read_only("position", "x/y"))
    heading = property(lambda self: float(self.env.traffic.heading[self.index]),
                       _read_only("heading", "heading"))
    speed = property(lambda self: float(self.env.traffic.speed[self.index]),
                     _read_only("speed", "speed"))
    crashed = property(lambda self: bool(self.env.traffic.crashed[self.index]),
                       _read_only("crashed", "crashed"))

    @property
    def lane_index(self):
        """highway-env's ``(from, to, id)`` of the network lane closest to the vehicle."""
        return self.road.network.get_closest_lane_index(self.position, self.heading)

    @lane_index.setter
    def lane_index(self, value) -> None:
        _read_only("lane_index", "lane")(self, value)

    @property
    def lane(self):
        return self.road.network.get_lane(self.lane_index)

    @lane.setter
    def lane(self, value) -> None:
        _read_only("lane", "lane")(self, value)

    @property
    def color(self):
        """Render colour: None once crashed (highway-env draws it red), the ego colour for the
        ego, else the driver style's colour."""
        if self.crashed:
            return None
        if self.index == 0:
            return VehicleGraphics.EGO_COLOR
        return STYLE_COLORS.get(int(self.env.styles[self.index]), VehicleGraphics.BLUE)

    def act(self, action=None) -> None:
        raise NotImplementedError("TrafficVehicle mirrors env.traffic; the traffic is moved by "
                                  "env.step (epsilon_gym.traffic.sim), not by Vehicle.act")

    def step(self, dt: float) -> None:
        raise NotImplementedError("TrafficVehicle mirrors env.traffic; the traffic is moved by "
                                  "env.step (epsilon_gym.traffic.sim), not by Vehicle.step")


class TrafficRoad(Road):
    """The network of the scenario's highway-env ``road`` whose ``vehicles`` are the
    ``TrafficVehicle`` views of the active vehicles of ``env.traffic``, ego first."""

    def __init__(self, env, road: Road) -> None:
        self.env = env
        self._mirrors: list[TrafficVehicle] = []
        super().__init__(network=road.network, vehicles=None, road_objects=road.objects,
                         np_random=road.np_random, record_history=road.record_history)

    def mirror(self, index: int) -> TrafficVehicle:
        """The (one, persistent) ``TrafficVehicle`` of traffic vehicle ``index``."""
        n = self.env.traffic.n
        if not 0 <= index < n:
            raise ValueError(f"vehicle index must be in 0..{n - 1}, got {index}")
        while len(self._mirrors) < n:
            self._mirrors.append(TrafficVehicle(self, len(self._mirrors)))
        return self._mirrors[index]

    @property
    def vehicles(self) -> list[TrafficVehicle]:
        active = np.flatnonzero(np.asarray(self.env.traffic.active))
        return [self.mirror(int(i)) for i in active]

    @vehicles.setter
    def vehicles(self, value) -> None:
        if value:
            raise AttributeError(
                "road.vehicles mirrors the active vehicles of env.traffic and cannot be "
                "assigned; env.simplify() returns a copy without the distant vehicles")

    def act(self) -> None:
        raise NotImplementedError("the traffic is stepped by env.step (epsilon_gym.traffic.sim)"
                                  ", not by Road.act")

    def step(self, dt: float) -> None:
        raise NotImplementedError("the traffic is stepped by env.step (epsilon_gym.traffic.sim)"
                                  ", not by Road.step")
