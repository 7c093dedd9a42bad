"""Adaptive sampling (Table 1, §5.3–5.4): Fig 5.8 reproduction, search cross-check, Monte Carlo."""

import dataclasses

import joblib
import numpy as np
import pytest

from problems import load_problem
from solvers import solve
from solvers.mission import mission_summary
from trajopt.adaptive import MissionSettings, run_mission, search_formation
from trajopt.errors import ProblemValueError

# targets.md, Chapter 5, Fig 5.8: n = 5, radius 10, T_opt = 150, nine optimisations
FIG_5_8 = {
    "settled_ratio": 0.9,          # |c0| settles at ≈ 0.9 r_max ...
    "ratio_tolerance": 0.1,        # ... within ±0.1 r_max (about one candidate spacing of 3/30 per side)
    "settled_within": 4,           # ... after about four iterations
    "map_error_cells": 2,          # the posterior concentrates on the truth: MAP within a few cells
}


@pytest.fixture(scope="module")
def moderate():
    return solve(load_problem("problems/adaptive_moderate.toml"))


def test_fig_5_8_reproduction(moderate):
    from problems.adaptive.report import settling_iteration

    r = moderate
    ratio = np.array([i["center_distance_over_r_max"] for i in r.extra["iterations"]])
    assert len(ratio) == 9
    assert abs(ratio[-1] - FIG_5_8["settled_ratio"]) <= FIG_5_8["ratio_tolerance"]
    assert settling_iteration(ratio, band=FIG_5_8["ratio_tolerance"]) <= FIG_5_8["settled_within"]
    assert max(r.extra["estimate_error_cells"].values()) <= FIG_5_8["map_error_cells"]
    assert r.x == {"center_distance": r.extra["iterations"][-1]["center_distance"], "radius": 10.0}
    doc = r.to_dict()
    assert set(doc["estimate"]) == {"r_max", "v_max", "mu"}
    assert doc["iterations"][0]["iteration"] == 1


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
    s = MissionSettings(t_final=450.0, scoring="steady")
    res = run_mission(s, seed=3)
    rng = np.random.default_rng(0)
    r = res.trajectory[-1][None, :]
    th = rng.uniform(-np.pi, np.pi, (1, s.n))
    for est in res.estimates[1:]:
        for scoring in ("steady", "transient"):
            ss = dataclasses.replace(s, scoring=scoring)
            full, vfull, _ = search_formation(ss, est, r, th, search="grid")
            ref, vref, n = search_formation(ss, est, r, th, search="refine")
            assert n < vfull.size
            # same formation, or one whose ξ is within 2 % of the exhaustive optimum
            assert ref == full or vfull[ref] <= 1.02 * vfull[full]


def test_transient_scoring_estimates_the_flow():
    """Table 1 as written (transient scoring): the estimate still converges to the truth."""
    p = load_problem("problems/adaptive_moderate.toml", ["mission.scoring=\"transient\"", "mission.duration=450.0"])
    r = solve(p)
    assert max(r.extra["estimate_error_cells"].values()) <= 2


def _short(**over):
    base = load_problem("problems/adaptive_montecarlo.toml",
                        ["mission.duration=300.0", "decision.center_distance={start=0.0, stop=80.0, num=21}",
                         "decision.radius={start=4.0, stop=40.0, num=10}", "montecarlo.missions=4",
                         "montecarlo.cache_dir=\"\""])
    return dataclasses.replace(base, montecarlo=dataclasses.replace(base.montecarlo, **over))


def test_montecarlo_is_independent_of_workers_and_backend():
    from dask.distributed import Client, LocalCluster

    one = solve(_short(n_jobs=1, backend="sequential"))
    two = solve(_short(n_jobs=2, backend="loky"))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster), joblib.parallel_config(backend="dask"):
        dask = solve(_short(n_jobs=2, backend="dask"))
    for other in (two, dask):
        assert other.extra["iterations"] == one.extra["iterations"]
        for a, b in zip(one.details, other.details):
            np.testing.assert_array_equal(a["chi"], b["chi"])
            assert a["final_map"] == b["final_map"]
    assert one.extra["montecarlo"]["missions"] == 4


def test_interrupted_montecarlo_resumes_without_repeating(tmp_path):
    cache = str(tmp_path / "cache")
    first = _short(n_jobs=1, backend="sequential", cache_dir=cache)
    first = dataclasses.replace(first, montecarlo=dataclasses.replace(first.montecarlo, missions=2))
    solve(first)
    memo = joblib.Memory(cache, verbose=0).cache(mission_summary)
    settings = first.settings()
    assert memo.check_call_in_cache((settings, 0)) and memo.check_call_in_cache((settings, 1))
    assert not memo.check_call_in_cache((settings, 2))
    full = solve(_short(n_jobs=1, backend="sequential", cache_dir=cache))
    assert all(memo.check_call_in_cache((settings, s)) for s in range(4))
    fresh = solve(_short(n_jobs=1, backend="sequential"))
    assert full.extra["iterations"] == fresh.extra["iterations"]


def test_strong_flow_mission_respects_estimated_feasibility():
    p = load_problem("problems/adaptive_strong.toml", ["mission.duration=450.0"])
    r = solve(p)
    its = r.extra["iterations"]
    assert all(i["feasible_under_estimate"] for i in its)


def test_bad_mission_fields_are_named():
    with pytest.raises(ProblemValueError, match="mission.duration"):
        load_problem("problems/adaptive_moderate.toml", ["mission.duration=1000.0"])
    with pytest.raises(ProblemValueError, match="estimator.v_max"):
        load_problem("problems/adaptive_moderate.toml", ["estimator.v_max=[1.0, 0.5]"])
    with pytest.raises(ProblemValueError, match="mission.scoring"):
        load_problem("problems/adaptive_moderate.toml", ["mission.scoring=\"best\""])


@pytest.mark.slow
def test_fig_5_9_5_11_montecarlo_100_missions():
    """Figs 5.9/5.11 with 100 missions: the mean χ* approaches r_max (the reference reports
    |c0| → r_max and radius → r_max, biased below)."""
    p = load_problem("problems/adaptive_montecarlo.toml", ["montecarlo.missions=100", "montecarlo.cache_dir=\"\""])
    r = solve(p)
    last = r.extra["iterations"][-1]
    assert abs(last["center_distance_over_r_max"]["mean"] - 1.0) <= 0.25
    assert r.extra["iterations"][-1]["center_distance_over_r_max"]["std"] <= r.extra["iterations"][0]["center_distance_over_r_max"]["std"]


@pytest.mark.slow
def test_fig_5_13_strong_flow_montecarlo_100_missions():
    """Fig 5.13: in strong flow fewer than 5 % of iterations are infeasible under the true flow."""
    p = load_problem("problems/adaptive_strong.toml", ["montecarlo.missions=100", "montecarlo.n_jobs=2",
                                                       "mission.seed=0"])
    r = solve(p)
    assert r.extra["montecarlo"]["infeasible_under_truth_fraction"] < 0.05
