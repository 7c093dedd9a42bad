"""Run adaptive missions (Table 1): one, or a seeded Monte Carlo over joblib/dask workers.

The back-end of ``method="mission"`` for any :class:`trajopt.solvers.protocols.MissionProblem`: it flies
``problem.mission()`` once per seed of ``problem.seeds()`` with :func:`trajopt.adaptive.mission.run_mission`
and returns the missions as a :class:`~trajopt.solvers.result.Result`. A Monte Carlo runs through
:func:`trajopt.parallel.parallel_map` (its resume cache is ``cache_dir``); the result does not depend
on the number of workers or the backend. Tables and statistics of the missions are the study's
to draw (its validation and figures).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from trajopt.solvers.options import Options, n_jobs_field, one_of
from trajopt.solvers.protocols import MissionProblem
from trajopt.solvers.result import Result, Status
from trajopt import progress
from trajopt.adaptive.mission import Mission, MissionResult, MissionSummary, run_mission
from trajopt.errors import ProblemTypeError
from trajopt.parallel import BACKENDS, parallel_map

if TYPE_CHECKING:  # xarray is imported by the map of a finished mission
    import xarray as xr

__all__ = ["solve_mission", "MissionOptions", "mission_summary"]



@dataclass(frozen=True)
class MissionOptions(Options):
    """Options of ``method="mission"`` (defaults: the problem's ``solver`` table).

    Attributes
    ----------
    n_jobs : int
        Workers of a Monte Carlo, 1–64 or -1 (all cores).
    backend : str
        A joblib backend in :data:`trajopt.parallel.BACKENDS` (``"dask"`` needs a ``distributed`` client).
    cache_dir : str
        Resume cache of a Monte Carlo (empty: none).
    """

    n_jobs: int = 1
    backend: str = "loky"
    cache_dir: str = ""

    def __post_init__(self) -> None:
        n_jobs_field(self)
        one_of(self, "backend", BACKENDS)
        if not isinstance(self.cache_dir, str):
            raise ProblemTypeError("cache_dir", f"expected a path as a string, got {self.cache_dir!r}")


def mission_summary(args: tuple[Mission, int]) -> MissionSummary:
    """One mission of a Monte Carlo, reduced to its summary (picklable, small)."""
    import multiprocessing

    mission, seed = args
    if multiprocessing.parent_process() is not None:
        import numba

        numba.set_num_threads(1)  # in a worker process the workers are the parallelism
    return run_mission(mission, seed).summary()


def _map(mission: Mission, res: MissionResult) -> xr.Dataset:
    """The metric over the candidates at every optimisation."""
    import xarray as xr

    c = mission.candidates
    name = mission.scoring.metric
    return xr.Dataset({name: (("iteration", "center_distance", "radius"), res.xi_maps)},
                      coords={"iteration": np.arange(1, res.chi.shape[0] + 1), "center_distance": c.center_distances,
                              "radius": c.radii},
                      attrs={"objective": name, "sense": "min",
                             "note": "NaN: candidate not scored by the refined search; inf: unobservable or excluded"})


def _single(problem: MissionProblem, seed: int, t0: float) -> Result:
    mission = problem.mission()
    with progress.bar(mission.iterations, "optimisations", unit="cycle") as bar:
        res = run_mission(mission, seed, on_iteration=lambda done: bar.update(done - bar.n))
    stats = {"wall_time": time.perf_counter() - t0, "evaluations": res.evaluations, "iterations": len(res.chi),
             "method": "mission", "search": f"{mission.candidates.search} (stride {mission.candidates.stride})",
             "seed": seed}
    x = {"center_distance": float(res.chi[-1, 0]), "radius": float(res.chi[-1, 1])}
    return Result(Status.FEASIBLE, f"mission of {len(res.chi)} optimisations completed", x=x,
                  objective=float(res.xi[-1]), stats=stats, map=_map(mission, res), problem=problem, details=res)


def _montecarlo(problem: MissionProblem, seeds: list[int], opts: MissionOptions, t0: float) -> Result:
    mission = problem.mission()
    backend = None if opts.backend == "sequential" else opts.backend
    rows = parallel_map(mission_summary, [(mission, s) for s in seeds], n_jobs=opts.n_jobs, backend=backend,
                        cache_dir=opts.cache_dir or None, desc="missions")
    last = np.array([r.chi[-1] for r in rows])
    stats = {"wall_time": time.perf_counter() - t0, "missions": len(rows), "n_jobs": opts.n_jobs,
             "backend": opts.backend, "method": "mission", "evaluations": int(sum(r.evaluations for r in rows)),
             "seeds": [seeds[0], seeds[-1]]}
    x = {"center_distance": float(np.median(last[:, 0])), "radius": float(np.median(last[:, 1]))}
    return Result(Status.FEASIBLE, f"{len(rows)} missions completed (x: median of the last formations)", x=x,
                  stats=stats, problem=problem, details=rows)


def solve_mission(problem: MissionProblem, **options) -> Result:
    """Fly the problem's mission once per seed: one mission, or a Monte Carlo of them.

    Parameters
    ----------
    problem : trajopt.solvers.protocols.MissionProblem
    **options
        :class:`MissionOptions` (defaults: the problem's ``solver.n_jobs``, ``.backend``,
        ``.cache_dir``).

    Returns
    -------
    Result
        One mission: ``x`` the last formation, ``objective`` its metric, ``map`` the metric over
        the candidates per optimisation, ``details`` the :class:`~trajopt.adaptive.mission.MissionResult`.
        A Monte Carlo: ``x`` the median last formation, ``details`` the list of
        :class:`~trajopt.adaptive.mission.MissionSummary` in seed order.
    """
    spec = getattr(problem, "solver", None)
    opts = MissionOptions.parse("solve(method='mission')", options, n_jobs=getattr(spec, "n_jobs", None),
                                backend=getattr(spec, "backend", None), cache_dir=getattr(spec, "cache_dir", None))
    t0 = time.perf_counter()
    seeds = list(problem.seeds())
    if len(seeds) == 1:
        return _single(problem, seeds[0], t0)
    return _montecarlo(problem, seeds, opts, t0)
