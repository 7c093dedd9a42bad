"""Reports: a run folder holds everything its page shows; ``trajopt report DIR...`` rebuilds and
combines pages from those files; ``trajopt report --reproductions`` indexes each figure's target
beside the measured checks and skips up-to-date runs."""

from __future__ import annotations

import json
import re
import shutil
import tomllib
from pathlib import Path

import pytest

from trajopt.app.cli import EXIT_INPUT, EXIT_OK, main
from trajopt.app.report.index import combine, rebuild
from trajopt.app.report.page import read_run
from trajopt.app.report.provenance import PACKAGES, find_seeds
from trajopt.app.report.reproductions import reproduction_files, run_reproductions, up_to_date
from trajopt.app.report.targets import BUILTIN, expand_figures, figures_of, parse_targets, targets_for
from trajopt.app.report.toml_text import dumps

ROOT = Path(__file__).resolve().parents[1]
SMALL = "decision.center_distance={start=25.0, stop=30.0, num=2}"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """One small Fig 5.4 run written by ``trajopt run`` (two candidates, validated)."""
    out = tmp_path_factory.mktemp("runs") / "fig54"
    assert main(["run", "rankine_circle_center", "--quiet", "--out", str(out), "--set", SMALL]) == EXIT_OK
    return out


def _sections(page: str) -> list[str]:
    return re.findall(r"<h2>(.*?)</h2>", page)


def test_run_folder_holds_everything_the_page_shows(run_dir):
    assert {"index.html", "result.json", "run.json", "problem.toml", "map.nc"} <= {p.name for p in run_dir.iterdir()}
    run = json.loads((run_dir / "run.json").read_text())
    assert set(PACKAGES) <= set(run["versions"]) and run["versions"]["numpy"] != "not installed"
    assert run["overrides"] == [SMALL] and run["method"] == "grid" and len(run["problem_sha256"]) == 64
    problem = tomllib.loads((run_dir / "problem.toml").read_text())
    assert problem["decision"]["center_distance"] == {"start": 25.0, "stop": 30.0, "num": 2}  # overrides applied
    page = (run_dir / "index.html").read_text()
    assert _sections(page) == ["Result", "Validation verdict", "Reproduction record", "Figures", "Details",
                               "Solver statistics", "Problem", "Provenance", "Files"]
    doc = json.loads((run_dir / "result.json").read_text())
    for check in doc["validation"]["checks"]:  # every check of the verdict is on the page
        assert f"<th>{check['name']}</th>" in page
    for caption, name in run["figures"]:
        assert f"src='{name}'" in page and (run_dir / name).is_file()
    assert "casadi" in page and "[decision.center_distance]" in page and "seed" in page


def test_every_check_of_the_verdict_has_a_row(run_dir):
    """A check left out of the page's verdict table is caught: rows are counted against result.json."""
    page = (run_dir / "index.html").read_text()
    checks = json.loads((run_dir / "result.json").read_text())["validation"]["checks"]
    rows = re.findall(r"<tr class='(passed|failed)'><th>", page)
    assert len(rows) == len(checks) >= 3


def test_rebuild_gives_the_same_page_from_the_saved_files(run_dir, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    before = (copy / "index.html").read_text()
    (copy / "index.html").unlink()
    assert main(["report", str(copy)]) == EXIT_OK
    assert (copy / "index.html").read_text() == before


def test_a_report_without_run_json_still_rebuilds(run_dir, tmp_path):
    """A folder written before run.json existed: figures found by name, provenance marked absent."""
    copy = tmp_path / "old"
    shutil.copytree(run_dir, copy)
    (copy / "run.json").unlink()
    (copy / "problem.toml").unlink()
    page = rebuild(copy).read_text()
    assert "predates run.json" in page and "not saved with this report" in page
    assert page.count("<img") == len(list(copy.glob("*.png")))
    assert "href='run.json'" not in page


def test_combine_copies_runs_into_one_self_contained_folder(run_dir, tmp_path):
    other = tmp_path / "fig54"
    shutil.copytree(run_dir, other)
    out = tmp_path / "combined"
    assert main(["report", str(run_dir), str(other), "--out", str(out)]) == EXIT_OK
    index = (out / "index.html").read_text()
    assert sorted(p.name for p in out.iterdir()) == ["fig54", "fig54-2", "index.html", "overlay.png"]
    for href in re.findall(r"href='([^']+)'", index):
        assert not re.match(r"^[a-z]+:|^/", href) and (out / href).is_file()
    assert index.count("passed") >= 2


def test_the_combined_index_tells_the_runs_apart(run_dir, tmp_path):
    """A column per --set field and per decision that differs between the runs (the field every run
    sets alike, and a decision they all reach, are left out), a dash where a run keeps the file's value."""
    def variant(name: str, overrides: list[str], x: dict) -> Path:
        folder = tmp_path / name
        shutil.copytree(run_dir, folder)
        run = json.loads((folder / "run.json").read_text())
        run["overrides"] = overrides
        (folder / "run.json").write_text(json.dumps(run))
        result = json.loads((folder / "result.json").read_text())
        result["x"] = x
        (folder / "result.json").write_text(json.dumps(result))
        return folder

    same = "decision.radius=10.0"
    runs = [variant("base", [same], {"center_distance": 28.0, "radius": 10.0}),
            variant("r40", [same, "flow.r_max=40"], {"center_distance": 37.0, "radius": 10.0}),
            variant("weak", [same, "flow.v_max=0.5"], {"center_distance": 26.0, "radius": 10.0})]
    out = tmp_path / "combined"
    assert main(["report", *map(str, runs), "--out", str(out)]) == EXIT_OK
    index = (out / "index.html").read_text()
    heads = re.findall(r"<th>([^<]*)</th>", index)
    assert heads[-3:] == ["set flow.r_max", "set flow.v_max", "x center_distance"]
    assert "set decision.radius" not in heads and "x radius" not in heads
    rows = [re.findall(r"<td>(.*?)</td>", r) for r in re.findall(r"<tr>(.*?)</tr>", index)[1:]]
    assert [r[-3:] for r in rows] == [["—", "—", "28"], ["40", "—", "37"], ["—", "0.5", "26"]]
    assert "<img src='overlay.png'" in index and (out / "overlay.png").is_file()
    from trajopt.app.report.index import run_labels

    assert run_labels([read_run(r) for r in runs], ["base", "r40", "weak"]) == \
        ["base", "r40 (flow.r_max=40)", "weak (flow.v_max=0.5)"]  # the legend: what each run overrides alone


def test_the_overlay_draws_each_runs_objective_map_and_its_choice(run_dir, tmp_path):
    """Runs whose maps share one varying decision: one curve per run, the map's own values (log10
    when they span decades), and a dot on the design each run chose; labelled axes and a legend."""
    import numpy as np
    import xarray as xr

    from trajopt.app.report.overlay import draw_overlay

    folders = []
    for k, scale in enumerate((1.0, 30.0)):
        folder = tmp_path / f"run{k}"
        shutil.copytree(run_dir, folder)
        with xr.open_dataset(folder / "map.nc", engine="h5netcdf") as ds:
            ds = ds.load()
        ds["unobservability_index"] = ds["unobservability_index"] * scale
        (folder / "map.nc").unlink()
        ds.to_netcdf(folder / "map.nc", engine="h5netcdf")
        folders.append(folder)
    runs = [read_run(f) for f in folders]
    fig, caption = draw_overlay(runs, folders, ["base", "x30"])
    ax = fig.axes[0]
    curves = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-"]
    assert [ln.get_label() for ln in curves] == ["base", "x30"]
    xi = xr.open_dataset(folders[0] / "map.nc", engine="h5netcdf")["unobservability_index"].squeeze().values
    log10 = ax.get_ylabel().startswith("log10")
    assert log10 == (xi.max() / xi.min() > 10)  # this two-candidate map does not span a decade: linear
    np.testing.assert_allclose(curves[0].get_ydata(), np.log10(xi) if log10 else xi)
    np.testing.assert_allclose(curves[1].get_ydata(), curves[0].get_ydata() + np.log10(30.0) if log10
                               else 30.0 * curves[0].get_ydata())
    dots = [ln for ln in ax.get_lines() if ln.get_marker() == "o"]
    chosen = runs[0].result["x"]["center_distance"]
    assert len(dots) == 2 and all(d.get_xdata()[0] == chosen for d in dots)
    assert ax.get_xlabel() and ax.get_ylabel() and ax.get_legend().get_texts()
    assert "one curve per run" in caption


def test_the_overlay_falls_back_to_each_runs_objective_against_the_field_that_differs(run_dir, tmp_path):
    """Runs without a map (or with maps of different shapes): the objective of each run against the
    one numeric --set field they vary, sorted by it; a run with no finite objective is left out and named."""
    from trajopt.app.report.overlay import draw_overlay

    folders = []
    for name, v_max, objective in (("b", 0.7, 3.0), ("a", 0.5, 2.0), ("c", 0.9, None)):
        folder = tmp_path / name
        shutil.copytree(run_dir, folder)
        (folder / "map.nc").unlink()
        run = json.loads((folder / "run.json").read_text())
        run["overrides"] = [f"flow.v_max={v_max}"]
        (folder / "run.json").write_text(json.dumps(run))
        result = json.loads((folder / "result.json").read_text())
        result["objective"] = objective
        (folder / "result.json").write_text(json.dumps(result))
        folders.append(folder)
    fig, caption = draw_overlay([read_run(f) for f in folders], folders, ["b", "a", "c"])
    (line,) = fig.axes[0].get_lines()
    assert list(line.get_xdata()) == [0.5, 0.7] and list(line.get_ydata()) == [2.0, 3.0]
    assert fig.axes[0].get_xlabel() == "--set flow.v_max" and "Left out (no finite objective): c" in caption


@pytest.mark.parametrize("args, needle", [
    (["report"], "DIR"),
    (["report", "no/such/folder"], "not a report folder"),
    (["report", "--only", "x"], "--reproductions"),
    (["report", "--reproductions", "--only", "no_such_file"], "matches no reproduction"),
    (["report", "--reproductions", "some/dir"], "not both"),
])
def test_bad_report_arguments_are_one_line(args, needle, capsys):
    assert main(args) == EXIT_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


def test_a_folder_that_is_not_a_run_is_refused(tmp_path, capsys):
    (tmp_path / "result.json").write_text("[1, 2]")
    assert main(["report", str(tmp_path)]) == EXIT_INPUT
    assert "not a trajopt result" in capsys.readouterr().err


def test_problem_toml_round_trips():
    from trajopt.problems import load_problem
    from trajopt.problems.spec import read_toml
    from trajopt.app.report.toml_text import plain

    for name in ("rankine_circle_center", "prototype_slots", "wake_observability", "adaptive_moderate"):
        table = read_toml(ROOT / "problems" / f"{name}.toml")
        assert tomllib.loads(dumps(table)) == table
        built = plain(load_problem(ROOT / "problems" / f"{name}.toml"))
        assert tomllib.loads(dumps(built))["study"] == table["study"]
    assert tomllib.loads(dumps({"a": float("inf"), "b": {"c": [1, 2]}, "d": None})) == {"a": float("inf"), "b": {"c": [1, 2]}}


def test_seeds_are_found_anywhere_in_the_table():
    assert find_seeds({"seed": 3, "estimator": {"first_seed": 0, "seeds": 2}, "x": {"seed": True}}) == \
        {"seed": 3, "estimator.first_seed": 0}


# --- reproductions ---------------------------------------------------------------------------

def test_figure_numbers_and_targets():
    assert expand_figures("5.10–5.11") == ["5.10", "5.11"]
    assert expand_figures("7.7–7.9") == ["7.7", "7.8", "7.9"]
    assert expand_figures("5.9/5.11") == ["5.9", "5.11"]
    rows = parse_targets("| figure | setting | what must hold |\n|---|---|---|\n"
                         "| 5.4 | radius 10 | ξ = ∞ for |c0| < 20; minimum at |c0|* ≈ 28 |\n")
    assert rows[0].figure == "5.4" and rows[0].must_hold == "ξ = ∞ for |c0| < 20; minimum at |c0|* ≈ 28"
    assert [t.figure for t in targets_for(["5.11"], list(BUILTIN))] == ["5.10–5.11"]


def test_every_reproduction_file_has_a_target_row():
    reps = reproduction_files()
    assert len(reps) >= 20
    names = {r.name for r in reps}
    assert {"rankine_circle_center", "rankine_circle_map", "prototype_slots"} <= names
    assert "guidance_comparison" not in names and "calibration_bootstrap" not in names  # not a figure
    for r in reps:
        assert targets_for(list(r.figures), list(BUILTIN)), f"{r.name} names Fig {r.figures}, which has no target"


def test_builtin_targets_match_the_reference_when_it_is_beside_the_checkout():
    ref = ROOT.parent / "shared" / "reference" / "targets.md"
    if not ref.is_file():
        pytest.skip(f"no reference targets at {ref}")
    assert parse_targets(ref.read_text()) == list(BUILTIN), (
        "the reference's targets changed: update trajopt.app.report.targets.BUILTIN from parse_targets(targets.md)")


@pytest.fixture
def small_problems(tmp_path) -> Path:
    """A folder with a two-candidate Fig 5.4 reproduction and a file that is not a reproduction."""
    d = tmp_path / "problems"
    d.mkdir()
    text = (ROOT / "problems" / "rankine_circle_center.toml").read_text()
    text = re.sub(r"center_distance = \{[^}]*\}", "center_distance = { start = 25.0, stop = 30.0, num = 2 }", text)
    (d / "fig54_small.toml").write_text(text)
    (d / "not_a_figure.toml").write_text("# A question of our own\n" + text.split("\n", 2)[2])
    return d


def test_reproductions_index_target_beside_measured_and_skip_up_to_date(small_problems, tmp_path, capsys):
    out = tmp_path / "repro"
    args = ["report", "--reproductions", "--problems", str(small_problems), "--out", str(out), "--quiet"]
    assert main([*args, "--only", "fig54_*"]) == EXIT_OK
    first = capsys.readouterr().out
    assert "reproduction 1/1: fig54_small (Fig 5.4)" in first and "up to date" not in first
    index = (out / "index.html").read_text()
    assert "minimum at |c0|* ≈ 28" in index  # the target from the reference
    doc = json.loads((out / "fig54_small" / "result.json").read_text())
    for check in doc["validation"]["checks"]:  # beside every measured check
        assert f"{check['name']} = " in index
    assert ">pass<" in index and "href='fig54_small/index.html'" in index
    assert "not_a_figure" not in index
    assert up_to_date(out / "fig54_small", small_problems / "fig54_small.toml")
    stamp = (out / "fig54_small" / "run.json").stat().st_mtime_ns
    assert main(args) == EXIT_OK  # rerun: skipped, page rewritten
    assert "fig54_small (Fig 5.4): up to date" in capsys.readouterr().out
    assert (out / "fig54_small" / "run.json").stat().st_mtime_ns == stamp
    (small_problems / "fig54_small.toml").write_text((small_problems / "fig54_small.toml").read_text() + "\n")
    assert not up_to_date(out / "fig54_small", small_problems / "fig54_small.toml")  # edited: runs again


def test_a_pass_over_a_subset_still_indexes_every_reproduction(small_problems, tmp_path):
    """Files outside --only appear as run by an earlier pass (kept) or not run yet."""
    (small_problems / "other_fig.toml").write_text((small_problems / "fig54_small.toml").read_text())
    ran = []

    def solve(rep, folder):
        ran.append(rep.name)
        shutil.copytree(_fake_run(tmp_path), folder)

    out = tmp_path / "r"
    run_reproductions(out, only=["fig54_small"], problems_dir=small_problems, solve=solve)
    index = (out / "index.html").read_text()
    assert ran == ["fig54_small"] and "other_fig" in index and "not run yet" in index
    page, outcomes = run_reproductions(out, only=["other_*"], problems_dir=small_problems, solve=solve)
    assert ran == ["fig54_small", "other_fig"] and [o.reproduction.name for o in outcomes] == ["other_fig"]
    assert "not run yet" not in page.read_text() and "earlier pass" in page.read_text()


def _fake_run(tmp_path: Path) -> Path:
    """A minimal run folder (result.json with a passed verdict, run.json, index.html)."""
    folder = tmp_path / "fake_run"
    if not folder.exists():
        folder.mkdir()
        (folder / "result.json").write_text(json.dumps({"study": "formation_selection", "status": "optimal", "message": "",
                                                        "x": {}, "objective": 1.0, "stats": {}, "validation": {
                                                            "passed": True, "checks": [{"name": "c", "value": 0.0,
                                                                                        "tolerance": 1.0, "kind": "at_most",
                                                                                        "passed": True}]}}))
        (folder / "run.json").write_text(json.dumps({"problem_sha256": "0" * 64, "versions": {"trajopt": "0"}}))
        (folder / "index.html").write_text("<!doctype html><title>x</title>")
    return folder


def test_a_failing_reproduction_is_listed_and_the_others_still_run(small_problems, tmp_path, capsys):
    from trajopt.errors import ProblemValueError

    calls = []

    def solve(rep, folder):
        calls.append(rep.name)
        raise ProblemValueError("flow.r_max", "made to fail")

    bad = small_problems / "another_fig.toml"
    bad.write_text((small_problems / "fig54_small.toml").read_text())
    page, outcomes = run_reproductions(tmp_path / "r", problems_dir=small_problems, solve=solve)
    assert calls == ["another_fig", "fig54_small"]
    assert [o.state for o in outcomes] == ["error", "error"]
    assert page.read_text().count("FAIL") == 2 and "made to fail" in page.read_text()


def test_a_reproduction_that_crashes_is_recorded_with_its_exception(small_problems, tmp_path):
    """Not only trajopt's own errors: an unexpected exception in one file is listed and the pass goes on."""
    calls = []

    def solve(rep, folder):
        calls.append(rep.name)
        if rep.name == "another_fig":
            raise AttributeError("no attribute 'renewal_rate'")
        shutil.copytree(_fake_run(tmp_path), folder)

    (small_problems / "another_fig.toml").write_text((small_problems / "fig54_small.toml").read_text())
    page, outcomes = run_reproductions(tmp_path / "r", problems_dir=small_problems, solve=solve)
    assert calls == ["another_fig", "fig54_small"]
    assert [o.state for o in outcomes] == ["error", "ran"]
    assert outcomes[0].message == "AttributeError: no attribute 'renewal_rate'"
    assert "AttributeError: no attribute" in page.read_text()


def test_ctrl_c_inside_compiled_code_stops_the_reproductions(small_problems, tmp_path):
    """An interrupt that surfaces as SystemError (raised in compiled code) is not recorded as one file's error."""
    import pytest

    def solve(rep, folder):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("returned a result with an exception set") from exc

    (small_problems / "another_fig.toml").write_text((small_problems / "fig54_small.toml").read_text())
    with pytest.raises(SystemError):
        run_reproductions(tmp_path / "r", problems_dir=small_problems, solve=solve)


def test_figures_of_reads_the_opening_comment(tmp_path):
    f = tmp_path / "x.toml"
    for first, figs in [("# Fig 6.4(d-f) (§6.5.1): formation", ["6.4"]), ("# Figs 7.5–7.6: nine", ["7.5", "7.6"]),
                        ("# Fig 6.2, physically sized wake: Gamma_L = 0.05", ["6.2"]), ("# Comparison (§6.5.2)", []),
                        ("study = 'x'", [])]:
        f.write_text(first + "\n")
        assert figures_of(f) == figs, first


def _build_backend():
    import importlib.util

    spec = importlib.util.spec_from_file_location("trajopt_build", ROOT / "trajopt" / "_build" / "trajopt_build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _git_head() -> str:
    import subprocess

    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True,
                          check=True).stdout.strip()
    dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                           capture_output=True, text=True, check=True).stdout.strip()
    return head + ("+changes" if dirty else "")


def test_the_source_commit_is_the_checkouts_and_the_build_backend_records_it(tmp_path):
    """In a checkout the run records its commit (it used to record none: the root was looked for one
    folder too low); the build backend writes the same commit for a wheel, and nothing outside a
    checkout (a stale file removed)."""
    from trajopt.app.report.provenance import INSTALLED_COMMIT, source_commit

    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    backend = _build_backend()
    assert source_commit() == _git_head() == backend.checkout_commit(ROOT)
    assert backend.COMMIT_FILE == ROOT / "trajopt" / INSTALLED_COMMIT
    stale = tmp_path / "pkg" / "trajopt" / INSTALLED_COMMIT
    stale.parent.mkdir(parents=True)
    stale.write_text("deadbeef\n")
    assert backend.record_commit(stale) is None and not stale.exists()


@pytest.mark.slow
def test_a_wheel_carries_the_commit_it_was_built_from(tmp_path):
    """``pip wheel .`` (isolated build, setuptools from the registry): the wheel holds
    trajopt/_source_commit.txt with the checkout's commit, which an installed trajopt reports."""
    import subprocess
    import sys
    import zipfile

    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", str(ROOT), "-w", str(tmp_path)],
                   check=True, capture_output=True, timeout=600)
    (wheel,) = tmp_path.glob("trajopt-*.whl")
    assert zipfile.ZipFile(wheel).read("trajopt/_source_commit.txt").decode().strip() == _git_head()
