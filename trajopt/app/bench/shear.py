"""Benchmark of the Chapter 4 closed loop: the Fig 4.6 run (six Aerosonde-like vehicles in a
sheared Rankine vortex, 4-D grid Bayes estimate refreshed every 3 min).

The baseline is a straightforward implementation of the same loop measured in the same run:
``scipy.integrate.solve_ivp`` (RK45, rtol 1e-6) between measurement times on the stacked state,
the flow and its derivatives through the generic flow methods (``velocity``, ``jacobian``,
``altitude_derivative``, one call each) and the grid update as a Python loop over the vehicles
with linear-domain likelihoods normalised by the sum. It flies the first ``_BASELINE_FRACTION``
of the horizon and is extrapolated linearly in time. The numpy laws of the library
(``fly_shear(compiled=False)``: the same fixed-step RK4, one-pass flow evaluation, the separable
likelihood) are timed on the same fraction, so that the gain of the fused compiled step shows
apart from the rest. Before the timed run one 10 s flight loads (or, the first time on a
machine, compiles and caches) the compiled step; its time is reported as ``warmup_seconds``.
"""

from __future__ import annotations

import time

import numpy as np

from trajopt.app.bench import benchmark

__all__ = ["shear_fig46"]

_FILE = "splay_estimated_flow"
_BASELINE_FRACTION = 1 / 6


def _baseline(problem, t_final: float) -> float:
    from scipy.integrate import solve_ivp

    from trajopt.shear.estimation import sheared_rankine_prediction
    from trajopt.vehicles.shear3d import (desired_climb_rate, sample_flow, speed_rate_coefficients, total_velocity,
                                          turn_rate_from_course_rate)

    veh, ctl, start = problem.build_loop()
    aero = problem.aerosonde()
    est = problem.estimation.build(problem.flow.h_ref)
    grid = est.filter().grid
    post = np.full(tuple(len(a) for a in grid.axes), 1.0)
    post /= post.sum()
    truth = veh.flow
    n = np.size(start.r)
    v0 = np.broadcast_to(np.asarray(veh.speed, float), (n,))
    rng = np.random.default_rng(0)
    model = truth

    def controls(model, r, th, z1, z2):
        s, e = total_velocity(v0, th, truth.velocity(r, altitude=z1))
        nu = ctl.steering(r, e, s)
        fs = sample_flow(model, r, z1, e, model.params)  # the generic path: three flow calls
        u1 = turn_rate_from_course_rate(nu, s, e, z2, fs)
        a, b = speed_rate_coefficients(nu, s, e, fs)
        zd = desired_climb_rate(ctl.speed(s), a, b, veh.climb_rate_max)
        return u1, ctl.climb(zd, z2)

    def rhs(t, y):
        r = y[:n] + 1j * y[n:2 * n]
        th, z1, z2, v = y[2 * n:3 * n], y[3 * n:4 * n], y[4 * n:5 * n], y[5 * n:]
        u1, u2 = controls(model, r, th, z1, z2)
        dr, dth, dz1, dz2 = veh.rhs(r, th, z1, z2, u1, u2, 0.0, v)
        dv = aero.airspeed_rate(v, z2)
        return np.concatenate([dr.real, dr.imag, dth, dz1, dz2, dv])

    y = np.concatenate([start.r.real, start.r.imag, start.theta, start.z1, start.z2, v0])
    every = problem.estimation.every
    sig = problem.estimation.sigma_horizontal
    t0 = time.perf_counter()
    t = 0.0
    while t < t_final:
        r = y[:n] + 1j * y[n:2 * n]
        z1 = y[3 * n:4 * n]
        meas = truth.velocity(r, altitude=z1) + rng.normal(0, sig, n) + 1j * rng.normal(0, sig, n)
        for k in range(n):
            pred = sheared_rankine_prediction(grid.mesh, positions=r[k:k + 1], altitudes=z1[k:k + 1])[0]
            post = post * np.exp(-0.5 * np.abs(pred - meas[k]) ** 2 / sig**2)
            post /= post.sum()
        idx = np.unravel_index(int(np.argmax(post)), post.shape)
        model = est.flow_of(grid.values_at(idx))
        sol = solve_ivp(rhs, (t, t + every), y, rtol=1e-6, atol=1e-6)
        y = sol.y[:, -1]
        t += every
    return time.perf_counter() - t0


@benchmark("shear_fig46")
def shear_fig46() -> dict:
    """The Fig 4.6 closed loop (``problems/splay_estimated_flow.toml``), against the baseline."""
    from trajopt.problems import load_problem

    from trajopt.shear.loop import fly_shear

    problem = load_problem(_FILE)
    t0 = time.perf_counter()
    load_problem(_FILE, ["simulation.t_final=10"]).fly()
    warmup = time.perf_counter() - t0
    t0, c0 = time.perf_counter(), time.process_time()
    trace = problem.fly()
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    horizon = problem.simulation.t_final
    part = horizon * _BASELINE_FRACTION
    veh, ctl, start = problem.build_loop()
    e = problem.estimation
    t0 = time.perf_counter()
    fly_shear(veh, ctl, start, t_final=part, dt=problem.simulation.dt, record_every=problem.simulation.record_every,
              aerosonde=problem.aerosonde(), estimator=e.build(problem.flow.h_ref), estimate_every=e.every,
              vertical_noise=e.sigma_vertical, seed=problem.start.seed, compiled=False)
    numpy_laws = (time.perf_counter() - t0) * horizon / part
    base = _baseline(problem, part) * horizon / part
    return {"seconds": seconds, "cpu_seconds": cpu, "warmup_seconds": warmup, "numpy_laws_seconds": numpy_laws,
            "baseline_seconds": base, "ratio": base / seconds,
            "what": f"Fig 4.6: {problem.vehicles.n} vehicles, {horizon:g} s at dt = {problem.simulation.dt:g} s, "
                    f"{trace.estimate_t.size} grid updates of {problem.estimation.points}^4",
            "baseline": f"solve_ivp RK45 between updates + generic flow calls + per-vehicle linear-domain grid update, "
                        f"{part:g} s flown and extrapolated (numpy_laws_seconds: fly_shear(compiled=False), "
                        f"the same fraction, extrapolated)",
            "goal_seconds": 10.0}
