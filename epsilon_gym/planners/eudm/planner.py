"""``EudmPlanner``: DCP-tree x CFB scenarios -> batched closed-loop rollouts -> EUDM cost ->
``Decision``, in four stages: perception (features, tracks, intention belief, key vehicles),
scenarios, rollouts and costs of the tree's sequences (with the reactive lateral switches),
choice and output. docs/design/eudm.md describes the design and this project's additions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...traffic.ego_control import target_lane_for
from ...traffic.route import RouteLanes, route_lanes
from ...traffic.scene import OracleState, Scene
from ...traffic.state import KEEP, LEFT, RIGHT, Traffic
from ..behaviour import BehaviourPlanner, StageTimer
from ..decision import Decision
from ..route import lane_change_open, settles_before_end
from . import cfb
from .config import EudmConfig
from .cost import evaluate
from .dcp_tree import (
    Ongoing,
    PlanMemory,
    classify,
    enumerate_sequences,
    layer_durations,
    layer_steps,
    ongoing_action,
    sequence_name,
)
from .key_vehicles import key_world, oracle_world, planning_road, select_key_vehicles
from .outcome import Evaluation, build_decision, evaluation, lateral_for_target, scenario_list
from .perception import Perception, Tracker, perceive
from .rollout import EgoPlan, plan_lanes, simulate

FALLBACK_LEAST_BAD = "every sequence rejected; chose the least-bad one"
BUDGET_SCENARIOS = "time budget: most likely scenario only"
BUDGET_EMERGENCY = "time budget: emergency switches not tried"


@dataclass(frozen=True)
class ScenarioSet:
    """The scenarios a decision is evaluated in: the key-vehicle ``world`` (unbatched, ego =
    0), ``intents`` (S, m) lateral intentions, ``prob`` (S,) and ``targets`` (S, m) the lanes
    the key vehicles steer to."""

    world: Traffic
    intents: np.ndarray
    prob: np.ndarray
    targets: np.ndarray

    def most_likely(self) -> ScenarioSet:
        """Only the first (most likely) scenario, with probability 1."""
        return ScenarioSet(self.world, self.intents[:1], np.ones(1), self.targets[:1])


@dataclass(frozen=True)
class Batches:
    """Stage 3's result: the evaluated batches (the tree, then any emergency switches), the
    rollouts simulated, the layer durations [s], whether evasive branching was on and whether
    the emergency batch was skipped for the time budget."""

    evaluations: list[Evaluation]
    rollouts: int
    durations: np.ndarray
    evasive: bool
    emergency_skipped: bool = False


class EudmPlanner(BehaviourPlanner):
    """EUDM behaviour planner (Ding et al., ICRA 2020) with conditional focused branching.

    ``use_cfb=False`` is the released-code ablation (one scenario, EPSILON's hard intention
    rule); ``oracle=True`` rolls out the env's true drivers (``plan(scene, oracle_state)``).
    The planner keeps its previous decision, a vehicle tracker and the intention belief;
    ``reset()`` clears them. Deterministic: the same scenes in the same order give the same
    decisions (``seed`` is accepted for the Agent protocol; nothing is random).
    """

    def __init__(self, config: EudmConfig | None = None, use_cfb: bool = True,
                 oracle: bool = False, seed: int | None = None) -> None:
        self.config = config or EudmConfig()
        self.use_cfb = use_cfb
        self.oracle = oracle
        self.tracker = Tracker()
        self.belief = cfb.IntentionBelief(self.config)
        self._roads: dict = {}
        super().__init__(seed)

    def _reset_memory(self) -> None:
        self.memory: PlanMemory | None = None
        self.lc_target = -1
        self.tracker.reset()
        self.belief.reset()
        self._roads.clear()

    # ---- one decision ---------------------------------------------------------------------
    def _plan(self, scene: Scene, oracle_state: OracleState | None,
              timer: StageTimer) -> Decision:
        if self.oracle and oracle_state is None:
            raise ValueError("EudmPlanner(oracle=True).plan needs "
                             "oracle_state=env.unwrapped.oracle_state()")
        # 1. perception, intention belief, key vehicles
        p = perceive(scene, self.config, self.tracker)
        if self.use_cfb:
            probs = self.belief.update(scene, p)
        else:
            probs = cfb.one_hot(cfb.rule_intentions(p, self.config))
        key = select_key_vehicles(scene, p, self.config, probs)
        timer.mark("perception")
        # 2. scenarios (past the time budget: the most likely one only)
        budget = self.config.budget.decision_s
        notes = []
        scen = self._scenarios(scene, p, probs, key, oracle_state)
        if len(scen.prob) > 1 and timer.over(budget):
            scen = scen.most_likely()
            notes.append(BUDGET_SCENARIOS)
        timer.mark("scenarios")
        # 3. the tree's sequences (and the reactive switches), rolled out and costed
        batches = self._evaluate_tree(scene, p, key, scen, timer)
        if batches.emergency_skipped:
            notes.append(BUDGET_EMERGENCY)
        timer.mark("rollout_and_cost")
        # 4. choice and output
        ev, q, least_bad = self._choose(batches.evaluations, scen.prob)
        if least_bad:
            notes.append(FALLBACK_LEAST_BAD)
        self.last_choice = (ev, q)  # diagnostics
        key_ids = scene.ids[key]
        decision = build_decision(scene, ev, q, key_ids, batches.evaluations,
                                  scenario_list(key_ids, scen.intents, scen.prob),
                                  batches.rollouts, "; ".join(notes) or None)
        self._remember(scene, ev, q, batches.durations, decision)
        timer.mark("output")
        return decision

    # ---- stages ---------------------------------------------------------------------------
    def _scenarios(self, scene: Scene, p: Perception, probs: np.ndarray, key: np.ndarray,
                   oracle_state: OracleState | None) -> ScenarioSet:
        """The true world (oracle), the CFB scenarios, or the one most-likely scenario."""
        c = self.config
        if self.oracle:
            return self._oracle_scenarios(scene, p, probs, key, oracle_state)
        kp = probs[key]
        if self.use_cfb:
            intents, prob = cfb.scenarios(kp, cfb.assess(scene, p, key, kp, c), c)
        else:
            intents, prob = np.argmax(kp, axis=1)[None, :], np.ones(1)
        road = scene.road
        targets = target_lane_for(intents, p.lane[key][None, :], road.left_ids, road.right_ids)
        return ScenarioSet(key_world(p, key, c), intents, prob, targets)

    def _oracle_scenarios(self, scene: Scene, p: Perception, probs: np.ndarray,
                          key: np.ndarray, oracle_state: OracleState) -> ScenarioSet:
        """The true present of the key vehicles (``oracle_world``): a vehicle changing lanes,
        or meant to (its hidden intention), does so in every scenario; over the others' next
        moves, which no one can know yet (MOBIL decides them later), CFB branches as for
        ``eudm`` (without CFB: the true targets only)."""
        world, true_int = oracle_world(scene, oracle_state, p, key)
        road = scene.road
        lane, target = world.lane[1:], world.target_lane[1:]
        under_way = np.where(target == road.left_ids[lane], LEFT, RIGHT)
        known = np.where(target != lane, under_way, true_int)  # KEEP: not known
        if not self.use_cfb:
            return ScenarioSet(world, known[None, :], np.ones(1), target[None, :])
        kp = probs[key].copy()
        kp[known != KEEP] = cfb.one_hot(known[known != KEEP])
        intents, prob = cfb.scenarios(kp, cfb.assess(scene, p, key, kp, self.config),
                                      self.config)
        targets = np.where(target != lane, target,
                           target_lane_for(intents, lane[None, :], road.left_ids,
                                           road.right_ids))
        return ScenarioSet(world, intents, prob, targets)

    def _evaluate_tree(self, scene: Scene, p: Perception, key: np.ndarray, scen: ScenarioSet,
                       timer: StageTimer) -> Batches:
        """The DCP-tree from the ongoing action, plus the immediate lateral switches when a
        hazard is seen (evasive) or, afterwards, when every sequence is rejected (emergency,
        skipped past the time budget)."""
        c = self.config
        ongoing = self._ongoing(scene)
        durations = layer_durations(scene.time, c.tree.height, c.tree.layer_time)
        route = route_lanes(scene.route, scene.road) if scene.route is not None else None
        lat, lon = enumerate_sequences(ongoing.lat, c.tree.height)
        lat, lon = self._available(lat, lon, scene, durations, ongoing.lat, route)
        evasive = (c.reactive.evasive and ongoing.lat == KEEP
                   and self._hazard(scene, p, key, scen.targets))
        if evasive:
            lat2, lon2 = self._emergency(ongoing.lat, scene, durations, route)
            lat, lon = np.concatenate([lat, lat2]), np.concatenate([lon, lon2])
        evals = [self._evaluate(scene, scene.ids[key], lat, lon, scen, durations, route)]
        rollouts = len(lon) * len(scen.prob)
        skipped = False
        if evals[0].rejected.all() and c.reactive.emergency and not evasive:
            lat2, lon2 = self._emergency(ongoing.lat, scene, durations, route)
            skipped = bool(len(lon2)) and timer.over(c.budget.decision_s)
            if len(lon2) and not skipped:
                evals.append(self._evaluate(scene, scene.ids[key], lat2, lon2, scen, durations,
                                            route))
                rollouts += len(lon2) * len(scen.prob)
        return Batches(evals, rollouts, durations, bool(evasive), skipped)

    # ---- pieces ---------------------------------------------------------------------------
    def _ongoing(self, scene: Scene) -> Ongoing:
        """The ongoing action, reconciled with the lane-change state seen in the scene: a lane
        change is under way while the ego's target lane differs from its nearest lane, and an
        ongoing change turns into lane keeping once the ego is in the lane it changed to."""
        road = scene.road
        e = scene.ego
        layer_time = self.config.tree.layer_time
        ong = ongoing_action(self.memory, scene.time, layer_time)
        planned = (self.memory is not None
                   and self.memory.action_at(scene.time, layer_time) is not None)
        lat = ong.lat
        if e.target_lane != e.lane:  # the env is executing a lane change
            # continue it, unless the previous plan cancels it now (lane keeping)
            if not planned or lat != KEEP:
                lat = lateral_for_target(e.target_lane, e.lane, road)
        elif lat != KEEP:
            side = road.left_ids[e.lane] if lat == LEFT else road.right_ids[e.lane]
            if e.lane == self.lc_target or side < 0:  # completed (or impossible): keep lane
                lat = KEEP
        return Ongoing(lat, ong.lon, ong.remaining)

    def _hazard(self, scene: Scene, p: Perception, key: np.ndarray, targets: np.ndarray) -> bool:
        """A reason to consider swerving now rather than after the first layer: an ego-lane
        vehicle ahead with a short time-to-collision or (nearly) standing, or a scenario in
        which a vehicle from another lane moves into the ego's lane."""
        r = self.config.reactive
        e = scene.ego
        ahead = (p.lane == e.lane) & (p.ds > 0)
        gap = p.ds - 0.5 * (e.length + scene.length)
        closing = e.speed - p.speed
        ttc = np.where(closing > 0.1, gap / np.maximum(closing, 0.1), np.inf)
        slow_near = (p.speed < r.evasive_slow_speed) & (p.ds < r.evasive_range)
        if np.any(ahead & ((ttc < r.evasive_ttc) | slow_near)):
            return True
        if len(key):
            cut_in = (targets == e.lane) & (p.lane[key] != e.lane)[None, :]
            return bool(cut_in.any())
        return False

    @staticmethod
    def _available(lat: np.ndarray, lon: np.ndarray, scene: Scene, durations: np.ndarray,
                   ongoing_lat: int = KEEP,
                   route: RouteLanes | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Drop sequences that change to a lane that does not exist, or that start a change
        where the lane beside is not open (``route.lane_change_open`` at the ego's x [m]
        predicted at constant speed for the layer the change starts in: an off-ramp that
        begins ahead, a ramp still apart from the main road, an ending lane's end); with a
        ``route``, also changes that bring the ego no closer to the goal and would still be
        under way at the route's end (``route.settles_before_end``). A lane change under way
        (``ongoing_lat``) is not checked again."""
        road = scene.road
        e = scene.ego
        ok = np.ones(len(lon), dtype=bool)
        if road.left_ids[e.lane] < 0:
            ok &= ~(lat == LEFT).any(axis=1)
        if road.right_ids[e.lane] < 0:
            ok &= ~(lat == RIGHT).any(axis=1)
        lat, lon = lat[ok], lon[ok]
        cls = classify(lat)
        starts = np.r_[0.0, np.cumsum(durations[:-1])]
        x = e.x + e.speed * starts[np.maximum(cls.change_layer, 0)]
        target = target_lane_for(cls.direction, e.lane, road.left_ids, road.right_ids)
        lane = np.full(len(lon), e.lane)
        ok = lane_change_open(road, lane, target, x)
        if route is not None:
            ok &= settles_before_end(route, lane, target, x, e.speed)
        ok |= (ongoing_lat != KEEP) & (lat[:, 0] == ongoing_lat)
        return lat[ok], lon[ok]

    def _emergency(self, ongoing_lat: int, scene: Scene, durations: np.ndarray,
                   route: RouteLanes | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Immediate lateral switches (ongoing action overridden), every longitudinal action."""
        h = self.config.tree.height
        roots = [a for a in (KEEP, LEFT, RIGHT) if a != ongoing_lat]
        lat = np.array([[a] * h for a in roots for _ in range(3)], dtype=np.int64).reshape(-1, h)
        lon = np.array([lo for _ in roots for lo in range(3)], dtype=np.int64)
        return self._available(lat, lon, scene, durations, route=route)

    def _evaluate(self, scene: Scene, key_ids: np.ndarray, lat: np.ndarray, lon: np.ndarray,
                  scen: ScenarioSet, durations: np.ndarray,
                  route: RouteLanes | None = None) -> Evaluation:
        """Roll out and cost the sequences (lat, lon) in every scenario; the policy value."""
        c = self.config
        road = planning_road(scene.road,
                             np.r_[scen.world.lane, scen.targets.ravel(), scene.ego.lane],
                             self._roads)
        anchor, target = plan_lanes(lat, scene.ego.lane, road)
        plan = EgoPlan(lat=lat, anchor=anchor, target=target, lon=lon)
        dts, step_layer = layer_steps(durations, c.tree.step_time)
        v_ref = min(scene.desired_speed, scene.speed_limit)
        lc_look = None if self.oracle else c.agents.lc_lookahead_time
        ro = simulate(road, scen.world, plan, scen.targets, dts, step_layer, v_ref,
                      scene.ego.lane, lc_look)
        cls = classify(lat)
        prob = scen.prob
        s_count, q = len(prob), len(lon)
        costs = evaluate(ro, durations, v_ref, np.tile(cls.direction, s_count),
                         np.tile(cls.cancel, s_count), c, route,
                         np.tile(plan.target.T, (1, s_count)))
        total = costs.total.reshape(s_count, q)
        if self.use_cfb and not self.oracle:
            value = cfb.policy_value(total, costs.safety.reshape(s_count, q), prob, c)
        else:
            value = prob @ total
        names = [sequence_name(lat[i], lon[i]) for i in range(q)]
        return evaluation(plan, ro, costs, value, prob, names, key_ids)

    def _choose(self, evals: list[Evaluation], prob: np.ndarray) -> tuple[Evaluation, int, bool]:
        """The lowest-value unrejected sequence of the first batch that has one; else the
        least-bad one (probability-weighted earliness of collisions, then value), flagged."""
        for ev in evals:
            if not ev.rejected.all():
                return ev, int(np.argmin(np.where(ev.rejected, np.inf, ev.value))), False
        best, best_key = None, None
        h = self.config.tree.horizon
        for ev in evals:
            q = len(ev.value)
            t_col = ev.costs.collision_time.reshape(len(prob), q)
            bad = prob @ np.where(np.isfinite(t_col), 1.0 + (h - np.minimum(t_col, h)) / h, 0.0)
            i = int(np.lexsort((ev.value, bad))[0])
            k = (bad[i], ev.value[i])
            if best_key is None or k < best_key:
                best, best_key = (ev, i), k
        return best[0], best[1], True

    def _remember(self, scene: Scene, ev: Evaluation, q: int, durations: np.ndarray,
                  decision: Decision) -> None:
        """Keep the chosen sequence (the next plan's ongoing action) and the lane it changes
        to."""
        starts = scene.time + np.r_[0.0, np.cumsum(durations[:-1])]
        lat_row = tuple(int(a) for a in ev.plan.lat[q])
        self.memory = PlanMemory(lat=lat_row, lon=int(ev.plan.lon[q]),
                                 starts=tuple(starts.tolist()))
        lateral = decision.action // 3
        if lateral != KEEP:
            self.lc_target = decision.target_lane
        elif scene.ego.lane == self.lc_target or lat_row[0] == KEEP:
            self.lc_target = -1


__all__ = ["EudmPlanner"]
