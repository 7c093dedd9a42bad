"""The problem-file reference (docs/problem-files.md) is generated from the study dataclasses and up to date."""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path

from trajopt.problems import STUDIES
from trajopt.app.report.reference import field_rows, problem_file_reference

DOC = Path(__file__).resolve().parents[1] / "docs" / "problem-files.md"


def _paths(cls: type, prefix: str = "") -> list[str]:
    out = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        path = f"{prefix}.{f.name}" if prefix else f.name
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp) and tp.__name__ != "GridSpec":
            out += _paths(tp, path)
        else:
            out.append(path)
    return out


def test_the_committed_reference_is_the_generated_one():
    generated = problem_file_reference()
    assert DOC.read_text(encoding="utf-8") == generated, (
        "docs/problem-files.md is out of date: run `trajopt docs problem-files > docs/problem-files.md`")


def test_every_field_of_every_study_has_a_row_with_type_and_default():
    text = DOC.read_text(encoding="utf-8")
    for study in STUDIES.values():
        assert f"## `{study.name}`" in text
        rows = {r.path: r for r in field_rows(study.problem)}
        for path in _paths(study.problem):
            assert f"| `{path}` |" in text, f"{study.name}: {path} missing"
            assert rows[path].type and rows[path].default


def test_ranges_are_read_from_the_validation():
    from trajopt.problems.formation.problem import FlowSpec, Vehicles

    rows = {r.path: r for r in field_rows(Vehicles, "vehicles")}
    assert rows["vehicles.n"].accepted.startswith("must be >= 1")
    flow = {r.path: r for r in field_rows(FlowSpec, "flow")}
    assert "> 0" in flow["flow.r_max"].accepted and flow["flow.psi"].accepted == "any number"


def test_a_cross_field_rule_names_the_field_whose_check_refused():
    """A probe refused by another field's rule (transient < duration) is shown as that field's, not as this range."""
    from trajopt.problems.sensor.problem import ValidationSpec

    rows = {r.path: r for r in field_rows(ValidationSpec, "validation")}
    duration = rows["validation.closed_loop_duration"].accepted
    assert "`validation.closed_loop_transient`: must be shorter than closed_loop_duration" in duration
    assert duration.startswith("must be > 0 s;")
    assert "closed_loop_transient" not in rows["validation.closed_loop_seeds"].accepted
