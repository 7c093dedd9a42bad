"""Validation and report figures of the sensor-placement study (Chapter 7).

``validate(result)`` re-evaluates a solved placement independently of the solver's cache and
adds ``extra["validation"]``:

* ``objective_recomputed`` — the design's objective rebuilt from the lateral line (7.14),
  and, for flow-sensor designs, from the empirical Gramian (2.15) with ε = 1e-4;
* ``one_shot`` — the grid-Bayes posterior (uniform prior, noise-free measurements at the
  operating point) of the chosen sensors: KL(δ_truth ‖ p) (7.23), entropy, mode and spread;
* single-sensor studies (Figs 7.3–7.4): the best polar angle of every metric over the
  envelope, against the maximum-flowspeed point (W(1,1)) and the nose (the others);
* Monte Carlo (Fig 7.6): KL of seeded random configurations against the heuristic (Fig 7.5)
  and the optimised design;
* modalities (Figs 7.7–7.8): flow, pressure and fused one-shot posteriors and their
  symmetrised KL (7.27) over a grid of true (U, α), for the design and the prototype array;
* rheotaxis (Fig 7.9): the closed loop (7.28)–(7.29) with the grid filter, if asked.

``figures(result, out_dir)`` draws the design on the foil and the figures above.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np
from scipy.special import logsumexp

from solvers.result import Result
from trajopt.estimation import Grid, GridFilter, PrecomputedGaussian, symmetric_kl
from trajopt.lateral_line import half_chi2_table, pair_indices

__all__ = ["validate", "figures", "one_shot_posteriors", "envelope_optima", "montecarlo", "modality_map",
           "rheotaxis", "KL_FLOOR"]

#: Floor of the second density in the symmetrised KL (7.27) so that likelihoods that underflow
#: to zero on part of the grid give finite values.
KL_FLOOR = 1e-15


# ---------------------------------------------------------------------- one-shot posteriors
def _log_likelihoods(problem, flow_deg, pressure_deg, truth=None, U_axis=None, alpha_deg_axis=None):
    """Flow and pressure log-likelihoods (noise-free measurement at the truth) on a grid."""
    u, a = problem.validation_axes()
    u = u if U_axis is None else np.asarray(U_axis)
    a = a if alpha_deg_axis is None else np.asarray(alpha_deg_axis)
    if truth is None:
        truth = problem.truth_index()
    out = {}
    if len(flow_deg):
        t = problem.flow_table(np.asarray(flow_deg, dtype=float), U_axis=u, alpha_deg_axis=a)
        r = half_chi2_table(t, truth, problem.flow_sensors.noise)
        out["flow"] = -r.sum(axis=0).reshape(u.size, a.size)
    if len(pressure_deg) > 1:
        t = problem.flow_table(np.asarray(pressure_deg, dtype=float), kind="pressure", U_axis=u, alpha_deg_axis=a)
        i, j = pair_indices(len(pressure_deg))
        diff = t[i] - t[j]
        r = half_chi2_table(diff, truth, problem.pressure_sensors.sigma)
        out["pressure"] = -r.sum(axis=0).reshape(u.size, a.size)
    if "flow" in out and "pressure" in out:
        out["fused"] = out["flow"] + out["pressure"]
    return out


def _summary(logl: np.ndarray, u: np.ndarray, a: np.ndarray, truth: tuple[int, int]) -> dict:
    lp = logl - logsumexp(logl)
    p = np.exp(lp)
    pu, pa = p.sum(axis=1), p.sum(axis=0)
    mu_u, mu_a = float(pu @ u), float(pa @ a)
    mode = np.unravel_index(int(np.argmax(lp)), lp.shape)
    return {"kl_from_delta": float(-lp[truth]), "entropy": float(-np.sum(p[p > 0] * lp[p > 0])),
            "mode_U": float(u[mode[0]]), "mode_alpha_deg": float(a[mode[1]]),
            "std_U": float(np.sqrt(max(pu @ (u - mu_u) ** 2, 0.0))), "std_alpha_deg": float(np.sqrt(max(pa @ (a - mu_a) ** 2, 0.0)))}


def one_shot_posteriors(problem, x: dict) -> dict:
    """Summaries of the flow / pressure / fused one-shot posteriors of a decision at the truth."""
    u, a = problem.validation_axes()
    ll = _log_likelihoods(problem, x.get("flow_sensors_deg", ()), x.get("pressure_sensors_deg", ()))
    truth = problem.truth_index()
    return {k: _summary(v, u, a, truth) for k, v in ll.items()}


# ---------------------------------------------------------------------- Figs 7.3–7.4
def envelope_optima(problem, U_values=(0.01, 0.15, 0.3, 0.6), alpha_deg_values=None) -> dict:
    """Best single-sensor polar angle of every metric over an envelope (Figs 7.3–7.4).

    Returns
    -------
    dict
        ``alpha_deg``, ``U``; per metric the best angle at every (U, α) (degrees), and for
        W(1,1) also the maximum-flowspeed angle on the same candidates; the largest
        deviations (degrees) from the maximum-speed point (W(1,1)) and from the nose (others).
    """
    from trajopt.gramian import metric, metric_sense
    from trajopt.lateral_line import flow_sensor_information, sensor_tips

    alphas = np.arange(-15.0, 15.0 + 1e-9, 1.0) if alpha_deg_values is None else np.asarray(alpha_deg_values, dtype=float)
    us = np.asarray(U_values, dtype=float)
    uu, aa = np.meshgrid(us, np.deg2rad(alphas), indexing="ij")
    th = np.stack([uu.ravel(), aa.ravel()], axis=-1)
    fs = problem.flow_sensors
    cand = fs.candidates.angles()
    w = flow_sensor_information(problem.flow_model(), cand, sigma=fs.noise, length=fs.length,
                                measurement=fs.measurement, theta=th, parameterisation=problem.objective.parameterisation)
    tips, _, _ = sensor_tips(problem.build_foil(), cand, fs.length)
    speed = np.abs(problem.flow_model().velocity(np.broadcast_to(tips, (th.shape[0], tips.size)), th))
    out = {"U": us.tolist(), "alpha_deg": alphas.tolist(), "metrics": {}}
    max_speed = cand[np.argmax(speed, axis=1)].reshape(uu.shape)
    out["max_speed_deg"] = max_speed.tolist()
    for m in ("diag_0", "diag_1", "unobservability_index", "trace", "log_det", "trace_inverse", "condition_number"):
        v = np.asarray(metric(w, m, problem.objective.rtol))
        v = np.where(np.isfinite(v), v, np.inf if metric_sense(m) == "min" else -np.inf)
        best = cand[np.argmin(v, axis=1) if metric_sense(m) == "min" else np.argmax(v, axis=1)].reshape(uu.shape)
        if m == "diag_0":  # distance to the nearest maximum-speed candidate (two tie at α = 0 by symmetry)
            near_max = speed >= (1.0 - 1e-9) * speed.max(axis=1, keepdims=True)
            gap = np.abs(np.angle(np.exp(1j * np.deg2rad(best.reshape(-1, 1) - cand[None, :])), deg=True))
            dev = np.where(near_max, gap, np.inf).min(axis=1).reshape(uu.shape)
        else:
            dev = np.abs(np.angle(np.exp(1j * np.deg2rad(best - 180.0)), deg=True))
        out["metrics"][m] = {"best_deg": best.tolist(), "max_deviation_deg": float(dev.max()),
                             "reference": "maximum-flowspeed point" if m == "diag_0" else "nose (180°)"}
    return out


# ---------------------------------------------------------------------- Fig 7.6
@functools.lru_cache(maxsize=4)
def _montecarlo_cached(problem, design_key: tuple):
    lat = problem.random_lattice()
    cfg = problem.random_configurations()
    kl_random = problem.one_shot_kl(cfg, lat)
    heur = problem.heuristic_configuration() if problem.flow_sensors.n % 2 == 1 else None
    kl_heur = float(problem.one_shot_kl([heur])[0]) if heur is not None else None
    kl_design = float(problem.one_shot_kl([design_key])[0]) if design_key else None
    return kl_random, heur, kl_heur, kl_design


def montecarlo(problem, design_deg=()) -> dict:
    """KL of seeded random configurations, the heuristic and a design (Fig 7.6).

    Returns
    -------
    dict
        ``kl_random`` (ndarray, nats), ``heuristic_deg``, ``kl_heuristic``, ``kl_design``,
        and the fractions of random configurations each beats (strictly larger KL).
    """
    kl_random, heur, kl_heur, kl_design = _montecarlo_cached(problem, tuple(float(v) for v in design_deg))
    out = {"kl_random": kl_random, "heuristic_deg": heur, "kl_heuristic": kl_heur, "kl_design": kl_design,
           "n_random": int(kl_random.size), "seed": problem.validation.seed,
           "lattice_deg": problem.validation.random_lattice_deg}
    if kl_heur is not None:
        out["heuristic_beats"] = float(np.mean(kl_random > kl_heur))
    if kl_design is not None:
        out["design_beats"] = float(np.mean(kl_random > kl_design))
    return out


# ---------------------------------------------------------------------- Figs 7.7–7.8
def modality_map(problem, flow_deg, pressure_deg, U_values=None, alpha_deg_values=None) -> dict:
    """Symmetrised KL (7.27) between the flow and the pressure likelihoods over true (U, α).

    For every true ``(U, α)`` of the map (which must be nodes of the validation grid) the
    noise-free one-shot likelihoods of the two modalities on the validation grid are compared.
    """
    u, a = problem.validation_axes()
    mu = problem.validation.kl_map_U.values() if U_values is None else np.asarray(U_values, dtype=float)
    ma = problem.validation.kl_map_alpha_deg.values() if alpha_deg_values is None else np.asarray(alpha_deg_values, dtype=float)
    iu = [int(np.argmin(np.abs(u - v))) for v in mu]
    ia = [int(np.argmin(np.abs(a - v))) for v in ma]
    kl = np.empty((len(iu), len(ia)))
    for p, i in enumerate(iu):
        for q, j in enumerate(ia):
            ll = _log_likelihoods(problem, flow_deg, pressure_deg, truth=(i, j))
            kl[p, q] = symmetric_kl(ll["flow"], ll["pressure"], log=True, eps=KL_FLOOR)
    return {"U": u[iu].tolist(), "alpha_deg": a[ia].tolist(), "kl_sym": kl}


def crossover_speed(kl_map: dict, threshold: float = 0.5) -> float | None:
    """Lowest map speed at which the α-averaged symmetrised KL exceeds ``threshold`` nats
    (linear interpolation between map speeds); None if it never does."""
    u = np.asarray(kl_map["U"])
    m = np.asarray(kl_map["kl_sym"]).mean(axis=1)
    above = np.flatnonzero(m > threshold)
    if above.size == 0:
        return None
    i = int(above[0])
    if i == 0:
        return float(u[0])
    return float(u[i - 1] + (threshold - m[i - 1]) * (u[i] - u[i - 1]) / (m[i] - m[i - 1]))


# ---------------------------------------------------------------------- Fig 7.9
def rheotaxis(problem, x: dict) -> dict:
    """Closed-loop rheotaxis (7.28)–(7.29) with the grid filter, the design's sensors.

    The body turns by ``u_2 = K_α(0 − α̂)`` each step ``dt``; the filter's motion update shifts
    α by ``u_2 dt`` and blurs with process noise of variance ``Σ_p dt``; measurements are the
    design's flow and pressure-difference measurements with the Fig 7.9 noise (seeded).
    """
    v = problem.validation
    u_ax, a_ax = problem.validation_axes()
    grid = Grid({"U": u_ax, "alpha_deg": a_ax})
    ll = problem.lateral_line(x)
    flow0 = problem.flow_model()
    th_grid = np.stack(np.meshgrid(u_ax, np.deg2rad(a_ax), indexing="ij"), axis=-1)
    pred = np.moveaxis(np.real(ll.measurements(flow0, th_grid)), -1, 0)  # (M, nU, nα)
    nf = ll.n_flow
    sig = np.concatenate([np.full(nf, v.rheotaxis_sigma_flow), np.full(ll.n_differences, v.rheotaxis_sigma_pressure)])
    if np.iscomplexobj(ll.measurements(flow0)):
        return {"skipped": "rheotaxis uses squared-component flow measurements (7.24)"}
    lik = PrecomputedGaussian(pred, sig, points_shape=grid.shape)
    filt = GridFilter(grid)
    rng = np.random.default_rng(v.seed)
    alpha = float(v.rheotaxis_alpha0_deg)
    q = np.sqrt(np.asarray(v.rheotaxis_process_var, dtype=float) * v.rheotaxis_dt)
    q_deg = (float(q[0]), float(np.rad2deg(q[1])))
    true_a, est_a = [], []
    for _ in range(v.rheotaxis_steps):
        beta = np.real(ll.measurements(flow0, np.array([problem.operating_point.U, np.deg2rad(alpha)])))
        beta = beta + rng.normal(0.0, sig)
        filt.update(lik, beta)
        a_hat = filt.map_estimate()["alpha_deg"]
        u2 = v.rheotaxis_gain * (0.0 - a_hat)  # deg/s
        true_a.append(alpha)
        est_a.append(a_hat)
        alpha = alpha + u2 * v.rheotaxis_dt
        filt.motion_update({"alpha_deg": u2 * v.rheotaxis_dt}, noise_std={"U": q_deg[0], "alpha_deg": q_deg[1]},
                           boundary="clamp")
    true_a, est_a = np.array(true_a), np.array(est_a)
    half = len(true_a) // 2
    zeta = float(np.max(np.abs(est_a[half:] - true_a[half:])))
    return {"alpha_deg": true_a.tolist(), "alpha_hat_deg": est_a.tolist(), "final_alpha_deg": float(true_a[-1]),
            "max_abs_alpha_second_half_deg": float(np.max(np.abs(true_a[half:]))),
            "zeta_deg": zeta, "bound_deg": zeta / v.rheotaxis_gain,
            "within_bound": bool(np.max(np.abs(true_a[half:])) <= zeta / v.rheotaxis_gain + 1e-9)}


# ---------------------------------------------------------------------- validate
def _objective_checks(result: Result) -> dict:
    p = result.problem
    out = {}
    re = p.evaluate_design(result.x)
    out["objective_recomputed"] = re
    out["objective_relative_difference"] = abs(re - result.objective) / max(abs(result.objective), 1e-300)
    if p.pressure_sensors.n == 0 and p.objective.gramian == "analytic":
        emp = dataclasses.replace(p, objective=dataclasses.replace(p.objective, gramian="empirical", eps=(1e-4, 1e-4)))
        d = emp.design()
        idx = [np.array([int(np.argmin(np.abs(np.asarray(g.labels) - a))) for a in result.x[g.name]]) for g in d.groups]
        val = float(d.objective(d.gramian_of_indices(idx)))
        out["objective_empirical_gramian"] = val
        out["empirical_relative_difference"] = abs(val - result.objective) / max(abs(result.objective), 1e-300)
        out["empirical_eps"] = [1e-4, 1e-4]
    return out


def validate(result: Result) -> Result:
    """Re-evaluate a solved placement and attach ``extra["validation"]`` (see the module notes)."""
    p = result.problem
    if not result.x:
        return result
    v: dict = {}
    v.update(_objective_checks(result))
    v["one_shot"] = one_shot_posteriors(p, result.x)
    v["grid"] = {"U": [float(p.validation.U.start), float(p.validation.U.stop), int(p.validation.U.num)],
                 "alpha_deg": [float(p.validation.alpha_deg.start), float(p.validation.alpha_deg.stop),
                               int(p.validation.alpha_deg.num)],
                 "truth": {"U": p.operating_point.U, "alpha_deg": p.operating_point.alpha_deg},
                 "sigma_flow": p.flow_sensors.noise, "sigma_pressure_kPa": p.pressure_sensors.sigma}
    if p.flow_sensors.n == 1 and p.pressure_sensors.n == 0:
        env = envelope_optima(p)
        v["envelope"] = {m: {"max_deviation_deg": e["max_deviation_deg"], "reference": e["reference"]}
                         for m, e in env["metrics"].items()}
        v["envelope"]["U"] = env["U"]
        v["envelope"]["alpha_deg"] = [env["alpha_deg"][0], env["alpha_deg"][-1], len(env["alpha_deg"])]
    if p.validation.n_random > 0 and p.flow_sensors.n > 0 and "flow_sensors_deg" in result.x:
        mc = montecarlo(p, result.x["flow_sensors_deg"])
        v["montecarlo"] = {k: val for k, val in mc.items() if k != "kl_random"}
        v["montecarlo"]["kl_random_percentiles"] = {str(q): float(np.percentile(mc["kl_random"], q))
                                                     for q in (0, 0.1, 1, 50, 99)}
    if p.validation.modalities and p.flow_sensors.n > 0 and p.pressure_sensors.n > 1:
        from problems.sensor.problem import PROTOTYPE_FLOW_DEG, PROTOTYPE_PRESSURE_DEG

        proto = {"flow_sensors_deg": PROTOTYPE_FLOW_DEG, "pressure_sensors_deg": PROTOTYPE_PRESSURE_DEG}
        v["modalities"] = {}
        for name, x in (("design", result.x), ("prototype", proto)):
            km = modality_map(p, x["flow_sensors_deg"], x["pressure_sensors_deg"])
            v["modalities"][name] = {"one_shot": one_shot_posteriors(p, x), "kl_sym_U": km["U"],
                                     "kl_sym_alpha_deg": km["alpha_deg"], "kl_sym": km["kl_sym"].tolist(),
                                     "crossover_U_0.5nat": crossover_speed(km)}
    if p.validation.rheotaxis:
        v["rheotaxis"] = rheotaxis(p, result.x)
    v["problem"] = p.describe()
    extra = dict(result.extra)
    extra["closed_loop"] = v
    return dataclasses.replace(result, extra=extra)


# ---------------------------------------------------------------------- figures
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _draw_foil(ax, problem, x: dict, *, label: str = "", color: str = "k", pressure_color: str = "C3") -> None:
    foil = problem.build_foil()
    th = np.linspace(0, 2 * np.pi, 400)
    z = foil.surface(th)
    ax.fill(z.real, z.imag, color="0.85", ec="k", lw=1)
    fa = np.asarray(x.get("flow_sensors_deg", ()), dtype=float)
    if fa.size:
        base = foil.surface_point(fa)
        tip = foil.offset_point(fa, max(problem.flow_sensors.length, 0.3))
        for b, t in zip(base, tip):
            ax.plot([b.real, t.real], [b.imag, t.imag], color=color, lw=2)
        ax.plot([], [], color=color, lw=2, label=f"flow sensors {label}".strip())
    pa = np.asarray(x.get("pressure_sensors_deg", ()), dtype=float)
    if pa.size:
        zp = foil.surface_point(pa)
        ax.plot(zp.real, zp.imag, "o", mfc="none", mec=pressure_color, ms=7, mew=1.5, label=f"pressure {label}".strip())
    ax.set_aspect("equal")
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("y (cm)")


def figures(result: Result, out_dir) -> list[tuple[str, Path]]:
    """Draw the study's figures into ``out_dir``; returns ``[(title, path), ...]``."""
    plt = _plt()
    out = Path(out_dir)
    p = result.problem
    figs: list[tuple[str, Path]] = []
    v = result.validation.summary if result.validation is not None else {}
    if result.x:
        fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=110)
        _draw_foil(ax, p, result.x, label="(design)")
        if v.get("montecarlo", {}).get("heuristic_deg"):
            _draw_foil(ax, p, {"flow_sensors_deg": v["montecarlo"]["heuristic_deg"]}, label="(heuristic, Fig 7.5)", color="C0")
        ax.legend(fontsize=7, loc="lower right")
        ax.set_title("chosen sensor positions", fontsize=9)
        fig.tight_layout()
        fig.savefig(out / "design.png")
        plt.close(fig)
        figs.append(("the design on the foil", out / "design.png"))
    if result.map is not None and p.flow_sensors.n == 1:
        ds = result.map
        dim = list(ds.dims)[0]
        fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=110)
        for m in ("diag_0", "diag_1", "unobservability_index", "trace", "log_det", "trace_inverse"):
            if m not in ds:
                continue
            vals = np.asarray(ds[m].values, dtype=float)
            with np.errstate(divide="ignore", invalid="ignore"):
                y = vals / np.log(10.0) if m == "log_det" else np.log10(np.where(vals > 0, vals, np.nan))
            ax.plot(ds[dim].values, y, lw=1.2, label={"diag_0": "W(1,1) speed", "diag_1": "W(2,2) angle"}.get(m, m))
        ax.axvline(180.0, color="0.5", ls=":", lw=0.8)
        ax.set_xlabel("polar angle of the sensor (deg)")
        ax.set_ylabel("log10 metric")
        ax.legend(fontsize=7)
        ax.set_title("single-sensor metrics (Fig 7.3)", fontsize=9)
        fig.tight_layout()
        fig.savefig(out / "metric_curves.png")
        plt.close(fig)
        figs.append(("single-sensor metrics against polar angle (Fig 7.3)", out / "metric_curves.png"))
        env = envelope_optima(p, U_values=(p.operating_point.U,), alpha_deg_values=np.arange(-15.0, 15.01, 0.5))
        fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
        al = np.asarray(env["alpha_deg"])
        ax.plot(al, np.asarray(env["metrics"]["diag_0"]["best_deg"])[0], "o-", ms=3, label="best W(1,1)")
        ax.plot(al, np.asarray(env["max_speed_deg"])[0], "k--", lw=1, label="maximum flow speed")
        ax.plot(al, np.asarray(env["metrics"]["diag_1"]["best_deg"])[0], "s-", ms=3, label="best W(2,2)")
        ax.plot(al, np.asarray(env["metrics"]["unobservability_index"]["best_deg"])[0], "^-", ms=3, label="best ξ")
        ax.axhspan(175, 185, color="C3", alpha=0.1, label="nose ± 5°")
        ax.set_xlabel("angle of attack (deg)")
        ax.set_ylabel("optimal polar angle (deg)")
        ax.legend(fontsize=7)
        ax.set_title(f"optimal single-sensor angle, U = {p.operating_point.U} m/s (Fig 7.4b)", fontsize=9)
        fig.tight_layout()
        fig.savefig(out / "optimal_angle.png")
        plt.close(fig)
        figs.append(("optimal single-sensor angle against angle of attack (Fig 7.4b)", out / "optimal_angle.png"))
    if "montecarlo" in v and p.flow_sensors.n % 2 == 1:
        from problems.sensor.problem import FoilSpec

        shapes = (-0.75, -1.5, -2.25)
        fig, axes = plt.subplots(len(shapes), 1, figsize=(5.6, 7.2), dpi=110, sharex=True)
        for ax, xi0 in zip(axes, shapes):
            q = dataclasses.replace(p, foil=FoilSpec(R=p.foil.R, xi0=xi0))
            _draw_foil(ax, q, {"flow_sensors_deg": q.heuristic_configuration()}, color="C0")
            ax.set_title(f"R = {p.foil.R} cm, ξ0 = {xi0} cm", fontsize=8)
        fig.suptitle(f"heuristic {p.flow_sensors.n}-sensor configurations (Fig 7.5)", fontsize=9)
        fig.tight_layout()
        fig.savefig(out / "heuristic_configurations.png")
        plt.close(fig)
        figs.append(("heuristic configurations for three foil shapes (Fig 7.5)", out / "heuristic_configurations.png"))
    if "montecarlo" in v:
        mc = montecarlo(p, result.x.get("flow_sensors_deg", ()))
        fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
        kl = mc["kl_random"]
        bins = np.arange(kl.min() - 0.03, kl.max() + 0.06, 0.06)  # ±0.03 about each bin centre
        ax.hist(kl, bins=bins, color="0.6")
        if mc["kl_heuristic"] is not None:
            ax.axvline(mc["kl_heuristic"], color="C0", ls="--", label=f"heuristic (beats {100 * mc['heuristic_beats']:.2f} %)")
        if mc["kl_design"] is not None:
            ax.axvline(mc["kl_design"], color="C3", ls="--", label=f"optimised (beats {100 * mc['design_beats']:.2f} %)")
        ax.set_xlabel("KL divergence from a delta at the truth (nats)")
        ax.set_ylabel("random configurations")
        ax.legend(fontsize=8)
        ax.set_title(f"{mc['n_random']} random {p.flow_sensors.n}-sensor configurations (Fig 7.6)", fontsize=9)
        fig.tight_layout()
        fig.savefig(out / "kl_histogram.png")
        plt.close(fig)
        figs.append(("KL divergence of random configurations, heuristic and design (Fig 7.6)", out / "kl_histogram.png"))
    if "modalities" in v:
        from problems.sensor.problem import PROTOTYPE_FLOW_DEG, PROTOTYPE_PRESSURE_DEG

        u, a = p.validation_axes()
        for name, x in (("prototype", {"flow_sensors_deg": PROTOTYPE_FLOW_DEG, "pressure_sensors_deg": PROTOTYPE_PRESSURE_DEG}),
                        ("design", result.x)):
            ll = _log_likelihoods(p, x["flow_sensors_deg"], x["pressure_sensors_deg"])
            fig, axes = plt.subplots(1, 3, figsize=(10, 3.4), dpi=110, sharey=True)
            for ax, key in zip(axes, ("flow", "pressure", "fused")):
                lp = ll[key] - logsumexp(ll[key])
                ax.pcolormesh(a, u, np.exp(lp), shading="nearest", cmap="viridis")
                ax.plot(p.operating_point.alpha_deg, p.operating_point.U, "o", mfc="none", mec="w", ms=8)
                ax.set_title({"flow": f"{len(x['flow_sensors_deg'])} flow sensors",
                              "pressure": f"{len(pair_indices(len(x['pressure_sensors_deg']))[0])} pressure differences",
                              "fused": "fused posterior"}[key], fontsize=9)
                ax.set_xlabel("α (deg)")
            axes[0].set_ylabel("U (m/s)")
            fig.suptitle(f"one-shot likelihoods, {name} array (Fig 7.7)", fontsize=9)
            fig.tight_layout()
            fig.savefig(out / f"likelihoods_{name}.png")
            plt.close(fig)
            figs.append((f"flow, pressure and fused likelihoods of the {name} array (Fig 7.7)", out / f"likelihoods_{name}.png"))
            km = v["modalities"][name]
            fig, ax = plt.subplots(figsize=(5.6, 4.0), dpi=110)
            mesh = ax.pcolormesh(km["kl_sym_alpha_deg"], km["kl_sym_U"], np.asarray(km["kl_sym"]), shading="nearest", cmap="magma")
            fig.colorbar(mesh, ax=ax, label="symmetrised KL (nats)")
            ax.set_xlabel("α (deg)")
            ax.set_ylabel("U (m/s)")
            ax.set_title(f"flow vs pressure information, {name} array (Fig 7.8)", fontsize=9)
            fig.tight_layout()
            fig.savefig(out / f"kl_sym_{name}.png")
            plt.close(fig)
            figs.append((f"symmetrised KL between modalities, {name} array (Fig 7.8)", out / f"kl_sym_{name}.png"))
    if isinstance(v.get("rheotaxis"), dict) and "alpha_deg" in v["rheotaxis"]:
        rh = v["rheotaxis"]
        t = np.arange(len(rh["alpha_deg"])) * p.validation.rheotaxis_dt
        fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=110)
        ax.plot(t, rh["alpha_deg"], label="α")
        ax.plot(t, rh["alpha_hat_deg"], "--", label="α̂ (grid filter mode)")
        ax.axhline(0, color="0.5", lw=0.8)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("angle of attack (deg)")
        ax.legend(fontsize=8)
        ax.set_title("rheotaxis with the design's sensors (Fig 7.9)", fontsize=9)
        fig.tight_layout()
        fig.savefig(out / "rheotaxis.png")
        plt.close(fig)
        figs.append(("closed-loop rheotaxis (Fig 7.9)", out / "rheotaxis.png"))
    return figs
