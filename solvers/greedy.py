"""Greedy sensor selection with swap refinement, for subset-selection problems.

Greedy adds, one at a time, the candidate (of any group with room left) that most improves
the utility; a pressure group whose information comes in pairs starts with its best pair.
Swap refinement then exchanges one chosen sensor for one unchosen sensor of the same group,
the best exchange first, until no exchange improves (a 1-swap local optimum). Every move is
scored on the additive Gramians (7.18) in one vectorised batch.

The returned design carries the certificate of ``trajopt.solvers.subset.linearisation_bound`` taken
at the design itself (a weaker bound than at the relaxed optimum of ``trajopt.solvers.convex``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from trajopt.solvers.options import Options, flag, non_negative_int, positive_float
from trajopt.solvers.protocols import SubsetProblem
from trajopt.solvers.result import Result, Status
from trajopt.solvers.subset import Polytope, certificate_stats, design_of, linearisation_bound
from trajopt.lateral_line import DesignGramians

__all__ = ["solve_greedy", "GreedyOptions", "greedy_indices", "swap_refine", "certify", "STATUS_MAP"]

#: Outcomes of the greedy back-end → trajopt statuses.
STATUS_MAP = {
    "certified": Status.OPTIMAL,      # the certificate closes the gap
    "local_optimum": Status.FEASIBLE,  # no improving swap; gap as certified
    "swap_limit": Status.ITERATION_LIMIT,
    "no_finite": Status.INFEASIBLE,
}


@dataclass(frozen=True)
class GreedyOptions(Options):
    """Options of ``method="greedy"``.

    Attributes
    ----------
    swaps : bool
        Refine the greedy design by exchanges.
    max_swaps : int
        At most this many exchanges (>= 0).
    regularisation : float
        Ridge (> 0, relative to the typical Gramian size) that ranks moves while the Gramian is
        singular (:func:`greedy_indices`).
    certify : bool
        Attach the tangent-plane bound (metrics concave in the Gramian only).
    gap_tol : float
        Relative certified gap (>= 0) below which the design counts as certified optimal.
    """

    swaps: bool = True
    max_swaps: int = 10_000
    regularisation: float = 1e-9
    certify: bool = True
    gap_tol: float = 1e-6

    def __post_init__(self) -> None:
        flag(self, "swaps")
        non_negative_int(self, "max_swaps")
        positive_float(self, "regularisation")
        flag(self, "certify")
        positive_float(self, "gap_tol", allow_zero=True)


class _State:
    """Chosen indices per group and the running Gramian, with the moves' Gramians in batches."""

    def __init__(self, design: DesignGramians, indices: list[list[int]] | None = None) -> None:
        self.design = design
        k, g = design.n_points, design.n_params
        self.lin = [None if grp.linear is None else np.moveaxis(grp.linear, 1, 0) for grp in design.groups]
        self.pw = [None if grp.pairwise is None else np.moveaxis(grp.pairwise, (1, 2), (0, 1)) for grp in design.groups]
        self.sel = [list(map(int, ix)) for ix in (indices or [[] for _ in design.groups])]
        self.w = np.zeros((k, g, g))
        if any(self.sel):
            self.w = design.gramian_of_indices([np.array(s, dtype=np.intp) for s in self.sel])

    def partner_sum(self, gi: int) -> np.ndarray | None:
        """``Σ_{k ∈ A} D_bk`` for every candidate b of group gi, shape (S, K, G, G)."""
        if self.pw[gi] is None:
            return None
        a = self.sel[gi]
        if not a:
            return np.zeros_like(self.pw[gi][:, 0])
        return self.pw[gi][:, a].sum(axis=1)

    def add_moves(self, gi: int) -> tuple[np.ndarray, list]:
        """Gramians after adding each unchosen candidate (or, for an empty pair-only group, each pair)."""
        grp = self.design.groups[gi]
        chosen = set(self.sel[gi])
        free = np.array([b for b in range(grp.size) if b not in chosen], dtype=np.intp)
        if self.lin[gi] is None and not chosen and grp.n_select >= 2:
            i, j = np.triu_indices(free.size, 1)
            a, b = free[i], free[j]
            return self.w + self.pw[gi][a, b], [(int(x), int(y)) for x, y in zip(a, b)]
        inc = np.zeros((free.size,) + self.w.shape)
        if self.lin[gi] is not None:
            inc = inc + self.lin[gi][free]
        ps = self.partner_sum(gi)
        if ps is not None:
            inc = inc + ps[free]
        return self.w + inc, [(int(b),) for b in free]

    def swap_moves(self, gi: int) -> tuple[np.ndarray, list]:
        """Gramians after every single exchange (out a ∈ A, in b ∉ A) within group gi."""
        grp = self.design.groups[gi]
        a = np.array(self.sel[gi], dtype=np.intp)
        chosen = set(self.sel[gi])
        b = np.array([x for x in range(grp.size) if x not in chosen], dtype=np.intp)
        if a.size == 0 or b.size == 0:
            return np.zeros((0,) + self.w.shape), []
        delta = np.zeros((a.size, b.size) + self.w.shape)
        if self.lin[gi] is not None:
            delta = delta - self.lin[gi][a][:, None] + self.lin[gi][b][None, :]
        ps = self.partner_sum(gi)
        if ps is not None:
            delta = delta - ps[a][:, None] + ps[b][None, :] - self.pw[gi][a[:, None], b[None, :]]
        moves = [(int(x), int(y)) for x in a for y in b]
        return (self.w + delta).reshape((-1,) + self.w.shape), moves

    def apply_add(self, gi: int, move: tuple) -> None:
        for b in move:
            self.sel[gi].append(b)
        self.w = self._rebuild()

    def apply_swap(self, gi: int, move: tuple) -> None:
        out, inn = move
        self.sel[gi] = [inn if s == out else s for s in self.sel[gi]]
        self.w = self._rebuild()

    def _rebuild(self) -> np.ndarray:
        k, g = self.design.n_points, self.design.n_params
        w = np.zeros((k, g, g))
        for gi, grp in enumerate(self.design.groups):
            if self.sel[gi]:
                w = w + grp.gramian_of_indices(np.array(self.sel[gi], dtype=np.intp))
        return w


def _scores(design: DesignGramians, w: np.ndarray, ridge: float) -> tuple[np.ndarray, np.ndarray]:
    """(utility, utility of the ridge-regularised Gramian) of a batch (..., K, G, G)."""
    u = design.utility(w)
    eye = np.eye(w.shape[-1]) * ridge
    ur = design.utility(w + eye)
    return np.where(np.isfinite(u), u, -np.inf), np.where(np.isfinite(ur), ur, -np.inf)


def greedy_indices(design: DesignGramians, *, regularisation: float = 1e-9) -> tuple[list[np.ndarray], int]:
    """Greedy selection for every group at once.

    Parameters
    ----------
    design : DesignGramians
    regularisation : float
        Ridge ``δ = regularisation · (typical Gramian size)`` that ranks moves while the
        Gramian is still singular (fewer informative sensors than parameters).

    Returns
    -------
    (indices, evaluations) : one sorted index array per group, and the moves scored.
    """
    st = _State(design)
    ridge = regularisation * design.reference_scale()
    evals = 0
    while True:
        best = None
        for gi, grp in enumerate(design.groups):
            room = grp.n_select - len(st.sel[gi])
            if room <= 0:
                continue
            w, moves = st.add_moves(gi)
            if not moves:
                continue
            if any(len(m) > room for m in moves):
                continue
            evals += len(moves)
            u, ur = _scores(design, w, ridge)
            i = int(np.lexsort((-ur, -u))[0])  # best utility, ties by the regularised one
            key = (u[i], ur[i])
            if best is None or key > best[0]:
                best = (key, gi, moves[i])
        if best is None:
            break
        st.apply_add(best[1], best[2])
    return [np.array(sorted(s), dtype=np.intp) for s in st.sel], evals


def swap_refine(design: DesignGramians, indices: list, *, max_swaps: int = 10_000,
                regularisation: float = 1e-9) -> tuple[list[np.ndarray], int, int, bool]:
    """Best-improvement single exchanges within each group until none improves.

    Returns
    -------
    (indices, swaps, evaluations, converged) : the refined configuration, exchanges made,
        moves scored, and whether a 1-swap local optimum was reached within ``max_swaps``.
    """
    st = _State(design, [list(np.asarray(i).tolist()) for i in indices])
    ridge = regularisation * design.reference_scale()
    cur_u, cur_r = (float(v) for v in _scores(design, st.w, ridge))
    swaps = evals = 0
    while swaps < max_swaps:
        best = None
        for gi in range(len(design.groups)):
            w, moves = st.swap_moves(gi)
            if not moves:
                continue
            evals += len(moves)
            u, ur = _scores(design, w, ridge)
            i = int(np.lexsort((-ur, -u))[0])
            key = (float(u[i]), float(ur[i]))
            if best is None or key > best[0]:
                best = (key, gi, moves[i])
        if best is None:
            return [np.array(sorted(s), dtype=np.intp) for s in st.sel], swaps, evals, True
        (u_new, r_new), gi, move = best
        tol = 1e-12 * max(1.0, abs(cur_u) if np.isfinite(cur_u) else 1.0)
        better = (u_new > cur_u + tol) or (not np.isfinite(cur_u) and r_new > cur_r + 1e-12 * max(1.0, abs(cur_r)))
        if not better:
            return [np.array(sorted(s), dtype=np.intp) for s in st.sel], swaps, evals, True
        st.apply_swap(gi, move)
        cur_u, cur_r = u_new, r_new
        swaps += 1
    return [np.array(sorted(s), dtype=np.intp) for s in st.sel], swaps, evals, False


def certify(design: DesignGramians, points: list[np.ndarray], objective: float, gap_tol: float) -> tuple[dict, bool]:
    """Certificate of ``objective`` from tangent planes at ``points`` (lifted 0/1 or fractional).

    The design is scaled to a unit typical Gramian for the LP; the returned ``stats`` are in
    the metric's own units (see :func:`trajopt.solvers.subset.certificate_stats`).
    """
    scale = design.reference_scale()
    sd = design.scaled(1.0 / scale)
    poly = Polytope.of(sd)
    bound_u, info = linearisation_bound(sd, poly, points(poly) if callable(points) else points)
    stats, ok = certificate_stats(design, objective, bound_u, scale, gap_tol)
    stats.update({"certificate": "tangent planes of the concave utility, maximised over the relaxation polytope (LP, HiGHS)",
                  "certificate_lp": info})
    return stats, ok


def _certificate(design: DesignGramians, idx: list[np.ndarray], obj: float, opts: GreedyOptions) -> tuple[dict, bool]:
    """The greedy design's certificate entries and whether they prove it optimal."""
    if len(design.groups) == 1 and design.groups[0].n_select == 1:
        # choosing one sensor: the first greedy step scored every candidate, the choice is exact
        return {"bound": obj, "certified_gap": 0.0, "relative_gap": 0.0,
                "certificate": "single choice: every candidate scored"}, True
    if opts.certify and design.metric.relaxable:
        return certify(design, lambda poly: [poly.lift(idx)], obj, opts.gap_tol)
    return {}, False


def solve_greedy(problem: SubsetProblem | DesignGramians, **options) -> Result:
    """Greedy selection plus swap refinement.

    Parameters
    ----------
    problem : SubsetProblem or DesignGramians
    **options
        Fields of :class:`GreedyOptions`; unknown options are rejected.

    Returns
    -------
    Result
        ``x`` = chosen polar angles per group (degrees); ``stats`` with ``evaluations``,
        ``swaps``, and ``bound`` / ``certified_gap`` where a certificate applies.
    """
    opts = GreedyOptions.parse("solve(method='greedy')", options)
    t0 = time.perf_counter()
    design = design_of(problem)
    idx, evals = greedy_indices(design, regularisation=opts.regularisation)
    swaps, converged = 0, True
    if opts.swaps:
        idx, swaps, ev2, converged = swap_refine(design, idx, max_swaps=opts.max_swaps,
                                                 regularisation=opts.regularisation)
        evals += ev2
    w = design.gramian_of_indices(idx)
    obj = float(design.objective(w))
    stats = {"method": "greedy" + (" + swap refinement" if opts.swaps else ""), "evaluations": evals,
             "swaps": swaps, "indices": [i.tolist() for i in idx]}
    if not np.isfinite(obj):
        stats["wall_time"] = time.perf_counter() - t0
        return Result(STATUS_MAP["no_finite"], f"greedy found no configuration with a finite {design.metric}",
                      x=design.decision(idx), stats=stats, problem=problem)
    cert, certified = _certificate(design, idx, obj, opts)
    stats.update(cert)
    stats["wall_time"] = time.perf_counter() - t0
    if not converged:
        key, msg = "swap_limit", f"stopped after max_swaps = {opts.max_swaps} exchanges"
    elif certified:
        key, msg = "certified", "greedy + swaps; the tangent-plane certificate closes the gap"
    else:
        key, msg = "local_optimum", "greedy + swaps reached a 1-swap local optimum"
        if "certified_gap" in stats:
            msg += f"; certified gap {stats['certified_gap']:.3g} ({stats['gap_units']})"
    return Result(STATUS_MAP[key], msg, x=design.decision(idx), objective=obj, stats=stats, problem=problem)
