"""The sufficient-statistics filter update of the adaptive mission against the direct reference.

The vortex (3.34) is linear in ``v_max``, so the Gaussian log-likelihood (4.32) on the grid is a
quadratic in ``v_max`` with coefficients on the ``(r_max, μ)`` sub-grid
(:class:`~trajopt.estimation.LinearGaussianLikelihood`, :class:`~trajopt.estimation.RankineLikelihood`).
These tests pin it to :class:`~trajopt.estimation.GaussianLikelihood`, which forms the residual at
every grid node: single updates on random measurements, a sequence of updates, and whole missions.
"""

import dataclasses

import numpy as np
import pytest

from trajopt.adaptive.mission import Candidates, GridEstimator, Mission, Scoring, _vortex_prediction, run_mission
from trajopt.errors import ProblemValueError
from trajopt.estimation import (
    GaussianLikelihood,
    Grid,
    GridFilter,
    LinearGaussianLikelihood,
    RankineLikelihood,
    as_leading,
)
from trajopt.flows import RankineVortex

RTOL = 1e-12


@pytest.fixture(scope="module")
def grid():
    """The grid of problems/adaptive_*.toml: 50 x 25 x 25 cells over [0, 100] x [0, 1] x [0, 1]."""
    return Grid({"r_max": np.arange(2.0, 101.0, 2.0), "v_max": np.linspace(0.04, 1.0, 25),
                 "mu": np.linspace(0.04, 1.0, 25)})


def _scene(rng, n=5, spread=90.0, noise=0.05):
    """Random positions (one at the centre, one exactly on an r_max node) and noisy vortex flow there."""
    z = rng.uniform(-spread, spread, n) + 1j * rng.uniform(-spread, spread, n)
    z[0] = 0.0
    z[1] = -20.0j  # |z| on the node r_max = 20 (the kink of (3.34))
    truth = RankineVortex(rng.uniform(10, 60), rng.uniform(0.2, 0.9), rng.uniform(0.2, 0.9))
    m = truth.velocity(z) + noise * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    return z, m


def _posterior_close(a: GridFilter, b: GridFilter, rtol: float = RTOL) -> None:
    """Masses equal to ``rtol`` relative wherever either is not negligible; the same MAP cell."""
    pa, pb = a.posterior, b.posterior
    keep = np.maximum(pa, pb) > 1e-250
    np.testing.assert_allclose(pa[keep], pb[keep], rtol=rtol, atol=0)
    la, lb = a.log_posterior, b.log_posterior
    np.testing.assert_allclose(la[keep], lb[keep], rtol=rtol, atol=rtol)
    # the same MAP cell, unless two cells tie to round-off: outside r_max (3.34) depends on v_max r_max^mu
    # only, so cells with equal products (0.84 * 22 = 0.44 * 42 at mu = 1) can tie exactly
    for x, y in ((a, b), (b, a)):
        assert y.log_posterior[x.map_index()] >= y.log_posterior.max() - rtol * max(1.0, abs(y.log_posterior.max()))


def test_rankine_loglik_equals_the_direct_one_on_random_measurements(grid):
    rng = np.random.default_rng(11)
    direct = GaussianLikelihood(_vortex_prediction, 0.05)
    fast = RankineLikelihood(grid, 0.05)
    for _ in range(10):
        z, m = _scene(rng)
        ref = direct.loglik(grid.mesh, m, z=z)
        got = fast.loglik(grid.mesh, m, z=z)
        np.testing.assert_allclose(got, ref, rtol=RTOL, atol=0)


def test_rankine_loglik_with_different_noise_per_component(grid):
    rng = np.random.default_rng(12)
    z, m = _scene(rng)
    direct = GaussianLikelihood(_vortex_prediction, 0.03, sigma_imag=0.08)
    fast = RankineLikelihood(grid, 0.03, sigma_imag=0.08)
    np.testing.assert_allclose(fast.loglik(grid.mesh, m, z=z), direct.loglik(grid.mesh, m, z=z), rtol=RTOL, atol=0)


def test_rankine_loglik_known_answer_at_the_truth():
    """A grid with the true vortex on a node: the log-likelihood there is -|noise|² / (2σ²) exactly."""
    truth = RankineVortex(30.0, 0.6, 0.8)
    g = Grid({"r_max": [10.0, 30.0, 50.0], "v_max": [0.3, 0.6], "mu": [0.4, 0.8]})
    z = np.array([5.0 + 2.0j, -40.0 + 10.0j, 0.0, 12.0 - 60.0j])
    noise = np.array([0.01 + 0.02j, -0.03 + 0.0j, 0.02 - 0.01j, 0.0 + 0.04j])
    lik = RankineLikelihood(g, 0.05)
    ll = lik.loglik(g.mesh, truth.velocity(z) + noise, z=z)
    assert ll[1, 1, 1] == pytest.approx(-np.sum(np.abs(noise) ** 2) / (2 * 0.05 ** 2), rel=1e-12)
    assert np.argmax(ll) == np.ravel_multi_index((1, 1, 1), ll.shape)


def test_filter_sequence_equals_the_direct_filter(grid):
    """Forty updates with five vehicles: the posteriors stay equal to round-off."""
    rng = np.random.default_rng(13)
    direct, fast = GaussianLikelihood(_vortex_prediction, 0.05), RankineLikelihood(grid, 0.05)
    a, b = GridFilter(grid), GridFilter(grid)
    truth = RankineVortex(30.0, 0.6, 0.8)
    for _ in range(40):
        z = rng.uniform(-70, 70, 5) + 1j * rng.uniform(-70, 70, 5)
        m = truth.velocity(z) + 0.05 * (rng.standard_normal(5) + 1j * rng.standard_normal(5))
        a.update(direct, m, z=z)
        b.update(fast, m, z=z)
        _posterior_close(a, b, rtol=1e-10)


def _linear_predict(params, x):
    """A real model linear in its second parameter: ``theta sin(a x) exp(-b x)``."""
    a, theta, b = params
    xx = as_leading(np.asarray(x, dtype=float), params)
    return theta * np.sin(a * xx) * np.exp(-b * xx)


def test_linear_gaussian_equals_gaussian_for_a_real_model():
    g = Grid({"a": np.linspace(0.5, 2.0, 7), "theta": np.linspace(-1.0, 1.0, 9), "b": np.linspace(0.0, 0.5, 5)})
    rng = np.random.default_rng(14)
    x = rng.uniform(0, 3, 6)
    m = _linear_predict((1.2, 0.4, 0.2), x) + 0.1 * rng.standard_normal(6)
    sigma = np.array([0.1, 0.2, 0.1, 0.3, 0.1, 0.15])
    ref = GaussianLikelihood(_linear_predict, sigma).loglik(g.mesh, m, x=x)
    got = LinearGaussianLikelihood(_linear_predict, sigma, linear_in=1).loglik(g.mesh, m, x=x)
    np.testing.assert_allclose(got, ref, rtol=RTOL, atol=0)


def test_linear_gaussian_on_particles_and_on_the_generic_vortex_path(grid):
    """Points that are not a mesh (particle columns) take the broadcasting path; the general
    basis path (the vortex prediction itself at v_max = 1) equals the direct one too."""
    rng = np.random.default_rng(15)
    z, m = _scene(rng)
    cols = (rng.uniform(2, 100, 300), rng.uniform(0.04, 1, 300), rng.uniform(0.04, 1, 300))
    direct = GaussianLikelihood(_vortex_prediction, 0.05)
    general = LinearGaussianLikelihood(_vortex_prediction, 0.05, linear_in=1)
    np.testing.assert_allclose(general.loglik(cols, m, z=z), direct.loglik(cols, m, z=z), rtol=RTOL, atol=0)
    np.testing.assert_allclose(RankineLikelihood(grid, 0.05).loglik(cols, m, z=z), direct.loglik(cols, m, z=z),
                               rtol=RTOL, atol=0)
    np.testing.assert_allclose(general.loglik(grid.mesh, m, z=z), direct.loglik(grid.mesh, m, z=z), rtol=RTOL, atol=0)


def test_statistics_are_the_quadratic_coefficients(grid):
    """-loglik = c - 2 v A + v² B on every node (the quadratic of the docstring)."""
    rng = np.random.default_rng(16)
    z, m = _scene(rng)
    lik = RankineLikelihood(grid, 0.05)
    c, a, b = lik.statistics(grid.mesh, m, z=z)
    assert a.shape == b.shape == (50, 1, 25)
    v = grid.mesh[1]
    np.testing.assert_allclose(-(c - 2 * v * a + v * v * b), lik.loglik(grid.mesh, m, z=z), rtol=RTOL)
    assert c == pytest.approx(np.sum(np.abs(m) ** 2) / (2 * 0.05 ** 2), rel=1e-14)


def test_bad_inputs_are_named(grid):
    with pytest.raises(ProblemValueError, match="linear_in"):
        LinearGaussianLikelihood(_vortex_prediction, 0.05, linear_in=-1)
    with pytest.raises(ProblemValueError, match="linear_in"):
        LinearGaussianLikelihood(_vortex_prediction, 0.05, linear_in=5).loglik(grid.mesh, np.ones(2), z=np.ones(2))
    with pytest.raises(ProblemValueError, match="grid"):
        RankineLikelihood(Grid({"v_max": [0.1, 0.2], "r_max": [1.0, 2.0], "mu": [0.1, 0.2]}), 0.05)
    with pytest.raises(ProblemValueError, match="z"):
        RankineLikelihood(grid, 0.05).loglik(grid.mesh, np.ones(3, dtype=complex), z=np.ones(2, dtype=complex))
    with pytest.raises(ProblemValueError, match="measurement"):
        RankineLikelihood(grid, 0.05).loglik(grid.mesh, np.array([np.nan + 0j]), z=np.ones(1, dtype=complex))
    with pytest.raises(ProblemValueError, match="update"):
        GridEstimator(grid, update="fast")


def test_filter_mode_and_marginals_equal_numpy(grid):
    """The mode and 1-D marginals found in the normalisation equal argmax and axis sums."""
    rng = np.random.default_rng(17)
    f = GridFilter(grid)
    lik = RankineLikelihood(grid, 0.2)
    for step in range(6):
        z, m = _scene(rng)
        f.update(lik, m, z=z)
        if step == 3:
            f.motion_update({"r_max": 1.3}, noise_std={"r_max": 2.0})
        p = f.posterior
        assert f.map_index() == np.unravel_index(np.argmax(f.log_posterior), grid.shape)
        marg = f.marginals()
        for i, name in enumerate(grid.names):
            others = tuple(j for j in range(3) if j != i)
            np.testing.assert_allclose(marg[name], p.sum(axis=others), rtol=1e-12, atol=1e-300)
    g = f.copy()
    assert g.map_index() == f.map_index()
    assert all(np.array_equal(g.marginals()[n], f.marginals()[n]) for n in grid.names)


def _short_mission(grid, update):
    return Mission(RankineVortex(30.0, 0.6, 0.8), GridEstimator(grid, update=update),
                   Candidates(center_distances=np.linspace(0.0, 80.0, 21), radii=np.array([6.0, 10.0, 14.0]),
                              search="refine", stride=3),
                   Scoring(horizon=50.0, mode="steady"), duration=200.0)


@pytest.mark.parametrize("seed", [0, 5])
def test_mission_with_the_fast_update_equals_the_reference(grid, seed):
    """Whole (short) missions: the same formations, metrics and estimates at every optimisation.

    Between optimisations the MAP may differ where the posterior has an exact tie: with every
    vehicle outside ``r_max`` the flow (3.34) depends on ``v_max r_max^μ`` only, so nodes with the
    same product (e.g. ``μ = 1``: 0.44 · 48 = 0.48 · 44) predict the same flow and round-off picks
    one. Every differing step must be such a tie.
    """
    fast = run_mission(_short_mission(grid, "statistics"), seed)
    ref = run_mission(_short_mission(grid, "direct"), seed)
    np.testing.assert_array_equal(fast.chi, ref.chi)
    np.testing.assert_array_equal(fast.estimates, ref.estimates)
    np.testing.assert_allclose(fast.xi, ref.xi, rtol=1e-9)
    assert fast.evaluations == ref.evaluations
    maps = [np.stack([h[f"map_{n}"].values for n in grid.names], axis=1) for h in (fast.history, ref.history)]
    differ = np.any(maps[0] != maps[1], axis=1)
    assert differ.mean() < 0.1
    a, b = maps[0][differ], maps[1][differ]
    np.testing.assert_array_equal(a[:, 2], b[:, 2])
    np.testing.assert_allclose(a[:, 1] * a[:, 0] ** a[:, 2], b[:, 1] * b[:, 0] ** b[:, 2], rtol=1e-12)
    np.testing.assert_array_equal(maps[0][-1], maps[1][-1])


def test_direct_update_is_kept_as_the_reference(grid):
    m = _short_mission(grid, "direct")
    assert isinstance(m.estimator.likelihood(), GaussianLikelihood)
    assert isinstance(dataclasses.replace(m.estimator, update="statistics").likelihood(), RankineLikelihood)


def test_mode_ties_go_to_the_first_cell_as_argmax(grid):
    """Exact ties: a flat prior, and vehicles inside every r_max (then (3.34) does not depend on μ,
    so the posterior stays flat along μ): the mode is the first tied cell in C order."""
    f = GridFilter(grid, log_prior=np.zeros(grid.shape))
    assert f.map_index() == (0, 0, 0)
    rng = np.random.default_rng(18)
    truth = RankineVortex(30.0, 0.6, 0.8)
    lik = RankineLikelihood(grid, 0.05)
    for _ in range(3):
        z = rng.uniform(-1.4, 1.4, 5) + 1j * rng.uniform(-1.4, 1.4, 5)
        f.update(lik, truth.velocity(z) + 0.002 * (rng.standard_normal(5) + 1j * rng.standard_normal(5)), z=z)
    lp = f.log_posterior
    assert np.all(lp == lp[:, :, :1])
    assert f.map_index() == np.unravel_index(np.argmax(lp), grid.shape)
    assert f.map_index()[2] == 0
