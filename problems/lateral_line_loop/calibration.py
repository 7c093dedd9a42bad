"""Calibration bootstrapping (§7.5.3–7.5.4) on synthetic flow sensors: the runs and their verdict.

At every speed and pressure pair: the pair's measured difference drives the law (7.35) (the pair
is differenced in the order that makes it stabilising: ``ΔP_ij`` falls as α grows in this model,
so ``u_2 = −K_p ΔP_ji``), a grid filter over ``(U, α)`` fed the six pressure differences alone
estimates the speed, and the flow sensors' outputs are averaged once the angle has settled. The
fit (7.34) then pairs each sensor's averaged outputs with the model's squared normal flow at the
estimated speed and the pair's analytic zero-difference angle — no external reference.
"""

from __future__ import annotations

import numpy as np

from trajopt.solvers.protocols import ScenarioOutcome
from trajopt.estimation import Grid, GridFilter, PrecomputedGaussian
from trajopt.flows.foil import FoilUniformFlow
from trajopt.lateral_line import pair_indices
from trajopt.lateral_line.calibration import affine_fit, differencing_rate, zero_difference_angle
from trajopt.lateral_line.probe import SensorProbe
from trajopt.verdict import Validation, Verdict, at_most

__all__ = ["fly_calibration", "validate_calibration"]


def _pair_column(pressure_deg: tuple, pair: tuple) -> tuple[int, float]:
    """Column of ``ΔP_pair`` among the differences of (7.14), and its sign (−1 if stored as ``P_j − P_i``)."""
    i, j = (list(pressure_deg).index(a) for a in pair)
    ii, jj = pair_indices(len(pressure_deg))
    for k, (a, b) in enumerate(zip(ii, jj)):
        if (a, b) == (i, j):
            return k, 1.0
        if (a, b) == (j, i):
            return k, -1.0
    raise ValueError(f"pair {pair} is not among the pressure sensors")


def fly_calibration(problem) -> ScenarioOutcome:
    c = problem.calibration
    line = problem.model_line()
    probe = SensorProbe(line)
    nf = line.n_flow
    rng = np.random.default_rng(c.seed)
    a_true = rng.uniform(*c.a_range, nf)
    b_true = rng.uniform(*c.b_range, nf)
    grid = Grid({"U": problem.filter.U.values(), "alpha_deg": problem.filter.alpha_deg.values()})
    mesh = np.broadcast_arrays(*grid.mesh)
    th_grid = np.stack([mesh[0], np.deg2rad(mesh[1])], axis=-1)
    flow = FoilUniformFlow(foil=line.foil)  # the uniform stream (7.2); U and α come with each call
    pred = np.moveaxis(line.pressure_differences(flow, th_grid), -1, 0)
    sig_p = problem.sensors.sigma_pressure
    lik = PrecomputedGaussian(pred, sig_p, points_shape=grid.shape)
    sig = problem.sensors.sigmas()
    dt = problem.loop.dt
    steps = int(round(c.duration / dt))
    window = np.arange(steps) * dt >= c.duration - c.collect
    v1, v2 = problem.filter.process_var
    pstd = {"U": float(np.sqrt(v1 * dt)), "alpha_deg": float(np.rad2deg(np.sqrt(v2 * dt)))}
    angles = [zero_difference_angle(line.foil, pair, rho=line.rho) for pair in c.pairs]
    rows, chis, refs, traces = [], [], [], []
    for U in c.speeds:
        for pair, a_star in zip(c.pairs, angles):
            col, sgn = _pair_column(tuple(line.pressure_angles_deg), pair)
            filt = GridFilter(grid)
            alpha = c.alpha0_deg
            al, uh, ch = np.empty(steps), np.empty(steps), np.empty((steps, nf))
            for k in range(steps):
                beta = probe.measure(flow, np.array([U, np.deg2rad(alpha)]))
                noisy = beta + rng.normal(0.0, sig)
                filt.update(lik, noisy[nf:])
                uh[k] = filt.map_estimate()["U"]
                ch[k] = (beta[:nf] - b_true) / a_true + rng.normal(0.0, c.sigma_chi, nf)
                al[k] = alpha
                u2 = differencing_rate(-sgn * noisy[nf + col], c.gain)  # (7.35) on ΔP_ji
                alpha += u2 * dt
                filt.motion_update({"alpha_deg": u2 * dt}, noise_std=pstd, boundary="clamp")
            u_hat = float(np.median(uh[window]))
            chi = ch[window].mean(axis=0)
            ref = line.flow_measurements(flow, np.array([u_hat, np.deg2rad(a_star)]))
            out = np.flatnonzero(np.abs(al - a_star) > c.hold_tol)
            settle = 0.0 if out.size == 0 else float((out[-1] + 1) * dt)
            rows.append({"U": U, "pair_deg": list(pair), "alpha_star_deg": a_star, "U_hat": u_hat, "settling_time": settle,
                         "mean_alpha_deg": float(al[window].mean()), "final_alpha_deg": float(alpha)})
            chis.append(chi)
            refs.append(ref)
            traces.append({"t": dt * np.arange(steps), "alpha_deg": al, "U_hat": uh, "pair": pair, "U": U})
    chis, refs = np.asarray(chis), np.asarray(refs)
    fits = [affine_fit(chis[:, k], refs[:, k]) for k in range(nf)]
    coeffs = [{"sensor_deg": float(line.flow_angles_deg[k]), "a_fit": fits[k][0], "b_fit": fits[k][1],
               "a_true": float(a_true[k]), "b_true": float(b_true[k])} for k in range(nf)]
    a_err = max(abs(f["a_fit"] - f["a_true"]) / f["a_true"] for f in coeffs)
    extra = {"coefficients": coeffs, "conditions": rows, "zero_difference_angles_deg": angles,
             "final_state": {"alpha_deg": [r["final_alpha_deg"] for r in rows]},
             "final_estimate": {"U_hat": [r["U_hat"] for r in rows]},
             "truth": {"U": list(c.speeds), "alpha_star_deg": angles},
             "settling_time": max(r["settling_time"] for r in rows), "steady_state_error": max(abs(r["mean_alpha_deg"] - r["alpha_star_deg"]) for r in rows)}
    return ScenarioOutcome(x={"worst_a_relative_error": a_err}, objective=a_err,
                           message=f"calibration: {len(rows)} conditions, worst relative error of a {a_err:.3g}",
                           extra=extra, details={"traces": traces, "coefficients": coeffs, "conditions": rows})


def validate_calibration(result) -> Validation:
    """Angles against the targets, the held angles, the speed estimates and the fitted coefficients."""
    p = result.problem
    c = p.calibration
    ex = result.extra
    angles = np.asarray(ex["zero_difference_angles_deg"])
    co = result.details["coefficients"]
    rows = result.details["conditions"]
    checks = [
        at_most("zero_difference_angles", float(np.max(np.abs(angles - np.asarray(c.target_angles_deg)))), c.angle_tol,
                "worst |analytic zero-ΔP angle − target| (targets.md 7.15: 0°, ±4.95°), degrees"),
        at_most("held_angle", max(abs(r["mean_alpha_deg"] - r["alpha_star_deg"]) for r in rows), c.hold_tol,
                "worst |mean α while collecting − zero-ΔP angle| under (7.35), degrees"),
        at_most("speed_estimate", max(abs(r["U_hat"] - r["U"]) / r["U"] for r in rows), c.speed_rtol,
                "worst relative error of the pressure-only speed estimate"),
        at_most("gain_fit", max(abs(f["a_fit"] - f["a_true"]) / f["a_true"] for f in co), c.a_rtol,
                "worst relative error of the fitted a_k (7.34) against the synthetic truth"),
        at_most("offset_fit", max(abs(f["b_fit"] - f["b_true"]) for f in co), c.b_tol,
                "worst |b_fit − b_true|, (m/s)²"),
    ]
    return Validation(Verdict(tuple(checks)), summary={"coefficients": co, "conditions": rows},
                      traces={"all": result.details["traces"]})
