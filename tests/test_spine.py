"""Problem files, overrides, typed validation errors, the Result type and solve()."""

import json

import numpy as np
import pytest

from trajopt.problems import load_problem, problem_files, problem_from_table
from trajopt.problems.formation.problem import Decision, FormationSelection, Observability
from trajopt.problems.spec import GridSpec, apply_overrides, parse_override
from trajopt.solvers import Result, Status, solve
from trajopt.errors import ProblemTypeError, ProblemValueError, SolverFailure, UnknownOptionError


def test_shipped_files_load():
    files = problem_files()
    assert {"rankine_circle_center", "rankine_circle_map"} <= set(files)
    p = load_problem(files["rankine_circle_center"])
    assert p.flow.r_max == 30.0 and p.decision.center_distance == GridSpec(0.0, 80.0, 81)
    assert p.decision_grid()["center_distance"].size == 81


def test_python_and_toml_build_the_same_problem():
    a = load_problem("problems/rankine_circle_center.toml")
    b = FormationSelection(title=a.title, decision=Decision(center_distance=GridSpec(0.0, 80.0, 81), radius=10.0),
                           observability=Observability(perturbation_limit="feasible"))
    assert a == b


def test_overrides_apply_to_any_field():
    p = load_problem("problems/rankine_circle_center.toml", ["flow.r_max=40", "decision.radius=12.5",
                                                             "observability.metric=\"condition_number\""])
    assert p.flow.r_max == 40.0 and p.decision.radius == 12.5 and p.observability.metric == "condition_number"
    assert parse_override("solver.method=parallel") == (["solver", "method"], "parallel")
    assert apply_overrides({"a": {"b": 1}}, ["a.c=2"]) == {"a": {"b": 1, "c": 2}}


@pytest.mark.parametrize("override, field, exc", [
    ("flow.r_max=-3", "flow.r_max", ProblemValueError),
    ("flow.v_max=\"fast\"", "flow.v_max", ProblemTypeError),
    ("flow.colour=3", "flow.colour", ProblemValueError),
    ("observability.perturbation=1.5", "observability.perturbation", ProblemValueError),
    ("observability.metric=\"best\"", "observability.metric", ProblemValueError),
    ("observability.observed=[\"r_max\", \"gamma\"]", "observability.observed", ProblemValueError),
    ("decision.center_distance={start=10.0, stop=0.0, num=3}", "decision.center_distance.stop", ProblemValueError),
    ("decision.radius=-1", "decision.radius", ProblemValueError),
    ("simulation.dt=0.7", "simulation.dt", ProblemValueError),
    ("solver.method=\"annealing\"", "solver.method", ProblemValueError),
    ("vehicles.n=0", "vehicles.n", ProblemValueError),
])
def test_bad_fields_raise_typed_errors_naming_the_field(override, field, exc):
    with pytest.raises(exc) as info:
        load_problem("problems/rankine_circle_center.toml", [override])
    assert info.value.field.startswith(field)
    assert field in str(info.value)


def test_unknown_study_and_missing_study():
    with pytest.raises(ProblemValueError, match="study"):
        problem_from_table({"study": "weather"})
    with pytest.raises(ProblemValueError, match="study"):
        problem_from_table({})


def test_problem_is_frozen():
    p = FormationSelection()
    with pytest.raises(AttributeError):
        p.flow = None  # type: ignore[misc]


def test_solve_rejects_unknown_options_and_methods():
    p = FormationSelection(decision=Decision(center_distance=28.0, radius=10.0),
                           observability=Observability(horizon=10.0))
    with pytest.raises(UnknownOptionError, match="accepted"):
        solve(p, "grid", tolerance=1e-3)
    with pytest.raises(ProblemValueError, match="solver.method"):
        solve(p, "milp")


def test_infeasible_result_is_a_status_with_a_message():
    # circles entirely inside r_max: μ unobservable, ξ = ∞ everywhere
    p = FormationSelection(decision=Decision(center_distance=GridSpec(0.0, 10.0, 3), radius=5.0),
                           observability=Observability(horizon=20.0))
    r = solve(p, "grid")
    assert r.status is Status.INFEASIBLE and not r.success and r.x == {}
    assert "finite" in r.message
    with pytest.raises(SolverFailure, match="infeasible"):
        solve(p, "grid", raise_on_failure=True)
    doc = r.to_dict()
    assert doc["status"] == "infeasible" and doc["objective"] is None


def test_result_json_round_trip():
    r = Result(Status.OPTIMAL, "ok", x={"a": np.float64(1.5)}, objective=np.inf, stats={"n": np.int64(3)})
    doc = json.loads(r.to_json())
    assert doc == {"study": None, "status": "optimal", "message": "ok", "x": {"a": 1.5}, "objective": "inf",
                   "stats": {"n": 3}}


def test_result_extra_may_not_overwrite_the_core_keys():
    with pytest.raises(ValueError, match="status"):
        Result(Status.OPTIMAL, "ok", extra={"status": "fine"})


def test_backend_failure_is_a_status_and_a_bug_is_an_error(monkeypatch):
    """solve() turns a back-end's own failure into solver_error and lets programming errors out."""
    import trajopt.solvers
    from trajopt.errors import BackendError

    p = FormationSelection(decision=Decision(center_distance=28.0, radius=10.0),
                           observability=Observability(horizon=10.0))

    def fails(problem, **options):
        raise BackendError("HiGHS reported a numerical failure")

    def buggy(problem, **options):
        return problem.no_such_attribute

    monkeypatch.setitem(trajopt.solvers.METHODS, "grid", ((trajopt.solvers.GridProblem, fails),))
    r = solve(p, "grid")
    assert r.status is Status.SOLVER_ERROR and "numerical failure" in r.message
    monkeypatch.setitem(trajopt.solvers.METHODS, "grid", ((trajopt.solvers.GridProblem, buggy),))
    with pytest.raises(AttributeError):
        solve(p, "grid")


def test_every_study_declares_methods_its_problem_can_use():
    """The registry's method lists agree with the solver protocols, for every shipped file."""
    from trajopt.problems import STUDIES
    from trajopt.solvers import backend_for

    for name, path in problem_files().items():
        p = load_problem(path)
        study = STUDIES[p.study]
        assert isinstance(p, study.problem)
        for method in study.methods:
            backend_for(p, method)  # raises when the problem lacks the protocol the method needs
    assert {"formation_selection", "adaptive_sampling", "sensor_placement"} <= set(STUDIES)


def test_importing_the_spine_does_not_import_the_heavy_back_ends():
    import subprocess
    import sys

    code = ("import sys, trajopt.problems, trajopt.solvers, trajopt.app.cli; "
            "print(','.join(m for m in ('cvxpy', 'pyomo', 'casadi', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "", f"imported at start-up: {out}"


@pytest.mark.parametrize("method, options, field", [
    ("parallel", {"n_jobs": -2}, "n_jobs"),
    ("parallel", {"n_jobs": 0}, "n_jobs"),
    ("parallel", {"backend": "spark"}, "backend"),
    ("ipopt", {"starts": 0}, "starts"),
    ("ipopt", {"tol": -1.0}, "tol"),
])
def test_back_end_options_name_the_bad_field(method, options, field):
    p = FormationSelection(decision=Decision(center_distance=GridSpec(20.0, 30.0, 3), radius=10.0),
                           observability=Observability(horizon=10.0))
    with pytest.raises(ProblemValueError) as info:
        solve(p, method, **options)
    assert info.value.field == field


def test_parallel_never_starts_more_workers_than_chunks():
    p = FormationSelection(decision=Decision(center_distance=GridSpec(20.0, 30.0, 3), radius=10.0),
                           observability=Observability(horizon=10.0))
    r = solve(p, "parallel", n_jobs=2, chunks=1)
    assert r.success and r.stats["n_jobs"] == 1 and r.stats["chunks"] == 1


@pytest.mark.parametrize("build, field, exc", [
    (lambda: FormationSelection(flow=3), "flow", ProblemTypeError),
    (lambda: Decision(radius="wide"), "decision.radius", ProblemTypeError),
    (lambda: Observability(horizon="long"), "observability.horizon", ProblemTypeError),
])
def test_building_in_python_raises_the_file_path_errors(build, field, exc):
    """A problem built directly in Python is held to the same typed errors as one from a file."""
    with pytest.raises(exc) as info:
        build()
    assert info.value.field == field


def test_python_numbers_are_stored_as_the_annotated_type():
    assert isinstance(Decision(center_distance=28).center_distance, float)
    with pytest.raises(ProblemValueError, match="solver.n_jobs"):
        load_problem("problems/rankine_circle_center.toml", ["solver.n_jobs=0"])
