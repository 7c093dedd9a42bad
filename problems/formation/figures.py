"""Report figures of the formation-selection study: the map with the pattern-subset boundaries
(Fig 5.6) and the closed loop of the chosen formation, drawn from the validation's traces."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["figures"]


def figures(result, out: Path) -> list[tuple[str, Path]]:
    """Draw the study's figures into ``out``; returns ``[(caption, path), ...]``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trajopt.plotting.figures import plot_map

    out = Path(out)
    figs: list[tuple[str, Path]] = []
    p = result.problem
    r_max = p.flow.r_max if p.flow.model == "rankine" else None
    ds = result.map
    if ds is not None and r_max is not None and all(ds.sizes.get(k, 1) > 1 for k in ("center_distance", "radius")):
        def overlay(ax, dims):
            d = np.linspace(0, float(ds.center_distance.max()), 200)
            for line in (r_max - d, d + r_max, d - r_max):
                ax.plot(d, line, "w--", lw=0.8)
            ax.set_ylim(float(ds.radius.min()), float(ds.radius.max()))
            ax.text(0.02, 0.02, "dashed: pattern-subset boundaries", color="w", transform=ax.transAxes, fontsize=7)
        path = plot_map(ds, p.objective_metric, out / "map_with_subsets.png", best=result.x,
                        title="pattern subsets: inside / crossing / enclosing / outside r_max", overlays=overlay)
        if path is not None:
            figs.append(("map with pattern-subset boundaries", path))
    trace = getattr(result.validation, "traces", None)
    if trace is not None:
        fig, ax = plt.subplots(figsize=(5, 5), dpi=110)
        r = trace.positions
        for k in range(r.shape[2]):
            ax.plot(r[:, 0, k].real, r[:, 0, k].imag, lw=1)
        if r_max is not None:
            t = np.linspace(0, 2 * np.pi, 300)
            ax.plot(r_max * np.cos(t), r_max * np.sin(t), "k--", lw=0.8, label="r_max")
            ax.legend(fontsize=8)
        ax.plot(0, 0, "k+")
        ax.set_aspect("equal")
        ax.set_title(f"best formation: |c0| = {result.x['center_distance']:g}, radius = {result.x['radius']:g}",
                     fontsize=9)
        fig.tight_layout()
        fig.savefig(out / "trajectory.png")
        plt.close(fig)
        figs.append(("closed-loop trajectory of the best formation", out / "trajectory.png"))
    return figs
