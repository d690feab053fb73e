"""The EPSILON pipeline: EUDM decides, SSC plans, a fallback covers failures, a tracker drives.

``EpsilonPipeline.step(scene)`` runs every policy period (``dt``, 0.1 s): it plans only when the
replan policy says so (period, conflict, intention, fallback, urgent) and otherwise tracks the
current trajectory. The replan policy, lane-change commitment and the 10 Hz rationale:
docs/design/epsilon.md.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from dataclasses import dataclass
from enum import Enum

import numpy as np

from ..traffic.road import RoadGeometry
from ..traffic.route import route_lanes
from ..traffic.scene import Scene, Trajectory
from .behaviour import BehaviourPlanner
from .control.fallback import FallbackConfig, collides, fallback_trajectory, stop_trajectory
from .control.tracker import TrackerConfig, TrackingDiagnostics, TrajectoryTracker
from .decision import Decision
from .eudm import cfb
from .eudm.perception import perceive
from .ssc.planner import SscConfig, SscPlanner, SscResult, lane_keeping_decision


class ReplanReason(str, Enum):
    """Why a step plans: the first step, the last cycle fell back, the last decision brakes
    hard (urgent), the replan period elapsed, the trajectory conflicts with a vehicle ahead, a
    nearby vehicle newly looks like it is changing into the ego's lane."""

    START = "start"
    FALLBACK = "fallback"
    URGENT = "urgent"
    PERIOD = "period"
    CONFLICT = "conflict"
    INTENTION = "intention"


@dataclass(frozen=True)
class EpsilonConfig:
    """SSC, tracker (its ``dt`` is replaced by the policy period) and fallback settings;
    ``strict`` re-raises behaviour-planner exceptions instead of falling back; ``lc_hold`` [s]
    lane-change commitment; ``replan_period`` [s] (at or below the policy period: every step);
    ``conflict_horizon`` [s] of the conflict check; ``urgent_decel`` [m/s^2] braking within the
    decision's first second that replans every step; ``intention_range`` [m] along the lane of
    the lane-changer check."""

    ssc: SscConfig | None = None
    tracker: TrackerConfig | None = None
    fallback: FallbackConfig | None = None
    strict: bool = False
    lc_hold: float = 2.0
    replan_period: float = 0.5
    conflict_horizon: float = 2.0
    urgent_decel: float = 3.0
    intention_range: float = 40.0


@dataclass(frozen=True)
class StepTimings:
    """Wall time [ms] of one step: behaviour planning, SSC, control, total (zero for the
    planners on a tracking-only step)."""

    eudm: float
    ssc: float
    control: float
    total: float


@dataclass(frozen=True)
class EpsilonInfo:
    """One step: the last planning cycle's ``decision`` (after lane-change commitment), SSC
    result, fallback kind (None when SSC succeeded; "emergency_stop" for SSC's own last resort),
    behaviour-planner error, whether the commitment replaced the decision; whether this step
    ``replanned`` and why; the trajectory tracked (None when the ego state itself is not
    finite), the tracker's diagnostics, the road of the cycle's scene, the step's timings and
    the numeric failure that made the step brake at full force (``numeric_error``)."""

    decision: Decision | None
    ssc: SscResult | None
    fallback: str | None
    eudm_error: str | None
    lane_change_held: bool
    replanned: bool
    replan_reason: ReplanReason | None
    trajectory: Trajectory | None
    tracker: TrackingDiagnostics | None
    road: RoadGeometry
    timing_ms: StepTimings
    numeric_error: str | None = None

    @property
    def ssc_failure(self) -> str | None:
        """SSC's failure value ("qp_failed", ...) of the cycle, None when it planned or did
        not run."""
        if self.ssc is None or self.ssc.ok:
            return None
        return self.ssc.failure.value if self.ssc.failure else None


class EpsilonPipeline:
    """EUDM -> SSC -> fallback -> tracker at the policy period ``dt`` [s]; ``eudm`` plans
    ``plan(scene) -> Decision`` (an ``EudmPlanner``: the lane-changer check reads its
    ``config``)."""

    def __init__(self, eudm: BehaviourPlanner, config: EpsilonConfig | None = None,
                 dt: float = 0.1) -> None:
        self.eudm = eudm
        self.config = config or EpsilonConfig()
        self.dt = float(dt)
        self.ssc = SscPlanner(self.config.ssc)
        tracker = self.config.tracker or TrackerConfig()
        self.tracker = TrajectoryTracker(dataclasses.replace(tracker, dt=self.dt))
        self._clear()

    def reset(self) -> None:
        """Forget the episode: the behaviour planner's memory, SSC's warm start, the trajectory,
        the last info, the replan and commitment state."""
        if isinstance(self.eudm, BehaviourPlanner):
            self.eudm.reset(self.eudm.seed)
        self._clear()

    def _clear(self) -> None:
        self.ssc.reset()
        self.trajectory: Trajectory | None = None
        self.info: EpsilonInfo | None = None
        self._planned_at = -np.inf
        self._changers_at_plan: tuple[set, set] = (set(), set())
        self._changers_memo: tuple = (None, None)
        self._lane, self._came_from, self._entered = None, None, -np.inf

    def step(self, scene: Scene) -> tuple[np.ndarray, EpsilonInfo]:
        """The ``continuous`` action ``[a_norm, steer_norm]`` (float32, always finite) for
        ``scene`` and the step's info; plans when ``_replan_reason`` says so, else tracks.
        Numeric trouble (a non-finite ego state or action, an arithmetic or value error past
        the behaviour planner) brakes at full force (``_numeric_fallback``) unless ``strict``."""
        t0 = time.perf_counter()
        ego = scene.ego
        if not np.all(np.isfinite([ego.x, ego.y, ego.heading, ego.speed, ego.accel])):
            return self._numeric_fallback(scene, t0, "non-finite ego state")
        try:
            reason = self._replan_reason(scene)
            action, info = (self._track(scene, t0) if reason is None
                            else self._plan(scene, reason, t0))
        except (ArithmeticError, ValueError) as exc:
            if self.config.strict:
                raise
            return self._numeric_fallback(scene, t0, f"{type(exc).__name__}: {exc}")
        if not np.all(np.isfinite(action)):
            return self._numeric_fallback(scene, t0, "non-finite action")
        return action, info

    # ---- steps ---------------------------------------------------------------------------
    def _track(self, scene: Scene, t0: float) -> tuple[np.ndarray, EpsilonInfo]:
        traj = self.trajectory
        action = self.tracker.control(scene.ego, traj, traj.age(scene.time))
        ms = 1e3 * (time.perf_counter() - t0)
        self.info = dataclasses.replace(
            self.info, replanned=False, replan_reason=None, tracker=self.tracker.last,
            timing_ms=StepTimings(eudm=0.0, ssc=0.0, control=ms, total=ms))
        return action, self.info

    def _plan(self, scene: Scene, reason: ReplanReason,
              t0: float) -> tuple[np.ndarray, EpsilonInfo]:
        self._planned_at = scene.time
        self._changers_at_plan = self._lane_changers(scene)
        scene = self._with_own_target_lane(scene)
        decision, error = self._decide(scene)
        t1 = time.perf_counter()
        held = False
        if decision is not None:
            decision, held = self._commit_lane_change(scene, decision)
        result = self.ssc.plan(scene, decision) if decision is not None else None
        t2 = time.perf_counter()
        kind = None
        if result is not None and result.ok:
            traj = result.trajectory
            if result.message.startswith("emergency stop"):
                kind = "emergency_stop"  # SSC's own brake-and-swerve, not EUDM's decision
        else:
            traj, kind = fallback_trajectory(scene, self.trajectory, scene.time,
                                             self.config.fallback, decision=decision)
        self.trajectory = traj
        action = self.tracker.control(scene.ego, traj, traj.age(scene.time))
        t3 = time.perf_counter()
        self.info = EpsilonInfo(
            decision=decision, ssc=result, fallback=kind, eudm_error=error,
            lane_change_held=held, replanned=True, replan_reason=reason, trajectory=traj,
            tracker=self.tracker.last, road=scene.road,
            timing_ms=StepTimings(eudm=1e3 * (t1 - t0), ssc=1e3 * (t2 - t1),
                                  control=1e3 * (t3 - t2), total=1e3 * (t3 - t0)))
        return action, self.info

    def _numeric_fallback(self, scene: Scene, t0: float,
                          error: str) -> tuple[np.ndarray, EpsilonInfo]:
        """Full braking in the ego's lane (kind "max_brake"), tracked when the ego state is
        finite; else, or when tracking gives no finite action, the raw full-brake action."""
        brake = np.array([-1.0, 0.0], dtype=np.float32)
        traj, action = None, brake
        try:
            traj = stop_trajectory(scene, (self.config.fallback or FallbackConfig()).max_decel,
                                   kind="max_brake")
            action = self.tracker.control(scene.ego, traj, 0.0)
        except (ArithmeticError, ValueError, IndexError):
            traj = None
        if traj is None or not np.all(np.isfinite(action)):
            traj, action = None, brake
        self.trajectory = traj
        ms = 1e3 * (time.perf_counter() - t0)
        self.info = EpsilonInfo(
            decision=None, ssc=None, fallback="max_brake",
            eudm_error=None, lane_change_held=False, replanned=True,
            replan_reason=ReplanReason.FALLBACK, trajectory=traj,
            tracker=self.tracker.last if traj is not None else None, road=scene.road,
            timing_ms=StepTimings(eudm=0.0, ssc=0.0, control=ms, total=ms), numeric_error=error)
        return action, self.info

    def _decide(self, scene: Scene) -> tuple[Decision | None, str | None]:
        """EUDM's decision, or (None, the error) when it raises (unless ``strict``)."""
        try:
            return self.eudm.plan(scene), None
        except Exception as exc:  # noqa: BLE001 - a behaviour-planner crash must not crash the run
            if self.config.strict:
                raise
            error = f"{type(exc).__name__}: {exc}"
            warnings.warn(f"EUDM failed, falling back: {error}", RuntimeWarning, stacklevel=3)
            return None, error

    # ---- replan policy -------------------------------------------------------------------
    def _urgent(self, decision: Decision | None) -> bool:
        """Whether the decision brakes harder than ``urgent_decel`` within its first second."""
        if decision is None:
            return False
        t = np.asarray(decision.ego.t, float)
        t = t - t[0]
        a = np.asarray(decision.ego.accel, float)
        return bool(np.any(a[t <= 1.0] < -self.config.urgent_decel))

    def _replan_reason(self, scene: Scene) -> ReplanReason | None:
        """Why this step must plan (None: keep tracking the current trajectory)."""
        traj, info, cfg = self.trajectory, self.info, self.config
        if traj is None or info is None:
            return ReplanReason.START
        if info.fallback is not None or info.eudm_error:
            return ReplanReason.FALLBACK
        if self._urgent(info.decision):
            return ReplanReason.URGENT
        if scene.time - self._planned_at >= cfg.replan_period - 1e-6:
            return ReplanReason.PERIOD
        if collides(scene, traj, traj.age(scene.time), cfg.conflict_horizon, 0.0,
                    ahead_only=True):
            return ReplanReason.CONFLICT
        if self._new_lane_changer(scene):
            return ReplanReason.INTENTION
        return None

    def _lane_changers(self, scene: Scene) -> tuple[set, set]:
        """Ids of the vehicles in a lane next to the ego's, within ``intention_range`` [m]
        along it, that look like they are moving into the ego's lane (one-shot CFB belief): at
        least ``cfb.branch_prob``, and more likely than not. Computed once per scene."""
        if self._changers_memo[0] is scene:
            return self._changers_memo[1]
        out: tuple[set, set] = (set(), set())
        if scene.n:
            c = self.eudm.config
            p = perceive(scene, c)
            ego_lane = int(p.frame.nearest[0])
            road = scene.road
            probs = cfb.soft_intentions(p, scene.position_std, c)
            into = np.where(road.right_ids[p.lane] == ego_lane, probs[:, 2],
                            np.where(road.left_ids[p.lane] == ego_lane, probs[:, 1], 0.0))
            into = np.where(np.abs(p.ds) < self.config.intention_range, into, 0.0)
            ids = np.asarray(scene.ids)
            out = set(ids[into >= c.cfb.branch_prob].tolist()), set(ids[into >= 0.5].tolist())
        self._changers_memo = (scene, out)
        return out

    def _new_lane_changer(self, scene: Scene) -> bool:
        """Whether a vehicle newly looks like it is moving into the ego's lane (newly possible,
        or newly likely) since the last planning cycle."""
        possible, likely = self._lane_changers(scene)
        seen_possible, seen_likely = self._changers_at_plan
        return bool(possible - seen_possible or likely - seen_likely)

    # ---- decision supplements ------------------------------------------------------------
    def _with_own_target_lane(self, scene: Scene) -> Scene:
        """The scene with the ego's target lane set to SSC's reference lane while the ego has
        not reached it, else the lane it is in (the ``continuous`` env reports the lane the ego
        is in, which EUDM would read as an unfinished lane change)."""
        ego = scene.ego
        ref = self.trajectory.meta.ref_lane if self.trajectory is not None else None
        road = scene.road
        moving_to = ref is not None and ref != ego.lane and 0 <= ego.lane < len(road) and \
            ref in (road.left_ids[ego.lane], road.right_ids[ego.lane])
        target = int(ref) if moving_to else ego.lane
        if target == ego.target_lane:
            return scene
        return dataclasses.replace(scene, ego=dataclasses.replace(ego, target_lane=target))

    def _commit_lane_change(self, scene: Scene, decision: Decision) -> tuple[Decision, bool]:
        """For ``lc_hold`` s after the ego entered a new lane, a decision to change straight
        back is replaced by lane keeping (SSC still checks it against every vehicle), unless
        that lane is closer to the route's goal (``Scene.route``: the commitment never holds
        the ego away from its goal). Returns (decision, whether it was replaced)."""
        lane, now = scene.ego.lane, scene.time
        if self._lane is not None and lane != self._lane:
            self._came_from, self._entered = self._lane, now
        self._lane = lane
        if (self._came_from is not None and now - self._entered < self.config.lc_hold
                and decision.target_lane == self._came_from and lane != self._came_from
                and not self._toward_goal(scene, decision.target_lane)):
            lk = lane_keeping_decision(scene, decision)
            if lk is not None:
                return lk, True
        return decision, False

    @staticmethod
    def _toward_goal(scene: Scene, target: int) -> bool:
        """Whether lane ``target`` takes fewer lane changes to the route's goal than the ego's
        lane (False without a route)."""
        if scene.route is None or not 0 <= target < len(scene.road):
            return False
        changes = route_lanes(scene.route, scene.road).changes
        return bool(changes[target] < changes[scene.ego.lane])
