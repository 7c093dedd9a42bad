"""Scoring options of the adaptive algorithm (Table 1, step 4) and the variants script.

Each option is checked against a known answer that a wrong implementation breaks: phase
placement reduces to the splay start when the vehicles already sit at the splay azimuths,
one-vehicle scoring equals the pooled score of a one-vehicle fleet, a window of k equals a
horizon k·T_opt, and so on. All of it scores a handful of candidates: cheap.
"""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from trajopt.problems import load_problem
from trajopt.app import adaptive_variants as variants
from trajopt.adaptive import mission as adaptive
from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.estimation import Grid, GridFilter
from trajopt.flows import RankineVortex

TRUTH = np.array([30.0, 0.6, 0.8])


def _mission(**scoring) -> adaptive.Mission:
    grid = Grid({"r_max": np.arange(10.0, 61.0, 10.0), "v_max": np.linspace(0.2, 1.0, 5),
                 "mu": np.linspace(0.2, 1.0, 5)})
    sc = adaptive.Scoring(horizon=scoring.pop("horizon", 30.0), **{"mode": "steady", **scoring})
    return adaptive.Mission(RankineVortex(*TRUTH), adaptive.GridEstimator(grid),
                            adaptive.Candidates(np.array([20.0, 30.0, 40.0]), np.array([10.0, 25.0])), sc,
                            duration=2 * sc.horizon, dt=0.1)


def _score(mission, estimate, r, heading, d=(30.0, 40.0), a=(10.0, 25.0)):
    return adaptive.score_candidates(mission, np.asarray(estimate, float), r, heading, np.asarray(d), np.asarray(a))


def _bunched(n=5):
    """Vehicles bunched on one side of the candidates, with assorted headings."""
    r = (5.0 + 3.0 * np.arange(n) + 1j * (10.0 + 2.0 * np.arange(n)))[None, :]
    return r, np.linspace(-1.0, 1.0, n)[None, :]


# --- validation ---------------------------------------------------------------------------

@pytest.mark.parametrize("field, value", [("placement", "spread"), ("vehicles", "all"), ("perturbation_of", "prior"),
                                          ("estimate", "median")])
def test_unknown_choice_is_named(field, value):
    with pytest.raises(ProblemValueError, match=rf"^{field}: must be one of"):
        adaptive.Scoring(**{field: value})


def test_choice_must_be_a_string():
    with pytest.raises(ProblemTypeError, match="^placement: expected one of splay, phase"):
        adaptive.Scoring(placement=1)


@pytest.mark.parametrize("window", [0.0, -1.0, float("nan"), float("inf")])
def test_window_must_be_positive(window):
    with pytest.raises(ProblemValueError, match="^window:"):
        adaptive.Scoring(window=window)


def test_window_must_be_whole_steps():
    with pytest.raises(ProblemValueError, match=r"^scoring\.window:"):
        _mission(window=1.0 / 7.0)  # 30/7 is not a whole number of 0.1 steps


@pytest.mark.parametrize("override, field", [('algorithm.placement="x"', "algorithm.placement"),
                                             ('algorithm.pooling="x"', "algorithm.pooling"),
                                             ('algorithm.estimate="x"', "algorithm.estimate"),
                                             ('observability.perturbation_of="x"', "observability.perturbation_of"),
                                             ("observability.window=-2.0", "observability.window"),
                                             ("observability.window=0.3333", "observability.window")])
def test_problem_file_names_the_field(override, field):
    with pytest.raises((ProblemValueError, ProblemTypeError), match=rf"^{field}:"):
        load_problem("adaptive_montecarlo", [override])


def test_problem_file_maps_to_scoring():
    p = load_problem("adaptive_montecarlo", ['algorithm.placement="phase"', 'algorithm.pooling="single"',
                                             'algorithm.estimate="mean"', "observability.window=2.0",
                                             'observability.perturbation_of="truth"'])
    sc = p.mission().scoring
    assert (sc.placement, sc.vehicles, sc.estimate, sc.window, sc.perturbation_of) == ("phase", "single", "mean", 2.0,
                                                                                        "truth")
    assert sc.gramian_horizon == 300.0


def test_defaults_unchanged():
    sc = adaptive.Scoring()
    assert (sc.placement, sc.vehicles, sc.window, sc.perturbation_of, sc.estimate) == ("splay", "pooled", 1.0,
                                                                                        "estimate", "map")


# --- placement ------------------------------------------------------------------------------

def test_phase_start_keeps_each_vehicles_azimuth_about_the_candidate_centre():
    r, _ = _bunched()
    centre, radius = np.array([30j, 40j]), np.array([10.0, 25.0])
    flow = RankineVortex(*TRUTH)
    r0, h0 = adaptive._on_circle_at_phases(flow, flow.params, centre, radius, r[0])
    np.testing.assert_allclose(np.abs(r0 - centre[:, None]), np.broadcast_to(radius[:, None], r0.shape))
    np.testing.assert_allclose(np.angle(r0 - centre[:, None]), np.angle(r[0][None, :] - centre[:, None]), atol=1e-12)
    # inertial velocity e^{iθ} + f along the tangent i (r0 − c0) (counter-clockwise)
    v = np.exp(1j * h0) + flow.velocity(r0)
    tangent = 1j * (r0 - centre[:, None])
    np.testing.assert_allclose(np.angle(v / tangent), 0.0, atol=1e-9)


def test_phase_equals_splay_when_the_vehicles_sit_at_the_splay_azimuths():
    m_splay, m_phase = _mission(), _mission(placement="phase")
    n = m_splay.fleet.n
    c, a = 30j, 10.0
    r = (c + 3.0 * np.exp(2j * np.pi * np.arange(n) / n))[None, :]  # splay azimuths, off the circle
    h = np.zeros((1, n))
    np.testing.assert_allclose(_score(m_phase, TRUTH, r, h, d=(30.0,), a=(a,)),
                               _score(m_splay, TRUTH, r, h, d=(30.0,), a=(a,)), rtol=1e-10)


def test_phase_scores_a_bunched_fleet_differently():
    r, h = _bunched()
    phase = _score(_mission(placement="phase"), TRUTH, r, h)
    splay = _score(_mission(), TRUTH, r, h)
    assert np.all(np.isfinite(phase)) and not np.allclose(phase, splay, rtol=1e-3)
    # ... and depends on where the vehicles are (splay does not)
    assert not np.allclose(_score(_mission(placement="phase"), TRUTH, r + 20, h), phase, rtol=1e-3)
    np.testing.assert_allclose(_score(_mission(), TRUTH, r + 20, h), splay)


def test_phase_placement_is_not_cached_across_states():
    m = _mission(placement="phase")
    cache: dict = {}
    r, h = _bunched()
    adaptive.search_formation(m, TRUTH, r, h, search="grid", cache=cache)
    assert cache == {}
    adaptive.search_formation(_mission(), TRUTH, r, h, search="grid", cache=cache)
    assert len(cache) == 6


# --- pooling ----------------------------------------------------------------------------------

@pytest.mark.parametrize("mode", ["steady", "transient"])
def test_single_is_the_first_vehicle_flown_alone(mode):
    r, h = _bunched()
    single = _score(_mission(mode=mode, vehicles="single"), TRUTH, r, h)
    m1 = dataclasses.replace(_mission(mode=mode), fleet=adaptive.Fleet(n=1))
    np.testing.assert_allclose(single, _score(m1, TRUTH, r[:, :1], h[:, :1]), rtol=1e-10)
    pooled = _score(_mission(mode=mode), TRUTH, r, h)
    assert np.all(single > pooled)  # fewer measurements: a smaller σ_min, a larger ξ


# --- window -----------------------------------------------------------------------------------

@pytest.mark.parametrize("mode", ["steady", "transient"])
def test_window_is_the_gramian_horizon(mode):
    r, h = _bunched()
    np.testing.assert_allclose(_score(_mission(mode=mode, window=2.0), TRUTH, r, h),
                               _score(_mission(mode=mode, horizon=60.0), TRUTH, r, h), rtol=1e-10)
    assert not np.allclose(_score(_mission(mode=mode, window=2.0), TRUTH, r, h), _score(_mission(mode=mode), TRUTH, r, h))


# --- perturbation and estimate ----------------------------------------------------------------

def test_perturbation_of_truth():
    r, h = _bunched()
    m_truth, m_est = _mission(perturbation_of="truth"), _mission()
    np.testing.assert_allclose(_score(m_truth, TRUTH, r, h), _score(m_est, TRUTH, r, h))
    off = np.array([40.0, 0.8, 0.6])
    assert not np.allclose(_score(m_truth, off, r, h), _score(m_est, off, r, h), rtol=1e-3)


def test_scoring_estimate_map_or_mean():
    grid = Grid({"r_max": np.array([10.0, 30.0, 50.0]), "v_max": np.array([0.3, 0.6]), "mu": np.array([0.4, 0.8])})
    f = GridFilter(grid)
    f.set_prior(prior=np.arange(1.0, 13.0).reshape(3, 2, 2))
    best = f.map_estimate()
    loop = SimpleNamespace(filter=f, estimate=np.array([best[p] for p in adaptive.PARAMS]))
    m = _mission()
    np.testing.assert_array_equal(adaptive._scoring_estimate(m, loop), loop.estimate)
    mean = adaptive._scoring_estimate(dataclasses.replace(m, scoring=adaptive.Scoring(horizon=30.0, estimate="mean")),
                                      loop)
    np.testing.assert_allclose(mean, [f.mean()[p] for p in adaptive.PARAMS])
    assert not np.allclose(mean, loop.estimate)


# --- the variants script ----------------------------------------------------------------------

def test_settling_definition():
    m = _mission()  # centre nodes 10 apart, radius nodes 15 apart
    chi = np.array([[[20, 10], [40, 25], [30, 10], [30, 10], [30, 10]],     # identical tail
                    [[20, 10], [20, 10], [30, 10], [40, 25], [30, 10]],     # within one node
                    [[20, 10], [30, 10], [20, 10], [40, 10], [20, 10]]],    # two nodes away
                   dtype=float)
    within, identical = variants.settles(m, chi, last=3)
    np.testing.assert_array_equal(within, [True, True, False])
    np.testing.assert_array_equal(identical, [True, False, False])


def test_every_variant_is_a_valid_problem():
    for name in variants.VARIANTS:
        for figure in variants.FIGURES:
            p = variants.variant_problem(name, figure, missions=3, seed=7)
            assert p.seeds() == [7, 8, 9]


def test_table_reports_mean_std_and_settling():
    m = _mission()
    runs = [adaptive.MissionSummary(s, np.array([[20.0, 10.0], [30.0, 25.0], [30.0, 25.0]]) + s * np.array([0, 0]),
                                    np.ones(3), np.ones(3, bool), np.ones(3, bool), np.tile(TRUTH, (4, 1)), 0, 0.0)
            for s in range(3)]
    ds = variants.variant_statistics(m, runs, last=2)
    np.testing.assert_allclose(ds["mean"].values, [[20 / 30, 10 / 30], [1.0, 25 / 30], [1.0, 25 / 30]])
    np.testing.assert_allclose(ds["std"].values, 0.0)
    text = variants.markdown_table({"x": ds}, command="cmd")
    assert "0.67 ± 0.00" in text and "| yes |" in text and "`cmd`" in text


def test_montecarlo_file_states_its_reading():
    """adaptive_montecarlo.toml spells out the reading it ships (the steady score, splay, pooled)."""
    from trajopt.problems import resolve_problem_file
    from trajopt.problems.spec import read_toml

    table = read_toml(resolve_problem_file("adaptive_montecarlo"))
    assert {k: table["algorithm"][k] for k in ("scoring", "placement", "pooling", "estimate")} == \
        {"scoring": "steady", "placement": "splay", "pooling": "pooled", "estimate": "map"}
    assert (table["observability"]["window"], table["observability"]["perturbation_of"]) == (1.0, "estimate")
    shipped = load_problem("adaptive_montecarlo").mission().scoring
    assert variants.variant_problem("steady", missions=1).mission().scoring == shipped
