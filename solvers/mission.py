"""Run adaptive missions (Table 1): one, or a seeded Monte Carlo over joblib/dask workers."""

from __future__ import annotations

import multiprocessing
import time

import numpy as np
import xarray as xr

from solvers.result import Result, Status
from trajopt.adaptive import MissionSettings, run_mission
from trajopt.errors import ProblemValueError
from trajopt.sweep import parallel_map

__all__ = ["solve_mission", "mission_summary"]


def mission_summary(args: tuple[MissionSettings, int]) -> dict:
    """One mission reduced to what the Monte Carlo statistics need (picklable, small)."""
    settings, seed = args
    if multiprocessing.parent_process() is not None:
        import numba

        numba.set_num_threads(1)  # in a worker process the workers are the parallelism
    t0 = time.perf_counter()
    res = run_mission(settings, seed)
    return {"seed": seed, "chi": res.chi, "feasible_true": res.feasible_true,
            "feasible_estimated": res.feasible_estimated, "final_map": res.final_map,
            "final_error": res.final_error, "seconds": time.perf_counter() - t0, "evaluations": res.evaluations}


def _iterations(problem, res) -> list[dict]:
    r_max = problem.flow.r_max
    out = []
    for i, (d, a) in enumerate(res.chi):
        est = res.estimates[i]
        out.append({"iteration": i + 1, "t": i * problem.observability.horizon, "center_distance": float(d),
                    "radius": float(a), "center_distance_over_r_max": float(d / r_max), "radius_over_r_max": float(a / r_max),
                    "feasible_under_estimate": bool(res.feasible_estimated[i]),
                    "feasible_under_truth": bool(res.feasible_true[i]),
                    "estimate": {"r_max": float(est[0]), "v_max": float(est[1]), "mu": float(est[2])}})
    return out


def _single(problem, t0: float) -> Result:
    settings = problem.settings()
    res = run_mission(settings, problem.mission.seed)
    maps = np.stack(res.xi_maps)
    ds = xr.Dataset({problem.objective_metric: (("iteration", "center_distance", "radius"), maps)},
                    coords={"iteration": np.arange(1, maps.shape[0] + 1), "center_distance": settings.center_distances,
                            "radius": settings.radii},
                    attrs={"study": problem.study, "objective": problem.objective_metric, "sense": "min",
                           "note": "NaN: candidate not scored by the refined search; inf: unobservable or excluded"})
    last = maps[-1]
    i = np.unravel_index(np.nanargmin(np.where(np.isnan(last), np.inf, last)), last.shape)
    grid = problem.settings().grid()
    cell = {n: float(np.diff(ax).mean()) for n, ax in zip(("r_max", "v_max", "mu"), grid.axes)}
    err_cells = {k: abs(v) / cell[k] for k, v in res.final_error.items()}
    extra = {"iterations": _iterations(problem, res), "estimate": res.final_map, "estimate_error": res.final_error,
             "estimate_error_cells": err_cells, "truth": {"r_max": problem.flow.r_max, "v_max": problem.flow.v_max,
                                                          "mu": problem.flow.mu},
             "mission": {"seed": problem.mission.seed, "scoring": problem.mission.scoring,
                         "hysteresis": problem.mission.hysteresis, "feasibility": problem.mission.feasibility,
                         "search": problem.mission.search}}
    stats = {"wall_time": time.perf_counter() - t0, "evaluations": res.evaluations, "iterations": len(res.chi),
             "method": "mission", "search": f"{problem.mission.search} (stride {problem.mission.stride})"}
    x = {"center_distance": float(res.chi[-1, 0]), "radius": float(res.chi[-1, 1])}
    return Result(Status.FEASIBLE, f"mission of {len(res.chi)} optimisations completed", x=x,
                  objective=float(last[i]), stats=stats, map=ds, problem=problem, extra=extra, details=res)


def _montecarlo(problem, t0: float, n_jobs: int, backend: str | None, cache_dir: str | None) -> Result:
    settings = problem.settings()
    mc = problem.montecarlo
    seeds = [problem.mission.seed + k for k in range(mc.missions)]
    backend = None if backend == "sequential" else backend
    rows = parallel_map(mission_summary, [(settings, s) for s in seeds], n_jobs=n_jobs, backend=backend,
                        cache_dir=cache_dir or None)
    r_max = problem.flow.r_max
    chi = np.stack([r["chi"] for r in rows]) / r_max          # (missions, I, 2)
    feas = np.stack([r["feasible_true"] for r in rows])       # (missions, I)
    iters = [{"iteration": i + 1,
              "center_distance_over_r_max": {"mean": float(chi[:, i, 0].mean()), "std": float(chi[:, i, 0].std())},
              "radius_over_r_max": {"mean": float(chi[:, i, 1].mean()), "std": float(chi[:, i, 1].std())},
              "infeasible_under_truth_fraction": float(1 - feas[:, i].mean())}
             for i in range(chi.shape[1])]
    est = {k: float(np.mean([r["final_map"][k] for r in rows])) for k in ("r_max", "v_max", "mu")}
    err = {k: float(np.sqrt(np.mean([r["final_error"][k] ** 2 for r in rows]))) for k in ("r_max", "v_max", "mu")}
    seconds = [r["seconds"] for r in rows]
    hist, de, ae = np.histogram2d(chi[:, :, 0].ravel(), chi[:, :, 1].ravel(), bins=(20, 10))
    extra = {"iterations": iters, "estimate": est, "estimate_rms_error": err,
             "montecarlo": {"missions": len(rows), "seeds": [seeds[0], seeds[-1]],
                            "infeasible_under_truth_fraction": float(1 - feas.mean()),
                            "mission_seconds": {"mean": float(np.mean(seconds)), "max": float(np.max(seconds))},
                            "histogram": {"counts": hist.astype(int).tolist(), "center_distance_over_r_max_edges": de.tolist(),
                                          "radius_over_r_max_edges": ae.tolist()}}}
    stats = {"wall_time": time.perf_counter() - t0, "missions": len(rows), "n_jobs": n_jobs,
             "backend": backend or "loky", "method": "mission",
             "evaluations": int(sum(r["evaluations"] for r in rows))}
    x = {"center_distance": float(np.median(chi[:, -1, 0]) * r_max), "radius": float(np.median(chi[:, -1, 1]) * r_max)}
    return Result(Status.FEASIBLE, f"{len(rows)} missions completed (x: median of the last formations)", x=x,
                  stats=stats, problem=problem, extra=extra, details=rows)


def solve_mission(problem, *, n_jobs: int | None = None, backend: str | None = None, cache_dir: str | None = None) -> Result:
    """Run the problem's mission, or its Monte Carlo when ``montecarlo.missions > 1``.

    Parameters
    ----------
    n_jobs, backend, cache_dir
        Override ``montecarlo.n_jobs``, ``.backend`` and ``.cache_dir`` (the resume cache).
    """
    if getattr(problem, "kind", None) != "mission":
        raise ProblemValueError("solver.method", "'mission' applies to adaptive-sampling studies only")
    t0 = time.perf_counter()
    mc = problem.montecarlo
    if mc.missions == 1:
        return _single(problem, t0)
    return _montecarlo(problem, t0, n_jobs or mc.n_jobs, backend or mc.backend, cache_dir or mc.cache_dir)
