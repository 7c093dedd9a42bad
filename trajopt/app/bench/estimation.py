"""Benchmarks of the estimation library: grid filter updates and particle filter steps.

Each entry times trajopt's filter against a straightforward reference measured in the same
run:

* grid filters — a Python loop over sensors with linear-domain probabilities (the
  likelihood of each sensor multiplied into the posterior, normalised by the sum);
* particle filter — a per-particle Python loop for the weight update and a loop-based
  systematic resampling.

The flow models are written here (a Rankine vortex and the log-shear Rankine vortex of
Chapter 4) so that the benchmark depends only on the estimation library.
"""

from __future__ import annotations

import math

import numpy as np

from trajopt.app.bench import benchmark, best_time
from trajopt.estimation import GaussianLikelihood, Grid, GridFilter, ParticleFilter, as_leading

__all__ = ["rankine_predict", "shear_rankine_predict", "vortex_predict"]

_SIGMA = 0.05
_N_VEHICLES = 5


def _rankine_profile(rho: np.ndarray, r_max: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """Unit-peak Rankine tangential profile: ``x`` inside ``r_max``, ``x**(-mu)`` outside (3.34)."""
    x = rho / r_max
    return np.where(x <= 1.0, x, x ** (-mu))


def rankine_predict(params: tuple[np.ndarray, ...], *, positions: np.ndarray) -> np.ndarray:
    """Complex flow velocity of a Rankine vortex (3.34) at each vehicle.

    Parameters
    ----------
    params : (r_max, v_max, mu)
        Broadcastable parameter arrays.
    positions : ndarray of complex, shape (K,)
        Vehicle positions; the vortex is centred at the origin.

    Returns
    -------
    ndarray of complex, shape ``(K,) + points_shape``
        ``v_max |f|(r) * i r / |r|`` (counter-clockwise).
    """
    r_max, v_max, mu = params
    z = as_leading(positions, params)
    rho = np.abs(z)
    profile = _rankine_profile(rho, r_max, mu)  # (K, n_r, 1, n_mu): r_max and mu only
    return profile * (v_max * (1j * z / rho))  # one pass writes the complex result


def shear_rankine_predict(
    params: tuple[np.ndarray, ...], *, positions: np.ndarray, altitudes: np.ndarray, h_ref: float = 1000.0
) -> np.ndarray:
    """Rankine vortex with log wind shear, (4.3)–(4.4): ``W_ref ln(z/h0)/ln(h_ref/h0) f_hor(r)``.

    ``params`` is ``(W_ref, h0, r_max, mu)``; ``f_hor`` is the unit-peak Rankine vortex.
    """
    w_ref, h0, r_max, mu = params
    z = as_leading(positions, params)
    alt = as_leading(altitudes, params)
    rho = np.abs(z)
    vert = np.log(alt / h0) / np.log(h_ref / h0)  # (K, 1, n_h0, 1, 1)
    hor = _rankine_profile(rho, r_max, mu)  # (K, 1, 1, n_r, n_mu)
    return hor * ((w_ref * vert) * (1j * z / rho))


def _vehicle_positions(rng: np.random.Generator, steps: int, scale: float) -> list[np.ndarray]:
    ang = rng.uniform(0, 2 * np.pi, size=(steps, _N_VEHICLES))
    rad = rng.uniform(0.3 * scale, 2.0 * scale, size=(steps, _N_VEHICLES))
    return [r * np.exp(1j * a) for r, a in zip(rad, ang)]


def _loop_update(post: np.ndarray, preds: list[np.ndarray], meas: np.ndarray, sigma: float) -> np.ndarray:
    """The reference: one sensor at a time, linear-domain likelihoods, normalise by the sum."""
    norm = 1.0 / (2.0 * np.pi * sigma * sigma)
    for k in range(len(preds)):
        d = preds[k] - meas[k]
        lik = norm * np.exp(-0.5 * (d.real**2 + d.imag**2) / sigma**2)
        post = post * lik
    return post / post.sum()


def _grid_entry(grid: Grid, predict, inputs_per_step: list[dict], truth: dict[str, float], sensor_predict) -> dict:
    lik = GaussianLikelihood(predict, sigma=_SIGMA)
    truth_params = tuple(np.array(truth[n]) for n in grid.names)
    rng = np.random.default_rng(7)
    meas = []
    for inp in inputs_per_step:
        clean = np.asarray(predict(truth_params, **inp))
        noise = rng.normal(0, _SIGMA, clean.shape) + 1j * rng.normal(0, _SIGMA, clean.shape)
        meas.append(clean + noise)
    filt = GridFilter(grid)
    filt.update(lik, meas[0], **inputs_per_step[0])  # compile the kernel outside the timing
    state = {"i": 0}

    def ours() -> None:
        i = state["i"] % len(meas)
        state["i"] += 1
        filt.update(lik, meas[i], **inputs_per_step[i])

    filt.set_prior()
    seconds = best_time(ours, repeat=5, number=len(meas))

    post0 = np.full(grid.shape, 1.0 / grid.size)
    bstate = {"i": 0}

    def baseline() -> None:
        # each reference update starts from the uniform prior: in the linear domain a run of
        # updates underflows to zero, and the work per update is the same either way
        i = bstate["i"] % len(meas)
        bstate["i"] += 1
        inp = inputs_per_step[i]
        preds = [sensor_predict(grid.mesh, k, **inp) for k in range(_N_VEHICLES)]
        _loop_update(post0, preds, meas[i], _SIGMA)

    baseline_seconds = best_time(baseline, repeat=3, number=len(meas))
    filt.set_prior()
    for i in range(len(meas)):
        filt.update(lik, meas[i], **inputs_per_step[i])
    return {
        "seconds": seconds,
        "baseline_seconds": baseline_seconds,
        "ratio": baseline_seconds / seconds,
        "grid_shape": list(grid.shape),
        "grid_points": grid.size,
        "sensors": _N_VEHICLES,
        "measurement": "complex flow velocity per vehicle (2 real components)",
        "per": "measurement update (predict on the grid + log-likelihood + normalise)",
        "baseline": "Python loop over sensors, linear-domain likelihoods multiplied, normalised by the sum",
        "map_after_updates": filt.map_estimate(),
        "truth": truth,
    }


@benchmark("grid_filter_3d")
def grid_filter_3d() -> dict:
    """3-D grid (r_max, v_max, mu) of 100 x 50 x 50, 5 vehicles measuring a Rankine vortex."""
    grid = Grid.from_bounds({"r_max": (10.0, 60.0), "v_max": (0.2, 1.5), "mu": (0.2, 1.0)}, [100, 50, 50])
    truth = {"r_max": 30.0, "v_max": 0.6, "mu": 0.8}
    rng = np.random.default_rng(3)
    inputs = [{"positions": z} for z in _vehicle_positions(rng, 10, 30.0)]

    def one_sensor(params, k, *, positions):
        return rankine_predict(params, positions=positions[k : k + 1])[0]

    return _grid_entry(grid, rankine_predict, inputs, truth, one_sensor)


@benchmark("grid_filter_4d")
def grid_filter_4d() -> dict:
    """4-D grid (W_ref, h0, r_max, mu) of 30**4, 5 vehicles in a sheared Rankine vortex (4.3)–(4.4)."""
    grid = Grid.from_bounds(
        {"W_ref": (10.0, 40.0), "h0": (2.0, 30.0), "r_max": (5_000.0, 40_000.0), "mu": (0.2, 1.0)}, 30
    )
    truth = {"W_ref": 25.7, "h0": 12.0, "r_max": 20_100.0, "mu": 0.6}
    rng = np.random.default_rng(4)
    inputs = [
        {"positions": z, "altitudes": rng.uniform(200.0, 900.0, _N_VEHICLES)}
        for z in _vehicle_positions(rng, 10, 20_000.0)
    ]

    def one_sensor(params, k, *, positions, altitudes):
        return shear_rankine_predict(params, positions=positions[k : k + 1], altitudes=altitudes[k : k + 1])[0]

    entry = _grid_entry(grid, shear_rankine_predict, inputs, truth, one_sensor)
    entry["model"] = "log-shear Rankine vortex, h_ref = 1 km"
    return entry


# ---------------------------------------------------------------------- particle filter
_PF_NAMES = ("y_obs", "x_v", "gamma", "d", "U")
_PF_SENSORS = np.array([0.0 + 0.0j, 2.0 + 0.5j, 2.0 - 0.5j, 4.0 + 0.8j, 4.0 - 0.8j, 6.0 + 0.5j, 6.0 - 0.5j, 8.0 + 0.0j])
_PF_SIGMA = 0.03


def vortex_predict(params: tuple[np.ndarray, ...], *, sensors: np.ndarray = _PF_SENSORS) -> np.ndarray:
    """Reduced vortex-street model (7.32)–(7.33): one point vortex in a uniform stream.

    ``params`` is ``(y_obs, x_v, gamma, d, U)``; the vortex sits at
    ``x_v + i (y_obs + sign(gamma) d / 2)``. Returns the complex velocity
    ``U + i gamma (z - z_v) / (2 pi |z - z_v|**2)`` at each sensor, shape ``(S,) + points``.
    """
    y_obs, x_v, gamma, d, u = params
    zv = x_v + 1j * (y_obs + np.sign(gamma) * d / 2.0)
    rel = as_leading(sensors, params) - zv
    return u + 1j * gamma * rel / (2.0 * np.pi * (rel.real**2 + rel.imag**2 + 1e-6))


def _pf_propagate(x: np.ndarray, dt: float, rng: np.random.Generator, *, u1: float = 0.0) -> np.ndarray:
    x[:, 0] -= u1 * dt  # y_obs' = -u_1
    x[:, 1] += x[:, 4] * dt  # the vortex convects with the stream
    return x


def _loop_weights(particles: np.ndarray, logw: list[float], meas: np.ndarray) -> list[float]:
    """Reference weight update: one particle at a time, pure Python."""
    out = []
    inv2s2 = 0.5 / _PF_SIGMA**2
    sensors = [complex(s) for s in _PF_SENSORS]
    for i in range(particles.shape[0]):
        y_obs, x_v, gamma, d, u = (float(v) for v in particles[i])
        zv = complex(x_v, y_obs + math.copysign(1.0, gamma) * d / 2.0)
        acc = 0.0
        for s, m in zip(sensors, meas):
            rel = s - zv
            pred = u + 1j * gamma * rel / (2.0 * math.pi * (abs(rel) ** 2 + 1e-6))
            acc += abs(pred - m) ** 2
        out.append(logw[i] - inv2s2 * acc)
    top = max(out)
    w = [math.exp(v - top) for v in out]
    total = sum(w)
    return [v / total for v in w]


def _loop_systematic(weights: list[float], u0: float) -> list[int]:
    """Reference systematic resampling with a Python loop."""
    n = len(weights)
    idx = []
    c = weights[0]
    j = 0
    for i in range(n):
        u = (u0 + i) / n
        while u >= c and j < n - 1:
            j += 1
            c += weights[j]
        idx.append(j)
    return idx


@benchmark("particle_filter")
def particle_filter() -> dict:
    """10**4 particles, 5 parameters, 8 complex flow sensors; resampling every step."""
    n, steps = 10_000, 20
    rng = np.random.default_rng(11)
    bounds = {"y_obs": (-1.0, 1.0), "x_v": (-2.0, 10.0), "gamma": (0.2, 2.0), "d": (0.2, 1.5), "U": (0.1, 0.4)}
    truth = np.array([0.2, 1.0, 1.0, 0.8, 0.2])
    meas = []
    x_true = truth.copy()
    for _ in range(steps):
        x_true[1] += x_true[4] * 0.1
        clean = vortex_predict(tuple(np.array([v]) for v in x_true))[:, 0]
        meas.append(clean + rng.normal(0, _PF_SIGMA, 8) + 1j * rng.normal(0, _PF_SIGMA, 8))
    lik = GaussianLikelihood(vortex_predict, sigma=_PF_SIGMA)
    pf = ParticleFilter.uniform(
        bounds,
        n,
        rng=5,
        propagate=_pf_propagate,
        process_std={"y_obs": 0.005, "x_v": 0.005},
        jitter={"gamma": 0.005, "d": 0.002, "U": 0.001},
        constraints={"d": (0.0, np.inf), "U": (0.0, np.inf)},
        ess_threshold=1.0,
    )
    state = {"i": 0}

    def ours() -> None:
        i = state["i"] % steps
        state["i"] += 1
        pf.motion_update(0.1, u1=0.0)
        pf.update(lik, meas[i])

    seconds = best_time(ours, repeat=5, number=steps)

    sub = 1_000
    x_sub = np.array(pf.particles[:sub])
    logw = [0.0] * sub
    urng = np.random.default_rng(1)

    def baseline_subset() -> None:
        w = _loop_weights(x_sub, logw, meas[0])
        _loop_systematic(w, float(urng.random()))

    sub_seconds = best_time(baseline_subset, repeat=3, number=1)
    baseline_seconds = sub_seconds * (n / sub)
    est = pf.history[-1]
    return {
        "seconds": seconds,
        "baseline_seconds": baseline_seconds,
        "ratio": baseline_seconds / seconds,
        "particles": n,
        "parameters": len(_PF_NAMES),
        "sensors": int(_PF_SENSORS.size),
        "per": (
            "step = motion update (propagate + process noise + constraints) + weight update"
            " + systematic resampling + jitter"
        ),
        "baseline": (
            f"per-particle Python loop for the weights and loop-based systematic resampling, measured on "
            f"{sub} particles and extrapolated linearly to {n}"
        ),
        "baseline_subset_seconds": sub_seconds,
        "ess_last": est.ess,
    }
