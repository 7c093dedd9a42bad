"""Reproduction tests of the shear-flow study (Chapter 4, Figs 4.3–4.6) and its bad-input paths.

Expected numbers are in ``EXPECTED`` with their tolerances; each cites the figure.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from trajopt.problems import load_problem
from trajopt.app.cli import main
from trajopt.app.run import run_study
from trajopt.errors import ProblemValueError

EXPECTED = {
    # Fig 4.3(a): (γ0, s0) = (7π/4, 30 m/s) is feasible, (π, 30) is not; the feasible fraction of
    # the (γ0, s0) map is computed independently in the test, in closed form (_theorem5_fraction:
    # 1179 of 3723 cells); tolerance 0.1 % of the map (3 cells), for cells on the boundary
    "fig43_fraction_tol": 1e-3,
    # Fig 4.4: speeds reach s0 = 1.4 v0 = 35.98 m/s (tolerance 0.05 m/s), courses π/4 (0.01 rad),
    # altitudes those of Theorem 5 for each v0 (2 %), spread by more than 10 m
    "fig44_speed_tol": 0.05,
    "fig44_altitude_spread_min": 10.0,
    # Figs 4.5/4.6: speed consensus of the Aerosonde-like vehicles within 1 m/s, climb-rate error
    # after settling within z2_max/K_λ = 2/1.5 m/s, estimates of W_ref, r_max, h0, μ within 10 %
    # (h0 and μ are not: see test_fig46_h0_and_mu_estimates_fail_the_design_verdict)
    "fig45_speed_tol": 1.0,
    # Figs 4.5/4.6 and Theorem 7: sorted phase gaps within 0.1 rad of 2π/n after the 3 h
    "splay_phase_tol": 0.1,
    "fig46_estimate_rtol": 0.1,
}


def _theorem5_fraction(p) -> float:
    """Theorem 5 written from (4.4) and (4.16): a straight line (γ0, s0) in the uniform sheared flow
    ``f = w(z) u`` (``u = ψ e^{i·heading}``, w the log profile, increasing in z) is feasible iff at
    some altitude of the map's band with a moderate flow ``0 < w |u| < v0`` the vehicle's airspeed
    closes the triangle, ``|s0 e^{iγ0} − w u| = v0``. On that interval of w the distance is convex
    in w, so by continuity it takes v0 iff its least value (at the projection of s0 e^{iγ0} on the
    line w u, clipped to the interval) is at most v0 and its largest (at an end) at least v0."""
    fl, m = p.flow, p.map
    lo, hi = p.map_band()
    w_lo, w_hi = (fl.w_ref * np.log(z / fl.h0) / np.log(fl.h_ref / fl.h0) for z in (lo, hi))
    u = fl.psi * np.exp(1j * fl.heading)
    lower, upper = max(w_lo, 0.0), min(w_hi, m.v0 / abs(u))
    g = np.linspace(m.gamma0.start, m.gamma0.stop, m.gamma0.num)
    s0 = np.linspace(m.s0.start, m.s0.stop, m.s0.num)
    a = s0[None, :] * np.exp(1j * g)[:, None]
    nearest = np.clip((a * np.conj(u)).real / abs(u) ** 2, lower, upper)
    least = np.abs(a - nearest * u)
    largest = np.maximum(np.abs(a - lower * u), np.abs(a - upper * u))
    return float(((upper > lower) & (least <= m.v0) & (largest >= m.v0)).mean())


def _circle_map_brute_force(p, xs, ys, samples: int = 90) -> np.ndarray:
    """Fig 4.3(c) written from (3.34), (4.4) and (4.16): the flow at r and altitude z is
    ``w(z) · g(r)`` with g the unit-peak Rankine vortex (3.34) (tangential, counter-clockwise,
    |g| = |r|/r_max inside, (|r|/r_max)^−μ outside) and w the log profile (4.4), increasing in z.
    A circle of radius |ω0|⁻¹ about c, flown counter-clockwise at speed s0, is feasible iff at
    each of ``samples`` points the triangle ``|s0 e − w g| = v0`` closes for some w of the band's
    moderate flows, ``w(z_lo) <= w <= w(z_hi)``, ``0 < w |g| < v0``. On that interval
    ``w ↦ |s0 e − w g|`` is convex, so by continuity it takes v0 iff its least value (at the
    projection of s0 e on the line w g, clipped to the interval) is at most v0 and its largest
    (at an end of the interval) at least v0."""
    fl, m = p.flow, p.map
    lo, hi = p.map_band()
    w_lo, w_hi = (fl.w_ref * np.log(z / fl.h0) / np.log(fl.h_ref / fl.h0) for z in (lo, hi))
    ang = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)
    cx, cy = np.meshgrid(xs, ys)  # (ny, nx), the library's layout
    pts = (cx + 1j * cy)[..., None] + p.control.radius * np.exp(1j * ang)  # (ny, nx, samples)
    rho = np.abs(pts) / fl.r_max
    g = 1j * pts / np.abs(pts) * np.where(rho <= 1.0, rho, rho ** -fl.mu)
    a = m.circle_speed * 1j * np.exp(1j * ang)  # s0 e, the inertial velocity along the tangent
    lower = max(w_lo, 0.0)
    upper = np.minimum(w_hi, m.v0 / np.abs(g))  # below v0/|g|: a moderate flow (the end itself excluded)
    nearest = np.clip((a * np.conj(g)).real / np.abs(g) ** 2, lower, upper)
    least = np.abs(a - nearest * g)
    largest = np.maximum(np.abs(a - lower * g), np.abs(a - upper * g))
    ok_points = (upper > lower) & (least <= m.v0) & (largest >= m.v0)
    return ok_points.all(axis=-1)


def test_fig43c_circle_map_against_brute_force():
    """The whole Fig 4.3(c) map, not one cell: trajopt's circle feasibility against the brute force
    above on every centre of the shipped grid; they may differ only on centres whose circle grazes
    the boundary (at most 0.5 % of the map; none differs on the shipped grid), and both contain the
    file's circle about c0."""
    p = load_problem("problems/shear_feasibility.toml")
    xs, ys, ok = p.circle_map()
    mine = _circle_map_brute_force(p, xs, ys)
    assert 0.02 < mine.mean() < 0.5  # feasible centres exist (measured 89 of 1681) among many infeasible ones
    assert np.mean(mine != ok) <= 0.005, (mine.mean(), ok.mean())  # measured: no centre differs
    ic, jc = int(np.argmin(np.abs(xs - p.control.center_x))), int(np.argmin(np.abs(ys - p.control.center_y)))
    assert mine[jc, ic] and ok[jc, ic]


def test_fig43_feasibility_map(tmp_path):
    assert main(["run", "problems/shear_feasibility.toml", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "result.json").read_text())
    frac = _theorem5_fraction(load_problem("problems/shear_feasibility.toml"))
    assert 0.2 < frac < 0.5  # "white areas" and "gray areas" both large in Fig 4.3(a)
    assert doc["validation"]["feasible_fraction"] == pytest.approx(frac, abs=EXPECTED["fig43_fraction_tol"])
    assert (tmp_path / "map.nc").exists()
    checks = {c["name"]: c for c in doc["validation"]["checks"]}
    assert checks["reached_feasible"]["passed"] and checks["not_reached_infeasible"]["passed"]
    assert checks["circle_about_c0_feasible"]["passed"]


def test_fig44_parallel_speed_regulation(tmp_path):
    assert main(["run", "problems/speed_regulation_parallel.toml", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "result.json").read_text())
    assert doc["final_speed_consensus_error"] <= EXPECTED["fig44_speed_tol"]
    assert np.ptp(doc["final_altitudes"]) > EXPECTED["fig44_altitude_spread_min"]
    assert doc["truth"]["W_ref"] == 25.7 and "final_estimate" in doc
    assert doc["validation"]["passed"]


def test_validation_fails_on_a_broken_run():
    """A run too short to settle fails its verdict (exit 3 through the CLI)."""
    problem = load_problem("speed_regulation_parallel", ["simulation.t_final=60"])
    result = run_study(problem)
    assert not result.validation.passed
    assert "speed_consensus" in [c.name for c in result.validation.verdict.failed]


@pytest.mark.parametrize("override,field", [
    ("start.altitude=12.0", "start.altitude"),
    ("start.altitude=5.0", "start.altitude"),
    ("vehicles.climb_rate_max=0", "vehicles.climb_rate_max"),
    ("vehicles.climb_rate_max=-1", "vehicles.climb_rate_max"),
    ("control.speed=60.0", "control.speed"),
    ("control.course=3.5", "control.speed"),
])
def test_bad_input_one_line_naming_the_field(override, field, capsys):
    assert main(["run", "problems/speed_regulation_parallel.toml", "--set", override]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0]
    if field == "control.speed":
        assert "Theorem 5" in err[0]


def test_infeasible_circle_speed_is_rejected():
    with pytest.raises(ProblemValueError, match="Theorem 5"):
        load_problem("splay_aerosonde", ["control.speed=80.0"])


@pytest.fixture(scope="module")
def fig45():
    return run_study(load_problem("splay_aerosonde"))


@pytest.fixture(scope="module")
def fig46():
    return run_study(load_problem("splay_estimated_flow"))


@pytest.mark.slow
def test_fig45_speed_consensus_on_the_aerosonde_model(fig45):
    """Fig 4.5 (slow): the horizontal speeds agree within 1 m/s on the model (4.1)."""
    assert fig45.extra["final_speed_consensus_error"] <= EXPECTED["fig45_speed_tol"]
    assert "final_phase_spacing_error" in fig45.extra


@pytest.mark.slow
def test_fig45_splay_spacing_and_full_verdict(fig45):
    """Fig 4.5 (slow): phase gaps within 0.1 rad of 2π/n (measured 0.012), centres within 1 km
    of c0 (measured 0.30 km), climb-rate error within z2_max/K_λ with Proposition 2's premise held."""
    assert fig45.extra["final_phase_spacing_error"] <= EXPECTED["splay_phase_tol"]
    assert fig45.validation.summary["prop2_premise_holds"]
    assert fig45.validation.passed


@pytest.mark.slow
def test_fig46_estimated_flow(fig46):
    """Fig 4.6 (slow): W_ref and r_max within 10 %; every truth in its 95 % interval."""
    checks = {c.name: c for c in fig46.validation.verdict.checks}
    assert checks["estimate"].value <= EXPECTED["fig46_estimate_rtol"]
    assert all(checks[f"{k}_credible"].passed for k in ("W_ref", "h0", "r_max", "mu"))
    assert set(fig46.extra["final_estimate"]) == {"W_ref", "h0", "r_max", "mu"}


@pytest.mark.slow
def test_fig46_splay_spacing_reached(fig46):
    """Fig 4.6 (slow): the splay spacing is reached on the estimated flow (measured 0.025 rad),
    and the record's splay claim holds."""
    assert fig46.extra["final_phase_spacing_error"] <= EXPECTED["splay_phase_tol"]
    checks = {c.name: c for c in fig46.validation.verdict.checks}
    assert all(checks[k].passed for k in ("speed_consensus", "phase_spacing", "centres", "climb_rate_bound"))
    splay = [c for c in fig46.validation.reproduction if "splay" in c.claim]
    assert len(splay) == 1 and splay[0].holds and splay[0].figure == "4.6"


@pytest.mark.slow
def test_fig46_h0_and_mu_estimates_fail_the_design_verdict(fig46):
    """Fig 4.6 (slow), a finding: the formation is reached, but on an estimate that has not
    converged to the truth in h0 and μ. The MAP h0 is 7.83 against 12 (34.7 % off) and μ 0.467
    against 0.6 (22.2 % off), both beyond the file's 10 % (``validation.h0_rtol``, ``mu_rtol``);
    their 95 % intervals (5.96, 22.0) m and (0.39, 0.93) hold the truth only by being wide. The
    shipped file's design verdict fails (exit 3) on exactly these two checks, and the record's
    "estimates converge to the truth" claims for h0 and μ do not hold."""
    checks = {c.name: c for c in fig46.validation.verdict.checks}
    assert {c.name for c in fig46.validation.verdict.failed} == {"h0_estimate", "mu_estimate"}
    assert checks["h0_estimate"].value == pytest.approx(abs(7.8333 - 12.0) / 12.0, abs=1e-3)
    assert checks["mu_estimate"].value == pytest.approx(abs(0.46667 - 0.6) / 0.6, abs=1e-3)
    assert checks["h0_estimate"].tolerance == 0.1 and checks["mu_estimate"].tolerance == 0.1
    assert not fig46.validation.passed
    held = {c.claim.split()[3]: c.holds for c in fig46.validation.reproduction if "estimate of" in c.claim}
    assert held == {"W_ref": True, "r_max": True, "h0": False, "mu": False}


def _with_estimates(result, **final):
    """``result`` with the final MAP estimate of each named parameter replaced."""
    import dataclasses

    tr = result.details
    est = {k: np.array(v, dtype=float) for k, v in tr.estimates.items()}
    for k, v in final.items():
        est[k][-1] = v
    return dataclasses.replace(result, details=dataclasses.replace(tr, estimates=est))


@pytest.mark.slow
def test_fig46_estimate_checks_pass_on_the_truth_and_fail_on_a_wrong_estimate(fig46):
    """The h0 and μ checks pass when the final estimate is the truth and fail on a wrong one
    (h0 = 20 against 12, μ = 0.9 against 0.6: inside the prior and inside the wide credible
    intervals, which therefore cannot tell them apart)."""
    from trajopt.problems.shear.validate import validate

    right = validate(_with_estimates(fig46, h0=12.0, mu=0.6))
    assert right.passed, right.verdict.reasons()
    wrong = validate(_with_estimates(fig46, h0=20.0, mu=0.9))
    assert {c.name for c in wrong.verdict.failed} == {"h0_estimate", "mu_estimate"}
    assert all(c.passed for c in wrong.verdict.checks if c.name.endswith("_credible"))


def test_fig45_with_the_reference_gain_in_si_units_fails_its_verdict():
    """K_γ = 1e-4 s/m² (K̂_γ = 86): the spacing is not reached in the 3 h (exit 3), see the file."""
    result = run_study(load_problem("splay_aerosonde", ["control.course_gain=1e-4"]))
    failed = [c.name for c in result.validation.verdict.failed]
    assert "phase_spacing" in failed
    assert result.extra["final_phase_spacing_error"] > 3 * EXPECTED["splay_phase_tol"]
    # and Proposition 2's premise |ż2^d| <= z2_max fails: z2^d jumps between its clips (measured 4 m/s²)
    assert not result.validation.summary["prop2_premise_holds"]
