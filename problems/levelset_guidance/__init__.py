"""Study: level-set cost-to-go follower guidance and its comparison with receding-horizon guidance
(§6.4.2, §6.5; Figs 6.3(c), 6.4(d–f), 6.5(d–f)).

``problem.py`` turns a problem file into the library's objects (the wake study's log xi cost
grid fast-marched into a cost-to-go, the feedback law, the sensing loop), ``validate.py`` holds
the verdicts, ``figures.py`` the report figures. The solver is :mod:`trajopt.solvers.levelset`
(``method="levelset"``); a comparison also flies the ``ipopt`` receding-horizon law.
"""

from trajopt.problems.levelset_guidance.figures import figures
from trajopt.problems.levelset_guidance.problem import LevelSetGuidance
from trajopt.problems.levelset_guidance.validate import validate
from trajopt.problems.registry import Study

__all__ = ["LevelSetGuidance", "STUDY"]

STUDY = Study(name="levelset_guidance", problem=LevelSetGuidance, validate=validate, figures=figures,
              methods=("levelset",),
              summary="level-set cost-to-go guidance on the wake's xi with the grid filter in the loop, and its "
                      "seeded comparison with receding-horizon guidance (Figs 6.3(c), 6.4(d-f), 6.5(d-f))")
