"""Level-set cost-to-go guidance on any positive cost map (§2.1.3, §6.4.2).

Placeholder docstring.
"""

from trajopt.levelset.cost import COST_KINDS, CostKind, transform_cost
from trajopt.levelset.feedback import LevelSetFeedback
from trajopt.levelset.field import CostToGo, cost_to_go, masked_gradient
from trajopt.levelset.follow import FollowResult, FollowStatus, follow_path, segment_is_clear

__all__ = [
    "COST_KINDS",
    "CostKind",
    "CostToGo",
    "FollowResult",
    "FollowStatus",
    "LevelSetFeedback",
    "cost_to_go",
    "follow_path",
    "masked_gradient",
    "segment_is_clear",
    "transform_cost",
]
