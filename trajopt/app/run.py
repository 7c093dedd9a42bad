"""Solve a problem and validate its answer in closed loop: what ``trajopt run`` does.

:func:`run_study` is the public :func:`trajopt.run`; the command line, the sweep tasks and the
reproductions pass all call it.
"""

from __future__ import annotations

from trajopt.errors import ProblemValueError

__all__ = ["run_study"]


def run_study(problem, method: str | None = None, *, validate: bool = True, **options):
    """Solve a problem with a method its study declares, then validate it in closed loop.

    Parameters
    ----------
    problem : a study's problem (see :data:`trajopt.problems.STUDIES`)
    method : str, optional
        Default: the problem's ``solver.method``, else the study's first method.
    validate : bool
        Run the study's validation on a successful solve and attach its verdict (a failed
        verdict makes the status ``validation_failed``).
    **options
        Keyword options of the method's back-end.

    Returns
    -------
    trajopt.solvers.Result
    """
    from trajopt.problems import study_of
    from trajopt.solvers import solve

    study = study_of(problem)
    if method is None:
        method = getattr(getattr(problem, "solver", None), "method", None) or study.methods[0]
    if method not in study.methods:
        raise ProblemValueError("solver.method", f"{method!r} does not apply to {study.name}; accepted: "
                                f"{', '.join(study.methods)}")
    result = solve(problem, method, **options)
    if validate and result.success:
        result = result.with_validation(study.validate(result))
    return result
