"""Known-answer tests of the Chapter 4 library: shear flow, vehicle model, mappings, Theorem 5,
speed regulation, splay phase potential, Aerosonde model and the shear-flow estimator."""

from __future__ import annotations

import numpy as np
import pytest

from trajopt.control.parallel import ParallelFormation
from trajopt.control.speed_regulation import ClimbRateControl, SpeedConsensus, SpeedControl
from trajopt.control.splay import PhasePotential, SplaySteering, dimensionless_gain, phase_spacing_error
from trajopt.errors import ProblemValueError
from trajopt.shear.feasibility import (altitude_for_flow_speed, circle_feasibility, required_flow_speeds,
                                       straight_feasibility)
from trajopt.flows import UniformFlow
from trajopt.flows.shear import LogShearFlow, log_profile
from trajopt.shear.estimation import ShearFlowEstimator, sheared_rankine_flow, sheared_rankine_prediction
from trajopt.shear.loop import ShearController, ShearStart, fly_shear
from trajopt.simulate import rk4_step
from trajopt.vehicles.aerosonde import Aerosonde
from trajopt.vehicles.shear3d import (ShearParticles, climb_saturation, course_rate, desired_climb_rate, sample_flow,
                                      speed_rate_coefficients, total_velocity, turn_rate_from_course_rate)

RANKINE = sheared_rankine_flow(25.7, 12.0, 20_100.0, 0.6)
UNIFORM = LogShearFlow(w_ref=25.7, h0=12.0, h_ref=1000.0, horizontal=UniformFlow(psi=1.0, heading=0.3927))


# ---------------------------------------------------------------------- log profile (4.4)
def test_log_profile_closed_form_and_derivative():
    z = np.array([20.0, 100.0, 1000.0, 3000.0])
    w, h0, href = 25.7, 12.0, 1000.0
    assert np.allclose(log_profile(z, w, h0, href), w * np.log(z / h0) / np.log(href / h0))
    assert log_profile(1000.0, w, h0, href) == pytest.approx(w)  # reference speed at h_ref
    assert log_profile(12.0, w, h0, href) == pytest.approx(0.0)  # zero at h0
    # ∂f/∂z1 = W_ref/(z ln(h_ref/h0)) f_hor, against central differences
    r = np.array([5000.0 + 3000.0j, 25_000.0 - 1.0j])
    z1 = np.array([300.0, 800.0])
    fz = RANKINE.altitude_derivative(r, altitude=z1)
    eps = 1e-3
    fd = (RANKINE.velocity(r, altitude=z1 + eps) - RANKINE.velocity(r, altitude=z1 - eps)) / (2 * eps)
    assert np.allclose(fz, fd, rtol=1e-7)


def test_inverse_profile_round_trip():
    hs = np.array([0.3, 0.8, 1.0])
    z = np.array([50.0, 400.0, 2500.0])
    speed = log_profile(z, 25.7, 12.0, 1000.0) * hs
    assert np.allclose(altitude_for_flow_speed(speed, hs, 25.7, 12.0, 1000.0), z)


def test_directional_derivative_matches_finite_differences():
    r = np.array([8000.0 + 2000.0j, 30_000.0 + 5000.0j])  # inside and outside r_max
    z1 = np.array([400.0, 600.0])
    e = np.exp(1j * np.array([0.4, 2.2]))
    fs = sample_flow(RANKINE, r, z1, e)
    h = 1e-2
    fd = (RANKINE.velocity(r + h * e, altitude=z1) - RANKINE.velocity(r - h * e, altitude=z1)) / (2 * h)
    assert np.allclose(fs.d_gamma, fd, rtol=1e-6, atol=1e-12)


# ---------------------------------------------------------------------- mappings (4.10)-(4.14)
def _random_state(seed=0, n=5):
    rng = np.random.default_rng(seed)
    r = rng.uniform(-30_000, 30_000, n) + 1j * rng.uniform(-30_000, 30_000, n)
    z1 = rng.uniform(100, 900, n)
    theta = rng.uniform(0, 2 * np.pi, n)
    z2 = rng.uniform(-3, 3, n)
    return r, z1, theta, z2


def test_course_and_turn_rate_mappings_round_trip():
    r, z1, theta, z2 = _random_state()
    s, e = total_velocity(25.7, theta, RANKINE.velocity(r, altitude=z1))
    fs = sample_flow(RANKINE, r, z1, e)
    nu = np.linspace(-0.01, 0.01, r.size)
    u1 = turn_rate_from_course_rate(nu, s, e, z2, fs)  # (4.11)
    assert np.allclose(course_rate(u1, s, e, z2, fs), nu)  # (4.10)
    a, b = speed_rate_coefficients(nu, s, e, fs)
    xi = np.linspace(-0.05, 0.05, r.size)
    zd = desired_climb_rate(xi, a, b)  # (4.14)
    assert np.allclose(a + b * zd, xi)  # (4.12)


def test_mappings_against_simulated_derivatives():
    """(4.10) and (4.12) agree with the time derivatives of s and γ of the model (4.5)."""
    r, z1, theta, z2 = _random_state(3)
    veh = ShearParticles(RANKINE, speed=25.7, climb_rate_max=10.0, turn_rate_max=10.0)
    u1 = np.full(r.size, 0.003)
    u2 = np.zeros(r.size)
    dt = 1e-3

    def sg(x):
        s, e = total_velocity(25.7, x[1], RANKINE.velocity(x[0], altitude=x[2]))
        return s, np.unwrap(np.angle(e))

    def rhs(t, x):
        return veh.rhs(x[0], x[1], x[2], x[3], u1, u2)

    x0 = (r, theta, z1, z2)
    xp = rk4_step(rhs, 0.0, x0, dt)
    xm = rk4_step(rhs, 0.0, x0, -dt)
    (sp, gp), (sm, gm), (s, g) = sg(xp), sg(xm), sg(x0)
    sdot, gdot = (sp - sm) / (2 * dt), np.angle(np.exp(1j * (gp - gm))) / (2 * dt)
    e = np.exp(1j * g)
    fs = sample_flow(RANKINE, r, z1, e)
    nu = course_rate(u1, s, e, z2, fs)
    a, b = speed_rate_coefficients(nu, s, e, fs)
    assert np.allclose(gdot, nu, rtol=1e-5, atol=1e-9)
    assert np.allclose(sdot, a + b * z2, rtol=1e-5, atol=1e-8)


def test_shear_sign_in_vehicle_model():
    """(4.5): the flow adds to the flow-relative velocity (ground speed = v + |f| downwind)."""
    veh = ShearParticles(UNIFORM, speed=25.0)
    z1 = np.array([1000.0])
    rdot, *_ = veh.rhs(np.array([0j]), np.array([0.3927]), z1, np.zeros(1), np.zeros(1), np.zeros(1))
    assert abs(rdot[0]) == pytest.approx(25.0 + 25.7)


# ---------------------------------------------------------------------- climb saturation (4.2)
def test_climb_saturation_keeps_climb_rate_in_bounds():
    assert np.allclose(climb_saturation([1.0, -1.0, 1.0, -1.0], [2.0, 2.0, -2.0, -2.0], 2.0), [0.0, -1.0, 1.0, 0.0])
    veh = ShearParticles(UNIFORM, speed=25.0, climb_rate_max=2.0)
    z2 = np.zeros(3)
    z1 = np.full(3, 300.0)
    for _ in range(200):
        _, _, dz1, dz2 = veh.rhs(np.zeros(3, complex), np.zeros(3), z1, z2, np.zeros(3), np.array([1.0, -1.0, 0.5]))
        z2 = z2 + 0.1 * dz2
    assert np.max(np.abs(z2)) <= 2.0 + 0.1


# ---------------------------------------------------------------------- integrator convergence
def test_rk4_converges_at_fourth_order_on_the_shear_model():
    r, z1, theta, z2 = _random_state(5, 3)
    z2 = np.zeros(3)
    veh = ShearParticles(RANKINE, speed=25.7, climb_rate_max=50.0, turn_rate_max=10.0)

    def rhs(t, x):
        return veh.rhs(x[0], x[1], x[2], x[3], 0.002 * np.cos(0.01 * t), 0.01 * np.sin(0.02 * t))

    def run(dt, T=400.0):
        x = (r, theta, z1, z2)
        for k in range(int(round(T / dt))):
            x = rk4_step(rhs, k * dt, x, dt)
        return x[0]

    ref = run(0.25)
    e1 = np.max(np.abs(run(4.0) - ref))
    e2 = np.max(np.abs(run(2.0) - ref))
    assert e1 / e2 == pytest.approx(16.0, rel=0.3)


# ---------------------------------------------------------------------- Theorem 5
def test_theorem5_roots_close_the_velocity_triangle():
    s0, v0, phi = 30.0, 25.7, -np.pi / 4
    lo, hi = required_flow_speeds(s0, phi, v0)
    for f in (lo, hi):
        assert v0**2 == pytest.approx(s0**2 + f**2 - 2 * s0 * f * np.cos(phi))
    assert np.isnan(required_flow_speeds(40.0, np.pi / 2, 25.7)[0])  # s0 sin φ > v0: no root


def _fly_single(flow, s0, gamma0, v0=25.7, t=900.0):
    veh = ShearParticles(flow, speed=v0, climb_rate_max=5.0)
    ctl = ShearController(ParallelFormation(course=gamma0, gain=0.1), SpeedControl(s0, 0.1), ClimbRateControl(1.0),
                          (25.0, 5000.0))
    start = ShearStart(r=np.zeros(1, complex), theta=np.full(1, gamma0), z1=np.full(1, 100.0), z2=np.zeros(1))
    return fly_shear(veh, ctl, start, t_final=t, dt=0.5)


@pytest.mark.parametrize("s0,gamma0", [(30.0, 7 * np.pi / 4), (40.0, 0.5), (20.0, 2.0)])
def test_theorem5_feasible_targets_are_reached(s0, gamma0):
    flow = LogShearFlow(w_ref=25.7, h0=12.0, h_ref=1000.0, horizontal=UniformFlow(psi=1.0, heading=0.0))
    res = straight_feasibility(flow, s0, gamma0, 25.7, (25.0, 5000.0))
    assert bool(res.feasible)
    tr = _fly_single(flow, s0, gamma0)
    assert abs(tr.speed[-1, 0] - s0) < 0.05
    assert tr.z1[-1, 0] == pytest.approx(float(res.altitude), rel=0.02)  # at the altitude Theorem 5 names


@pytest.mark.parametrize("s0,gamma0", [(30.0, np.pi), (40.0, np.pi / 2)])
def test_theorem5_infeasible_targets_are_not_reached(s0, gamma0):
    flow = LogShearFlow(w_ref=25.7, h0=12.0, h_ref=1000.0, horizontal=UniformFlow(psi=1.0, heading=0.0))
    res = straight_feasibility(flow, s0, gamma0, 25.7, (25.0, 5000.0))
    assert not bool(res.feasible) and "Theorem 5" in res.reason
    tr = _fly_single(flow, s0, gamma0)
    assert abs(tr.speed[-1, 0] - s0) > 1.0


def test_circle_feasibility_map_fig43c():
    assert circle_feasibility(RANKINE, 6700.0, 20_100.0, 1.66 * 25.7, 25.7, altitude_band=(25.0, 5000.0))
    assert not circle_feasibility(RANKINE, 60_000.0, 20_100.0, 1.66 * 25.7, 25.7, altitude_band=(25.0, 5000.0))


# ---------------------------------------------------------------------- speed regulation (Theorem 6)
def test_speed_consensus_converges_and_climb_error_stays_bounded():
    rng = np.random.default_rng(1)
    n = 6
    v0 = rng.uniform(25.0, 28.0, n)
    veh = ShearParticles(UNIFORM, speed=v0, climb_rate_max=5.0)
    informed = np.arange(n) < 2
    climb = ClimbRateControl(0.1)
    ctl = ShearController(ParallelFormation(course=np.pi / 4, gain=0.1, informed=informed),
                          SpeedConsensus(35.98, 0.1, informed), climb, (50.0, 5000.0))
    start = ShearStart(r=rng.normal(0, 200, n) + 1j * rng.normal(0, 200, n), theta=rng.uniform(0, 6.28, n),
                       z1=np.full(n, 300.0), z2=np.zeros(n))
    tr = fly_shear(veh, ctl, start, t_final=2000.0, dt=0.5)
    assert np.max(np.abs(tr.speed[-1] - 35.98)) < 0.01
    assert np.max(np.abs(tr.climb_error)) <= climb.error_bound(5.0)
    assert np.ptp(tr.z1[-1]) > 5.0  # different flow-relative speeds, different altitudes (Fig 4.4)
    assert np.max(np.abs(tr.z2)) <= 5.0 + 1e-9  # (4.2)


def test_speed_laws_formulas():
    s = np.array([30.0, 32.0, 34.0])
    assert np.allclose(SpeedControl(33.0, 0.5)(s), 0.5 * (33.0 - s))
    xi = SpeedConsensus(33.0, 0.5, [True, False, False])(s)
    assert np.allclose(xi, 0.5 * (np.array([1, 0, 0]) * (33.0 - s) + (s.mean() - s)))
    with pytest.raises(ProblemValueError, match="informed"):
        SpeedConsensus(33.0, 0.5, [False, False, False])


# ---------------------------------------------------------------------- splay (Theorem 7)
def test_phase_potential_closed_form_and_gradient():
    n = 6
    pot = PhasePotential(n)
    sync = np.zeros(n)
    harm = np.arange(1, n // 2 + 1)
    assert pot.value(sync) == pytest.approx(np.sum((n / 2) / harm**2))  # |p_j| = 1/j when synchronised
    splay = 2 * np.pi * np.arange(n) / n
    assert pot.value(splay) == pytest.approx(0.0, abs=1e-12)
    psi = np.random.default_rng(0).uniform(0, 2 * np.pi, n)
    g = pot.gradient(psi)
    h = 1e-6
    fd = np.array([(pot.value(psi + h * np.eye(n)[k]) - pot.value(psi - h * np.eye(n)[k])) / (2 * h) for k in range(n)])
    assert np.allclose(g, fd, atol=1e-8)


# Fig 4.5/4.6 geometry in SI units: circle radius |ω0|⁻¹ = 20.1 km at s0 = 42.662 m/s
SPLAY_RADIUS, SPLAY_SPEED = 20_100.0, 42.662


def _fly_splay_ideal(law: SplaySteering, t_final: float, dt: float, seed: int = 0, spread: float = 0.1):
    """(4.15) at the common speed ``s0`` (the speed loop settled) under ``law``, RK4; centre 0.

    Returns the final ``(r, γ)`` and the composite potential ``S_c = S_m + w ω0⁻² U`` at every step.
    """
    n = law.phase.n
    rng = np.random.default_rng(seed)
    g = rng.uniform(0, 2 * np.pi, n)
    r = law.radius * (np.exp(1j * (g - np.pi / 2)) + rng.normal(0, spread, n))
    s = np.full(n, SPLAY_SPEED if law.radius > 1 else 1.0)

    def rhs(t, x):
        e = np.exp(1j * x[1])
        return s * e, law(x[0], e, s)

    x, pot = (r, g), []
    for _ in range(int(round(t_final / dt))):
        pot.append(_composite_potential(law, *x))
        x = rk4_step(rhs, 0.0, x, dt)
    return x, np.asarray(pot)


def _composite_potential(law: SplaySteering, r, g) -> float:
    """``S_c`` of (4.27) in consistent units: ``½ Σ|c_k − c̄|² + ½ Σ a_k0 |c_k − c0|² + w ω0⁻² U``."""
    c = r + 1j * np.exp(1j * g) / law.omega0
    a = np.asarray(law.informed, dtype=float)
    s_m = 0.5 * np.sum(np.abs(c - c.mean()) ** 2) + 0.5 * np.sum(a * np.abs(c - law.center) ** 2)
    return float(s_m + law.phase_weight * law.phase.value(g) / law.omega0**2)


def test_splay_spacing_converges_to_2pi_over_n():
    """Theorem 7 on (4.15) with s_k = s0: phase gaps → 2π/n (non-dimensional units)."""
    n = 6
    law = SplaySteering(radius=1.0, center=0j, gain=1.0, phase=PhasePotential(n), phase_weight=1.0,
                        informed=np.arange(n) < 3, nu_max=np.inf)
    (r, g), _ = _fly_splay_ideal(law, 200.0, 0.01)
    assert phase_spacing_error(g) < 1e-3
    c = r + 1j * np.exp(1j * g)
    assert np.max(np.abs(c)) < 1e-3


def test_composite_potential_decreases_as_4_28_says():
    """(4.28)–(4.29): along (4.15) at a common speed, dS_c/dt = −K_γ Σ_k (bracket_k)², in SI units."""
    n = 6
    law = SplaySteering(radius=SPLAY_RADIUS, center=3000.0 + 500.0j, gain=2.0e-6, phase=PhasePotential(n),
                        phase_weight=1.0, informed=np.arange(n) < 3, nu_max=np.inf)
    rng = np.random.default_rng(4)
    r = rng.normal(0, 5000.0, n) + 1j * rng.normal(0, 5000.0, n)
    g = rng.uniform(0, 2 * np.pi, n)
    s = np.full(n, SPLAY_SPEED)

    def rhs(t, x):
        e = np.exp(1j * x[1])
        return s * e, law(x[0], e, s)

    h = 0.5
    fwd, bwd = rk4_step(rhs, 0.0, (r, g), h), rk4_step(rhs, 0.0, (r, g), -h)
    rate = (_composite_potential(law, *fwd) - _composite_potential(law, *bwd)) / (2 * h)
    expect = -law.gain * np.sum(law.bracket(r, np.exp(1j * g), s) ** 2)
    assert expect < 0
    assert rate == pytest.approx(expect, rel=1e-4)


def test_splay_law_is_unit_invariant():
    """(4.29) in SI units with K_γ = K̂/(s0 |ω0|⁻¹) is the non-dimensional law with gain K̂, scaled."""
    n = 6
    rng = np.random.default_rng(5)
    r_hat = rng.normal(0, 1, n) + 1j * rng.normal(0, 1, n)
    e = np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    informed = np.arange(n) < 3
    for direction in (1, -1):
        hat = SplaySteering(radius=1.0, gain=0.7, phase=PhasePotential(n), informed=informed, direction=direction,
                            nu_max=np.inf)
        si = SplaySteering(radius=SPLAY_RADIUS, gain=0.7 / (SPLAY_SPEED * SPLAY_RADIUS), phase=PhasePotential(n),
                           informed=informed, direction=direction, nu_max=np.inf)
        nu_hat = hat(r_hat, e, np.ones(n))
        nu_si = si(SPLAY_RADIUS * r_hat, e, np.full(n, SPLAY_SPEED))
        assert np.allclose(nu_si * SPLAY_RADIUS / SPLAY_SPEED, nu_hat, rtol=1e-12, atol=1e-12)
    assert dimensionless_gain(si.gain, SPLAY_SPEED, SPLAY_RADIUS) == pytest.approx(0.7)


@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow)])  # a second start in the slow run
def test_splay_gain_sweep_fig45_horizon(seed):
    """Why Figs 4.5/4.6 use K̂_γ = K_γ s0 |ω0|⁻¹ = 1 and not K_γ = 1e-4 s/m² (K̂_γ = 86).

    On (4.15) over the 3 h of the problem files the splay spacing is reached at K̂_γ = 1
    (any phase weight 1/3 to 3 gives < 0.1 rad, measured) but not at K̂_γ = 86: there the
    relative phases decay no faster than exp(−t / (2 (1 + a) K_γ ω0⁻²)), a time constant of
    about a day (see :class:`SplaySteering`).
    """
    n = 6
    phase = PhasePotential(n)
    informed = np.arange(n) < 3
    horizon = 10_800.0
    errors, potentials = {}, {}
    for k_hat, dt in ((1.0, 5.0), (86.0, 1.5)):
        law = SplaySteering(radius=SPLAY_RADIUS, gain=k_hat / (SPLAY_SPEED * SPLAY_RADIUS), phase=phase,
                            informed=informed, nu_max=np.inf)
        (_, g), pot = _fly_splay_ideal(law, horizon, dt, seed=seed)
        assert np.all(np.diff(pot) <= 1e-9 * pot[0])  # Ṡ_c ≤ 0 (4.28)
        errors[k_hat], potentials[k_hat] = phase_spacing_error(g), phase.value(g)
    # measured: 0.010 / 0.011 rad at K̂ = 1, 0.64 / 0.72 rad at K̂ = 86 for seeds 0 / 1 (the error
    # oscillates with a period of hours there, so another start can pass closer: 0.13 rad for seed 2)
    assert errors[1.0] < 0.1
    assert errors[86.0] > 0.3
    assert potentials[86.0] > 1000 * potentials[1.0]
    assert dimensionless_gain(1e-4, SPLAY_SPEED, SPLAY_RADIUS) == pytest.approx(85.75, rel=1e-3)


def _fig46_loop(t_final: float, *, estimate: bool, aerosonde: bool):
    from trajopt.problems import load_problem

    p = load_problem("splay_estimated_flow", [f"simulation.t_final={t_final}"])
    veh, ctl, start = p.build_loop()
    e = p.estimation
    return (veh, ctl, start), dict(t_final=t_final, dt=p.simulation.dt, record_every=7,
                                   aerosonde=p.aerosonde() if aerosonde else None,
                                   estimator=e.build(p.flow.h_ref) if estimate else None, estimate_every=e.every,
                                   vertical_noise=e.sigma_vertical, seed=3)


@pytest.mark.parametrize("estimate,aerosonde", [(True, True), (False, False)])
def test_compiled_closed_loop_equals_the_numpy_laws(estimate, aerosonde):
    """The fused RK4 step flies the same loop as ShearController + ShearParticles + Aerosonde."""
    args, kw = _fig46_loop(900.0, estimate=estimate, aerosonde=aerosonde)
    fast = fly_shear(*args, compiled=True, **kw)
    ref = fly_shear(*args, compiled=False, **kw)
    for name in ("r", "z1", "z2", "speed", "course", "airspeed", "climb_error", "climb_demand_rate"):
        a, b = getattr(fast, name), getattr(ref, name)
        assert np.allclose(a, b, rtol=1e-9, atol=1e-7), name
    assert np.ptp(ref.z1) > 10.0 and np.max(ref.climb_demand_rate) > 0  # the loop moved
    if estimate:
        assert fast.estimate_t.size == ref.estimate_t.size > 3
        assert all(np.array_equal(fast.estimates[k], ref.estimates[k]) for k in ref.estimates)


def test_compiled_path_refuses_what_it_does_not_fuse():
    args, kw = _fig46_loop(10.0, estimate=False, aerosonde=False)
    veh, ctl, start = args
    other = ShearController(ParallelFormation(course=0.5, gain=0.1), ctl.speed, ctl.climb, ctl.altitude_band)
    with pytest.raises(ProblemValueError, match="compiled"):
        fly_shear(veh, other, start, compiled=True, **kw)
    assert fly_shear(veh, other, start, **kw).t[-1] == pytest.approx(10.0)  # auto: the numpy laws


# ---------------------------------------------------------------------- Aerosonde (4.1)
def test_aerosonde_trim_and_climb():
    a = Aerosonde()
    assert a.airspeed_rate(25.7, 0.0) == pytest.approx(0.0, abs=1e-12)  # trim at v0
    assert a.airspeed_rate(25.7, 2.0) < 0 < a.airspeed_rate(25.7, -2.0)  # climbing costs speed
    assert a.airspeed_rate(20.0, 0.0) > 0 > a.airspeed_rate(30.0, 0.0)  # throttle holds v0


# ---------------------------------------------------------------------- estimator
def test_sheared_rankine_prediction_matches_flow_model():
    est = ShearFlowEstimator({"W_ref": (10, 40), "h0": (2, 30), "r_max": (5000, 40000), "mu": (0.2, 1.0)}, points=5)
    filt = est.filter()
    r = np.array([5000.0 + 1000.0j, 30_000.0])
    z1 = np.array([300.0, 700.0])
    pred = sheared_rankine_prediction(filt.grid.mesh, positions=r, altitudes=z1)
    idx = (1, 2, 3, 4)
    vals = filt.grid.values_at(idx)
    flow = est.flow_of(vals)
    assert np.allclose(pred[(slice(None),) + idx], flow.velocity(r, altitude=z1))


def test_separable_likelihood_equals_the_dense_one():
    """(4.32) by separation of (4.3) equals the flow predicted at every grid point (up to a constant)."""
    est = ShearFlowEstimator({"W_ref": (10, 40), "h0": (2, 30), "r_max": (5000, 40000), "mu": (0.2, 1.0)}, points=9,
                             sigma=(2.0, 1.3))
    grid = est.filter().grid
    rng = np.random.default_rng(3)
    r = rng.uniform(3000, 45_000, 6) * np.exp(1j * rng.uniform(0, 2 * np.pi, 6))
    z1 = rng.uniform(100, 1500, 6)
    meas = est.flow_of({"W_ref": 25.7, "h0": 12.0, "r_max": 20_100.0, "mu": 0.6}).velocity(r, altitude=z1)
    meas = meas + rng.normal(0, 2, 6) + 1j * rng.normal(0, 1.3, 6)
    fast = est.likelihood().loglik(grid.mesh, meas, positions=r, altitudes=z1)
    dense = est.dense_likelihood().loglik(grid.mesh, meas, positions=r, altitudes=z1)
    assert np.ptp(dense) > 100.0
    assert np.allclose(fast - fast.max(), dense - dense.max(), atol=1e-9)
    pts = tuple(np.ravel(np.broadcast_to(m, grid.shape))[::7] for m in grid.mesh)  # not an open mesh: dense path
    fast_pts = est.likelihood().loglik(pts, meas, positions=r, altitudes=z1)
    dense_pts = est.dense_likelihood().loglik(pts, meas, positions=r, altitudes=z1)
    assert np.allclose(fast_pts - fast_pts.max(), dense_pts - dense_pts.max(), atol=1e-9)


def test_grid_filter_recovers_the_flow_from_noisy_measurements():
    truth = {"W_ref": 25.7, "h0": 12.0, "r_max": 20_100.0, "mu": 0.6}
    est = ShearFlowEstimator({"W_ref": (10, 40), "h0": (2, 30), "r_max": (5000, 40000), "mu": (0.2, 1.0)}, points=31)
    flow = est.flow_of(truth)
    filt, lik = est.filter(), est.likelihood()
    rng = np.random.default_rng(0)
    for _ in range(40):
        r = rng.uniform(3000, 45_000, 6) * np.exp(1j * rng.uniform(0, 2 * np.pi, 6))
        z1 = rng.uniform(100, 1500, 6)
        meas = flow.velocity(r, altitude=z1) + rng.normal(0, 2, 6) + 1j * rng.normal(0, 2, 6)
        filt.update(lik, meas, positions=r, altitudes=z1)
    m = filt.map_estimate()
    for k in ("W_ref", "r_max", "mu"):
        assert abs(m[k] - truth[k]) / truth[k] < 0.05, (k, m[k])
    lo, hi = filt.credible_interval("h0", 0.95)  # h0 is weakly observable: truth inside the interval
    assert lo <= truth["h0"] <= hi


# ---------------------------------------------------------------------- library errors
def test_library_errors_name_parameters():
    with pytest.raises(ProblemValueError, match="climb_rate_max"):
        ShearParticles(UNIFORM, climb_rate_max=0.0)
    with pytest.raises(ProblemValueError, match="start.altitude"):
        ShearParticles(UNIFORM).check_altitudes([12.0], "start.altitude")
    with pytest.raises(ProblemValueError, match="gains"):
        PhasePotential(6, gains=(1.0, -1.0, 1.0))
    with pytest.raises(ProblemValueError, match="m"):
        PhasePotential(6, m=4)


def test_theorem5_excludes_b_zero():
    """Where B = 0 (4.12) the speed does not respond to the climb rate: Theorem 5 rules it out."""
    flow = LogShearFlow(w_ref=25.7, h0=12.0, h_ref=1000.0, horizontal=UniformFlow(psi=1.0, heading=0.0))
    # B = <f_z,e> - <f,ie><f_z,ie>/(s - <f,e>) with f = F, f_z = F' along x, e = e^{iγ}:
    # B = F' [cos γ - F sin² γ / (s - F cos γ)] vanishes for s = F / cos γ; pick γ and F and
    # close the triangle with v0 = |s e^{iγ} - F|
    gamma, fmag = 1.0, 10.0
    s0 = fmag / np.cos(gamma)
    v0 = abs(s0 * np.exp(1j * gamma) - fmag)
    res = straight_feasibility(flow, s0, gamma, v0, (13.0, 1e6))
    assert not bool(res.feasible)
    near = straight_feasibility(flow, s0 * 0.95, gamma, v0, (13.0, 1e6))
    assert bool(near.feasible)
