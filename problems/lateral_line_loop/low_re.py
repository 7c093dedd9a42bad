"""Station-holding at low Reynolds number (Fig 7.12): the runs and their verdict.

The truth is the Karman street (7.17) stepped in the moving foil's frame
(:class:`~trajopt.flows.moving_street.MovingStreet`) on the *true* foil, measured by the *true*
lateral line; the particle filter runs the reduced single-vortex model (7.33)
(:class:`~trajopt.lateral_line.single_vortex.SingleVortexModel`) on the *model* foil and line at
the *model* speed. The law (7.30) closes the loop (:func:`trajopt.control.station_holding_low_re.run_low_re_loop`).

Checks (over the nominal run and every seeded one), as for the high-Re loop
(:mod:`problems.lateral_line_loop.validate`): ``within_ultimate_bound`` and
``final_within_bound`` from each run's own filter error ζ, ``steady_state_error`` (the worst
run's mean ``|y_obs|`` after the transient at most ``validation.steady_tol``), ``filter_error``
(worst ζ at most ``zeta_max``), ``diameter_estimate`` (the worst ``|median d̂ − d|`` at most
``estimate_tol``) and ``seeded_runs`` (>= 20). The diameter bias — the mean over runs of
``median d̂ − d`` — is reported (the text reports a slight over-estimate: the street's vortices
are deflected around the foil, which the straight rows of (7.32) read as a wider street).
"""

from __future__ import annotations

import numpy as np

from problems.lateral_line_loop.validate import bound_ratio
from solvers.scenario import ScenarioOutcome
from trajopt.control.station_holding_low_re import LowReTrace, run_low_re_loop
from trajopt.estimation.particle import ParticleFilter
from trajopt.flows.foil import KarmanStreet
from trajopt.flows.moving_street import MovingStreet
from trajopt.lateral_line import LateralLine
from trajopt.lateral_line.single_vortex import PARTICLE_NAMES, LineGeometry, SingleVortexModel
from trajopt.verdict import Validation, Verdict, at_least, at_most

__all__ = ["fly_low_re", "fly_one_low_re", "validate_low_re", "low_re_parts"]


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


def _filter(problem, model: SingleVortexModel, seed: int) -> ParticleFilter:
    pa = problem.particles
    rng = np.random.default_rng(seed)
    n = pa.n
    x = np.column_stack([rng.uniform(*pa.y_obs, n), rng.uniform(*pa.d, n), rng.uniform(*pa.x_v, n),
                         rng.choice([-1.0, 1.0], n) * rng.uniform(*pa.gamma, n)])
    model.nearest(x)  # the prior's vortices moved to the street's nearest (one spacing about the array)
    q = pa.vortex_speed_std * 100.0 * problem.loop.dt  # m/s of vortex motion -> cm per step
    return ParticleFilter(x, PARTICLE_NAMES, rng=rng, propagate=model.propagate,
                          process_std={"y_obs": pa.drift[0], "d": pa.drift[1], "x_v": q, "gamma": pa.drift[2]},
                          jitter=dict(zip(PARTICLE_NAMES, pa.jitter)), bounds={"d": (pa.d[0] / 2, 2 * pa.d[1])},
                          ess_threshold=pa.ess_threshold)


def fly_one_low_re(problem, q0: float, seed: int, parts=None) -> LowReTrace:
    """One closed-loop run from ``y_obs = q0`` (noise and particles from ``seed``)."""
    truth, model, sig = parts or low_re_parts(problem)
    street = _street(problem, q0)
    pf = _filter(problem, model, problem.particles.seed + seed)
    return run_low_re_loop(street, truth, model, pf, gain=problem.loop.gain, steps=problem.loop.steps, dt=problem.loop.dt,
                           measurement_std=sig, rng=np.random.default_rng(seed + 7919), target=problem.loop.target,
                           snapshot_times=(min(8.0, problem.loop.duration - problem.loop.dt),))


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
             "steady_state_error": nominal["steady_state_error"], "diameter_bias": bias, "runs": runs,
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
    ratios, zetas, finals, steady, d_err = [], [], [], [], []
    for tr in traces:
        r, z, f = bound_ratio(tr.loop, lp.target, lp.gain, val.transient)
        ratios.append(r)
        zetas.append(z)
        finals.append(f)
        w = tr.loop.t >= val.transient
        steady.append(float(np.mean(np.abs(tr.loop.q[w] - lp.target))))
        d_err.append(float(np.median(tr.loop.estimate["d"][w]) - p.truth.d))
    bias = float(np.mean(d_err))
    checks = [
        at_most("within_ultimate_bound", max(ratios), 1.0 + 1e-9,
                f"worst |e_k| / ((1−K dt)^j |e_k0| + ζ(1−(1−K dt)^j)) after t = {val.transient} s, ζ from each run's own filter error"),
        at_most("final_within_bound", max(finals), 1.0 + 1e-9, "worst |e_final| / (ζ·max(1, 1/K))"),
        at_most("steady_state_error", max(steady), val.steady_tol, "worst run's mean |y_obs| after the transient, cm"),
        at_most("filter_error", max(zetas), val.zeta_max, "worst ζ = max |ŷ_obs − y_obs| after the transient, cm"),
        at_most("diameter_estimate", float(np.max(np.abs(d_err))), val.estimate_tol,
                f"worst |median d̂ − d| over the runs, cm (true d = {p.truth.d} cm; mean bias {bias:+.3g} cm)"),
        at_least("seeded_runs", len(traces) - 1, 20, "seeded initial conditions besides the nominal run"),
    ]
    summary = {"runs": len(traces), "zeta": zetas, "bound_ratio": ratios, "steady_state_error": steady,
               "diameter_error": d_err, "diameter_bias": bias, "worst_steady_state_error": max(steady),
               "worst_zeta": max(zetas), "settling_time": [r["settling_time"] for r in result.details["runs"]]}
    return Validation(Verdict(tuple(checks)), summary=summary, traces={"nominal": traces[0], "all": traces})
