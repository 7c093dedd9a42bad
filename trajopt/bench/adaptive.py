"""Benchmarks ``adaptive_mission``, ``montecarlo_400`` and ``montecarlo_400_full`` (Chapter 5 adaptive sampling).

``adaptive_mission`` times one mission of ``problems/adaptive_moderate.toml`` (n = 5, nine
optimisations, radius fixed) after a warm-up that compiles the kernels, with the filter's
sufficient-statistics update (``estimator.update = "statistics"``, the default) and, in the same
run, with the direct reference update (``"direct"``), and says whether both chose the same
formations. ``montecarlo_400`` times a subset of the 400-mission Monte Carlo of
``problems/adaptive_montecarlo.toml`` (centre distance and radius free) on two joblib workers and
extrapolates to 400 missions; ``montecarlo_400_full`` flies all 400. Every entry reports the
1-minute load average before and after it: the machine may be shared.
"""

from __future__ import annotations

import dataclasses
import os
import time

from trajopt.bench import benchmark


def _load() -> float:
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:  # pragma: no cover - not available on this platform
        return float("nan")


def _timed_mission(mission, seed: int) -> tuple[float, float, object]:
    from trajopt.adaptive import run_mission

    t0, c0 = time.perf_counter(), time.process_time()
    res = run_mission(mission, seed)
    return time.perf_counter() - t0, time.process_time() - c0, res


@benchmark("adaptive_mission")
def adaptive_mission() -> dict:
    import numpy as np

    from problems import load_problem

    problem = load_problem("adaptive_moderate")
    seed = int(problem.seeds()[0])
    mission = problem.mission()
    reference = dataclasses.replace(mission, estimator=dataclasses.replace(mission.estimator, update="direct"))
    warm = load_problem("adaptive_moderate", ["algorithm.duration=150.0"]).mission()
    load_before = _load()
    for m in (warm, dataclasses.replace(warm, estimator=dataclasses.replace(warm.estimator, update="direct"))):
        _timed_mission(m, seed)
    seconds, cpu, fast = _timed_mission(mission, seed)
    baseline, baseline_cpu, ref = _timed_mission(reference, seed)
    return {"seconds": seconds, "cpu_seconds": cpu, "baseline_seconds": baseline, "baseline_cpu_seconds": baseline_cpu,
            "ratio": baseline / seconds, "baseline": "estimator.update = 'direct' (residual at every grid node)",
            "same_formations": bool(np.array_equal(fast.chi, ref.chi)),
            "same_estimates": bool(np.array_equal(fast.estimates, ref.estimates)),
            "evaluations": fast.evaluations, "optimisations": int(len(fast.chi)), "vehicles": mission.fleet.n,
            "search": f"{mission.candidates.search} (stride {mission.candidates.stride})",
            "load_average_1min": [load_before, _load()], "problem": "problems/adaptive_moderate.toml"}


def _montecarlo(missions: int) -> dict:
    from problems import load_problem
    from solvers import solve

    problem = load_problem("adaptive_montecarlo", [f"montecarlo.missions={missions}"])
    load_before = _load()
    t0 = time.perf_counter()
    result = solve(problem, n_jobs=2, cache_dir="")
    seconds = time.perf_counter() - t0
    return {"measured_seconds": seconds, "measured_missions": missions,
            "mission_seconds_mean": sum(r.seconds for r in result.details) / len(result.details),
            "load_average_1min": [load_before, _load()], "problem": "problems/adaptive_montecarlo.toml"}


@benchmark("montecarlo_400")
def montecarlo_400(subset: int = 16) -> dict:
    report = _montecarlo(subset)
    report["seconds"] = report["measured_seconds"] * 400 / subset
    report["extrapolated"] = f"measured on {subset} missions with 2 workers, scaled linearly to 400"
    return report


@benchmark("montecarlo_400_full")
def montecarlo_400_full() -> dict:
    report = _montecarlo(400)
    report["seconds"] = report["measured_seconds"]
    report["extrapolated"] = "no: all 400 missions flown, 2 workers"
    return report
