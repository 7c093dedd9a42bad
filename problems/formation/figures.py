"""Report figures of the formation-selection study: the map with the pattern-subset boundaries
(Fig 5.6) and the closed loop of the chosen formation, drawn from the validation's traces."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["figures"]


def _direction_arrows(ax, z: np.ndarray, color: str, n: int = 4) -> None:
    """Arrows along the path ``z`` (complex positions) at ``n`` evenly spaced samples, pointing the way it is travelled."""
    if z.size < 3:
        return
    for i in np.linspace(z.size // (n + 1), z.size - 2, n).astype(int):
        a, b = z[i], z[i + 1]
        if a != b:
            ax.annotate("", xy=(b.real, b.imag), xytext=(a.real, a.imag),
                        arrowprops={"arrowstyle": "-|>", "color": color, "lw": 1.2, "mutation_scale": 14})


def figures(result, out: Path) -> list[tuple[str, Path]]:
    """Draw the study's figures into ``out``; returns ``[(caption, path), ...]``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trajopt.plotting.figures import plot_map

    out = Path(out)
    figs: list[tuple[str, Path]] = []
    p = result.problem
    speed_radius = getattr(p.flow.build(), "max_speed_radius", None)  # Rankine's and Holland's r_max
    r_max = float(speed_radius()) if speed_radius is not None else None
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
            figs.append((f"log10 of the objective ({p.objective_metric}) over circle-centre distance and radius; dashed: "
                         "the pattern-subset boundaries radius = |r_max ± |c0||", path))
    trace = getattr(result.validation, "traces", None)
    if trace is not None:
        fig, ax = plt.subplots(figsize=(5.4, 5.4), dpi=110)
        r = trace.positions
        for k in range(r.shape[2]):
            z = r[:, 0, k]
            line, = ax.plot(z.real, z.imag, lw=1, label=f"vehicle {k + 1}" if r.shape[2] > 1 else "vehicle path")
            _direction_arrows(ax, z, line.get_color())
        starts = r[0, 0, :]
        ax.plot(starts.real, starts.imag, "o", mfc="white", mec="k", ms=6, label="start")
        if r_max is not None:
            t = np.linspace(0, 2 * np.pi, 300)
            ax.plot(r_max * np.cos(t), r_max * np.sin(t), "k--", lw=0.8, label="r_max (radius of maximum wind)")
        ax.plot(0, 0, "k+", ms=9, label="vortex centre")
        ax.legend(fontsize=7, loc="upper right")
        ax.set_aspect("equal")
        ax.set_xlabel("x (length units)")
        ax.set_ylabel("y (length units)")
        ax.set_title(f"best formation: |c0| = {result.x['center_distance']:g}, radius = {result.x['radius']:g}"
                     " (arrows: direction of travel)", fontsize=9)
        fig.tight_layout()
        fig.savefig(out / "trajectory.png")
        plt.close(fig)
        figs.append(("closed-loop path of each vehicle in the best formation (open circle: start; arrows: direction of "
                     "travel), with the vortex centre and its radius of maximum wind", out / "trajectory.png"))
    return figs
