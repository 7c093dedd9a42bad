"""Validation verdicts: named checks with tolerances, and the closed-loop validation record.

A study's validation re-simulates a solved design with the estimator in the loop and returns a
:class:`Validation`: a JSON-ready ``summary`` (estimate error, convergence time, control effort,
...), the ``traces`` its figures draw on (not written to JSON), and a :class:`Verdict` — every
check with its value, its tolerance and whether it passed. A verdict that did not pass makes the
run fail (status ``validation_failed``, a non-zero exit from ``trajopt run``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

__all__ = ["Check", "Verdict", "Validation", "at_most", "at_least", "relative_difference", "holds"]


@dataclass(frozen=True)
class Check:
    """One validation check.

    Attributes
    ----------
    name : str
        What is checked, e.g. ``"objective_recomputed"``.
    value : float
        The measured value (NaN when it could not be measured, which fails the check).
    tolerance : float
        The bound the value is held to.
    kind : {"at_most", "at_least", "holds"}
        ``value <= tolerance``, ``value >= tolerance``, or a boolean ``value`` (tolerance unused).
    passed : bool
    detail : str
        One line for a reader: what the value means and why the tolerance is what it is.
    """

    name: str
    value: float
    tolerance: float
    kind: Literal["at_most", "at_least", "holds"]
    passed: bool
    detail: str = ""

    def reason(self) -> str:
        """One line saying what was measured against what."""
        if self.kind == "holds":
            return f"{self.name}: {'holds' if self.passed else 'does not hold'}" + (f" ({self.detail})" if self.detail else "")
        op = "<=" if self.kind == "at_most" else ">="
        verb = "passed" if self.passed else "failed"
        return f"{self.name} = {self.value:.4g} {verb} ({op} {self.tolerance:.4g})" + (f"; {self.detail}" if self.detail else "")

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "value": self.value, "tolerance": self.tolerance, "kind": self.kind,
                "passed": self.passed, "detail": self.detail}


def _finite(v: float) -> bool:
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def at_most(name: str, value: float, tolerance: float, detail: str = "") -> Check:
    """A check that passes when ``value <= tolerance`` (a non-finite value fails)."""
    v = float(value)
    return Check(name, v, float(tolerance), "at_most", bool(_finite(v) and v <= tolerance), detail)


def at_least(name: str, value: float, tolerance: float, detail: str = "") -> Check:
    """A check that passes when ``value >= tolerance`` (NaN fails; +inf passes)."""
    v = float(value)
    return Check(name, v, float(tolerance), "at_least", bool(not math.isnan(v) and v >= tolerance), detail)


def holds(name: str, condition: bool, detail: str = "") -> Check:
    """A check that passes when ``condition`` is true."""
    return Check(name, float(bool(condition)), 1.0, "holds", bool(condition), detail)


def relative_difference(a: float, b: float) -> float:
    """``|a − b| / max(|a|, |b|)``; 0 when both are equal (including both infinite), inf when
    exactly one is finite, NaN when either is NaN."""
    a, b = float(a), float(b)
    if math.isnan(a) or math.isnan(b):
        return float("nan")
    if a == b:
        return 0.0
    if not (math.isfinite(a) and math.isfinite(b)):
        return float("inf")
    return abs(a - b) / max(abs(a), abs(b))


@dataclass(frozen=True)
class Verdict:
    """Every check of a validation; ``passed`` when all of them passed (and there is at least one)."""

    checks: tuple[Check, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "checks", tuple(self.checks))

    @property
    def passed(self) -> bool:
        return bool(self.checks) and all(c.passed for c in self.checks)

    @property
    def failed(self) -> tuple[Check, ...]:
        return tuple(c for c in self.checks if not c.passed)

    def reasons(self) -> list[str]:
        """One line per failed check (or, when it passed, per check)."""
        chosen = self.failed or self.checks
        if not chosen:
            return ["no check was made"]
        return [c.reason() for c in chosen]

    def to_dict(self) -> dict[str, Any]:
        return {"passed": self.passed, "checks": [c.to_dict() for c in self.checks]}


@dataclass(frozen=True)
class Validation:
    """Outcome of a study's closed-loop validation.

    Attributes
    ----------
    verdict : Verdict
    summary : dict
        JSON-ready figures of the closed loop (written to ``result.json`` under ``validation``).
    traces : object
        What the figures draw (time series, trajectories); not written to JSON.
    """

    verdict: Verdict
    summary: dict = field(default_factory=dict)
    traces: Any = field(default=None, repr=False, compare=False)

    @property
    def passed(self) -> bool:
        return self.verdict.passed

    def to_dict(self) -> dict[str, Any]:
        return {**self.summary, **self.verdict.to_dict()}
