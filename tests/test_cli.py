"""End to end: the `trajopt` command writes result.json, map.nc, figures and a page."""

import json
import subprocess
import sys

import pytest
import xarray as xr

from trajopt.app.cli import main


def test_run_writes_the_report(tmp_path):
    out = tmp_path / "fig54"
    code = main(["run", "problems/rankine_circle_center.toml", "--out", str(out),
                 "--set", "decision.center_distance={start=20.0, stop=40.0, num=5}"])
    assert code == 0
    doc = json.loads((out / "result.json").read_text())
    assert {"study", "status", "message", "x", "objective", "stats"} <= set(doc)
    assert doc["study"] == "formation_selection" and doc["status"] == "optimal"
    assert doc["x"] == {"center_distance": 30.0, "radius": 10.0} or doc["x"]["center_distance"] in (25.0, 30.0)
    assert doc["validation"]["passed"] is True
    assert {c["name"] for c in doc["validation"]["checks"]} >= {"objective_recomputed", "final_formation_error"}
    ds = xr.open_dataset(out / "map.nc", engine="h5netcdf")
    assert "center_distance" in ds.coords and "radius" in ds.coords
    assert {"unobservability_index", "condition_number", "trace", "log_det"} <= set(ds.data_vars)
    ds.close()
    assert (out / "index.html").read_text().count("<img") >= 2
    assert (out / "unobservability_index.png").stat().st_size > 1000


def test_set_overrides_change_the_problem(tmp_path):
    out = tmp_path / "r40"
    code = main(["run", "rankine_circle_center", "--out", str(out), "--no-validate",
                 "--set", "flow.r_max=40", "--set", "decision.center_distance={start=30.0, stop=45.0, num=4}"])
    assert code == 0
    doc = json.loads((out / "result.json").read_text())
    assert doc["x"]["center_distance"] in (35.0, 40.0)


@pytest.mark.parametrize("args, needle", [
    (["run", "problems/rankine_circle_center.toml", "--set", "flow.r_max=-1"], "flow.r_max"),
    (["run", "problems/rankine_circle_center.toml", "--set", "flow.nope=1"], "flow.nope"),
    (["run", "no/such/file.toml"], "no such problem file"),
    (["run", "rankine_circle_centre"], "did you mean 'rankine_circle_center'"),
    (["sweep", "holand_circle_map", "--grid", "flow.b=1,2"], "did you mean 'holland_circle_map'"),
    (["bench", "no_such_benchmark"], "unknown benchmark"),
    (["run", "problems/rankine_circle_center.toml", "--set", "steering.gain=inf"], "steering.gain"),
    (["run", "rankine_circle_center", "--method", "ipopt", "--n-jobs", "2"], "n_jobs"),
    (["run", "rankine_circle_center", "--method", "milp"], "solver.method"),
])
def test_bad_input_exits_nonzero_with_one_line(args, needle):
    proc = subprocess.run([sys.executable, "-m", "trajopt.app.cli", *args], capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in proc.stderr


def test_every_shipped_problem_file_has_a_title():
    """The report's page title is the file's ``title`` (the study key otherwise)."""
    from trajopt.problems import load_problem, problem_files

    untitled = [name for name in problem_files() if not load_problem(name).title.strip()]
    assert untitled == []


def test_bad_toml_is_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("study = \n")
    proc = subprocess.run([sys.executable, "-m", "trajopt.app.cli", "run", str(bad)], capture_output=True, text=True)
    assert proc.returncode == 2 and "not valid TOML" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_list_shows_shipped_files(capsys):
    assert main(["list"]) == 0
    assert "rankine_circle_center" in capsys.readouterr().out


def test_benchmark_entries_are_registered():
    from trajopt.app import bench

    names = set(bench.available())
    assert {"rankine_map", "grid_filter_3d", "grid_filter_4d", "particle_filter", "adaptive_mission",
            "montecarlo_400"} <= names


def test_bench_table_is_generated_from_a_saved_run(tmp_path, capsys, monkeypatch):
    """``trajopt bench --json`` then ``--table``: every entry a row with its numbers and the load around it."""
    import json

    from trajopt.app.bench import core

    monkeypatch.setitem(core.REGISTRY, "toy", lambda: {"seconds": 0.5, "cpu_seconds": 0.75, "baseline": "a | loop",
                                                        "baseline_seconds": 2.0, "ratio": 4.0})
    assert main(["bench", "--json", "toy"]) == 0
    saved = tmp_path / "bench.json"
    saved.write_text(capsys.readouterr().out)
    doc = json.loads(saved.read_text())
    assert doc["toy"]["entry_cpu_seconds"] >= 0 and len(doc["toy"]["entry_load_average_1min"]) == 2
    assert main(["bench", "--table", str(saved)]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("| `toy`"))
    cells = [c.strip() for c in row.strip("|").split(" | ")]
    assert cells[:6] == ["`toy`", "0.5", "0.75", "a \\| loop", "2", "4"]
    assert out.startswith("Machine: ") and "cores" in out.splitlines()[0]
    saved.write_text("[1, 2]")
    assert main(["bench", "--table", str(saved)]) == 2


def test_run_a_placement_file_prints_angle_lists(tmp_path, capsys):
    code = main(["run", "single_sensor_metrics", "--out", str(tmp_path / "single")])
    assert code == 0
    out = capsys.readouterr().out
    assert "flow_sensors_deg=[" in out
    doc = json.loads((tmp_path / "single" / "result.json").read_text())
    assert doc["study"] == "sensor_placement" and isinstance(doc["x"]["flow_sensors_deg"], list)


def test_failed_validation_is_a_failed_run(tmp_path, monkeypatch, capsys):
    """A solver answer whose objective the closed loop does not reproduce ends with status
    validation_failed, the failed check on stderr and exit code 3."""
    import dataclasses

    import trajopt.solvers
    from trajopt.solvers.grid import solve_grid
    from trajopt.app.cli import EXIT_VALIDATION

    def tampered(problem, **options):
        r = solve_grid(problem, **options)
        return dataclasses.replace(r, objective=r.objective * 0.5)

    monkeypatch.setitem(trajopt.solvers.METHODS, "grid", ((trajopt.solvers.GridProblem, tampered),))
    out = tmp_path / "tampered"
    code = main(["run", "rankine_circle_center", "--out", str(out),
                 "--set", "decision.center_distance={start=25.0, stop=30.0, num=2}"])
    assert code == EXIT_VALIDATION
    err = capsys.readouterr().err
    assert "validation failed" in err and "objective_recomputed" in err
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "validation_failed" and doc["validation"]["passed"] is False
    assert "FAILED" in (out / "index.html").read_text()


def test_list_names_the_studies_and_what_each_file_answers(capsys):
    from trajopt.problems import STUDIES, problem_files

    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in STUDIES:
        assert name in out
    for name, path in problem_files().items():
        first = path.read_text().splitlines()[0]
        assert first.startswith("#"), f"{path.name} must open with a comment naming its figure or question"
        assert name in out


def test_rerun_replaces_the_report_as_a_whole(tmp_path):
    """A stale file of an earlier run into the same folder does not survive the next run."""
    out = tmp_path / "again"
    grid = ["--set", "decision.center_distance={start=25.0, stop=30.0, num=2}", "--no-validate"]
    assert main(["run", "rankine_circle_center", "--out", str(out), *grid]) == 0
    (out / "map_with_subsets.png").write_bytes(b"stale")
    assert main(["run", "rankine_circle_center", "--out", str(out), *grid]) == 0
    assert not (out / "map_with_subsets.png").exists()
    assert (out / "result.json").exists() and (out / "index.html").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["again"], "no temporary folder is left beside it"


def test_a_report_that_fails_while_writing_leaves_the_previous_one(tmp_path, monkeypatch):
    from trajopt.app.report import writer

    out = tmp_path / "kept"
    out.mkdir()
    (out / "result.json").write_text('{"status": "optimal"}')

    def broken(result, out_dir):
        (out_dir / "half.png").write_bytes(b"half")
        raise RuntimeError("figure failed")

    class Done:
        map = None
        problem = None

        def to_dict(self):
            return {}

    with pytest.raises(RuntimeError, match="figure failed"):
        writer.write_report(Done(), out, figures=broken)
    assert sorted(p.name for p in out.iterdir()) == ["result.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept"]


def test_a_name_resolves_from_the_current_directory_first(tmp_path, monkeypatch, capsys):
    """An edited copy in ./problems/ wins over the installed file, and the run says which it used."""
    from trajopt.problems import PROBLEM_DIR

    local = tmp_path / "problems"
    local.mkdir()
    text = (PROBLEM_DIR / "rankine_circle_center.toml").read_text()
    text = text.replace("center_distance = { start = 0.0, stop = 80.0, num = 81 }",
                        "center_distance = { start = 40.0, stop = 45.0, num = 2 }")
    (local / "rankine_circle_center.toml").write_text(text)
    monkeypatch.chdir(tmp_path)
    assert main(["run", "rankine_circle_center", "--no-validate", "--out", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    assert f"using {local / 'rankine_circle_center.toml'}" in out
    doc = json.loads((tmp_path / "r" / "result.json").read_text())
    assert doc["x"]["center_distance"] in (40.0, 45.0)
    assert main(["list"]) == 0
    assert "rankine_circle_map" in capsys.readouterr().out  # installed files fill in the rest


def _slow_square(x):
    import time

    time.sleep(0.05 * (3 - x % 4))  # later items finish first
    return x * x


class _Terminal:
    """A stderr stand-in that says it is a terminal and keeps what is written."""

    def __init__(self):
        self.text = ""

    def isatty(self):
        return True

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def test_parallel_map_keeps_input_order_and_draws_a_bar_on_a_terminal(monkeypatch):
    from trajopt.parallel import parallel_map

    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    assert parallel_map(_slow_square, range(8), n_jobs=2, backend="loky", desc="missions") == [x * x for x in range(8)]
    assert "missions" in term.text and "/8 [00:0" in term.text and "<00:" in term.text  # count and ETA


def test_no_bar_off_a_terminal_or_when_quiet(monkeypatch, capsys):
    from trajopt.parallel import parallel_map, set_progress

    assert parallel_map(_slow_square, range(4), n_jobs=2, backend="loky", desc="missions") == [0, 1, 4, 9]
    assert capsys.readouterr().err == ""  # pytest's stderr is not a terminal
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    set_progress(False)
    try:
        parallel_map(_slow_square, range(4), desc="missions")
    finally:
        set_progress(True)
    assert term.text == ""


def test_quiet_run_writes_nothing_on_stderr(tmp_path, capsys):
    code = main(["run", "rankine_circle_center", "--quiet", "--no-validate", "--out", str(tmp_path / "q"),
                 "--set", "decision.center_distance={start=25.0, stop=30.0, num=2}"])
    captured = capsys.readouterr()
    assert code == 0 and captured.err == ""
    assert "trajopt: solving formation_selection" in captured.out
    from trajopt.parallel import _PROGRESS

    assert _PROGRESS["enabled"] is True  # --quiet holds for its own run only


def test_sweep_refuses_a_bad_field_before_any_work(capsys, tmp_path):
    assert main(["sweep", "rankine_circle_center", "--grid", "flow.r_mx=1:2:2", "--out", str(tmp_path / "s.nc")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "flow.r_mx" in err[0] and not (tmp_path / "s.nc").exists()
