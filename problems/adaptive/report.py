"""Validation summary and figures of the adaptive-sampling study (Figs 5.8–5.13)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["validate", "figures", "settling_iteration"]


def settling_iteration(ratio: np.ndarray, band: float = 0.1) -> int | None:
    """First iteration (1-based) from which χ*/r_max stays within ``band`` of its final value."""
    ratio = np.asarray(ratio, dtype=float)
    inside = np.abs(ratio - ratio[-1]) <= band
    for i in range(ratio.size):
        if inside[i:].all():
            return i + 1
    return None


def validate(result):
    """The mission is itself the closed loop with the estimator; summarise how it ended."""
    extra = dict(result.extra)
    if "montecarlo" in extra:
        it = extra["iterations"]
        extra["closed_loop"] = {
            "final_mean_center_distance_over_r_max": it[-1]["center_distance_over_r_max"]["mean"],
            "final_std_center_distance_over_r_max": it[-1]["center_distance_over_r_max"]["std"],
            "infeasible_under_truth_fraction": extra["montecarlo"]["infeasible_under_truth_fraction"],
        }
    else:
        ratio = np.array([i["center_distance_over_r_max"] for i in extra["iterations"]])
        extra["closed_loop"] = {
            "settled_from_iteration": settling_iteration(ratio),
            "final_center_distance_over_r_max": float(ratio[-1]),
            "max_estimate_error_cells": float(max(extra["estimate_error_cells"].values())),
            "iterations_infeasible_under_truth": int(sum(not i["feasible_under_truth"] for i in extra["iterations"])),
        }
    return dataclasses.replace(result, extra=extra)


def _mission_figures(result, out: Path) -> list[tuple[str, Path]]:
    res = result.details
    p = result.problem
    r_max = p.flow.r_max
    figs = []
    # (a) trajectories
    fig, ax = plt.subplots(figsize=(5, 5), dpi=110)
    for k in range(res.trajectory.shape[1]):
        ax.plot(res.trajectory[:, k].real, res.trajectory[:, k].imag, lw=0.7)
    t = np.linspace(0, 2 * np.pi, 200)
    ax.plot(r_max * np.cos(t), r_max * np.sin(t), "k--", lw=0.8, label="r_max")
    ax.set_aspect("equal")
    ax.legend(fontsize=8)
    ax.set_title("vehicle trajectories", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "trajectories.png")
    plt.close(fig)
    figs.append(("vehicle trajectories", out / "trajectories.png"))
    # (b) chi* per iteration over the xi map (first radius when the radius is fixed)
    maps = np.stack(res.xi_maps)
    d = p.settings().center_distances / r_max
    fig, ax = plt.subplots(figsize=(6, 4), dpi=110)
    if maps.shape[2] == 1:
        img = np.log10(np.where(np.isfinite(maps[:, :, 0]), maps[:, :, 0], np.nan))
        mesh = ax.pcolormesh(np.arange(1, maps.shape[0] + 1), d, img.T, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label="log10 ξ (grey: not scored / unobservable)")
        ax.set_facecolor("0.85")
    ax.plot(np.arange(1, res.chi.shape[0] + 1), res.chi[:, 0] / r_max, "k-o", ms=4, label="|c0|*/r_max")
    if np.ptp(res.chi[:, 1]) > 0 or maps.shape[2] > 1:
        ax.plot(np.arange(1, res.chi.shape[0] + 1), res.chi[:, 1] / r_max, "C1-s", ms=4, label="radius*/r_max")
    ax.axhline(1.0, color="k", ls="--", lw=0.8)
    ax.set_xlabel("iteration")
    ax.set_ylabel("χ* / r_max")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "chi_per_iteration.png")
    plt.close(fig)
    figs.append(("optimal formation per iteration", out / "chi_per_iteration.png"))
    # (c)-(e) posterior marginals against time
    hist = res.history
    fig, axes = plt.subplots(3, 1, figsize=(6, 7), dpi=110, sharex=True)
    for ax, name, truth in zip(axes, ("r_max", "v_max", "mu"), p.settings().truth):
        var = hist[f"marginal_{name}"]
        ax.pcolormesh(hist["time"].values, hist[name].values, np.asarray(var.values).T, shading="nearest", cmap="magma")
        ax.axhline(truth, color="w", lw=1)
        ax.plot(hist["time"].values, hist[f"map_{name}"].values, "m--", lw=0.8)
        ax.set_ylabel(name)
    axes[-1].set_xlabel("time")
    fig.suptitle("posterior marginals (white: truth, magenta dashed: MAP estimate)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "marginals.png")
    plt.close(fig)
    figs.append(("posterior marginals against time", out / "marginals.png"))
    hist.to_netcdf(out / "history.nc", engine="h5netcdf")
    return figs


def _montecarlo_figures(result, out: Path) -> list[tuple[str, Path]]:
    it = result.extra["iterations"]
    k = np.array([i["iteration"] for i in it])
    figs = []
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), dpi=110)
    for ax, key, label in zip(axes, ("center_distance_over_r_max", "radius_over_r_max"), ("|c0|*/r_max", "radius*/r_max")):
        m = np.array([i[key]["mean"] for i in it])
        s = np.array([i[key]["std"] for i in it])
        ax.fill_between(k, m - s, m + s, color="0.8")
        ax.plot(k, m, "C0-o", ms=4)
        ax.axhline(1.0, color="k", ls="--", lw=0.8)
        ax.set_xlabel("iteration")
        ax.set_ylabel(label)
    fig.suptitle(f"{result.extra['montecarlo']['missions']} missions: mean ± one standard deviation", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "montecarlo_chi.png")
    plt.close(fig)
    figs.append(("mean optimal formation per iteration", out / "montecarlo_chi.png"))
    h = result.extra["montecarlo"]["histogram"]
    fig, ax = plt.subplots(figsize=(5, 4), dpi=110)
    mesh = ax.pcolormesh(h["center_distance_over_r_max_edges"], h["radius_over_r_max_edges"],
                         np.asarray(h["counts"]).T, cmap="Blues")
    fig.colorbar(mesh, ax=ax, label="iterations")
    ax.set_xlabel("|c0|*/r_max")
    ax.set_ylabel("radius*/r_max")
    ax.set_title("histogram of χ* over all iterations and missions", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "montecarlo_histogram.png")
    plt.close(fig)
    figs.append(("histogram of optimal formations", out / "montecarlo_histogram.png"))
    return figs


def figures(result, out: Path) -> list[tuple[str, Path]]:
    """Figures like 5.8/5.10/5.12 for one mission, 5.9/5.11/5.13 for a Monte Carlo."""
    out = Path(out)
    if "montecarlo" in result.extra:
        return _montecarlo_figures(result, out)
    return _mission_figures(result, out)
