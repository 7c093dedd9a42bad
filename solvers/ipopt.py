"""IPOPT through CasADi on a smooth surrogate of the objective over continuous decisions.

The observability objective is a simulation, not an algebraic expression, so IPOPT works on a
smooth representation of it: the objective is evaluated on a coarse grid spanning the bounds
of the varying decisions, its logarithm fitted by a CasADi ``bspline`` interpolant (``linear``
can stall IPOPT), and IPOPT minimises the spline from the best grid point. The spline is then
refitted on a finer grid around IPOPT's answer (``refine`` rounds), and the final point is
re-evaluated by the true objective, which is what the Result reports.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from trajopt.solvers.grid import mesh
from trajopt.solvers.options import Options, positive_float
from trajopt.solvers.result import Result, Status
from trajopt import progress
from trajopt.errors import ProblemTypeError, ProblemValueError

__all__ = ["solve_ipopt", "IpoptOptions", "IPOPT_STATUS"]


@dataclass(frozen=True)
class IpoptOptions(Options):
    """Options of ``method="ipopt"``.

    Attributes
    ----------
    coarse : int
        Points per varying decision of the initial surrogate grid (4–201; ≥ 4 for a cubic spline).
    refine : int
        Rounds of refitting (0–10), each on a grid spanning ± two spacings of the previous one
        around the current point.
    refine_points : int
        Points per decision of each refinement grid (4–101).
    starts : int
        IPOPT runs from the best distinct coarse-grid points (1–20); the best re-evaluated answer
        is returned.
    max_iter, tol, print_level
        IPOPT's own options (``max_iter`` ≥ 0, ``tol`` > 0, ``print_level`` 0–12).
    """

    coarse: int = 17
    refine: int = 2
    refine_points: int = 9
    starts: int = 3
    max_iter: int = 200
    tol: float = 1e-8
    print_level: int = 0

    def __post_init__(self) -> None:
        for name, lo, hi in (("coarse", 4, 201), ("refine", 0, 10), ("refine_points", 4, 101), ("starts", 1, 20),
                             ("max_iter", 0, 100_000), ("print_level", 0, 12)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int):
                raise ProblemTypeError(name, f"expected an integer, got {v!r}")
            if not lo <= v <= hi:
                raise ProblemValueError(name, f"must be in [{lo}, {hi}], got {v}")
        positive_float(self, "tol")

#: IPOPT's return_status → trajopt Status
IPOPT_STATUS = {
    "Solve_Succeeded": Status.OPTIMAL,
    "Solved_To_Acceptable_Level": Status.FEASIBLE,
    "Feasible_Point_Found": Status.FEASIBLE,
    "Infeasible_Problem_Detected": Status.INFEASIBLE,
    "Maximum_Iterations_Exceeded": Status.ITERATION_LIMIT,
    "Maximum_CpuTime_Exceeded": Status.TIME_LIMIT,
    "Maximum_WallTime_Exceeded": Status.TIME_LIMIT,
    "Restoration_Failed": Status.SOLVER_ERROR,
    "Error_In_Step_Computation": Status.SOLVER_ERROR,
    "Invalid_Number_Detected": Status.SOLVER_ERROR,
    "Search_Direction_Becomes_Too_Small": Status.FEASIBLE,
    "Diverging_Iterates": Status.SOLVER_ERROR,
    "User_Requested_Stop": Status.SOLVER_ERROR,
    "Not_Enough_Degrees_Of_Freedom": Status.INVALID_PROBLEM,
    "Invalid_Problem_Definition": Status.INVALID_PROBLEM,
    "Invalid_Option": Status.INVALID_PROBLEM,
    "Internal_Error": Status.SOLVER_ERROR,
}


def _surrogate_values(problem, grid: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Objective on the grid and which candidates are usable (valid simulation, finite value)."""
    values, status = problem.evaluate(mesh(grid))
    obj = np.asarray(values[problem.objective_metric], dtype=float)
    return obj, (np.asarray(status) == 0) & np.isfinite(obj)


def _fit(problem, grid, obj, usable, varying):
    """Log-objective (sign-adjusted to minimisation) on the grid, unusable cells set high."""
    if problem.sense == "min":
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.log(np.where(usable & (obj > 0), obj, np.nan))
    else:
        f = -np.where(usable, obj, np.nan)
    finite = np.isfinite(f)
    if not finite.any():
        return None, f
    hi = np.nanmax(f) + 0.5 * (np.nanmax(f) - np.nanmin(f) + 1.0)
    f = np.where(finite, f, hi)
    shape = tuple(len(grid[k]) for k in grid)
    fv = f.reshape(shape)
    axes = [grid[k] for k in varying]
    fv = fv.reshape(tuple(len(a) for a in axes))
    import casadi as ca

    interp = ca.interpolant("surrogate", "bspline", axes, fv.ravel(order="F"))
    return interp, f


def _ipopt(interp, x0, lo, hi, *, max_iter, tol, print_level):
    import casadi as ca

    x = ca.MX.sym("x", len(x0))
    solver = ca.nlpsol("ipopt", "ipopt", {"x": x, "f": interp(x)},
                       {"ipopt.print_level": print_level, "print_time": False, "ipopt.max_iter": max_iter,
                        "ipopt.tol": tol, "ipopt.sb": "yes"})
    sol = solver(x0=x0, lbx=lo, ubx=hi)
    st = solver.stats()
    return np.asarray(sol["x"]).ravel(), st.get("return_status", "unknown"), int(st.get("iter_count", 0))


def _starts(f: np.ndarray, pts: dict, varying: list[str], spacing: np.ndarray, k: int) -> list[np.ndarray]:
    """Up to ``k`` best grid points at least two spacings apart (multi-start points)."""
    order = np.argsort(f)
    chosen: list[np.ndarray] = []
    for i in order:
        if not np.isfinite(f[i]):
            break
        p = np.array([pts[v][i] for v in varying])
        if all(np.any(np.abs(p - c) > 2 * spacing + 1e-12) for c in chosen):
            chosen.append(p)
        if len(chosen) == k:
            break
    return chosen


def solve_ipopt(problem, **options) -> Result:
    """Minimise the problem's objective over the bounds of its varying decisions with IPOPT.

    Parameters
    ----------
    problem : trajopt.solvers.protocols.GridProblem
    **options
        :class:`IpoptOptions`.
    """
    o = IpoptOptions.parse("solve(method='ipopt')", options)
    coarse, refine, refine_points, starts = o.coarse, o.refine, o.refine_points, o.starts
    t0 = time.perf_counter()
    full = problem.decision_grid()
    varying = [k for k, v in full.items() if v.size > 1]
    fixed = {k: float(v[0]) for k, v in full.items() if v.size == 1}
    if not varying:
        raise ProblemValueError("decision", "ipopt needs at least one decision given as a range {start, stop, num}")
    lo = np.array([full[k].min() for k in varying])
    hi = np.array([full[k].max() for k in varying])
    opts = dict(max_iter=o.max_iter, tol=o.tol, print_level=o.print_level)
    evaluations, iterations = 0, 0

    def fit_on(spans):
        nonlocal evaluations
        grid = {k: (spans[varying.index(k)] if k in varying else np.array([fixed[k]])) for k in full}
        obj, usable = _surrogate_values(problem, grid)
        evaluations += obj.size
        interp, f = _fit(problem, grid, obj, usable, varying)
        return grid, interp, f

    spans0 = [np.linspace(lo[i], hi[i], coarse) for i in range(len(varying))]
    grid, interp0, f0 = fit_on(spans0)
    stats = {"method": "ipopt", "surrogate": f"bspline of the log objective; {coarse}-point grid, "
                                             f"{refine} refinement(s) of {refine_points} points, {starts} start(s)"}
    if interp0 is None:
        stats.update(evaluations=evaluations, wall_time=time.perf_counter() - t0)
        return Result(Status.INFEASIBLE, "no usable candidate on the surrogate grid", stats=stats, problem=problem)
    spacing0 = np.array([s[1] - s[0] for s in spans0])
    runs = []
    bar = progress.bar(starts * (1 + refine), "IPOPT solves", unit="solve")  # drawn on a terminal only
    for x0 in _starts(f0, mesh(grid), varying, spacing0, starts):
        x, status, it = _ipopt(interp0, x0, lo, hi, **opts)
        bar.update(1)
        iterations += it
        statuses = [status]
        spacing = spacing0
        for _ in range(refine):
            spans = [np.linspace(max(lo[i], x[i] - 2 * spacing[i]), min(hi[i], x[i] + 2 * spacing[i]), refine_points)
                     for i in range(len(varying))]
            spacing = np.array([s[1] - s[0] for s in spans])
            _, interp, _ = fit_on(spans)
            if interp is None:
                break
            box_lo = np.array([s.min() for s in spans])
            box_hi = np.array([s.max() for s in spans])
            x, status, it = _ipopt(interp, x, box_lo, box_hi, **opts)
            bar.update(1)
            iterations += it
            statuses.append(status)
        runs.append((x, statuses))
    bar.close()
    points = {k: (np.array([fixed[k]] * len(runs)) if k in fixed else np.array([r[0][varying.index(k)] for r in runs]))
              for k in full}
    values, vstatus = problem.evaluate(points)
    evaluations += len(runs)
    obj = np.asarray(values[problem.objective_metric], dtype=float)
    score = np.where((np.asarray(vstatus) == 0) & np.isfinite(obj), obj if problem.sense == "min" else -obj, np.inf)
    best = int(np.argmin(score))
    final_status = runs[best][1][-1]
    stats.update(evaluations=evaluations, iterations=iterations, wall_time=time.perf_counter() - t0,
                 return_status=final_status, return_status_per_round=runs[best][1],
                 starts=[{k: float(v[i]) for k, v in points.items()} | {"objective": float(obj[i])} for i in range(len(runs))])
    x_best = {k: float(v[best]) for k, v in points.items()}
    if not np.isfinite(score[best]):
        return Result(Status.INFEASIBLE, "no IPOPT answer is usable when simulated", x=x_best, stats=stats, problem=problem)
    status = IPOPT_STATUS.get(final_status, Status.SOLVER_ERROR)
    msg = f"IPOPT {final_status} on the surrogate (best of {len(runs)} starts); objective re-evaluated by simulation"
    return Result(status, msg, x=x_best, objective=float(obj[best]), stats=stats, problem=problem)
