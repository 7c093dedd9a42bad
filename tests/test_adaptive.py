"""Adaptive sampling (Table 1, §5.3–5.4): Fig 5.8 reproduction, search cross-check, Monte Carlo."""

import dataclasses

import joblib
import numpy as np
import pytest

from trajopt.problems import load_problem
from trajopt.problems.adaptive.validate import validate
from trajopt.problems.adaptive.summary import montecarlo_statistics, settling_iteration
from trajopt.solvers import solve
from trajopt.solvers.mission import mission_summary
from trajopt.adaptive.mission import run_mission, search_formation
from trajopt.errors import ProblemValueError
from trajopt.flows import RankineVortex

# targets.md, Chapter 5, Fig 5.8: n = 5, radius 10, T_opt = 150, nine optimisations
FIG_5_8 = {
    "settled_ratio": 0.9,          # |c0| settles at ≈ 0.9 r_max ...
    "ratio_tolerance": 0.1,        # ... within ±0.1 r_max (about one candidate spacing of 3/30 per side)
    "settled_within": 4,           # ... after about four iterations
    "map_error_cells": 2,          # the posterior concentrates on the truth: MAP within a few cells
}


@pytest.fixture(scope="module")
def moderate():
    r = solve(load_problem("problems/adaptive_moderate.toml"))
    return r.with_validation(validate(r))


def test_fig_5_8_reproduction(moderate):
    r = moderate
    its = r.validation.summary["iterations"]
    ratio = np.array([i["center_distance_over_r_max"] for i in its])
    assert len(ratio) == 9
    assert abs(ratio[-1] - FIG_5_8["settled_ratio"]) <= FIG_5_8["ratio_tolerance"]
    assert settling_iteration(ratio, band=FIG_5_8["ratio_tolerance"]) <= FIG_5_8["settled_within"]
    assert max(r.validation.summary["estimate_error_cells"].values()) <= FIG_5_8["map_error_cells"]
    assert r.x == {"center_distance": its[-1]["center_distance"], "radius": 10.0}
    doc = r.to_dict()
    assert doc["status"] == "feasible" and doc["validation"]["passed"]
    assert set(doc["validation"]["estimate"]) == {"r_max", "v_max", "mu"}
    assert doc["validation"]["iterations"][0]["iteration"] == 1


def test_posterior_concentrates_on_the_truth(moderate):
    hist = moderate.details.history
    for name, truth in zip(("r_max", "v_max", "mu"), (30.0, 0.6, 0.8)):
        marg = hist[f"marginal_{name}"].values[-1]
        axis = hist[name].values
        mass_near = marg[np.abs(axis - truth) <= 2.5 * np.diff(axis).mean()].sum()
        assert mass_near > 0.9


def test_refined_search_finds_the_exhaustive_optimum():
    """The coarse-plus-window search used by the missions agrees with the exhaustive map on a
    sample of mission states (here: the states at the iterations of a short mission)."""
    m = load_problem("problems/adaptive_moderate.toml", ["algorithm.duration=450.0"]).mission()
    res = run_mission(m, seed=3)
    rng = np.random.default_rng(0)
    r = res.trajectory[-1][None, :]
    th = rng.uniform(-np.pi, np.pi, (1, m.fleet.n))
    for est in res.estimates[1:]:
        for mode in ("steady", "transient"):
            mm = dataclasses.replace(m, scoring=dataclasses.replace(m.scoring, mode=mode))
            full, vfull, _ = search_formation(mm, est, r, th, search="grid")
            ref, vref, n = search_formation(mm, est, r, th, search="refine")
            assert n < vfull.size
            # same formation, or one whose ξ is within 2 % of the exhaustive optimum
            assert ref == full or vfull[ref] <= 1.02 * vfull[full]


def test_transient_scoring_estimates_the_flow():
    """Table 1 as written (transient scoring): the estimate still converges to the truth."""
    p = load_problem("problems/adaptive_moderate.toml", ["algorithm.scoring=\"transient\"", "algorithm.duration=450.0"])
    v = validate(solve(p))
    assert max(v.summary["estimate_error_cells"].values()) <= 2


def _short(missions: int = 4):
    return load_problem("problems/adaptive_montecarlo.toml",
                        ["algorithm.duration=300.0", "decision.center_distance={start=0.0, stop=80.0, num=21}",
                         "decision.radius={start=4.0, stop=40.0, num=10}", f"montecarlo.missions={missions}",
                         "solver.cache_dir=\"\""])


def test_montecarlo_is_independent_of_workers_and_backend():
    from dask.distributed import Client, LocalCluster

    p = _short()
    one = solve(p, n_jobs=1, backend="sequential")
    two = solve(p, n_jobs=2, backend="loky")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster), joblib.parallel_config(backend="dask"):
        dask = solve(p, n_jobs=2, backend="dask")
    stats = montecarlo_statistics(p.mission(), one.details)
    for other in (two, dask):
        assert montecarlo_statistics(p.mission(), other.details)["iterations"] == stats["iterations"]
        for a, b in zip(one.details, other.details):
            np.testing.assert_array_equal(a.chi, b.chi)
            np.testing.assert_array_equal(a.estimates, b.estimates)
    assert stats["missions"] == 4 and [r.seed for r in one.details] == p.seeds()


def test_interrupted_montecarlo_resumes_without_repeating(tmp_path):
    cache = str(tmp_path / "cache")
    first = _short(missions=2)
    solve(first, n_jobs=1, backend="sequential", cache_dir=cache)
    memo = joblib.Memory(cache, verbose=0).cache(mission_summary)
    mission = first.mission()
    assert memo.check_call_in_cache((mission, 0)) and memo.check_call_in_cache((mission, 1))
    assert not memo.check_call_in_cache((mission, 2))
    full_problem = _short()
    full = solve(full_problem, n_jobs=1, backend="sequential", cache_dir=cache)
    assert all(memo.check_call_in_cache((full_problem.mission(), s)) for s in range(4))
    fresh = solve(_short(), n_jobs=1, backend="sequential")
    for a, b in zip(full.details, fresh.details):
        np.testing.assert_array_equal(a.chi, b.chi)


def test_strong_flow_mission_chooses_circles_the_estimated_flow_can_hold():
    """With ``algorithm.feasibility`` each chosen circle must be flyable in the flow estimated
    when it was chosen: decided here by flying it in that flow (the instrument of
    ``test_claims_adaptive``, checked there against Theorem 1), not by the library's flag."""
    from test_claims_adaptive import circle_is_held

    p = load_problem("problems/adaptive_strong.toml", ["algorithm.duration=450.0"])
    r = solve(p)
    estimates = r.details.estimates[:-1]  # the estimate each iteration chose with
    for (d, a), est in zip(r.details.chi, estimates):
        assert circle_is_held(RankineVortex(*est), float(d), float(a)), (d, a, est)


def test_bad_mission_fields_are_named():
    with pytest.raises(ProblemValueError, match="algorithm.duration"):
        load_problem("problems/adaptive_moderate.toml", ["algorithm.duration=1000.0"])
    with pytest.raises(ProblemValueError, match="estimator.v_max"):
        load_problem("problems/adaptive_moderate.toml", ["estimator.v_max=[1.0, 0.5]"])
    with pytest.raises(ProblemValueError, match="algorithm.scoring"):
        load_problem("problems/adaptive_moderate.toml", ["algorithm.scoring=\"best\""])


@pytest.mark.slow
def test_fig_5_9_5_11_montecarlo_100_missions():
    """Figs 5.9/5.11 with 100 missions: the mean χ* approaches r_max (the reference reports
    |c0| → r_max and radius → r_max, biased below)."""
    p = load_problem("problems/adaptive_montecarlo.toml", ["montecarlo.missions=100", "solver.cache_dir=\"\""])
    r = solve(p)
    v = validate(r)
    its = v.summary["iterations"]
    assert abs(its[-1]["center_distance_over_r_max"]["mean"] - 1.0) <= 0.25
    assert its[-1]["center_distance_over_r_max"]["std"] <= its[0]["center_distance_over_r_max"]["std"]
    assert v.passed, v.verdict.reasons()


@pytest.mark.slow
def test_fig_5_13_strong_flow_montecarlo_100_missions():
    """Fig 5.13: in strong flow fewer than 5 % of iterations are infeasible under the true flow."""
    p = load_problem("problems/adaptive_strong.toml", ["montecarlo.missions=100", "solver.n_jobs=2",
                                                       "algorithm.seed=0"])
    v = validate(solve(p))
    assert v.summary["infeasible_under_truth_fraction"] < 0.05
