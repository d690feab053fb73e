"""Named seed suites per scenario, stored as JSON package data in ``eval/suites/<name>.json``.

A suite file: ``{"name", "description", "scenarios": [{"env_id", "seeds", "config"}]}`` where
``seeds`` uses the CLI syntax (``"1000-1049"``, ``"3,7,9"``, ``"0-4,10"``) and ``config``
overrides the env's defaults. ``dev`` is small and public (50 seeds per scenario), ``test`` is
larger with seeds disjoint from ``dev``, ``smoke`` is a seconds-long sanity check;
``hard-dev`` / ``hard-test`` are the same for the route scenarios (Exit, LaneDrop, RampMerge).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import resources


@dataclass(frozen=True)
class Scenario:
    """One env id with its seeds and config overrides."""

    env_id: str
    seeds: tuple[int, ...]
    config: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Suite:
    name: str
    description: str
    scenarios: tuple[Scenario, ...]


MAX_SEEDS = 100_000  # seeds one spec may name (each seed is one episode per agent and scenario)


def _seed_range(part: str, text: str) -> range:
    try:
        lo, _, hi = part.partition("-")
        lo_i, hi_i = int(lo), int(hi) if hi else int(lo)
        if lo_i < 0 or hi_i < lo_i:
            raise ValueError
    except ValueError:
        raise ValueError(f"bad seed spec {part!r} in {text!r}; use non-negative seeds like "
                         "1000-1049 or 3,7,9") from None
    return range(lo_i, hi_i + 1)


def parse_seeds(text: str) -> list[int]:
    """``"1000-1049"`` (inclusive), ``"3,7,9"`` or a mix (``"0-4,10"``) -> seeds, in order,
    without duplicates. More than ``MAX_SEEDS`` seeds raise ``ValueError`` before any list of
    them is built."""
    ranges = [_seed_range(p, text) for p in str(text).replace(" ", "").split(",") if p]
    if not ranges:
        raise ValueError(f"no seeds in {text!r}; use e.g. 1000-1049 or 3,7,9")
    total = sum(len(r) for r in ranges)
    if total > MAX_SEEDS:
        raise ValueError(f"seed spec {text!r} names {total} seeds; at most {MAX_SEEDS} are "
                         "allowed in one run (split it into several runs)")
    return list(dict.fromkeys(s for r in ranges for s in r))


def _suite_files() -> dict[str, object]:
    root = resources.files("epsilon_gym.eval") / "suites"
    return {p.name[:-5]: p for p in root.iterdir() if p.name.endswith(".json")}


def available_suites() -> list[str]:
    """Names of the suites shipped with the package."""
    return sorted(_suite_files())


def load_suite(name: str) -> Suite:
    """The suite ``name``; ``ValueError`` listing the available suites if unknown."""
    files = _suite_files()
    if name not in files:
        raise ValueError(f"unknown suite {name!r}; available: {', '.join(sorted(files))}")
    data = json.loads(files[name].read_text())
    scenarios = tuple(Scenario(s["env_id"], tuple(parse_seeds(s["seeds"])),
                               dict(s.get("config", {})))
                      for s in data["scenarios"])
    return Suite(data.get("name", name), data.get("description", ""), scenarios)
