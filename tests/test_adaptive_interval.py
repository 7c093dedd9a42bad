"""The compiled measurement interval of an adaptive mission (:mod:`trajopt.adaptive.interval`).

Whole missions by the compiled loop equal missions flown one step at a time through the general
interfaces bit for bit (``tests/test_adaptive_speed.py``). Here: the loop's pieces against the
functions they stand for, and what happens when a step fails — the loop stops there, the filter
keeps the updates before it, and the mission raises what the step-by-step path raises.
"""

import numpy as np
import pytest

from trajopt.problems import load_problem
from trajopt.adaptive import mission as adaptive
from trajopt.adaptive.interval import NONFINITE_MEASUREMENT, NONFINITE_STATE, OK, run_interval
from trajopt.errors import ProblemValueError
from trajopt.estimation import Grid, GridFilter, GridHistory, RankineLikelihood
from trajopt.estimation.linear_kernels import subtract_quadratic, subtract_quadratic_max
from trajopt.estimation.posterior_kernels import _max_and_nans
from trajopt.flows import RankineVortex
from trajopt.flows.rankine import rankine_profile, rankine_velocity_at
from trajopt.kernels.planar_circle import fly_circle
from trajopt.kernels.planar_circle_soa import DEFAULT_CHUNK, balanced_chunk, circle_gramians_soa

TRUTH = np.array([30.0, 0.6, 0.8])
KW = dict(radius=10.0, distance=25.0, gain=0.1, u_max=np.pi / 2, nu_max=np.pi / 2, dt=0.1, nsteps=10)


@pytest.fixture(scope="module")
def grid():
    return Grid({"r_max": np.arange(2.0, 101.0, 2.0), "v_max": np.linspace(0.04, 1.0, 25),
                 "mu": np.linspace(0.04, 1.0, 25)})


def _start(n=5, seed=4):
    rng = np.random.default_rng(seed)
    r = rng.uniform(-60, 60, n) + 1j * rng.uniform(-60, 60, n)
    return r, rng.uniform(-np.pi, np.pi, n), rng


def _step_by_step(grid, steps, noise, r, heading, estimate):
    """The same steps through fly_circle, RankineVortex.velocity and GridFilter.update."""
    filt, lik, truth = GridFilter(grid), RankineLikelihood(grid, 0.05), RankineVortex(*TRUTH)
    hist, out = GridHistory(grid), []
    for k in range(steps):
        r, heading = fly_circle("rankine", TRUTH, estimate, r, heading, KW["radius"], distance=KW["distance"],
                                gain=KW["gain"], u_max=KW["u_max"], nu_max=KW["nu_max"], dt=KW["dt"],
                                nsteps=KW["nsteps"])
        filt.update(lik, truth.velocity(r) + noise[k], z=r)
        estimate = np.array(list(filt.map_estimate().values()))
        hist.record(filt, float(k))
        out.append((r, heading))
    return filt, hist, out, estimate


def test_the_loop_equals_the_general_interfaces_step_by_step(grid):
    r, heading, rng = _start()
    noise = 0.05 * (rng.standard_normal((30, 5)) + 1j * rng.standard_normal((30, 5)))
    est0 = np.array([50.0, 0.5, 0.5])
    filt = GridFilter(grid)
    got = run_interval(filt, RankineLikelihood(grid, 0.05), TRUTH, est0, r, heading, noise, **KW)
    ref, hist, traj, est = _step_by_step(grid, 30, noise, r, heading, est0)
    assert (got.done, got.status) == (30, OK)
    np.testing.assert_array_equal(filt.log_posterior, ref.log_posterior)
    np.testing.assert_array_equal(filt.posterior, ref.posterior)
    assert filt.map_index() == ref.map_index() and filt.n_updates == ref.n_updates == 30
    np.testing.assert_array_equal(got.estimate, est)
    np.testing.assert_array_equal(got.x + 1j * got.y, np.array([p for p, _ in traj]))
    np.testing.assert_array_equal(got.heading, np.array([h for _, h in traj]))
    mine = GridHistory(grid)
    mine.extend(got.marginals, got.modes, np.arange(30.0))
    for name in grid.names:
        np.testing.assert_array_equal(mine.marginal(name), hist.marginal(name))
    for kind in ("map", "mean"):
        for name, v in mine.estimates(kind).items():
            np.testing.assert_array_equal(v, hist.estimates(kind)[name])


def test_a_nan_measurement_stops_the_loop_with_the_updates_before_it_kept(grid):
    r, heading, rng = _start()
    noise = 0.05 * (rng.standard_normal((8, 5)) + 1j * rng.standard_normal((8, 5)))
    noise[5, 2] = np.nan
    est0 = np.array([50.0, 0.5, 0.5])
    filt = GridFilter(grid)
    got = run_interval(filt, RankineLikelihood(grid, 0.05), TRUTH, est0, r, heading, noise, **KW)
    ref, _, _, est = _step_by_step(grid, 5, noise, r, heading, est0)
    assert (got.done, got.status, got.marginals.shape[0]) == (5, NONFINITE_MEASUREMENT, 5)
    np.testing.assert_array_equal(filt.log_posterior, ref.log_posterior)
    assert filt.n_updates == 5
    np.testing.assert_array_equal(got.estimate, est)


@pytest.mark.parametrize("parity", [4, 5])  # an even and an odd number of buffer swaps before the failure
def test_the_filter_state_after_a_stop_is_the_state_of_its_last_update(grid, parity):
    r, heading, rng = _start(seed=parity)
    noise = 0.05 * (rng.standard_normal((9, 5)) + 1j * rng.standard_normal((9, 5)))
    noise[parity] = np.nan
    filt = GridFilter(grid)
    run_interval(filt, RankineLikelihood(grid, 0.05), TRUTH, TRUTH, r, heading, noise, **KW)
    marg = filt.marginals()
    p = filt.posterior
    for name, axis in zip(grid.names, range(3)):
        other = tuple(a for a in range(3) if a != axis)
        np.testing.assert_allclose(marg[name], p.sum(axis=other), rtol=1e-12, atol=1e-300)
    assert np.unravel_index(np.argmax(filt.log_posterior), grid.shape) == filt.map_index()


def test_a_non_finite_start_stops_before_any_update(grid):
    r, heading, rng = _start()
    r[1] = np.nan
    filt = GridFilter(grid)
    before = filt.log_posterior.copy()
    got = run_interval(filt, RankineLikelihood(grid, 0.05), TRUTH, TRUTH, r, heading, np.zeros((3, 5), complex), **KW)
    assert (got.done, got.status, filt.n_updates) == (0, NONFINITE_STATE, 0)
    np.testing.assert_array_equal(filt.log_posterior, before)


def _mission():
    return load_problem("adaptive_moderate", ["algorithm.duration=300.0"]).mission()


def test_a_mission_whose_state_turns_non_finite_raises_as_the_step_by_step_path_does():
    m = _mission()
    for reference in (False, True):
        loop = adaptive._ClosedLoop(m, 1, reference)
        loop.r = loop.r.copy()
        loop.r[0, 0] = np.inf
        with pytest.raises(FloatingPointError, match="mission seed 1: non-finite vehicle state after t = 0"):
            if reference:
                loop.fly(20.0, 10.0)
            else:
                loop.interval(20.0, 10.0, 5, 50, [], [])


class _NanNoise:
    """A generator whose every normal draw is NaN (a broken measurement)."""

    def standard_normal(self, size=None):
        return np.full(size, np.nan)


def test_a_mission_with_a_nan_measurement_raises_what_the_filter_raises():
    m = _mission()
    for reference in (False, True):
        loop = adaptive._ClosedLoop(m, 1, reference)
        loop.rng = _NanNoise()
        with pytest.raises(ProblemValueError, match="measurement: every component must be finite"):
            if reference:
                loop.fly(20.0, 10.0)
                loop.assimilate()
            else:
                loop.interval(20.0, 10.0, 5, 50, [], [])
        assert loop.filter.n_updates == 0


def test_the_compiled_velocity_is_the_ufunc_and_the_profile():
    rng = np.random.default_rng(2)
    z = 50.0 * (rng.standard_normal(400) + 1j * rng.standard_normal(400))
    z[:3] = [0.0, 30.0, -30.0j]  # the centre and two points on r_max
    v = RankineVortex(*TRUTH)
    got = v.velocity(z)
    one = np.array([rankine_velocity_at(p.real, p.imag, *TRUTH) for p in z])
    np.testing.assert_array_equal(got, one)
    g, _ = rankine_profile(np.abs(z), *TRUTH)
    np.testing.assert_allclose(got, 1j * z * g, rtol=2e-15, atol=0)  # |r| by hypot here, a few ulp
    assert got[0] == 0 and abs(got[1]) == pytest.approx(0.6, rel=1e-15)


@pytest.mark.parametrize(("b", "threads", "want"), [(8, 2, 4), (1, 2, 1), (9, 2, 5), (64, 1, 64), (100, 2, 50),
                                                    (130, 2, 33), (3240, 2, 63), (8, 1, 8)])
def test_balanced_chunks(b, threads, want):
    chunk = balanced_chunk(b, threads)
    blocks = -(-b // chunk)
    assert chunk == want and chunk <= DEFAULT_CHUNK
    assert blocks % threads == 0 or blocks < threads or chunk == 1


def test_gramians_do_not_depend_on_the_blocks():
    rng = np.random.default_rng(9)
    b, n = 11, 5
    r0 = rng.uniform(-40, 40, (b, n)) + 1j * rng.uniform(-40, 40, (b, n))
    h0 = rng.uniform(-np.pi, np.pi, (b, n))
    th = np.tile([30.0, 0.6, 0.8], (b, 1))
    kw = dict(distance=rng.uniform(0, 60, b), dt=0.1, nsteps=200)
    w1, s1 = circle_gramians_soa("rankine", th, 0.2 * th, r0, h0, 10.0, **kw)
    w2, s2 = circle_gramians_soa("rankine", th, 0.2 * th, r0, h0, 10.0, chunk=DEFAULT_CHUNK, **kw)
    assert np.all(s1 == 0) and np.all(np.isfinite(w1)) and np.all(w1[:, 0, 0] > 0)
    np.testing.assert_array_equal(w1, w2)
    np.testing.assert_array_equal(s1, s2)


def test_the_one_pass_update_is_the_quadratic_and_the_max():
    rng = np.random.default_rng(6)
    src = rng.normal(0.0, 50.0, (7, 5, 4))
    src[0, 0, 0], src[1, 2, 3] = -np.inf, np.nan
    theta, a, b = rng.uniform(0, 1, 5), rng.normal(size=(7, 4)), rng.uniform(0, 2, (7, 4))
    for case in ("clean", "nan"):
        s = src.copy()
        if case == "clean":
            s[1, 2, 3] = 3.0
        want = s - (0.7 - 2.0 * theta[None, :, None] * a[:, None, :] + theta[None, :, None] ** 2 * b[:, None, :])
        inplace = s.copy()
        subtract_quadratic(inplace, theta, a, b, 0.7)
        np.testing.assert_array_equal(inplace, want)
        got = np.empty_like(s)
        top, nans = subtract_quadratic_max(s, got, theta, a, b, 0.7)
        np.testing.assert_array_equal(got, want)
        assert (top, nans) == _max_and_nans(want.reshape(-1))
        assert nans == (case == "nan") and top == np.nanmax(want)


def test_a_likelihood_on_another_grid_is_refused(grid):
    other = Grid({n: a for n, a in zip(grid.names, grid.axes)})
    r, heading, _ = _start()
    with pytest.raises(ProblemValueError, match="likelihood"):
        run_interval(GridFilter(grid), RankineLikelihood(other, 0.05), TRUTH, TRUTH, r, heading,
                     np.zeros((2, 5), complex), **KW)
