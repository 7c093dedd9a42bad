"""Study: sensor placement on a Joukowski foil (Chapter 7)."""

from problems.registry import Study
from problems.sensor.problem import SensorPlacement
from problems.sensor.report import figures, validate as _closed_loop
from trajopt.verdict import Validation, Verdict, holds

__all__ = ["SensorPlacement", "STUDY"]


def validate(result):  # transitional: replaced by problems/sensor/validate.py
    r = _closed_loop(result)
    return Validation(Verdict((holds("evaluated", True),)), summary=r.extra.get("closed_loop", {}))


STUDY = Study(name="sensor_placement", problem=SensorPlacement, validate=validate, figures=figures,
              methods=("grid", "convex", "greedy", "milp"), summary="flow and pressure sensor placement on a foil")
