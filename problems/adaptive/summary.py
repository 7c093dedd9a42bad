"""Tables and statistics of adaptive missions (Figs 5.8–5.13), from the missions' records.

Nothing here simulates: every function reads a :class:`~trajopt.adaptive.mission.MissionResult` or
the :class:`~trajopt.adaptive.mission.MissionSummary` list of a Monte Carlo, and the built
:class:`~trajopt.adaptive.mission.Mission` for the truth, the grid and the horizon.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from trajopt.adaptive.mission import Mission, MissionSummary

__all__ = ["settling_iteration", "cell_sizes", "estimate_error_cells", "iteration_table", "montecarlo_statistics",
           "normalised_formations"]


def settling_iteration(ratio: Sequence[float], band: float = 0.1) -> int | None:
    """First iteration (1-based) from which ``ratio`` stays within ``band`` of its final value.

    Parameters
    ----------
    ratio : sequence of float, shape (I,)
        E.g. ``|c0|*/r_max`` per iteration.
    band : float
        Half-width of the band, in the units of ``ratio``.

    Returns
    -------
    int or None
        None for an empty sequence.
    """
    ratio = np.asarray(ratio, dtype=float)
    if ratio.size == 0:
        return None
    outside = np.nonzero(np.abs(ratio - ratio[-1]) > band)[0]
    return int(outside[-1]) + 2 if outside.size else 1


def cell_sizes(mission: Mission) -> dict[str, float]:
    """Node spacing of the filter grid per parameter (the resolution of the MAP estimate)."""
    return {p: float(np.diff(a).mean()) for p, a in zip(mission.param_names, mission.estimator.grid.axes)}



def estimate_error_cells(mission: Mission, estimate: Sequence[float]) -> dict[str, float]:
    """``|Ω̂ − Ω| / cell`` per parameter: the estimate's error in grid cells."""
    cells = cell_sizes(mission)
    return {p: abs(float(v) - float(t)) / cells[p] for p, v, t in zip(mission.param_names, estimate, mission.truth.params)}


def normalised_formations(mission: Mission, chi: np.ndarray) -> np.ndarray:
    """``χ* / r_max`` of the true flow (:attr:`~trajopt.adaptive.mission.Mission.length_scale`), shape of ``chi``."""
    return np.asarray(chi, dtype=float) / mission.length_scale


def iteration_table(mission: Mission, run: MissionSummary) -> list[dict]:
    """One row per optimisation of a mission: the formation, its metric, feasibility, estimate."""
    ratio = normalised_formations(mission, run.chi)
    rows = []
    for i, (d, a) in enumerate(run.chi):
        rows.append({"iteration": i + 1, "t": i * mission.scoring.horizon, "center_distance": float(d), "radius": float(a),
                     "center_distance_over_r_max": float(ratio[i, 0]), "radius_over_r_max": float(ratio[i, 1]),
                     "objective": float(run.xi[i]),
                     "feasible_under_estimate": bool(run.feasible_estimated[i]),
                     "feasible_under_truth": bool(run.feasible_true[i]),
                     "estimate": dict(zip(mission.param_names, map(float, run.estimates[i])))})
    return rows


def _mean_std(values: np.ndarray) -> dict[str, float]:
    return {"mean": float(values.mean()), "std": float(values.std())}


def montecarlo_statistics(mission: Mission, runs: Sequence[MissionSummary], *, within: float = 2.0,
                          bins: tuple[int, int] = (20, 10)) -> dict:
    """Statistics of a Monte Carlo over its missions (Figs 5.9, 5.11, 5.13).

    Returns
    -------
    dict (JSON-ready)
        ``iterations``: per iteration the mean and standard deviation over missions of
        ``|c0|*/r_max`` and ``radius*/r_max`` and the fraction infeasible under the truth;
        ``infeasible_under_truth_fraction`` over all iterations and missions;
        ``estimate_error_cells``: per parameter the RMS and the largest final error in grid
        cells, and the fraction of missions whose final estimate is within ``within`` cells on
        every parameter; ``histogram`` of ``χ*/r_max`` over all iterations and missions;
        ``mission_seconds``.
    """
    chi = normalised_formations(mission, np.stack([r.chi for r in runs]))  # (missions, I, 2)
    feasible = np.stack([r.feasible_true for r in runs])                     # (missions, I)
    errors = np.array([list(estimate_error_cells(mission, r.estimates[-1]).values()) for r in runs])
    counts, d_edges, a_edges = np.histogram2d(chi[:, :, 0].ravel(), chi[:, :, 1].ravel(), bins=bins)
    seconds = np.array([r.seconds for r in runs])
    return {
        "missions": len(runs),
        "iterations": [{"iteration": i + 1, "center_distance_over_r_max": _mean_std(chi[:, i, 0]),
                        "radius_over_r_max": _mean_std(chi[:, i, 1]),
                        "infeasible_under_truth_fraction": float(1 - feasible[:, i].mean())}
                       for i in range(chi.shape[1])],
        "infeasible_under_truth_fraction": float(1 - feasible.mean()),
        "estimate_error_cells": {
            **{p: {"rms": float(np.sqrt(np.mean(errors[:, k] ** 2))), "max": float(errors[:, k].max())}
               for k, p in enumerate(mission.param_names)},
            "within": within, "within_fraction": float(np.mean(errors.max(axis=1) <= within)),
        },
        "histogram": {"counts": counts.astype(int).tolist(), "center_distance_over_r_max_edges": d_edges.tolist(),
                      "radius_over_r_max_edges": a_edges.tolist()},
        "mission_seconds": {"mean": float(seconds.mean()), "max": float(seconds.max())},
    }
