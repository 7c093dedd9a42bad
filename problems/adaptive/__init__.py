"""Study: adaptive sampling (Table 1; Figs 5.8–5.13).

``problem.py`` turns a problem file into the library's :class:`trajopt.adaptive.mission.Mission`,
``validate.py`` holds the verdict on a mission or a Monte Carlo, ``summary.py`` the tables and
statistics both draw on, and ``figures.py`` the report figures.
"""

from trajopt.problems.adaptive.figures import figures
from trajopt.problems.adaptive.problem import AdaptiveSampling
from trajopt.problems.adaptive.validate import validate
from trajopt.problems.registry import Study

__all__ = ["AdaptiveSampling", "STUDY"]

STUDY = Study(name="adaptive_sampling", problem=AdaptiveSampling, validate=validate, figures=figures,
              methods=("mission",), summary="adaptive sampling with a grid Bayes filter in the loop (Table 1)")
