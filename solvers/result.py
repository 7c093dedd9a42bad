"""The one Result type every solver returns, and its status enum."""

from __future__ import annotations

import json
import math
import dataclasses
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from trajopt.errors import SolverFailure
from trajopt.verdict import Validation

__all__ = ["Status", "Result", "RESERVED_KEYS"]

#: keys of ``result.json`` that ``Result.extra`` may not use
RESERVED_KEYS = ("study", "status", "message", "x", "objective", "stats", "validation")


class Status(str, Enum):
    """Outcome of a solve."""

    OPTIMAL = "optimal"
    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"
    ITERATION_LIMIT = "iteration_limit"
    TIME_LIMIT = "time_limit"
    SOLVER_ERROR = "solver_error"
    INVALID_PROBLEM = "invalid_problem"
    VALIDATION_FAILED = "validation_failed"

    @property
    def success(self) -> bool:
        return self in (Status.OPTIMAL, Status.FEASIBLE)


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating, float)):
        f = float(v)
        if math.isnan(f):
            return None
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return f
    if isinstance(v, (np.bool_,)):
        return bool(v)
    if isinstance(v, complex):
        return {"re": v.real, "im": v.imag}
    if isinstance(v, Enum):
        return v.value
    return v


@dataclass(frozen=True)
class Result:
    """Outcome of ``trajopt.solvers.solve``.

    Attributes
    ----------
    status : Status
    message : str
        Human-readable account of the status (the back-end's own words where it had any).
    x : dict
        The decision, by variable name.
    objective : float
        Objective value at ``x`` (NaN when there is no ``x``).
    stats : dict
        Iterations, wall time, evaluations, the back-end's own status, ...
    map : xarray.Dataset or None
        Objective/metric map over the decision grid, where one was computed.
    problem : object
        The problem solved.
    extra : dict
        Study-specific results (validation summary, iteration lists, estimates), written to
        result.json.
    details : object
        Full study-specific output for figures and further analysis (not written to JSON).
    validation : trajopt.verdict.Validation or None
        The closed-loop validation and its verdict, once :meth:`with_validation` attached it.
    """

    status: Status
    message: str
    x: dict = field(default_factory=dict)
    objective: float = float("nan")
    stats: dict = field(default_factory=dict)
    map: Any = None
    problem: Any = None
    extra: dict = field(default_factory=dict)
    details: Any = field(default=None, repr=False, compare=False)
    validation: Validation | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        clash = sorted(set(self.extra) & set(RESERVED_KEYS))
        if clash:
            raise ValueError(f"Result.extra may not use the reserved key(s) {', '.join(clash)}")

    def with_validation(self, validation: Validation) -> "Result":
        """Attach a study's validation; a failed verdict turns the status into ``validation_failed``.

        The solver's own status and message are kept in ``stats["solver_status"]`` and
        ``stats["solver_message"]``.
        """
        if validation.passed:
            return dataclasses.replace(self, validation=validation)
        reasons = "; ".join(validation.verdict.reasons())
        stats = {**self.stats, "solver_status": self.status.value, "solver_message": self.message}
        return dataclasses.replace(self, status=Status.VALIDATION_FAILED, validation=validation, stats=stats,
                                   message=f"closed-loop validation failed: {reasons}")

    @property
    def success(self) -> bool:
        return self.status.success

    def raise_on_failure(self) -> "Result":
        """Return self if successful, else raise :class:`trajopt.errors.SolverFailure`."""
        if not self.success:
            raise SolverFailure(self.status.value, self.message)
        return self

    def to_dict(self) -> dict:
        """JSON-ready dict: ``study``, ``status``, ``message``, ``x``, ``objective``, ``stats`` and extras."""
        out = {
            "study": getattr(self.problem, "study", None),
            "status": self.status.value,
            "message": self.message,
            "x": self.x,
            "objective": self.objective,
            "stats": self.stats,
        }
        out.update(self.extra)
        if self.validation is not None:
            out["validation"] = self.validation.to_dict()
        return _jsonable(out)

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), indent=kw.pop("indent", 2), **kw)
