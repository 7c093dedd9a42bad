"""Chapter 3 reproductions (Figs 3.9, 3.10) and the formation laws' known answers.

Settings the text leaves open are chosen here and written in the dicts below: the integration
step (fixed-step RK4, dt = 0.2; the slow test repeats two runs at dt = 0.1), the random field's
domain and seed, the initial conditions (seeded), the informed vehicles of Fig 3.9 (all) and the
course-rate bound ν_max = u_max = π/2 (the text derives ν_max from u_max without a formula; the
turn-rate bound is the one that binds). Tolerance of every reproduction: centre error below 1 %
of the radius (lobe length) at the stated time.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from trajopt.control import CircleFormation, FoliumFormation, ParallelFormation, PolarRose
from trajopt.errors import ProblemValueError
from trajopt.control.feasibility import circle_curve, curve_feasible, spirograph_feasible
from trajopt.flows import RandomField, RankineVortex, UniformFlow
from trajopt.simulate import integrate
from trajopt.vehicles import PlanarParticles, RotatingParticles, course_speed

U_MAX = np.pi / 2
DT = 0.2
# Figs 3.9 (a,b), 3.10 (a): exponential correlation 0.5 % of the domain (ℓ = 0.005 × 1000 = 5),
# max speed 1.4; seed 73 puts strong flow (|f| > 1) on the Fig 3.9(a) circle while it stays feasible
RANDOM_FIELD = {"seed": 73, "extent": 500.0, "nodes": 201, "correlation": 0.005, "max_speed": 1.4}
FIG39 = {
    "n": 10, "gain": 0.1,
    "a": {"radius": 20.0, "center": -40 + 30j, "spread": 10.0, "t_check": 300.0},
    "b": {"lobe": 20.0, "center": -50 + 50j, "spread": 10.0, "t_check": 250.0},
    "rankine": {"r_max": 30.0, "v_max": 1.2, "mu": 0.8},
    "c": {"radius": 30.0, "center": 0.0, "spread": 30.0, "t_check": 250.0},
    "d": {"lobe": 20.0, "center": 0.0, "spread": 10.0, "t_check": 250.0},
    "tolerance": 0.01,  # of the radius / lobe length
}
FIG310 = {
    "n": 10, "gain": 0.1,
    # (a): (3.77) with three informed vehicles starting near 50 e^{-1.9i}, an azimuth where the
    # circles at distance 50 are feasible in this field
    "a": {"radius": 20.0, "distance": 50.0, "informed": 3, "start": 50 * np.exp(-1.9j), "spread": 10.0,
          "t_check": 500.0},
    # (b,c): Ω̂ = 2πΩ r_max / v_max = 1.57 with Ω = 0.0125, r_max = 30 gives v_max = 1.50; μ = 0.6
    # (the v_max = 1.5 vortex of Fig 3.4). Initial centres within 5 of c0, inside the feasible disc
    # of Theorem 2 (radius 8 about c0 here), random phases on their circles.
    "bc": {"omega": 0.0125, "radius": 40.0, "center": 30.0, "r_max": 30.0, "v_max": 1.5, "mu": 0.6,
           "center_spread": 5.0, "t_check": 600.0},
    "tolerance": 0.01,
}


def _random_field() -> RandomField:
    return RandomField(**RANDOM_FIELD)


def _start(center: complex, spread: float, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Positions uniform in the square ``center ± spread``, headings uniform (shape (1, n))."""
    rng = np.random.default_rng(seed)
    r0 = center + spread * (rng.uniform(-1, 1, n) + 1j * rng.uniform(-1, 1, n))
    return r0[None], rng.uniform(0, 2 * np.pi, n)[None]


def _run(vehicle, x0, t_final: float, centres, every: int = 5, dt: float = DT):
    """Integrate and record ``centres(t, state)`` every ``every`` steps (via ``on_step``)."""
    rec_t, rec_c = [], []

    def on_step(k, t, state, active):
        if k % every == 0:
            rec_t.append(t)
            rec_c.append(centres(t, state))

    sim = integrate(vehicle.rhs, x0, t_final, dt, on_step=on_step, monitor=vehicle.monitor)
    assert sim.ok.all(), sim.status
    return sim, np.array(rec_t), np.array(rec_c)


def _inertial_centres(flow, centres_of):
    def centres(t, state):
        r, th = state
        e, _ = course_speed(th, flow.velocity(r))
        return centres_of(r, e)
    return centres


# ------------------------------------------------------------------------------------------------
# Fig 3.9: all centres converge to the prescribed c0 (3.71)
# ------------------------------------------------------------------------------------------------
def test_fig39a_circle_in_random_strong_field():
    p, q = FIG39, FIG39["a"]
    flow = _random_field()
    law = CircleFormation(radius=q["radius"], center=q["center"], gain=p["gain"], nu_max=U_MAX)
    veh = PlanarParticles(flow, law, u_max=U_MAX)
    sim, t, c = _run(veh, _start(q["center"], q["spread"], p["n"]), q["t_check"], _inertial_centres(flow, law.centers))
    err = np.abs(c[-1] - q["center"]).max()
    assert err < p["tolerance"] * q["radius"], err
    # the formation crosses strong flow, and Theorem 1 calls it feasible
    off, tan = circle_curve(q["radius"])
    assert np.abs(flow.velocity(q["center"] + off)).max() > 1.0
    assert curve_feasible(flow, q["center"] + off, tan)


def test_fig39b_quadrifolium_in_random_strong_field():
    p, q = FIG39, FIG39["b"]
    flow = _random_field()
    law = FoliumFormation(lobe=q["lobe"], petals=4, center=q["center"], gain=p["gain"], nu_max=U_MAX)
    steer = law.steering()
    veh = PlanarParticles(flow, steer, u_max=U_MAX)
    sim, t, c = _run(veh, _start(q["center"], q["spread"], p["n"]), q["t_check"], _inertial_centres(flow, steer.centers))
    err = np.abs(c[-1] - q["center"]).max()
    assert err < p["tolerance"] * q["lobe"], err
    assert steer.course.min() > 2 * np.pi  # every lobe counter advanced past the first lobe


def test_fig39c_circle_at_the_eyewall_of_a_strong_rankine_vortex():
    p, q = FIG39, FIG39["c"]
    flow = RankineVortex(**p["rankine"])
    law = CircleFormation(radius=q["radius"], center=q["center"], gain=p["gain"], nu_max=U_MAX)
    veh = PlanarParticles(flow, law, u_max=U_MAX)
    sim, t, c = _run(veh, _start(q["center"], q["spread"], p["n"]), q["t_check"], _inertial_centres(flow, law.centers))
    err = np.abs(c[-1] - q["center"]).max()
    assert err < p["tolerance"] * q["radius"], err
    # on the circle r = r_max the vehicles ride the strongest flow
    r = sim.final[0]
    np.testing.assert_allclose(np.abs(r), p["rankine"]["r_max"], atol=0.01 * q["radius"])


def test_fig39d_quadrifolium_in_a_strong_rankine_vortex():
    p, q = FIG39, FIG39["d"]
    flow = RankineVortex(**p["rankine"])
    law = FoliumFormation(lobe=q["lobe"], center=q["center"], gain=p["gain"], nu_max=U_MAX)
    steer = law.steering()
    veh = PlanarParticles(flow, steer, u_max=U_MAX)
    sim, t, c = _run(veh, _start(q["center"], q["spread"], p["n"]), q["t_check"], _inertial_centres(flow, steer.centers))
    err = np.abs(c[-1] - q["center"]).max()
    assert err < p["tolerance"] * q["lobe"], err
    # the vehicles are on the quadrifolium: distance from the centre never exceeds the lobe
    assert np.abs(sim.final[0] - q["center"]).max() < q["lobe"] * (1 + p["tolerance"])


# ------------------------------------------------------------------------------------------------
# Fig 3.10
# ------------------------------------------------------------------------------------------------
def test_fig310a_centre_distance_prescribed_azimuth_free():
    p, q = FIG310, FIG310["a"]
    flow = _random_field()
    informed = np.arange(p["n"]) < q["informed"]
    law = CircleFormation(radius=q["radius"], distance=q["distance"], gain=p["gain"], informed=informed, nu_max=U_MAX)
    veh = PlanarParticles(flow, law, u_max=U_MAX)
    sim, t, c = _run(veh, _start(q["start"], q["spread"], p["n"]), q["t_check"], _inertial_centres(flow, law.centers))
    final = c[-1, 0]
    tol = p["tolerance"] * q["radius"]
    assert np.abs(final - final.mean()).max() < tol  # one common centre
    assert abs(abs(final.mean()) - q["distance"]) < tol  # at distance 50, azimuth where the group settled


def test_quadrifolium_with_prescribed_centre_distance():
    """(3.77) with the folium law: two of four vehicles know |c0| = 10 in the Fig 3.9 vortex."""
    flow = RankineVortex(**FIG39["rankine"])
    law = FoliumFormation(lobe=20.0, distance=10.0, gain=0.1, informed=np.arange(4) < 2, nu_max=U_MAX)
    steer = law.steering()
    veh = PlanarParticles(flow, steer, u_max=U_MAX)
    sim, t, c = _run(veh, _start(10 * np.exp(1j), 5.0, 4), 200.0, _inertial_centres(flow, steer.centers))
    final = c[-1, 0]
    assert np.abs(final - final.mean()).max() < 0.01 * 20.0
    assert abs(abs(final.mean()) - 10.0) < 0.01 * 20.0


def _kasa_fit(z: np.ndarray) -> tuple[complex, float, float]:
    """Least-squares circle through points: centre, radius and RMS radial residual."""
    a = np.column_stack([z.real, z.imag, np.ones(z.size)])
    b = -(np.abs(z) ** 2)
    d, e, f = np.linalg.lstsq(a, b, rcond=None)[0]
    c = -(d + 1j * e) / 2
    rad = np.sqrt(abs(c) ** 2 - f)
    return c, rad, float(np.sqrt(np.mean((np.abs(z - c) - rad) ** 2)))


def _spirograph_start(veh: RotatingParticles, center: complex, spread: float, radius: float, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    c_init = center + spread * np.sqrt(rng.uniform(0, 1, n)) * np.exp(2j * np.pi * rng.uniform(0, 1, n))
    phi = rng.uniform(0, 2 * np.pi, n)
    return veh.initial_state((c_init + radius * np.exp(1j * phi))[None], (phi + np.pi / 2)[None])


def test_fig310bc_spirograph_is_a_circle_in_the_rotating_frame():
    p, q = FIG310, FIG310["bc"]
    flow = RankineVortex(r_max=q["r_max"], v_max=q["v_max"], mu=q["mu"])
    assert 2 * np.pi * q["omega"] * q["r_max"] / q["v_max"] == pytest.approx(1.57, abs=0.005)
    assert spirograph_feasible(flow, q["omega"], q["center"], q["radius"])  # Theorem 2 (Fig 3.7(b))
    law = CircleFormation(radius=q["radius"], center=q["center"], gain=p["gain"], nu_max=U_MAX)
    veh = RotatingParticles(flow, law, omega=q["omega"], u_max=U_MAX)

    def centres(t, state):
        kin = veh.kinematics(t, state)
        return law.centers(kin.r_tilde, kin.e_gamma)

    x0 = _spirograph_start(veh, q["center"], q["center_spread"], q["radius"], p["n"])
    sim, t, c = _run(veh, x0, q["t_check"], centres)
    err = np.abs(c[-1] - q["center"]).max()
    assert err < p["tolerance"] * q["radius"], err
    # the next 200 time units (the frame continued: the integrator's clock restarts at 0):
    # a circle in the rotating frame, not one in the inertial frame
    veh2 = replace(veh, alpha0=float(veh.alpha(q["t_check"])))
    sim2 = integrate(veh2.rhs, sim.final, 200.0, DT, store=True, store_every=5)
    r = sim2.states[0][:, 0, :]
    r_t = veh2.to_rotating(sim2.t[:, None], r)
    for k in range(p["n"]):
        c_rot, rad_rot, res_rot = _kasa_fit(r_t[:, k])
        assert abs(c_rot - q["center"]) < p["tolerance"] * q["radius"]
        assert abs(rad_rot - q["radius"]) < p["tolerance"] * q["radius"] and res_rot < 0.005 * q["radius"]
        _, _, res_in = _kasa_fit(r[:, k])
        assert res_in > 0.1 * q["radius"]
    # the inertial spirograph sweeps the annulus |c0| - R < |r| < |c0| + R
    assert np.abs(r).min() < abs(q["radius"] - q["center"]) * 1.1 and np.abs(r).max() > (q["radius"] + q["center"]) * 0.95


# ------------------------------------------------------------------------------------------------
# Feasibility agrees with simulation
# ------------------------------------------------------------------------------------------------
def _start_on_circle(flow, centres: np.ndarray, radius: float, direction: int, n: int):
    from trajopt.vehicles import heading_for_course

    phi = np.linspace(0, 2 * np.pi, n, endpoint=False)[None]
    r0 = centres + radius * np.exp(1j * phi)
    theta, _, _ = heading_for_course(phi + direction * np.pi / 2, flow.velocity(r0))
    return r0, theta


def test_theorem1_predicts_which_circles_can_be_tracked():
    """Radius-20 circles in the Fig 3.6 vortex: centre 10 is feasible, 35 and the clockwise eyewall
    circle are not. Vehicles start on the circle; only the feasible one is held."""
    flow = RankineVortex(**FIG39["rankine"])
    radius = 20.0
    off, tan = circle_curve(radius)
    assert curve_feasible(flow, 10.0 + off, tan) and not curve_feasible(flow, 35.0 + off, tan)
    centres = np.array([[10.0], [35.0]])  # one trajectory per candidate, four vehicles each
    law = CircleFormation(radius=radius, center=centres, gain=0.1, nu_max=U_MAX)
    veh = PlanarParticles(flow, law, u_max=U_MAX)
    sim, t, c = _run(veh, _start_on_circle(flow, centres, radius, 1, 4), 200.0, _inertial_centres(flow, law.centers))
    err = np.abs(c - centres[None]).max(axis=-1)  # (time, candidate)
    assert err[:, 0].max() < 0.01 * radius  # tracked throughout
    assert err[len(t) // 2:, 1].min() > 0.1 * radius  # left and never recovered
    # clockwise against the vortex at its eyewall (|f| = 1.2 opposing): infeasible, not held
    off, tan = circle_curve(30.0, direction=-1)
    assert not curve_feasible(flow, off, tan)
    law = CircleFormation(radius=30.0, center=0.0, direction=-1, gain=0.1, nu_max=U_MAX)
    veh = PlanarParticles(flow, law, u_max=U_MAX)
    sim, t, c = _run(veh, _start_on_circle(flow, np.zeros((1, 1)), 30.0, -1, 4), 200.0, _inertial_centres(flow, law.centers))
    assert np.abs(c[len(t) // 2:]).min() > 0.1 * 30.0


def test_theorem2_predicts_which_spirographs_can_be_tracked():
    q = FIG310["bc"]
    flow = RankineVortex(r_max=q["r_max"], v_max=q["v_max"], mu=q["mu"])
    centres = np.array([[30.0], [45.0]])
    feasible = spirograph_feasible(flow, q["omega"], centres[:, 0], q["radius"])
    np.testing.assert_array_equal(feasible, [True, False])
    law = CircleFormation(radius=q["radius"], center=centres, gain=0.1, nu_max=U_MAX)
    veh = RotatingParticles(flow, law, omega=q["omega"], u_max=U_MAX)
    phi = np.linspace(0, 2 * np.pi, 4, endpoint=False)[None]
    x0 = veh.initial_state(centres + q["radius"] * np.exp(1j * phi), phi + np.pi / 2)

    def centres_of(t, state):
        kin = veh.kinematics(t, state)
        return law.centers(kin.r_tilde, kin.e_gamma)

    sim, t, c = _run(veh, x0, 300.0, centres_of)
    err = np.abs(c - centres[None]).max(axis=-1)
    assert err[:, 0].max() < 0.01 * q["radius"]
    # the infeasible one swings far from its centre and never settles within 5x the tolerance
    assert err[len(t) // 2:, 1].min() > 0.05 * q["radius"] and err[len(t) // 2:, 1].max() > q["radius"]


# ------------------------------------------------------------------------------------------------
# Folium geometry (3.46), (3.51), (3.52) and the lobe counter (3.50)
# ------------------------------------------------------------------------------------------------
def test_quadrifolium_tangent_angle_is_3_52():
    rose = PolarRose(lobe=20.0, petals=4)
    phi = np.linspace(0.001, 2 * np.pi - 0.001, 4000)
    phi = phi[np.abs(np.sin(2 * phi)) > 1e-3]
    printed = np.pi / 2 + phi - np.arctan(1 / np.tan(phi) - np.tan(phi)) + np.pi * np.floor(2 * phi / np.pi)
    np.testing.assert_allclose(rose.tangent_angle_polar(phi), printed, atol=1e-12)
    assert rose.total_turning == pytest.approx(6 * np.pi) and rose.lobes_per_circuit == 3


@pytest.mark.parametrize("petals", [3, 4, 5, 8])
@pytest.mark.parametrize("direction", [1, -1])
def test_rose_offset_tangent_curvature_are_consistent(petals, direction):
    rose = PolarRose(lobe=15.0, petals=petals, direction=direction, orientation=0.4)
    course = np.linspace(-3.0, rose.total_turning + 3.0, 3001)
    h = 1e-5
    # dρ/dΓ = e^{iΓ}/κ(Γ) (3.45)–(3.47): ρ(Γ) is the point whose tangent is e^{iΓ}
    drho = (rose.offset(course + h) - rose.offset(course - h)) / (2 * h)
    np.testing.assert_allclose(drho, np.exp(1j * course) / rose.curvature(course), atol=1e-4)
    assert np.all(np.sign(rose.curvature(course)) == direction)
    assert np.abs(rose.offset(course)).max() <= rose.lobe * (1 + 1e-12)
    # curvature against the discrete curve: turning per arc length
    off, tan = rose.curve(20000)
    dtheta = np.angle(np.roll(tan, -1) / tan)
    ds = np.abs(np.roll(off, -1) - off)
    kappa = dtheta / ds
    assert np.sum(dtheta) == pytest.approx(direction * rose.total_turning, rel=1e-9)
    k = PolarRose(lobe=15.0, petals=petals).k
    # 2/(k a) through the centre (1/a for the quadrifolium), (k² + 1)/a at the lobe tips
    assert np.abs(kappa).min() == pytest.approx(2 / (k * 15.0), rel=1e-3)
    assert np.abs(kappa).max() == pytest.approx((k * k + 1) / 15.0, rel=1e-3)


def test_lobe_counter_follows_the_course():
    law = FoliumFormation(lobe=20.0, center=0.0, gain=0.0)
    steer = law.steering()
    gam = np.linspace(0.0, 20.0, 400)
    for g in gam:
        steer.unwrap(np.exp(1j * np.array([[g, -g]])))
    np.testing.assert_allclose(steer.course, [[20.0, -20.0]])
    np.testing.assert_array_equal(steer.lobes, [[3 % 3, -4 % 3]])  # floor(±20 / 2π) modulo 3 lobes
    steer.reset()
    assert steer.course is None


def test_folium_curvature_control_holds_the_curve_without_feedback():
    """(3.50) with K = 0: a vehicle started on the quadrifolium stays on it in moderate flow."""
    flow = RankineVortex(r_max=30.0, v_max=0.5, mu=0.8)
    law = FoliumFormation(lobe=20.0, center=5.0 + 5j, gain=0.0, nu_max=10.0)
    course0 = np.array([[0.3, 2.0, 4.0, 7.0, 12.0, 16.0]])
    r0 = 5.0 + 5j + law.rose.offset(course0)
    from trajopt.vehicles import heading_for_course

    theta0, _, _ = heading_for_course(course0, flow.velocity(r0))
    steer = law.steering(initial_lobe=np.floor(course0 / (2 * np.pi)).astype(int))
    veh = PlanarParticles(flow, steer, u_max=10.0)
    sim, t, c = _run(veh, (r0, theta0), 80.0, _inertial_centres(flow, steer.centers), dt=0.1)
    assert np.abs(c - (5.0 + 5j)).max() < 1e-3


# ------------------------------------------------------------------------------------------------
# Parallel formation (3.55)
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("psi, course", [(0.5, np.pi / 4), (1.2, 0.3)])
def test_parallel_formation_reaches_the_prescribed_course(psi, course):
    flow = UniformFlow(psi=psi)
    n = 6
    law = ParallelFormation(course=course, gain=0.1, informed=np.arange(n) < 2)
    veh = PlanarParticles(flow, law, u_max=U_MAX)
    rng = np.random.default_rng(2)
    # courses within ±1 rad of γ0, reachable in this flow
    gamma0 = course + rng.uniform(-1.0, 1.0, n)
    from trajopt.vehicles import heading_for_course

    theta0, _, ok = heading_for_course(gamma0, psi)
    assert ok.all()
    pot = []

    def potential(t, state):
        e, _ = course_speed(state[1], flow.velocity(state[0]))
        pot.append(float(law.potential(e)[0]))
        return np.angle(e * np.exp(-1j * course))

    sim, t, dev = _run(veh, (np.zeros((1, n), complex), theta0[None]), 300.0, potential, every=1)
    # the slowest mode is the uninformed vehicles following the two informed ones
    assert np.abs(dev[-1]).max() < 1e-2
    assert np.abs(dev[-1]).max() < 0.02 * np.abs(dev[0]).max()
    assert np.all(np.diff(pot) <= 1e-9)  # (3.54) never increases


def test_parallel_formation_cannot_hold_an_infeasible_course():
    # straight against a strong uniform flow (ψ = 1.2 > 1) is infeasible: the course is never reached
    flow = UniformFlow(psi=1.2)
    law = ParallelFormation(course=np.pi, gain=0.1)
    veh = PlanarParticles(flow, law, u_max=U_MAX)
    sim, t, dev = _run(veh, (np.zeros((1, 3), complex), np.array([[2.5, 3.0, 3.5]])), 100.0,
                       lambda t, s: np.angle(course_speed(s[1], flow.velocity(s[0]))[0] * np.exp(-1j * np.pi)))
    assert np.abs(dev[len(t) // 2:]).min() > 1.0


@pytest.mark.parametrize("make, field", [
    (lambda: ParallelFormation(gain=0.0), "gain"),
    (lambda: FoliumFormation(center=0.0, distance=3.0), "steering"),
    (lambda: FoliumFormation(lobe=-1.0), "lobe"),
    (lambda: PolarRose(petals=6), "petals"),
    (lambda: PolarRose(petals=2), "petals"),
])
def test_laws_reject_bad_input(make, field):
    with pytest.raises(ProblemValueError) as err:
        make()
    assert err.value.field == field


# ------------------------------------------------------------------------------------------------
# Step-size insensitivity (slow)
# ------------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_reproductions_are_insensitive_to_the_step():
    """Figs 3.9(c) and 3.10(b,c) again at dt = 0.1: the same conclusion, and final centres that
    agree to 0.1 % of the radius (the step matters only where RK4 crosses the profile's kink at
    r_max, which the spirograph does twice a revolution)."""
    p, q = FIG39, FIG39["c"]
    flow = RankineVortex(**p["rankine"])
    law = CircleFormation(radius=q["radius"], center=q["center"], gain=p["gain"], nu_max=U_MAX)
    veh = PlanarParticles(flow, law, u_max=U_MAX)
    finals = []
    for dt in (DT, DT / 2):
        _, _, c = _run(veh, _start(q["center"], q["spread"], p["n"]), q["t_check"],
                       _inertial_centres(flow, law.centers), every=int(round(5 * DT / dt)), dt=dt)
        finals.append(c[-1])
        assert np.abs(c[-1] - q["center"]).max() < p["tolerance"] * q["radius"]
    assert np.abs(finals[0] - finals[1]).max() < 1e-3 * q["radius"]
    p, q = FIG310, FIG310["bc"]
    flow = RankineVortex(r_max=q["r_max"], v_max=q["v_max"], mu=q["mu"])
    law = CircleFormation(radius=q["radius"], center=q["center"], gain=p["gain"], nu_max=U_MAX)
    veh = RotatingParticles(flow, law, omega=q["omega"], u_max=U_MAX)

    def centres(t, state):
        kin = veh.kinematics(t, state)
        return law.centers(kin.r_tilde, kin.e_gamma)

    finals = []
    for dt in (DT, DT / 2):
        x0 = _spirograph_start(veh, q["center"], q["center_spread"], q["radius"], p["n"])
        _, _, c = _run(veh, x0, q["t_check"], centres, every=int(round(5 * DT / dt)), dt=dt)
        finals.append(c[-1])
        assert np.abs(c[-1] - q["center"]).max() < p["tolerance"] * q["radius"]
    assert np.abs(finals[0] - finals[1]).max() < 1e-3 * q["radius"]
