"""Verdict on a level-set guidance run, by paths independent of the one that produced it.

A cost-to-go run (Fig 6.3(c)):

* ``reaches_target`` — the followed path ends within one cell of the target;
* ``J_rises`` and ``largest_J_rise`` — ``J`` re-interpolated along the path by
  :class:`scipy.interpolate.RegularGridInterpolator` (not the follower's kernel) rises on at
  most as many steps as the follower took discrete fallbacks, each rise below one cell's cost
  (``max l × cell``, the snap onto a node that starts a fallback): the path descends ``J``;
* ``path_cost_matches_J`` — ``∫ l ds`` along the path (trapezoidal, ``l`` interpolated) against
  ``J(r0)``, within 5 % relative (the first-order march's error, ≈ 0.15 cells × l, plus the
  quadrature's; a field or a path that is not the optimum of (2.7) is far off);
* ``not_above_straight`` — ``J(r0)`` at most the cost of the straight segment from ``r0`` to the
  target under the same ``l`` (1 % slack for the march's discretisation error): fast marching
  returns the minimum over paths;
* ``finite``.

A closed loop (Figs 6.4(d–f), 6.5(d–f)), as the receding-horizon study's:

* ``truth_reflown`` — the commands flown, integrated afresh by (6.13) from the start, end at the
  reported final position (to 1e-9);
* ``slot_reached`` — that re-flown true final position within ``slot_tolerance`` (0.1 wingspans,
  the issue's number) of the slot;
* ``estimate_at_truth`` — the reported final estimate within ``estimate_cells`` filter cells of
  the re-flown truth in y_L and z_L; ``estimate_recorded`` — it is the filter's last MAP;
* ``within_bounds`` — every ``|u| <= u_max`` (the law saturates the norm), ``finite``;
* ``filter_converged`` — the filter's convergence time (the first sensor instant from which the
  estimate stays within ``convergence_cells`` of the truth in y_L and z_L to the end; inf when
  it never does) at most the file's ``convergence_time_max`` (10 s of T = 15 s). The final
  estimate alone (``estimate_at_truth``, two cells at the last instant) passes a filter that
  wanders in and out of the truth's cell. Measured: Fig 6.5(d–f) converges at 2.6 s; Fig
  6.4(d–f) never stays within one cell (inf, final error 1.13 cells), so that file's design
  verdict fails (docs/studies/levelset_guidance.md).

A comparison. The reference's claim — "the wavefront propagation technique produced a trajectory
causing the recursive Bayesian filter to converge twice as fast as the receding horizon method,
which was common in most simulations" (§6.5.2) — is the reproduction record's
(:class:`trajopt.verdict.Claim`: it holds when the median paired ratio is at least 2 and the
level-set filter is faster on more than half the seeds), not a check of the design verdict: the
reference gives it as an observation over unstated runs, with no definition of convergence, no
filter tolerance and no count; a first-passage time of a 5 Hz MAP estimate is a noisy
statistic, so a design verdict on it would test the sample, not the method. (The summary's
``claim_holds``, shown false beside a verdict that read "passed", now mirrors the record.)
What the science does support, and is checked, per law over every seed: the run flew to the end
(``runs_completed``), the slot is reached within ``slot_tolerance`` (targets.md, Fig 6.4: "both
guidance laws reach r_des with the estimate") on at least ``reach_fraction`` of the seeds
(``slot_reached_fraction``), and the final estimate is within ``estimate_cells`` of the truth on
as many (``estimate_at_truth_fraction``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from trajopt.verdict import Claim, Validation, Verdict, at_least, at_most, claim_from, holds, relative_difference
from trajopt.vehicles.follower import relative_position_rate

__all__ = ["validate", "LevelSetTrace", "CLAIM", "comparison_claim", "deviation_claim"]

_BOUND_SLACK = 1e-9
#: §6.5.2, as the comparison reports it
CLAIM = ("the level-set law's filter converges about twice as fast as the receding-horizon law's, "
         "in most runs (§6.5.2)")


@dataclass(frozen=True, eq=False)
class LevelSetTrace:
    """What the figures draw: the cost grid and log ξ (ny, nz), the field, the target, and the run
    (a FollowResult, a ClosedLoopResult, or the comparison's list of run records)."""

    cost_y: np.ndarray
    cost_z: np.ndarray
    cost: np.ndarray
    field: Any
    target: np.ndarray
    run: Any


def _trace(result) -> LevelSetTrace:
    p = result.problem
    y, z, table = p.log_xi()
    return LevelSetTrace(y, z, table, p.cost_to_go(), p.endpoints()[1], result.details)


def _line_cost(lookup, a: np.ndarray, b: np.ndarray, samples: int) -> float:
    """``∫ l ds`` along the segment a→b by the trapezoidal rule over ``samples`` points."""
    s = np.linspace(0.0, 1.0, samples)
    pts = a[None, :] + s[:, None] * (b - a)[None, :]
    return float(np.trapezoid(lookup(pts), s) * np.linalg.norm(b - a))


def _validate_cost_to_go(result) -> Validation:
    p, path = result.problem, result.details
    f = p.cost_to_go()
    start, target = p.endpoints()
    cell = max(f.spacing)
    j_lookup = RegularGridInterpolator((f.x, f.y), f.J)
    finite_l = np.where(np.isfinite(f.cost), f.cost, np.nanmax(np.where(np.isfinite(f.cost), f.cost, np.nan)))
    l_lookup = RegularGridInterpolator((f.x, f.y), finite_l)
    values = j_lookup(path.path)
    rises = np.diff(values)
    n_rises = int(np.sum(rises > 0.0))
    largest = float(max(rises.max(initial=0.0), 0.0))
    miss = float(np.linalg.norm(path.path[-1] - target))
    seg = np.linalg.norm(np.diff(path.path, axis=0), axis=1)
    l_path = l_lookup(path.path)
    path_cost = float(np.sum(0.5 * (l_path[1:] + l_path[:-1]) * seg))
    j0 = float(j_lookup(start[None, :])[0])
    straight = _line_cost(l_lookup, start, target, 2001)
    checks = (
        at_most("reaches_target", miss, cell, "distance of the path's end from the target, wingspans (one cell)"),
        at_most("J_rises", n_rises, path.fallbacks,
                f"steps on which J rises, against the {path.fallbacks} discrete fallbacks"),
        at_most("largest_J_rise", largest, cell * float(np.max(finite_l)), "largest rise of J on one step, "
                "against one cell's cost"),
        at_most("path_cost_matches_J", relative_difference(path_cost, j0), 0.05,
                f"integral of l along the path {path_cost:.6g} against J(r0) = {j0:.6g} (relative)"),
        at_most("not_above_straight", (j0 - straight) / straight, 0.01,
                f"(J(r0) - straight) / straight; straight segment's cost {straight:.6g} under the same l"),
        holds("finite", bool(np.all(np.isfinite(path.path)) and np.all(np.isfinite(values))), "no NaN on the path"),
    )
    descends = bool(checks[1].passed and checks[2].passed)
    claims = (Claim("6.3", "(c) the fast-marching path between the same points descends ∇J (steps on which J rises, "
                    "largest rise)", descends, {"J_rises": n_rises, "largest_J_rise": largest},
                    f"rises <= {path.fallbacks} fallbacks, each <= {checks[2].tolerance:.4g}"),
              claim_from("6.3", "(c) the path reaches the target (distance of its end, wingspans)", checks[0]))
    summary = {"path_end_miss": miss, "J_start": j0, "path_cost": path_cost, "straight_cost": straight,
               "J_rises": n_rises, "fallbacks": path.fallbacks, "path_length": path.length,
               "straight_length": float(np.linalg.norm(target - start)),
               "max_departure_from_straight_z": float(np.max(np.abs(path.path[:, 1] - start[1])))}
    return Validation(Verdict(checks), summary, _trace(result), claims)


def _validate_closed_loop(result) -> Validation:
    p, outcome, v = result.problem, result.details, result.problem.validation
    h = outcome.history
    r0, r_des = p.endpoints()
    reported = result.extra
    final = np.asarray(reported["final_position"], dtype=float)
    estimate = np.asarray(reported["final_estimate"], dtype=float)
    moved = np.diff(h.piece_times)[:, None] * relative_position_rate(h.piece_controls)
    reflown = r0 + moved.sum(axis=0)
    norms = np.linalg.norm(h.piece_controls, axis=1) if h.piece_controls.size else np.zeros(1)
    arrays = [h.truth, h.estimate, h.piece_controls, *h.marginals.values()]
    miss = float(np.linalg.norm(reflown - r_des))
    cells = float(np.max(np.abs(estimate - reflown) / h.spacing[:2]))
    converged_at = float(outcome.filter_convergence_time(v.convergence_cells))
    checks = (
        at_most("truth_reflown", float(np.linalg.norm(reflown - final)), 1e-9,
                "distance between the reported final position and the commands re-flown by (6.13) from the start"),
        at_most("slot_reached", miss, v.slot_tolerance,
                f"distance of the re-flown true final position from the slot {r_des.tolist()}, wingspans"),
        at_most("estimate_at_truth", cells, v.estimate_cells,
                "largest error of the final estimate in y_L, z_L against the re-flown truth, in filter grid cells"),
        at_most("estimate_recorded", float(np.max(np.abs(estimate - h.estimate[-1, :2]))), 1e-12,
                "reported final estimate against the filter's last MAP"),
        at_most("within_bounds", float(norms.max()) / p.guidance.u_max - 1.0, _BOUND_SLACK,
                "largest |u| / u_max - 1"),
        holds("finite", all(np.all(np.isfinite(a)) for a in arrays),
              "no NaN in the truth, estimates, commands or marginals"),
        at_most("filter_converged", converged_at, v.convergence_time_max,
                f"s from which the estimate stays within {v.convergence_cells:g} filter cells of the truth in y_L, z_L "
                "to the end (inf: never)"),
    )
    figure = "6.5" if float(np.linalg.norm(r_des)) < 1e-12 else "6.4"  # refuelling at (0, 0), else formation flight
    claims = [Claim(figure, "the level-set law reaches r_des with the estimate (re-flown slot miss, wingspans; final "
                    "estimate error, cells)", bool(checks[1].passed and checks[2].passed),
                    {"slot_miss": miss, "final_estimate_error_cells": cells},
                    f"miss <= {v.slot_tolerance:g}, estimate <= {v.estimate_cells:g} cells")]
    if figure == "6.5":
        claims.append(claim_from("6.5", "the (y_L, z_L) estimate converges, unaffected by slow Γ_L convergence "
                                 "(filter convergence time, s)", checks[-1]))
    summary = {
        "slot_miss": miss,
        "final_estimate_error_cells": cells,
        "filter_convergence_time": converged_at,
        "convergence_cells": v.convergence_cells,
        "gamma_l_final_error_cells": float(abs(h.estimate[-1, 2] - h.truth[-1, 2]) / h.spacing[2]),
    }
    return Validation(Verdict(checks), summary, _trace(result), tuple(claims))


def _validate_comparison(result) -> Validation:
    p, runs, v = result.problem, result.details, result.problem.validation
    spacing = p.estimator.grid()
    cell = np.array([spacing.spacing("y_L"), spacing.spacing("z_L")])
    _, r_des = p.endpoints()
    checks, summary = [], {}
    for law in ("levelset", "receding_horizon"):
        mine = [r for r in runs if r["law"] == law]
        # from the traces, not from the reported metrics
        misses = np.array([np.linalg.norm(r["truth"][-1] - r_des) for r in mine])
        est_cells = np.array([np.max(np.abs(r["estimate"][-1] - r["truth"][-1]) / cell) for r in mine])
        done = sum(r["status"] in ("optimal", "feasible") and abs(r["times"][-1] - p.t_final) < 1e-6 for r in mine)
        checks += [
            at_least(f"runs_completed[{law}]", done, len(p.seeds()), "runs flown to t_final with a successful status"),
            at_least(f"slot_reached_fraction[{law}]", float(np.mean(misses <= v.slot_tolerance)), v.reach_fraction,
                     f"fraction of seeds whose true final position is within {v.slot_tolerance:g} of the slot"),
            at_least(f"estimate_at_truth_fraction[{law}]", float(np.mean(est_cells <= v.estimate_cells)),
                     v.reach_fraction, f"fraction of seeds with the final estimate within {v.estimate_cells:g} cells"),
        ]
        summary[f"worst_slot_miss[{law}]"] = float(misses.max())
    q = result.extra["comparison_table"]["paired_ratio"]
    claim = comparison_claim(q)
    straight = float(np.linalg.norm(np.asarray(p.guidance.start, dtype=float) - r_des))
    lengths = {law: {r["seed"]: float(np.sum(np.linalg.norm(np.diff(np.asarray(r["truth"]), axis=0), axis=1)))
                     for r in runs if r["law"] == law} for law in ("levelset", "receding_horizon")}
    deviation = deviation_claim(lengths, straight, figure="6.4" if float(np.linalg.norm(r_des)) > 1e-12 else "§6.5.2")
    # claim and claim_holds mirror the reproduction record for the comparison table's figure
    summary.update(claim=CLAIM, claim_holds=claim.holds, median_convergence_ratio=q["median_rhc_over_levelset"],
                   fraction_levelset_faster=q["fraction_levelset_faster"], fraction_ratio_at_least_2=q["fraction_at_least_2"],
                   seeds_both_converged=q["seeds_both_converged"])
    summary.update(median_path_over_straight={law: float(np.median(list(v.values()))) / straight
                                              for law, v in lengths.items()})
    return Validation(Verdict(tuple(checks)), summary, _trace(result), (claim, deviation))


def deviation_claim(lengths: dict, straight: float, figure: str = "6.4") -> Claim:
    """Fig 6.4's "the level-set path deviates less" from the comparison's true paths.

    Parameters
    ----------
    lengths : dict
        ``{"levelset": {seed: length}, "receding_horizon": {seed: length}}``, the length of each
        run's true path over its sensor instants (wingspans).
    straight : float
        The distance from the nominal start to the slot (wingspans).
    figure : str
        ``"6.4"`` at Fig 6.4's formation-flight slot; the refuelling comparison measures the same
        claim at its own slot (``"§6.5.2"``).

    Notes
    -----
    The reference reads it off one run of each law ("fewer deviations due to estimation error").
    Measured here as the true path's length over the straight distance, per seed: the claim holds
    when the level-set law's median is below the receding-horizon law's and its path is the
    shorter on more than half of the seeds flown by both.
    """
    seeds = sorted(set(lengths["levelset"]) & set(lengths["receding_horizon"]))
    ls = np.array([lengths["levelset"][s] for s in seeds]) / straight
    rh = np.array([lengths["receding_horizon"][s] for s in seeds]) / straight
    shorter = float(np.mean(ls < rh)) if seeds else float("nan")
    ok = bool(seeds) and float(np.median(ls)) < float(np.median(rh)) and shorter > 0.5
    return Claim(figure, "the level-set path deviates less than the receding-horizon path (median true path length "
                         "over the straight distance, per law; fraction of seeds where the level-set path is shorter)",
                 ok, {"levelset": float(np.median(ls)) if seeds else float("nan"),
                      "receding_horizon": float(np.median(rh)) if seeds else float("nan"), "fraction_shorter": shorter},
                 "levelset < receding_horizon and fraction shorter > 0.5")


def comparison_claim(q: dict) -> Claim:
    """§6.5.2's claim (:data:`CLAIM`) from the comparison's paired convergence ratios.

    It holds when the median ratio (receding horizon over level set) of the filter convergence
    times is at least 2 and the level-set filter is faster on more than half of the seeds that
    converged under both laws (module notes).
    """
    median, faster = float(q["median_rhc_over_levelset"]), float(q["fraction_levelset_faster"])
    ok = bool(math.isfinite(median) and median >= 2.0 and faster > 0.5)
    return Claim("§6.5.2", CLAIM, ok, {"median_rhc_over_levelset": median, "fraction_levelset_faster": faster,
                                       "seeds_both_converged": q["seeds_both_converged"]},
                 "median >= 2 and fraction faster > 0.5")


def validate(result) -> Validation:
    """The verdict of a cost-to-go run, a closed loop or a comparison (module notes)."""
    kind = result.problem.run_kind
    if kind == "cost_to_go":
        return _validate_cost_to_go(result)
    if kind == "closed_loop":
        return _validate_closed_loop(result)
    return _validate_comparison(result)
