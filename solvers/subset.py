"""Sensor subset selection: the shared core and exhaustive enumeration.

The subset back-ends (this module's :func:`solve_subset_enumeration`, ``solvers.greedy``,
``solvers.convex``, ``solvers.milp``) work on a problem with ``kind == "subset_selection"``
whose ``design()`` returns a :class:`trajopt.lateral_line.DesignGramians`: groups of candidate
sensors, the information each candidate (or candidate pair) adds, a metric and an
aggregation over operating points. This module holds what they share:

* per-point *utilities* (the metric signed so that larger is better) and their
  supergradients with respect to the Gramian — every metric the relaxations accept is a
  concave function of the Gramian in this form;
* :class:`Polytope` — the continuous relaxation ``0 ≤ z ≤ 1, Σ z = N`` of each group, lifted
  with pair variables ``y_ij`` (``y ≤ z_i, y ≤ z_j, y ≥ z_i + z_j − 1,
  Σ_j y_ij = (N − 1) z_i``) where pairs carry information (pressure differences); it contains
  every 0/1 configuration, and the Gramian is linear on it;
* :func:`linearisation_bound` — a certified upper bound on the utility of every configuration:
  the maximum over the polytope of the tangent-plane (Frank–Wolfe) majorants of the concave
  utility at given points, an LP;
* exhaustive enumeration, vectorised over configurations and chunked.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.optimize import linprog

from solvers.result import Result, Status
from trajopt.errors import ProblemValueError, check_options
from trajopt.lateral_line import DesignGramians

__all__ = [
    "STATUS_MAP",
    "LINPROG_STATUS",
    "design_of",
    "RELAXABLE_METRICS",
    "check_relaxable",
    "point_utilities",
    "aggregate",
    "supergradients",
    "utility_scaling",
    "Polytope",
    "linearisation_bound",
    "solve_subset_enumeration",
    "certificate_stats",
]

#: Outcomes of the enumeration back-end → trajopt statuses.
STATUS_MAP = {
    "complete": Status.OPTIMAL,          # every configuration scored, the best is exact
    "too_large": Status.INVALID_PROBLEM,  # more configurations than max_configurations
    "no_finite": Status.INFEASIBLE,       # no configuration has a finite objective
}

#: scipy.optimize.linprog (HiGHS) status codes → trajopt statuses (for the certificate LP).
LINPROG_STATUS = {
    0: Status.OPTIMAL,
    1: Status.ITERATION_LIMIT,
    2: Status.INFEASIBLE,
    3: Status.SOLVER_ERROR,  # unbounded: cannot happen on a bounded polytope
    4: Status.SOLVER_ERROR,  # numerical difficulties
}

#: Metrics whose per-point utility is concave in the Gramian (relaxation, certificate, MILP).
RELAXABLE_METRICS = ("log_det", "sigma_min", "unobservability_index", "trace", "trace_inverse", "diag_<i>")


def design_of(problem) -> DesignGramians:
    """The design information of a subset-selection problem (with a typed error otherwise)."""
    if getattr(problem, "kind", None) != "subset_selection" or not hasattr(problem, "design"):
        raise ProblemValueError("problem", "subset solvers need a problem with kind = 'subset_selection' and design()")
    d = problem.design()
    if not isinstance(d, DesignGramians):
        raise ProblemValueError("problem", f"design() must return DesignGramians, got {type(d).__name__}")
    return d


def check_relaxable(design: DesignGramians, where: str) -> None:
    """Raise if the metric has no concave form (condition number, σ_max)."""
    m = design.metric
    if m in RELAXABLE_METRICS or m.startswith("diag_"):
        return
    raise ProblemValueError("objective.metric", f"{where} needs a metric concave in the Gramian; {m!r} is not. "
                                                f"Accepted: {', '.join(RELAXABLE_METRICS)} (or use method 'grid' / 'greedy')")


def prepare_relaxation(problem, where: str) -> tuple[DesignGramians, float, DesignGramians, "Polytope"]:
    """Design, its reference scale, the design scaled by ``1/scale`` and its relaxation polytope.

    The shared first step of the relaxation-based back-ends (``convex``, ``milp``).
    """
    design = design_of(problem)
    check_relaxable(design, where)
    scale = design.reference_scale()
    scaled = design.scaled(1.0 / scale)
    return design, scale, scaled, Polytope.of(scaled)


# ---------------------------------------------------------------------- utilities
def _eigh(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.linalg.eigh(0.5 * (w + np.swapaxes(w, -1, -2)))


def point_utilities(design: DesignGramians, w: np.ndarray) -> np.ndarray:
    """The per-point utility (metric, signed so larger is better), shape (..., K)."""
    v = design.metric_values(w)
    return v if design.sense == "max" else -v


def aggregate(design: DesignGramians, u: np.ndarray) -> np.ndarray:
    """Aggregate per-point utilities: the worst case is the minimum, ``sum``/``nominal`` the sum."""
    return u.min(axis=-1) if design.aggregate == "worst" else u.sum(axis=-1)


def supergradients(design: DesignGramians, w: np.ndarray) -> np.ndarray | None:
    """``∂u_k/∂W`` at Gramians ``w`` (K, G, G), or None where a utility is not finite there.

    ``log det``: ``W⁻¹``; ``λ_min``: ``v vᵀ``; ``−1/λ_min`` (ξ): ``v vᵀ/λ²``; ``−tr W⁻¹``:
    ``W⁻²``; trace: ``I``; ``W_ii``: ``e_i e_iᵀ``. For concave utilities the tangent plane
    ``u(W') ≤ u(W) + ⟨∂u, W' − W⟩`` holds everywhere.
    """
    m = design.metric
    g = w.shape[-1]
    if m == "trace":
        return np.broadcast_to(np.eye(g), w.shape).copy()
    if m.startswith("diag_"):
        i = int(m[5:])
        out = np.zeros_like(w)
        out[..., i, i] = 1.0
        return out
    lam, vec = _eigh(w)
    if np.any(lam[..., 0] <= design.rtol * np.maximum(lam[..., -1], 0.0)) or np.any(lam[..., 0] <= 0):
        return None
    if m == "log_det":
        return np.einsum("...ik,...k,...jk->...ij", vec, 1.0 / lam, vec)
    if m == "trace_inverse":
        return np.einsum("...ik,...k,...jk->...ij", vec, 1.0 / lam**2, vec)
    v = vec[..., :, 0]
    outer = v[..., :, None] * v[..., None, :]
    if m == "sigma_min":
        return outer
    if m == "unobservability_index":
        return outer / (lam[..., 0] ** 2)[..., None, None]
    raise ProblemValueError("objective.metric", f"no supergradient for {m!r}")


def utility_scaling(design: DesignGramians, factor: float) -> tuple[float, float]:
    """``(a, b)`` with ``utility(factor·W) = a·utility(W) + b`` for the design's metric and aggregate."""
    m, g, k = design.metric, design.n_params, design.n_points
    if m == "log_det":
        a, b = 1.0, g * np.log(factor)
    elif m in ("sigma_min", "trace", "sigma_max") or m.startswith("diag_"):
        a, b = factor, 0.0
    elif m in ("unobservability_index", "trace_inverse"):
        a, b = 1.0 / factor, 0.0
    else:  # condition number: scale-free
        a, b = 1.0, 0.0
    if design.aggregate == "sum":
        b *= k
    return a, b


# ---------------------------------------------------------------------- the relaxation polytope
@dataclass(frozen=True, eq=False)
class Polytope:
    """The lifted relaxation of the configurations of a design.

    Attributes
    ----------
    n_var : int
        Number of variables: every group's ``z`` (its candidates), then its pair variables.
    z_slices, y_slices : list of slice or None
        Where each group's variables sit.
    pairs : list of (ndarray, ndarray) or None
        The ``(i, j)``, i < j, of each pair variable of a group.
    coeff : ndarray, shape (n_var, K, G, G)
        ``W_k(x) = Σ_v x_v coeff[v, k]``.
    a_eq, b_eq, a_ub, b_ub : sparse matrices and vectors
        ``a_eq x = b_eq``, ``a_ub x ≤ b_ub``, ``0 ≤ x ≤ 1``.
    """

    n_var: int
    z_slices: list
    y_slices: list
    pairs: list
    coeff: np.ndarray
    a_eq: sparse.csr_matrix
    b_eq: np.ndarray
    a_ub: sparse.csr_matrix | None
    b_ub: np.ndarray | None

    @classmethod
    def of(cls, design: DesignGramians) -> Polytope:
        k, g = design.n_points, design.n_params
        blocks, zs, ys, prs = [], [], [], []
        off = 0
        eq_rows, eq_rhs, ub_rows, ub_rhs = [], [], [], []
        for grp in design.groups:
            s, n = grp.size, grp.n_select
            zs.append(slice(off, off + s))
            zc = np.zeros((s, k, g, g)) if grp.linear is None else np.moveaxis(grp.linear, 1, 0)
            blocks.append(zc)
            z0 = off
            off += s
            eq_rows.append({z0 + i: 1.0 for i in range(s)})
            eq_rhs.append(float(n))
            if grp.pairwise is not None:
                i, j = np.triu_indices(s, 1)
                ys.append(slice(off, off + i.size))
                prs.append((i, j))
                blocks.append(np.moveaxis(grp.pairwise[:, i, j], 1, 0))
                y0 = off
                off += i.size
                for a in range(s):
                    row = {y0 + p: 1.0 for p in np.flatnonzero((i == a) | (j == a))}
                    row[z0 + a] = -(n - 1.0)
                    eq_rows.append(row)
                    eq_rhs.append(0.0)
                for p, (a, b) in enumerate(zip(i, j)):
                    ub_rows += [{y0 + p: 1.0, z0 + a: -1.0}, {y0 + p: 1.0, z0 + b: -1.0},
                                {z0 + a: 1.0, z0 + b: 1.0, y0 + p: -1.0}]
                    ub_rhs += [0.0, 0.0, 1.0]
            else:
                ys.append(None)
                prs.append(None)

        def mat(rows):
            r = [ri for ri, row in enumerate(rows) for _ in row]
            c = [ci for row in rows for ci in row]
            v = [vi for row in rows for vi in row.values()]
            return sparse.csr_matrix((v, (r, c)), shape=(len(rows), off))

        return cls(off, zs, ys, prs, np.concatenate(blocks, axis=0), mat(eq_rows), np.array(eq_rhs),
                   mat(ub_rows) if ub_rows else None, np.array(ub_rhs) if ub_rhs else None)

    def lift(self, indices: list) -> np.ndarray:
        """The 0/1 point of a configuration (one index array per group)."""
        x = np.zeros(self.n_var)
        for zsl, ysl, pr, idx in zip(self.z_slices, self.y_slices, self.pairs, indices):
            z = np.zeros(zsl.stop - zsl.start)
            z[np.asarray(idx, dtype=np.intp)] = 1.0
            x[zsl] = z
            if ysl is not None:
                x[ysl] = z[pr[0]] * z[pr[1]]
        return x

    def gramian(self, x: np.ndarray) -> np.ndarray:
        """``W_k(x)``, shape (K, G, G)."""
        return np.tensordot(np.asarray(x, dtype=float), self.coeff, axes=(0, 0))

    def clip(self, x: np.ndarray) -> np.ndarray:
        """Solver output pushed into the box (tiny bound violations)."""
        return np.clip(np.asarray(x, dtype=float), 0.0, 1.0)


def linearisation_bound(design: DesignGramians, poly: Polytope, points: list[np.ndarray]) -> tuple[float, dict]:
    """Certified upper bound on the utility of every configuration of ``design``.

    Parameters
    ----------
    design : DesignGramians
    poly : Polytope
        Its relaxation (``Polytope.of(design)``).
    points : list of ndarray, shape (n_var,)
        Points of the polytope (the relaxed optimum, incumbents) to linearise at; points where
        a utility is not finite are skipped.

    Returns
    -------
    (bound, info) : float and a dict with the LP's status and the number of tangent planes
        ``bound = max_{x ∈ P} agg_k min_p [u_k(x_p) + ⟨∂u_k(x_p), W_k(x) − W_k(x_p)⟩]``, an
        LP solved with HiGHS; ``+inf`` when no point gives finite tangent planes.

    Notes
    -----
    Each per-point utility is concave in ``W``, and ``W`` is linear in ``x``, so every tangent
    plane majorises it on the whole polytope, which contains every 0/1 configuration. At the
    relaxation's optimum the bound equals the relaxation value (the Frank–Wolfe gap is zero);
    for λ_min the plane is ``vᵀW(x)v`` with ``v`` the bottom eigenvector.
    """
    k = design.n_points
    planes = []  # (point index k, constant a, coefficient vector c)
    for x in points:
        w = poly.gramian(x)
        u = point_utilities(design, w)
        if not np.all(np.isfinite(u)):
            continue
        gk = supergradients(design, w)
        if gk is None:
            continue
        c = np.einsum("vkij,kij->vk", poly.coeff, gk)  # (n_var, K)
        const = u - c.T @ x
        for kk in range(k):
            planes.append((kk, float(const[kk]), c[:, kk]))
    if not planes:
        return float("inf"), {"lp_status": "no tangent planes", "planes": 0}
    nv = poly.n_var
    worst = design.aggregate == "worst"
    nt = k + (1 if worst else 0)
    n = nv + nt
    rows, rhs = [], []
    for kk, a, c in planes:  # t_k − c·x ≤ a
        r = np.zeros(n)
        r[:nv] = -c
        r[nv + kk] = 1.0
        rows.append(r)
        rhs.append(a)
    if worst:
        for kk in range(k):  # t − t_k ≤ 0
            r = np.zeros(n)
            r[nv + k] = 1.0
            r[nv + kk] = -1.0
            rows.append(r)
            rhs.append(0.0)
    a_ub = sparse.csr_matrix(np.array(rows))
    b_ub = np.array(rhs)
    if poly.a_ub is not None:
        a_ub = sparse.vstack([a_ub, sparse.hstack([poly.a_ub, sparse.csr_matrix((poly.a_ub.shape[0], nt))])])
        b_ub = np.concatenate([b_ub, poly.b_ub])
    a_eq = sparse.hstack([poly.a_eq, sparse.csr_matrix((poly.a_eq.shape[0], nt))]).tocsr()
    cost = np.zeros(n)
    if worst:
        cost[nv + k] = -1.0
    else:
        cost[nv:nv + k] = -1.0
    bounds = [(0.0, 1.0)] * nv + [(None, None)] * nt
    res = linprog(cost, A_ub=a_ub.tocsr(), b_ub=b_ub, A_eq=a_eq, b_eq=poly.b_eq, bounds=bounds, method="highs",
                  options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10})
    status = LINPROG_STATUS.get(res.status, Status.SOLVER_ERROR)
    info = {"lp_status": f"{res.status}: {res.message}", "planes": len(planes)}
    if status is not Status.OPTIMAL:
        return float("inf"), info
    return float(-res.fun), info


def certificate_stats(design: DesignGramians, objective: float, bound_utility: float, scale: float,
                      gap_tol: float) -> tuple[dict, bool]:
    """Turn a (scaled) utility bound into ``stats`` entries in the metric's own units.

    Returns
    -------
    (stats, certified_optimal)
        ``bound``: bound on the optimal objective (an upper bound for a maximised metric, a
        lower bound for a minimised one); ``certified_gap``: ``|bound − objective|``;
        ``relative_gap``: the gap over ``max(|objective|, 1e-300)``.
    """
    a, b = utility_scaling(design, 1.0 / scale)
    u_bound = (bound_utility - b) / a if np.isfinite(bound_utility) else float("inf")
    bound = design.objective_from_utility(u_bound) if np.isfinite(u_bound) else (float("inf") if design.sense == "max" else float("-inf"))
    u_obj = objective if design.sense == "max" else -objective
    gap = float(max(u_bound - u_obj, 0.0)) if np.isfinite(u_bound) else float("inf")
    rel = float(gap / max(abs(objective), 1e-300)) if np.isfinite(gap) else float("inf")
    ok = bool(np.isfinite(gap) and gap <= gap_tol * max(1.0, abs(objective)))
    return {"bound": float(bound), "certified_gap": gap, "relative_gap": rel, "gap_units": _gap_units(design)}, ok


def _gap_units(design: DesignGramians) -> str:
    m = design.metric
    return {"log_det": "nats of log det", "unobservability_index": "ξ", "sigma_min": "λ_min",
            "trace": "trace", "trace_inverse": "trace of the inverse"}.get(m, m)


# ---------------------------------------------------------------------- enumeration
def _single_choice_map(problem, design: DesignGramians, w: np.ndarray):
    """Every metric of every single-sensor configuration, as a Dataset over the candidates."""
    import xarray as xr

    grp = design.groups[0]
    dim = grp.name.replace("_deg", "") + "_polar_angle_deg"
    names = tuple(getattr(problem, "metric_names", (design.metric,)))
    data = {}
    for m in names:
        d = DesignGramians(design.groups, m, design.aggregate, design.operating_points, design.parameter_names,
                           design.rtol)
        data[m] = ((dim,), np.asarray(d.objective(w), dtype=float))
    return xr.Dataset(data, coords={dim: np.asarray(grp.labels, dtype=float)},
                      attrs={"study": getattr(problem, "study", ""), "objective": design.metric, "sense": design.sense,
                             "parameters": ", ".join(design.parameter_names)})


_ENUMERATION_OPTIONS = {"max_configurations": 2_000_000, "chunk": 100_000}


def solve_subset_enumeration(problem, **options) -> Result:
    """Score every configuration and return the best (exact).

    Parameters
    ----------
    problem : a subset-selection study
    **options
        ``max_configurations`` (int, default 2 000 000): refuse (status ``invalid_problem``,
        with the count in the message) above this many; ``chunk`` (int, default 100 000):
        configurations scored per vectorised batch. Unknown options are rejected.

    Returns
    -------
    Result
        ``x`` = chosen polar angles per group (degrees), ``objective``, ``stats`` with
        ``evaluations``, ``bound`` (= the objective) and ``certified_gap = 0``; for problems
        that choose a single sensor the ``map`` holds every metric of every candidate.
    """
    check_options("solve(method='grid') [subset enumeration]", options, tuple(_ENUMERATION_OPTIONS))
    opts = {**_ENUMERATION_OPTIONS, **options}
    max_configurations, chunk = opts["max_configurations"], opts["chunk"]
    if int(max_configurations) < 1 or int(chunk) < 1:
        raise ProblemValueError("max_configurations", "max_configurations and chunk must be >= 1")
    t0 = time.perf_counter()
    design = design_of(problem)
    count = design.n_configurations
    sizes = " × ".join(f"C({g.size},{g.n_select})" for g in design.groups)
    stats = {"method": "grid (exhaustive enumeration)", "configurations": count}
    if count > max_configurations:
        return Result(STATUS_MAP["too_large"],
                      f"exhaustive enumeration needs {sizes} = {count:,} configurations, more than "
                      f"max_configurations = {int(max_configurations):,}; raise the limit or use method "
                      f"'convex', 'greedy' or 'milp'", stats=stats, problem=problem)
    combos = [np.array(list(itertools.combinations(range(g.size), g.n_select)), dtype=np.intp) for g in design.groups]
    grams = [g.gramian_of_indices(c) for g, c in zip(design.groups, combos)]
    shape = tuple(len(c) for c in combos)
    best_u, best_flat = -np.inf, -1
    single = len(design.groups) == 1 and design.groups[0].n_select == 1
    for start in range(0, count, int(chunk)):
        flat = np.arange(start, min(start + int(chunk), count))
        idx = np.unravel_index(flat, shape)
        w = grams[0][idx[0]]
        for gi in range(1, len(grams)):
            w = w + grams[gi][idx[gi]]
        u = design.utility(w)
        u = np.where(np.isfinite(u), u, -np.inf)
        i = int(np.argmax(u))
        if u[i] > best_u:
            best_u, best_flat = float(u[i]), int(flat[i])
    stats.update({"evaluations": count, "wall_time": time.perf_counter() - t0})
    ds = _single_choice_map(problem, design, grams[0]) if single else None
    if best_flat < 0:
        return Result(STATUS_MAP["no_finite"], f"none of the {count:,} configurations has a finite {design.metric}",
                      stats=stats, map=ds, problem=problem)
    idx = np.unravel_index(best_flat, shape)
    chosen = [combos[g][idx[g]] for g in range(len(combos))]
    obj = design.objective_from_utility(best_u)
    stats.update({"bound": obj, "certified_gap": 0.0, "relative_gap": 0.0, "indices": [c.tolist() for c in chosen]})
    return Result(STATUS_MAP["complete"], f"best of {count:,} configurations ({sizes}), exact",
                  x=design.decision(chosen), objective=obj, stats=stats, map=ds, problem=problem)
