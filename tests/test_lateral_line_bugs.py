"""Tests aimed at specific wrong implementations of the lateral-line models (Chapter 7).

Each test names the change it is built to catch:

* the sign of the Kutta circulation in the ``kutta = "uniform"`` branch of the foil flows;
* the noise σ inside :func:`trajopt.lateral_line.half_chi2_table` (a posterior built from it must
  be calibrated: its credible regions cover the truth at their nominal rate);
* the pressure *difference* of the Fig 7.7/7.8 likelihoods (noisy measurements, a reference
  computed here from Bernoulli's equation (7.13) and the Cramér–Rao bound);
* the compiled :func:`trajopt.lateral_line.one_shot_kl` against :func:`trajopt.estimation.kl_divergence`.
"""

import numpy as np
import pytest

from trajopt.problems import load_problem
from trajopt.problems.sensor.analysis import modality_likelihoods, validation_grid
from trajopt.problems.sensor.problem import PROTOTYPE_FLOW_DEG, PROTOTYPE_PRESSURE_DEG
from trajopt.estimation import GridFilter, kl_divergence
from trajopt.flows.foil import FoilObstacleFlow, FoilUniformFlow, FoilVortexFlow, JoukowskiFoil
from trajopt.lateral_line import LateralLine, half_chi2_table, one_shot_kl, uniform_flow_table

FOIL = JoukowskiFoil(4.35, -1.5)
RHO = 1000.0


# ---------------------------------------------------------------------- kutta = "uniform"
@pytest.mark.parametrize("alpha_deg", [-12.0, 7.0, 15.0])
def test_uniform_kutta_branch_is_the_textbook_circulation(alpha_deg):
    """(7.2): Γ = −4πRU sin α, and the disk flow stagnates at the trailing-edge point ξ = c0."""
    U, a = 0.25, np.deg2rad(alpha_deg)
    flow = FoilUniformFlow(foil=FOIL, U=U, alpha=a, kutta="uniform")
    assert float(flow.circulation()) == pytest.approx(-4 * np.pi * FOIL.R * U * np.sin(a), rel=1e-12)
    # W'(ξ = c0) = 0: the Kutta condition holds with this circulation (a flipped sign leaves 2U|sin α|·2)
    w1 = flow.conjugate_velocity_xi(np.array(FOIL.c0, dtype=complex))
    assert abs(complex(w1)) < 1e-12 * U
    # the far stream is U e^{iα}: the circulation does not change it, the near flow does
    far = flow.velocity(np.array(1e6 + 0j))
    assert complex(far) == pytest.approx(U * np.exp(1j * a), abs=1e-6)


def test_uniform_kutta_branch_matches_the_total_branch_for_the_uniform_flow():
    """Without obstacle or vortices the two Kutta settings are the same flow (known answer)."""
    z = FOIL.offset_point(np.linspace(20.0, 340.0, 33), 1.0)
    for a in np.deg2rad([-10.0, 4.0, 13.0]):
        fu = FoilUniformFlow(foil=FOIL, U=0.3, alpha=a, kutta="uniform").velocity(z)
        ft = FoilUniformFlow(foil=FOIL, U=0.3, alpha=a, kutta="total").velocity(z)
        np.testing.assert_allclose(fu, ft, rtol=0, atol=1e-12)


@pytest.mark.parametrize("kind", ["obstacle", "vortex"])
def test_uniform_kutta_branch_with_other_terms(kind):
    """With a source or a vortex present, ``"uniform"`` keeps Γ = −4πRU sin α exactly, and it differs
    from ``"total"`` only by a centre vortex of the circulation difference (its velocity in closed form)."""
    U, a = 0.2, np.deg2rad(8.0)
    if kind == "obstacle":
        mk = lambda k: FoilObstacleFlow(foil=FOIL, U=U, alpha=a, x_obs=-15.0, y_obs=2.0, d=5.0, kutta=k)
    else:
        mk = lambda k: FoilVortexFlow(foil=FOIL, U=U, alpha=a, vortices=(complex(-6.0, 4.0),), gammas=(0.8,), kutta=k)
    fu, ft = mk("uniform"), mk("total")
    assert float(fu.circulation()) == pytest.approx(-4 * np.pi * FOIL.R * U * np.sin(a), rel=1e-12)
    z = FOIL.offset_point(np.linspace(30.0, 330.0, 21), 1.5)
    dgam = float(ft.circulation()) - float(fu.circulation())
    xi = FOIL.to_xi(z)
    centre = -1j * dgam / (2 * np.pi * (xi - FOIL.xi0)) / FOIL.dz_dxi(xi)  # conjugate velocity of the difference
    np.testing.assert_allclose(ft.velocity(z), fu.velocity(z) + np.conj(centre), rtol=0, atol=1e-12)
    # and "total" keeps the trailing edge a stagnation point of the disk flow, "uniform" need not
    assert abs(complex(ft.conjugate_velocity_xi(np.array(FOIL.c0, dtype=complex)))) < 1e-12


# ---------------------------------------------------------------------- half_chi2_table calibration
def _hpd_contains(logp: np.ndarray, index: int, level: float) -> bool:
    """Whether cell ``index`` lies in the highest-posterior-density region of mass ``level``."""
    p = np.exp(logp - logp.max())
    p /= p.sum()
    order = np.argsort(p)[::-1]
    cum = np.cumsum(p[order])
    n_in = int(np.searchsorted(cum, level)) + 1
    return bool(p[index] >= p[order[n_in - 1]])


def test_half_chi2_posteriors_are_calibrated():
    """Coverage of the 90 % and 50 % credible regions over seeded noisy measurements.

    Eight flow sensors (squared normal flow, σ = 2·10⁻⁴ (m/s)²; the Cramér–Rao stds are
    0.006 m/s and 0.71°, so the posterior is close to Gaussian over the box) at Ω = (0.3 m/s, 10°) on a grid fine
    enough that the posterior spans many cells and wide enough (±4 posterior std) that the box
    does not truncate it. The noisy measurement enters
    :func:`half_chi2_table` as one extra column whose index is the ``truth_index``. With the
    right σ the coverages are 0.90 and 0.50 within binomial noise (400 trials: ±0.015, ±0.025 one
    σ); with σ scaled by 1/√2 (the log-likelihood doubled) they drop to about 0.68 and 0.29.
    """
    sigma = 2e-4
    u_axis = np.linspace(0.275, 0.325, 61)
    a_axis = np.deg2rad(np.linspace(7.0, 13.0, 61))
    table = uniform_flow_table(FOIL, PROTOTYPE_FLOW_DEG, u_axis, a_axis, kind="normal_sq").reshape(8, -1)
    truth = 30 * 61 + 30
    rng = np.random.default_rng(2026)
    hits = {0.9: 0, 0.5: 0}
    n_trials = 400
    for _ in range(n_trials):
        beta = table[:, truth] + rng.normal(0.0, sigma, 8)
        r = half_chi2_table(np.concatenate([table, beta[:, None]], axis=1), (table.shape[1],), sigma)
        logp = -r[:, :-1].sum(axis=0)
        for level in hits:
            hits[level] += _hpd_contains(logp, truth, level)
    cover = {k: v / n_trials for k, v in hits.items()}
    assert abs(cover[0.9] - 0.9) <= 0.05, cover
    assert abs(cover[0.5] - 0.5) <= 0.08, cover


# ---------------------------------------------------------------------- Fig 7.7 / 7.8 pressure differences
def _bernoulli_differences(z: np.ndarray, U: float, alpha_deg: float) -> np.ndarray:
    """ΔP_ij = P_i − P_j, i < j, in kPa, from (7.13) evaluated here (pairs in the order of (7.14))."""
    f = FoilUniformFlow(foil=FOIL, U=U, alpha=np.deg2rad(alpha_deg)).velocity(z)
    p = -0.5 * RHO * np.abs(f) ** 2 / 1000.0
    return np.array([p[i] - p[j] for i in range(len(z)) for j in range(i + 1, len(z))])


def test_lateral_line_pressure_differences_are_differences():
    z = FOIL.surface_point(np.asarray(PROTOTYPE_PRESSURE_DEG))
    line = LateralLine(foil=FOIL, flow_angles_deg=PROTOTYPE_FLOW_DEG, pressure_angles_deg=PROTOTYPE_PRESSURE_DEG)
    flow = FoilUniformFlow(foil=FOIL)
    for U, a in [(0.3, 10.0), (0.15, -6.0), (0.5, 2.0)]:
        got = line.pressure_differences(flow, np.array([U, np.deg2rad(a)]))
        np.testing.assert_allclose(got, _bernoulli_differences(z, U, a), rtol=1e-10, atol=1e-12)


@pytest.fixture(scope="module")
def prototype():
    p = load_problem("prototype_slots")
    x = {"flow_sensors_deg": PROTOTYPE_FLOW_DEG, "pressure_sensors_deg": PROTOTYPE_PRESSURE_DEG}
    return p, x, modality_likelihoods(p, x), validation_grid(p)


def test_fig_7_7_pressure_likelihood_with_noisy_measurements():
    """Fig 7.7(b) with noise: the pressure posterior from noisy differences made here (Bernoulli).

    Reference: the Cramér–Rao bounds of U and α at Ω = (0.3 m/s, 10°) from the six differences,
    by central differences of :func:`_bernoulli_differences`. σ_p is 0.02 kPa here (at Fig 7.7's
    0.2 kPa the pressure posterior alone fills most of the ±15° box, which would hide a wrong
    model). Over 40 seeds the posterior mean errors in U and α are within 3 CRLB standard
    deviations in at least 36 runs and the posterior std of α is within a factor 2 of the bound.
    A likelihood that tabulates sums instead of differences puts the posterior elsewhere.
    """
    p = load_problem("prototype_slots", overrides=["pressure_sensors.sigma=0.02"])
    x = {"flow_sensors_deg": PROTOTYPE_FLOW_DEG, "pressure_sensors_deg": PROTOTYPE_PRESSURE_DEG}
    lik, grid = modality_likelihoods(p, x), validation_grid(p)
    z = FOIL.surface_point(np.asarray(PROTOTYPE_PRESSURE_DEG))
    sig = p.pressure_sensors.sigma
    U, a = 0.3, 10.0
    h = 1e-3
    ju = (_bernoulli_differences(z, U + h, a) - _bernoulli_differences(z, U - h, a)) / (2 * h)
    ja = (_bernoulli_differences(z, U, a + h) - _bernoulli_differences(z, U, a - h)) / (2 * h)
    fisher = np.array([[ju @ ju, ju @ ja], [ja @ ju, ja @ ja]]) / sig**2
    crlb_u, crlb_a = np.sqrt(np.diag(np.linalg.inv(fisher)))  # m/s, degrees
    rng = np.random.default_rng(77)
    base = _bernoulli_differences(z, U, a)
    good, stds = 0, []
    for _ in range(40):
        filt = GridFilter(grid).update(lik["pressure"], base + rng.normal(0.0, sig, base.size))
        m = filt.mean()
        good += abs(m["alpha_deg"] - a) <= 3 * crlb_a and abs(m["U"] - U) <= 3 * crlb_u
        stds.append(filt.std()["alpha_deg"])
    assert good >= 36
    assert 0.5 * crlb_a <= float(np.median(stds)) <= 2.0 * crlb_a


def test_fig_7_7_flow_and_fused_with_noisy_measurements(prototype):
    """Fig 7.7(a, c) with noise: the fused posterior covers the truth and its generalised variance
    (det of the covariance), median over 20 seeded runs, is below either modality's (with
    σ_f = 0.01 (m/s)² on squared speeds the single-modality posteriors are broad and skewed, so
    single runs can go either way)."""
    p, x, lik, grid = prototype
    line = LateralLine(foil=FOIL, flow_angles_deg=PROTOTYPE_FLOW_DEG, pressure_angles_deg=PROTOTYPE_PRESSURE_DEG)
    flow = FoilUniformFlow(foil=FOIL)
    z = FOIL.surface_point(np.asarray(PROTOTYPE_PRESSURE_DEG))
    U, a = 0.3, 10.0
    rng = np.random.default_rng(5)
    f0 = line.flow_measurements(flow, np.array([U, np.deg2rad(a)]))
    p0 = _bernoulli_differences(z, U, a)
    dets, inside = [], 0
    for _ in range(20):
        bf = f0 + rng.normal(0.0, p.flow_sensors.sigma, f0.size)
        bp = p0 + rng.normal(0.0, p.pressure_sensors.sigma, p0.size)
        ff = GridFilter(grid).update(lik["flow"], bf)
        fp = GridFilter(grid).update(lik["pressure"], bp)
        fu = GridFilter(grid).update([lik["flow"].observe(bf), lik["pressure"].observe(bp)])
        dets.append([float(np.linalg.det(f.covariance())) for f in (fu, ff, fp)])
        m, s = fu.mean(), fu.std()
        inside += abs(m["alpha_deg"] - a) <= 3 * max(s["alpha_deg"], 0.25) and abs(m["U"] - U) <= 3 * max(s["U"], 0.005)
    med = np.median(np.asarray(dets), axis=0)
    assert med[0] < min(med[1], med[2])
    assert inside >= 18


# ---------------------------------------------------------------------- one_shot_kl pinned
def test_one_shot_kl_equals_kl_divergence_of_the_posterior():
    """KL(δ_truth ‖ p) by the compiled kernel equals kl_divergence of the normalised likelihood product."""
    u_axis = np.linspace(0.05, 0.6, 23)
    a_axis = np.deg2rad(np.linspace(-15.0, 15.0, 25))
    angles = np.linspace(40.0, 320.0, 30)
    table_c = uniform_flow_table(FOIL, angles, u_axis, a_axis, kind="total")
    truth_idx = (11, 18)
    truth = truth_idx[0] * 25 + truth_idx[1]
    rng = np.random.default_rng(3)
    # a noisy reference (an extra column, then dropped): no row of the table is zero at the truth,
    # so the kernel's log-sum-exp shift matters
    flat = table_c.reshape(30, -1)
    noisy = flat[:, truth] + 0.02 * (rng.normal(size=30) + 1j * rng.normal(size=30))
    tab = half_chi2_table(np.concatenate([flat, noisy[:, None]], axis=1), (flat.shape[1],), 0.02)[:, :-1]
    tab = np.ascontiguousarray(tab)
    configs = np.stack([rng.choice(30, 9, replace=False) for _ in range(50)])
    got = one_shot_kl(tab, configs, truth)
    delta = np.zeros(tab.shape[1])
    delta[truth] = 1.0
    for c, val in zip(configs, got):
        logp = -tab[c].sum(axis=0)
        q = np.exp(logp - logp.max())
        ref = kl_divergence(delta, q / q.sum())
        assert val == pytest.approx(float(ref), rel=1e-9, abs=1e-9)
