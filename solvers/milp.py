"""Exact slot selection by mixed-integer cutting planes (Pyomo + HiGHS).

The 0/1 selection ``z`` (and, for pressure differences, the pair products ``y_ij = z_i z_j``,
exact under the McCormick inequalities for binary z) enters the Gramian linearly (7.18).
A concave utility ``u_k(W_k(z))`` is replaced by an epigraph variable ``t_k`` and tangent-plane
cuts ``t_k ≤ u_k(W_k(ẑ)) + ⟨∂u_k, W_k(z) − W_k(ẑ)⟩`` (Kelley's outer approximation):

* E-optimal (``sigma_min``, and ξ = 1/λ_min in the worst case or at one point, which has the
  same maximiser as ``max min_k λ_min``): the cuts are ``vᵀ W_k(z) v ≥ t_k`` over directions
  ``v`` — a fixed fan of directions at every operating point to start with, then the bottom
  eigenvector of ``W_k`` at each incumbent;
* D-optimal (``log_det``), A-optimal (``trace_inverse``), ξ summed over an envelope: tangent
  planes at the uniform fractional design, at the greedy design and at each incumbent;
* trace and diagonal elements are linear: one exact constraint.

Each round solves the MILP (HiGHS through Pyomo's persistent ``appsi`` interface, so added
cuts re-solve warm), evaluates the true utility at the MILP's point, and stops when the
MILP's bound — an upper bound on every configuration, since every cut majorises the utility —
meets the best true utility found. Cuts at an integer point make that point exact, so the
loop ends after finitely many rounds with a certified optimum.
"""

from __future__ import annotations

import time

import numpy as np

from solvers.greedy import greedy_indices, swap_refine
from solvers.result import Result, Status
from solvers.subset import aggregate, point_utilities, prepare_relaxation, supergradients, utility_scaling
from trajopt.errors import ProblemValueError, check_options

__all__ = ["solve_milp", "STATUS_MAP"]


def _status_map() -> dict:
    """HiGHS termination conditions (through Pyomo appsi) → trajopt statuses."""
    from pyomo.contrib.appsi.base import TerminationCondition as TC

    return {
        TC.optimal: Status.OPTIMAL,
        TC.maxTimeLimit: Status.TIME_LIMIT,
        TC.maxIterations: Status.ITERATION_LIMIT,
        TC.objectiveLimit: Status.FEASIBLE,
        TC.minStepLength: Status.SOLVER_ERROR,
        TC.unbounded: Status.SOLVER_ERROR,
        TC.infeasible: Status.INFEASIBLE,
        TC.infeasibleOrUnbounded: Status.INFEASIBLE,
        TC.error: Status.SOLVER_ERROR,
        TC.interrupted: Status.SOLVER_ERROR,
        TC.licensingProblems: Status.SOLVER_ERROR,
        TC.unknown: Status.SOLVER_ERROR,
    }


#: Filled on first use (importing Pyomo is slow): HiGHS termination condition → Status.
STATUS_MAP: dict = {}

_OPTIONS = {"time_limit": 60.0, "max_rounds": 200, "gap_tol": 1e-7, "directions": 16, "mip_gap": 1e-9,
            "verbose": False}


def _direction_fan(g: int, n: int) -> np.ndarray:
    """Unit directions: for G = 2 a fan of n angles in [0, π); otherwise axes and ± pair sums."""
    if g == 2:
        a = np.pi * np.arange(n) / n
        return np.stack([np.cos(a), np.sin(a)], axis=-1)
    eye = np.eye(g)
    out = [eye[i] for i in range(g)]
    for i in range(g):
        for j in range(i + 1, g):
            out += [(eye[i] + eye[j]) / np.sqrt(2), (eye[i] - eye[j]) / np.sqrt(2)]
    return np.array(out)


def solve_milp(problem, **options) -> Result:
    """Exact selection by MILP with tangent-plane (cutting-plane) outer approximation.

    Parameters
    ----------
    problem : a subset-selection study
    **options
        ``time_limit`` (s, 60) over all rounds; ``max_rounds`` (200); ``gap_tol`` (1e-7,
        relative) — stop when the MILP bound is within it of the best design; ``directions``
        (16) — initial E-optimal cut directions per operating point; ``mip_gap`` (1e-9) —
        HiGHS's relative MIP gap per round; ``verbose``. Unknown options are rejected.

    Returns
    -------
    Result
        ``x`` = chosen polar angles per group (degrees); ``stats`` with ``bound`` (the last
        MILP bound on the optimum, in the metric's units), ``certified_gap``, ``rounds``,
        ``cuts``, ``highs_status``. ``optimal`` when the gap closes; ``time_limit`` /
        ``iteration_limit`` with the incumbent and its gap otherwise.
    """
    import pyomo.environ as pe
    from pyomo.contrib.appsi.solvers import Highs

    if not STATUS_MAP:
        STATUS_MAP.update(_status_map())
    check_options("solve(method='milp')", options, tuple(_OPTIONS))
    opts = {**_OPTIONS, **options}
    if not float(opts["time_limit"]) > 0 or int(opts["max_rounds"]) < 1 or int(opts["directions"]) < 1:
        raise ProblemValueError("time_limit", "need time_limit > 0, max_rounds >= 1 and directions >= 1")
    t0 = time.perf_counter()
    design, scale, sd, poly = prepare_relaxation(problem, "method 'milp'")
    k, g = sd.n_points, sd.n_params
    m = sd.metric
    e_opt = m == "sigma_min" or (m == "unobservability_index" and sd.aggregate != "sum")
    worst = sd.aggregate == "worst"

    # the model: binaries z, continuous pair products y, epigraph t_k
    model = pe.ConcreteModel()
    nv = poly.n_var
    is_bin = np.zeros(nv, dtype=bool)
    for zsl in poly.z_slices:
        is_bin[zsl] = True
    model.V = pe.RangeSet(0, nv - 1)
    model.x = pe.Var(model.V, bounds=(0.0, 1.0))
    for v in range(nv):
        if is_bin[v]:
            model.x[v].domain = pe.Binary
    model.K = pe.RangeSet(0, k - 1)
    model.t = pe.Var(model.K)
    model.lin = pe.ConstraintList()

    def add_rows(mat, rhs, sense):
        mat = mat.tocsr()
        for r in range(mat.shape[0]):
            cols = mat.indices[mat.indptr[r]:mat.indptr[r + 1]]
            vals = mat.data[mat.indptr[r]:mat.indptr[r + 1]]
            expr = sum(float(c) * model.x[int(v)] for v, c in zip(cols, vals))
            model.lin.add(expr == float(rhs[r]) if sense == "eq" else expr <= float(rhs[r]))

    add_rows(poly.a_eq, poly.b_eq, "eq")
    if poly.a_ub is not None:
        add_rows(poly.a_ub, poly.b_ub, "ub")
    if worst:
        model.s = pe.Var()
        model.worst = pe.Constraint(model.K, rule=lambda mm, kk: mm.s <= mm.t[kk])
        model.obj = pe.Objective(expr=model.s, sense=pe.maximize)
    else:
        model.obj = pe.Objective(expr=sum(model.t[kk] for kk in model.K), sense=pe.maximize)
    model.cuts = pe.ConstraintList()
    n_cuts = 0

    def add_plane(kk: int, const: float, coef: np.ndarray) -> None:
        nonlocal n_cuts
        nz = np.flatnonzero(np.abs(coef) > 0)
        model.cuts.add(model.t[kk] <= float(const) + sum(float(coef[v]) * model.x[int(v)] for v in nz))
        n_cuts += 1

    def e_cuts(vecs: np.ndarray, kk: int) -> None:
        for v in vecs:
            c = np.einsum("vij,i,j->v", poly.coeff[:, kk], v, v)
            add_plane(kk, 0.0, c)

    def tangent_cuts(x: np.ndarray, only: np.ndarray | None = None) -> bool:
        w = poly.gramian(x)
        if e_opt:
            lam, vec = np.linalg.eigh(0.5 * (w + np.swapaxes(w, -1, -2)))
            for kk in (range(k) if only is None else only):
                e_cuts(vec[kk, :, :1].T, int(kk))
            return True
        u = point_utilities(sd, w)
        gk = supergradients(sd, w)
        if gk is None or not np.all(np.isfinite(u)):
            return False
        c = np.einsum("vkij,kij->vk", poly.coeff, gk)
        const = u - c.T @ x
        for kk in (range(k) if only is None else only):
            add_plane(int(kk), const[kk], c[:, kk])
        return True

    linear_metric = m == "trace" or m.startswith("diag_")
    # starting cuts
    g_idx, _ = greedy_indices(sd)
    g_idx, _, _, _ = swap_refine(sd, g_idx)
    x_greedy = poly.lift(g_idx)
    if linear_metric:
        tangent_cuts(x_greedy)  # a linear utility's tangent plane is the utility itself
    elif e_opt:
        fan = _direction_fan(g, int(opts["directions"]))
        for kk in range(k):
            e_cuts(fan, kk)
        tangent_cuts(x_greedy)
    else:
        x_mid = np.zeros(nv)
        for grp, zsl, ysl in zip(sd.groups, poly.z_slices, poly.y_slices):
            x_mid[zsl] = grp.n_select / grp.size
            if ysl is not None:
                x_mid[ysl] = (grp.n_select / grp.size) * ((grp.n_select - 1) / max(grp.size - 1, 1))
        tangent_cuts(x_mid)
        tangent_cuts(x_greedy)

    def true_utility(idx) -> float:
        w = sd.gramian_of_indices(idx)
        if e_opt:  # the cut model's utility: λ_min aggregated
            lam = np.linalg.eigvalsh(0.5 * (w + np.swapaxes(w, -1, -2)))[:, 0]
            return float(lam.min() if worst else lam.sum())
        return float(aggregate(sd, point_utilities(sd, w)))

    best_idx, best_u = g_idx, true_utility(g_idx)
    opt = Highs()
    opt.config.mip_gap = float(opts["mip_gap"])
    opt.config.stream_solver = bool(opts["verbose"])
    opt.config.load_solution = False
    rounds, bound, highs_status, status = 0, float("inf"), "not run", None
    while True:
        remaining = float(opts["time_limit"]) - (time.perf_counter() - t0)
        if remaining <= 0:
            status = Status.TIME_LIMIT
            break
        if rounds >= int(opts["max_rounds"]):
            status = Status.ITERATION_LIMIT
            break
        opt.config.time_limit = remaining
        try:
            res = opt.solve(model)
        except RuntimeError as exc:  # HiGHS failed outright: keep the incumbent
            highs_status, status = f"error: {exc}", Status.SOLVER_ERROR
            break
        rounds += 1
        highs_status = str(res.termination_condition.name)
        st = STATUS_MAP.get(res.termination_condition, Status.SOLVER_ERROR)
        if res.best_objective_bound is not None and np.isfinite(res.best_objective_bound):
            bound = min(bound, float(res.best_objective_bound))
        if st is not Status.OPTIMAL:
            status = st
            break
        res.solution_loader.load_vars()
        xv = np.array([pe.value(model.x[v]) for v in range(nv)])
        idx = [np.sort(np.flatnonzero(xv[zsl] > 0.5)).astype(np.intp) for zsl in poly.z_slices]
        u = true_utility(idx)
        if u > best_u:
            best_idx, best_u = idx, u
        if bound - best_u <= float(opts["gap_tol"]) * max(1.0, abs(best_u)):
            status = Status.OPTIMAL
            break
        if linear_metric:  # the model is exact: its optimum is the optimum
            status = Status.OPTIMAL
            break
        w = sd.gramian_of_indices(idx)
        if e_opt:
            lam = np.linalg.eigvalsh(0.5 * (w + np.swapaxes(w, -1, -2)))[:, 0]
            tv = np.array([pe.value(model.t[kk]) for kk in range(k)])
            only = np.flatnonzero(lam < tv - 1e-12 * max(1.0, abs(best_u)))
        else:
            only = None
        if not tangent_cuts(poly.lift(idx), only if only is None or only.size else None):
            status = Status.SOLVER_ERROR
            break
    # report in the metric's own units
    obj = float(design.objective(design.gramian_of_indices(best_idx)))
    stats = {"method": "MILP cutting planes (Pyomo appsi + HiGHS)", "rounds": rounds, "cuts": n_cuts,
             "highs_status": highs_status, "scale": scale, "candidates": [grp.size for grp in design.groups],
             "indices": [i.tolist() for i in best_idx]}
    if np.isfinite(bound):
        if e_opt:
            b_lam = bound * scale  # λ_min aggregated, unscaled
            if m == "sigma_min":
                b_obj = b_lam
                gap = max(b_obj - obj, 0.0)
            else:  # ξ = 1/λ_min: a lower bound on the best ξ
                b_obj = 1.0 / b_lam if b_lam > 0 else 0.0
                gap = max(obj - b_obj, 0.0)
        else:
            a, b = utility_scaling(design, 1.0 / scale)
            u_b = (bound - b) / a
            b_obj = design.objective_from_utility(u_b)
            gap = max(abs(b_obj - obj), 0.0)
        stats.update({"bound": float(b_obj), "certified_gap": float(gap), "relative_gap": float(gap / max(abs(obj), 1e-300))})
    else:
        stats.update({"bound": float("inf") if design.sense == "max" else float("-inf"), "certified_gap": float("inf")})
    stats["wall_time"] = time.perf_counter() - t0
    x = design.decision(best_idx)
    if status is Status.OPTIMAL:
        msg = f"certified optimal after {rounds} MILP round(s), {n_cuts} cuts (gap {stats['certified_gap']:.2g})"
    elif status in (Status.TIME_LIMIT, Status.ITERATION_LIMIT):
        msg = f"stopped ({status.value}) after {rounds} round(s); best design with certified gap {stats['certified_gap']:.3g}"
    else:
        msg = f"HiGHS ended with {highs_status}; best design found so far (greedy or an earlier round)"
    return Result(status, msg, x=x, objective=obj, stats=stats, problem=problem)
