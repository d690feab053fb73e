"""Leaderboard evaluation: seed suites, per-episode driving metrics and score, bootstrap CIs,
tables, plots and videos. Entry points: ``evaluate`` (Python) and ``epsilon-gym evaluate`` (CLI,
``epsilon_gym.eval.cli``). Heavy modules (matplotlib, imageio, ray) are imported only when used.

Modules: ``metrics`` (episode metrics, driving score), ``stats`` (bootstrap CIs, IQM),
``suites`` (named seed suites), ``runner`` (episodes -> ``episodes.jsonl``), ``backends``
(local processes, Ray), ``report`` (summary.json, leaderboards), ``plots``, ``video``.
"""

from .metrics import driving_score, episode_metrics
from .runner import EpisodeSpec, evaluate, run_episode
from .stats import bootstrap_ci, iqm
from .suites import available_suites, load_suite, parse_seeds

__all__ = ["EpisodeSpec", "available_suites", "bootstrap_ci", "driving_score", "episode_metrics",
           "evaluate", "iqm", "load_suite", "parse_seeds", "run_episode"]
