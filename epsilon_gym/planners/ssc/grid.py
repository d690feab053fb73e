"""The s-d-t occupancy grid of SSC, in the Frenet frame of the reference lane.

Frenet: s [m] along the reference lane (absolute arc length), d [m] left-positive (see
``traffic/frenet.py``). Cell (k, i, j) covers t in [k dt, (k+1) dt] (relative to the scene time:
a layer is the *interval* between two 0.2 s samples, so obstacles are swept between samples),
s in [s_origin + i s_res, s_origin + (i+1) s_res) and d in [d_origin + j d_res, ... + d_res).

The grid is already the **configuration space of the ego's reference point** (its centre):
every obstacle box is dilated by the ego's half-length / half-width (with a heading allowance)
plus the perception-noise margin, and the drivable area is eroded by the same amounts. A cube
of free cells is therefore collision-free for the whole ego footprint, not only its reference
point (EPSILON skipped this inflation, ``ssc_planner.cc`` 169-174).

Followers (vehicles behind the ego in its own lane at the scene time) are rendered at the
sample instants without the sweep: the gap behind is theirs to keep (RSS), and sweeping a
close follower would block every cube ahead of it.

Static limits: outside the union of the lanes' bands (road edges, a lane that ends, a ramp
before it joins) is occupied in every layer. Cell tests are conservative: an obstacle marks every
cell its box touches.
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


@dataclass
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
    ego_half: tuple[float, float]
    lane_offset: np.ndarray
    lane_valid: np.ndarray
    lane_width: np.ndarray
    _sat: dict = field(default_factory=dict, repr=False)

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.occ.shape

    def s_cell(self, s) -> np.ndarray:
        return np.floor((np.asarray(s) - self.s_origin) / self.s_res).astype(np.int64)

    def d_cell(self, d) -> np.ndarray:
        return np.floor((np.asarray(d) - self.d_origin) / self.d_res).astype(np.int64)

    def s_centres(self) -> np.ndarray:
        return self.s_origin + (np.arange(self.occ.shape[1]) + 0.5) * self.s_res

    def d_centres(self) -> np.ndarray:
        return self.d_origin + (np.arange(self.occ.shape[2]) + 0.5) * self.d_res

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

    def lane_at(self, s: float, d: float) -> int:
        """Id of the lane whose band holds (s, d) here, -1 if none."""
        i = int(np.clip(self.s_cell(s), 0, self.occ.shape[1] - 1))
        inside = self.lane_valid[:, i] & (np.abs(d - self.lane_offset[:, i]) <= 0.5 * self.lane_width)
        hits = np.flatnonzero(inside)
        if len(hits) == 0:
            return -1
        return int(hits[np.argmin(np.abs(d - self.lane_offset[hits, i]))])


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


def _interp_rows(t_src: np.ndarray, v: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Linear interpolation of the rows of v (K, M) sampled at t_src (K,) onto t_dst (J,),
    clamped at the ends."""
    if len(t_src) == 1:
        return np.repeat(v[:1], len(t_dst), axis=0)
    k = np.clip(np.searchsorted(t_src, t_dst, side="right") - 1, 0, len(t_src) - 2)
    w = np.clip((t_dst - t_src[k]) / (t_src[k + 1] - t_src[k]), 0.0, 1.0)[:, None]
    return v[k] * (1.0 - w) + v[k + 1] * w


def agent_states_at(scene: Scene, agents: AgentRollout, t_agents: np.ndarray, t: np.ndarray,
                    ref: Lane | None = None, lateral_time: float = 1.0) -> dict:
    """Every perceived vehicle's (x, y, heading) at relative times t (J,): the behaviour planner's
    rollout for the vehicles it simulated (``agents``, sampled at ``t_agents``; the perceived
    state fills t = 0); for the others constant speed along their heading for ``lateral_time``
    [s], then parallel to lane ``ref``. Arrays (J, M'), plus length and width (M',)."""
    ids_dec = np.asarray(agents.ids, dtype=np.int64)
    out = {k: [] for k in ("x", "y", "heading")}
    lengths, widths = [], []
    if len(ids_dec) and len(t_agents):
        xs = np.asarray(agents.x, dtype=float).reshape(len(t_agents), -1)
        ys = np.asarray(agents.y, dtype=float).reshape(len(t_agents), -1)
        hs = np.unwrap(np.asarray(agents.heading, dtype=float).reshape(len(t_agents), -1), axis=0)
        ts = np.asarray(t_agents, dtype=float)
        if ts[0] > 1e-6:  # prepend the perceived state at t = 0
            x0, y0, h0 = xs[0].copy(), ys[0].copy(), hs[0].copy()
            _, i_dec, i_sc = np.intersect1d(ids_dec, scene.ids, return_indices=True)
            x0[i_dec], y0[i_dec] = scene.x[i_sc], scene.y[i_sc]
            h0[i_dec] = hs[0, i_dec] + (scene.heading[i_sc] - hs[0, i_dec] + np.pi) % (2 * np.pi) - np.pi
            ts = np.concatenate([[0.0], ts])
            xs, ys, hs = np.vstack([x0, xs]), np.vstack([y0, ys]), np.vstack([h0, hs])
        out["x"].append(_interp_rows(ts, xs, t))
        out["y"].append(_interp_rows(ts, ys, t))
        out["heading"].append(_interp_rows(ts, hs, t))
        lengths.append(np.broadcast_to(np.asarray(agents.length, float), ids_dec.shape))
        widths.append(np.broadcast_to(np.asarray(agents.width, float), ids_dec.shape))
    rest = ~np.isin(scene.ids, ids_dec)
    if np.any(rest):
        # constant speed: along the heading for ``lateral_time``, then parallel to the lane
        # (a merging car's lateral motion does not go on forever)
        tt = t[:, None]
        t1 = np.minimum(tt, lateral_time)
        v, h = scene.speed[rest], scene.heading[rest]
        if ref is not None:
            s_r, _ = to_frenet(ref, scene.x[rest] + v * np.cos(h) * lateral_time,
                               scene.y[rest] + v * np.sin(h) * lateral_time)
            h_lane = lane_heading(ref, s_r)
        else:
            h_lane = h
        out["x"].append(scene.x[rest] + v * (np.cos(h) * t1 + np.cos(h_lane) * (tt - t1)))
        out["y"].append(scene.y[rest] + v * (np.sin(h) * t1 + np.sin(h_lane) * (tt - t1)))
        out["heading"].append(np.where(tt <= lateral_time, h, h_lane))
        lengths.append(scene.length[rest])
        widths.append(scene.width[rest])
    if not lengths:
        empty = np.zeros((len(t), 0))
        return {"x": empty, "y": empty, "heading": empty, "length": np.zeros(0), "width": np.zeros(0)}
    res = {k: np.concatenate(v, axis=1) for k, v in out.items()}
    res["length"] = np.concatenate(lengths)
    res["width"] = np.concatenate(widths)
    return res


def footprint_boxes(ref: Lane, states: dict) -> tuple[np.ndarray, ...]:
    """Frenet bounding boxes (s_lo, s_hi, d_lo, d_hi), each (J, M), of the vehicles' 4 corners."""
    x, y, h = states["x"], states["y"], states["heading"]
    hl, hw = 0.5 * states["length"], 0.5 * states["width"]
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


def build_grid(scene: Scene, agents: AgentRollout, t_agents: np.ndarray, ref_id: int, s_ego: float,
               s_far: float, n_layers: int, cfg: GridConfig = GridConfig(),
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
    n_s = int(np.ceil(min(cfg.s_len_max, s_far - s_ego + cfg.s_back + cfg.s_front_margin) / cfg.s_res))
    s_origin = s_ego - cfg.s_back
    s_c = s_origin + (np.arange(n_s) + 0.5) * cfg.s_res
    off, valid = lane_profiles(road, ref, s_c)
    widths = road.widths
    lo = np.where(valid, off - 0.5 * widths[:, None], np.inf).min()
    hi = np.where(valid, off + 0.5 * widths[:, None], -np.inf).max()
    lo, hi = max(lo, -cfg.d_span_max), min(hi, cfg.d_span_max)
    if d_seeds is not None:  # lateral room beyond the seeds is capped (smaller grid)
        lo = max(lo, d_seeds[0] - cfg.d_seed_margin)
        hi = min(hi, d_seeds[1] + cfg.d_seed_margin)
    if not np.isfinite(lo) or not np.isfinite(hi) or hi <= lo:
        lo, hi = -0.5 * ref.width, 0.5 * ref.width
    d_origin = np.floor(lo / cfg.d_res) * cfg.d_res - cfg.d_res
    n_d = int(np.ceil((hi - d_origin) / cfg.d_res)) + 1
    d_c = d_origin + (np.arange(n_d) + 0.5) * cfg.d_res

    hs, hd = ego_half_extent(scene.ego.length, scene.ego.width, cfg)
    # Static part: outside every lane band, dilated by the ego half-extents.
    band = valid[:, :, None] & (np.abs(d_c[None, None] - off[:, :, None]) <= 0.5 * widths[:, None, None] + 1e-6)
    static = ~band.any(axis=0)
    if ignore_behind:
        static |= np.abs(d_c - 0.0)[None, :] > 0.5 * ref.width
    nd = int(np.ceil((hd + cfg.static_margin_d) / cfg.d_res))
    ns = int(np.ceil(hs / cfg.s_res))
    if nd > 0:
        static = maximum_filter1d(static, 2 * nd + 1, axis=1, mode="constant", cval=True)
    if ns > 0:
        static = maximum_filter1d(static, 2 * ns + 1, axis=0, mode="nearest")

    # Dynamic part: agent boxes at the layer boundaries, swept over each layer, dilated.
    t_b = cfg.t_res * np.arange(n_layers + 1)
    st = agent_states_at(scene, agents, np.asarray(t_agents, float), t_b, ref, cfg.cv_lateral_time)
    occ = None
    if st["length"].size:
        s_lo, s_hi, d_lo, d_hi = footprint_boxes(ref, st)
        noise = cfg.noise_sigmas * scene.position_std
        ed = hd + cfg.margin_d + noise
        # Followers (behind the ego in its own lane now): rendered at the sample instants only,
        # without the sweep and the extra margin: keeping the gap is their responsibility, and
        # sweeping them would forbid any cube ahead of a close follower.
        follow = (s_hi[0] < s_ego - 0.5 * scene.ego.length) & (d_lo[0] < d_ego + 0.5 * scene.ego.width) \
            & (d_hi[0] > d_ego - 0.5 * scene.ego.width)
        es = np.where(follow, hs + noise, hs + cfg.margin_s + noise)
        s_lo = np.where(follow, s_lo[:-1], np.minimum(s_lo[:-1], s_lo[1:])) - es
        s_hi = np.where(follow, s_hi[:-1], np.maximum(s_hi[:-1], s_hi[1:])) + es
        d_lo = np.minimum(d_lo[:-1], d_lo[1:]) - ed
        d_hi = np.maximum(d_hi[:-1], d_hi[1:]) + ed
        if ignore_behind:
            follow = s_hi[0] < s_ego - 0.5 * scene.ego.length
        if ignore_followers or ignore_behind:
            s_lo = np.where(follow, np.inf, s_lo)
        in_s = _rasterise(s_lo, s_hi, s_origin, cfg.s_res, n_s)  # (T, M, S)
        in_d = _rasterise(d_lo, d_hi, d_origin, cfg.d_res, n_d)  # (T, M, D)
        keep = (in_s.any(-1) & in_d.any(-1)).any(0)
        if np.any(keep):
            hit = np.matmul(in_s[:, keep].transpose(0, 2, 1).astype(np.float32),
                            in_d[:, keep].astype(np.float32))
            occ = hit > 0.5
            occ |= static
    if occ is None:
        occ = np.broadcast_to(static, (n_layers, n_s, n_d)).copy()
    return SdtGrid(occ=occ, static=static, s_origin=float(s_origin), d_origin=float(d_origin),
                   s_res=cfg.s_res, d_res=cfg.d_res, t_res=cfg.t_res, ego_half=(hs, hd),
                   lane_offset=off, lane_valid=valid, lane_width=widths)
