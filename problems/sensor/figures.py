"""Report figures of the sensor-placement study, drawn from the validation's summary and traces.

One function per figure; each returns ``[(caption, path)]`` (empty when its data is absent) and
saves through :func:`_save`. Nothing here simulates or re-estimates: the closed loop, the
posteriors and the Monte Carlo are those of ``problems/sensor/validate.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trajopt.lateral_line import pair_indices

__all__ = ["figures", "FIGURES"]

Captioned = list[tuple[str, Path]]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path, caption: str) -> Captioned:
    """Lay out, write and close ``fig``; the caption and path as a one-entry list."""
    fig.tight_layout()
    fig.savefig(path)
    _plt().close(fig)
    return [(caption, path)]


def _label(ax, xlabel: str, ylabel: str, title: str, *, legend: int | None = None) -> None:
    """Axis labels, a legend in ``legend``-point type when given, and a 9-point title."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if legend:
        ax.legend(fontsize=legend)
    ax.set_title(title, fontsize=9)


def _summary(result) -> dict:
    return result.validation.summary if result.validation is not None else {}


def _traces(result):
    return getattr(result.validation, "traces", None)


def _draw_foil(ax, problem, x: dict, *, foil=None, label: str = "", color: str = "k", pressure_color: str = "C3") -> None:
    """The foil, its flow sensors as protruding lines and its pressure sensors as circles."""
    foil = problem.build_foil() if foil is None else foil
    z = foil.surface(np.linspace(0, 2 * np.pi, 400))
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


# ---------------------------------------------------------------------- the figures
def design_figure(result, out: Path) -> Captioned:
    """The chosen sensors on the foil, with the §7.3.2 heuristic when the Monte Carlo ran."""
    if not result.x:
        return []
    fig, ax = _plt().subplots(figsize=(6.4, 3.6), dpi=110)
    _draw_foil(ax, result.problem, result.x, label="(design)")
    heur = _summary(result).get("montecarlo", {}).get("heuristic_deg")
    if heur:
        _draw_foil(ax, result.problem, {"flow_sensors_deg": heur}, label="(heuristic, Fig 7.5)", color="C0")
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title("chosen sensor positions", fontsize=9)
    ax.set_xlabel("x (cm)")
    return _save(fig, out / "design.png", "the design on the foil")


def metric_curves_figure(result, out: Path) -> Captioned:
    """Every single-sensor metric against the polar angle (Fig 7.3), from the enumeration's map."""
    ds = result.map
    if ds is None or result.problem.flow_sensors.n != 1:
        return []
    dim = list(ds.dims)[0]
    fig, ax = _plt().subplots(figsize=(6.4, 4.2), dpi=110)
    for m in ("diag_0", "diag_1", "unobservability_index", "trace", "log_det", "trace_inverse"):
        if m not in ds:
            continue
        vals = np.asarray(ds[m].values, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            y = vals / np.log(10.0) if m == "log_det" else np.log10(np.where(vals > 0, vals, np.nan))
        ax.plot(ds[dim].values, y, lw=1.2, label={"diag_0": "W(1,1) speed", "diag_1": "W(2,2) angle",
                                                   "unobservability_index": "ξ", "log_det": "log det W",
                                                   "trace_inverse": "trace of W⁻¹", "trace": "trace W"}.get(m, m))
    ax.axvline(180.0, color="0.5", ls=":", lw=0.8)
    _label(ax, "polar angle of the sensor (deg)", "log10 of the metric (Gramian units)", "single-sensor metrics (Fig 7.3)",
           legend=7)
    return _save(fig, out / "metric_curves.png", "single-sensor metrics against polar angle (Fig 7.3)")


def optimal_angle_figure(result, out: Path) -> Captioned:
    """The best single-sensor angle of W(1,1), W(2,2) and ξ against α (Fig 7.4b)."""
    env = getattr(_traces(result), "envelope_curve", None)
    if env is None:
        return []
    fig, ax = _plt().subplots(figsize=(6.4, 4.0), dpi=110)
    al = np.asarray(env["alpha_deg"])
    best = {m: np.asarray(env["metrics"][m]["best_deg"])[0] for m in ("diag_0", "diag_1", "unobservability_index")}
    ax.plot(al, best["diag_0"], "o-", ms=3, label="best W(1,1)")
    ax.plot(al, np.asarray(env["max_speed_deg"])[0], "k--", lw=1, label="maximum flow speed")
    ax.plot(al, best["diag_1"], "s-", ms=3, label="best W(2,2)")
    ax.plot(al, best["unobservability_index"], "^-", ms=3, label="best ξ")
    ax.axhspan(175, 185, color="C3", alpha=0.1, label="nose ± 5°")
    _label(ax, "angle of attack (deg)", "optimal polar angle (deg)",
           f"optimal single-sensor angle, U = {env['U'][0]} m/s (Fig 7.4b)", legend=7)
    return _save(fig, out / "optimal_angle.png", "optimal single-sensor angle against angle of attack (Fig 7.4b)")


def heuristic_figure(result, out: Path) -> Captioned:
    """The heuristic configuration on three foil shapes (Fig 7.5)."""
    from trajopt.problems.sensor.problem import FoilSpec

    shapes = getattr(_traces(result), "heuristics", None)
    if not shapes:
        return []
    p = result.problem
    fig, axes = _plt().subplots(len(shapes), 1, figsize=(5.6, 7.2), dpi=110, sharex=True)
    for ax, (xi0, angles) in zip(np.atleast_1d(axes), shapes.items()):
        _draw_foil(ax, p, {"flow_sensors_deg": angles}, foil=FoilSpec(R=p.foil.R, xi0=xi0).build(), color="C0")
        ax.set_title(f"R = {p.foil.R} cm, ξ0 = {xi0} cm", fontsize=8)
    fig.suptitle(f"heuristic {p.flow_sensors.n}-sensor configurations (Fig 7.5)", fontsize=9)
    return _save(fig, out / "heuristic_configurations.png", "heuristic configurations for three foil shapes (Fig 7.5)")


def kl_histogram_figure(result, out: Path) -> Captioned:
    """KL divergence of the random configurations, the heuristic and the design (Fig 7.6)."""
    kl = getattr(_traces(result), "kl_random", None)
    mc = _summary(result).get("montecarlo")
    if kl is None or mc is None:
        return []
    fig, ax = _plt().subplots(figsize=(6.4, 4.0), dpi=110)
    ax.hist(kl, bins=np.arange(kl.min() - 0.03, kl.max() + 0.06, 0.06), color="0.6")  # ±0.03 about each bin centre
    if mc["kl_heuristic"] is not None:
        ax.axvline(mc["kl_heuristic"], color="C0", ls="--", label=f"heuristic (beats {100 * mc['heuristic_beats']:.2f} %)")
    if mc["kl_design"] is not None:
        ax.axvline(mc["kl_design"], color="C3", ls="--", label=f"optimised (beats {100 * mc['design_beats']:.2f} %)")
    _label(ax, "KL divergence from a delta at the truth (nats)", "random configurations",
           f"{mc['n_random']} random {result.problem.flow_sensors.n}-sensor configurations (Fig 7.6)", legend=8)
    return _save(fig, out / "kl_histogram.png", "KL divergence of random configurations, heuristic and design (Fig 7.6)")


def _likelihood_titles(x: dict) -> dict[str, str]:
    n_diff = len(pair_indices(len(x.get("pressure_sensors_deg", ())))[0])
    return {"flow": f"{len(x.get('flow_sensors_deg', ()))} flow sensors", "pressure": f"{n_diff} pressure differences",
            "fused": "fused posterior"}


def likelihood_figures(result, out: Path) -> Captioned:
    """Flow, pressure and fused one-shot posteriors of each array (Fig 7.7)."""
    from trajopt.problems.sensor.problem import PROTOTYPE_FLOW_DEG, PROTOTYPE_PRESSURE_DEG

    logs = getattr(_traces(result), "likelihoods", None) or {}
    if "modalities" not in _summary(result):
        return []
    p = result.problem
    u, a = p.validation_axes()
    arrays = {"prototype": {"flow_sensors_deg": PROTOTYPE_FLOW_DEG, "pressure_sensors_deg": PROTOTYPE_PRESSURE_DEG},
              "design": result.x}
    figs: Captioned = []
    for name, x in arrays.items():
        titles = _likelihood_titles(x)
        fig, axes = _plt().subplots(1, len(logs[name]), figsize=(10, 3.4), dpi=110, sharey=True)
        for ax, (key, lp) in zip(np.atleast_1d(axes), logs[name].items()):
            mesh = ax.pcolormesh(a, u, np.exp(lp), shading="nearest", cmap="viridis")
            fig.colorbar(mesh, ax=ax, label="likelihood (normalised)")
            ax.plot(p.operating_point.alpha_deg, p.operating_point.U, "o", mfc="none", mec="w", ms=8)
            ax.set_title(titles[key], fontsize=9)
            ax.set_xlabel("α (deg)")
        np.atleast_1d(axes)[0].set_ylabel("U (m/s)")
        fig.suptitle(f"one-shot likelihoods, {name} array (Fig 7.7)", fontsize=9)
        figs += _save(fig, out / f"likelihoods_{name}.png",
                      f"flow, pressure and fused likelihoods of the {name} array (Fig 7.7)")
    return figs


def kl_sym_figures(result, out: Path) -> Captioned:
    """Symmetrised KL (7.27) between the modalities over true (U, α), for each array (Fig 7.8)."""
    mod = _summary(result).get("modalities", {})
    figs: Captioned = []
    for name, km in mod.items():
        fig, ax = _plt().subplots(figsize=(5.6, 4.0), dpi=110)
        mesh = ax.pcolormesh(km["kl_sym_alpha_deg"], km["kl_sym_U"], np.asarray(km["kl_sym"]), shading="nearest",
                             cmap="magma")
        fig.colorbar(mesh, ax=ax, label="symmetrised KL (nats)")
        _label(ax, "α (deg)", "U (m/s)", f"flow vs pressure information, {name} array (Fig 7.8)")
        figs += _save(fig, out / f"kl_sym_{name}.png", f"symmetrised KL between modalities, {name} array (Fig 7.8)")
    return figs


def rheotaxis_figure(result, out: Path) -> Captioned:
    """True and estimated angle of attack of the closed loop, with the ultimate bound (Fig 7.9)."""
    tr = getattr(_traces(result), "rheotaxis", None)
    if tr is None:
        return []
    rh = _summary(result)["rheotaxis"]
    fig, ax = _plt().subplots(figsize=(6.4, 3.6), dpi=110)
    ax.plot(tr.t, tr.alpha_deg, label="α")
    ax.plot(tr.t, tr.alpha_hat_deg, "--", label="α̂ (grid filter mode)")
    ax.axhline(tr.alpha_des_deg, color="0.5", lw=0.8, label="set point")
    t_half = tr.t[tr.t.size // 2]
    for sign in (1, -1):
        ax.hlines(tr.alpha_des_deg + sign * rh["bound_deg"], t_half, tr.t[-1], colors="C3", lw=0.8, linestyles=":",
                  label="ultimate bound" if sign == 1 else None)
    _label(ax, "t (s)", "angle of attack (deg)", "rheotaxis with the design's sensors (Fig 7.9); dotted: the ultimate bound",
           legend=8)
    return _save(fig, out / "rheotaxis.png", "closed-loop rheotaxis (Fig 7.9)")


def rheotaxis_marginals_figure(result, out: Path) -> Captioned:
    """Marginal posteriors of α and U over time, with the truth and the estimate (Fig 7.9c–d)."""
    tr = getattr(_traces(result), "rheotaxis", None)
    if tr is None:
        return []
    u, a = result.problem.validation_axes()
    fig, axes = _plt().subplots(2, 1, figsize=(6.4, 5.6), dpi=110, sharex=True)
    for ax, marg, axis, truth, est, label in ((axes[0], tr.alpha_marginals, a, tr.alpha_deg, tr.alpha_hat_deg, "α (deg)"),
                                              (axes[1], tr.U_marginals, u, np.full(tr.t.size, tr.U), tr.U_hat, "U (m/s)")):
        mesh = ax.pcolormesh(tr.t, axis, marg.T, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label="posterior mass")
        ax.plot(tr.t, truth, "w-", lw=1, label="truth")
        ax.plot(tr.t, est, "m--", lw=1, label="estimate")
        ax.set_ylabel(label)
    for ax in axes:
        ax.legend(fontsize=7, loc="upper right")
    axes[1].set_xlabel("t (s)")
    fig.suptitle("marginal posteriors of the grid filter (Fig 7.9c–d); white: truth, magenta: estimate", fontsize=9)
    return _save(fig, out / "rheotaxis_marginals.png", "grid-filter marginals during rheotaxis (Fig 7.9c–d)")


def closed_loop_figure(result, out: Path) -> Captioned:
    """The design against the prototype in the loops of Figs 7.9–7.10: every run's error, and the
    three compared figures side by side with the verdict's tolerance."""
    traces = getattr(_traces(result), "closed_loop", None)
    if not traces:
        return []
    summ = _summary(result)["closed_loop"]
    names = ("settling_time", "steady_state_error", "estimate_error")
    fig, axes = _plt().subplots(2, len(traces), figsize=(6.0 * len(traces), 6.4), dpi=110, squeeze=False)
    for col, (scenario, arms) in enumerate(traces.items()):
        s = summ[scenario]
        ax = axes[0, col]
        for arm, color in (("design", "C0"), ("prototype", "C1")):
            for k, tr in enumerate(arms[arm]):
                ax.plot(tr.t, tr.q - s["target"], color=color, lw=0.7, label=arm if k == 0 else None)
        for sign in (1, -1):
            ax.axhline(sign * s["band"], color="0.4", ls=":", lw=0.8)
        unit = "deg" if scenario == "rheotaxis" else "cm"
        _label(ax, "t (s)", f"q − target ({unit})", f"{scenario}: every run (dotted: the settling band)", legend=8)
        bx = axes[1, col]
        table = s["comparison"]
        xs = np.arange(len(names))
        d = [table[n]["design"] for n in names]
        pr = [table[n]["prototype"] for n in names]
        tol = [table[n]["tolerance"] for n in names]
        bx.bar(xs - 0.2, np.where(np.isfinite(d), d, np.nan), 0.4, color="C0", label="design")
        bx.bar(xs + 0.2, np.where(np.isfinite(pr), pr, np.nan), 0.4, color="C1", label="prototype")
        bx.plot(xs - 0.2, tol, "k_", ms=18, mew=2, label="tolerance on the design")
        bx.set_xticks(xs, ["settling (s)", f"steady error ({unit})", f"estimate error ({unit})"], fontsize=8)
        _label(bx, "figure of merit", "value (unit under each bar)", f"{scenario}: design against prototype", legend=7)
    return _save(fig, out / "closed_loop_comparison.png",
                 "the design against the prototype layout in closed loop (rheotaxis, Fig 7.9; station-holding, Fig 7.10)")


#: the figures in report order
FIGURES = (design_figure, metric_curves_figure, optimal_angle_figure, heuristic_figure, kl_histogram_figure,
           likelihood_figures, kl_sym_figures, rheotaxis_figure, rheotaxis_marginals_figure, closed_loop_figure)


def figures(result, out_dir) -> Captioned:
    """Draw the study's figures into ``out_dir``; returns ``[(caption, path), ...]``."""
    out = Path(out_dir)
    figs: Captioned = []
    for draw in FIGURES:
        figs += draw(result, out)
    return figs
