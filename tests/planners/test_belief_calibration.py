"""The CFB belief against the simulator's ground truth: CutIn-v0 drivers that drift toward the
ego's lane before a cut-in are flagged, lane keepers are not (the belief's lane-keeping model is
calibrated on this traffic: see ``EudmConfig.cfb_keep_lat_std``)."""

import gymnasium as gym
import numpy as np

import epsilon_gym  # noqa: F401
from epsilon_gym.planners.eudm import EudmConfig, cfb
from epsilon_gym.planners.eudm.world import Tracker, perceive
from epsilon_gym.traffic.state import LEFT, RIGHT


def _observe(config: EudmConfig, seeds: range, noise: dict | None = None):
    """Per observation (every 0.5 s, the planner's period): belief toward the drift side for
    drifting drivers, max lane-change belief for lane keepers."""
    drift_last, keep = {}, []
    for seed in seeds:
        env = gym.make("epsilon_gym/CutIn-v0", config={"perception_noise": noise} if noise else None)
        env.reset(seed=seed)
        u = env.unwrapped
        tracker, belief = Tracker(), cfb.IntentionBelief(config)
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(1)  # IDM car following in the ego lane
            done = term or trunc
            scene = u.perceive()
            if scene.n == 0:
                continue
            p = perceive(scene, config, tracker)
            post = belief.update(scene, p)
            idx = scene.ids
            tr = u.traffic
            drifting = u._drift_left[idx] >= 0
            lane_keeping = ~drifting & ~u._cutting[idx] & (tr.target_lane[idx] == p.lane) \
                & ~tr.crashed[idx] & (np.abs(p.d) < 0.5)
            keep.extend(np.maximum(post[lane_keeping, LEFT], post[lane_keeping, RIGHT]).tolist())
            for j in np.flatnonzero(drifting):
                side = LEFT if u._drift_speed[idx[j]] > 0 else RIGHT
                drift_last[(seed, int(idx[j]))] = post[j, side]
        env.close()
    return np.array(list(drift_last.values())), np.array(keep)


def test_drifts_are_flagged_and_lane_keepers_are_not():
    c = EudmConfig()
    drift, keep = _observe(c, range(3000, 3006))
    assert len(drift) >= 5 and len(keep) > 500
    # by the end of its drift (before the commit) nearly every cut-in driver is branched on
    assert np.mean(drift >= c.cfb_branch_prob) >= 0.8, drift
    # lane keepers (near their lane centre) are almost never
    assert np.mean(keep >= c.cfb_branch_prob) < 0.01


def test_heading_noise_of_the_scene_keeps_lane_keepers_calm():
    """With heading noise in the env, the scene reports it and the belief widens its lateral
    speed model, so noise alone does not make lane keepers look like lane changers."""
    c = EudmConfig()
    env = gym.make("epsilon_gym/CutIn-v0", config={"perception_noise": {"heading_std": 0.01}})
    env.reset(seed=0)
    assert env.unwrapped.perceive().heading_std == 0.01
    _, keep = _observe(c, range(3000, 3003), noise={"heading_std": 0.01})
    assert np.mean(keep >= 0.5) < 0.02
