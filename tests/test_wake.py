"""Known answers for the wake-sensing model of Chapter 6: the leader's wake (6.1), the follower's
lifting line and pressure sensors (6.2)–(6.8), the relative kinematics (6.9)/(6.13), the
observability map of Fig 6.2 and the grid-filter pieces of §6.3."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from trajopt.errors import ProblemValueError
from trajopt.estimation import GridFilter
from trajopt.flows.lifting_line import (
    C17_ASPECT_RATIO,
    LiftingLine,
    casadi_pressure_function,
    pressure_coefficients_xp,
)
from trajopt.flows.wake import LeaderWake, vortex_profile, vortex_profile_derivative
from trajopt.observability.gramian import fisher_information, metric
from trajopt.vehicles.follower import (
    command_to_cruise_units,
    filter_shift,
    relative_rate,
    relative_step,
    relative_trajectory,
)
from trajopt.wake.estimation import (
    WakePressureLikelihood,
    altitude_sign_likelihood,
    pressure_log_likelihood,
    pressure_table,
    sign_log_likelihood,
    simulate_measurements,
    wake_filter_step,
    wake_grid,
)
from trajopt.wake.observability import (
    casadi_observability_function,
    default_axis,
    gramian_metrics,
    local_gramians,
    map_gramians,
    map_jacobians,
    observability_map,
    observability_map_loop,
    perturbation_sizes,
    sym3_eigenvalues_xp,
    vortex_response,
)

LINE = LiftingLine()
STATES = np.array([[0.3, 0.4, 0.05], [1.2, -0.7, 1.0], [-0.9, 1.6, 0.2], [0.05, -0.15, 0.08], [-1.7, -1.7, 0.05]])


@pytest.fixture(scope="module")
def maps():
    """The default 201 × 201 map for both scales of Γ_L named in targets.md (Fig 6.2 note)."""
    return {g: observability_map(LINE, gamma_l=g) for g in (1.0, 0.05)}


def singular_leader(line: LiftingLine = LINE) -> np.ndarray:
    """A leader whose +Γ_L vortex sits exactly on collocation point 7."""
    return np.array([line.collocation_y[7] - line.wake.half_span, 0.0])


# ----------------------------------------------------------------------------- wake (6.1)
def test_wake_upwash_is_equation_6_1():
    b, g = 1.3, 0.07
    wake = LeaderWake(span=b)
    y = np.linspace(-1.0, 1.0, 9)
    lead = np.array([[0.2, 0.5], [-0.4, -0.3]])
    w = wake.upwash(y, lead, g)
    for (yl, zl), row in zip(lead, w):
        s1, s2 = y - yl - b / 2, y - yl + b / 2
        expected = g * s1 / (2 * np.pi * (zl**2 + s1**2)) - g * s2 / (2 * np.pi * (zl**2 + s2**2))
        np.testing.assert_allclose(row, expected, rtol=1e-13)


def test_wake_downwash_behind_leader_upwash_outboard():
    wake = LeaderWake()
    assert wake.upwash(0.0, [0.0, 0.0], 1.0) == pytest.approx(-2 / np.pi)  # −2Γ/(πb) behind the centre
    assert wake.upwash(1.0, [0.0, 0.0], 1.0) > 0.0 and wake.upwash(-1.0, [0.0, 0.0], 1.0) > 0.0


def test_wake_is_a_potential_flow():
    """Divergence- and curl-free away from the vortices (central differences, h = 1e-5)."""
    wake, lead, g, h = LeaderWake(), np.array([0.3, -0.2]), 0.6, 1e-5
    y, z = np.array([0.1, -1.2, 0.9]), np.array([0.4, 0.3, -1.1])
    vy = (wake.velocity(y + h, z, lead, g)[0] - wake.velocity(y - h, z, lead, g)[0]) / (2 * h)
    wz = (wake.velocity(y, z + h, lead, g)[1] - wake.velocity(y, z - h, lead, g)[1]) / (2 * h)
    wy = (wake.velocity(y + h, z, lead, g)[1] - wake.velocity(y - h, z, lead, g)[1]) / (2 * h)
    vz = (wake.velocity(y, z + h, lead, g)[0] - wake.velocity(y, z - h, lead, g)[0]) / (2 * h)
    np.testing.assert_allclose(vy + wz, 0.0, atol=1e-8)
    np.testing.assert_allclose(wy - vz, 0.0, atol=1e-8)


def test_lamb_oseen_core_is_finite_and_matches_potential_outside():
    a = 0.05
    q = np.array([0.0, 1e-12, 1e-6, 1e-4, 2.5e-3, 0.04, 1.0])
    f = vortex_profile(q, a)
    assert np.all(np.isfinite(f)) and f[0] == pytest.approx(1 / a**2)
    np.testing.assert_allclose(vortex_profile(np.array([1.0]), a), 1.0, rtol=1e-12)  # r = 20 a
    h = 1e-9
    qq = q[2:]
    fd = (vortex_profile(qq + h, a) - vortex_profile(qq - h, a)) / (2 * h)
    np.testing.assert_allclose(vortex_profile_derivative(qq, a), fd, rtol=1e-5)
    assert vortex_profile_derivative(np.array([0.0]), a)[0] == pytest.approx(-0.5 / a**4)
    cored = LiftingLine(wake=LeaderWake(core_radius=a))
    p = cored.pressure_coefficients(np.append(singular_leader(cored), 0.05))
    assert np.all(np.isfinite(p))


# ----------------------------------------------------------------------------- lifting line
def glauert_rectangular_slope(aspect_ratio: float, n_terms: int = 40) -> float:
    """Prandtl's lifting-line slope of a flat rectangular wing, by Glauert's Fourier series.

    Monoplane equation Σ A_n sin nθ (μ n + sin θ) = μ α sin θ, μ = 2π c/(4b), odd n (symmetric
    loading), collocated at θ_k = kπ/(2N), k = 1..N; C_L = π A A_1 (Glauert 1926; Anderson,
    Fundamentals of Aerodynamics, §5.3.2).
    """
    n = np.arange(1, 2 * n_terms, 2)
    th = np.linspace(0.0, np.pi / 2, n_terms + 1)[1:]
    mu = np.pi / (2 * aspect_ratio)
    a = np.sin(np.outer(th, n)) * (mu * n[None, :] + np.sin(th)[:, None])
    coef = np.linalg.solve(a, mu * np.sin(th))
    return float(np.pi * aspect_ratio * coef[0])


def test_lift_slope_of_flat_rectangular_wing():
    """No leader: dC_L/dα of the A = 7.586 flat rectangle against Helmbold's equation.

    Reference: Helmbold's equation a = 2π A_e / (2 + sqrt(A_e² + 4)) (Helmbold 1942), the
    lifting-line slope corrected for a finite chord, which is what the 3/4-chord collocation
    of (6.5) adds to Prandtl's lifting line. Helmbold's formula is exact for an elliptic
    loading; a rectangular wing is less efficient, which Prandtl's theory expresses by
    Glauert's factor τ (a = 2π/(1 + 2(1 + τ)/A), i.e. the elliptic slope at the effective
    aspect ratio A_e = A/(1 + τ)). τ is computed here from Glauert's series (τ ≈ 0.188,
    Prandtl slope 4.784/rad), giving a = 4.616/rad; the uncorrected values are 4.841 (Helmbold,
    elliptic) and 4.972 (2π/(1 + 2/A)). A converged many-panel vortex lattice of the same wing
    gives ≈ 4.53/rad. Tolerance 3 %.
    """
    a_prandtl = glauert_rectangular_slope(C17_ASPECT_RATIO)
    tau = (2 * np.pi / a_prandtl - 1) * C17_ASPECT_RATIO / 2 - 1
    assert a_prandtl == pytest.approx(4.784, abs=2e-3) and tau == pytest.approx(0.188, abs=2e-3)
    a_eff = C17_ASPECT_RATIO / (1 + tau)
    helmbold = 2 * np.pi * a_eff / (2 + np.sqrt(a_eff**2 + 4))
    slope = LINE.lift_slope()
    assert slope == pytest.approx(helmbold, rel=0.03)
    assert slope < a_prandtl  # the finite chord lowers the slope below the lifting-line value


def test_circulation_converges_as_d_grows():
    """C_L without a leader and the sensors' section circulation with one: monotone, shrinking steps."""
    ds = [10, 20, 40, 80, 160]
    lead, g = np.array([0.3, -0.25]), 0.05
    cl, sections = [], []
    for d in ds:
        line = LiftingLine(n_vortices=d)
        cl.append(line.lift_slope())
        sections.append(line.station_circulation(line.circulation(lead, g)))
    steps = np.abs(np.diff(cl))
    assert np.all(np.diff(cl) < 0) and np.all(np.diff(steps) < 0)
    sec_steps = [np.abs(b - a).max() for a, b in itertools.pairwise(sections)]
    assert np.all(np.diff(sec_steps) < 0)
    assert sec_steps[-1] < 0.6 * sec_steps[-2]


def test_geometry_quarter_and_three_quarter_chord():
    c = 1 / C17_ASPECT_RATIO
    assert LINE.chord == pytest.approx(c)
    assert LINE.bound_x == pytest.approx(c / 4) and LINE.collocation_x == pytest.approx(3 * c / 4)
    np.testing.assert_allclose(LINE.collocation_y, -0.5 + (np.arange(40) + 0.5) / 40)
    np.testing.assert_allclose(LINE.stations, [-0.4, -0.2, 0.0, 0.2, 0.4], atol=1e-15)
    # no leader, alpha > 0: symmetric, positive loading, largest at the root
    circ = LiftingLine(alpha=0.05).circulation()
    np.testing.assert_allclose(circ, circ[::-1], rtol=1e-12)
    assert np.all(circ > 0) and np.argmax(circ) in (19, 20)


def test_pressure_is_equation_6_6_at_three_quarter_chord():
    """ΔC_p = −4Γ(y)/(π c) (c/x − 1)^½ at x = 3c/4, Γ(y_s) interpolated between element centres."""
    line = LiftingLine(alpha=0.03)
    om = STATES[0]
    circ = line.circulation(om[:2], om[2])
    nodes = np.concatenate(([-0.5], line.collocation_y, [0.5]))
    gam = np.interp(line.stations, nodes, np.concatenate(([0.0], circ, [0.0])))
    c, x = line.chord, 0.75 * line.chord
    expected = -4 * gam / (np.pi * c) * np.sqrt(c / x - 1)
    np.testing.assert_allclose(line.pressure_coefficients(om), expected, rtol=1e-12)


def test_batched_solve_equals_dense_solves_and_affine_form():
    line = LiftingLine(alpha=0.04)
    vz = np.array([0.0, 0.01, -0.02, 0.03, 0.0])
    p = line.pressure_coefficients(STATES, v_z=vz)
    for om, v, row in zip(STATES, vz, p):
        rhs = -(np.sin(line.alpha) - v) - om[2] * line.wake.upwash(line.collocation_y, om[:2])
        dense = line.station_matrix @ np.linalg.solve(line.influence_matrix, rhs)
        np.testing.assert_allclose(row, dense, rtol=1e-10, atol=1e-14)
    affine = line.pressure_offset(vz) + STATES[:, 2:] * line.unit_pressure(STATES[:, :2])
    np.testing.assert_allclose(p, affine, rtol=1e-10, atol=1e-14)
    resp = vortex_response(line, STATES[:, 0] + 0.5, STATES[:, 1]) - vortex_response(line, STATES[:, 0] - 0.5, STATES[:, 1])
    np.testing.assert_allclose(resp, line.unit_pressure(STATES[:, :2]), rtol=1e-10, atol=1e-14)


def test_climbing_follower_sees_less_lift():
    """The normal wash of (6.5) is sin α − V_z: climbing at V_z equals flying at sin α − V_z."""
    a, vz = 0.05, 0.01
    climb = LiftingLine(alpha=a).circulation(v_z=vz)
    lower = LiftingLine(alpha=float(np.arcsin(np.sin(a) - vz))).circulation()
    np.testing.assert_allclose(climb, lower, rtol=1e-12)
    assert LiftingLine(alpha=a).lift_coefficient(climb) < LiftingLine(alpha=a).lift_coefficient(LiftingLine(alpha=a).circulation())


def test_pressure_symmetries():
    """ΔC_p depends on z_L only through z_L² (even in z_L); mirroring y_L mirrors the sensors."""
    om = STATES.copy()
    mirror_z = om * [1, -1, 1]
    np.testing.assert_array_equal(LINE.pressure_coefficients(om), LINE.pressure_coefficients(mirror_z))
    mirror_y = om * [-1, 1, 1]
    np.testing.assert_allclose(LINE.pressure_coefficients(mirror_y), LINE.pressure_coefficients(om)[:, ::-1], rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("core", [0.0, 0.02])
def test_pressure_jacobian_matches_finite_differences(core):
    line = LiftingLine(wake=LeaderWake(core_radius=core))
    jac = line.pressure_jacobian(STATES)
    h = 1e-6
    for k in range(3):
        step = np.zeros(3)
        step[k] = h
        fd = (line.pressure_coefficients(STATES + step) - line.pressure_coefficients(STATES - step)) / (2 * h)
        np.testing.assert_allclose(jac[..., k], fd, rtol=1e-6, atol=1e-9)
    # linear in Γ_L: the Γ_L column is ΔC_p per unit Γ_L exactly
    np.testing.assert_allclose(jac[..., 2], line.unit_pressure(STATES[:, :2]), rtol=1e-12)


def test_xp_measurement_map_numpy_and_casadi():
    line = LiftingLine(alpha=0.02)
    ref = line.pressure_coefficients(STATES, v_z=0.01)
    xpv = pressure_coefficients_xp(np, STATES[:, 0][None], STATES[:, 1][None], STATES[:, 2][None], line.xp_constants, 0.01)
    np.testing.assert_allclose(xpv.T, ref, rtol=1e-10, atol=1e-14)
    f = casadi_pressure_function(line)
    for om, row in zip(STATES, ref):
        np.testing.assert_allclose(np.asarray(f(om, 0.01)).ravel(), row, rtol=1e-10, atol=1e-14)


def test_measurements_include_the_altitude_sign():
    q = LINE.measurements(STATES)
    assert q.shape == (5, 6)
    np.testing.assert_array_equal(q[:, 5], np.sign(STATES[:, 1]))


# ----------------------------------------------------------------------------- kinematics
def test_relative_kinematics_signs_and_exact_steps():
    u = np.array([0.7, -0.2])  # V_y, V_z in wingspans/s
    np.testing.assert_array_equal(relative_rate(u), [-0.7, 0.2, 0.0])
    om = relative_step([0.1, 0.2, 0.05], u, 0.5)
    np.testing.assert_allclose(om, [0.1 - 0.35, 0.2 + 0.1, 0.05])
    traj = relative_trajectory([0.0, 0.0, 0.05], np.tile(u, (4, 1)), 0.25)
    np.testing.assert_allclose(traj[-1], [-0.7, 0.2, 0.05])
    assert traj.shape == (5, 3)
    assert filter_shift(u, 0.2) == pytest.approx({"y_L": -0.14, "z_L": 0.04, "Gamma_L": 0.0})
    assert float(command_to_cruise_units(0.7, 51.75, 230.556)) == pytest.approx(0.7 * 51.75 / 230.556)


def test_filter_motion_follows_the_kinematics():
    """A point mass moved by filter_shift lands where relative_step puts the leader."""
    grid = wake_grid((-1, 1), (-1, 1), (0.02, 0.1), (41, 41, 5))
    start = np.array([0.0, 0.5, 0.06])
    prior = np.zeros(grid.shape)
    prior[grid.nearest_index(start)] = 1.0
    filt = GridFilter(grid, prior=prior)
    u, dt = np.array([0.5, -0.25]), 0.2  # moves exactly (−2, +1) cells
    filt.motion_update(filter_shift(u, dt))
    est = filt.map_estimate()
    np.testing.assert_allclose([est[n] for n in grid.names], relative_step(start, u, dt), atol=1e-12)


# ----------------------------------------------------------------------------- observability
def test_map_matches_the_loop_baseline():
    y, z = np.linspace(-1.6, 1.6, 9), np.linspace(-1.2, 1.2, 7)  # includes z_L = 0
    for g in (1.0, 0.05):
        fast = observability_map(LINE, y_l=y, z_l=z, gamma_l=g)
        slow = observability_map_loop(LINE, y_l=y, z_l=z, gamma_l=g, rtol=fast.attrs["rtol"])
        for v in ("unobservability_index", "condition_number"):
            np.testing.assert_allclose(fast[v].values, slow[v].values, rtol=1e-6)
        np.testing.assert_array_equal(fast.least_observable_state.values, slow.least_observable_state.values)


def test_map_dataset_layout(maps):
    ds = maps[1.0]
    assert dict(ds.sizes) == {"y_L": 201, "z_L": 201, "state": 3}
    for v in ("unobservability_index", "condition_number", "least_observable_state"):
        assert ds[v].dims == ("y_L", "z_L")
    np.testing.assert_allclose(ds.y_L, np.linspace(-2, 2, 201))
    assert np.all(np.isfinite(ds.unobservability_index)) and np.all(np.isfinite(ds.condition_number))
    assert set(np.unique(ds.least_observable_state.values)) <= {0, 1, 2}


def test_map_is_symmetric(maps):
    """ξ(y_L, −z_L) = ξ(y_L, z_L) (ΔC_p even in z_L, the sign sensor odd) and ξ(−y_L, z_L) = ξ(y_L, z_L)."""
    for ds in maps.values():
        xi = ds.unobservability_index.values
        np.testing.assert_allclose(xi, xi[:, ::-1], rtol=1e-8)
        np.testing.assert_allclose(xi, xi[::-1, :], rtol=1e-5)


def test_xi_grows_by_orders_of_magnitude_with_distance(maps):
    """Fig 6.2 / targets.md: ξ roughly 7 orders of magnitude larger 2 wingspans out than at the origin."""
    for ds in maps.values():
        xi = np.log10(ds.unobservability_index.values)
        y, z = np.meshgrid(ds.y_L, ds.z_L, indexing="ij")
        r = np.hypot(y, z)
        origin = np.median(xi[r < 0.1])
        rings = [np.median(xi[np.abs(r - rr) < 0.011]) for rr in (0.5, 1.0, 1.5, 2.0)]
        assert np.all(np.diff(rings) > 0.5)
        assert rings[-1] - origin > 6.0


def test_least_observable_state_depends_on_gamma_scale(maps):
    """targets.md, Fig 6.2 note: Γ_L least observable over most of the map at Γ_L ≈ 1, positions at 0.05."""
    los1 = maps[1.0].least_observable_state.values
    los05 = maps[0.05].least_observable_state.values
    assert np.mean(los1 == 2) > 0.8
    assert np.mean(los05 != 2) > 0.9


def test_closed_form_eigen_against_svd_and_eigh():
    y = default_axis(41)
    for g in (1.0, 0.05):
        e = perturbation_sizes(g)
        jac = map_jacobians(LINE, y, y, g, e)
        m = gramian_metrics(map_gramians(LINE, y, y, g, e), rtol=0.0)
        s = np.linalg.svd(jac, compute_uv=False)
        np.testing.assert_allclose(m["sigma_min"], s[..., -1] ** 2, rtol=1e-7)
        np.testing.assert_allclose(m["sigma_max"], s[..., 0] ** 2, rtol=1e-12)
        _, vecs = np.linalg.eigh(jac.swapaxes(-1, -2) @ jac)
        overlap = np.abs(np.einsum("...i,...i->...", vecs[..., :, 0], m["least_observable_vector"]))
        np.testing.assert_allclose(overlap, 1.0, atol=1e-6)
    rng = np.random.default_rng(3)
    a = rng.normal(size=(200, 3, 3))
    w = a + a.swapaxes(-1, -2)
    lam = np.stack(sym3_eigenvalues_xp(np, w[:, 0, 0], w[:, 0, 1], w[:, 0, 2], w[:, 1, 1], w[:, 1, 2], w[:, 2, 2]), -1)
    np.testing.assert_allclose(lam, np.linalg.eigvalsh(w), atol=1e-12)


def test_local_gramians_equal_the_map_and_tend_to_the_fisher_information():
    y, z = np.array([-1.3, 0.2, 0.9]), np.array([-0.8, 0.0, 0.45])
    g = 0.05
    w_map = map_gramians(LINE, y, z, g, perturbation_sizes(g))
    pts = np.stack([*np.meshgrid(y, z, indexing="ij"), np.full((3, 3), g)], axis=-1)
    np.testing.assert_allclose(local_gramians(LINE, pts), w_map, rtol=1e-9, atol=1e-12)
    # ε → 0: the empirical Gramian of ΔC_p becomes the Fisher information JᵀJ (2.16)–(2.19)
    off = pts[:, [0, 2]]
    small = local_gramians(LINE, off, eps=(1e-5, 1e-5, 1e-5 * g), sign_sensor=False)
    fisher = fisher_information(LINE.pressure_jacobian(off), 1.0)
    np.testing.assert_allclose(small, fisher, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(gramian_metrics(small)["unobservability_index"],
                               metric(fisher, "unobservability_index"), rtol=1e-5)


def test_casadi_observability_function_matches_numpy():
    f = casadi_observability_function(LINE)
    y, z = np.array([-1.1, 0.4]), np.array([-0.6, 1.3])
    ds = observability_map(LINE, y_l=y, z_l=z, gamma_l=0.05, sign_sensor=False)
    for i, yi in enumerate(y):
        for j, zj in enumerate(z):
            log_xi, _ = f([yi, zj], 0.05)
            assert float(log_xi) == pytest.approx(np.log(ds.unobservability_index.values[i, j]), rel=1e-6)


# ----------------------------------------------------------------------------- bad input
def test_leader_on_a_collocation_point_is_a_typed_error():
    lead = singular_leader()
    calls = [
        lambda: LINE.circulation(lead, 0.05),
        lambda: LINE.pressure_coefficients(np.append(lead, 0.05)),
        lambda: LINE.pressure_jacobian(np.append(lead, 0.05)),
        lambda: LINE.wake.upwash(LINE.collocation_y, lead),
        lambda: vortex_response(LINE, [lead[0] + 0.5], [0.0]),
        lambda: local_gramians(LINE, np.append(lead, 0.05)),
        lambda: observability_map(LINE, y_l=[lead[0]], z_l=[0.0, 0.5]),
    ]
    for call in calls:
        with pytest.raises(ProblemValueError) as err:
            call()
        assert err.value.field == "leader_position"
    # the leader at the refuelling slot (vortices at the wing tips) is not singular
    assert np.all(np.isfinite(LINE.pressure_coefficients([0.0, 0.0, 0.05])))


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: LiftingLine(n_vortices=1), "n_vortices"),
        (lambda: LiftingLine(aspect_ratio=0.5), "aspect_ratio"),
        (lambda: LiftingLine(stations=(0.1, 0.6)), "stations"),
        (lambda: LeaderWake(span=0.0), "wake.span"),
        (lambda: LeaderWake(core_radius=-0.1), "wake.core_radius"),
        (lambda: observability_map(LINE, y_l=[0.3], z_l=[0.2], gamma_l=0.0), "gamma_l"),
        (lambda: observability_map(LINE, y_l=[0.3], z_l=[0.2], gamma_l=-1.0), "gamma_l"),
        (lambda: observability_map(LINE, y_l=[0.3], z_l=[0.2], gamma_l=0.05, eps=(1e-3, 1e-3, 0.06)), "eps"),
        (lambda: local_gramians(LINE, [0.3, 0.2, -0.05]), "gamma_l"),
        (lambda: wake_grid(gamma_bounds=(0.0, 0.1)), "gamma_bounds"),
        (lambda: LINE.pressure_coefficients([0.3, np.nan, 0.05]), "omega"),
        (lambda: relative_step([0.1, 0.2, 0.05], [0.1, 0.2], 0.0), "dt"),
    ],
)
def test_bad_input_names_its_field(call, field):
    with pytest.raises(ProblemValueError) as err:
        call()
    assert err.value.field == field


# ----------------------------------------------------------------------------- estimation
def test_pressure_table_and_likelihoods():
    line = LiftingLine(alpha=0.03)
    grid = wake_grid((-1, 1), (-1, 1), (0.02, 0.1), (5, 4, 3))
    table = pressure_table(line, grid)
    pts = grid.points().reshape(grid.shape + (3,))
    direct = line.pressure_coefficients(pts) - line.pressure_offset()
    np.testing.assert_allclose(np.moveaxis(table, 0, -1), direct, rtol=1e-10, atol=1e-14)
    lik = WakePressureLikelihood(line, grid, 1e-3)
    meas, vz = line.pressure_coefficients(pts[2, 1, 1], v_z=0.02), 0.02
    ll = lik.loglik(grid.mesh, meas, v_z=vz)
    full = pressure_log_likelihood(line.pressure_coefficients(pts, v_z=vz), meas, 1e-3)
    np.testing.assert_allclose(ll - ll.max(), full - full.max(), rtol=1e-10, atol=1e-6)
    assert np.unravel_index(np.argmax(ll), grid.shape) == (2, 1, 1)
    sign = altitude_sign_likelihood(sigma=0.4)
    ls = sign.loglik(grid.mesh, -1.0)
    ref = sign_log_likelihood(pts[..., 1], -1.0, 0.4)
    np.testing.assert_allclose(ls - ls.max(), ref - ref.max(), atol=1e-12)


def test_grid_filter_converges_for_a_stationary_leader():
    """ΔC_p noise 1e-5 (§6.5), sign noise 0.1, uniform prior, ten updates.

    A leader on a grid node is found exactly (zero cells off: every neighbour predicts ΔC_p
    ~1e-3 away, a hundred noise deviations). Off the nodes the posterior settles on the node
    that best explains the readings; along the weakly observable (z_L, Γ_L) ridge that node can
    lie several cells from the truth at this noise level (the grid's resolution, not the
    filter's), so the off-node check is that the MAP is the grid's best fit and at most two
    cells off in y_L.
    """
    grid = wake_grid((-1.5, 1.5), (-1.5, 1.5), (0.02, 0.1), (61, 61, 17))
    pressure = WakePressureLikelihood(LINE, grid, 1e-5)
    sign = altitude_sign_likelihood(sigma=0.1)
    rng = np.random.default_rng(11)
    filt = GridFilter(grid)
    nodes = grid.points().reshape(grid.shape + (3,))
    on_node = [nodes[i, j, k] for i, j, k in zip(rng.integers(10, 51, 3), rng.integers(10, 51, 3), rng.integers(2, 15, 3))]
    off_node = [np.array([0.37, -0.62, 0.053]), np.array([-0.81, 0.44, 0.071])]
    for truth in on_node + off_node:
        filt.set_prior()
        for _ in range(10):
            dcp, zeta = simulate_measurements(LINE, truth, rng, noise_std=1e-5, sign_noise_std=0.1)
            wake_filter_step(filt, pressure, sign, dcp, zeta)
        est = np.array(list(filt.map_estimate().values()))
        cells = np.abs(est - truth) / [grid.spacing(n) for n in grid.names]
        if any(truth is t for t in on_node):
            np.testing.assert_allclose(cells, 0.0, atol=1e-9)
            continue
        fit = np.linalg.norm(LINE.pressure_coefficients(nodes) - LINE.pressure_coefficients(truth), axis=-1)
        fit[np.sign(nodes[..., 1]) != np.sign(truth[1])] = np.inf
        assert filt.map_index() == np.unravel_index(np.argmin(fit), grid.shape)
        assert cells[0] <= 2.0
