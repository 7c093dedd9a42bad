"""Exhaustive search over a decision grid, vectorised across candidates."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from trajopt.solvers.options import Options
from trajopt.solvers.result import Result, Status
from trajopt.errors import CANDIDATE_BUDGET, check_budget

__all__ = ["solve_grid", "GridOptions", "mesh", "assemble", "check_candidates", "evaluate_in_chunks"]

#: Seconds one compiled call should take at most, so that Ctrl-C is seen between calls.
CHUNK_SECONDS = 0.5
#: Candidates of the first call, which measures the cost of one candidate.
FIRST_CHUNK = 64


@dataclass(frozen=True)
class GridOptions(Options):
    """The grid search has no options: every candidate is evaluated in one vectorised call."""


def check_candidates(grid: dict[str, np.ndarray]) -> int:
    """Refuse a decision grid with more candidates than :data:`trajopt.errors.CANDIDATE_BUDGET`.

    Called before the candidates are meshed (nothing of their size allocated yet).

    Raises
    ------
    trajopt.errors.ProblemValueError
        Field ``decision``, with the count of every decision variable.
    """
    count = int(np.prod([len(v) for v in grid.values()], dtype=object)) if grid else 1
    counts = " x ".join(f"{k} {len(v)}" for k, v in grid.items())
    if count > CANDIDATE_BUDGET:
        check_budget("decision", count, limit=CANDIDATE_BUDGET, what=f"candidates ({counts})")
    return count


def evaluate_in_chunks(problem, pts: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """``problem.evaluate(pts)`` in consecutive chunks, returning to Python between them.

    Compiled parallel regions do not see Ctrl-C; chunks sized to take about
    :data:`CHUNK_SECONDS` each let an interrupt stop the search within about that time. Each
    candidate is evaluated independently, so the values equal one call on all of them.
    """
    from trajopt.parallel import progress_bar

    m = len(next(iter(pts.values()))) if pts else 0
    parts: list[tuple[dict[str, np.ndarray], np.ndarray]] = []
    a, size = 0, FIRST_CHUNK
    with progress_bar(m, "candidates") as bar:
        while a < m:
            b = min(m, a + size)
            t0 = time.perf_counter()
            parts.append(problem.evaluate({k: v[a:b] for k, v in pts.items()}))
            per = (time.perf_counter() - t0) / (b - a)
            size = max(FIRST_CHUNK, int(CHUNK_SECONDS / per) if per > 0 else m)
            bar.update(b - a)
            a = b
    if len(parts) == 1:
        return parts[0][0], np.asarray(parts[0][1])
    values = {name: np.concatenate([p[0][name] for p in parts]) for name in parts[0][0]}
    return values, np.concatenate([np.asarray(p[1]) for p in parts])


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
    """Evaluate every grid candidate (vectorised, in chunks) and return the best.

    Parameters
    ----------
    problem : trajopt.solvers.protocols.GridProblem
    **options
        None are accepted (:class:`GridOptions`).
    """
    GridOptions.parse("solve(method='grid')", options)
    t0 = time.perf_counter()
    grid = problem.decision_grid()
    check_candidates(grid)
    values, status = evaluate_in_chunks(problem, mesh(grid))
    return assemble(problem, grid, values, np.asarray(status), time.perf_counter() - t0, "grid")
