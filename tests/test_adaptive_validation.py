"""The adaptive study's verdict passes on solved missions and fails, naming the check, on broken ones."""

import dataclasses

import numpy as np
import pytest

from trajopt.problems import load_problem
from trajopt.problems.adaptive.validate import validate
from trajopt.problems.adaptive.validate import ESTIMATE_CELLS, settle_by
from trajopt.solvers import Status, solve


@pytest.fixture(scope="module")
def mission():
    """Fig 5.8's mission cut to three optimisations (steady score)."""
    return solve(load_problem("adaptive_moderate", ["algorithm.duration=450.0"]))


@pytest.fixture(scope="module")
def montecarlo():
    """Three missions of the shipped Fig 5.10/5.11 file, two optimisations each."""
    p = load_problem("adaptive_montecarlo", ["algorithm.duration=300.0", "montecarlo.missions=3", "solver.cache_dir=\"\""])
    return solve(p, n_jobs=1, backend="sequential")


def _failed(validation) -> set[str]:
    return {c.name for c in validation.verdict.failed}


def _with_details(result, **fields):
    return dataclasses.replace(result, details=dataclasses.replace(result.details, **fields))


def test_solved_mission_passes(mission):
    v = validate(mission)
    assert v.passed, v.verdict.reasons()
    names = {c.name for c in v.verdict.checks}
    assert names == {"estimate_error_cells", "objective_recomputed", "infeasible_under_truth_fraction", "chi_settled"}
    assert [(c.figure, c.holds) for c in v.reproduction] == [("5.8", True), ("5.8", True)]
    assert v.summary["objective_engine"] == "numpy"
    assert mission.with_validation(v).status is Status.FEASIBLE


def test_tampered_estimate_fails(mission):
    est = mission.details.estimates.copy()
    est[-1, 0] += 3 * ESTIMATE_CELLS * 2.0  # r_max cells are 2 wide
    v = validate(_with_details(mission, estimates=est))
    assert _failed(v) == {"estimate_error_cells"}
    failed = mission.with_validation(v)
    assert failed.status is Status.VALIDATION_FAILED and "estimate_error_cells" in failed.message


def test_tampered_formation_fails(mission):
    """A reported χ that is not the one the mission chose does not reproduce the objective."""
    x = {**mission.x, "center_distance": mission.x["center_distance"] + 20.0}
    v = validate(dataclasses.replace(mission, x=x))
    assert "objective_recomputed" in _failed(v)


def test_tampered_objective_fails(mission):
    v = validate(dataclasses.replace(mission, objective=mission.objective * 1.5))
    assert _failed(v) == {"objective_recomputed"}


def test_unsettled_formations_fail(mission):
    chi = mission.details.chi.copy()
    chi[-2, 0] += 0.5 * 30.0  # the second-to-last formation half an r_max away from the last
    v = validate(_with_details(mission, chi=chi))
    assert _failed(v) == {"chi_settled"}
    assert settle_by(len(chi)) == 2


def test_infeasible_formations_fail(mission):
    feasible = mission.details.feasible_true.copy()
    feasible[1:] = False
    v = validate(_with_details(mission, feasible_true=feasible))
    assert _failed(v) == {"infeasible_under_truth_fraction"}


def test_transient_score_is_not_held_to_settling():
    r = solve(load_problem("adaptive_moderate", ["algorithm.duration=300.0", "algorithm.scoring=\"transient\""]))
    v = validate(r)
    assert "chi_settled" not in {c.name for c in v.verdict.checks}
    assert v.passed, v.verdict.reasons()


def test_montecarlo_passes(montecarlo):
    v = validate(montecarlo)
    assert v.passed, v.verdict.reasons()
    # where the missions settle is the reference's claim: the record, not the design verdict
    assert {c.name for c in v.verdict.checks} == {"estimate_within_cells_fraction"}
    assert [c.figure for c in v.reproduction] == ["5.11"] * 3
    claims = {c.claim.split(" (")[0]: c for c in v.reproduction}
    assert claims["mean optimal |c0| → r_max"].holds
    radius = claims["radius → r_max, biased below r_max"]
    assert not radius.holds and radius.measured < 0.75  # the shipped steady score settles at 0.27 r_max
    assert v.summary["missions"] == 3 and len(v.summary["iterations"]) == 2


def test_montecarlo_with_wrong_estimates_fails(montecarlo):
    rows = [dataclasses.replace(r, estimates=r.estimates + np.array([0.0, 0.2, 0.0])) for r in montecarlo.details]
    v = validate(dataclasses.replace(montecarlo, details=rows))
    assert _failed(v) == {"estimate_within_cells_fraction"}


def test_montecarlo_away_from_r_max_fails(montecarlo):
    rows = [dataclasses.replace(r, chi=r.chi * np.array([3.0, 1.0])) for r in montecarlo.details]
    v = validate(dataclasses.replace(montecarlo, details=rows))
    assert not [c for c in v.reproduction if "|c0| → r_max" in c.claim][0].holds
    assert v.passed  # a claim that does not hold is "not reproduced", not a design failure
