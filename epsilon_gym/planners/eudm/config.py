"""``EudmConfig``: every EUDM parameter in one place (tree, key vehicles, agent model, intention
rule, CFB, RSS, collision check and cost weights).

Defaults are EPSILON's released configuration (``eudm_config.pb.txt`` at 155f1b1, see
``shared/reference/epsilon.md`` section 1) wherever it specifies one, except three values tuned
for highway-env's faster, denser traffic (marked in the comments: RSS b_lon_min, the
blocked-by-leader weight, the right lane-change cost); the CFB block is this project's design
(EPSILON never released CFB). Units: SI (m, s, m/s, m/s^2).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ...traffic.drivers import PLANNER_DEFAULT_AGENT


@dataclass(frozen=True)
class EudmConfig:
    # ---- DCP-tree and forward simulation (EPSILON sim.duration) ------------------------------
    tree_height: int = 5            # layers
    layer_time: float = 1.0         # [s] layer and decision-point spacing
    step_time: float = 0.2          # [s] simulation step
    # ---- key vehicles (EPSILON UpdateKeyVehicles) --------------------------------------------
    max_key_vehicles: int = 8       # bound on simulated agents (nearest per lane group first)
    key_front_base: float = 100.0   # [m] front range = clamp(v * t_comfort + base, min, max)
    key_front_min: float = 30.0
    key_front_max: float = 170.0
    key_comfort_min: float = 5.0    # [s] t_comfort = max(min, v / div)
    key_comfort_div: float = 1.6
    key_rear_min: float = 20.0      # [m] rear range = max(min, |v_other| * time)
    key_rear_time: float = 5.0      # [s]
    key_second_lane_prob: float = 0.1  # vehicles two lanes over are kept if moving toward us
    # ---- agent model in the rollouts (EPSILON sim.agent, PLANNER_DEFAULT_AGENT) ---------------
    agent_params: dict = field(default_factory=lambda: dict(PLANNER_DEFAULT_AGENT))
    agent_lc_lookahead_time: float = 1.0   # [s] pure-pursuit look-ahead of a lane-changing agent
    agent_decel_horizon: float = 2.0       # [s] braking agent: v0 = max(0, v + a * horizon)
                                           # (EPSILON uses its horizon; from 0.5 s speed
                                           # differences that over-predicts brief braking)
    agent_accel_deadband: float = 0.5      # [m/s^2] |a_est| below this counts as 0
    # ---- lateral intention rule (EPSILON NaiveRuleBasedLateralBehaviorPrediction) -------------
    lat_offset_th: float = 0.4      # [m]  d > 0.4 ...
    lat_vel_th: float = 0.35        # [m/s] ... and d-dot > 0.35 -> LCL (mirrored for LCR)
    # ---- CFB (this project's design, see cfb.py) ---------------------------------------------
    cfb_return_time: float = 1.5    # [s] lane keeping: d_dot ~ -d / this (back to the centre)
    cfb_keep_lat_std: float = 0.03  # [m/s] lane keeping's d_dot spread at the lane centre,
                                    # set from the simulated lane keepers (99 % of the settled
                                    # ones drift away from their centre slower than 0.002 m/s:
                                    # python -m epsilon_gym.bench.calibration)
    cfb_return_spread: float = 1.0  # moving back toward the centre, the spread grows by this
                                    # x |d| / return time (returns come at varied rates)
    cfb_settle_lat_std: float = 0.75  # [m/s] extra spread just after a vehicle arrived in its
    cfb_settle_time: float = 1.7      # [s] lane (overshoot), decaying with this time constant
    cfb_lc_lat_speed: float = 1.0   # [m/s] mean |d_dot| of a lane change
    cfb_lc_lat_std: float = 0.6     # [m/s] its spread
    cfb_heading_std: float = 0.0    # [rad] heading noise assumed on top of scene.heading_std
    cfb_prior: float = 0.05         # prior probability of each available lane change
    cfb_start_rate: float = 0.05    # [1/s] rate at which a lane keeper starts a lane change
    cfb_lc_duration: float = 3.0    # [s] mean duration of a lane change (its end rate)
    cfb_branch_prob: float = 0.1    # an intention is branched on if its probability >= this
    cfb_max_risky: int = 2          # vehicles branched on
    cfb_max_scenarios: int = 4      # scenarios kept (most probable, renormalised)
    cfb_min_severity: float = 0.05  # open-loop severity change that makes a vehicle risky
    cfb_conflict_headway: float = 1.5  # [s] open-loop check: conflict if gap < v * this + s0
    cfb_min_lat_speed: float = 1.0  # [m/s] lateral speed assumed for a lane change (open loop)
    cfb_risk_weight: float = 1.0    # lambda: + lambda * max_{p_s >= risk_prob} safety cost
    cfb_risk_prob: float = 0.1      # scenarios at least this likely enter the risk term
    # ---- RSS (EPSILON safety.rss) -------------------------------------------------------------
    rss_rho: float = 0.2            # [s] response time
    rss_a_lon_max: float = 2.0
    rss_b_lon_min: float = 5.0      # EPSILON 4.0 with a 5 m/s^2 ego hard brake; ours brakes 6
    rss_b_lon_max: float = 5.0
    rss_a_lat_max: float = 1.0
    rss_b_lat_min: float = 1.0
    rss_mu: float = 0.5             # [m] lateral fluctuation margin
    # ---- strict collision check (EPSILON safety.strict) ---------------------------------------
    inflation: float = 0.1          # [m] added to every box's length and width
    # ---- cost weights (EPSILON cost{}) --------------------------------------------------------
    discount: float = 0.7           # layer weight w_i = t_i * discount^i
    lack_speed_cost: float = 0.3    # E1: v < v_d
    over_speed_cost: float = 0.03   # E1: v > v_d + gap
    speed_tolerate_gap: float = 1.0
    leading_distance_th: float = 120.0  # E2
    min_distance_ratio: float = 0.4
    blocked_by_leader_cost: float = 0.02
    leader_blocked_desired_cost: float = 0.5  # EPSILON 0.1; raised for overtaking (EPSILON#20)
    rss_too_fast_cost: float = 0.5  # S1: w * v * 10^(e * |v - v_up|)
    rss_too_fast_exp: float = 0.25
    rss_too_slow_cost: float = 0.6
    rss_too_slow_exp: float = 0.35
    rss_max_excess: float = 12.0    # [m/s] cap on |v - v_bound| in the exponent (finite costs)
    rss_cost_offset: float = 0.0    # subtracted from 10^(...): 1 makes S1 continuous at the bound
    forbidden_lane_cost: float = 0.1  # S2 (no forbidden lanes on these roads; kept for parity)
    lc_left_cost: float = 0.015     # N1 per layer * max(10, v)
    lc_right_cost: float = 0.015    # EPSILON 0.06 (keep-right bias); highway-env has no such rule
    cancel_cost: float = 8.0
    lc_cost_speed_floor: float = 10.0
    tail_speed_cost: float = 0.5    # tail cost per m/s of speed below v_d at the horizon end
                                    # (EPSILON declares a tail cost but never sets it)
    # ---- reactive branching (this project's addition) ---------------------------------------
    emergency_branching: bool = True  # all rejected: also try immediate lateral switches
    evasive_branching: bool = True    # hazard ahead: add immediate lateral switches to the tree
    evasive_ttc: float = 3.0          # [s] hazard: ego-lane vehicle ahead with TTC below this,
    evasive_slow_speed: float = 5.0   # [m/s] or slower than this within evasive_range
    evasive_range: float = 60.0       # [m]

    @property
    def horizon(self) -> float:
        """Nominal horizon [s] (first layer full length)."""
        return self.tree_height * self.layer_time
