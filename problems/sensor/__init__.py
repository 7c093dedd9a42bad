"""Study: observability-based placement of flow and pressure sensors on a foil (Chapter 7).

* :mod:`trajopt.problems.sensor.problem` — the frozen, self-validating problem dataclasses;
* :mod:`trajopt.problems.sensor.analysis` — one-shot posteriors, modality maps, envelope optima, the
  §7.3.2 heuristic and the random-configuration Monte Carlo;
* :mod:`trajopt.problems.sensor.validate` — recomputation, certificate, posterior and rheotaxis checks;
* :mod:`trajopt.problems.sensor.figures` — the report figures (Figs 7.3–7.9), from the validation.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from trajopt.problems.registry import Study
from trajopt.verdict import Validation
from trajopt.problems.sensor.problem import SensorPlacement

__all__ = ["SensorPlacement", "STUDY"]


def _validate(result: Any) -> Validation:
    """The study's verdict, :func:`trajopt.problems.sensor.validate.validate`.

    That module (and the closed loop it runs) is imported on the first call, so building a
    problem imports none of it.
    """
    from trajopt.problems.sensor.validate import validate as verdict

    return verdict(result)


def _figures(result: Any, out_dir: Path) -> list[tuple[str, Path]]:
    """The study's report figures, :func:`trajopt.problems.sensor.figures.figures`.

    That module (and matplotlib) is imported on the first call.
    """
    from trajopt.problems.sensor.figures import figures as draw

    return draw(result, out_dir)


STUDY = Study(name="sensor_placement", problem=SensorPlacement, validate=_validate, figures=_figures,
              methods=("grid", "convex", "greedy", "milp"),
              summary="where flow and pressure sensors on a foil make the flow most observable (Figs 7.3-7.9)",
              objective="the metric named by objective.metric for the chosen sensor layout (for ξ, the unobservability index: dimensionless, lower is better)")
