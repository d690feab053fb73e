"""The behaviour planner's output (``Decision``, its rollouts and scenarios), shared by EUDM,
MPDM and the SSC motion planner."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np


@dataclass(frozen=True)
class EgoRollout:
    """The ego's states along a decision's rollout, world frame, every ``Decision.dt``: ``t``
    [s] (relative to the scene time, t[0] = 0 is the current state; fixtures may give absolute
    scene times, see ``Decision.times_from``), ``x``, ``y`` [m], ``heading`` [rad], ``speed``
    [m/s], ``accel`` [m/s^2], ``lane`` (nearest lane id), all (K,)."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    lane: np.ndarray

    def head(self, k: int) -> EgoRollout:
        """The first ``k`` samples."""
        return EgoRollout(*(np.asarray(getattr(self, f.name))[:k] for f in fields(self)))


@dataclass(frozen=True)
class AgentRollout:
    """The other vehicles along the same rollout, world frame: ``x``, ``y`` [m], ``heading``
    [rad], ``speed`` [m/s], each (K, M) at the ego rollout's times; ``ids``, ``length``,
    ``width`` [m], each (M,)."""

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    ids: np.ndarray
    length: np.ndarray
    width: np.ndarray

    @property
    def m(self) -> int:
        return len(self.ids)


@dataclass(frozen=True)
class Scenario:
    """One imagined future a decision was evaluated in: ``intentions`` maps a key vehicle's id
    to its lateral intention ("LK", "LCL" or "LCR"); ``probability`` its weight (the scenarios
    of a decision sum to 1)."""

    intentions: dict[int, str]
    probability: float


@dataclass
class Decision:
    """A behaviour decision taken on a ``Scene``.

    ``sequence``: the chosen policy sequence, one ``(lateral, longitudinal)`` pair per layer,
    lateral in {"LK", "LCL", "LCR"}, longitudinal in {"A", "M", "D"};
    ``action``: its first semantic action as the env's ``semantic`` action index (0..8);
    ``target_lane``: lane id the first layer steers to (SSC's reference lane);
    ``ego``: the chosen rollout's ego states every ``dt`` [s] (0.2 s);
    ``agents``: the same rollout's other vehicles;
    ``costs``: per evaluated sequence (name -> cost, inf if rejected); ``rejected``: name ->
    reason; ``scenarios``: the scenarios evaluated, most likely first; ``timing_ms``: planning
    stage -> milliseconds (always with "total"); ``rollouts``: closed-loop rollouts simulated
    for this decision; ``fallback``: None for a regular decision, else why it is a degraded one
    (e.g. every sequence was rejected and the least-bad one was taken).
    """

    sequence: list[tuple[str, str]]
    action: int
    target_lane: int
    ego: EgoRollout
    agents: AgentRollout
    costs: dict[str, float] = field(default_factory=dict)
    rejected: dict[str, str] = field(default_factory=dict)
    scenarios: list[Scenario] = field(default_factory=list)
    timing_ms: dict[str, float] = field(default_factory=dict)
    rollouts: int = 0
    dt: float = 0.2
    fallback: str | None = None

    def times_from(self, now: float) -> np.ndarray:
        """``ego.t`` as seconds from the scene time ``now`` [s]; accepts times that
        are relative already (t[0] = 0) or absolute scene times."""
        return relative_times(np.asarray(self.ego.t, float), now, self.dt)


def relative_times(t: np.ndarray, now: float, dt: float) -> np.ndarray:
    """Decision sample times ``t`` [s] as seconds from the scene time ``now`` (absolute times
    start within one step ``dt`` of ``now``; anything else is taken as relative)."""
    if now > 0 and t.size and np.all(t >= now - 1e-6) and t[0] - now <= dt + 1e-6:
        return t - now
    return t
