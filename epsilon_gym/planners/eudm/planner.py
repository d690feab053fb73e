"""``EudmPlanner``: DCP-tree x CFB scenarios -> batched closed-loop rollouts -> EUDM cost ->
``Decision``.

One ``plan(scene)`` call: perceive (features, tracking, intention belief), select key vehicles,
take the ongoing action from the previous decision (kept in the planner), enumerate the
DCP-tree, build the scenarios (CFB; or one most-likely scenario without it; or the true world
for the oracle), roll everything out in one batch, cost it, reject colliding sequences and pick
the lowest policy value.

Reactive branching (this project's addition; EPSILON replans at 20 Hz, so keeping the ongoing
action for the rest of a layer delays a swerve by at most 50 ms there, but by up to 1 s at the
gym's 2 Hz): when a hazard is seen (an ego-lane vehicle ahead with a time-to-collision under
``evasive_ttc`` or nearly standing, or a scenario with a vehicle moving into the ego's lane),
the immediate lateral switches LLLLL/RRRRR x (A, M, D) join the tree's sequences in the same
batch (``evasive_branching``). If every sequence is rejected, they are tried afterwards
(``emergency_branching``), and otherwise the least-bad sequence (latest, least likely
collision) is taken.

The lane-change state is read from the scene: a lane change is in progress while the ego's
target lane differs from its nearest lane; the planner remembers the lane it is changing to,
so an ongoing LCL/LCR turns into lane keeping once the ego's nearest lane is that lane
(EPSILON's "completed" context). EPSILON's HMI lane-change proposal state machine is not
reproduced: the winner's first layer is executed directly.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ...traffic.ego_control import action_index
from ...traffic.scene import Scene
from ...traffic.state import KEEP, LEFT, RIGHT
from ..decision import Decision
from . import cfb
from .config import EudmConfig
from .cost import Costs, evaluate
from .dcp_tree import (
    LAT_NAMES,
    Ongoing,
    PlanMemory,
    classify,
    enumerate_sequences,
    layer_durations,
    layer_steps,
    ongoing_action,
    sequence_name,
    sequence_pairs,
)
from .rollout import EgoPlan, Rollout, plan_lanes, sample_branch, simulate
from .world import (
    Tracker,
    intention_targets,
    key_world,
    oracle_world,
    perceive,
    planning_road,
    select_key_vehicles,
)

OUTPUT_DT = 0.2  # [s] Decision state sampling


@dataclass
class Evaluation:
    """One batch of sequences evaluated over the scenarios: the ego plan, the rollout, the
    costs (B,), per-sequence policy ``value`` (Q,), ``rejected`` mask and ``reasons``."""

    plan: EgoPlan
    rollout: Rollout
    costs: Costs
    value: np.ndarray
    rejected: np.ndarray
    reasons: dict[int, str]
    names: list[str]


def lateral_for_target(target: int, lane: int, road) -> int:
    """The env's semantic lateral action that makes the ego track ``target`` from ``lane``."""
    if target == road.left_ids[lane] and target >= 0:
        return LEFT
    if target == road.right_ids[lane] and target >= 0:
        return RIGHT
    return KEEP


class EudmPlanner:
    """EUDM behaviour planner (Ding et al., ICRA 2020) with conditional focused branching.

    ``use_cfb=False`` is the released-code ablation (one scenario, EPSILON's hard intention
    rule); ``oracle=True`` rolls out the env's true drivers (``plan(scene, oracle_state)``).
    The planner keeps its previous decision, a vehicle tracker and the intention belief;
    ``reset()`` clears them. Deterministic: the same scenes in the same order give the same
    decisions (``seed`` is accepted for the Agent protocol; nothing is random).
    """

    def __init__(self, config: EudmConfig | None = None, use_cfb: bool = True, oracle: bool = False,
                 seed: int | None = None) -> None:
        self.config = config or EudmConfig()
        self.use_cfb = use_cfb
        self.oracle = oracle
        self.seed = seed
        self.tracker = Tracker()
        self.belief = cfb.IntentionBelief(self.config)
        self._roads: dict = {}
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        self.seed = seed
        self.memory: PlanMemory | None = None
        self.lc_target = -1
        self.last_time = -np.inf
        self.tracker.reset()
        self.belief.reset()

    # ---- one decision ---------------------------------------------------------------------
    def plan(self, scene: Scene, oracle_state: dict | None = None) -> Decision:
        c = self.config
        t_start = time.perf_counter()
        if scene.time < self.last_time - 1e-6:  # a new episode
            self.reset(self.seed)
        self.last_time = scene.time
        road = scene.road
        p = perceive(scene, c, self.tracker)
        if self.oracle:
            probs = cfb.one_hot(cfb.rule_intentions(p, c))
        elif self.use_cfb:
            probs = self.belief.update(scene, p)
        else:
            probs = cfb.one_hot(cfb.rule_intentions(p, c))
        key = select_key_vehicles(scene, p, c, probs)
        t_perc = time.perf_counter()

        # scenarios: intentions (S, m) and probabilities (S,)
        if self.oracle:
            if oracle_state is None:
                raise ValueError("EudmPlanner(oracle=True).plan needs oracle_state=env.unwrapped.oracle_state()")
            world, true_int = oracle_world(scene, oracle_state, p, key)
            intents, prob = true_int[None, :], np.ones(1)
            targets = world.target_lane[1:][None, :]
        else:
            world = key_world(p, key, c)
            kp = probs[key]
            if self.use_cfb:
                intents, prob = cfb.scenarios(kp, cfb.assess(scene, p, key, kp, c), c)
            else:
                intents, prob = np.argmax(kp, axis=1)[None, :], np.ones(1)
            targets = intention_targets(p.lane[key][None, :], intents, road)
        t_cfb = time.perf_counter()

        ongoing = self._ongoing(scene)
        durations = layer_durations(scene.time, c.tree_height, c.layer_time)
        lat, lon = enumerate_sequences(ongoing.lat, c.tree_height)
        lat, lon = self._available(lat, lon, scene)
        evasive = c.evasive_branching and ongoing.lat == KEEP and self._hazard(scene, p, key, targets)
        if evasive:
            lat2, lon2 = self._emergency(ongoing.lat, scene)
            lat, lon = np.concatenate([lat, lat2]), np.concatenate([lon, lon2])
        ev = self._evaluate(scene, world, scene.ids[key], lat, lon, targets, prob, durations)
        rollouts = len(lon) * len(prob)
        evals = [ev]
        if ev.rejected.all() and c.emergency_branching and not evasive:
            lat2, lon2 = self._emergency(ongoing.lat, scene)
            if len(lon2):
                ev2 = self._evaluate(scene, world, scene.ids[key], lat2, lon2, targets, prob, durations)
                rollouts += len(lon2) * len(prob)
                evals.append(ev2)
        t_roll = time.perf_counter()

        ev, q, fallback = self._choose(evals, prob)
        self.last_evaluations, self.last_choice = evals, (ev, q)  # diagnostics and tests
        decision = self._decision(scene, ev, q, key, intents, prob, evals, rollouts, durations)
        if fallback:
            decision.rejected["__fallback__"] = "every sequence rejected; chose the least-bad one"
        t_end = time.perf_counter()
        decision.timing_ms = {
            "perception": 1e3 * (t_perc - t_start), "scenarios": 1e3 * (t_cfb - t_perc),
            "rollout_and_cost": 1e3 * (t_roll - t_cfb), "output": 1e3 * (t_end - t_roll),
            "total": 1e3 * (t_end - t_start),
        }
        self._remember(scene, ev, q, durations, decision)
        return decision

    # ---- pieces ---------------------------------------------------------------------------
    def _ongoing(self, scene: Scene) -> Ongoing:
        """The ongoing action, reconciled with the lane-change state seen in the scene."""
        road = scene.road
        e = scene.ego
        ong = ongoing_action(self.memory, scene.time, self.config.layer_time)
        planned = self.memory is not None and self.memory.action_at(scene.time) is not None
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

    def _hazard(self, scene: Scene, p, key: np.ndarray, targets: np.ndarray) -> bool:
        """A reason to consider swerving now rather than after the first layer: an ego-lane
        vehicle ahead with a short time-to-collision or (nearly) standing, or a scenario in
        which a vehicle from another lane moves into the ego's lane."""
        c = self.config
        e = scene.ego
        ahead = (p.lane == e.lane) & (p.ds > 0)
        gap = p.ds - 0.5 * (e.length + scene.length)
        closing = e.speed - p.speed
        ttc = np.where(closing > 0.1, gap / np.maximum(closing, 0.1), np.inf)
        if np.any(ahead & ((ttc < c.evasive_ttc) | ((p.speed < c.evasive_slow_speed) & (p.ds < c.evasive_range)))):
            return True
        if len(key):
            cut_in = (targets == e.lane) & (p.lane[key] != e.lane)[None, :]
            return bool(cut_in.any())
        return False

    @staticmethod
    def _available(lat: np.ndarray, lon: np.ndarray, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
        """Drop sequences that change to a lane that does not exist."""
        road = scene.road
        ok = np.ones(len(lon), dtype=bool)
        if road.left_ids[scene.ego.lane] < 0:
            ok &= ~(lat == LEFT).any(axis=1)
        if road.right_ids[scene.ego.lane] < 0:
            ok &= ~(lat == RIGHT).any(axis=1)
        return lat[ok], lon[ok]

    def _emergency(self, ongoing_lat: int, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
        """Immediate lateral switches (ongoing action overridden), every longitudinal action."""
        h = self.config.tree_height
        roots = [a for a in (KEEP, LEFT, RIGHT) if a != ongoing_lat]
        lat = np.array([[a] * h for a in roots for _ in range(3)], dtype=np.int64).reshape(-1, h)
        lon = np.array([lo for _ in roots for lo in range(3)], dtype=np.int64)
        return self._available(lat, lon, scene)

    def _evaluate(self, scene: Scene, world, key_ids, lat, lon, targets, prob, durations) -> Evaluation:
        c = self.config
        road = planning_road(scene.road, np.r_[world.lane, targets.ravel(), scene.ego.lane],
                             self._roads)
        anchor, target = plan_lanes(lat, scene.ego.lane, scene.ego.lane, road)
        plan = EgoPlan(lat=lat, anchor=anchor, target=target, lon=lon)
        dts, step_layer = layer_steps(durations, c.step_time)
        v_ref = min(scene.desired_speed, scene.speed_limit)
        lc_look = None if self.oracle else c.agent_lc_lookahead_time
        ro = simulate(road, world, plan, targets, dts, step_layer, v_ref, scene.ego.lane, lc_look)
        cls = classify(lat)
        s_count, q = len(prob), len(lon)
        costs = evaluate(ro, durations, v_ref, np.tile(cls["direction"], s_count),
                         np.tile(cls["cancel"], s_count), c)
        total = costs.total.reshape(s_count, q)
        if self.use_cfb and not self.oracle:
            value = cfb.policy_value(total, costs.safety.reshape(s_count, q), prob, c)
        else:
            value = prob @ total
        col = costs.collision_step.reshape(s_count, q) >= 0
        rejected = col.any(axis=0)
        names = [sequence_name(lat[i], lon[i]) for i in range(q)]
        reasons = {}
        for i in np.flatnonzero(rejected):  # only the rejected ones (diagnostics)
            s = int(np.argmax(col[:, i]))
            b = s * q + i
            j = int(costs.collision_with[b])
            reasons[i] = (f"collision with vehicle {key_ids[j - 1]} at t={costs.collision_time[b]:.1f} s"
                          f" (scenario {s}, p={prob[s]:.2f})")
        return Evaluation(plan, ro, costs, value, rejected, reasons, names)

    def _choose(self, evals: list[Evaluation], prob: np.ndarray) -> tuple[Evaluation, int, bool]:
        for ev in evals:
            if not ev.rejected.all():
                return ev, int(np.argmin(np.where(ev.rejected, np.inf, ev.value))), False
        # least bad: probability-weighted earliness of collisions, then value
        best, best_key = None, None
        h = self.config.horizon
        for ev in evals:
            q = len(ev.value)
            t_col = ev.costs.collision_time.reshape(len(prob), q)
            bad = prob @ np.where(np.isfinite(t_col), 1.0 + (h - np.minimum(t_col, h)) / h, 0.0)
            i = int(np.lexsort((ev.value, bad))[0])
            k = (bad[i], ev.value[i])
            if best_key is None or k < best_key:
                best, best_key = (ev, i), k
        return best[0], best[1], True

    def _decision(self, scene: Scene, ev: Evaluation, q: int, key: np.ndarray, intents, prob,
                  evals: list[Evaluation], rollouts: int, durations) -> Decision:
        road = scene.road
        lat_row, lon = ev.plan.lat[q], int(ev.plan.lon[q])
        target = int(ev.plan.target[q, 0])
        lateral = lateral_for_target(target, scene.ego.lane, road)
        ego, agents = sample_branch(ev.rollout, q, scene.ids[key], OUTPUT_DT)  # scenario 0
        costs, rejected = {}, {}
        for e in evals:
            for i, name in enumerate(e.names):
                if name in costs and np.isfinite(costs[name]):
                    continue
                costs[name] = float(np.inf if e.rejected[i] else e.value[i])
                if e.rejected[i]:
                    rejected[name] = e.reasons[i]
        key_ids = scene.ids[key].tolist()
        scen = [{"intentions": {int(v): LAT_NAMES[int(a)] for v, a in zip(key_ids, intents[s])},
                 "probability": float(prob[s])} for s in range(len(prob))]
        return Decision(sequence=sequence_pairs(lat_row, lon), action=action_index(lateral, lon),
                        target_lane=target, ego=ego, agents=agents, costs=costs,
                        rejected=rejected, scenarios=scen, rollouts=rollouts, dt=OUTPUT_DT)

    def _remember(self, scene: Scene, ev: Evaluation, q: int, durations, decision: Decision) -> None:
        starts = scene.time + np.r_[0.0, np.cumsum(durations[:-1])]
        lat_row = tuple(int(a) for a in ev.plan.lat[q])
        self.memory = PlanMemory(lat=lat_row, lon=int(ev.plan.lon[q]), starts=tuple(starts.tolist()))
        lateral = decision.action // 3
        if lateral != KEEP:
            self.lc_target = decision.target_lane
        elif scene.ego.lane == self.lc_target or lat_row[0] == KEEP:
            self.lc_target = -1


__all__ = ["EudmPlanner", "lateral_for_target"]
