"""``SscPlanner``: grid -> corridor -> Bézier QP -> world trajectory, one call per cycle.

Frenet frame of the decision's target lane; the start is the measured ego state (the loop is
closed through a real tracker). Every failure returns a typed ``SscResult``; ``plan`` never
raises on a scene. Retries (followers ignored, bare footprint, wider QP bounds, lane keeping,
emergency stop) and the OSQP tuning: docs/design/ssc.md.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from ...traffic.frenet import heading_to_frenet, lane_curvature, to_cartesian, to_frenet
from ...traffic.road import Lane
from ...traffic.scene import BezierPieces, FrenetSamples, Scene, Trajectory, TrajectoryMeta
from ..decision import Decision, relative_times
from .bezier import bernstein_basis
from .corridor import CorridorConfig, CorridorResult, Cube, build_corridor
from .frenet_traj import frenet_to_world
from .grid import GridConfig, SdtGrid, build_grid
from .qp import NC, BezierQp, Pieces, QpConfig, QpResult, evaluate


class SscFailure(str, Enum):
    """Why SSC produced no trajectory."""

    BAD_INPUT = "bad_input"
    INFEASIBLE_CORRIDOR = "infeasible_corridor"
    QP_FAILED = "qp_failed"
    INVALID_TRAJECTORY = "invalid_trajectory"


@dataclass(frozen=True)
class SscConfig:
    """Grid, corridor and QP settings; ``tight_grid``: the margin-free grid tried when the
    start itself is blocked (None: no retry); ``emergency_qp``: the wider dynamic bounds of a
    second QP tried when the first fails (None: no retry; s-ddot stays within the actuator's -5);
    output sampling ``sample_dt`` [s]; ``brake_step`` [m/s^2]: the start acceleration steps down
    to the decision's first-step acceleration when that brakes harder than the measured one by
    more than this (``_start``); ``max_horizon`` [s] caps the seed horizon;
    ``warm_start`` re-uses the previous cycle's solution; ``lane_keeping_retry`` plans lane
    keeping when a lane change fails; ``emergency_stop``: the corridor settings (wider sideways
    seed repair; the corridor may be truncated once the ego has stopped, as a stopped ego need
    not foresee 5 s) of the last tries when everything else fails: a full stop in the ego's lane
    at the QP's ``a_min`` that also moves sideways by each of ``emergency_shifts`` [m] (d,
    left-positive) in turn, with the grid's margins and then with the bare footprint, the
    first that plans winning (brake and swerve around a vehicle stopping ahead; None: no
    such tries); ``retry_budget_s`` [s]: no further retry starts once ``plan`` has run this
    long (wall clock; each failed try can run two QPs to their iteration limit), the first
    failure is returned instead (None: no limit)."""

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
    retry_budget_s: float | None = 1.0


@dataclass(frozen=True)
class SscTimings:
    """Wall time [ms] of one ``plan`` call by step (summed over its retries): start state,
    grid, corridor (retries included), QP (of which inside OSQP's solve), output, total."""

    prepare: float = 0.0
    grid: float = 0.0
    corridor: float = 0.0
    qp: float = 0.0
    osqp_solve: float = 0.0
    output: float = 0.0
    total: float = 0.0

    def __add__(self, other: SscTimings) -> SscTimings:
        return SscTimings(*(getattr(self, f.name) + getattr(other, f.name)
                            for f in dataclasses.fields(self)))


@dataclass(frozen=True)
class SscResult:
    """``ok`` and the world ``trajectory`` (t relative to the scene time), else a typed
    ``failure``; ``message`` says why (or, on success, notes such as "followers ignored"); the
    corridor ``cubes``, OSQP ``status``/``iterations``, the ``timing_ms`` by step, whether the
    corridor was ``truncated`` and the s-d-t ``grid`` it was built on (None before a grid)."""

    ok: bool
    trajectory: Trajectory | None
    failure: SscFailure | None
    cubes: list[Cube]
    status: str
    iterations: int
    timing_ms: SscTimings
    message: str = ""
    truncated: bool = False
    grid: SdtGrid | None = field(default=None, repr=False)


@dataclass(frozen=True)
class SscStart:
    """A planning cycle's start: reference lane ``ref_id`` (``ref``), start ``state`` (6,) =
    (s [m], s' [m/s], s'' [m/s^2], d [m], d' [m/s], d'' [m/s^2]) with s absolute on ``ref``,
    ``seeds`` (K+1, 2) = (s, d) [m] on the t_res grid (seed 0 the start), the seeds' s-dot
    ``seed_speed`` (K+1,) [m/s] and the decision's sample times ``t_agents`` [s] relative to
    the scene time."""

    ref_id: int
    ref: Lane
    state: np.ndarray
    seeds: np.ndarray
    seed_speed: np.ndarray
    t_agents: np.ndarray

    @property
    def n_layers(self) -> int:
        return len(self.seeds) - 1

    @property
    def s_far(self) -> float:
        return float(np.max(self.seeds[:, 0]))

    @property
    def d_range(self) -> tuple[float, float]:
        return float(self.seeds[:, 1].min()), float(self.seeds[:, 1].max())


@dataclass(frozen=True)
class StartFailure:
    """Why a decision gives no start (a ``BAD_INPUT`` failure)."""

    message: str


@dataclass(frozen=True)
class _Previous:
    """The last successful cycle: its scene time [s], reference lane and Bézier pieces."""

    t0: float
    ref_id: int
    pieces: BezierPieces


class SscPlanner:
    """Spatio-temporal semantic corridor motion planner (Ding et al., RA-L 2019)."""

    def __init__(self, config: SscConfig | None = None) -> None:
        self.config = config or SscConfig()
        self.qp = BezierQp(self.config.qp)
        self._qp_emergency: BezierQp | None = None
        self._prev: _Previous | None = None

    def reset(self) -> None:
        """Forget the previous cycle (warm start, lateral acceleration) and cached solvers."""
        self._prev = None
        self.qp.reset()
        self._qp_emergency = None

    def _fail(self, failure: SscFailure, msg: str, timing: dict, t_start: float,
              **kw) -> SscResult:
        timing["total"] = 1e3 * (time.perf_counter() - t_start)
        return SscResult(False, None, failure, kw.pop("cubes", []), kw.pop("status", ""),
                         kw.pop("iterations", 0), SscTimings(**timing), msg, **kw)

    def plan(self, scene: Scene, decision: Decision) -> SscResult:
        """Plan the ego's trajectory for ``decision`` in ``scene``. What fails is retried as
        lane keeping (a lane change), then as an emergency stop in the ego's lane that may
        swerve (``_retries``); the result then says so in ``message``. Past
        ``retry_budget_s`` the remaining retries are skipped and the first failure returned."""
        t0 = time.perf_counter()
        res = self._plan_once(scene, decision)
        ego_lane = scene.ego.lane
        if res.ok or res.failure is SscFailure.BAD_INPUT or not 0 <= ego_lane < len(scene.road):
            return res
        timing = res.timing_ms
        budget = self.config.retry_budget_s
        retries = self._retries(scene, decision)
        for k, (what, make, corridor, grid_cfg) in enumerate(retries):
            if budget is not None and time.perf_counter() - t0 > budget:
                message = (f"{res.message}; time budget: {len(retries) - k} of "
                           f"{len(retries)} retries not tried")
                return dataclasses.replace(res, message=message, timing_ms=timing)
            alt = make()
            if alt is None:
                continue
            res2 = self._plan_once(scene, alt, corridor, grid_cfg)
            timing = timing + res2.timing_ms
            if res2.ok:
                why = res.failure.value if res.failure is not None else "failure"
                message = f"{what} ({why}: {res.message})" + (
                    f"; {res2.message}" if res2.message else "")
                return dataclasses.replace(res2, message=message, timing_ms=timing)
        return dataclasses.replace(res, timing_ms=timing)

    def _retries(self, scene: Scene, decision: Decision) -> list[tuple]:
        """(what, make alternative decision, corridor config, grid config) in order: lane
        keeping instead of a lane change, then the emergency stops (each sideways shift, with
        the grid's margins, then with the bare footprint)."""
        cfg = self.config
        tries = []
        if cfg.lane_keeping_retry and changes_lane(scene, decision):
            tries.append(("lane keeping instead of the lane change",
                          lambda: lane_keeping_decision(scene, decision), cfg.corridor, cfg.grid))
        if cfg.emergency_stop is None:
            return tries
        # the corridor may end once the ego has stopped, not before
        t_stop = max(scene.ego.speed, 0.0) / -cfg.qp.a_min
        stop_corridor = dataclasses.replace(
            cfg.emergency_stop, min_horizon=min(cfg.emergency_stop.min_horizon, t_stop + 0.4))
        for gcfg, margins in ((cfg.grid, ""), (cfg.tight_grid, ", bare footprint")):
            for shift in cfg.emergency_shifts if gcfg is not None else ():
                tries.append((
                    f"emergency stop (swerve {shift:+.1f} m{margins}) instead of the decision",
                    lambda shift=shift: braking_decision(scene, decision, -cfg.qp.a_min, shift),
                    stop_corridor, gcfg))
        return tries

    def _plan_once(self, scene: Scene, decision: Decision, corridor: CorridorConfig | None = None,
                   grid_cfg: GridConfig | None = None) -> SscResult:
        """One try: start, grid and corridor (``_corridor``), QP (``_solve_qp``), output."""
        t_start = time.perf_counter()
        corridor = corridor or self.config.corridor
        grid_cfg = grid_cfg or self.config.grid
        timing = {"prepare": 0.0, "grid": 0.0, "corridor": 0.0, "qp": 0.0, "output": 0.0}
        start = self._start(scene, decision)
        if isinstance(start, StartFailure):
            return self._fail(SscFailure.BAD_INPUT, start.message, timing, t_start)
        timing["prepare"] = 1e3 * (time.perf_counter() - t_start)
        grid, cor, note = self._corridor(scene, decision, start, corridor, grid_cfg, timing)
        if cor.failure is not None:
            return self._fail(SscFailure.INFEASIBLE_CORRIDOR, cor.failure, timing, t_start,
                              grid=grid)
        cubes = cor.cubes
        if cor.repaired:
            note = _join(note, f"{cor.repaired} seeds moved sideways")
        t2 = time.perf_counter()
        qres, pcs, emergency = self._solve_qp(scene, start, cubes)
        if emergency:
            note = _join(note, "emergency bounds")
        t3 = time.perf_counter()
        timing["qp"] = 1e3 * (t3 - t2)
        timing["osqp_solve"] = qres.solve_ms
        solver = dict(cubes=cubes, status=qres.status, iterations=qres.iterations, grid=grid,
                      truncated=cor.truncated)
        if not qres.ok:
            return self._fail(SscFailure.QP_FAILED,
                              f"OSQP {qres.status} after {qres.iterations} it, "
                              f"violation {qres.max_violation:.3g}",
                              timing, t_start, **solver)
        traj = self._output(scene, start, qres, pcs)
        if traj is None:
            return self._fail(SscFailure.INVALID_TRAJECTORY,
                              "Frenet singularity (1 - kappa d <= 0)", timing, t_start, **solver)
        t4 = time.perf_counter()
        timing["output"] = 1e3 * (t4 - t3)
        timing["total"] = 1e3 * (t4 - t_start)
        return SscResult(True, traj, None, cubes, qres.status, qres.iterations,
                         SscTimings(**timing), message=note, truncated=cor.truncated, grid=grid)

    # ---- steps ---------------------------------------------------------------------------
    def _corridor(self, scene: Scene, decision: Decision, start: SscStart,
                  corridor: CorridorConfig, grid_cfg: GridConfig,
                  timing: dict) -> tuple[SdtGrid, CorridorResult, str]:
        """Grid and corridor; a blocked corridor is rebuilt without the ego's followers (when
        keeping the lane: without every vehicle behind, inside the lane's band), and, when the
        start itself is blocked, with the bare footprint. Returns (grid, corridor, note); on
        failure the first grid and the first failure."""
        t1 = time.perf_counter()
        grid = self._grid(scene, decision, start, grid_cfg)
        timing["grid"] = 1e3 * (time.perf_counter() - t1)
        t_grid = time.perf_counter()
        limits = _speed_limits(grid, scene, start.seeds)
        v0 = max(start.state[1], 0.0)
        cor = build_corridor(grid, start.seeds, start.seed_speed, limits, v0, corridor)
        timing["corridor"] = 1e3 * (time.perf_counter() - t_grid)
        if cor.failure is None:
            return grid, cor, ""
        keep = start.ref_id == scene.ego.lane
        tries = [(grid_cfg, "vehicles behind ignored" if keep else "followers ignored")]
        if self.config.tight_grid is not None and cor.failed_seed == 0:
            tries.append((self.config.tight_grid, "bare footprint, no margins"))
        for gcfg, what in tries:
            grid2 = self._grid(scene, decision, start, gcfg, ignore_followers=True,
                               ignore_behind=keep)
            cor2 = build_corridor(grid2, start.seeds, start.seed_speed, limits, v0, corridor)
            if cor2.failure is None:
                timing["corridor"] = 1e3 * (time.perf_counter() - t_grid)
                return grid2, cor2, what
        timing["corridor"] = 1e3 * (time.perf_counter() - t_grid)
        return grid, cor, ""

    @staticmethod
    def _grid(scene: Scene, decision: Decision, start: SscStart, grid_cfg: GridConfig,
              **kw) -> SdtGrid:
        return build_grid(scene, decision.agents, start.t_agents, start.ref_id, start.state[0],
                          start.s_far, start.n_layers, grid_cfg, d_ego=start.state[3],
                          d_seeds=start.d_range, **kw)

    def _solve_qp(self, scene: Scene, start: SscStart,
                  cubes: list[Cube]) -> tuple[QpResult, Pieces, bool]:
        """The QP on the cubes, tracking the seeds (heavier weight on the last); a failed solve
        is retried with the wider ``emergency_qp`` bounds. Returns (result, pieces, whether the
        emergency bounds were used)."""
        cfg = self.config
        s0, seeds = start.state[0], start.seeds
        pcs, qstart = self._pieces(cubes, start.state)
        k_ref = np.arange(1, cubes[-1].seeds[1] + 1)
        ref_t = k_ref * cfg.grid.t_res
        ref_w = np.ones(len(k_ref))
        ref_w[-1] = cfg.qp.w_end
        ref_s, ref_d = seeds[k_ref, 0] - s0, seeds[k_ref, 1]
        warm = self._warm_start(scene, start.ref_id, s0, pcs) if cfg.warm_start else None
        qres = self.qp.solve(pcs, qstart, ref_t, ref_s, ref_d, ref_w, warm)
        if qres.ok or cfg.emergency_qp is None:
            return qres, pcs, False
        # e.g. an aborted lane change whose lateral velocity cannot be undone at 2 m/s^2
        if self._qp_emergency is None:
            self._qp_emergency = BezierQp(cfg.emergency_qp)
        pcs_e, qstart_e = self._pieces(cubes, start.state, cfg.emergency_qp)
        qres_e = self._qp_emergency.solve(pcs_e, qstart_e, ref_t, ref_s, ref_d, ref_w, warm)
        if not qres_e.ok:
            return qres, pcs, False
        return dataclasses.replace(qres_e, iterations=qres_e.iterations + qres.iterations), \
            pcs_e, True

    def _output(self, scene: Scene, start: SscStart, qres: QpResult,
                pcs: Pieces) -> Trajectory | None:
        """The solution sampled every ``sample_dt`` as a world trajectory (None at a Frenet
        singularity); remembered for the next cycle's warm start."""
        s0 = start.state[0]
        t_end = pcs.t_lo[-1] + pcs.T[-1]
        t_out = np.append(np.arange(0.0, t_end - 1e-9, self.config.sample_dt), t_end)
        ev = evaluate(qres.x, pcs.t_lo, pcs.T, t_out, 3)
        s_abs = ev[0, 0] + s0
        ref = start.ref
        dpsi0 = float(heading_to_frenet(ref, s0, scene.ego.heading))
        world = frenet_to_world(ref, s_abs, ev[1, 0], ev[2, 0], ev[0, 1], ev[1, 1], ev[2, 1],
                                dpsi0)
        if world is None:
            return None
        frenet = FrenetSamples(t=t_out, s=s_abs, s_dot=ev[1, 0], s_ddot=ev[2, 0],
                               s_jerk=ev[3, 0], d=ev[0, 1], d_dot=ev[1, 1], d_ddot=ev[2, 1],
                               d_jerk=ev[3, 1])
        pieces = BezierPieces(control_points=qres.x, t_lo=pcs.t_lo, T=pcs.T, s_offset=s0)
        meta = TrajectoryMeta(t0=scene.time, planner="ssc", ref_lane=start.ref_id,
                              frenet=frenet, pieces=pieces, solver_status=qres.status,
                              iterations=qres.iterations)
        self._prev = _Previous(t0=scene.time, ref_id=start.ref_id, pieces=pieces)
        return Trajectory(t=t_out, x=world.x, y=world.y, heading=world.heading,
                          speed=world.speed, accel=world.accel, curvature=world.curvature,
                          meta=meta)

    def _start(self, scene: Scene, decision: Decision) -> SscStart | StartFailure:
        """The cycle's start from the measured ego state and the decision's ego rollout, or why
        there is none (``StartFailure``)."""
        try:
            return self._prepare(scene, decision)
        except (KeyError, ValueError, TypeError, IndexError) as exc:
            return StartFailure(f"bad decision: {exc}")

    def _prepare(self, scene: Scene, decision: Decision) -> SscStart | StartFailure:
        cfg = self.config
        road = scene.road
        ref_id = int(decision.target_lane)
        if not 0 <= ref_id < len(road):
            return StartFailure(f"target lane {ref_id} not in the road ({len(road)} lanes)")
        ref = road.lanes[ref_id]
        es = decision.ego
        t, x, y, v, h = (np.asarray(getattr(es, k), dtype=float).reshape(-1)
                         for k in ("t", "x", "y", "speed", "heading"))
        bad = _check_rollouts(decision, t, x, y, v, h)
        if bad is not None:
            return StartFailure(bad)
        dt = cfg.grid.t_res
        t_rel = relative_times(t, scene.time, decision.dt)
        if np.any(np.diff(t_rel) <= 0):
            return StartFailure("decision.ego times are not increasing")
        keep = t_rel > 1e-6
        n_seed = int(np.floor(min(t_rel[-1], cfg.max_horizon) / dt + 1e-6))
        if n_seed < 2 or keep.sum() < 1:
            return StartFailure(f"decision horizon {t_rel[-1]:.2f} s is too short")
        state = self._start_state(scene, ref, ref_id, np.asarray(es.accel, dtype=float))
        s0, sd0, d0 = state[0], state[1], state[3]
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
        if not np.all(np.isfinite(state)) or not np.all(np.isfinite(seeds)):
            return StartFailure("non-finite ego state or seeds")
        return SscStart(ref_id=ref_id, ref=ref, state=state, seeds=seeds, seed_speed=seed_sd,
                        t_agents=t_rel)

    def _start_state(self, scene: Scene, ref: Lane, ref_id: int,
                     a_dec: np.ndarray) -> np.ndarray:
        """(s, s', s'', d, d', d'') of the measured ego on ``ref``: s'' from the applied
        acceleration or the decision's harder first-step braking ``a_dec[1]`` (the actuator
        has no lag), d'' from the previous plan at this time, faded out toward standstill."""
        cfg = self.config
        ego = scene.ego
        s0, d0 = (float(a) for a in to_frenet(ref, ego.x, ego.y))
        dpsi0 = float(heading_to_frenet(ref, s0, ego.heading))
        q0 = 1.0 - float(lane_curvature(ref, s0)) * d0
        sd0 = max(ego.speed * np.cos(dpsi0) / q0, 0.0)
        dd0 = ego.speed * np.sin(dpsi0)
        # braking at rest does nothing
        a_eff = ego.accel if ego.speed > 0.1 or ego.accel > 0.0 else 0.0
        a_dec = a_dec.reshape(-1)
        if len(a_dec) > 1 and np.isfinite(a_dec[1]) and ego.speed > 0.1 \
                and a_dec[1] < a_eff - cfg.brake_step:
            a_eff = max(float(a_dec[1]), cfg.qp.a_min)
        sdd0 = a_eff * np.cos(dpsi0)
        # the heading bound |d'| <= ratio s' leaves no room for lateral acceleration at rest
        ddd0 = (a_eff * np.sin(dpsi0) + self._prev_lateral_accel(scene, ref_id)) \
            * min(1.0, sd0 / 2.0)
        return np.array([s0, sd0, sdd0, d0, dd0, ddd0])

    def _prev_lateral_accel(self, scene: Scene, ref_id: int) -> float:
        p = self._prev
        if p is None:
            return 0.0
        pc = p.pieces
        tau = scene.time - p.t0
        t_end = pc.t_lo[-1] + pc.T[-1]
        if not 0.0 <= tau <= t_end:
            return 0.0
        return float(evaluate(pc.control_points, pc.t_lo, pc.T, np.array([tau]), 2)[2, 1, 0])

    def _pieces(self, cubes: list[Cube], start: np.ndarray,
                qc: QpConfig | None = None) -> tuple[Pieces, np.ndarray]:
        """QP pieces (local s) and a start state clipped into what the first piece allows."""
        qc = qc or self.config.qp
        s0 = start[0]
        pcs = Pieces(
            t_lo=np.array([c.t_lo for c in cubes]), T=np.array([c.t_hi - c.t_lo for c in cubes]),
            s_lo=np.array([c.s_lo for c in cubes]) - s0,
            s_hi=np.array([c.s_hi for c in cubes]) - s0,
            d_lo=np.array([c.d_lo for c in cubes]), d_hi=np.array([c.d_hi for c in cubes]),
            v_max=np.array([c.v_max for c in cubes]),
            d_dot_max=np.array([c.d_dot_max for c in cubes]),
            heading_ratio=np.full(len(cubes), qc.heading_ratio))
        q = start.copy()
        q[0] = 0.0
        T0 = pcs.T[0]
        q[1] = min(max(q[1], 0.0), pcs.v_max[0])
        # second velocity control point v0 + a0 T/4 must stay in [0, v_max]
        q[2] = float(np.clip(q[2], max(qc.a_min, -4.0 * q[1] / T0),
                             min(qc.a_max, 4.0 * (pcs.v_max[0] - q[1]) / T0)))
        pcs.d_dot_max[0] = max(pcs.d_dot_max[0], abs(q[4]) + 0.05)
        # the measured heading offset may exceed the bound: the first piece allows it
        pcs.heading_ratio[0] = max(qc.heading_ratio, (abs(q[4]) + 0.05) / max(q[1], 1e-2))
        q[5] = float(np.clip(q[5], -qc.d_acc_max, qc.d_acc_max))
        return pcs, q

    def _warm_start(self, scene: Scene, ref_id: int, s_offset: float,
                    pcs: Pieces) -> np.ndarray | None:
        """The previous trajectory refitted onto the new pieces (scaled control points), if it
        was planned on the same reference lane; positions past its end extrapolate linearly."""
        p = self._prev
        if p is None or p.ref_id != ref_id:
            return None
        pc = p.pieces
        u = np.linspace(0.0, 1.0, NC)
        tau = (pcs.t_lo[:, None] + u[None] * pcs.T[:, None]).reshape(-1) + scene.time - p.t0
        t_end = pc.t_lo[-1] + pc.T[-1]
        ev = evaluate(pc.control_points, pc.t_lo, pc.T, np.minimum(tau, t_end), 1)
        extra = np.maximum(tau - t_end, 0.0)
        pos = ev[0] + ev[1] * extra  # (2, M)
        pos[0] += pc.s_offset - s_offset
        binv = np.linalg.inv(bernstein_basis(NC - 1, u))
        ctrl = np.einsum("jm,anm->naj", binv, pos.reshape(2, pcs.n, NC))
        return ctrl / pcs.T[:, None, None]


def _smoothstep(u: np.ndarray) -> np.ndarray:
    """Quintic smoothstep of u in [0, 1]: 0 -> 0, 1 -> 1, first and second derivatives 0."""
    return u**3 * (10 - 15 * u + 6 * u * u)


def _join(note: str, more: str) -> str:
    return f"{note}; {more}" if note else more


def _check_rollouts(decision: Decision, t: np.ndarray, x: np.ndarray, y: np.ndarray,
                    v: np.ndarray, h: np.ndarray) -> str | None:
    """Why the decision's ego samples (t, x, y, speed, heading) or agent rollout cannot seed a
    plan, or None."""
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
    return None


def changes_lane(scene: Scene, decision: Decision) -> bool:
    """Whether the decision steers to another lane now or its rollout leaves the ego's lane
    later (a change scheduled for a later layer)."""
    lanes = np.asarray(decision.ego.lane)
    return decision.target_lane != scene.ego.lane or bool(np.any(lanes != scene.ego.lane))


def lane_keeping_decision(scene: Scene, decision: Decision, settle: float = 3.0) -> Decision | None:
    """The decision's ego rollout projected onto the ego's current lane: the same progress s(t)
    along it, the lateral offset returning to the lane centre over ``settle`` [s] (quintic
    smoothstep); agents unchanged. None when the rollout has no usable samples."""
    lane = scene.road.lanes[scene.ego.lane]
    es = decision.ego
    try:
        t = decision.times_from(scene.time)
        s, _ = to_frenet(lane, np.asarray(es.x, float), np.asarray(es.y, float))
    except (KeyError, ValueError, TypeError):
        return None
    if len(t) < 2 or not np.all(np.isfinite(s)):
        return None
    s0, d0 = (float(a) for a in to_frenet(lane, scene.ego.x, scene.ego.y))
    u = np.clip(t / settle, 0.0, 1.0)
    d = d0 * (1.0 - _smoothstep(u))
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
    x, y, h = to_cartesian(lane, s, d0 + shift * _smoothstep(u))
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
