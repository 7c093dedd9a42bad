"""Verdict on adaptive missions: the mission is itself the closed loop with the estimator.

A single mission (Table 1) is held to:

* ``estimate_error_cells`` — the final MAP estimate within ``ESTIMATE_CELLS = 2`` grid cells
  of the truth on every parameter (Fig 5.8: the posterior concentrates on the truth; the
  shipped files end on the truth's node, so two cells leave room for measurement noise only);
* ``objective_recomputed`` — the metric of the reported formation at the last optimisation,
  recomputed from the recorded vehicle states and estimate. When the estimated flow is slower
  than the vehicles (``v̂_max < 1``) the numpy Gramian engine recomputes it, independent of the
  compiled kernel that scored it, within ``OBJECTIVE_TOLERANCE = 1 %`` (same closed loop, same
  RK4 step: they differ by round-off, ~1e-8 on the shipped moderate files). In strong flow the
  closed loop passes the singular headings of Lemma 1, where the mapping (3.6) flips the sign of
  the saturated turn rate, and the metric is not resolved by the step (for the Fig 5.12
  formation ξ = 0.19, 0.36, 0.58, 1.12 at dt = 0.1, 0.05, 0.025, 0.0125), so two engines cannot
  be held to each other; there the mission's own kernel recomputes it, within
  ``SAME_ENGINE_TOLERANCE = 1e-9`` (the bookkeeping check: this formation, these states and
  this estimate give this objective);
* ``infeasible_under_truth_fraction`` — of the optimisations after the first, the fraction
  whose formation the true flow makes infeasible (Theorem 1) at most ``INFEASIBLE_FRACTION =
  0.05``, the rate Fig 5.13 reports. The first formation is chosen from the random initial
  estimate (Table 1's input), not from measurements, so its feasibility is chance;
* ``chi_settled`` — with a steady score only: ``χ*/r_max`` stays within ``SETTLE_BAND = 0.1``
  of its final value (both coordinates) from iteration ``max(2, ⌈I/2⌉)`` on (Fig 5.8: after
  about four of nine iterations). Table 1's transient score does not settle (docs/studies/adaptive_sampling.md,
  "Why Table 1 needs the steady score to settle"), so it is not held to it.

A Monte Carlo is held to what the reference reports and the shipped files reproduce
(``reference/targets.md``, Chapter 5):

* ``estimate_within_cells_fraction`` — at least ``MONTECARLO_ESTIMATE_FRACTION = 0.95`` of the
  missions end within ``ESTIMATE_CELLS`` of the truth on every parameter (every mission's
  estimate ends on the truth, with either score);
* ``infeasible_under_truth_fraction`` — with the feasibility constraint (strong flow, Fig 5.13):
  fewer than 5 % of all iterations infeasible under the true flow;
Where the missions settle is the reference's claim, not the design's: with a steady score
(Figs 5.9, 5.11) the reproduction record (:class:`trajopt.verdict.Claim`) holds, apart from the
verdict:

* "|c0| → r_max" — the mean final ``|c0|*/r_max`` within ``CENTER_BAND = 0.25`` of 1 (the
  optimum's basin in Fig 5.4 runs from ``r_max − radius``, below which ξ = ∞, to about
  ``1.33 r_max``, beyond which ξ grows; the shipped file settles at 0.93);
* "spread shrinks with iteration" — the standard deviation of ``|c0|*/r_max`` over missions at
  the last iteration at most the one at the first;
* when the radius is free and every candidate may be chosen (Fig 5.11's moderate flow),
  "radius → r_max, biased below r_max" — the mean final ``radius*/r_max`` in
  ``[1 − CENTER_BAND, 1)``: near ``r_max`` by the same band as the centre, and below it. (The
  bound was "at most 1", which the candidates' radii, 0.07–1.33 r_max, meet over three
  quarters of their range and a radius stuck at the smallest candidate meets too.) The shipped
  code settles at 0.27: the claim does not hold, as docs/studies/adaptive_sampling.md reports.
  Under the feasibility constraint the radius grows instead (Fig 5.13).

A mission in another flow (the Holland profile, a user's model) has no figure of the dissertation
to be held to, so no reproduction record; its verdict adds

* ``estimate_relative_error`` — the final MAP estimate within ``ESTIMATE_RELATIVE = 5 %`` of the
  truth on every parameter whose true value is not zero (the worst is named).

A single mission's record: Fig 5.8, the posterior concentrates on the truth
(``estimate_error_cells``) and, with a steady score, ``χ*`` settles (``chi_settled``); Figs
5.12–5.13 (feasibility constraint), fewer than 5 % of the iterations infeasible under the true
flow.
"""

from __future__ import annotations

import math

import numpy as np

from trajopt.problems.adaptive.summary import (estimate_error_cells, iteration_table, montecarlo_statistics,
                                       normalised_formations, settling_iteration)
from trajopt.adaptive.mission import Mission, MissionResult, score_candidates
from trajopt.flows import RankineVortex
from trajopt.verdict import Check, Claim, Validation, Verdict, at_least, at_most, claim_from, relative_difference

__all__ = ["validate", "radius_claim", "estimate_relative_errors", "ESTIMATE_CELLS", "ESTIMATE_RELATIVE", "OBJECTIVE_TOLERANCE", "SAME_ENGINE_TOLERANCE", "INFEASIBLE_FRACTION", "SETTLE_BAND",
           "MONTECARLO_ESTIMATE_FRACTION", "CENTER_BAND", "settle_by"]

ESTIMATE_CELLS = 2.0
ESTIMATE_RELATIVE = 0.05
OBJECTIVE_TOLERANCE = 0.01
SAME_ENGINE_TOLERANCE = 1e-9
INFEASIBLE_FRACTION = 0.05
SETTLE_BAND = 0.1
CENTER_BAND = 0.25
MONTECARLO_ESTIMATE_FRACTION = 0.95


def settle_by(iterations: int) -> int:
    """The iteration by which a steady-score mission's ``χ*`` must have settled."""
    return max(2, math.ceil(iterations / 2))


def _steady(mission: Mission) -> bool:
    return "steady" in mission.scoring.mode


def recompute_objective(mission: Mission, res: MissionResult, x: dict) -> tuple[float, str]:
    """Metric of the formation ``x`` at the last optimisation, and the engine that recomputed it.

    For a Rankine vortex, the numpy engine where the estimated flow is slower than the vehicles,
    else the mission's compiled kernel (module notes); for any other flow the numpy engine.
    """
    estimate = res.estimates[-2]
    rankine = type(mission.truth) is RankineVortex
    engine = "numpy" if not rankine or estimate[mission.param_names.index("v_max")] < 1.0 else "fused"
    eps = None if res.perturbations is None else res.perturbations[-1]
    value = score_candidates(mission, estimate, res.positions[-1][None, :], res.headings[-1][None, :],
                             np.array([x["center_distance"]]), np.array([x["radius"]]), engine=engine, eps=eps)
    return float(value[0]), engine


def _estimate_check(mission: Mission, estimate: np.ndarray) -> tuple[Check, dict]:
    errors = estimate_error_cells(mission, estimate)
    worst = max(errors, key=errors.get)
    return at_most("estimate_error_cells", errors[worst], ESTIMATE_CELLS,
                   f"final MAP estimate against the truth, in grid cells (worst: {worst})"), errors


def estimate_relative_errors(mission: Mission, estimate: np.ndarray) -> dict[str, float]:
    """``|Ω̂_i − Ω_i| / |Ω_i|`` per parameter whose true value ``Ω_i`` is not zero."""
    return {p: abs(float(v) - float(t)) / abs(float(t))
            for p, v, t in zip(mission.param_names, estimate, mission.truth.params) if t != 0}


def _settling_check(mission: Mission, chi: np.ndarray) -> tuple[Check, int]:
    ratio = normalised_formations(mission, chi)
    settled = max(settling_iteration(ratio[:, 0], SETTLE_BAND), settling_iteration(ratio[:, 1], SETTLE_BAND))
    bound = settle_by(len(chi))
    return at_most("chi_settled", settled, bound,
                   f"iteration from which χ*/r_max stays within ±{SETTLE_BAND} of its final value"), settled


def _validate_mission(result) -> Validation:
    mission = result.problem.mission()
    res: MissionResult = result.details
    recomputed, engine = recompute_objective(mission, res, result.x)
    rel = relative_difference(recomputed, result.objective)
    tolerance = OBJECTIVE_TOLERANCE if engine == "numpy" else SAME_ENGINE_TOLERANCE
    after_first = res.feasible_true[1:]
    infeasible = float(np.mean(~after_first)) if after_first.size else 0.0
    estimate, errors = _estimate_check(mission, res.estimates[-1])
    checks = [
        estimate,
        at_most("objective_recomputed", rel, tolerance,
                f"{engine} engine {recomputed:.6g} against the solver's {result.objective:.6g} (relative difference)"),
        at_most("infeasible_under_truth_fraction", infeasible, INFEASIBLE_FRACTION,
                "optimisations after the first whose formation the true flow makes infeasible (Theorem 1)"),
    ]
    summary = {"iterations": iteration_table(mission, res), "estimate": res.final_estimate,
               "truth": dict(zip(mission.param_names, map(float, mission.truth.params))),
               "estimate_error_cells": errors, "objective_recomputed": recomputed,
               "objective_engine": engine, "objective_relative_difference": rel,
               "infeasible_under_truth_after_first": infeasible}
    rankine = type(mission.truth) is RankineVortex
    if not rankine:
        relative = estimate_relative_errors(mission, res.estimates[-1])
        summary["estimate_relative_error"] = relative
        if relative:
            worst = max(relative, key=relative.get)
            checks.append(at_most("estimate_relative_error", relative[worst], ESTIMATE_RELATIVE,
                                  f"final MAP estimate against the truth, relative (worst: {worst})"))
    if not rankine:
        claims = []  # no figure of the dissertation holds a mission in another flow
    elif mission.candidates.feasible_only:
        claims = [claim_from("5.13", "< 5 % of iterations infeasible under the true flow (after the first)", checks[2])]
    else:
        claims = [claim_from("5.8", "the posterior concentrates on the truth (final MAP error, grid cells)", estimate)]
    if _steady(mission):
        settled, summary["settled_from_iteration"] = _settling_check(mission, res.chi)
        checks.append(settled)
        if rankine and not mission.candidates.feasible_only:
            claims.append(claim_from("5.8", "χ* settles after about four iterations (iteration from which χ*/r_max "
                                     f"stays within ±{SETTLE_BAND:g} of its final value)", settled))
    else:
        summary["settled_from_iteration"] = _settling_check(mission, res.chi)[1]
    return Validation(Verdict(tuple(checks)), summary, reproduction=tuple(claims))


def radius_claim(mean_radius_over_r_max: float) -> Claim:
    """Fig 5.11's "radius → r_max, biased below r_max": the mean final ``radius*/r_max`` in
    ``[1 − CENTER_BAND, 1)`` (module notes)."""
    a = float(mean_radius_over_r_max)
    return Claim("5.11", "radius → r_max, biased below r_max (mean radius*/r_max at the last iteration)",
                 bool(1.0 - CENTER_BAND <= a < 1.0), a, f"in [{1.0 - CENTER_BAND:g}, 1)")


def _validate_montecarlo(result) -> Validation:
    mission = result.problem.mission()
    stats = montecarlo_statistics(mission, result.details, within=ESTIMATE_CELLS)
    its = stats["iterations"]
    checks = [at_least("estimate_within_cells_fraction", stats["estimate_error_cells"]["within_fraction"],
                       MONTECARLO_ESTIMATE_FRACTION,
                       f"missions whose final estimate is within {ESTIMATE_CELLS:g} cells of the truth")]
    if mission.candidates.feasible_only:
        checks.append(at_most("infeasible_under_truth_fraction", stats["infeasible_under_truth_fraction"],
                              INFEASIBLE_FRACTION, "iterations infeasible under the true flow (Fig 5.13: < 5 %)"))
    if type(mission.truth) is not RankineVortex:  # no figure of the dissertation holds another flow
        return Validation(Verdict(tuple(checks)), stats, reproduction=())
    claims: list[Claim] = []
    if mission.candidates.feasible_only:
        claims.append(claim_from("5.13", "< 5 % of iterations infeasible under the true flow", checks[-1]))
    if _steady(mission):
        d, a = its[-1]["center_distance_over_r_max"], its[-1]["radius_over_r_max"]
        figure = "5.11" if mission.candidates.radii.size > 1 else "5.9"
        near = abs(d["mean"] - 1.0)
        claims.append(Claim(figure, "mean optimal |c0| → r_max (|mean |c0|*/r_max − 1| at the last iteration)",
                            near <= CENTER_BAND, near, CENTER_BAND))
        first = its[0]["center_distance_over_r_max"]["std"]
        claims.append(Claim(figure, "the spread of |c0|*/r_max over missions shrinks with iteration (std at the last "
                            "iteration, at most the first's)", d["std"] <= first, d["std"], first))
        if mission.candidates.radii.size > 1 and not mission.candidates.feasible_only:
            claims.append(radius_claim(a["mean"]))
    return Validation(Verdict(tuple(checks)), stats, reproduction=tuple(claims))


def validate(result) -> Validation:
    """Verdict on a solved mission or Monte Carlo (module notes), with its summary tables."""
    if isinstance(result.details, MissionResult):
        return _validate_mission(result)
    return _validate_montecarlo(result)
