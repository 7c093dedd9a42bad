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
        for (g0, s0), c, lab in zip((result.problem.map.check_feasible, result.problem.map.check_infeasible), ("b", "r"),
                                    ("checked feasible target", "checked infeasible target")):
            axes[0].plot(g0, s0, "o", color=c, label=lab)
        axes[0].set(xlabel="heading γ0 (rad)", ylabel="target speed s0 (m/s)",
                    title="(a) straight, uniform shear: white feasible")
        axes[0].legend(fontsize=7, loc="upper right")
    axes[1].pcolormesh(tr.circle_x / 1e3, tr.circle_y / 1e3, tr.circle_feasible.astype(float), cmap="gray",
                       vmin=-0.5, vmax=1.0, shading="auto")
    c0 = result.problem.control.center
    axes[1].plot(c0.real / 1e3, c0.imag / 1e3, "ko", label="circle centre of the loop runs")
    axes[1].set(xlabel="circle centre x (km)", ylabel="circle centre y (km)",
                title="(c) circle centres, Rankine shear: white feasible", aspect="equal")
    axes[1].legend(fontsize=7, loc="upper right")
    path = out / "fig4_3_feasibility.png"
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    figs.append(("Fig 4.3: where Theorem 5 says a speed target is feasible (white) or not (black): (a) over "
                 "heading and target speed on a straight path in uniform shear, (c) over the circle centre in "
                 "Rankine shear", path))
    fig, ax = plt.subplots(figsize=(5, 3.5), dpi=110)
    for run, lab in ((tr.feasible_run, "feasible target"), (tr.infeasible_run, "infeasible target")):
        ax.plot(run.t, run.speed[:, 0], label=lab)
    ax.set(xlabel="t (s)", ylabel="horizontal speed s (m/s)", title="closed loop at the two checked targets")
    ax.legend(fontsize=8)
    path = out / "fig4_3_runs.png"
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    figs.append(("Theorem 5 against simulation: the horizontal speed of the closed loop at the feasible and "
                 "the infeasible checked target", path))
    return figs


def _loop_figures(result, out: Path, plt) -> list[tuple[str, Path]]:
    tr = result.validation.traces
    p = result.problem
    figs = []
    fig = plt.figure(figsize=(12, 3.8), dpi=110)
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    n = tr.r.shape[1]
    for k in range(n):
        ax.plot(tr.r[:, k].real / 1e3, tr.r[:, k].imag / 1e3, tr.z1[:, k], lw=0.7, color=f"C{k % 10}",
                label=f"vehicle {k + 1}")
    ax.set(xlabel="x (km)", ylabel="y (km)", zlabel="altitude (m)")
    if n > 1:
        ax.legend(fontsize=6, loc="upper left")
    ax2 = fig.add_subplot(1, 3, 2)
    for k in range(n):
        ax2.plot(tr.t, tr.z1[:, k], color=f"C{k % 10}", label=f"vehicle {k + 1}")
    ax2.set(xlabel="t (s)", ylabel="altitude (m)")
    if n > 1:
        ax2.legend(fontsize=6)
    ax3 = fig.add_subplot(1, 3, 3)
    for k in range(n):
        ax3.plot(tr.t, tr.speed[:, k], color=f"C{k % 10}", label=f"vehicle {k + 1}")
    ax3.axhline(p.control.speed, color="k", ls="--", lw=0.8, label="speed target")
    ax3.set(xlabel="t (s)", ylabel="horizontal speed s (m/s)")
    ax3.legend(fontsize=6)
    name = {"parallel": "Fig 4.4", "splay": "Fig 4.6" if tr.estimates else "Fig 4.5"}[p.scenario]
    fig.tight_layout()
    path = out / "trajectories.png"
    fig.savefig(path)
    plt.close(fig)
    figs.append((f"{name}: each vehicle's path in 3-D, its altitude and its horizontal speed against time "
                 "(dashed: the speed target)", path))
    if tr.marginals:
        fig, axes = plt.subplots(1, 4, figsize=(14, 3.2), dpi=110)
        truth = p.flow.truth()
        units = {"r_max": "r_max (m)", "mu": "μ (dimensionless)", "W_ref": "W_ref (m/s)", "h0": "h0 (m)"}
        for ax, name_ in zip(axes, ("r_max", "mu", "W_ref", "h0")):
            mg = np.asarray(tr.marginals[name_])
            mesh = ax.pcolormesh(tr.estimate_t / 60.0, tr.axes[name_], mg.T, shading="auto", cmap="viridis")
            fig.colorbar(mesh, ax=ax, label="posterior density")
            ax.axhline(truth[name_], color="m", label="truth")
            ax.set(xlabel="t (min)", ylabel=units[name_], title=f"marginal of {name_}")
        axes[0].legend(fontsize=7, loc="upper right")
        fig.tight_layout()
        path = out / "fig4_6_marginals.png"
        fig.savefig(path)
        plt.close(fig)
        figs.append(("Fig 4.6(c–f): posterior density of each flow parameter against time (magenta: the truth)", path))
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
