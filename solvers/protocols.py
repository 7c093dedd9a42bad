"""What each family of back-ends needs from a problem, declared as protocols.

Solvers work on these and never import a concrete study. ``solve`` picks the back-end whose
protocol the problem satisfies (:data:`solvers.METHODS`).

* :class:`GridProblem` — a decision grid and a vectorised evaluation (``grid``, ``parallel``,
  ``ipopt``);
* :class:`SubsetProblem` — design Gramians of candidate sensors (``grid`` as exhaustive
  enumeration, ``convex``, ``greedy``, ``milp``);
* :class:`MissionProblem` — an adaptive mission or a Monte Carlo of missions (``mission``).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["GridProblem", "SubsetProblem", "MissionProblem"]


@runtime_checkable
class GridProblem(Protocol):
    """A problem searched over a grid of decisions.

    ``decision_grid()`` maps each decision name to its grid values; ``evaluate(points)`` takes
    flattened candidate arrays of equal length ``M`` by name and returns every metric by name
    (arrays of shape ``(M,)``) and an integer status per candidate (0 = valid simulation).
    ``objective_metric`` names the metric optimised, ``sense`` is ``"min"`` or ``"max"``.
    """

    study: str

    @property
    def objective_metric(self) -> str: ...

    @property
    def sense(self) -> str: ...

    def decision_grid(self) -> dict[str, np.ndarray]: ...

    def evaluate(self, points: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], np.ndarray]: ...


@runtime_checkable
class SubsetProblem(Protocol):
    """A sensor subset-selection problem: ``design()`` returns the design Gramians
    (:class:`trajopt.lateral_line.DesignGramians`); ``metric_names`` the metrics a map of
    single-sensor candidates reports."""

    study: str

    @property
    def metric_names(self) -> tuple[str, ...]: ...

    def design(self) -> Any: ...


@runtime_checkable
class MissionProblem(Protocol):
    """An adaptive-sampling mission (Table 1), or a seeded Monte Carlo of missions.

    ``mission()`` returns the built mission (:class:`trajopt.adaptive.Mission`), ``seeds()`` the
    seeds of the missions to fly (one for a single mission).
    """

    study: str

    def mission(self) -> Any: ...

    def seeds(self) -> list[int]: ...
