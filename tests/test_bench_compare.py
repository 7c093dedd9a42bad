"""``trajopt bench --compare``: two runs compared entry by entry (no timing is asserted here).

The runs are synthetic documents in the shape ``trajopt bench --json`` prints, so the verdicts
depend on the numbers written in them only; the deliberately slowed entry sleeps for a time far
longer than its unslowed twin takes, so its verdict does not depend on the machine's speed.
"""

from __future__ import annotations

import json
import time

import pytest

from trajopt.app.bench import compare as cmp
from trajopt.app.bench import core
from trajopt.app.cli import main

MACHINE = {"cpu": "Test CPU", "cores": 2}


def _entry(seconds: float, load: float, **extra) -> dict:
    return {"seconds": seconds, "entry_load_average_1min": [load, load], "machine": MACHINE, **extra}


def _run(**entries: dict) -> dict:
    return dict(entries)


def _status(rows, name):
    return next(r for r in rows if r.name == name).status


def test_an_entry_slower_at_the_same_load_fails_naming_it():
    saved = _run(a=_entry(1.0, 0.3), b=_entry(2.0, 0.3))
    new = _run(a=_entry(1.5, 0.3), b=_entry(2.0, 0.3))
    rows = cmp.compare_runs(saved, new, tolerance=0.2)
    assert _status(rows, "a") == "slower" and _status(rows, "b") == "ok"
    assert next(r for r in rows if r.name == "a").ratio == pytest.approx(1.5)
    assert cmp.exit_status(rows) == 1
    text = cmp.format_comparison(rows)
    assert "slower: a" in text and "1.50" in text


def test_unchanged_runs_pass():
    saved = _run(a=_entry(1.0, 0.3), b=_entry(2.0, 0.4))
    rows = cmp.compare_runs(saved, json.loads(json.dumps(saved)))
    assert {r.status for r in rows} == {"ok"} and cmp.exit_status(rows) == 0


def test_within_the_tolerance_passes_and_the_tolerance_is_a_flag_value():
    saved, new = _run(a=_entry(1.0, 0.3)), _run(a=_entry(1.15, 0.3))
    assert cmp.exit_status(cmp.compare_runs(saved, new, tolerance=0.2)) == 0
    assert cmp.exit_status(cmp.compare_runs(saved, new, tolerance=0.1)) == 1


def test_different_loads_are_not_comparable_and_do_not_pass_silently():
    saved, new = _run(a=_entry(1.0, 0.3)), _run(a=_entry(3.0, 4.0))
    rows = cmp.compare_runs(saved, new)
    assert _status(rows, "a") == "not comparable"
    assert cmp.exit_status(rows) == 0 and cmp.exit_status(rows, strict=True) == 1
    text = cmp.format_comparison(rows)
    assert "not comparable" in text and "1 not comparable" in text


def test_the_load_rule():
    assert cmp.loads_comparable(0.2, 0.9)[0]            # both idle
    assert cmp.loads_comparable(5.0, 5.4)[0]            # within the margin
    assert not cmp.loads_comparable(0.3, 4.0)[0]
    assert not cmp.loads_comparable(None, 0.3)[0]
    assert cmp.entry_load({"entry_load_average_1min": [0.4, 1.3]}) == 1.3


def test_missing_entries_are_reported_on_both_sides():
    saved = _run(a=_entry(1.0, 0.3), gone=_entry(1.0, 0.3))
    new = _run(a=_entry(1.0, 0.3), added=_entry(1.0, 0.3), untimed={"entry_load_average_1min": [0.3, 0.3]})
    saved["untimed"] = _entry(1.0, 0.3)
    rows = cmp.compare_runs(saved, new)
    assert _status(rows, "gone") == "missing" and _status(rows, "added") == "missing"
    assert _status(rows, "untimed") == "missing"
    assert "not in the new run" in next(r for r in rows if r.name == "gone").reason
    assert cmp.exit_status(rows) == 0 and cmp.exit_status(rows, strict=True) == 1


def test_other_machines_are_not_comparable():
    saved = _run(a=_entry(1.0, 0.3))
    new = _run(a={**_entry(1.0, 0.3), "machine": {"cpu": "Other CPU", "cores": 2}})
    assert _status(cmp.compare_runs(saved, new), "a") == "not comparable"


def test_rhc_solve_is_compared_on_its_warm_median():
    saved = _run(rhc_solve={"warm_median_seconds": 0.02, "entry_load_average_1min": [0.2, 0.2]})
    new = _run(rhc_solve={"warm_median_seconds": 0.05, "entry_load_average_1min": [0.2, 0.2]})
    row = cmp.compare_runs(saved, new)[0]
    assert row.status == "slower" and row.key == "warm_median_seconds"


def test_normalised_comparison_uses_the_same_run_baseline():
    # twice the time under three times the load, and the same-run baseline twice too: unchanged code
    saved = _run(a=_entry(1.0, 0.3, baseline_seconds=4.0), b=_entry(1.0, 0.3))
    new = _run(a=_entry(2.0, 6.0, baseline_seconds=8.0), b=_entry(1.0, 6.0))
    rows = cmp.compare_runs(saved, new, normalise=True)
    assert _status(rows, "a") == "ok" and next(r for r in rows if r.name == "a").basis == "time / baseline"
    assert _status(rows, "b") == "not comparable"   # no baseline: the load rule
    new["a"]["seconds"] = 3.0                           # the entry alone slower: found whatever the load
    assert _status(cmp.compare_runs(saved, new, normalise=True), "a") == "slower"


def test_run_notes_are_not_entries():
    saved = {"_run": {"note": "load 5"}, "a": _entry(1.0, 0.3)}
    rows = cmp.compare_runs(saved, {"a": _entry(1.0, 0.3)})
    assert [r.name for r in rows] == ["a"]


def test_bad_tolerance_is_refused():
    from trajopt.errors import ProblemValueError

    with pytest.raises(ProblemValueError, match="tolerance"):
        cmp.compare_runs({}, {}, tolerance=-1.0)


# ------------------------------------------------------------------ the command, end to end
def _write(path, doc):
    path.write_text(json.dumps(doc))
    return str(path)


def test_cli_against_a_second_saved_run(tmp_path, capsys):
    saved = _write(tmp_path / "saved.json", _run(a=_entry(1.0, 0.3), b=_entry(2.0, 0.3), c=_entry(1.0, 0.3)))
    slower = _write(tmp_path / "slower.json", _run(a=_entry(1.5, 0.3), b=_entry(2.0, 0.3), c=_entry(1.0, 5.0)))
    same = _write(tmp_path / "same.json", _run(a=_entry(1.0, 0.3), b=_entry(2.0, 0.3), c=_entry(1.0, 0.3)))
    assert main(["bench", "--compare", saved, "--against", slower]) == 1
    out = capsys.readouterr().out
    line_a = next(line for line in out.splitlines() if line.startswith("a "))
    assert "slower" in line_a and "1.50" in line_a and "0.3" in line_a
    assert "not comparable" in next(line for line in out.splitlines() if line.startswith("c "))
    assert main(["bench", "--compare", saved, "--against", same]) == 0
    assert main(["bench", "--compare", saved, "--against", slower, "--tolerance", "0.6"]) == 0
    assert main(["bench", "--compare", saved, "--against", slower, "--tolerance", "0.6", "--strict"]) == 1
    capsys.readouterr()
    assert main(["bench", "--compare", saved, "--against", slower, "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["exit"] == 1 and {r["name"]: r["status"] for r in doc["comparison"]}["a"] == "slower"


def test_cli_refuses_bad_documents_and_stray_flags(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2]")
    assert main(["bench", "--compare", str(bad)]) == 2
    assert "--compare" in capsys.readouterr().err
    assert main(["bench", "--tolerance", "0.3", "no_such_benchmark"]) == 2
    assert "go with --compare" in capsys.readouterr().err


_NAP = {"seconds": 0.02}


def _toy() -> dict:
    """A tiny entry: ``seconds`` of one nap of ``_NAP['seconds']``."""
    t0 = time.perf_counter()
    time.sleep(_NAP["seconds"])
    return {"seconds": time.perf_counter() - t0}


def test_a_deliberately_slowed_entry_fails_the_comparison(tmp_path, capsys, monkeypatch):
    """Save a run of a registered toy entry, slow the entry down, run the comparison: exit 1 naming it."""
    monkeypatch.setitem(core.REGISTRY, "toy_nap", _toy)
    monkeypatch.setattr(core, "load_average", lambda: 0.1)  # the test is about the entry, not the machine's load
    monkeypatch.setitem(_NAP, "seconds", 0.02)
    assert main(["bench", "--json", "toy_nap"]) == 0
    saved = tmp_path / "saved.json"
    saved.write_text(capsys.readouterr().out)
    monkeypatch.setitem(_NAP, "seconds", 0.5)   # 25 times the nap: far past any tolerance and any jitter
    assert main(["bench", "--compare", str(saved)]) == 1
    out = capsys.readouterr().out
    assert "slower: toy_nap" in out
    monkeypatch.setitem(_NAP, "seconds", 0.02)
    # unchanged: the comparison passes (a generous tolerance so a busy machine's jitter on a 20 ms nap cannot fail it)
    assert main(["bench", "--compare", str(saved), "--tolerance", "5"]) == 0
    assert "1 ok" in capsys.readouterr().out


def test_an_entry_that_is_no_longer_registered_is_reported_missing(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(core, "load_average", lambda: 0.1)
    saved = _write(tmp_path / "saved.json", {"no_such_entry_any_more": _entry(1.0, 0.1)})
    assert main(["bench", "--compare", saved]) == 0
    out = capsys.readouterr().out
    assert "missing" in out and "not in the new run" in out
    assert main(["bench", "--compare", saved, "--strict"]) == 1


def test_table_reads_the_reference_run():
    """docs/bench/reference.json is a saved run the table is generated from (one row per entry)."""
    from pathlib import Path

    from trajopt.app.bench.table import markdown_table

    path = Path(__file__).resolve().parents[1] / "docs" / "bench" / "reference.json"
    doc = json.loads(path.read_text(encoding="utf-8"))
    table = markdown_table(doc)
    entries = [k for k in doc if not k.startswith("_")]
    assert entries and all(f"| `{name}` |" in table for name in entries)
    assert "load" in doc["_run"]["note"]
    rhc = next(line for line in table.splitlines() if line.startswith("| `rhc_solve`"))
    assert rhc.split(" | ")[1].strip()   # its warm median fills the seconds column


def test_a_shipped_entry_runs_in_its_own_interpreter(monkeypatch):
    """An entry of trajopt's own bench modules runs in a fresh interpreter (its time independent of
    what ran before it in this process): the child's report comes back whole, and this process's
    entry function is never called."""
    from trajopt.app.bench.child import run_in_child

    calls = []
    monkeypatch.setitem(core.REGISTRY, "grid_filter_3d", _module_entry(calls))
    report = run_in_child("grid_filter_3d")
    assert not calls and report["seconds"] > 0 and "machine" in report and "peak_rss_mb" in report


def _module_entry(calls):
    def entry():
        calls.append(1)
        return {"seconds": 0.0}

    entry.__module__ = "trajopt.app.bench.estimation"  # as the shipped entry's own module
    return entry
