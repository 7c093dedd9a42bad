"""Bad input, for good: every malformed problem file, override and direct construction is
refused before any work with one line naming the field as the file spells it.

Each file in ``tests/bad_inputs/`` opens with ``# field: <name>``, the name the error must
carry. ``trajopt run`` must return 2 with exactly that one line on stderr: no traceback, no
solve, no report.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trajopt.problems import load_problem
from trajopt.problems.spec import GridSpec
from trajopt.solvers.grid import check_candidates
from trajopt.app.cli import EXIT_INPUT, main
from trajopt.errors import CANDIDATE_BUDGET, MEMORY_BUDGET, ProblemTypeError, ProblemValueError, TrajoptError

BAD = Path(__file__).parent / "bad_inputs"
FILES = sorted(BAD.glob("*.toml"))


def _expected_field(path: Path) -> str:
    first = path.read_bytes().splitlines()[0].decode("ascii")
    assert first.startswith("# field: "), f"{path.name} must open with '# field: <name>'"
    return first.removeprefix("# field: ").strip()


@pytest.fixture(autouse=True)
def _no_evaluation(monkeypatch):
    """A refused input never reaches the evaluation of a candidate (and so never hangs on one)."""
    import trajopt.solvers.grid
    import trajopt.solvers.parallel

    def reached(*args, **kwargs):
        raise AssertionError("bad input reached the evaluation")

    monkeypatch.setattr(trajopt.solvers.grid, "evaluate_in_chunks", reached)
    monkeypatch.setattr(trajopt.solvers.parallel, "parallel_map", reached)


def _refused(capsys, args: list[str], field: str, tmp_path: Path) -> str:
    out = tmp_path / "report"
    code = main(["run", *args, "--out", str(out)])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == EXIT_INPUT, captured.err
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"trajopt: error: {field}"), lines[0]
    assert "Traceback" not in captured.err and "Traceback" not in captured.out
    assert not out.exists(), "a refused run must not write a report"
    return lines[0]


def test_there_are_at_least_forty_bad_files():
    assert len(FILES) >= 40


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_bad_file_is_one_line_naming_the_field(path, capsys, tmp_path):
    _refused(capsys, [str(path)], _expected_field(path), tmp_path)


@pytest.mark.parametrize("name, suggestion", [
    ("misspelled_flow_field", "did you mean 'r_max'?"),
    ("misspelled_table", "did you mean 'flow'?"),
    ("misspelled_top_level", "did you mean 'title'?"),
    ("misspelled_observability_field", "did you mean 'horizon'?"),
])
def test_misspelled_field_suggests_the_close_one(name, suggestion, capsys, tmp_path):
    line = _refused(capsys, [str(BAD / f"{name}.toml")], _expected_field(BAD / f"{name}.toml"), tmp_path)
    assert suggestion in line and "accepted:" in line


@pytest.mark.parametrize("name", ["grid_num_huge", "grid_candidates_over_budget", "adaptive_cells_huge",
                                  "sensor_n_random_huge"])
def test_size_refusals_state_the_budget(name, capsys, tmp_path):
    line = _refused(capsys, [str(BAD / f"{name}.toml")], _expected_field(BAD / f"{name}.toml"), tmp_path)
    assert "budget" in line


GRID = "decision.center_distance"
OVERRIDES = [
    (["--set", "observability.horizon=inf"], "observability.horizon"),
    (["--set", "observability.horizon=-inf"], "observability.horizon"),
    (["--set", "observability.horizon=nan"], "observability.horizon"),
    (["--set", f"{GRID}={{start=0.0, stop=80.0, num=10000000000}}"], f"{GRID}.num"),
    (["--set", f"{GRID}={{start=0.0, stop=80.0, num=10000000}}"], f"{GRID}.num"),
    (["--set", f"{GRID}={{start=0.0, stop=80.0, num=5.5}}"], f"{GRID}.num"),
    (["--set", f"{GRID}={{lower=0.0, upper=80.0, num=5}}"], f"{GRID}.lower"),
    (["--set", 'study=["formation_selection"]'], "study"),
    (["--set", "flow.nope=1"], "flow.nope"),
    (["--set", "flow.r_mx=40"], "flow.r_mx"),
    (["--set", "flow.r_max.deep=1"], "flow.r_max"),
    (["--set", "flow=3"], "flow"),
    (["--set", "no-equals-sign"], "--set"),
    (["--set", "flow..r_max=1"], "--set"),
    (["--set", "vehicles.u_max=-1"], "vehicles.u_max"),
    (["--set", "solver.n_jobs=0"], "solver.n_jobs"),
    (["--method", "parallel", "--set", "solver.n_jobs=0"], "solver.n_jobs"),
    (["--method", "parallel", "--set", "solver.n_jobs=-2"], "solver.n_jobs"),
    (["--method", "parallel", "--n-jobs", "0"], "n_jobs"),
    (["--method", "milp"], "solver.method"),
    (["--method", "nope"], "solver.method"),
    (["--method", "ipopt", "--n-jobs", "2"], "solve(method='ipopt')"),
    (["--n-jobs", "2"], "solve(method='grid')"),
]


@pytest.mark.parametrize("extra, field", OVERRIDES, ids=[" ".join(e) for e, _ in OVERRIDES])
def test_bad_override_is_one_line_naming_the_field(extra, field, capsys, tmp_path):
    _refused(capsys, ["rankine_circle_center", *extra], field, tmp_path)


@pytest.mark.parametrize("name, extra, field", [
    ("adaptive_moderate", ["--set", "estimator.cells=[5000,5000,5000]"], "estimator.cells"),
    ("sensor_config_montecarlo", ["--set", "validation.n_random=1000000000"], "validation.n_random"),
    ("rheotaxis", ["--set", "foil.R=-1"], "foil.R"),
    ("rheotaxis", ["--set", "foil.xi0=1"], "foil.xi0"),
    ("rheotaxis", ["--set", "truth.xi0=-9"], "truth.xi0"),
    ("shear_feasibility", ["--set", "estimation.sigma_vertical=-1"], "estimation.sigma_vertical"),
    ("splay_estimated_flow", ["--set", "simulation.t_final=-5"], "simulation.t_final"),
    ("splay_estimated_flow", ["--set", "simulation.t_final=inf"], "simulation.t_final"),
    ("rankine_circle_map", ["--set", 'simulation.engine="fused_split"', "--set", "simulation.split_step=0.7"],
     "simulation.split_step"),
    ("rankine_circle_map", ["--set", 'simulation.engine="fused_split"', "--set", "simulation.split_step=0.5",
                            "--set", "vehicles.n=2"], "simulation.split_step"),
    ("rankine_circle_map", ["--set", "simulation.split_step=nan"], "simulation.split_step"),
])
def test_bad_override_of_other_studies(name, extra, field, capsys, tmp_path):
    _refused(capsys, [name, *extra], field, tmp_path)


def test_a_directory_is_not_a_problem_file(capsys, tmp_path):
    folder = tmp_path / "looks_like.toml"
    folder.mkdir()
    _refused(capsys, [str(folder)], "file", tmp_path)


def test_out_naming_an_existing_file_is_refused_before_solving(capsys, tmp_path):
    target = tmp_path / "taken"
    target.write_text("mine\n")
    code = main(["run", "rankine_circle_center", "--out", str(target)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_INPUT and len(err) == 1 and err[0].startswith("trajopt: error: --out")
    assert target.read_text() == "mine\n"


# --- the Python API: the same typed errors as the file path ------------------------------

@pytest.mark.parametrize("kwargs, error, field", [
    ({"start": "zero", "stop": 1.0}, ProblemTypeError, "start"),
    ({"start": 0.0, "stop": None}, ProblemTypeError, "stop"),
    ({"start": 0.0, "stop": math.inf}, ProblemValueError, "stop"),
    ({"start": 0.0, "stop": 1.0, "num": 5.5}, ProblemTypeError, "num"),
    ({"start": 0.0, "stop": 1.0, "num": True}, ProblemTypeError, "num"),
    ({"start": 0.0, "stop": 1.0, "num": 0}, ProblemValueError, "num"),
    ({"start": 0.0, "stop": 1.0, "num": 10**10}, ProblemValueError, "num"),
    ({"start": 1.0, "stop": 0.0}, ProblemValueError, "stop"),
])
def test_gridspec_built_directly_raises_typed_errors(kwargs, error, field):
    with pytest.raises(error) as info:
        GridSpec(**kwargs)
    assert info.value.field == field


def test_gridspec_budget_is_the_candidate_budget():
    GridSpec(0.0, 1.0, CANDIDATE_BUDGET)
    with pytest.raises(ProblemValueError, match="budget"):
        GridSpec(0.0, 1.0, CANDIDATE_BUDGET + 1)


def test_candidate_count_is_checked_before_meshing():
    import numpy as np

    assert check_candidates({"a": np.zeros(1000), "b": np.zeros(1000)}) == CANDIDATE_BUDGET
    with pytest.raises(ProblemValueError) as info:
        check_candidates({"a": np.zeros(1000), "b": np.zeros(1001)})
    assert info.value.field == "decision" and "a 1000 x b 1001" in str(info.value)


@pytest.mark.parametrize("cells, error", [(("fifty", 25, 25), ProblemTypeError), ((5000, 5000, 5000), ProblemValueError),
                                          ((50, 25), ProblemValueError)])
def test_adaptive_estimator_built_directly(cells, error):
    from trajopt.problems.adaptive.problem import Estimator

    with pytest.raises(error) as info:
        Estimator(cells=cells)
    assert info.value.field == "cells"


def test_adaptive_cells_memory_budget_is_the_stated_one():
    from trajopt.problems.adaptive.problem import _FILTER_ARRAYS, Estimator

    side = int(round((MEMORY_BUDGET // (8 * _FILTER_ARRAYS)) ** (1 / 3)))
    with pytest.raises(ProblemValueError, match="memory budget") as info:
        Estimator(cells=(side + 1, side + 1, side + 1))
    assert f"{(side + 1) ** 3:,} filter cells" in str(info.value)


@pytest.mark.parametrize("n_random, error", [(10**9, ProblemValueError), (-1, ProblemValueError), (2.5, ProblemTypeError)])
def test_sensor_validation_built_directly(n_random, error):
    from trajopt.problems.sensor.problem import ValidationSpec

    with pytest.raises(error) as info:
        ValidationSpec(n_random=n_random)
    assert info.value.field == "validation.n_random"


def test_file_and_api_raise_the_same_error():
    """The file path and direct construction of GridSpec refuse ``num = 5.5`` alike."""
    with pytest.raises(ProblemTypeError) as from_file:
        load_problem("rankine_circle_center", [f"{GRID}={{start=0.0, stop=1.0, num=5.5}}"])
    with pytest.raises(ProblemTypeError) as direct:
        GridSpec(0.0, 1.0, 5.5)
    assert from_file.value.field == f"{GRID}.num" and direct.value.field == "num"


# --- fuzz --------------------------------------------------------------------------------

FIELDS = ["flow.r_max", "flow.v_max", "flow.mu", "flow.model", "flow.psi", "decision.center_distance",
          "decision.radius", "vehicles.n", "vehicles.u_max", "steering.gain", "steering.nu_max",
          "observability.horizon", "observability.perturbation", "observability.metric",
          "observability.observed", "simulation.dt", "solver.method", "solver.n_jobs", "study", "title",
          "formation.direction", "formation.center_azimuth", "flow", "nope", "flow.nope"]
SCALARS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**12, 10**12), st.booleans(),
                    st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", max_size=12))


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value == math.inf else "-inf" if value == -math.inf else repr(value))
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"


VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=3),
                   st.fixed_dictionaries({"start": SCALARS, "stop": SCALARS, "num": SCALARS}))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(FIELDS), VALUES), min_size=1, max_size=3))
def test_fuzzed_overrides_build_or_fail_in_one_typed_line(pairs):
    """Any override of rankine_circle_center builds a problem whose grid is within budget, or
    raises a trajopt error of one line that starts with a field name."""
    overrides = [f"{k}={_toml(v)}" for k, v in pairs]
    try:
        problem = load_problem("rankine_circle_center", overrides)
    except TrajoptError as exc:
        text = str(exc)
        assert "\n" not in text and ": " in text
        return
    if hasattr(problem, "decision_grid"):
        check_candidates(problem.decision_grid())


@pytest.mark.parametrize("setting", ["flow.v_max=1e300", "flow.r_max=1e300", "decision.radius=1e300"])
def test_an_extreme_finite_magnitude_is_a_status_not_a_traceback(setting, capsys, tmp_path, monkeypatch):
    """Values the model takes but no vehicle can fly: every candidate diverges or is unobservable,
    and the run ends as infeasible (exit 1) with its report, not in a LinAlgError."""
    monkeypatch.undo()  # this one evaluates: the refusal fixture is not wanted
    out = tmp_path / "report"
    code = main(["run", "rankine_circle_center", "--set", setting, "--out", str(out), "--quiet"])
    captured = capsys.readouterr()
    assert code == 1 and "Traceback" not in captured.err and "infeasible" in captured.out, captured.err
    assert (out / "result.json").exists()
