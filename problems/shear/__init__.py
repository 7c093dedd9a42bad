"""Study: altitude-induced speed regulation in shear flow (Chapter 4; Figs 4.3–4.6)."""

from trajopt.problems.registry import Study
from trajopt.problems.shear.figures import figures
from trajopt.problems.shear.problem import ShearStudy
from trajopt.problems.shear.validate import validate

__all__ = ["ShearStudy", "STUDY"]

STUDY = Study(name="shear_speed_regulation", problem=ShearStudy, validate=validate, figures=figures,
              methods=("simulate", "grid"),
              summary="speed regulation by altitude in shear flow: feasibility, parallel, splay, estimated (Figs 4.3-4.6)")
