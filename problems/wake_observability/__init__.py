"""Study: observability of the leader's wake from the follower's pressure sensors (§6.1–6.2; Fig 6.2).

``problem.py`` holds the frozen problem (the :class:`trajopt.solvers.protocols.GridProblem` over leader
positions) and the model and Gramian settings the guidance study shares, ``validate.py`` the
verdict, ``figures.py`` the report figures.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from trajopt.problems.registry import Study
from trajopt.verdict import Validation
from trajopt.problems.wake_observability.problem import Observability, WakeModel, WakeObservability

__all__ = ["WakeObservability", "WakeModel", "Observability", "STUDY"]


def _validate(result: Any) -> Validation:
    """The study's verdict, :func:`trajopt.problems.wake_observability.validate.validate`.

    That module (and the closed loop it runs) is imported on the first call, so building a
    problem imports none of it.
    """
    from trajopt.problems.wake_observability.validate import validate as verdict

    return verdict(result)


def _figures(result: Any, out_dir: Path) -> list[tuple[str, Path]]:
    """The study's report figures, :func:`trajopt.problems.wake_observability.figures.figures`.

    That module (and matplotlib) is imported on the first call.
    """
    from trajopt.problems.wake_observability.figures import figures as draw

    return draw(result, out_dir)


STUDY = Study(name="wake_observability", problem=WakeObservability, validate=_validate, figures=_figures,
              methods=("grid", "parallel"),
              summary="how observable the leader's wake is from the follower's pressure sensors (Fig 6.2)",
              objective="ξ, the unobservability index, at the best leader position, dimensionless (lower is better)")
