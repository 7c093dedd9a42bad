"""Study: formation-parameter selection by observability (Chapter 5, §5.2; Figs 5.4, 5.6)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from trajopt.problems.formation.problem import FormationSelection, pattern_subset
from trajopt.problems.registry import Study
from trajopt.verdict import Validation

__all__ = ["FormationSelection", "pattern_subset", "STUDY"]


def _validate(result: Any) -> Validation:
    """The study's verdict, :func:`trajopt.problems.formation.validate.validate`.

    That module (and the closed loop it runs) is imported on the first call, so building a
    problem imports none of it.
    """
    from trajopt.problems.formation.validate import validate as verdict

    return verdict(result)


def _figures(result: Any, out_dir: Path) -> list[tuple[str, Path]]:
    """The study's report figures, :func:`trajopt.problems.formation.figures.figures`.

    That module (and matplotlib) is imported on the first call.
    """
    from trajopt.problems.formation.figures import figures as draw

    return draw(result, out_dir)


STUDY = Study(name="formation_selection", problem=FormationSelection, validate=_validate, figures=_figures,
              methods=("grid", "parallel", "ipopt"),
              summary="which circle or spirograph makes the flow most observable (Figs 5.4, 5.6); any flow, your own included",
              objective="the metric named by observability.metric for the chosen formation (by default ξ, the unobservability index: dimensionless, lower is better)")
