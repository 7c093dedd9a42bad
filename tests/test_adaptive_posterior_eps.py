"""Gramian perturbations scaled by the estimate's uncertainty (§8.2.1): ``observability.perturbation = "posterior"``.

Known answers: a posterior on one node is perturbed by the floor; a uniform posterior by the
closed-form standard deviation of evenly spaced nodes; a mission's first optimisation sees the
prior and its later ones the concentrated posterior.
"""

from __future__ import annotations

import numpy as np
import pytest

from trajopt.adaptive import mission as adaptive
from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.estimation import Grid, GridFilter
from trajopt.flows import RankineVortex
from trajopt.problems import load_problem

GRID = Grid({"r_max": np.arange(10.0, 61.0, 10.0), "v_max": np.linspace(0.2, 1.0, 5), "mu": np.linspace(0.2, 1.0, 9)})


def test_a_posterior_on_one_node_is_perturbed_by_the_floor():
    prior = np.zeros(GRID.shape)
    prior[2, 3, 4] = 1.0
    eps = adaptive.posterior_perturbation(GridFilter(GRID, prior=prior), scale=3.0, floor=0.5)
    np.testing.assert_allclose(eps, [0.5 * 10.0, 0.5 * 0.2, 0.5 * 0.1], rtol=1e-12)


def test_a_uniform_posterior_is_perturbed_by_its_closed_form_spread():
    """``n`` nodes ``h`` apart, equally likely: ``σ = h sqrt((n² − 1)/12)``."""
    eps = adaptive.posterior_perturbation(GridFilter(GRID), scale=2.0, floor=0.01)
    sizes = [(6, 10.0), (5, 0.2), (9, 0.1)]
    np.testing.assert_allclose(eps, [2.0 * h * np.sqrt((n * n - 1) / 12) for n, h in sizes], rtol=1e-12)


def test_the_spread_is_the_marginals_not_the_joints():
    """Two nodes of r_max equally likely, one of each other parameter: σ(r_max) = h/2, the rest the floor."""
    prior = np.zeros(GRID.shape)
    prior[1, 0, 0] = prior[2, 4, 8] = 0.5
    eps = adaptive.posterior_perturbation(GridFilter(GRID, prior=prior), scale=1.0, floor=1e-3)
    np.testing.assert_allclose(eps, [5.0, 0.4, 0.4], rtol=1e-12)


def _mission(**scoring) -> adaptive.Mission:
    return adaptive.Mission(RankineVortex(30.0, 0.6, 0.8), adaptive.GridEstimator(GRID, noise=0.03),
                            adaptive.Candidates(np.array([20.0, 30.0, 40.0]), np.array([10.0]), search="grid"),
                            adaptive.Scoring(horizon=30.0, mode="steady", **scoring), dt=0.1, duration=90.0,
                            fleet=adaptive.Fleet(n=3, init_box=40.0))


def test_a_mission_scores_with_the_posterior_of_each_optimisation():
    res = adaptive.run_mission(_mission(perturbation="posterior", posterior_floor=0.5), seed=3)
    prior = adaptive.posterior_perturbation(GridFilter(GRID), 1.0, 0.5)
    np.testing.assert_allclose(res.perturbations[0], prior, rtol=1e-12)  # nothing measured yet: the prior
    assert np.all(res.perturbations[-1] < prior)  # the posterior has concentrated
    np.testing.assert_allclose(res.perturbations[-1], [5.0, 0.1, 0.05], rtol=1e-9)  # on the truth's node: the floor
    # its scores are those of the perturbations it recorded, and not those of the fixed fraction
    m = _mission(perturbation="posterior", posterior_floor=0.5)
    r, h = res.positions[-1][None, :], res.headings[-1][None, :]
    d, a = np.array([res.chi[-1, 0]]), np.array([res.chi[-1, 1]])
    again = adaptive.score_candidates(m, res.estimates[-2], r, h, d, a, eps=res.perturbations[-1])
    np.testing.assert_allclose(again, res.xi[-1], rtol=1e-12)
    fixed = adaptive.score_candidates(_mission(), res.estimates[-2], r, h, d, a)
    assert abs(np.log10(fixed[0] / res.xi[-1])) > 1e-2


def test_a_posterior_score_needs_its_perturbations():
    m = _mission(perturbation="posterior")
    with pytest.raises(ProblemValueError, match="^eps:"):
        adaptive.score_candidates(m, np.array([30.0, 0.6, 0.8]), np.array([[30j]]), np.array([[0.0]]),
                                  np.array([30.0]), np.array([10.0]))


def test_cached_steady_scores_keep_posterior_perturbations_apart():
    m = _mission(perturbation="posterior")
    r, h = np.array([[30j]]), np.array([[0.0]])
    est = np.array([30.0, 0.6, 0.8])
    cache: dict = {}
    _, one, _ = adaptive.search_formation(m, est, r, h, cache=cache, eps=np.array([6.0, 0.12, 0.16]))
    _, two, _ = adaptive.search_formation(m, est, r, h, cache=cache, eps=np.array([1.0, 0.02, 0.03]))
    finite = np.isfinite(one) & np.isfinite(two)
    assert finite.any() and np.all(one[finite] != two[finite])


@pytest.mark.parametrize("overrides, error, words", [
    (['observability.perturbation="post"'], ProblemTypeError, 'expected float or "posterior"'),
    (["observability.perturbation=1.5"], ProblemValueError, "(0, 1)"),
    (["observability.posterior_floor=0.0"], ProblemValueError, "> 0"),
    (['observability.perturbation="posterior"', 'observability.perturbation_of="truth"'], ProblemValueError,
     "does not apply"),
])
def test_bad_posterior_settings_are_named(overrides, error, words):
    with pytest.raises(error) as info:
        load_problem("adaptive_moderate", overrides)
    assert info.value.field.startswith("observability.") and words in str(info.value)


@pytest.mark.slow
def test_adaptive_moderate_with_posterior_perturbations_exits_0(tmp_path):
    import json
    import subprocess
    import sys

    out = tmp_path / "report"
    done = subprocess.run([sys.executable, "-m", "trajopt", "run", "adaptive_moderate", "--out", str(out),
                           "--set", 'observability.perturbation="posterior"'], capture_output=True, text=True,
                          timeout=900)
    assert done.returncode == 0, done.stdout + done.stderr
    assert max(json.loads((out / "result.json").read_text())["validation"]["estimate_error_cells"].values()) <= 2
