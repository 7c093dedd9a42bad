"""The public Python API: ``trajopt.load``, ``solve``, ``run``, ``sweep``, ``write_report``,
``studies``.

Each function imports what it needs when it is called, so that ``import trajopt`` stays light.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["load", "solve", "run", "sweep", "write_report", "studies", "StudyInfo"]


def load(path_or_name: str | Path, overrides: Sequence[str] = ()):
    """Load a problem file with ``key.path=value`` overrides.

    Parameters
    ----------
    path_or_name : str or path
        A problem file (``*.toml``), or the name of one: a name resolves as ``trajopt run NAME``
        does (``./problems/NAME.toml`` of the current folder first, then the shipped files).
    overrides : sequence of str
        ``"flow.r_max=40"``-style overrides, applied in order before the problem is built.

    Returns
    -------
    problem
        The study's frozen problem, validated on construction.

    Raises
    ------
    trajopt.errors.ProblemValueError, trajopt.errors.ProblemTypeError
        A bad value or type, naming the field and the accepted range.

    Examples
    --------
    >>> import trajopt
    >>> problem = trajopt.load("rankine_circle_center", overrides=["flow.r_max=40"])
    >>> problem.study, problem.flow.r_max
    ('formation_selection', 40.0)
    """
    from trajopt.problems import load_problem

    return load_problem(path_or_name, list(overrides))


def solve(problem, method: str | None = None, **options):
    """Solve a problem with one of its study's methods, without closed-loop validation.

    Parameters
    ----------
    problem : a study's problem (from :func:`load` or built in Python)
    method : str, optional
        ``grid``, ``parallel``, ``ipopt``, ``convex``, ``milp``, ... where the study declares it
        (see :func:`studies`); default the problem's ``solver.method``, else the study's first.
    **options
        Keyword options of the back-end (unknown ones are refused with the accepted list).

    Returns
    -------
    trajopt.solvers.Result
        ``status``, ``message``, ``x``, ``objective``, ``stats``; never raises on a solver
        failure (the status says it).

    Examples
    --------
    >>> import trajopt
    >>> result = trajopt.solve(trajopt.load("rankine_circle_center"))
    >>> result.status.value, result.x
    ('optimal', {'center_distance': 28.0, 'radius': 10.0})
    """
    return run(problem, method, validate=False, **options)


def run(problem, method: str | None = None, *, validate: bool = True, **options):
    """Solve a problem and validate the answer in closed loop, as ``trajopt run`` does.

    Parameters
    ----------
    problem : a study's problem (from :func:`load` or built in Python)
    method : str, optional
        As in :func:`solve`.
    validate : bool
        Run the study's closed-loop validation on a successful solve and attach its verdict; a
        failed verdict makes the status ``validation_failed``.
    **options
        Keyword options of the back-end.

    Returns
    -------
    trajopt.solvers.Result
        With ``validation`` (traces, summary, the verdict's checks) when validated.

    Examples
    --------
    >>> import trajopt
    >>> result = trajopt.run(trajopt.load("rankine_circle_center", overrides=["flow.r_max=40"]))
    >>> result.status.value, result.x["center_distance"], result.validation.verdict.passed
    ('optimal', 37.0, True)
    """
    from trajopt.app.run import run_study

    return run_study(problem, method, validate=validate, **options)


def sweep(problem_or_path: Any, grid: Any = None, **kwargs):
    """Solve and validate a problem over a grid of field values (and seeds) into one dataset.

    The parameters are those of :func:`trajopt.app.sweep.run.sweep`: ``grid`` (``{field:
    values}`` or ``["field=a:b:n"]``), ``seeds``, ``n_jobs``, ``backend`` (``"loky"`` or
    ``"dask"``), ``scheduler``, ``out``, ``cache_dir``, ``report``, ``progress``.

    Returns
    -------
    xarray.Dataset
        One row per variant: status, objective, decisions, verdict and each check's value.

    Examples
    --------
    >>> import trajopt
    >>> ds = trajopt.sweep("rankine_circle_center", grid={"flow.v_max": [0.5, 0.6]})
    >>> ds["x_center_distance"].values.tolist(), ds["passed"].values.tolist()
    ([26.0, 28.0], [1.0, 1.0])
    """
    from trajopt.app.sweep.run import sweep as _sweep

    return _sweep(problem_or_path, grid, **kwargs)


def write_report(result, out: str | Path, **kwargs) -> dict[str, Any]:
    """Write a result's HTML report (figures, tables, the verdict) to the folder ``out``.

    The study's figures are drawn unless ``figures`` is given; the other keywords are those of
    :func:`trajopt.app.report.writer.write_report` (``problem_file``, ``overrides``, ``method``).
    The report is written beside ``out`` and moved into place when complete.

    Returns
    -------
    dict
        Paths written, by kind (``result``, ``figures``, ``html``, ...).

    Examples
    --------
    >>> import trajopt
    >>> result = trajopt.run(trajopt.load("rankine_circle_center"))
    >>> written = trajopt.write_report(result, "reports/rankine_circle_center")
    >>> str(written["html"])
    'reports/rankine_circle_center/index.html'
    >>> sorted(p.name for p in written["figures"])
    ['trajectory.png', 'unobservability_index.png']
    """
    from trajopt.app.report.writer import write_report as _write
    from trajopt.problems import study_of

    if "figures" not in kwargs and result.problem is not None:
        kwargs["figures"] = study_of(result.problem).figures
    return _write(result, out, **kwargs)


@dataclass(frozen=True)
class StudyInfo:
    """One study of the registry, as :func:`studies` lists it.

    Attributes
    ----------
    name : str
        The ``study`` key of its problem files.
    methods : tuple of str
        The solver methods that apply; the first is the default.
    summary : str
        One line on what the study asks.
    files : tuple of str
        The shipped problem files of this study, by name (``trajopt run NAME``).
    """

    name: str
    methods: tuple[str, ...]
    summary: str
    files: tuple[str, ...]


def studies() -> list[StudyInfo]:
    """The study registry: each study's name, methods, summary and shipped problem files.

    Examples
    --------
    >>> import trajopt
    >>> info = {s.name: s for s in trajopt.studies()}
    >>> info["formation_selection"].methods
    ('grid', 'parallel', 'ipopt')
    >>> "rankine_circle_center" in info["formation_selection"].files
    True
    """
    from trajopt.problems import PROBLEM_DIR, STUDIES, read_toml

    by_study: dict[str, list[str]] = {name: [] for name in STUDIES}
    for path in sorted(PROBLEM_DIR.glob("*.toml")):
        name = read_toml(path).get("study")
        if name in by_study:
            by_study[name].append(path.stem)
    return [StudyInfo(s.name, tuple(s.methods), s.summary, tuple(by_study[s.name])) for s in STUDIES.values()]
