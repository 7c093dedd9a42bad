"""A multi-modal artificial lateral line on a Joukowski foil: measurements and their information.

One module per job; every public name is re-exported here.

* :mod:`~trajopt.lateral_line.sensors` — measurement kinds (7.12)–(7.13) and their units, sensor
  tips, the sensitivities of candidate sensors' measurements to the flow parameters
  (:func:`flow_sensor_jacobians`, :func:`pressure_jacobians`) and one Gramian per candidate
  sensor or pressure pair (:func:`flow_sensor_information`, :func:`pressure_pair_information`,
  :func:`empirical_flow_sensor_information`), computed once so a configuration's Gramian is a
  sum (7.18).
* :mod:`~trajopt.lateral_line.model` — :class:`LateralLine`: flow sensors protruding ``length``
  cm along the outward surface normal and flush pressure sensors at polar angles (degrees)
  about the origin of (7.1); the measurement vector (7.14) and its information.
* :mod:`~trajopt.lateral_line.design` — :class:`SensorGroup`, :class:`DesignGramians`: that
  information in the form the subset solvers take; :class:`Angles`, the decision type.
* :mod:`~trajopt.lateral_line.tables` — :func:`uniform_flow_table`, :func:`half_chi2_table`,
  :func:`one_shot_kl`: one-shot likelihoods of candidate configurations on a ``(U, α)`` grid
  (7.22)–(7.23), compiled.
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

from trajopt.lateral_line import design, model, sensors, tables  # noqa: E402  (the modules, for __all__)

__all__ = [*sensors.__all__, *model.__all__, *design.__all__, *tables.__all__]
