"""Level-set guidance: a cost-to-go fast-marched once, then the feedback law (2.8)/(6.15) flown.

The back-end of ``method="levelset"`` for a :class:`trajopt.solvers.protocols.LevelSetProblem`:

* ``run_kind == "cost_to_go"`` — follows the field from the start to the target
  (:func:`trajopt.levelset.follow_path`); status ``optimal`` when it reaches the target,
  ``infeasible`` when the march cannot reach the start (``infeasible: the target is unreachable
  from r0=...``), ``solver_error`` when the follower stalls or runs out of steps;
* ``run_kind == "closed_loop"`` — flies ``u = −K ∇J(r̂)`` through
  :class:`trajopt.guidance.closed_loop.CommandLaw` on the problem's sensing loop, once per sensor
  interval, and reports the keys of the receding-horizon closed loop (``final_position``,
  ``final_estimate``, ``filter_convergence_time``, ``control_effort``, ``slot_miss``) and the
  law's compute time per command;
* ``run_kind == "comparison"`` — flies the seeds of the problem (``seeded(seed)``) by both laws
  (the receding-horizon one by :func:`trajopt.solvers.guidance.solve_guidance` on its
  ``receding_problem()``), the
  seeds in parallel through :func:`trajopt.parallel.parallel_map`, and reduces every run to
  :func:`loop_metrics`. Each run depends only on its seed, so the results do not depend on
  ``n_jobs`` (compute times aside).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from trajopt.solvers.options import Options, flag, n_jobs_field
from trajopt.solvers.protocols import LevelSetProblem
from trajopt.solvers.result import Result, Status
from trajopt import progress

__all__ = ["solve_levelset", "LevelSetOptions", "TimedFeedback", "loop_metrics", "fly_seed", "LAWS",
           "FOLLOW_STATUS"]

#: the two laws of a comparison
LAWS = ("levelset", "receding_horizon")

#: the path follower's status → trajopt Status (its own word stays in ``stats``)
FOLLOW_STATUS = {"reached": Status.OPTIMAL, "unreachable": Status.INFEASIBLE, "stalled": Status.SOLVER_ERROR,
                 "max_steps": Status.ITERATION_LIMIT}


@dataclass(frozen=True)
class LevelSetOptions(Options):
    """Options of ``method="levelset"``.

    Attributes
    ----------
    n_jobs : int
        Workers of a comparison (the problem's ``comparison.n_jobs`` by default; -1 all cores).
    warm_start : bool
        The receding-horizon law's warm starts in a comparison.
    """

    n_jobs: int = 1
    warm_start: bool = True

    def __post_init__(self) -> None:
        n_jobs_field(self, "n_jobs")
        flag(self, "warm_start")


class TimedFeedback:
    """``command(t, r̂)`` of a :class:`~trajopt.levelset.LevelSetFeedback`, timing each evaluation.

    Parameters
    ----------
    law : LevelSetFeedback
    """

    def __init__(self, law: Any, bar: Any = None) -> None:
        self.law = law
        self.seconds: list[float] = []
        self.bar, self._t = bar, 0.0  # optional progress bar counting simulated seconds

    def __call__(self, t: float, estimate: np.ndarray) -> tuple[float, float]:
        begin = time.perf_counter()
        u = self.law.control(float(estimate[0]), float(estimate[1]))
        self.seconds.append(time.perf_counter() - begin)
        if self.bar is not None and t > self._t:
            self.bar.update(float(t) - self._t)
            self._t = float(t)
        return u


def loop_metrics(history: Any, target: np.ndarray, log_xi: tuple[np.ndarray, np.ndarray, np.ndarray],
                 high: float, cells: float) -> dict:
    """What the comparison reports of one closed loop.

    Parameters
    ----------
    history : trajopt.wake.tracking.WakeTrackingHistory
    target : ndarray, shape (2,)
    log_xi : (y, z, table)
        The cost grid and log ξ (ny, nz).
    high : float
        log ξ above which a position counts as poorly observed.
    cells : float
        Convergence tolerance in filter cells.

    Returns
    -------
    dict
        ``filter_convergence_time`` (s; the first sensor instant from which the MAP stays within
        ``cells`` of the truth in y_L and z_L), ``slot_miss`` (true final distance from the
        target), ``final_estimate_error`` (wingspans), ``path_length`` (of the true path over
        the sensor instants), ``time_high_xi`` (s with the truth where log ξ > ``high``, by
        sensor interval), ``control_effort`` (∫‖u‖² dt).
    """
    from scipy.interpolate import RegularGridInterpolator

    from trajopt.guidance.closed_loop import convergence_time

    y, z, table = log_xi
    truth = history.truth[:, :2]
    lookup = RegularGridInterpolator((y, z), table, bounds_error=False, fill_value=None)
    along = lookup(np.clip(truth, [y[0], z[0]], [y[-1], z[-1]]))
    dt = np.diff(history.times)
    return {
        "filter_convergence_time": convergence_time(history.times, history.cell_errors()[:, :2], cells),
        "slot_miss": float(np.linalg.norm(truth[-1] - target)),
        "final_estimate_error": float(np.linalg.norm(history.estimate[-1, :2] - truth[-1])),
        "path_length": float(np.sum(np.linalg.norm(np.diff(truth, axis=0), axis=1))),
        "time_high_xi": float(np.sum(dt[along[:-1] > high])),
        "control_effort": history.control_effort(),
    }


def _fly_levelset(problem: LevelSetProblem, bar: Any = None):
    """The level-set law flown on a fresh loop: ``(ClosedLoopResult, command seconds)``; ``bar``
    (optional) counts the simulated seconds."""
    from trajopt.guidance.closed_loop import CommandLaw, run_closed_loop

    timed = TimedFeedback(problem.feedback(), bar)
    outcome = run_closed_loop(CommandLaw(timed, name="levelset"), problem.closed_loop(), problem.t_final)
    return outcome, np.array(timed.seconds)


def fly_seed(item: tuple[Any, int, str, bool]) -> dict:
    """One seeded run of a comparison (module-level, so that joblib's workers can run it).

    Parameters
    ----------
    item : (problem, seed, law, warm_start)
        ``law`` one of :data:`LAWS`.

    Returns
    -------
    dict
        ``seed``, ``law``, ``status``, the :func:`loop_metrics`, ``cycle_seconds`` (median
        compute per control cycle: one command for the level-set law, one horizon solve for the
        receding-horizon law), ``cycle`` (the cycle's length, s) and the traces ``times``,
        ``truth``, ``estimate`` (K+1, 2) for the figures.
    """
    from trajopt.solvers.guidance import solve_guidance

    base, seed, law, warm_start = item
    problem = base.seeded(seed)
    _, target = problem.endpoints()
    cells = float(problem.validation.convergence_cells)
    if law == "levelset":
        outcome, seconds = _fly_levelset(problem)
        history, status = outcome.history, Status.FEASIBLE.value
        cycle_seconds, cycle = float(np.median(seconds)), float(history.times[1] - history.times[0])
    else:
        result = solve_guidance(problem.receding_problem(), warm_start=warm_start)
        history, status = result.details.history, result.status.value
        cycle_seconds, cycle = float(result.stats["median_solve_seconds"]), float(problem.guidance.t_execute)
    out = {"seed": int(seed), "law": law, "start": problem.endpoints()[0].tolist(), "status": status, "cycle_seconds": cycle_seconds, "cycle": cycle}
    out.update(loop_metrics(history, target, problem.log_xi(), problem.high_log_xi(), cells))
    out.update(times=history.times.copy(), truth=history.truth[:, :2].copy(), estimate=history.estimate[:, :2].copy())
    return out


def _cost_to_go(problem: LevelSetProblem, stats: dict, t0: float) -> Result:
    from trajopt.levelset import follow_path

    start, target = problem.endpoints()
    law = problem.feedback()
    path = follow_path(law.field, start, gain=law.gain, u_max=law.u_max, motion_sign=law.motion_sign)
    status = FOLLOW_STATUS[path.status.value]
    stats.update(follow_status=path.status.value, steps=path.steps, fallbacks=path.fallbacks,
                 wall_time=time.perf_counter() - t0)
    message = path.message if status is not Status.INFEASIBLE else f"infeasible: {path.message}"
    extra = {"target": target.tolist(), "start_cost_to_go": float(law.field.value_at(start)),
             "path_length": path.length, "straight_length": float(np.linalg.norm(target - start)),
             "path_end": path.path[-1].tolist(), "fallbacks": path.fallbacks}
    x = {"y_L": float(path.path[-1, 0]), "z_L": float(path.path[-1, 1])}
    return Result(status, message, x=x, objective=float(law.field.value_at(start)), stats=stats, problem=problem,
                  extra=extra, details=path)


def _closed_loop(problem: LevelSetProblem, stats: dict, t0: float) -> Result:
    start, target = problem.endpoints()
    field = problem.cost_to_go()
    if not field.is_valid_at(start):
        message = f"infeasible: the target is unreachable from r0={start.tolist()} (masked or cut-off cell)"
        return Result(Status.INFEASIBLE, message, stats=stats, problem=problem)
    begin = time.perf_counter()
    with progress.bar(float(problem.t_final), "simulated time", unit="s",  # drawn on a terminal only
                      bar_format="{desc}: {n:.1f}/{total:.1f} s [{elapsed}<{remaining}]") as bar:
        outcome, seconds = _fly_levelset(problem, bar)
    run_seconds = time.perf_counter() - begin
    h = outcome.history
    summary = outcome.summary(cells=float(problem.validation.convergence_cells))
    metrics = loop_metrics(h, target, problem.log_xi(), problem.high_log_xi(), summary["filter_convergence_cells"])
    stats.update(wall_time=time.perf_counter() - t0, closed_loop_seconds=run_seconds, commands=int(seconds.size),
                 median_command_seconds=float(np.median(seconds)), max_command_seconds=float(np.max(seconds)))
    extra = {
        "target": target.tolist(),
        "final_position": summary["final_position"],
        "final_estimate": summary["final_estimate"],
        "final_gamma_l": {"true": float(h.truth[-1, 2]), "estimate": float(h.estimate[-1, 2])},
        "slot_miss": metrics["slot_miss"],
        "filter_convergence_time": summary["filter_convergence_time"],
        "filter_convergence_definition": ("first filter update from which the MAP estimate stays within "
                                          f"{summary['filter_convergence_cells']:g} grid cell(s) of the truth in both "
                                          "y_L and z_L until the end (inf: never)"),
        "control_effort": summary["control_effort"],
        "path_length": metrics["path_length"],
        "time_high_xi": metrics["time_high_xi"],
    }
    final = h.final_position
    message = (f"closed loop of {problem.t_final:g} s flown by the level-set law: {seconds.size} commands, "
               f"median {np.median(seconds) * 1e6:.2f} us each")
    return Result(Status.FEASIBLE, message, x={"y_L": float(final[0]), "z_L": float(final[1])},
                  objective=summary["control_effort"], stats=stats, problem=problem, extra=extra, details=outcome)


def _median(values: list[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.median(finite)) if finite else float("inf")


def comparison_table(runs: list[dict]) -> dict:
    """Per law: medians of every metric, the count of runs whose filter converged, and the
    paired convergence-time ratios (receding horizon / level set) of the seeds where both did."""
    keys = ("filter_convergence_time", "slot_miss", "final_estimate_error", "path_length", "time_high_xi",
            "control_effort", "cycle_seconds")
    table: dict[str, Any] = {}
    for law in LAWS:
        mine = [r for r in runs if r["law"] == law]
        row = {f"median_{k}": _median([r[k] for r in mine]) for k in keys}
        row["runs"] = len(mine)
        row["converged_runs"] = sum(math.isfinite(r["filter_convergence_time"]) for r in mine)
        row["cycle"] = mine[0]["cycle"] if mine else float("nan")
        table[law] = row
    by_seed = {(r["seed"], r["law"]): r for r in runs}
    ratios = []
    for seed in sorted({r["seed"] for r in runs}):
        a, b = by_seed.get((seed, "levelset")), by_seed.get((seed, "receding_horizon"))
        if a and b and math.isfinite(a["filter_convergence_time"]) and math.isfinite(b["filter_convergence_time"]):
            ratios.append(b["filter_convergence_time"] / max(a["filter_convergence_time"], 1e-12))
    table["paired_ratio"] = {"seeds_both_converged": len(ratios),
                             "median_rhc_over_levelset": _median(ratios),
                             "fraction_at_least_2": float(np.mean([q >= 2.0 for q in ratios])) if ratios else 0.0,
                             "fraction_levelset_faster": float(np.mean([q > 1.0 for q in ratios])) if ratios else 0.0}
    return table


def _comparison(problem: LevelSetProblem, opts: LevelSetOptions, stats: dict, t0: float) -> Result:
    from trajopt.parallel import parallel_map

    backend = problem.comparison.backend or None
    items = [(problem, seed, law, opts.warm_start) for seed in problem.seeds() for law in LAWS]
    begin = time.perf_counter()
    runs = parallel_map(fly_seed, items, n_jobs=opts.n_jobs, backend=backend, desc="guidance runs")
    stats.update(wall_time=time.perf_counter() - t0, sweep_seconds=time.perf_counter() - begin, n_jobs=opts.n_jobs,
                 backend=backend or "default", runs=len(runs))
    table = comparison_table(runs)
    failed = [r for r in runs if r["status"] not in (Status.OPTIMAL.value, Status.FEASIBLE.value)]
    rows = [{k: v for k, v in r.items() if k not in ("times", "truth", "estimate")} for r in runs]
    extra = {"target": problem.endpoints()[1].tolist(), "comparison_table": table, "runs": rows,
             "high_log_xi": problem.high_log_xi()}
    q = table["paired_ratio"]
    message = (f"{len(problem.seeds())} seeds x {len(LAWS)} laws flown; median convergence-time ratio "
               f"receding horizon / level set {q['median_rhc_over_levelset']:.3g} over {q['seeds_both_converged']} "
               "seeds where both filters converged")
    status = Status.FEASIBLE if not failed else Status.SOLVER_ERROR
    if failed:
        message = f"{len(failed)} run(s) failed, first seed {failed[0]['seed']} ({failed[0]['law']}: " \
                  f"{failed[0]['status']}); " + message
    return Result(status, message, x={"runs": len(runs)}, objective=q["median_rhc_over_levelset"], stats=stats,
                  problem=problem, extra=extra, details=runs)


def solve_levelset(problem: LevelSetProblem, **options) -> Result:
    """Follow the cost-to-go, fly the level-set law in closed loop, or compare it seed by seed.

    Parameters
    ----------
    problem : trajopt.solvers.protocols.LevelSetProblem
    **options
        :class:`LevelSetOptions` (defaults: the problem's ``comparison.n_jobs`` and
        ``solver.warm_start``).

    Returns
    -------
    Result
        Module notes give each run kind's status, ``extra`` and ``details`` (the
        :class:`~trajopt.levelset.FollowResult`, the
        :class:`~trajopt.guidance.closed_loop.ClosedLoopResult`, or the list of run records).
    """
    comparison = getattr(problem, "comparison", None)
    spec = getattr(problem, "solver", None)
    opts = LevelSetOptions.parse("solve(method='levelset')", options,
                                 n_jobs=getattr(comparison, "n_jobs", None),
                                 warm_start=getattr(spec, "warm_start", None))
    t0 = time.perf_counter()
    field = problem.cost_to_go()
    stats: dict[str, Any] = {"method": "levelset", "run": problem.run_kind, "grid": list(field.shape),
                             "cost_kind": field.cost_kind, "target_radius": field.target_radius,
                             "reachable_fraction": float(field.reachable.mean())}
    if problem.run_kind == "cost_to_go":
        return _cost_to_go(problem, stats, t0)
    if problem.run_kind == "closed_loop":
        return _closed_loop(problem, stats, t0)
    return _comparison(problem, opts, stats, t0)
