"""A multi-modal artificial lateral line on a Joukowski foil: measurements and their information.

The package has one module per job:

* :mod:`~trajopt.lateral_line.sensors` — measurement kinds, Jacobians and per-sensor information;
* :mod:`~trajopt.lateral_line.model` — :class:`LateralLine`;
* :mod:`~trajopt.lateral_line.design` — :class:`SensorGroup`, :class:`DesignGramians`, :class:`Angles`;
* :mod:`~trajopt.lateral_line.tables` — measurement tables and the compiled one-shot KL divergence.

In more detail:

* :class:`LateralLine` — flow sensors protruding ``length`` cm along the outward surface
  normal and pressure sensors flush with the surface, at polar angles (degrees) about the
  origin of (7.1); the measurement vector (7.14) and its parameter Jacobian.
* :func:`flow_sensor_jacobians`, :func:`pressure_jacobians` — sensitivities of candidate
  sensors' measurements to the flow parameters, batched over operating points.
* :func:`flow_sensor_information`, :func:`pressure_pair_information`,
  :func:`empirical_flow_sensor_information` — one Gramian per candidate sensor (and per
  candidate pressure pair), computed once, so a configuration's Gramian is a sum (7.18).
* :class:`SensorGroup`, :class:`DesignGramians` — that information in the form the subset
  solvers take (``solvers.subset``, ``solvers.greedy``, ``solvers.convex``, ``solvers.milp``).
* :class:`Angles` — a tuple of polar angles in degrees (the decision of a placement).
* :func:`uniform_flow_table`, :func:`half_chi2_table`, :func:`one_shot_kl` — one-shot
  likelihoods of candidate configurations on a ``(U, α)`` grid (7.22)–(7.23).

Measurement kinds, units and parameterisations: :mod:`trajopt.lateral_line.sensors`.
"""

from trajopt.lateral_line.design import AGGREGATES, Angles, DesignGramians, SensorGroup
from trajopt.lateral_line.model import LateralLine
from trajopt.lateral_line.sensors import (
    KPA_PER_PA,
    MEASUREMENTS,
    PARAMETERISATIONS,
    empirical_flow_sensor_information,
    flow_sensor_information,
    flow_sensor_jacobians,
    pair_indices,
    pressure_jacobians,
    pressure_pair_information,
    sensor_tips,
    surface_pressure,
)
from trajopt.lateral_line.tables import half_chi2_table, one_shot_kl, uniform_flow_table

__all__ = [
    "MEASUREMENTS",
    "PARAMETERISATIONS",
    "KPA_PER_PA",
    "Angles",
    "LateralLine",
    "sensor_tips",
    "surface_pressure",
    "flow_sensor_jacobians",
    "pressure_jacobians",
    "flow_sensor_information",
    "pressure_pair_information",
    "empirical_flow_sensor_information",
    "pair_indices",
    "SensorGroup",
    "DesignGramians",
    "AGGREGATES",
    "uniform_flow_table",
    "half_chi2_table",
    "one_shot_kl",
]
