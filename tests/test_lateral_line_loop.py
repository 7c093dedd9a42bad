"""The lateral-line closed loops (§7.4, Figs 7.9–7.10): library pieces, convergence from seeded
starts with model error, and the verdict failing on broken runs.

The default runs use 30 s per run (20 time constants of the K = 1 loops after a 10 s transient)
to stay fast; the shipped 60 s files run under ``slow``.
"""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from trajopt.problems import STUDIES, load_problem
from trajopt.problems.lateral_line_loop.validate import validate
from trajopt.solvers import solve
from trajopt.lateral_line.station_holding import discrete_bound, station_holding_velocity, ultimate_bound
from trajopt.errors import ProblemValueError
from trajopt.flows.foil import FoilObstacleFlow, FoilUniformFlow
from trajopt.lateral_line import LateralLine
from trajopt.lateral_line.probe import SensorProbe
from trajopt.vehicles.foil_gantry import FoilGantry, GantryState

SHORT = ["loop.duration=30.0", "validation.transient=10.0"]


# ---------------------------------------------------------------------- library pieces
def test_gantry_kinematics_7_11():
    g = FoilGantry(max_speed=2.0, max_rate=5.0)
    s = g.step(GantryState(1.0, 3.0), 1.5, -10.0, 0.1)
    assert (s.y, s.alpha) == pytest.approx((1.15, 2.5))  # u2 clipped to −5°/s
    with pytest.raises(ProblemValueError, match="dt"):
        g.step(s, 0.0, 0.0, 0.0)
    with pytest.raises(ProblemValueError, match="max_rate"):
        FoilGantry(max_rate=-1.0)


def test_station_holding_law_and_bounds():
    assert station_holding_velocity(2.5, 0.8) == pytest.approx(2.0)
    assert ultimate_bound(3.0, 1.0) == 3.0 and ultimate_bound(3.0, 0.5) == 6.0 and ultimate_bound(3.0, 2.0) == 3.0
    # the discrete bound is attained by the worst constant perturbation
    k, dt, zeta, e = 1.0, 0.1, 0.7, 4.0
    for _ in range(50):
        e = (1 - k * dt) * e + k * dt * zeta
    assert e == pytest.approx(discrete_bound(zeta, k, dt, 4.0, 50))
    with pytest.raises(ProblemValueError, match="dt"):
        discrete_bound(1.0, 20.0, 0.1, 1.0, 3)


@pytest.mark.parametrize("flow, theta", [(FoilUniformFlow(), [0.3, 0.12]), (FoilObstacleFlow(), [0.2, 0.0, -12.0, 1.5, 4.0])])
def test_probe_equals_lateral_line(flow, theta):
    line = LateralLine(flow_angles_deg=(84.9, -105.6, 161.0), pressure_angles_deg=(156.3, -170.7, 170.7))
    np.testing.assert_allclose(SensorProbe(line).measure(flow, np.array(theta)), line.measurements(flow, np.array(theta)),
                               rtol=1e-12, atol=1e-15)


# ---------------------------------------------------------------------- problem files
def test_registered_and_bad_fields_named():
    assert STUDIES["lateral_line_closed_loop"].methods == ("simulate", "grid")
    with pytest.raises(ProblemValueError, match="loop.gain"):
        load_problem("problems/rheotaxis.toml", overrides=["loop.gain=20.0"])
    with pytest.raises(ProblemValueError, match="seeds.q0_range"):
        load_problem("problems/rheotaxis.toml", overrides=["seeds.q0_range=[-30.0, 5.0]"])
    with pytest.raises(ProblemValueError, match="truth.d"):
        load_problem("problems/station_holding_high_re.toml", overrides=["truth.d=12.0"])
    with pytest.raises(ProblemValueError, match="flow.x_obs"):
        load_problem("problems/station_holding_high_re.toml", overrides=["flow.x_obs=-8.0"])


def _model_error(p):
    t = p.truth
    return (t.xi0 != p.foil.xi0) + (t.flow_length != p.sensors.length) + (t.flow_offset_deg != 0.0) + (t.U != p.flow.U)


@pytest.fixture(scope="module")
def rheotaxis_short():
    p = load_problem("problems/rheotaxis.toml", overrides=SHORT)
    return solve(p, "simulate")


@pytest.fixture(scope="module")
def station_short():
    p = load_problem("problems/station_holding_high_re.toml", overrides=SHORT)
    return solve(p, "simulate")


def test_rheotaxis_converges_from_20_seeded_starts_with_model_error(rheotaxis_short):
    r = rheotaxis_short
    p = r.problem
    assert _model_error(p) >= 3 and p.seeds.n >= 20
    traces = r.details["traces"]
    starts = np.array([t.q[0] for t in traces[1:]])
    assert len(traces) == 21 and np.ptp(starts) > 10.0
    v = validate(r)
    assert v.passed, v.verdict.reasons()
    for t in traces:  # the bound computed here from the filter's own error, not a library flag
        w = t.t >= p.validation.transient
        zeta = np.max(np.abs(t.estimate[p.q_axis][w] - t.q[w]))
        # ζ itself is held to the file's zeta_max = 12° (three times the 4° per step by which the
        # process noise of Fig 7.9 blurs α), so a worse filter cannot loosen the bound below
        assert zeta <= p.validation.zeta_max
        assert abs(t.final_q - p.loop.target) <= zeta / p.loop.gain
        assert np.mean(np.abs(t.q[w])) <= 2.0
    for key in ("final_state", "final_estimate", "truth", "settling_time", "steady_state_error"):
        assert key in r.extra


def test_a_filter_with_process_noise_100x_too_large_fails_the_rheotaxis_verdict():
    """Σ_p 100× the file's (a unit slip of the kind (rad/s)² for (deg/s)² would make): the loop
    still settles (steady |α| 0.8°), so a bound built from the run's own ζ would pass it; the
    file's ζ <= 12° does not (measured ζ 13.9°–16.9° against 5.2°–7.5° with the file's Σ_p)."""
    p = load_problem("problems/rheotaxis.toml", overrides=SHORT + ["filter.process_var=[2.5, 5.0]", "seeds.n=3"])
    v = validate(solve(p, "simulate"))
    assert "filter_error" in {c.name for c in v.verdict.failed}
    assert min(v.summary["zeta"]) > p.validation.zeta_max


def test_station_holding_converges_from_20_seeded_starts_with_model_error(station_short):
    """y_obs → 0 from 21 starts with model error (Fig 7.10's first claim). Its second claim, "d
    estimated accurately", does not hold at the figure's settings and the record says so: the
    median posterior std of d stays above half the prior's (the prior box, not the data, sets
    d̂), and the medians d̂ barely move when the true d moves from 5 to 3 cm (measured 4.0–4.75
    and 3.75–4.75 cm; a filter that identified d would move them by about 2 cm)."""
    r = station_short
    p = r.problem
    assert _model_error(p) >= 3 and p.truth.x_obs != p.flow.x_obs
    v = validate(r)
    assert v.passed, v.verdict.reasons()
    assert "auxiliary_estimate" not in {c.name for c in v.verdict.checks}  # d does not steer (7.30)
    y_claim, d_claim = v.reproduction
    assert y_claim.holds and not d_claim.holds
    prior = np.std(p.filter.d.values())
    assert d_claim.measured["prior_std"] == pytest.approx(prior)
    assert d_claim.measured["posterior_std"] > 0.5 * prior
    moved = validate(solve(load_problem("problems/station_holding_high_re.toml",
                                        overrides=SHORT + ["truth.d=3.0", "seeds.n=5"]), "simulate"))
    shift = np.median(v.summary["median_auxiliary_estimate"]) - np.median(moved.summary["median_auxiliary_estimate"])
    assert abs(shift) < 1.0  # the truth moved by 2 cm
    assert not moved.reproduction[1].holds
    for t in r.details["traces"]:
        w = t.t >= p.validation.transient
        zeta = np.max(np.abs(t.estimate["y_obs"][w] - t.q[w]))
        assert abs(t.final_q) <= zeta / p.loop.gain
        assert abs(t.q[0]) > 0 and np.mean(np.abs(t.q[w])) <= p.validation.steady_tol


def test_verdict_fails_on_broken_runs(rheotaxis_short):
    r = rheotaxis_short
    # the foil held 5° off α_des (its estimates unchanged): the steady state and the filter error fail
    shifted = [dataclasses.replace(t, q=t.q + 5.0, final_q=t.final_q + 5.0) for t in r.details["traces"]]
    broken = dataclasses.replace(r, details={**r.details, "traces": shifted})
    v = validate(broken)
    failed = {c.name for c in v.verdict.failed}
    assert {"filter_error", "steady_state_error"} <= failed
    # a filter that lost the speed estimate fails the auxiliary check
    lost = [dataclasses.replace(t, estimate={**t.estimate, "U": t.estimate["U"] * 0 + 0.5}) for t in r.details["traces"]]
    v = validate(dataclasses.replace(r, details={**r.details, "traces": lost}))
    assert "auxiliary_estimate" in {c.name for c in v.verdict.failed}


def test_law_with_the_wrong_sign_fails(monkeypatch):
    import trajopt.problems.lateral_line_loop.scenarios as sc

    monkeypatch.setattr(sc, "rheotaxis_rate", lambda a_hat, a_des, k: -k * (a_des - a_hat))
    p = load_problem("problems/rheotaxis.toml", overrides=["loop.duration=15.0", "validation.transient=5.0", "seeds.n=2"])
    v = validate(solve(p, "simulate"))
    assert not v.passed and "steady_state_error" in {c.name for c in v.verdict.failed}


# ---------------------------------------------------------------------- shipped files end to end
@pytest.mark.slow
@pytest.mark.parametrize("name", ["rheotaxis", "station_holding_high_re"])
def test_problem_files_end_to_end(tmp_path, name):
    out = tmp_path / name
    proc = subprocess.run([sys.executable, "-m", "trajopt.app.cli", "run", f"problems/{name}.toml", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "result.json").read_text())
    for key in ("final_state", "final_estimate", "truth", "settling_time", "steady_state_error"):
        assert key in doc
    assert doc["validation"]["passed"] and len(doc["runs"]) == 21
    assert (out / "marginals.png").exists() and (out / "runs.png").exists()


# ---------------------------------------------------------------------- the fast filter
@pytest.mark.parametrize("boundary", ["clamp", "drop"])
def test_matrix_filter_matches_grid_filter(boundary):
    """One update and one motion step of MatrixGridFilter against GridFilter (same model, same data)."""
    from trajopt.estimation import Grid, GridFilter, PrecomputedGaussian
    from trajopt.estimation.matrix_filter import MatrixGridFilter

    rng = np.random.default_rng(4)
    a0, a1 = np.linspace(0.0, 1.0, 41), np.linspace(-5.0, 5.0, 51)
    pred = rng.normal(size=(3, 41, 51)).cumsum(axis=1).cumsum(axis=2) * 0.05
    sig = np.array([0.4, 0.5, 0.6])
    beta = pred[:, 20, 30] + rng.normal(0, sig)
    grid = Grid({"a": a0, "b": a1})
    g = GridFilter(grid).update(PrecomputedGaussian(pred, sig, points_shape=grid.shape), beta)
    m = MatrixGridFilter((a0, a1), pred, sig, (0.05, 0.6), boundary=boundary)
    m.update(beta)
    np.testing.assert_allclose(m.prob, g.posterior, rtol=1e-9, atol=1e-15)
    g.motion_update({"b": 0.73}, noise_std={"a": 0.05, "b": 0.6}, boundary=boundary, compensate_interpolation=False)
    m.motion(1, 0.73)
    # total variation: the two blur discretisations, and at the edges GridFilter's "clamp" reflects
    # blurred mass while the matrix kernel renormalises its columns (this posterior has mass there)
    assert np.abs(m.prob - g.posterior).sum() < (2e-2 if boundary == "drop" else 6e-2)
    assert m.mode() == pytest.approx(tuple(g.map_estimate().values()), abs=0.21)


def test_fast_rheotaxis_loop_agrees_with_the_grid_filter_loop():
    """run_matrix_loop (the benchmark's path) and the study's GridFilter loop: same statistics."""
    from trajopt.problems.lateral_line_loop.scenarios import fly_one, setup
    from trajopt.lateral_line.estimation_loop import run_matrix_loop
    from trajopt.estimation.matrix_filter import MatrixGridFilter

    p = load_problem("problems/rheotaxis.toml", overrides=["loop.duration=30.0"])
    s = setup(p)
    sig = p.sensors.sigmas()
    errs = {"matrix": [], "grid": []}
    for k in range(4):
        f = MatrixGridFilter(s.grid.axes, s.likelihood.prediction, sig, (s.process_std["U"], s.process_std["alpha_deg"]))
        tm = run_matrix_loop(lambda q: s.probe.measure(s.truth_flow, s.truth_theta(q)), f, axis=1, names=s.grid.names,
                             q0=8.0, law=s.law, sign=1.0, steps=p.loop.steps, dt=p.loop.dt, measurement_std=sig,
                             rng=np.random.default_rng(k))
        tg = fly_one(p, s, 8.0, k)
        for name, t in (("matrix", tm), ("grid", tg)):
            errs[name].append(np.mean(np.abs(t.q[t.t >= 10.0])))
    # the two filters differ by their blur discretisations only (test above) and each seed draws
    # the same measurement noise in both loops, so the runs are paired: each seed's settled mean
    # |α| agrees within 0.05°, a tenth of its size (measured 0.004° at most; the old rel = 0.35
    # on the means allowed 0.16°)
    m, g = np.asarray(errs["matrix"]), np.asarray(errs["grid"])
    assert np.max(np.abs(m - g)) <= 0.05
    assert max(errs["matrix"]) < 2.0


# ---------------------------------------------------------------------- Fig 7.11
def test_vortex_observability_map_fig_7_11():
    p = load_problem("vortex_observability")
    r = solve(p, "grid")
    assert r.map is not None and set(r.map.coords) >= {"x", "y"}
    v = validate(r)
    assert v.passed, v.verdict.reasons()
    assert v.summary["growth"] >= 10.0 and v.summary["front_minus_nose"] > 0.0
    # a map that does not come from the model fails its recomputation
    broken = dataclasses.replace(r, map=r.map.assign(unobservability_index=r.map["unobservability_index"] * 1.01))
    assert "map_recomputed" in {c.name for c in validate(broken).verdict.failed}


def test_vortex_map_method_and_scenario_must_match():
    with pytest.raises(ProblemValueError, match="solver.method"):
        load_problem("vortex_observability", overrides=["solver.method='simulate'"])
    with pytest.raises(ProblemValueError, match="solver.method"):
        load_problem("problems/rheotaxis.toml").decision_grid()


# ---------------------------------------------------------------------- the street in the foil's frame
def test_moving_street_matches_karman_street_and_shifts():
    from trajopt.flows.foil import JoukowskiFoil, KarmanStreet
    from trajopt.flows.moving_street import MovingStreet

    ks = KarmanStreet(foil=JoukowskiFoil(), U=0.2, x_obs=-30.0, y_obs=1.0, d=5.87, x_end=15.0)
    assert ks.shedding_frequency == pytest.approx(0.75, abs=1e-3)  # Fig 7.12: 0.75 Hz at 0.2 m/s
    m = MovingStreet(ks, substep=0.05)
    for _ in range(100):
        m.advance(0.1)
    ref = ks.simulate(10.0, dt=0.05)[-1]
    np.testing.assert_allclose(m.positions, ref.positions, atol=1e-9)
    np.testing.assert_allclose(m.gammas, ref.gammas)
    before = m.positions.copy()
    m.shift(2.0)  # the foil moved +2 cm: everything else moved −2 cm in its frame
    assert m.y_obs == pytest.approx(-1.0)
    np.testing.assert_allclose(m.positions, before - 2.0j)


# ---------------------------------------------------------------------- §7.5.3–7.5.4
def test_zero_difference_angles_fig_7_15():
    from trajopt.flows.foil import JoukowskiFoil
    from trajopt.lateral_line.calibration import affine_fit, zero_difference_angle

    foil = JoukowskiFoil()
    got = [zero_difference_angle(foil, pair) for pair in ((156.3, -156.3), (170.7, -156.3), (156.3, -170.7))]
    assert got == pytest.approx([0.0, 4.95, -4.95], abs=0.3)  # targets.md 7.15
    assert affine_fit([1.0, 2.0, 4.0], [2.5, 4.5, 8.5]) == pytest.approx((2.0, 0.5))


@pytest.fixture(scope="module")
def calibration():
    return solve(load_problem("calibration_bootstrap"), "simulate")


def test_calibration_recovers_the_synthetic_coefficients(calibration):
    r = calibration
    v = validate(r)
    assert v.passed, v.verdict.reasons()
    co = r.extra["coefficients"]
    assert len(co) == 8 and {"a_fit", "b_fit", "a_true", "b_true"} <= set(co[0])
    for f in co:
        assert f["a_fit"] == pytest.approx(f["a_true"], rel=0.05) and abs(f["b_fit"] - f["b_true"]) <= 0.005


def test_calibration_verdict_fails_on_a_wrong_reference(calibration):
    r = calibration
    bad = [dict(f, a_fit=f["a_fit"] * 1.2) for f in r.details["coefficients"]]
    v = validate(dataclasses.replace(r, details={**r.details, "coefficients": bad}))
    assert "gain_fit" in {c.name for c in v.verdict.failed}
