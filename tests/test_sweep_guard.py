"""A sweep's output is its own: a different sweep into the same ``--out`` is refused (exit 2,
one line naming ``--out`` and ``--force``), ``--force`` replaces it, and the same sweep resumes.
Each variant records the workers of the run that computed it; the report lists failed checks."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import xarray as xr

from trajopt.app.cli import EXIT_INPUT, EXIT_OK, main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    """A two-candidate Fig 5.4 file: each variant takes well under a second once compiled."""
    text = (ROOT / "problems" / "rankine_circle_center.toml").read_text()
    path = tmp_path_factory.mktemp("problems") / "fig54_small.toml"
    path.write_text(re.sub(r"center_distance = \{[^}]*\}", "center_distance = { start = 25.0, stop = 30.0, num = 2 }", text))
    return path


def _sweep(problem: Path, out: Path, grid: str, *extra: str) -> int:
    return main(["sweep", str(problem), "--grid", grid, "--out", str(out), "--quiet", *extra])


def _variants(out: Path) -> int:
    with xr.open_dataset(out, engine="h5netcdf") as ds:
        return int(ds["objective"].size)


def test_a_different_sweep_is_refused_force_replaces_it_and_the_same_sweep_resumes(small, tmp_path, capsys):
    out = tmp_path / "s_sweep.nc"
    assert _sweep(small, out, "flow.v_max=0.5,0.6,0.7") == EXIT_OK
    assert _variants(out) == 3
    capsys.readouterr()
    before = out.read_bytes()

    assert _sweep(small, out, "flow.v_max=0.5,0.6") == EXIT_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0] and "--force" in err[0] and "different sweep" in err[0], err
    assert out.read_bytes() == before  # the 3-variant dataset is untouched

    assert _sweep(small, out, "flow.v_max=0.5,0.6,0.7") == EXIT_OK  # the same sweep: resumed from its checkpoints
    assert "3 from checkpoints" in capsys.readouterr().out

    assert _sweep(small, out, "flow.v_max=0.5,0.6", "--force") == EXIT_OK
    assert _variants(out) == 2


def test_a_different_problem_file_into_the_same_out_is_refused(small, tmp_path, capsys):
    out = tmp_path / "p_sweep.nc"
    assert _sweep(small, out, "flow.v_max=0.5,0.6") == EXIT_OK
    capsys.readouterr()
    other = tmp_path / "other.toml"
    other.write_text(small.read_text().replace("mu = 0.8", "mu = 0.7"))
    assert _sweep(other, out, "flow.v_max=0.5,0.6") == EXIT_INPUT
    assert "--out" in capsys.readouterr().err


def test_each_variant_records_its_workers_and_the_report_lists_failed_checks(small, tmp_path):
    from trajopt.app.sweep.report import failed_checks_table
    from trajopt.app.sweep.run import run_sweep

    out = tmp_path / "w_sweep.nc"
    outcome = run_sweep(small, ["flow.v_max=0.5,0.6"], out=out, progress=False)
    assert [r["workers"] for r in outcome.rows] == [1, 1]
    saved = [json.loads(p.read_text())["row"] for p in sorted(outcome.written["checkpoints"].glob("*.json"))]
    assert [r["workers"] for r in saved] == [1, 1] and all("failed_checks" in r for r in saved)
    page = (outcome.written["report"]).read_text()
    assert "Failed checks per variant" in page and "workers per computed variant" in page
    failing = outcome.rows[0] | {"passed": 0.0, "failed_checks": ["objective_finite"]}
    fake = type(outcome)(outcome.dataset, outcome.plan, [failing, outcome.rows[1]], 0, 1, "loky", 0.0)
    table = failed_checks_table(fake)
    assert "objective_finite = " in table and table.count("<tr>") == 2  # the header and the one failing variant
