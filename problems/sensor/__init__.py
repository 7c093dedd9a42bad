"""Study: observability-based placement of flow and pressure sensors on a foil (Chapter 7).

* :mod:`trajopt.problems.sensor.problem` — the frozen, self-validating problem dataclasses;
* :mod:`trajopt.problems.sensor.analysis` — one-shot posteriors, modality maps, envelope optima, the
  §7.3.2 heuristic and the random-configuration Monte Carlo;
* :mod:`trajopt.problems.sensor.validate` — recomputation, certificate, posterior and rheotaxis checks;
* :mod:`trajopt.problems.sensor.figures` — the report figures (Figs 7.3–7.9), from the validation.
"""

from trajopt.problems.registry import Study
from trajopt.problems.sensor.figures import figures
from trajopt.problems.sensor.problem import SensorPlacement
from trajopt.problems.sensor.validate import validate

__all__ = ["SensorPlacement", "STUDY"]

STUDY = Study(name="sensor_placement", problem=SensorPlacement, validate=validate, figures=figures,
              methods=("grid", "convex", "greedy", "milp"),
              summary="where flow and pressure sensors on a foil make the flow most observable (Figs 7.3-7.9)")
