"""Verdict on a Chapter 4 run: speed consensus, phase spacing, climb-rate bound, estimate error.

Closed-loop scenarios (``parallel``, ``splay``) are held to, at the end of the run:

* ``speed_consensus`` — ``max_k |s_k − s0| ≤ validation.speed_tol`` (default 0.05 m/s;
  Theorem 6 / Corollaries 3–4: the speeds converge to ``s0``);
* ``course`` (parallel) — ``max_k |γ_k − γ0| ≤ validation.course_tol`` (0.01 rad);
* ``altitudes_theorem5`` (parallel) — each final altitude within 2 % of the Theorem 5 altitude
  for its flow-relative speed (the vehicles settle at different altitudes, Fig 4.4);
* ``phase_spacing`` (splay) — sorted phase gaps within ``validation.phase_tol`` (0.1 rad) of
  ``2π/n`` (Theorem 7);
* ``centres`` (splay) — every circle centre within ``validation.center_tol`` (1 km) of ``c0``;
* ``climb_rate_bound`` — ``max |λ_k| ≤ z2_max / K_λ`` over the second part of the run (after
  ``settle_fraction`` of it): Propositions 1–2 make the set ``|λ| ≤ z2_max/K_λ`` attracting
  and invariant, so the bound holds once it is entered (|λ| can reach 2 z2_max at the start).
  Their proof rests on a premise, ``|ż2^d| ≤ z2_max`` (with (4.26), ``λ̇ = ż2^d − K_λ λ``, the
  error settles within ``sup|ż2^d| / K_λ``); nothing in the laws enforces it — (4.14) clips
  ``z2^d`` to ``±z2_max`` but not its rate. The summary reports the measured
  ``max_climb_demand_rate`` (``sup|ż2^d|`` after settling, per-step differences) and whether the
  premise held, so that a failed bound can be told from a failed premise. Measured on the
  Fig 4.5 file: ``sup|ż2^d|`` = 1.8 m/s² with K̂_γ = 1 (premise holds, |λ| ≤ 0.90 m/s); with
  K_γ = 1e-4 s/m² (K̂_γ = 86) the desired climb rate jumps between its clips within one step,
  ``sup|ż2^d|`` = 4 m/s² = 2 z2_max/dt, and the bound is no longer guaranteed — on either
  vehicle model (4.5) or (4.1), so it is the steering gain and not the Aerosonde model that
  breaks the premise (with that gain and the earlier phase weight the Fig 4.5 file measured
  |λ| = 1.49 m/s > 1.33). A bound exceeded always means the premise failed: at a maximum of
  |λ| (4.26) gives ``|ż2^d| = K_λ |λ| > z2_max``. On the estimated flow (Fig 4.6) the control
  model changes at every filter update, so ``z2^d`` jumps there (measured 3.8 m/s²); the bound
  held (|λ| ≤ 1.10 m/s) but is not guaranteed;
* ``estimate`` (with estimation) — the MAP estimates of ``W_ref`` and ``r_max`` within
  ``estimate_rtol`` (10 %) of the truth; ``h0_estimate`` and ``mu_estimate`` — the MAP ``h0``
  and ``μ`` within ``h0_rtol`` and ``mu_rtol`` of the truth (the file states them, 10 % each);
  and ``<name>_credible`` — each true parameter inside its final 95 % credible interval. The
  credible intervals alone cannot fail a filter that has learnt nothing: an interval as wide as
  the prior holds the truth. ``h0`` enters (4.4) only through ``ln(z/h0)/ln(h_ref/h0)`` and
  trades off against ``W_ref``, and ``μ`` only shapes the flow outside ``r_max``, which the
  20.1 km circle about 6.7 km barely leaves; with σ = 2 m/s their posteriors stay wide.
  Measured on ``splay_estimated_flow.toml``: MAP h0 = 7.83 against 12 (34.7 %, interval
  (5.96, 22.0) m), μ = 0.467 against 0.6 (22.2 %, interval (0.39, 0.93)), so the file fails
  ``h0_estimate`` and ``mu_estimate``: the formation is reached on an estimate that has not
  converged to the truth in h0 and μ (docs/studies/shear_speed_regulation.md).

Apart from the design verdict, the reproduction record (:class:`trajopt.verdict.Claim`) holds
the reference's claims, by figure: Fig 4.3 (the closed loop agrees with Theorem 5's maps),
Fig 4.4 (the speeds reach consensus at different steady altitudes), Fig 4.5 (the splay
formation is reached), Fig 4.6 (the splay formation is reached; the estimates converge to the
truth, each parameter within its tolerance).

The feasibility map (Fig 4.3) is held to Theorem 5 by simulation: the straight trajectory at
``map.check_feasible`` (γ0, s0) is flown by one vehicle under the closed loop and reaches
``s0`` within ``speed_tol``; the one at ``map.check_infeasible`` stays at least 1 m/s away; the
map agrees with both; and the circle map of Fig 4.3(c) says the circle about ``c0`` is feasible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trajopt.control.splay import phase_spacing_error
from trajopt.shear.feasibility import straight_feasibility
from trajopt.shear.estimation import SHEAR_PARAMETERS
from trajopt.verdict import Claim, Validation, Verdict, at_least, at_most, claim_from, holds

__all__ = ["validate", "FeasibilityTrace"]


@dataclass(frozen=True)
class FeasibilityTrace:
    """What the Fig 4.3 figures draw beyond the map: the circle map and the two checked runs."""

    circle_x: np.ndarray
    circle_y: np.ndarray
    circle_feasible: np.ndarray
    feasible_run: object
    infeasible_run: object


def _validate_map(result) -> Validation:
    p = result.problem
    m = p.map
    flow = p.flow.build()
    band = p.map_band()
    runs, checks = [], []
    for label, (g0, s0) in (("feasible", m.check_feasible), ("infeasible", m.check_infeasible)):
        theorem = bool(straight_feasibility(flow, s0, g0, m.v0, band).feasible)
        tr = p.fly(n=1, speeds=[m.v0], course=g0, speed=s0)
        err = float(np.abs(tr.speed[-1, 0] - s0))
        runs.append(tr)
        checks.append(holds(f"theorem5_{label}", theorem == (label == "feasible"),
                            f"Theorem 5 at (γ0, s0) = ({g0:.3f}, {s0:g}) says {'feasible' if theorem else 'infeasible'}"))
        if label == "feasible":
            checks.append(at_most("reached_feasible", err, p.validation.speed_tol,
                                  "closed loop reaches the feasible speed (m/s)"))
        else:
            checks.append(at_least("not_reached_infeasible", err, 1.0, "closed loop misses the infeasible speed (m/s)"))
    feas = np.asarray(result.map["feasible"].values) if result.map is not None else np.zeros(0)
    checks.append(holds("map_mixed", bool(feas.size and 0 < feas.mean() < 1), "the map has feasible and infeasible cells"))
    xs, ys, ok = p.circle_map()
    ic = int(np.argmin(np.abs(xs - p.control.center_x)))
    jc = int(np.argmin(np.abs(ys - p.control.center_y)))
    checks.append(holds("circle_about_c0_feasible", bool(ok[jc, ic]),
                        f"Fig 4.3(c): circle of radius {p.control.radius:g} m about c0 at {p.map.circle_speed:g} m/s"))
    summary = {"feasible_fraction": float(feas.mean()) if feas.size else None,
               "circle_feasible_fraction": float(ok.mean())}
    by_name = {c.name: c for c in checks}
    claims = (claim_from("4.3", "Theorem 5's straight-trajectory map: the closed loop reaches s0 where it says feasible "
                         "(m/s from s0)", by_name["reached_feasible"]),
              claim_from("4.3", "Theorem 5's straight-trajectory map: the closed loop misses s0 where it says infeasible "
                         "(m/s from s0)", by_name["not_reached_infeasible"]),
              claim_from("4.3", "Theorem 5's circle map (c): the circle about c0 is feasible", by_name["circle_about_c0_feasible"]))
    return Validation(Verdict(tuple(checks)), summary, FeasibilityTrace(xs, ys, ok, runs[0], runs[1]), claims)


def _validate_loop(result) -> Validation:
    p = result.problem
    tr = result.details
    tol = p.validation
    s0 = p.control.speed
    checks = []
    speed_err = float(np.max(np.abs(tr.speed[-1] - s0)))
    checks.append(at_most("speed_consensus", speed_err, tol.speed_tol, "max_k |s_k - s0| at the end (m/s)"))
    settle = tr.t >= tol.settle_fraction * tr.t[-1]
    lam = float(np.max(np.abs(tr.climb_error[settle])))
    z2_max = p.vehicles.climb_rate_max
    bound = z2_max / p.control.climb_gain
    demand = float(np.max(tr.climb_demand_rate[settle])) if tr.climb_demand_rate.size else float("nan")
    premise = bool(demand <= z2_max)
    checks.append(at_most("climb_rate_bound", lam, bound,
                          f"max |λ_k| after settling vs z2_max/K_λ (m/s); Proposition 2's premise sup|ż2^d| "
                          f"= {demand:.3g} <= z2_max = {z2_max:g}: {'holds' if premise else 'fails'}"))
    summary = {"final_speed_consensus_error": speed_err, "max_climb_rate_error": lam, "climb_rate_bound": bound,
               "max_climb_demand_rate": demand, "prop2_premise_holds": premise,
               "climb_error_bound_from_demand": demand / p.control.climb_gain}
    if p.scenario == "parallel":
        course_err = float(np.max(np.abs(np.angle(np.exp(1j * (tr.course[-1] - p.control.course))))))
        checks.append(at_most("course", course_err, tol.course_tol, "max_k |γ_k - γ0| at the end (rad)"))
        veh, _, _ = p.build_loop()
        v0 = np.broadcast_to(np.asarray(veh.speed, float), tr.z1[-1].shape)
        expect = np.array([float(straight_feasibility(veh.flow, s0, p.control.course, v).altitude) for v in v0])
        rel = float(np.max(np.abs(tr.z1[-1] - expect) / expect))
        checks.append(at_most("altitudes_theorem5", rel, 0.02, "final altitudes vs the Theorem 5 altitudes (relative)"))
        summary.update(course_error=course_err, theorem5_altitudes=expect.tolist(), altitude_rel_error=rel)
        claims = [claim_from("4.4", "the speeds reach consensus s0 (max_k |s_k − s0| at the end, m/s)", checks[0]),
                  claim_from("4.4", "different steady altitudes, each Theorem 5's for its flow-relative speed "
                             "(largest relative error)", checks[-1])]
    else:
        spacing = float(phase_spacing_error(tr.course[-1]))
        checks.append(at_most("phase_spacing", spacing, tol.phase_tol, "sorted phase gaps vs 2π/n (rad)"))
        cen = tr.r[-1] + 1j * p.control.radius * np.exp(1j * tr.course[-1])
        cerr = float(np.max(np.abs(cen - p.control.center)))
        checks.append(at_most("centres", cerr, tol.center_tol, "max_k |c_k - c0| (m)"))
        summary.update(final_phase_spacing_error=spacing, center_error=cerr)
        figure = "4.6" if tr.estimates else "4.5"
        splay = bool(checks[0].passed and checks[-2].passed and checks[-1].passed)
        claims = [Claim(figure, "equally spaced (splay) circular formation about c0 at the common speed s0", splay,
                        {"speed_error": speed_err, "phase_spacing_error": spacing, "center_error": cerr},
                        f"speed <= {tol.speed_tol:g} m/s, phase gaps <= {tol.phase_tol:g} rad, "
                        f"centres <= {tol.center_tol:g} m")]
    if tr.estimates:
        truth = p.flow.truth()
        rel = {k: abs(float(tr.estimates[k][-1]) - truth[k]) / abs(truth[k]) for k in SHEAR_PARAMETERS}
        worst = max(("W_ref", "r_max"), key=rel.get)
        checks.append(at_most("estimate", rel[worst], tol.estimate_rtol,
                              f"largest relative MAP error of W_ref, r_max ({worst}) against the truth"))
        for k, rtol in (("h0", tol.h0_rtol), ("mu", tol.mu_rtol)):
            checks.append(at_most(f"{k}_estimate", rel[k], rtol,
                                  f"relative MAP error of {k} = {float(tr.estimates[k][-1]):.4g} against the truth "
                                  f"{truth[k]:g}"))
        rtols = {"W_ref": tol.estimate_rtol, "r_max": tol.estimate_rtol, "h0": tol.h0_rtol, "mu": tol.mu_rtol}
        claims += [Claim("4.6", f"the estimate of {k} converges to the truth {truth[k]:g} (relative MAP error)",
                         rel[k] <= rtols[k], rel[k], rtols[k]) for k in SHEAR_PARAMETERS]
        for k in SHEAR_PARAMETERS:
            lo, hi = tr.intervals[k]
            checks.append(holds(f"{k}_credible", lo <= truth[k] <= hi,
                                f"true {k} = {truth[k]:g} in the final 95 % credible interval ({lo:.4g}, {hi:.4g})"))
        summary.update(final_estimate={k: float(tr.estimates[k][-1]) for k in SHEAR_PARAMETERS}, truth=truth,
                       estimate_rel_error=rel, credible_intervals=tr.intervals)
    return Validation(Verdict(tuple(checks)), summary, tr, tuple(claims))


def validate(result) -> Validation:
    """Closed-loop verdict of a Chapter 4 run (see the module docstring)."""
    if result.problem.scenario == "feasibility":
        return _validate_map(result)
    return _validate_loop(result)
