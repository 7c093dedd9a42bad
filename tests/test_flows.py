"""Known answers for the flow models: closed forms, limits, Jacobians against finite differences."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trajopt.errors import ProblemValueError
from trajopt.flows import LogShearFlow, RandomField, RankineVortex, UniformFlow, log_profile, make_flow

coords = st.floats(-80, 80, allow_nan=False)


def fd_jacobian(flow, z, h=1e-6, **kw):
    fx = (flow.velocity(z + h, **kw) - flow.velocity(z - h, **kw)) / (2 * h)
    fy = (flow.velocity(z + 1j * h, **kw) - flow.velocity(z - 1j * h, **kw)) / (2 * h)
    return fx, fy


def test_rankine_closed_form():
    f = RankineVortex(r_max=30, v_max=0.6, mu=0.8)
    # linear inside, peak v_max at r_max, power-law decay outside, counter-clockwise
    assert f.velocity(15.0) == pytest.approx(1j * 0.3)
    assert abs(f.velocity(30j)) == pytest.approx(0.6)
    assert abs(f.velocity(-60.0)) == pytest.approx(0.6 * 2 ** -0.8)
    assert np.angle(f.velocity(10.0)) == pytest.approx(np.pi / 2)
    # continuity across the eyewall
    assert abs(f.velocity(30 - 1e-9) - f.velocity(30 + 1e-9)) < 1e-9


@settings(max_examples=60, deadline=None)
@given(x=coords, y=coords)
def test_rankine_jacobian_matches_finite_differences(x, y):
    f = RankineVortex(30, 0.6, 0.8)
    z = np.array([complex(x, y)])
    if abs(abs(z[0]) - 30) < 1e-3 or abs(z[0]) < 1e-3:
        return  # the kink at r_max and the centre are excluded
    fx, fy = f.jacobian(z)
    nx, ny = fd_jacobian(f, z)
    np.testing.assert_allclose(fx, nx, atol=1e-7)
    np.testing.assert_allclose(fy, ny, atol=1e-7)


def test_rankine_batched_parameters_broadcast():
    f = RankineVortex()
    theta = np.array([[30, 0.6, 0.8], [40, 0.6, 0.8]])
    z = np.array([[10.0, 50.0], [10.0, 50.0]])
    v = f.velocity(z, theta)
    assert v[0, 0] == pytest.approx(1j * 0.2)
    assert v[1, 0] == pytest.approx(1j * 0.15)
    assert v.shape == (2, 2)


def test_rankine_rejects_bad_parameters():
    with pytest.raises(ProblemValueError, match="r_max"):
        RankineVortex(r_max=-1)
    with pytest.raises(ProblemValueError, match="mu"):
        RankineVortex(mu=-0.1)


def test_uniform_flow():
    f = UniformFlow(psi=0.4, heading=np.pi / 2)
    z = np.array([1 + 2j, -3j])
    np.testing.assert_allclose(f.velocity(z), 0.4j)
    fx, fy = f.jacobian(z)
    assert np.all(fx == 0) and np.all(fy == 0)


def test_random_field_is_seeded_rescaled_and_smooth():
    a = RandomField(seed=3, extent=50, nodes=101)
    b = RandomField(seed=3, extent=50, nodes=101)
    c = RandomField(seed=4, extent=50, nodes=101)
    z = np.array([1 + 2j, -10 + 7j, 33 - 20j])
    np.testing.assert_array_equal(a.velocity(z), b.velocity(z))
    assert not np.allclose(a.velocity(z), c.velocity(z))
    assert a.nodal_speed().max() == pytest.approx(1.4)
    # bicubic interpolation: analytic Jacobian agrees with finite differences
    fx, fy = a.jacobian(z)
    nx, ny = fd_jacobian(a, z)
    np.testing.assert_allclose(fx, nx, atol=1e-5)
    np.testing.assert_allclose(fy, ny, atol=1e-5)
    # undefined outside its domain, and says so
    assert np.isnan(a.velocity(np.array([60 + 0j]))).all()
    assert not a.contains(np.array([60 + 0j]))[0]


def test_random_field_has_exponential_correlation():
    """Empirical correlation of one component at lag ℓ is exp(-1) within sampling error."""
    f = RandomField(seed=0, extent=100, nodes=201, correlation=0.025)  # ℓ = 5 = 5 grid spacings
    rng = np.random.default_rng(1)
    p = rng.uniform(-90, 90, 4000) + 1j * rng.uniform(-90, 90, 4000)
    lag = 5.0
    u0 = f.velocity(p).real
    u1 = f.velocity(p + lag).real
    rho = np.corrcoef(u0, u1)[0, 1]
    assert rho == pytest.approx(np.exp(-1), abs=0.08)


def test_log_shear_profile_and_jacobian():
    assert log_profile(1000.0, 25.7, 12.0, 1000.0) == pytest.approx(25.7)
    assert log_profile(12.0, 25.7, 12.0, 1000.0) == pytest.approx(0.0)
    f = LogShearFlow()
    z = np.array([5000 + 3000j, -25000 + 100j])
    fx, fy = f.jacobian(z, altitude=500.0)
    nx, ny = fd_jacobian(f, z, h=1e-2, altitude=500.0)
    np.testing.assert_allclose(fx, nx, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(fy, ny, rtol=1e-6, atol=1e-12)
    h = 1e-4
    da = (f.velocity(z, altitude=500 + h) - f.velocity(z, altitude=500 - h)) / (2 * h)
    np.testing.assert_allclose(f.altitude_derivative(z, altitude=500.0), da, rtol=1e-6)
    with pytest.raises(ProblemValueError, match="h_ref"):
        LogShearFlow(h0=12.0, h_ref=5.0)


def test_make_flow_names_unknown_model():
    with pytest.raises(ProblemValueError, match="model"):
        make_flow("hurricane")
