"""The receding-horizon loop of §6.4.1: re-plan from the estimate every cycle, fly the start.

At the start of each planning cycle of length ``T_e`` the horizon problem (2.6)/(6.14) is
solved from the current estimate ``r̂_0`` to ``r_des`` and the first ``T_e`` of the plan is
applied; then the cycle repeats. The truth simulation and the estimator are callbacks, so a
study can put any filter (e.g. the grid Bayes filter at 5 Hz) inside the loop:

* ``estimate_fn(t) -> r̂`` gives the estimate (shape (2,)) at the start of a cycle;
* ``step_truth_fn(segment) -> truth`` flies one :class:`ControlSegment` (the commands of the
  cycle, piecewise constant) on the true system, updating the estimator on the way if it
  wants, and returns the true state at the segment's end (any shape; stored as given).

A failed solve never stops the loop: the previous plan shifted by ``T_e`` is flown instead
(zero velocity when no plan exists yet), and the failure is counted and kept with IPOPT's
status and message in the cycle's record.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from trajopt.errors import ProblemValueError
from trajopt.guidance.horizon import HorizonPlanner, Plan

__all__ = ["ControlSegment", "CycleRecord", "RecedingResult", "run_receding_horizon", "hold_plan", "HOLD_STATUS"]

#: Status of the stay-put plan flown when a solve fails before any plan exists.
HOLD_STATUS = "Hold"


@dataclass(frozen=True, eq=False)
class ControlSegment:
    """The piecewise-constant commands of one planning cycle, in absolute time.

    Attributes
    ----------
    times : ndarray, shape (M+1,)
        Breakpoints from the cycle's start to its end (s).
    controls : ndarray, shape (M, 2)
        Velocity command ``u`` on ``[times[m], times[m+1]]`` (position units per second).
    positions : ndarray, shape (M+1, 2)
        The plan's predicted relative positions at the breakpoints (from the estimate).
    """

    times: np.ndarray
    controls: np.ndarray
    positions: np.ndarray

    @property
    def t_start(self) -> float:
        """Start of the segment (s)."""
        return float(self.times[0])

    @property
    def duration(self) -> float:
        """Length of the segment (s)."""
        return float(self.times[-1] - self.times[0])

    def at(self, t: float) -> np.ndarray:
        """Command in force at absolute time ``t`` (shape (2,)); the last one at the end."""
        index = int(np.searchsorted(self.times, t, side="right")) - 1
        return self.controls[min(max(index, 0), len(self.controls) - 1)]

    def effort(self) -> float:
        """``∫ ||u||^2 dt`` over the segment."""
        return float(np.sum(np.diff(self.times) * np.sum(self.controls**2, axis=1)))


@dataclass(frozen=True, eq=False)
class CycleRecord:
    """What happened in one planning cycle.

    Attributes
    ----------
    index : int
        Cycle number from 0.
    t_start : float
        Planning instant (s).
    estimate : ndarray, shape (2,)
        ``r̂_0`` the plan was solved from.
    status : str
        IPOPT's ``return_status`` of this cycle's solve (see :mod:`trajopt.guidance.horizon`).
    success : bool
    iterations : int
    solve_seconds : float
    message : str
    warm : bool
        Whether the solve was warm-started.
    fallback : bool
        True when the solve failed and the shifted previous plan was flown instead.
    plan : Plan
        The plan flown this cycle (the fresh solution, or the fallback); ``plan.positions``
        is the planned path, ``plan.times`` relative to ``t_start``. A fallback carries the
        report of the earlier solve it was shifted from (``plan.shifted_by > 0``); this
        record's ``status``/``success`` are this cycle's solve.
    segment : ControlSegment
        The commands actually applied.
    truth : ndarray
        What ``step_truth_fn`` returned: the true state at the segment's end.
    """

    index: int
    t_start: float
    estimate: np.ndarray
    status: str
    success: bool
    iterations: int
    solve_seconds: float
    message: str
    warm: bool
    fallback: bool
    plan: Plan
    segment: ControlSegment
    truth: np.ndarray


@dataclass(frozen=True, eq=False)
class RecedingResult:
    """Per-cycle records of a receding-horizon run and their totals."""

    records: tuple[CycleRecord, ...]

    @property
    def solves(self) -> int:
        """Number of IPOPT solves asked for (one per cycle)."""
        return len(self.records)

    @property
    def failures(self) -> int:
        """Cycles whose solve failed (each flew the fallback)."""
        return sum(not r.success for r in self.records)

    @property
    def converged_fraction(self) -> float:
        """Fraction of cycles whose solve succeeded (1.0 for an empty run)."""
        return 1.0 - self.failures / self.solves if self.solves else 1.0

    @property
    def statuses(self) -> tuple[str, ...]:
        """IPOPT status of every cycle."""
        return tuple(r.status for r in self.records)

    @property
    def estimates(self) -> np.ndarray:
        """Estimates at the cycle starts, shape (K, 2)."""
        return np.array([r.estimate for r in self.records])

    @property
    def truths(self) -> np.ndarray:
        """True states at the cycle ends, shape (K,) + truth shape."""
        return np.array([r.truth for r in self.records])

    @property
    def solve_seconds(self) -> np.ndarray:
        """Wall time of each solve, shape (K,) (s)."""
        return np.array([r.solve_seconds for r in self.records])

    @property
    def iterations(self) -> np.ndarray:
        """IPOPT iterations of each solve, shape (K,)."""
        return np.array([r.iterations for r in self.records], dtype=int)

    @property
    def control_effort(self) -> float:
        """``∫ ||u||^2 dt`` over everything applied."""
        return float(sum(r.segment.effort() for r in self.records))

    def summary(self) -> dict:
        """JSON-ready totals: solves, failures, converged fraction, statuses, effort, timing."""
        seconds = self.solve_seconds
        return {
            "solves": self.solves,
            "failures": self.failures,
            "converged_fraction": self.converged_fraction,
            "statuses": list(self.statuses),
            "failure_messages": [
                f"cycle {r.index} (t = {r.t_start:g} s): {r.message}" for r in self.records if not r.success
            ],
            "control_effort": self.control_effort,
            "median_solve_seconds": float(np.median(seconds)) if seconds.size else 0.0,
            "max_solve_seconds": float(seconds.max()) if seconds.size else 0.0,
        }


def hold_plan(planner: HorizonPlanner, r0: np.ndarray, r_des: np.ndarray, kappa: float) -> Plan:
    """A plan that stays put (``u = 0``) at ``r0``: the fallback before any plan exists.

    Parameters
    ----------
    planner : HorizonPlanner
    r0, r_des : ndarray, shape (2,)
    kappa : float

    Returns
    -------
    Plan
        Marked ``success=False`` with status :data:`HOLD_STATUS`.
    """
    n = planner.options.intervals
    positions = np.tile(np.asarray(r0, dtype=float), (n + 1, 1))
    controls = np.zeros((n, 2))
    return Plan(
        times=planner.times,
        positions=positions,
        controls=controls,
        target=np.asarray(r_des, dtype=float),
        kappa=kappa,
        objective=planner.objective(positions, controls, kappa),
        status=HOLD_STATUS,
        success=False,
        iterations=0,
        solve_seconds=0.0,
        message="no previous plan: holding the relative position",
    )


def _segment(plan: Plan, t_start: float, duration: float) -> ControlSegment:
    """The first ``duration`` seconds of ``plan`` as commands starting at ``t_start``."""
    inner = plan.times[(plan.times > 0) & (plan.times < duration * (1 - 1e-12))]
    rel = np.concatenate([[0.0], inner, [duration]])
    count = rel.size - 1
    positions = np.column_stack([np.interp(rel, plan.times, plan.positions[:, j]) for j in range(2)])
    return ControlSegment(times=t_start + rel, controls=plan.controls[:count].copy(), positions=positions)


def _cycle_starts(t_final: float, t_execute: float) -> np.ndarray:
    """Planning instants ``0, T_e, 2 T_e, ...`` before ``t_final``."""
    count = max(1, math.ceil(t_final / t_execute - 1e-9))
    return np.arange(count) * t_execute


def _check_loop(planner: HorizonPlanner, t_final: float, t_execute: float) -> None:
    """Raise unless ``0 < t_execute <= T_f`` and ``t_final > 0``."""
    if not (math.isfinite(t_final) and t_final > 0):
        raise ProblemValueError("t_final", f"must be finite and > 0, got {t_final}")
    if not (math.isfinite(t_execute) and t_execute > 0):
        raise ProblemValueError("t_execute", f"must be finite and > 0, got {t_execute}")
    if t_execute > planner.options.horizon:
        horizon = planner.options.horizon
        raise ProblemValueError("t_execute", f"planning cycle {t_execute:g} s is longer than the horizon T_f = {horizon:g} s")


def _estimate(estimate_fn: Callable[[float], np.ndarray], t: float) -> np.ndarray:
    """The estimate at ``t`` as a finite (2,) array, or a ProblemValueError naming it."""
    value = np.asarray(estimate_fn(t), dtype=float).reshape(-1)
    if value.shape != (2,) or not np.all(np.isfinite(value)):
        raise ProblemValueError("estimate", f"estimate_fn({t:g}) must return 2 finite numbers, got {value!r}")
    return value


def run_receding_horizon(
    planner: HorizonPlanner,
    estimate_fn: Callable[[float], np.ndarray],
    step_truth_fn: Callable[[ControlSegment], np.ndarray],
    *,
    target: np.ndarray,
    t_final: float,
    t_execute: float = 1.0,
    kappa: float | None = None,
    warm_start: bool = True,
) -> RecedingResult:
    """Receding-horizon guidance (§6.4.1) with the truth and the estimator in the loop.

    Parameters
    ----------
    planner : HorizonPlanner
        Built once; every cycle calls it with new parameters.
    estimate_fn : callable ``(t: float) -> array (2,)``
        Estimated relative position ``r̂`` at the planning instant ``t`` (s).
    step_truth_fn : callable ``(segment: ControlSegment) -> array``
        Applies ``segment`` (commands from ``segment.times[0]`` to ``segment.times[-1]``) to
        the true system and returns its state at the end (e.g. the true ``r``, shape (2,)).
    target : array_like, shape (2,)
        ``r_des``.
    t_final : float
        Length of the run (s, > 0); the last cycle is cut short at ``t_final``.
    t_execute : float
        Planning cycle ``T_e`` (s), ``0 < T_e <= T_f``; 1 s in §6.5.
    kappa : float, optional
        Map-cost weight; ``planner.options.kappa`` when None.
    warm_start : bool
        Warm-start each solve from the previous plan retimed over the horizon
        (:meth:`HorizonPlanner.shift` with ``retime=True``) and its multipliers; cold when
        False or when no plan has been solved yet.

    Returns
    -------
    RecedingResult
        One :class:`CycleRecord` per cycle; ``failures`` counts the fallbacks.

    Raises
    ------
    ProblemValueError
        For bad ``t_final``/``t_execute`` (including a cycle longer than the horizon), a bad
        target, or an estimate that is not 2 finite numbers. A failed solve is not an error.
    """
    _check_loop(planner, t_final, t_execute)
    kappa = planner.options.kappa if kappa is None else kappa
    target = np.asarray(target, dtype=float)
    records: list[CycleRecord] = []
    previous: Plan | None = None  # the plan flown last cycle, if it came from a solve
    for index, t_start in enumerate(_cycle_starts(t_final, t_execute)):
        estimate = _estimate(estimate_fn, float(t_start))
        warm = planner.shift(previous, t_execute, retime=True) if (warm_start and previous is not None) else None
        solved = planner.solve(estimate, target, kappa=kappa, warm=warm)
        flown = solved if solved.success else _fallback(planner, previous, t_execute, estimate, target, kappa)
        duration = min(t_execute, t_final - float(t_start))
        segment = _segment(flown, float(t_start), duration)
        truth = np.asarray(step_truth_fn(segment), dtype=float)
        records.append(
            CycleRecord(
                index=index, t_start=float(t_start), estimate=estimate, status=solved.status,
                success=solved.success, iterations=solved.iterations, solve_seconds=solved.solve_seconds,
                message=solved.message, warm=solved.warm, fallback=not solved.success, plan=flown,
                segment=segment, truth=truth,
            )
        )
        previous = flown if flown.status != HOLD_STATUS else None
    return RecedingResult(tuple(records))


def _fallback(
    planner: HorizonPlanner, previous: Plan | None, t_execute: float, estimate: np.ndarray, target: np.ndarray,
    kappa: float,
) -> Plan:
    """The previous plan shifted by one cycle, or a hold when there is none."""
    if previous is None:
        return hold_plan(planner, estimate, target, kappa)
    return planner.shift(previous, t_execute)
