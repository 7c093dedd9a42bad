"""Known-answer tests of the particle filter (2.26)–(2.27) and the resampling schemes."""

from __future__ import annotations

import numpy as np
import pytest

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.estimation import GaussianLikelihood, ParticleFilter, as_leading, resampling
from trajopt.estimation.resampling import SCHEMES, effective_sample_size

# weights with zeros, several with N w_i > 1 and many below 1/N
N = 20
_raw = np.array(
    [0.0, 5.0, 0.3, 2.2, 0.0, 0.05, 1.0, 3.7, 0.6, 0.01, 0.9, 1.3, 0.0, 0.45, 2.9, 0.2, 0.7, 0.15, 1.1, 0.4]
)
W = _raw / _raw.sum()
REPS = 4000


def _counts(draw, reps=REPS, seed=0):
    rng = np.random.default_rng(seed)
    return np.stack([np.bincount(draw(W, rng), minlength=N) for _ in range(reps)])


def _zscores(counts):
    """(mean offspring - N w) / its standard error; the variance of every scheme is at most
    the multinomial one, N w (1 - w), so that bound gives the error."""
    var_bound = N * W * (1 - W)
    se = np.sqrt(np.maximum(var_bound, 1e-300) / counts.shape[0])
    return (counts.mean(axis=0) - N * W) / se


@pytest.mark.parametrize("name", list(SCHEMES))
def test_expected_offspring_is_n_times_weight(name):
    counts = _counts(SCHEMES[name])
    assert np.all(counts.sum(axis=1) == N)
    assert np.all(counts[:, W == 0] == 0)
    z = _zscores(counts)
    # 20 particles, seeded: |z| < 4.5 has a false-alarm probability below 1e-4 in all
    assert np.all(np.abs(z[W > 0]) < 4.5), z


def test_systematic_gives_floor_or_ceil():
    counts = _counts(SCHEMES["systematic"], reps=500)
    assert np.all(counts >= np.floor(N * W) - 1e-9) and np.all(counts <= np.ceil(N * W) + 1e-9)


def test_residual_gets_floor_copies_deterministically():
    counts = _counts(SCHEMES["residual"], reps=500)
    assert np.all(counts >= np.floor(N * W))


def test_residual_remainder_is_drawn_in_proportion_to_the_n_weight_residuals():
    """The library's residual scheme: beyond the floor(N w_i) deterministic copies, the
    R = N − Σ floor(N w_i) remaining draws are multinomial with p_i = (N w_i − floor(N w_i)) / R.
    The variant that takes residuals of w rather than N w (filterpy's) draws the remainder with
    the wrong p and fails here; so does one that skips the deterministic copies."""
    counts = _counts(SCHEMES["residual"])
    floor = np.floor(N * W)
    extra = counts - floor
    r = N - floor.sum()
    p = (N * W - floor) / r
    assert np.all(extra >= 0) and np.all(extra.sum(axis=1) == r)
    assert np.all(extra[:, p == 0] == 0)
    z = (extra.mean(axis=0) - r * p)[p > 0] / np.sqrt(r * p[p > 0] * (1 - p[p > 0]) / counts.shape[0])
    assert np.all(np.abs(z) < 4.5), z


class _NearlyOne(np.random.Generator):
    """A generator whose uniforms are all just below 1 (to probe the end of the CDF)."""

    def random(self, size=None, dtype=np.float64, out=None):  # noqa: D102
        val = np.nextafter(1.0, 0.0)
        return val if size is None else np.full(size, val)


@pytest.mark.parametrize("name", list(SCHEMES))
def test_last_cumulative_weight_is_clamped(name):
    # weights whose float sum falls short of 1: without the clamp u ~ 1 would index past the end
    w = np.full(10, 0.1)
    assert np.cumsum(w)[-1] < 1.0
    idx = SCHEMES[name](w, _NearlyOne(np.random.PCG64(0)))
    assert np.all(idx < 10) and idx.size == 10
    # nor onto a trailing zero-weight particle
    idx = SCHEMES[name](np.append(w, 0.0), _NearlyOne(np.random.PCG64(0)))
    assert np.all(idx < 10) and idx.size == 11


def test_resampling_bad_input():
    with pytest.raises(ProblemValueError, match="weights"):
        resampling.systematic(np.array([0.5, -0.1]), 0)
    with pytest.raises(ProblemValueError, match="weights"):
        resampling.systematic(np.zeros(3), 0)
    with pytest.raises(ProblemTypeError, match="rng"):
        resampling.systematic(W, "seed")


# ----------------------------------------------------------------------------- the filter
def _random_walk_run(pf_seed, truth_seed, *, n=2000, steps=10, q=0.3, sigma=0.5, scheme="systematic"):
    rng = np.random.default_rng(truth_seed)
    m0, p0 = 0.0, 1.0
    x = rng.normal(m0, np.sqrt(p0))
    prng = np.random.default_rng(pf_seed)
    pf = ParticleFilter(prng.normal(m0, np.sqrt(p0), (n, 1)), ["x"], rng=prng, process_std=q, resample=scheme)
    m, P = m0, p0
    for _ in range(steps):
        x = x + rng.normal(0, q)
        y = x + rng.normal(0, sigma)
        pf.motion_update(1.0)
        pf.update(lambda parts, meas: -0.5 * ((parts[:, 0] - meas) / sigma) ** 2, y)
        P = P + q * q
        k = P / (P + sigma * sigma)
        m, P = m + k * (y - m), (1 - k) * P
    return pf, x, m, P


def test_particle_filter_matches_kalman_filter():
    """Mean within 5 Monte-Carlo standard errors (posterior std / sqrt(ESS)) of the KF."""
    for seed in range(5):
        pf, _, m, P = _random_walk_run(seed, 100 + seed, n=5000)
        est = pf.estimate()
        se = np.sqrt(P / pf.ess)
        assert abs(est.mean["x"] - m) < 5 * se
        assert est.covariance[0, 0] == pytest.approx(P, rel=0.15)


def test_particle_credible_interval_calibration():
    """The 90 % interval of the weighted particles covers the truth 90 +- 5 % of 300 runs."""
    runs = 300
    hits = 0
    for r in range(runs):
        pf, x, _, _ = _random_walk_run(r, 10_000 + r, n=1000, steps=6)
        lo, hi = pf.credible_interval("x", 0.9)
        hits += lo <= x <= hi
    assert abs(hits / runs - 0.9) <= 0.05, hits / runs


def test_same_seed_same_result_and_different_seed_differs():
    a, *_ = _random_walk_run(7, 1, n=500)
    b, *_ = _random_walk_run(7, 1, n=500)
    c, *_ = _random_walk_run(8, 1, n=500)
    np.testing.assert_array_equal(a.particles, b.particles)
    np.testing.assert_array_equal(a.ess_history, b.ess_history)
    assert not np.array_equal(a.particles, c.particles)


def test_ess_triggered_resampling_and_history():
    rng = np.random.default_rng(0)
    pf = ParticleFilter(rng.uniform(0, 1, (1000, 1)), ["x"], rng=1, ess_threshold=0.5)
    est = pf.update(lambda p, m: np.zeros(p.shape[0]), 0.0)  # flat: ESS = N, no resampling
    assert est.ess == pytest.approx(1000) and not est.resampled
    est = pf.update(lambda p, m: -0.5 * ((p[:, 0] - m) / 0.05) ** 2, 0.5)
    assert est.ess < 500 and est.resampled
    np.testing.assert_allclose(pf.weights, 1 / 1000)
    assert pf.ess_history.shape == (2,)
    assert pf.ess_history[1] == pytest.approx(est.ess)


def test_map_particle_is_the_largest_weight():
    x = np.array([[0.0, 1.0], [0.5, 2.0], [0.9, 3.0], [0.2, 4.0]])
    pf = ParticleFilter(x, ["a", "b"], rng=0, ess_threshold=0.0)
    est = pf.update(lambda p, m: -((p[:, 0] - m) ** 2) / 0.01, 0.45)
    assert est.map == {"a": 0.5, "b": 2.0}
    w = np.exp(-((x[:, 0] - 0.45) ** 2) / 0.01)
    w /= w.sum()
    assert est.mean["b"] == pytest.approx(w @ x[:, 1])
    assert effective_sample_size(pf.weights) == pytest.approx(1 / np.sum(w**2))


def test_likelihood_object_equals_callable():
    sensors = np.array([0.0, 1.0, 2.0])

    def predict(params):
        a, b = params
        return a + b * as_leading(sensors, params)

    y = np.array([0.2, 0.9, 1.7])
    lik = GaussianLikelihood(predict, 0.2)

    def loglik(p, m):
        pred = p[:, :1] + p[:, 1:] * sensors
        return -0.5 * np.sum(((pred - m) / 0.2) ** 2, axis=1)

    x = np.random.default_rng(3).uniform(-1, 1, (400, 2))
    a = ParticleFilter(x, ["a", "b"], rng=0).update(lik, y)
    b = ParticleFilter(x, ["a", "b"], rng=0).update(loglik, y)
    assert a.mean == pytest.approx(b.mean)
    assert a.ess == pytest.approx(b.ess)


@pytest.mark.parametrize(
    "constraint,bounds,values,expected",
    [
        ("reflect", (0.0, np.inf), [-0.3, 0.2, -2.0], [0.3, 0.2, 2.0]),
        ("reflect", (-np.inf, 1.0), [1.5, 0.2], [0.5, 0.2]),
        ("reflect", (0.0, 1.0), [2.3, 1.4, -0.25, 0.5], [0.3, 0.6, 0.25, 0.5]),
        ("clip", (0.0, 1.0), [2.3, -0.4, 0.5], [1.0, 0.0, 0.5]),
    ],
)
def test_constraints_after_propagation(constraint, bounds, values, expected):
    x = np.zeros((len(values), 2))

    def propagate(p, dt, rng):
        p[:, 1] = values
        return p

    pf = ParticleFilter(x, ["y", "d"], rng=0, propagate=propagate, bounds={"d": bounds}, constraint=constraint)
    pf.motion_update(0.1)
    np.testing.assert_allclose(pf.particles[:, 1], expected, atol=1e-12)


def test_jitter_and_process_noise_respect_constraints():
    pf = ParticleFilter.uniform(
        {"d": (0.0, 0.05), "y": (-1, 1)},
        2000,
        rng=4,
        process_std={"d": 0.2},
        jitter={"d": 0.2},
        constraints={"d": (0.0, np.inf)},
        ess_threshold=1.0,
    )
    for _ in range(3):
        pf.motion_update(1.0)
        pf.update(lambda p, m: -(p[:, 1] ** 2), 0.0)
        assert np.all(pf.particles[:, 0] >= 0.0)


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_jitter_restores_diversity_of_static_parameters_after_resampling(scheme):
    """Resampling copies particles; the jitter (roughening) of a static parameter must leave N
    distinct values whose spread is the resampled spread plus the jitter variance, and only on
    the parameters it is given for. Particles uniform on [0, 1]², a likelihood sharp in both."""
    n, sigma, jit = 4000, 0.05, 0.05
    x0 = np.random.default_rng(11).uniform(0, 1, (n, 2))
    pf = ParticleFilter(x0, ["a", "b"], rng=12, jitter={"a": jit}, resample=scheme, ess_threshold=1.0)
    est = pf.update(lambda p, m: -0.5 * np.sum(((p - m) / sigma) ** 2, axis=1), np.array([0.5, 0.5]))
    assert est.resampled
    a, b = pf.particles[:, 0], pf.particles[:, 1]
    # without jitter both columns hold only copies of the ancestors
    assert np.unique(a).size == n
    ancestors = np.unique(b).size
    assert ancestors < 0.5 * n and np.all(np.isin(b, x0[:, 1]))
    # var after = weighted var before (the resampled set's) + jitter², within sampling error
    var_before = est.covariance[0, 0]
    se = np.sqrt(2.0 / ancestors) * (var_before + jit**2)
    assert abs(a.var() - (var_before + jit**2)) < 4 * se
    assert abs(b.var() - est.covariance[1, 1]) < 4 * np.sqrt(2.0 / ancestors) * est.covariance[1, 1]


def test_propagate_receives_inputs_and_rng():
    seen = {}

    def propagate(p, dt, rng, *, u):
        seen["rng"] = rng
        p[:, 0] -= u * dt
        return p

    pf = ParticleFilter(np.ones((5, 1)), ["y"], rng=2, propagate=propagate)
    pf.motion_update(0.5, u=2.0)
    np.testing.assert_allclose(pf.particles[:, 0], 0.0)
    assert seen["rng"] is pf.rng


def test_particle_filter_bad_input():
    with pytest.raises(ProblemValueError, match="particles"):
        ParticleFilter(np.zeros(5), ["a"], rng=0)
    with pytest.raises(ProblemValueError, match="names"):
        ParticleFilter(np.zeros((5, 2)), ["a"], rng=0)
    with pytest.raises(ProblemTypeError, match="rng"):
        ParticleFilter(np.zeros((5, 1)), ["a"], rng=None)
    with pytest.raises(ProblemValueError, match="resample"):
        ParticleFilter(np.zeros((5, 1)), ["a"], rng=0, resample="bootstrap")
    with pytest.raises(ProblemValueError, match="ess_threshold"):
        ParticleFilter(np.zeros((5, 1)), ["a"], rng=0, ess_threshold=1.5)
    with pytest.raises(ProblemValueError, match="bounds"):
        ParticleFilter(np.zeros((5, 1)), ["a"], rng=0, bounds={"b": (0, 1)})
    pf = ParticleFilter(np.zeros((5, 1)), ["a"], rng=0)
    with pytest.raises(ProblemValueError, match="loglik"):
        pf.update(lambda p, m: np.zeros(3), 0.0)
    with pytest.raises(ProblemValueError, match="log_weights"):
        pf.update(lambda p, m: np.full(5, -np.inf), 0.0)
    with pytest.raises(ProblemValueError, match="dt"):
        pf.motion_update(-1.0)
