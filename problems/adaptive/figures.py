"""Report figures of the adaptive-sampling study: Figs 5.8/5.10/5.12 for one mission, 5.9/5.11/5.13
for a Monte Carlo.

A mission's figures draw on its record (``result.details``: trajectories, metric maps, the
filter's history); a Monte Carlo's on the statistics of the validation summary (computed from
the missions' records when the validation was not run). Nothing is simulated again.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from trajopt.problems.adaptive.summary import montecarlo_statistics
from trajopt.adaptive.mission import MissionResult

__all__ = ["figures"]

Figure = tuple[str, Path]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(plt: Any, fig: Any, path: Path, caption: str) -> Figure:
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return caption, path


def _trajectories(plt: Any, res: MissionResult, r_max: float, out: Path) -> Figure:
    """Fig 5.8(a): the vehicles' paths and the radius of maximum wind."""
    fig, ax = plt.subplots(figsize=(5, 5), dpi=110)
    for k in range(res.trajectory.shape[1]):
        ax.plot(res.trajectory[:, k].real, res.trajectory[:, k].imag, lw=0.7, label="vehicle paths" if k == 0 else None)
    start = res.trajectory[0]
    ax.plot(start.real, start.imag, "o", mfc="white", mec="k", ms=5, label="start")
    t = np.linspace(0, 2 * np.pi, 200)
    ax.plot(r_max * np.cos(t), r_max * np.sin(t), "k--", lw=0.8, label="r_max (radius of maximum wind)")
    ax.set_aspect("equal")
    ax.set_xlabel("x (length units)")
    ax.set_ylabel("y (length units)")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title("vehicle trajectories", fontsize=9)
    return _save(plt, fig, out / "trajectories.png", "paths of the vehicles over the whole mission (open circles: "
                 "starts) and the true radius of maximum wind")


def _chi_per_iteration(plt: Any, res: MissionResult, centre_distances: np.ndarray, r_max: float, out: Path) -> Figure:
    """Fig 5.8(b): χ* per iteration over the metric map (first radius when the radius is fixed)."""
    maps = res.xi_maps
    k = np.arange(1, res.chi.shape[0] + 1)
    fig, ax = plt.subplots(figsize=(6, 4), dpi=110)
    if maps.shape[2] == 1:
        img = np.log10(np.where(np.isfinite(maps[:, :, 0]), maps[:, :, 0], np.nan))
        mesh = ax.pcolormesh(k, centre_distances / r_max, img.T, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label="log10 ξ (grey: not scored / unobservable)")
        ax.set_facecolor("0.85")
    ax.plot(k, res.chi[:, 0] / r_max, "k-o", ms=4, label="|c0|*/r_max")
    if np.ptp(res.chi[:, 1]) > 0 or maps.shape[2] > 1:
        ax.plot(k, res.chi[:, 1] / r_max, "C1-s", ms=4, label="radius*/r_max")
    ax.axhline(1.0, color="k", ls="--", lw=0.8)
    ax.set_xlabel("iteration")
    ax.set_ylabel("χ* / r_max (dimensionless)")
    ax.legend(fontsize=8)
    return _save(plt, fig, out / "chi_per_iteration.png", "optimal formation χ* per iteration, relative to the true "
                 "r_max, over log10 ξ of the candidates scored at that iteration")


def _marginals(plt: Any, res: MissionResult, truth: np.ndarray, out: Path) -> Figure:
    """Fig 5.8(c)–(e): posterior marginals against time, the truth and the MAP estimate."""
    hist = res.history
    names = res.param_names
    fig, axes = plt.subplots(len(names), 1, figsize=(6, 2.3 * len(names) + 0.1), dpi=110, sharex=True, squeeze=False)
    axes = axes[:, 0]
    units = {"r_max": "length units", "v_max": "speed units", "mu": "dimensionless", "b": "dimensionless"}
    for ax, name, value in zip(axes, names, truth):
        mesh = ax.pcolormesh(hist["time"].values, hist[name].values, np.asarray(hist[f"marginal_{name}"].values).T,
                             shading="nearest", cmap="magma")
        fig.colorbar(mesh, ax=ax, label="posterior mass")
        ax.axhline(value, color="w", lw=1, label="truth")
        ax.plot(hist["time"].values, hist[f"map_{name}"].values, "m--", lw=0.8, label="MAP estimate")
        ax.set_ylabel(f"{name} ({units.get(name, 'model units')})")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time (time units)")
    fig.suptitle("posterior marginals (white: truth, magenta dashed: MAP estimate)", fontsize=9)
    return _save(plt, fig, out / "marginals.png", "posterior marginal of each flow parameter against time, with "
                 "the truth (white) and the MAP estimate (magenta dashed)")


def _mission_figures(result: Any, out: Path) -> list[Figure]:
    plt = _pyplot()
    mission = result.problem.mission()
    res: MissionResult = result.details
    r_max = mission.length_scale
    figs = [_trajectories(plt, res, r_max, out),
            _chi_per_iteration(plt, res, mission.candidates.center_distances, r_max, out),
            _marginals(plt, res, mission.truth.params, out)]
    res.history.to_netcdf(out / "history.nc", engine="h5netcdf")
    return figs


def _montecarlo_chi(plt: Any, stats: dict, out: Path) -> Figure:
    """Figs 5.9/5.11/5.13(a)–(b): mean ± one standard deviation of χ*/r_max per iteration."""
    its = stats["iterations"]
    k = np.array([i["iteration"] for i in its])
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), dpi=110)
    for ax, key, label in zip(axes, ("center_distance_over_r_max", "radius_over_r_max"), ("|c0|*/r_max", "radius*/r_max")):
        m = np.array([i[key]["mean"] for i in its])
        s = np.array([i[key]["std"] for i in its])
        ax.fill_between(k, m - s, m + s, color="0.8", label="± one standard deviation")
        ax.plot(k, m, "C0-o", ms=4, label="mean over missions")
        ax.axhline(1.0, color="k", ls="--", lw=0.8)
        ax.set_xlabel("iteration")
        ax.set_ylabel(f"{label} (dimensionless)")
        ax.legend(fontsize=7)
    fig.suptitle(f"{stats['missions']} missions: mean ± one standard deviation", fontsize=9)
    return _save(plt, fig, out / "montecarlo_chi.png", "mean and spread over the missions of the optimal "
                 "circle-centre distance and radius per iteration, relative to the true r_max")


def _montecarlo_histogram(plt: Any, stats: dict, out: Path) -> Figure:
    """Fig 5.13(c): histogram of χ* over all iterations and missions."""
    h = stats["histogram"]
    fig, ax = plt.subplots(figsize=(5, 4), dpi=110)
    mesh = ax.pcolormesh(h["center_distance_over_r_max_edges"], h["radius_over_r_max_edges"],
                         np.asarray(h["counts"]).T, cmap="Blues")
    fig.colorbar(mesh, ax=ax, label="number of iterations")
    ax.set_xlabel("|c0|*/r_max (dimensionless)")
    ax.set_ylabel("radius*/r_max (dimensionless)")
    ax.set_title("histogram of χ* over all iterations and missions", fontsize=9)
    return _save(plt, fig, out / "montecarlo_histogram.png", "how often each optimal formation was chosen, "
                 "counted over all iterations of all missions")


def _montecarlo_figures(result: Any, out: Path) -> list[Figure]:
    plt = _pyplot()
    v = result.validation
    stats = v.summary if v is not None else montecarlo_statistics(result.problem.mission(), result.details)
    return [_montecarlo_chi(plt, stats, out), _montecarlo_histogram(plt, stats, out)]


def figures(result: Any, out: Path) -> list[Figure]:
    """Draw the study's figures into ``out``; returns ``[(caption, path), ...]``."""
    out = Path(out)
    if isinstance(result.details, MissionResult):
        return _mission_figures(result, out)
    return _montecarlo_figures(result, out)
