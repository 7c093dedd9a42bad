"""The problem-file reference (docs/problem-files.md) is generated from the study dataclasses and up to date."""

from __future__ import annotations

import dataclasses
import re
import typing
from pathlib import Path

from trajopt.problems import STUDIES
from trajopt.app.report.reference import _unit_meaning, field_rows, problem_file_reference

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


def test_every_field_of_every_study_has_a_row_with_type_default_unit_and_meaning():
    """Every dataclass field of every study (nested tables included) has its row, and the row its
    unit and meaning from a ``# [unit] meaning`` comment beside the field."""
    text = DOC.read_text(encoding="utf-8")
    missing = []
    for study in STUDIES.values():
        assert f"## `{study.name}`" in text
        rows = {r.path: r for r in field_rows(study.problem)}
        for path in _paths(study.problem):
            assert f"| `{path}` |" in text, f"{study.name}: {path} missing"
            row = rows[path]
            assert row.type and row.default
            if not (row.unit and row.meaning):
                missing.append(f"{study.name}: {path}")
        for path, row in rows.items():
            if row.type == "table" and not row.meaning:
                missing.append(f"{study.name}: [{path}] (table)")
    assert not missing, ("fields without a `# [unit] meaning` comment beside them in the dataclass: "
                         + ", ".join(missing))


def _table_rows(text: str) -> list[tuple[str, list[str]]]:
    """``(study, cells)`` of every row of every field table of the page."""
    out, study = [], ""
    for line in text.splitlines():
        if line.startswith("## "):
            study = line[3:]
        elif line.startswith("|") and not line.startswith("|---"):
            out.append((study, [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]))
    return out


def test_no_table_row_has_an_empty_cell():
    rows = _table_rows(DOC.read_text(encoding="utf-8"))
    headers = [cells for _, cells in rows if cells[0] == "field"]
    assert len(headers) == len(STUDIES)
    assert all(h == ["field", "type", "default", "accepted", "unit", "meaning"] for h in headers)
    empty = [f"{study}: {cells[0]}" for study, cells in rows if len(cells) != 6 or any(not c for c in cells)]
    assert not empty, "rows with an empty cell: " + ", ".join(empty)


def test_the_unit_and_meaning_convention():
    assert _unit_meaning("[m] radius of maximum wind") == ("m", "radius of maximum wind")
    assert _unit_meaning("[-] a flag") == ("—", "a flag")
    assert _unit_meaning("[(m/s)·cm] circulation") == ("(m/s)·cm", "circulation")
    assert _unit_meaning("radius of maximum wind (m)") == ("", "")  # not the convention: empty cells
    assert _unit_meaning("[m]") == ("", "")  # a unit without a meaning


def test_a_comment_on_any_line_of_a_field_written_over_several_lines_counts():
    from trajopt.problems.lateral_line_loop.problem import LateralLineLoop

    row = next(r for r in field_rows(LateralLineLoop) if r.path == "scenario")
    assert row.unit == "—" and row.meaning.startswith("the loop or map run")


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
    own, _, _ = duration.partition("with the other defaults")
    assert own.endswith("> 0 s; ")  # the field's own range comes first, then the cross-field rule
    assert "closed_loop_transient" not in rows["validation.closed_loop_seeds"].accepted
