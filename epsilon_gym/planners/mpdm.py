"""MPDM baseline (Cunningham et al., ICRA 2015, as the EUDM paper's baseline): the lateral
policies LK, LCL, LCR (continue / cancel during a lane change) with longitudinal
``accelerate``, each held for one 4 s layer; no policy tree, no CFB (every other vehicle at
EPSILON's hard-rule intention). Same rollouts and EUDM cost as ``EudmPlanner``, on four 1 s
intervals; a collision rejects a policy (docs/design/eudm.md).
"""

from __future__ import annotations

import numpy as np

from ..traffic.ego_control import ACCELERATE, target_lane_for
from ..traffic.route import route_lanes
from ..traffic.scene import OracleState, Scene
from ..traffic.state import KEEP, LEFT, RIGHT
from .behaviour import BehaviourPlanner, StageTimer
from .decision import Decision
from .eudm import cfb
from .eudm.config import EudmConfig
from .eudm.cost import evaluate
from .eudm.dcp_tree import LAT_NAMES, layer_steps
from .eudm.key_vehicles import key_world, planning_road, select_key_vehicles
from .eudm.outcome import build_decision, evaluation, lateral_for_target, scenario_list
from .eudm.perception import Tracker, perceive
from .eudm.rollout import EgoPlan, plan_lanes, simulate
from .route import lane_change_open, settles_before_end

HORIZON = 4.0  # [s] one layer
N_INTERVALS = 4  # cost evaluated on 1 s intervals
FALLBACK_LATEST_COLLISION = "every policy rejected; chose the latest collision"


class MpdmPlanner(BehaviourPlanner):
    """``plan(scene) -> Decision`` over the lateral policies (see the module docstring)."""

    def __init__(self, config: EudmConfig | None = None, seed: int | None = None) -> None:
        self.config = config or EudmConfig()
        self.tracker = Tracker()
        self._roads: dict = {}
        super().__init__(seed)

    def _reset_memory(self) -> None:
        self.tracker.reset()
        self._roads.clear()

    def _policies(self, scene: Scene) -> EgoPlan:
        """LK and the available lane changes (a lane beside that is open at the ego's x, see
        ``route.lane_change_open``, and with a route ``route.settles_before_end``), or continue
        / cancel an ongoing change."""
        road = scene.road
        e = scene.ego
        if e.target_lane != e.lane:
            lats = [lateral_for_target(e.target_lane, e.lane, road), KEEP]
        else:
            route = route_lanes(scene.route, road) if scene.route is not None else None
            sides = ((LEFT, road.left_ids[e.lane]), (RIGHT, road.right_ids[e.lane]))
            lats = [KEEP] + [a for a, side in sides
                             if side >= 0 and lane_change_open(road, e.lane, side, e.x)
                             and (route is None
                                  or settles_before_end(route, e.lane, side, e.x, e.speed))]
        lat = np.repeat(np.array(lats, dtype=np.int64)[:, None], N_INTERVALS, axis=1)
        lon = np.full(len(lats), ACCELERATE, dtype=np.int64)
        anchor, target = plan_lanes(lat, e.lane, road)
        return EgoPlan(lat=lat, anchor=anchor, target=target, lon=lon)

    def _plan(self, scene: Scene, oracle_state: OracleState | None,
              timer: StageTimer) -> Decision:
        c = self.config
        road = scene.road
        e = scene.ego
        # 1. perception, hard-rule intentions, key vehicles: one scenario
        p = perceive(scene, c, self.tracker)
        intent = cfb.rule_intentions(p, c)
        key = select_key_vehicles(scene, p, c, cfb.one_hot(intent))
        world = key_world(p, key, c)
        targets = target_lane_for(intent[key][None, :], p.lane[key][None, :], road.left_ids,
                                  road.right_ids)
        timer.mark("perception")
        # 2. the policies, rolled out and costed
        plan = self._policies(scene)
        durations = np.full(N_INTERVALS, HORIZON / N_INTERVALS)
        dts, step_layer = layer_steps(durations, c.tree.step_time)
        v_ref = min(scene.desired_speed, scene.speed_limit)
        sim_road = planning_road(road, np.r_[world.lane, targets.ravel(), e.lane], self._roads)
        ro = simulate(sim_road, world, plan, targets, dts, step_layer, v_ref, e.lane,
                      c.agents.lc_lookahead_time)
        direction = plan.lat[:, 0]
        cancel = (e.target_lane != e.lane) & (plan.lat[:, 0] == KEEP)
        route = route_lanes(scene.route, road) if scene.route is not None else None
        costs = evaluate(ro, durations, v_ref, direction, cancel, c, route, plan.target.T)
        key_ids = scene.ids[key]
        ev = evaluation(plan, ro, costs, costs.total, np.ones(1),
                        [LAT_NAMES[a] for a in plan.lat[:, 0]], key_ids)
        timer.mark("rollout_and_cost")
        # 3. choice: the cheapest policy without a collision, else the latest collision
        if ev.rejected.all():
            q = int(np.lexsort((costs.total, -costs.collision_time))[0])
        else:
            q = int(np.argmin(np.where(ev.rejected, np.inf, costs.total)))
        return build_decision(scene, ev, q, key_ids, [ev],
                              scenario_list(key_ids, intent[key][None, :], np.ones(1)),
                              len(plan.lon),
                              FALLBACK_LATEST_COLLISION if ev.rejected.all() else None)


__all__ = ["MpdmPlanner"]
