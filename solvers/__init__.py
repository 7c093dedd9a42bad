"""Solver back-ends behind one entry point, ``solve(problem, method=..., **options) -> Result``.

Solvers work on the problem protocols of :mod:`trajopt.solvers.protocols` and never import a concrete
study. :data:`METHODS` is the one table: for each method name, the back-end to call for each
protocol it serves. Back-ends import their heavy optional libraries (CasADi, cvxpy, Pyomo)
inside the call, so importing :mod:`trajopt.solvers` stays cheap.

Every back-end takes keyword-only options, parsed into its frozen options dataclass
(:mod:`trajopt.solvers.options`): an unknown option is a :class:`trajopt.errors.UnknownOptionError`, a
bad value a :class:`trajopt.errors.ProblemValueError` naming it. A back-end failure is a status
with a message (:class:`trajopt.errors.BackendError` becomes ``solver_error``); programming
errors surface as the exceptions they are.
"""

from __future__ import annotations

from collections.abc import Callable

from trajopt.solvers.convex import solve_convex
from trajopt.solvers.greedy import solve_greedy
from trajopt.solvers.grid import solve_grid
from trajopt.solvers.guidance import solve_guidance
from trajopt.solvers.ipopt import solve_ipopt
from trajopt.solvers.levelset import solve_levelset
from trajopt.solvers.milp import solve_milp
from trajopt.solvers.mission import solve_mission
from trajopt.solvers.parallel import solve_parallel
from trajopt.solvers.protocols import (GridProblem, GuidanceProblem, LevelSetProblem, MissionProblem, ScenarioProblem,
                               SubsetProblem)
from trajopt.solvers.result import Result, Status
from trajopt.solvers.scenario import solve_scenario
from trajopt.solvers.subset import solve_subset_enumeration
from trajopt.errors import BackendError, ProblemValueError, SolverFailure

__all__ = ["solve", "Result", "Status", "METHODS", "backend_for", "GridProblem", "SubsetProblem", "MissionProblem", "ScenarioProblem",
           "GuidanceProblem", "LevelSetProblem"]

Backend = Callable[..., Result]

#: method name -> ((protocol, back-end), ...): the first protocol the problem satisfies wins
METHODS: dict[str, tuple[tuple[type, Backend], ...]] = {
    "grid": ((GridProblem, solve_grid), (SubsetProblem, solve_subset_enumeration)),
    "parallel": ((GridProblem, solve_parallel),),
    "ipopt": ((GridProblem, solve_ipopt), (GuidanceProblem, solve_guidance)),
    "convex": ((SubsetProblem, solve_convex),),
    "greedy": ((SubsetProblem, solve_greedy),),
    "milp": ((SubsetProblem, solve_milp),),
    "mission": ((MissionProblem, solve_mission),),
    "simulate": ((ScenarioProblem, solve_scenario),),
    "levelset": ((LevelSetProblem, solve_levelset),),
}


def backend_for(problem, method: str) -> Backend:
    """The back-end function of ``method`` for ``problem`` (a typed error when none applies)."""
    if method not in METHODS:
        raise ProblemValueError("solver.method", f"unknown method {method!r}; accepted: {', '.join(METHODS)}")
    for protocol, func in METHODS[method]:
        if isinstance(problem, protocol):
            return func
    study = getattr(problem, "study", type(problem).__name__)
    served = " or ".join(p.__name__ for p, _ in METHODS[method])
    raise ProblemValueError("solver.method", f"{method!r} does not apply to {study} (it needs a {served})")


def solve(problem, method: str | None = None, *, raise_on_failure: bool = False, **options) -> Result:
    """Solve ``problem`` with ``method`` (default: the problem's ``solver.method``).

    Parameters
    ----------
    problem : a study from :mod:`trajopt.problems`
        Anything satisfying the protocol the method needs (:mod:`trajopt.solvers.protocols`).
    method : str, optional
        A name in :data:`METHODS` that applies to the problem.
    raise_on_failure : bool
        Raise :class:`trajopt.errors.SolverFailure` when the status is not a success.
    **options
        Keyword options of the method's back-end; unknown ones are rejected with the accepted list.

    Returns
    -------
    Result
    """
    if method is None:
        method = getattr(getattr(problem, "solver", None), "method", None) or "grid"
    func = backend_for(problem, method)
    try:
        result = func(problem, **options)
    except BackendError as exc:  # the back-end's own failure: a status with its message
        result = Result(Status.SOLVER_ERROR, str(exc), problem=problem, stats={"method": method})
    if raise_on_failure and not result.success:
        raise SolverFailure(result.status.value, result.message)
    return result
