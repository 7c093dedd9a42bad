"""The studies, one package each, and the ready-made problem files beside them.

``STUDIES`` is the one registry: each study package declares ``STUDY`` (name, problem class,
validation, figures, the methods that apply), and ``load_problem``, ``trajopt run``,
``trajopt list``, the report writer and the benchmarks read it.

``load_problem("problems/rankine_circle_center.toml", overrides=["flow.r_max=40"])`` reads a
problem file, applies overrides and builds the study named by its ``study`` key. A study's
package is imported when its entry is first read (``STUDY_PACKAGES`` names them), so one
study's command does not pay for the others.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from importlib import import_module
from pathlib import Path

from trajopt.problems.files import PROBLEM_DIR, problem_files, resolve_problem_file
from trajopt.problems.registry import Study
from trajopt.problems.spec import apply_overrides, build, read_toml, with_file_folder
from trajopt.errors import ProblemTypeError, ProblemValueError

__all__ = ["STUDIES", "STUDY_PACKAGES", "Study", "study_of", "load_problem", "problem_from_table", "problem_files", "resolve_problem_file", "PROBLEM_DIR"]

#: study name -> the package that declares it (``STUDY``), in the order ``trajopt list`` prints
STUDY_PACKAGES: dict[str, str] = {
    "formation_selection": "trajopt.problems.formation",
    "adaptive_sampling": "trajopt.problems.adaptive",
    "sensor_placement": "trajopt.problems.sensor",
    "wake_observability": "trajopt.problems.wake_observability",
    "wake_guidance": "trajopt.problems.wake_guidance",
    "lateral_line_closed_loop": "trajopt.problems.lateral_line_loop",
    "shear_speed_regulation": "trajopt.problems.shear",
    "levelset_guidance": "trajopt.problems.levelset_guidance",
}


class _Registry(Mapping):
    """The studies by name; a study's package is imported when its entry is first read, so a
    command that runs one study (or refuses its file) does not import the others."""

    def __getitem__(self, name: str) -> Study:
        package = STUDY_PACKAGES[name]  # KeyError for an unknown study, as a dict gives
        return import_module(package).STUDY

    def __iter__(self) -> Iterator[str]:
        return iter(STUDY_PACKAGES)

    def __len__(self) -> int:
        return len(STUDY_PACKAGES)

    def __contains__(self, name: object) -> bool:
        return name in STUDY_PACKAGES

    def __repr__(self) -> str:
        return f"<trajopt studies: {', '.join(STUDY_PACKAGES)}>"


#: study name -> its registry entry (each study's package imported on first use)
STUDIES: Mapping[str, Study] = _Registry()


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
