"""Recorded episode digests: the same seeds give the same episodes, agent by agent.

Each case runs one seeded episode and hashes its observations, actions, rewards, end flags and
infos (floats rounded to 1e-6). A refactor must leave every digest unchanged; a deliberate
behaviour change re-records them with ``python tests/test_episode_digests.py`` and says why.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

DIGESTS = Path(__file__).with_name("episode_digests.json")

# (case name, agent, env id, seed, env-config overrides)
CASES = [
    ("random-highway", "random", "epsilon_gym/Highway-v0", 11, {"duration": 12}),
    ("random-meta", "random", "epsilon_gym/Highway-v0", 12,
     {"duration": 8, "action": {"type": "meta"}}),
    ("random-continuous", "random", "epsilon_gym/StopAndGo-v0", 13,
     {"duration": 8, "action": {"type": "continuous"}}),
    ("idm-cutin", "idm", "epsilon_gym/CutIn-v0", 3, {"duration": 12}),
    ("mpdm-cutin", "mpdm", "epsilon_gym/CutIn-v0", 7, {"duration": 12}),
    ("eudm-cutin", "eudm", "epsilon_gym/CutIn-v0", 3, {"duration": 12}),
    ("eudm-merge", "eudm", "epsilon_gym/Merge-v0", 8, {"duration": 14}),
    ("eudm-nocfb-highway", "eudm-nocfb", "epsilon_gym/Highway-v0", 9, {"duration": 12}),
    ("eudm-oracle-stopandgo", "eudm-oracle", "epsilon_gym/StopAndGo-v0", 6, {"duration": 10}),
    ("eudm+ssc-cutin", "eudm+ssc", "epsilon_gym/CutIn-v0", 3, {"duration": 10}),
    ("eudm+ssc-merge", "eudm+ssc", "epsilon_gym/Merge-v0", 4, {"duration": 10}),
]


def _canon(value):
    """JSON-ready, with floats rounded to 1e-6 (so the digest ignores the last bits only)."""
    if isinstance(value, dict):
        return {str(k): _canon(v) for k, v in sorted(value.items())}
    if isinstance(value, (list, tuple)):
        return [_canon(v) for v in value]
    if isinstance(value, np.ndarray):
        return _canon(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return repr(v) if not math.isfinite(v) else round(v, 6) + 0.0
    return repr(value)


def episode_digest(agent_name: str, env_id: str, seed: int, config: dict) -> str:
    """SHA-256 of one seeded episode of ``agent_name`` on ``env_id``."""
    from epsilon_gym.agents.episode import play

    h = hashlib.sha256()

    def record(step):
        h.update(json.dumps(_canon([step.action, step.observation, step.reward,
                                    step.terminated, step.truncated, step.info])).encode())

    play(agent_name, env_id, seed, config, on_step=record)
    return h.hexdigest()


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_episode_digest_unchanged(case):
    name, agent, env_id, seed, config = case
    expected = json.loads(DIGESTS.read_text())[name]
    assert episode_digest(agent, env_id, seed, config) == expected


if __name__ == "__main__":
    out = {name: episode_digest(agent, env_id, seed, cfg)
           for name, agent, env_id, seed, cfg in CASES}
    DIGESTS.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))
