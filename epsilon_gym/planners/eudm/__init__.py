"""EUDM behaviour planner (DCP-tree + conditional focused branching) on ``traffic/``.

Modules: ``config``, ``perception``, ``key_vehicles``, ``dcp_tree``, ``cfb``, ``rollout``,
``cost``, ``outcome`` (evaluations -> ``Decision``), ``planner`` (``EudmPlanner``); the module
map and the design are in docs/design/eudm.md.
"""

from .config import EudmConfig
from .planner import EudmPlanner

__all__ = ["EudmConfig", "EudmPlanner"]
