"""Study: observability-based placement of flow and pressure sensors on a foil (Chapter 7).

* :mod:`problems.sensor.problem` — the frozen, self-validating problem dataclasses;
* :mod:`problems.sensor.analysis` — one-shot posteriors, modality maps, envelope optima, the
  §7.3.2 heuristic and the random-configuration Monte Carlo;
* :mod:`problems.sensor.validate` — recomputation, certificate, posterior and rheotaxis checks;
* :mod:`problems.sensor.figures` — the report figures (Figs 7.3–7.9), from the validation.
"""

from problems.registry import Study
from problems.sensor.figures import figures
from problems.sensor.problem import SensorPlacement
from problems.sensor.validate import validate

__all__ = ["SensorPlacement", "STUDY"]

STUDY = Study(name="sensor_placement", problem=SensorPlacement, validate=validate, figures=figures,
              methods=("grid", "convex", "greedy", "milp"),
              summary="where flow and pressure sensors on a foil make the flow most observable (Figs 7.3-7.9)")
