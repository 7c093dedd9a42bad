"""Chapter 3 claims: Fig 3.4's flowfields (strong-flow regions, the random field's exponential
correlation at 0.5 % of the domain) and Fig 3.7's spirograph feasibility against Theorem 2's
boundary, written here from (3.34), (3.40) and (3.42)."""

import numpy as np
import pytest

from trajopt.control.feasibility import spirograph_feasibility_map
from trajopt.flows import RandomField, RankineVortex, UniformFlow

# targets.md, Chapter 3, Fig 3.4
FIG_3_4 = {
    "rankine": {"r_max": 30.0, "v_max": 1.5, "mu": 0.6},
    "random": {"correlation": 0.005, "max_speed": 1.4},
    "uniform_psi": (0.2, 0.6, 0.99),
}
# Fig 3.7: the vortex of Figs 3.4 and 3.10; (a) radius 2/3 r_max, (b) |ĉ0| = 1
FIG_3_7 = {"r_max": 30.0, "v_max": 1.5, "mu": 0.6, "radius_hat_a": 2 / 3, "center_hat_b": 1.0}
CORRELATION_TOLERANCE = 0.03  # absolute, on each lag; > 3 sampling standard errors (see the test)


# ------------------------------------------------------------------------------ Fig 3.4
def test_fig_3_4_rankine_strong_flow_region_is_the_annulus_of_3_34():
    """|f| ≥ 1 where v_max ρ/r_max ≥ 1 inside and v_max (ρ/r_max)^-μ ≥ 1 outside: the annulus
    r_max/v_max ≤ ρ ≤ r_max v_max^(1/μ) = [20, 58.97] for (30, 1.5, 0.6)."""
    p = FIG_3_4["rankine"]
    flow = RankineVortex(**p)
    inner, outer = p["r_max"] / p["v_max"], p["r_max"] * p["v_max"] ** (1 / p["mu"])
    assert inner == pytest.approx(20.0) and outer == pytest.approx(58.97, abs=0.01)
    rng = np.random.default_rng(0)
    rho = np.concatenate([np.linspace(0.0, 120.0, 2401), [inner, outer]])
    rho = rho[np.abs(rho - inner) > 1e-9 * inner]  # the closed boundary itself is |f| = 1 to rounding
    rho = rho[np.abs(rho - outer) > 1e-9 * outer]
    z = rho * np.exp(1j * rng.uniform(0, 2 * np.pi, rho.size))
    strong = np.abs(flow.velocity(z)) >= 1.0
    np.testing.assert_array_equal(strong, (rho > inner) & (rho < outer))
    # on the boundary circles the speed is the vehicle's own
    np.testing.assert_allclose(np.abs(flow.velocity(np.array([inner, 1j * outer]))), 1.0, rtol=1e-12)


@pytest.mark.parametrize("psi", FIG_3_4["uniform_psi"])
def test_fig_3_4_uniform_flow_has_no_strong_region(psi):
    xy = np.random.default_rng(1).uniform(-1e3, 1e3, (2, 500))
    z = xy[0] + 1j * xy[1]
    flow = UniformFlow(psi, 0.7)
    assert np.all(np.abs(flow.velocity(z)) == pytest.approx(psi)) and psi < 1


def test_fig_3_4_random_field_is_rescaled_to_a_partly_strong_field():
    f = RandomField(seed=73, extent=500.0, nodes=201, **FIG_3_4["random"])
    s = f.nodal_speed()
    assert s.max() == pytest.approx(FIG_3_4["random"]["max_speed"], rel=1e-12)
    strong = np.mean(s >= 1.0)
    assert 0.0 < strong < 0.5  # a shaded strong-flow region, not the whole field


def _lag_correlations(fields, lags):
    """Pooled empirical correlation of nodal values at integer node lags (dx, dy)."""
    out = []
    for dx, dy in lags:
        num = den = 0.0
        for u in fields:
            u = (u - u.mean()) / u.std()
            a = u[: u.shape[0] - dx, : u.shape[1] - dy]
            b = u[dx:, dy:]
            num += np.sum(a * b)
            den += a.size
        out.append(num / den)
    return np.array(out)


def test_fig_3_4_random_field_correlation_is_exponential_at_half_a_percent():
    """§3.1.3: exponential spatial correlation with scale 0.5 % of the domain (ℓ = 1 on a
    200-wide domain, nodes every ℓ/2). Over lags 0.5ℓ … 3ℓ along an axis and along the
    diagonal the pooled nodal correlation is exp(−d/ℓ): a Gaussian kernel (0.78, 0.37, 0.11, …)
    or a separable exp(−(|dx| + |dy|)/ℓ) (0.37 on the first diagonal, not 0.49) fails.
    Sampling error: ~10⁴ effectively independent values per lag (two components of one
    seeded field, 160 000 nodes, correlation area ~2πℓ² ≈ 25 nodes), a standard error below
    0.01 per lag."""
    ell_fraction = FIG_3_4["random"]["correlation"]
    fields = []
    for seed in (3,):
        f = RandomField(seed=seed, extent=100.0, nodes=401, **FIG_3_4["random"])
        g = f.grid
        v = f.velocity((g[:, None] + 1j * g[None, :]).ravel()).reshape(g.size, g.size)  # [ix, iy]
        fields += [v.real, v.imag]
    h = g[1] - g[0]
    ell = ell_fraction * 2 * 100.0
    assert ell == pytest.approx(2 * h)
    lags = [(1, 0), (2, 0), (3, 0), (4, 0), (6, 0), (0, 2), (1, 1), (2, 2)]
    d = np.array([np.hypot(dx, dy) * h for dx, dy in lags])
    rho = _lag_correlations(fields, lags)
    np.testing.assert_allclose(rho, np.exp(-d / ell), atol=CORRELATION_TOLERANCE)


# ------------------------------------------------------------------------------ Fig 3.7
def _theorem2_spirograph(omega_hat, center_hat, radius_hat, *, samples=2048):
    """Theorem 2 (3.42) on a counter-clockwise circle in the frame rotating at Ω, written from
    (3.34) and (3.40) at α = 0: f̃ = f(r̃) − iΩ r̃, with Ω = Ω̂ v_max / (2π r_max)."""
    p = FIG_3_7
    rm, vm, mu = p["r_max"], p["v_max"], p["mu"]
    om = omega_hat * vm / (2 * np.pi * rm)
    phi = np.linspace(0, 2 * np.pi, samples, endpoint=False)
    z = center_hat * rm + radius_hat * rm * np.exp(1j * phi)
    rho = np.abs(z)
    speed = np.where(rho <= rm, vm * rho / rm, vm * (np.maximum(rho, 1e-300) / rm) ** (-mu))
    f = 1j * z / np.where(rho > 0, rho, 1.0) * speed  # counter-clockwise, azimuthal
    ft = f - 1j * om * z
    e = 1j * np.exp(1j * phi)  # tangent
    along = (np.conj(e) * ft).real
    normal = (np.conj(1j * e) * ft).real
    ok = ((along <= 0) & (np.abs(ft) < 1)) | ((along > 0) & (np.abs(normal) <= 1))
    return bool(ok.all())


def _concentric_boundary(radius_hat):
    """Ω̂ at which a circle about the vortex centre stops being feasible: f̃ = i r̃ (g − Ω) is
    along the tangent with speed ρ|g − Ω|, so Theorem 2 holds iff Ω < g(ρ) + 1/ρ, i.e.
    Ω̂* = 2π (min(1, ρ̂^(−1−μ)) + r_max / (v_max ρ))."""
    p = FIG_3_7
    return 2 * np.pi * (min(1.0, radius_hat ** (-1 - p["mu"])) + 1.0 / (p["v_max"] * radius_hat))


@pytest.mark.parametrize("radius_hat", [FIG_3_7["radius_hat_a"], 0.25, 1.0, 4 / 3, 2.0, 3.0])
def test_fig_3_7_concentric_spirographs_end_at_the_closed_form_boundary(radius_hat):
    p = FIG_3_7
    flow = RankineVortex(r_max=p["r_max"], v_max=p["v_max"], mu=p["mu"])
    star = _concentric_boundary(radius_hat)
    omega_hat = star * np.array([-1.0, 0.0, 0.5, 0.98, 1.02, 1.5])
    m = spirograph_feasibility_map(flow, omega_hat=omega_hat, center_hat=0.0, radius_hat=radius_hat)
    np.testing.assert_array_equal(m.values, [True, True, True, True, False, False])


def _compare_with_theorem2(m, dims, fixed, step=0.02):
    """Library map against the dense Theorem 2 evaluation at every node whose verdict does not
    change when either swept coordinate moves by ±step (relative for Ω̂): the boundary is
    then where the reference puts it to within that step."""
    (n1, ax1), (n2, ax2) = dims
    checked = 0
    for i, v1 in enumerate(ax1):
        for j, v2 in enumerate(ax2):
            def verdict(a, b):
                return _theorem2_spirograph(**{n1: a, n2: b, **fixed})
            want = verdict(v1, v2)
            around = {verdict(v1 * (1 + s), v2) for s in (-step, step)} | {verdict(v1, v2 + s) for s in (-step, step)}
            if around != {want}:
                continue
            checked += 1
            assert bool(m.values[i, j]) == want, (n1, v1, n2, v2, want)
    return checked


def test_fig_3_7a_map_matches_theorem_2_over_omega_and_centre():
    p = FIG_3_7
    flow = RankineVortex(r_max=p["r_max"], v_max=p["v_max"], mu=p["mu"])
    omega_hat, centre = np.linspace(-2.0, 8.0, 11), np.linspace(0.0, 3.0, 13)
    m = spirograph_feasibility_map(flow, omega_hat=omega_hat, center_hat=centre, radius_hat=p["radius_hat_a"])
    checked = _compare_with_theorem2(m, [("omega_hat", omega_hat), ("center_hat", centre)],
                                     {"radius_hat": p["radius_hat_a"]})
    assert checked >= 0.8 * m.size and 0.1 < m.values.mean() < 0.9


def test_fig_3_7b_map_matches_theorem_2_over_omega_and_radius():
    p = FIG_3_7
    flow = RankineVortex(r_max=p["r_max"], v_max=p["v_max"], mu=p["mu"])
    omega_hat, radius = np.linspace(-2.0, 8.0, 11), np.linspace(0.1, 3.0, 13)
    m = spirograph_feasibility_map(flow, omega_hat=omega_hat, center_hat=p["center_hat_b"], radius_hat=radius)
    checked = _compare_with_theorem2(m, [("omega_hat", omega_hat), ("radius_hat", radius)],
                                     {"center_hat": p["center_hat_b"]})
    assert checked >= 0.8 * m.size and 0.1 < m.values.mean() < 0.9
