"""The study registry entry: what a study declares about itself, once.

Each study package under ``problems/`` defines ``STUDY = Study(...)``; ``trajopt.problems.STUDIES``
collects them, and ``load_problem``, ``trajopt run``, ``trajopt list``, the report writer and
the benchmarks read it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trajopt.verdict import Validation

__all__ = ["Study", "Figures", "Validator"]

#: ``validate(result) -> Validation``: closed loop with the estimator, and a verdict.
Validator = Callable[[Any], Validation]
#: ``figures(result, out_dir) -> [(caption, path), ...]``: draws on ``result.validation.traces``.
Figures = Callable[[Any, Path], list[tuple[str, Path]]]


@dataclass(frozen=True)
class Study:
    """A study's registry entry.

    Attributes
    ----------
    name : str
        The ``study`` key of its problem files.
    problem : type
        Its frozen problem dataclass (built from a problem file by :func:`trajopt.problems.spec.build`).
    validate : callable
        ``validate(result) -> trajopt.verdict.Validation``.
    figures : callable
        ``figures(result, out_dir) -> list[(caption, path)]``.
    methods : tuple of str
        The solver methods that apply (names in :data:`trajopt.solvers.METHODS`); the first is the default.
    summary : str
        One line for ``trajopt list``.
    objective : str
        What the run's ``objective`` number is, for a reader: its name, unit and sense
        (``"ξ of the chosen circle, dimensionless (lower is better)"``); empty when undeclared.
    """

    name: str
    problem: type
    validate: Validator
    figures: Figures
    methods: tuple[str, ...]
    summary: str = ""
    objective: str = ""
