"""The verdict of a lateral-line closed-loop scenario, computed from the runs' traces.

Checks (each over the nominal run and every seeded one):

* ``within_ultimate_bound`` — with ``ψ_k = q̂_k − q_k`` the filter's actual error after the
  transient and ``ζ = max |ψ_k|``, the first-order loop obeys
  ``|e_k| <= (1 − K dt)^j |e_k0| + ζ (1 − (1 − K dt)^j)`` (:func:`discrete_bound`), which tends
  to the ultimate bound ``ζ`` of (7.29)/(7.31); the check is the worst ratio of ``|e_k|`` to that
  bound (<= 1). ζ is measured here from the traces, never taken from a flag.
* ``final_within_bound`` — the final error within ``ζ·max(1, 1/K)`` in every run.
* ``steady_state_error`` — the worst run's mean ``|q − target|`` after the transient, at most the
  file's ``steady_tol``: the bound alone would accept a filter that is always wrong by ζ.
* ``filter_error`` — the worst ζ at most ``zeta_max`` (a filter that has lost the state fails).
* ``auxiliary_estimate`` — rheotaxis only: the median Û of every run within ``estimate_tol`` m/s
  of the true speed (the model error moves it by less than a grid cell). The estimate follows
  the truth: with the true U at 0.15 or 0.45 m/s the medians are 0.11–0.145 and 0.43–0.45.
* ``seeded_runs`` — at least 20 seeded initial conditions besides the nominal one.

Station-holding's diameter is not a design check: the law (7.30) steers on ŷ_obs alone, and the
filter does not identify d at the Fig 7.10 settings. Its reproduction record ("d estimated
accurately") holds only when both the median d̂ of every run is within ``|d* − d| + estimate_tol``
cm of the true d — ``d*`` being the diameter at which the *model* best fits the noise-free *true*
measurements at the station (``y_obs = 0``), the bias the model error alone forces on any
estimator — and the median posterior std of d is at most half the prior's (the measurements,
not the prior box, set the estimate). Measured on the shipped file: the posterior std stays at
1.42 cm against the prior's 1.80 cm, and the medians sit at 4.0–4.75 cm whether the true d is
2, 3, 5 or 6.5 cm: the record does not hold.
"""

from __future__ import annotations

import numpy as np

from trajopt.problems.lateral_line_loop.scenarios import setup
from trajopt.problems.lateral_line_loop.validate_map import validate_map
from trajopt.lateral_line.station_holding import bound_ratio
from trajopt.verdict import Claim, Validation, Verdict, at_least, at_most, claim_from

__all__ = ["validate", "model_error_diameter", "DIAMETER_STD_FRACTION"]

#: the Fig 7.10 record needs the posterior std of d at most this fraction of the prior's (module notes)
DIAMETER_STD_FRACTION = 0.5


def model_error_diameter(problem) -> float:
    """``d*``: the model's best fit (weighted least squares on the d grid, refined ×10) to the true
    noise-free measurements with both at the station ``y_obs = target``."""
    s = setup(problem)
    d_axis = np.linspace(problem.filter.d.start, problem.filter.d.stop, 10 * (problem.filter.d.num - 1) + 1)
    fl = problem.flow
    th = np.stack([np.full_like(d_axis, fl.U), np.zeros_like(d_axis), np.full_like(d_axis, fl.x_obs),
                   np.full_like(d_axis, problem.loop.target), d_axis], axis=-1)
    pred = problem.model_line().measurements(problem.model_flow(), th)
    beta = s.probe.measure(s.truth_flow, s.truth_theta(problem.loop.target))
    cost = np.sum(((pred - beta) / problem.sensors.sigmas()) ** 2, axis=-1)
    return float(d_axis[int(np.argmin(cost))])


def validate(result) -> Validation:
    """The verdict of the module notes on ``result.details["traces"]`` (the vortex map: :func:`validate_map`)."""
    p = result.problem
    if p.scenario == "vortex_observability":
        return validate_map(result)
    if p.scenario == "calibration_bootstrap":
        from trajopt.problems.lateral_line_loop.calibration import validate_calibration

        return validate_calibration(result)
    if p.scenario == "station_holding_low_re":
        from trajopt.problems.lateral_line_loop.low_re import validate_low_re

        return validate_low_re(result)
    traces = result.details["traces"]
    lp, val = p.loop, p.validation
    ratios, zetas, finals, steady, aux, aux_std = [], [], [], [], [], []
    for tr in traces:
        r, z, f = bound_ratio(tr, lp.target, lp.gain, val.transient)
        ratios.append(r)
        zetas.append(z)
        finals.append(f)
        w = tr.t >= val.transient
        steady.append(float(np.mean(np.abs(tr.q[w] - lp.target))))
        aux.append(float(np.median(tr.estimate[p.aux_axis][w])))
        aux_std.append(float(np.median(tr.std[p.aux_axis][w])))
    unit = "deg" if p.scenario == "rheotaxis" else "cm"
    truth_aux = p.truth_values()[p.aux_axis]
    aux_err = float(np.max(np.abs(np.asarray(aux) - truth_aux)))
    spread = val.estimate_sigmas * float(np.median(aux_std))
    if p.scenario == "rheotaxis":
        aux_tol = val.estimate_tol + spread
        aux_detail = (f"worst |median Û − U| over the runs, m/s (true U = {truth_aux} m/s); tolerance "
                      f"{val.estimate_tol} + {val.estimate_sigmas} × the filter's median posterior std")
        d_star = None
    else:
        d_star = model_error_diameter(p)
        aux_tol = abs(d_star - truth_aux) + val.estimate_tol + spread
        aux_detail = (f"worst |median d̂ − d| over the runs, cm; tolerance |d* − d| + {val.estimate_tol} + "
                      f"{val.estimate_sigmas} × the filter's median posterior std of d ({np.median(aux_std):.3g} cm), "
                      f"with the model-error fit d* = {d_star:.3g} cm (true d = {truth_aux} cm)")
    checks = [
        at_most("within_ultimate_bound", max(ratios), 1.0 + 1e-9,
                f"worst |e_k| / ((1−K dt)^j |e_k0| + ζ(1−(1−K dt)^j)) after t = {val.transient} s, ζ from each run's own filter error"),
        at_most("final_within_bound", max(finals), 1.0 + 1e-9, "worst |e_final| / (ζ·max(1, 1/K))"),
        at_most("steady_state_error", max(steady), val.steady_tol, f"worst run's mean |q − target| after the transient, {unit}"),
        at_most("filter_error", max(zetas), val.zeta_max, f"worst ζ = max |q̂ − q| after the transient, {unit}"),
        at_least("seeded_runs", len(traces) - 1, 20, "seeded initial conditions besides the nominal run"),
    ]
    estimate = at_most("auxiliary_estimate", aux_err, aux_tol, aux_detail)
    if p.scenario == "rheotaxis":
        checks.insert(4, estimate)
    summary = {"runs": len(traces), "zeta": zetas, "bound_ratio": ratios, "steady_state_error": steady,
               "median_auxiliary_estimate": aux, "median_auxiliary_std": aux_std, "worst_steady_state_error": max(steady), "worst_zeta": max(zetas),
               "settling_time": [r["settling_time"] for r in result.details["runs"]]}
    if d_star is not None:
        summary["model_error_diameter"] = d_star
    if p.scenario == "rheotaxis":
        claims = (claim_from("7.9", "α → 0 within the bound ζ/K_α (worst |e_k| over the bound)", checks[0]),)
    else:
        prior_std = float(np.std(p.filter.d.values()))
        post_std = float(np.median(aux_std))
        identified = post_std <= DIAMETER_STD_FRACTION * prior_std
        summary["prior_std_diameter"] = prior_std
        claims = (claim_from("7.10", "y_obs → 0 (worst run's mean |y_obs| after the transient, cm)", checks[2]),
                  Claim("7.10", "d estimated accurately (worst |median d̂ − d| and the median posterior std of d "
                                "against the prior's, cm)", estimate.passed and identified,
                        {"worst_error": aux_err, "posterior_std": post_std, "prior_std": prior_std},
                        f"error <= {aux_tol:.3g} and posterior std <= {DIAMETER_STD_FRACTION:g} × prior std"))
    return Validation(Verdict(tuple(checks)), summary=summary, traces={"nominal": traces[0], "all": traces},
                      reproduction=claims)
