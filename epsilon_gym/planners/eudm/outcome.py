"""From evaluated sequences to a ``Decision`` (shared by EUDM and MPDM): the evaluation of one
batch, its collision reasons, the scenario list and the one place a ``Decision`` is built."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ...traffic.ego_control import action_index
from ...traffic.road import RoadGeometry
from ...traffic.scene import Scene
from ...traffic.state import KEEP, LEFT, RIGHT
from ..decision import Decision, Scenario
from .cost import Costs
from .dcp_tree import LAT_NAMES, sequence_pairs
from .rollout import EgoPlan, Rollout, sample_branch

OUTPUT_DT = 0.2  # [s] Decision state sampling


@dataclass
class Evaluation:
    """One batch of Q sequences evaluated over S scenarios: the ego ``plan``, the ``rollout``
    and ``costs`` (B = S * Q rows), the policy ``value`` (Q,), the ``rejected`` mask (Q,),
    ``reasons`` (sequence index -> why rejected) and the sequence ``names`` (Q,)."""

    plan: EgoPlan
    rollout: Rollout
    costs: Costs
    value: np.ndarray
    rejected: np.ndarray
    reasons: dict[int, str]
    names: list[str]


def evaluation(plan: EgoPlan, rollout: Rollout, costs: Costs, value: np.ndarray,
               prob: np.ndarray, names: list[str], key_ids: np.ndarray) -> Evaluation:
    """The ``Evaluation``: a sequence is rejected when it collides in any scenario (``prob``
    (S,)); its reason names the first such scenario's collision (``key_ids``: the agents)."""
    s_count, q = len(prob), len(names)
    col = costs.collision_step.reshape(s_count, q) >= 0
    rejected = col.any(axis=0)
    reasons = {}
    for i in np.flatnonzero(rejected):
        s = int(np.argmax(col[:, i]))
        b = s * q + i
        j = int(costs.collision_with[b])
        reasons[int(i)] = (f"collision with vehicle {key_ids[j - 1]} at "
                           f"t={costs.collision_time[b]:.1f} s (scenario {s}, p={prob[s]:.2f})")
    return Evaluation(plan, rollout, costs, value, rejected, reasons, names)


def lateral_for_target(target: int, lane: int, road: RoadGeometry) -> int:
    """The env's semantic lateral action that makes the ego track ``target`` from ``lane``."""
    if target == road.left_ids[lane] and target >= 0:
        return LEFT
    if target == road.right_ids[lane] and target >= 0:
        return RIGHT
    return KEEP


def scenario_list(key_ids: np.ndarray, intents: np.ndarray, prob: np.ndarray) -> list[Scenario]:
    """``Scenario`` s of the key vehicles ``key_ids`` (m,) with intentions (S, m) and
    probabilities (S,)."""
    ids = [int(v) for v in key_ids]
    return [Scenario({v: LAT_NAMES[int(a)] for v, a in zip(ids, intents[s], strict=True)},
                     float(prob[s])) for s in range(len(prob))]


def build_decision(scene: Scene, chosen: Evaluation, q: int, key_ids: np.ndarray,
                   evaluations: Sequence[Evaluation], scenarios: list[Scenario], rollouts: int,
                   fallback: str | None = None) -> Decision:
    """The ``Decision`` for sequence ``q`` of ``chosen`` (its scenario-0 rollout sampled every
    ``OUTPUT_DT``), with the costs and rejections of every evaluated sequence (the first
    finite cost of a name seen twice is kept)."""
    lat_row, lon = chosen.plan.lat[q], int(chosen.plan.lon[q])
    target = int(chosen.plan.target[q, 0])
    lateral = lateral_for_target(target, scene.ego.lane, scene.road)
    ego, agents = sample_branch(chosen.rollout, q, key_ids, OUTPUT_DT)
    costs: dict[str, float] = {}
    rejected: dict[str, str] = {}
    for e in evaluations:
        for i, name in enumerate(e.names):
            if name in costs and np.isfinite(costs[name]):
                continue
            costs[name] = float(np.inf if e.rejected[i] else e.value[i])
            if e.rejected[i]:
                rejected[name] = e.reasons[i]
    return Decision(sequence=sequence_pairs(lat_row, lon), action=action_index(lateral, lon),
                    target_lane=target, ego=ego, agents=agents, costs=costs, rejected=rejected,
                    scenarios=scenarios, rollouts=rollouts, dt=OUTPUT_DT, fallback=fallback)


__all__ = ["OUTPUT_DT", "Evaluation", "build_decision", "evaluation", "lateral_for_target",
           "scenario_list"]
