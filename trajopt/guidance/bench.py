"""Timing of the receding-horizon planner on a synthetic cost map (for ``trajopt bench``).

:func:`rhc_solve_benchmark` builds the horizon NLP (2.6)/(6.14) on a smooth synthetic map (the
log of a floor plus Gaussians on a 201 × 201 grid over ±2, shaped like the log-xi map of
Fig 6.2: a low valley at the origin, high pockets on the diagonals), then flies a 15-cycle
receding-horizon loop from ``(-0.8, 1.4)`` to ``(pi/4, 0)`` (the §6.5 formation case) with a
noisy estimate, and, in the same process, the baseline of building the NLP afresh every cycle.
It times; it does not assert.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from trajopt.guidance.costmap import CostMap, gaussian_sum_map
from trajopt.guidance.horizon import HorizonOptions, HorizonPlanner
from trajopt.guidance.receding import ControlSegment, RecedingResult, run_receding_horizon

__all__ = ["synthetic_log_xi_map", "rhc_solve_benchmark", "exact_truth"]

_START = (-0.8, 1.4)
_TARGET = (np.pi / 4, 0.0)


def synthetic_log_xi_map(points: int = 201, extent: float = 2.0) -> CostMap:
    """A smooth stand-in for the log-xi map: a valley at the origin, four diagonal pockets.

    Returns
    -------
    CostMap
        ``points`` × ``points`` over ``[-extent, extent]^2``; values between about log 0.1
        and log 4.
    """
    diagonal = [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)]
    return gaussian_sum_map(
        [(0.0, 0.0), *diagonal], [0.8] + [0.3] * 4, [-0.9] + [3.0] * 4,
        floor=1.0, extent=extent, points=points, name="synthetic_log_xi",
    )


def exact_truth(start: np.ndarray, velocity_sign: float = -1.0) -> tuple[Callable[[ControlSegment], np.ndarray], list]:
    """A truth callback flying ``dr/dt = sigma u`` exactly, and the list of states it visits.

    Parameters
    ----------
    start : array_like, shape (2,)
        True initial relative position.
    velocity_sign : float
        sigma of (6.13).

    Returns
    -------
    step : callable ``(segment) -> ndarray (2,)``
        Advances the truth over the segment and returns it.
    visited : list of ndarray (2,)
        ``[start, after cycle 0, after cycle 1, ...]``, appended as the loop runs.
    """
    visited = [np.asarray(start, dtype=float)]

    def step(segment: ControlSegment) -> np.ndarray:
        moved = velocity_sign * np.sum(np.diff(segment.times)[:, None] * segment.controls, axis=0)
        visited.append(visited[-1] + moved)
        return visited[-1]

    return step, visited


def _noisy_loop(planner: HorizonPlanner, cycles: int, kappa: float, noise: float, seed: int) -> RecedingResult:
    """The receding loop on the exact truth with a Gaussian-noise estimate of it."""
    rng = np.random.default_rng(seed)
    step, visited = exact_truth(_START, planner.options.velocity_sign)
    (y0, y1), (z0, z1) = planner.cost_map.bounds

    def estimate(t: float) -> np.ndarray:
        guess = visited[-1] + (rng.normal(0.0, noise, 2) if t > 0 else 0.0)
        return np.clip(guess, [y0, z0], [y1, z1])

    return run_receding_horizon(
        planner, estimate, step, target=_TARGET, t_final=float(cycles), t_execute=1.0, kappa=kappa
    )


def _rebuild_baseline(cost_map: CostMap, options: HorizonOptions, estimates: np.ndarray, kappa: float) -> np.ndarray:
    """Per-cycle seconds of building a planner afresh (spline already fitted) and solving cold."""
    seconds = []
    for estimate in estimates:
        start = time.perf_counter()
        HorizonPlanner(cost_map, options).solve(estimate, _TARGET, kappa=kappa)
        seconds.append(time.perf_counter() - start)
    return np.array(seconds)


def rhc_solve_benchmark(
    *, intervals: int = 50, cycles: int = 15, kappa: float = 2.0, points: int = 201, noise: float = 0.02,
    seed: int = 0,
) -> dict:
    """Build, first-solve, warm-solve and rebuild-every-cycle times of the horizon planner.

    Parameters
    ----------
    intervals : int
        N of the transcription.
    cycles : int
        Planning cycles of T_e = 1 s (T_f = 5 s, |u_y|, |u_z| <= 0.7).
    kappa : float
        Map-cost weight (2 in §6.5).
    points : int
        Grid points per axis of the synthetic map.
    noise : float
        Standard deviation of the estimate's error (position units).
    seed : int

    Returns
    -------
    dict
        ``build_seconds`` (spline fit + NLP + both solvers), ``spline_fit_seconds`` (the
        B-spline fit alone), ``first_seconds`` (first cold
        solve), ``warm_median_seconds`` (median over the warm-started cycles of the loop),
        ``converged_fraction`` (of the loop's solves), ``baseline_seconds`` (median per cycle
        of building the NLP and its solvers afresh on the fitted spline and solving cold,
        same estimates), ``ratio``
        (baseline / warm), ``cold_median_seconds`` (cold solves of the same estimates on the
        built planner), ``warm_iterations_median``, ``cold_iterations_median``,
        ``intervals``, ``cycles``.
    """
    cost_map = synthetic_log_xi_map(points)
    start = time.perf_counter()
    cost_map.spline  # noqa: B018 - fit (and cache) the B-spline, timed on its own
    fit_seconds = time.perf_counter() - start
    options = HorizonOptions(intervals=intervals, horizon=5.0, u_max=0.7, kappa=kappa)
    planner = HorizonPlanner(cost_map, options)
    first = planner.solve(_START, _TARGET, kappa=kappa)
    result = _noisy_loop(planner, cycles, kappa, noise, seed)
    warm = [r for r in result.records if r.warm]
    cold = [planner.solve(r.estimate, _TARGET, kappa=kappa) for r in result.records]
    baseline = _rebuild_baseline(cost_map, options, result.estimates, kappa)
    warm_median = float(np.median([r.solve_seconds for r in warm])) if warm else float("nan")
    return {
        "build_seconds": fit_seconds + planner.build_seconds,
        "spline_fit_seconds": fit_seconds,
        "first_seconds": first.solve_seconds,
        "warm_median_seconds": warm_median,
        "converged_fraction": result.converged_fraction,
        "baseline_seconds": float(np.median(baseline)),
        "ratio": float(np.median(baseline)) / warm_median,
        "cold_median_seconds": float(np.median([p.solve_seconds for p in cold])),
        "warm_iterations_median": float(np.median([r.iterations for r in warm])) if warm else float("nan"),
        "cold_iterations_median": float(np.median([p.iterations for p in cold])),
        "intervals": intervals,
        "cycles": cycles,
    }
