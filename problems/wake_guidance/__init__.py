"""Study: observability-weighted follower guidance by IPOPT through CasADi (§6.4.1, §6.5; Figs 6.3–6.5).

``problem.py`` turns a problem file into the library's objects (the log xi cost map, the horizon
options, the sensing loop of truth, sensors and grid filter), ``validate.py`` holds the verdict
on a plan run or a closed loop, ``figures.py`` the report figures. The solver is
:mod:`trajopt.solvers.guidance` (``method="ipopt"``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from trajopt.problems.registry import Study
from trajopt.verdict import Validation
from trajopt.problems.wake_guidance.problem import WakeGuidance

__all__ = ["WakeGuidance", "STUDY"]


def _validate(result: Any) -> Validation:
    """The study's verdict, :func:`trajopt.problems.wake_guidance.validate.validate`.

    That module (and the closed loop it runs) is imported on the first call, so building a
    problem imports none of it.
    """
    from trajopt.problems.wake_guidance.validate import validate as verdict

    return verdict(result)


def _figures(result: Any, out_dir: Path) -> list[tuple[str, Path]]:
    """The study's report figures, :func:`trajopt.problems.wake_guidance.figures.figures`.

    That module (and matplotlib) is imported on the first call.
    """
    from trajopt.problems.wake_guidance.figures import figures as draw

    return draw(result, out_dir)


STUDY = Study(name="wake_guidance", problem=WakeGuidance, validate=_validate, figures=_figures, methods=("ipopt",),
              summary="receding-horizon follower guidance on the wake's log xi with the grid filter in the loop "
                      "(Figs 6.3-6.5)",
              objective="the guidance cost J of (2.6): the last plan's (plan runs) or the one realised along the closed loop, dimensionless (lower is better)")
