"""Benchmark ``user_flow_map``: a flow the Rankine kernels do not know, through the any-flow kernel.

The Fig 5.6 map (81 × 40 candidates, T = 150, dt = 0.1) of the Holland (1980) profile (R = 30,
V = 0.6, B = 1.5) by :mod:`trajopt.kernels.any_flow` (compiled once per flow class: the compile
time is reported apart, ``compile_seconds``), against the Rankine vortex's map by the default
``"fused"`` lane kernel in the same run (``rankine_seconds``; ``over_rankine`` = Holland / Rankine,
goal at most 10), and the numpy engine on a stratified 8 × 4 sub-grid of the Holland map,
extrapolated to all 3240 candidates: the baseline (``ratio`` = baseline / seconds). Best of 3 interleaved calls.
``max_rel_xi_vs_numpy``: the largest relative difference in ξ between the compiled and the numpy
engine on that sub-grid (both integrate the same closed loop; the kernel carries the heading as
a unit vector, the numpy model as an angle).
"""

from __future__ import annotations

import time

import numpy as np

from trajopt.app.bench import benchmark
from trajopt.app.bench.core import load_average

HORIZON = 150.0
DT = 0.1


def _problem(model: str):
    from trajopt.problems import load_problem

    if model == "holland":
        return load_problem("holland_circle_map", overrides=[
            "decision.center_distance={start=0.0, stop=80.0, num=81}", "decision.radius={start=1.0, stop=40.0, num=40}",
            'simulation.engine="fused"'])
    return load_problem("rankine_circle_map")


@benchmark("user_flow_map")
def user_flow_map() -> dict:
    from trajopt.observability.gramian import unobservability_index

    holland, rankine = _problem("holland"), _problem("rankine")
    d, a = np.meshgrid(np.linspace(0.0, 80.0, 81), np.linspace(1.0, 40.0, 40), indexing="ij")
    d, a = d.ravel(), a.ravel()
    load_before = load_average()
    start = time.perf_counter()
    holland.gramians(d[:1], a[:1], engine="fused")  # compiles the any-flow kernel for the class
    compile_seconds = time.perf_counter() - start
    rankine.gramians(d[:1], a[:1], engine="fused")  # loads the Rankine kernel from the cache
    times: dict[str, list[float]] = {"holland": [], "rankine": []}
    for _ in range(3):
        for name, p in (("holland", holland), ("rankine", rankine)):
            t0 = time.perf_counter()
            p.gramians(d, a, engine="fused")
            times[name].append(time.perf_counter() - t0)
    sub = np.ix_(np.linspace(0, 80, 8).round().astype(int), np.linspace(0, 39, 4).round().astype(int))
    ds, as_ = d.reshape(81, 40)[sub].ravel(), a.reshape(81, 40)[sub].ravel()
    t0 = time.perf_counter()
    wn, sn = holland.gramians(ds, as_, engine="numpy")
    numpy_sub = time.perf_counter() - t0
    wf, sf = holland.gramians(ds, as_, engine="fused")
    ok = (sn == 0) & (sf == 0) & np.isfinite(unobservability_index(wn))
    rel = np.abs(unobservability_index(wf)[ok] / unobservability_index(wn)[ok] - 1.0)
    seconds, rankine_seconds = min(times["holland"]), min(times["rankine"])
    numpy_seconds = numpy_sub * d.size / ds.size
    return {
        "seconds": seconds, "baseline": "numpy engine, 32 candidates of a stratified 8 x 4 sub-grid, extrapolated to 3240",
        "baseline_seconds": numpy_seconds, "ratio": numpy_seconds / seconds,
        "rankine_seconds": rankine_seconds, "over_rankine": seconds / rankine_seconds, "goal_over_rankine": 10.0,
        "compile_seconds": compile_seconds, "numpy_measured_candidates": int(ds.size),
        "max_rel_xi_vs_numpy": float(rel.max()) if rel.size else None, "compared_candidates": int(ok.sum()),
        "candidates": int(d.size), "horizon": HORIZON, "dt": DT,
        "what": "Holland (1980) Fig 5.6 map by the any-flow kernel against the Rankine map by the fused lane kernel",
        "load_average_1min": [load_before, load_average()],
    }
