"""The behaviour planner's output, shared by EUDM, MPDM and the SSC motion planner."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Decision:
    """A behaviour decision taken on a ``Scene``.

    ``sequence``: the chosen policy sequence, one ``(lateral, longitudinal)`` pair per layer,
    lateral in {"LK", "LCL", "LCR"}, longitudinal in {"A", "M", "D"};
    ``action``: its first semantic action as the env's ``semantic`` action index (0..8);
    ``target_lane``: lane id the first layer steers to (SSC's reference lane);
    ``ego_states``: the chosen rollout's ego states every ``dt`` (0.2 s), a dict of arrays (K,)
    with keys t (seconds relative to the scene time, t[0] = 0 is the current state), x, y,
    heading, speed, accel, lane (world frame);
    ``agent_states``: the same rollout's other vehicles, dict of arrays (K, M) with keys x, y,
    heading, speed, plus ``length``, ``width``, ``ids`` of shape (M,);
    ``costs``: per evaluated sequence (name -> cost, inf if rejected); ``rejected``: name ->
    reason; ``scenarios``: list of dicts {"intentions": {vehicle id: "LK"|"LCL"|"LCR"},
    "probability": float}; ``timing_ms``: name -> milliseconds; ``rollouts``: closed-loop
    rollouts simulated for this decision.
    """

    sequence: list[tuple[str, str]]
    action: int
    target_lane: int
    ego_states: dict[str, np.ndarray]
    agent_states: dict[str, np.ndarray]
    costs: dict[str, float] = field(default_factory=dict)
    rejected: dict[str, str] = field(default_factory=dict)
    scenarios: list[dict] = field(default_factory=list)
    timing_ms: dict[str, float] = field(default_factory=dict)
    rollouts: int = 0
    dt: float = 0.2

    def times_from(self, now: float) -> np.ndarray:
        """``ego_states["t"]`` as seconds from the scene time ``now`` [s]; accepts times that
        are relative already (t[0] = 0) or absolute scene times."""
        return relative_times(np.asarray(self.ego_states["t"], float), now, self.dt)


def relative_times(t: np.ndarray, now: float, dt: float) -> np.ndarray:
    """Decision sample times ``t`` [s] as seconds from the scene time ``now`` (absolute times
    start within one step ``dt`` of ``now``; anything else is taken as relative)."""
    if now > 0 and t.size and np.all(t >= now - 1e-6) and t[0] - now <= dt + 1e-6:
        return t - now
    return t
