"""The behaviour-planner base: ``plan(scene) -> Decision`` timed by stage, episodes detected
and reset (``reset()`` clears everything a planner remembers between calls), non-finite scenes
and numeric failures raised as typed errors (``InvalidSceneError``, ``PlanningError``)."""

from __future__ import annotations

import time
from abc import ABC, abstractmethod

import numpy as np

from ..traffic.scene import OracleState, Scene
from .decision import Decision


class PlanningError(RuntimeError):
    """A behaviour planner could not decide (numeric trouble inside the planner)."""


class InvalidSceneError(PlanningError, ValueError):
    """The scene holds a value the planner cannot use (NaN or infinite)."""


_EGO_FIELDS = ("x", "y", "heading", "speed", "accel", "length", "width")
_VEHICLE_FIELDS = ("x", "y", "heading", "speed", "length", "width")


def check_scene(scene: Scene) -> None:
    """``InvalidSceneError`` naming the first non-finite scene value (time, the ego's state,
    the desired speed, the other vehicles' columns)."""
    values = [("time", scene.time), ("desired_speed", scene.desired_speed)]
    values += [(f"ego.{name}", getattr(scene.ego, name)) for name in _EGO_FIELDS]
    values += [(name, getattr(scene, name)) for name in _VEHICLE_FIELDS]
    for name, value in values:
        bad = ~np.isfinite(np.asarray(value, dtype=float))
        if np.any(bad):
            where = "" if np.ndim(value) == 0 else f" (vehicle ids {scene.ids[bad].tolist()})"
            raise InvalidSceneError(f"scene.{name} must be finite{where}")


class StageTimer:
    """Wall-clock milliseconds per planning stage: ``mark(stage)`` ends the stage that began at
    the previous mark (or at construction)."""

    def __init__(self) -> None:
        self._start = self._last = time.perf_counter()
        self.ms: dict[str, float] = {}

    def mark(self, stage: str) -> None:
        now = time.perf_counter()
        self.ms[stage] = 1e3 * (now - self._last)
        self._last = now

    def elapsed_s(self) -> float:
        """Seconds since construction."""
        return time.perf_counter() - self._start

    def over(self, budget_s: float | None) -> bool:
        """Whether more than ``budget_s`` [s] have passed (never for None)."""
        return budget_s is not None and self.elapsed_s() > budget_s

    def timings(self) -> dict[str, float]:
        """The stages so far plus "total" [ms]."""
        return {**self.ms, "total": 1e3 * self.elapsed_s()}


class BehaviourPlanner(ABC):
    """A behaviour planner: ``plan(scene)`` returns a ``Decision`` whose ``timing_ms`` holds the
    planner's stages and the total; a scene earlier than the previous one starts a new episode
    (``reset``). A non-finite scene value raises ``InvalidSceneError`` (a ``ValueError``), an
    ``OverflowError`` or ``FloatingPointError`` inside the planner ``PlanningError``.
    Subclasses implement ``_plan`` and ``_reset_memory``; ``seed`` is kept for the agent
    protocol."""

    def __init__(self, seed: int | None = None) -> None:
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        """Forget the previous episode (tracks, beliefs, the previous decision)."""
        self.seed = seed
        self.last_time = -np.inf
        self._reset_memory()

    def plan(self, scene: Scene, oracle_state: OracleState | None = None) -> Decision:
        """The decision for ``scene`` (``oracle_state``: the env's ``oracle_state()``, for
        planners that read the true world)."""
        timer = StageTimer()
        check_scene(scene)
        if scene.time < self.last_time - 1e-6:  # a new episode
            self.reset(self.seed)
        self.last_time = scene.time
        try:
            decision = self._plan(scene, oracle_state, timer)
        except (OverflowError, FloatingPointError) as exc:
            raise PlanningError(f"{type(self).__name__}: {type(exc).__name__}: {exc}") from exc
        if not np.all(np.isfinite(decision.ego.x) & np.isfinite(decision.ego.y)):
            raise PlanningError(f"{type(self).__name__}: the chosen rollout is not finite")
        decision.timing_ms = timer.timings()
        return decision

    @abstractmethod
    def _plan(self, scene: Scene, oracle_state: OracleState | None,
              timer: StageTimer) -> Decision:
        """One decision; ``timer.mark(stage)`` after each stage."""

    @abstractmethod
    def _reset_memory(self) -> None:
        """Clear what the planner carries between calls."""


__all__ = ["BehaviourPlanner", "InvalidSceneError", "PlanningError", "StageTimer",
           "check_scene"]
