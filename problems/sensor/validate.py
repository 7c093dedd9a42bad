"""Validation of a solved sensor placement: recomputation, certificate, one-shot posterior, rheotaxis.

The verdict holds a placement to these checks (each tolerance and why):

* ``design_feasible`` — every group has exactly its ``n`` distinct angles, each one of its
  candidates (to 1e-9°; the back-ends return candidate labels themselves).
* ``objective_recomputed`` — the objective rebuilt from the chosen angles by the lateral line
  (:meth:`SensorPlacement.evaluate_design`: the analytic Gramian (2.17), (2.19) of the array,
  not the solver's per-candidate cache) within ``OBJECTIVE_RTOL = 1e-9`` relative of the
  solver's. Only round-off separates the two sums (~1e-15); moving one sensor by one 0.5°
  candidate step changes a typical objective by more than 1e-6.
* ``objective_measurement_map`` — the objective of the Gramian ``Σ Jᵀ R⁻¹ J`` with ``J``
  taken by central differences (step ``MEASUREMENT_MAP_EPS = 1e-4`` in ``ln U`` and ``α``
  rad) of the measurement vector (7.14) itself — the empirical route of (2.15), independent of
  the analytic sensitivities — within ``MEASUREMENT_MAP_RTOL = 1e-6``: the truncation error of
  central differences is O(ε²) ≈ 1e-8 relative and round-off ≈ 1e-12.
* ``certificate_bound`` (where the method reports a finite ``bound``) — no feasible design may
  beat a valid bound on the optimum, so the recomputed objective must not exceed it (for a
  maximised metric; not fall below it for a minimised one) by more than ``BOUND_RTOL = 1e-6``
  relative: the certificate LP and the MILP hold feasibility to 1e-10 on utilities scaled to
  O(1).
* ``certificate_gap`` — the reported ``certified_gap`` equals the distance from the objective
  to the bound, ``max(s (bound − objective), 0)`` with ``s = ±1`` by the metric's sense,
  within ``GAP_RTOL = 1e-9`` of the objective: the two are the same arithmetic.
* ``one_shot_map`` — the noise-free one-shot posterior (uniform prior; measurements from the
  lateral line at the truth, the likelihood tabulated on the validation grid) peaks at the
  truth node for every modality and fused: ``MAP_TOLERANCE_CELLS = 0`` cells. With noise-free
  data the truth has zero residual, so any other mode means the tabulated likelihood and the
  measurement model disagree.
* with ``validation.rheotaxis``, the closed loop (7.28)–(7.29) with the grid filter
  (:func:`trajopt.lateral_line.rheotaxis.simulate_rheotaxis`):

  - ``rheotaxis_estimate_error`` — over the second half of the run the filter's error
    ``ζ = max |α̂ − α|`` is at most ``RHEOTAXIS_SIGMAS = 4`` one-shot Cramér–Rao deviations
    ``σ_α = ((W⁻¹)_αα)^½`` of the array at ``(U, α_des)`` (Fisher information (2.19) with the
    rheotaxis noise), plus half an α cell (the mode is a node). The filter fuses successive
    measurements, so its error is no larger than a single measurement's in distribution; a
    4σ excursion in 50 steps has probability below 0.3 % for a Gaussian error.
  - ``rheotaxis_bound`` — α → α_des: the final ``|α − α_des|`` within the ultimate bound of
    the discretised (7.29), ``e_{k+1} = (1 − c) e_k − c ψ_k`` with ``c = K_α dt``:
    ``|e_T| ≤ r^{T−k₀} |e_{k₀}| + c ζ/(1 − r)``, ``r = |1 − c|``, ``k₀ = T/2`` and ``ζ`` the
    filter's actual largest error over steps ``k₀ … T−1``. (The text's continuous bound is
    written ζ/K_α; with ψ entering (7.29) multiplied by K_α the bound is ζ, and the two agree
    at the K_α = 1 of Fig 7.9.) The bound is a consequence of the law, not a tolerance.

* with ``validation.closed_loop``, the design against the prototype in the loops of Figs 7.9 and
  7.10 (:mod:`trajopt.problems.sensor.closed_loop`): ``closed_loop_<scenario>_{settling_time,
  steady_state_error, estimate_error}`` — the design's figure at most ``(1 + margin)`` times the
  prototype's plus a floor (one time constant of the law; half a cell of the filter's grid), with
  the same starts and noise draws for both arrays.

The summary keeps the one-shot posteriors, the single-sensor envelope (Figs 7.3–7.4), the Monte
Carlo (Fig 7.6) and the modality maps (Figs 7.7–7.8); the traces keep what the figures draw.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from trajopt.problems.sensor import analysis
from trajopt.problems.sensor.claims import reproduction_claims
from trajopt.problems.sensor.problem import PROTOTYPE_FLOW_DEG, PROTOTYPE_PRESSURE_DEG, FoilSpec
from trajopt.verdict import Check, Validation, Verdict, at_least, at_most, holds, relative_difference

__all__ = ["validate", "SensorTraces", "measurement_map_gramian", "ultimate_bound", "OBJECTIVE_RTOL", "MEASUREMENT_MAP_EPS",
           "MEASUREMENT_MAP_RTOL", "BOUND_RTOL", "GAP_RTOL", "MAP_TOLERANCE_CELLS", "RHEOTAXIS_SIGMAS",
           "HEURISTIC_SHAPES_XI0"]

OBJECTIVE_RTOL = 1e-9
MEASUREMENT_MAP_EPS = 1e-4
MEASUREMENT_MAP_RTOL = 1e-6
BOUND_RTOL = 1e-6
GAP_RTOL = 1e-9
MAP_TOLERANCE_CELLS = 0
RHEOTAXIS_SIGMAS = 4.0
#: Fig 7.5: the heuristic on three foil shapes of the same disk radius, ξ0 in cm.
HEURISTIC_SHAPES_XI0 = (-0.75, -1.5, -2.25)
_ANGLE_MATCH_DEG = 1e-9
#: the §7.5.1 prototype array (Figs 7.7–7.9), compared with the design and measured for its claims
_PROTOTYPE = {"flow_sensors_deg": PROTOTYPE_FLOW_DEG, "pressure_sensors_deg": PROTOTYPE_PRESSURE_DEG}


@dataclass(frozen=True)
class SensorTraces:
    """What the study's figures draw (not written to JSON).

    Attributes
    ----------
    envelope_curve : dict or None
        :func:`~trajopt.problems.sensor.analysis.envelope_optima` at the operating speed in 0.5° steps
        of α (Fig 7.4b), for single-sensor problems.
    heuristics : dict
        ``ξ0 (cm) → heuristic angles`` of Fig 7.5, when the Monte Carlo ran with an odd ``N_f``.
    kl_random : ndarray or None
        KL of the random configurations, nats (Fig 7.6).
    likelihoods : dict
        ``array name → {modality: log posterior (nU, nα)}`` (Fig 7.7).
    rheotaxis : RheotaxisTrace or None
        The closed loop (Fig 7.9).
    closed_loop : dict or None
        ``scenario → arm → list of LoopTrace`` of the design-against-prototype loops.
    """

    envelope_curve: dict | None = None
    heuristics: dict = field(default_factory=dict)
    kl_random: np.ndarray | None = None
    likelihoods: dict = field(default_factory=dict)
    rheotaxis: object | None = None
    closed_loop: dict | None = None


# ---------------------------------------------------------------------- the design and its objective
def _design_feasible(p, x: dict) -> Check:
    problems_found = []
    for name, group in (("flow_sensors_deg", p.flow_sensors), ("pressure_sensors_deg", p.pressure_sensors)):
        chosen = np.asarray(x.get(name, ()), dtype=float)
        if group.n == 0:
            continue
        cand = group.candidates.angles()
        off = [float(a) for a in chosen if np.min(np.abs(cand - a)) > _ANGLE_MATCH_DEG]
        if chosen.size != group.n:
            problems_found.append(f"{name}: {chosen.size} angles, the problem places {group.n}")
        if np.unique(np.round(chosen, 9)).size != chosen.size:
            problems_found.append(f"{name}: repeated angles")
        if off:
            problems_found.append(f"{name}: {off} are not candidates")
    return holds("design_feasible", not problems_found,
                 "; ".join(problems_found) or "every group has its n distinct candidate angles")


def _objective_difference(metric_name: str, a: float, b: float) -> float:
    """Relative difference; for log det (nats) relative to at least 1 nat, since a difference of
    log dets is itself a relative change of the Gramian."""
    rel = relative_difference(a, b)
    if metric_name != "log_det" or not np.isfinite(rel) or rel == 0.0:
        return rel
    return abs(a - b) / max(abs(a), abs(b), 1.0)


def measurement_map_gramian(p, x: dict, eps: float = MEASUREMENT_MAP_EPS) -> np.ndarray:
    """``Σ_m J_mᵀ J_m / σ_m²`` at every operating point, ``J`` by central differences of (7.14).

    The parameters are those of the objective (``ln U`` or ``U``, and ``α`` in rad); real and
    imaginary parts of ``total`` measurements are weighted by ``σ_u``, ``σ_v``.

    Returns
    -------
    ndarray, shape (K, 2, 2)
    """
    line = p.lateral_line(x)
    flow = p.flow_model()
    pts = p.operating_points()
    su, sv = np.broadcast_to(np.asarray(p.flow_sensors.noise, dtype=float), (2,))
    sp = p.pressure_sensors.sigma
    s_re = np.r_[np.full(line.n_flow, su), np.full(line.n_differences, sp)]
    s_im = np.r_[np.full(line.n_flow, sv), np.full(line.n_differences, sp)]
    cols = []
    for i in range(2):
        plus, minus = pts.copy(), pts.copy()
        if i == 0 and p.objective.parameterisation == "log_speed":
            plus[:, 0], minus[:, 0] = pts[:, 0] * np.exp(eps), pts[:, 0] * np.exp(-eps)
        else:
            plus[:, i], minus[:, i] = pts[:, i] + eps, pts[:, i] - eps
        cols.append((line.measurements(flow, plus) - line.measurements(flow, minus)) / (2 * eps))
    jac = np.stack(cols, axis=-1)  # (K, M, 2)
    jr, ji = jac.real / s_re[:, None], jac.imag / s_im[:, None]
    return np.einsum("kmi,kmj->kij", jr, jr) + np.einsum("kmi,kmj->kij", ji, ji)


def _objective_checks(result) -> tuple[list[Check], dict]:
    p, x = result.problem, result.x
    m = p.objective.metric
    recomputed = p.evaluate_design(x)
    mapped = float(p.design().objective(measurement_map_gramian(p, x)))
    rel = _objective_difference(m, recomputed, result.objective)
    rel_map = _objective_difference(m, mapped, result.objective)
    checks = [
        at_most("objective_recomputed", rel, OBJECTIVE_RTOL,
                f"lateral-line Gramian {recomputed:.10g} against the solver's {result.objective:.10g}"),
        at_most("objective_measurement_map", rel_map, MEASUREMENT_MAP_RTOL,
                f"central differences (ε = {MEASUREMENT_MAP_EPS:g}) of the measurements: {mapped:.10g}"),
        holds("objective_finite", bool(np.isfinite(recomputed)), f"{m} of the design is finite"),
    ]
    summary = {"objective_recomputed": recomputed, "objective_relative_difference": rel,
               "objective_measurement_map": mapped, "measurement_map_relative_difference": rel_map,
               "measurement_map_eps": MEASUREMENT_MAP_EPS}
    return checks, summary


def _certificate_checks(result, recomputed: float) -> list[Check]:
    """Bound and gap of the back-ends that certify their design (none when there is no finite bound)."""
    stats = result.stats
    bound, gap = stats.get("bound"), stats.get("certified_gap")
    if bound is None or gap is None or not np.isfinite(bound):
        return []
    s = 1.0 if result.problem.sense == "max" else -1.0
    scale = max(abs(recomputed), abs(result.objective), 1e-300)
    beyond = s * (bound - recomputed) / scale + 0.0  # + 0.0: no negative zero in the report
    expected_gap = max(s * (bound - result.objective), 0.0) + 0.0
    return [
        at_least("certificate_bound", beyond, -BOUND_RTOL,
                 f"bound {bound:.10g} against the recomputed objective {recomputed:.10g} "
                 f"({'upper' if s > 0 else 'lower'} bound; relative margin)"),
        at_most("certificate_gap", abs(gap - expected_gap) / scale, GAP_RTOL,
                f"certified gap {gap:.6g} against |bound − objective| = {expected_gap:.6g}"),
    ]


# ---------------------------------------------------------------------- one-shot posteriors
def _one_shot(p, x: dict) -> tuple[Check, dict, dict]:
    truth = p.truth_index()
    filters = analysis.one_shot_filters(p, x)
    summary = {k: analysis.posterior_summary(f, truth) for k, f in filters.items()}
    offset = max((max(abs(c) for c in s["mode_offset_cells"]) for s in summary.values()), default=float("nan"))
    check = at_most("one_shot_map", offset, MAP_TOLERANCE_CELLS,
                    f"grid cells between the mode and the truth, worst of {', '.join(summary)} (noise-free)")
    return check, summary, {k: np.array(f.log_posterior) for k, f in filters.items()}


def _modalities(p, x: dict) -> tuple[dict, dict]:
    """Figs 7.7–7.8 for the design and for the prototype's own array."""
    summary, logs = {}, {}
    truth = p.truth_index()
    for name, arr in (("design", x), ("prototype", _PROTOTYPE)):
        filters = analysis.one_shot_filters(p, arr)
        km = analysis.modality_map(p, arr["flow_sensors_deg"], arr["pressure_sensors_deg"])
        summary[name] = {"one_shot": {k: analysis.posterior_summary(f, truth) for k, f in filters.items()},
                         "kl_sym_U": km["U"], "kl_sym_alpha_deg": km["alpha_deg"], "kl_sym": km["kl_sym"].tolist(),
                         "crossover_U_0.5nat": analysis.crossover_speed(km)}
        logs[name] = {k: np.array(f.log_posterior) for k, f in filters.items()}
    return summary, logs


# ---------------------------------------------------------------------- rheotaxis (Fig 7.9)
def _run_rheotaxis(p, x: dict):
    from trajopt.lateral_line.rheotaxis import simulate_rheotaxis
    from trajopt.estimation import GridFilter

    v = p.validation
    line = p.lateral_line(x)
    std = np.r_[np.full(line.n_flow, v.rheotaxis_sigma_flow), np.full(line.n_differences, v.rheotaxis_sigma_pressure)]
    q = np.sqrt(np.asarray(v.rheotaxis_process_var, dtype=float) * v.rheotaxis_dt)
    return simulate_rheotaxis(line, p.flow_model(alpha_deg=v.rheotaxis_alpha0_deg), GridFilter(analysis.validation_grid(p)),
                              steps=v.rheotaxis_steps, dt=v.rheotaxis_dt, gain=v.rheotaxis_gain, measurement_std=std,
                              process_std={"U": float(q[0]), "alpha_deg": float(np.rad2deg(q[1]))},
                              rng=np.random.default_rng(v.seed), alpha_des_deg=v.rheotaxis_alpha_des_deg)


def _cramer_rao_alpha_deg(p, x: dict) -> float:
    """One-shot Cramér–Rao deviation of α (degrees) of the array at ``(U, α_des)``, rheotaxis noise."""
    v = p.validation
    theta = np.array([p.operating_point.U, np.deg2rad(v.rheotaxis_alpha_des_deg)])
    w = p.lateral_line(x).information(p.flow_model(), theta, sigma_flow=v.rheotaxis_sigma_flow,
                                      sigma_pressure=v.rheotaxis_sigma_pressure, parameterisation="raw")
    if not np.all(np.isfinite(w)) or np.linalg.matrix_rank(w) < 2:
        return float("inf")
    return float(np.rad2deg(np.sqrt(np.linalg.inv(w)[1, 1])))


def ultimate_bound(trace, start: int) -> tuple[float, float]:
    """``(ζ, bound)`` of the discretised (7.29) from step ``start`` to the end (module notes)."""
    c = trace.gain * trace.dt
    r = abs(1.0 - c)
    zeta = float(np.max(np.abs(trace.estimate_error_deg[start:])))
    e0 = abs(trace.alpha_deg[start] - trace.alpha_des_deg)
    n = trace.alpha_deg.size - start
    return zeta, float(r**n * e0 + c * zeta / (1.0 - r))


def _rheotaxis(p, x: dict) -> tuple[list[Check], dict, object]:
    trace = _run_rheotaxis(p, x)
    half = trace.alpha_deg.size // 2
    zeta, bound = ultimate_bound(trace, half)
    sigma_cr = _cramer_rao_alpha_deg(p, x)
    cell = float(np.diff(p.validation_axes()[1][:2])[0])
    tol = RHEOTAXIS_SIGMAS * sigma_cr + 0.5 * cell if np.isfinite(sigma_cr) else float("nan")
    final = abs(trace.final_alpha_deg - trace.alpha_des_deg)
    why = (f"max |α̂ − α| over the second half, degrees; {RHEOTAXIS_SIGMAS:g} × σ_α = {sigma_cr:.3g}° "
           f"(Cramér–Rao, one shot) + half a cell") if np.isfinite(sigma_cr) else "α is not observable by this array at α_des"
    checks = [
        at_most("rheotaxis_estimate_error", zeta, tol, why),
        at_most("rheotaxis_bound", final, bound, f"final |α − α_des|, degrees, against the ultimate bound of (7.29) "
                                                 f"from the filter's error ζ = {zeta:.3g}°"),
    ]
    summary = {"final_alpha_deg": trace.final_alpha_deg, "alpha_des_deg": trace.alpha_des_deg,
               "zeta_deg": zeta, "bound_deg": bound, "within_bound": bool(final <= bound),
               "cramer_rao_alpha_deg": sigma_cr, "estimate_error_tolerance_deg": tol,
               "max_alpha_error_second_half_deg": float(np.max(np.abs(trace.alpha_deg[half:] - trace.alpha_des_deg))),
               "steps": int(trace.alpha_deg.size), "dt": trace.dt, "gain": trace.gain}
    return checks, summary, trace


# ---------------------------------------------------------------------- Figs 7.3–7.6
def _envelope(p) -> tuple[dict, dict]:
    env = analysis.envelope_optima(p)
    summary = {m: {"max_deviation_deg": e["max_deviation_deg"], "reference": e["reference"]}
               for m, e in env["metrics"].items()}
    summary["U"] = env["U"]
    summary["alpha_deg"] = [env["alpha_deg"][0], env["alpha_deg"][-1], len(env["alpha_deg"])]
    curve = analysis.envelope_optima(p, U_values=(p.operating_point.U,), alpha_deg_values=np.arange(-15.0, 15.01, 0.5))
    return summary, curve


def _montecarlo(p, x: dict) -> tuple[dict, np.ndarray, dict]:
    mc = analysis.montecarlo(p, x["flow_sensors_deg"])
    summary = {k: val for k, val in mc.items() if k != "kl_random"}
    summary["kl_random_percentiles"] = {str(q): float(np.percentile(mc["kl_random"], q)) for q in (0, 0.1, 1, 50, 99)}
    heuristics = {}
    if p.flow_sensors.n % 2 == 1:
        for xi0 in HEURISTIC_SHAPES_XI0:
            q = dataclasses.replace(p, foil=FoilSpec(R=p.foil.R, xi0=xi0))
            heuristics[xi0] = q.heuristic_configuration()
    return summary, mc["kl_random"], heuristics


def _grid_summary(p) -> dict:
    v = p.validation
    return {"U": [float(v.U.start), float(v.U.stop), int(v.U.num)],
            "alpha_deg": [float(v.alpha_deg.start), float(v.alpha_deg.stop), int(v.alpha_deg.num)],
            "truth": {"U": p.operating_point.U, "alpha_deg": p.operating_point.alpha_deg},
            "sigma_flow": p.flow_sensors.noise, "sigma_pressure_kPa": p.pressure_sensors.sigma}


# ---------------------------------------------------------------------- validate
def validate(result) -> Validation:
    """Re-evaluate a solved placement and return the verdict (module notes)."""
    p, x = result.problem, result.x
    if not x:
        return Validation(Verdict((holds("design_present", False, "the result holds no design"),)))
    checks: list[Check] = [_design_feasible(p, x)]
    obj_checks, summary = _objective_checks(result)
    checks += obj_checks + _certificate_checks(result, summary["objective_recomputed"])
    map_check, summary["one_shot"], logs = _one_shot(p, x)
    checks.append(map_check)
    summary["grid"] = _grid_summary(p)
    traces = {"likelihoods": {"design": logs}}
    if p.flow_sensors.n == 1 and p.pressure_sensors.n == 0:
        summary["envelope"], traces["envelope_curve"] = _envelope(p)
    if p.validation.n_random > 0 and p.flow_sensors.n > 0:
        summary["montecarlo"], traces["kl_random"], traces["heuristics"] = _montecarlo(p, x)
    if p.validation.modalities and p.flow_sensors.n > 0 and p.pressure_sensors.n > 1:
        summary["modalities"], traces["likelihoods"] = _modalities(p, x)
    if p.validation.rheotaxis:
        rh_checks, summary["rheotaxis"], traces["rheotaxis"] = _rheotaxis(p, x)
        checks += rh_checks
        _, summary["rheotaxis_prototype"], _ = _rheotaxis(p, _PROTOTYPE)  # Fig 7.9's own array, for its claim
    if p.validation.closed_loop:
        from trajopt.problems.sensor.closed_loop import validate_by_loop

        cl_checks, summary["closed_loop"], traces["closed_loop"] = validate_by_loop(p, x)
        checks += cl_checks
    summary["problem"] = p.describe()
    step = float(np.min(np.diff(np.sort(p.flow_sensors.candidates.angles())))) if p.flow_sensors.n else float("nan")
    return Validation(Verdict(tuple(checks)), summary, SensorTraces(**traces), reproduction_claims(summary, step))
