"""The mixed-integer model of the cutting-plane loop (Pyomo, solved by HiGHS through ``appsi``).

Variables: the binaries ``z`` of every group, the continuous pair products ``y`` (exact under
the McCormick inequalities of :class:`trajopt.solvers.subset.Polytope` for binary ``z``) and one
epigraph variable ``t_k`` per operating point. The objective is ``Σ_k t_k`` (or ``min_k t_k``
for the worst case); cuts ``t_k ≤ a + c·x`` are added between rounds and the persistent
interface re-solves warm.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from trajopt.solvers.subset import Polytope

__all__ = ["CutModel", "MilpRound"]


@dataclass(frozen=True)
class MilpRound:
    """What one MILP solve returned.

    Attributes
    ----------
    termination : HiGHS termination condition (Pyomo appsi) or None when HiGHS raised
    highs_status : str
        Its name (or ``"error: ..."``), for ``stats``.
    bound : float or None
        HiGHS's bound on the model's optimum (an upper bound: the model maximises).
    x, t : ndarray or None
        The model's point and epigraph values, loaded when the round solved to optimality.
    """

    termination: Any
    highs_status: str
    bound: float | None = None
    x: np.ndarray | None = None
    t: np.ndarray | None = None


class CutModel:
    """The Pyomo model of a relaxation polytope with epigraph variables, and its HiGHS solver.

    Parameters
    ----------
    poly : Polytope
        The design's polytope: its equalities and inequalities are the model's constraints.
    n_points : int
        Operating points K (one epigraph variable each).
    worst : bool
        Maximise ``min_k t_k`` (else ``Σ_k t_k``).
    mip_gap : float
        HiGHS's relative MIP gap per round.
    verbose : bool
        Stream HiGHS's log.
    """

    def __init__(self, poly: Polytope, n_points: int, worst: bool, *, mip_gap: float, verbose: bool) -> None:
        import pyomo.environ as pe
        from pyomo.contrib.appsi.solvers import Highs

        self._pe = pe
        self.poly = poly
        self.n_points = n_points
        self.n_cuts = 0
        self.model = self._build(pe, poly, n_points, worst)
        self._solver = Highs()
        self._solver.config.mip_gap = float(mip_gap)
        self._solver.config.stream_solver = bool(verbose)
        self._solver.config.load_solution = False

    @staticmethod
    def _build(pe, poly: Polytope, k: int, worst: bool):
        model = pe.ConcreteModel()
        nv = poly.n_var
        is_bin = np.zeros(nv, dtype=bool)
        for zsl in poly.z_slices:
            is_bin[zsl] = True
        model.V = pe.RangeSet(0, nv - 1)
        model.x = pe.Var(model.V, bounds=(0.0, 1.0))
        for v in np.flatnonzero(is_bin):
            model.x[int(v)].domain = pe.Binary
        model.K = pe.RangeSet(0, k - 1)
        model.t = pe.Var(model.K)
        model.lin = pe.ConstraintList()
        _add_rows(model, poly.a_eq, poly.b_eq, equality=True)
        if poly.a_ub is not None:
            _add_rows(model, poly.a_ub, poly.b_ub, equality=False)
        if worst:
            model.s = pe.Var()
            model.worst = pe.Constraint(model.K, rule=lambda mm, kk: mm.s <= mm.t[kk])
            model.obj = pe.Objective(expr=model.s, sense=pe.maximize)
        else:
            model.obj = pe.Objective(expr=sum(model.t[kk] for kk in model.K), sense=pe.maximize)
        model.cuts = pe.ConstraintList()
        return model

    def add_plane(self, k: int, const: float, coef: np.ndarray) -> None:
        """Add the cut ``t_k ≤ const + coef·x``."""
        x = self.model.x
        nz = np.flatnonzero(np.abs(coef) > 0)
        self.model.cuts.add(self.model.t[k] <= float(const) + sum(float(coef[v]) * x[int(v)] for v in nz))
        self.n_cuts += 1

    def solve(self, time_limit: float) -> MilpRound:
        """One MILP solve within ``time_limit`` seconds; the point is loaded only at optimality."""
        from pyomo.contrib.appsi.base import TerminationCondition

        self._solver.config.time_limit = time_limit
        try:
            res = self._solver.solve(self.model)
        except RuntimeError as exc:  # HiGHS failed outright: the caller keeps its incumbent
            return MilpRound(None, f"error: {exc}")
        tc = res.termination_condition
        bound = res.best_objective_bound
        bound = float(bound) if bound is not None and np.isfinite(bound) else None
        if tc is not TerminationCondition.optimal:
            return MilpRound(tc, str(tc.name), bound)
        res.solution_loader.load_vars()
        value = self._pe.value
        x = np.array([value(self.model.x[v]) for v in range(self.poly.n_var)])
        t = np.array([value(self.model.t[kk]) for kk in range(self.n_points)])
        return MilpRound(tc, str(tc.name), bound, x, t)


def _add_rows(model, mat, rhs: np.ndarray, *, equality: bool) -> None:
    """Rows of a sparse ``mat x = rhs`` (or ``≤ rhs``) as constraints of ``model.lin``."""
    mat = mat.tocsr()
    for r in range(mat.shape[0]):
        cols = mat.indices[mat.indptr[r]:mat.indptr[r + 1]]
        vals = mat.data[mat.indptr[r]:mat.indptr[r + 1]]
        expr = sum(float(c) * model.x[int(v)] for v, c in zip(cols, vals))
        model.lin.add(expr == float(rhs[r]) if equality else expr <= float(rhs[r]))
