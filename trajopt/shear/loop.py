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
(:func:`trajopt.simulate.rk4_step`); for the configuration of Figs 4.5/4.6 (splay steering
(4.29), speed consensus (4.22), climb control (4.25), sheared Rankine vortex) each step is one
compiled call that fuses the same laws (``fly_shear(compiled=...)``), held to the numpy laws
by the tests.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from trajopt.control.speed_regulation import ClimbRateControl, SpeedConsensus
from trajopt.control.splay import PhasePotential, SplaySteering
from trajopt.errors import ProblemValueError
from trajopt.flows.rankine import RankineVortex
from trajopt.flows.shear import LogShearFlow
from trajopt.shear.estimation import SHEAR_PARAMETERS, ShearFlowEstimator
from trajopt.simulate import rk4_step
from trajopt.vehicles.aerosonde import Aerosonde
from trajopt.vehicles.shear3d import (FlowSample, ShearParticles, desired_climb_rate, flow_and_derivatives, sample_flow,
                                      speed_rate_coefficients, total_velocity, turn_rate_from_course_rate)
from trajopt.jit import njit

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
    marginals per update, grid axes and the final 95 % credible intervals).

    ``climb_demand_rate`` (m/s², per sample and vehicle) is the largest ``|Δz2^d|/dt`` over the
    steps since the previous sample: the rate of the desired climb rate (4.14) on which the
    climb-rate error of (4.25) depends, ``λ̇ = ż2^d − K_λ λ`` (4.26), so that
    ``|λ| → ≤ sup|ż2^d| / K_λ``; Propositions 1–2 assume ``sup|ż2^d| ≤ z2_max``.
    """

    t: NDArray
    r: NDArray
    z1: NDArray
    z2: NDArray
    speed: NDArray
    course: NDArray
    airspeed: NDArray
    climb_error: NDArray
    climb_demand_rate: NDArray = field(default_factory=lambda: np.zeros(0))
    estimate_t: NDArray = field(default_factory=lambda: np.zeros(0))
    estimates: dict = field(default_factory=dict)
    marginals: dict = field(default_factory=dict)
    axes: dict = field(default_factory=dict)
    intervals: dict = field(default_factory=dict)



def _rankine_parameters(flow: LogShearFlow) -> NDArray | None:
    """``(W_ref, h0, h_ref, r_max, v_max, μ)`` of a sheared Rankine vortex, or None for another flow."""
    hor = flow.horizontal
    if type(flow) is not LogShearFlow or type(hor) is not RankineVortex:
        return None
    return np.array([flow.w_ref, flow.h0, flow.h_ref, hor.r_max, hor.v_max, hor.mu], dtype=float)


def _compiled_inputs(vehicles: ShearParticles, controller: ShearController, aerosonde: Aerosonde | None,
                     n: int) -> dict | None:
    """The compiled step's fixed inputs, or None where the configuration is not the one it fuses."""
    st, sp = controller.steering, controller.speed
    truth = _rankine_parameters(vehicles.flow)
    if (truth is None or type(st) is not SplaySteering or type(sp) is not SpeedConsensus
            or type(controller.climb) is not ClimbRateControl
            or (st.phase is not None and type(st.phase) is not PhasePotential)):
        return None
    lo, hi = controller.altitude_band
    ctl = np.array([st.omega0, st.center.real, st.center.imag, st.gain, st.phase_weight if st.phase is not None else 0.0,
                    st.nu_max, sp.reference, sp.gain, controller.climb.gain, vehicles.climb_rate_max,
                    vehicles.turn_rate_max, lo, hi], dtype=float)
    harmonics = st.phase.coefficients if st.phase is not None else np.zeros(0)
    a_steer = np.ones(n) if st.informed is None else np.asarray(st.informed, dtype=float).reshape(n)
    a_speed = np.ones(n) if sp.informed is None else np.asarray(sp.informed, dtype=float).reshape(n)
    if aerosonde is None:
        aero = np.zeros(10)
    else:
        a = aerosonde
        aero = np.array([1.0, a.mass, a.wing_area, a.air_density, a.cd0, a.induced_drag, a.cruise_speed, a.gravity,
                         a.speed_hold_gain, a.max_thrust], dtype=float)
    return {"truth": truth, "ctl": ctl, "a_steer": a_steer, "a_speed": a_speed,
            "harmonics": np.ascontiguousarray(harmonics, dtype=float), "aero": aero}


def fly_shear(vehicles: ShearParticles, controller: ShearController, start: ShearStart, *, t_final: float,
              dt: float, record_every: int = 10, aerosonde: Aerosonde | None = None,
              estimator: ShearFlowEstimator | None = None, estimate_every: float = 180.0,
              vertical_noise: float = 0.0, seed: int = 0, compiled: bool | None = None) -> ShearTrace:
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
    compiled : bool, optional
        Integrate with the compiled step (one fused RK4 step of the whole loop) instead of the
        numpy laws: None (default) where the configuration is the one it fuses — splay steering
        (4.29), speed consensus (4.22), climb control (4.25) in a sheared Rankine vortex, with or
        without (4.1) — True to require it, False for the numpy path.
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

    stage_zd: list[NDArray] = []  # z2^d at each RK4 stage of the current step; the first is at (t, state)

    def rhs(t, x):
        r, th, z1, z2, v = x
        f_true, _, _, _ = flow_and_derivatives(truth, r, z1)
        u1, u2, zd, _, _ = controller(model, v0, r, th, z1, z2, z2_max, truth, f_true)
        stage_zd.append(zd)
        dr, dth, dz1, dz2 = vehicles.rhs(r, th, z1, z2, u1, u2, gust, v, f_true)
        dv = aerosonde.airspeed_rate(v, z2) if aerosonde is not None else np.zeros_like(v)
        return dr, dth, dz1, dz2, dv

    fused = _compiled_inputs(vehicles, controller, aerosonde, n) if compiled is not False else None
    if compiled and fused is None:
        raise ProblemValueError("compiled", "the compiled step fuses splay steering, speed consensus and climb control "
                                            "in a sheared Rankine vortex; use compiled=False for this loop")
    zd_step = np.zeros(n)

    steps = int(round(t_final / dt))
    every = max(1, int(round(estimate_every / dt)))
    rec: dict[str, list] = {k: [] for k in ("t", "r", "z1", "z2", "speed", "course", "airspeed", "climb_error",
                                            "climb_demand_rate")}
    zd_prev: NDArray | None = None
    demand = np.zeros(n)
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
                             ("airspeed", v), ("climb_error", zd - z2), ("climb_demand_rate", demand)):
                rec[key].append(np.copy(val))
            demand = np.zeros(n)
        if k == steps:
            break
        if fused is not None:
            model_par = fused["truth"] if model is truth else _rankine_parameters(model)
            state = tuple(np.array(a, copy=True) for a in state)
            _closed_loop_rk4(*state, dt, fused["truth"], model_par, model is truth, fused["ctl"], fused["a_steer"],
                             fused["a_speed"], fused["harmonics"], v0, np.ascontiguousarray(gust, dtype=float),
                             fused["aero"], zd_step)
            zd_now = zd_step.copy()
        else:
            stage_zd.clear()
            state = rk4_step(rhs, t, state, dt)
            zd_now = stage_zd[0]
        if zd_prev is not None:
            demand = np.maximum(demand, np.abs(zd_now - zd_prev) / dt)
        zd_prev = zd_now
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


# ---------------------------------------------------------------------- compiled closed loop
# The same closed loop as ``ShearController`` + ``ShearParticles.rhs`` + ``Aerosonde.airspeed_rate``
# for the configuration of Figs 4.5/4.6 (splay steering (4.29), speed consensus (4.22), climb
# control (4.25), sheared Rankine truth and model), fused into one RK4 step over the vehicles.
# tests/test_shear.py holds it to the numpy path above.

@njit(cache=True, nogil=True)
def _sheared_rankine(x, y, z1, par):
    """``(f, ∂f/∂x, ∂f/∂y, ∂f/∂z1)`` of (4.3)–(4.4) with the Rankine vortex (3.34);
    ``par = (W_ref, h0, h_ref, r_max, v_max, μ)``."""
    w_ref, h0, h_ref, r_max, v_max, mu = par[0], par[1], par[2], par[3], par[4], par[5]
    rho2 = x * x + y * y
    rho = np.sqrt(rho2)
    if rho > r_max:
        g = (v_max / r_max) * (rho / r_max) ** (-1.0 - mu)
        w = (1.0 + mu) / rho2
    else:
        g = v_max / r_max
        w = 0.0
    u, v = -g * y, g * x
    ux, uy, vx, vy = g * w * x * y, -g * (1.0 - w * y * y), g * (1.0 - w * x * x), -g * w * x * y
    lg = np.log(h_ref / h0)
    vert = w_ref * np.log(z1 / h0) / lg
    dz = w_ref / (z1 * lg)
    return (complex(vert * u, vert * v), complex(vert * ux, vert * vx), complex(vert * uy, vert * vy),
            complex(dz * u, dz * v))


@njit(cache=True, nogil=True)
def _inner(a, b):
    return a.real * b.real + a.imag * b.imag


@njit(cache=True, nogil=True)
def _closed_loop_rhs(r, th, z1, z2, v, truth, model, same_model, ctl, a_steer, a_speed, harmonics, v0, gust, aero, dr,
                     dth, dz1, dz2, dv, zd_out):
    """Derivatives of ``(r, θ, z1, z2, v)`` and ``z2^d`` into the output arrays.

    ``ctl = (ω0, Re c0, Im c0, K_γ, w, ν_max, s0, K_sp, K_λ, z2_max, u1_max, band_lo, band_hi)``;
    ``aero = (on, m, S, ρ, C_D0, k, v_cruise, g, K_T, T_max)``.
    """
    n = r.size
    w0, c0, k_gamma, w_phase, nu_max = ctl[0], complex(ctl[1], ctl[2]), ctl[3], ctl[4], ctl[5]
    s0, k_sp, k_lam, z2_max, u1_max, lo, hi = ctl[6], ctl[7], ctl[8], ctl[9], ctl[10], ctl[11], ctl[12]
    f_true = np.empty(n, np.complex128)
    s = np.empty(n)
    e = np.empty(n, np.complex128)
    c = np.empty(n, np.complex128)
    cbar = 0j
    sbar = 0.0
    for k in range(n):
        f, _, _, _ = _sheared_rankine(r[k].real, r[k].imag, z1[k], truth)
        f_true[k] = f
        wv = v0[k] * complex(np.cos(th[k]), np.sin(th[k])) + f  # (4.6)-(4.7) with the nominal v_0,k
        s[k] = abs(wv)
        e[k] = wv / s[k] if s[k] > 0 else wv
        c[k] = r[k] + 1j * e[k] / w0  # (3.49)
        cbar += c[k]
        sbar += s[k]
    cbar /= n
    sbar /= n
    m_harm = harmonics.size
    p = np.zeros(m_harm, np.complex128)
    for j in range(m_harm):
        for k in range(n):
            p[j] += e[k] ** (j + 1)
        p[j] /= (j + 1) * n
    for k in range(n):
        term = s[k] * _inner(e[k], c[k] - cbar) + a_steer[k] * s[k] * _inner(e[k], c[k] - c0)
        grad = 0.0
        for j in range(m_harm):
            grad -= harmonics[j] * (np.conj(p[j]) * e[k] ** (j + 1)).imag
        term -= (w_phase / w0) * s[k] * grad
        nu = min(max(w0 * s[k] * (1.0 + k_gamma * term), -nu_max), nu_max)  # (4.29)
        xi = k_sp * (a_speed[k] * (s0 - s[k]) + (sbar - s[k]))  # (4.22)
        if same_model:
            _, fx, fy, fz = _sheared_rankine(r[k].real, r[k].imag, z1[k], truth)
            fm = f_true[k]
        else:
            fm, fx, fy, fz = _sheared_rankine(r[k].real, r[k].imag, z1[k], model)
        ek = e[k]
        iek = 1j * ek
        dg = fx * ek.real + fy * ek.imag
        den = 1.0 - _inner(fm, ek) / s[k]
        u1 = (nu - _inner(dg, iek) - _inner(fz, iek) * z2[k] / s[k]) / den  # (4.11)
        a = s[k] * _inner(dg, ek) + _inner(fm, iek) * (nu - _inner(dg, iek)) / den  # (4.12)
        b = _inner(fz, ek) - _inner(fm, iek) * _inner(fz, iek) / (s[k] - _inner(fm, ek))
        zd = (xi - a) / b if abs(b) > 1e-12 else 0.0  # (4.14)
        zd = min(max(zd, -z2_max), z2_max)
        if z1[k] <= lo:
            zd = max(zd, 0.0)
        elif z1[k] >= hi:
            zd = min(zd, 0.0)
        u2 = k_lam * (zd - z2[k])  # (4.25)
        if (z2[k] >= z2_max and u2 > 0) or (z2[k] <= -z2_max and u2 < 0):  # (4.2)
            u2 = 0.0
        zd_out[k] = zd
        dr[k] = v[k] * complex(np.cos(th[k]), np.sin(th[k])) + f_true[k]  # (4.5)
        dth[k] = min(max(u1, -u1_max), u1_max)
        dz1[k] = z2[k] + gust[k]
        dz2[k] = u2
        if aero[0] > 0:  # (4.1)
            mass, area, rho, cd0, kind, vc, grav, k_t, t_max = (aero[1], aero[2], aero[3], aero[4], aero[5], aero[6],
                                                               aero[7], aero[8], aero[9])
            q = 0.5 * rho * v[k] * v[k] * area
            cl = mass * grav / q
            drag = q * (cd0 + kind * cl * cl)
            qc = 0.5 * rho * vc * vc * area
            clc = mass * grav / qc
            thrust = min(max(qc * (cd0 + kind * clc * clc) + mass * k_t * (vc - v[k]), 0.0), t_max)
            chi = np.arctan2(z2[k], v[k])
            dv[k] = ((thrust - drag) / mass - grav * np.sin(chi)) * np.cos(chi)
        else:
            dv[k] = 0.0


@njit(cache=True, nogil=True)
def _closed_loop_rk4(r, th, z1, z2, v, dt, truth, model, same_model, ctl, a_steer, a_speed, harmonics, v0, gust,
                     aero, zd_out):
    """One RK4 step of the closed loop in place; ``zd_out`` gets ``z2^d`` at the start of the step."""
    n = r.size
    kr = np.empty((4, n), np.complex128)
    kx = np.empty((4, 4, n))
    zd = np.empty(n)
    rs, ths, z1s, z2s, vs = r.copy(), th.copy(), z1.copy(), z2.copy(), v.copy()
    for stage in range(4):
        if stage > 0:
            h = dt if stage == 3 else 0.5 * dt
            for k in range(n):
                rs[k] = r[k] + h * kr[stage - 1, k]
                ths[k] = th[k] + h * kx[stage - 1, 0, k]
                z1s[k] = z1[k] + h * kx[stage - 1, 1, k]
                z2s[k] = z2[k] + h * kx[stage - 1, 2, k]
                vs[k] = v[k] + h * kx[stage - 1, 3, k]
        _closed_loop_rhs(rs, ths, z1s, z2s, vs, truth, model, same_model, ctl, a_steer, a_speed, harmonics, v0, gust,
                         aero, kr[stage], kx[stage, 0], kx[stage, 1], kx[stage, 2], kx[stage, 3], zd)
        if stage == 0:
            zd_out[:] = zd
    for k in range(n):
        r[k] += dt / 6.0 * (kr[0, k] + 2.0 * kr[1, k] + 2.0 * kr[2, k] + kr[3, k])
        th[k] += dt / 6.0 * (kx[0, 0, k] + 2.0 * kx[1, 0, k] + 2.0 * kx[2, 0, k] + kx[3, 0, k])
        z1[k] += dt / 6.0 * (kx[0, 1, k] + 2.0 * kx[1, 1, k] + 2.0 * kx[2, 1, k] + kx[3, 1, k])
        z2[k] += dt / 6.0 * (kx[0, 2, k] + 2.0 * kx[1, 2, k] + 2.0 * kx[2, 2, k] + kx[3, 2, k])
        v[k] += dt / 6.0 * (kx[0, 3, k] + 2.0 * kx[1, 3, k] + 2.0 * kx[2, 3, k] + kx[3, 3, k])
