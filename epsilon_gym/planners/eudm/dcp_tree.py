"""DCP-tree: EPSILON's domain-specific closed-loop policy tree over semantic actions, layer
timing aligned to absolute decision points, and the previous plan's ongoing action
(docs/design/eudm.md, "DCP-tree and the lane-change state"). Lateral actions
``KEEP``/``LEFT``/``RIGHT`` = 0/1/2, longitudinal ``ACCELERATE``/``MAINTAIN``/``DECELERATE`` =
0/1/2 (constant over a sequence)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...traffic.ego_control import LONGITUDINAL_NAMES, MAINTAIN
from ...traffic.state import KEEP, LEFT, RIGHT

LAT_LETTERS = "KLR"
LAT_NAMES = ("LK", "LCL", "LCR")


def enumerate_sequences(ongoing_lat: int, height: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """All DCP-tree sequences: lateral actions ``(n, height)`` and longitudinal ``(n,)``.

    Per longitudinal action: for h = 1..height-1 the ongoing action for h layers then each other
    lateral action for the rest, plus the ongoing action throughout; L<->R switches pruned.
    """
    lats, lons = [], []
    for lon in range(3):
        for h in range(1, height):
            for lat in (KEEP, LEFT, RIGHT):
                if lat == ongoing_lat or {lat, ongoing_lat} == {LEFT, RIGHT}:
                    continue
                lats.append([ongoing_lat] * h + [lat] * (height - h))
                lons.append(lon)
        lats.append([ongoing_lat] * height)
        lons.append(lon)
    return np.array(lats, dtype=np.int64), np.array(lons, dtype=np.int64)


def sequence_name(lat_row, lon: int) -> str:
    """E.g. ``"KKLLL/M"``: lateral letters per layer, then the longitudinal action."""
    return "".join(LAT_LETTERS[int(a)] for a in lat_row) + "/" + LONGITUDINAL_NAMES[int(lon)]


def sequence_pairs(lat_row, lon: int) -> list[tuple[str, str]]:
    """The ``Decision.sequence`` form: [(lateral name, longitudinal name)] per layer."""
    return [(LAT_NAMES[int(a)], LONGITUDINAL_NAMES[int(lon)]) for a in lat_row]


@dataclass(frozen=True)
class SequenceClass:
    """Per sequence (Q,): ``direction`` (lane-change direction, KEEP if none),
    ``change_layer`` (first layer whose action is a lane change, -1 if none) and ``cancel``
    (a lane change followed by lane keeping)."""

    direction: np.ndarray
    change_layer: np.ndarray
    cancel: np.ndarray


def classify(lat: np.ndarray) -> SequenceClass:
    """The ``SequenceClass`` of the rows of ``lat`` (Q, H)."""
    lat = np.atleast_2d(lat)
    is_lc = lat != KEEP
    any_lc = is_lc.any(axis=1)
    first = np.where(any_lc, np.argmax(is_lc, axis=1), -1)
    direction = np.where(any_lc, lat[np.arange(len(lat)), np.maximum(first, 0)], KEEP)
    after = np.arange(lat.shape[1])[None, :] > first[:, None]
    cancel = any_lc & ((lat == KEEP) & after).any(axis=1)
    return SequenceClass(direction=direction, change_layer=first, cancel=cancel)


def next_decision_point(t: float, layer_time: float = 1.0) -> float:
    """The first multiple of ``layer_time`` strictly after t [s] (1e-6 s tolerance)."""
    return (math.floor(t / layer_time + 1e-6) + 1) * layer_time


def layer_durations(t: float, height: int = 5, layer_time: float = 1.0) -> np.ndarray:
    """Durations [s] of the layers of a plan made at time t: the rest of the current layer,
    then full layers."""
    first = next_decision_point(t, layer_time) - t
    return np.array([first] + [layer_time] * (height - 1))


def layer_steps(durations: np.ndarray, step: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """Simulation steps of the layers: ``dts`` [s] and each step's layer index; a remainder
    shorter than ``step`` comes first in its layer (as EPSILON's GetSimTimeSteps)."""
    dts, layer = [], []
    for i, dur in enumerate(durations):
        n = int(math.floor(dur / step + 1e-6))
        rem = dur - n * step
        if rem > 1e-6:
            dts.append(rem)
            layer.append(i)
        dts += [step] * n
        layer += [i] * n
    return np.array(dts), np.array(layer, dtype=np.int64)


@dataclass(frozen=True)
class Ongoing:
    """The action the next plan must keep in its first layer: lateral and longitudinal
    actions and the time [s] left until the next decision point."""

    lat: int
    lon: int
    remaining: float


@dataclass(frozen=True)
class PlanMemory:
    """What a planner keeps of its previous decision: the chosen sequence's lateral actions
    ``lat`` (height,), longitudinal action ``lon`` and the absolute layer start times
    ``starts`` [s] (height,)."""

    lat: tuple[int, ...]
    lon: int
    starts: tuple[float, ...]

    def action_at(self, t: float, layer_time: float = 1.0) -> tuple[int, int] | None:
        """(lateral, longitudinal) of the layer covering time t (a layer boundary belongs to
        the later layer), or None when t is outside the plan."""
        if t < self.starts[0] - 1e-6 or t >= self.starts[-1] + layer_time - 1e-6:
            return None
        i = int(np.searchsorted(np.asarray(self.starts) - 1e-6, t, side="right") - 1)
        return self.lat[max(i, 0)], self.lon


def ongoing_action(memory: PlanMemory | None, t: float, layer_time: float = 1.0) -> Ongoing:
    """EPSILON's GetReplanDesiredAction: the previous plan's action covering t; without a
    valid previous plan, lane keeping with MAINTAIN. ``remaining`` is the time to the next
    decision point."""
    remaining = next_decision_point(t, layer_time) - t
    act = None if memory is None else memory.action_at(t, layer_time)
    if act is None:
        return Ongoing(KEEP, MAINTAIN, remaining)
    return Ongoing(act[0], act[1], remaining)
