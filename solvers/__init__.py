"""Solver back-ends behind one entry point, ``solve(problem, method=..., **options) -> Result``.

Solvers work on the problem protocol (``decision_grid``, ``evaluate``, ``objective_metric``,
``sense``, ``methods``) and never import a concrete study.
"""

from __future__ import annotations

from solvers.result import Result, Status
from trajopt.errors import ProblemValueError, SolverFailure

__all__ = ["solve", "Result", "Status", "METHODS"]


#: method name -> "module:function"; every function is ``f(problem, **options) -> Result``
_METHOD_PATHS = {
    "grid": "solvers.grid:solve_grid",
    "parallel": "solvers.parallel:solve_parallel",
    "ipopt": "solvers.ipopt:solve_ipopt",
    "convex": "solvers.convex:solve_convex",
    "milp": "solvers.milp:solve_milp",
    "greedy": "solvers.greedy:solve_greedy",
    "mission": "solvers.mission:solve_mission",
}
METHODS = tuple(_METHOD_PATHS)


def _methods():
    import importlib

    out = {}
    for name, path in _METHOD_PATHS.items():
        mod, fn = path.split(":")
        try:
            out[name] = getattr(importlib.import_module(mod), fn)
        except ModuleNotFoundError as exc:
            if exc.name != mod:
                raise
    return out


def solve(problem, method: str | None = None, *, raise_on_failure: bool = False, **options) -> Result:
    """Solve ``problem`` with ``method`` (default: the problem's ``solver.method``).

    Parameters
    ----------
    problem : a study from :mod:`problems`
    method : str, optional
        One of the methods the problem supports (``problem.methods``).
    raise_on_failure : bool
        Raise :class:`trajopt.errors.SolverFailure` when the status is not a success.
    **options
        Keyword options of the method; unknown ones are rejected with the accepted list.

    Returns
    -------
    Result
    """
    method = method or getattr(getattr(problem, "solver", None), "method", "grid")
    supported = tuple(getattr(problem, "methods", METHODS))
    if method not in supported:
        raise ProblemValueError("solver.method", f"{method!r} does not apply to {getattr(problem, 'study', 'this problem')}; accepted: {', '.join(supported)}")
    table = _methods()
    if method not in table:
        raise ProblemValueError("solver.method", f"{method!r} is not available; available: {', '.join(table)}")
    try:
        result = table[method](problem, **options)
    except (ProblemValueError, TypeError):
        raise
    except Exception as exc:  # a back-end crash becomes a status with a message
        result = Result(Status.SOLVER_ERROR, f"{type(exc).__name__}: {exc}", problem=problem, stats={"method": method})
    if raise_on_failure and not result.success:
        raise SolverFailure(result.status.value, result.message)
    return result
