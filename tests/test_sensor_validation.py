"""The sensor-placement validation can fail: it passes on solved shipped problems and names the
failed check on deliberately broken results; the rheotaxis loop obeys (7.28); problem fields
are checked on construction under their file names."""

import dataclasses

import numpy as np
import pytest

from problems import load_problem
from problems.sensor.figures import figures
from problems.sensor.problem import FlowSensors, FoilSpec, Objective, OperatingPoint, PressureSensors, ValidationSpec
from problems.sensor.validate import ultimate_bound, validate
from solvers import Status, solve
from trajopt.errors import ProblemTypeError, ProblemValueError


@pytest.fixture(scope="module")
def solved():
    """Solved shipped problems that are cheap: the single-sensor map and the prototype slots (greedy)."""
    return {"single_sensor_metrics": solve(load_problem("single_sensor_metrics"), "grid"),
            "prototype_slots": solve(load_problem("prototype_slots"), "greedy")}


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
    r = solved["prototype_slots"]  # σ_min is maximised: a valid bound lies above the objective
    stats = dict(r.stats, bound=0.9 * r.objective)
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
    from trajopt.control.rheotaxis import simulate_rheotaxis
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
    import trajopt.control.rheotaxis as rheotaxis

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
