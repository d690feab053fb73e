"""The CFB belief against the simulator's ground truth on CutIn-v0: how many of the cut-in
drivers' drifts it flags before they commit, and how often it flags a lane keeper.

    python -m epsilon_gym.bench.calibration --seeds 7000-7029 [--noise POS_STD,HDG_STD]

prints both for the default ``EudmConfig`` and for the earlier lane-keeping model (spread
0.175 m/s at the lane centre, no return or settling terms), and the 99th percentile of the lane
keepers' lateral speed away from their centre once settled, 5 s after a lane change (what
``cfb_keep_lat_std`` is set from). The ego follows its lane with IDM
(semantic action 1); the belief is updated every 0.5 s, EUDM's planning period. Ground truth
comes from ``env.unwrapped.oracle_state()``.
"""

from __future__ import annotations

import numpy as np

from ..planners.eudm import cfb
from ..planners.eudm.config import EudmConfig
from ..planners.eudm.world import Tracker, perceive
from ..traffic.state import KEEP, LEFT, RIGHT

SETTLED_AFTER = 5.0  # [s] in its lane (or never seen arriving): past a lane change's overshoot
EARLIER_LANE_KEEPING = {"cfb_keep_lat_std": 0.175, "cfb_return_spread": 0.0, "cfb_settle_lat_std": 0.0}


def observe_belief(config: EudmConfig, seeds,
                   noise: dict | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(drift, keep, away): for every drift, the belief toward its side at its last observation
    before the commit; for every observation of a lane keeper within 0.5 m of its lane centre,
    its larger lane-change belief and, once settled (``SETTLED_AFTER``), its perceived lateral
    speed away from the centre [m/s]."""
    import gymnasium as gym

    import epsilon_gym  # noqa: F401  (registers the envs)

    drift_last, keep, away = {}, [], []
    for seed in seeds:
        env = gym.make("epsilon_gym/CutIn-v0", config={"perception_noise": noise} if noise else None)
        env.reset(seed=int(seed))
        u = env.unwrapped
        tracker, belief = Tracker(), cfb.IntentionBelief(config)
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(1)  # keep lane, IDM car following
            done = term or trunc
            scene = u.perceive()
            if scene.n == 0:
                continue
            p = perceive(scene, config, tracker)
            post = belief.update(scene, p)
            truth = u.oracle_state()
            tr, intent = truth["traffic"], truth["intentions"][scene.ids]
            in_lane = tr.target_lane[scene.ids] == p.lane  # not (yet) changing lanes
            drifting = (intent != KEEP) & in_lane & (p.lane != scene.ego.lane)  # not arrived yet
            lane_keeping = (intent == KEEP) & in_lane & ~tr.crashed[scene.ids] & (np.abs(p.d) < 0.5)
            keep.extend(np.maximum(post[lane_keeping, LEFT], post[lane_keeping, RIGHT]).tolist())
            settled = lane_keeping & (p.lane_age >= SETTLED_AFTER)
            away.extend((p.d_dot * np.sign(p.d))[settled].tolist())
            for j in np.flatnonzero(drifting):
                drift_last[(int(seed), int(scene.ids[j]))] = post[j, intent[j]]
        env.close()
    return np.array(list(drift_last.values())), np.array(keep), np.array(away)


def summary(config: EudmConfig, seeds, noise: dict | None = None) -> dict:
    """Counts and shares [%] of ``observe_belief`` at ``config.cfb_branch_prob`` and at 0.5, and
    the 99th percentile of the settled lane keepers' lateral speed away from their centre [m/s]."""
    drift, keep, away = observe_belief(config, seeds, noise)
    th = config.cfb_branch_prob
    return {"drifts": len(drift), "drifts_flagged_pct": 100.0 * float(np.mean(drift >= th)),
            "keeper_observations": len(keep), "keepers_flagged_pct": 100.0 * float(np.mean(keep >= th)),
            "keepers_likely_pct": 100.0 * float(np.mean(keep >= 0.5)),
            "keeper_away_speed_p99": float(np.percentile(away, 99))}


if __name__ == "__main__":
    import argparse
    import dataclasses

    ap = argparse.ArgumentParser(description="CFB belief against CutIn-v0 ground truth")
    ap.add_argument("--seeds", default="7000-7029", help="first-last (inclusive)")
    ap.add_argument("--noise", default=None, help="position_std,heading_std [m, rad]")
    args = ap.parse_args()
    lo, hi = (int(v) for v in args.seeds.split("-"))
    noise = None
    if args.noise:
        pos, hdg = (float(v) for v in args.noise.split(","))
        noise = {"position_std": pos, "heading_std": hdg}
    base = EudmConfig()
    for name, cfg in (("calibrated (default)", base),
                      ("earlier lane keeping", dataclasses.replace(base, **EARLIER_LANE_KEEPING))):
        r = summary(cfg, range(lo, hi + 1), noise)
        print(f"{name:22s} drifts {r['drifts']:4d}: flagged {r['drifts_flagged_pct']:5.1f} % | "
              f"lane-keeper observations {r['keeper_observations']:6d}: flagged {r['keepers_flagged_pct']:.2f} %, "
              f"p >= 0.5 {r['keepers_likely_pct']:.2f} %")
    print(f"settled lane keepers' lateral speed away from their centre, p99: "
          f"{r['keeper_away_speed_p99']:.3f} m/s")
