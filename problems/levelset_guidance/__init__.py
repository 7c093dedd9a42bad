"""Study: level-set cost-to-go follower guidance and its comparison with receding-horizon guidance
(§6.4.2, §6.5; Figs 6.3(c), 6.4(d–f), 6.5(d–f)).

``problem.py`` turns a problem file into the library's objects (the wake study's log xi cost
grid fast-marched into a cost-to-go, the feedback law, the sensing loop), ``validate.py`` holds
the verdicts, ``figures.py`` the report figures. The solver is :mod:`trajopt.solvers.levelset`
(``method="levelset"``); a comparison also flies the ``ipopt`` receding-horizon law.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from trajopt.problems.levelset_guidance.problem import LevelSetGuidance
from trajopt.problems.registry import Study
from trajopt.verdict import Validation

__all__ = ["LevelSetGuidance", "STUDY"]


def _validate(result: Any) -> Validation:
    """The study's verdict, :func:`trajopt.problems.levelset_guidance.validate.validate`.

    That module (and the closed loop it runs) is imported on the first call, so building a
    problem imports none of it.
    """
    from trajopt.problems.levelset_guidance.validate import validate as verdict

    return verdict(result)


def _figures(result: Any, out_dir: Path) -> list[tuple[str, Path]]:
    """The study's report figures, :func:`trajopt.problems.levelset_guidance.figures.figures`.

    That module (and matplotlib) is imported on the first call.
    """
    from trajopt.problems.levelset_guidance.figures import figures as draw

    return draw(result, out_dir)


STUDY = Study(name="levelset_guidance", problem=LevelSetGuidance, validate=_validate, figures=_figures,
              methods=("levelset",),
              summary="level-set cost-to-go guidance on the wake's xi with the grid filter in the loop, and its "
                      "seeded comparison with receding-horizon guidance (Figs 6.3(c), 6.4(d-f), 6.5(d-f))",
              objective="the cost-to-go J at the start (cost-to-go runs), the control effort of the closed loop (closed loops), or the median ratio of receding-horizon to level-set convergence time (comparisons, higher favours the level set); J and the effort are dimensionless (lower is better)")
