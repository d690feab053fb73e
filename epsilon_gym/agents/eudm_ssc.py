"""The full EPSILON expert ``eudm+ssc``: EUDM decides, SSC plans, a tracker drives.

Acts in the env's ``continuous`` action space at 10 Hz (``env_config``: continuous actions,
``policy_frequency`` 10; the traffic is unchanged). The continuous action is a raw
acceleration and steering angle *held* for a policy period, so unlike the ``semantic`` action
(whose IDM keeps following the leader at the simulation rate) nothing reacts between two
actions: at the env's default 2 Hz a cut-in starting just after an action met the ego's
reaction up to 0.5 s late, and the tracker held a smoothed mean of the planned braking. So
the tracker runs every 0.1 s, while planning runs every ``replan_period`` [s] (0.5 s, EUDM's
usual rate) or at once when the current trajectory is in conflict with the scene (a vehicle
ahead, predicted at constant velocity, inside its footprint within ``conflict_horizon`` [s]),
a nearby vehicle newly looks like it is changing into the ego's lane (``intention``: the onset
of a cut-in, read by CFB's belief model), the last cycle had to fall back, or the last
decision brakes harder than ``urgent_decel``
[m/s^2] within its first second (urgent: a cut-in or a braking leader evolves faster than the
period, so EUDM and SSC then plan on every new perception).

A planning cycle: ``scene = env.unwrapped.perceive()``; ``decision = EudmPlanner().plan(scene)``;
``result = SscPlanner().plan(scene, decision)``; if SSC fails, a fallback trajectory (previous
trajectory if still valid against the scene and the decision, else a comfortable stop, else
maximum braking, or EUDM's own collision-free ego rollout where no braking avoids a collision;
see ``planners/control/fallback.py``). SSC's own last resort, an emergency
stop that may swerve around a vehicle stopping ahead, is reported as the fallback kind
``"emergency_stop"``. Every step the tracker turns the current trajectory into
``[a_norm, steer_norm]``. ``last_info`` exposes the decision, the SSC
result, the fallback kind (None when SSC succeeded), whether this step ``replanned`` (and
why: ``replan_reason``) and timings [ms]; between planning cycles it keeps the last cycle's
decision and result.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from typing import Any

import numpy as np

from ..planners.control.fallback import FallbackConfig, collides, fallback_trajectory
from ..planners.control.tracker import TrackerConfig, TrajectoryTracker
from ..planners.ssc.planner import SscConfig, SscPlanner, lane_keeping_decision
from ..traffic.frenet import to_cartesian
from ..traffic.scene import Trajectory

TRAJ_COLOR = np.array([230, 40, 200], dtype=np.uint8)
CUBE_COLORS = np.array([[40, 200, 230], [60, 230, 90]], dtype=np.uint8)


class EudmSscAgent:
    """EUDM + SSC + tracker (see the module docstring). ``eudm_config`` goes to
    ``EudmPlanner``; ``strict`` re-raises behaviour-planner exceptions instead of falling back;
    ``lc_hold`` [s]: lane-change commitment (see ``_commit_lane_change``); ``replan_period``
    [s], ``conflict_horizon`` [s], ``urgent_decel`` [m/s^2] and ``intention_range`` [m]: see
    the module docstring (a ``replan_period`` at or below the env's policy period replans every
    step)."""

    # merged by the runners (with_agent_config); 10 Hz: see the module docstring
    env_config = {"action": {"type": "continuous"}, "policy_frequency": 10}

    def __init__(self, eudm_config: Any = None, ssc_config: SscConfig | None = None,
                 tracker_config: TrackerConfig | None = None,
                 fallback_config: FallbackConfig | None = None, strict: bool = False,
                 lc_hold: float = 2.0, replan_period: float = 0.5,
                 conflict_horizon: float = 2.0, urgent_decel: float = 3.0,
                 intention_range: float = 40.0) -> None:
        self.eudm_config = eudm_config
        self.ssc_config = ssc_config
        self.tracker_config = tracker_config
        self.fallback_config = fallback_config
        self.strict = strict
        self.lc_hold = lc_hold
        self.replan_period = replan_period
        self.conflict_horizon = conflict_horizon
        self.urgent_decel = urgent_decel
        self.intention_range = intention_range
        self._planned_at = -np.inf
        self._changers_at_plan: tuple[set, set] = (set(), set())
        self._changers_memo: tuple = (None, None)
        self._lane, self._came_from, self._entered = None, None, -np.inf
        self.env = None
        self.eudm = None
        self.ssc = SscPlanner(ssc_config)
        self.tracker = TrajectoryTracker(tracker_config)
        self.trajectory: Trajectory | None = None
        self.last_info: dict = {}

    def reset(self, env, seed: int | None = None) -> None:
        from ..planners.eudm import EudmPlanner  # written in parallel; imported lazily

        action = env.unwrapped.config.get("action", {})
        if isinstance(action, dict) and action.get("type", "continuous") != "continuous":
            raise ValueError(f"eudm+ssc drives the 'continuous' action type, the env has "
                             f"{action.get('type')!r}: make it with config={self.env_config}")
        self.env = env
        self.eudm = EudmPlanner(self.eudm_config)
        self.ssc = SscPlanner(self.ssc_config)
        dt = 1.0 / float(env.unwrapped.config.get("policy_frequency", 2))
        cfg = self.tracker_config or TrackerConfig()
        self.tracker = TrajectoryTracker(TrackerConfig(**{**cfg.__dict__, "dt": dt}))
        self.trajectory = None
        self.last_info = {}
        self._planned_at = -np.inf
        self._changers_at_plan = (set(), set())
        self._changers_memo = (None, None)
        self._lane, self._came_from, self._entered = None, None, -np.inf

    def _urgent(self, decision) -> bool:
        """Whether the decision brakes harder than ``urgent_decel`` within its first second
        (a cut-in, a braking leader): the situation then changes faster than every 0.5 s."""
        if decision is None:
            return False
        t = np.asarray(decision.ego.t, float)
        t = t - t[0]
        a = np.asarray(decision.ego.accel, float)
        return bool(np.any(a[t <= 1.0] < -self.urgent_decel))

    def _replan_reason(self, scene) -> str | None:
        """Why this step must plan (None: keep tracking the current trajectory)."""
        traj = self.trajectory
        if traj is None:
            return "start"
        if self.last_info.get("fallback") is not None or self.last_info.get("eudm_error"):
            return "fallback"
        if self._urgent(self.last_info.get("decision")):
            return "urgent"
        if scene.time - self._planned_at >= self.replan_period - 1e-6:
            return "period"
        tau = scene.time - float(traj.meta.get("t0", scene.time))
        if collides(scene, traj, tau, self.conflict_horizon, 0.0, ahead_only=True):
            return "conflict"
        if self._new_lane_changer(scene):
            return "intention"
        return None

    def _lane_changers(self, scene) -> tuple[set, set]:
        """Ids of the vehicles in a lane next to the ego's, within ``intention_range`` [m] along
        it, that look like they are moving into the ego's lane (one-shot CFB belief, the model
        EUDM tracks): at least ``cfb_branch_prob``, and more likely than not. Computed once per
        scene (the replan check and the planning cycle of one step share it)."""
        if self._changers_memo[0] is scene:
            return self._changers_memo[1]
        from ..planners.eudm import cfb
        from ..planners.eudm.world import perceive

        out: tuple[set, set] = (set(), set())
        if scene.n:
            c = self.eudm.config
            p = perceive(scene, c)
            ego_lane = int(p.frame.nearest[0])
            road = scene.road
            probs = cfb.soft_intentions(p, scene.position_std, c)
            into = np.where(road.right_ids[p.lane] == ego_lane, probs[:, 2],
                            np.where(road.left_ids[p.lane] == ego_lane, probs[:, 1], 0.0))
            into = np.where(np.abs(p.ds) < self.intention_range, into, 0.0)
            ids = np.asarray(scene.ids)
            out = set(ids[into >= c.cfb_branch_prob].tolist()), set(ids[into >= 0.5].tolist())
        self._changers_memo = (scene, out)
        return out

    def _new_lane_changer(self, scene) -> bool:
        """Whether a vehicle newly looks like it is moving into the ego's lane since the last
        planning cycle (``_lane_changers``: newly possible, or newly likely): a cut-in's drift
        then replans at once instead of up to a period later. The sets are taken again at every
        planning cycle, so a car that stays flagged (one EUDM chose not to branch on, say) does
        not make the agent replan at every step."""
        possible, likely = self._lane_changers(scene)
        seen_possible, seen_likely = self._changers_at_plan
        return bool(possible - seen_possible or likely - seen_likely)

    def act(self, observation: Any, info: dict) -> np.ndarray:
        if self.env is None:
            raise RuntimeError("EudmSscAgent.act called before reset(env)")
        t0 = time.perf_counter()
        scene = self.env.unwrapped.perceive()
        reason = self._replan_reason(scene)
        if reason is None:
            traj = self.trajectory
            action = self.tracker.control(scene.ego, traj, scene.time - float(traj.meta.get("t0", scene.time)))
            t1 = time.perf_counter()
            self.last_info.update(replanned=False, replan_reason=None, tracker=dict(self.tracker.last),
                                  timing_ms={"eudm": 0.0, "ssc": 0.0, "control": 1e3 * (t1 - t0),
                                             "total": 1e3 * (t1 - t0)})
            return action
        self._planned_at = scene.time
        self._changers_at_plan = self._lane_changers(scene)
        scene = self._with_own_target_lane(scene)
        decision, error = None, None
        try:
            decision = self.eudm.plan(scene)
        except Exception as exc:  # noqa: BLE001 - a behaviour-planner crash must not crash the run
            if self.strict:
                raise
            error = f"{type(exc).__name__}: {exc}"
            warnings.warn(f"EUDM failed, falling back: {error}", RuntimeWarning, stacklevel=2)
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
            traj, kind = fallback_trajectory(scene, self.trajectory, scene.time, self.fallback_config,
                                             decision=decision)
        self.trajectory = traj
        action = self.tracker.control(scene.ego, traj, scene.time - float(traj.meta.get("t0", scene.time)))
        t3 = time.perf_counter()
        self.last_info = {
            "decision": decision, "ssc": result, "fallback": kind, "eudm_error": error,
            "lane_change_held": held, "replanned": True, "replan_reason": reason,
            "ssc_failure": None if result is None or result.ok else
            (result.failure.value if result.failure else None),
            "trajectory": traj, "tracker": dict(self.tracker.last), "road": scene.road,
            "timing_ms": {"eudm": 1e3 * (t1 - t0), "ssc": 1e3 * (t2 - t1),
                          "control": 1e3 * (t3 - t2), "total": 1e3 * (t3 - t0)},
        }
        return action

    def _with_own_target_lane(self, scene):
        """The scene with the ego's target lane set to the lane its current trajectory steers to.

        Under the ``continuous`` action the env reports the lane the ego is in as its target
        (it cannot know a driver's intention); EUDM reads ``target_lane != lane`` as an
        unfinished lane change (only continue / cancel sequences), so the agent supplies its
        own intention: SSC's reference lane while the ego has not reached it, else the lane it
        is in."""
        ego = scene.ego
        ref = (self.trajectory.meta.get("ref_lane") if self.trajectory is not None else None)
        road = scene.road
        moving_to = ref is not None and ref != ego.lane and 0 <= ego.lane < len(road) and \
            ref in (road.left_ids[ego.lane], road.right_ids[ego.lane])
        target = int(ref) if moving_to else ego.lane
        if target == ego.target_lane:
            return scene
        return dataclasses.replace(scene, ego=dataclasses.replace(ego, target_lane=target))

    def _commit_lane_change(self, scene, decision):
        """Lane-change commitment: for ``lc_hold`` s after the ego entered a new lane, a decision
        to change straight back to the lane it came from is replaced by lane keeping (the
        continuous ego reaches the lane boundary mid-manoeuvre, where a re-planning behaviour
        planner would otherwise ping-pong between the two lanes). SSC still checks the lane
        keeping plan against every vehicle. Returns (decision, held)."""
        lane, now = scene.ego.lane, scene.time
        if self._lane is not None and lane != self._lane:
            self._came_from, self._entered = self._lane, now
        self._lane = lane
        if (self._came_from is not None and now - self._entered < self.lc_hold
                and decision.target_lane == self._came_from and lane != self._came_from):
            lk = lane_keeping_decision(scene, decision)
            if lk is not None:
                return lk, True
        return decision, False

    # ---- rendering ------------------------------------------------------------------------
    def render_overlay(self, frame: np.ndarray, env=None) -> np.ndarray:
        """Draw the current trajectory (magenta) and SSC corridor cubes (cyan/green outlines,
        each at its s-d extent) on an RGB frame from ``env.render()``. Uses the env viewer's
        world-to-pixel mapping; returns the frame unchanged when there is no viewer."""
        env = env if env is not None else self.env
        viewer = getattr(getattr(env, "unwrapped", env), "viewer", None) if env is not None else None
        surf = getattr(viewer, "sim_surface", None)
        if surf is None or self.trajectory is None or frame is None:
            return frame
        out = np.array(frame, copy=True)
        origin, scale = np.asarray(surf.origin, float), float(surf.scaling)

        def draw(xs: np.ndarray, ys: np.ndarray, color: np.ndarray, thick: int) -> None:
            px, py = (xs - origin[0]) * scale, (ys - origin[1]) * scale
            n = np.maximum(np.ceil(np.hypot(np.diff(px), np.diff(py))).astype(int), 1)
            if len(px) > 1:
                seg = np.repeat(np.arange(len(n)), n)
                f = np.concatenate([np.arange(k) / k for k in n])
                px = px[seg] + f * np.diff(px)[seg]
                py = py[seg] + f * np.diff(py)[seg]
            h, w = out.shape[:2]
            for dx in range(-(thick // 2), thick - thick // 2):
                for dy in range(-(thick // 2), thick - thick // 2):
                    c = np.round(px).astype(int) + dx
                    r = np.round(py).astype(int) + dy
                    ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
                    out[r[ok], c[ok]] = color

        res = self.last_info.get("ssc")
        if res is not None and res.ok and res.cubes:
            road = self.last_info.get("road")
            if road is not None:
                lane = road.lanes[res.trajectory.meta["ref_lane"]]
                u = np.linspace(0.0, 1.0, 20)
                for k, c in enumerate(res.cubes):
                    s = np.concatenate([c.s_lo + (c.s_hi - c.s_lo) * u, np.full(20, c.s_hi),
                                        c.s_hi - (c.s_hi - c.s_lo) * u, np.full(20, c.s_lo)])
                    d = np.concatenate([np.full(20, c.d_lo), c.d_lo + (c.d_hi - c.d_lo) * u,
                                        np.full(20, c.d_hi), c.d_hi - (c.d_hi - c.d_lo) * u])
                    x, y, _ = to_cartesian(lane, s, d)
                    draw(x, y, CUBE_COLORS[k % 2], 1)
        tr = self.trajectory
        draw(np.asarray(tr.x, float), np.asarray(tr.y, float), TRAJ_COLOR, 2)
        return out
