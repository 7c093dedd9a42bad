"""One task of a sweep, as a worker runs it: build the variant, solve, validate, reduce to a row.

A task carries everything it needs (the problem file's parsed table, or the built problem,
and the overrides), so a worker on another machine needs no access to the client's files. It
returns a plain row (status, message, objective, decision, verdict and its checks): a failure
is a row with status ``error`` and the error's one line, never an exception that stops the
other tasks.

Like :mod:`trajopt.app.cli`, this module is part of the face: it calls the study registry
(:mod:`trajopt.problems`) and the solvers, imported when a task runs.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from trajopt.errors import ProblemValueError

__all__ = ["TaskInput", "run_task", "apply_to_problem", "error_row"]


@dataclass(frozen=True)
class TaskInput:
    """What a worker needs for one task.

    Attributes
    ----------
    table : dict, optional
        The problem file's parsed TOML (the overrides are applied to it, as ``--set`` does).
    problem : object, optional
        A problem built in Python (the overrides replace its fields); exactly one of the two.
    overrides : tuple of str
        ``field=value`` with the value as TOML.
    threads : int, optional
        Threads the task's compiled kernels may use (numba); None leaves the worker's setting.
    """

    table: dict | None
    problem: Any
    overrides: tuple[str, ...]
    threads: int | None = None


def _replace_path(obj: Any, path: Sequence[str], value: Any, done: str = "") -> Any:
    """``obj`` with the field at ``path`` replaced (each level rebuilt, so each validates itself)."""
    name = path[0]
    where = f"{done}.{name}" if done else name
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        raise ProblemValueError(where, f"{done or 'the problem'} is a value, not a table")
    names = [f.name for f in dataclasses.fields(obj) if f.init]
    if name not in names:
        raise ProblemValueError(where, f"unknown field; accepted: {', '.join(names)}")
    if len(path) > 1:
        value = _replace_path(getattr(obj, name), path[1:], value, where)
    return dataclasses.replace(obj, **{name: value})


def apply_to_problem(problem: Any, overrides: Sequence[str]) -> Any:
    """A built problem with ``field=value`` overrides applied (values read as TOML)."""
    from trajopt.problems.spec import parse_override

    for text in overrides:
        path, value = parse_override(text)
        problem = _replace_path(problem, path, value)
    return problem


def _build(task: TaskInput) -> Any:
    from trajopt.problems import problem_from_table
    from trajopt.problems.spec import apply_overrides

    if task.table is not None:
        return problem_from_table(apply_overrides(task.table, list(task.overrides)))
    return apply_to_problem(task.problem, task.overrides)


def _number(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def error_row(message: str) -> dict[str, Any]:
    """The row of a task that raised: status ``error``, its one-line message, no numbers."""
    return {"status": "error", "message": message, "objective": math.nan, "x": {}, "passed": math.nan, "checks": {}}


def _row(result: Any) -> dict[str, Any]:
    validation = result.validation
    passed = math.nan if validation is None else float(validation.passed)
    checks = {} if validation is None else {c.name: _number(c.value) for c in validation.verdict.checks}
    failed = [] if validation is None else [c.name for c in validation.verdict.checks if not c.passed]
    x = {k: float(v) for k, v in (result.x or {}).items()
         if isinstance(v, (int, float)) and not isinstance(v, bool)}
    objective = math.nan if result.objective is None else _number(result.objective)
    return {"status": result.status.value, "message": result.message, "objective": objective, "x": x,
            "passed": passed, "checks": checks, "failed_checks": failed}


def run_task(task: TaskInput) -> dict[str, Any]:
    """Build one variant, solve it with the study's default method, validate it; never raises.

    Parameters
    ----------
    task : TaskInput

    Returns
    -------
    dict
        ``status`` (a :class:`trajopt.solvers.Status` value, or ``"error"`` when the task raised),
        ``message``, ``objective``, ``x`` (the scalar decisions), ``passed`` (1, 0, or NaN when
        not validated), ``checks`` (each verdict check's value), ``failed_checks`` (the names of
        the checks that failed), ``seconds`` (wall time) and
        ``cpu_seconds`` (CPU time of the worker process while the task ran).
    """
    from trajopt.app.run import run_study
    from trajopt.parallel import suspended_progress

    t0, cpu0 = time.perf_counter(), time.process_time()
    restore = _limit_threads(task.threads)
    try:
        with suspended_progress():  # the sweep draws one bar for its tasks
            row = _row(run_study(_build(task)))
    except Exception as exc:  # a task's failure is recorded in its row, whatever raised it
        text = str(exc).splitlines()[0] if str(exc) else ""
        row = error_row(f"{type(exc).__name__}: {text}" if not _is_trajopt(exc) else text)
    finally:
        restore()
    row["seconds"] = time.perf_counter() - t0
    row["cpu_seconds"] = time.process_time() - cpu0  # the worker process's, all its threads
    return row


def _is_trajopt(exc: BaseException) -> bool:
    from trajopt.errors import TrajoptError

    return isinstance(exc, TrajoptError)


def _limit_threads(threads: int | None):
    """Cap numba's threads for this task; returns the function that restores the previous count."""
    if threads is None:
        return lambda: None
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    return lambda: numba.set_num_threads(before)
