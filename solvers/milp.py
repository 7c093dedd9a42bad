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

The parts: :mod:`trajopt.solvers.milp_model` (the Pyomo model and its HiGHS solver),
:mod:`trajopt.solvers.milp_cuts` (the cuts of each metric's concave form), and here the loop with its
state (:class:`LoopState`), the status table and the result.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass


from trajopt.solvers.greedy import greedy_indices, swap_refine
from trajopt.solvers.milp_cuts import CutGenerator
from trajopt.solvers.milp_model import CutModel, MilpRound
from trajopt.solvers.options import Options, flag, positive_float, positive_int
from trajopt.solvers.protocols import SubsetProblem
from trajopt.solvers.result import Result, Status
from trajopt.solvers.subset import Polytope, certificate_stats, prepare_relaxation
from trajopt import progress
from trajopt.lateral_line import DesignGramians
from trajopt.observability.metrics import Metric

__all__ = ["solve_milp", "MilpOptions", "LoopState", "STATUS_MAP", "termination_status"]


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


def termination_status(termination) -> Status:
    """The trajopt status of a HiGHS termination condition (``None``: HiGHS raised)."""
    if not STATUS_MAP:
        STATUS_MAP.update(_status_map())
    return STATUS_MAP.get(termination, Status.SOLVER_ERROR)


@dataclass(frozen=True)
class MilpOptions(Options):
    """Options of ``method="milp"``.

    Attributes
    ----------
    time_limit : float
        Seconds (> 0) over all rounds.
    max_rounds : int
        MILP solves (>= 1).
    gap_tol : float
        Relative gap (>= 0): stop when the MILP bound is within it of the best design.
    directions : int
        Initial E-optimal (λ_min) cut directions per operating point (>= 1).
    mip_gap : float
        HiGHS's relative MIP gap per round (>= 0).
    verbose : bool
        Stream HiGHS's log.
    """

    time_limit: float = 60.0
    max_rounds: int = 200
    gap_tol: float = 1e-7
    directions: int = 16
    mip_gap: float = 1e-9
    verbose: bool = False

    def __post_init__(self) -> None:
        positive_float(self, "time_limit")
        positive_int(self, "max_rounds")
        positive_float(self, "gap_tol", allow_zero=True)
        positive_int(self, "directions")
        positive_float(self, "mip_gap", allow_zero=True)
        flag(self, "verbose")


@dataclass
class LoopState:
    """The state of the cutting-plane loop.

    Attributes
    ----------
    best_indices : list of ndarray
        The incumbent configuration (the greedy design to start with).
    best_utility : float
        Its utility in the cut model's metric (scaled design).
    rounds : int
        MILP solves that returned.
    bound : float
        The tightest MILP bound so far: an upper bound on every configuration's utility.
    highs_status : str
        HiGHS's last termination condition.
    status : Status or None
        Why the loop stopped (None while it runs).
    """

    best_indices: list
    best_utility: float
    rounds: int = 0
    bound: float = float("inf")
    highs_status: str = "not run"
    status: Status | None = None

    def offer(self, indices: list, utility: float) -> None:
        """Keep ``indices`` if it beats the incumbent."""
        if utility > self.best_utility:
            self.best_indices, self.best_utility = indices, utility

    def tighten(self, bound: float | None) -> None:
        if bound is not None:
            self.bound = min(self.bound, bound)

    def gap_closed(self, gap_tol: float) -> bool:
        return self.bound - self.best_utility <= gap_tol * max(1.0, abs(self.best_utility))


def _limit(state: LoopState, opts: MilpOptions, t0: float) -> tuple[Status | None, float]:
    """The limit reached before another round (or None), and the time left."""
    remaining = opts.time_limit - (time.perf_counter() - t0)
    if remaining <= 0:
        return Status.TIME_LIMIT, remaining
    if state.rounds >= opts.max_rounds:
        return Status.ITERATION_LIMIT, remaining
    return None, remaining


def _after_round(rnd: MilpRound, state: LoopState, cuts: CutGenerator, poly: Polytope, gap_tol: float) -> Status | None:
    """Update the state from one round and add its cuts; the status if the loop ends here."""
    state.highs_status = rnd.highs_status
    if rnd.termination is None:  # HiGHS raised: keep the incumbent
        return Status.SOLVER_ERROR
    state.rounds += 1
    state.tighten(rnd.bound)
    status = termination_status(rnd.termination)
    if status is not Status.OPTIMAL:
        return status
    idx = poly.indices(rnd.x)
    state.offer(idx, cuts.utility(idx))
    if state.gap_closed(gap_tol) or cuts.exact:  # a linear metric's model is exact: its optimum is the optimum
        return Status.OPTIMAL
    if not cuts.refine(idx, rnd.t, state.best_utility):
        return Status.SOLVER_ERROR
    return None


def cutting_planes(model: CutModel, cuts: CutGenerator, state: LoopState, opts: MilpOptions, t0: float) -> LoopState:
    """Solve, cut, repeat — until the bound meets the incumbent or a limit is reached."""
    with progress.bar(opts.max_rounds, "MILP rounds", unit="round") as bar:  # drawn on a terminal only
        while state.status is None:
            limit, remaining = _limit(state, opts, t0)
            if limit is not None:
                state.status = limit
                break
            state.status = _after_round(model.solve(remaining), state, cuts, model.poly, opts.gap_tol)
            bar.update(1)
    return state


def _message(state: LoopState, n_cuts: int, gap: float) -> str:
    if state.status is Status.OPTIMAL:
        return f"certified optimal after {state.rounds} MILP round(s), {n_cuts} cuts (gap {gap:.2g})"
    if state.status in (Status.TIME_LIMIT, Status.ITERATION_LIMIT):
        return f"stopped ({state.status.value}) after {state.rounds} round(s); best design with certified gap {gap:.3g}"
    return f"HiGHS ended with {state.highs_status}; best design found so far (greedy or an earlier round)"


def _result(problem, design: DesignGramians, scale: float, cut_metric: Metric, state: LoopState, n_cuts: int,
            opts: MilpOptions, t0: float) -> Result:
    """The Result in the metric's own units, with the MILP bound as the certificate."""
    obj = float(design.objective(design.gramian_of_indices(state.best_indices)))
    stats = {"method": "MILP cutting planes (Pyomo appsi + HiGHS)", "rounds": state.rounds, "cuts": n_cuts,
             "highs_status": state.highs_status, "scale": scale, "candidates": [grp.size for grp in design.groups],
             "indices": [i.tolist() for i in state.best_indices]}
    if not math.isfinite(obj):  # every configuration is singular: the cut surrogate's ties say nothing
        stats["wall_time"] = time.perf_counter() - t0
        return Result(Status.INFEASIBLE, f"milp found no configuration with a finite {design.metric}",
                      x=design.decision(state.best_indices), stats=stats, problem=problem)
    cert, _ = certificate_stats(design, obj, state.bound, scale, opts.gap_tol, on=cut_metric)
    stats.update(cert)
    stats["wall_time"] = time.perf_counter() - t0
    return Result(state.status, _message(state, n_cuts, stats["certified_gap"]), x=design.decision(state.best_indices),
                  objective=obj, stats=stats, problem=problem)


def solve_milp(problem: SubsetProblem | DesignGramians, **options) -> Result:
    """Exact selection by MILP with tangent-plane (cutting-plane) outer approximation.

    Parameters
    ----------
    problem : SubsetProblem or DesignGramians
    **options
        Fields of :class:`MilpOptions`; unknown options are rejected.

    Returns
    -------
    Result
        ``x`` = chosen polar angles per group (degrees); ``stats`` with ``bound`` (the last
        MILP bound on the optimum, in the metric's units), ``certified_gap``, ``rounds``,
        ``cuts``, ``highs_status``. ``optimal`` when the gap closes; ``time_limit`` /
        ``iteration_limit`` with the incumbent and its gap otherwise.
    """
    opts = MilpOptions.parse("solve(method='milp')", options)
    t0 = time.perf_counter()
    design, scale, sd, poly = prepare_relaxation(problem, "method 'milp'")
    cut_design = sd.with_metric(sd.metric.relaxed(sd.aggregate))
    model = CutModel(poly, sd.n_points, sd.aggregate == "worst", mip_gap=opts.mip_gap, verbose=opts.verbose)
    cuts = CutGenerator(cut_design, poly, model)
    g_idx, _ = greedy_indices(sd)
    g_idx, _, _, _ = swap_refine(sd, g_idx)
    cuts.start(poly.lift(g_idx), opts.directions)
    state = cutting_planes(model, cuts, LoopState(g_idx, cuts.utility(g_idx)), opts, t0)
    return _result(problem, design, scale, cut_design.metric, state, model.n_cuts, opts, t0)
