"""The one Metric type (trajopt.observability.metrics): parsing, sense, utilities, supergradients and convex forms."""

import numpy as np
import pytest

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.observability.gramian import METRICS, metric, metric_sense
from trajopt.observability.metrics import Metric, parse_metric

#: sense of every fixed-name metric (§2.3.2): what "better" means
SENSES = {"unobservability_index": "min", "condition_number": "min", "trace": "max", "log_det": "max",
          "trace_inverse": "min", "sigma_min": "max", "sigma_max": "max"}
RELAXABLE = ("unobservability_index", "trace", "log_det", "trace_inverse", "sigma_min", "diag_0", "diag_2")
#: central-difference step and the tolerance of the directional derivative against the supergradient
FD_STEP = 1e-6
FD_RTOL = 1e-5


def random_spd(rng, g=3, n=None, floor=0.5):
    """Random SPD matrices with well-separated eigenvalues (so λ_min is differentiable)."""
    shape = (g, g) if n is None else (n, g, g)
    q, _ = np.linalg.qr(rng.standard_normal(shape))
    lam = floor + np.sort(rng.uniform(0.0, 3.0, shape[:-1]), axis=-1) + np.arange(g) * 0.7
    return np.einsum("...ik,...k,...jk->...ij", q, lam, q)


def test_every_name_parses_once_to_its_metric():
    assert set(METRICS) == set(SENSES)
    for name, sense in SENSES.items():
        m = parse_metric(name)
        assert isinstance(m, Metric) and m.name == name and m.sense == sense
        assert parse_metric(name) is m and METRICS[name] is m  # one object per name
        assert metric_sense(name) == sense and str(m) == name
    d = parse_metric("diag_1")
    assert d.sense == "max" and d.index == 1 and parse_metric("diag_1") is d
    assert parse_metric(d) is d


def test_diag_index_is_checked_against_the_number_of_parameters():
    assert parse_metric("diag_2", n_params=3).index == 2  # was rejected: the check used a 2×2 eye
    w = np.diag([4.0, 1.0, 0.25])
    assert metric(w, "diag_2") == pytest.approx(0.25)
    with pytest.raises(ProblemValueError) as info:
        parse_metric("diag_3", n_params=3)
    assert info.value.field == "metric" and "[0, 2]" in str(info.value)
    with pytest.raises(ProblemValueError, match="metric"):
        metric(w, "diag_3")
    with pytest.raises(ProblemValueError, match="metric"):
        parse_metric("diag_2").value(np.eye(2))


@pytest.mark.parametrize("bad", ["smallest_thing", "diag_", "diag_x", "diag_-1", "Log_det"])
def test_unknown_names_list_the_accepted_ones(bad):
    with pytest.raises(ProblemValueError) as info:
        parse_metric(bad)
    assert info.value.field == "metric"
    assert "accepted" in str(info.value) and "log_det" in str(info.value) and "diag_<i>" in str(info.value)


def test_a_name_must_be_a_string():
    with pytest.raises(ProblemTypeError) as info:
        parse_metric(3)
    assert info.value.field == "metric"


def test_values_are_batched_and_unobservable_is_infinite():
    rng = np.random.default_rng(0)
    w = random_spd(rng, n=5)
    for name in SENSES:
        m = parse_metric(name)
        batch = m.value(w)
        assert batch.shape == (5,)
        np.testing.assert_allclose(batch, [m.value(wi) for wi in w])
        np.testing.assert_allclose(m.utility(w), batch if m.sense == "max" else -batch)
    singular = np.diag([1.0, 1e-14, 0.0])
    assert parse_metric("unobservability_index").value(singular) == np.inf
    assert parse_metric("condition_number").value(singular) == np.inf
    assert parse_metric("log_det").value(singular) == -np.inf
    assert parse_metric("trace_inverse").value(singular) == np.inf
    # rtol decides what counts as zero: σ_min/σ_max = 1e-14 is observable with rtol = 1e-16
    assert parse_metric("unobservability_index").value(np.diag([1.0, 1e-14]), rtol=1e-16) == pytest.approx(1e14)


def test_relaxable_metrics_are_the_concave_ones():
    for name in SENSES:
        assert parse_metric(name).relaxable == (name in RELAXABLE)
    for name in ("condition_number", "sigma_max"):
        with pytest.raises(ProblemValueError, match="not concave"):
            parse_metric(name).supergradient(np.eye(2))


@pytest.mark.parametrize("name", RELAXABLE)
def test_supergradient_matches_finite_differences(name):
    rng = np.random.default_rng(1)
    m = parse_metric(name)
    for _ in range(5):
        w = random_spd(rng)
        e = rng.standard_normal((3, 3))
        e = 0.5 * (e + e.T)
        fd = (m.utility(w + FD_STEP * e) - m.utility(w - FD_STEP * e)) / (2 * FD_STEP)
        grad = m.supergradient(w)
        assert np.allclose(grad, grad.T)
        assert np.sum(grad * e) == pytest.approx(fd, rel=FD_RTOL, abs=1e-9)


@pytest.mark.parametrize("name", RELAXABLE)
def test_tangent_planes_majorise_the_concave_utility(name):
    """u(W') ≤ u(W) + ⟨∂u(W), W' − W⟩ for random SPD pairs (what the certificates rely on)."""
    rng = np.random.default_rng(2)
    m = parse_metric(name)
    w, w2 = random_spd(rng, n=50), random_spd(rng, n=50, floor=0.05)
    plane = m.utility(w) + np.einsum("nij,nij->n", m.supergradient(w), w2 - w)
    assert np.all(m.utility(w2) <= plane + 1e-9 * np.maximum(1.0, np.abs(plane)))


def test_smooth_supergradients_are_nan_where_singular_but_lambda_min_has_one_everywhere():
    singular = np.diag([1.0, 0.0])
    for name in ("log_det", "trace_inverse", "unobservability_index"):
        assert np.isnan(parse_metric(name).supergradient(singular)).all()
    np.testing.assert_allclose(parse_metric("sigma_min").supergradient(singular), np.diag([0.0, 1.0]))


@pytest.mark.parametrize("name", RELAXABLE)
def test_convex_form_agrees_with_the_utility(name):
    cp = pytest.importorskip("cvxpy")
    rng = np.random.default_rng(3)
    m = parse_metric(name)
    for w in random_spd(rng, n=4):
        expr = m.convex_utility(cp.Constant(w))
        assert expr.is_concave()
        assert float(expr.value) == pytest.approx(float(m.utility(w)), rel=1e-8)


@pytest.mark.parametrize("name", list(SENSES) + ["diag_1"])
def test_scaling_law(name):
    """utility(c W) = a utility(W) + b, as the relaxations rescale each operating point."""
    rng = np.random.default_rng(4)
    m = parse_metric(name)
    w = random_spd(rng)
    for c in (1e-3, 0.5, 7.0):
        a, b = m.scaling(c, 3)
        assert float(m.utility(c * w)) == pytest.approx(a * float(m.utility(w)) + b, rel=1e-10)


def test_surrogate_of_xi_is_lambda_min_except_for_sums():
    xi = parse_metric("unobservability_index")
    assert xi.relaxed("worst").name == "sigma_min" and xi.relaxed("nominal").name == "sigma_min"
    assert xi.relaxed("sum") is xi and parse_metric("log_det").relaxed("worst").name == "log_det"
    # a bound λ_min ≤ 0.25 bounds ξ ≥ 4, i.e. the utility −ξ ≤ −4;
    # a useless λ bound still bounds −ξ ≤ 0
    assert xi.utility_bound(0.25, parse_metric("sigma_min")) == pytest.approx(-4.0)
    assert xi.utility_bound(-1.0, parse_metric("sigma_min")) == 0.0
    with pytest.raises(ProblemValueError):
        xi.utility_bound(1.0, parse_metric("trace"))


def test_a_gramian_with_a_non_finite_entry_has_nan_metrics_and_leaves_the_others_alone():
    """A diverged simulation's Gramian (inf or NaN) has no spectrum: NaN for every spectral metric,
    no LinAlgError for the batch, and the finite Gramians beside it keep their values."""
    import warnings

    from trajopt.observability.gramian import METRICS, metric

    good = np.diag([4.0, 1.0, 0.25])
    w = np.stack([good, np.full((3, 3), np.inf), np.diag([1.0, np.nan, 1.0])])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for m in METRICS:
            got = metric(w, m)
            assert got[0] == pytest.approx(metric(good[None], m)[0]), m
            if m != "trace":
                assert np.isnan(got[1:]).all(), (m, got)
