"""Conditional focused branching (CFB): which other drivers' hidden lateral intentions the ego
branches on, and how a policy is valued over the resulting scenarios.

EPSILON describes CFB only in words (never released); this is the project's design.

1. **Belief** over each perceived vehicle's lateral intention {LK, LCL, LCR}, a soft version of
   EPSILON's rule (LCL iff d > 0.4 m and d_dot > 0.35 m/s, mirrored for LCR; d and d_dot are the
   offset from and lateral speed relative to the vehicle's nearest lane, left-positive):

       p(LCL) = Phi((d + tau d_dot - 0.4) / sigma_d) * Phi((d_dot - 0.35) / sigma_v)

   Testing the offset predicted ``tau`` = 0.4 s ahead flags a sharp cut-in one observation
   earlier than the hard rule (a car steering in at 2 m/s is only 0.2 m off its lane centre
   0.2 s after it starts). sigma_d and sigma_v add the perception noise (``scene.position_std``;
   the lateral-speed std from the assumed heading noise, fused with tracked offset differences)
   to a small softness, so noise spreads probability instead of flipping a hard rule. A floor
   ``cfb_prior`` keeps every available lane change possible; unavailable sides get 0. Over time
   (tracking by id) the belief rises at once and decays with ``cfb_release`` per second
   ("fast attack, slow release"), so a driver that looked like cutting in stays suspect briefly
   while one noisy frame cannot hide it; a lane change to a new nearest lane resets the track.
2. **Preliminary safety assessment** (open loop, per key vehicle and intention, vectorised):
   the vehicle moves at constant speed and laterally toward its intended lane centre at
   max(|d_dot|, 1 m/s); the ego drives at constant speed in its lane, or in a neighbour lane
   from t = 1 s (its candidate lane changes). A conflict's severity on an ego lane is
   clip(1 - gap / (v T_c + s0), 0, 1) while the vehicle's body reaches into that lane (gap:
   bumper gap, T_c = ``cfb_conflict_headway``). A vehicle is *risky* when some intention j with
   p_j >= ``cfb_branch_prob`` changes the severity on some ego lane by >= ``cfb_min_severity``
   relative to its most likely intention; its risk is max_j p_j * |delta severity|.
3. **Branching**: the ``cfb_max_risky`` riskiest vehicles are branched over their intentions with
   p >= ``cfb_branch_prob``; every other vehicle keeps its most likely intention. Scenario
   probability = product of the branched vehicles' probabilities; the ``cfb_max_scenarios`` most
   probable are kept and renormalised (the most likely first).
4. **Policy value**: V = sum_s p_s C_s + lambda max(0, max_{s: p_s >= p_min} S_s - sum_s p_s S_s),
   with C the EUDM cost and S its safety (RSS) part: safety is judged on the worst likely
   branch (unlikely ones count in expectation), efficiency and navigation in expectation, so
   one likely cut-in the ego ignores cannot hide behind a low average. A strict-check collision in any branched scenario rejects the sequence.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ...traffic.neighbours import OVERLAP_MIN
from ...traffic.scene import Scene
from ...traffic.state import KEEP, LEFT, RIGHT
from .config import EudmConfig
from .world import Perception, intention_targets


def _phi(x: np.ndarray) -> np.ndarray:
    """Standard normal CDF (logistic approximation, max error 0.01)."""
    return 1.0 / (1.0 + np.exp(-1.702 * np.clip(x, -30.0, 30.0)))


def rule_intentions(p: Perception, c: EudmConfig) -> np.ndarray:
    """EPSILON's deterministic rule (one intention per vehicle, (n,))."""
    left = (p.d > c.lat_offset_th) & (p.d_dot > c.lat_vel_th) & p.left_ok
    right = (p.d < -c.lat_offset_th) & (p.d_dot < -c.lat_vel_th) & p.right_ok
    return np.where(left, LEFT, np.where(right, RIGHT, KEEP)).astype(np.int64)


def one_hot(intentions: np.ndarray) -> np.ndarray:
    """(n,) intentions -> (n, 3) probabilities."""
    out = np.zeros((len(intentions), 3))
    out[np.arange(len(intentions)), intentions] = 1.0
    return out


def soft_intentions(p: Perception, position_std: float, c: EudmConfig) -> np.ndarray:
    """Instantaneous belief (n, 3) over (LK, LCL, LCR) from offsets and lateral speeds."""
    tau = c.cfb_predict_time
    sd = np.sqrt(c.cfb_softness_d**2 + position_std**2 + (tau * p.d_dot_std) ** 2)
    sv = np.sqrt(c.cfb_softness_v**2 + p.d_dot_std**2)
    d_hat = p.d + tau * p.d_dot
    pl = _phi((d_hat - c.lat_offset_th) / sd) * _phi((p.d_dot - c.lat_vel_th) / sv)
    pr = _phi((-d_hat - c.lat_offset_th) / sd) * _phi((-p.d_dot - c.lat_vel_th) / sv)
    pl = np.where(p.left_ok, c.cfb_prior + (1.0 - 2.0 * c.cfb_prior) * pl, 0.0)
    pr = np.where(p.right_ok, c.cfb_prior + (1.0 - 2.0 * c.cfb_prior) * pr, 0.0)
    return np.column_stack([np.clip(1.0 - pl - pr, 0.0, 1.0), pl, pr])


class IntentionBelief:
    """Belief tracked by vehicle id: rises with the instantaneous belief at once and decays
    by ``release`` per second (see the module docstring); new lane -> reset."""

    def __init__(self, release: float = 0.6, max_gap: float = 1.5) -> None:
        self.release = release
        self.max_gap = max_gap
        self.reset()

    def reset(self) -> None:
        self.ids = np.zeros(0, dtype=np.int64)
        self.data = np.zeros((0, 4))  # time, lane, p_left, p_right

    def update(self, scene: Scene, lane: np.ndarray, inst: np.ndarray) -> np.ndarray:
        ids = np.asarray(scene.ids, dtype=np.int64)
        out = inst.copy()
        if len(self.ids) and len(ids):
            pos = np.clip(np.searchsorted(self.ids, ids), 0, len(self.ids) - 1)
            prev = self.data[pos]
            gap = scene.time - prev[:, 0]
            seen = (self.ids[pos] == ids) & (gap >= 0) & (gap <= self.max_gap) & (prev[:, 1] == lane)
            decay = np.where(seen, self.release ** np.maximum(gap, 0.0), 0.0)
            pl = np.where(inst[:, 1] > 0, np.maximum(inst[:, 1], prev[:, 2] * decay), 0.0)
            pr = np.where(inst[:, 2] > 0, np.maximum(inst[:, 2], prev[:, 3] * decay), 0.0)
            scale = np.maximum(pl + pr, 1.0)  # keep p_left + p_right <= 1
            out = np.column_stack([1.0 - (pl + pr) / scale, pl / scale, pr / scale])
        order = np.argsort(ids)
        self.ids = ids[order]
        self.data = np.column_stack([np.full(len(ids), scene.time), lane, out[:, 1], out[:, 2]])[order]
        return out


@dataclass
class Assessment:
    """Open-loop result per key vehicle (m,): ``severity`` (m, 3 intentions, E ego lanes),
    ``risk`` (m,), ``options`` (m, 3) intentions worth branching (incl. the most likely)."""

    severity: np.ndarray
    risk: np.ndarray
    options: np.ndarray


def assess(scene: Scene, p: Perception, key: np.ndarray, probs: np.ndarray,
           c: EudmConfig, dt: float = 0.5) -> Assessment:
    """Preliminary safety assessment of the key vehicles' intentions (module docstring, 2)."""
    road = scene.road
    m = len(key)
    ego_lane = int(p.frame.nearest[0])
    width = road.widths[ego_lane]
    side = [ego_lane, road.left_ids[ego_lane], road.right_ids[ego_lane]]
    ego_c = np.array([0.0, width, -width])  # ego-lane-frame centres of the ego's lanes
    ego_ok = np.array([True, side[1] >= 0, side[2] >= 0])
    t = np.arange(0.0, c.horizon + 1e-9, dt)
    if m == 0:
        return Assessment(np.zeros((0, 3, 3)), np.zeros(0), np.zeros((0, 3), dtype=bool))
    vi = key + 1  # index in the perception world
    lane = p.lane[key]
    d_on_ego = p.frame.d[vi, ego_lane]  # lateral position in the ego-lane frame
    intents = np.array([KEEP, LEFT, RIGHT])
    tgt = intention_targets(lane[:, None], intents[None, :], road)  # (m, 3)
    centre = d_on_ego[:, None] - p.frame.d[vi[:, None], tgt]  # target centre, ego frame
    u = np.maximum(np.abs(p.d_dot[key]), c.cfb_min_lat_speed)[:, None, None]
    delta = (centre - d_on_ego[:, None])[:, :, None]
    y = d_on_ego[:, None, None] + np.sign(delta) * np.minimum(np.abs(delta), u * t)  # (m, 3, T)
    reach = 0.5 * (width + scene.width[key]) - OVERLAP_MIN
    inside = np.abs(y[..., None] - ego_c) < reach[:, None, None, None]  # (m, 3, T, E)
    ve = scene.ego.speed
    vo = p.speed[key]
    rel = p.ds[key][:, None] + (vo[:, None] - ve) * t  # (m, T) centre distance ahead
    half = 0.5 * (scene.length[key] + scene.ego.length)[:, None]
    s0 = float(c.agent_params.get("s0", 2.0))
    need_front = ve * c.cfb_conflict_headway + s0
    need_rear = vo[:, None] * c.cfb_conflict_headway + s0
    gap = np.abs(rel) - half
    sev_t = np.where(rel >= 0, np.clip(1.0 - gap / need_front, 0.0, 1.0),
                     0.5 * np.clip(1.0 - gap / need_rear, 0.0, 1.0))  # (m, T)
    ego_there = (t[:, None] >= np.where(np.arange(3) == 0, 0.0, c.layer_time)[None, :]) & ego_ok
    sev = (inside * sev_t[:, None, :, None] * ego_there[None, None]).max(axis=2)  # (m, 3, E)
    ml = np.argmax(probs, axis=1)
    change = np.abs(sev - sev[np.arange(m), ml][:, None, :]).max(axis=2)  # (m, 3)
    options = probs >= c.cfb_branch_prob
    options[np.arange(m), ml] = True
    worth = options & (change >= c.cfb_min_severity)
    risk = np.where(worth, probs * change, 0.0).max(axis=1)
    return Assessment(sev, risk, options)


def scenarios(probs: np.ndarray, assessment: Assessment, c: EudmConfig) -> tuple[np.ndarray, np.ndarray]:
    """Scenario intentions (S, m) of the key vehicles and probabilities (S,), most likely first."""
    m = len(probs)
    ml = np.argmax(probs, axis=1) if m else np.zeros(0, dtype=np.int64)
    risky = np.flatnonzero(assessment.risk > 0)
    risky = risky[np.argsort(-assessment.risk[risky], kind="stable")][: c.cfb_max_risky]
    if len(risky) == 0:
        return ml[None, :].copy(), np.ones(1)
    choices = [np.flatnonzero(assessment.options[i]) for i in risky]
    combos = np.array(list(itertools.product(*choices)), dtype=np.int64)  # (C, r) <= 9 rows
    pr = np.prod(probs[risky[None, :], combos], axis=1)
    order = np.argsort(-pr, kind="stable")[: c.cfb_max_scenarios]
    out = np.repeat(ml[None, :], len(order), axis=0)
    out[:, risky] = combos[order]
    pr = pr[order]
    return out, pr / pr.sum()


def policy_value(total: np.ndarray, safety: np.ndarray, prob: np.ndarray, c: EudmConfig) -> np.ndarray:
    """V (Q,) from per-scenario costs (S, Q) and scenario probabilities (S,)."""
    expected = prob @ total
    likely = prob >= min(c.cfb_risk_prob, prob.max())
    worst = safety[likely].max(axis=0)
    return expected + c.cfb_risk_weight * np.maximum(worst - prob @ safety, 0.0)
