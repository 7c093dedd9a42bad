"""Report figures of the wake observability study: a Fig 6.2-like map of log10 ξ and the
condition number, and the least observable state, drawn from the solved map and the
validation's ring samples."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trajopt.flows.lifting_line import STATE_NAMES

__all__ = ["figures"]


def _log10(values: np.ndarray) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.isfinite(v) & (v > 0), np.log10(np.where(v > 0, v, 1.0)), np.nan)


def figures(result, out: Path) -> list[tuple[str, Path]]:
    """Draw the study's figures into ``out``; returns ``[(caption, path), ...]``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    out = Path(out)
    ds = result.map
    if ds is None or ds.sizes.get("y_L", 1) < 2 or ds.sizes.get("z_L", 1) < 2:
        return []
    y, z = ds.y_L.values, ds.z_L.values
    gamma = result.problem.observability.gamma_l
    figs: list[tuple[str, Path]] = []

    fig, axes = plt.subplots(1, 2, figsize=(11, 5.0), dpi=110)
    for ax, name, label, bar in ((axes[0], "unobservability_index", "(a) log10 unobservability index",
                                  "log10 ξ (dimensionless)"),
                                 (axes[1], "condition_number", "(b) log10 condition number",
                                  "log10 condition number (dimensionless)")):
        mesh = ax.pcolormesh(y, z, _log10(ds[name].values).T, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=bar, shrink=0.8)
        ax.plot([-0.5, 0.5], [0, 0], "w-", lw=3, label="follower wing")
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("y_L, leader's lateral offset (wingspans)")
        ax.set_ylabel("z_L, leader's vertical offset (wingspans)")
        ax.set_aspect("equal")
    axes[0].legend(fontsize=7, loc="upper right")
    fig.suptitle(f"Fig 6.2: observability of the leader's wake, Gamma_L = {gamma:g}", fontsize=11)
    fig.tight_layout()
    path = out / "fig6_2_observability.png"
    fig.savefig(path)
    plt.close(fig)
    figs.append(("Fig 6.2: (a) log10 of the unobservability index ξ and (b) log10 of the Gramian's condition "
                 "number, over the leader's position relative to the follower (white bar: the follower's wing)", path))

    fig, ax = plt.subplots(figsize=(5.6, 4.8), dpi=110)
    cmap = ListedColormap(["#1b9e77", "#d95f02", "#7570b3"])
    mesh = ax.pcolormesh(y, z, np.asarray(ds.least_observable_state.values, dtype=float).T, shading="nearest",
                         cmap=cmap, vmin=-0.5, vmax=2.5)
    bar = fig.colorbar(mesh, ax=ax, ticks=[0, 1, 2], label="least observable state")
    bar.ax.set_yticklabels(list(STATE_NAMES))
    summary = getattr(result.validation, "summary", {}) or {}
    shares = summary.get("least_observable_fractions")
    title = "least observable state"
    if shares:
        title += " (" + ", ".join(f"{k} {100 * v:.0f}%" for k, v in shares.items()) + ")"
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("y_L, leader's lateral offset (wingspans)")
    ax.set_ylabel("z_L, leader's vertical offset (wingspans)")
    ax.set_aspect("equal")
    fig.tight_layout()
    path = out / "least_observable_state.png"
    fig.savefig(path)
    plt.close(fig)
    figs.append(("the least observable state at each leader position: the largest component of the Gramian's "
                 "eigenvector of its smallest eigenvalue", path))

    trace = getattr(result.validation, "traces", None)
    if trace is not None:
        fig, ax = plt.subplots(figsize=(6.0, 3.4), dpi=110)
        ax.plot(np.degrees(trace.ring_angles), trace.ring_log10_xi, lw=1, label="|r| = 2 wingspans")
        ax.axhline(float(np.median(trace.disc_log10_xi)), color="C3", ls="--", label="median, |r| <= 0.1")
        ax.set_xlabel("polar angle of the leader (deg)")
        ax.set_ylabel("log10 ξ (dimensionless)")
        ax.legend(fontsize=8)
        ax.set_title("growth of xi with distance (validation samples)", fontsize=9)
        fig.tight_layout()
        path = out / "xi_growth.png"
        fig.savefig(path)
        plt.close(fig)
        figs.append(("log10 ξ against the leader's polar angle on the ring 2 wingspans from the follower, against "
                     "its median on the disc within 0.1 wingspans (dashed)", path))
    return figs
