"""Level-set guidance study: reproductions of Figs 6.3(c), 6.4(d–f), 6.5(d–f), the seeded comparison
with receding-horizon guidance (§6.5.2), verdicts that fail on broken results, and bad input.

Expected values and their tolerances are in :data:`EXPECTED` (targets.md, Chapter 6 rows, and the
issue's numbers); the shipped problem files are solved once per module.
"""

import dataclasses
import json

import numpy as np
import pytest

from trajopt.problems import load_problem
from trajopt.problems.levelset_guidance.problem import LevelSetSpec, wake_cost_to_go
from trajopt.problems.levelset_guidance.validate import validate
from trajopt.solvers import METHODS, Status
from trajopt.app.cli import main
from trajopt.app.run import run_study
from trajopt.errors import ProblemValueError

#: targets.md (Chapter 6) and the issue, with the tolerance each test states
EXPECTED = {
    # Fig 6.3(c): the path from (1.7, -1.7) reaches (-1.7, -1.7), within one cost-grid cell (4/199 wingspans)
    "c2g_start": (1.7, -1.7),
    "c2g_target": (-1.7, -1.7),
    "cell": 4.0 / 199.0,
    # ... descending J: J rises on no step (the path took no discrete fallback on this map)
    "J_rises": 0,
    # ... and is the optimum of (2.7): the integral of l along it matches J(r0) within 5 %
    "path_cost_rtol": 0.05,
    # ... bending toward observable regions: longer than the straight 3.4 wingspans, at most 2x
    "straight_length": 3.4,
    "max_length_ratio": 2.0,
    # Figs 6.4/6.5(d-f): the slot reached within 0.1 wingspans (the number), estimate within 2 cells
    "slot_tolerance": 0.1,
    "estimate_cells": 2.0,
    # the closed-loop keys the receding-horizon runs carry in result.json
    "closed_loop_keys": ("final_position", "final_estimate", "filter_convergence_time", "control_effort",
                         "slot_miss"),
}


def _failed(validation) -> set[str]:
    return {c.name for c in validation.verdict.failed}


@pytest.fixture(scope="module")
def c2g():
    """Fig 6.3(c), solved and validated."""
    return run_study(load_problem("levelset_cost_to_go"))


@pytest.fixture(scope="module")
def loops():
    """Figs 6.4(d-f) and 6.5(d-f), solved and validated."""
    return {name: run_study(load_problem(name)) for name in ("formation_flight_levelset", "refuelling_levelset")}


@pytest.fixture(scope="module")
def comparison():
    """The comparison on two seeds (the 20-seed run is the slow test), on two workers."""
    return run_study(load_problem("guidance_comparison", ["comparison.runs=2", "comparison.n_jobs=2"]))


# ----------------------------------------------------------------------------- registry
def test_registry_lists_the_levelset_method():
    from trajopt.problems import STUDIES

    assert STUDIES["levelset_guidance"].methods == ("levelset",)
    assert "levelset" in METHODS


# ----------------------------------------------------------------------------- Fig 6.3(c)
def test_fig6_3c_path_descends_J_and_reaches_the_target(c2g):
    assert c2g.status is Status.OPTIMAL, c2g.message
    assert c2g.validation.passed, c2g.validation.verdict.reasons()
    path = c2g.details
    np.testing.assert_allclose(path.path[0], EXPECTED["c2g_start"])
    assert np.linalg.norm(path.path[-1] - EXPECTED["c2g_target"]) <= EXPECTED["cell"]
    s = c2g.validation.summary
    assert s["J_rises"] == EXPECTED["J_rises"] and path.fallbacks == 0
    assert abs(s["path_cost"] - s["J_start"]) <= EXPECTED["path_cost_rtol"] * s["J_start"]
    assert s["J_start"] <= s["straight_cost"]
    assert EXPECTED["straight_length"] < path.length <= EXPECTED["max_length_ratio"] * EXPECTED["straight_length"]


def test_fig6_3c_verdict_fails_on_a_reversed_path(c2g):
    broken = dataclasses.replace(c2g.details, path=c2g.details.path[::-1].copy())
    failed = _failed(validate(dataclasses.replace(c2g, details=broken)))
    assert {"reaches_target", "J_rises"} <= failed


# ----------------------------------------------------------------------------- Figs 6.4/6.5(d-f)
@pytest.mark.parametrize("name", ["formation_flight_levelset", "refuelling_levelset"])
def test_fig6_4_6_5_closed_loop_reaches_the_slot_with_the_estimate(loops, name):
    r = loops[name]
    if name == "refuelling_levelset":
        assert r.status is Status.FEASIBLE, r.message
        assert r.validation.passed, r.validation.verdict.reasons()
    else:  # the filter never converges: test_fig6_4_levelset_filter_never_converges_and_the_design_fails
        assert r.status is Status.VALIDATION_FAILED and _failed(r.validation) == {"filter_converged"}
    claim = r.validation.reproduction[0]
    assert claim.holds and "reaches r_des with the estimate" in claim.claim
    assert claim.figure == ("6.5" if name == "refuelling_levelset" else "6.4")
    _, target = r.problem.endpoints()
    h = r.details.history
    assert np.linalg.norm(h.truth[-1, :2] - target) <= EXPECTED["slot_tolerance"]
    assert np.max(np.abs(h.estimate[-1, :2] - h.truth[-1, :2]) / h.spacing[:2]) <= EXPECTED["estimate_cells"]
    if name == "refuelling_levelset":
        # behind the leader the filter locks on within the first third of the run (1.0-3.4 s
        # over seeds 0-5); at the formation-flight slot (pi/4, 0) it only holds two cells once
        # the follower stops there (y_L wanders 1-3 cells, seeds 0-5), so no convergence time
        # is claimed for it beyond the final estimate's two cells above
        assert r.extra["filter_convergence_time"] <= 5.0
    doc = json.loads(r.to_json())
    for key in EXPECTED["closed_loop_keys"]:
        assert key in doc, key


def test_fig6_4_levelset_filter_never_converges_and_the_design_fails(loops):
    """Fig 6.4(d-f), a finding: the follower reaches the slot (miss 0.007 wingspans) and its final
    estimate is within two cells (1.13), but the filter never stays within one cell of the truth
    (``convergence_cells``) to the end: its convergence time is inf, against the file's
    ``convergence_time_max`` of 10 s. The page used to say "passed" beside that inf; the design
    verdict now fails (exit 3) on ``filter_converged`` alone. Refuelling (Fig 6.5(d-f))
    converges at 2.6 s and passes."""
    r = loops["formation_flight_levelset"]
    check = {c.name: c for c in r.validation.verdict.checks}["filter_converged"]
    assert check.value == np.inf and check.tolerance == 10.0 and not check.passed
    assert r.validation.summary["final_estimate_error_cells"] == pytest.approx(1.129, abs=1e-3)
    assert r.validation.summary["slot_miss"] == pytest.approx(0.00698, abs=1e-4)
    good = {c.name: c for c in loops["refuelling_levelset"].validation.verdict.checks}["filter_converged"]
    assert good.passed and good.value == pytest.approx(2.6)


def test_filter_converged_fails_on_an_infinite_convergence_time(loops, monkeypatch):
    """The check fails when the filter never converges (inf), fed to the refuelling run that passes."""
    r = loops["refuelling_levelset"]
    monkeypatch.setattr(type(r.details), "filter_convergence_time", lambda self, cells=1.0: float("inf"))
    v = validate(r)
    assert _failed(v) == {"filter_converged"}
    assert not [c for c in v.reproduction if "converges" in c.claim][0].holds


def _moved_truth(result, offset):
    """The closed loop with its last command changed so the truth ends ``offset`` away (the
    estimate left where it was), the reported final position consistent with it."""
    h = result.details.history
    dt = float(np.diff(h.piece_times)[-1])
    controls = h.piece_controls.copy()
    controls[-1] -= np.asarray(offset) / dt  # r moves by -u dt
    truth = h.truth.copy()
    truth[-1, :2] += offset
    history = dataclasses.replace(h, piece_controls=controls, truth=truth)
    extra = dict(result.extra, final_position=truth[-1, :2].tolist())
    return dataclasses.replace(result, details=dataclasses.replace(result.details, history=history), extra=extra)


def test_closed_loop_verdict_fails_when_the_truth_misses_the_slot(loops):
    r = loops["refuelling_levelset"]
    failed = _failed(validate(_moved_truth(r, [0.3, 0.0])))
    assert "slot_reached" in failed and "truth_reflown" not in failed


def test_closed_loop_verdict_fails_on_a_tampered_final_position(loops):
    r = loops["formation_flight_levelset"]
    extra = dict(r.extra, final_position=[0.0, 0.0])
    assert "truth_reflown" in _failed(validate(dataclasses.replace(r, extra=extra)))


# ----------------------------------------------------------------------------- comparison
def test_comparison_reports_the_table_and_the_claim(comparison, tmp_path):
    assert comparison.status is Status.FEASIBLE, comparison.message
    assert comparison.validation.passed, comparison.validation.verdict.reasons()
    table = comparison.extra["comparison_table"]
    for law in ("levelset", "receding_horizon"):
        assert table[law]["runs"] == 2
        for key in ("median_filter_convergence_time", "median_slot_miss", "median_path_length",
                    "median_time_high_xi", "median_cycle_seconds"):
            assert key in table[law]
    # the level-set law's cycle is one look-up, the receding-horizon law's one IPOPT solve
    assert table["levelset"]["median_cycle_seconds"] < table["receding_horizon"]["median_cycle_seconds"]
    s = comparison.validation.summary
    assert "twice as fast" in s["claim"] and isinstance(s["claim_holds"], bool)
    claim, deviation = comparison.validation.reproduction  # the claims are the record's, never checks of the design verdict
    assert claim.figure == "§6.5.2" and claim.holds == s["claim_holds"]
    # Fig 6.4's "deviates less", from each run's true path (recomputed here from the traces)
    runs = comparison.details
    start, target = np.asarray(comparison.problem.guidance.start), np.asarray(comparison.problem.guidance.target)
    for law in ("levelset", "receding_horizon"):
        lengths = [np.sum(np.hypot(*np.diff(np.asarray(r["truth"]), axis=0).T)) for r in runs if r["law"] == law]
        assert deviation.measured[law] == pytest.approx(np.median(lengths) / np.linalg.norm(start - target), rel=1e-12)
    assert deviation.holds == (deviation.measured["levelset"] < deviation.measured["receding_horizon"]
                               and deviation.measured["fraction_shorter"] > 0.5)
    assert not any("claim" in c.name for c in comparison.validation.verdict.checks)
    from trajopt.problems.levelset_guidance.figures import figures

    drawn = figures(comparison, tmp_path)
    assert len(drawn) == 2 and all(p.exists() for _, p in drawn)


def test_comparison_does_not_depend_on_n_jobs(comparison):
    serial = run_study(load_problem("guidance_comparison", ["comparison.runs=2", "comparison.n_jobs=1"]))
    skip = ("cycle_seconds",)
    for a, b in zip(serial.extra["runs"], comparison.extra["runs"]):
        assert {k: v for k, v in a.items() if k not in skip} == {k: v for k, v in b.items() if k not in skip}


def test_comparison_verdict_fails_when_a_run_misses_the_slot(comparison):
    runs = [dict(r) for r in comparison.details]
    runs[0]["truth"] = runs[0]["truth"] + np.array([0.5, 0.0])
    failed = _failed(validate(dataclasses.replace(comparison, details=runs)))
    assert f"slot_reached_fraction[{runs[0]['law']}]" in failed


@pytest.mark.slow
def test_comparison_twenty_seeds():
    """The shipped 20-seed comparison: the verdict passes (both laws reach the slot on every seed);
    the claim is reported either way."""
    r = run_study(load_problem("guidance_comparison"))
    assert r.validation.passed, r.validation.verdict.reasons()
    assert r.extra["comparison_table"]["levelset"]["runs"] == 20
    assert isinstance(r.validation.summary["claim_holds"], bool)
    # measured: median ratio 1.67, level set faster on 10 of 17 seeds that converged under both:
    # the design passes and the claim does not hold (the page showed "passed" beside it)
    claim, deviation = r.validation.reproduction
    assert not claim.holds and claim.measured["median_rhc_over_levelset"] == pytest.approx(5 / 3)
    # Fig 6.4's "deviates less" at this (refuelling) slot: median path over straight 1.01 against
    # 1.48, the level-set path the shorter on every seed
    assert deviation.holds and deviation.measured["fraction_shorter"] == 1.0
    assert deviation.measured["levelset"] < 0.75 * deviation.measured["receding_horizon"]


# ----------------------------------------------------------------------------- bad input
def _cli(capsys, *args):
    code = main(["run", *args, "--out", "/tmp/trajopt-levelset-bad"])
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


@pytest.mark.parametrize("override, field", [
    ("guidance.target=[3.0, 0.0]", "guidance.target"),  # outside the grid
    ("levelset.keep_out=[[0.0, 0.0, 0.1]]", "guidance.target"),  # on a masked cell
    ("levelset.target_radius=0.05", "cost.points"),  # with cost.points=20: too coarse for the disc
    ("levelset.gain=-1.0", "levelset.gain"),
    ("levelset.cost_kind=\"sqrt\"", "levelset.cost_kind"),
    ("levelset.keep_out=[[0.0, 0.0]]", "levelset.keep_out"),
    ("comparison.runs=0", "comparison.runs"),
])
def test_bad_input_is_one_line_naming_the_field(capsys, override, field):
    extra = ["--set", "cost.points=20"] if field == "cost.points" else []
    code, err = _cli(capsys, "refuelling_levelset", "--set", override, *extra)
    assert code == 2 and len(err) == 1, err
    assert f"{field}:" in err[0], err[0]


@pytest.mark.parametrize("name", ["levelset_cost_to_go", "refuelling_levelset"])
def test_a_start_that_cannot_reach_the_target_is_infeasible(capsys, name):
    start = "[1.7, -1.7]" if name == "levelset_cost_to_go" else "[-0.8, 1.4]"
    y, z = json.loads(start)
    code = main(["run", name, "--set", f"levelset.keep_out=[[{y}, {z}, 0.1]]", "--out", "/tmp/trajopt-levelset-bad"])
    out = capsys.readouterr().out
    assert code == 1
    assert "infeasible: the target is unreachable from r0" in out


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_a_cost_with_zeros_nan_or_negatives_names_cost(bad):
    axis = np.linspace(-2.0, 2.0, 20)
    xi = np.ones((20, 20))
    xi[3, 4] = bad
    with pytest.raises(ProblemValueError) as err:
        wake_cost_to_go(axis, xi, np.array([0.1, 0.1]), LevelSetSpec())
    assert err.value.field == "cost"
