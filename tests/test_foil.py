"""Joukowski-foil potential flows (§7.1) and the lateral-line measurement model (§7.2): known answers."""

import numpy as np
import pytest
from scipy.optimize import brentq

from trajopt.errors import ProblemValueError
from trajopt.flows.foil import (
    CM_PER_M,
    FoilObstacleFlow,
    FoilUniformFlow,
    FoilVortexFlow,
    JoukowskiFoil,
    KarmanStreet,
    FoilFlow,
    routh_velocity,
)
from trajopt.lateral_line import (
    LateralLine,
    empirical_flow_sensor_information,
    flow_sensor_information,
    pressure_jacobians,
)

FOIL = JoukowskiFoil(R=4.35, xi0=-1.5)

# targets.md, Chapter 7, Fig 7.1 and Fig 7.15 rows
FIG_7_1 = {"R": 4.35, "xi0": -1.5, "c0": 2.85, "U": 0.2, "alpha_deg": 10.0}
FIG_7_15 = {
    # (sensor i, sensor j) polar angles in degrees -> angle of attack of zero ΔP, degrees
    (156.3, -156.3): 0.0,
    (170.7, -156.3): 4.95,   # direct evaluation of (7.2)-(7.4); the text quotes 5.1
    (156.3, -170.7): -4.95,
}
FIG_7_15_TOLERANCE_DEG = 0.3  # targets.md: ±0.3° around the direct-evaluation value


def _surface_normals(foil, theta):
    xi = foil.disk(theta)
    d = foil.dz_dxi(xi)
    return foil.surface(theta), np.exp(1j * theta) * d / np.abs(d)


def test_geometry_of_the_foil():
    assert FOIL.c0 == pytest.approx(FIG_7_1["c0"])
    assert FOIL.trailing_edge == pytest.approx(2 * FIG_7_1["c0"])
    assert FOIL.nose.real < -7.0 and FOIL.nose.imag == pytest.approx(0.0, abs=1e-12)
    phi = np.array([30.0, 84.9, 130.7, 180.0, -161.0, 330.0])
    z = FOIL.surface_point(phi)
    np.testing.assert_allclose(np.mod(np.angle(z, deg=True), 360), np.mod(phi, 360), atol=1e-9)
    # the exterior root of (7.5) inverts (7.1) and lies outside the disk
    pts = FOIL.offset_point(phi, 1.0)
    xi = FOIL.to_xi(pts)
    np.testing.assert_allclose(FOIL.to_z(xi), pts, atol=1e-12)
    assert np.all(np.abs(xi - FOIL.xi0) > FOIL.R)
    # the normal is a unit outward normal
    n = FOIL.normal(phi)
    np.testing.assert_allclose(np.abs(n), 1.0)
    assert np.all(FOIL.contains(z + 0.01 * n)) and not np.any(FOIL.contains(z - 0.01 * n))


@pytest.mark.parametrize("xi0", [0.0, -4.35, 1.0])
def test_bad_foil_names_the_field(xi0):
    """The library names its own parameter; the problem file's path is added by the study layer."""
    with pytest.raises(ProblemValueError) as info:
        JoukowskiFoil(R=4.35, xi0=xi0)
    assert info.value.field == "xi0"


def _flows():
    a = np.deg2rad(FIG_7_1["alpha_deg"])
    return [FoilUniformFlow(foil=FOIL, U=0.2, alpha=a),
            FoilObstacleFlow(foil=FOIL, U=0.2, alpha=a, x_obs=-15.0, y_obs=3.0, d=5.0),
            FoilVortexFlow(foil=FOIL, U=0.2, alpha=a, vortices=(-12 + 4j, 3 - 5j), gammas=(-0.6, 0.4))]


@pytest.mark.parametrize("flow", _flows(), ids=["uniform", "obstacle", "vortices"])
def test_no_normal_flow_through_the_surface(flow):
    theta = np.linspace(0.02, 2 * np.pi - 0.02, 400)
    z, n = _surface_normals(FOIL, theta)
    f = flow.velocity(z)
    assert np.max(np.abs(np.real(np.conj(n) * f))) < 1e-12 * max(1.0, np.max(np.abs(f)))


@pytest.mark.parametrize("flow", _flows(), ids=["uniform", "obstacle", "vortices"])
def test_kutta_condition_stagnates_the_disk_flow_at_the_trailing_edge(flow):
    # ∂W/∂ξ = 0 at ξ = c0, so the foil flow stays finite at the cusp
    assert abs(flow.conjugate_velocity_xi(FOIL.c0)) < 1e-14
    theta = np.geomspace(1e-2, 1e-6, 5)
    speeds = np.abs(flow.velocity(FOIL.surface(theta)))
    assert np.all(np.isfinite(speeds)) and np.ptp(speeds[-3:]) < 1e-3


def test_without_circulation_the_cusp_is_singular():
    """Control for the Kutta test: with Γ = 0 the speed at the cusp grows without bound."""
    fu = FoilUniformFlow(foil=FOIL, U=0.2, alpha=np.deg2rad(10.0))
    theta = np.array([1e-3, 1e-5])
    z = FOIL.surface(theta)
    gamma = fu.circulation()
    assert gamma == pytest.approx(-4 * np.pi * FOIL.R * 0.2 * np.sin(np.deg2rad(10.0)))
    xi = FOIL.disk(theta)
    no_circulation = np.abs(fu.conjugate_velocity_xi(xi) + 1j * gamma / (2 * np.pi * (xi - FOIL.xi0))) / np.abs(FOIL.dz_dxi(xi))
    assert no_circulation[1] > 50 * no_circulation[0] > 0
    with_kutta = np.abs(fu.velocity(z))
    assert with_kutta[1] < 2 * with_kutta[0]


def test_far_field_is_the_uniform_stream():
    a = np.deg2rad(10.0)
    flow = FoilUniformFlow(foil=FOIL, U=0.2, alpha=a)
    far = 1e5 * np.exp(1j * np.linspace(0, 2 * np.pi, 7, endpoint=False))
    np.testing.assert_allclose(flow.velocity(far), 0.2 * np.exp(1j * a), rtol=1e-4)


def test_batched_parameters_follow_the_flow_protocol():
    flow = FoilUniformFlow(foil=FOIL, U=0.2, alpha=0.1)
    z = FOIL.offset_point(np.array([100.0, 150.0, 200.0]), 1.0)
    th = np.array([[0.1, 0.0], [0.3, 0.2]])
    f = flow.velocity(np.broadcast_to(z, (2, 3)), th)
    assert f.shape == (2, 3)
    np.testing.assert_allclose(f[1], FoilUniformFlow(foil=FOIL, U=0.3, alpha=0.2).velocity(z))
    # linear in U
    np.testing.assert_allclose(FoilUniformFlow(foil=FOIL, U=0.4, alpha=0.1).velocity(z), 2 * flow.velocity(z))
    # spatial Jacobian against central differences
    fx, fy = flow.jacobian(z)
    h = 1e-6
    np.testing.assert_allclose(fx, (flow.velocity(z + h) - flow.velocity(z - h)) / (2 * h), rtol=1e-6)
    np.testing.assert_allclose(fy, (flow.velocity(z + 1j * h) - flow.velocity(z - 1j * h)) / (2 * h), rtol=1e-6)


def test_analytic_parameter_sensitivity_matches_differences():
    flow = FoilUniformFlow(foil=FOIL, U=0.3, alpha=np.deg2rad(-7.0))
    z = FOIL.offset_point(np.linspace(35, 325, 30), 1.0)
    exact = flow.param_sensitivity(z)
    fd = FoilFlow.param_sensitivity(flow, z)  # the central-difference path of every foil flow
    np.testing.assert_allclose(exact, fd, atol=1e-8)


def test_empirical_gramian_of_the_total_flow_is_7_19():
    """(7.19): W(1,1) exact for any ε, W(1,2) × sin ε/ε, W(2,2) × sin²ε/ε² in (U, α)."""
    flow = FoilUniformFlow(foil=FOIL, U=0.15, alpha=np.deg2rad(10.0))
    phi = np.linspace(30, 330, 13)
    w = flow_sensor_information(flow, phi, measurement="total")
    for eps in (0.3, 0.05, 1e-3):
        we = empirical_flow_sensor_information(flow, phi, eps=[0.02, eps], measurement="total")
        s = np.sin(eps) / eps
        np.testing.assert_allclose(we[..., 0, 0], w[..., 0, 0], rtol=1e-9)
        np.testing.assert_allclose(we[..., 0, 1], w[..., 0, 1] * s, rtol=1e-8)
        np.testing.assert_allclose(we[..., 1, 1], w[..., 1, 1] * s**2, rtol=1e-8)


@pytest.mark.parametrize("measurement", ["total", "speed_sq", "normal_sq", "tangential_sq"])
@pytest.mark.parametrize("parameterisation", ["raw", "log_speed"])
def test_empirical_gramian_is_insensitive_to_eps(measurement, parameterisation):
    """The empirical Gramian (2.15) converges to the exact (2.17) as O(ε²); at ε = 1e-4 it agrees to 1e-7."""
    flow = FoilUniformFlow(foil=FOIL, U=0.3, alpha=np.deg2rad(10.0))
    phi = np.array([84.9, 130.7, 180.0, -161.0])
    th = np.array([[0.3, np.deg2rad(10.0)], [0.05, np.deg2rad(-12.0)]])
    exact = flow_sensor_information(flow, phi, measurement=measurement, theta=th, parameterisation=parameterisation)
    errs = []
    for eps in (1e-2, 1e-3, 1e-4):
        emp = empirical_flow_sensor_information(flow, phi, eps=[eps, eps], measurement=measurement, theta=th,
                                                parameterisation=parameterisation)
        errs.append(np.max(np.abs(emp - exact)) / np.max(np.abs(exact)))
    assert errs[-1] < 1e-7
    assert errs[0] / errs[1] > 50 and errs[1] / errs[2] > 50  # second order in ε


@pytest.mark.parametrize("pair, expected", list(FIG_7_15.items()))
def test_fig_7_15_zero_pressure_difference(pair, expected):
    def dp(alpha_deg):
        ll = LateralLine(foil=FOIL, pressure_angles_deg=pair)
        return float(ll.pressure_differences(FoilUniformFlow(foil=FOIL, U=0.17, alpha=np.deg2rad(alpha_deg)))[0])

    root = brentq(dp, -14.0, 14.0, xtol=1e-10)
    assert abs(root - expected) <= FIG_7_15_TOLERANCE_DEG


def test_measurement_vector_order_and_bernoulli():
    ll = LateralLine(foil=FOIL, flow_angles_deg=(84.9, -84.9, 161.0), pressure_angles_deg=(156.3, 170.7, -156.3, -170.7),
                     measurement="normal_sq")
    flow = FoilUniformFlow(foil=FOIL, U=0.3, alpha=np.deg2rad(10.0))
    beta = ll.measurements(flow)
    assert beta.shape == (3 + 6,) and ll.n_differences == 6
    speed2 = np.abs(flow.velocity(ll.pressure_positions())) ** 2
    p = -0.5 * 1000.0 * speed2 * 1e-3
    pairs = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]  # ΔP_12, ΔP_13, ..., ΔP_34 (7.14)
    np.testing.assert_allclose(beta[3:], [p[i] - p[j] for i, j in pairs])
    tips, nrm, tan = ll.flow_geometry()
    np.testing.assert_allclose(beta[:3], np.real(np.conj(nrm) * flow.velocity(tips)) ** 2)
    # the pressure sensitivity is that of Bernoulli
    jac = pressure_jacobians(flow, ll.pressure_angles_deg)
    h = 1e-6
    for g in range(2):
        tp, tm = flow.params.copy(), flow.params.copy()
        tp[g] += h
        tm[g] -= h
        np.testing.assert_allclose(jac[:, g], (ll.pressures(flow, tp) - ll.pressures(flow, tm)) / (2 * h), atol=1e-8)


def test_routh_rule_is_the_limit_of_the_regular_part():
    zv = np.array([-10 + 3j, 4 + 4.5j, 8 - 2j])
    gv = np.array([-0.5, 0.8, 0.3])
    flow = FoilVortexFlow(foil=FOIL, U=0.2, alpha=0.1, vortices=tuple(zv), gammas=tuple(gv))
    g = routh_velocity(FOIL, 0.2, 0.1, zv, gv)
    ring = 1e-4 * np.exp(1j * np.linspace(0, 2 * np.pi, 64, endpoint=False))
    for k in range(zv.size):
        z = zv[k] + ring
        regular = np.conj(flow.velocity(z)) - gv[k] / (2j * np.pi * (z - zv[k]))
        assert abs(g[k] - np.conj(regular.mean())) < 1e-7
    # a vortex far upstream drifts with the free stream
    np.testing.assert_allclose(routh_velocity(FOIL, 0.2, 0.0, [-1e5 + 0j], [0.1]), [0.2], atol=1e-6)


def test_karman_street_sheds_at_the_strouhal_frequency():
    street = KarmanStreet(foil=FOIL, U=0.2, d=5.87, x_obs=-60.0, strouhal=0.22)
    # §7.4.2: 0.75 Hz at U = 0.2 m/s with St ≈ 0.22
    assert street.shedding_frequency == pytest.approx(0.75, abs=0.01)
    states = street.simulate(2.0, dt=0.02)
    # first vortex: shed at t = 0 from the upper edge with Γ < 0, moving downstream at about U
    first = [s for s in states if s.positions.size]
    assert first[0].gammas[0] < 0 and first[0].positions[0].imag > 0
    n_shed_expected = int(np.floor(2.0 * 2 * street.shedding_frequency)) + 1
    assert max(s.positions.size for s in states) <= n_shed_expected
    s = states[50]  # t = 1 s: the first vortex travelled about U·t = 20 cm; the second came from the lower edge
    assert s.positions[0].real - street.x_obs == pytest.approx(0.2 * CM_PER_M * 1.0, rel=0.15)
    assert s.positions.size == 2 and np.all(np.sign(s.gammas) == [-1, 1])
