"""Level-set cost-to-go guidance on any positive cost map (§2.1.3, §6.4.2).

The cost-to-go ``J(r) = min_L ∫ l ds`` from ``r`` to a target (2.7) is computed once over a
regular 2-D grid by fast marching; the feedback law ``u = −K ∇J(r̂)``, ``|u| ≤ u_max``
(2.8)/(6.15), then costs one interpolated look-up per control cycle.

* :func:`cost_to_go` — cost map (axes + values, optional mask) → :class:`CostToGo` (the
  field, its gradient, masked and unreachable nodes, the target disc);
* :class:`LevelSetFeedback` — the saturated steering law on a :class:`CostToGo`, evaluated
  at any point by a compiled bilinear kernel (< 1 µs; ``scipy``'s
  ``RegularGridInterpolator`` costs ~30–60 µs per call);
* :func:`follow_path` — a guarded integration of the closed loop from a start to the target
  (no-progress and near-zero-gradient guards, a discrete fallback on cut loci and saddles,
  never entering masked cells), returning a :class:`FollowResult` with a
  :class:`FollowStatus`;
* :func:`transform_cost` — the two cost choices below.

Conventions: ``cost[i, j]`` is the cost at ``(x[i], y[j])`` (``"ij"`` indexing); lengths in
the map's units; ``J`` in units of cost × length; ``∇J`` in units of cost. Nothing here knows
which study built the map.

Cost choice
-----------
``cost_kind="as_given"`` marches ``l = ξ`` as §6.4.2 does. Each length element is weighed by
ξ itself, so where ξ spans many orders of magnitude (about seven over the wake map) one unit
of length in a poorly observable region costs as much as ten million in the best one: the
optimal path heads for the cheapest region whatever the detour and is dominated by it. On the
synthetic map of ``tests/test_levelset.py`` (ξ falling by 10⁷ from the bottom edge to the top
edge of a square) the path between two points near the bottom climbs to the top edge and runs
along it, about three times the straight-line length.

``cost_kind="log"`` marches ``l = ln(ξ / ξ_min) + log_offset`` (``log_offset`` > 0, default 1):
a factor of e in ξ adds one unit of cost per unit length, so observability is traded against
distance on a scale of orders of magnitude and the path stays close to the geometric shortest
path, bending towards the better-observed side (same map: within a few per cent of the
straight line). The reference's receding-horizon cost takes log ξ for the same reason
(§6.4.1, "ξ ≫ 0"). A smaller ``log_offset`` pulls log-cost paths further towards the cheapest
region.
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
