"""MPDM baseline (Cunningham et al., ICRA 2015, as the EUDM paper's baseline): the three lateral
policies LK, LCL, LCR, each held for one 4 s layer, no policy tree, no CFB (every other
vehicle at its most likely intention from EPSILON's hard rule).

Each policy is the semantic ego controller with lateral action LK/LCL/LCR relative to the ego's
nearest lane and longitudinal ``accelerate`` (IDM toward the reference speed with car
following, as the ``idm`` agent drives), executed immediately (no decision-point delay). While
a lane change is in progress the policies are "continue" and "cancel" (LK). Rollouts use the
same batched closed-loop simulation as EUDM (0.2 s steps). Cost: the EUDM cost (``EudmConfig``
weights) evaluated on the four 1 s intervals of the layer, so that EUDM and MPDM differ only
in the policy space and CFB; EPSILON's own MPDM cost (reference section 1.11) is not used
because its collision term (0.01 |dv| per overlapping sample) would let it drive into
vehicles. A collision in the rollout rejects a policy; if all are rejected, the latest
collision wins.
"""

from __future__ import annotations

import time

import numpy as np

from ..traffic.ego_control import ACCELERATE, action_index
from ..traffic.scene import Scene
from ..traffic.state import KEEP, LEFT, RIGHT
from .decision import Decision
from .eudm import cfb
from .eudm.config import EudmConfig
from .eudm.cost import evaluate
from .eudm.dcp_tree import LAT_NAMES, layer_steps, sequence_pairs
from .eudm.planner import OUTPUT_DT, lateral_for_target
from .eudm.rollout import EgoPlan, sample_branch, simulate
from .eudm.world import (
    Tracker,
    intention_targets,
    key_world,
    perceive,
    planning_road,
    select_key_vehicles,
)

HORIZON = 4.0  # [s] one layer
N_INTERVALS = 4  # cost evaluated on 1 s intervals


class MpdmPlanner:
    """``plan(scene) -> Decision`` over the lateral policies (see the module docstring)."""

    def __init__(self, config: EudmConfig | None = None, seed: int | None = None) -> None:
        self.config = config or EudmConfig()
        self.tracker = Tracker()
        self._roads: dict = {}
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        self.seed = seed
        self.last_time = -np.inf
        self.tracker.reset()

    def plan(self, scene: Scene, oracle_state: dict | None = None) -> Decision:
        c = self.config
        t0 = time.perf_counter()
        if scene.time < self.last_time - 1e-6:
            self.reset(self.seed)
        self.last_time = scene.time
        road = scene.road
        e = scene.ego
        p = perceive(scene, c, self.tracker)
        intent = cfb.rule_intentions(p, c)
        key = select_key_vehicles(scene, p, c, cfb.one_hot(intent))
        world = key_world(p, key, c)
        targets = intention_targets(p.lane[key][None, :], intent[key][None, :], road)
        changing = e.target_lane != e.lane
        if changing:
            lats = [lateral_for_target(e.target_lane, e.lane, road), KEEP]
        else:
            lats = [KEEP] + [a for a, ok in ((LEFT, road.left_ids[e.lane] >= 0),
                                             (RIGHT, road.right_ids[e.lane] >= 0)) if ok]
        lat = np.repeat(np.array(lats, dtype=np.int64)[:, None], N_INTERVALS, axis=1)
        lon = np.full(len(lats), ACCELERATE, dtype=np.int64)
        anchor = np.full(lat.shape, e.lane, dtype=np.int64)
        side = np.where(lat == LEFT, road.left_ids[anchor], np.where(lat == RIGHT, road.right_ids[anchor], anchor))
        target = np.where(side >= 0, side, anchor)
        plan = EgoPlan(lat=lat, anchor=anchor, target=target, lon=lon)
        durations = np.full(N_INTERVALS, HORIZON / N_INTERVALS)
        dts, step_layer = layer_steps(durations, c.step_time)
        v_ref = min(scene.desired_speed, scene.speed_limit)
        sim_road = planning_road(road, np.r_[world.lane, targets.ravel(), e.lane], self._roads)
        ro = simulate(sim_road, world, plan, targets, dts, step_layer, v_ref, e.lane, c.agent_lc_lookahead_time)
        direction = lat[:, 0]
        cancel = changing & (lat[:, 0] == KEEP)
        costs = evaluate(ro, durations, v_ref, direction, cancel, c)
        rejected = costs.collision_step >= 0
        t_col = costs.collision_time
        if rejected.all():
            q = int(np.lexsort((costs.total, -t_col))[0])
        else:
            q = int(np.argmin(np.where(rejected, np.inf, costs.total)))
        names = [LAT_NAMES[a] for a in lats]
        ego, agents = sample_branch(ro, q, scene.ids[key], OUTPUT_DT)
        tgt = int(target[q, 0])
        lateral = lateral_for_target(tgt, e.lane, road)
        key_ids = scene.ids[key].tolist()
        d = Decision(
            sequence=sequence_pairs(lat[q], ACCELERATE), action=action_index(lateral, ACCELERATE),
            target_lane=tgt, ego=ego, agents=agents,
            costs={n: float(np.inf if rejected[i] else costs.total[i]) for i, n in enumerate(names)},
            rejected={n: f"collision with vehicle {key_ids[costs.collision_with[i] - 1]} at "
                         f"t={t_col[i]:.1f} s" for i, n in enumerate(names) if rejected[i]},
            scenarios=[{"intentions": {int(v): LAT_NAMES[int(a)] for v, a in zip(key_ids, intent[key])},
                        "probability": 1.0}],
            rollouts=len(lats), dt=OUTPUT_DT)
        d.timing_ms = {"total": 1e3 * (time.perf_counter() - t0)}
        return d
