"""Guidance on an estimate in closed loop: a guidance law flying a sensing loop (§6.4–6.5).

A *sensing loop* is the plant and the estimator together (the true relative position, the
sensors, the filter; e.g. :class:`trajopt.wake.tracking.WakeSensingLoop`): it offers the current
estimate and flies piecewise-constant commands, updating the estimator on the way. A *guidance
law* decides the commands from the estimate only. :func:`run_closed_loop` flies a law on a loop
and returns both records; :meth:`ClosedLoopResult.summary` reduces them to the same keys for
every law (final position and estimate, filter convergence time, control effort, and the law's
own totals).

Two laws are here:

* :class:`RecedingHorizonLaw` — the receding-horizon optimal control of §6.4.1: every ``T_e``
  the horizon NLP (2.6)/(6.14) is solved from the estimate and its first ``T_e`` flown, through
  :func:`trajopt.guidance.receding.run_receding_horizon` (warm starts, fallbacks on failed
  solves, per-cycle IPOPT statuses);
* :class:`CommandLaw` — any feedback ``command(t, r̂) -> u`` held over one sensor interval of
  the loop (a level-set law ``u = −K ∇J(r̂)`` (6.15) is one).

Nothing here knows which flow or sensors the loop simulates.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.guidance.horizon import HorizonPlanner
from trajopt.guidance.receding import RecedingResult, run_receding_horizon

__all__ = [
    "SensingLoop",
    "GuidanceLaw",
    "RecedingHorizonLaw",
    "CommandLaw",
    "CommandRecord",
    "ClosedLoopResult",
    "run_closed_loop",
    "convergence_time",
]

_TIME_TOL = 1e-9


@runtime_checkable
class SensingLoop(Protocol):
    """Plant plus estimator, as a guidance law sees it.

    ``step`` is the estimator's update interval (s), ``time`` the loop's clock (s);
    ``estimate()`` returns the estimated relative position (2,); ``fly(times, controls)`` flies
    piecewise-constant commands (M, 2) on breakpoints (M+1,) starting at ``time`` and returns
    the true position at the end; ``history()`` returns the record.
    """

    step: float
    time: float

    def estimate(self) -> NDArray: ...

    def fly(self, times: ArrayLike, controls: ArrayLike) -> NDArray: ...

    def history(self) -> Any: ...


@runtime_checkable
class GuidanceLaw(Protocol):
    """A guidance law: ``fly(loop, t_final)`` flies the loop to ``t_final`` on its estimates and
    returns the law's own record (with a ``summary()`` of JSON-ready totals)."""

    name: str

    def fly(self, loop: SensingLoop, t_final: float) -> Any: ...


def _check_final(t_final: float) -> float:
    t = float(t_final)
    if not (math.isfinite(t) and t > 0.0):
        raise ProblemValueError("t_final", f"must be finite and > 0, got {t_final!r}")
    return t


@dataclass(frozen=True, eq=False)
class RecedingHorizonLaw:
    """Receding-horizon guidance (§6.4.1) on a built :class:`HorizonPlanner`.

    Parameters
    ----------
    planner : HorizonPlanner
        The horizon NLP, built once.
    target : array_like, shape (2,)
        ``r_des``.
    t_execute : float
        Planning cycle ``T_e`` (s), ``0 < T_e <= T_f``.
    kappa : float, optional
        Map-cost weight of (6.14); ``planner.options.kappa`` when None.
    warm_start : bool
        Warm-start every solve from the previous plan retimed over the horizon.
    """

    planner: HorizonPlanner
    target: ArrayLike
    t_execute: float = 1.0
    kappa: float | None = None
    warm_start: bool = True
    name: str = "receding_horizon"

    def fly(self, loop: SensingLoop, t_final: float) -> RecedingResult:
        """Plan from ``loop.estimate()`` every ``T_e`` and fly each plan's first ``T_e`` on the loop."""
        return run_receding_horizon(
            self.planner,
            lambda t: loop.estimate(),
            lambda segment: loop.fly(segment.times, segment.controls),
            target=np.asarray(self.target, dtype=float),
            t_final=_check_final(t_final),
            t_execute=self.t_execute,
            kappa=self.kappa,
            warm_start=self.warm_start,
        )


@dataclass(frozen=True, eq=False)
class CommandRecord:
    """The commands a :class:`CommandLaw` gave: ``times`` (K,) and ``commands`` (K, 2)."""

    times: NDArray
    commands: NDArray

    def summary(self) -> dict:
        """JSON-ready totals: the number of commands."""
        return {"commands": int(self.times.size)}


@dataclass(frozen=True, eq=False)
class CommandLaw:
    """A feedback law ``command(t, r̂) -> u`` (2,), asked once per sensor interval of the loop.

    Parameters
    ----------
    command : callable ``(t: float, estimate: ndarray (2,)) -> array (2,)``
        The command at time ``t`` from the current estimate (saturation is the law's own).
    name : str
    """

    command: Callable[[float, NDArray], ArrayLike]
    name: str = "feedback"

    def fly(self, loop: SensingLoop, t_final: float) -> CommandRecord:
        """Hold ``command(t, loop.estimate())`` from each sensor instant to the next, up to ``t_final``."""
        t_final = _check_final(t_final)
        times: list[float] = []
        commands: list[NDArray] = []
        while t_final - loop.time > _TIME_TOL:
            t = float(loop.time)
            u = np.asarray(self.command(t, loop.estimate()), dtype=float).reshape(-1)
            if u.shape != (2,) or not np.all(np.isfinite(u)):
                raise ProblemValueError("command", f"command({t:g}, estimate) must return 2 finite numbers, got {u!r}")
            following = (math.floor(t / loop.step + _TIME_TOL) + 1) * loop.step
            loop.fly([t, min(following, t_final)], [u])
            times.append(t)
            commands.append(u)
        return CommandRecord(np.array(times), np.array(commands).reshape(-1, 2))


def convergence_time(times: ArrayLike, errors: ArrayLike, tolerance: float = 1.0) -> float:
    """First time from which every error stays within ``tolerance`` to the end.

    Parameters
    ----------
    times : array_like, shape (K,)
        Increasing times (s).
    errors : array_like, shape (K,) or (K, m)
        Errors at those times (e.g. in cells of the filter grid); with several columns every
        column must be within ``tolerance``.
    tolerance : float
        The bound (inclusive, with a relative slack of 1e-9).

    Returns
    -------
    float
        ``times[k]`` for the smallest ``k`` such that ``errors[j] <= tolerance`` for every
        ``j >= k``; ``inf`` when the last error is outside (never converged).
    """
    t = np.asarray(times, dtype=float).reshape(-1)
    e = np.asarray(errors, dtype=float).reshape(t.size, -1)
    inside = np.all(e <= tolerance * (1.0 + 1e-9), axis=1)
    if t.size == 0 or not inside[-1]:
        return float("inf")
    outside = np.flatnonzero(~inside)
    first = 0 if outside.size == 0 else int(outside[-1]) + 1
    return float(t[first])


@dataclass(frozen=True, eq=False)
class ClosedLoopResult:
    """A guidance law flown on a sensing loop.

    Attributes
    ----------
    law : str
        The law's name.
    record : object
        The law's own record (a :class:`RecedingResult` for :class:`RecedingHorizonLaw`).
    history : object
        The loop's record (e.g. :class:`trajopt.wake.tracking.WakeTrackingHistory`): sensor
        instants, truth, estimates, marginals, the commands flown.
    """

    law: str
    record: Any
    history: Any

    def filter_convergence_time(self, cells: float = 1.0) -> float:
        """First sensor instant from which the estimated position stays within ``cells`` grid
        cells of the truth in both coordinates to the end (:func:`convergence_time`); inf if never."""
        return convergence_time(self.history.times, self.history.cell_errors()[:, :2], cells)

    def summary(self, *, cells: float = 1.0, weight: ArrayLike | None = None) -> dict:
        """JSON-ready outcome, the same keys for every law.

        Returns
        -------
        dict
            ``final_position`` (true position at the end), ``final_estimate``,
            ``filter_convergence_time`` (s, :meth:`filter_convergence_time`),
            ``filter_convergence_cells``, ``control_effort`` (``∫ uᵀRu dt``, ``R`` = ``weight``
            or I), ``law`` and ``guidance`` (the law's ``summary()``).
        """
        h = self.history
        return {
            "law": self.law,
            "final_position": h.final_position.tolist(),
            "final_estimate": h.final_estimate.tolist(),
            "filter_convergence_time": self.filter_convergence_time(cells),
            "filter_convergence_cells": float(cells),
            "control_effort": h.control_effort(weight),
            "guidance": self.record.summary(),
        }


def run_closed_loop(law: GuidanceLaw, loop: SensingLoop, t_final: float) -> ClosedLoopResult:
    """Fly ``law`` on ``loop`` from the loop's clock to ``t_final`` (s).

    Parameters
    ----------
    law : GuidanceLaw
        E.g. :class:`RecedingHorizonLaw` or :class:`CommandLaw`.
    loop : SensingLoop
        A fresh loop (its clock at 0 and its estimator at its prior plus the first readings).
    t_final : float
        End of the run (s, > 0).

    Returns
    -------
    ClosedLoopResult
    """
    if not isinstance(law, GuidanceLaw):
        raise ProblemValueError("law",
                                f"expected a guidance law with name and fly(loop, t_final), got {type(law).__name__}")
    if not isinstance(loop, SensingLoop):
        raise ProblemValueError("loop", f"expected a sensing loop, got {type(loop).__name__}")
    record = law.fly(loop, t_final)
    return ClosedLoopResult(law.name, record, loop.history())
