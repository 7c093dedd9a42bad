"""Station-holding at low Reynolds number (Fig 7.12), the parts added for convergence: the renewal of
the particles' obstacle hypothesis (a jump process on the static parameters), the compiled
likelihood and vortex speed against the numpy reference, the closed-form nearest vortex, and the
deflected street width the diameter check reads."""

import numpy as np
import pytest

from trajopt.problems import load_problem
from trajopt.problems.lateral_line_loop.low_re import RENEWAL_RATE, deflected_width, fly_one_low_re
from trajopt.errors import ProblemValueError
from trajopt.lateral_line import LateralLine
from trajopt.lateral_line.single_vortex import LineGeometry, ObstaclePrior, RenewingModel, SingleVortexModel
from trajopt.flows.foil import JoukowskiFoil

FLOW = (84.9, 105.6, 130.7, 161.0, -84.9, -105.6, -130.7, -161.0)
PRESSURE = (156.3, 170.7, -156.3, -170.7)
SIG = np.r_[np.full(8, 0.03), np.full(6, 0.08)]


def _model(**kw) -> SingleVortexModel:
    line = LateralLine(foil=JoukowskiFoil(), flow_angles_deg=FLOW, pressure_angles_deg=PRESSURE, measurement="normal_sq")
    return SingleVortexModel(LineGeometry(line), U=0.2, vortices_per_cycle=2, frequency=0.75, **kw)


def _prior(m) -> ObstaclePrior:
    return ObstaclePrior(m, y_obs=(-10.0, 10.0), d=(2.0, 10.0), x_v=(-20.0, 3.0), gamma=(0.9, 1.45))


def _particles(n=400, seed=0):
    rng = np.random.default_rng(seed)
    # rows through the body (clamped to the clearance), both signs, far and near vortices
    return np.column_stack([rng.uniform(-10, 10, n), rng.uniform(1, 12, n), rng.uniform(-25, 12, n),
                            rng.choice([-1.0, 1.0], n) * rng.uniform(0.5, 2.0, n)])


# ---------------------------------------------------------------------- compiled = reference
def test_compiled_likelihood_equals_the_reference_measurements():
    m = _model()
    x = _particles()
    beta = m.measure(x[:1])[0] + np.random.default_rng(1).normal(0.0, 1.0, 14) * SIG
    ref = -0.5 * np.sum(((m.measure(x) - beta) / SIG) ** 2, axis=1)
    np.testing.assert_allclose(m.log_likelihood(x, beta, SIG), ref, rtol=1e-11, atol=1e-11)


def test_compiled_vortex_speed_equals_the_reference():
    m = _model()
    x = _particles()
    np.testing.assert_allclose(m.x_velocity(x), m.x_velocity_reference(x), rtol=1e-12, atol=1e-12)


def test_nearest_leaves_every_vortex_within_half_a_spacing_and_flips_on_odd_handovers():
    m = _model()
    xc, gap = m.geometry.centre_x(), 20.0 / 1.5
    k = np.array([-3, -2, -1, 0, 1, 2, 3])
    x = np.column_stack([np.zeros(7), np.full(7, 5.87), xc + 0.3 + k * gap, np.full(7, 1.17)])
    out = m.nearest(x.copy())
    np.testing.assert_allclose(out[:, 2], xc + 0.3, atol=1e-12)
    np.testing.assert_array_equal(out[:, 3], np.where(k % 2 == 0, 1.17, -1.17))


# ---------------------------------------------------------------------- the renewal
def test_renewal_probability_and_the_plain_model_at_rate_zero():
    m = _model()
    assert RenewingModel(_prior(m), 0.5).probability(0.1) == pytest.approx(1 - np.exp(-0.05), rel=1e-14)
    x = _particles()
    a = RenewingModel(_prior(m), 0.0).propagate(x.copy(), 0.1, np.random.default_rng(3), u=1.5)
    b = m.propagate(x.copy(), 0.1, np.random.default_rng(3), u=1.5)
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ProblemValueError):
        RenewingModel(_prior(m), -1.0)


def test_renewal_redraws_a_binomial_fraction_from_the_prior():
    m = _model()
    prior = _prior(m)
    rm = RenewingModel(prior, 0.5)
    n, dt = 20000, 0.1
    x = np.column_stack([np.full(n, 37.0), np.full(n, 40.0), np.full(n, m.geometry.centre_x()), np.full(n, 1.17)])
    out = rm.propagate(x.copy(), dt, np.random.default_rng(5), u=0.0)
    renewed = out[:, 1] != 40.0  # the prior's d lies in [2, 10]
    eps = rm.probability(dt)
    assert abs(renewed.mean() - eps) < 4 * np.sqrt(eps * (1 - eps) / n)
    r = out[renewed]
    assert np.all((r[:, 0] >= -10) & (r[:, 0] <= 10) & (r[:, 1] >= 2) & (r[:, 1] <= 10))
    assert np.all(np.abs(np.abs(r[:, 3]) - 1.175) <= 0.275) and 0.4 < np.mean(r[:, 3] > 0) < 0.6
    assert np.all(np.abs(r[:, 2] - m.geometry.centre_x()) <= 0.5 * 20.0 / 1.5 + 1e-9)  # the nearest vortex
    kept = out[~renewed]
    assert np.all(kept[:, 0] == 37.0) and np.all(kept[:, 3] == 1.17)


def test_prior_draw_is_the_filters_initial_draw():
    m = _model()
    a = _prior(m).draw(50, np.random.default_rng(9))
    rng = np.random.default_rng(9)
    b = m.nearest(np.column_stack([rng.uniform(-10, 10, 50), rng.uniform(2, 10, 50), rng.uniform(-20, 3, 50),
                                   rng.choice([-1.0, 1.0], 50) * rng.uniform(0.9, 1.45, 50)]))
    np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------------- the diameter reference
def test_deflected_width_is_d_far_from_the_foil_and_wider_on_station():
    """Far off (obstacle 40 cm to the side) the rows are nearly the straight ±d/2 of (7.32) — the few
    vortices of the young street draw the rows slightly together (measured 0.90 d); on station they
    bend around the body, wider than d (measured 9.4 cm)."""
    far = load_problem("station_holding_low_re", overrides=["loop.target=40.0", "particles.y_obs=[-50.0, 50.0]",
                                                            "loop.q0=0.0"])
    w_far = deflected_width(far, duration=6.0)
    assert 0.85 * far.truth.d < w_far < far.truth.d
    on = load_problem("station_holding_low_re")
    assert deflected_width(on, duration=6.0) > on.truth.d + 2.0


@pytest.mark.slow
def test_without_renewal_a_start_locks_onto_the_wrong_offset():
    """The cause (module notes of low_re): run 4 of the shipped file (q0 = −2.86 cm) settles about
    6 cm off without the renewal and holds with it."""
    p = load_problem("station_holding_low_re")
    q0 = float(p.initial_values()[4])
    off = fly_one_low_re(p, q0, p.seeds.seed + 1004, renewal_rate=0.0).loop
    on = fly_one_low_re(p, q0, p.seeds.seed + 1004, renewal_rate=RENEWAL_RATE).loop
    w = off.t >= p.validation.transient
    assert np.mean(np.abs(off.q[w])) > 4.0
    assert np.mean(np.abs(on.q[w])) < 2.0


@pytest.mark.slow
def test_the_file_field_sets_the_renewal_rate():
    """``particles.renewal_rate = 0`` in the file flies the filter without renewal (run 4 drifts as above)."""
    p = load_problem("station_holding_low_re", overrides=["particles.renewal_rate=0.0"])
    q0 = float(p.initial_values()[4])
    off = fly_one_low_re(p, q0, p.seeds.seed + 1004).loop
    assert np.mean(np.abs(off.q[off.t >= p.validation.transient])) > 4.0
