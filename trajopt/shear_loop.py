"""Closed loop of §4.3–4.4: speed-regulated formations in a shear flow, optionally estimated.

Each step the vehicles measure their ground velocity ``s e^{iγ}``; a steering law gives the
course rate ``ν`` ((3.55) or (4.29)), a speed law the speed rate ``ξ`` ((4.19) or (4.22));
(4.11) turns ``ν`` into the turn rate ``u1``, (4.12)/(4.14) turn ``ξ`` into the desired climb
rate ``z2^d`` and (4.25) into the vertical acceleration ``u2`` (limited by (4.2)). The flow in
the mappings is the control model: the truth, or the grid filter's estimate refreshed every
``estimate_every`` seconds from noisy flow measurements (4.32). The vehicles obey (4.5), or,
with an :class:`~trajopt.vehicles.aerosonde.Aerosonde`, (4.1) with a varying airspeed.
The laws assume (4.5): they are fed the nominal flow-relative speeds ``v_0,k``, so that with
the Aerosonde model the airspeed's sag in a climb does not feed back into the speed loop (it
shows up as a ground-speed error instead). Integration is fixed-step RK4
(:func:`trajopt.simulate.rk4_step`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from trajopt.control.speed_regulation import ClimbRateControl
from trajopt.errors import ProblemValueError
from trajopt.flows.shear import LogShearFlow
from trajopt.shear_estimation import SHEAR_PARAMETERS, ShearFlowEstimator
from trajopt.simulate import rk4_step
from trajopt.vehicles.aerosonde import Aerosonde
from trajopt.vehicles.shear3d import (FlowSample, ShearParticles, desired_climb_rate, flow_and_derivatives, sample_flow,
                                      speed_rate_coefficients, total_velocity, turn_rate_from_course_rate)

__all__ = ["ShearController", "ShearTrace", "ShearStart", "fly_shear"]

Steering = Callable[[NDArray, NDArray, NDArray], NDArray]
SpeedLaw = Callable[[NDArray], NDArray]


@dataclass(frozen=True)
class ShearStart:
    """Initial state: positions (complex, m), headings θ (rad), altitudes (m), climb rates (m/s)."""

    r: NDArray
    theta: NDArray
    z1: NDArray
    z2: NDArray

    def __post_init__(self) -> None:
        n = np.shape(self.r)
        for name in ("theta", "z1", "z2"):
            if np.shape(getattr(self, name)) != n:
                raise ProblemValueError(name, f"must have one entry per vehicle {n}, got {np.shape(getattr(self, name))}")


@dataclass(frozen=True)
class ShearController:
    """Steering, speed and climb-rate laws with the mappings (4.11), (4.14).

    ``altitude_band`` (m) keeps the desired climb rate from carrying a vehicle below its low
    end or above its high end (the log profile (4.4) only holds above ``h0``).
    """

    steering: Steering
    speed: SpeedLaw
    climb: ClimbRateControl
    altitude_band: tuple[float, float] = (100.0, 5000.0)

    def __post_init__(self) -> None:
        lo, hi = self.altitude_band
        if not 0 < lo < hi:
            raise ProblemValueError("altitude_band", f"need 0 < low < high, got {self.altitude_band}")

    def __call__(self, model: LogShearFlow, v: NDArray, r: NDArray, theta: NDArray, z1: NDArray, z2: NDArray,
                 z2_max: float, truth: LogShearFlow,
                 f_true: NDArray | None = None) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray]:
        """``(u1, u2, z2^d, s, e^{iγ})``: ground velocity from ``truth`` (or its value ``f_true`` at
        the vehicles), mappings from ``model``."""
        if f_true is None:
            f_true = truth.velocity(r, altitude=z1)
        s, e = total_velocity(v, theta, f_true)
        nu = self.steering(r, e, s)
        xi = self.speed(s)
        if model is truth:
            f, fx, fy, fz = flow_and_derivatives(model, r, z1)
            fs = FlowSample(f=f_true, d_gamma=fx * e.real + fy * e.imag, f_z=fz)
        else:
            fs = sample_flow(model, r, z1, e)
        u1 = turn_rate_from_course_rate(nu, s, e, z2, fs)
        a, b = speed_rate_coefficients(nu, s, e, fs)
        zd = desired_climb_rate(xi, a, b, z2_max)
        lo, hi = self.altitude_band
        zd = np.where(z1 <= lo, np.maximum(zd, 0.0), np.where(z1 >= hi, np.minimum(zd, 0.0), zd))
        return u1, self.climb(zd, z2), zd, s, e


@dataclass
class ShearTrace:
    """Recorded traces (every ``record_every`` steps) and the estimator's history (MAP estimates,
    marginals per update, grid axes and the final 95 % credible intervals)."""

    t: NDArray
    r: NDArray
    z1: NDArray
    z2: NDArray
    speed: NDArray
    course: NDArray
    airspeed: NDArray
    climb_error: NDArray
    estimate_t: NDArray = field(default_factory=lambda: np.zeros(0))
    estimates: dict = field(default_factory=dict)
    marginals: dict = field(default_factory=dict)
    axes: dict = field(default_factory=dict)
    intervals: dict = field(default_factory=dict)


def fly_shear(vehicles: ShearParticles, controller: ShearController, start: ShearStart, *, t_final: float,
              dt: float, record_every: int = 10, aerosonde: Aerosonde | None = None,
              estimator: ShearFlowEstimator | None = None, estimate_every: float = 180.0,
              vertical_noise: float = 0.0, seed: int = 0) -> ShearTrace:
    """Fly the closed loop and record it.

    Parameters
    ----------
    vehicles : ShearParticles
        The truth flow and the vehicle limits (4.2), (4.5).
    controller : ShearController
        Laws and mappings.
    start : ShearStart
        Initial state; altitudes must be above ``h0``.
    t_final, dt : float
        Duration and RK4 step (s), > 0.
    record_every : int
        Steps between recorded samples.
    aerosonde : Aerosonde, optional
        Airspeed dynamics (4.1) instead of the constant speed of (4.5).
    estimator : ShearFlowEstimator, optional
        Grid filter whose MAP estimate replaces the truth in the mappings; updated every
        ``estimate_every`` s (from t = 0) with flow noise of its ``sigma``.
    vertical_noise : float
        Standard deviation (m/s) of a random vertical wind, redrawn every ``estimate_every`` s.
    seed : int
        Random seed of the noise.
    """
    if not (t_final > 0 and dt > 0):
        raise ProblemValueError("dt", f"t_final and dt must be > 0, got {t_final}, {dt}")
    if not estimate_every > 0:
        raise ProblemValueError("estimate_every", f"must be > 0, got {estimate_every}")
    vehicles.check_altitudes(start.z1, "start.altitude")
    rng = np.random.default_rng(seed)
    truth = vehicles.flow
    n = np.size(start.r)
    z2_max = vehicles.climb_rate_max
    v0 = np.broadcast_to(np.asarray(vehicles.speed, dtype=float), (n,)).copy()
    state = (np.asarray(start.r, complex).copy(), np.asarray(start.theta, float).copy(),
             np.asarray(start.z1, float).copy(), np.asarray(start.z2, float).copy(), v0.copy())
    model = truth
    filt = lik = None
    if estimator is not None:
        filt, lik = estimator.filter(), estimator.likelihood()
    gust = np.zeros(n)

    def rhs(t, x):
        r, th, z1, z2, v = x
        f_true, _, _, _ = flow_and_derivatives(truth, r, z1)
        u1, u2, _, _, _ = controller(model, v0, r, th, z1, z2, z2_max, truth, f_true)
        dr, dth, dz1, dz2 = vehicles.rhs(r, th, z1, z2, u1, u2, gust, v, f_true)
        dv = aerosonde.airspeed_rate(v, z2) if aerosonde is not None else np.zeros_like(v)
        return dr, dth, dz1, dz2, dv

    steps = int(round(t_final / dt))
    every = max(1, int(round(estimate_every / dt)))
    rec: dict[str, list] = {k: [] for k in ("t", "r", "z1", "z2", "speed", "course", "airspeed", "climb_error")}
    est_t: list[float] = []
    est: dict[str, list] = {p: [] for p in SHEAR_PARAMETERS}
    marg: dict[str, list] = {p: [] for p in SHEAR_PARAMETERS}

    for k in range(steps + 1):
        t = k * dt
        if k % every == 0:
            if vertical_noise > 0:
                gust = rng.normal(0.0, vertical_noise, n)
            if filt is not None:
                r, _, z1, _, _ = state
                clean = truth.velocity(r, altitude=z1)
                noise = rng.normal(0.0, estimator.sigma[0], n) + 1j * rng.normal(0.0, estimator.sigma[1], n)
                filt.update(lik, clean + noise, positions=r, altitudes=z1)
                m = filt.map_estimate()
                model = estimator.flow_of(m)
                est_t.append(t)
                for p in SHEAR_PARAMETERS:
                    est[p].append(m[p])
                    marg[p].append(filt.marginal(p))
        if k % record_every == 0 or k == steps:
            r, th, z1, z2, v = state
            _, _, zd, _, _ = controller(model, v0, r, th, z1, z2, z2_max, truth)
            s, e = total_velocity(v, th, truth.velocity(r, altitude=z1))
            for key, val in (("t", t), ("r", r), ("z1", z1), ("z2", z2), ("speed", s), ("course", np.angle(e)),
                             ("airspeed", v), ("climb_error", zd - z2)):
                rec[key].append(np.copy(val))
        if k == steps:
            break
        state = rk4_step(rhs, t, state, dt)
        if not all(np.all(np.isfinite(a)) for a in state):
            raise FloatingPointError(f"the closed loop diverged at t = {t + dt:g} s")
        if np.any(state[2] <= truth.h0):
            raise FloatingPointError(f"a vehicle descended to the roughness height h0 = {truth.h0} m at t = {t + dt:g} s")
    trace = ShearTrace(**{k: np.asarray(v) for k, v in rec.items()})
    if filt is not None:
        trace.estimate_t = np.asarray(est_t)
        trace.estimates = {p: np.asarray(v) for p, v in est.items()}
        trace.marginals = {p: np.asarray(v) for p, v in marg.items()}
        trace.axes = {p: np.asarray(filt.grid.axes[filt.grid.axis_index(p)]) for p in SHEAR_PARAMETERS}
        trace.intervals = {p: tuple(float(b) for b in filt.credible_interval(p, 0.95)) for p in SHEAR_PARAMETERS}
    return trace
