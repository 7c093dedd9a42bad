"""Sensor placement (§7.3): the study, additivity (7.18), and cross-method agreement of the subset solvers."""

import dataclasses
import json

import numpy as np
import pytest

from trajopt.problems import STUDIES, load_problem, problem_from_table
from trajopt.problems.sensor.problem import (
    PROTOTYPE_FLOW_SLOTS_DEG,
    PROTOTYPE_PRESSURE_SLOTS_DEG,
    Candidates,
    FlowSensors,
    Objective,
    PressureSensors,
    SensorPlacement,
)
from trajopt.problems.spec import GridSpec
from trajopt.solvers import Status, solve
from trajopt.solvers.protocols import SubsetProblem
from trajopt.solvers.subset import Polytope, design_of, linearisation_bound
from trajopt.errors import ProblemTypeError, ProblemValueError, UnknownOptionError
from trajopt.lateral_line import flow_sensor_information, pressure_pair_information


def small_slot_problem(metric="sigma_min", robust="worst", n_flow=3, n_press=3):
    """A slot problem small enough to enumerate: 3 of 10 flow slots, 3 of 7 pressure slots."""
    return SensorPlacement(
        flow_sensors=FlowSensors(n=n_flow, measurement="normal_sq", sigma=0.01,
                                 candidates=Candidates(slots_deg=PROTOTYPE_FLOW_SLOTS_DEG[:10])),
        pressure_sensors=PressureSensors(n=n_press, sigma=0.2, candidates=Candidates(slots_deg=PROTOTYPE_PRESSURE_SLOTS_DEG[:7])),
        objective=Objective(metric=metric, robust=robust),
    )


def arc_problem(n=3, num=41, metric="log_det", robust="nominal"):
    return SensorPlacement(flow_sensors=FlowSensors(n=n, candidates=Candidates(arc=GridSpec(30.0, 330.0, num))),
                           objective=Objective(metric=metric, robust=robust))


# ---------------------------------------------------------------------- additivity (7.18)
def test_configuration_information_is_the_sum_of_sensor_information():
    p = small_slot_problem()
    ll = p.lateral_line({"flow_sensors_deg": (45.0, -84.9, -105.6), "pressure_sensors_deg": (180.0, 170.7, -156.3)})
    flow = p.flow_model()
    pts = p.operating_points()
    w = ll.information(flow, pts, sigma_flow=0.01, sigma_pressure=0.2, parameterisation="log_speed")
    f = flow_sensor_information(flow, [45.0, -84.9, -105.6], sigma=0.01, measurement="normal_sq", theta=pts,
                                parameterisation="log_speed").sum(axis=1)
    d = pressure_pair_information(flow, [180.0, 170.7, -156.3], sigma=0.2, theta=pts, parameterisation="log_speed")
    pairs = d[:, 0, 1] + d[:, 0, 2] + d[:, 1, 2]
    np.testing.assert_allclose(w, f + pairs, rtol=1e-12)
    # the design cache gives the same Gramian
    design = p.design()
    idx = [np.array([0, 5, 7]), np.array([0, 1, 4])]
    assert design.groups[0].labels[idx[0]].tolist() == [45.0, -84.9, -105.6]
    np.testing.assert_allclose(design.gramian_of_indices(idx), w, rtol=1e-12)


def test_polytope_contains_every_configuration_and_its_gramian_is_linear():
    p = small_slot_problem()
    design = design_of(p)
    poly = Polytope.of(design)
    x = poly.lift([np.array([1, 2, 9]), np.array([0, 3, 6])])
    assert np.allclose(poly.a_eq @ x, poly.b_eq) and np.all(poly.a_ub @ x <= poly.b_ub + 1e-12)
    np.testing.assert_allclose(poly.gramian(x), design.gramian_of_indices([np.array([1, 2, 9]), np.array([0, 3, 6])]))


# ---------------------------------------------------------------------- the study
@pytest.mark.parametrize("name", ["single_sensor_metrics", "sensor_config_montecarlo", "prototype_slots"])
def test_problem_files_build(name):
    p = load_problem(name)
    assert p.study == "sensor_placement" and isinstance(p, SubsetProblem)
    assert set(STUDIES["sensor_placement"].methods) == {"grid", "convex", "greedy", "milp"}
    assert hash(p) == hash(load_problem(name))  # frozen


def test_prototype_slots_match_the_text():
    p = load_problem("prototype_slots")
    f = p.flow_sensors.candidates.angles()
    q = p.pressure_sensors.candidates.angles()
    assert f.size == 20 and q.size == 9  # §7.5.1: twenty IPMC slots, nine pressure slots
    for a in (84.9, 105.6, 130.7, 161.0):
        assert a in f and -a in f
    for a in (156.3, 170.7):
        assert a in q and -a in q
    assert 180.0 in q and p.flow_sensors.n == 8 and p.pressure_sensors.n == 4


@pytest.mark.parametrize("table, field", [
    ({"flow_sensors": {"n": 30, "candidates": {"slots_deg": [10.0, 20.0]}}}, "flow_sensors.n"),
    ({"objective": {"metric": "nope"}}, "objective.metric"),
    ({"operating_point": {"U": 0.305}}, "validation.U"),
    ({"operating_point": {"alpha_deg": 20.0}}, "operating_point.alpha_deg"),
    ({"flow_sensors": {"candidates": {"slots_deg": [0.5, 90.0]}}}, "candidates"),
    ({"flow_sensors": {"candidates": {"slots_deg": [90.0, 450.0]}}}, "candidates"),
    ({"flow_sensors": {"measurement": "pressure"}}, "flow_sensors.measurement"),
    ({"pressure_sensors": {"n": 1}}, "pressure_sensors.n"),
    ({"objective": {"robust": "worst"}, "envelope": {"U": 0.3, "alpha_deg": 10.0}}, "envelope"),
    ({"foil": {"xi0": 1.0}}, "foil.xi0"),
    ({"flow_sensors": {"sigma": -1.0}}, "flow_sensors.sigma"),
])
def test_bad_fields_raise_typed_errors_naming_the_field(table, field):
    with pytest.raises(ProblemValueError) as exc:
        problem_from_table({"study": "sensor_placement", **table})
    assert exc.value.field.startswith(field) or field in str(exc.value)


def test_heuristic_configuration_is_symmetric_about_the_nose():
    p = load_problem("sensor_config_montecarlo")
    h = np.array(p.heuristic_configuration())
    assert h.size == 9 and h[0] == 180.0
    np.testing.assert_allclose(h[1::2] + h[2::2], 360.0)  # mirror pairs
    with pytest.raises(ProblemValueError, match="odd"):
        p.heuristic_configuration(n=8)


# ---------------------------------------------------------------------- solvers
@pytest.fixture(scope="module")
def slot_results():
    p = small_slot_problem()
    return p, {m: solve(p, m) for m in ("grid", "milp", "convex", "greedy")}


def test_slot_problem_methods_agree(slot_results):
    """Cross-check: enumeration, MILP and relaxation + rounding on an enumerable slot problem."""
    p, res = slot_results
    exact = res["grid"]
    assert exact.status is Status.OPTIMAL and exact.stats["configurations"] == 120 * 35
    milp = res["milp"]
    assert milp.status is Status.OPTIMAL
    assert milp.objective == pytest.approx(exact.objective, rel=1e-9)
    # the envelope is symmetric in α, so a mirror image of the optimum ties with it
    mirror = {k: tuple(sorted(-a if abs(a) != 180.0 else a for a in v)) for k, v in exact.x.items()}
    assert milp.x in (exact.x, mirror)
    for m in ("convex", "greedy"):
        r = res[m]
        assert r.success and r.objective <= exact.objective * (1 + 1e-9)
        # the certificate covers the difference: bound ≥ the exact optimum
        assert r.stats["bound"] >= exact.objective * (1 - 1e-9)
        assert r.stats["certified_gap"] >= exact.objective - r.objective - 1e-12 * exact.objective
    for r in res.values():
        assert set(r.x) == {"flow_sensors_deg", "pressure_sensors_deg"}
        assert len(r.x["flow_sensors_deg"]) == 3 and len(r.x["pressure_sensors_deg"]) == 3
        json.loads(r.to_json())


@pytest.mark.parametrize("metric, robust", [("log_det", "nominal"), ("log_det", "worst"), ("unobservability_index", "worst"),
                                            ("trace_inverse", "sum"), ("sigma_min", "sum"), ("trace", "worst")])
def test_milp_and_convex_bounds_against_enumeration(metric, robust):
    p = small_slot_problem(metric, robust, n_flow=2, n_press=2)
    # an envelope of moderate speeds: with U from 0.01 m/s the A-criterion summed over the
    # envelope spans ~16 orders of magnitude, beyond what any MILP tolerance resolves
    p = dataclasses.replace(p, envelope=dataclasses.replace(p.envelope, U=GridSpec(0.2, 0.4, 2)))
    exact = solve(p, "grid")
    milp = solve(p, "milp")
    conv = solve(p, "convex")
    assert milp.status is Status.OPTIMAL
    assert milp.objective == pytest.approx(exact.objective, rel=1e-7)
    sign = 1 if p.sense == "max" else -1
    assert sign * (conv.stats["bound"] - exact.objective) >= -1e-9 * abs(exact.objective)
    assert sign * (exact.objective - conv.objective) >= -1e-9 * abs(exact.objective)


def test_relaxation_bound_is_valid_and_tight_on_the_arc():
    p = arc_problem(n=3, num=41)
    exact = solve(p, "grid")
    conv = solve(p, "convex")
    assert conv.stats["relaxation_status"] == "optimal"
    assert conv.stats["bound"] >= exact.objective - 1e-9
    assert conv.objective == pytest.approx(exact.objective, abs=1e-9)
    # the Frank–Wolfe bound at the relaxed optimum is (close to) the relaxation value
    assert conv.stats["certified_gap"] < 0.2  # nats of log det


def test_linearisation_bound_from_any_point_is_an_upper_bound():
    p = arc_problem(n=2, num=25)
    design = design_of(p)
    exact = solve(p, "grid")
    poly = Polytope.of(design)
    rng = np.random.default_rng(1)
    for _ in range(5):
        idx = np.sort(rng.choice(25, 2, replace=False))
        bound, info = linearisation_bound(design, poly, [poly.lift([idx])])
        assert bound >= exact.objective - 1e-9, info


def test_enumeration_refuses_too_many_configurations_with_the_count():
    p = load_problem("prototype_slots")
    r = solve(p, "grid")
    assert r.status is Status.INVALID_PROBLEM
    assert "15,872,220" in r.message and "max_configurations" in r.message


@pytest.mark.parametrize("method", ["grid", "convex", "greedy", "milp"])
def test_unknown_options_are_rejected(method):
    with pytest.raises(UnknownOptionError, match="accepted"):
        solve(arc_problem(n=1, num=7), method, nonsense=1)


@pytest.mark.parametrize("method, options, field", [
    ("grid", {"max_configurations": 0}, "max_configurations"),
    ("grid", {"chunk": -5}, "chunk"),
    ("convex", {"gap_tol": -1.0}, "gap_tol"),
    ("convex", {"max_swaps": -1}, "max_swaps"),
    ("convex", {"regularisation": 0.0}, "regularisation"),
    ("convex", {"solver": "NO_SUCH_SOLVER"}, "solver"),
    ("greedy", {"max_swaps": -1}, "max_swaps"),
    ("greedy", {"regularisation": -1e-9}, "regularisation"),
    ("greedy", {"gap_tol": float("inf")}, "gap_tol"),
    ("milp", {"time_limit": 0.0}, "time_limit"),
    ("milp", {"max_rounds": 0}, "max_rounds"),
    ("milp", {"directions": 0}, "directions"),
    ("milp", {"mip_gap": -1.0}, "mip_gap"),
])
def test_bad_option_values_name_their_own_field(method, options, field):
    with pytest.raises(ProblemValueError) as info:
        solve(arc_problem(n=1, num=7), method, **options)
    assert info.value.field == field


@pytest.mark.parametrize("method, options, field", [
    ("greedy", {"swaps": "yes"}, "swaps"), ("milp", {"verbose": 1}, "verbose"), ("grid", {"chunk": 1.5}, "chunk"),
])
def test_bad_option_types_name_their_own_field(method, options, field):
    with pytest.raises(ProblemTypeError) as info:
        solve(arc_problem(n=1, num=7), method, **options)
    assert info.value.field == field


def test_convex_and_milp_refuse_non_concave_metrics():
    p = arc_problem(n=2, num=11, metric="condition_number")
    for m in ("convex", "milp"):
        with pytest.raises(ProblemValueError, match="objective.metric"):
            solve(p, m)
    assert solve(p, "grid").success and solve(p, "greedy").success


def test_single_sensor_enumeration_returns_the_metric_curves():
    p = arc_problem(n=1, num=61, metric="unobservability_index")
    r = solve(p, "grid")
    ds = r.map
    assert ds is not None and ds.sizes["flow_sensors_polar_angle_deg"] == 61
    assert {"unobservability_index", "log_det", "trace", "diag_0", "diag_1"} <= set(ds.data_vars)
    assert r.x["flow_sensors_deg"] == (180.0,)
    assert float(ds.unobservability_index.min()) == pytest.approx(r.objective)


def test_angles_format_like_numbers():
    r = solve(arc_problem(n=2, num=13), "greedy")
    s = ", ".join(f"{k}={v:g}" for k, v in r.x.items())  # what `trajopt run` prints
    assert s.startswith("flow_sensors_deg=[")


def test_cli_runs_a_small_placement(tmp_path):
    from trajopt.app.cli import main

    out = tmp_path / "mc"
    code = main(["run", "problems/sensor_config_montecarlo.toml", "--out", str(out),
                 "--set", "flow_sensors.candidates.arc={start=30.0, stop=330.0, num=121}",
                 "--set", "validation.n_random=300"])
    assert code == 0
    doc = json.loads((out / "result.json").read_text())
    assert doc["study"] == "sensor_placement" and doc["status"] in ("optimal", "feasible")
    assert len(doc["x"]["flow_sensors_deg"]) == 9
    assert doc["stats"]["certified_gap"] >= 0 and "bound" in doc["stats"]
    v = doc["validation"]
    assert v["montecarlo"]["n_random"] == 300 and v["objective_relative_difference"] < 1e-9
    assert (out / "kl_histogram.png").exists() and (out / "index.html").read_text().count("<img") >= 2
