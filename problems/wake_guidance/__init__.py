"""Study: observability-weighted follower guidance by IPOPT through CasADi (§6.4.1, §6.5; Figs 6.3–6.5).

``problem.py`` turns a problem file into the library's objects (the log xi cost map, the horizon
options, the sensing loop of truth, sensors and grid filter), ``validate.py`` holds the verdict
on a plan run or a closed loop, ``figures.py`` the report figures. The solver is
:mod:`trajopt.solvers.guidance` (``method="ipopt"``).
"""

from trajopt.problems.registry import Study
from trajopt.problems.wake_guidance.figures import figures
from trajopt.problems.wake_guidance.problem import WakeGuidance
from trajopt.problems.wake_guidance.validate import validate

__all__ = ["WakeGuidance", "STUDY"]

STUDY = Study(name="wake_guidance", problem=WakeGuidance, validate=validate, figures=figures, methods=("ipopt",),
              summary="receding-horizon follower guidance on the wake's log xi with the grid filter in the loop "
                      "(Figs 6.3-6.5)")
