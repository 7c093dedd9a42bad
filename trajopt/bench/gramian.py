"""Benchmark ``rankine_map``: the Fig 5.4/5.6 observability map (81 × 40 candidates, T = 150).

Times the library's batched Gramian path (the fused compiled kernel, all candidates in one
call, after a warm-up call that compiles it) against a plain per-candidate
``scipy.integrate.solve_ivp`` loop measured in the same run on a subset and extrapolated, and
reports the largest error in log10 ξ against a step-refined (dt = 0.025) reference on a sample
of observable candidates.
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


def _map(flow, d, a, r0, h0, dt):
    th = flow.params
    return formation_gramians(flow, th, 0.2 * th, r0, h0, a, distance=d, horizon=HORIZON, dt=dt)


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


@benchmark("rankine_map")
def rankine_map(baseline_candidates: int = 4, sample: int = 40) -> dict:
    flow = RankineVortex(30.0, 0.6, 0.8)
    d, a, r0, h0 = _candidates(flow)
    _map(flow, d[:4], a[:4], r0[:4], h0[:4], DT)  # compile outside the timing
    t0 = time.perf_counter()
    w, status = _map(flow, d, a, r0, h0, DT)
    seconds = time.perf_counter() - t0
    xi = unobservability_index(w)
    rng = np.random.default_rng(0)
    observable = np.flatnonzero(np.isfinite(xi) & (status == 0))
    pick = rng.choice(observable, size=min(sample, observable.size), replace=False)
    w_ref, _ = _map(flow, d[pick], a[pick], r0[pick], h0[pick], 0.025)
    err = np.abs(np.log10(xi[pick]) - np.log10(unobservability_index(w_ref)))
    sub = rng.choice(observable, size=baseline_candidates, replace=False)
    t0 = time.perf_counter()
    for i in sub:
        _solve_ivp_candidate(flow, d[i], a[i], r0[i, 0], h0[i, 0])
    per = (time.perf_counter() - t0) / baseline_candidates
    baseline = per * d.size
    return {
        "seconds": seconds,
        "baseline_seconds": baseline,
        "ratio": baseline / seconds,
        "max_log10_error": float(err.max()),
        "candidates": int(d.size),
        "dt": DT,
        "baseline": f"per-candidate solve_ivp (RK45, rtol 1e-6) loop, {baseline_candidates} candidates measured "
                    f"({per:.3g} s each), extrapolated to {d.size}",
        "error_reference": f"dt = 0.025 on {pick.size} observable candidates",
    }
