"""Station-holding at low Reynolds number (Fig 7.12): the runs and their verdict.

The truth is the Karman street (7.17) stepped in the moving foil's frame
(:class:`~trajopt.flows.moving_street.MovingStreet`) on the *true* foil, measured by the *true*
lateral line; the particle filter runs the reduced single-vortex model (7.33)
(:class:`~trajopt.lateral_line.single_vortex.SingleVortexModel`) on the *model* foil and line at
the *model* speed. The law (7.30) closes the loop (:func:`trajopt.lateral_line.station_holding_low_re.run_low_re_loop`).

Checks (over the nominal run and every seeded one), as for the high-Re loop
(:mod:`trajopt.problems.lateral_line_loop.validate`): ``within_ultimate_bound`` and
``final_within_bound`` from each run's own filter error ζ, ``steady_state_error`` (the worst
run's mean ``|y_obs|`` after the transient at most ``validation.steady_tol``), ``filter_error``
(the worst run's 90th percentile of ``|ŷ_obs − y_obs|`` after the transient at most ``zeta_max``: the
renewal lets the posterior mean hop to another obstacle hypothesis for a step or a few when a
handover favours it, so the largest error ζ, which the bound checks use, is a few brief steps;
the percentile asks that the filter reads the right street nine steps in ten), ``diameter_estimate``
and ``seeded_runs`` (>= 20).

The diameter. The text reports a slight over-estimate of ``d``: the street's vortices are
deflected around the foil, which the straight rows of (7.32) read as a wider street. How much
wider is a property of the truth alone: :func:`deflected_width` holds the true street still
with the foil on station and measures twice the mean ``|y_v − y_obs|`` of its vortices while they
pass the array's streamwise span. ``diameter_estimate`` asks every run's median ``d̂`` (after the
transient) to lie in ``[d − estimate_tol, w + estimate_tol]``, between the true diameter and that
deflected width, ``estimate_tol`` either side. The text's "slightly over-estimated" is the
reference's claim, not the design's, and sits in the reproduction record
(:class:`trajopt.verdict.Claim`, :func:`over_estimate_claim`): the diameter bias — the mean over
runs of ``median d̂ − d`` — in ``[bias_min, w − d]``, at least the file's ``validation.bias_min``
(an over-estimate told from none) and at most the deflected street's excess width (slight:
what the model error explains). It was ``diameter_over_estimate``, a check of the verdict that
the bias is at least 0, which neither a filter without bias nor one biased far beyond the
street's width failed. Measured on the shipped file: +2.45 cm in [0.5, 3.57] cm; it holds. The
record also holds "station-holding achieved" (``steady_state_error``).

The filter's particles renew from the prior at ``particles.renewal_rate`` per second (default :data:`RENEWAL_RATE`)
(:class:`~trajopt.lateral_line.single_vortex.RenewingModel`); without it a filter that has
settled on the wrong obstacle offset while the foil moved — about ``d/2`` off, one row read as the
other — keeps it, and 9 of 21 starts drifted 2–6.5 cm.
"""

from __future__ import annotations

import numpy as np

from trajopt.solvers.protocols import ScenarioOutcome
from trajopt.lateral_line.station_holding_low_re import LowReTrace, run_low_re_loop
from trajopt.estimation.particle import ParticleFilter
from trajopt.flows.foil import KarmanStreet
from trajopt.flows.moving_street import MovingStreet
from trajopt.lateral_line import LateralLine
from trajopt.lateral_line.station_holding import bound_ratio
from trajopt.lateral_line.single_vortex import (RENEWAL_RATE, PARTICLE_NAMES, LineGeometry, ObstaclePrior, RenewingModel,
                                                SingleVortexModel)
from trajopt.verdict import Claim, Validation, Verdict, at_least, at_most, claim_from

__all__ = ["fly_low_re", "fly_one_low_re", "validate_low_re", "over_estimate_claim", "low_re_parts", "deflected_width", "RENEWAL_RATE"]

#: Renewals of a particle's obstacle hypothesis per second (module notes): about one per two
#: shedding periods of one edge (ω = 0.75 Hz), so a wrong settled hypothesis is re-examined every
#: few vortices while a right one, renewed in 5 % of its particles a step, keeps its weight.
#: The default of the file's ``particles.renewal_rate``.


def _line(problem, foil, *, offset_deg: float, length: float) -> LateralLine:
    s = problem.sensors
    return LateralLine(foil=foil, flow_angles_deg=tuple(a + offset_deg for a in s.flow_deg),
                       pressure_angles_deg=tuple(s.pressure_deg), length=length, measurement="normal_sq", rho=s.rho)


def low_re_parts(problem) -> tuple[LineGeometry, SingleVortexModel, np.ndarray]:
    """The true line's geometry, the filter's model, and the noise std of every measurement.

    The flow sensors measure the normal flow component (7.12) in m/s (``sensors.sigma_flow`` in
    m/s), the pressure differences in kPa.
    """
    t = problem.truth
    truth = LineGeometry(_line(problem, problem.truth_foil(), offset_deg=t.flow_offset_deg, length=t.flow_length))
    model = SingleVortexModel(LineGeometry(_line(problem, problem.model_foil(), offset_deg=0.0, length=problem.sensors.length)),
                              U=problem.flow.U, strouhal=problem.street.strouhal,
                              vortices_per_cycle=problem.street.vortices_per_cycle,
                              frequency=problem.street.known_frequency or None)
    return truth, model, problem.sensors.sigmas()


def _street(problem, y0: float) -> MovingStreet:
    t, st = problem.truth, problem.street
    ks = KarmanStreet(foil=problem.truth_foil(), U=t.U, x_obs=t.x_obs, y_obs=y0, d=t.d, strouhal=st.strouhal,
                      circulation=st.circulation, x_end=st.x_end)
    street = MovingStreet(ks, substep=st.substep, vortices_per_cycle=st.vortices_per_cycle)
    street.advance(st.warmup)
    return street


def _filter(problem, model: SingleVortexModel, seed: int, rate: float) -> ParticleFilter:
    pa = problem.particles
    rng = np.random.default_rng(seed)
    prior = ObstaclePrior(model, y_obs=pa.y_obs, d=pa.d, x_v=pa.x_v, gamma=pa.gamma)
    x = prior.draw(pa.n, rng)  # the prior's vortices moved to the street's nearest (one spacing about the array)
    q = pa.vortex_speed_std * 100.0 * problem.loop.dt  # m/s of vortex motion -> cm per step
    return ParticleFilter(x, PARTICLE_NAMES, rng=rng, propagate=RenewingModel(prior, rate).propagate,
                          process_std={"y_obs": pa.drift[0], "d": pa.drift[1], "x_v": q, "gamma": pa.drift[2]},
                          jitter=dict(zip(PARTICLE_NAMES, pa.jitter)), bounds={"d": (pa.d[0] / 2, 2 * pa.d[1])},
                          ess_threshold=pa.ess_threshold)


def fly_one_low_re(problem, q0: float, seed: int, parts=None, *, renewal_rate: float | None = None) -> LowReTrace:
    """One closed-loop run from ``y_obs = q0`` (noise and particles from ``seed``); ``renewal_rate``
    (default: the file's ``particles.renewal_rate``) 0 flies the filter without renewal."""
    if renewal_rate is None:
        renewal_rate = problem.particles.renewal_rate
    truth, model, sig = parts or low_re_parts(problem)
    street = _street(problem, q0)
    pf = _filter(problem, model, problem.particles.seed + seed, renewal_rate)
    return run_low_re_loop(street, truth, model, pf, gain=problem.loop.gain, steps=problem.loop.steps, dt=problem.loop.dt,
                           measurement_std=sig, rng=np.random.default_rng(seed + 7919), target=problem.loop.target,
                           snapshot_times=(min(8.0, problem.loop.duration - problem.loop.dt),))


def deflected_width(problem, *, duration: float | None = None, step: float = 0.05) -> float:
    """Twice the mean ``|y_v − y_obs|`` (cm) of the true street's vortices while they are within the
    true array's streamwise span, the foil held on station (``y_obs = loop.target``) for
    ``duration`` s (default the loop's) after the warm-up: the street's width as the array sees it.

    Far from the foil the rows are ``±d/2`` (7.32) and this is ``d``; on station they bend around the
    body and it is larger — the diameter a straight-row model reads (module notes).
    """
    truth = low_re_parts(problem)[0]
    tips = problem.truth_foil().to_z(truth.xi)
    lo, hi = float(tips.real.min()), float(tips.real.max())
    street = _street(problem, problem.loop.target)
    off = []
    for _ in range(int(round((duration or problem.loop.duration) / step))):
        street.advance(step)
        z = street.positions
        near = (z.real >= lo) & (z.real <= hi)
        off.extend(np.abs(z[near].imag - street.y_obs))
    if not off:
        raise ValueError("no vortex passed the array: the street does not reach the foil")
    return 2.0 * float(np.mean(off))


def _run_summary(tr: LowReTrace, problem) -> dict:
    L = tr.loop
    w = L.t >= problem.validation.transient
    e = np.abs(L.q - problem.loop.target)
    zeta = float(np.max(np.abs(L.estimate_error[w])))
    out = np.flatnonzero(e > problem.validation.steady_tol)
    settle = 0.0 if out.size == 0 else (float(L.t[out[-1]] + L.dt) if out[-1] + 1 < e.size else float("inf"))
    return {"q0": float(L.q[0]), "final_state": L.final_q, "zeta": zeta, "settling_time": settle,
            "steady_state_error": float(np.mean(e[w])), "final_estimate": {k: float(v[-1]) for k, v in L.estimate.items()},
            "median_d_hat": float(np.median(L.estimate["d"][w])), "mean_ess": float(np.mean(tr.ess))}


def fly_low_re(problem) -> ScenarioOutcome:
    """Every run (nominal first, then the seeded ones)."""
    parts = low_re_parts(problem)
    traces, runs = [], []
    for k, q0 in enumerate(problem.initial_values()):
        tr = fly_one_low_re(problem, float(q0), problem.seeds.seed + 1000 + k, parts)
        traces.append(tr)
        runs.append(_run_summary(tr, problem))
    nominal = runs[0]
    d = problem.truth.d
    bias = float(np.mean([r["median_d_hat"] - d for r in runs]))
    extra = {"final_state": {"y_obs": nominal["final_state"]}, "final_estimate": nominal["final_estimate"],
             "truth": {"y_obs": problem.loop.target, "d": d}, "settling_time": nominal["settling_time"],
             "steady_state_error": nominal["steady_state_error"], "diameter_bias": bias, "deflected_width": deflected_width(problem),
             "renewal_rate": problem.particles.renewal_rate, "runs": runs,
             "model_error": dict(vars(problem.truth)) | {"model_xi0": problem.foil.xi0, "model_length": problem.sensors.length,
                                                         "model_U": problem.flow.U, "model_x_obs": problem.flow.x_obs}}
    worst = max(r["steady_state_error"] for r in runs)
    msg = (f"station_holding_low_re: {len(runs)} runs, nominal final y_obs = {nominal['final_state']:.3g} cm, worst "
           f"steady-state error {worst:.3g} cm, diameter bias {bias:+.3g} cm")
    return ScenarioOutcome(x={"final_state": nominal["final_state"]}, objective=nominal["steady_state_error"], message=msg,
                           extra=extra, details={"traces": traces, "runs": runs})


def validate_low_re(result) -> Validation:
    """The checks of the module notes, computed from the runs' traces."""
    p = result.problem
    lp, val = p.loop, p.validation
    traces = result.details["traces"]
    ratios, zetas, finals, steady, d_err, p90 = [], [], [], [], [], []
    for tr in traces:
        r, z, f = bound_ratio(tr.loop, lp.target, lp.gain, val.transient)
        ratios.append(r)
        zetas.append(z)
        finals.append(f)
        w = tr.loop.t >= val.transient
        steady.append(float(np.mean(np.abs(tr.loop.q[w] - lp.target))))
        p90.append(float(np.percentile(np.abs(tr.loop.estimate["y_obs"][w] - tr.loop.q[w]), 90)))
        d_err.append(float(np.median(tr.loop.estimate["d"][w]) - p.truth.d))
    bias = float(np.mean(d_err))
    width = deflected_width(p)
    d_med = np.asarray(d_err) + p.truth.d
    lo, hi = p.truth.d - val.estimate_tol, width + val.estimate_tol
    d_out = float(np.max(np.maximum(lo - d_med, d_med - hi)))  # <= 0 when every run is inside [lo, hi]
    checks = [
        at_most("within_ultimate_bound", max(ratios), 1.0 + 1e-9,
                f"worst |e_k| / ((1−K dt)^j |e_k0| + ζ(1−(1−K dt)^j)) after t = {val.transient} s, ζ from each run's own filter error"),
        at_most("final_within_bound", max(finals), 1.0 + 1e-9, "worst |e_final| / (ζ·max(1, 1/K))"),
        at_most("steady_state_error", max(steady), val.steady_tol, "worst run's mean |y_obs| after the transient, cm"),
        at_most("filter_error", max(p90), val.zeta_max, f"worst run's 90th percentile of |ŷ_obs − y_obs| after the transient, "
                f"cm (worst ζ = max |ŷ_obs − y_obs| = {max(zetas):.3g} cm)"),
        at_most("diameter_estimate", d_out, 0.0,
                f"cm outside [d − tol, w + tol] = [{lo:.3g}, {hi:.3g}] of the worst run's median d̂ (true d = {p.truth.d} cm, "
                f"deflected street width at the array w = {width:.3g} cm, tol = {val.estimate_tol} cm)"),
        at_least("seeded_runs", len(traces) - 1, 20, "seeded initial conditions besides the nominal run"),
    ]
    claims = (claim_from("7.12", "station-holding achieved (worst run's mean |y_obs| after the transient, cm)", checks[2]),
              over_estimate_claim(bias, p.truth.d, width, val.bias_min))
    summary = {"runs": len(traces), "zeta": zetas, "bound_ratio": ratios, "steady_state_error": steady,
               "diameter_error": d_err, "diameter_bias": bias, "deflected_width": width, "worst_steady_state_error": max(steady),
               "worst_zeta": max(zetas), "error_p90": p90, "settling_time": [r["settling_time"] for r in result.details["runs"]]}
    return Validation(Verdict(tuple(checks)), summary=summary, traces={"nominal": traces[0], "all": traces},
                      reproduction=claims)


def over_estimate_claim(bias: float, d: float, width: float, bias_min: float) -> Claim:
    """Fig 7.12's "diameter slightly over-estimated": the mean bias in ``[bias_min, width − d]``.

    Parameters
    ----------
    bias : float
        Mean over the runs of ``median d̂ − d``, cm.
    d : float
        The true diameter, cm.
    width : float
        The deflected street's width at the array on station (:func:`deflected_width`), cm.
    bias_min : float
        The file's ``validation.bias_min``, cm.
    """
    hi = float(width) - float(d)
    return Claim("7.12", "the diameter is slightly over-estimated (mean median d̂ − d over the runs, cm)",
                 bool(bias_min <= bias <= hi), float(bias), f"in [{bias_min:g}, {hi:.3g}] (w − d)")
