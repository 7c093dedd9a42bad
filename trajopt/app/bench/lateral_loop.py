"""Benchmarks of the lateral-line closed loops (§7.4): rheotaxis (Fig 7.9) and low-Re station-holding (Fig 7.12).

``rheotaxis`` times :func:`trajopt.lateral_line.estimation_loop.run_matrix_loop` (the 60 × 61 grid
filter as dense matrix products) over 600 steps of ``problems/rheotaxis.toml``'s nominal run,
against a straightforward implementation measured in the same run: per step, one Gaussian
likelihood per sensor in the linear domain multiplied into the posterior, the shift by
``np.interp`` row by row and the blur by ``scipy.ndimage.gaussian_filter1d``. The loop through
:class:`~trajopt.estimation.GridFilter` (what the study runs) is timed too. The steady-state
error and the speed estimate of each are reported, so a fast wrong loop shows.

``station_holding_low_re`` times one 20 s run at 10 Hz of ``problems/station_holding_low_re.toml``
(Fig 7.12: 500 particles on the single-vortex model (7.33), the Karman street (7.17) as the truth,
the compiled Routh step, the compiled particle likelihood and vortex speed, the renewal) against
:func:`straightforward_low_re`, the
same loop written with the library's reference pieces (``routh_velocity``, ``FoilVortexFlow``,
the particles' vortex speeds one call each), measured over its first 40 steps in the same run
and scaled to 200 (it takes minutes for all of them); the process CPU time (best of three) is
reported beside the wall time, with the one-minute load average (the shared machine's load moves
wall time).
"""

from __future__ import annotations

import os
import time

import numpy as np

from trajopt.app.bench import benchmark, best_time

__all__ = ["straightforward_rheotaxis"]


def straightforward_rheotaxis(measure, pred: np.ndarray, sigma: np.ndarray, u_axis: np.ndarray, a_axis: np.ndarray,
                              process_std: tuple[float, float], q0: float, gain: float, steps: int, dt: float,
                              rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The rheotaxis loop written plainly; returns the true α and the mode (U, α) per step."""
    from scipy.ndimage import gaussian_filter1d

    post = np.full(pred.shape[1:], 1.0 / pred[0].size)
    hu, ha = u_axis[1] - u_axis[0], a_axis[1] - a_axis[0]
    alpha = q0
    qs, modes = [], []
    for _ in range(steps):
        beta = measure(alpha) + rng.normal(0.0, sigma)
        for m in range(pred.shape[0]):
            post = post * np.exp(-0.5 * ((pred[m] - beta[m]) / sigma[m]) ** 2)
        post = post / post.sum()
        i, j = np.unravel_index(int(np.argmax(post)), post.shape)
        u2 = gain * (0.0 - a_axis[j])
        qs.append(alpha)
        modes.append((u_axis[i], a_axis[j]))
        alpha += u2 * dt
        post = np.array([np.interp(a_axis - u2 * dt, a_axis, row) for row in post])
        post = gaussian_filter1d(post, process_std[0] / hu, axis=0, mode="nearest")
        post = gaussian_filter1d(post, process_std[1] / ha, axis=1, mode="nearest")
        post = np.maximum(post, 1e-300)
        post = post / post.sum()
    return np.asarray(qs), np.asarray(modes)


@benchmark("rheotaxis")
def bench_rheotaxis() -> dict:
    from trajopt.problems import load_problem
    from trajopt.problems.lateral_line_loop.scenarios import fly_one, setup
    from trajopt.lateral_line.estimation_loop import run_matrix_loop
    from trajopt.estimation.matrix_filter import MatrixGridFilter

    p = load_problem("rheotaxis")
    s = setup(p)
    sig = p.sensors.sigmas()
    ax = s.grid.axes
    pred = np.asarray(s.likelihood.prediction)
    pstd = (s.process_std["U"], s.process_std["alpha_deg"])
    measure = lambda q: s.probe.measure(s.truth_flow, s.truth_theta(q))  # noqa: E731
    steps, dt, q0 = p.loop.steps, p.loop.dt, p.loop.q0
    out = {}

    def fast():
        f = MatrixGridFilter(ax, pred, sig, pstd, boundary=p.filter.boundary)
        out["fast"] = run_matrix_loop(measure, f, axis=1, names=s.grid.names, q0=q0, law=s.law, sign=1.0, steps=steps,
                                      dt=dt, measurement_std=sig, rng=np.random.default_rng(1))

    seconds = best_time(fast, repeat=3)
    t0 = time.perf_counter()
    qs, modes = straightforward_rheotaxis(measure, pred, sig, ax[0], ax[1], pstd, q0, p.loop.gain, steps, dt,
                                          np.random.default_rng(1))
    baseline = time.perf_counter() - t0
    t0 = time.perf_counter()
    grid_trace = fly_one(p, s, q0, 1)
    grid_seconds = time.perf_counter() - t0
    w = np.arange(steps) * dt >= p.validation.transient
    tr = out["fast"]
    return {"seconds": seconds, "baseline_seconds": baseline, "ratio": baseline / seconds,
            "grid_filter_loop_seconds": grid_seconds, "steps": steps, "grid": list(s.grid.shape),
            "steady_state_error_deg": {"matrix": float(np.mean(np.abs(tr.q[w]))),
                                       "straightforward": float(np.mean(np.abs(qs[w]))),
                                       "grid_filter": float(np.mean(np.abs(grid_trace.q[w])))},
            "median_U_hat": {"matrix": float(np.median(tr.estimate["U"][w])),
                             "straightforward": float(np.median(modes[w, 0])),
                             "grid_filter": float(np.median(grid_trace.estimate["U"][w]))}}


def straightforward_low_re(problem, q0: float, steps: int, seed: int) -> dict:
    """Fig 7.12's loop written plainly with the library's reference pieces, for comparison.

    The street is advanced by :func:`trajopt.flows.foil.routh_velocity` (midpoint steps, the
    algorithm of :class:`~trajopt.flows.foil.KarmanStreet`), measured through
    :class:`~trajopt.flows.foil.FoilVortexFlow`; each particle's flow is a one-vortex
    ``FoilVortexFlow`` evaluated for all particles at once, its vortex speed ``routh_velocity``
    called particle by particle; the particle filter is written out (log weights, systematic
    resampling at ESS < N/2, jitter) and the renewal from the prior drawn particle by particle.
    Returns the true and estimated ``y_obs`` per step.
    """
    from trajopt.flows.foil import CM_PER_M, FoilVortexFlow, routh_velocity
    from trajopt.lateral_line.single_vortex import PARTICLE_NAMES  # noqa: F401  (the column order)

    from trajopt.problems.lateral_line_loop.low_re import RENEWAL_RATE, low_re_parts

    truth_g, model, sig = low_re_parts(problem)
    t, st, pa = problem.truth, problem.street, problem.particles
    tfoil, mfoil = problem.truth_foil(), problem.model_foil()
    rng = np.random.default_rng(seed)
    tz = tfoil.to_z(truth_g.xi)
    mz = mfoil.to_z(model.geometry.xi)
    nf = truth_g.n_flow
    # the street, warmed up
    pos, gam = np.zeros(0, dtype=complex), np.zeros(0)
    y_obs, upper, clock, next_shed = float(q0), True, 0.0, 0.0
    period = 1.0 / (st.vortices_per_cycle * st.strouhal * t.U * CM_PER_M / t.d)
    h = st.substep

    def advance(duration):
        nonlocal pos, gam, upper, clock, next_shed
        for _ in range(int(round(duration / h))):
            while next_shed <= clock + 1e-12:
                pos = np.append(pos, complex(t.x_obs, y_obs + (0.5 if upper else -0.5) * t.d))
                gam = np.append(gam, -st.circulation if upper else st.circulation)
                upper, next_shed = not upper, next_shed + period
            v1 = routh_velocity(tfoil, t.U, 0.0, pos, gam)
            mid = pos + 0.5 * h * CM_PER_M * v1
            keep = np.asarray(tfoil.contains(mid))
            v2 = np.zeros_like(v1)
            if keep.any():
                v2[keep] = routh_velocity(tfoil, t.U, 0.0, mid[keep], gam[keep])
            new = pos + h * CM_PER_M * v2
            alive = keep & np.asarray(tfoil.contains(new)) & (new.real <= st.x_end)
            pos, gam = new[alive], gam[alive]
            clock += h

    def beta_of(flow_vals, normals, rho):
        fn = np.real(np.conj(normals) * flow_vals[..., :nf])
        p = -0.5 * rho * 1e-3 * np.abs(flow_vals[..., nf:]) ** 2
        i, j = np.triu_indices(p.shape[-1], 1)
        return np.concatenate([fn, p[..., i] - p[..., j]], axis=-1)

    advance(st.warmup)
    n = pa.n
    x = np.column_stack([rng.uniform(*pa.y_obs, n), rng.uniform(*pa.d, n), rng.uniform(*pa.x_v, n),
                         rng.choice([-1.0, 1.0], n) * rng.uniform(*pa.gamma, n)])
    logw = np.full(n, -np.log(n))
    template = FoilVortexFlow(foil=mfoil, U=model.U, vortices=(complex(-20.0, 0.0),), gammas=(1.0,))
    dt, qs, est = problem.loop.dt, [], []
    xc = model.geometry.centre_x()
    for _ in range(steps):
        flow = FoilVortexFlow(foil=tfoil, U=t.U, vortices=tuple(pos), gammas=tuple(gam))
        beta = beta_of(flow.velocity(tz), truth_g.normals, truth_g.line.rho) + rng.normal(0.0, 1.0, sig.shape) * sig
        yv = x[:, 0] - np.sign(x[:, 3]) * 0.5 * x[:, 1]
        th = np.column_stack([np.full(n, model.U), np.zeros(n), x[:, 2], yv, x[:, 3]])
        zv = x[:, 2] + 1j * yv
        ok = np.asarray(mfoil.contains(zv))
        pred = np.full((n, sig.size), 1e3)
        if ok.any():
            pred[ok] = beta_of(template.velocity(mz[None, :], th[ok][:, None, :]), model.geometry.normals, model.geometry.line.rho)
        logw = logw - 0.5 * np.sum(((pred - beta) / sig) ** 2, axis=1)
        logw -= logw.max()
        w = np.exp(logw)
        w /= w.sum()
        y_hat = float(w @ x[:, 0])
        qs.append(y_obs)
        est.append(y_hat)
        if 1.0 / np.sum(w * w) < 0.5 * n:
            c = np.cumsum(w)
            c[-1] = 1.0
            idx = np.searchsorted(c, (rng.uniform() + np.arange(n)) / n)
            x = x[idx] + rng.normal(0.0, 1.0, (n, 4)) * np.asarray(pa.jitter)
            logw = np.full(n, -np.log(n))
        else:
            logw = np.log(np.maximum(w, 1e-300))
        u = problem.loop.gain * (y_hat - problem.loop.target)
        y_obs -= u * dt
        pos = pos - 1j * u * dt
        keep = np.asarray(tfoil.contains(pos))
        pos, gam = pos[keep], gam[keep]
        advance(dt)
        # particles: (7.33) one by one, then the handover
        x[:, 0] -= u * dt
        for k in range(n):
            zk = complex(x[k, 2], x[k, 0] - np.sign(x[k, 3]) * 0.5 * x[k, 1])
            v = routh_velocity(mfoil, model.U, 0.0, [zk], [x[k, 3]])[0].real if mfoil.contains(zk) else model.U
            x[k, 2] += CM_PER_M * max(v, 0.5 * model.U) * dt
        x[:, 2] += rng.normal(0.0, pa.vortex_speed_std * CM_PER_M * dt, n)
        gap = model.spacing(x[:, 1])
        passed = x[:, 2] > xc + 0.5 * gap
        x[passed, 2] -= gap[passed]
        x[passed, 3] *= -1.0
        # renewal from the prior, particle by particle, each moved to the street's nearest vortex
        for k in range(n):
            if rng.uniform() < 1.0 - np.exp(-RENEWAL_RATE * dt):
                yk, dk, xv = rng.uniform(*pa.y_obs), rng.uniform(*pa.d), rng.uniform(*pa.x_v)
                g = rng.choice([-1.0, 1.0]) * rng.uniform(*pa.gamma)
                gap_k = float(model.spacing(np.array([dk]))[0])
                while xv > xc + 0.5 * gap_k:
                    xv, g = xv - gap_k, -g
                while xv < xc - 0.5 * gap_k:
                    xv, g = xv + gap_k, -g
                x[k] = (yk, dk, xv, g)
    return {"y_obs": np.asarray(qs), "y_hat": np.asarray(est)}


@benchmark("station_holding_low_re")
def bench_station_holding_low_re() -> dict:
    """500 particles, 20 s at 10 Hz on the Karman-street truth (``problems/station_holding_low_re.toml``)."""
    from trajopt.problems import load_problem
    from trajopt.problems.lateral_line_loop.low_re import fly_one_low_re, low_re_parts

    p = load_problem("station_holding_low_re")
    parts = low_re_parts(p)
    fly_one_low_re(p, p.loop.q0, 1, parts)  # compile the street kernel outside the timing
    out = {}

    def fast():
        out["trace"] = fly_one_low_re(p, p.loop.q0, 1, parts)

    seconds = best_time(fast, repeat=3)
    cpus = []
    for _ in range(3):
        cpu0 = time.process_time()
        fast()
        cpus.append(time.process_time() - cpu0)
    cpu = min(cpus)
    base_steps = 40
    t0, c0 = time.perf_counter(), time.process_time()
    base = straightforward_low_re(p, p.loop.q0, base_steps, 1)
    baseline, baseline_cpu = time.perf_counter() - t0, time.process_time() - c0
    per_step = baseline / base_steps
    tr = out["trace"].loop
    w = tr.t >= p.validation.transient
    return {"seconds": seconds, "cpu_seconds": cpu, "load_average_1min": os.getloadavg()[0], "steps": p.loop.steps,
            "particles": p.particles.n,
            "target_seconds": 0.5,
            "baseline_seconds_measured": baseline, "baseline_steps": base_steps,
            "baseline_seconds_extrapolated": per_step * p.loop.steps,
            "baseline_cpu_seconds_extrapolated": baseline_cpu / base_steps * p.loop.steps,
            "cpu_ratio": baseline_cpu / base_steps * p.loop.steps / cpu,
            "ratio": per_step * p.loop.steps / seconds,
            "steady_state_error_cm": float(np.mean(np.abs(tr.q[w]))),
            "baseline_final_y_obs_cm": float(base["y_obs"][-1]),
            "median_d_hat_cm": float(np.median(tr.estimate["d"][w]))}
