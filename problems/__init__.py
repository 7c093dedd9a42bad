"""The studies, one package each, and the ready-made problem files beside them.

``STUDIES`` is the one registry: each study package declares ``STUDY`` (name, problem class,
validation, figures, the methods that apply), and ``load_problem``, ``trajopt run``,
``trajopt list``, the report writer and the benchmarks read it.

``load_problem("problems/rankine_circle_center.toml", overrides=["flow.r_max=40"])`` reads a
problem file, applies overrides and builds the study named by its ``study`` key.
"""

from __future__ import annotations

from pathlib import Path

from trajopt.problems.adaptive import STUDY as ADAPTIVE
from trajopt.problems.formation import STUDY as FORMATION
from trajopt.problems.lateral_line_loop import STUDY as LATERAL_LINE_LOOP
from trajopt.problems.levelset_guidance import STUDY as LEVELSET_GUIDANCE
from trajopt.problems.files import PROBLEM_DIR, problem_files, resolve_problem_file
from trajopt.problems.registry import Study
from trajopt.problems.sensor import STUDY as SENSOR
from trajopt.problems.shear import STUDY as SHEAR
from trajopt.problems.wake_guidance import STUDY as WAKE_GUIDANCE
from trajopt.problems.wake_observability import STUDY as WAKE_OBSERVABILITY
from trajopt.problems.spec import apply_overrides, build, read_toml, with_file_folder
from trajopt.errors import ProblemTypeError, ProblemValueError

__all__ = ["STUDIES", "Study", "study_of", "load_problem", "problem_from_table", "problem_files", "resolve_problem_file", "PROBLEM_DIR"]


#: study name -> its registry entry
STUDIES: dict[str, Study] = {s.name: s for s in (FORMATION, ADAPTIVE, SENSOR, WAKE_OBSERVABILITY, WAKE_GUIDANCE, LATERAL_LINE_LOOP, SHEAR,
                                                LEVELSET_GUIDANCE)}


def study_of(problem) -> Study:
    """The registry entry of a built problem."""
    name = getattr(problem, "study", None)
    if name not in STUDIES:
        raise ProblemValueError("study", f"{name!r} is not a registered study; accepted: {', '.join(STUDIES)}")
    return STUDIES[name]


def problem_from_table(table: dict):
    """Build the study named by ``table["study"]`` from a parsed problem table."""
    study = table.get("study")
    if study is None:
        raise ProblemValueError("study", f"missing; accepted: {', '.join(STUDIES)}")
    if not isinstance(study, str):
        raise ProblemTypeError("study", f"expected a string, one of {', '.join(STUDIES)}; got {study!r}")
    if study not in STUDIES:
        raise ProblemValueError("study", f"unknown study {study!r}; accepted: {', '.join(STUDIES)}")
    return build(STUDIES[study].problem, table)


def load_problem(path: str | Path, overrides: list[str] | tuple[str, ...] = ()):
    """Load a problem file (a path, or the name of a problem file, see :func:`problem_files`)
    with ``key.path=value`` overrides."""
    path = resolve_problem_file(path)
    table = apply_overrides(read_toml(path), list(overrides))
    return problem_from_table(with_file_folder(table, path))
