"""Benchmarks ``adaptive_mission``, ``adaptive_mission_cpu``, ``montecarlo_400`` and ``montecarlo_400_full`` (Chapter 5).

``adaptive_mission`` times one mission of ``problems/adaptive_moderate.toml`` (n = 5, nine
optimisations, radius fixed) after a warm-up that compiles the kernels, with an empty shared
score cache (:data:`trajopt.adaptive.mission.SHARED_SCORES`: nothing a previous mission scored is
reused), against, in the same run, the path it replaces (``run_mission(reference=True,
shared_scores=False)``: one measurement at a time, the dense filter normalisation) and the direct
reference update of the filter (``estimator.update = "direct"``), and says whether all chose the
same formations and estimates. ``adaptive_mission_cpu`` flies the first missions of
``problems/adaptive_montecarlo.toml`` one after another in this process, by the fast path (the
shared cache emptied first) and by the reference path, and reports CPU seconds per mission of
each. ``montecarlo_400`` times a subset of the 400-mission Monte Carlo of that file on two joblib
workers, after a few warm-up missions on the same workers, and extrapolates to 400 missions; ``montecarlo_400_full`` flies all 400. Every entry
reports the 1-minute load average before and after it: the machine may be shared.
"""

from __future__ import annotations

import dataclasses
import time

from trajopt.app.bench.core import benchmark, load_average


def _timed_mission(mission, seed: int, **path) -> tuple[float, float, object]:
    from trajopt.adaptive.mission import SHARED_SCORES, run_mission

    SHARED_SCORES.clear()
    t0, c0 = time.perf_counter(), time.process_time()
    res = run_mission(mission, seed, **path)
    return time.perf_counter() - t0, time.process_time() - c0, res


_REFERENCE = {"reference": True, "shared_scores": False}


def _same(a, b) -> dict:
    import numpy as np

    return {"same_formations": bool(np.array_equal(a.chi, b.chi)),
            "same_estimates": bool(np.array_equal(a.estimates, b.estimates))}


@benchmark("adaptive_mission")
def adaptive_mission() -> dict:
    from trajopt.problems import load_problem

    problem = load_problem("adaptive_moderate")
    seed = int(problem.seeds()[0])
    mission = problem.mission()
    direct = dataclasses.replace(mission, estimator=dataclasses.replace(mission.estimator, update="direct"))
    warm = load_problem("adaptive_moderate", ["algorithm.duration=150.0"]).mission()
    load_before = load_average()
    for m in (warm, dataclasses.replace(warm, estimator=dataclasses.replace(warm.estimator, update="direct"))):
        _timed_mission(m, seed)
        _timed_mission(m, seed, **_REFERENCE)
    seconds, cpu, fast = _timed_mission(mission, seed)
    before, before_cpu, ref = _timed_mission(mission, seed, **_REFERENCE)
    baseline, baseline_cpu, slow = _timed_mission(direct, seed, **_REFERENCE)
    same_ref, same_direct = _same(fast, ref), _same(fast, slow)
    return {"seconds": seconds, "cpu_seconds": cpu, "baseline_seconds": baseline, "baseline_cpu_seconds": baseline_cpu,
            "ratio": baseline / seconds, "baseline": "estimator.update = 'direct' (residual at every grid node), "
                                                     "reference steps",
            "reference_path_seconds": before, "reference_path_cpu_seconds": before_cpu,
            "reference_path": "run_mission(reference=True, shared_scores=False): the path before the fast steps",
            "shared_cache": "emptied before each timed mission",
            "same_formations": same_ref["same_formations"] and same_direct["same_formations"],
            "same_estimates": same_ref["same_estimates"] and same_direct["same_estimates"],
            "evaluations": fast.evaluations, "optimisations": int(len(fast.chi)), "vehicles": mission.fleet.n,
            "search": f"{mission.candidates.search} (stride {mission.candidates.stride})",
            "load_average_1min": [load_before, load_average()], "problem": "problems/adaptive_moderate.toml"}


@benchmark("adaptive_mission_cpu")
def adaptive_mission_cpu(missions: int = 8) -> dict:
    """CPU seconds per Monte Carlo mission, flown in this process one after another: fast path against reference."""
    import numpy as np

    from trajopt.problems import load_problem
    from trajopt.adaptive.mission import SHARED_SCORES, run_mission

    problem = load_problem("adaptive_montecarlo")
    mission, seeds = problem.mission(), problem.seeds()[:missions]
    warm = load_problem("adaptive_montecarlo", ["algorithm.duration=150.0"]).mission()
    run_mission(warm, seeds[0])
    run_mission(warm, seeds[0], **_REFERENCE)
    load_before = load_average()
    out = {}
    for name, path in (("fast", {}), ("reference", _REFERENCE)):
        SHARED_SCORES.clear()
        c0, t0 = time.process_time(), time.perf_counter()
        out[name] = [run_mission(mission, s, **path) for s in seeds]
        out[name + "_cpu"] = (time.process_time() - c0) / len(seeds)
        out[name + "_wall"] = (time.perf_counter() - t0) / len(seeds)
    same = all(np.array_equal(a.chi, b.chi) and np.array_equal(a.estimates, b.estimates)
               for a, b in zip(out["fast"], out["reference"]))
    return {"seconds": out["fast_cpu"], "cpu_seconds_per_mission": out["fast_cpu"],
            "baseline_seconds": out["reference_cpu"], "ratio": out["reference_cpu"] / out["fast_cpu"],
            "baseline": "run_mission(reference=True, shared_scores=False), same missions, same process",
            "wall_seconds_per_mission": out["fast_wall"], "baseline_wall_seconds_per_mission": out["reference_wall"],
            "missions": len(seeds), "same_formations_and_estimates": bool(same),
            "load_average_1min": [load_before, load_average()], "problem": "problems/adaptive_montecarlo.toml"}


def _montecarlo(missions: int, warm_up: int = 0) -> dict:
    from trajopt.problems import load_problem
    from trajopt.solvers import solve

    problem = load_problem("adaptive_montecarlo", [f"montecarlo.missions={missions}"])
    if warm_up:  # the same two workers (joblib reuses them) start, load the kernels and score the truth once
        solve(load_problem("adaptive_montecarlo", [f"montecarlo.missions={warm_up}", f"algorithm.seed={10_000}"]),
              n_jobs=2, cache_dir="")
    load_before = load_average()
    t0 = time.perf_counter()
    result = solve(problem, n_jobs=2, cache_dir="")
    seconds = time.perf_counter() - t0
    return {"measured_seconds": seconds, "measured_missions": missions,
            "mission_seconds_mean": sum(r.seconds for r in result.details) / len(result.details),
            "mission_cpu_seconds_mean": sum(r.cpu_seconds for r in result.details) / len(result.details),
            "load_average_1min": [load_before, load_average()], "problem": "problems/adaptive_montecarlo.toml"}


@benchmark("montecarlo_400")
def montecarlo_400(subset: int = 16) -> dict:
    report = _montecarlo(subset, warm_up=4)
    report["seconds"] = report["measured_seconds"] * 400 / subset
    report["extrapolated"] = (f"measured on {subset} missions with 2 workers after 4 warm-up missions on the same "
                              "workers (other seeds: start-up, kernel loading and the truth's scores, which a worker "
                              "of the full run pays once), scaled linearly to 400")
    return report


@benchmark("montecarlo_400_full")
def montecarlo_400_full() -> dict:
    report = _montecarlo(400)
    report["seconds"] = report["measured_seconds"]
    report["extrapolated"] = "no: all 400 missions flown, 2 workers"
    return report
