"""Study: altitude-induced speed regulation in shear flow (Chapter 4; Figs 4.3–4.6)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from trajopt.problems.registry import Study
from trajopt.verdict import Validation
from trajopt.problems.shear.problem import ShearStudy

__all__ = ["ShearStudy", "STUDY"]


def _validate(result: Any) -> Validation:
    """The study's verdict, :func:`trajopt.problems.shear.validate.validate`.

    That module (and the closed loop it runs) is imported on the first call, so building a
    problem imports none of it.
    """
    from trajopt.problems.shear.validate import validate as verdict

    return verdict(result)


def _figures(result: Any, out_dir: Path) -> list[tuple[str, Path]]:
    """The study's report figures, :func:`trajopt.problems.shear.figures.figures`.

    That module (and matplotlib) is imported on the first call.
    """
    from trajopt.problems.shear.figures import figures as draw

    return draw(result, out_dir)


STUDY = Study(name="shear_speed_regulation", problem=ShearStudy, validate=_validate, figures=_figures,
              methods=("simulate", "grid"),
              summary="speed regulation by altitude in shear flow: feasibility, parallel, splay, estimated (Figs 4.3-4.6)",
              objective="the largest final horizontal-speed error of the closed loop (m/s, lower is better); for a feasibility map, its objective metric")
