"""Closed-loop scenarios flown as specified (``method="simulate"``).

Some studies ask whether a feedback law with an estimator in the loop does what the theory
says (rheotaxis, station-holding, speed regulation in shear flow) rather than which design is
best. Their problems satisfy :class:`trajopt.solvers.protocols.ScenarioProblem`: ``simulate()`` flies
the scenario and returns a :class:`ScenarioOutcome`, which this back-end turns into the one
:class:`~trajopt.solvers.result.Result` type (status ``feasible``: the run completed; the study's
validation verdict decides whether it did what it should).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from trajopt.solvers.options import Options
from trajopt.solvers.protocols import ScenarioOutcome, ScenarioProblem
from trajopt.solvers.result import Result, Status
from trajopt import progress

__all__ = ["ScenarioOptions", "solve_scenario"]


@dataclass(frozen=True)
class ScenarioOptions(Options):
    """``method="simulate"`` takes no options: the problem file holds the whole scenario."""


def solve_scenario(problem: ScenarioProblem, **options) -> Result:
    """Fly the problem's scenario and return it as a Result (status ``feasible``)."""
    ScenarioOptions.parse("solve(method='simulate')", options)
    t0 = time.perf_counter()
    with progress.heartbeat("closed-loop scenario"):  # simulate() reports no steps to count; elapsed time only
        out = problem.simulate()
    if not isinstance(out, ScenarioOutcome):
        raise TypeError(f"{type(problem).__name__}.simulate() must return a ScenarioOutcome, got {type(out).__name__}")
    stats = {"method": "simulate", "wall_time": time.perf_counter() - t0}
    return Result(Status.FEASIBLE, out.message, x=dict(out.x), objective=float(out.objective), stats=stats,
                  problem=problem, extra=dict(out.extra), details=out.details)
