"""Study: adaptive sampling (Table 1; Figs 5.8–5.13).

``problem.py`` turns a problem file into the library's :class:`trajopt.adaptive.mission.Mission`,
``validate.py`` holds the verdict on a mission or a Monte Carlo, ``summary.py`` the tables and
statistics both draw on, and ``figures.py`` the report figures.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from trajopt.problems.adaptive.problem import AdaptiveSampling
from trajopt.problems.registry import Study
from trajopt.verdict import Validation

__all__ = ["AdaptiveSampling", "STUDY"]


def _validate(result: Any) -> Validation:
    """The study's verdict, :func:`trajopt.problems.adaptive.validate.validate`.

    That module (and the closed loop it runs) is imported on the first call, so building a
    problem imports none of it.
    """
    from trajopt.problems.adaptive.validate import validate as verdict

    return verdict(result)


def _figures(result: Any, out_dir: Path) -> list[tuple[str, Path]]:
    """The study's report figures, :func:`trajopt.problems.adaptive.figures.figures`.

    That module (and matplotlib) is imported on the first call.
    """
    from trajopt.problems.adaptive.figures import figures as draw

    return draw(result, out_dir)


STUDY = Study(name="adaptive_sampling", problem=AdaptiveSampling, validate=_validate, figures=_figures,
              methods=("mission",), summary="adaptive sampling with a grid Bayes filter in the loop (Table 1)",
              objective="ξ of the formation chosen at the mission's last iteration, dimensionless (lower is better); a Monte Carlo has none of its own")
