"""Gramian library: linear known answers, a quadratic map's exact Gramian, ε→0 convergence, metrics, additivity."""

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

from trajopt.errors import ProblemValueError
from trajopt.observability.gramian import (
    GramianAccumulator,
    condition_number,
    empirical_observability_gramian,
    fisher_information,
    metric,
    perturbation_batch,
    sensitivity_gramian,
    sum_gramians,
    trapezoid_weights,
    unobservability_index,
)
from trajopt.simulate import integrate


def random_stable_system(seed, n=3, p=2):
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((n, n))
    a = a - (np.max(np.linalg.eigvals(a).real) + 0.5) * np.eye(n)  # Hurwitz
    c = rng.standard_normal((p, n))
    return a, c


def linear_observe(a, c, t):
    """Outputs y(t) = C e^{At} x0 for a batch of initial states (M, N) -> (M, K, P)."""
    phis = np.stack([sla.expm(a * tk) for tk in t])  # (K, N, N)

    def observe(x0):
        return np.einsum("pn,knm,bm->bkp", c, phis, x0)

    return observe


def finite_horizon_gramian(a, c, T):
    """(2.14) in closed form: W = X − e^{AᵀT} X e^{AT}, with AᵀX + XA = −CᵀC."""
    x = sla.solve_continuous_lyapunov(a.T, -c.T @ c)
    e = sla.expm(a * T)
    return x - e.T @ x @ e


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), log_eps=st.floats(-6, 2))
def test_linear_empirical_gramian_equals_quadrature_of_linear_gramian(seed, log_eps):
    """For a linear system (2.15) equals (2.14) under the same quadrature, for any ε."""
    a, c = random_stable_system(seed)
    t = np.linspace(0, 4, 81)
    x0 = np.random.default_rng(seed + 1).standard_normal(3)
    w = empirical_observability_gramian(linear_observe(a, c, t), x0, 10.0**log_eps * np.ones(3), t)
    wq = trapezoid_weights(t)
    ref = sum(wk * sla.expm(a.T * tk) @ c.T @ c @ sla.expm(a * tk) for wk, tk in zip(wq, t))
    np.testing.assert_allclose(w, ref, rtol=1e-8, atol=1e-10 * np.abs(ref).max())


def test_linear_empirical_gramian_converges_to_lyapunov_closed_form():
    a, c = random_stable_system(7)
    errs = []
    for k in (401, 801, 1601):
        t = np.linspace(0, 5, k)
        w = empirical_observability_gramian(linear_observe(a, c, t), np.zeros(3), 0.1, t)
        ref = finite_horizon_gramian(a, c, 5.0)
        errs.append(np.abs(w - ref).max() / np.abs(ref).max())
    assert errs[-1] < 1e-5
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(orders - 2) < 0.1)  # trapezoid rule: second order


def _quadratic_outputs(th, t):
    """Outputs quadratic in the parameters (nonlinear in time): central differences are exact."""
    a, b, c = th[:, 0:1], th[:, 1:2], th[:, 2:3]
    return np.stack([a * b * np.sin(t) + c**2 * np.exp(-t), a**2 * t + b * c * np.cos(2 * t) - 0.5 * b**2], axis=-1)


def _quadratic_sensitivities(theta, t):
    """∂y/∂θ of :func:`_quadratic_outputs`, shape (K, P, G), written out by hand."""
    a, b, c = theta
    s = np.zeros((t.size, 2, 3))
    s[:, 0, 0] = b * np.sin(t)
    s[:, 0, 1] = a * np.sin(t)
    s[:, 0, 2] = 2 * c * np.exp(-t)
    s[:, 1, 0] = 2 * a * t
    s[:, 1, 1] = c * np.cos(2 * t) - b
    s[:, 1, 2] = b * np.cos(2 * t)
    return s


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_empirical_gramian_of_a_quadratic_map_is_its_sensitivity_gramian(seed):
    """(2.15) for outputs quadratic in θ: (β^{+i} − β^{−i}) / (2 ε_i) is ∂y/∂θ_i exactly, so for
    any ε (different per parameter) the empirical Gramian equals ∫ Sᵀ S dτ under the same
    trapezoid rule, with S written by hand. Symmetry and PSD follow, but unlike them this fails
    on a rescaled or mis-normalised Gramian (e.g. 1/(4 ε_i²) for 1/(4 ε_i ε_j))."""
    rng = np.random.default_rng(seed)
    t = np.sort(np.concatenate([[0.0, 3.0], rng.uniform(0, 3, 29)]))  # uneven grid
    theta = rng.uniform(0.5, 2.0, (4, 3))
    eps = rng.uniform(0.01, 0.5, 3)
    w = empirical_observability_gramian(lambda th: _quadratic_outputs(th, t), theta, eps, t)
    assert w.shape == (4, 3, 3)
    dt = np.diff(t)
    wq = np.concatenate([[dt[0] / 2], (dt[:-1] + dt[1:]) / 2, [dt[-1] / 2]])  # trapezoid weights
    for b in range(theta.shape[0]):
        s = _quadratic_sensitivities(theta[b], t)
        ref = np.einsum("k,kpi,kpj->ij", wq, s, s)
        np.testing.assert_allclose(w[b], ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
        # the same sums in another order: round-off scales with the largest entry, not each one
        np.testing.assert_allclose(sensitivity_gramian(s, t), ref, rtol=1e-12, atol=1e-13 * np.abs(ref).max())
    np.testing.assert_array_equal(w, np.swapaxes(w, -1, -2))
    assert np.all(np.linalg.eigvalsh(w) >= -1e-10 * np.abs(w).max())


def test_empirical_gramian_tends_to_sensitivity_gramian_at_second_order():
    """Central differences: |W(ε) − W(0)| = O(ε²) for a smooth output map (2.16)–(2.17)."""
    t = np.linspace(0, 3, 61)
    theta = np.array([1.3, 0.7, 0.4])

    def observe(th):
        return np.stack([th[:, 1:2] * np.sin(th[:, 0:1] * t), np.exp(-th[:, 2:3] * t) * th[:, 0:1] ** 2], axis=-1)

    a, b, c = theta
    sens = np.zeros((t.size, 2, 3))
    sens[:, 0, 0] = b * t * np.cos(a * t)
    sens[:, 0, 1] = np.sin(a * t)
    sens[:, 1, 0] = 2 * a * np.exp(-c * t)
    sens[:, 1, 2] = -t * np.exp(-c * t) * a**2
    w0 = sensitivity_gramian(sens, t)
    eps = np.array([0.2, 0.1, 0.05])
    errs = [np.abs(empirical_observability_gramian(observe, theta, eps * theta, t) - w0).max() for eps in eps]
    orders = np.log(np.array(errs[:-1]) / np.array(errs[1:])) / np.log(2)
    assert np.all(np.abs(orders - 2) < 0.15)


def test_accumulator_matches_stored_outputs():
    """The fused accumulation during integration equals (2.15) on stored outputs."""
    a, c = random_stable_system(3)
    theta = np.array([0.3, -0.2, 0.5])
    pts, eps = perturbation_batch(theta, 0.05)
    x0 = pts.reshape(-1, 3)

    def rhs(t, x):
        return (x[0] @ a.T,)

    def out(t, x):
        return x[0] @ c.T

    tgrid = np.linspace(0, 2, 201)
    acc = GramianAccumulator(out, eps, tgrid)
    sim = integrate(rhs, (x0,), 2.0, 0.01, on_step=acc.on_step, observe=out)
    w_stored = empirical_observability_gramian(lambda th: sim.outputs, theta, 0.05, tgrid)
    np.testing.assert_allclose(acc.gramian[0], w_stored, rtol=1e-12)


def test_metrics_known_values():
    w = np.diag([4.0, 1.0, 0.25])
    assert unobservability_index(w) == pytest.approx(4.0)
    assert condition_number(w) == pytest.approx(16.0)
    assert metric(w, "trace") == pytest.approx(5.25)
    assert metric(w, "log_det") == pytest.approx(0.0)
    assert metric(w, "trace_inverse") == pytest.approx(0.25 + 1 + 4)
    assert metric(w, "diag_1") == pytest.approx(1.0)
    singular = np.diag([1.0, 1e-14, 0.0])
    assert unobservability_index(singular) == np.inf
    assert condition_number(singular) == np.inf
    assert metric(singular, "log_det") == -np.inf
    with pytest.raises(ProblemValueError, match="^metric: unknown metric"):
        metric(w, "smallest_thing")


def test_fisher_information_and_additivity():
    rng = np.random.default_rng(0)
    j = rng.standard_normal((5, 2))
    # (2.19): equal noise R0 → Jᵀ J / R0
    np.testing.assert_allclose(fisher_information(j, 0.04), j.T @ j / 0.04)
    sigma = rng.uniform(0.1, 1.0, 5)
    np.testing.assert_allclose(fisher_information(j, sigma**2), (j / sigma[:, None] ** 2).T @ j)
    # (7.18): a configuration's Gramian is the sum of its sensors' Gramians
    per = np.einsum("si,sj->sij", j, j)
    sel = np.array([[1, 0, 1, 1, 0], [0, 1, 0, 0, 1]])
    got = sum_gramians(per, sel)
    np.testing.assert_allclose(got[0], per[0] + per[2] + per[3])
    np.testing.assert_allclose(got[1], j[[1, 4]].T @ j[[1, 4]])


def test_bad_perturbations_are_rejected():
    with pytest.raises(ProblemValueError, match="eps"):
        perturbation_batch([1.0, 2.0], [0.1, 0.0])
