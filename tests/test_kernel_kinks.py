"""RK4 steps split at the closed loop's non-smooth points (:mod:`trajopt.kernels.planar_circle_split`).

* On Fig 5.6 circles that graze ``r_max`` (the kink of (3.34)), the split kernel at the shipped
  ``dt = 0.1`` agrees with a step-refined reference (the unsplit kernel at ``dt = 0.00625``) to
  the issue's 0.0043 in log10 ξ; the unsplit kernel at ``dt = 0.1`` does not.
* Through ``r_max`` crossings the split trajectories converge at RK4's fourth order; the unsplit
  ones (the reference kernel's ``fly_circle``) at a lower order.
* Away from every switch the split kernel is the lane-parallel kernel; ``circle_gramians_soa``
  dispatches to it with ``split_kinks=True`` and refuses what it does not handle.
"""

import numpy as np
import pytest

from trajopt.flows import RankineVortex
from trajopt.observability.formations import start_on_circle
from trajopt.observability.gramian import unobservability_index
from trajopt.kernels.planar_circle import fly_circle
from trajopt.kernels.planar_circle_soa import circle_gramians_soa
from trajopt.kernels.planar_circle_split import circle_gramians_split

LOG10_XI_STEP_TOLERANCE = 0.0043
FLOW = RankineVortex(30.0, 0.6, 0.8)
#: (centre distance, radius) of the Fig 5.6 circles worst hit by the kink at dt = 0.1 (unsplit
#: errors 0.007–0.010 in log10 ξ against dt = 0.00625): they run just across r_max (or across
#: the perturbed r_max of 24) for part of every lap.
GRAZING = np.array([[27.0, 4.0], [25.0, 6.0], [29.0, 2.0], [26.0, 5.0]])


def _batch(d, a):
    r0, h0, _ = start_on_circle(FLOW, 1j * d, a, 1)
    th = np.broadcast_to(FLOW.params, (d.size, 3)).copy()
    return th, 0.2 * th, r0, h0


def _log10_xi(kernel, d, a, dt, horizon=150.0, **kw):
    th, eps, r0, h0 = _batch(d, a)
    w, status = kernel("rankine", th, eps, r0, h0, a, distance=d, dt=dt, nsteps=round(horizon / dt), **kw)
    assert status.max() == 0
    return np.log10(unobservability_index(w))


def test_split_kernel_matches_refined_reference_on_grazing_circles():
    d, a = GRAZING[:, 0], GRAZING[:, 1]
    reference = _log10_xi(circle_gramians_soa, d, a, 0.00625)
    split = _log10_xi(circle_gramians_split, d, a, 0.1)
    unsplit = _log10_xi(circle_gramians_soa, d, a, 0.1)
    assert np.all(np.isfinite(reference))
    assert np.abs(split - reference).max() <= LOG10_XI_STEP_TOLERANCE
    # the same circles, unsplit: every one is off by more than the tolerance
    assert np.abs(unsplit - reference).min() > LOG10_XI_STEP_TOLERANCE


def _final_position_split(dt, d, a, horizon):
    th, eps, r0, h0 = _batch(np.array([d]), np.array([a]))
    _, _, det = circle_gramians_split("rankine", th, eps, r0, h0, np.array([a]), distance=np.array([d]), dt=dt,
                                      nsteps=round(horizon / dt), details=True)
    return det["final_state"][0, 0, :2], det["events"]  # trajectory 0: r_max + ε₁ = 36


def _final_position_unsplit(dt, d, a, horizon):
    th, eps, r0, h0 = _batch(np.array([d]), np.array([a]))
    theta = th[0] + np.array([eps[0, 0], 0.0, 0.0])
    r, _ = fly_circle("rankine", theta, theta, r0[0], h0[0], a, distance=d, dt=dt, nsteps=round(horizon / dt))
    return np.array([r[0].real, r[0].imag])


def _orders(errors):
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])


def test_convergence_order_through_r_max_crossings():
    """Centre distance 25, radius 15: |r| from 10 to 40, across the r_max of 36 of the trajectory
    checked (r_max + ε₁) twice a lap; final position error against dt = 0.2/64, halving dt."""
    d, a, horizon = 25.0, 15.0, 60.0
    steps = (0.2, 0.1, 0.05)
    ref, events = _final_position_split(0.2 / 64, d, a, horizon)
    assert events["r_max"] >= 4  # the trajectory crosses r_max several times
    split = [np.abs(_final_position_split(h, d, a, horizon)[0] - ref).max() for h in steps]
    unsplit = [np.abs(_final_position_unsplit(h, d, a, horizon) - ref).max() for h in steps]
    assert np.all(_orders(split) > 3.6)
    assert np.all(_orders(unsplit) < 3.0)
    assert split[-1] < 1e-3 * unsplit[-1]


def test_split_kernel_is_the_lane_kernel_away_from_the_switches():
    """Circles that never meet r_max (far out) or a saturation bound: same Gramians as the unsplit
    kernel with the same (trapezoidal) quadrature."""
    d, a = np.array([80.0, 75.0, 70.0]), np.array([5.0, 8.0, 12.0])
    th, eps, r0, h0 = _batch(d, a)
    kw = dict(distance=d, dt=0.1, nsteps=400)
    w0, s0 = circle_gramians_soa("rankine", th, eps, r0, h0, a, **kw)
    w1, s1, det = circle_gramians_split("rankine", th, eps, r0, h0, a, details=True, quadrature="trapezoid", **kw)
    assert det["events"] == {"r_max": 0, "nu_max": 0, "u_max": 0}
    np.testing.assert_array_equal(s0, s1)
    scale = np.abs(w0).max(axis=(1, 2), keepdims=True)
    assert np.all(np.abs(w1 - w0) <= 1e-10 * scale)


def test_soa_entry_point_dispatches_and_refuses_what_it_cannot_split():
    d, a = GRAZING[:2, 0], GRAZING[:2, 1]
    th, eps, r0, h0 = _batch(d, a)
    kw = dict(distance=d, dt=0.1, nsteps=300)
    w_split, _ = circle_gramians_split("rankine", th, eps, r0, h0, a, **kw)
    w_soa, _ = circle_gramians_soa("rankine", th, eps, r0, h0, a, split_kinks=True, **kw)
    np.testing.assert_array_equal(w_split, w_soa)
    with pytest.raises(ValueError, match="rankine"):
        circle_gramians_soa("uniform", np.array([[0.5, 0.0]]), 0.05, np.zeros((1, 1)), np.zeros((1, 1)), 5.0,
                            split_kinks=True)
    r3, h3, _ = start_on_circle(FLOW, np.array([40j]), np.array([10.0]), 3)
    with pytest.raises(ValueError, match="one vehicle"):
        circle_gramians_split("rankine", FLOW.params[None, :], 0.2 * FLOW.params[None, :], r3, h3, 10.0)


def test_formation_gramians_engine_fused_split_is_the_split_kernel():
    """``engine="fused_split"`` routes one vehicle in a Rankine vortex to the split kernel and
    falls back to the unsplit lanes for several vehicles; an unknown engine is named."""
    from trajopt.errors import ProblemValueError
    from trajopt.observability.formations import formation_gramians

    d, a = GRAZING[:2, 0], GRAZING[:2, 1]
    th, eps, r0, h0 = _batch(d, a)
    w_split, _ = circle_gramians_split("rankine", th, eps, r0, h0, a, distance=d, dt=0.1, nsteps=300)
    w, _ = formation_gramians(FLOW, th, eps, r0, h0, a, distance=d, horizon=30.0, dt=0.1, engine="fused_split")
    np.testing.assert_array_equal(w, w_split)
    unsplit, _ = formation_gramians(FLOW, th, eps, r0, h0, a, distance=d, horizon=30.0, dt=0.1, engine="fused")
    assert np.abs(w - unsplit).max() > 1e-9  # these circles cross r_max: the split matters
    r3, h3, _ = start_on_circle(FLOW, np.array([40j]), np.array([10.0]), 3)
    several = dict(horizon=30.0, dt=0.1, distance=np.array([40.0]))
    np.testing.assert_array_equal(formation_gramians(FLOW, FLOW.params, 0.2 * FLOW.params, r3, h3, 10.0,
                                                     engine="fused_split", **several)[0],
                                  formation_gramians(FLOW, FLOW.params, 0.2 * FLOW.params, r3, h3, 10.0,
                                                     engine="fused", **several)[0])
    with pytest.raises(ProblemValueError, match="fused_split"):
        formation_gramians(FLOW, th, eps, r0, h0, a, distance=d, horizon=30.0, dt=0.1, engine="split")
