"""Conditional focused branching (CFB, this project's design): a Bayes filter over each
vehicle's lateral intention, the open-loop safety assessment that picks the risky vehicles, the
scenarios branched over their intentions, and the policy value over those scenarios
(docs/design/eudm.md, "Conditional focused branching")."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ...traffic.ego_control import target_lane_for
from ...traffic.neighbours import OVERLAP_MIN
from ...traffic.scene import Scene
from ...traffic.state import KEEP, LEFT, RIGHT
from .config import EudmConfig
from .perception import Perception


def rule_intentions(p: Perception, c: EudmConfig) -> np.ndarray:
    """EPSILON's deterministic rule (one intention per vehicle, (n,))."""
    r = c.intention_rule
    left = (p.d > r.lat_offset_th) & (p.d_dot > r.lat_vel_th) & p.left_ok
    right = (p.d < -r.lat_offset_th) & (p.d_dot < -r.lat_vel_th) & p.right_ok
    return np.where(left, LEFT, np.where(right, RIGHT, KEEP)).astype(np.int64)


def one_hot(intentions: np.ndarray) -> np.ndarray:
    """(n,) intentions -> (n, 3) probabilities."""
    out = np.zeros((len(intentions), 3))
    out[np.arange(len(intentions)), intentions] = 1.0
    return out


def intention_likelihood(p: Perception, position_std: float, c: EudmConfig) -> np.ndarray:
    """Likelihood (n, 3) of each vehicle's observed lateral speed under (LK, LCL, LCR); 0 for
    a side without a lane."""
    tau = c.cfb.return_time
    obs_var = p.d_dot_std**2 + (position_std / tau) ** 2
    settle = c.cfb.settle_lat_std * np.exp(-p.lane_age / c.cfb.settle_time)
    returning = np.where(p.d * p.d_dot < 0.0, c.cfb.return_spread * p.d / tau, 0.0)
    var_k = c.cfb.keep_lat_std**2 + returning**2 + settle**2 + obs_var
    var_lc = c.cfb.lc_lat_std**2 + obs_var

    def gauss(x, mean, var):
        return np.exp(-0.5 * (x - mean) ** 2 / var) / np.sqrt(var)

    lk = gauss(p.d_dot, -p.d / tau, var_k)

    def lane_change(v):  # v: lateral speed toward the side; moving the other way decays like LK
        away = np.minimum(v, 0.0)
        return (gauss(np.maximum(v, 0.0), c.cfb.lc_lat_speed, var_lc)
                * np.exp(-0.5 * away**2 / var_k))

    ll = np.where(p.left_ok, lane_change(p.d_dot), 0.0)
    lr = np.where(p.right_ok, lane_change(-p.d_dot), 0.0)
    return np.column_stack([lk, ll, lr]) + 1e-300


def prior_belief(p: Perception, c: EudmConfig) -> np.ndarray:
    """(n, 3) prior: ``cfb.prior`` per available side."""
    pl = np.where(p.left_ok, c.cfb.prior, 0.0)
    pr = np.where(p.right_ok, c.cfb.prior, 0.0)
    return np.column_stack([1.0 - pl - pr, pl, pr])


def soft_intentions(p: Perception, position_std: float, c: EudmConfig) -> np.ndarray:
    """One-shot belief (n, 3): prior x likelihood, normalised (no tracking)."""
    b = prior_belief(p, c) * intention_likelihood(p, position_std, c)
    return b / b.sum(axis=1, keepdims=True)


class IntentionBelief:
    """Bayes filter over each tracked id's lateral intention (LK, LCL, LCR): a Markov
    transition (``cfb.start_rate``, ``cfb.lc_duration``) between observations at most
    ``max_gap`` [s] apart in the same lane, then ``intention_likelihood``."""

    def __init__(self, config: EudmConfig, max_gap: float = 1.5) -> None:
        self.config = config
        self.max_gap = max_gap
        self.reset()

    def reset(self) -> None:
        self.ids = np.zeros(0, dtype=np.int64)
        self.data = np.zeros((0, 5))  # time, lane, belief (K, L, R)

    def update(self, scene: Scene, p: Perception) -> np.ndarray:
        """The posterior (n, 3) of the scene's vehicles after this observation."""
        c = self.config
        ids = np.asarray(scene.ids, dtype=np.int64)
        prior = prior_belief(p, c)
        if len(self.ids) and len(ids):
            pos = np.clip(np.searchsorted(self.ids, ids), 0, len(self.ids) - 1)
            prev = self.data[pos]
            gap = scene.time - prev[:, 0]
            seen = ((self.ids[pos] == ids) & (gap >= 0) & (gap <= self.max_gap)
                    & (prev[:, 1] == p.lane))
            dt = np.where(seen, gap, 0.0)[:, None]
            start = 1.0 - np.exp(-c.cfb.start_rate * dt)  # K -> L and K -> R each
            end = 1.0 - np.exp(-dt / c.cfb.lc_duration)  # L -> K, R -> K
            b = prev[:, 2:]
            pred = np.column_stack([b[:, 0] * (1.0 - 2.0 * start[:, 0])
                                    + (b[:, 1] + b[:, 2]) * end[:, 0],
                                    b[:, 1] * (1.0 - end[:, 0]) + b[:, 0] * start[:, 0],
                                    b[:, 2] * (1.0 - end[:, 0]) + b[:, 0] * start[:, 0]])
            pred = np.where(prior > 0, pred, 0.0)
            prior = np.where(seen[:, None], pred / pred.sum(axis=1, keepdims=True), prior)
        post = prior * intention_likelihood(p, scene.position_std, c)
        post /= post.sum(axis=1, keepdims=True)
        order = np.argsort(ids)
        self.ids = ids[order]
        self.data = np.column_stack([np.full(len(ids), scene.time), p.lane, post])[order]
        return post


@dataclass
class Assessment:
    """Open-loop result per key vehicle (m,): ``severity`` (m, 3 intentions, E ego lanes),
    ``risk`` (m,), ``options`` (m, 3) intentions worth branching (incl. the most likely)."""

    severity: np.ndarray
    risk: np.ndarray
    options: np.ndarray


def assess(scene: Scene, p: Perception, key: np.ndarray, probs: np.ndarray,
           c: EudmConfig, dt: float = 0.5) -> Assessment:
    """Open-loop safety assessment of the key vehicles' intentions: each intention's severity
    for the ego's lanes every ``dt`` [s] over the horizon; a vehicle is risky where a likely
    enough intention changes the severity by ``cfb.min_severity`` or more."""
    road = scene.road
    m = len(key)
    ego_lane = int(p.frame.nearest[0])
    width = road.widths[ego_lane]
    side = [ego_lane, road.left_ids[ego_lane], road.right_ids[ego_lane]]
    ego_c = np.array([0.0, width, -width])  # ego-lane-frame centres of the ego's lanes
    ego_ok = np.array([True, side[1] >= 0, side[2] >= 0])
    t = np.arange(0.0, c.tree.horizon + 1e-9, dt)
    if m == 0:
        return Assessment(np.zeros((0, 3, 3)), np.zeros(0), np.zeros((0, 3), dtype=bool))
    vi = key + 1  # index in the perception world
    lane = p.lane[key]
    d_on_ego = p.frame.d[vi, ego_lane]  # lateral position in the ego-lane frame
    intents = np.array([KEEP, LEFT, RIGHT])
    tgt = target_lane_for(intents[None, :], lane[:, None], road.left_ids,
                          road.right_ids)  # (m, 3)
    centre = d_on_ego[:, None] - p.frame.d[vi[:, None], tgt]  # target centre, ego frame
    u = np.maximum(np.abs(p.d_dot[key]), c.cfb.min_lat_speed)[:, None, None]
    delta = (centre - d_on_ego[:, None])[:, :, None]
    y = d_on_ego[:, None, None] + np.sign(delta) * np.minimum(np.abs(delta), u * t)  # (m, 3, T)
    reach = 0.5 * (width + scene.width[key]) - OVERLAP_MIN
    inside = np.abs(y[..., None] - ego_c) < reach[:, None, None, None]  # (m, 3, T, E)
    ve = scene.ego.speed
    vo = p.speed[key]
    rel = p.ds[key][:, None] + (vo[:, None] - ve) * t  # (m, T) centre distance ahead
    half = 0.5 * (scene.length[key] + scene.ego.length)[:, None]
    s0 = float(c.agents.params.get("s0", 2.0))
    need_front = ve * c.cfb.conflict_headway + s0
    need_rear = vo[:, None] * c.cfb.conflict_headway + s0
    gap = np.abs(rel) - half
    sev_t = np.where(rel >= 0, np.clip(1.0 - gap / need_front, 0.0, 1.0),
                     0.5 * np.clip(1.0 - gap / need_rear, 0.0, 1.0))  # (m, T)
    ego_from = np.where(np.arange(3) == 0, 0.0, c.tree.layer_time)  # [s] ego in that lane from
    ego_there = (t[:, None] >= ego_from[None, :]) & ego_ok
    sev = (inside * sev_t[:, None, :, None] * ego_there[None, None]).max(axis=2)  # (m, 3, E)
    ml = np.argmax(probs, axis=1)
    change = np.abs(sev - sev[np.arange(m), ml][:, None, :]).max(axis=2)  # (m, 3)
    options = probs >= c.cfb.branch_prob
    options[np.arange(m), ml] = True
    worth = options & (change >= c.cfb.min_severity)
    risk = np.where(worth, probs * change, 0.0).max(axis=1)
    return Assessment(sev, risk, options)


def scenarios(probs: np.ndarray, assessment: Assessment,
              c: EudmConfig) -> tuple[np.ndarray, np.ndarray]:
    """Scenario intentions (S, m) of the key vehicles and probabilities (S,), most likely first."""
    m = len(probs)
    ml = np.argmax(probs, axis=1) if m else np.zeros(0, dtype=np.int64)
    risky = np.flatnonzero(assessment.risk > 0)
    risky = risky[np.argsort(-assessment.risk[risky], kind="stable")][: c.cfb.max_risky]
    if len(risky) == 0:
        return ml[None, :].copy(), np.ones(1)
    choices = [np.flatnonzero(assessment.options[i]) for i in risky]
    combos = np.array(list(itertools.product(*choices)), dtype=np.int64)  # (C, r) <= 9 rows
    pr = np.prod(probs[risky[None, :], combos], axis=1)
    order = np.argsort(-pr, kind="stable")[: c.cfb.max_scenarios]
    out = np.repeat(ml[None, :], len(order), axis=0)
    out[:, risky] = combos[order]
    pr = pr[order]
    return out, pr / pr.sum()


def policy_value(total: np.ndarray, safety: np.ndarray, prob: np.ndarray,
                 c: EudmConfig) -> np.ndarray:
    """V (Q,) from per-scenario costs (S, Q) and scenario probabilities (S,)."""
    expected = prob @ total
    likely = prob >= min(c.cfb.risk_prob, prob.max())
    worst = safety[likely].max(axis=0)
    return expected + c.cfb.risk_weight * np.maximum(worst - prob @ safety, 0.0)
