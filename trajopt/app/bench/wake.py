"""Benchmark entries of the wake studies (Chapter 6).

* ``wake_map`` — the 201 × 201 observability map of Fig 6.2 (six perturbed evaluations per
  position) by the compiled table, against the loop baseline (a Python loop over positions with
  fresh dense solves) measured on a 21 × 21 subset in the same run and extrapolated by the number
  of positions;
* ``rhc_solve`` — the horizon NLP of the Fig 6.4 set-up (formation flight, κ = 2, T_f = 5 s,
  N = 50) on the real log ξ cost map: building it, the first cold solve, the warm solves of a
  15-cycle closed loop with the grid filter in it, and the baseline of building the NLP afresh
  every cycle (cold solve from the same estimates, the spline already fitted);
* ``wake_closed_loop`` — the wall time of the 15 s closed loop of ``formation_flight_rhc.toml``
  (filter at 5 Hz, 15 planning cycles), and of the whole ``solve`` around it.
"""

from __future__ import annotations

import time

import numpy as np

from trajopt.app.bench import benchmark, best_time

__all__ = ["wake_map", "rhc_solve", "wake_closed_loop"]

_SUBSET = 21


@benchmark("wake_map")
def wake_map() -> dict:
    """``seconds`` (best of 5), ``baseline_seconds`` (extrapolated from a measured subset), ``ratio``."""
    from trajopt.flows.lifting_line import LiftingLine
    from trajopt.wake.observability import default_axis, observability_map, observability_map_loop

    line = LiftingLine()
    axis = default_axis(201)
    observability_map(line, y_l=axis[:5], z_l=axis[:5])  # compiled kernel loaded before timing
    seconds = best_time(lambda: observability_map(line, y_l=axis, z_l=axis, gamma_l=1.0), repeat=5)
    sub = axis[:: (axis.size - 1) // (_SUBSET - 1)]
    start = time.perf_counter()
    observability_map_loop(line, y_l=sub, z_l=sub, gamma_l=1.0)
    measured = time.perf_counter() - start
    baseline = measured * axis.size**2 / sub.size**2
    return {"seconds": seconds, "baseline_seconds": baseline, "ratio": baseline / seconds, "positions": axis.size**2,
            "baseline_positions_measured": int(sub.size**2), "baseline_measured_seconds": measured}


@benchmark("rhc_solve")
def rhc_solve() -> dict:
    """``build_seconds``, ``first_seconds``, ``warm_median_seconds``, ``converged_fraction``,
    ``baseline_seconds`` (median per cycle of rebuilding and solving cold) and ``ratio``."""
    from trajopt.problems import load_problem
    from trajopt.guidance import HorizonPlanner
    from trajopt.guidance.closed_loop import RecedingHorizonLaw, run_closed_loop

    problem = load_problem("formation_flight_rhc")
    cost_map = problem.cost_map()
    start = time.perf_counter()
    cost_map.spline  # noqa: B018 - fit (and cache) the B-spline, timed on its own
    fit_seconds = time.perf_counter() - start
    options = problem.horizon_options()
    planner = HorizonPlanner(cost_map, options)
    r0, target = problem.endpoints()
    kappa = problem.kappas()[0]
    first = planner.solve(r0, target, kappa=kappa)
    law = RecedingHorizonLaw(planner, target, problem.t_execute, kappa)
    record = run_closed_loop(law, problem.closed_loop(), problem.t_final).record
    warm = [r.solve_seconds for r in record.records if r.warm]
    warm_iterations = [r.iterations for r in record.records if r.warm]
    rebuilt = []
    for estimate in record.estimates:
        begin = time.perf_counter()
        HorizonPlanner(cost_map, options).solve(estimate, target, kappa=kappa)
        rebuilt.append(time.perf_counter() - begin)
    warm_median = float(np.median(warm)) if warm else float("nan")
    baseline = float(np.median(rebuilt))
    return {
        "build_seconds": fit_seconds + planner.build_seconds,
        "spline_fit_seconds": fit_seconds,
        "first_seconds": first.solve_seconds,
        "first_iterations": first.iterations,
        "warm_median_seconds": warm_median,
        "warm_max_seconds": float(np.max(warm)) if warm else float("nan"),
        "warm_iterations_median": float(np.median(warm_iterations)) if warm else float("nan"),
        "converged_fraction": record.converged_fraction,
        "baseline_seconds": baseline,
        "ratio": baseline / warm_median,
        "intervals": options.intervals,
        "cycles": record.solves,
    }


@benchmark("wake_closed_loop")
def wake_closed_loop() -> dict:
    """``seconds`` (the 15 s closed loop: filter, planning and truth), ``solve_seconds`` (``solve``
    with the spline fit and the NLP build), ``problem_seconds`` (building the problem: cost map,
    filter grid)."""
    from trajopt.problems import load_problem
    from trajopt.solvers import solve

    begin = time.perf_counter()
    problem = load_problem("formation_flight_rhc")
    problem_seconds = time.perf_counter() - begin
    begin = time.perf_counter()
    result = solve(problem, "ipopt")
    solve_seconds = time.perf_counter() - begin
    return {"seconds": result.stats["closed_loop_seconds"], "solve_seconds": solve_seconds,
            "problem_seconds": problem_seconds, "filter_updates": int(result.details.history.times.size),
            "planning_solves": result.extra["ipopt_solves"], "planning_failures": result.extra["ipopt_failures"],
            "slot_miss": result.extra["slot_miss"]}
