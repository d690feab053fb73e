"""EUDM behaviour planner (DCP-tree + conditional focused branching) on ``traffic/``.

Modules: ``config`` (EudmConfig), ``dcp_tree`` (policy tree, decision points), ``world``
(perception features, tracking, key vehicles), ``cfb`` (intention belief, safety assessment,
scenarios, policy value), ``rollout`` (batched closed-loop simulation), ``cost`` (EPSILON's cost
terms), ``planner`` (EudmPlanner).
"""

from .config import EudmConfig
from .planner import EudmPlanner

__all__ = ["EudmConfig", "EudmPlanner"]
