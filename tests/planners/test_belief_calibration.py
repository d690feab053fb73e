"""The CFB belief against the simulator's ground truth: CutIn-v0 drivers that drift toward the
ego's lane before a cut-in are flagged, lane keepers are not (the belief's lane-keeping model is
calibrated on this traffic: see ``EudmConfig().cfb.keep_lat_std``)."""

import gymnasium as gym
import numpy as np

import epsilon_gym  # noqa: F401
from epsilon_gym.bench.calibration import observe_belief as _observe
from epsilon_gym.planners.eudm import EudmConfig


def test_drifts_are_flagged_and_lane_keepers_are_not():
    c = EudmConfig()
    # 10 seeds: the false-positive rate of lane keepers is about 0.9 %, so fewer seeds
    # estimate it too loosely for the 1 % bound
    drift, keep, _ = _observe(c, range(3000, 3010))
    assert len(drift) >= 5 and len(keep) > 500
    # by the end of its drift (before the commit) nearly every cut-in driver is branched on
    assert np.mean(drift >= c.cfb.branch_prob) >= 0.8, drift
    # lane keepers (near their lane centre) are almost never
    assert np.mean(keep >= c.cfb.branch_prob) < 0.01


def test_heading_noise_of_the_scene_keeps_lane_keepers_calm():
    """With heading noise in the env, the scene reports it and the belief widens its lateral
    speed model, so noise alone does not make lane keepers look like lane changers."""
    c = EudmConfig()
    env = gym.make("epsilon_gym/CutIn-v0", config={"perception_noise": {"heading_std": 0.01}})
    env.reset(seed=0)
    assert env.unwrapped.perceive().heading_std == 0.01
    _, keep, _ = _observe(c, range(3000, 3003), noise={"heading_std": 0.01})
    assert np.mean(keep >= 0.5) < 0.02
