"""Report figures of a lateral-line closed-loop scenario (Figs 7.9–7.10), drawn from the validation traces."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["figures"]


def figures(result, out_dir: Path) -> list[tuple[str, Path]]:
    """The nominal run's marginal posteriors over time (Fig 7.9c,d / 7.10c,d) and every run's error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    p = result.problem
    tr = result.validation.traces["nominal"]
    grid = result.details["setup"].grid
    out = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    truth = {p.q_axis: tr.q, p.aux_axis: np.full(tr.t.size, p.truth_values()[p.aux_axis])}
    for ax, name in zip(axes, (p.q_axis, p.aux_axis)):
        vals = grid.axes[grid.axis_index(name)]
        ax.pcolormesh(tr.t, vals, tr.marginals[name].T, shading="auto", cmap="viridis")
        ax.plot(tr.t, truth[name], "w-", lw=1.5, label="truth")
        ax.plot(tr.t, tr.estimate[name], "m--", lw=1.0, label="estimate (mode)")
        if name == p.q_axis:
            ax.axhline(p.loop.target, color="w", ls=":", lw=1.0, label="set point")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(name)
        ax.legend(loc="upper right", fontsize=7)
    path = out_dir / "marginals.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    out.append((f"{p.scenario}: marginal posteriors of the nominal run over time, truth (white) and mode (magenta)", path))
    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    for t in result.validation.traces["all"]:
        ax.plot(t.t, t.q - p.loop.target, lw=0.7)
    zeta = max(result.validation.summary["zeta"])
    ax.axhline(zeta, color="k", ls="--", lw=0.8, label=f"worst ζ = {zeta:.2g}")
    ax.axhline(-zeta, color="k", ls="--", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"{p.q_axis} − target")
    ax.legend(fontsize=7)
    path = out_dir / "runs.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    out.append((f"{p.scenario}: error of every run (nominal and seeded) against the worst filter error ζ", path))
    return out
