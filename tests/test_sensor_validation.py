"""The sensor-placement validation can fail: it passes on solved shipped problems and names the
failed check on deliberately broken results; the rheotaxis loop obeys (7.28); problem fields
are checked on construction under their file names."""

import dataclasses

import numpy as np
import pytest

from trajopt.problems import load_problem
from trajopt.problems.sensor.figures import figures
from trajopt.problems.sensor.problem import FlowSensors, FoilSpec, Objective, OperatingPoint, PressureSensors, ValidationSpec
from trajopt.problems.sensor.validate import ultimate_bound, validate
from trajopt.solvers import Status, solve
from trajopt.errors import ProblemTypeError, ProblemValueError


@pytest.fixture(scope="module")
def solved():
    """Solved shipped problems that are cheap: the single-sensor map and the prototype slots (greedy),
    the latter without its closed-loop comparison (tested on its own below, with shorter runs)."""
    return {"single_sensor_metrics": solve(load_problem("single_sensor_metrics"), "grid"),
            "prototype_slots": solve(load_problem("prototype_slots", overrides=["validation.closed_loop=false"]),
                                     "greedy")}


@pytest.fixture(scope="module")
def validations(solved):
    return {name: validate(r) for name, r in solved.items()}


def _failed(validation) -> set[str]:
    return {c.name for c in validation.verdict.failed}


def _swap_one_sensor(result) -> dict:
    """The design with its first flow sensor moved to an unused candidate."""
    x = dict(result.x)
    chosen = tuple(x["flow_sensors_deg"])
    spare = next(a for a in result.problem.flow_sensors.candidates.angles() if a not in chosen)
    x["flow_sensors_deg"] = tuple(sorted(chosen[1:] + (float(spare),)))
    return x


# ---------------------------------------------------------------------- passes on the solved designs
@pytest.mark.parametrize("name", ["single_sensor_metrics", "prototype_slots"])
def test_validation_passes_on_the_solved_design(solved, validations, name):
    v = validations[name]
    assert v.passed, v.verdict.reasons()
    expected = {"design_feasible", "objective_recomputed", "objective_measurement_map", "objective_finite",
                "certificate_bound", "certificate_gap", "one_shot_map"}
    if name == "prototype_slots":
        expected |= {"rheotaxis_estimate_error", "rheotaxis_bound"}
    assert {c.name for c in v.verdict.checks} == expected
    r = solved[name].with_validation(v)
    assert r.status is solved[name].status and r.to_dict()["validation"]["passed"] is True


def test_rheotaxis_summary_follows_from_the_trace(validations):
    v = validations["prototype_slots"]
    tr, rh = v.traces.rheotaxis, v.summary["rheotaxis"]
    zeta, bound = ultimate_bound(tr, tr.alpha_deg.size // 2)
    assert rh["zeta_deg"] == zeta and rh["bound_deg"] == bound and rh["within_bound"]
    assert abs(rh["final_alpha_deg"]) <= bound  # α → α_des = 0 within the bound of the filter's own error


# ---------------------------------------------------------------------- fails on broken results
@pytest.mark.parametrize("name", ["single_sensor_metrics", "prototype_slots"])
def test_validation_fails_on_a_tampered_objective(solved, name):
    r = solved[name]
    broken = dataclasses.replace(r, objective=r.objective * 1.5)
    v = validate(broken)
    assert not v.passed and "objective_recomputed" in _failed(v)
    out = broken.with_validation(v)
    assert out.status is Status.VALIDATION_FAILED and "objective_recomputed" in out.message
    doc = out.to_dict()
    assert doc["status"] == "validation_failed" and doc["validation"]["passed"] is False


@pytest.mark.parametrize("name", ["single_sensor_metrics", "prototype_slots"])
def test_validation_fails_on_a_tampered_design(solved, name):
    r = solved[name]
    v = validate(dataclasses.replace(r, x=_swap_one_sensor(r)))
    assert {"objective_recomputed", "objective_measurement_map"} <= _failed(v)


def test_validation_fails_on_angles_that_are_not_candidates(solved):
    r = solved["prototype_slots"]
    x = dict(r.x, pressure_sensors_deg=tuple(r.x["pressure_sensors_deg"][:3]) + (90.0,))
    assert "design_feasible" in _failed(validate(dataclasses.replace(r, x=x)))


def test_validation_fails_on_a_bound_the_design_beats(solved):
    r = solved["prototype_slots"]  # log det is maximised: a valid bound lies above the objective
    stats = dict(r.stats, bound=r.objective - 0.1 * abs(r.objective))
    assert {"certificate_bound", "certificate_gap"} <= _failed(validate(dataclasses.replace(r, stats=stats)))


def test_validation_fails_without_a_design(solved):
    v = validate(dataclasses.replace(solved["single_sensor_metrics"], x={}))
    assert _failed(v) == {"design_present"}


# ---------------------------------------------------------------------- the rheotaxis loop (7.28)
def test_rheotaxis_trace_obeys_the_law_step_by_step(validations):
    tr = validations["prototype_slots"].traces.rheotaxis
    rate = tr.gain * (tr.alpha_des_deg - tr.alpha_hat_deg)  # (7.28)
    np.testing.assert_allclose(tr.rate_deg_s, rate, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.diff(np.r_[tr.alpha_deg, tr.final_alpha_deg]), rate * tr.dt, rtol=0, atol=1e-12)


def test_rheotaxis_library_errors_name_its_own_parameters():
    from trajopt.lateral_line.rheotaxis import simulate_rheotaxis
    from trajopt.estimation import Grid, GridFilter

    p = load_problem("prototype_slots")
    line = p.lateral_line({"flow_sensors_deg": (90.0,), "pressure_sensors_deg": ()})
    filt = GridFilter(Grid({"U": np.linspace(0.1, 0.5, 5), "alpha_deg": np.linspace(-15, 15, 7)}))
    with pytest.raises(ProblemValueError) as exc:
        simulate_rheotaxis(line, p.flow_model(), filt, steps=3, dt=0.1, gain=0.0, measurement_std=0.02,
                           process_std={}, rng=np.random.default_rng(0))
    assert exc.value.field == "gain"


# ---------------------------------------------------------------------- figures use the traces
def test_figures_draw_from_the_validation_without_simulating(solved, validations, tmp_path, monkeypatch):
    import trajopt.lateral_line.rheotaxis as rheotaxis

    def refuse(*args, **kwargs):
        raise AssertionError("the figures simulated again")

    monkeypatch.setattr(rheotaxis, "simulate_rheotaxis", refuse)
    r = solved["prototype_slots"].with_validation(validations["prototype_slots"])
    names = {p.name for _, p in figures(r, tmp_path)}
    assert {"design.png", "likelihoods_design.png", "kl_sym_prototype.png", "rheotaxis.png",
            "rheotaxis_marginals.png"} <= names


# ---------------------------------------------------------------------- fields checked on construction
@pytest.mark.parametrize("build, field, error", [
    (lambda: FoilSpec(xi0=1.0), "foil.xi0", ProblemValueError),
    (lambda: FlowSensors(sigma=-1.0), "flow_sensors.sigma", ProblemValueError),
    (lambda: FlowSensors(n="3"), "flow_sensors.n", ProblemTypeError),
    (lambda: FlowSensors(measurement="pressure"), "flow_sensors.measurement", ProblemValueError),
    (lambda: PressureSensors(rho=0.0), "pressure_sensors.rho", ProblemValueError),
    (lambda: OperatingPoint(U=float("nan")), "operating_point.U", ProblemValueError),
    (lambda: Objective(metric="nope"), "objective.metric", ProblemValueError),
    (lambda: Objective(parameterisation="polar"), "objective.parameterisation", ProblemValueError),
    (lambda: ValidationSpec(rheotaxis_gain=25.0), "validation.rheotaxis_gain", ProblemValueError),
    (lambda: ValidationSpec(rheotaxis_alpha0_deg=20.0), "validation.rheotaxis_alpha0_deg", ProblemValueError),
    (lambda: ValidationSpec(rheotaxis_sigma_pressure=0.0), "validation.rheotaxis_sigma_pressure", ProblemValueError),
    (lambda: ValidationSpec(seed=-1), "validation.seed", ProblemValueError),
    (lambda: ValidationSpec(modalities="yes"), "validation.modalities", ProblemTypeError),
])
def test_problem_fields_are_checked_under_their_file_names(build, field, error):
    with pytest.raises(error) as exc:
        build()
    assert exc.value.field == field


# ---------------------------------------------------------------------- the placement validated by the loop
CLOSED_LOOP_SHORT = dict(closed_loop=True, closed_loop_duration=14.0, closed_loop_transient=7.0, closed_loop_seeds=2)


def _with_closed_loop(result, **fields):
    p = result.problem
    return dataclasses.replace(result, problem=dataclasses.replace(p, validation=dataclasses.replace(
        p.validation, **(CLOSED_LOOP_SHORT | fields))))


def _closed_loop_checks(v) -> dict:
    return {c.name: c for c in v.verdict.checks if c.name.startswith("closed_loop_")}


@pytest.fixture(scope="module")
def closed_loop_validation(solved):
    r = _with_closed_loop(solved["prototype_slots"])
    return r, validate(r)


def test_the_ensemble_reproduces_the_single_loop():
    from trajopt.problems.lateral_line_loop.scenarios import setup
    from trajopt.problems.sensor.closed_loop import loop_problem
    from trajopt.lateral_line.estimation_loop import run_matrix_loop
    from trajopt.estimation.matrix_filter import MatrixGridFilter
    from trajopt.lateral_line.ensemble import run_loop_ensemble

    p = loop_problem("station_holding_high_re", (84.9, -105.6, 130.7, -161.0), (156.3, -170.7), duration=3.0,
                     transient=1.0, seeds=2)
    s = setup(p)
    sig = p.sensors.sigmas()
    pred = np.asarray(s.likelihood.prediction)
    pstd = (s.process_std["y_obs"], s.process_std["d"])
    q0 = p.initial_values()
    thetas = np.stack([s.truth_theta(q) for q in q0])
    np.testing.assert_allclose(s.probe.measure_many(s.truth_flow, thetas),
                               np.stack([s.probe.measure(s.truth_flow, t) for t in thetas]), rtol=1e-13, atol=1e-15)
    make = lambda: MatrixGridFilter(s.grid.axes, pred, sig, pstd, boundary=p.filter.boundary)  # noqa: E731
    ens = run_loop_ensemble(lambda q: s.probe.measure_many(s.truth_flow, np.stack([s.truth_theta(v) for v in q])),
                            [make() for _ in q0], axis=0, names=s.grid.names, q0=q0, law=s.law, sign=s.sign,
                            steps=p.loop.steps, dt=p.loop.dt, measurement_std=sig,
                            rngs=[np.random.default_rng(5 + k) for k in range(q0.size)])
    for k, tr in enumerate(ens):
        one = run_matrix_loop(lambda q: s.probe.measure(s.truth_flow, s.truth_theta(q)), make(), axis=0,
                              names=s.grid.names, q0=float(q0[k]), law=s.law, sign=s.sign, steps=p.loop.steps,
                              dt=p.loop.dt, measurement_std=sig, rng=np.random.default_rng(5 + k))
        np.testing.assert_allclose(tr.q, one.q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(tr.estimate["d"], one.estimate["d"], rtol=0, atol=1e-12)
        assert tr.final_q == pytest.approx(one.final_q, abs=1e-12)


def test_closed_loop_figures_follow_from_the_traces(closed_loop_validation):
    """Settling time, steady-state and estimate error recomputed here from the runs, and the
    tolerance (1 + margin) · prototype + floor from the prototype's recomputed figure."""
    r, v = closed_loop_validation
    checks = _closed_loop_checks(v)
    assert len(checks) == 6
    margin = r.problem.validation.closed_loop_margin
    tr_all = v.traces.closed_loop
    for scenario, floors in (("rheotaxis", (1.0, 0.25)), ("station_holding_high_re", (1.0, 0.125))):
        s = v.summary["closed_loop"][scenario]
        band, target = s["band"], s["target"]
        figs = {}
        for arm in ("design", "prototype"):
            runs = tr_all[scenario][arm]
            assert len(runs) == 3 and np.ptp([t.q[0] for t in runs]) > 1.0  # nominal + 2 seeded starts
            settle, steady, est = [], [], []
            for t in runs:
                e = np.abs(t.q - target)
                out = np.flatnonzero(e > band)
                settle.append(0.0 if out.size == 0 else (t.t[out[-1]] + t.dt if out[-1] < e.size - 1 else np.inf))
                w = t.t >= 7.0
                steady.append(np.mean(e[w]))
                est.append(np.mean(np.abs(t.estimate[t.axis][w] - t.q[w])))
            figs[arm] = {"settling_time": np.median(settle), "steady_state_error": np.mean(steady),
                         "estimate_error": np.mean(est)}
            for name, val in figs[arm].items():
                assert s[arm][name] == pytest.approx(val, rel=1e-12, abs=1e-12)
        for name, floor in zip(("settling_time", "steady_state_error", "estimate_error"), (floors[0], floors[1], floors[1])):
            c = checks[f"closed_loop_{scenario}_{name}"]
            assert c.tolerance == pytest.approx((1 + margin) * figs["prototype"][name] + floor, rel=1e-12)
            assert c.value == pytest.approx(figs["design"][name], rel=1e-12)
            assert c.passed == (figs["design"][name] <= c.tolerance)


def test_the_prototype_against_itself_passes_and_a_poor_array_fails(solved):
    from trajopt.problems.sensor.closed_loop import prototype_arrays

    r = solved["prototype_slots"]
    same = _with_closed_loop(dataclasses.replace(r, x=dict(prototype_arrays())), closed_loop_margin=0.0)
    checks = _closed_loop_checks(validate(same))
    for name, c in checks.items():  # same angles, starts and noise: identical figures, tolerance = figure + floor
        floor = 1.0 if name.endswith("settling_time") else (0.25 if "rheotaxis" in name else 0.125)
        assert c.passed and c.tolerance - c.value == pytest.approx(floor, rel=1e-9)
    # two flow sensors on the rear flanks and the two rearmost pressure slots: α is barely observable
    poor = _with_closed_loop(dataclasses.replace(r, x={"flow_sensors_deg": (45.0, -45.0), "pressure_sensors_deg": (122.3, -122.3)}))
    failed = {n for n, c in _closed_loop_checks(validate(poor)).items() if not c.passed}
    assert "closed_loop_rheotaxis_estimate_error" in failed


def test_closed_loop_figure_is_drawn(solved, closed_loop_validation, tmp_path):
    r, v = closed_loop_validation
    names = {p.name for _, p in figures(r.with_validation(v), tmp_path)}
    assert "closed_loop_comparison.png" in names


@pytest.mark.parametrize("fields, field", [
    (dict(closed_loop_transient=30.0), "validation.closed_loop_transient"),
    (dict(closed_loop_duration=-1.0), "validation.closed_loop_duration"),
    (dict(closed_loop_seeds=1000), "validation.closed_loop_seeds"),
    (dict(closed_loop_margin=-0.1), "validation.closed_loop_margin"),
    (dict(closed_loop_noise="loud"), "validation.closed_loop_noise"),
])
def test_closed_loop_fields_are_checked(fields, field):
    with pytest.raises(ProblemValueError) as exc:
        ValidationSpec(**fields)
    assert exc.value.field == field


def test_closed_loop_needs_squared_normal_flow_sensors():
    with pytest.raises(ProblemValueError) as exc:
        load_problem("sensor_config_montecarlo", overrides=["validation.closed_loop=true"])
    assert exc.value.field == "validation.closed_loop"


def test_the_shipped_slot_design_is_validated_by_the_loop():
    """issue: the placement study's validation flies the design against the prototype by default."""
    v = load_problem("prototype_slots").validation
    assert v.closed_loop and v.closed_loop_margin == 0.25 and v.closed_loop_seeds >= 5


@pytest.mark.slow
def test_the_robust_e_optimal_slot_design_loses_rheotaxis_and_wins_station_holding():
    """docs/studies/sensor_placement.md, "Why D-optimal, not E-optimal": with the shipped settings but the E-optimal
    criterion the slot design does worse than the prototype in rheotaxis (the verdict fails it) and no worse in
    station-holding (every check of that loop passes); the shipped D-optimal design passes all six."""
    for metric, rheotaxis_passes in (("sigma_min", False), ("log_det", True)):
        p = load_problem("prototype_slots", [f'objective.metric="{metric}"'])
        checks = _closed_loop_checks(validate(solve(p, "milp")))
        assert len(checks) == 6
        assert all(c.passed for n, c in checks.items() if "station_holding" in n)
        assert checks["closed_loop_rheotaxis_settling_time"].passed is rheotaxis_passes
