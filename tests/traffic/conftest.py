"""Fixtures of the traffic tests: real traffic states from every scenario."""

import pytest

from epsilon_gym.testing import TICK_SCENARIOS, tick_snapshots


@pytest.fixture(scope="session")
def snapshots():
    """Per scenario id (``TICK_SCENARIOS``), (road, Traffic) pairs from seeded episodes; the
    tests copy what they change."""
    return {k: tick_snapshots([f"epsilon_gym/{k}"], seeds=(0, 1), steps=32, every=4)
            for k in TICK_SCENARIOS}
