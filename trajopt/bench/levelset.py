"""Benchmark entry ``levelset``: cost map plus fast marching on an 801 × 801 grid, and one
feedback evaluation of (2.8)/(6.15), against a per-call ``RegularGridInterpolator`` baseline."""

from __future__ import annotations

from trajopt.bench import benchmark
from trajopt.levelset.bench import levelset_timings


@benchmark("levelset")
def levelset() -> dict:
    """``seconds`` (cost map + cost-to-go), ``fmm_seconds`` (scikit-fmm alone),
    ``feedback_seconds`` (one interpolated-gradient command) and its baseline."""
    out = levelset_timings()
    out["ratio"] = out["feedback_baseline_seconds"] / out["feedback_seconds"]
    return out
