"""The adaptive mission's fast paths against the paths they replace (same missions, bit for bit).

* Steady scores shared across missions (:data:`trajopt.adaptive.mission.SHARED_SCORES`): a cached score
  is the score a fresh computation gives, whichever candidates it was computed with, so missions
  flown with the shared cache equal missions flown without it, in any order; a mission that
  differs in any field a score reads does not see another's scores.
* The per-step path of a mission (:meth:`trajopt.adaptive.mission._ClosedLoop.interval`, noise drawn
  once per interval, the flow's parameters split once) against one measurement at a time through
  the general interfaces (``run_mission(reference=True)``): the same missions, histories included.
* The filter's sparse normalisation (:func:`trajopt.estimation.posterior_kernels.log_normalise_mode`)
  against the dense passes over every cell (``log_normalise_mode_dense``): the same log-masses,
  masses, marginals and mode, bit for bit.
"""

import dataclasses

import numpy as np
import pytest
import xarray as xr

from trajopt.problems import load_problem
from trajopt.adaptive import mission as adaptive
from trajopt.adaptive.mission import SHARED_SCORES, SteadyScoreCache, run_mission, score_candidates, search_formation
from trajopt.estimation import Grid, GridFilter, RankineLikelihood, posterior_kernels
from trajopt.flows import RankineVortex


def _short(**overrides) -> adaptive.Mission:
    """The Monte Carlo file, shortened: two optimisations over a coarser candidate grid."""
    fields = {"algorithm.duration": "300.0", "decision.center_distance": "{start=0.0, stop=80.0, num=21}",
              "decision.radius": "{start=4.0, stop=40.0, num=10}", **overrides}
    return load_problem("adaptive_montecarlo", [f"{k}={v}" for k, v in fields.items()]).mission()


def _same_missions(a, b, traces: bool = False) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.chi, y.chi)
        np.testing.assert_array_equal(x.estimates, y.estimates)
        np.testing.assert_array_equal(x.xi, y.xi)
        np.testing.assert_array_equal(x.xi_maps, y.xi_maps)
        assert x.evaluations == y.evaluations
        if traces:
            for name in ("positions", "headings", "trajectory", "times", "feasible_estimated", "feasible_true"):
                np.testing.assert_array_equal(getattr(x, name), getattr(y, name), err_msg=name)
            xr.testing.assert_identical(x.history, y.history)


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


# --- the per-step path ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def reference(short):
    return [run_mission(short, s, shared_scores=False, reference=True) for s in range(3)]


def test_fast_steps_equal_the_reference_steps(short, reference):
    SHARED_SCORES.clear()
    _same_missions([run_mission(short, s) for s in range(3)], reference, traces=True)


def test_fast_steps_without_shared_scores_equal_the_reference(short, unshared, reference):
    _same_missions(unshared, reference, traces=True)


def test_noise_drawn_at_once_is_the_stream_drawn_step_by_step():
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    steps = [(a.standard_normal(5), a.standard_normal(5)) for _ in range(150)]
    at_once = b.standard_normal(2 * 5 * 150).reshape(150, 2, 5)
    np.testing.assert_array_equal(np.array(steps), at_once)
    assert a.standard_normal() == b.standard_normal()


# --- the sparse normalisation --------------------------------------------------------------

def _buffers(rng, n):
    concentrated = -rng.uniform(700.0, 5000.0, n)
    concentrated[rng.integers(0, n, 12)] = rng.normal(0.0, 3.0, 12)
    edge = np.full(n, -1e4)
    edge[[0, n - 1]] = 1.0
    grazing = np.full(n, -700.0)  # exactly on the cutoff below the mode: zero mass
    grazing[n // 2] = 0.0
    grazing[n // 3] = -699.999
    yield "diffuse", rng.normal(0.0, 3.0, n)
    yield "concentrated", concentrated
    yield "edges", edge
    yield "grazing", grazing
    yield "ties", np.round(rng.normal(0.0, 1.0, n))
    yield "one cell", np.where(np.arange(n) == 7, 0.0, -np.inf)
    yield "half", np.where(rng.uniform(size=n) < 0.3, 0.0, -800.0)


@pytest.mark.parametrize("shape", [(50, 25, 25), (7, 3), (11,), (4, 1, 6, 5)])
def test_sparse_normalisation_equals_the_dense_one(shape):
    rng = np.random.default_rng(sum(shape))
    n = int(np.prod(shape))
    dims = np.array(shape, dtype=np.int64)
    for name, buf in _buffers(rng, n):
        a, b = buf.copy(), buf.copy()
        pa, pb = np.full(n, 9.0), np.full(n, 9.0)
        ma, mb = np.full(dims.sum(), 9.0), np.full(dims.sum(), 9.0)
        got = posterior_kernels.log_normalise_mode(a, pa, dims, ma, np.empty(n, dtype=np.int64))
        want = posterior_kernels.log_normalise_mode_dense(b, pb, dims, mb)
        assert got == want, name
        for x, y in ((a, b), (pa, pb), (ma, mb)):
            np.testing.assert_array_equal(x, y, err_msg=name)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_sparse_normalisation_refuses_what_the_dense_one_refuses(bad):
    n, dims = 12, np.array([3, 4], dtype=np.int64)
    buf = np.zeros(n)
    buf[5] = bad
    a, b = buf.copy(), buf.copy()
    got = posterior_kernels.log_normalise_mode(a, np.zeros(n), dims, np.zeros(7), np.empty(n, dtype=np.int64))
    assert got == posterior_kernels.log_normalise_mode_dense(b, np.zeros(n), dims, np.zeros(7))
    np.testing.assert_array_equal(a, buf)


def test_sparse_filter_equals_the_dense_filter_over_a_mission_of_updates():
    grid = Grid({"r_max": np.arange(2.0, 101.0, 2.0), "v_max": np.linspace(0.04, 1.0, 25),
                 "mu": np.linspace(0.04, 1.0, 25)})
    truth, lik = RankineVortex(30.0, 0.6, 0.8), RankineLikelihood(grid, 0.05)
    sparse, dense = GridFilter(grid), GridFilter(grid, sparse=False)
    rng = np.random.default_rng(8)
    for step in range(120):
        z = 45.0 * np.exp(1j * (0.05 * step + np.arange(5)))
        m = truth.velocity(z) + 0.05 * (rng.standard_normal(5) + 1j * rng.standard_normal(5))
        sparse.update(lik, m, z=z)
        dense.update(lik, m, z=z)
        np.testing.assert_array_equal(sparse.log_posterior, dense.log_posterior)
        np.testing.assert_array_equal(sparse.posterior, dense.posterior)
        assert sparse.map_index() == dense.map_index()
        for k, v in sparse.marginals().items():
            np.testing.assert_array_equal(v, dense.marginals()[k])
    assert sparse.copy().sparse and not dense.copy().sparse
