"""Study: observability of the leader's wake from the follower's pressure sensors (§6.1–6.2; Fig 6.2).

``problem.py`` holds the frozen problem (the :class:`trajopt.solvers.protocols.GridProblem` over leader
positions) and the model and Gramian settings the guidance study shares, ``validate.py`` the
verdict, ``figures.py`` the report figures.
"""

from trajopt.problems.registry import Study
from trajopt.problems.wake_observability.figures import figures
from trajopt.problems.wake_observability.problem import Observability, WakeModel, WakeObservability
from trajopt.problems.wake_observability.validate import validate

__all__ = ["WakeObservability", "WakeModel", "Observability", "STUDY"]

STUDY = Study(name="wake_observability", problem=WakeObservability, validate=validate, figures=figures,
              methods=("grid", "parallel"),
              summary="how observable the leader's wake is from the follower's pressure sensors (Fig 6.2)")
