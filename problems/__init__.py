"""Declarative studies (frozen dataclasses) and the ready-made problem files beside them.

``load_problem("problems/rankine_circle_center.toml", overrides=["flow.r_max=40"])`` reads a
problem file, applies overrides and builds the study named by its ``study`` key.
"""

from __future__ import annotations

from pathlib import Path

from problems.spec import apply_overrides, build, read_toml
from trajopt.errors import ProblemValueError

__all__ = ["STUDIES", "load_problem", "problem_from_table", "problem_files", "PROBLEM_DIR"]

PROBLEM_DIR = Path(__file__).resolve().parent


#: study name -> "module:class" of its frozen problem dataclass
_STUDY_PATHS = {
    "formation_selection": "problems.formation_selection:FormationSelection",
    "adaptive_sampling": "problems.adaptive_sampling:AdaptiveSampling",
    "sensor_placement": "problems.sensor_placement:SensorPlacement",
}


def _studies() -> dict[str, type]:
    import importlib

    out = {}
    for name, path in _STUDY_PATHS.items():
        mod, cls = path.split(":")
        try:
            out[name] = getattr(importlib.import_module(mod), cls)
        except ModuleNotFoundError as exc:  # a study whose module is not present is not offered
            if exc.name != mod:
                raise
    return out


STUDIES = _studies()


def problem_from_table(table: dict):
    """Build the study named by ``table["study"]`` from a parsed problem table."""
    study = table.get("study")
    if study is None:
        raise ProblemValueError("study", f"missing; accepted: {', '.join(STUDIES)}")
    if study not in STUDIES:
        raise ProblemValueError("study", f"unknown study {study!r}; accepted: {', '.join(STUDIES)}")
    return build(STUDIES[study], table)


def problem_files() -> dict[str, Path]:
    """The ready-made problem files shipped with trajopt, by name."""
    return {p.stem: p for p in sorted(PROBLEM_DIR.glob("*.toml"))}


def load_problem(path: str | Path, overrides: list[str] | tuple[str, ...] = ()):
    """Load a problem file (a path, or the name of a shipped file) with ``key.path=value`` overrides."""
    p = Path(path)
    if not p.exists() and p.suffix == "" and str(path) in problem_files():
        p = problem_files()[str(path)]
    table = apply_overrides(read_toml(p), list(overrides))
    return problem_from_table(table)
