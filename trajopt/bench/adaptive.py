"""Benchmarks ``adaptive_mission`` and ``montecarlo_400`` (Chapter 5 adaptive sampling).

``adaptive_mission`` times one mission of ``problems/adaptive_moderate.toml`` (n = 5, nine
optimisations, radius fixed) after a warm-up that compiles the kernels. ``montecarlo_400``
times a subset of the 400-mission Monte Carlo of ``problems/adaptive_montecarlo.toml`` (centre
distance and radius free) on two joblib workers and extrapolates to 400 missions.
"""

from __future__ import annotations

import time

from trajopt.bench import benchmark


@benchmark("adaptive_mission")
def adaptive_mission() -> dict:
    from problems import load_problem
    from solvers import solve

    problem = load_problem("adaptive_moderate")
    warm = load_problem("adaptive_moderate", ["algorithm.duration=150.0"])
    solve(warm)
    t0 = time.perf_counter()
    result = solve(problem)
    seconds = time.perf_counter() - t0
    return {"seconds": seconds, "evaluations": result.stats["evaluations"], "optimisations": result.stats["iterations"],
            "vehicles": problem.vehicles.n, "search": result.stats["search"],
            "problem": "problems/adaptive_moderate.toml"}


@benchmark("montecarlo_400")
def montecarlo_400(subset: int = 8) -> dict:
    from problems import load_problem
    from solvers import solve

    problem = load_problem("adaptive_montecarlo", [f"montecarlo.missions={subset}"])
    t0 = time.perf_counter()
    result = solve(problem, n_jobs=2, cache_dir="")
    seconds = time.perf_counter() - t0
    return {"seconds": seconds * 400 / subset, "measured_seconds": seconds, "measured_missions": subset,
            "extrapolated": f"measured on {subset} missions with 2 workers, scaled linearly to 400",
            "mission_seconds_mean": sum(r.seconds for r in result.details) / len(result.details),
            "problem": "problems/adaptive_montecarlo.toml"}
