"""The two verdicts, named apart: the design verdict (the design flies as claimed) and the
reproduction record (the reference's claims, each holding or not).

* :class:`trajopt.verdict.Claim` and its serialisation; ``result.json["reproduction"]``;
* an empty design verdict is a failure; ``at_most`` and ``at_least`` compare the stated way;
* the fixed claim checks fail on a plausible wrong value (Fig 5.11's radius, Fig 7.12's diameter
  bias, §6.5.2's convergence ratio) and hold on the right one;
* ``trajopt report --reproductions`` counts a claim that does not hold as "not reproduced",
  apart from design failures.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from trajopt.verdict import Check, Claim, Validation, Verdict, at_least, at_most, claim_from, holds

ROOT = Path(__file__).resolve().parents[1]


# --- Claim and the record -------------------------------------------------------------------

def test_claim_to_dict_has_the_record_schema_and_plain_values():
    c = Claim("4.6", "the estimate of h0 converges to the truth", np.bool_(False),
              {"h0": np.float64(7.83), "cells": np.int64(3)}, np.float32(0.25))
    d = c.to_dict()
    assert list(d) == ["figure", "claim", "holds", "measured", "tolerance"]
    assert d == {"figure": "4.6", "claim": "the estimate of h0 converges to the truth", "holds": False,
                 "measured": {"h0": 7.83, "cells": 3}, "tolerance": 0.25}
    assert type(d["holds"]) is bool and type(d["measured"]["h0"]) is float and type(d["measured"]["cells"]) is int
    json.dumps(d)  # JSON-ready
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.holds = True  # type: ignore[misc]


def test_claim_from_a_check_carries_its_value_bound_and_direction():
    assert claim_from("5.4", "x", at_most("a", 0.3, 1.0)).to_dict() == {
        "figure": "5.4", "claim": "x", "holds": True, "measured": 0.3, "tolerance": "<= 1"}
    c = claim_from("6.2", "y", at_least("b", 5.0, 6.0))
    assert not c.holds and c.measured == 5.0 and c.tolerance == ">= 6"
    assert claim_from("4.3", "z", holds("c", False)).tolerance == "holds"


def test_validation_keeps_the_record_apart_from_the_design_verdict():
    record = (Claim("5.11", "radius → r_max", False, 0.27, "in [0.75, 1)"),)
    v = Validation(Verdict((at_most("ok", 0.0, 1.0),)), {"a": 1}, reproduction=record)
    assert v.passed and v.reproduced is False  # a claim that does not hold leaves the design verdict alone
    assert "reproduction" not in v.to_dict() and "5.11" not in json.dumps(v.to_dict())
    assert v.reproduction_dicts() == [record[0].to_dict()]
    assert Validation(Verdict((at_most("ok", 0.0, 1.0),))).reproduced is None
    assert Validation(Verdict(()), reproduction=[record[0]]).reproduction == record  # a list becomes a tuple


def test_result_json_holds_the_record_under_reproduction(tmp_path):
    from trajopt.app.report.writer import write_report
    from trajopt.solvers import Status
    from trajopt.solvers.result import Result

    record = (Claim("7.12", "slight over-estimate", True, 2.45, "in [0.5, 3.57]"),
              Claim("6.4", "filter converges", False, {"time": math.inf}, "<= 10"))
    v = Validation(Verdict((at_most("ok", 0.0, 1.0),)), {"s": 1.0}, reproduction=record)
    result = Result(Status.FEASIBLE, "done", x={"a": 1.0}, objective=1.0).with_validation(v)
    write_report(result, tmp_path / "run")
    doc = json.loads((tmp_path / "run" / "result.json").read_text())
    assert doc["validation"]["passed"] is True and "reproduction" not in doc["validation"]
    assert doc["reproduction"] == [
        {"figure": "7.12", "claim": "slight over-estimate", "holds": True, "measured": 2.45, "tolerance": "in [0.5, 3.57]"},
        {"figure": "6.4", "claim": "filter converges", "holds": False, "measured": {"time": "inf"}, "tolerance": "<= 10"}]


# --- the design verdict can fail ------------------------------------------------------------

def test_an_empty_verdict_is_a_failure():
    """No check made is not a pass: a validation that forgot its checks fails the run."""
    from trajopt.solvers import Status
    from trajopt.solvers.result import Result

    assert not Verdict(()).passed
    assert Verdict(()).reasons() == ["no check was made"]
    failed = Result(Status.OPTIMAL, "ok").with_validation(Validation(Verdict(())))
    assert failed.status is Status.VALIDATION_FAILED and "no check was made" in failed.message


def test_checks_compare_the_stated_way():
    assert at_most("e", 0.5, 1.0).passed and not at_most("e", 1.5, 1.0).passed
    assert at_least("n", 21, 20).passed and not at_least("n", 19, 20).passed
    assert not at_most("e", math.inf, 10.0).passed and not at_most("e", math.nan, 10.0).passed
    assert not at_least("n", math.nan, 0.0).passed


# --- the fixed claims fail on a plausible wrong value ---------------------------------------

def test_fig_5_11_radius_claim_fails_on_the_smallest_candidate_radius():
    """"radius → r_max, biased below r_max": the shipped 0.27 does not hold (it passed "at most 1");
    a radius stuck at the smallest candidate (2/30) does not either; 0.9 holds; 1.05 is not below."""
    from trajopt.problems.adaptive.validate import radius_claim

    assert not radius_claim(0.27).holds and radius_claim(0.27).measured == 0.27
    assert not radius_claim(2.0 / 30.0).holds
    assert radius_claim(0.9).holds
    assert not radius_claim(1.05).holds
    assert radius_claim(0.9).figure == "5.11" and radius_claim(0.9).tolerance == "in [0.75, 1)"


def test_fig_7_12_over_estimate_claim_fails_on_a_wrong_diameter_bias():
    """Measured +2.45 cm with d = 5.87, w = 9.44 cm holds; no bias (0), an under-estimate and an
    over-estimate beyond the deflected street's width do not (the old check, bias >= 0, passed 0
    and 10 alike)."""
    from trajopt.problems.lateral_line_loop.low_re import over_estimate_claim

    d, w, lo = 5.87, 9.44, 0.5
    assert over_estimate_claim(2.45, d, w, lo).holds
    for wrong in (0.0, 0.2, -1.0, 5.0, 10.0):
        assert not over_estimate_claim(wrong, d, w, lo).holds, wrong


def test_guidance_comparison_claim_is_in_the_record_not_the_design_verdict():
    """§6.5.2 measured on the shipped 20 seeds: median ratio 1.67, level set faster on 59 %:
    the claim does not hold; a ratio of 2.5 on 80 % does; an infinite median does not."""
    from trajopt.problems.levelset_guidance.validate import CLAIM, comparison_claim

    q = {"median_rhc_over_levelset": 1.67, "fraction_levelset_faster": 0.59, "seeds_both_converged": 17}
    c = comparison_claim(q)
    assert not c.holds and c.claim == CLAIM and c.figure == "§6.5.2" and c.measured["median_rhc_over_levelset"] == 1.67
    assert comparison_claim({**q, "median_rhc_over_levelset": 2.5, "fraction_levelset_faster": 0.8}).holds
    assert not comparison_claim({**q, "median_rhc_over_levelset": math.inf, "fraction_levelset_faster": 0.8}).holds


def test_fig_6_4_deviation_claim_reads_the_paired_path_lengths():
    """Fig 6.4's "the level-set path deviates less": it holds when the level-set median length
    over the straight distance is below the receding-horizon one and the level-set path is the
    shorter on most seeds; a longer median, a shorter median on only half the seeds, or no
    paired seed does not. Measured (``guidance_comparison``, 20 seeds): at the refuelling slot 1.64 < 2.39
    wingspans on every seed (holds); at Fig 6.4's slot 4.79 > 3.25, shorter on 35 % (does not)."""
    from trajopt.problems.levelset_guidance.validate import deviation_claim

    straight = 2.0
    ls = {0: 2.2, 1: 2.4, 2: 2.6, 3: 5.0}
    rh = {0: 3.0, 1: 3.0, 2: 3.0, 3: 3.0}
    c = deviation_claim({"levelset": ls, "receding_horizon": rh}, straight)
    assert c.holds and c.figure == "6.4"
    assert c.measured["levelset"] == pytest.approx(2.5 / straight) and c.measured["fraction_shorter"] == 0.75
    assert not deviation_claim({"levelset": rh, "receding_horizon": ls}, straight).holds  # the comparison reversed
    minority = {0: 2.9, 1: 3.5, 2: 3.6, 3: 3.7}  # median 3.55 > 3, shorter on one seed
    assert not deviation_claim({"levelset": minority, "receding_horizon": rh}, straight).holds
    assert not deviation_claim({"levelset": {9: 1.0}, "receding_horizon": rh}, straight).holds  # no paired seed
    half = {0: 2.0, 1: 2.1, 2: 3.1, 3: 3.2}  # median 2.6 < 3 but shorter on only half the seeds
    assert not deviation_claim({"levelset": half, "receding_horizon": rh}, straight).holds


# --- the reproductions pass counts claims apart ---------------------------------------------

def _run_folder(folder: Path, *, passed: bool, claims: list[dict]) -> None:
    folder.mkdir(parents=True)
    (folder / "result.json").write_text(json.dumps({
        "study": "formation_selection", "status": "optimal" if passed else "validation_failed", "message": "",
        "x": {}, "objective": 1.0, "stats": {},
        "validation": {"passed": passed, "checks": [{"name": "c", "value": 0.0 if passed else 2.0, "tolerance": 1.0,
                                                     "kind": "at_most", "passed": passed}]},
        "reproduction": claims}))
    (folder / "run.json").write_text(json.dumps({"problem_sha256": "0" * 64, "versions": {"trajopt": "0"}}))
    (folder / "index.html").write_text("<!doctype html><title>x</title>")


def test_a_claim_that_does_not_hold_is_counted_not_reproduced(tmp_path):
    """Four synthetic reproductions: design passed with every claim holding; design passed with
    one claim that does not hold (not reproduced, not a pass of the reproduction); design failed
    with its claim holding; no claim checked."""
    from trajopt.app.report.reproductions import (NO_CLAIM, NOT_REPRODUCED, REPRODUCED, count_outcomes,
                                                  reproduction_word, run_reproductions)

    problems = tmp_path / "problems"
    problems.mkdir()
    for name in ("a_holds", "b_not_reproduced", "c_design_failed", "d_no_claim"):
        (problems / f"{name}.toml").write_text("# Fig 5.4: synthetic\nstudy = 'formation_selection'\n")
    good = {"figure": "5.4", "claim": "minimum at 28", "holds": True, "measured": 28.0, "tolerance": "<= 1"}
    bad = {"figure": "5.4", "claim": "ξ = ∞ up to 20", "holds": False, "measured": 18.0, "tolerance": ">= 20"}
    spec = {"a_holds": (True, [good]), "b_not_reproduced": (True, [good, bad]), "c_design_failed": (False, [good]),
            "d_no_claim": (True, [])}

    def solve(rep, folder):
        passed, claims = spec[rep.name]
        _run_folder(folder, passed=passed, claims=claims)

    out = tmp_path / "r"
    page, outcomes = run_reproductions(out, problems_dir=problems, solve=solve)
    assert [o.state for o in outcomes] == ["ran"] * 4
    words = {o.reproduction.name: reproduction_word(json.loads((out / o.reproduction.name / "result.json").read_text()))
             for o in outcomes}
    assert words == {"a_holds": REPRODUCED, "b_not_reproduced": NOT_REPRODUCED, "c_design_failed": REPRODUCED,
                     "d_no_claim": NO_CLAIM}
    counts = count_outcomes(outcomes, out)
    assert counts["design passed"] == 3 and counts["design failed"] == 1
    assert counts[REPRODUCED] == 2 and counts[NOT_REPRODUCED] == 1 and counts[NO_CLAIM] == 1
    text = page.read_text()
    assert "1 not reproduced" in text and "1 design failures" in text and "3 of 4 reproductions pass the design" in text
    assert "NOT REPRODUCED" in text and "does not hold" in text and "ξ = ∞ up to 20" in text
    assert text.count("<b>holds</b>") == 3  # one holding claim each in a, b and c
    row_b = text[text.index("b_not_reproduced/index.html"):text.index("c_design_failed/index.html")]
    assert ">pass<" in row_b and "NOT REPRODUCED" in row_b  # the design passes; the reproduction does not


def test_shipped_reproduction_files_are_still_found():
    """The reproductions pass keeps its file selection (the record changes no file's status)."""
    from trajopt.app.report.reproductions import reproduction_files

    names = {r.name for r in reproduction_files()}
    assert {"splay_estimated_flow", "formation_flight_levelset", "station_holding_low_re", "adaptive_montecarlo"} <= names
    assert "guidance_comparison" not in names
