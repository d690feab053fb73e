"""``SscPlanner``: grid -> corridor -> Bézier QP -> world trajectory, one call per cycle.

Frame: Frenet of the decision's target lane (EUDM's reference lane), s local to the ego's start
inside the QP. Start state: the measured ego state (position, s-dot, d-dot, s-ddot from the
applied acceleration, or the decision's harder braking: the actuator has no lag) with d-ddot taken from the previous plan at this time (the ego state
carries no lateral acceleration); replanning from the measured state keeps the loop closed
with a real tracker (EPSILON replans from the previous trajectory, which assumes perfect
tracking). Every failure returns a typed ``SscResult``; ``plan`` never raises on a scene.
When the corridor is blocked, it is rebuilt once without the ego's followers (vehicles behind it
in its lane: keeping that gap is their duty; when the decision keeps the lane, every vehicle
behind, with the corridor held inside the lane), and, if the start itself is blocked, once more
with the bare footprint (no margins), before the failure is reported. A QP that fails is
retried once with wider lateral bounds (``emergency_qp``); a lane change that still fails
becomes lane keeping, and what still fails becomes an emergency stop in the ego's lane whose
seeds may be moved sideways around a vehicle stopping ahead (``plan``, ``braking_decision``).

OSQP (1.1.3). What made it converge (measured on recorded and synthetic scenes, ``bench.py``):
(1) the QP is solved for the *deviation* from a C2 quintic-Hermite nominal through the seed
(``qp.nominal_control_points``), so variables, linear cost and bounds are of order metres and
the relative tolerances mean something; (2) constraint rows scaled to unit norm; (3) long
pieces (the corridor grows cubes in time first, up to 1 s): a piece's stiffest jerk mode scales
like T^-6, and 0.2 s pieces were what made OSQP stall for thousands of iterations; (4) the
duality-gap termination check off (it alone doubled the iterations); rho 0.1 with OSQP's
adaptive rho, sigma 1e-6, alpha 1.6, eps_abs = eps_rel = 1e-4, polishing on, max_iter 2000.
Acceptance is by the physical violation of the returned point (position <= 2 cm, which the
2 cm cube shrink absorbs; velocity/acceleration <= 0.1), not by the status string alone; a
"solved" point outside them is refined once with 10x tighter tolerances from where it stopped.
The per-count solver is re-used across cycles (``update``, no new setup) and warm-started
from the previous trajectory refitted onto the new pieces (primal) and its last dual.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from ...traffic.frenet import heading_to_frenet, lane_curvature, to_cartesian, to_frenet
from ...traffic.scene import Scene, Trajectory
from ..decision import Decision, relative_times
from .bezier import bernstein_basis
from .corridor import CorridorConfig, Cube, build_corridor
from .frenet_traj import frenet_to_world
from .grid import GridConfig, SdtGrid, build_grid
from .qp import NC, BezierQp, Pieces, QpConfig, evaluate


class SscFailure(str, Enum):
    """Why SSC produced no trajectory."""

    BAD_INPUT = "bad_input"
    INFEASIBLE_CORRIDOR = "infeasible_corridor"
    QP_FAILED = "qp_failed"
    INVALID_TRAJECTORY = "invalid_trajectory"


@dataclass(frozen=True)
class SscConfig:
    """Grid, corridor and QP settings; ``tight_grid``: the margin-free grid tried when the
    start itself is blocked (None: no retry); ``emergency_qp``: the wider dynamic bounds of a second
    QP tried when the first fails (None: no retry; s-ddot stays within the actuator's -5);
    output sampling ``sample_dt`` [s]; ``brake_step`` [m/s^2]: the start acceleration steps down
    to the decision's first-step acceleration when that brakes harder than the measured one by
    more than this (``_prepare``); ``max_horizon`` [s] caps the seed horizon;
    ``warm_start`` re-uses the previous cycle's solution; ``lane_keeping_retry`` plans lane
    keeping when a lane change fails; ``emergency_stop``: the corridor settings (wider sideways
    seed repair; the corridor may be truncated once the ego has stopped, as a stopped ego need
    not foresee 5 s) of the last tries when everything else fails: a full stop in the ego's lane
    at the QP's ``a_min`` that also moves sideways by each of ``emergency_shifts`` [m] (d,
    left-positive) in turn, with the grid's margins and then with the bare footprint, the
    first that plans winning (brake and swerve around a vehicle stopping ahead; None: no
    such tries)."""

    grid: GridConfig = field(default_factory=GridConfig)
    corridor: CorridorConfig = field(default_factory=CorridorConfig)
    qp: QpConfig = field(default_factory=QpConfig)
    tight_grid: GridConfig | None = field(default_factory=lambda: GridConfig(
        noise_sigmas=0.0, margin_s=0.0, margin_d=0.0, heading_allowance=0.0, static_margin_d=0.0))
    emergency_qp: QpConfig | None = field(default_factory=lambda: QpConfig(
        a_max=3.0, d_acc_max=3.5, heading_ratio=0.35, refine=False))
    emergency_stop: CorridorConfig | None = field(default_factory=lambda: CorridorConfig(
        seed_shift_max=1.6))
    emergency_shifts: tuple[float, ...] = (0.0, 1.0, -1.0, 1.6, -1.6)
    sample_dt: float = 0.05
    brake_step: float = 2.0
    max_horizon: float = 5.0
    warm_start: bool = True
    lane_keeping_retry: bool = True


@dataclass
class SscResult:
    """``ok`` and the world ``trajectory`` (t relative to the scene time), else a typed
    ``failure``; ``message`` says why (or, on success, notes such as "followers ignored"); the corridor ``cubes``, OSQP ``status``/``iterations``,
    ``timing_ms`` (grid, corridor, qp, total), whether the corridor was ``truncated``."""

    ok: bool
    trajectory: Trajectory | None
    failure: SscFailure | None
    cubes: list[Cube]
    status: str
    iterations: int
    timing_ms: dict[str, float]
    message: str = ""
    truncated: bool = False
    grid: SdtGrid | None = field(default=None, repr=False)


class SscPlanner:
    """Spatio-temporal semantic corridor motion planner (Ding et al., RA-L 2019)."""

    def __init__(self, config: SscConfig | None = None) -> None:
        self.config = config or SscConfig()
        self.qp = BezierQp(self.config.qp)
        self._qp_emergency: BezierQp | None = None
        self._prev: dict | None = None

    def reset(self) -> None:
        """Forget the previous cycle (warm start, lateral acceleration) and cached solvers."""
        self._prev = None
        self.qp.reset()
        self._qp_emergency = None

    def _fail(self, failure: SscFailure, msg: str, timing: dict, t_start: float, **kw) -> SscResult:
        timing["total"] = 1e3 * (time.perf_counter() - t_start)
        return SscResult(False, None, failure, kw.pop("cubes", []), kw.pop("status", ""),
                         kw.pop("iterations", 0), timing, msg, **kw)

    def plan(self, scene: Scene, decision: Decision) -> SscResult:
        """Plan the ego's trajectory for ``decision`` in ``scene`` (see the module docstring).
        A lane change that SSC cannot plan falls back to lane keeping with the decision's speed
        profile (EPSILON: "the trajectory of EUDM's behaviour, else lane keeping"); the result
        then says so in ``message`` ("lane keeping instead of ...")."""
        res = self._plan_once(scene, decision)
        ego_lane = scene.ego.lane
        if res.ok or res.failure is SscFailure.BAD_INPUT or not 0 <= ego_lane < len(scene.road):
            return res
        cfg = self.config
        tries = []
        if cfg.lane_keeping_retry and decision.target_lane != ego_lane:
            tries.append(("lane keeping instead of the lane change",
                          lambda: lane_keeping_decision(scene, decision), cfg.corridor, cfg.grid))
        if cfg.emergency_stop is not None:
            # the corridor may end once the ego has stopped, not before
            t_stop = max(scene.ego.speed, 0.0) / -cfg.qp.a_min
            stop_corridor = dataclasses.replace(
                cfg.emergency_stop, min_horizon=min(cfg.emergency_stop.min_horizon, t_stop + 0.4))
            for gcfg, margins in ((cfg.grid, ""), (cfg.tight_grid, ", bare footprint")):
                for shift in cfg.emergency_shifts if gcfg is not None else ():
                    tries.append((f"emergency stop (swerve {shift:+.1f} m{margins}) instead of the decision",
                                  lambda shift=shift: braking_decision(scene, decision, -cfg.qp.a_min, shift),
                                  stop_corridor, gcfg))
        timing = dict(res.timing_ms)
        for what, make, corridor, grid_cfg in tries:
            alt = make()
            if alt is None:
                continue
            res2 = self._plan_once(scene, alt, corridor, grid_cfg)
            for k, v in res2.timing_ms.items():
                timing[k] = timing.get(k, 0.0) + v
            if res2.ok:
                why = res.failure.value if res.failure is not None else "failure"
                res2.message = f"{what} ({why}: {res.message})" + (
                    f"; {res2.message}" if res2.message else "")
                res2.timing_ms = timing
                return res2
        res.timing_ms = timing
        return res

    def _plan_once(self, scene: Scene, decision: Decision, corridor: CorridorConfig | None = None,
                   grid_cfg: GridConfig | None = None) -> SscResult:
        t_start = time.perf_counter()
        cfg = self.config
        corridor = corridor or cfg.corridor
        grid_cfg = grid_cfg or cfg.grid
        timing = {"prepare": 0.0, "grid": 0.0, "corridor": 0.0, "qp": 0.0, "output": 0.0}
        try:
            prep = self._prepare(scene, decision)
        except (KeyError, ValueError, TypeError, IndexError) as exc:
            return self._fail(SscFailure.BAD_INPUT, f"bad decision: {exc}", timing, t_start)
        if isinstance(prep, str):
            return self._fail(SscFailure.BAD_INPUT, prep, timing, t_start)
        ref_id, ref, start, seeds, seed_sd, t_agents = prep
        n_layers = len(seeds) - 1

        t0 = time.perf_counter()
        timing["prepare"] = 1e3 * (t0 - t_start)
        grid = build_grid(scene, decision.agents, t_agents, ref_id, start[0],
                          float(np.max(seeds[:, 0])), n_layers, grid_cfg, d_ego=start[3],
                          d_seeds=(float(seeds[:, 1].min()), float(seeds[:, 1].max())))
        t1 = time.perf_counter()
        timing["grid"] = 1e3 * (t1 - t0)
        limits = _speed_limits(grid, scene, seeds)
        cor = build_corridor(grid, seeds, seed_sd, limits, max(start[1], 0.0), corridor)
        t2 = time.perf_counter()
        timing["corridor"] = 1e3 * (t2 - t1)
        note = ""
        if cor.failure is not None:
            # The gap behind is the followers' to keep: retry without them before giving up
            # (when keeping the lane: without every vehicle behind, inside the lane's band).
            # Boxed in at the start (within the margins of a vehicle now): retry with the bare
            # footprint, no extra margins, so the ego can still creep out.
            keep = ref_id == scene.ego.lane
            tries = [(grid_cfg, "vehicles behind ignored" if keep else "followers ignored")]
            if cfg.tight_grid is not None and cor.failure.startswith("seeds 0-1"):
                tries.append((cfg.tight_grid, "bare footprint, no margins"))
            first_failure, cor = cor.failure, None
            for gcfg, what in tries:
                grid2 = build_grid(scene, decision.agents, t_agents, ref_id, start[0],
                                   float(np.max(seeds[:, 0])), n_layers, gcfg, d_ego=start[3],
                                   ignore_followers=True, ignore_behind=keep,
                                   d_seeds=(float(seeds[:, 1].min()), float(seeds[:, 1].max())))
                cor2 = build_corridor(grid2, seeds, seed_sd, limits, max(start[1], 0.0), corridor)
                if cor2.failure is None:
                    grid, cor, note = grid2, cor2, what
                    break
            timing["corridor"] = 1e3 * (time.perf_counter() - t1)
            if cor is None:
                return self._fail(SscFailure.INFEASIBLE_CORRIDOR, first_failure, timing, t_start, grid=grid)
        cubes = cor.cubes
        if cor.repaired:
            note = f"{note}; {cor.repaired} seeds moved sideways" if note else f"{cor.repaired} seeds moved sideways"

        pcs, qstart = self._pieces(cubes, start)
        k_ref = np.arange(1, cubes[-1].seeds[1] + 1)
        ref_t = k_ref * cfg.grid.t_res
        ref_w = np.ones(len(k_ref))
        ref_w[-1] = cfg.qp.w_end
        warm = self._warm_start(scene, ref_id, start[0], pcs) if cfg.warm_start else None
        qres = self.qp.solve(pcs, qstart, ref_t, seeds[k_ref, 0] - start[0], seeds[k_ref, 1],
                             ref_w, warm)
        if not qres.ok and cfg.emergency_qp is not None:
            # e.g. an aborted lane change whose lateral velocity cannot be undone at 2 m/s^2
            if self._qp_emergency is None:
                self._qp_emergency = BezierQp(cfg.emergency_qp)
            pcs_e, qstart_e = self._pieces(cubes, start, cfg.emergency_qp)
            qres_e = self._qp_emergency.solve(pcs_e, qstart_e, ref_t, seeds[k_ref, 0] - start[0],
                                              seeds[k_ref, 1], ref_w, warm)
            if qres_e.ok:
                qres_e.iterations += qres.iterations
                qres, pcs = qres_e, pcs_e
                note = f"{note}; emergency bounds" if note else "emergency bounds"
        t3 = time.perf_counter()
        timing["qp"] = 1e3 * (t3 - t2)
        timing["osqp_solve"] = qres.solve_ms
        if not qres.ok:
            return self._fail(SscFailure.QP_FAILED,
                              f"OSQP {qres.status} after {qres.iterations} it, violation {qres.max_violation:.3g}",
                              timing, t_start, cubes=cubes, status=qres.status,
                              iterations=qres.iterations, grid=grid, truncated=cor.truncated)

        t_end = pcs.t_lo[-1] + pcs.T[-1]
        t_out = np.append(np.arange(0.0, t_end - 1e-9, cfg.sample_dt), t_end)
        ev = evaluate(qres.x, pcs.t_lo, pcs.T, t_out, 3)
        s_abs = ev[0, 0] + start[0]
        dpsi0 = float(heading_to_frenet(ref, start[0], scene.ego.heading))
        world = frenet_to_world(ref, s_abs, ev[1, 0], ev[2, 0], ev[0, 1], ev[1, 1], ev[2, 1], dpsi0)
        if world is None:
            return self._fail(SscFailure.INVALID_TRAJECTORY, "Frenet singularity (1 - kappa d <= 0)",
                              timing, t_start, cubes=cubes, status=qres.status,
                              iterations=qres.iterations, grid=grid, truncated=cor.truncated)
        frenet = {"t": t_out, "s": s_abs, "s_dot": ev[1, 0], "s_ddot": ev[2, 0], "s_jerk": ev[3, 0],
                  "d": ev[0, 1], "d_dot": ev[1, 1], "d_ddot": ev[2, 1], "d_jerk": ev[3, 1]}
        traj = Trajectory(t=t_out, **world, meta={
            "planner": "ssc", "t0": scene.time, "ref_lane": ref_id, "frenet": frenet,
            "cubes": cubes, "status": qres.status, "iterations": qres.iterations,
            "control_points": qres.x, "t_lo": pcs.t_lo, "T": pcs.T, "s_offset": start[0]})
        self._prev = {"t0": scene.time, "ref": ref_id, "x": qres.x, "t_lo": pcs.t_lo, "T": pcs.T,
                      "s_offset": start[0]}
        t4 = time.perf_counter()
        timing["output"] = 1e3 * (t4 - t3)
        timing["total"] = 1e3 * (t4 - t_start)
        return SscResult(True, traj, None, cubes, qres.status, qres.iterations, timing,
                         message=note, truncated=cor.truncated, grid=grid)

    # ---- steps ---------------------------------------------------------------------------
    def _prepare(self, scene: Scene, decision: Decision):
        """Reference lane, start state (s, s', s'', d, d', d''), seeds (K+1, 2) on the t_res grid,
        seed s-dots (K+1,) and the agents' relative sample times; or an error string."""
        cfg = self.config
        road = scene.road
        ref_id = int(decision.target_lane)
        if not 0 <= ref_id < len(road):
            return f"target lane {ref_id} not in the road ({len(road)} lanes)"
        ref = road.lanes[ref_id]
        es = decision.ego
        t = np.asarray(es.t, dtype=float).reshape(-1)
        x = np.asarray(es.x, dtype=float).reshape(-1)
        y = np.asarray(es.y, dtype=float).reshape(-1)
        v = np.asarray(es.speed, dtype=float).reshape(-1)
        h = np.asarray(es.heading, dtype=float).reshape(-1)
        if not (len(t) == len(x) == len(y) == len(v) == len(h)) or len(t) < 2:
            return "decision.ego needs >= 2 samples of equal-length t, x, y, speed, heading"
        if not np.all(np.isfinite(np.concatenate([t, x, y, v, h]))):
            return "decision.ego contains non-finite values"
        ag = decision.agents
        m = ag.m
        for key in ("x", "y", "heading") if m else ():
            arr = np.asarray(getattr(ag, key), dtype=float)
            if arr.shape != (len(t), m) or not np.all(np.isfinite(arr)):
                return f"decision.agents.{key} must be finite with shape ({len(t)}, {m})"
        dt = cfg.grid.t_res
        t_rel = relative_times(t, scene.time, decision.dt)
        if np.any(np.diff(t_rel) <= 0):
            return "decision.ego times are not increasing"
        keep = t_rel > 1e-6
        n_seed = int(np.floor(min(t_rel[-1], cfg.max_horizon) / dt + 1e-6))
        if n_seed < 2 or keep.sum() < 1:
            return f"decision horizon {t_rel[-1]:.2f} s is too short"
        ego = scene.ego
        s0, d0 = (float(a) for a in to_frenet(ref, ego.x, ego.y))
        dpsi0 = float(heading_to_frenet(ref, s0, ego.heading))
        q0 = 1.0 - float(lane_curvature(ref, s0)) * d0
        sd0 = max(ego.speed * np.cos(dpsi0) / q0, 0.0)
        dd0 = ego.speed * np.sin(dpsi0)
        a_eff = ego.accel if ego.speed > 0.1 or ego.accel > 0.0 else 0.0  # braking at rest does nothing
        # The continuous actuator applies a new acceleration at once: when the behaviour planner
        # brakes harder than the ego does now (a cut-in, a braking leader), start from its
        # braking instead of ramping down to it under the jerk cost.
        a_dec = np.asarray(es.accel, dtype=float).reshape(-1)
        if len(a_dec) > 1 and np.isfinite(a_dec[1]) and ego.speed > 0.1 \
                and a_dec[1] < a_eff - cfg.brake_step:
            a_eff = max(float(a_dec[1]), cfg.qp.a_min)
        sdd0 = a_eff * np.cos(dpsi0)
        # lateral acceleration (the previous plan's), faded out toward standstill, where the
        # heading bound |d'| <= ratio s' leaves no room for it
        ddd0 = (a_eff * np.sin(dpsi0) + self._prev_lateral_accel(scene, ref_id)) * min(1.0, sd0 / 2.0)
        ss, ds = to_frenet(ref, x, y)
        dpsi = heading_to_frenet(ref, ss, h)
        sds = v * np.cos(dpsi) / np.maximum(1.0 - lane_curvature(ref, ss) * ds, 1e-3)
        tk = dt * np.arange(1, n_seed + 1)
        tt = np.concatenate([[0.0], t_rel[keep]])
        seeds = np.empty((n_seed + 1, 2))
        seeds[0] = s0, d0
        seeds[1:, 0] = np.interp(tk, tt, np.concatenate([[s0], ss[keep]]))
        seeds[1:, 1] = np.interp(tk, tt, np.concatenate([[d0], ds[keep]]))
        seed_sd = np.concatenate([[sd0], np.interp(tk, tt, np.concatenate([[sd0], sds[keep]]))])
        start = np.array([s0, sd0, sdd0, d0, dd0, ddd0])
        if not np.all(np.isfinite(start)) or not np.all(np.isfinite(seeds)):
            return "non-finite ego state or seeds"
        return ref_id, ref, start, seeds, seed_sd, t_rel

    def _prev_lateral_accel(self, scene: Scene, ref_id: int) -> float:
        p = self._prev
        if p is None:
            return 0.0
        tau = scene.time - p["t0"]
        t_end = p["t_lo"][-1] + p["T"][-1]
        if not 0.0 <= tau <= t_end:
            return 0.0
        return float(evaluate(p["x"], p["t_lo"], p["T"], np.array([tau]), 2)[2, 1, 0])

    def _pieces(self, cubes: list[Cube], start: np.ndarray,
                qc: QpConfig | None = None) -> tuple[Pieces, np.ndarray]:
        """QP pieces (local s) and a start state clipped into what the first piece allows."""
        qc = qc or self.config.qp
        s0 = start[0]
        pcs = Pieces(
            t_lo=np.array([c.t_lo for c in cubes]), T=np.array([c.t_hi - c.t_lo for c in cubes]),
            s_lo=np.array([c.s_lo for c in cubes]) - s0, s_hi=np.array([c.s_hi for c in cubes]) - s0,
            d_lo=np.array([c.d_lo for c in cubes]), d_hi=np.array([c.d_hi for c in cubes]),
            v_max=np.array([c.v_max for c in cubes]), d_dot_max=np.array([c.d_dot_max for c in cubes]),
            heading_ratio=np.full(len(cubes), qc.heading_ratio))
        q = start.copy()
        q[0] = 0.0
        T0 = pcs.T[0]
        q[1] = min(max(q[1], 0.0), pcs.v_max[0])
        # second velocity control point v0 + a0 T/4 must stay in [0, v_max]
        q[2] = float(np.clip(q[2], max(qc.a_min, -4.0 * q[1] / T0), min(qc.a_max, 4.0 * (pcs.v_max[0] - q[1]) / T0)))
        pcs.d_dot_max[0] = max(pcs.d_dot_max[0], abs(q[4]) + 0.05)
        # the measured heading offset may exceed the bound: the first piece allows it
        pcs.heading_ratio[0] = max(qc.heading_ratio, (abs(q[4]) + 0.05) / max(q[1], 1e-2))
        q[5] = float(np.clip(q[5], -qc.d_acc_max, qc.d_acc_max))
        return pcs, q

    def _warm_start(self, scene: Scene, ref_id: int, s_offset: float, pcs: Pieces) -> np.ndarray | None:
        """The previous trajectory refitted onto the new pieces (scaled control points), if it
        was planned on the same reference lane; positions past its end extrapolate linearly."""
        p = self._prev
        if p is None or p["ref"] != ref_id:
            return None
        u = np.linspace(0.0, 1.0, NC)
        tau = (pcs.t_lo[:, None] + u[None] * pcs.T[:, None]).reshape(-1) + scene.time - p["t0"]
        t_end = p["t_lo"][-1] + p["T"][-1]
        ev = evaluate(p["x"], p["t_lo"], p["T"], np.minimum(tau, t_end), 1)
        extra = np.maximum(tau - t_end, 0.0)
        pos = ev[0] + ev[1] * extra  # (2, M)
        pos[0] += p["s_offset"] - s_offset
        binv = np.linalg.inv(bernstein_basis(NC - 1, u))
        ctrl = np.einsum("jm,anm->naj", binv, pos.reshape(2, pcs.n, NC))
        return ctrl / pcs.T[:, None, None]


def lane_keeping_decision(scene: Scene, decision: Decision, settle: float = 3.0) -> Decision | None:
    """The decision's ego rollout projected onto the ego's current lane: the same progress s(t)
    along it, the lateral offset returning to the lane centre over ``settle`` [s] (quintic
    smoothstep); agents unchanged. None when the rollout has no usable samples."""

    lane = scene.road.lanes[scene.ego.lane]
    es = decision.ego
    try:
        t = relative_times(np.asarray(es.t, float), scene.time, decision.dt)
        s, _ = to_frenet(lane, np.asarray(es.x, float), np.asarray(es.y, float))
    except (KeyError, ValueError, TypeError):
        return None
    if len(t) < 2 or not np.all(np.isfinite(s)):
        return None
    s0, d0 = (float(a) for a in to_frenet(lane, scene.ego.x, scene.ego.y))
    u = np.clip(t / settle, 0.0, 1.0)
    d = d0 * (1.0 - u**3 * (10 - 15 * u + 6 * u * u))
    x, y, h = to_cartesian(lane, s, d)
    new = dataclasses.replace(es, x=x, y=y, heading=h, lane=np.full(len(t), scene.ego.lane))
    seq = [("LK", lon) for _, lon in decision.sequence] if decision.sequence else []
    return dataclasses.replace(decision, target_lane=scene.ego.lane, ego=new, sequence=seq)


def braking_decision(scene: Scene, decision: Decision, decel: float,
                     shift: float = 0.0) -> Decision | None:
    """A full stop at ``decel`` [m/s^2] along the ego's current lane, its lateral offset moving
    by ``shift`` [m] (d, left-positive; quintic smoothstep over 80 % of the stopping time,
    0.6-2 s: sideways motion needs forward speed), on the decision's sample times; agents
    unchanged. None without usable samples."""

    lane = scene.road.lanes[scene.ego.lane]
    try:
        t = decision.times_from(scene.time)
    except (KeyError, ValueError, TypeError):
        return None
    if len(t) < 2 or decel <= 0:
        return None
    s0, d0 = (float(a) for a in to_frenet(lane, scene.ego.x, scene.ego.y))
    v0 = max(scene.ego.speed, 0.0)
    tm = np.minimum(t, v0 / decel)
    s = s0 + v0 * tm - 0.5 * decel * tm * tm
    u = np.clip(t / float(np.clip(0.8 * v0 / decel, 0.6, 2.0)), 0.0, 1.0)
    x, y, h = to_cartesian(lane, s, d0 + shift * u**3 * (10 - 15 * u + 6 * u * u))
    new = dataclasses.replace(decision.ego, x=x, y=y, heading=h, speed=v0 - decel * tm,
                              accel=np.where(t < v0 / decel, -decel, 0.0),
                              lane=np.full(len(t), scene.ego.lane))
    seq = [("LK", "D")] * len(decision.sequence)
    return dataclasses.replace(decision, target_lane=scene.ego.lane, ego=new, sequence=seq)


def _speed_limits(grid: SdtGrid, scene: Scene, seeds: np.ndarray) -> np.ndarray:
    """Speed limit [m/s] at each seed: the lowest limit of the lanes whose band holds it, else
    the scene's limit."""
    i = np.clip(grid.s_cell(seeds[:, 0]), 0, grid.occ.shape[1] - 1)
    inside = grid.lane_valid[:, i] & (np.abs(seeds[None, :, 1] - grid.lane_offset[:, i])
                                      <= 0.5 * grid.lane_width[:, None])
    lim = np.where(inside, scene.road.speed_limits[:, None], np.inf).min(axis=0)
    return np.where(np.isfinite(lim), lim, scene.speed_limit)
