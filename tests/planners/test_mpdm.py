"""MPDM baseline: three lateral policies over one 4 s layer."""

import numpy as np

from epsilon_gym.planners.mpdm import MpdmPlanner
from epsilon_gym.testing import make_scene
from epsilon_gym.traffic.ego_control import ACCELERATE, split_action
from epsilon_gym.traffic.state import KEEP, LEFT


def test_policies_per_lane():
    d = MpdmPlanner().plan(make_scene([], ego_lane=1, lanes=3))
    assert set(d.costs) == {"LK", "LCL", "LCR"} and d.rollouts == 3
    d = MpdmPlanner().plan(make_scene([], ego_lane=0, lanes=3))
    assert set(d.costs) == {"LK", "LCR"}
    assert d.ego.t[-1] >= 4.0 - 1e-9 and len(d.sequence) == 4
    assert split_action(d.action) == (KEEP, ACCELERATE)  # free road: keep, drive on


def test_overtakes_a_slow_leader_and_rejects_collisions():
    scene = make_scene([dict(lane=1, ds=30.0, speed=12.0), dict(lane=2, ds=8.0, speed=12.0),
                        dict(lane=2, ds=-12.0, speed=25.0)], ego_lane=1, ego_speed=25.0)
    d = MpdmPlanner().plan(scene)
    assert split_action(d.action)[0] == LEFT  # the free left lane
    for name in d.rejected:
        assert np.isinf(d.costs[name]) and "collision" in d.rejected[name]
    assert d.costs["LCL"] < d.costs["LK"]


def test_lane_change_in_progress_continue_or_cancel():
    d = MpdmPlanner().plan(make_scene([], ego_lane=1, ego_target_lane=0))
    assert set(d.costs) == {"LCL", "LK"}
    assert split_action(d.action)[0] == LEFT  # cancelling costs more
