"""Report figures of a lateral-line closed-loop scenario (Figs 7.9–7.10), drawn from the validation traces."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trajopt.plotting.figures import axis_label

__all__ = ["figures"]


def figures(result, out_dir: Path) -> list[tuple[str, Path]]:
    """The nominal run's marginal posteriors over time (Fig 7.9c,d / 7.10c,d) and every run's error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    p = result.problem
    if p.scenario == "vortex_observability":
        return _map_figure(result, out_dir, plt)
    if p.scenario == "calibration_bootstrap":
        return _calibration_figure(result, out_dir, plt)
    if p.scenario == "station_holding_low_re":
        return _low_re_figures(result, out_dir, plt)
    tr = result.validation.traces["nominal"]
    grid = result.details["setup"].grid
    out = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    truth = {p.q_axis: tr.q, p.aux_axis: np.full(tr.t.size, p.truth_values()[p.aux_axis])}
    for ax, name in zip(axes, (p.q_axis, p.aux_axis)):
        vals = grid.axes[grid.axis_index(name)]
        mesh = ax.pcolormesh(tr.t, vals, tr.marginals[name].T, shading="auto", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label="posterior mass")
        ax.plot(tr.t, truth[name], "w-", lw=1.5, label="truth")
        ax.plot(tr.t, tr.estimate[name], "m--", lw=1.0, label="estimate (mode)")
        if name == p.q_axis:
            ax.axhline(p.loop.target, color="w", ls=":", lw=1.0, label="set point")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(axis_label(name))
        ax.legend(loc="upper right", fontsize=7)
    path = out_dir / "marginals.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    out.append((f"{p.scenario}: marginal posteriors of the nominal run over time, truth (white) and mode (magenta)", path))
    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    for k, t in enumerate(result.validation.traces["all"]):
        ax.plot(t.t, t.q - p.loop.target, lw=0.7, label="each run (nominal and seeded)" if k == 0 else None)
    zeta = max(result.validation.summary["zeta"])
    ax.axhline(zeta, color="k", ls="--", lw=0.8, label=f"worst ζ = {zeta:.2g}")
    ax.axhline(-zeta, color="k", ls="--", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"{axis_label(p.q_axis)} − target")
    ax.legend(fontsize=7)
    path = out_dir / "runs.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    out.append((f"{p.scenario}: error of every run (nominal and seeded) against the worst filter error ζ", path))
    return out


def _map_figure(result, out_dir: Path, plt) -> list[tuple[str, Path]]:
    """Fig 7.11: log10 ξ of one vortex around the foil, with the sensors."""
    p = result.problem
    ds = result.map
    xi = np.asarray(ds["unobservability_index"].values, dtype=float)
    with np.errstate(divide="ignore"):
        lg = np.where(np.isfinite(xi), np.log10(xi), np.nan)
    fig, ax = plt.subplots(figsize=(8, 5), constrained_layout=True)
    m = ax.pcolormesh(ds["x"].values, ds["y"].values, lg.T, shading="auto", cmap="viridis")
    fig.colorbar(m, ax=ax, label="log10 ξ")
    foil = p.model_foil()
    s = foil.surface(np.linspace(0.0, 2 * np.pi, 400))
    ax.fill(s.real, s.imag, color="k")
    line = p.model_line()
    tips, _, _ = line.flow_geometry()
    base = foil.surface_point(np.asarray(line.flow_angles_deg))
    for a, b in zip(base, tips):
        ax.plot([a.real, b.real], [a.imag, b.imag], "w-", lw=1.5)
    pp = line.pressure_positions()
    ax.plot(pp.real, pp.imag, "o", color="r", ms=4, label="pressure sensors")
    ax.plot([], [], "w-", lw=1.5, label="flow sensors")
    ax.legend(fontsize=7, loc="upper right", facecolor="0.6")
    ax.set_aspect("equal")
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("y (cm)")
    path = out_dir / "vortex_observability.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [("Fig 7.11: unobservability index of one vortex around the foil (flow sensors white, pressure red)", path)]


def _calibration_figure(result, out_dir: Path, plt) -> list[tuple[str, Path]]:
    """§7.5.4: the held angles under (7.35) and the fitted against the true coefficients."""
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for k, tr in enumerate(result.validation.traces["all"]):
        ax.plot(tr["t"], tr["alpha_deg"], lw=0.7, label="each speed and sensor pair" if k == 0 else None)
    for k, a in enumerate(result.extra["zero_difference_angles_deg"]):
        ax.axhline(a, color="k", ls="--", lw=0.8, label="analytic zero-difference angle" if k == 0 else None)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("angle of attack α (deg)")
    ax.legend(fontsize=7)
    co = result.validation.summary["coefficients"]
    at = [f["a_true"] for f in co]
    bx.plot(at, [f["a_fit"] for f in co], "o", label="fitted (7.34)")
    bx.plot([min(at), max(at)], [min(at), max(at)], "k-", lw=0.8, label="fitted = true")
    bx.set_xlabel("true gain a_k (sensor units)")
    bx.set_ylabel("fitted gain a_k (sensor units)")
    bx.legend(fontsize=7)
    path = out_dir / "calibration.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [("§7.5.4: angle of attack under pressure differencing (7.35) at every speed and pair (dashed: the analytic "
             "zero-difference angles); fitted against true gains", path)]


def _low_re_figures(result, out_dir: Path, plt) -> list[tuple[str, Path]]:
    """Fig 7.12: (a) the street, the particles' vortices and the estimate at the snapshot; (b) the
    true and estimated y_obs and d over time (nominal run), and every run's y_obs."""
    p = result.problem
    tr = result.validation.traces["nominal"]
    out = []
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    foil = p.model_foil()
    s = foil.surface(np.linspace(0.0, 2 * np.pi, 400))
    ax.fill(s.real, s.imag, color="0.3")
    if tr.snapshots:
        sn = tr.snapshots[0]
        x = sn.particles
        zv = x[:, 2] + 1j * (x[:, 0] - np.sign(x[:, 3]) * 0.5 * x[:, 1])
        ax.plot(zv.real, zv.imag, "o", mfc="none", color="C0", ms=3, alpha=0.5, label="particles' vortex")
        ax.plot(sn.vortices.real, sn.vortices.imag, "ks", ms=4, label="street vortices (truth)")
        y_hat = float(np.sum(sn.weights * x[:, 0]))
        d_hat = float(np.sum(sn.weights * x[:, 1]))
        th = np.linspace(np.pi / 2, 3 * np.pi / 2, 50)
        xo = p.flow.x_obs
        ax.fill(xo + 0.5 * d_hat * np.cos(th), y_hat + 0.5 * d_hat * np.sin(th), color="0.7", alpha=0.6, label="estimated obstacle")
        ax.plot(p.truth.x_obs + 0.5 * p.truth.d * np.cos(th), sn.y_obs + 0.5 * p.truth.d * np.sin(th), "k-", label="true obstacle")
        ax.set_title(f"t = {sn.t:.1f} s", fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("y (cm)")
    ax.legend(fontsize=7, loc="upper right")
    path = out_dir / "low_re_snapshot.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    out.append(("Fig 7.12a: the Karman street (squares), every particle's vortex (circles) and the estimated obstacle", path))
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(14, 4), constrained_layout=True)
    L = tr.loop
    a.plot(L.t, L.q, "k-", label="y_obs (truth)")
    a.plot(L.t, L.estimate["y_obs"], "m--", label="ŷ_obs")
    b.axhline(p.truth.d, color="k", label="d (truth)")
    b.plot(L.t, L.estimate["d"], "m--", label="d̂")
    for k, t in enumerate(result.validation.traces["all"]):
        c.plot(t.loop.t, t.loop.q, lw=0.7, label="each run" if k == 0 else None)
    for ax_, yl in ((a, "y_obs (cm)"), (b, "d (cm)"), (c, "y_obs of every run (cm)")):
        ax_.set_xlabel("t (s)")
        ax_.set_ylabel(yl)
    a.legend(fontsize=7)
    b.legend(fontsize=7)
    c.legend(fontsize=7)
    path = out_dir / "low_re_estimates.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    out.append(("Fig 7.12b: true and estimated obstacle offset and diameter (nominal run); every run's offset", path))
    return out
