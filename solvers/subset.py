"""Sensor subset selection: the shared core and exhaustive enumeration.

The subset back-ends (this module's :func:`solve_subset_enumeration`, ``trajopt.solvers.greedy``,
``trajopt.solvers.convex``, ``trajopt.solvers.milp``) work on a :class:`trajopt.solvers.protocols.SubsetProblem` (or a
:class:`trajopt.lateral_line.DesignGramians` directly): groups of candidate sensors, the
information each candidate (or candidate pair) adds, a :class:`trajopt.observability.metrics.Metric` and an
aggregation over operating points. What a metric means — its sense, utility, supergradient,
convex form, scaling and units — is read from the Metric, never from its name. This module
holds what the back-ends share:

* :func:`supergradients`, :func:`utility_scaling` — per-point supergradients of the utility
  (the metric signed so that larger is better) and how it scales with the Gramian;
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
from typing import TYPE_CHECKING

import numpy as np

from trajopt.solvers.options import Options, positive_int
from trajopt.solvers.protocols import SubsetProblem
from trajopt.solvers.result import Result, Status
from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.lateral_line import DesignGramians
from trajopt.observability.metrics import METRICS, Metric

if TYPE_CHECKING:
    from scipy import sparse

__all__ = [
    "STATUS_MAP",
    "LINPROG_STATUS",
    "design_of",
    "RELAXABLE_METRICS",
    "check_relaxable",
    "prepare_relaxation",
    "supergradients",
    "utility_scaling",
    "Polytope",
    "linearisation_bound",
    "certificate_stats",
    "EnumerationOptions",
    "solve_subset_enumeration",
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
RELAXABLE_METRICS = tuple(name for name, m in METRICS.items() if m.relaxable) + ("diag_<i>",)


# ---------------------------------------------------------------------- the design and its metric
def design_of(problem: SubsetProblem | DesignGramians) -> DesignGramians:
    """The design information of a subset-selection problem (or the design itself)."""
    if isinstance(problem, DesignGramians):
        return problem
    if not isinstance(problem, SubsetProblem):
        raise ProblemTypeError("problem", f"subset solvers need a SubsetProblem (design() returning DesignGramians), "
                                          f"got {type(problem).__name__}")
    d = problem.design()
    if not isinstance(d, DesignGramians):
        raise ProblemTypeError("problem", f"design() must return DesignGramians, got {type(d).__name__}")
    return d


def check_relaxable(design: DesignGramians, where: str) -> None:
    """Raise if the metric has no concave form (condition number, σ_max)."""
    if design.metric.relaxable:
        return
    raise ProblemValueError("objective.metric", f"{where} needs a metric concave in the Gramian; "
                                                f"{design.metric.name!r} is not. Accepted: "
                                                f"{', '.join(RELAXABLE_METRICS)} (or use method 'grid' / 'greedy')")


def prepare_relaxation(problem, where: str) -> tuple[DesignGramians, float, DesignGramians, Polytope]:
    """Design, its reference scale, the design scaled by ``1/scale`` and its relaxation polytope.

    The shared first step of the relaxation-based back-ends (``convex``, ``milp``).
    """
    design = design_of(problem)
    check_relaxable(design, where)
    scale = design.reference_scale()
    scaled = design.scaled(1.0 / scale)
    return design, scale, scaled, Polytope.of(scaled)


def supergradients(design: DesignGramians, w: np.ndarray) -> np.ndarray | None:
    """``∂u_k/∂W`` of the per-point utilities at Gramians ``w`` (K, G, G) (see
    :meth:`trajopt.observability.metrics.Metric.supergradient`), or None where one has none there."""
    g = design.metric.supergradient(w, design.rtol)
    return None if np.isnan(g).any() else g


def utility_scaling(design: DesignGramians, factor: float, metric: Metric | None = None) -> tuple[float, float]:
    """``(a, b)`` with ``utility(factor·W) = a·utility(W) + b`` for the design's aggregated utility
    (of ``metric``, default the design's)."""
    a, b = (metric or design.metric).scaling(factor, design.n_params)
    return a, (b * design.n_points if design.aggregate == "sum" else b)


# ---------------------------------------------------------------------- the relaxation polytope
def _uniform_point(design: DesignGramians, n_var: int, z_slices: list, y_slices: list) -> np.ndarray:
    x = np.zeros(n_var)
    for grp, zsl, ysl in zip(design.groups, z_slices, y_slices):
        x[zsl] = grp.n_select / grp.size
        if ysl is not None:
            x[ysl] = (grp.n_select / grp.size) * ((grp.n_select - 1) / max(grp.size - 1, 1))
    return x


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
    uniform : ndarray, shape (n_var,)
        The uniform fractional design: ``z = N/S`` and ``y = z (N − 1)/(S − 1)`` in every group.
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
    uniform: np.ndarray

    @classmethod
    def of(cls, design: DesignGramians) -> Polytope:
        """The polytope of ``design``'s groups (equalities, McCormick inequalities, coefficients)."""
        from scipy import sparse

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
                   mat(ub_rows) if ub_rows else None, np.array(ub_rhs) if ub_rhs else None,
                   _uniform_point(design, off, zs, ys))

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

    def indices(self, x: np.ndarray) -> list[np.ndarray]:
        """The configuration of a 0/1 point (the inverse of :meth:`lift`): sorted indices per group."""
        x = np.asarray(x, dtype=float)
        return [np.sort(np.flatnonzero(x[zsl] > 0.5)).astype(np.intp) for zsl in self.z_slices]

    def gramian(self, x: np.ndarray) -> np.ndarray:
        """``W_k(x)``, shape (K, G, G)."""
        return np.tensordot(np.asarray(x, dtype=float), self.coeff, axes=(0, 0))

    def clip(self, x: np.ndarray) -> np.ndarray:
        """Solver output pushed into the box (tiny bound violations)."""
        return np.clip(np.asarray(x, dtype=float), 0.0, 1.0)


def _tangent_planes(design: DesignGramians, poly: Polytope,
                    points: list[np.ndarray]) -> list[tuple[int, float, np.ndarray]]:
    """``(k, a, c)``: ``u_k(W(x)) ≤ a + c·x`` on the polytope, from the tangent planes at ``points``."""
    planes = []
    for x in points:
        w = poly.gramian(x)
        u = design.point_utilities(w)
        if not np.all(np.isfinite(u)):
            continue
        gk = supergradients(design, w)
        if gk is None:
            continue
        c = np.einsum("vkij,kij->vk", poly.coeff, gk)  # (n_var, K)
        const = u - c.T @ x
        planes += [(kk, float(const[kk]), c[:, kk]) for kk in range(design.n_points)]
    return planes


def _max_of_planes(design: DesignGramians, poly: Polytope, planes: list) -> tuple[float, dict]:
    """``max_{x ∈ P} agg_k t_k`` subject to ``t_k ≤ a + c·x`` for every plane (HiGHS LP)."""
    from scipy import sparse
    from scipy.optimize import linprog

    k, nv = design.n_points, poly.n_var
    worst = design.aggregate != "sum"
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
    info = {"lp_status": f"{res.status}: {res.message}", "planes": len(planes)}
    if LINPROG_STATUS.get(res.status, Status.SOLVER_ERROR) is not Status.OPTIMAL:
        return float("inf"), info
    return float(-res.fun), info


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
    Each per-point utility is concave in ``W``, and ``W`` is linear in ``x`` (7.18), so every
    tangent plane majorises it on the whole polytope, which contains every 0/1 configuration.
    At the relaxation's optimum the bound equals the relaxation value (the Frank–Wolfe gap is
    zero); for λ_min the plane is ``vᵀW(x)v`` with ``v`` the bottom eigenvector.
    """
    planes = _tangent_planes(design, poly, points)
    if not planes:
        return float("inf"), {"lp_status": "no tangent planes", "planes": 0}
    return _max_of_planes(design, poly, planes)


def certificate_stats(design: DesignGramians, objective: float, bound_utility: float, scale: float,
                      gap_tol: float, *, on: Metric | None = None) -> tuple[dict, bool]:
    """Turn a (scaled) utility bound into ``stats`` entries in the metric's own units.

    Parameters
    ----------
    design : DesignGramians
        The unscaled design.
    objective : float
        The design's objective, in the metric's units.
    bound_utility : float
        An upper bound on the aggregated utility of the design scaled by ``1/scale`` — of the
        design's metric, or of ``on`` (its surrogate, :meth:`trajopt.observability.metrics.Metric.relaxed`).
    scale, gap_tol : float

    Returns
    -------
    (stats, certified_optimal)
        ``bound``: bound on the optimal objective (an upper bound for a maximised metric, a
        lower bound for a minimised one); ``certified_gap``: ``|bound − objective|``;
        ``relative_gap``: the gap over ``max(|objective|, 1e-300)``; ``gap_units``.
    """
    metric = design.metric
    on = on or metric
    a, b = utility_scaling(design, 1.0 / scale, on)
    u_bound = metric.utility_bound((bound_utility - b) / a, on) if np.isfinite(bound_utility) else float("inf")
    bound = design.objective_from_utility(u_bound)  # ±inf without a finite bound
    u_obj = design.objective_from_utility(objective)
    gap = float(max(u_bound - u_obj, 0.0)) if np.isfinite(u_bound) else float("inf")
    rel = float(gap / max(abs(objective), 1e-300)) if np.isfinite(gap) else float("inf")
    ok = bool(np.isfinite(gap) and gap <= gap_tol * max(1.0, abs(objective)))
    return {"bound": float(bound), "certified_gap": gap, "relative_gap": rel, "gap_units": metric.units}, ok


# ---------------------------------------------------------------------- enumeration
@dataclass(frozen=True)
class EnumerationOptions(Options):
    """Options of exhaustive enumeration (``method="grid"`` on a subset problem).

    Attributes
    ----------
    max_configurations : int
        Refuse (status ``invalid_problem``, with the count in the message) above this many.
    chunk : int
        Configurations scored per vectorised batch.
    """

    max_configurations: int = 2_000_000
    chunk: int = 100_000

    def __post_init__(self) -> None:
        positive_int(self, "max_configurations")
        positive_int(self, "chunk")


def _single_choice_map(design: DesignGramians, w: np.ndarray, names: tuple[str, ...], study: str):
    """Every metric of every single-sensor configuration, as a Dataset over the candidates."""
    import xarray as xr

    grp = design.groups[0]
    dim = grp.name.replace("_deg", "") + "_polar_angle_deg"
    data = {m: ((dim,), np.asarray(design.with_metric(m).objective(w), dtype=float)) for m in names}
    return xr.Dataset(data, coords={dim: np.asarray(grp.labels, dtype=float)},
                      attrs={"study": study, "objective": design.metric.name, "sense": design.sense,
                             "parameters": ", ".join(design.parameter_names)})


def _best_configuration(design: DesignGramians, grams: list[np.ndarray], chunk: int) -> tuple[float, int]:
    """Highest finite utility over every configuration (the product of the groups' index sets)
    and its flat index (−1 if none is finite), scored ``chunk`` at a time."""
    shape = tuple(len(g) for g in grams)
    count = int(np.prod(shape))
    best_u, best_flat = -np.inf, -1
    for start in range(0, count, chunk):
        flat = np.arange(start, min(start + chunk, count))
        idx = np.unravel_index(flat, shape)
        w = grams[0][idx[0]]
        for gi in range(1, len(grams)):
            w = w + grams[gi][idx[gi]]
        u = design.utility(w)
        u = np.where(np.isfinite(u), u, -np.inf)
        i = int(np.argmax(u))
        if u[i] > best_u:
            best_u, best_flat = float(u[i]), int(flat[i])
    return best_u, best_flat


def solve_subset_enumeration(problem: SubsetProblem | DesignGramians, **options) -> Result:
    """Score every configuration and return the best (exact).

    Parameters
    ----------
    problem : SubsetProblem or DesignGramians
    **options
        Fields of :class:`EnumerationOptions`; unknown options are rejected.

    Returns
    -------
    Result
        ``x`` = chosen polar angles per group (degrees), ``objective``, ``stats`` with
        ``evaluations``, ``bound`` (= the objective) and ``certified_gap = 0``; for problems
        that choose a single sensor the ``map`` holds every metric of every candidate.
    """
    opts = EnumerationOptions.parse("solve(method='grid') [subset enumeration]", options)
    t0 = time.perf_counter()
    design = design_of(problem)
    count = design.n_configurations
    sizes = " × ".join(f"C({g.size},{g.n_select})" for g in design.groups)
    stats = {"method": "grid (exhaustive enumeration)", "configurations": count}
    if count > opts.max_configurations:
        return Result(STATUS_MAP["too_large"],
                      f"exhaustive enumeration needs {sizes} = {count:,} configurations, more than "
                      f"max_configurations = {opts.max_configurations:,}; raise the limit or use method "
                      f"'convex', 'greedy' or 'milp'", stats=stats, problem=problem)
    combos = [np.array(list(itertools.combinations(range(g.size), g.n_select)), dtype=np.intp) for g in design.groups]
    grams = [g.gramian_of_indices(c) for g, c in zip(design.groups, combos)]
    best_u, best_flat = _best_configuration(design, grams, opts.chunk)
    stats.update({"evaluations": count, "wall_time": time.perf_counter() - t0})
    ds = None
    if len(design.groups) == 1 and design.groups[0].n_select == 1:
        names, study = ((problem.metric_names, problem.study) if isinstance(problem, SubsetProblem)
                        else ((design.metric.name,), ""))
        ds = _single_choice_map(design, grams[0], names, study)
    if best_flat < 0:
        return Result(STATUS_MAP["no_finite"], f"none of the {count:,} configurations has a finite {design.metric}",
                      stats=stats, map=ds, problem=problem)
    idx = np.unravel_index(best_flat, tuple(len(c) for c in combos))
    chosen = [combos[g][idx[g]] for g in range(len(combos))]
    obj = design.objective_from_utility(best_u)
    stats.update({"bound": obj, "certified_gap": 0.0, "relative_gap": 0.0, "indices": [c.tolist() for c in chosen]})
    return Result(STATUS_MAP["complete"], f"best of {count:,} configurations ({sizes}), exact",
                  x=design.decision(chosen), objective=obj, stats=stats, map=ds, problem=problem)
