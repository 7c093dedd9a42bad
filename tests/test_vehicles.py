"""Planar particle models: the course-rate mappings (3.6), (3.20) and the exact (3.29), checked
against finite differences of simulated trajectories, and the rotating-frame kinematics (3.19),
(3.32), (3.40)."""

from __future__ import annotations

import numpy as np
import pytest

from trajopt.errors import ProblemValueError
from trajopt.flows import RankineVortex, UniformFlow
from trajopt.geometry import inner
from trajopt.simulate import integrate
from trajopt.vehicles import (
    PlanarParticles,
    RotatingParticles,
    course_speed,
    rotating_course_speed,
    rotating_flow,
    rotating_rates_no_flow,
    rotating_speed_no_flow,
    to_inertial,
    to_rotating,
    turn_rate_no_flow,
)

U_MAX = np.pi / 2


def _central_rate(angle: np.ndarray, dt: float) -> np.ndarray:
    """Central difference of an angle series along axis 0, interior points."""
    a = np.unwrap(angle, axis=0)
    return (a[2:] - a[:-2]) / (2 * dt)


def _unsaturated(u: np.ndarray, window: int = 5) -> np.ndarray:
    """Interior points (of a central difference) with ``|u| < 0.8 u_max`` at every sample within
    ``±window`` steps: near the singular headings of Lemma 1 the turn rate can saturate between
    samples, so isolated unsaturated samples do not count."""
    ok = np.abs(u) < 0.8 * U_MAX
    k = len(ok)
    win = np.ones_like(ok)
    for d in range(-window, window + 1):
        shifted = np.zeros_like(ok)
        if d >= 0:
            shifted[: k - d] = ok[d:]
        else:
            shifted[-d:] = ok[: k + d]
        win &= shifted
    return win[1:-1]


def test_mapping_3_6_course_rate_matches_command_in_strong_flow():
    # Strong Rankine vortex (v_max 1.2 > 1); state-dependent commanded course rate.
    flow = RankineVortex(r_max=30.0, v_max=1.2, mu=0.8)

    def nu_law(r, e, s):
        return 0.03 + 0.02 * e.real

    veh = PlanarParticles(flow, nu_law, u_max=U_MAX)
    r0 = np.array([[12.0 + 3j, -20 + 15j, 5 - 33j, 45 + 10j]])
    th0 = np.array([[0.3, 2.0, -1.0, 4.0]])
    dt = 0.02
    sim = integrate(veh.rhs, (r0, th0), 20.0, dt, store=True)
    r, th = sim.states
    e, s = course_speed(th, flow.velocity(r))
    rate = _central_rate(np.angle(e), dt)
    nu = nu_law(r, e, s)[1:-1]
    u = np.stack([veh.rhs(t, (r[k], th[k]))[1] for k, t in enumerate(sim.t)])
    # RK4 is first order over a step that straddles the kink of the profile at r_max: leave
    # out differences within two steps' travel of the eyewall
    off_kink = np.abs(np.abs(r) - flow.r_max) > 2 * 2 * dt * (1 + flow.v_max)
    mask = _unsaturated(u) & off_kink[2:] & off_kink[1:-1] & off_kink[:-2]
    assert mask.mean() > 0.5
    np.testing.assert_allclose(rate[mask], nu[mask], atol=2e-4)


def test_rotating_mapping_course_rate_matches_command():
    # Frame at Ω = 0.0125 in the Fig 3.10 vortex: the simulated rotating-frame course γ̃
    # has rate ν̃ wherever u is unsaturated.
    flow = RankineVortex(r_max=30.0, v_max=1.5, mu=0.6)

    def nu_law(r_t, e_t, s_t):
        return 0.02 + 0.01 * e_t.real

    veh = RotatingParticles(flow, nu_law, omega=0.0125, alpha0=0.4, u_max=U_MAX)
    x0 = veh.initial_state(np.array([[30 + 10j, -10 + 20j, 50.0, 5 - 60j]]), np.array([[0.3, 1.5, 2.5, -0.7]]))
    dt = 0.02
    sim = integrate(veh.rhs, x0, 20.0, dt, store=True)
    r, th = sim.states
    kin = [veh.kinematics(t, (r[k], th[k])) for k, t in enumerate(sim.t)]
    e_t = np.stack([k.e_gamma for k in kin])
    r_t = np.stack([k.r_tilde for k in kin])
    rate = _central_rate(np.angle(e_t), dt)
    nu = nu_law(r_t, e_t, None)[1:-1]
    u = np.stack([veh.rhs(t, (r[k], th[k]))[1] for k, t in enumerate(sim.t)])
    off_kink = np.abs(np.abs(r) - flow.r_max) > 2 * 2 * dt * (1 + flow.v_max)
    mask = _unsaturated(u) & off_kink[2:] & off_kink[1:-1] & off_kink[:-2]
    assert mask.mean() > 0.5
    np.testing.assert_allclose(rate[mask], nu[mask], atol=2e-4)


def test_rotating_no_flow_reduces_to_3_19_and_3_20():
    # Without flow the exact mapping is (3.20) and the rotating-frame speed and heading obey (3.19).
    omega = 0.05
    veh = RotatingParticles(UniformFlow(psi=0.0), lambda r, e, s: 0.1 * e.imag, omega=omega, u_max=10.0)
    x0 = veh.initial_state(np.array([[1.0 + 2j, -3 + 1j, 4 - 2j]]), np.array([[0.0, 2.0, 4.0]]))
    dt = 0.01
    sim = integrate(veh.rhs, x0, 10.0, dt, store=True)
    r, th = sim.states
    kin = [veh.kinematics(t, (r[k], th[k])) for k, t in enumerate(sim.t)]
    h = np.stack([k.h for k in kin])
    e_th = np.stack([k.e_theta for k in kin])
    r_t = np.stack([k.r_tilde for k in kin])
    # with zero flow γ̃ = θ̃ and s̃ = h̃
    np.testing.assert_allclose(np.stack([k.s for k in kin]), h, rtol=1e-12)
    u_tilde = 0.1 * e_th.imag
    u = np.stack([veh.rhs(t, (r[k], th[k]))[1] for k, t in enumerate(sim.t)])
    np.testing.assert_allclose(u, turn_rate_no_flow(u_tilde, h, r_t, e_th, omega), rtol=1e-10, atol=1e-12)
    h_dot, th_dot = rotating_rates_no_flow(u, h, r_t, e_th, omega)
    np.testing.assert_allclose(th_dot, u_tilde, atol=1e-12)
    np.testing.assert_allclose((h[2:] - h[:-2]) / (2 * dt), h_dot[1:-1], atol=1e-6)
    np.testing.assert_allclose(_central_rate(np.angle(e_th), dt), u_tilde[1:-1], atol=1e-6)
    # (3.37): the speed relative to the frame follows from position and direction
    np.testing.assert_allclose(rotating_speed_no_flow(r_t, e_th, omega), h, rtol=1e-10)


def test_zero_rate_frame_is_the_inertial_model():
    flow = RankineVortex(r_max=30.0, v_max=1.2, mu=0.8)

    def law(r, e, s):
        return 0.05 * s + 0.01 * inner(e, r) / 30

    rng = np.random.default_rng(3)
    r = 40 * (rng.standard_normal((2, 5)) + 1j * rng.standard_normal((2, 5)))
    th = rng.uniform(0, 2 * np.pi, (2, 5))
    a = PlanarParticles(flow, law).rhs(0.0, (r, th))
    b = RotatingParticles(flow, law, omega=0.0).rhs(7.0, (r, th))
    for x, y in zip(a, b):
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-14)


def test_frames_and_rotating_flow():
    rng = np.random.default_rng(0)
    r = 50 * (rng.standard_normal(20) + 1j * rng.standard_normal(20))
    alpha = rng.uniform(-5, 5, 20)
    rt = to_rotating(r, alpha)
    np.testing.assert_allclose(to_inertial(rt, alpha), r, rtol=1e-12)
    np.testing.assert_allclose(np.abs(rt), np.abs(r), rtol=1e-12)
    # (3.40) in a vortex symmetric about the origin: f̃(r̃) = f(r̃) - iΩ r̃ whatever α
    flow = RankineVortex(r_max=30.0, v_max=1.5, mu=0.6)
    omega = 0.0125
    np.testing.assert_allclose(rotating_flow(flow.velocity(r), rt, alpha, omega),
                               flow.velocity(rt) - 1j * omega * rt, rtol=1e-10, atol=1e-12)
    # the model's kinematics: dr̃/dt = e^{i(θ-α)} + f̃ (3.41)
    veh = RotatingParticles(flow, lambda a, b, c: 0 * c, omega=omega, alpha0=0.3)
    th = rng.uniform(0, 2 * np.pi, (1, 20))
    t, dt = 4.0, 1e-6
    state = (r[None], th)
    kin = veh.kinematics(t, state)
    rdot, _ = veh.rhs(t, state)
    fd = (veh.to_rotating(t + dt, r[None] + dt * rdot) - veh.to_rotating(t - dt, r[None] - dt * rdot)) / (2 * dt)
    np.testing.assert_allclose(fd, kin.velocity, atol=1e-6)


def test_initial_state_and_speed_3_32():
    flow = RankineVortex(r_max=30.0, v_max=1.5, mu=0.6)
    veh = RotatingParticles(flow, lambda a, b, c: 0 * c, omega=0.0125)
    rt = np.array([[30 + 40j, 70.0, -10.0, 30 - 40j]])
    gamma = np.array([[np.pi, np.pi / 2, -np.pi / 2, 0.0]])
    state = veh.initial_state(rt, gamma, t=2.0)
    kin = veh.kinematics(2.0, state)
    np.testing.assert_allclose(kin.r_tilde, rt, rtol=1e-12)
    np.testing.assert_allclose(np.angle(kin.e_gamma * np.exp(-1j * gamma)), 0.0, atol=1e-12)
    _, s, feasible = rotating_course_speed(gamma, kin.f_tilde)
    assert feasible.all()
    np.testing.assert_allclose(s, kin.s, rtol=1e-12)
    # (3.32) written with a speed h: s̃ = <e, f̃> + sqrt(h² - <ie, f̃>²)
    e = np.exp(1j * gamma)
    _, s2, _ = rotating_course_speed(gamma, 0.3 * kin.f_tilde, h=0.3)
    np.testing.assert_allclose(s2, 0.3 * s, rtol=1e-12)
    np.testing.assert_allclose(s, inner(e, kin.f_tilde) + np.sqrt(1 - inner(1j * e, kin.f_tilde) ** 2), rtol=1e-12)


def test_output_is_the_inertial_flow():
    flow = RankineVortex(r_max=30.0, v_max=1.5, mu=0.6)
    veh = RotatingParticles(flow, lambda a, b, c: 0 * c, omega=0.0125, alpha0=1.0)
    r = np.array([[10 + 5j, 40 - 3j]])
    np.testing.assert_allclose(veh.output(3.0, (r, np.zeros((1, 2)))), flow.velocity(r))


@pytest.mark.parametrize("kwargs, field", [({"omega": np.nan}, "omega"), ({"u_max": 0.0}, "u_max"),
                                           ({"alpha0": np.inf}, "alpha0")])
def test_rotating_particles_reject_bad_input(kwargs, field):
    with pytest.raises(ProblemValueError) as err:
        RotatingParticles(UniformFlow(psi=0.5), lambda a, b, c: 0 * c, **kwargs)
    assert err.value.field == field
