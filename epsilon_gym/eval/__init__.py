"""Leaderboard evaluation: seed suites, per-episode driving metrics and score, bootstrap CIs,
tables, plots and videos. Entry points: ``evaluate`` (Python) and ``epsilon-gym evaluate``
(``epsilon_gym.cli.evaluate``). Heavy modules (matplotlib, imageio, ray) load only when used.
Design: docs/design/eval.md.
"""

from .metrics import driving_score, episode_metrics
from .runner import EpisodeSpec, evaluate, run_spec
from .stats import bootstrap_ci, iqm
from .suites import available_suites, load_suite, parse_seeds

__all__ = ["EpisodeSpec", "available_suites", "bootstrap_ci", "driving_score", "episode_metrics",
           "evaluate", "iqm", "load_suite", "parse_seeds", "run_spec"]
