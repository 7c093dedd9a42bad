"""Known-answer tests of the grid-based recursive Bayesian filter (2.22)–(2.25)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.estimation import (
    CustomLikelihood,
    GaussianLikelihood,
    Grid,
    GridFilter,
    GridHistory,
    PrecomputedGaussian,
    SignLikelihood,
    as_leading,
)


# ----------------------------------------------------------------------------- helpers
def linear_predict(params, *, H):
    """y = H theta for a (K, G) matrix H, vectorised over broadcastable parameter arrays."""
    out = 0.0
    for g, p in enumerate(params):
        out = out + as_leading(H[:, g], params) * p
    return out


def kalman_update(m, P, H, R, y):
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    return m + K @ (y - H @ m), (np.eye(m.size) - K @ H) @ P


def gaussian_log_prior(grid, m, P):
    pts = grid.points() - m
    q = np.einsum("ni,ij,nj->n", pts, np.linalg.inv(P), pts)
    return (-0.5 * q).reshape(grid.shape)


def grid_mean_cov(filt):
    mu = np.array(list(filt.mean().values()))
    return mu, filt.covariance()


# ----------------------------------------------------------------------------- Kalman agreement
def test_static_linear_gaussian_matches_kalman():
    """Correlated 2-D Gaussian prior, six scalar measurements: mean and covariance as the KF.

    Tolerance: the posterior std is about 10 grid spacings h, so the node-sampled Gaussian
    has the continuous moments up to exponentially small terms; we demand 1e-3 h on the
    mean and 1e-3 h**2 on the covariance.
    """
    rng = np.random.default_rng(0)
    m0 = np.array([0.3, -0.2])
    P0 = np.array([[0.5, 0.15], [0.15, 0.3]])
    truth = rng.multivariate_normal(m0, P0)
    H = rng.normal(size=(6, 2))
    sigma = 0.4
    y = H @ truth + rng.normal(0, sigma, 6)
    m, P = kalman_update(m0, P0, H, sigma**2 * np.eye(6), y)

    grid = Grid.from_bounds({"a": (m0[0] - 4, m0[0] + 4), "b": (m0[1] - 4, m0[1] + 4)}, [641, 641])
    h = max(grid.spacing("a"), grid.spacing("b"))
    filt = GridFilter(grid, log_prior=gaussian_log_prior(grid, m0, P0))
    lik = GaussianLikelihood(linear_predict, sigma)
    for k in range(3):  # two measurements per update, three updates
        filt.update(lik, y[2 * k : 2 * k + 2], H=H[2 * k : 2 * k + 2])
    mu, cov = grid_mean_cov(filt)
    assert np.sqrt(min(P[0, 0], P[1, 1])) > 8 * h
    np.testing.assert_allclose(mu, m, atol=1e-3 * h)
    np.testing.assert_allclose(cov, P, atol=1e-3 * h**2)


@pytest.mark.parametrize("boundary", ["drop", "clamp"])
def test_random_walk_with_motion_matches_kalman(boundary):
    """Eight steps of shift + process noise + measurement; the KF predicts m += d, P += Q.

    The shift is fractional (0.37 and -1.6 cells), the process noise 1.5-2 cells; the
    interpolation variance is compensated, so the grid tracks the KF to 0.01 h in the mean
    and 0.02 h**2 in the covariance (h the larger spacing).
    """
    rng = np.random.default_rng(1)
    grid = Grid.from_bounds({"y": (-6.0, 6.0), "z": (-6.0, 6.0)}, [241, 201])
    hy, hz = grid.spacing("y"), grid.spacing("z")
    h = max(hy, hz)
    d = np.array([0.37 * hy, -1.6 * hz])
    q = np.array([1.5 * hy, 2.0 * hz])
    m = np.array([-0.8, 1.0])
    P = np.diag([0.3, 0.2])
    filt = GridFilter(grid, log_prior=gaussian_log_prior(grid, m, P))
    sigma = 0.25
    lik = GaussianLikelihood(linear_predict, sigma)
    truth = rng.multivariate_normal(m, P)
    for _ in range(8):
        truth = truth + d + rng.normal(0, q)
        H = rng.normal(size=(2, 2))
        yk = H @ truth + rng.normal(0, sigma, 2)
        m, P = m + d, P + np.diag(q**2)
        m, P = kalman_update(m, P, H, sigma**2 * np.eye(2), yk)
        filt.motion_update({"y": d[0], "z": d[1]}, noise_std={"y": q[0], "z": q[1]}, boundary=boundary)
        filt.update(lik, yk, H=H)
    mu, cov = grid_mean_cov(filt)
    np.testing.assert_allclose(mu, m, atol=0.01 * h)
    np.testing.assert_allclose(cov, P, atol=0.02 * h**2)


def test_without_compensation_interpolation_adds_variance():
    """The uncompensated fractional shift adds f(1-f) h**2 per step: the test above would fail."""
    grid = Grid.from_bounds({"y": (-5.0, 5.0)}, 201)
    h = grid.spacing("y")
    P0 = 0.2
    lp = gaussian_log_prior(grid, np.zeros(1), np.array([[P0]]))
    f_on = GridFilter(grid, log_prior=lp)
    f_off = GridFilter(grid, log_prior=lp)
    q = 2.0 * h
    for _ in range(5):
        f_on.motion_update(0.5 * h, noise_std=q)
        f_off.motion_update(0.5 * h, noise_std=q, compensate_interpolation=False)
    want = P0 + 5 * q**2
    assert abs(f_on.covariance()[0, 0] - want) < 1e-3 * h**2
    extra = f_off.covariance()[0, 0] - want
    assert extra == pytest.approx(5 * 0.25 * h**2, rel=1e-2)


# ----------------------------------------------------------------------------- calibration
def test_credible_interval_calibration():
    """Truth from the uniform prior, 4 noisy nonlinear measurements: the 90 % equal-tailed
    interval of each parameter covers the truth 90 +- 5 % of 400 seeded runs."""
    rng = np.random.default_rng(2)
    grid = Grid.from_bounds({"a": (0.5, 2.0), "b": (0.1, 1.0)}, [151, 121])
    xs = np.array([0.5, 1.0, 2.0, 3.0])
    sigma = 0.08

    def predict(params, *, x):
        a, b = params
        return a * np.exp(-b * as_leading(x, params))

    lik = GaussianLikelihood(predict, sigma)
    filt = GridFilter(grid)
    runs = 400
    hits = np.zeros(2)
    for _ in range(runs):
        a, b = rng.uniform(0.5, 2.0), rng.uniform(0.1, 1.0)
        y = a * np.exp(-b * xs) + rng.normal(0, sigma, xs.size)
        filt.set_prior()
        filt.update(lik, y, x=xs)
        for i, (name, t) in enumerate((("a", a), ("b", b))):
            lo, hi = filt.credible_interval(name, 0.9)
            hits[i] += lo <= t <= hi
    coverage = hits / runs
    assert np.all(np.abs(coverage - 0.9) <= 0.05), coverage


# ----------------------------------------------------------------------------- underflow
def _uniform_flow(params, *, angles):
    u, v = params
    phi = as_leading(angles, params)
    return u * np.cos(phi) + v * np.sin(phi)


def test_64_sensors_sigma_001_no_underflow():
    """64 sensors at sigma = 0.01: finite, normalised posterior with the MAP at the truth."""
    rng = np.random.default_rng(3)
    grid = Grid.from_bounds({"u": (-1.0, 1.0), "v": (-1.0, 1.0)}, 81)
    angles = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    truth = {"u": grid.axes[0][55], "v": grid.axes[1][23]}
    y = _uniform_flow((truth["u"], truth["v"]), angles=angles) + rng.normal(0, 0.01, 64)
    lik = GaussianLikelihood(_uniform_flow, 0.01)
    filt = GridFilter(grid).update(lik, y, angles=angles)
    assert np.all(np.isfinite(filt.posterior))
    assert filt.posterior.sum() == pytest.approx(1.0, abs=1e-12)
    assert filt.map_estimate() == truth
    # the same measurements in the linear domain underflow at every node: the log domain is needed
    ll = lik.loglik(grid.mesh, y + 0.05, angles=angles)
    assert np.all(np.exp(ll) == 0.0)
    filt2 = GridFilter(grid).update(lik, y + 0.05, angles=angles)
    assert filt2.posterior.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.isfinite(filt2.entropy())


# ----------------------------------------------------------------------------- motion update
def test_pure_shift_moves_map_by_exact_displacement():
    grid = Grid.from_bounds({"x": (0.0, 10.0), "y": (-2.0, 2.0), "g": (0.0, 1.0)}, [51, 41, 11])
    hx, hy = grid.spacing("x"), grid.spacing("y")
    lp = gaussian_log_prior(grid, np.array([3.0, 0.3, 0.5]), np.diag([0.3, 0.1, 0.05]))
    filt = GridFilter(grid, log_prior=lp)
    before = filt.map_index()
    old = filt.log_posterior.copy()
    filt.motion_update({"x": 7 * hx, "y": -4 * hy})
    after = filt.map_index()
    assert (after[0] - before[0], after[1] - before[1], after[2] - before[2]) == (7, -4, 0)
    m_before = grid.values_at(before)
    m_after = filt.map_estimate()
    assert m_after["x"] - m_before["x"] == pytest.approx(7 * hx, abs=1e-12)
    assert m_after["y"] - m_before["y"] == pytest.approx(-4 * hy, abs=1e-12)
    # away from the inflow edge the shifted log-density is the old one, exactly
    new = filt.log_posterior
    np.testing.assert_allclose(new[7:, : 41 - 4] - new[7, 0, 0], old[:-7, 4:] - old[0, 4, 0], rtol=0, atol=1e-12)
    assert np.all(new[:7] == -np.inf) and np.all(new[:, 41 - 4 :] == -np.inf)


def test_fractional_shift_moves_mean_exactly():
    grid = Grid.from_bounds({"x": (-5.0, 5.0)}, 101)
    filt = GridFilter(grid, log_prior=gaussian_log_prior(grid, np.zeros(1), np.array([[0.25]])))
    m0 = filt.mean()["x"]
    filt.motion_update(0.237)
    assert filt.mean()["x"] - m0 == pytest.approx(0.237, abs=1e-12)


def test_boundary_drop_and_clamp():
    grid = Grid.from_bounds({"x": (0.0, 1.0)}, 11)
    prior = np.zeros(11)
    prior[[8, 9, 10]] = [0.2, 0.3, 0.5]
    clamp = GridFilter(grid, prior=prior).motion_update(0.25, boundary="clamp")
    # 2.5 cells up: everything piles into the last cell
    assert clamp.posterior[-1] == pytest.approx(1.0)
    drop = GridFilter(grid, prior=prior).motion_update(0.15, boundary="drop")
    # 1.5 cells up: new[i] = (old[i-1] + old[i-2]) / 2, so cell 9 keeps 0.1 and cell 10
    # keeps 0.25; the remaining 0.65 left the grid and the rest is renormalised
    np.testing.assert_allclose(drop.posterior[[9, 10]], np.array([0.1, 0.25]) / 0.35)
    assert drop.posterior[:9].sum() == 0.0
    with pytest.raises(ProblemValueError, match="left the grid"):
        GridFilter(grid, prior=prior).motion_update(0.4, boundary="drop")


def test_motion_needs_uniform_axis():
    grid = Grid({"x": [0.0, 0.1, 0.3, 0.6], "y": [0.0, 1.0]})
    with pytest.raises(ProblemValueError, match="shift.x"):
        GridFilter(grid).motion_update({"x": 0.1})
    GridFilter(grid).motion_update({"y": 0.5})  # a uniform axis may move


# ----------------------------------------------------------------------------- likelihood forms
def test_precomputed_and_fallback_paths_equal_fast_path():
    rng = np.random.default_rng(4)
    grid = Grid.from_bounds({"r": (1.0, 3.0), "v": (0.1, 1.0), "m": (0.2, 0.9)}, [17, 13, 11])
    z = rng.normal(size=4) + 1j * rng.normal(size=4)

    def predict(params, *, z):
        r, v, mu = params
        zz = as_leading(z, params)
        x = np.abs(zz) / r
        return np.where(x <= 1, x, x ** (-mu)) * (v * 1j * zz / np.abs(zz))

    def predict_broadcast(params, *, z):  # independent of v: shape (4, 17, 1, 11), numpy path
        r, _, mu = params
        zz = as_leading(z, params)
        x = np.abs(zz) / r
        return np.where(x <= 1, x, x ** (-mu)) * (0.5 * 1j * zz / np.abs(zz))

    meas = predict((np.array(2.0), np.array(0.5), np.array(0.6)), z=z) + 0.01
    a = GridFilter(grid).update(GaussianLikelihood(predict, 0.05, sigma_imag=0.08), meas, z=z)
    pre = GaussianLikelihood(predict, 0.05, sigma_imag=0.08).precompute(grid, z=z)
    b = GridFilter(grid).update(pre, meas)
    c = GridFilter(grid).update(
        GaussianLikelihood(lambda p, *, z: predict(p, z=z).copy(order="F"), 0.05, sigma_imag=0.08), meas, z=z
    )
    np.testing.assert_allclose(b.log_posterior, a.log_posterior, atol=1e-9)
    np.testing.assert_allclose(c.log_posterior, a.log_posterior, atol=1e-9)
    assert isinstance(pre, PrecomputedGaussian)
    # a prediction that does not depend on v stays unexpanded; the posterior is flat in v and
    # equals the full-grid result on the v = 0.5 slice
    d = GridFilter(grid).update(GaussianLikelihood(predict_broadcast, 0.05, sigma_imag=0.08), meas, z=z)
    assert np.allclose(np.ptp(d.log_posterior, axis=1), 0.0, atol=1e-12)
    grid_v = Grid({"r": grid.axes[0], "v": [0.5, 0.6], "m": grid.axes[2]})
    e = GridFilter(grid_v).update(GaussianLikelihood(predict, 0.05, sigma_imag=0.08), meas, z=z)
    np.testing.assert_allclose(
        d.log_posterior[:, 0] + np.log(13),
        e.log_posterior[:, 0] - np.logaddexp.reduce(e.log_posterior[:, 0].ravel()),
        atol=1e-9,
    )


def test_complex_measurement_is_two_real_components():
    grid = Grid.from_bounds({"a": (-1, 1), "b": (-1, 1)}, 31)

    def cpred(params):
        a, b = params
        return np.stack(np.broadcast_arrays(a + 1j * b, a * b + 1j * (a - b)))

    def rpred(params):
        c = cpred(params)
        return np.concatenate([c.real, c.imag])

    m = np.array([0.2 + 0.1j, -0.3 + 0.05j])
    x = GridFilter(grid).update(GaussianLikelihood(cpred, [0.1, 0.2], sigma_imag=[0.3, 0.4]), m)
    y = GridFilter(grid).update(GaussianLikelihood(rpred, [0.1, 0.2, 0.3, 0.4]), np.concatenate([m.real, m.imag]))
    np.testing.assert_allclose(x.log_posterior, y.log_posterior, atol=1e-12)


def test_fused_update_equals_sequential_updates():
    grid = Grid.from_bounds({"u": (0.0, 1.0), "al": (-0.5, 0.5)}, [41, 31])
    flow = GaussianLikelihood(lambda p, *, k: p[0] * np.cos(p[1] + as_leading(k, p)), 0.05)
    press = GaussianLikelihood(lambda p: p[0] ** 2 * np.sin(p[1]), 0.02)
    k = np.array([0.0, 0.7, 1.4])
    fy = np.array([0.31, 0.25, 0.05])
    py = 0.03
    fused = GridFilter(grid).update([flow.observe(fy, k=k), press.observe(py)])
    seq = GridFilter(grid).update(flow, fy, k=k).update(press, py)
    np.testing.assert_allclose(fused.log_posterior, seq.log_posterior, atol=1e-10)


def test_sign_likelihood_forms():
    grid = Grid.from_bounds({"z": (-1.0, 1.0)}, 40)  # even count: no node at 0
    zpred = lambda p: p[0]  # noqa: E731
    f = GridFilter(grid).update(SignLikelihood(zpred, p_correct=0.9), 1.0)
    assert f.posterior[grid.axes[0] > 0].sum() == pytest.approx(0.9)
    sigma = 0.8
    g = GridFilter(grid).update(SignLikelihood(zpred, sigma=sigma), 1.0)
    h = GridFilter(grid).update(SignLikelihood(zpred, p_correct=1 / (1 + np.exp(-2 / sigma**2))), 1.0)
    np.testing.assert_allclose(g.posterior, h.posterior, atol=1e-12)
    # (6.12) with a noisy reading zeta = 0.3: ratio exp(-(1-0.3)^2/2s^2) / exp(-(-1-0.3)^2/2s^2)
    r = GridFilter(grid).update(SignLikelihood(zpred, sigma=sigma), 0.3).posterior
    ratio = r[-1] / r[0]
    assert ratio == pytest.approx(np.exp((1.3**2 - 0.7**2) / (2 * sigma**2)))


def test_custom_likelihood_and_impossible_measurement_leave_state():
    grid = Grid.from_bounds({"x": (0.0, 1.0)}, 11)
    filt = GridFilter(grid)
    before = filt.log_posterior.copy()
    impossible = CustomLikelihood(lambda p, m: np.where(p[0] > 2.0, 0.0, -np.inf))
    with pytest.raises(ProblemValueError, match="impossible"):
        filt.update(impossible, 0.0)
    nan = GaussianLikelihood(lambda p: np.where(p[0] > 0.5, np.nan, p[0]), 0.1)
    with pytest.raises(ProblemValueError, match="NaN"):
        filt.update(nan, 0.0)
    np.testing.assert_array_equal(filt.log_posterior, before)
    half = CustomLikelihood(lambda p, m: np.where(p[0] >= 0.5, 0.0, -np.inf))
    filt.update(half, None)
    np.testing.assert_allclose(filt.posterior, np.where(grid.axes[0] >= 0.5, 1 / 6, 0.0))


# ----------------------------------------------------------------------------- outputs
def test_marginals_mean_interval_entropy_known_answers():
    grid = Grid.from_bounds({"a": (0.0, 1.0), "b": (0.0, 2.0), "c": (-1.0, 1.0)}, [11, 5, 3])
    pa = np.linspace(1, 2, 11)
    pa /= pa.sum()
    pb = np.array([0.1, 0.2, 0.4, 0.2, 0.1])
    pc = np.array([0.25, 0.5, 0.25])
    prior = pa[:, None, None] * pb[None, :, None] * pc[None, None, :]
    filt = GridFilter(grid, prior=prior)
    np.testing.assert_allclose(filt.marginal("a"), pa)
    np.testing.assert_allclose(filt.marginal("c", "b"), np.outer(pc, pb))
    m = filt.marginals()
    assert list(m) == ["a", "b", "c"]
    np.testing.assert_allclose(m["b"], pb)
    assert filt.mean()["b"] == pytest.approx(1.0)
    cov = filt.covariance()
    assert cov[1, 1] == pytest.approx(2 * (0.1 * 1.0**2 + 0.2 * 0.5**2))  # nodes 0, 0.5, ..., 2
    assert abs(cov[0, 1]) < 1e-15 and abs(cov[1, 2]) < 1e-15
    assert filt.entropy() == pytest.approx(-np.sum(prior * np.log(prior)))
    # the b marginal is symmetric: the interval is symmetric about 1; mass 0.1 in the first
    # cell [-0.25, 0.25] puts the 5 % quantile halfway into it
    lo, hi = filt.credible_interval("b", 0.9)
    assert lo == pytest.approx(0.0) and hi == pytest.approx(2.0)
    assert filt.map_estimate() == {"a": 1.0, "b": 1.0, "c": 0.0}
    dens = filt.marginal("b", density=True)
    assert dens.sum() * 0.5 == pytest.approx(1.0)


def test_uniform_prior_interval_and_entropy():
    grid = Grid.from_bounds({"x": (0.0, 1.0)}, 101)
    filt = GridFilter(grid)
    h = 0.01
    lo, hi = filt.credible_interval("x", 0.9)
    assert lo == pytest.approx(-h / 2 + 0.05 * (1 + h))
    assert hi == pytest.approx(-h / 2 + 0.95 * (1 + h))
    assert filt.entropy() == pytest.approx(np.log(101))
    assert filt.entropy(differential=True) == pytest.approx(np.log(1.01))


@pytest.mark.parametrize("g", [1, 4])
def test_any_dimension_separable_model(g):
    """A separable likelihood on a G-D grid has the 1-D filters' marginals as its marginals."""
    names = [f"p{i}" for i in range(g)]
    grid = Grid.from_bounds({n: (-1.0, 1.0) for n in names}, 9 if g == 4 else 41)
    y = np.linspace(-0.5, 0.5, g)

    def predict(params):
        return np.stack(np.broadcast_arrays(*params))

    filt = GridFilter(grid).update(GaussianLikelihood(predict, 0.3), y)
    for i, n in enumerate(names):
        one = Grid({n: grid.axes[i]})
        f1 = GridFilter(one).update(GaussianLikelihood(lambda p: p[0], 0.3), y[i])
        np.testing.assert_allclose(filt.marginal(n), f1.posterior, atol=1e-12)


def test_history_records_every_step():
    grid = Grid.from_bounds({"a": (0.0, 1.0), "b": (0.0, 1.0)}, [21, 11])
    filt = GridFilter(grid)
    lik = GaussianLikelihood(lambda p: p[0] + p[1], 0.1)
    hist = GridHistory(grid)
    maps, means = [], []
    for t in range(5):
        filt.update(lik, 0.8 + 0.05 * t)
        hist.record(filt, t * 0.5)
        maps.append(filt.map_estimate())
        means.append(filt.mean())
    assert len(hist) == 5
    assert hist.marginal("a").shape == (5, 21)
    np.testing.assert_allclose(hist.marginal("b")[-1], filt.marginal("b"))
    for name in grid.names:  # the record's estimates are the filter's at each step
        np.testing.assert_array_equal(hist.estimates("map")[name], [m[name] for m in maps])
        np.testing.assert_allclose(hist.estimates("mean")[name], [m[name] for m in means], rtol=1e-14)
    assert hist.times == [0.0, 0.5, 1.0, 1.5, 2.0]
    # the same steps appended as one block
    block = GridHistory(grid)
    block.extend(np.array([hist._all_rows()[k] for k in range(5)]), np.concatenate(hist._modes), hist.times)
    for kind in ("map", "mean"):
        for name, v in block.estimates(kind).items():
            np.testing.assert_array_equal(v, hist.estimates(kind)[name])
    with pytest.raises(ProblemValueError, match="marginals"):
        block.extend(np.zeros((2, 31)), np.zeros(2, dtype=int), [0.0, 1.0])
    xr = pytest.importorskip("xarray")
    ds = hist.to_dataset()
    assert isinstance(ds, xr.Dataset)
    assert ds["marginal_a"].dims == ("time", "a")


# ----------------------------------------------------------------------------- input checking
def test_bad_input_raises_typed_errors():
    with pytest.raises(ProblemValueError, match="axes.x"):
        Grid({"x": [0.0, 0.0, 1.0]})
    with pytest.raises(ProblemValueError, match="counts.x"):
        Grid.from_bounds({"x": (0, 1)}, 1)
    with pytest.raises(ProblemValueError, match="bounds.x"):
        Grid.from_bounds({"x": (1, 0)}, 5)
    with pytest.raises(ProblemValueError, match="sigma"):
        GaussianLikelihood(lambda p: p[0], 0.0)
    with pytest.raises(ProblemTypeError, match="predict"):
        GaussianLikelihood(3.0, 0.1)
    grid = Grid.from_bounds({"x": (0, 1)}, 5)
    filt = GridFilter(grid)
    with pytest.raises(ProblemValueError, match="measurement"):
        filt.update(GaussianLikelihood(lambda p: p[0], 0.1))
    with pytest.raises(ProblemValueError, match="level"):
        filt.credible_interval("x", 1.0)
    with pytest.raises(ProblemValueError, match="axis"):
        filt.marginal("nope")
    with pytest.raises(ProblemValueError, match="boundary"):
        filt.motion_update(0.1, boundary="wrap")
    with pytest.raises(ProblemValueError, match="noise_std"):
        filt.motion_update(0.1, noise_std=-1.0)
    with pytest.raises(ProblemValueError, match="predict"):
        filt.update(GaussianLikelihood(lambda p: np.zeros((2, 3, 5)), 0.1), np.zeros(2))
    with pytest.raises(ProblemValueError, match="prior"):
        GridFilter(grid, prior=np.zeros(5))


# ----------------------------------------------------------------------------- properties
@settings(max_examples=40, deadline=None)
@given(
    meas=st.lists(st.floats(-3, 3), min_size=1, max_size=4),
    sigma=st.floats(0.005, 2.0),
    shift=st.floats(-0.4, 0.4),
    noise=st.floats(0.0, 0.3),
)
def test_posterior_is_a_normalised_distribution(meas, sigma, shift, noise):
    grid = Grid.from_bounds({"a": (-1.0, 1.0), "b": (0.0, 2.0)}, [23, 17])
    lik = GaussianLikelihood(lambda p, *, x: p[0] + p[1] * as_leading(x, p), sigma)
    x = np.linspace(0, 1, len(meas))
    filt = GridFilter(grid).update(lik, np.array(meas), x=x)
    filt.motion_update({"a": shift}, noise_std={"b": noise}, boundary="clamp")
    p = filt.posterior
    assert np.all(p >= 0) and np.all(np.isfinite(p))
    assert p.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.logaddexp.reduce(filt.log_posterior.ravel()) == pytest.approx(0.0, abs=1e-12)
    lo, hi = filt.credible_interval("a", 0.5)
    assert lo <= hi
