"""Closed-loop forward simulation of every (scenario, sequence) pair in one batch with
``traffic.sim.step``: the ego follows its sequence through the semantic ego controller, the
other vehicles IDM + pure pursuit to their scenario's lane; sequences that share a prefix are
stepped once until they branch (docs/design/eudm.md, "Rollouts")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...traffic.ego_control import apply_semantic, desired_speed_for, target_lane_for
from ...traffic.neighbours import LaneFrame, lane_frame
from ...traffic.road import RoadGeometry
from ...traffic.sim import step
from ...traffic.state import Traffic, take_rows
from ..decision import AgentRollout, EgoRollout


@dataclass
class EgoPlan:
    """The ego side of a batch of sequences: ``lat`` (Q, H) lateral actions, ``anchor`` (Q, H)
    lane each layer's action is taken from (``target_lane_for(lat, anchor)`` is the lane
    tracked), ``target`` (Q, H) that lane, ``lon`` (Q,) longitudinal action."""

    lat: np.ndarray
    anchor: np.ndarray
    target: np.ndarray
    lon: np.ndarray


def plan_lanes(lat: np.ndarray, ego_lane: int,
               road: RoadGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Anchor and target lanes (Q, H) of each layer of the sequences ``lat`` (Q, H): every
    action is taken from the ego's nearest lane now, ``ego_lane``; the target is the lane on
    that side (the anchor itself where there is none)."""
    anchor = np.full(lat.shape, ego_lane, dtype=np.int64)
    return anchor, target_lane_for(lat, anchor, road.left_ids, road.right_ids)


@dataclass
class Rollout:
    """Recorded states of a batch of rollouts, at the times ``t`` (T+1,) [s] from the plan
    start (index 0 = initial state). World frame ``x, y`` [m], ``heading`` [rad], ``speed``
    [m/s], ``accel`` [m/s^2] (applied during the step ending at that sample; 0 at t=0), all
    (T+1, B, N); ``s``, ``d`` [m], ``dpsi`` [rad] on the RSS lane (the ego's lane at the plan
    start); ``ego_lane`` (T+1, B) nearest lane; ``lead_gap`` [m] / ``lead_speed`` [m/s] of the
    ego's leader on its target lane at each layer end (H, B), inf / nan if none; ``layer`` (T,)
    layer of each step; ``n_seq`` sequences per scenario."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    s: np.ndarray
    d: np.ndarray
    dpsi: np.ndarray
    ego_lane: np.ndarray
    lead_gap: np.ndarray
    lead_speed: np.ndarray
    layer: np.ndarray
    length: np.ndarray
    width: np.ndarray
    n_seq: int


def prefix_tree(lat: np.ndarray, lon: np.ndarray,
                share: bool = True) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The sequences' shared prefixes per layer: ``members[l]`` (Q,) prefix index of each
    sequence at layer l, ``parents[l]`` (P_l,) the prefix it extends at layer l - 1
    (``share=False``: every sequence is its own prefix)."""
    q, h = lat.shape
    members, parents = [], []
    code = np.asarray(lon, dtype=np.int64)
    for layer in range(h):
        code = code * 3 + lat[:, layer]  # base-3 code of (lon, lat[:layer + 1])
        _, first, inv = np.unique(code if share else np.arange(q), return_index=True,
                                  return_inverse=True)
        members.append(inv)
        parents.append(members[layer - 1][first] if layer else np.zeros(len(first), dtype=np.int64))
    return members, parents


@dataclass(frozen=True)
class BatchLayout:
    """Which batch rows layer l steps: one per (scenario, distinct prefix). ``members[l]`` /
    ``parents[l]`` as ``prefix_tree``; ``sizes[l]`` prefixes per scenario; ``scen_rows[l]`` and
    ``seq_rows[l]`` the scenario and a member sequence of every row of layer l."""

    s_count: int
    members: list[np.ndarray]
    parents: list[np.ndarray]
    sizes: list[int]
    scen_rows: list[np.ndarray]
    seq_rows: list[np.ndarray]

    @staticmethod
    def build(plan: EgoPlan, s_count: int, share: bool) -> BatchLayout:
        q, h = plan.lat.shape
        members, parents = prefix_tree(plan.lat, plan.lon, share)
        sizes = [len(p) for p in parents]
        rep = [np.zeros(sz, dtype=np.int64) for sz in sizes]  # a member sequence of each prefix
        for layer in range(h):
            rep[layer][members[layer]] = np.arange(q)
        return BatchLayout(s_count, members, parents, sizes,
                           [np.repeat(np.arange(s_count), sz) for sz in sizes],
                           [np.tile(rep[layer], s_count) for layer in range(h)])

    def branch_rows(self, layer: int) -> np.ndarray:
        """Rows of layer ``layer - 1`` that the rows of ``layer`` continue."""
        prefix = self.parents[layer][np.tile(np.arange(self.sizes[layer]), self.s_count)]
        return self.scen_rows[layer] * self.sizes[layer - 1] + prefix

    def sequence_rows(self, q: int) -> np.ndarray:
        """(H, S * Q): the layer-l row of every (scenario, sequence) b = s * Q + q."""
        scen_b = np.repeat(np.arange(self.s_count), q)
        seq_b = np.tile(np.arange(q), self.s_count)
        return np.stack([scen_b * self.sizes[lay] + self.members[lay][seq_b]
                         for lay in range(len(self.sizes))])


class _Recorder:
    """The recorded samples of a batch (rows beyond the current layer's unused)."""

    FIELDS = ("x", "y", "heading", "speed", "accel", "s", "d", "dpsi")

    def __init__(self, steps: int, b_max: int, n: int, h: int, rss_lane: int,
                 length: np.ndarray) -> None:
        shape = (steps + 1, b_max, n)
        self.rec = {k: np.empty(shape) for k in self.FIELDS}
        self.ego_lane = np.empty((steps + 1, b_max), dtype=np.int64)
        self.lead_gap = np.full((h, b_max), np.inf)
        self.lead_speed = np.full((h, b_max), np.nan)
        self.rss_lane = rss_lane
        self.half_len = 0.5 * np.asarray(length)

    def sample(self, k: int, tr: Traffic, frame: LaneFrame, m: int) -> None:
        """Sample k of the first ``m`` rows."""
        rec = self.rec
        for name, v in (("x", tr.x), ("y", tr.y), ("heading", tr.heading), ("speed", tr.speed)):
            rec[name][k, :m] = v
        rec["accel"][k, :m] = tr.accel if k else 0.0
        rec["s"][k, :m] = frame.s[..., self.rss_lane]
        rec["d"][k, :m] = frame.d[..., self.rss_lane]
        rec["dpsi"][k, :m] = frame.dpsi[..., self.rss_lane]
        self.ego_lane[k, :m] = frame.nearest[:, 0]

    def leader(self, layer: int, tr: Traffic, frame: LaneFrame, m: int) -> None:
        """The ego's leader on its target lane at the end of ``layer``."""
        rows = np.arange(m)
        lane = tr.target_lane[:, 0]
        lead = frame.leader[rows, 0, lane]
        li = np.maximum(lead, 0)
        gap = (frame.s[rows, li, lane] - frame.s[rows, 0, lane] - self.half_len[0]
               - self.half_len[li])
        self.lead_gap[layer, :m] = np.where(lead >= 0, gap, np.inf)
        self.lead_speed[layer, :m] = np.where(lead >= 0, tr.speed[rows, li], np.nan)


def _initial_traffic(world: Traffic, agent_targets: np.ndarray, layout: BatchLayout,
                     lc_lookahead: float | None) -> Traffic:
    """The first layer's batch: ``world`` tiled, each row's agents steering to its scenario's
    intended lanes."""
    tr = world.tile(len(layout.scen_rows[0]))
    if world.n > 1:
        tgt = np.asarray(agent_targets, dtype=np.int64)[layout.scen_rows[0]]
        tr.target_lane[:, 1:] = tgt
        if lc_lookahead is not None:
            tr.lookahead_time[:, 1:] = np.where(tgt != tr.lane[:, 1:], lc_lookahead,
                                                tr.lookahead_time[:, 1:])
    return tr


def simulate(road: RoadGeometry, world: Traffic, plan: EgoPlan, agent_targets: np.ndarray,
             dts: np.ndarray, step_layer: np.ndarray, v_ref: float, rss_lane: int,
             lc_lookahead: float | None = None, share_prefixes: bool = True) -> Rollout:
    """Roll out every sequence of ``plan`` against every scenario.

    ``world``: unbatched (N,) key-vehicle traffic (ego = 0); ``agent_targets`` (S, N-1) each
    scenario's intended lane per agent; ``dts`` (T,) step lengths [s] and ``step_layer`` (T,)
    their layer; ``v_ref`` [m/s] the ego's reference speed; ``lc_lookahead`` [s]: pure-pursuit
    look-ahead time of agents whose scenario lane differs from their current lane (None: keep).

    Sequences sharing a prefix are simulated once until they branch: layer l steps one batch
    row per (scenario, distinct prefix), and rows are duplicated at each layer start (27
    sequences -> 3, 9, 15, 21, 27 rows per scenario). The result is laid out per (scenario,
    sequence) row b = s * Q + q, identical to stepping every sequence on its own
    (``share_prefixes=False``).
    """
    q, h = plan.lat.shape
    s_count = len(agent_targets)
    # 1. batch layout and the first layer's traffic
    layout = BatchLayout.build(plan, s_count, share_prefixes)
    tr = _initial_traffic(world, agent_targets, layout, lc_lookahead)
    v0_fixed = desired_speed_for(plan.lon, float(world.speed[0]), v_ref)  # (Q,)
    steps = len(dts)
    rec = _Recorder(steps, s_count * q, world.n, h, rss_lane, world.length)
    # 2. step; at each layer start branch the rows and apply the layer's ego action
    layer_start = np.r_[True, step_layer[1:] != step_layer[:-1]]
    m = 0
    for k in range(steps):
        layer = int(step_layer[k])
        m = s_count * layout.sizes[layer]
        if layer_start[k] and layer > 0:
            tr = take_rows(tr, layout.branch_rows(layer))
        frame = lane_frame(road, tr)
        rec.sample(k, tr, frame, m)
        if layer_start[k]:
            if layer > 0:
                rec.leader(layer - 1, tr, frame, m)
            seq = layout.seq_rows[layer]
            apply_semantic(tr, 0, plan.lat[seq, layer], plan.lon[seq], plan.anchor[seq, layer],
                           road.left_ids, road.right_ids, v_ref)
            tr.v0[:, 0] = v0_fixed[seq]
        step(road, tr, float(dts[k]), frame)
    frame = lane_frame(road, tr)
    rec.sample(steps, tr, frame, m)
    rec.leader(h - 1, tr, frame, m)
    # 3. from per-layer prefix rows to one row per (scenario, sequence)
    row = layout.sequence_rows(q)  # (H, B)
    sample_rows = row[np.r_[step_layer, step_layer[-1]]]  # (T+1, B)
    ti = np.arange(steps + 1)[:, None]
    out = {k: v[ti, sample_rows] for k, v in rec.rec.items()}
    lead_rows = row[np.minimum(np.arange(h) + 1, h - 1)]
    li = np.arange(h)[:, None]
    return Rollout(t=np.r_[0.0, np.cumsum(dts)], ego_lane=rec.ego_lane[ti, sample_rows],
                   lead_gap=rec.lead_gap[li, lead_rows], lead_speed=rec.lead_speed[li, lead_rows],
                   layer=np.asarray(step_layer), length=np.asarray(world.length),
                   width=np.asarray(world.width), n_seq=q, **out)


def resample(t: np.ndarray, a: np.ndarray, t_out: np.ndarray) -> np.ndarray:
    """Linear interpolation of the rows of ``a`` (len(t), ...) at the times ``t_out``."""
    k = np.clip(np.searchsorted(t, t_out, side="right") - 1, 0, len(t) - 2)
    w = ((t_out - t[k]) / np.maximum(t[k + 1] - t[k], 1e-12)).reshape((-1,) + (1,) * (a.ndim - 1))
    return a[k] * (1.0 - w) + a[k + 1] * w


def sample_branch(ro: Rollout, b: int, ids: np.ndarray,
                  dt: float) -> tuple[EgoRollout, AgentRollout]:
    """Branch ``b`` of ``ro`` (vehicle 0 = the ego, the others tracked as ``ids``) resampled
    every ``dt`` [s] from the plan start: the ego's and the agents' states of a ``Decision``."""
    t_out = np.arange(0.0, ro.t[-1] + 1e-9, dt)
    r = {name: resample(ro.t, np.unwrap(a, axis=0) if name == "heading" else a, t_out)
         for name in ("x", "y", "heading", "speed", "accel")
         for a in (getattr(ro, name)[:, b, :],)}
    idx = np.clip(np.searchsorted(ro.t, t_out + 1e-9) - 1, 0, len(ro.t) - 1)
    ego = EgoRollout(t=t_out, x=r["x"][:, 0], y=r["y"][:, 0], heading=r["heading"][:, 0],
                     speed=r["speed"][:, 0], accel=r["accel"][:, 0], lane=ro.ego_lane[idx, b])
    agents = AgentRollout(x=r["x"][:, 1:], y=r["y"][:, 1:], heading=r["heading"][:, 1:],
                          speed=r["speed"][:, 1:], ids=np.asarray(ids).copy(),
                          length=ro.length[1:].copy(), width=ro.width[1:].copy())
    return ego, agents
