"""Report figures of the shear-flow study (Figs 4.3–4.6), drawn from the validation's traces."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["figures"]


def _map_figures(result, out: Path, plt) -> list[tuple[str, Path]]:
    figs = []
    ds = result.map
    tr = result.validation.traces
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), dpi=110)
    if ds is not None:
        f = np.asarray(ds["feasible"].values)
        g = np.asarray(ds["gamma0"].values)
        s = np.asarray(ds["s0"].values)
        axes[0].pcolormesh(g, s, f.T, cmap="gray", vmin=-0.5, vmax=1.0, shading="auto")
        for (g0, s0), c in zip((result.problem.map.check_feasible, result.problem.map.check_infeasible), ("b", "r")):
            axes[0].plot(g0, s0, "o", color=c)
        axes[0].set(xlabel="γ0 (rad)", ylabel="s0 (m/s)", title="(a) straight, uniform shear: white feasible")
    axes[1].pcolormesh(tr.circle_x / 1e3, tr.circle_y / 1e3, tr.circle_feasible.astype(float), cmap="gray",
                       vmin=-0.5, vmax=1.0, shading="auto")
    c0 = result.problem.control.center
    axes[1].plot(c0.real / 1e3, c0.imag / 1e3, "ko")
    axes[1].set(xlabel="x (km)", ylabel="y (km)", title="(c) circle centres, Rankine shear", aspect="equal")
    path = out / "fig4_3_feasibility.png"
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    figs.append(("Fig 4.3: Theorem 5 feasibility maps", path))
    fig, ax = plt.subplots(figsize=(5, 3.5), dpi=110)
    for run, lab in ((tr.feasible_run, "feasible target"), (tr.infeasible_run, "infeasible target")):
        ax.plot(run.t, run.speed[:, 0], label=lab)
    ax.set(xlabel="t (s)", ylabel="s (m/s)", title="closed loop at the two checked targets")
    ax.legend()
    path = out / "fig4_3_runs.png"
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    figs.append(("Theorem 5 against simulation", path))
    return figs


def _loop_figures(result, out: Path, plt) -> list[tuple[str, Path]]:
    tr = result.validation.traces
    p = result.problem
    figs = []
    fig = plt.figure(figsize=(12, 3.8), dpi=110)
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    for k in range(tr.r.shape[1]):
        ax.plot(tr.r[:, k].real / 1e3, tr.r[:, k].imag / 1e3, tr.z1[:, k], lw=0.7)
    ax.set(xlabel="x (km)", ylabel="y (km)", zlabel="altitude (m)")
    ax2 = fig.add_subplot(1, 3, 2)
    ax2.plot(tr.t, tr.z1)
    ax2.set(xlabel="t (s)", ylabel="altitude (m)")
    ax3 = fig.add_subplot(1, 3, 3)
    ax3.plot(tr.t, tr.speed)
    ax3.axhline(p.control.speed, color="k", ls="--", lw=0.8)
    ax3.set(xlabel="t (s)", ylabel="s (m/s)")
    name = {"parallel": "Fig 4.4", "splay": "Fig 4.6" if tr.estimates else "Fig 4.5"}[p.scenario]
    fig.tight_layout()
    path = out / "trajectories.png"
    fig.savefig(path)
    plt.close(fig)
    figs.append((f"{name}: trajectories, altitudes and horizontal speeds", path))
    if tr.marginals:
        fig, axes = plt.subplots(1, 4, figsize=(14, 3.2), dpi=110)
        truth = p.flow.truth()
        for ax, name_ in zip(axes, ("r_max", "mu", "W_ref", "h0")):
            mg = np.asarray(tr.marginals[name_])
            ax.pcolormesh(tr.estimate_t / 60.0, tr.axes[name_], mg.T, shading="auto", cmap="jet")
            ax.axhline(truth[name_], color="m")
            ax.set(xlabel="t (min)", title=f"marginal of {name_}")
        fig.tight_layout()
        path = out / "fig4_6_marginals.png"
        fig.savefig(path)
        plt.close(fig)
        figs.append(("Fig 4.6(c–f): marginal densities of the flow parameters", path))
    return figs


def figures(result, out: Path) -> list[tuple[str, Path]]:
    """Draw the study's figures into ``out``; returns ``[(caption, path), ...]``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if result.validation is None or result.validation.traces is None:
        return []
    if result.problem.scenario == "feasibility":
        return _map_figures(result, out, plt)
    return _loop_figures(result, out, plt)
