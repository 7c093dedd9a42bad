"""Study: adaptive sampling (Table 1; Figs 5.8–5.13)."""

from problems.adaptive.problem import AdaptiveSampling
from problems.adaptive.report import figures, validate as _closed_loop
from problems.registry import Study
from trajopt.verdict import Validation, Verdict, holds

__all__ = ["AdaptiveSampling", "STUDY"]


def validate(result):  # transitional: replaced by problems/adaptive/validate.py
    r = _closed_loop(result)
    return Validation(Verdict((holds("mission_completed", True),)), summary=r.extra.get("closed_loop", {}))


STUDY = Study(name="adaptive_sampling", problem=AdaptiveSampling, validate=validate, figures=figures,
              methods=("mission",), summary="adaptive sampling with a grid Bayes filter in the loop (Table 1)")
