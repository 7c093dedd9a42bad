"""Fidelity of the Chapter 6 wake model at non-unit noise levels and non-unit physical scales.

Every other Chapter 6 test runs the ΔC_p Gramian with the noise standard deviation σ = 1 and
the sensing loop at scales where a wrong power of σ, or a dropped unit conversion, leaves the
numbers unchanged. The tests here pin both down against answers built in the test itself:

* the empirical Gramian (2.15) of the ΔC_p outputs, ``W = Jᵀ Σ⁻¹ J`` with ``Σ = diag(σ²)``,
  must scale as ``1/σ²`` (a Fisher information), not ``1/σ``: checked against ``Jᵀ J / σ²``
  formed here from central differences of the lifting line's own ΔC_p outputs, at σ = 0.01,
  σ = 0.3 and a per-sensor σ, for every path that takes ``noise_std`` (per-state Gramians, the
  tabulated map, the loop baseline, the CasADi function) and for the sign output's weight;
* the follower's commands are in wingspans/s, but the lifting line (6.5) takes ``V_z`` as a
  fraction of the cruise speed: ``V_z / Q∞ = u_z b / Q∞`` (``velocity_scale = span_m /
  cruise_speed``). The readings the sensing loop takes (and the ``V_z`` its filter is told)
  are compared with the lifting line evaluated directly at the physically converted velocity,
  with ``span_m / cruise_speed`` far from 1.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from trajopt.flows.lifting_line import LiftingLine
from trajopt.wake.observability import (
    casadi_observability_function,
    local_gramians,
    map_gramians,
    observability_map,
    observability_map_loop,
)

LINE = LiftingLine()
#: (ε_y, ε_z, ε_Γ) of (2.15), wingspans / wingspans × cruise speed (the wake-guidance cost map's).
EPS = np.array([1e-3, 1e-3, 5e-5])
GAMMA_L = 0.05
#: Leader positions away from z_L = 0 (where the ΔC_p Gramian is singular) and from every
#: collocation point; condition numbers of W between ~1e2 and ~3e5.
Y_L = np.array([0.37, -0.8, 0.9])
Z_L = np.array([0.61, 1.4, -0.25])
#: Per-sensor noise levels, all different, so that a weight applied to the wrong sensor shows.
SIGMA_VECTOR = np.array([0.01, 0.02, 0.05, 0.1, 0.3])

#: W formed here and W from the library use the *same* perturbations, so (2.15) is the same
#: finite-difference quotient in both and there is no truncation error between them: only the
#: rounding of two different evaluation routes (a dense LU solve of (6.5) here, the
#: sensor-matrix product of single-vortex responses in the library) divided by 2ε ≈ 2e-3.
#: Observed ‖ΔW‖/‖W‖ ≲ 3e-13; 1e-9 leaves four orders of margin and is still 1e8 times smaller
#: than the factor σ (100 at σ = 0.01, 3.3 at σ = 0.3) that a 1/σ weight would be off by.
GRAM_RTOL = 1e-9
#: ξ = 1/λ_min magnifies the rounding of W by up to the condition number (~3e5 here); the
#: closed-form eigenvalues of the map add ε_mach · cond. Observed ≲ 4e-10.
XI_RTOL = 1e-7
#: Central differences against the analytic Jacobian: truncation O(ε² |∂³ΔC_p| / |∂ΔC_p|),
#: observed ≲ 1e-5 relative to max |J| at these states.
ANALYTIC_RTOL = 1e-4


def _states(y=Y_L, z=Z_L, gamma=GAMMA_L):
    """All (y_L, z_L, Γ_L) of the product y × z, shape (n_y, n_z, 3)."""
    yy, zz = np.meshgrid(y, z, indexing="ij")
    return np.stack([yy, zz, np.full(yy.shape, gamma)], axis=-1)


def _fd_jacobian(line, omega, eps=EPS):
    """Central differences of ``line.pressure_coefficients`` in (y_L, z_L, Γ_L), shape (S, 3).

    This is the Jacobian of (2.15) written out: column i is ``(β^{+i} − β^{−i}) / (2 ε_i)``,
    with β the five ΔC_p outputs from a fresh solve of (6.5) at ``Ω ± ε_i e_i``.
    """
    cols = []
    for i, e in enumerate(eps):
        step = np.zeros(3)
        step[i] = e
        cols.append((line.pressure_coefficients(omega + step) - line.pressure_coefficients(omega - step)) / (2.0 * e))
    return np.stack(cols, axis=1)


def _hand_gramian(omega, sigma):
    """``Σ_s J_sᵀ J_s / σ_s²`` of the five ΔC_p outputs at one state, from :func:`_fd_jacobian`."""
    j = _fd_jacobian(LINE, omega)
    inv_var = 1.0 / np.broadcast_to(np.asarray(sigma, dtype=float), (j.shape[0],)) ** 2
    return (j.T * inv_var) @ j


def _assert_gram_close(actual, expected, rtol=GRAM_RTOL):
    """Frobenius-norm comparison: entry-wise rtol is meaningless for near-zero off-diagonal entries."""
    err = np.linalg.norm(actual - expected) / np.linalg.norm(expected)
    assert err <= rtol, f"relative Frobenius error {err:.3g} > {rtol:g}"


# ----------------------------------------------------------------------------- 1. noise weighting
def test_hand_jacobian_matches_the_analytic_jacobian():
    """The test's own central differences are the derivative of ΔC_p (guards the reference below).

    Compared with the analytic :meth:`LiftingLine.pressure_jacobian`; the tolerance is the
    O(ε²) truncation error of central differences with ε = 1e-3 wingspans (ANALYTIC_RTOL).
    """
    for omega in _states().reshape(-1, 3):
        j = _fd_jacobian(LINE, omega)
        np.testing.assert_allclose(LINE.pressure_jacobian(omega), j, rtol=0, atol=ANALYTIC_RTOL * np.abs(j).max())


@pytest.mark.parametrize("sigma", [0.01, 0.3, SIGMA_VECTOR], ids=["sigma=0.01", "sigma=0.3", "per-sensor"])
def test_local_gramian_is_fisher_information_weighted_by_inverse_variance(sigma):
    """``local_gramians`` equals ``Jᵀ diag(1/σ²) J`` formed here, at σ far from 1.

    The reference uses the same perturbations as the library, so only rounding separates the
    two (GRAM_RTOL, see its comment); a ``1/σ`` weight would be off by a factor σ (100 at
    σ = 0.01, 3.3 at σ = 0.3). The analytic Jacobian's ``J_aᵀ J_a / σ²`` is checked as well, to
    the finite-difference truncation error ANALYTIC_RTOL (relative to ‖W‖): the Fisher
    information the Gramian approximates as ε → 0.
    """
    states = _states()
    w = local_gramians(LINE, states, EPS, noise_std=sigma, sign_sensor=False)
    assert w.shape == states.shape[:-1] + (3, 3)
    inv_var = 1.0 / np.broadcast_to(np.asarray(sigma, dtype=float), (LINE.n_sensors,)) ** 2
    for idx in np.ndindex(states.shape[:-1]):
        omega = states[idx]
        _assert_gram_close(w[idx], _hand_gramian(omega, sigma))
        ja = LINE.pressure_jacobian(omega)
        _assert_gram_close(w[idx], (ja.T * inv_var) @ ja, rtol=ANALYTIC_RTOL)


def test_gramian_ratio_between_sigma_001_and_sigma_1_is_exactly_1e4():
    """``W(σ = 0.01) / W(σ = 1) = 1/0.01² = 1e4`` entry by entry, for the per-state and map Gramians.

    Both evaluations share the Jacobian, so only the rounding of one multiplication by the
    weight separates the ratio from 1e4 (rtol 1e-12); a ``1/σ`` weight gives 100.
    """
    states = _states()
    w1 = local_gramians(LINE, states, EPS, noise_std=1.0, sign_sensor=False)
    w2 = local_gramians(LINE, states, EPS, noise_std=0.01, sign_sensor=False)
    np.testing.assert_allclose(w2 / w1, 1e4, rtol=1e-12)
    m1 = map_gramians(LINE, Y_L, Z_L, GAMMA_L, EPS, noise_std=1.0, sign_sensor=False)
    m2 = map_gramians(LINE, Y_L, Z_L, GAMMA_L, EPS, noise_std=0.01, sign_sensor=False)
    np.testing.assert_allclose(m2 / m1, 1e4, rtol=1e-12)
    # ξ = 1/λ_min scales as σ²: 1e-4 (the closed-form eigenvalues are homogeneous up to rounding)
    x1 = observability_map(LINE, y_l=Y_L, z_l=Z_L, gamma_l=GAMMA_L, eps=EPS, noise_std=1.0, sign_sensor=False)
    x2 = observability_map(LINE, y_l=Y_L, z_l=Z_L, gamma_l=GAMMA_L, eps=EPS, noise_std=0.01, sign_sensor=False)
    np.testing.assert_allclose(x2.unobservability_index.values / x1.unobservability_index.values, 1e-4, rtol=XI_RTOL)


@pytest.mark.parametrize("sigma", [0.01, 0.3, SIGMA_VECTOR], ids=["sigma=0.01", "sigma=0.3", "per-sensor"])
def test_map_paths_weight_by_inverse_variance(sigma):
    """The tabulated map, its loop baseline and the ξ they report agree with ``Jᵀ Σ⁻¹ J`` formed here.

    ``map_gramians`` (what ``observability_map`` and the guidance cost map use) to GRAM_RTOL;
    ξ = 1/λ_min of the hand Gramian (numpy ``eigvalsh``) against ``observability_map`` and
    ``observability_map_loop`` to XI_RTOL (rounding amplified by the condition number).
    """
    w = map_gramians(LINE, Y_L, Z_L, GAMMA_L, EPS, noise_std=sigma, sign_sensor=False)
    fast = observability_map(LINE, y_l=Y_L, z_l=Z_L, gamma_l=GAMMA_L, eps=EPS, noise_std=sigma, sign_sensor=False)
    loop = observability_map_loop(LINE, y_l=Y_L, z_l=Z_L, gamma_l=GAMMA_L, eps=EPS, noise_std=sigma,
                                  sign_sensor=False)
    states = _states()
    for idx in np.ndindex(states.shape[:-1]):
        hand = _hand_gramian(states[idx], sigma)
        _assert_gram_close(w[idx], hand)
        xi = 1.0 / np.linalg.eigvalsh(hand)[0]
        assert fast.unobservability_index.values[idx] == pytest.approx(xi, rel=XI_RTOL)
        assert loop.unobservability_index.values[idx] == pytest.approx(xi, rel=XI_RTOL)


@pytest.mark.parametrize("sigma", [0.01, 0.3])
def test_casadi_gramian_weights_by_inverse_variance(sigma):
    """The CasADi Gramian (the NLP's ξ) equals ``Jᵀ J / σ²`` formed here, and its log ξ = −log λ_min.

    Same perturbations (ε_y, ε_z) and an exact Γ_L column on both sides: GRAM_RTOL for W; log ξ
    to an absolute 1e-7 (XI_RTOL as a relative error of ξ).
    """
    f = casadi_observability_function(LINE, tuple(EPS[:2]), noise_std=sigma)
    for y, z in [(Y_L[0], Z_L[0]), (Y_L[1], Z_L[1])]:
        out = f([y, z], GAMMA_L)
        hand = _hand_gramian(np.array([y, z, GAMMA_L]), sigma)
        _assert_gram_close(np.array(out[1]), hand)
        assert float(out[0]) == pytest.approx(-math.log(np.linalg.eigvalsh(hand)[0]), abs=XI_RTOL)


@pytest.mark.parametrize("sigma_p, sigma_zeta", [(0.01, 0.3), (0.3, 0.01)])
def test_sign_output_weight_is_its_own_inverse_variance(sigma_p, sigma_zeta):
    """On ``z_L = 0`` the sign output alone observes ``z_L``: ``W_zz = 1/(ε_z σ_ζ)²`` exactly.

    ΔC_p is even in ``z_L``, so its ``z_L`` column vanishes there and the sign row
    ``(sgn(ε_z) − sgn(−ε_z))/(2ε_z) = 1/ε_z`` is the only contribution; the other entries are the
    ΔC_p Gramian at ``σ_p`` (checked against the hand-built one). A weight ``1/σ_ζ``, or σ_p used
    for the sign output, fails by factors of 30 or more. Rounding only: rtol 1e-12 for ``W_zz``.
    """
    omega = np.array([0.37, 0.0, GAMMA_L])
    expected_zz = 1.0 / (EPS[1] * sigma_zeta) ** 2
    w = local_gramians(LINE, omega, EPS, noise_std=sigma_p, sign_noise_std=sigma_zeta, sign_sensor=True)
    m = map_gramians(LINE, np.array([0.37]), np.array([0.0]), GAMMA_L, EPS, noise_std=sigma_p,
                     sign_noise_std=sigma_zeta, sign_sensor=True)[0, 0]
    hand = _hand_gramian(omega, sigma_p)
    assert abs(hand[1, 1]) <= 1e-12 * np.abs(hand).max()  # the premise: ΔC_p says nothing about z_L here
    for g in (w, m):
        assert g[1, 1] == pytest.approx(expected_zz, rel=1e-12)
        mask = np.ones((3, 3), dtype=bool)
        mask[1, 1] = False
        np.testing.assert_allclose(g[mask], hand[mask], rtol=0, atol=GRAM_RTOL * np.abs(hand).max())


# ----------------------------------------------------------------------------- 2. unit conversion
#: ΔC_p noise of the loop's readings; the readings are compared to ATOL_READING = 10 σ (fixed
#: seed, so deterministic; a Gaussian beyond 10 σ has probability ~1e-23). A dropped conversion
#: shifts every reading by |u_z| (1 − b/Q∞) · (H 1)_s ≈ 0.2–1.9, eight orders above it.
LOOP_NOISE = 1e-9
ATOL_READING = 10 * LOOP_NOISE
#: Follower commands (V_y, V_z), wingspans/s, on [0, 0.3] and [0.3, 1.0] s; the 5 Hz readings at
#: 0.2 s fly the first, those at 0.4 … 1.0 s the second.
BREAKS = np.array([0.0, 0.3, 1.0])
COMMANDS = np.array([[0.2, 0.5], [-0.1, -0.35]])


def _wake_guidance(span_m, cruise_speed, alpha):
    from trajopt.problems.wake_guidance.problem import (
        CostMapSpec,
        EstimatorSpec,
        SensorSpec,
        WakeGuidance,
    )
    from trajopt.problems.wake_observability.problem import WakeModel

    return WakeGuidance(
        model=WakeModel(alpha=alpha, span_m=span_m, cruise_speed=cruise_speed),
        cost=CostMapSpec(points=20),
        estimator=EstimatorSpec(counts=(20, 20, 5)),
        sensors=SensorSpec(pressure_noise_std=LOOP_NOISE, sign_noise_std=0.0),
    )


@pytest.mark.parametrize("span_m, cruise_speed", [(30.0, 150.0), (60.0, 40.0)], ids=["b/Q=0.2", "b/Q=1.5"])
def test_loop_readings_use_the_physically_converted_climb_rate(monkeypatch, span_m, cruise_speed):
    """The sensing loop's ΔC_p readings are the lifting line at ``V_z/Q∞ = u_z b/Q∞``.

    The loop is built the way the closed-loop study builds it (``WakeGuidance.closed_loop``,
    which passes ``WakeModel.velocity_scale``), with ``b/Q∞`` = 0.2 and 1.5 so that the
    conversion cannot cancel. The readings it takes (recorded by wrapping
    ``simulate_measurements`` around the real one) are compared with

    * ``line.pressure_coefficients`` evaluated directly at the climb rate converted here from
      physical units: ``u_z`` [wingspans/s] × ``span_m`` [m] = ``V_z`` [m/s], divided by
      ``Q∞`` [m/s], at the true state integrated here from the commands (6.9) in wingspans;
    * the same wing flying level at the effective angle of attack ``sin α' = sin α − V_z/Q∞``
      (a climbing wing meets the air from above), a second route through (6.5);

    to ATOL_READING (10 noise σ). The ``V_z`` the loop hands its filter (the offset ``c₀(V_z)``
    of the likelihood (6.11)) must be the same fraction of the cruise speed (rtol 1e-12,
    rounding of one product).
    """
    from trajopt.wake import tracking

    alpha = 0.05
    problem = _wake_guidance(span_m, cruise_speed, alpha)
    readings, filter_vz = [], []
    real_measure, real_step = tracking.simulate_measurements, tracking.wake_filter_step

    def measure(line, omega, rng, **kw):
        out = real_measure(line, omega, rng, **kw)
        readings.append((np.array(omega, dtype=float), out[0].copy()))
        return out

    def step(*args, **kw):
        filter_vz.append(kw["v_z"])
        return real_step(*args, **kw)

    monkeypatch.setattr(tracking, "simulate_measurements", measure)
    monkeypatch.setattr(tracking, "wake_filter_step", step)
    loop = problem.closed_loop()
    loop.fly(BREAKS, COMMANDS)

    start = np.append(np.asarray(problem.guidance.start, dtype=float), problem.truth.gamma_l)
    times = np.arange(6) * 0.2  # 5 Hz: the initial reading and one per instant up to 1.0 s
    assert len(readings) == len(filter_vz) == times.size
    line = problem.model.line()
    for k, t in enumerate(times):
        piece = 0 if t <= BREAKS[1] + 1e-12 else 1
        u_z = 0.0 if k == 0 else COMMANDS[piece, 1]  # the first reading is taken before any command
        flown = np.clip(t - BREAKS[:-1], 0.0, np.diff(BREAKS))
        truth = start - np.append(flown @ COMMANDS, 0.0)  # (6.9): the leader moves opposite to u
        omega, dcp = readings[k]
        np.testing.assert_allclose(omega, truth, rtol=0, atol=1e-12)

        v_z_fraction = (u_z * span_m) / cruise_speed  # [m/s] / [m/s]
        direct = line.pressure_coefficients(truth, v_z=v_z_fraction)
        np.testing.assert_allclose(dcp, direct, rtol=0, atol=ATOL_READING, err_msg=f"reading {k} at t = {t:g} s")

        level = LiftingLine(aspect_ratio=line.aspect_ratio, n_vortices=line.n_vortices,
                            alpha=math.asin(math.sin(alpha) - v_z_fraction), wake=line.wake)
        np.testing.assert_allclose(dcp, level.pressure_coefficients(truth), rtol=0, atol=ATOL_READING,
                                   err_msg=f"reading {k}: effective angle of attack")

        assert filter_vz[k] == pytest.approx(v_z_fraction, rel=1e-12, abs=1e-15)
    # the discrimination: the unconverted command would move the climbing readings by far more
    # than the tolerance (|u_z| |1 - b/Q∞| (H 1)_s with (H 1)_s ≈ 1.5–1.9)
    wrong = line.pressure_coefficients(readings[1][0], v_z=COMMANDS[0, 1])
    assert np.abs(wrong - readings[1][1]).min() > 1e6 * ATOL_READING


def test_wake_model_velocity_scale_is_span_over_cruise_speed():
    """``velocity_scale`` is ``b/Q∞`` in seconds: 30 m / 150 m/s = 0.2 s (not its inverse, not 1).

    Dimensional check: a command of 1 wingspan/s is ``b`` m/s = ``b/Q∞`` of the cruise speed.
    """
    from trajopt.problems.wake_observability.problem import WakeModel

    assert WakeModel(span_m=30.0, cruise_speed=150.0).velocity_scale == pytest.approx(0.2, rel=1e-15)
    assert WakeModel(span_m=60.0, cruise_speed=40.0).velocity_scale == pytest.approx(1.5, rel=1e-15)
