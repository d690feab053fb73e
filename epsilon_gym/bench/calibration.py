"""The CFB belief against the simulator's ground truth on CutIn-v0 (``env.oracle_state()``): how
many cut-in drifts it flags before the commit, how often it flags a lane keeper
(``epsilon-gym bench calibration``; see docs/design/benchmarks.md)."""

from __future__ import annotations

import numpy as np

from ..agents.episode import Step, make_env, run_episode
from ..agents.scripted import ConstantSemanticAgent
from ..planners.eudm import cfb
from ..planners.eudm.config import EudmConfig
from ..planners.eudm.perception import Tracker, perceive
from ..traffic.ego_control import MAINTAIN, action_index
from ..traffic.state import KEEP, LEFT, RIGHT

SETTLED_AFTER = 5.0  # [s] in its lane (or never seen arriving): past a lane change's overshoot
# the lane-keeping model before the calibration (spread 0.175 m/s, no return or settling terms)
EARLIER_LANE_KEEPING = {"cfb": {"keep_lat_std": 0.175, "return_spread": 0.0,
                                "settle_lat_std": 0.0}}


def observe_belief(config: EudmConfig, seeds,
                   noise: dict | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(drift, keep, away): for every drift, the belief toward its side at its last observation
    before the commit; for every observation of a lane keeper within 0.5 m of its lane centre,
    its larger lane-change belief and, once settled (``SETTLED_AFTER``), its perceived lateral
    speed away from the centre [m/s]. The ego keeps its lane with IDM car following (semantic
    action keep lane, maintain); the belief is updated after every policy step."""
    drift_last: dict = {}
    keep: list[float] = []
    away: list[float] = []
    agent = ConstantSemanticAgent(action_index(KEEP, MAINTAIN), "keep-maintain")
    for seed in seeds:
        env = make_env("epsilon_gym/CutIn-v0", {"perception_noise": noise} if noise else None)
        u = env.unwrapped
        tracker, belief = Tracker(), cfb.IntentionBelief(config)

        def on_step(step: Step, seed=int(seed), u=u, tracker=tracker, belief=belief) -> None:
            scene = u.perceive()
            if scene.n == 0:
                return
            p = perceive(scene, config, tracker)
            post = belief.update(scene, p)
            truth = u.oracle_state()
            tr, intent = truth.traffic, truth.intentions[scene.ids]
            in_lane = tr.target_lane[scene.ids] == p.lane  # not (yet) changing lanes
            drifting = (intent != KEEP) & in_lane & (p.lane != scene.ego.lane)  # not arrived yet
            lane_keeping = ((intent == KEEP) & in_lane & ~tr.crashed[scene.ids]
                            & (np.abs(p.d) < 0.5))
            keep.extend(np.maximum(post[lane_keeping, LEFT], post[lane_keeping, RIGHT]).tolist())
            settled = lane_keeping & (p.lane_age >= SETTLED_AFTER)
            away.extend((p.d_dot * np.sign(p.d))[settled].tolist())
            for j in np.flatnonzero(drifting):
                drift_last[(seed, int(scene.ids[j]))] = post[j, intent[j]]

        try:
            run_episode(env, agent, int(seed), on_step=on_step)
        finally:
            env.close()
    return np.array(list(drift_last.values())), np.array(keep), np.array(away)


def summary(config: EudmConfig, seeds, noise: dict | None = None) -> dict:
    """Counts and shares [%] of ``observe_belief`` at ``config.cfb.branch_prob`` and at 0.5, and
    the 99th percentile of the settled lane keepers' lateral speed away from their centre
    [m/s]."""
    drift, keep, away = observe_belief(config, seeds, noise)
    th = config.cfb.branch_prob
    return {"drifts": len(drift), "drifts_flagged_pct": 100.0 * float(np.mean(drift >= th)),
            "keeper_observations": len(keep),
            "keepers_flagged_pct": 100.0 * float(np.mean(keep >= th)),
            "keepers_likely_pct": 100.0 * float(np.mean(keep >= 0.5)),
            "keeper_away_speed_p99": float(np.percentile(away, 99))}


def calibration_report(seeds, noise: dict | None = None) -> dict:
    """``summary`` for the default ``EudmConfig`` and for the earlier lane-keeping model
    (``EARLIER_LANE_KEEPING``): ``{"calibrated (default)": ..., "earlier lane keeping": ...}``."""
    base = EudmConfig()
    return {"calibrated (default)": summary(base, seeds, noise),
            "earlier lane keeping": summary(EudmConfig.from_dict(EARLIER_LANE_KEEPING),
                                            seeds, noise)}


def print_calibration_report(report: dict) -> None:
    """One line per config, then the settled lane keepers' p99 away speed (default config)."""
    for name, r in report.items():
        print(f"{name:22s} drifts {r['drifts']:4d}: flagged {r['drifts_flagged_pct']:5.1f} % | "
              f"lane-keeper observations {r['keeper_observations']:6d}: "
              f"flagged {r['keepers_flagged_pct']:.2f} %, p >= 0.5 {r['keepers_likely_pct']:.2f} %")
    p99 = report["calibrated (default)"]["keeper_away_speed_p99"]
    print(f"settled lane keepers' lateral speed away from their centre, p99: {p99:.3f} m/s")
