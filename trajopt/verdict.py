"""Validation verdicts: named checks with tolerances, and the closed-loop validation record.

A study's validation re-simulates a solved design with the estimator in the loop and returns a
:class:`Validation`: a JSON-ready ``summary`` (estimate error, convergence time, control effort,
...), the ``traces`` its figures draw on (not written to JSON), and a :class:`Verdict` — every
check with its value, its tolerance and whether it passed. A verdict that did not pass makes the
run fail (status ``validation_failed``, a non-zero exit from ``trajopt run``).

Two verdicts are kept apart. The :class:`Verdict` is the *design verdict*: the design flies as
claimed (the closed loop reaches its goal, the estimator converges, the objective is
recomputed). Whether the *reference's* claim about a figure holds is the *reproduction record*,
``Validation.reproduction``: one :class:`Claim` per claim, ``(figure, claim, holds, measured,
tolerance)``. A claim that does not hold marks the reproduction "not reproduced" and never
turns the design verdict, which holds no claim, into a failure or a pass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

__all__ = ["Check", "Verdict", "Validation", "Claim", "claim_from", "at_most", "at_least", "relative_difference", "holds"]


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


def _plain(v: Any) -> Any:
    """``v`` with numpy scalars and arrays as Python numbers and lists (JSON-ready but for inf/NaN)."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if hasattr(v, "tolist") and not isinstance(v, (str, bytes)):
        return _plain(v.tolist())
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    if isinstance(v, int):
        return int(v)
    try:
        return float(v)
    except (TypeError, ValueError):
        return str(v)


def _json_ready(v: Any) -> Any:
    """``v`` (plain values) with inf as ``"inf"``/``"-inf"`` and NaN as None."""
    if isinstance(v, dict):
        return {k: _json_ready(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_json_ready(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


@dataclass(frozen=True)
class Claim:
    """One claim of the reference about a figure, and whether this run reproduces it.

    Attributes
    ----------
    figure : str
        The figure (or section) the claim is read off, e.g. ``"5.4"``, ``"4.6"``, ``"§6.5.2"``.
    claim : str
        What must hold, in words (from the reference's targets).
    holds : bool
        Whether the run's measurement meets the claim within ``tolerance``.
    measured : float or dict
        The measured quantity (a number, or a short dict of numbers by name).
    tolerance : float or str
        The bound held to: a number, or a short text when the bound is a band or a rule
        (e.g. ``"in [0.75, 1)"``).
    """

    figure: str
    claim: str
    holds: bool
    measured: Any
    tolerance: Any

    def __post_init__(self) -> None:
        object.__setattr__(self, "holds", bool(self.holds))
        object.__setattr__(self, "figure", str(self.figure))
        object.__setattr__(self, "measured", _plain(self.measured))
        object.__setattr__(self, "tolerance", _plain(self.tolerance))

    def reason(self) -> str:
        """One line: the figure, the claim and whether it holds, with the measured value."""
        return f"Fig {self.figure}: {self.claim}: {'holds' if self.holds else 'does not hold'} " \
               f"(measured {self.measured}, tolerance {self.tolerance})"

    def to_dict(self) -> dict[str, Any]:
        """``{"figure", "claim", "holds", "measured", "tolerance"}`` (floats may be inf or NaN)."""
        return {"figure": self.figure, "claim": self.claim, "holds": self.holds, "measured": self.measured,
                "tolerance": self.tolerance}


def claim_from(figure: str, claim: str, check: Check) -> Claim:
    """The :class:`Claim` that ``check`` measures: it holds when the check passed.

    The tolerance is the check's bound with its direction (``"<= 0.1"``, ``">= 2"``), or
    ``"holds"`` for a boolean check.
    """
    if check.kind == "holds":
        tol: Any = "holds"
    else:
        tol = f"{'<=' if check.kind == 'at_most' else '>='} {check.tolerance:.4g}"
    return Claim(figure, claim, check.passed, check.value, tol)


@dataclass(frozen=True)
class Validation:
    """Outcome of a study's closed-loop validation.

    Attributes
    ----------
    verdict : Verdict
        The design verdict: checks that the design flies as claimed.
    summary : dict
        JSON-ready figures of the closed loop (written to ``result.json`` under ``validation``).
    traces : object
        What the figures draw (time series, trajectories); not written to JSON.
    reproduction : tuple of Claim
        The reproduction record: the reference's claims this run measures (written to
        ``result.json`` under ``reproduction``); empty when the study checks no claim of the
        reference for this run.
    """

    verdict: Verdict
    summary: dict = field(default_factory=dict)
    traces: Any = field(default=None, repr=False, compare=False)
    reproduction: tuple[Claim, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "reproduction", tuple(self.reproduction))

    @property
    def passed(self) -> bool:
        """The design verdict (never the reproduction record)."""
        return self.verdict.passed

    @property
    def reproduced(self) -> bool | None:
        """Whether every claim of the record holds; None when the record is empty."""
        if not self.reproduction:
            return None
        return all(c.holds for c in self.reproduction)

    def reproduction_dicts(self) -> list[dict[str, Any]]:
        """The record as written to ``result.json["reproduction"]``: JSON-ready, with an infinite
        number as ``"inf"``/``"-inf"`` and NaN as null (``result.json``'s convention)."""
        return [_json_ready(c.to_dict()) for c in self.reproduction]

    def to_dict(self) -> dict[str, Any]:
        return {**self.summary, **self.verdict.to_dict()}
