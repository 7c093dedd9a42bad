"""Study: the artificial lateral line validated in closed loop (Chapter 7.4, Figs 7.9–7.10).

* :mod:`trajopt.problems.lateral_line_loop.problem` — the frozen, self-validating problem dataclasses;
* :mod:`trajopt.problems.lateral_line_loop.scenarios` — the filter's tables, the truth with model error,
  and the runs from every initial condition;
* :mod:`trajopt.problems.lateral_line_loop.validate` — the verdict (ultimate bound from the filter's own
  error, steady-state error, estimate error);
* :mod:`trajopt.problems.lateral_line_loop.figures` — the report figures, from the validation traces.
"""

from trajopt.problems.lateral_line_loop.figures import figures
from trajopt.problems.lateral_line_loop.problem import LateralLineLoop
from trajopt.problems.lateral_line_loop.validate import validate
from trajopt.problems.registry import Study

__all__ = ["LateralLineLoop", "STUDY"]

STUDY = Study(name="lateral_line_closed_loop", problem=LateralLineLoop, validate=validate, figures=figures,
              methods=("simulate", "grid"),
              summary="rheotaxis and station-holding closed through the lateral line's grid Bayes filter; one vortex's observability map (Figs 7.9-7.11)")
