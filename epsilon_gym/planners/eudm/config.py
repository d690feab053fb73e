"""``EudmConfig``: every EUDM (and MPDM) parameter, nested by concern in frozen dataclasses.

Defaults are EPSILON's released configuration wherever it specifies one, except the few values
marked "tuned" below; the CFB block is this project's design (docs/design/eudm.md gives the
provenance). Units: SI (m, s, m/s, m/s^2, rad). ``EudmConfig.from_dict`` builds one from a
nested JSON mapping, e.g. ``{"cfb": {"keep_lat_std": 0.175}}``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ...traffic.drivers import PLANNER_DEFAULT_AGENT


@dataclass(frozen=True)
class TreeConfig:
    """DCP-tree and forward simulation (EPSILON sim.duration)."""

    height: int = 5  # layers of the policy tree
    layer_time: float = 1.0  # [s] layer length and decision-point spacing
    step_time: float = 0.2  # [s] simulation step

    @property
    def horizon(self) -> float:
        """Nominal horizon [s] (first layer full length)."""
        return self.height * self.layer_time


@dataclass(frozen=True)
class KeyVehicleConfig:
    """Key-vehicle selection (EPSILON UpdateKeyVehicles): front range clamp(v t_comfort + base,
    min, max) with t_comfort = max(comfort_min, v / comfort_div); rear range max(rear_min,
    |v_other| rear_time)."""

    max_count: int = 8  # bound on simulated agents (nearest per lane group first)
    front_base: float = 100.0  # [m]
    front_min: float = 30.0  # [m]
    front_max: float = 170.0  # [m]
    comfort_min: float = 5.0  # [s]
    comfort_div: float = 1.6  # [m/s^2] t_comfort = v / comfort_div
    rear_min: float = 20.0  # [m]
    rear_time: float = 5.0  # [s]
    second_lane_prob: float = 0.1  # [probability] two lanes over: kept if moving toward us


@dataclass(frozen=True)
class AgentModelConfig:
    """The other vehicles' model in the rollouts (EPSILON sim.agent)."""

    params: dict = field(default_factory=lambda: dict(PLANNER_DEFAULT_AGENT))  # IDM/MOBIL (SI)
    lc_lookahead_time: float = 1.0  # [s] pure-pursuit look-ahead of a lane-changing agent
    decel_horizon: float = 2.0  # [s] braking agent: v0 = max(0, v + a * this) (tuned)
    accel_deadband: float = 0.5  # [m/s^2] |a_est| below this counts as 0


@dataclass(frozen=True)
class IntentionRuleConfig:
    """EPSILON's hard lateral-intention rule (NaiveRuleBasedLateralBehaviorPrediction): LCL
    iff d > lat_offset_th and d_dot > lat_vel_th (mirrored for LCR)."""

    lat_offset_th: float = 0.4  # [m]
    lat_vel_th: float = 0.35  # [m/s]


@dataclass(frozen=True)
class CfbConfig:
    """Conditional focused branching: belief model, safety assessment, branching, value."""

    return_time: float = 1.5  # [s] lane keeping: d_dot ~ -d / this (back to the centre)
    keep_lat_std: float = 0.03  # [m/s] lane keeping's d_dot spread at the centre (calibrated)
    return_spread: float = 1.0  # [-] returning, the spread grows by this x |d| / return_time
    settle_lat_std: float = 0.75  # [m/s] extra spread just after arriving in a lane
    settle_time: float = 1.7  # [s] decay time constant of that extra spread
    lc_lat_speed: float = 1.0  # [m/s] mean |d_dot| of a lane change
    lc_lat_std: float = 0.6  # [m/s] its spread
    heading_std: float = 0.0  # [rad] heading noise assumed on top of scene.heading_std
    prior: float = 0.05  # [probability] prior of each available lane change
    start_rate: float = 0.05  # [1/s] rate at which a lane keeper starts a lane change
    lc_duration: float = 3.0  # [s] mean duration of a lane change (its end rate)
    branch_prob: float = 0.1  # [probability] an intention is branched on at or above this
    max_risky: int = 2  # vehicles branched on
    max_scenarios: int = 4  # scenarios kept (most probable, renormalised)
    min_severity: float = 0.05  # [-] open-loop severity change that makes a vehicle risky
    conflict_headway: float = 1.5  # [s] open-loop conflict if gap < v * this + s0
    min_lat_speed: float = 1.0  # [m/s] lateral speed assumed for a lane change (open loop)
    risk_weight: float = 1.0  # [-] lambda: + lambda * max_{p_s >= risk_prob} safety cost
    risk_prob: float = 0.1  # [probability] scenarios this likely enter the risk term


@dataclass(frozen=True)
class RssConfig:
    """RSS parameters (EPSILON safety.rss)."""

    rho: float = 0.2  # [s] response time
    a_lon_max: float = 2.0  # [m/s^2]
    b_lon_min: float = 5.0  # [m/s^2] (tuned: EPSILON 4.0)
    b_lon_max: float = 5.0  # [m/s^2]
    a_lat_max: float = 1.0  # [m/s^2]
    b_lat_min: float = 1.0  # [m/s^2]
    mu: float = 0.5  # [m] lateral fluctuation margin


@dataclass(frozen=True)
class CollisionConfig:
    """Strict collision check (EPSILON safety.strict)."""

    inflation: float = 0.1  # [m] added to every box's length and width


@dataclass(frozen=True)
class CostConfig:
    """EUDM cost weights (EPSILON cost{}); the terms are defined in ``cost.py``."""

    discount: float = 0.7  # [-] layer weight w_i = t_i * discount^i
    lack_speed: float = 0.3  # [1/(m/s)] E1 per m/s below v_d
    over_speed: float = 0.03  # [1/(m/s)] E1 per m/s above v_d + speed_tolerate_gap
    speed_tolerate_gap: float = 1.0  # [m/s]
    leading_distance_th: float = 120.0  # [m] E2: leaders within this block the ego
    min_distance_ratio: float = 0.4  # [-] E2 floor of (th - gap) / th
    blocked_by_leader: float = 0.02  # [1/(m/s)] E2 per m/s faster than the leader
    leader_blocked_desired: float = 0.5  # [1/(m/s)] E2 per m/s leader below v_d (tuned: 0.1)
    rss_too_fast: float = 0.5  # [1/(m/s)] S1: w * v * 10^(exp * |v - v_up|)
    rss_too_fast_exp: float = 0.25  # [1/(m/s)]
    rss_too_slow: float = 0.6  # [1/(m/s)]
    rss_too_slow_exp: float = 0.35  # [1/(m/s)]
    rss_max_excess: float = 12.0  # [m/s] cap on |v - v_bound| in the exponent (finite costs)
    rss_cost_offset: float = 0.0  # [-] subtracted from 10^(...): 1 makes S1 continuous
    forbidden_lane: float = 0.1  # [-] S2 (no forbidden lanes on these roads; kept for parity)
    lc_left: float = 0.015  # [1/(m/s)] N1 per layer * max(lc_cost_speed_floor, v)
    lc_right: float = 0.015  # [1/(m/s)] (tuned: EPSILON 0.06, a keep-right bias)
    cancel: float = 8.0  # [1/(m/s)] N1 of a cancelled lane change
    lc_cost_speed_floor: float = 10.0  # [m/s]
    tail_speed: float = 0.5  # [1/(m/s)] per m/s below v_d at the horizon end
    # route (this project's addition; docs/design/eudm.md, "Route"): per layer, per lane change
    # left to a goal lane (counted from the lane the layer's action tracks)
    route_base: float = 3.0  # [-] at any distance
    route_lane: float = 25.0  # [-] plus this times the urgency (planners/route.py::urgency)
    route_lc_distance: float = 150.0  # [m] distance one lane change is budgeted
    route_horizon: float = 400.0  # [m] the urgency rises over this slack
    route_max_urgency: float = 3.0  # [-] cap of the urgency behind schedule
    route_miss: float = 1000.0  # [-] once, a rollout passing the route's end off its goal lanes
    route_progress_speed: float = 2.0  # [m/s] below it, heading for a lane is not being in it


@dataclass(frozen=True)
class ReactiveConfig:
    """Reactive branching (this project's addition): immediate lateral switches."""

    emergency: bool = True  # every sequence rejected: also try immediate lateral switches
    evasive: bool = True  # hazard ahead: add immediate lateral switches to the tree
    evasive_ttc: float = 3.0  # [s] hazard: ego-lane vehicle ahead with TTC below this,
    evasive_slow_speed: float = 5.0  # [m/s] or slower than this ...
    evasive_range: float = 60.0  # [m] ... within this range


@dataclass(frozen=True)
class BudgetConfig:
    """Wall-clock budget of one decision: past it, the planner skips its optional work (the
    less likely scenarios, the emergency batch) and flags the decision (``Decision.fallback``).
    The default is about 4x the slowest decision of the recorded episodes on a loaded 2-core
    machine, so seeded runs stay reproducible; only stage boundaries are checked (a rollout
    batch is never cut short)."""

    decision_s: float | None = 1.0  # [s] per decision; None: unlimited


@dataclass(frozen=True)
class EudmConfig:
    """Every EUDM parameter, by concern (see the section classes)."""

    tree: TreeConfig = field(default_factory=TreeConfig)
    key_vehicles: KeyVehicleConfig = field(default_factory=KeyVehicleConfig)
    agents: AgentModelConfig = field(default_factory=AgentModelConfig)
    intention_rule: IntentionRuleConfig = field(default_factory=IntentionRuleConfig)
    cfb: CfbConfig = field(default_factory=CfbConfig)
    rss: RssConfig = field(default_factory=RssConfig)
    collision: CollisionConfig = field(default_factory=CollisionConfig)
    cost: CostConfig = field(default_factory=CostConfig)
    reactive: ReactiveConfig = field(default_factory=ReactiveConfig)
    budget: BudgetConfig = field(default_factory=BudgetConfig)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> EudmConfig:
        """An ``EudmConfig`` with the defaults overridden by the nested mapping ``data``
        (section -> field -> value); ``ValueError`` naming an unknown section or field."""
        return _from_dict(cls, data, "EudmConfig")

    def replace(self, **sections: Mapping[str, Any]) -> EudmConfig:
        """A copy with fields of the named sections overridden, e.g.
        ``config.replace(cfb={"keep_lat_std": 0.175})``."""
        return _from_dict(EudmConfig, sections, "EudmConfig", self)


def _from_dict(cls: type, data: Mapping[str, Any], where: str, base: Any = None) -> Any:
    if not isinstance(data, Mapping):
        raise ValueError(f"{where}: expected a mapping, got {type(data).__name__}")
    base = cls() if base is None else base
    known = {f.name: f for f in dataclasses.fields(cls)}
    changes = {}
    for key, value in data.items():
        if key not in known:
            raise ValueError(f"{where}: unknown key {key!r}; allowed: {', '.join(known)}")
        current = getattr(base, key)
        if dataclasses.is_dataclass(current):
            changes[key] = _from_dict(type(current), value, f"{where}.{key}", current)
        else:
            changes[key] = value
    return dataclasses.replace(base, **changes)


__all__ = ["AgentModelConfig", "BudgetConfig", "CfbConfig", "CollisionConfig", "CostConfig",
           "EudmConfig", "IntentionRuleConfig", "KeyVehicleConfig", "ReactiveConfig",
           "RssConfig", "TreeConfig"]
