"""Analyses of a sensor placement on the validation grid (Chapter 7, §7.3).

* one-shot posteriors (Fig 7.7): the grid filter (2.22) from a uniform prior after one update
  with the measurements of the chosen sensors at the truth, for each modality and fused (7.26);
* the modality map (Fig 7.8): the symmetrised KL (7.27) between the flow and the pressure
  likelihoods over a grid of true ``(U, α)``;
* single-sensor optima over the envelope (Figs 7.3–7.4);
* the heuristic placement of §7.3.2 (Fig 7.5) and the KL divergence (7.23) of seeded random
  configurations (Fig 7.6).

The likelihoods are tabulated on the grid by :func:`trajopt.lateral_line.uniform_flow_table`
(the flow is linear in ``U``); the measurements at the truth come from
:class:`trajopt.lateral_line.LateralLine`, a second path through the measurement model (7.14).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from trajopt.errors import ProblemValueError
from trajopt.estimation import Grid, GridFilter, PrecomputedGaussian, symmetric_kl
from trajopt.lateral_line import half_chi2_table, one_shot_kl as _one_shot_kl_kernel, pair_indices

__all__ = ["KL_FLOOR", "validation_grid", "modality_likelihoods", "true_measurements", "one_shot_filters",
           "posterior_summary", "one_shot_posteriors", "modality_map", "crossover_speed", "envelope_optima",
           "max_speed_angle", "heuristic_configuration", "one_shot_kl", "random_lattice", "random_configurations",
           "montecarlo"]

#: Floor of the second density in the symmetrised KL (7.27) so that likelihoods that underflow
#: to zero on part of the grid give finite values.
KL_FLOOR = 1e-15
#: The single-sensor metrics of Figs 7.3–7.4, in the order they are reported.
ENVELOPE_METRICS = ("diag_0", "diag_1", "unobservability_index", "trace", "log_det", "trace_inverse",
                    "condition_number")


# ---------------------------------------------------------------------- one-shot posteriors (Fig 7.7)
def validation_grid(problem) -> Grid:
    """The ``(U [m/s], alpha_deg [deg])`` grid of the one-shot posteriors and the rheotaxis filter."""
    u, a = problem.validation_axes()
    return Grid({"U": u, "alpha_deg": a})


def modality_likelihoods(problem, x: dict) -> dict[str, PrecomputedGaussian]:
    """The flow (7.22)/(7.24) and pressure-difference (7.25) likelihoods of a decision on the grid.

    Returns
    -------
    dict
        ``"flow"`` when ``x`` has flow sensors, ``"pressure"`` when it has two or more
        pressure sensors; each tabulated over the validation grid with the problem's noise.
    """
    shape = validation_grid(problem).shape
    out = {}
    flow_deg = np.asarray(x.get("flow_sensors_deg", ()), dtype=float)
    if flow_deg.size:
        su, sv = np.broadcast_to(np.asarray(problem.flow_sensors.noise, dtype=float), (2,))
        out["flow"] = PrecomputedGaussian(problem.flow_table(flow_deg), su, sigma_imag=sv, points_shape=shape)
    press_deg = np.asarray(x.get("pressure_sensors_deg", ()), dtype=float)
    if press_deg.size > 1:
        t = problem.flow_table(press_deg, kind="pressure")
        i, j = pair_indices(press_deg.size)
        out["pressure"] = PrecomputedGaussian(t[i] - t[j], problem.pressure_sensors.sigma, points_shape=shape)
    return out


def true_measurements(problem, x: dict, U: float, alpha_deg: float) -> dict[str, np.ndarray]:
    """Noise-free flow measurements and pressure differences (7.14) of ``x`` at ``(U, α)``."""
    line = problem.lateral_line(x)
    flow = problem.flow_model()
    theta = np.array([U, np.deg2rad(alpha_deg)])
    out = {}
    if line.n_flow:
        out["flow"] = line.flow_measurements(flow, theta)
    if line.n_pressure > 1:
        out["pressure"] = line.pressure_differences(flow, theta)
    return out


def one_shot_filters(problem, x: dict, truth: tuple[int, int] | None = None,
                     likelihoods: dict[str, PrecomputedGaussian] | None = None) -> dict[str, GridFilter]:
    """One update of the grid filter from a uniform prior per modality, and fused (7.26).

    Parameters
    ----------
    truth : (int, int), optional
        Grid multi-index of the true ``(U, α)`` (default: the operating point).
    likelihoods : dict, optional
        :func:`modality_likelihoods` of ``x``, when already built.
    """
    grid = validation_grid(problem)
    lik = modality_likelihoods(problem, x) if likelihoods is None else likelihoods
    node = grid.values_at(problem.truth_index() if truth is None else truth)
    beta = true_measurements(problem, x, node["U"], node["alpha_deg"])
    out = {name: GridFilter(grid).update(lik[name], beta[name]) for name in lik}
    if len(lik) == 2:
        out["fused"] = GridFilter(grid).update([lik[name].observe(beta[name]) for name in lik])
    return out


def posterior_summary(filt: GridFilter, truth: tuple[int, int]) -> dict:
    """KL(δ_truth ‖ p) (7.23), entropy, mode, spread and the mode's offset from the truth in cells."""
    mode = filt.map_estimate()
    std = filt.std()
    offset = np.subtract(filt.map_index(), truth)
    return {"kl_from_delta": float(-filt.log_posterior[truth]), "entropy": filt.entropy(),
            "mode_U": mode["U"], "mode_alpha_deg": mode["alpha_deg"], "std_U": std["U"],
            "std_alpha_deg": std["alpha_deg"], "mode_offset_cells": [int(v) for v in offset]}


def one_shot_posteriors(problem, x: dict) -> dict:
    """Summaries (:func:`posterior_summary`) of the flow / pressure / fused posteriors at the truth."""
    truth = problem.truth_index()
    return {k: posterior_summary(f, truth) for k, f in one_shot_filters(problem, x).items()}


# ---------------------------------------------------------------------- the modality map (Fig 7.8)
def modality_map(problem, flow_deg, pressure_deg, U_values=None, alpha_deg_values=None) -> dict:
    """Symmetrised KL (7.27) between the flow and the pressure likelihoods over true ``(U, α)``.

    For every true ``(U, α)`` of the map (snapped to the nearest validation-grid node) the
    noise-free one-shot likelihoods of the two modalities on the validation grid are compared.

    Returns
    -------
    dict
        ``U``, ``alpha_deg`` (the nodes used) and ``kl_sym``, shape (len(U), len(alpha_deg)), nats.
    """
    u, a = problem.validation_axes()
    mu = problem.validation.kl_map_U.values() if U_values is None else np.asarray(U_values, dtype=float)
    ma = problem.validation.kl_map_alpha_deg.values() if alpha_deg_values is None else np.asarray(alpha_deg_values, dtype=float)
    iu = [int(np.argmin(np.abs(u - v))) for v in mu]
    ia = [int(np.argmin(np.abs(a - v))) for v in ma]
    x = {"flow_sensors_deg": tuple(flow_deg), "pressure_sensors_deg": tuple(pressure_deg)}
    lik = modality_likelihoods(problem, x)
    if set(lik) != {"flow", "pressure"}:
        raise ProblemValueError("pressure_sensors.n", "the modality map needs flow sensors and two or more pressure sensors")
    kl = np.empty((len(iu), len(ia)))
    for p, i in enumerate(iu):
        for q, j in enumerate(ia):
            f = one_shot_filters(problem, x, truth=(i, j), likelihoods=lik)
            kl[p, q] = symmetric_kl(f["flow"].log_posterior, f["pressure"].log_posterior, log=True, eps=KL_FLOOR)
    return {"U": u[iu].tolist(), "alpha_deg": a[ia].tolist(), "kl_sym": kl}


def crossover_speed(kl_map: dict, threshold: float = 0.5) -> float | None:
    """Lowest map speed at which the α-averaged symmetrised KL exceeds ``threshold`` nats
    (linear interpolation between map speeds); None if it never does."""
    u = np.asarray(kl_map["U"])
    m = np.asarray(kl_map["kl_sym"]).mean(axis=1)
    above = np.flatnonzero(m > threshold)
    if above.size == 0:
        return None
    i = int(above[0])
    if i == 0:
        return float(u[0])
    return float(u[i - 1] + (threshold - m[i - 1]) * (u[i] - u[i - 1]) / (m[i] - m[i - 1]))


# ---------------------------------------------------------------------- Figs 7.3–7.4
def _angular_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``|a − b|`` on the circle, degrees."""
    return np.abs(np.angle(np.exp(1j * np.deg2rad(a - b)), deg=True))


def envelope_optima(problem, U_values=(0.01, 0.15, 0.3, 0.6), alpha_deg_values=None) -> dict:
    """Best single-sensor polar angle of every metric over an envelope (Figs 7.3–7.4).

    Returns
    -------
    dict
        ``alpha_deg``, ``U``; per metric the best angle at every (U, α) (degrees); the
        maximum-flowspeed angle on the same candidates; the largest deviations (degrees) from
        the maximum-speed point (W(1,1)) and from the nose (the others).
    """
    from trajopt.observability.gramian import metric, metric_sense
    from trajopt.lateral_line import flow_sensor_information, sensor_tips

    alphas = np.arange(-15.0, 15.0 + 1e-9, 1.0) if alpha_deg_values is None else np.asarray(alpha_deg_values, dtype=float)
    us = np.asarray(U_values, dtype=float)
    uu, aa = np.meshgrid(us, np.deg2rad(alphas), indexing="ij")
    th = np.stack([uu.ravel(), aa.ravel()], axis=-1)
    fs = problem.flow_sensors
    cand = fs.candidates.angles()
    w = flow_sensor_information(problem.flow_model(), cand, sigma=fs.noise, length=fs.length,
                                measurement=fs.measurement, theta=th, parameterisation=problem.objective.parameterisation)
    tips, _, _ = sensor_tips(problem.build_foil(), cand, fs.length)
    speed = np.abs(problem.flow_model().velocity(np.broadcast_to(tips, (th.shape[0], tips.size)), th))
    out = {"U": us.tolist(), "alpha_deg": alphas.tolist(), "metrics": {},
           "max_speed_deg": cand[np.argmax(speed, axis=1)].reshape(uu.shape).tolist()}
    for m in ENVELOPE_METRICS:
        worst = np.inf if metric_sense(m) == "min" else -np.inf
        v = np.asarray(metric(w, m, problem.objective.rtol))
        v = np.where(np.isfinite(v), v, worst)
        best = cand[np.argmin(v, axis=1) if metric_sense(m) == "min" else np.argmax(v, axis=1)].reshape(uu.shape)
        if m == "diag_0":  # distance to the nearest maximum-speed candidate (two tie at α = 0 by symmetry)
            near_max = speed >= (1.0 - 1e-9) * speed.max(axis=1, keepdims=True)
            gap = _angular_distance(best.reshape(-1, 1), cand[None, :])
            dev = np.where(near_max, gap, np.inf).min(axis=1).reshape(uu.shape)
        else:
            dev = _angular_distance(best, 180.0)
        out["metrics"][m] = {"best_deg": best.tolist(), "max_deviation_deg": float(dev.max()),
                             "reference": "maximum-flowspeed point" if m == "diag_0" else "nose (180°)"}
    return out


# ---------------------------------------------------------------------- the heuristic (Fig 7.5)
def max_speed_angle(problem, alpha_deg: float, *, upper: bool = True, U: float | None = None) -> float:
    """Polar angle (deg) of the fastest flow a sensor length from the surface, on one side.

    The maximiser of ``|f|`` at the sensor tips over one side (upper: 0°–180°), on a 0.05°
    lattice refined by a bounded scalar search.
    """
    from scipy.optimize import minimize_scalar

    foil = problem.build_foil()
    flow = problem.flow_model(U=U, alpha_deg=alpha_deg)
    length = problem.flow_sensors.length

    def neg_speed(phi):
        return -float(np.abs(flow.velocity(foil.offset_point(np.atleast_1d(phi), length)))[0])

    lo, hi = (1.0, 179.95) if upper else (180.05, 359.0)
    lattice = np.arange(lo, hi, 0.05)
    sp = np.abs(flow.velocity(foil.offset_point(lattice, length)))
    i = int(np.argmax(sp))
    a, b = lattice[max(i - 1, 0)], lattice[min(i + 1, lattice.size - 1)]
    res = minimize_scalar(neg_speed, bounds=(a, b), method="bounded", options={"xatol": 1e-6})
    return float(res.x)


def heuristic_configuration(problem, n: int | None = None, alpha_step_deg: float | None = None) -> tuple[float, ...]:
    """The §7.3.2 placement (Fig 7.5): one sensor at the nose and ``n − 1`` in symmetric pairs.

    Pair ``k = 1 … (n−1)/2`` sits at ``±φ*(k Δα)``, ``φ*`` the maximum-flowspeed angle at
    angle of attack ``k Δα`` with ``Δα = 15°/n`` ("angles of attack in 15°/N_f intervals");
    its mirror image serves ``−k Δα``.

    Returns
    -------
    tuple of float
        Polar angles in degrees, the nose first (180°), then upper/lower pairs.
    """
    n = problem.flow_sensors.n if n is None else int(n)
    if n < 1 or n % 2 == 0:
        raise ProblemValueError("flow_sensors.n", f"the heuristic of §7.3.2 needs an odd number of sensors, got {n}")
    step = 15.0 / n if alpha_step_deg is None else float(alpha_step_deg)
    out = [180.0]
    for k in range(1, (n - 1) // 2 + 1):
        phi = max_speed_angle(problem, k * step, upper=True)
        out += [phi, 360.0 - phi]
    return tuple(out)


# ---------------------------------------------------------------------- the Monte Carlo (Fig 7.6)
def one_shot_kl(problem, configurations: list | np.ndarray, angles: np.ndarray | None = None) -> np.ndarray:
    """KL(δ_truth ‖ posterior) (7.23) of flow-sensor configurations, nats (Fig 7.6).

    Parameters
    ----------
    configurations : array of int, shape (C, n), or list of angle tuples when ``angles`` is None
    angles : ndarray, shape (S,), optional
        The candidate angles the indices refer to.
    """
    if angles is None:
        cfg = [np.asarray(c, dtype=float) for c in configurations]
        angles = np.unique(np.concatenate(cfg))
        idx = np.array([[int(np.searchsorted(angles, v)) for v in c] for c in cfg])
    else:
        idx = np.asarray(configurations, dtype=np.int64)
    truth = problem.truth_index()
    table = half_chi2_table(problem.flow_table(np.asarray(angles)), truth, problem.flow_sensors.noise)
    u, a = problem.validation_axes()
    return _one_shot_kl_kernel(table, idx, int(np.ravel_multi_index(truth, (u.size, a.size))))


def random_lattice(problem) -> np.ndarray:
    """The lattice random configurations are drawn from, degrees (the slots themselves for slots)."""
    c = problem.flow_sensors.candidates
    if c.arc is None:
        return c.angles()
    step = problem.validation.random_lattice_deg
    n = int(math.floor((c.arc.stop - c.arc.start) / step + 1e-9)) + 1
    return c.arc.start + step * np.arange(n)


def random_configurations(problem, n_configs: int | None = None, seed: int | None = None) -> np.ndarray:
    """Indices into :func:`random_lattice` of seeded random configurations, shape (C, N_f)."""
    n_configs = problem.validation.n_random if n_configs is None else int(n_configs)
    rng = np.random.default_rng(problem.validation.seed if seed is None else seed)
    size = random_lattice(problem).size
    k = problem.flow_sensors.n
    if not 1 <= k <= size:
        raise ProblemValueError("flow_sensors.n", f"random configurations need 1 <= n <= {size} lattice angles")
    idx = rng.integers(0, size, size=(n_configs, k))
    srt = np.sort(idx, axis=1)
    for row in np.flatnonzero((np.diff(srt, axis=1) == 0).any(axis=1)):  # rows with a repeated angle
        idx[row] = rng.choice(size, k, replace=False)
    return idx


@functools.lru_cache(maxsize=4)
def _montecarlo_cached(problem, design_key: tuple):
    kl_random = one_shot_kl(problem, random_configurations(problem), random_lattice(problem))
    heur = heuristic_configuration(problem) if problem.flow_sensors.n % 2 == 1 else None
    kl_heur = float(one_shot_kl(problem, [heur])[0]) if heur is not None else None
    kl_design = float(one_shot_kl(problem, [design_key])[0]) if design_key else None
    return kl_random, heur, kl_heur, kl_design


def montecarlo(problem, design_deg=()) -> dict:
    """KL of seeded random configurations, the heuristic and a design (Fig 7.6).

    Returns
    -------
    dict
        ``kl_random`` (ndarray, nats), ``heuristic_deg``, ``kl_heuristic``, ``kl_design``,
        and the fractions of random configurations each beats (strictly larger KL).
    """
    kl_random, heur, kl_heur, kl_design = _montecarlo_cached(problem, tuple(float(v) for v in design_deg))
    out = {"kl_random": kl_random, "heuristic_deg": heur, "kl_heuristic": kl_heur, "kl_design": kl_design,
           "n_random": int(kl_random.size), "seed": problem.validation.seed,
           "lattice_deg": problem.validation.random_lattice_deg}
    if kl_heur is not None:
        out["heuristic_beats"] = float(np.mean(kl_random > kl_heur))
    if kl_design is not None:
        out["design_beats"] = float(np.mean(kl_random > kl_design))
    return out
