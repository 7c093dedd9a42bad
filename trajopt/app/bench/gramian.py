"""Benchmark ``rankine_map``: the Fig 5.4/5.6 observability map (81 × 40 candidates, T = 150).

Times the map by the split-step lane kernel (:func:`trajopt.kernels.planar_circle_split.
circle_gramians_split`: RK4 steps split at the r_max kink of (3.34) and the saturations of
(3.62)/(3.77), the time quadrature of (2.15) corrected at the horizon's ends and at every r_max
crossing, per-candidate steps of at most ``TURN_STEP · radius``) at a largest step of 0.5, all
candidates in one call, after a warm-up call that compiles it or loads it from the cache; best of
3 calls, interleaved with the kernels it replaces at the shipped dt = 0.1 — the same split kernel
with the plain trapezoidal rule and one step for all, the unsplit lane kernel (the ``"fused"``
engine) and the per-candidate reference kernel (``"fused_reference"``) — so all see the same
machine load. The baseline is a plain per-candidate ``scipy.integrate.solve_ivp`` loop on 32
candidates spread over the grid (a stratified 8 × 4 sub-grid of centre distances and radii:
unobservable candidates inside r_max as well as observable ones), extrapolated to the whole map.
The error is the largest difference in log10 ξ over every observable candidate of the map against
a step-refined (dt = 0.025) split-step map with the corrected quadrature; every timed kernel's
error against it, and the new map's against an unsplit dt = 0.025 map (a reference with its own
kink error of up to ~0.005), are reported beside it.
"""

from __future__ import annotations

import os
import time

import numpy as np
from scipy.integrate import solve_ivp

from trajopt.app.bench import benchmark
from trajopt.control import CircleFormation
from trajopt.flows import RankineVortex
from trajopt.observability.formations import formation_gramians, start_on_circle
from trajopt.observability.gramian import empirical_observability_gramian, unobservability_index
from trajopt.kernels.planar_circle_split import TURN_STEP, candidate_steps, circle_gramians_split
from trajopt.vehicles import PlanarParticles

HORIZON = 150.0
#: the shipped step of the Fig 5.6 problem file
DT = 0.1
#: the split kernel's largest step (per-candidate steps of at most TURN_STEP · radius below it)
DT_SPLIT = 0.5
REFERENCE_DT = 0.025


def _candidates(flow):
    d, a = np.meshgrid(np.linspace(0, 80, 81), np.linspace(1, 40, 40), indexing="ij")
    d, a = d.ravel(), a.ravel()
    r0, h0, _ = start_on_circle(flow, 1j * d, a, 1)
    return d, a, r0, h0


def _map(flow, d, a, r0, h0, dt, engine="fused"):
    """The map's Gramians by ``engine``: a :func:`formation_gramians` engine, ``"split"`` (the split
    kernel with its defaults: corrected quadrature, per-candidate steps) or ``"split_plain"`` (the
    same kernel with the trapezoidal rule and one step ``dt`` for every candidate)."""
    th = flow.params
    if engine in ("split", "split_plain"):
        b = np.size(d)
        kw = {} if engine == "split" else {"quadrature": "trapezoid", "turn_step": None}
        return circle_gramians_split("rankine", np.broadcast_to(th, (b, 3)), np.broadcast_to(0.2 * th, (b, 3)), r0,
                                     h0, a, distance=d, dt=dt, nsteps=round(HORIZON / dt), **kw)
    return formation_gramians(flow, th, 0.2 * th, r0, h0, a, distance=d, horizon=HORIZON, dt=dt, engine=engine)


def _solve_ivp_candidate(flow, d, a, r0, h0):
    """Reference implementation: one candidate, 2G solve_ivp runs, outputs stored, then (2.15)."""
    t = np.linspace(0, HORIZON, round(HORIZON / DT) + 1)

    def observe(thetas):
        outs = []
        for th in thetas:
            model = PlanarParticles(flow, CircleFormation(radius=a, distance=d), theta_true=th)

            def f(_t, y):
                dr, dth = model.rhs(_t, (np.array([[y[0] + 1j * y[1]]]), np.array([[y[2]]])))
                return [dr[0, 0].real, dr[0, 0].imag, dth[0, 0]]

            sol = solve_ivp(f, (0, HORIZON), [r0.real, r0.imag, h0], t_eval=t, rtol=1e-6, atol=1e-9)
            z = sol.y[0] + 1j * sol.y[1]
            outs.append(flow.velocity(z, th)[:, None])
        return np.array(outs)

    return empirical_observability_gramian(observe, flow.params, 0.2 * flow.params, t)


def _spread(nd: int, na: int, per_d: int, per_a: int) -> np.ndarray:
    """Flat indices of a stratified ``per_d × per_a`` sub-grid of the ``nd × na`` candidate grid."""
    di = np.round(np.linspace(0, nd - 1, per_d)).astype(int)
    ai = np.round(np.linspace(0, na - 1, per_a)).astype(int)
    return (di[:, None] * na + ai[None, :]).ravel()


def _log10_error(xi, xi_ref, mask):
    e = np.abs(np.log10(xi[mask]) - np.log10(xi_ref[mask]))
    return float(e.max()), float(np.percentile(e, 99))


@benchmark("rankine_map")
def rankine_map(baseline_grid: tuple[int, int] = (8, 4), repeat: int = 3) -> dict:
    flow = RankineVortex(30.0, 0.6, 0.8)
    d, a, r0, h0 = _candidates(flow)
    load_before = os.getloadavg()
    runs = {"split": ("split", DT_SPLIT), "split_plain": ("split_plain", DT), "fused": ("fused", DT),
            "fused_reference": ("fused_reference", DT)}
    for engine, dt in runs.values():  # compile (or load from the cache) outside the timing
        _map(flow, d[:4], a[:4], r0[:4], h0[:4], dt, engine=engine)
    wall = dict.fromkeys(runs, float("inf"))
    cpu = dict.fromkeys(runs, float("inf"))
    out = {}
    for _ in range(repeat):  # interleaved, best of ``repeat``: the kernels see the same machine load
        for name, (engine, dt) in runs.items():
            t0, c0 = time.perf_counter(), time.process_time()
            out[name] = _map(flow, d, a, r0, h0, dt, engine=engine)
            wall[name] = min(wall[name], time.perf_counter() - t0)
            cpu[name] = min(cpu[name], time.process_time() - c0)
    load_after = os.getloadavg()
    xi = {e: unobservability_index(w) for e, (w, _s) in out.items()}
    status = out["split"][1]
    observable = np.isfinite(xi["split"]) & (status == 0)
    w_ref, status_ref = _map(flow, d, a, r0, h0, REFERENCE_DT, engine="split")
    w_ref_unsplit, status_ref_unsplit = _map(flow, d, a, r0, h0, REFERENCE_DT)
    xi_ref, xi_ref_unsplit = unobservability_index(w_ref), unobservability_index(w_ref_unsplit)
    both = (observable & np.isfinite(xi_ref) & (status_ref == 0) & np.isfinite(xi_ref_unsplit)
            & (status_ref_unsplit == 0))
    err = {e: _log10_error(xi[e], xi_ref, both) for e in runs}
    err_vs_unsplit_ref, _ = _log10_error(xi["split"], xi_ref_unsplit, both)
    kernel_diff, _ = _log10_error(xi["fused"], xi["fused_reference"], both)
    steps = candidate_steps(a, DT_SPLIT, round(HORIZON / DT_SPLIT), TURN_STEP)
    sub = _spread(81, 40, *baseline_grid)
    t0 = time.perf_counter()
    for i in sub:
        _solve_ivp_candidate(flow, d[i], a[i], r0[i, 0], h0[i, 0])
    per = (time.perf_counter() - t0) / sub.size
    baseline = per * d.size
    seconds = wall["split"]
    return {
        "seconds": seconds,
        "baseline_seconds": baseline,
        "ratio": baseline / seconds,
        "cpu_seconds": cpu["split"],
        "max_log10_error": err["split"][0],
        "p99_log10_error": err["split"][1],
        "max_log10_error_vs_unsplit_dt_0.025": err_vs_unsplit_ref,
        "dt": DT_SPLIT,
        "turn_step": TURN_STEP,
        "candidate_steps": {str(int(k)): int(n) for k, n in zip(*np.unique(steps, return_counts=True))},
        "previous_split_seconds": wall["split_plain"],
        "previous_split_cpu_seconds": cpu["split_plain"],
        "previous_split_max_log10_error": err["split_plain"][0],
        "cpu_speedup_over_previous_split": cpu["split_plain"] / cpu["split"],
        "unsplit_seconds": wall["fused"],
        "unsplit_cpu_seconds": cpu["fused"],
        "unsplit_max_log10_error": err["fused"][0],
        "unsplit_p99_log10_error": err["fused"][1],
        "cpu_speedup_over_unsplit": cpu["fused"] / cpu["split"],
        "reference_kernel_seconds": wall["fused_reference"],
        "reference_kernel_cpu_seconds": cpu["fused_reference"],
        "reference_kernel_max_log10_error": err["fused_reference"][0],
        "speedup_over_reference_kernel": wall["fused_reference"] / seconds,
        "max_log10_difference_unsplit_vs_reference_kernel": kernel_diff,
        "observability_agrees_with_reference_kernel": bool(
            np.array_equal(np.isfinite(xi["split"]), np.isfinite(xi["fused_reference"]))),
        "candidates": int(d.size),
        "load_average_1min": [round(load_before[0], 2), round(load_after[0], 2)],
        "method": f"split-step lane kernel (circle_gramians_split defaults): RK4 split at the r_max crossing and the "
                  f"nu/u saturation switches, corrected trapezoidal quadrature of (2.15), largest step {DT_SPLIT}, "
                  f"at most {TURN_STEP} * radius per candidate",
        "previous_split": f"the same kernel at dt = {DT}, plain trapezoidal rule, one step for all candidates",
        "unsplit": f"engine='fused' (unsplit lane kernel) at the shipped dt = {DT}",
        "baseline": f"per-candidate solve_ivp (RK45, rtol 1e-6) loop, {sub.size} candidates measured on a stratified "
                    f"{baseline_grid[0]} x {baseline_grid[1]} sub-grid ({int(observable[sub].sum())} observable, "
                    f"{int((~observable[sub]).sum())} not; {per:.3g} s each), extrapolated to {d.size}",
        "reference_kernel": f"engine='fused_reference' (the per-candidate kernel) at dt = {DT}, same process, all warmed",
        "timing": f"best of {repeat} interleaved calls of each kernel (new split, previous split, unsplit, reference); "
                  f"cpu_seconds is the process CPU time (all threads), less sensitive than wall time to other load on "
                  f"the machine; load_average_1min is os.getloadavg() before and after the timed calls",
        "error_reference": f"split-step map with the corrected quadrature at dt = {REFERENCE_DT} (one step for every "
                           f"candidate) on all {int(both.sum())} observable candidates (also against the unsplit "
                           f"dt = {REFERENCE_DT} map, whose own kink error is up to ~0.005)",
    }
