"""Guidance on a cost map: a receding-horizon planner solved by IPOPT through CasADi.

Library parts with no study in them (§6.4.1): :mod:`~trajopt.guidance.costmap` turns a gridded
cost (e.g. log xi over the relative-position plane) into a smooth B-spline,
:mod:`~trajopt.guidance.horizon` builds the fixed-horizon NLP (2.6)/(6.14) once and solves it
warm, :mod:`~trajopt.guidance.receding` runs the receding-horizon loop around caller-supplied
truth and estimator callbacks, :mod:`~trajopt.guidance.closed_loop` flies any guidance law on a
sensing loop, and :mod:`~trajopt.guidance.bench` times it. Importing this
package imports CasADi; ``import trajopt`` does not.
"""

from trajopt.guidance.closed_loop import (
    ClosedLoopResult,
    CommandLaw,
    GuidanceLaw,
    RecedingHorizonLaw,
    SensingLoop,
    convergence_time,
    run_closed_loop,
)
from trajopt.guidance.costmap import CostMap, gaussian_sum_map
from trajopt.guidance.horizon import (
    EXCEPTION_STATUS,
    PRECHECK_STATUS,
    SUCCESS_STATUSES,
    HorizonOptions,
    HorizonPlanner,
    Plan,
    minimum_horizon,
    straight_path,
    bent_starts,
)
from trajopt.guidance.receding import (
    HOLD_STATUS,
    ControlSegment,
    CycleRecord,
    RecedingResult,
    hold_plan,
    run_receding_horizon,
)

__all__ = [
    "CostMap",
    "gaussian_sum_map",
    "HorizonOptions",
    "HorizonPlanner",
    "Plan",
    "SUCCESS_STATUSES",
    "PRECHECK_STATUS",
    "EXCEPTION_STATUS",
    "minimum_horizon",
    "straight_path",
    "bent_starts",
    "HOLD_STATUS",
    "ControlSegment",
    "CycleRecord",
    "RecedingResult",
    "hold_plan",
    "run_receding_horizon",
    "ClosedLoopResult",
    "CommandLaw",
    "GuidanceLaw",
    "RecedingHorizonLaw",
    "SensingLoop",
    "convergence_time",
    "run_closed_loop",
]
