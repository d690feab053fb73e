"""The per-step ``info`` keys every epsilon_gym env returns (same keys at reset and every step,
so Minari can record them). Units: SI."""

INFO_KEYS = (
    "time",                # [s] simulated time since reset
    "speed",               # [m/s] ego speed
    "speed_limit",         # [m/s] speed limit of the ego's lane
    "crashed",             # bool: the ego has collided (now or earlier in the episode)
    "collision",           # bool: a collision happened during this step
    "at_fault",            # bool: this step's collision is the ego's fault (see envs/safety.py)
    "offroad",             # bool: the ego's centre is outside every lane
    "lane",                # int: the ego's current lane id (highway-env ids, growing rightwards)
    "lane_change",         # bool: the ego's lane id changed during this step
    "acceleration",        # [m/s^2] ego longitudinal acceleration at the end of the step
    "jerk",                # [m/s^3] mean |longitudinal jerk| over the step's simulation ticks
    "max_abs_jerk",        # [m/s^3] max |longitudinal jerk| over the step's ticks
    "lateral_acceleration",  # [m/s^2] max |v * yaw rate| over the step's ticks
    "min_ttc",             # [s] min time-to-collision to the ego-lane leader over the step
                           # (inf: none)
    "time_headway",        # [s] gap / speed to the ego-lane leader at the end of the step
                           # (inf: none)
    "progress",            # [m] distance travelled along the road since reset (cumulative)
    "step_progress",       # [m] distance travelled along the road during this step
    "route_completed",     # bool: the ego reached a goal lane of its route (the episode
                           # terminates: success); False without a route
    "route_failed",        # bool: the route became unreachable (goal point passed in another
                           # lane: terminates) or the episode timed out before it was completed
    "distance_to_goal",    # [m] distance along x left to the route's end point (0 once
                           # completed; inf without a route)
    "action",              # the action applied (as given)
    "rewards",             # dict of unweighted reward terms
)
