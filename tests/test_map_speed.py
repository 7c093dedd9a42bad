"""The split kernel's corrected time quadrature and per-candidate steps
(:mod:`trajopt.kernels.planar_circle_split`), which let the Fig 5.6 map run at a step of 0.5.

* Quadrature order: with fourth-order trajectories, the Gramian (2.15) by the plain trapezoidal
  rule converges at second order; corrected at the ends of the horizon and at each r_max
  crossing it converges at fourth order, on a smooth circle and on circles that cross (or graze)
  r_max.
* Per-candidate steps: :func:`candidate_steps` and :func:`schedule` (every candidate once, one
  step count per chunk, workers' work balanced), and a candidate's Gramian in a mixed-step batch
  equal to the same candidate run alone at its own step.
* Accuracy at the benchmark's settings (dt = 0.5, default ``turn_step``): the Fig 5.6 candidates
  worst hit at large steps (tight circles, circles grazing r_max or a perturbed r_max) within the
  issue's 0.0043 in log10 ξ of a dt = 0.025 reference; without per-candidate steps the radius-1
  circles are not.
"""

import numpy as np
import pytest

from trajopt.flows import RankineVortex
from trajopt.observability.formations import start_on_circle
from trajopt.observability.gramian import unobservability_index
from trajopt.kernels.planar_circle_split import TURN_STEP, candidate_steps, circle_gramians_split, schedule

FLOW = RankineVortex(30.0, 0.6, 0.8)
LOG10_XI_STEP_TOLERANCE = 0.0043
#: (centre distance, radius, horizon, steps): a smooth circle (outside r_max ± 20 %, no saturation),
#: one crossing r_max twice a lap (|r| from 10 to 40) and one grazing it (|r| from 23 to 31).
ORDER_CASES = {
    "smooth": (60.0, 10.0, 6.0, (0.4, 0.2, 0.1)),
    "crossing": (25.0, 15.0, 60.0, (0.2, 0.1, 0.05)),
    "grazing": (27.0, 4.0, 60.0, (0.2, 0.1, 0.05)),
}
#: measured orders: corrected 3.4–4.0 (3.37 on the coarsest pair of the crossing case), plain
#: trapezoid 2.0 on the smooth case and at most 3.0 / erratic (−0.7 … 0.8) through the kinks.
CORRECTED_MIN_ORDER = 3.2
#: Fig 5.6 candidates with the largest errors at dt 0.3–0.75 (see the module notes of the kernel):
#: radius 1 (turn rate 1 rad/s), circles grazing r_max = 30 or a perturbed r_max of 24 or 36.
HARD_CANDIDATES = np.array([[29.0, 1.0], [69.0, 1.0], [70.0, 1.0], [23.0, 9.0], [28.0, 3.0], [68.0, 36.0],
                            [27.0, 4.0], [64.0, 40.0], [68.0, 33.0], [80.0, 2.0]])


def _batch(d, a):
    d, a = np.atleast_1d(np.asarray(d, float)), np.atleast_1d(np.asarray(a, float))
    r0, h0, _ = start_on_circle(FLOW, 1j * d, a, 1)
    th = np.broadcast_to(FLOW.params, (d.size, 3)).copy()
    return th, 0.2 * th, r0, h0, d, a


def _gramians(d, a, dt, horizon, **kw):
    th, eps, r0, h0, d, a = _batch(d, a)
    w, status = circle_gramians_split("rankine", th, eps, r0, h0, a, distance=d, dt=dt, nsteps=round(horizon / dt),
                                      **kw)
    assert status.max() == 0
    return w


def _orders(errors):
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])


@pytest.mark.parametrize("case", list(ORDER_CASES))
def test_corrected_quadrature_is_fourth_order(case):
    d, a, horizon, steps = ORDER_CASES[case]
    ref = _gramians(d, a, steps[-1] / 16, horizon)[0]
    scale = np.abs(ref).max()

    def errors(quadrature):
        return [np.abs(_gramians(d, a, h, horizon, quadrature=quadrature)[0] - ref).max() / scale for h in steps]

    corrected, plain = errors("corrected"), errors("trapezoid")
    assert np.all(_orders(corrected) > CORRECTED_MIN_ORDER), corrected
    assert corrected[-1] < 1e-2 * plain[-1]
    if case == "smooth":
        np.testing.assert_allclose(_orders(plain), 2.0, atol=0.1)


def test_candidate_steps():
    radius = np.array([1.0, 2.0, 2.5, 40.0, -1.0])
    np.testing.assert_array_equal(candidate_steps(radius, 0.5, 300, None), 300)
    # 150 / (0.2 · 1) = 750; 150 / 0.4 = 375; 150 / 0.5 = 300 (the cap dt); a clockwise radius counts by size
    np.testing.assert_array_equal(candidate_steps(radius, 0.5, 300, 0.2), [750, 375, 300, 300, 750])


def test_schedule_covers_every_candidate_once_and_balances_workers():
    steps = np.repeat([750, 375, 300], [81, 81, 3078])[np.random.default_rng(0).permutation(3240)]
    order, (start, size, nsteps), (wstart, wchunks) = schedule(steps, 64, 2)
    np.testing.assert_array_equal(np.sort(order), np.arange(steps.size))
    assert size.sum() == steps.size and size.max() <= 64
    for c0, n, k in zip(start, size, nsteps):
        np.testing.assert_array_equal(steps[order[c0:c0 + n]], k)  # one step count per chunk
    np.testing.assert_array_equal(np.sort(wchunks), np.arange(start.size))
    work = [np.sum(size[wchunks[a:b]] * nsteps[wchunks[a:b]]) for a, b in zip(wstart[:-1], wstart[1:])]
    assert max(work) - min(work) <= np.max(size * nsteps)
    # more workers than chunks: every worker that exists has work
    _, (s1, _, _), (w1, _) = schedule(np.array([10, 10, 20]), 64, 8)
    assert w1.size - 1 == s1.size == 2 and np.all(np.diff(w1) == 1)


def test_mixed_steps_equal_each_candidate_alone():
    """A batch whose candidates take 750, 375 and 300 steps (radii 1, 2, 6) gives each the Gramian of
    that candidate alone at its own step, and the chunk size does not matter."""
    d, a = np.array([29.0, 40.0, 10.0, 69.0, 55.0]), np.array([1.0, 2.0, 6.0, 1.0, 6.0])
    th, eps, r0, h0, d, a = _batch(d, a)
    kw = dict(distance=d, dt=0.5, nsteps=300)
    w, status = circle_gramians_split("rankine", th, eps, r0, h0, a, **kw)
    w2, _ = circle_gramians_split("rankine", th, eps, r0, h0, a, chunk=2, **kw)
    assert status.max() == 0
    np.testing.assert_array_equal(w, w2)
    for b, n in enumerate(candidate_steps(a, 0.5, 300, TURN_STEP)):
        alone, _ = circle_gramians_split("rankine", th[b:b + 1], eps[b:b + 1], r0[b:b + 1], h0[b:b + 1], a[b:b + 1],
                                         distance=d[b:b + 1], dt=150.0 / n, nsteps=int(n), turn_step=None)
        np.testing.assert_allclose(w[b], alone[0], rtol=1e-12, atol=1e-12 * np.abs(alone).max())


def test_hard_map_candidates_within_tolerance_at_the_benchmark_step():
    d, a = HARD_CANDIDATES[:, 0], HARD_CANDIDATES[:, 1]
    ref = np.log10(unobservability_index(_gramians(d, a, 0.025, 150.0)))
    fast = np.log10(unobservability_index(_gramians(d, a, 0.5, 150.0)))
    one_step = np.log10(unobservability_index(_gramians(d, a, 0.5, 150.0, turn_step=None)))
    assert np.all(np.isfinite(ref))
    assert np.abs(fast - ref).max() <= LOG10_XI_STEP_TOLERANCE
    assert np.abs(one_step - ref)[a == 1.0].min() > 2 * LOG10_XI_STEP_TOLERANCE  # the tight circles need it


def test_bad_options_are_refused():
    th, eps, r0, h0, d, a = _batch(40.0, 5.0)
    with pytest.raises(ValueError, match="quadrature"):
        circle_gramians_split("rankine", th, eps, r0, h0, a, distance=d, quadrature="simpson")
    with pytest.raises(ValueError, match="turn_step"):
        circle_gramians_split("rankine", th, eps, r0, h0, a, distance=d, turn_step=0.0)
