"""The grid search split over joblib workers; the same result as ``grid`` for any ``n_jobs``."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

from trajopt.solvers.grid import assemble, check_candidates, mesh
from trajopt.solvers.options import Options, n_jobs_field, one_of, positive_int
from trajopt.solvers.result import Result
from trajopt.errors import ProblemValueError
from trajopt.parallel import BACKENDS, parallel_map

__all__ = ["solve_parallel", "ParallelOptions"]



@dataclass(frozen=True)
class ParallelOptions(Options):
    """Options of ``method="parallel"``.

    Attributes
    ----------
    n_jobs : int
        Workers, 1–64 or -1 (all cores); never more workers than chunks are started.
    chunks : int, optional
        Number of chunks (default ``4 · n_jobs``, at most one per candidate).
    backend : str
        A joblib backend in :data:`trajopt.parallel.BACKENDS` (``"dask"`` needs a ``distributed`` client).
    """

    n_jobs: int = 2
    chunks: int | None = None
    backend: str = "loky"

    def __post_init__(self) -> None:
        n_jobs_field(self)
        if self.chunks is not None:
            positive_int(self, "chunks")
        one_of(self, "backend", BACKENDS)


def _evaluate_chunk(args):
    problem, points = args
    import numba

    numba.set_num_threads(1)  # one compiled thread per worker: the workers are the parallelism
    return problem.evaluate(points)


def solve_parallel(problem, **options) -> Result:
    """Exhaustive search with candidates split into chunks evaluated by ``n_jobs`` workers.

    Parameters
    ----------
    problem : trajopt.solvers.protocols.GridProblem
    **options
        :class:`ParallelOptions` (``n_jobs`` defaults to the problem's ``solver.n_jobs``).
    """
    default_jobs = getattr(getattr(problem, "solver", None), "n_jobs", None)
    try:
        opts = ParallelOptions.parse("solve(method='parallel')", options, n_jobs=default_jobs)
    except ProblemValueError as exc:
        if exc.field != "n_jobs" or options.get("n_jobs") is not None:
            raise
        raise ProblemValueError("solver.n_jobs", str(exc).split(": ", 1)[1]) from None  # the file's value
    t0 = time.perf_counter()
    grid = problem.decision_grid()
    check_candidates(grid)
    pts = mesh(grid)
    m = len(next(iter(pts.values())))
    workers = opts.n_jobs if opts.n_jobs > 0 else (os.cpu_count() or 1)
    k = max(1, min(m, opts.chunks or 4 * workers))
    bounds = np.linspace(0, m, k + 1).astype(int)
    parts = [(problem, {n: v[a:b] for n, v in pts.items()}) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
    n_jobs = min(workers, len(parts))  # never more workers than chunks
    out = parallel_map(_evaluate_chunk, parts, n_jobs=n_jobs, backend=opts.backend, desc="candidate chunks")
    values = {name: np.concatenate([o[0][name] for o in out]) for name in out[0][0]}
    status = np.concatenate([o[1] for o in out])
    return assemble(problem, grid, values, status, time.perf_counter() - t0, "parallel",
                    {"n_jobs": n_jobs, "chunks": len(parts)})
