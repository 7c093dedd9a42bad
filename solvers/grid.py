"""Exhaustive search over a decision grid, vectorised across candidates."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from solvers.options import Options
from solvers.result import Result, Status

__all__ = ["solve_grid", "GridOptions", "mesh", "assemble"]


@dataclass(frozen=True)
class GridOptions(Options):
    """The grid search has no options: every candidate is evaluated in one vectorised call."""


def mesh(grid: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """All combinations of the decision grids, flattened (``indexing="ij"``)."""
    arrays = np.meshgrid(*grid.values(), indexing="ij")
    return {k: a.ravel() for k, a in zip(grid, arrays)}


def assemble(problem, grid: dict[str, np.ndarray], values: dict[str, np.ndarray], status: np.ndarray,
             elapsed: float, method: str, extra_stats: dict | None = None) -> Result:
    """Pick the best candidate and build the Result with its map."""
    import xarray as xr

    shape = tuple(len(v) for v in grid.values())
    obj = np.asarray(values[problem.objective_metric], dtype=float)
    better = obj if problem.sense == "min" else -obj
    usable = (status == 0) & np.isfinite(better)
    coords = {k: v for k, v in grid.items()}
    data = {m: (tuple(grid), np.asarray(v, dtype=float).reshape(shape)) for m, v in values.items()}
    data["status"] = (tuple(grid), np.asarray(status).reshape(shape))
    ds = xr.Dataset(data, coords=coords, attrs={"study": problem.study, "objective": problem.objective_metric,
                                                "sense": problem.sense})
    pts = mesh(grid)
    stats = {"evaluations": int(obj.size), "wall_time": elapsed, "method": method,
             "usable_candidates": int(usable.sum()), "flagged_candidates": int((status != 0).sum())}
    stats.update(extra_stats or {})
    if not usable.any():
        return Result(Status.INFEASIBLE, "no candidate has a finite objective with a valid simulation "
                      f"({int((status != 0).sum())} flagged, {int((~np.isfinite(obj)).sum())} non-finite)",
                      stats=stats, map=ds, problem=problem)
    i = int(np.argmin(np.where(usable, better, np.inf)))
    x = {k: float(v[i]) for k, v in pts.items()}
    msg = f"best of {int(usable.sum())} usable grid candidates"
    return Result(Status.OPTIMAL, msg, x=x, objective=float(obj[i]), stats=stats, map=ds, problem=problem)


def solve_grid(problem, **options) -> Result:
    """Evaluate every grid candidate in one vectorised call and return the best.

    Parameters
    ----------
    problem : solvers.protocols.GridProblem
    **options
        None are accepted (:class:`GridOptions`).
    """
    GridOptions.parse("solve(method='grid')", options)
    t0 = time.perf_counter()
    grid = problem.decision_grid()
    values, status = problem.evaluate(mesh(grid))
    return assemble(problem, grid, values, np.asarray(status), time.perf_counter() - t0, "grid")
