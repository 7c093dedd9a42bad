"""The lane-parallel Gramian kernel and its vectorisable log2/exp2 against their references.

* :mod:`trajopt.kernels.fastmath` against numpy, to the ulp bounds stated in its docstring.
* :func:`trajopt.kernels.planar_circle_soa.circle_gramians_soa` against the per-candidate
  reference kernel :func:`trajopt.kernels.planar_circle.circle_gramians` (Gramians to a relative
  1e-9, statuses exactly) on samples of candidates: the Fig 5.6 map (one vehicle, centre
  distance (3.77)), a three-vehicle fleet with consensus and a prescribed centre (3.71),
  uniform flow, and stalled candidates.
* both kernels' RK4 at fourth order on a smooth closed loop (circle outside r_max, no saturation):
  the output products recovered at every step from the accumulated Gramians converge with ratio
  ~16 on halving dt (a second-order scheme gives ~4, and passes a comparison against dt/4).
* (slow) the default engine's Fig 5.6 map against a dt = 0.025 reference: as accurate as the
  reference kernel, 99 % of candidates within 0.0043 in log10 ξ (the rest graze the r_max kink).
"""

import math

import numpy as np
import pytest

from trajopt.flows import RankineVortex, UniformFlow
from trajopt.observability.formations import formation_gramians, start_on_circle
from trajopt.observability.gramian import unobservability_index
from trajopt.kernels.fastmath import ATANH_SERIES, EXP_TAYLOR, exp2_lanes, log2_lanes, pow_lanes
from trajopt.kernels.planar_circle import circle_gramians
from trajopt.kernels.planar_circle_soa import circle_gramians_soa

GRAMIAN_RTOL = 1e-9       # relative to the candidate's largest Gramian entry
LOG10_XI_STEP_TOLERANCE = 0.0043


def _ulps(got, want):
    return np.abs(got - want) / np.spacing(np.abs(want))


def test_series_coefficients():
    assert EXP_TAYLOR == tuple(1.0 / math.factorial(k) for k in range(14))
    assert ATANH_SERIES == tuple(2.0 / (2 * k + 1) for k in range(11))


def test_log2_within_2_ulp():
    rng = np.random.default_rng(1)
    z = np.exp(rng.uniform(np.log(1e-3), np.log(1e6), 200_000))
    z = np.concatenate([z, [0.5, 2.0, 1024.0, np.sqrt(2.0), np.nextafter(np.sqrt(2.0), 3.0)]])
    out = np.empty_like(z)
    log2_lanes(z, out, np.empty(z.size, np.int64), np.empty(z.size))
    want = np.log2(z)
    far = np.abs(z - 1.0) > 0.5
    assert _ulps(out[far], want[far]).max() <= 2.0
    assert np.abs(out - want).max() <= 3e-16 * np.maximum(1.0, np.abs(want)).max()


def test_exp2_within_2_ulp():
    rng = np.random.default_rng(2)
    t = np.concatenate([rng.uniform(-60.0, 60.0, 200_000), np.arange(-20.0, 21.0), [-0.5, 0.5]])
    out = np.empty_like(t)
    exp2_lanes(t, out, np.empty(t.size, np.int64))
    assert _ulps(out, np.exp2(t)).max() <= 2.0


def test_power_within_stated_ulp_bound():
    rng = np.random.default_rng(3)
    z = np.exp(rng.uniform(0.0, np.log(1e4), 200_000))
    c = rng.uniform(-1.0, 0.0, z.size)
    out = np.empty_like(z)
    pow_lanes(z, c, out)
    want = z**c
    bound = 2.0 + 2.0 * np.abs(c * np.log2(z))
    assert np.all(_ulps(out, want) <= bound)
    assert _ulps(out, want).max() <= 16.0


def _map_sample():
    flow = RankineVortex(30.0, 0.6, 0.8)
    d, a = np.meshgrid(np.linspace(0, 80, 81), np.linspace(1, 40, 40), indexing="ij")
    d, a = d.ravel(), a.ravel()
    pick = np.random.default_rng(4).choice(d.size, size=37, replace=False)  # not a multiple of the chunk
    pick = np.concatenate([pick, [0, 25 * 40 + 9, 80 * 40 + 39]])  # centred, inside r_max, far out
    r0, h0, _ = start_on_circle(flow, 1j * d[pick], a[pick], 1)
    th = np.broadcast_to(flow.params, (pick.size, 3)).copy()
    return th, r0, h0, a[pick], d[pick]


def _assert_same(ref, new):
    (w0, s0), (w1, s1) = ref, new
    np.testing.assert_array_equal(s1, s0)
    scale = np.abs(w0).max(axis=(1, 2), keepdims=True)
    assert np.all(np.abs(w1 - w0) <= GRAMIAN_RTOL * scale)


@pytest.mark.parametrize("chunk", [1, 5, 16])
def test_soa_matches_reference_on_map_sample(chunk):
    th, r0, h0, a, d = _map_sample()
    kw = dict(distance=d, dt=0.1, nsteps=400)
    ref = circle_gramians("rankine", th, 0.2 * th, r0, h0, a, **kw)
    new = circle_gramians_soa("rankine", th, 0.2 * th, r0, h0, a, chunk=chunk, **kw)
    _assert_same(ref, new)
    xi0, xi1 = unobservability_index(ref[0]), unobservability_index(new[0])
    np.testing.assert_array_equal(np.isfinite(xi0), np.isfinite(xi1))
    assert np.isinf(xi0).any() and np.isfinite(xi0).any()  # the sample has both kinds


def test_soa_matches_reference_fleet_with_centre_and_consensus():
    flow = RankineVortex(30.0, 0.6, 0.8)
    b, n = 7, 3
    rng = np.random.default_rng(5)
    centre = 1j * rng.uniform(20.0, 60.0, b) + rng.uniform(-5.0, 5.0, b)
    radius = rng.uniform(5.0, 20.0, b)
    r0, h0, _ = start_on_circle(flow, centre, radius, n)
    th = np.broadcast_to(flow.params, (b, 3)).copy()
    informed = np.array([1.0, 0.0, 1.0])
    kw = dict(center=centre, informed=informed, gain=0.3, dt=0.1, nsteps=300)
    _assert_same(circle_gramians("rankine", th, 0.2 * th, r0, h0, radius, **kw),
                 circle_gramians_soa("rankine", th, 0.2 * th, r0, h0, radius, chunk=3, **kw))


def test_soa_matches_reference_uniform_flow_free_mode():
    flow = UniformFlow(0.5, 0.3)
    b, n = 4, 2
    r0, h0, _ = start_on_circle(flow, np.linspace(0, 30, b) * 1j, np.full(b, 8.0), n)
    th = np.broadcast_to(flow.params, (b, 2)).copy()
    kw = dict(dt=0.1, nsteps=200)
    _assert_same(circle_gramians("uniform", th, 0.1 * th + 0.05, r0, h0, 8.0, **kw),
                 circle_gramians_soa("uniform", th, 0.1 * th + 0.05, r0, h0, 8.0, chunk=3, **kw))


def test_soa_matches_reference_stall_status():
    """Flow speed 1 against the vehicles' unit speed: candidates stall and are frozen at the same step."""
    flow = UniformFlow(1.0, 0.0)
    b = 5
    r0 = np.zeros((b, 1), complex)
    h0 = np.full((b, 1), np.pi)  # heading straight into a flow of the vehicle's own speed
    th = np.broadcast_to(flow.params, (b, 2)).copy()
    eps = np.array([0.0, 0.0]) + 1e-3
    kw = dict(dt=0.1, nsteps=100, stall_time=1.0)
    ref = circle_gramians("uniform", th, eps, r0, h0, 5.0, **kw)
    new = circle_gramians_soa("uniform", th, eps, r0, h0, 5.0, chunk=2, **kw)
    _assert_same(ref, new)


def test_default_engine_is_the_soa_kernel_and_reference_is_selectable():
    th, r0, h0, a, d = _map_sample()
    flow = RankineVortex(30.0, 0.6, 0.8)
    w_new, _ = formation_gramians(flow, flow.params, 0.2 * flow.params, r0[:6], h0[:6], a[:6], distance=d[:6],
                                  horizon=20.0)
    w_soa, _ = circle_gramians_soa("rankine", th[:6], 0.2 * th[:6], r0[:6], h0[:6], a[:6], distance=d[:6],
                                   dt=0.1, nsteps=200)
    np.testing.assert_array_equal(w_new, w_soa)
    w_ref, _ = formation_gramians(flow, flow.params, 0.2 * flow.params, r0[:6], h0[:6], a[:6], distance=d[:6],
                                  horizon=20.0, engine="fused_reference")
    _assert_same((w_ref, np.zeros(6)), (w_new, np.zeros(6)))


#: Fig 5.6 map at the shipped dt = 0.1 against dt = 0.025, measured with the reference kernel (and
#: identical, to 1e-8, with the lane-parallel one): the 1 % goal holds for all but the circles that
#: graze the r_max kink, where fixed-step RK4 is first order.
FULL_MAP_STEP_ERROR = {
    "max_log10": 0.0125,            # worst candidate (centre distance 27, radius 4)
    "p99_log10": LOG10_XI_STEP_TOLERANCE,
    "above_tolerance": 11,          # of 2773 observable candidates
    "kernel_agreement": 1e-8,       # |log10 ξ_new − log10 ξ_reference| on every observable candidate
}


@pytest.mark.slow
def test_full_map_step_refinement():
    """Fig 5.6 map (81 × 40, T = 150) at dt = 0.1 by the default engine against dt = 0.025."""
    flow = RankineVortex(30.0, 0.6, 0.8)
    d, a = np.meshgrid(np.linspace(0, 80, 81), np.linspace(1, 40, 40), indexing="ij")
    d, a = d.ravel(), a.ravel()
    r0, h0, _ = start_on_circle(flow, 1j * d, a, 1)
    th = flow.params

    def xi(dt, engine="fused"):
        w, s = formation_gramians(flow, th, 0.2 * th, r0, h0, a, distance=d, horizon=150.0, dt=dt, engine=engine)
        assert s.max() == 0
        return unobservability_index(w)

    coarse, fine, ref = xi(0.1), xi(0.025), xi(0.1, "fused_reference")
    np.testing.assert_array_equal(np.isfinite(coarse), np.isfinite(fine))
    np.testing.assert_array_equal(np.isfinite(coarse), np.isfinite(ref))
    ok = np.isfinite(coarse)
    err = np.abs(np.log10(coarse[ok]) - np.log10(fine[ok]))
    assert np.abs(np.log10(coarse[ok]) - np.log10(ref[ok])).max() <= FULL_MAP_STEP_ERROR["kernel_agreement"]
    assert err.max() <= FULL_MAP_STEP_ERROR["max_log10"]
    assert np.percentile(err, 99) <= FULL_MAP_STEP_ERROR["p99_log10"]
    assert (err > LOG10_XI_STEP_TOLERANCE).sum() <= FULL_MAP_STEP_ERROR["above_tolerance"]


#: RK4 order on a smooth case. Uniform flow cannot show it: the measured output is the flow at
#: the vehicle, constant there, so the Gramian does not depend on the trajectory. A circle of
#: radius 10 centred 60 from a (30, 0.6, 0.8) vortex stays outside r_max ± 20 % (the flow is
#: analytic along every perturbed trajectory) and turns at ~0.1 ≪ u_max: no kink, no saturation.
RK4_ORDER = {"order": 4.0, "tolerance": 0.25, "steps": (0.4, 0.2, 0.1), "horizon": 6.0,
             "distance": 60.0, "radius": 10.0}


def _output_products(kernel, dt, nsteps, th, eps, r0, h0, radius, distance):
    """a_k = ΔF_kᵀΔF_k / (4 ε ε) at every step k, from the trapezoid-accumulated Gramians of
    horizons 0, dt, ..., nsteps·dt: W_0 = dt/2 a_0, W_1 − W_0 = dt/2 a_1 and
    W_k − W_{k−1} = dt/2 (a_{k−1} + a_k) for k ≥ 2. The quadrature's own O(dt²) error is thereby
    removed; what remains is the integrator's error in the states at t_k."""
    out, w_prev = [], None
    for k in range(nsteps + 1):
        w, status = kernel("rankine", th, eps, r0, h0, radius, distance=distance, dt=dt, nsteps=k)
        assert status[0] == 0
        if k == 0:
            out.append(2.0 / dt * w[0])
        else:
            out.append(2.0 / dt * (w[0] - w_prev) - (out[-1] if k > 1 else 0.0))
        w_prev = w[0]
    return np.array(out)


@pytest.mark.parametrize("kernel", [circle_gramians, circle_gramians_soa], ids=["reference", "soa"])
def test_rk4_is_fourth_order_on_a_smooth_closed_loop(kernel):
    c = RK4_ORDER
    flow = RankineVortex(30.0, 0.6, 0.8)
    d, a = np.array([c["distance"]]), np.array([c["radius"]])
    r0, h0, _ = start_on_circle(flow, 1j * d, a, 1)
    th = flow.params[None, :].astype(float)
    coarse = c["steps"][0]
    runs = [_output_products(kernel, h, int(round(c["horizon"] / h)), th, 0.2 * th, r0, h0, a, d)
            [::int(round(coarse / h))] for h in c["steps"]]  # on the coarsest grid's times
    scale = np.abs(runs[-1]).max()
    err = [np.abs(runs[i] - runs[i + 1]).max() / scale for i in range(2)]
    assert err[1] > 1e-11  # far above rounding (N² · 1e-16 through the recursion)
    order = np.log2(err[0] / err[1])
    assert abs(order - c["order"]) < c["tolerance"], (err, order)
