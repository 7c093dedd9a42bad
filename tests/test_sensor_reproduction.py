"""Reproductions of Chapter 7 (targets.md rows 7.1–7.8): single-sensor metrics, the nine-sensor
heuristic, the random-configuration Monte Carlo, and the flow/pressure likelihoods.

Expected numbers come from targets.md (never from this code's output) and sit in one dict per
figure with their tolerances.
"""

import dataclasses

import numpy as np
import pytest

from trajopt.problems import load_problem
from trajopt.problems.sensor.problem import PROTOTYPE_FLOW_DEG, PROTOTYPE_PRESSURE_DEG, FoilSpec
from trajopt.problems.sensor.analysis import crossover_speed, envelope_optima, modality_map, montecarlo, one_shot_posteriors
from trajopt.solvers import solve

# targets.md, Chapter 7
FIG_7_3_7_4 = {
    "U_range": (0.01, 0.6),          # m/s, the stated envelope
    "alpha_range_deg": (-15.0, 15.0),
    "nose_deg": 180.0,
    "nose_tolerance_deg": 5.0,       # "within ±5° of the nose"
    "max_speed_tolerance_deg": 0.5,  # W(1,1) "largest at the point of maximum flow speed": one 0.5° candidate step
}
FIG_7_5 = {"xi0_cm": (-0.75, -1.5, -2.25), "R_cm": 4.35, "n_sensors": 9, "alpha_step_deg": 15.0 / 9}
FIG_7_6 = {
    "n_random": 10_000,
    "heuristic_beats_at_least": 0.999,   # text: 99.97 %; the issue: ≥ 99.9 %
    "optimised_beats": 1.0,              # the optimised designs beat every random configuration
}
FIG_7_7 = {"truth": (0.3, 10.0), "n_flow": 8, "n_differences": 6, "sigma_flow": 0.01, "sigma_pressure_kPa": 0.2}
FIG_7_8 = {
    "crossover_U": 0.3,            # redundant below U ≈ 0.3 m/s, complementary above
    "crossover_tolerance": 0.1,    # m/s
    "threshold_nats": 0.5,         # "redundant" = α-averaged symmetrised KL below 0.5 nat (a stated convention)
}


@pytest.fixture(scope="module")
def single():
    return load_problem("single_sensor_metrics")


def test_fig_7_3_metric_curves_at_the_operating_point(single):
    r = solve(single, "grid")
    ds = r.map
    dim = "flow_sensors_polar_angle_deg"
    ang = ds[dim].values
    tol = FIG_7_3_7_4["nose_tolerance_deg"]
    for m, best in (("diag_1", "max"), ("unobservability_index", "min"), ("trace", "max"), ("log_det", "max"),
                    ("trace_inverse", "min")):
        v = ds[m].values
        a = ang[np.argmax(v) if best == "max" else np.argmin(v)]
        assert abs(a - FIG_7_3_7_4["nose_deg"]) <= tol, m
    speed_best = single.max_speed_angle(single.operating_point.alpha_deg)
    assert abs(ang[np.argmax(ds["diag_0"].values)] - speed_best) <= FIG_7_3_7_4["max_speed_tolerance_deg"]


def test_fig_7_4_optimal_angles_over_the_envelope(single):
    env = envelope_optima(single, U_values=np.linspace(*FIG_7_3_7_4["U_range"], 4),
                          alpha_deg_values=np.arange(-15.0, 15.01, 2.5))
    m = env["metrics"]
    assert m["diag_0"]["max_deviation_deg"] <= FIG_7_3_7_4["max_speed_tolerance_deg"]
    for name in ("diag_1", "unobservability_index", "trace", "log_det", "trace_inverse"):
        assert m[name]["max_deviation_deg"] <= FIG_7_3_7_4["nose_tolerance_deg"], name
    # Fig 7.4(b): the speed-optimal angle follows the maximum-speed point, moving with α and not with U
    best = np.asarray(m["diag_0"]["best_deg"])
    pos = np.asarray(env["alpha_deg"]) > 0
    np.testing.assert_allclose(best[:, pos], np.broadcast_to(best[0, pos], best[:, pos].shape))
    upper = best[0][pos]
    assert np.all(np.diff(upper) >= 0) and upper[-1] > upper[0]


@pytest.mark.parametrize("xi0", FIG_7_5["xi0_cm"])
def test_fig_7_5_heuristic_configurations(xi0):
    p = load_problem("sensor_config_montecarlo")
    p = dataclasses.replace(p, foil=FoilSpec(R=FIG_7_5["R_cm"], xi0=xi0))
    h = np.array(p.heuristic_configuration())
    assert h.size == FIG_7_5["n_sensors"] and h[0] == 180.0
    np.testing.assert_allclose(h[1::2] + h[2::2], 360.0)
    for k, phi in enumerate(h[1::2], start=1):
        a = k * FIG_7_5["alpha_step_deg"]
        flow = p.flow_model(alpha_deg=a)
        foil = p.build_foil()
        lattice = np.arange(1.0, 179.9, 0.1)
        speed = np.abs(flow.velocity(foil.offset_point(lattice, 1.0)))
        assert abs(phi - lattice[np.argmax(speed)]) <= 0.1
    assert np.all(np.diff(h[1::2]) > 0)  # larger α pushes the upper maximum toward the nose


@pytest.fixture(scope="module")
def montecarlo_study():
    p = load_problem("sensor_config_montecarlo")
    assert p.validation.n_random == FIG_7_6["n_random"]
    d_opt = solve(p, "convex")
    a_opt = solve(dataclasses.replace(p, objective=dataclasses.replace(p.objective, metric="trace_inverse")), "convex")
    return p, d_opt, a_opt


def test_fig_7_6_heuristic_and_optimised_beat_random_configurations(montecarlo_study):
    p, d_opt, a_opt = montecarlo_study
    mc = montecarlo(p, d_opt.x["flow_sensors_deg"])
    assert mc["n_random"] == FIG_7_6["n_random"]
    assert mc["heuristic_beats"] >= FIG_7_6["heuristic_beats_at_least"]
    assert mc["design_beats"] >= FIG_7_6["optimised_beats"]
    kl_a = float(p.one_shot_kl([a_opt.x["flow_sensors_deg"]])[0])
    assert np.mean(mc["kl_random"] > kl_a) >= FIG_7_6["optimised_beats"]
    # the D-optimal design comes with a certificate
    assert 0.0 <= d_opt.stats["certified_gap"] < 0.05 and d_opt.stats["bound"] >= d_opt.objective


def test_fig_7_7_fused_posterior_is_tighter_than_either():
    p = load_problem("prototype_slots")
    assert (p.operating_point.U, p.operating_point.alpha_deg) == FIG_7_7["truth"]
    assert p.flow_sensors.sigma == FIG_7_7["sigma_flow"] and p.pressure_sensors.sigma == FIG_7_7["sigma_pressure_kPa"]
    x = {"flow_sensors_deg": PROTOTYPE_FLOW_DEG, "pressure_sensors_deg": PROTOTYPE_PRESSURE_DEG}
    assert len(PROTOTYPE_FLOW_DEG) == FIG_7_7["n_flow"]
    s = one_shot_posteriors(p, x)
    f, q, fu = s["flow"], s["pressure"], s["fused"]
    assert fu["entropy"] < min(f["entropy"], q["entropy"])
    assert fu["kl_from_delta"] < min(f["kl_from_delta"], q["kl_from_delta"])
    assert fu["std_U"] < min(f["std_U"], q["std_U"]) and fu["std_alpha_deg"] < min(f["std_alpha_deg"], q["std_alpha_deg"])
    assert (fu["mode_U"], fu["mode_alpha_deg"]) == pytest.approx(FIG_7_7["truth"])


def test_fig_7_8_modalities_redundant_at_low_speed_complementary_above():
    p = load_problem("prototype_slots")
    km = modality_map(p, PROTOTYPE_FLOW_DEG, PROTOTYPE_PRESSURE_DEG,
                      U_values=np.round(np.arange(0.05, 0.601, 0.05), 2), alpha_deg_values=(-15.0, -7.5, 0.0, 7.5, 15.0))
    u_c = crossover_speed(km, FIG_7_8["threshold_nats"])
    assert u_c is not None and abs(u_c - FIG_7_8["crossover_U"]) <= FIG_7_8["crossover_tolerance"]
    mean = np.asarray(km["kl_sym"]).mean(axis=1)
    u = np.asarray(km["U"])
    assert np.all(mean[u <= 0.2] < FIG_7_8["threshold_nats"]) and np.all(mean[u >= 0.4] > FIG_7_8["threshold_nats"])
    assert mean[u >= 0.4].min() > 2 * mean[u <= 0.2].max()


@pytest.mark.parametrize("name", ["single_sensor_metrics", "sensor_config_montecarlo", "prototype_slots"])
def test_problem_files_end_to_end(tmp_path, name):
    import json

    from trajopt.app.cli import main

    out = tmp_path / name
    code = main(["run", f"problems/{name}.toml", "--out", str(out)])
    doc = json.loads((out / "result.json").read_text())
    v = doc["validation"]
    assert code == 0 and doc["status"] in ("optimal", "feasible"), [c for c in v["checks"] if not c["passed"]]
    if name == "prototype_slots":
        # the robust D-optimal design wins both closed loops against the prototype (docs/studies/sensor_placement.md):
        # settling and estimate error strictly better in rheotaxis and in station-holding
        assert doc["status"] == "optimal"  # the MILP certifies its design
        for scenario in ("rheotaxis", "station_holding_high_re"):
            cmp = v["closed_loop"][scenario]["comparison"]
            for figure in ("settling_time", "estimate_error"):
                assert cmp[figure]["design"] < cmp[figure]["prototype"], (scenario, figure, cmp[figure])
    assert "certified_gap" in doc["stats"]
    assert v["objective_relative_difference"] < 1e-9
    if name == "prototype_slots":
        # Fig 7.9: α → 0 from 10° (it ends within 1°) and stays within the bound ζ/K_α
        assert abs(v["rheotaxis"]["final_alpha_deg"]) < 1.0
        assert v["rheotaxis"]["within_bound"]
        assert abs(v["modalities"]["prototype"]["crossover_U_0.5nat"] - FIG_7_8["crossover_U"]) <= FIG_7_8["crossover_tolerance"]
    if name == "sensor_config_montecarlo":
        assert v["montecarlo"]["heuristic_beats"] >= FIG_7_6["heuristic_beats_at_least"]
        assert v["montecarlo"]["design_beats"] >= FIG_7_6["optimised_beats"]
    if name == "single_sensor_metrics":
        assert v["envelope"]["diag_0"]["max_deviation_deg"] <= FIG_7_3_7_4["max_speed_tolerance_deg"]
        for m in ("diag_1", "unobservability_index", "trace", "log_det", "trace_inverse"):
            assert v["envelope"][m]["max_deviation_deg"] <= FIG_7_3_7_4["nose_tolerance_deg"]


def test_the_e_optimal_slot_design_depends_on_units_and_loses_rheotaxis():
    """Why prototype_slots is D-optimal: the E-optimal design changes with the parameterisation
    (ln U or U) and loses the rheotaxis loop to the prototype; the D-optimal one is the same in both."""
    from trajopt.problems.sensor.validate import validate
    from trajopt.solvers import solve

    def design(metric, par):
        p = load_problem("prototype_slots", [f'objective.metric="{metric}"', f'objective.parameterisation="{par}"'])
        return solve(p, "milp")

    assert design("log_det", "log_speed").x == design("log_det", "raw").x
    e = design("sigma_min", "log_speed")
    assert e.x != design("sigma_min", "raw").x
    failed = {c.name for c in validate(e).verdict.checks if not c.passed}
    assert failed and all(n.startswith("closed_loop_rheotaxis_") for n in failed)
