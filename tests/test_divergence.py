"""Known-answer tests of the KL divergence (7.23) and its symmetrised form (7.27)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from trajopt.errors import ProblemValueError
from trajopt.estimation import kl_divergence, symmetric_kl


def test_two_point_distributions_by_hand():
    p, q = [0.5, 0.5], [0.9, 0.1]
    # 0.5 ln(0.5/0.9) + 0.5 ln(0.5/0.1) = ln(5/3)
    assert kl_divergence(p, q) == pytest.approx(np.log(5 / 3), rel=1e-14)
    # 0.9 ln(1.8) + 0.1 ln(0.2)
    assert kl_divergence(q, p) == pytest.approx(0.9 * np.log(1.8) + 0.1 * np.log(0.2), rel=1e-14)
    assert symmetric_kl(p, q) == pytest.approx(0.5 * (np.log(5 / 3) + 0.9 * np.log(1.8) + 0.1 * np.log(0.2)))


def test_unnormalised_inputs_are_normalised():
    assert kl_divergence([1.0, 1.0], [9.0, 1.0]) == pytest.approx(np.log(5 / 3), rel=1e-14)
    assert kl_divergence([0.5, 0.5], [0.9, 0.1], normalise=False) == pytest.approx(np.log(5 / 3))


def test_vanishing_densities_convention():
    p = [0.5, 0.5, 0.0]
    q = [0.25, 0.25, 0.5]
    assert kl_divergence(p, q) == pytest.approx(np.log(2))  # 0 log 0 = 0
    assert kl_divergence(q, p) == np.inf  # q > 0 where p = 0
    eps = 1e-6
    floored = np.array([0.5, 0.5, eps]) / (1 + eps)
    want = np.sum(np.array(q) * np.log(np.array(q) / floored))
    assert kl_divergence(q, p, eps=eps) == pytest.approx(want, rel=1e-12)
    assert np.isfinite(symmetric_kl(p, q, eps=eps)) and symmetric_kl(p, q) == np.inf


def test_identical_is_zero_and_symmetrised_is_symmetric():
    rng = np.random.default_rng(0)
    p = rng.random((7, 5))
    q = rng.random((7, 5))
    assert kl_divergence(p, p) == 0.0
    assert symmetric_kl(p, q) == pytest.approx(symmetric_kl(q, p), rel=1e-14)
    assert symmetric_kl(p, q) == pytest.approx(0.5 * (kl_divergence(p, q) + kl_divergence(q, p)))


def test_kronecker_delta_reference_is_minus_log_probability():
    """Figure 7.6's metric: KL(delta at the truth || posterior) = -ln posterior(truth)."""
    rng = np.random.default_rng(1)
    post = rng.random((30, 20))
    post /= post.sum()
    delta = np.zeros_like(post)
    delta[12, 7] = 1.0
    assert kl_divergence(delta, post) == pytest.approx(-np.log(post[12, 7]))


@pytest.mark.parametrize("mu1,s1,mu2,s2", [(0.0, 1.0, 1.0, 2.0), (0.5, 0.3, -0.2, 0.5)])
def test_gaussian_on_fine_grid_matches_closed_form(mu1, s1, mu2, s2):
    x = np.linspace(-20, 20, 40001)  # 10 standard deviations of the wider density
    p = np.exp(-0.5 * ((x - mu1) / s1) ** 2)
    q = np.exp(-0.5 * ((x - mu2) / s2) ** 2)
    closed = np.log(s2 / s1) + (s1**2 + (mu1 - mu2) ** 2) / (2 * s2**2) - 0.5
    assert kl_divergence(p, q) == pytest.approx(closed, rel=1e-8)
    # log-density input, no exponentiation by the caller
    lp = -0.5 * ((x - mu1) / s1) ** 2
    lq = -0.5 * ((x - mu2) / s2) ** 2
    assert kl_divergence(lp, lq, log=True) == pytest.approx(closed, rel=1e-8)


def test_bivariate_gaussian_on_grid():
    g = np.linspace(-8, 8, 801)
    X, Y = np.meshgrid(g, g, indexing="ij")
    pts = np.stack([X, Y], -1)
    m0, S0 = np.array([0.2, -0.1]), np.array([[1.0, 0.3], [0.3, 0.5]])
    m1, S1 = np.array([-0.4, 0.5]), np.array([[1.5, -0.2], [-0.2, 0.8]])

    def logpdf(m, S):
        d = pts - m
        return -0.5 * np.einsum("...i,ij,...j->...", d, np.linalg.inv(S), d)

    inv1 = np.linalg.inv(S1)
    dm = m1 - m0
    closed = 0.5 * (np.trace(inv1 @ S0) + dm @ inv1 @ dm - 2 + np.log(np.linalg.det(S1) / np.linalg.det(S0)))
    assert kl_divergence(logpdf(m0, S0), logpdf(m1, S1), log=True) == pytest.approx(closed, rel=1e-6)


def test_batch_of_ten_thousand_matches_single_calls():
    rng = np.random.default_rng(2)
    p = rng.random((10_000, 6, 4))
    ref = rng.random((6, 4))
    batch = kl_divergence(p, ref, event_ndim=2)
    assert batch.shape == (10_000,)
    for i in (0, 17, 9_999):
        assert batch[i] == pytest.approx(kl_divergence(p[i], ref), rel=1e-13)
    sym = symmetric_kl(p[:50], p[50:100], event_ndim=2)
    assert sym.shape == (50,)
    assert sym[3] == pytest.approx(symmetric_kl(p[3], p[53]))


def test_bad_input():
    with pytest.raises(ProblemValueError, match="p"):
        kl_divergence([0.5, -0.5], [0.5, 0.5])
    with pytest.raises(ProblemValueError, match="event"):
        kl_divergence([0.5, 0.5], [0.3, 0.3, 0.4])
    with pytest.raises(ProblemValueError, match="eps"):
        kl_divergence([0.5, 0.5], [1.0, 0.0], eps=0.6)
    with pytest.raises(ProblemValueError, match="event_ndim"):
        kl_divergence([0.5, 0.5], [0.5, 0.5], event_ndim=2)


positive = arrays(np.float64, st.integers(2, 12), elements=st.floats(1e-6, 10.0))


@settings(max_examples=60, deadline=None)
@given(p=positive, data=st.data())
def test_kl_is_non_negative_and_zero_only_for_equal(p, data):
    q = data.draw(arrays(np.float64, p.shape, elements=st.floats(1e-6, 10.0)))
    d = kl_divergence(p, q)
    assert d >= 0.0
    assert kl_divergence(p, 3.0 * p) == pytest.approx(0.0, abs=1e-12)
    assert symmetric_kl(p, q) == pytest.approx(symmetric_kl(q, p), rel=1e-12, abs=1e-15)
    # Pinsker: KL >= (total variation)^2 * 2
    pn, qn = p / p.sum(), q / q.sum()
    assert d >= 2 * (0.5 * np.abs(pn - qn).sum()) ** 2 - 1e-12
