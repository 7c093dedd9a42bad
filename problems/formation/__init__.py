"""Study: formation-parameter selection by observability (Chapter 5, §5.2; Figs 5.4, 5.6)."""

from trajopt.problems.formation.figures import figures
from trajopt.problems.formation.problem import FormationSelection, pattern_subset
from trajopt.problems.formation.validate import validate
from trajopt.problems.registry import Study

__all__ = ["FormationSelection", "pattern_subset", "STUDY"]

STUDY = Study(name="formation_selection", problem=FormationSelection, validate=validate, figures=figures,
              methods=("grid", "parallel", "ipopt"),
              summary="which circle or spirograph makes the flow most observable (Figs 5.4, 5.6)")
