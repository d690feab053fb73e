"""The s-d-t occupancy grid of SSC in the Frenet frame of the reference lane (s [m] absolute arc
length, d [m] left-positive; layer k covers t in [k t_res, (k+1) t_res] from the scene time).

The grid is the configuration space of the ego's centre: obstacles are dilated by the ego's
half-extents plus margins and swept over each layer; road edges are static obstacles. Design
notes: docs/design/ssc.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import maximum_filter1d

from ...traffic.frenet import lane_heading, to_cartesian, to_frenet
from ...traffic.road import Lane, RoadGeometry
from ...traffic.scene import Scene
from ..decision import AgentRollout


@dataclass(frozen=True)
class GridConfig:
    """Grid resolutions [m, m, s], extent and safety margins.

    s starts ``s_back`` behind the ego and ends ``s_front_margin`` past the farthest seed (at
    most ``s_len_max``); d covers the road, within ``d_span_max`` of the reference lane and
    ``d_seed_margin`` of the seeds. ``noise_sigmas`` x ``scene.position_std`` [m] is added
    around every agent; ``margin_s``/``margin_d`` [m] are extra clearances;
    ``heading_allowance`` [rad] is the ego heading offset from the lane that the footprint
    dilation covers; ``static_margin_d`` [m] extra clearance to the road edges.
    """

    s_res: float = 1.0
    d_res: float = 0.2
    t_res: float = 0.2
    s_back: float = 20.0
    s_front_margin: float = 40.0
    s_len_max: float = 250.0
    d_span_max: float = 12.0
    d_seed_margin: float = 6.0
    noise_sigmas: float = 2.0
    margin_s: float = 0.5
    margin_d: float = 0.15
    heading_allowance: float = 0.08
    static_margin_d: float = 0.1
    cv_lateral_time: float = 1.0


@dataclass(frozen=True)
class SdtGrid:
    """Occupancy ``occ`` (T, S, D) bool, static part ``static`` (S, D), the cell geometry, and the
    lanes' bands in this frame (``lane_offset``/``lane_valid`` (L, S), d of each lane's centre)."""

    occ: np.ndarray
    static: np.ndarray
    s_origin: float
    d_origin: float
    s_res: float
    d_res: float
    t_res: float
    lane_offset: np.ndarray
    lane_valid: np.ndarray
    lane_width: np.ndarray
    _sat: dict = field(default_factory=dict, repr=False)

    def s_cell(self, s) -> np.ndarray:
        return np.floor((np.asarray(s) - self.s_origin) / self.s_res).astype(np.int64)

    def d_cell(self, d) -> np.ndarray:
        return np.floor((np.asarray(d) - self.d_origin) / self.d_res).astype(np.int64)

    def sat(self, k: int) -> np.ndarray:
        """Summed-area table (S+1, D+1) of layer k (cached): O(1) rectangle-occupancy counts."""
        tab = self._sat.get(k)
        if tab is None:
            s, d = self.occ.shape[1:]
            tab = np.zeros((s + 1, d + 1), dtype=np.int32)
            np.cumsum(self.occ[k], axis=0, dtype=np.int32, out=tab[1:, 1:])
            np.cumsum(tab[1:, 1:], axis=1, out=tab[1:, 1:])
            self._sat[k] = tab
        return tab

    def slab_sat(self, k0: int, k1: int) -> np.ndarray:
        """Summed-area table of the union of layers k0..k1-1."""
        if k1 - k0 == 1:
            return self.sat(k0)
        s, d = self.occ.shape[1:]
        tab = np.zeros((s + 1, d + 1), dtype=np.int32)
        np.cumsum(self.occ[k0:k1].any(axis=0), axis=0, dtype=np.int32, out=tab[1:, 1:])
        np.cumsum(tab[1:, 1:], axis=1, out=tab[1:, 1:])
        return tab

    def box_free(self, k0: int, k1: int, i0: int, i1: int, j0: int, j1: int) -> bool:
        """Layers k0..k1-1, s cells i0..i1, d cells j0..j1 (inclusive) are all free."""
        return not self.occ[k0:k1, i0:i1 + 1, j0:j1 + 1].any()


def ego_half_extent(length: float, width: float, cfg: GridConfig) -> tuple[float, float]:
    """Half extents [m] along s and d of the ego footprint rotated by up to the allowance."""
    c, s = np.cos(cfg.heading_allowance), np.sin(cfg.heading_allowance)
    return 0.5 * length * c + 0.5 * width * s, 0.5 * width * c + 0.5 * length * s


def lane_profiles(road: RoadGeometry, ref: Lane, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each lane's centre offset d [m] in the reference frame at reference arc lengths s (S,),
    and whether the lane exists there: arrays (L, S). One vectorised projection per lane."""
    xr, yr, _ = to_cartesian(ref, s, np.zeros_like(s))
    off = np.empty((len(road), len(s)))
    valid = np.empty((len(road), len(s)), dtype=bool)
    for i, ln in enumerate(road.lanes):  # a handful of lanes, each vectorised over s
        if ln is ref:
            s_ln, d_ln = s, np.zeros_like(s)
        else:
            s_ln, d_ln = to_frenet(ln, xr, yr)
        off[i] = -d_ln
        valid[i] = (s_ln >= 0.0) & (s_ln <= ln.length)
    return off, valid


def interp_rows(t_src: np.ndarray, v: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Linear interpolation of the rows of v (K, M) sampled at increasing times t_src (K,) [s]
    onto t_dst (J,) [s], clamped at the ends: (J, M)."""
    if len(t_src) < 2:
        return np.repeat(v[:1], len(t_dst), axis=0)
    k = np.clip(np.searchsorted(t_src, t_dst, side="right") - 1, 0, len(t_src) - 2)
    w = np.clip((t_dst - t_src[k]) / (t_src[k + 1] - t_src[k]), 0.0, 1.0)[:, None]
    return v[k] * (1.0 - w) + v[k + 1] * w


@dataclass(frozen=True)
class AgentStates:
    """Vehicles' world poses at J times: x, y [m], heading [rad] (J, M); length, width [m] (M,)."""

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    length: np.ndarray
    width: np.ndarray

    @property
    def m(self) -> int:
        return len(self.length)


def _rollout_states(scene: Scene, agents: AgentRollout, t_agents: np.ndarray,
                    t: np.ndarray) -> AgentStates:
    """The behaviour planner's rollout of the vehicles it simulated at relative times t (J,),
    the perceived state filling t = 0 when the rollout starts later."""
    ids_dec = np.asarray(agents.ids, dtype=np.int64)
    xs = np.asarray(agents.x, dtype=float).reshape(len(t_agents), -1)
    ys = np.asarray(agents.y, dtype=float).reshape(len(t_agents), -1)
    hs = np.unwrap(np.asarray(agents.heading, dtype=float).reshape(len(t_agents), -1), axis=0)
    ts = np.asarray(t_agents, dtype=float)
    if ts[0] > 1e-6:  # prepend the perceived state at t = 0
        x0, y0, h0 = xs[0].copy(), ys[0].copy(), hs[0].copy()
        _, i_dec, i_sc = np.intersect1d(ids_dec, scene.ids, return_indices=True)
        x0[i_dec], y0[i_dec] = scene.x[i_sc], scene.y[i_sc]
        h0[i_dec] = hs[0, i_dec] + (scene.heading[i_sc] - hs[0, i_dec] + np.pi) % (2 * np.pi) \
            - np.pi
        ts = np.concatenate([[0.0], ts])
        xs, ys, hs = np.vstack([x0, xs]), np.vstack([y0, ys]), np.vstack([h0, hs])
    return AgentStates(x=interp_rows(ts, xs, t), y=interp_rows(ts, ys, t),
                       heading=interp_rows(ts, hs, t),
                       length=np.broadcast_to(np.asarray(agents.length, float), ids_dec.shape),
                       width=np.broadcast_to(np.asarray(agents.width, float), ids_dec.shape))


def _constant_velocity_states(scene: Scene, rest: np.ndarray, t: np.ndarray, ref: Lane | None,
                              lateral_time: float) -> AgentStates:
    """The scene vehicles ``rest`` (bool mask) at relative times t (J,): constant speed along
    their heading for ``lateral_time`` [s], then parallel to lane ``ref`` (a merging car's
    lateral motion does not go on forever)."""
    tt = t[:, None]
    t1 = np.minimum(tt, lateral_time)
    v, h = scene.speed[rest], scene.heading[rest]
    if ref is not None:
        s_r, _ = to_frenet(ref, scene.x[rest] + v * np.cos(h) * lateral_time,
                           scene.y[rest] + v * np.sin(h) * lateral_time)
        h_lane = lane_heading(ref, s_r)
    else:
        h_lane = h
    return AgentStates(x=scene.x[rest] + v * (np.cos(h) * t1 + np.cos(h_lane) * (tt - t1)),
                       y=scene.y[rest] + v * (np.sin(h) * t1 + np.sin(h_lane) * (tt - t1)),
                       heading=np.where(tt <= lateral_time, h, h_lane),
                       length=scene.length[rest], width=scene.width[rest])


def agent_states_at(scene: Scene, agents: AgentRollout, t_agents: np.ndarray, t: np.ndarray,
                    ref: Lane | None = None, lateral_time: float = 1.0) -> AgentStates:
    """Every perceived vehicle's pose at relative times t (J,) [s]: the behaviour planner's
    rollout for the vehicles it simulated (``agents``, sampled at ``t_agents``), constant
    velocity for the others (``_constant_velocity_states``); the rollout's vehicles first."""
    ids_dec = np.asarray(agents.ids, dtype=np.int64)
    parts = []
    if len(ids_dec) and len(t_agents):
        parts.append(_rollout_states(scene, agents, t_agents, t))
    rest = ~np.isin(scene.ids, ids_dec)
    if np.any(rest):
        parts.append(_constant_velocity_states(scene, rest, t, ref, lateral_time))
    if not parts:
        empty = np.zeros((len(t), 0))
        return AgentStates(x=empty, y=empty, heading=empty, length=np.zeros(0),
                           width=np.zeros(0))
    return AgentStates(*(np.concatenate([getattr(p, k) for p in parts], axis=1)
                         for k in ("x", "y", "heading")),
                       length=np.concatenate([p.length for p in parts]),
                       width=np.concatenate([p.width for p in parts]))


def footprint_boxes(ref: Lane, states: AgentStates) -> tuple[np.ndarray, ...]:
    """Frenet bounding boxes (s_lo, s_hi, d_lo, d_hi), each (J, M), of the vehicles' 4 corners."""
    x, y, h = states.x, states.y, states.heading
    hl, hw = 0.5 * states.length, 0.5 * states.width
    c, s = np.cos(h)[..., None], np.sin(h)[..., None]
    sl = np.array([1.0, 1.0, -1.0, -1.0])
    sw = np.array([1.0, -1.0, -1.0, 1.0])
    ax = (hl[:, None] * sl)[None]  # (1, M, 4)
    aw = (hw[:, None] * sw)[None]
    cx = x[..., None] + ax * c - aw * s
    cy = y[..., None] + ax * s + aw * c
    cs, cd = to_frenet(ref, cx, cy)
    return cs.min(-1), cs.max(-1), cd.min(-1), cd.max(-1)


def _rasterise(lo: np.ndarray, hi: np.ndarray, origin: float, res: float, n: int) -> np.ndarray:
    """(..., n) bool: cell i = [origin + i res, origin + (i+1) res) overlaps [lo, hi]."""
    edges = origin + res * np.arange(n)
    return (lo[..., None] < edges + res) & (hi[..., None] > edges)


def _d_extent(off: np.ndarray, valid: np.ndarray, widths: np.ndarray, ref: Lane,
              cfg: GridConfig, d_seeds: tuple[float, float] | None) -> tuple[float, int]:
    """The grid's d origin [m] and cell count: the lanes' union within ``d_span_max`` of the
    reference lane and ``d_seed_margin`` of the seeds' d range."""
    lo = np.where(valid, off - 0.5 * widths[:, None], np.inf).min()
    hi = np.where(valid, off + 0.5 * widths[:, None], -np.inf).max()
    lo, hi = max(lo, -cfg.d_span_max), min(hi, cfg.d_span_max)
    if d_seeds is not None:  # lateral room beyond the seeds is capped (smaller grid)
        lo = max(lo, d_seeds[0] - cfg.d_seed_margin)
        hi = min(hi, d_seeds[1] + cfg.d_seed_margin)
    if not np.isfinite(lo) or not np.isfinite(hi) or hi <= lo:
        lo, hi = -0.5 * ref.width, 0.5 * ref.width
    d_origin = np.floor(lo / cfg.d_res) * cfg.d_res - cfg.d_res
    return d_origin, int(np.ceil((hi - d_origin) / cfg.d_res)) + 1


def _static_layer(off: np.ndarray, valid: np.ndarray, widths: np.ndarray, d_c: np.ndarray,
                  half: tuple[float, float], ref: Lane, cfg: GridConfig,
                  in_ref_lane: bool) -> np.ndarray:
    """(S, D) bool: outside every lane band (or the reference lane's, ``in_ref_lane``),
    dilated by the ego half-extents ``half`` (s, d) [m] and ``static_margin_d``."""
    hs, hd = half
    band = valid[:, :, None] & (np.abs(d_c[None, None] - off[:, :, None])
                                <= 0.5 * widths[:, None, None] + 1e-6)
    static = ~band.any(axis=0)
    if in_ref_lane:
        static |= np.abs(d_c - 0.0)[None, :] > 0.5 * ref.width
    nd = int(np.ceil((hd + cfg.static_margin_d) / cfg.d_res))
    ns = int(np.ceil(hs / cfg.s_res))
    if nd > 0:
        static = maximum_filter1d(static, 2 * nd + 1, axis=1, mode="constant", cval=True)
    if ns > 0:
        static = maximum_filter1d(static, 2 * ns + 1, axis=0, mode="nearest")
    return static


def _swept_boxes(scene: Scene, st: AgentStates, ref: Lane, half: tuple[float, float],
                 s_ego: float, d_ego: float, cfg: GridConfig, ignore_followers: bool,
                 ignore_behind: bool) -> tuple[np.ndarray, ...]:
    """Each vehicle's Frenet box per layer (s_lo, s_hi, d_lo, d_hi), each (T, M): swept between
    the layer's boundary samples and dilated by the ego half-extents, the margins and the noise.
    Followers (behind the ego in its own lane now) are not swept and get no extra s margin
    (keeping the gap is their duty); left out vehicles get s_lo = inf."""
    hs, hd = half
    s_lo, s_hi, d_lo, d_hi = footprint_boxes(ref, st)
    noise = cfg.noise_sigmas * scene.position_std
    ed = hd + cfg.margin_d + noise
    ego = scene.ego
    follow = (s_hi[0] < s_ego - 0.5 * ego.length) & (d_lo[0] < d_ego + 0.5 * ego.width) \
        & (d_hi[0] > d_ego - 0.5 * ego.width)
    es = np.where(follow, hs + noise, hs + cfg.margin_s + noise)
    s_lo = np.where(follow, s_lo[:-1], np.minimum(s_lo[:-1], s_lo[1:])) - es
    s_hi = np.where(follow, s_hi[:-1], np.maximum(s_hi[:-1], s_hi[1:])) + es
    d_lo = np.minimum(d_lo[:-1], d_lo[1:]) - ed
    d_hi = np.maximum(d_hi[:-1], d_hi[1:]) + ed
    if ignore_behind:
        follow = s_hi[0] < s_ego - 0.5 * ego.length
    if ignore_followers or ignore_behind:
        s_lo = np.where(follow, np.inf, s_lo)
    return s_lo, s_hi, d_lo, d_hi


def _dynamic_occupancy(boxes: tuple[np.ndarray, ...], s_origin: float, n_s: int,
                       d_origin: float, n_d: int, cfg: GridConfig) -> np.ndarray | None:
    """(T, S, D) bool of the cells the boxes touch; None when no box touches the grid."""
    s_lo, s_hi, d_lo, d_hi = boxes
    in_s = _rasterise(s_lo, s_hi, s_origin, cfg.s_res, n_s)  # (T, M, S)
    in_d = _rasterise(d_lo, d_hi, d_origin, cfg.d_res, n_d)  # (T, M, D)
    keep = (in_s.any(-1) & in_d.any(-1)).any(0)
    if not np.any(keep):
        return None
    hit = np.matmul(in_s[:, keep].transpose(0, 2, 1).astype(np.float32),
                    in_d[:, keep].astype(np.float32))
    return hit > 0.5


def build_grid(scene: Scene, agents: AgentRollout, t_agents: np.ndarray, ref_id: int,
               s_ego: float, s_far: float, n_layers: int, cfg: GridConfig = GridConfig(),
               d_ego: float = 0.0, ignore_followers: bool = False, ignore_behind: bool = False,
               d_seeds: tuple[float, float] | None = None) -> SdtGrid:
    """Render the s-d-t grid for ``n_layers`` layers of ``cfg.t_res`` from the scene time.

    ``agents``/``t_agents``: the behaviour planner's agent rollout (``Decision.agents``)
    and its relative sample times [s]; ``s_ego`` [m] the ego's s on lane ``ref_id``;
    ``s_far`` [m] the farthest s the seeds reach (sets the grid's s extent); ``d_ego`` [m] the
    ego's d (to tell its followers); ``ignore_followers`` leaves them out altogether;
    ``ignore_behind`` leaves out every vehicle behind the ego and keeps the ego inside the
    reference lane's band (the lane-keeping retry);
    ``d_seeds`` [m] the seeds' (min, max) d: the grid spans ``d_seed_margin`` beyond them.
    """
    road = scene.road
    ref = road.lanes[ref_id]
    n_s = int(np.ceil(min(cfg.s_len_max, s_far - s_ego + cfg.s_back + cfg.s_front_margin)
                      / cfg.s_res))
    s_origin = s_ego - cfg.s_back
    s_c = s_origin + (np.arange(n_s) + 0.5) * cfg.s_res
    off, valid = lane_profiles(road, ref, s_c)
    widths = road.widths
    d_origin, n_d = _d_extent(off, valid, widths, ref, cfg, d_seeds)
    d_c = d_origin + (np.arange(n_d) + 0.5) * cfg.d_res
    half = ego_half_extent(scene.ego.length, scene.ego.width, cfg)
    static = _static_layer(off, valid, widths, d_c, half, ref, cfg, ignore_behind)
    # Dynamic part: agent boxes at the layer boundaries, swept over each layer, dilated.
    t_b = cfg.t_res * np.arange(n_layers + 1)
    st = agent_states_at(scene, agents, np.asarray(t_agents, float), t_b, ref,
                         cfg.cv_lateral_time)
    occ = None
    if st.length.size:
        boxes = _swept_boxes(scene, st, ref, half, s_ego, d_ego, cfg, ignore_followers,
                             ignore_behind)
        occ = _dynamic_occupancy(boxes, s_origin, n_s, d_origin, n_d, cfg)
        if occ is not None:
            occ |= static
    if occ is None:
        occ = np.broadcast_to(static, (n_layers, n_s, n_d)).copy()
    return SdtGrid(occ=occ, static=static, s_origin=float(s_origin), d_origin=float(d_origin),
                   s_res=cfg.s_res, d_res=cfg.d_res, t_res=cfg.t_res,
                   lane_offset=off, lane_valid=valid, lane_width=widths)
