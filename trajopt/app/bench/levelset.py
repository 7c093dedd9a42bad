"""Benchmark entry ``levelset``: cost map plus fast marching on an 801 × 801 grid, and one
feedback evaluation of (2.8)/(6.15), against a per-call ``RegularGridInterpolator`` baseline; for
contrast, the receding-horizon law's warm horizon solve on the Fig 6.4 set-up in the same run
(the ``rhc_solve`` entry's function, :func:`trajopt.app.bench.wake.rhc_solve`)."""

from __future__ import annotations

from trajopt.app.bench import benchmark
from trajopt.app.bench.wake import rhc_solve
from trajopt.levelset.bench import levelset_timings


@benchmark("levelset")
def levelset() -> dict:
    """``seconds`` (cost map + cost-to-go), ``fmm_seconds`` (scikit-fmm alone),
    ``feedback_seconds`` (one interpolated-gradient command) and its baseline;
    ``rhc_warm_solve_seconds`` (median warm solve of the Fig 6.4 horizon NLP, one per planning
    cycle) and ``rhc_over_feedback`` (how many feedback evaluations one warm solve costs)."""
    out = levelset_timings()
    out["ratio"] = out["feedback_baseline_seconds"] / out["feedback_seconds"]
    rhc = rhc_solve()
    out["rhc_warm_solve_seconds"] = rhc["warm_median_seconds"]
    out["rhc_warm_iterations_median"] = rhc["warm_iterations_median"]
    out["rhc_over_feedback"] = rhc["warm_median_seconds"] / out["feedback_seconds"]
    return out
