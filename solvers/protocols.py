"""What each family of back-ends needs from a problem, declared as protocols.

Solvers work on these and never import a concrete study. ``solve`` picks the back-end whose
protocol the problem satisfies (:data:`trajopt.solvers.METHODS`).

* :class:`GridProblem` — a decision grid and a vectorised evaluation (``grid``, ``parallel``,
  ``ipopt``);
* :class:`SubsetProblem` — design Gramians of candidate sensors (``grid`` as exhaustive
  enumeration, ``convex``, ``greedy``, ``milp``);
* :class:`MissionProblem` — an adaptive mission or a Monte Carlo of missions (``mission``);
* :class:`GuidanceProblem` — observability-weighted guidance on a cost map: open-loop horizon
  plans, or the receding-horizon law flown in closed loop with an estimator (``ipopt``);
* :class:`ScenarioProblem` — a closed-loop scenario flown as specified (``simulate``);
* :class:`LevelSetProblem` — guidance down a fast-marched cost-to-go (``levelset``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["GridProblem", "SubsetProblem", "MissionProblem", "GuidanceProblem", "ScenarioProblem", "ScenarioOutcome",
           "LevelSetProblem"]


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

    ``mission()`` returns the built mission (:class:`trajopt.adaptive.mission.Mission`), ``seeds()`` the
    seeds of the missions to fly (one for a single mission).
    """

    study: str

    def mission(self) -> Any: ...

    def seeds(self) -> list[int]: ...


@runtime_checkable
class GuidanceProblem(Protocol):
    """Guidance of a vehicle to a target on a cost map by the horizon NLP (2.6)/(6.14).

    ``run_kind`` is ``"plan"`` (one open-loop plan per weight of ``kappas()``, from the start to
    the target) or ``"closed_loop"`` (the receding-horizon law with ``kappas()[0]``, flown for
    ``t_final`` s with re-planning every ``t_execute`` s on the estimates of ``closed_loop()``).

    * ``cost_map()`` — the running cost (:class:`trajopt.guidance.CostMap`; its B-spline is
      fitted once);
    * ``horizon_options()`` — :class:`trajopt.guidance.HorizonOptions`;
    * ``endpoints()`` — ``(start, target)``, arrays of shape (2,);
    * ``exact_cost(points)`` — the running cost by the exact model at points (M, 2), for the
      interpolation error of the cost map along a path;
    * ``closed_loop()`` — a fresh sensing loop (truth, sensors, estimator;
      :class:`trajopt.guidance.closed_loop.SensingLoop`).
    """

    study: str

    @property
    def run_kind(self) -> str: ...

    @property
    def t_final(self) -> float: ...

    @property
    def t_execute(self) -> float: ...

    def cost_map(self) -> Any: ...

    def horizon_options(self) -> Any: ...

    def endpoints(self) -> tuple[np.ndarray, np.ndarray]: ...

    def kappas(self) -> tuple[float, ...]: ...

    def exact_cost(self, points: np.ndarray) -> np.ndarray: ...

    def closed_loop(self) -> Any: ...


@dataclass(frozen=True)
class ScenarioOutcome:
    """What a scenario run returns (``ScenarioProblem.simulate()``).

    Attributes
    ----------
    x : dict
        The controlled quantities at the end of the run, by name (e.g. ``final_state``).
    objective : float
        The run's figure of merit where it has one (e.g. the steady-state error), else NaN.
    message : str
        One line for the console.
    extra : dict
        JSON-ready summaries written to ``result.json`` (``final_estimate``, ``truth``,
        ``settling_time``, ...).
    details : object
        Traces for the validation and the figures (not written to JSON).
    """

    x: dict
    objective: float = float("nan")
    message: str = "scenario flown"
    extra: dict = field(default_factory=dict)
    details: Any = None


@runtime_checkable
class ScenarioProblem(Protocol):
    """A closed-loop scenario flown as specified, with no design variable to choose (``simulate``).

    ``simulate()`` runs the scenario (truth, sensors, estimator, feedback law) for every seed of
    the problem and returns a :class:`ScenarioOutcome`; the study's validation
    then holds the run to its verdict (convergence, bounds, estimate error).
    """

    study: str

    def simulate(self) -> Any: ...


@runtime_checkable
class LevelSetProblem(Protocol):
    """Guidance down a cost-to-go fast-marched once (2.7), by the feedback law (2.8)/(6.15).

    ``run_kind`` is ``"cost_to_go"`` (the field and the path followed down it from the start),
    ``"closed_loop"`` (the law flown on ``closed_loop()``'s estimates for ``t_final`` s) or
    ``"comparison"`` (the law and the receding-horizon law over ``seeds()``).

    * ``cost_to_go()`` — the field (:class:`trajopt.levelset.CostToGo`);
    * ``feedback()`` — the law on it (:class:`trajopt.levelset.LevelSetFeedback`);
    * ``endpoints()`` — ``(start, target)``, arrays of shape (2,);
    * ``closed_loop()`` — a fresh sensing loop;
    * ``receding_problem()`` — a :class:`GuidanceProblem` closed loop of the same settings;
    * ``seeded(seed)`` — the closed-loop problem of one comparison seed;
    * ``log_xi()``, ``high_log_xi()`` — the cost table and the level counted as poorly observed.
    """

    study: str

    @property
    def run_kind(self) -> str: ...

    @property
    def t_final(self) -> float: ...

    def cost_to_go(self) -> Any: ...

    def feedback(self) -> Any: ...

    def endpoints(self) -> tuple[np.ndarray, np.ndarray]: ...

    def closed_loop(self) -> Any: ...

    def receding_problem(self) -> Any: ...

    def seeded(self, seed: int) -> Any: ...

    def seeds(self) -> list[int]: ...

    def log_xi(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def high_log_xi(self) -> float: ...
