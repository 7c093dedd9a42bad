"""Convex relaxation of sensor selection (cvxpy), rounding, refinement and a certified gap.

1. Relax the 0/1 selection to the polytope of ``trajopt.solvers.subset.Polytope`` (``0 ≤ z ≤ 1``,
   ``Σ z = N`` per group, pair variables for pressure differences) and maximise the concave
   utility of the Gramian ``W(z)`` (7.18): ``log det W`` (D-optimal), ``λ_min(W)``
   (E-optimal; also for ξ = 1/λ_min), ``−tr W⁻¹`` (A-optimal), the trace or one diagonal
   element — at one operating point, in the worst case, or summed over an envelope.
2. Round: the N largest ``z`` of each group; refine by greedy exchanges
   (``trajopt.solvers.greedy.swap_refine``); keep the better of that and greedy + swaps from scratch.
3. Certify: the tangent planes of the utility at the relaxed point (and at the design) are
   maximised over the polytope by an LP — the Frank–Wolfe bound for log det (zero gap at
   the relaxation's optimum), ``vᵀW(z)v`` with the bottom eigenvector for λ_min — giving a
   bound on every configuration that does not rest on the conic solver's own value.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np

from trajopt.solvers.greedy import certify, greedy_indices, swap_refine
from trajopt.solvers.options import Options, flag, non_negative_int, positive_float
from trajopt.solvers.protocols import SubsetProblem
from trajopt.solvers.result import Result, Status
from trajopt.solvers.subset import Polytope, prepare_relaxation
from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.lateral_line import DesignGramians

__all__ = ["solve_convex", "ConvexOptions", "relax", "STATUS_MAP"]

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

#: Conic solvers tried, in this order, after the requested one.
FALLBACK_SOLVERS = ("CLARABEL", "SCS")


@dataclass(frozen=True)
class ConvexOptions(Options):
    """Options of ``method="convex"``.

    Attributes
    ----------
    solver : str
        The cvxpy conic solver of the relaxation (it must be installed); ``CLARABEL`` and
        ``SCS`` are the fallbacks when it fails.
    gap_tol : float
        Relative certified gap (>= 0) below which the design is ``optimal``.
    max_swaps : int
        Exchanges of the swap refinement (>= 0).
    regularisation : float
        Ridge (> 0) that ranks greedy moves while the Gramian is singular
        (:func:`trajopt.solvers.greedy.greedy_indices`).
    verbose : bool
        Print the conic solver's log.
    """

    solver: str = "CLARABEL"
    gap_tol: float = 1e-6
    max_swaps: int = 10_000
    regularisation: float = 1e-9
    verbose: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.solver, str) or not self.solver:
            raise ProblemTypeError("solver", f"expected the name of a cvxpy solver, got {self.solver!r}")
        positive_float(self, "gap_tol", allow_zero=True)
        non_negative_int(self, "max_swaps")
        positive_float(self, "regularisation")
        flag(self, "verbose")


def _point_matrix(coeff: np.ndarray, x, scale: float):
    """``W(x)/scale`` at one operating point as a symmetric cvxpy matrix (``coeff``: (n_var, G, G))."""
    import cvxpy as cp

    g = coeff.shape[-1]
    entries = [[None] * g for _ in range(g)]
    for a in range(g):
        for b in range(a, g):
            entries[a][b] = entries[b][a] = (coeff[:, a, b] / scale) @ x
    return cp.bmat([[cp.reshape(entries[a][b], (1, 1), order="C") for b in range(g)] for a in range(g)])


def _expressions(design: DesignGramians, poly: Polytope, x) -> list:
    """The per-point concave utility expressions of W(x) (cvxpy).

    The metric is the design's, or its surrogate with the same maximiser
    (:meth:`trajopt.observability.metrics.Metric.relaxed`: ξ → λ_min in the worst case). Each point's matrix
    is conditioned by its own typical size ``c_k`` (``W_k = c_k Ŵ_k``) and the utility written
    in ``Ŵ_k`` through the metric's scaling, ``u(c Ŵ) = a(c) u(Ŵ) + b(c)``: ``log det W =
    log det Ŵ + G log c``, ``λ_min(W) = c λ_min(Ŵ)``, ``tr W⁻¹ = tr Ŵ⁻¹ / c`` — the same
    function, better scaled when an envelope spans orders of magnitude.
    """
    metric = design.metric.relaxed(design.aggregate)
    g = design.n_params
    typical = np.trace(poly.gramian(poly.uniform), axis1=-2, axis2=-1) / g
    out = []
    for kk in range(design.n_points):
        c = float(typical[kk]) if np.isfinite(typical[kk]) and typical[kk] > 0 else 1.0
        a, b = metric.scaling(c, g)
        u = a * metric.convex_utility(_point_matrix(poly.coeff[:, kk], x, c))
        out.append(u + b if b else u)
    return out


def _relaxation(design: DesignGramians, poly: Polytope):
    """The cvxpy problem ``max agg_k u_k(W_k(x))`` over the polytope, and its variable ``x``."""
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
    return cp.Problem(cp.Maximize(objective), cons), x


def _solve_first_success(prob, x, names: list[str], verbose: bool) -> dict:
    """Solve with each conic solver in turn until one succeeds (with a value of ``x``); its status, name and value."""
    import cvxpy as cp

    info: dict = {}
    for name in names:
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
    return info


def relax(design: DesignGramians, poly: Polytope, *, solver: str = "CLARABEL",
          verbose: bool = False) -> tuple[np.ndarray | None, dict]:
    """Solve the continuous relaxation over the polytope.

    Parameters
    ----------
    design : DesignGramians
        The (scaled) design.
    poly : Polytope
        Its relaxation polytope.
    solver : str
        An installed cvxpy conic solver, tried first; then :data:`FALLBACK_SOLVERS`.
    verbose : bool

    Returns
    -------
    (x, info) : the relaxed point (None on failure) and the solver's status, value and time.
        For ξ with ``nominal``/``worst`` the relaxation maximises ``min_k λ_min`` (the same
        maximiser as minimising ``max_k ξ_k``).
    """
    import cvxpy as cp

    installed = cp.installed_solvers()
    if solver not in installed:
        raise ProblemValueError("solver", f"{solver!r} is not an installed cvxpy solver; "
                                          f"installed: {', '.join(installed)}")
    prob, x = _relaxation(design, poly)
    t0 = time.perf_counter()
    names = [solver] + [s for s in FALLBACK_SOLVERS if s != solver and s in installed]
    info = _solve_first_success(prob, x, names, verbose)
    info["relaxation_time"] = time.perf_counter() - t0
    ok = STATUS_MAP.get(info.get("relaxation_status"), Status.SOLVER_ERROR).success and x.value is not None
    return (poly.clip(x.value) if ok else None), info


def _round(design: DesignGramians, poly: Polytope, x: np.ndarray) -> list[np.ndarray]:
    """The ``N`` largest relaxed ``z`` of each group."""
    out = []
    for grp, zsl in zip(design.groups, poly.z_slices):
        z = x[zsl]
        out.append(np.sort(np.argsort(-z, kind="stable")[: grp.n_select]).astype(np.intp))
    return out


def _refined_designs(design: DesignGramians, sd: DesignGramians, poly: Polytope, xr: np.ndarray | None,
                     opts: ConvexOptions, stats: dict) -> list[tuple[float, str, list, int]]:
    """``(utility, name, indices, swaps)`` of the rounded relaxation and of greedy, each refined by swaps;
    only those with a finite utility."""
    tried = []
    if xr is not None:
        r_idx = _round(sd, poly, xr)
        stats["rounded_objective"] = float(design.objective(design.gramian_of_indices(r_idx)))
        r_idx, swaps, _, _ = swap_refine(sd, r_idx, max_swaps=opts.max_swaps, regularisation=opts.regularisation)
        tried.append(("rounding + swaps", r_idx, swaps))
    g_idx, _ = greedy_indices(sd, regularisation=opts.regularisation)
    g_idx, swaps, _, _ = swap_refine(sd, g_idx, max_swaps=opts.max_swaps, regularisation=opts.regularisation)
    tried.append(("greedy + swaps", g_idx, swaps))
    scored = [(float(design.utility(design.gramian_of_indices(ix))), name, ix, sw) for name, ix, sw in tried]
    return [s for s in scored if np.isfinite(s[0])]


def _outcome(relaxed: bool, info: dict, best_name: str, cert: dict, certified: bool) -> tuple[Status, str]:
    """Status and message: ``optimal`` when the certificate closes the gap, else ``feasible``."""
    gap, units = cert["certified_gap"], cert["gap_units"]
    if not relaxed:
        return Status.FEASIBLE, (f"relaxation failed ({info.get('relaxation_status')}); greedy + swaps design, "
                                 f"certified gap {gap:.3g}")
    if certified:
        return Status.OPTIMAL, f"{best_name}; certified optimal (gap {gap:.2g} {units})"
    return Status.FEASIBLE, f"{best_name}; certified gap {gap:.3g} {units} (relative {cert['relative_gap']:.2g})"


def solve_convex(problem: SubsetProblem | DesignGramians, **options) -> Result:
    """Relaxation + rounding + greedy/swap refinement, with a certified optimality gap.

    Parameters
    ----------
    problem : SubsetProblem or DesignGramians
    **options
        Fields of :class:`ConvexOptions`; unknown options are rejected.

    Returns
    -------
    Result
        ``x`` = chosen polar angles per group (degrees); ``objective``; ``stats`` with
        ``bound`` (on the optimal objective), ``certified_gap`` (in the metric's units),
        ``relative_gap``, ``relaxation_value`` (the conic solver's, in the scaled problem),
        ``relaxation_status``, ``rounded_objective``, ``swaps``. Status ``optimal`` when the
        certificate closes the gap, ``feasible`` otherwise.
    """
    opts = ConvexOptions.parse("solve(method='convex')", options)
    t0 = time.perf_counter()
    design, scale, sd, poly = prepare_relaxation(problem, "method 'convex'")
    xr, info = relax(sd, poly, solver=opts.solver, verbose=opts.verbose)
    stats: dict = {"method": "convex relaxation + rounding + swaps", "candidates": [g.size for g in design.groups],
                   "scale": scale, **info}
    scored = _refined_designs(design, sd, poly, xr, opts, stats)
    if not scored:
        stats["wall_time"] = time.perf_counter() - t0
        return Result(Status.INFEASIBLE, f"no rounded or greedy design has a finite {design.metric}", stats=stats,
                      problem=problem)
    best_u, best_name, best_idx, best_swaps = max(scored, key=lambda s: s[0])
    obj = design.objective_from_utility(best_u)
    pts = [poly.lift(best_idx)] + ([xr] if xr is not None else [])
    cert, certified = certify(design, pts, obj, opts.gap_tol)
    stats.update(cert)
    stats.update({"design_from": best_name, "swaps": best_swaps, "indices": [i.tolist() for i in best_idx],
                  "wall_time": time.perf_counter() - t0})
    status, msg = _outcome(xr is not None, info, best_name, cert, certified)
    return Result(status, msg, x=design.decision(best_idx), objective=obj, stats=stats, problem=problem)
