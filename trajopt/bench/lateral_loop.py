"""Benchmark of the lateral-line closed loops (§7.4): a 60 s rheotaxis run at 10 Hz (Fig 7.9 settings).

``rheotaxis`` times :func:`trajopt.control.estimation_loop.run_matrix_loop` (the 60 × 61 grid
filter as dense matrix products) over 600 steps of ``problems/rheotaxis.toml``'s nominal run,
against a straightforward implementation measured in the same run: per step, one Gaussian
likelihood per sensor in the linear domain multiplied into the posterior, the shift by
``np.interp`` row by row and the blur by ``scipy.ndimage.gaussian_filter1d``. The loop through
:class:`~trajopt.estimation.GridFilter` (what the study runs) is timed too. The steady-state
error and the speed estimate of each are reported, so a fast wrong loop shows.
"""

from __future__ import annotations

import time

import numpy as np

from trajopt.bench import benchmark, best_time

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
    from problems import load_problem
    from problems.lateral_line_loop.scenarios import fly_one, setup
    from trajopt.control.estimation_loop import run_matrix_loop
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
