"""The adaptive mission's fast paths against the paths they replace (same missions, bit for bit).

* Steady scores shared across missions (:data:`trajopt.adaptive.SHARED_SCORES`): a cached score
  is the score a fresh computation gives, whichever candidates it was computed with, so missions
  flown with the shared cache equal missions flown without it, in any order; a mission that
  differs in any field a score reads does not see another's scores.
"""

import dataclasses

import numpy as np
import pytest

from problems import load_problem
from trajopt import adaptive
from trajopt.adaptive import SHARED_SCORES, SteadyScoreCache, run_mission, score_candidates, search_formation


def _short(**overrides) -> adaptive.Mission:
    """The Monte Carlo file, shortened: two optimisations over a coarser candidate grid."""
    fields = {"algorithm.duration": "300.0", "decision.center_distance": "{start=0.0, stop=80.0, num=21}",
              "decision.radius": "{start=4.0, stop=40.0, num=10}", **overrides}
    return load_problem("adaptive_montecarlo", [f"{k}={v}" for k, v in fields.items()]).mission()


def _same_missions(a, b) -> None:
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.chi, y.chi)
        np.testing.assert_array_equal(x.estimates, y.estimates)
        np.testing.assert_array_equal(x.xi, y.xi)
        np.testing.assert_array_equal(x.xi_maps, y.xi_maps)
        assert x.evaluations == y.evaluations


@pytest.fixture(scope="module")
def short():
    return _short()


@pytest.fixture(scope="module")
def unshared(short):
    return [run_mission(short, s, shared_scores=False) for s in range(3)]


def test_a_score_does_not_depend_on_the_candidates_it_is_computed_with(short):
    c = short.candidates
    rng = np.random.default_rng(3)
    i, j = rng.integers(0, c.shape[0], 40), rng.integers(0, c.shape[1], 40)
    r, h = np.zeros((1, 5), complex), np.zeros((1, 5))
    est = np.array([48.0, 0.52, 0.76])
    batch = score_candidates(short, est, r, h, c.center_distances[i], c.radii[j])
    for lo, size in ((0, 1), (7, 1), (39, 1), (3, 9), (11, 29)):
        alone = score_candidates(short, est, r, h, c.center_distances[i[lo:lo + size]], c.radii[j[lo:lo + size]])
        np.testing.assert_array_equal(alone, batch[lo:lo + size])


@pytest.mark.parametrize("order", [(0, 1, 2), (2, 0, 1)])
def test_missions_with_shared_scores_equal_missions_without(short, unshared, order):
    SHARED_SCORES.clear()
    shared = {s: run_mission(short, s) for s in order}
    assert SHARED_SCORES.hits > 0  # the later missions found the truth's scores
    _same_missions([shared[s] for s in range(3)], unshared)


def test_shared_scores_of_a_different_mission_are_not_used():
    """Scores cached for one mission, then a mission differing in one field a score reads."""
    short = _short(**{"decision.center_distance": "{start=20.0, stop=50.0, num=4}",
                      "decision.radius": "{start=10.0, stop=30.0, num=2}"})
    r, h = np.zeros((1, 5), complex), np.zeros((1, 5))
    est = np.array([30.0, 0.6, 0.8])
    for field, value in (("steering", dataclasses.replace(short.steering, gain=0.2)),
                         ("scoring", dataclasses.replace(short.scoring, perturbation=0.1)),
                         ("scoring", dataclasses.replace(short.scoring, window=0.5)),
                         ("fleet", dataclasses.replace(short.fleet, n=4)),
                         ("dt", 0.05)):
        other = dataclasses.replace(short, **{field: value})
        cache = SteadyScoreCache()
        search_formation(short, est, r, h, search="grid", shared=cache)
        _, fresh, _ = search_formation(other, est, r, h, search="grid")
        _, cached, _ = search_formation(other, est, r, h, search="grid", shared=cache)
        np.testing.assert_array_equal(cached, fresh)


def test_state_dependent_scores_are_not_shared():
    m = _short(**{"algorithm.placement": '"phase"'})
    cache = SteadyScoreCache()
    search_formation(m, np.array([30.0, 0.6, 0.8]), np.ones((1, 5), complex), np.zeros((1, 5)), shared=cache)
    assert len(cache) == 0


def test_the_cache_keeps_at_most_its_size():
    cache = SteadyScoreCache(max_entries=3)
    for k in range(5):
        cache.put(("k", k), float(k))
    assert len(cache) == 3 and cache.get(("k", 0)) is None and cache.get(("k", 4)) == 4.0
