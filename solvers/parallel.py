"""The grid search split over joblib workers; the same result as ``grid`` for any ``n_jobs``."""

from __future__ import annotations

import time

import numpy as np

from solvers.grid import assemble, mesh
from solvers.result import Result
from trajopt.errors import ProblemValueError
from trajopt.sweep import parallel_map

__all__ = ["solve_parallel"]


def _evaluate_chunk(args):
    problem, points = args
    import numba

    numba.set_num_threads(1)  # one compiled thread per worker: the workers are the parallelism
    return problem.evaluate(points)


def solve_parallel(problem, *, n_jobs: int | None = None, chunks: int | None = None, backend: str | None = None) -> Result:
    """Exhaustive search with candidates split into chunks evaluated by ``n_jobs`` workers.

    Parameters
    ----------
    n_jobs : int, optional
        Workers (default: the problem's ``solver.n_jobs``).
    chunks : int, optional
        Number of chunks (default ``4 · n_jobs``).
    backend : str, optional
        joblib backend (default loky; ``"dask"`` inside ``joblib.parallel_config(backend="dask")``).
    """
    n_jobs = n_jobs if n_jobs is not None else getattr(getattr(problem, "solver", None), "n_jobs", 2)
    if n_jobs == 0 or n_jobs < -1:
        raise ProblemValueError("n_jobs", f"must be >= 1 or -1, got {n_jobs}")
    t0 = time.perf_counter()
    grid = problem.decision_grid()
    pts = mesh(grid)
    m = len(next(iter(pts.values())))
    workers = n_jobs if n_jobs > 0 else 2
    k = max(1, min(m, chunks or 4 * workers))
    bounds = np.linspace(0, m, k + 1).astype(int)
    parts = [(problem, {n: v[a:b] for n, v in pts.items()}) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
    out = parallel_map(_evaluate_chunk, parts, n_jobs=n_jobs, backend=backend or "loky")
    values = {name: np.concatenate([o[0][name] for o in out]) for name in out[0][0]}
    status = np.concatenate([o[1] for o in out])
    return assemble(problem, grid, values, status, time.perf_counter() - t0, "parallel",
                    {"n_jobs": n_jobs, "chunks": len(parts)})
