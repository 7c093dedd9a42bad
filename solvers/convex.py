"""Convex relaxation of sensor selection (cvxpy), rounding, refinement and a certified gap.

1. Relax the 0/1 selection to the polytope of ``solvers.subset.Polytope`` (``0 ≤ z ≤ 1``,
   ``Σ z = N`` per group, pair variables for pressure differences) and maximise the concave
   utility of the Gramian ``W(z)`` (7.18): ``log det W`` (D-optimal), ``λ_min(W)``
   (E-optimal; also for ξ = 1/λ_min), ``−tr W⁻¹`` (A-optimal), the trace or one diagonal
   element — at one operating point, in the worst case, or summed over an envelope.
2. Round: the N largest ``z`` of each group; refine by greedy exchanges
   (``solvers.greedy.swap_refine``); keep the better of that and greedy + swaps from scratch.
3. Certify: the tangent planes of the utility at the relaxed point (and at the design) are
   maximised over the polytope by an LP — the Frank–Wolfe bound for log det (zero gap at
   the relaxation's optimum), ``vᵀW(z)v`` with the bottom eigenvector for λ_min — giving a
   bound on every configuration that does not rest on the conic solver's own value.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from solvers.greedy import certify, greedy_indices, swap_refine
from solvers.result import Result, Status
from solvers.subset import Polytope, prepare_relaxation
from trajopt.errors import ProblemValueError, check_options

__all__ = ["solve_convex", "relax", "STATUS_MAP"]

#: cvxpy problem statuses → trajopt statuses (of the relaxation).
STATUS_MAP = {
    "optimal": Status.OPTIMAL,
    "optimal_inaccurate": Status.FEASIBLE,
    "infeasible": Status.INFEASIBLE,
    "infeasible_inaccurate": Status.INFEASIBLE,
    "unbounded": Status.SOLVER_ERROR,
    "unbounded_inaccurate": Status.SOLVER_ERROR,
    "user_limit": Status.ITERATION_LIMIT,
    "solver_error": Status.SOLVER_ERROR,
}

_OPTIONS = {"solver": "CLARABEL", "gap_tol": 1e-6, "max_swaps": 10_000, "regularisation": 1e-9, "verbose": False}


def _expressions(design, poly, x):
    """The per-point concave utility expressions of W(x) (cvxpy).

    Each point's matrix is conditioned by its own typical size ``c_k`` (``W_k = c_k Ŵ_k``) and
    the utility written in ``Ŵ_k``: ``log det W = log det Ŵ + G log c``, ``λ_min(W) = c λ_min(Ŵ)``,
    ``tr W⁻¹ = tr Ŵ⁻¹ / c`` — the same function, better scaled when an envelope spans orders of
    magnitude.
    """
    import cvxpy as cp

    k, g = design.n_points, design.n_params
    coeff = poly.coeff  # (n_var, K, G, G)
    m = design.metric
    x_mid = np.zeros(poly.n_var)
    for grp, zsl, ysl in zip(design.groups, poly.z_slices, poly.y_slices):
        x_mid[zsl] = grp.n_select / grp.size
        if ysl is not None:
            x_mid[ysl] = (grp.n_select / grp.size) * ((grp.n_select - 1) / max(grp.size - 1, 1))
    typical = np.trace(poly.gramian(x_mid), axis1=-2, axis2=-1) / g
    out = []
    for kk in range(k):
        c = float(typical[kk]) if np.isfinite(typical[kk]) and typical[kk] > 0 else 1.0
        entries = [[None] * g for _ in range(g)]
        for a in range(g):
            for b in range(a, g):
                e = (coeff[:, kk, a, b] / c) @ x
                entries[a][b] = e
                entries[b][a] = e
        w = cp.bmat([[cp.reshape(entries[a][b], (1, 1), order="C") for b in range(g)] for a in range(g)])
        if m == "log_det":
            out.append(cp.log_det(w) + g * np.log(c))
        elif m == "sigma_min":
            out.append(c * cp.lambda_min(w))
        elif m == "unobservability_index":
            out.append(c * cp.lambda_min(w) if design.aggregate != "sum" else -cp.inv_pos(cp.lambda_min(w)) / c)
        elif m == "trace_inverse":
            out.append(-cp.tr_inv(w) / c)
        elif m == "trace":
            out.append(c * cp.trace(w))
        elif m.startswith("diag_"):
            i = int(m[5:])
            out.append(c * entries[i][i])
        else:  # pragma: no cover - check_relaxable refuses the rest
            raise ProblemValueError("objective.metric", f"no concave form for {m!r}")
    return out


def relax(design, poly: Polytope, *, solver: str = "CLARABEL", verbose: bool = False) -> tuple[np.ndarray | None, dict]:
    """Solve the continuous relaxation over the polytope.

    Returns
    -------
    (x, info) : the relaxed point (None on failure) and the solver's status, value and time.
        For ξ with ``nominal``/``worst`` the relaxation maximises ``min_k λ_min`` (the same
        maximiser as minimising ``max_k ξ_k``).
    """
    import cvxpy as cp

    x = cp.Variable(poly.n_var)
    cons = [x >= 0, x <= 1, poly.a_eq @ x == poly.b_eq]
    if poly.a_ub is not None:
        cons.append(poly.a_ub @ x <= poly.b_ub)
    u = _expressions(design, poly, x)
    if design.aggregate == "worst":
        t = cp.Variable()
        cons += [t <= e for e in u]
        objective = t
    else:
        objective = cp.sum(cp.hstack(u)) if len(u) > 1 else u[0]
    prob = cp.Problem(cp.Maximize(objective), cons)
    t0 = time.perf_counter()
    names = [solver] + [s for s in ("CLARABEL", "SCS") if s != solver]
    info: dict = {}
    for name in names:
        if name not in cp.installed_solvers():
            continue
        try:
            with warnings.catch_warnings():  # an inaccurate solve is reported by its status
                warnings.simplefilter("ignore", UserWarning)
                prob.solve(solver=name, verbose=verbose)
        except cp.error.SolverError as exc:
            info = {"relaxation_status": "solver_error", "relaxation_solver": name, "relaxation_message": str(exc)}
            continue
        info = {"relaxation_status": prob.status, "relaxation_solver": name,
                "relaxation_value": float(prob.value) if prob.value is not None else float("nan")}
        if STATUS_MAP.get(prob.status, Status.SOLVER_ERROR).success and x.value is not None:
            break
    info["relaxation_time"] = time.perf_counter() - t0
    ok = STATUS_MAP.get(info.get("relaxation_status"), Status.SOLVER_ERROR).success and x.value is not None
    return (poly.clip(x.value) if ok else None), info


def _round(design, poly: Polytope, x: np.ndarray) -> list[np.ndarray]:
    out = []
    for grp, zsl in zip(design.groups, poly.z_slices):
        z = x[zsl]
        out.append(np.sort(np.argsort(-z, kind="stable")[: grp.n_select]).astype(np.intp))
    return out


def solve_convex(problem, **options) -> Result:
    """Relaxation + rounding + greedy/swap refinement, with a certified optimality gap.

    Parameters
    ----------
    problem : a subset-selection study
    **options
        ``solver`` (str, ``"CLARABEL"``; ``"SCS"`` is the fallback) — conic solver;
        ``gap_tol`` (float, 1e-6) — relative certified gap below which the design is
        ``optimal``; ``max_swaps`` (int, 10 000); ``regularisation`` (float, 1e-9, see
        :func:`solvers.greedy.greedy_indices`); ``verbose`` (bool). Unknown options are rejected.

    Returns
    -------
    Result
        ``x`` = chosen polar angles per group (degrees); ``objective``; ``stats`` with
        ``bound`` (on the optimal objective), ``certified_gap`` (in the metric's units),
        ``relative_gap``, ``relaxation_value`` (the conic solver's, in the scaled problem),
        ``relaxation_status``, ``rounded_objective``, ``swaps``. Status ``optimal`` when the
        certificate closes the gap, ``feasible`` otherwise.
    """
    check_options("solve(method='convex')", options, tuple(_OPTIONS))
    opts = {**_OPTIONS, **options}
    if not float(opts["gap_tol"]) >= 0 or int(opts["max_swaps"]) < 0:
        raise ProblemValueError("gap_tol", "need gap_tol >= 0 and max_swaps >= 0")
    t0 = time.perf_counter()
    design, scale, sd, poly = prepare_relaxation(problem, "method 'convex'")
    xr, info = relax(sd, poly, solver=str(opts["solver"]), verbose=bool(opts["verbose"]))
    stats: dict = {"method": "convex relaxation + rounding + swaps", "candidates": [g.size for g in design.groups],
                   "scale": scale, **info}
    reg = float(opts["regularisation"])
    tried = []
    if xr is not None:
        r_idx = _round(sd, poly, xr)
        stats["rounded_objective"] = float(design.objective(design.gramian_of_indices(r_idx)))
        r_idx, swaps, _, _ = swap_refine(sd, r_idx, max_swaps=int(opts["max_swaps"]), regularisation=reg)
        tried.append(("rounding + swaps", r_idx, swaps))
    g_idx, _ = greedy_indices(sd, regularisation=reg)
    g_idx, swaps, _, _ = swap_refine(sd, g_idx, max_swaps=int(opts["max_swaps"]), regularisation=reg)
    tried.append(("greedy + swaps", g_idx, swaps))
    scored = [(float(design.utility(design.gramian_of_indices(ix))), name, ix, sw) for name, ix, sw in tried]
    scored = [s for s in scored if np.isfinite(s[0])]
    if not scored:
        stats["wall_time"] = time.perf_counter() - t0
        return Result(Status.INFEASIBLE, f"no rounded or greedy design has a finite {design.metric}", stats=stats,
                      problem=problem)
    best_u, best_name, best_idx, best_swaps = max(scored, key=lambda s: s[0])
    obj = design.objective_from_utility(best_u)
    pts = [poly.lift(best_idx)] + ([xr] if xr is not None else [])
    cert, certified = certify(design, pts, obj, float(opts["gap_tol"]))
    stats.update(cert)
    stats.update({"design_from": best_name, "swaps": best_swaps, "indices": [i.tolist() for i in best_idx],
                  "wall_time": time.perf_counter() - t0})
    if xr is None:
        status = Status.FEASIBLE
        msg = f"relaxation failed ({info.get('relaxation_status')}); greedy + swaps design, certified gap {cert['certified_gap']:.3g}"
    elif certified:
        status, msg = Status.OPTIMAL, f"{best_name}; certified optimal (gap {cert['certified_gap']:.2g} {cert['gap_units']})"
    else:
        status = Status.FEASIBLE
        msg = f"{best_name}; certified gap {cert['certified_gap']:.3g} {cert['gap_units']} (relative {cert['relative_gap']:.2g})"
    return Result(status, msg, x=design.decision(best_idx), objective=obj, stats=stats, problem=problem)
