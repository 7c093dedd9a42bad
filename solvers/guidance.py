"""Guidance by IPOPT through CasADi: open-loop horizon plans, or the receding-horizon law in closed loop.

The back-end of ``method="ipopt"`` for a :class:`trajopt.solvers.protocols.GuidanceProblem`. It builds
the horizon NLP (2.6)/(6.14) once on the problem's cost map
(:class:`trajopt.guidance.HorizonPlanner`) and then

* ``run_kind == "plan"`` — solves it per κ from the start to the target, from several starts
  (the straight path, bent paths and the fast-marching path of the same cost; the best under the
  exact cost is kept, :mod:`trajopt.solvers.guidance_starts`; ``multi_start=False``: the
  straight path alone), and reports each optimum next to the straight path's objective under the
  same cost, with every start's objective and the cost map's interpolation error against the
  exact model along the optimal path;
* ``run_kind == "closed_loop"`` — flies the receding-horizon law
  (:class:`trajopt.guidance.closed_loop.RecedingHorizonLaw`) on the problem's sensing loop and
  reports the final position and estimate, the filter's convergence time, the control effort and
  the planning solves and their failures.

IPOPT's ``return_status`` strings map to :class:`Status` through :data:`GUIDANCE_STATUS`
(:data:`trajopt.solvers.ipopt.IPOPT_STATUS` plus the planner's own strings); the strings themselves stay
in ``stats``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from trajopt.solvers.ipopt import IPOPT_STATUS
from trajopt.solvers.options import Options, flag, positive_int
from trajopt.solvers.protocols import GuidanceProblem
from trajopt.solvers.result import Result, Status
from trajopt import progress

__all__ = ["solve_guidance", "GuidanceOptions", "GUIDANCE_STATUS", "guidance_status", "spline_values", "PlanRun",
           "FILTER_CONVERGENCE"]

#: How ``filter_convergence_time`` is defined (written next to it in result.json).
FILTER_CONVERGENCE = ("first filter update from which the MAP estimate stays within one grid cell of the truth "
                      "in both y_L and z_L until the end (inf: never)")


#: IPOPT's return_status and the planner's own strings → trajopt Status. The planner's strings
#: (:data:`trajopt.guidance.PRECHECK_STATUS`, ``EXCEPTION_STATUS``, ``HOLD_STATUS``, spelled
#: out here so that importing the solvers does not import CasADi): ``Infeasible_Problem_Detected``
#: also marks a target rejected before IPOPT runs, ``Solver_Exception`` a CasADi error, ``Hold``
#: the stay-put fallback. Unknown strings are ``solver_error``.
GUIDANCE_STATUS: dict[str, Status] = {
    **IPOPT_STATUS,
    "Infeasible_Problem_Detected": Status.INFEASIBLE,
    "Solver_Exception": Status.SOLVER_ERROR,
    "Hold": Status.SOLVER_ERROR,
}


def guidance_status(return_status: str) -> Status:
    """The trajopt Status of one planner status string."""
    return GUIDANCE_STATUS.get(return_status, Status.SOLVER_ERROR)


@dataclass(frozen=True)
class GuidanceOptions(Options):
    """Options of ``method="ipopt"`` on a guidance problem (defaults: the problem's settings).

    Attributes
    ----------
    max_iter : int
        IPOPT's iteration limit per solve (1–100 000).
    warm_start : bool
        Warm-start each closed-loop cycle from the previous plan retimed over the horizon and
        its multipliers (cold from the straight path when False).
    multi_start : bool
        Solve each plan of a plan run from the straight path, the bent paths and the
        fast-marching path of the same cost, and keep the best under the exact cost
        (:mod:`trajopt.solvers.guidance_starts`); from the straight path alone when False.
    """

    max_iter: int = 200
    warm_start: bool = True
    multi_start: bool = True

    def __post_init__(self) -> None:
        positive_int(self, "max_iter", maximum=100_000)
        flag(self, "warm_start")
        flag(self, "multi_start")


@dataclass(frozen=True, eq=False)
class PlanRun:
    """What a plan run computed, for the study's validation and figures.

    Attributes
    ----------
    kappas : tuple of float
    plans : tuple of trajopt.guidance.Plan
        One per κ.
    straight : (times, positions, controls)
        The straight path from the start to the target on the planner's nodes.
    planner : trajopt.guidance.HorizonPlanner
    """

    kappas: tuple[float, ...]
    plans: tuple[Any, ...]
    straight: tuple[np.ndarray, np.ndarray, np.ndarray]
    planner: Any


def spline_values(cost_map, points: np.ndarray) -> np.ndarray:
    """The cost map's B-spline at points (M, 2), shape (M,)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return np.asarray(cost_map.spline.map(len(pts))(pts.T), dtype=float).ravel()


def _interpolation_error(problem: GuidanceProblem, cost_map, points: np.ndarray) -> dict:
    """Spline against the exact model at points (M, 2): max and RMS of the difference in the cost."""
    spline = spline_values(cost_map, points)
    exact = problem.exact_cost(points)
    diff = spline - exact
    finite = np.isfinite(diff)
    return {"max_abs": float(np.max(np.abs(diff[finite]))) if finite.any() else float("nan"),
            "rms": float(np.sqrt(np.mean(diff[finite] ** 2))) if finite.any() else float("nan"),
            "points": int(points.shape[0]), "non_finite_exact": int((~finite).sum())}


def _path_points(positions: np.ndarray) -> np.ndarray:
    """Nodes and interval midpoints of a piecewise-linear path (N+1, 2) → (2N+1, 2)."""
    mid = 0.5 * (positions[1:] + positions[:-1])
    out = np.empty((positions.shape[0] + mid.shape[0], 2))
    out[0::2], out[1::2] = positions, mid
    return out


def _combined_status(statuses: list[str], successes: list[bool]) -> Status:
    """Optimal when every solve succeeded at IPOPT's tolerance, else the first failure's status."""
    if all(successes):
        mapped = [guidance_status(s) for s in statuses]
        return Status.OPTIMAL if all(m is Status.OPTIMAL for m in mapped) else Status.FEASIBLE
    return next(guidance_status(s) for s, ok in zip(statuses, successes) if not ok)


def _plans(problem: GuidanceProblem, planner, stats: dict, t0: float, multi_start: bool = True) -> Result:
    from trajopt.guidance import bent_starts, straight_path
    from trajopt.solvers.guidance_starts import choose_plan, fast_marching_start

    r0, r_des = problem.endpoints()
    opts = planner.options
    straight = straight_path(r0, r_des, opts.horizon, opts.intervals, opts.velocity_sign)
    cost_map = planner.cost_map
    plans, rows = [], []
    bar = progress.bar(len(problem.kappas()), "horizon plans", unit="plan")  # drawn on a terminal only
    for kappa in problem.kappas():
        if multi_start:
            starts = bent_starts(r0, r_des, opts, cost_map.bounds)
            labels = ["straight"] + [f"bent {i + 1}" for i in range(len(starts))]
            fmm = fast_marching_start(cost_map, r0, r_des, kappa, opts)
            if fmm is not None:
                starts.append(fmm)
                labels.append("fast marching")
            tried = planner.solve_starts(r0, r_des, starts, kappa=kappa)
            chosen, exact = choose_plan(problem, tried, kappa, opts)
            plan = tried[chosen]
            start_rows = [{"start": lab, "success": p.success, "objective": p.objective, "exact_objective": e}
                          for lab, p, e in zip(labels, tried, exact)]
        else:
            plan, chosen, start_rows, labels = planner.solve(r0, r_des, kappa=kappa), 0, [], ["straight"]
        bar.update(1)
        plans.append(plan)
        rows.append({
            "start": labels[chosen], "starts": start_rows,
            "kappa": kappa, "status": plan.status, "success": plan.success, "message": plan.message,
            "objective": plan.objective, "straight_objective": planner.objective(straight[1], straight[2], kappa),
            "iterations": plan.iterations, "solve_seconds": plan.solve_seconds,
            "max_deviation": float(np.max(np.linalg.norm(plan.positions - straight[1], axis=1))),
            "interpolation_error": _interpolation_error(problem, cost_map, _path_points(plan.positions)),
        })
    bar.close()
    statuses, successes = [p.status for p in plans], [p.success for p in plans]
    status = _combined_status(statuses, successes)
    stats.update(return_status=statuses, iterations=[p.iterations for p in plans],
                 solve_seconds=[p.solve_seconds for p in plans], wall_time=time.perf_counter() - t0)
    failed = [f"kappa = {r['kappa']:g}: {r['message']}" for r in rows if not r["success"]]
    message = (f"{len(plans)} horizon plan(s) solved by IPOPT" if not failed else "; ".join(failed))
    x = {"kappa": [r["kappa"] for r in rows], "max_deviation": [r["max_deviation"] for r in rows]}
    return Result(status, message, x=x, objective=float(plans[-1].objective), stats=stats, problem=problem,
                  extra={"plans": rows}, details=PlanRun(problem.kappas(), tuple(plans), straight, planner))


class _CountedPlanner:
    """A horizon planner that ticks a progress bar once per ``solve`` (every other attribute is the planner's)."""

    def __init__(self, planner, bar) -> None:
        self._planner, self._bar = planner, bar

    def solve(self, *args, **kwargs):
        plan = self._planner.solve(*args, **kwargs)
        self._bar.update(1)
        return plan

    def __getattr__(self, name: str):
        return getattr(self._planner, name)


def _closed_loop(problem: GuidanceProblem, planner, opts: GuidanceOptions, stats: dict, t0: float) -> Result:
    from trajopt.guidance.closed_loop import RecedingHorizonLaw, run_closed_loop

    _, r_des = problem.endpoints()
    kappa = problem.kappas()[0]
    loop = problem.closed_loop()
    cycles = max(1, math.ceil(problem.t_final / problem.t_execute - 1e-9))
    with progress.bar(cycles, "planning cycles", unit="cycle") as bar:  # drawn on a terminal only
        law = RecedingHorizonLaw(_CountedPlanner(planner, bar), r_des, problem.t_execute, kappa, opts.warm_start)
        run_start = time.perf_counter()
        outcome = run_closed_loop(law, loop, problem.t_final)
        run_seconds = time.perf_counter() - run_start
    record, history = outcome.record, outcome.history
    summary = outcome.summary(weight=np.asarray(planner.options.R))
    path = history.truth[:, :2]
    cost_along = spline_values(planner.cost_map, path)
    realised = kappa * float(np.trapezoid(cost_along, history.times)) + summary["control_effort"]
    statuses = list(record.statuses)
    status = Status.FEASIBLE if record.failures < record.solves else _combined_status(statuses, [False] * len(statuses))
    stats.update(return_status=statuses, iterations=record.iterations.tolist(), wall_time=time.perf_counter() - t0,
                 closed_loop_seconds=run_seconds, median_solve_seconds=record.summary()["median_solve_seconds"],
                 max_solve_seconds=record.summary()["max_solve_seconds"])
    final = history.final_position
    extra = {
        "target": r_des.tolist(),
        "final_position": summary["final_position"],
        "final_estimate": summary["final_estimate"],
        "final_gamma_l": {"true": float(history.truth[-1, 2]), "estimate": float(history.estimate[-1, 2])},
        "slot_miss": float(np.linalg.norm(final - r_des)),
        "filter_convergence_time": summary["filter_convergence_time"],
        "filter_convergence_definition": FILTER_CONVERGENCE,
        "control_effort": summary["control_effort"],
        "ipopt_solves": record.solves,
        "ipopt_failures": record.failures,
        "converged_fraction": record.converged_fraction,
        "failure_messages": record.summary()["failure_messages"],
        "interpolation_error_along_path": _interpolation_error(problem, planner.cost_map, path),
    }
    message = (f"closed loop of {problem.t_final:g} s flown: {record.solves} planning solves, "
               f"{record.failures} failed (fell back to the shifted previous plan)")
    return Result(status, message, x={"y_L": float(final[0]), "z_L": float(final[1])}, objective=realised,
                  stats=stats, problem=problem, extra=extra, details=outcome)


def solve_guidance(problem: GuidanceProblem, **options) -> Result:
    """Build the horizon NLP once and plan, or fly the receding-horizon law in closed loop.

    Parameters
    ----------
    problem : trajopt.solvers.protocols.GuidanceProblem
    **options
        :class:`GuidanceOptions` (defaults: the problem's horizon ``max_iter`` and its
        ``solver.warm_start``).

    Returns
    -------
    Result
        A plan run: ``x`` the κ values and each plan's largest deviation from the straight
        path, ``objective`` the last plan's J, ``extra["plans"]`` every plan's status, J, the
        straight path's J and the interpolation error; ``details`` a :class:`PlanRun`.
        A closed loop: ``x`` the true final position, ``objective`` the realised J of (2.6)
        along the true path, the keys of ``extra`` in the module notes; ``details`` the
        :class:`~trajopt.guidance.closed_loop.ClosedLoopResult`. Status: ``optimal`` when every
        solve met IPOPT's tolerance (``feasible`` for a closed loop that flew to the end with at
        least one successful solve); otherwise the mapped status of the first failed solve.
    """
    from trajopt.guidance import HorizonPlanner

    base = problem.horizon_options()
    spec = getattr(problem, "solver", None)
    opts = GuidanceOptions.parse("solve(method='ipopt')", options, max_iter=base.max_iter,
                                 warm_start=getattr(spec, "warm_start", None))
    t0 = time.perf_counter()
    cost_map = problem.cost_map()
    fit_start = time.perf_counter()
    cost_map.spline  # noqa: B018 - fit (and cache) the B-spline, timed on its own
    fit_seconds = time.perf_counter() - fit_start
    planner = HorizonPlanner(cost_map, replace(base, max_iter=opts.max_iter))
    stats: dict[str, Any] = {"method": "ipopt", "run": problem.run_kind, "intervals": base.intervals,
                             "horizon": base.horizon, "max_iter": opts.max_iter, "warm_start": opts.warm_start,
                             "spline_fit_seconds": fit_seconds, "build_seconds": planner.build_seconds,
                             "transcription": "multiple shooting, piecewise-constant controls, trapezoidal state cost"}
    if problem.run_kind == "plan":
        stats["multi_start"] = opts.multi_start
        return _plans(problem, planner, stats, t0, opts.multi_start)
    return _closed_loop(problem, planner, opts, stats, t0)
