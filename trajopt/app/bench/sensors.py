"""Benchmarks of sensor placement (Chapter 7): Monte Carlo KL, convex relaxation, slot MILP.

* ``sensor_montecarlo`` — Fig 7.6: the KL divergence of 10 000 random nine-sensor
  configurations (a 0.1° lattice over [30°, 330°], total-flow sensors, σ = 0.05 m/s, a 60 × 61
  (U, α) grid, truth (0.3 m/s, 10°)). trajopt tabulates each lattice angle's log-likelihood on
  the grid once (the flow is linear in U) and sums rows in a compiled kernel; the baseline is
  a plain per-configuration loop (flow at the configuration's sensors on every grid node, the
  grid filter's Gaussian update, ``kl_divergence`` against the delta), measured on a subset
  and extrapolated to 10 000.
* ``sensor_relaxation`` — relaxation (log det, Clarabel) + rounding + swaps + the LP
  certificate for 200 candidate angles, N = 9; no baseline (the exact alternative,
  enumerating C(200, 9) ≈ 1.7·10¹⁴ configurations, is out of reach); the certified gap is
  reported.
* ``slot_milp`` — the shipped ``problems/prototype_slots.toml`` (8 of 20 flow slots, 4 of 9
  pressure slots, robust worst-case D-optimal over 21 operating points) by MILP cutting
  planes; the baseline is exhaustive enumeration of the C(20,8)·C(9,4) = 15 872 220
  configurations with the vectorised enumerator, timed on the first 200 000 and extrapolated.

The solver entries import ``solvers`` and load the shipped problem file inside the entry
(the library modules themselves import neither).
"""

from __future__ import annotations

import itertools
import time
import warnings

import numpy as np

from trajopt.app.bench import benchmark, best_time
from trajopt.estimation import GaussianLikelihood, Grid, GridFilter, as_leading, kl_divergence
from trajopt.flows.foil import FoilUniformFlow, JoukowskiFoil
from trajopt.lateral_line import (
    DesignGramians,
    SensorGroup,
    flow_sensor_information,
    half_chi2_table,
    one_shot_kl,
    sensor_tips,
    uniform_flow_table,
)

__all__ = ["montecarlo_setup"]

_SIGMA = 0.05
_N_SENSORS = 9
_N_CONFIGS = 10_000


def montecarlo_setup():
    """Foil, lattice, grid axes, truth index and seeded configurations of the Fig 7.6 benchmark."""
    foil = JoukowskiFoil()
    lattice = 30.0 + 0.1 * np.arange(3001)
    u_ax = np.linspace(0.01, 0.6, 60)
    a_ax = np.linspace(-15.0, 15.0, 61)
    truth = (int(np.argmin(np.abs(u_ax - 0.3))), int(np.argmin(np.abs(a_ax - 10.0))))
    rng = np.random.default_rng(0)
    cfg = np.array([rng.choice(lattice.size, _N_SENSORS, replace=False) for _ in range(_N_CONFIGS)])
    return foil, lattice, u_ax, a_ax, truth, cfg


def _montecarlo_trajopt(foil, lattice, u_ax, a_ax, truth, cfg) -> np.ndarray:
    table = uniform_flow_table(foil, lattice, u_ax, np.deg2rad(a_ax), kind="total", length=1.0)
    r = half_chi2_table(table, truth, _SIGMA)
    return one_shot_kl(r, cfg, int(np.ravel_multi_index(truth, (u_ax.size, a_ax.size))))


def _montecarlo_naive(foil, lattice, u_ax, a_ax, truth, cfg) -> np.ndarray:
    grid = Grid({"U": u_ax, "alpha": np.deg2rad(a_ax)})
    flow = FoilUniformFlow(foil=foil)
    delta = np.zeros(grid.shape)
    delta[truth] = 1.0
    th_true = np.array([u_ax[truth[0]], np.deg2rad(a_ax[truth[1]])])

    def predict(params, *, positions):
        u, a = params
        z = as_leading(positions, params)
        th = np.stack(np.broadcast_arrays(u, a), axis=-1)
        zb = np.broadcast_to(z, np.broadcast_shapes(z.shape, u.shape, a.shape))
        return flow.velocity(zb, np.broadcast_to(th, zb.shape + (2,)))

    lik = GaussianLikelihood(predict, _SIGMA)
    out = np.empty(len(cfg))
    for c, idx in enumerate(cfg):
        tips, _, _ = sensor_tips(foil, lattice[idx], 1.0)
        beta = flow.velocity(tips, th_true)
        filt = GridFilter(grid)
        filt.update(lik, beta, positions=tips)
        out[c] = kl_divergence(delta, filt.posterior, eps=1e-300)
    return out


@benchmark("sensor_montecarlo")
def bench_montecarlo() -> dict:
    setup = montecarlo_setup()
    cfg = setup[-1]
    _montecarlo_trajopt(*setup[:-1], cfg[:10])  # compile the kernel
    seconds = best_time(lambda: _montecarlo_trajopt(*setup), repeat=3)
    kl = _montecarlo_trajopt(*setup)
    n_sub = 40
    t0 = time.perf_counter()
    kl_naive = _montecarlo_naive(*setup[:-1], cfg[:n_sub])
    sub = time.perf_counter() - t0
    baseline = sub * len(cfg) / n_sub
    return {"seconds": seconds, "baseline_seconds": baseline, "ratio": baseline / seconds,
            "baseline": f"per-configuration loop measured on {n_sub} configurations, extrapolated to {len(cfg)}",
            "configurations": len(cfg), "grid": "60 x 61", "lattice_angles": 3001,
            "max_abs_difference_vs_baseline": float(np.max(np.abs(kl[:n_sub] - kl_naive))),
            "goal_seconds": 5.0}


@benchmark("sensor_relaxation")
def bench_relaxation() -> dict:
    from trajopt.solvers.convex import solve_convex

    foil = JoukowskiFoil()
    cand = np.linspace(30.0, 330.0, 200)
    flow = FoilUniformFlow(foil=foil, U=0.3, alpha=np.deg2rad(10.0))
    info = flow_sensor_information(flow, cand, sigma=_SIGMA, measurement="total", theta=flow.params[None, :],
                                   parameterisation="log_speed")
    design = DesignGramians((SensorGroup("flow_sensors_deg", cand, _N_SENSORS, linear=info),), "log_det", "nominal",
                            flow.params[None, :])
    holder = {}

    def run():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            holder["r"] = solve_convex(design)  # the subset back-ends take the design Gramians directly

    run()  # warm-up (imports, cvxpy canonicalisation caches)
    seconds = best_time(run, repeat=3)
    r = holder["r"]
    return {"seconds": seconds, "candidates": 200, "n": _N_SENSORS, "status": r.status.value,
            "objective_log_det": r.objective, "bound": r.stats["bound"], "certified_gap_nats": r.stats["certified_gap"],
            "relaxation_seconds": r.stats["relaxation_time"], "goal_seconds": 1.0}


@benchmark("slot_milp")
def bench_slot_milp() -> dict:
    from trajopt.problems import load_problem
    from trajopt.solvers.milp import solve_milp
    from trajopt.solvers.subset import design_of

    problem = load_problem("prototype_slots")
    design = design_of(problem)
    t0 = time.perf_counter()
    r = solve_milp(problem)
    seconds = time.perf_counter() - t0
    # baseline: vectorised exhaustive enumeration, timed on a prefix and extrapolated
    groups = design.groups
    combos = [np.array(list(itertools.combinations(range(g.size), g.n_select)), dtype=np.intp) for g in groups]
    grams = [g.gramian_of_indices(c) for g, c in zip(groups, combos)]
    shape = tuple(len(c) for c in combos)
    total = int(np.prod(shape))
    n_sub = 200_000
    t1 = time.perf_counter()
    for start in range(0, n_sub, 100_000):
        idx = np.unravel_index(np.arange(start, start + 100_000), shape)
        design.utility(grams[0][idx[0]] + grams[1][idx[1]])
    sub = time.perf_counter() - t1
    baseline = sub * total / n_sub
    return {"seconds": seconds, "baseline_seconds": baseline, "ratio": baseline / seconds,
            "baseline": f"vectorised exhaustive enumeration timed on {n_sub:,} of {total:,} configurations, extrapolated",
            "status": r.status.value, "rounds": r.stats.get("rounds"), "cuts": r.stats.get("cuts"),
            "objective": r.objective, "metric": problem.objective.metric, "certified_gap": r.stats.get("certified_gap"),
            "goal_seconds": 30.0}
