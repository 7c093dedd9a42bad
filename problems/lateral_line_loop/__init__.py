"""Study: the artificial lateral line validated in closed loop (Chapter 7.4, Figs 7.9–7.10).

* :mod:`trajopt.problems.lateral_line_loop.problem` — the frozen, self-validating problem dataclasses;
* :mod:`trajopt.problems.lateral_line_loop.scenarios` — the filter's tables, the truth with model error,
  and the runs from every initial condition;
* :mod:`trajopt.problems.lateral_line_loop.validate` — the verdict (ultimate bound from the filter's own
  error, steady-state error, estimate error);
* :mod:`trajopt.problems.lateral_line_loop.figures` — the report figures, from the validation traces.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from trajopt.problems.lateral_line_loop.problem import LateralLineLoop
from trajopt.problems.registry import Study
from trajopt.verdict import Validation

__all__ = ["LateralLineLoop", "STUDY"]


def _validate(result: Any) -> Validation:
    """The study's verdict, :func:`trajopt.problems.lateral_line_loop.validate.validate`.

    That module (and the closed loop it runs) is imported on the first call, so building a
    problem imports none of it.
    """
    from trajopt.problems.lateral_line_loop.validate import validate as verdict

    return verdict(result)


def _figures(result: Any, out_dir: Path) -> list[tuple[str, Path]]:
    """The study's report figures, :func:`trajopt.problems.lateral_line_loop.figures.figures`.

    That module (and matplotlib) is imported on the first call.
    """
    from trajopt.problems.lateral_line_loop.figures import figures as draw

    return draw(result, out_dir)


STUDY = Study(name="lateral_line_closed_loop", problem=LateralLineLoop, validate=_validate, figures=_figures,
              methods=("simulate", "grid"),
              summary="rheotaxis and station-holding closed through the lateral line's grid Bayes filter; one vortex's observability map (Figs 7.9-7.11)",
              objective="the nominal run's steady-state error of the controlled coordinate (deg or cm); for the calibration, the worst relative gain error; for the map, ξ of the best vortex position (lower is better)")
