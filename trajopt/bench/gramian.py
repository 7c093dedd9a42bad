"""Benchmark ``rankine_map``: the Fig 5.4/5.6 observability map (81 × 40 candidates, T = 150).

Times the library's batched Gramian path (the default ``"fused"`` engine: the lane-parallel
kernel, all candidates in one call, after a warm-up call that compiles it or loads it from the
cache; best of 3 calls, interleaved with the other kernel's) and, in the same run, the
per-candidate reference kernel (``"fused_reference"``) and a
plain per-candidate ``scipy.integrate.solve_ivp`` loop on 32 candidates spread over the grid
(a stratified 8 × 4 sub-grid of centre distances and radii: unobservable candidates inside
r_max as well as observable ones), extrapolated to the whole map. Reports the largest error in
log10 ξ of the default engine against a step-refined (dt = 0.025) reference over every
observable candidate of the map, and the largest difference from the reference kernel.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from trajopt.bench import benchmark
from trajopt.control import CircleFormation
from trajopt.flows import RankineVortex
from trajopt.formations import formation_gramians, start_on_circle
from trajopt.gramian import empirical_observability_gramian, unobservability_index
from trajopt.vehicles import PlanarParticles

HORIZON = 150.0
DT = 0.1


def _candidates(flow):
    d, a = np.meshgrid(np.linspace(0, 80, 81), np.linspace(1, 40, 40), indexing="ij")
    d, a = d.ravel(), a.ravel()
    r0, h0, _ = start_on_circle(flow, 1j * d, a, 1)
    return d, a, r0, h0


def _map(flow, d, a, r0, h0, dt, engine="fused"):
    th = flow.params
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


@benchmark("rankine_map")
def rankine_map(baseline_grid: tuple[int, int] = (8, 4), repeat: int = 3) -> dict:
    flow = RankineVortex(30.0, 0.6, 0.8)
    d, a, r0, h0 = _candidates(flow)
    _map(flow, d[:4], a[:4], r0[:4], h0[:4], DT)  # compile (or load from the cache) outside the timing
    _map(flow, d[:4], a[:4], r0[:4], h0[:4], DT, engine="fused_reference")
    seconds, seconds_old = float("inf"), float("inf")
    cpu, cpu_old = float("inf"), float("inf")
    for _ in range(repeat):  # interleaved, best of ``repeat``: both kernels see the same machine load
        t0, c0 = time.perf_counter(), time.process_time()
        w, status = _map(flow, d, a, r0, h0, DT)
        seconds, cpu = min(seconds, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
        t0, c0 = time.perf_counter(), time.process_time()
        w_old, status_old = _map(flow, d, a, r0, h0, DT, engine="fused_reference")
        seconds_old, cpu_old = min(seconds_old, time.perf_counter() - t0), min(cpu_old, time.process_time() - c0)
    xi, xi_old = unobservability_index(w), unobservability_index(w_old)
    observable = np.isfinite(xi) & (status == 0)
    w_ref, status_ref = _map(flow, d, a, r0, h0, 0.025)
    xi_ref = unobservability_index(w_ref)
    both = observable & np.isfinite(xi_ref) & (status_ref == 0)
    err = np.abs(np.log10(xi[both]) - np.log10(xi_ref[both]))
    err_old = np.abs(np.log10(xi_old[both]) - np.log10(xi_ref[both]))
    kernel_diff = np.abs(np.log10(xi[both]) - np.log10(xi_old[both]))
    sub = _spread(81, 40, *baseline_grid)
    t0 = time.perf_counter()
    for i in sub:
        _solve_ivp_candidate(flow, d[i], a[i], r0[i, 0], h0[i, 0])
    per = (time.perf_counter() - t0) / sub.size
    baseline = per * d.size
    return {
        "seconds": seconds,
        "baseline_seconds": baseline,
        "ratio": baseline / seconds,
        "reference_kernel_seconds": seconds_old,
        "speedup_over_reference_kernel": seconds_old / seconds,
        "cpu_seconds": cpu,
        "reference_kernel_cpu_seconds": cpu_old,
        "cpu_speedup_over_reference_kernel": cpu_old / cpu,
        "max_log10_error": float(err.max()),
        "reference_kernel_max_log10_error": float(err_old.max()),
        "max_log10_difference_from_reference_kernel": float(kernel_diff.max()),
        "observability_agrees_with_reference_kernel": bool(np.array_equal(np.isfinite(xi), np.isfinite(xi_old))),
        "candidates": int(d.size),
        "dt": DT,
        "baseline": f"per-candidate solve_ivp (RK45, rtol 1e-6) loop, {sub.size} candidates measured on a stratified "
                    f"{baseline_grid[0]} x {baseline_grid[1]} sub-grid ({int(observable[sub].sum())} observable, "
                    f"{int((~observable[sub]).sum())} not; {per:.3g} s each), extrapolated to {d.size}",
        "reference_kernel": "engine='fused_reference' (the per-candidate kernel), same process, both warmed",
        "timing": f"best of {repeat} interleaved calls of each kernel; cpu_seconds is the process CPU time "
                  f"(all threads), less sensitive than wall time to other load on the machine",
        "error_reference": f"dt = 0.025 on all {int(both.sum())} observable candidates",
    }
