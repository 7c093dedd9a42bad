"""Sweeps: trajopt.sweep and `trajopt sweep` — grids, seeds, back-ends, resume, report, progress."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

import trajopt
from trajopt.problems import load_problem
from trajopt.app.cli import main

#: a five-candidate Fig 5.4 map: a variant solves and validates in well under a second
FAST = ["decision.center_distance={start=20.0, stop=40.0, num=5}"]
#: rheotaxis with one short seeded run on a coarse filter grid: the seed moves the objective
SEEDED = ["seeds.n=1", "loop.duration=25.0", "filter.U={start=0.01, stop=0.6, num=20}",
          "filter.alpha_deg={start=-15.0, stop=15.0, num=21}"]


@pytest.fixture(scope="module")
def fast_problem():
    return load_problem("rankine_circle_center", FAST)


@pytest.fixture(scope="module")
def seeded_problem():
    return load_problem("rheotaxis", SEEDED)


@pytest.fixture(scope="module")
def loky_sweep(fast_problem):
    """The reference: two variants in this process (loky, one worker)."""
    return trajopt.sweep(fast_problem, grid={"flow.v_max": [0.5, 0.7]}, n_jobs=1)


def _one_line_error(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_the_dataset_has_a_coordinate_per_swept_field_and_the_results_as_variables(loky_sweep, fast_problem):
    from trajopt.app.run import run_study

    ds = loky_sweep
    assert ds["objective"].dims == ("flow.v_max",)
    np.testing.assert_array_equal(ds["flow.v_max"].values, [0.5, 0.7])
    assert {"objective", "passed", "status", "message", "x_center_distance", "x_radius"} <= set(ds.data_vars)
    assert any(v.startswith("check_") for v in ds.data_vars)
    direct = run_study(load_problem("rankine_circle_center", [*FAST, "flow.v_max=0.7"]))
    assert ds["objective"].sel({"flow.v_max": 0.7}).item() == direct.objective
    assert ds["x_center_distance"].sel({"flow.v_max": 0.7}).item() == direct.x["center_distance"]
    assert list(ds["status"].values) == ["optimal", "optimal"] and (ds["passed"].values == 1).all()


def test_seeds_are_a_dimension_and_each_task_gives_the_study_its_seed(seeded_problem):
    """The seed coordinate holds the seeds as given (not their positions), and the cell of seed
    s is the run with the study's seed field set to s."""
    from trajopt.app.run import run_study

    ds = trajopt.sweep(seeded_problem, grid={"loop.gain": [1.0]}, seeds={"seeds.seed": [3, 1]})
    assert ds["objective"].dims == ("loop.gain", "seed") and ds.attrs["seed_field"] == "seeds.seed"
    np.testing.assert_array_equal(ds["seed"].values, [3, 1])
    direct = run_study(load_problem("rheotaxis", [*SEEDED, "loop.gain=1.0", "seeds.seed=1"]))
    assert ds["objective"].sel(seed=1).item() == direct.objective
    assert ds["x_final_state"].sel(seed=1).item() == direct.x["final_state"]
    assert ds["objective"].sel(seed=3).item() != ds["objective"].sel(seed=1).item()


def test_the_seed_fields_are_the_ones_a_problem_file_sets():
    from trajopt.app.sweep.plan import seed_fields

    assert seed_fields(load_problem("adaptive_montecarlo")) == ["algorithm.seed"]
    assert seed_fields(load_problem("refuelling_levelset")) == ["truth.seed"]  # not its derived receding-horizon copy
    assert seed_fields(load_problem("rankine_circle_center")) == []


def test_a_study_without_seeds_is_refused_in_one_line_naming_it(capsys, tmp_path):
    assert main(["sweep", "rankine_circle_center", "--seeds", "0:400", "--grid", "flow.v_max=0.5,0.6",
                 "--out", str(tmp_path / "s.nc")]) == 2
    line = _one_line_error(capsys)
    assert "--seeds" in line and "rankine_circle_center" in line and "formation_selection" in line
    assert not (tmp_path / "s.nc").exists()


@pytest.mark.parametrize("args, option", [
    (["--grid", "flow.v_max=0.4:1.4"], "--grid flow.v_max"),
    (["--grid", "flow.v_max"], "--grid"),
    (["--grid", "flow.v_max=0.4:1.4:0"], "--grid flow.v_max"),
    (["--grid", "flow.v_max=0.5,0.5"], "--grid flow.v_max"),
    (["--grid", "flow.v_max=0.5", "--backend", "spark"], "--backend"),
    (["--grid", "flow.v_max=0.5", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler"),
    (["--grid", "flow.v_max=0.5", "--n-jobs", "0"], "--n-jobs"),
    (["--grid", "flow.v_max=0.5", "--seeds", "a:b"], "--seeds"),
    (["--grid", "flow.v_max=0:1:100000000"], "--grid flow.v_max"),
    (["--grid", "flow.r_mx=1:2:2"], "flow.r_mx"),
    (["--grid", "flow.v_max=-1,0.5"], "flow.v_max"),
    ([], "--grid"),
])
def test_bad_options_exit_2_with_one_line_naming_the_option(args, option, capsys, tmp_path):
    assert main(["sweep", "rankine_circle_center", *args, "--out", str(tmp_path / "s.nc")]) == 2
    assert option in _one_line_error(capsys)
    assert not any(tmp_path.iterdir())


def test_an_unreachable_scheduler_is_one_line(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(sys.modules["trajopt.parallel"], "SCHEDULER_TIMEOUT", "2s")  # the shipped 10 s, shortened for the test
    assert main(["sweep", "rankine_circle_center", "--grid", "flow.v_max=0.5", "--backend", "dask",
                 "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "s.nc")]) == 2
    assert "--scheduler" in _one_line_error(capsys)


def test_n_jobs_is_capped_at_the_tasks_and_the_cores(fast_problem):
    from trajopt.parallel import available_cores, cap_workers
    from trajopt.app.sweep.run import run_sweep

    assert cap_workers(64, 3, cores=2) == 2 and cap_workers(64, 1, cores=8) == 1 and cap_workers(-1, 10, cores=4) == 4
    outcome = run_sweep(fast_problem, {"flow.v_max": [0.6]}, n_jobs=64)
    assert outcome.workers == 1 <= available_cores()


def test_loky_and_a_dask_localcluster_give_identical_datasets(loky_sweep, fast_problem):
    """The same sweep through joblib's dask backend, on a LocalCluster (one in-process worker
    with two threads, reached by its address as --scheduler would be)."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cluster:
        on_dask = trajopt.sweep(fast_problem, grid={"flow.v_max": [0.5, 0.7]}, n_jobs=2, backend="dask",
                                scheduler=cluster.scheduler_address)
    xr.testing.assert_identical(loky_sweep, on_dask)


def test_the_command_line_sweeps_on_loky_and_on_its_own_localcluster_alike(tmp_path):
    """Two variants in this process, then on the LocalCluster `--backend dask` starts (two
    worker processes): the NetCDF files are identical."""
    grid = ["--grid", "flow.v_max=0.5,0.7"]
    loky, dask = tmp_path / "loky.nc", tmp_path / "dask.nc"
    problem = tmp_path / "fast.toml"
    from trajopt.problems import resolve_problem_file

    text = resolve_problem_file("rankine_circle_center").read_text()
    problem.write_text(text.replace("center_distance = { start = 0.0, stop = 80.0, num = 81 }",
                                    "center_distance = { start = 20.0, stop = 40.0, num = 5 }"))
    assert main(["sweep", str(problem), *grid, "--out", str(loky), "--quiet", "--no-report"]) == 0
    assert main(["sweep", str(problem), *grid, "--n-jobs", "2", "--backend", "dask", "--out", str(dask),
                 "--quiet", "--no-report"]) == 0
    a = xr.open_dataset(loky, engine="h5netcdf").load()
    b = xr.open_dataset(dask, engine="h5netcdf").load()
    xr.testing.assert_identical(a, b)
    np.testing.assert_array_equal(a["flow.v_max"].values, [0.5, 0.7])


def test_a_failing_task_is_recorded_and_the_others_finish(fast_problem, monkeypatch, capsys, tmp_path):
    import trajopt.app.run as run_module

    real = run_module.run_study

    def flaky(problem, *args, **kwargs):
        if problem.flow.v_max == 0.7:
            raise RuntimeError("the back-end fell over\nsecond line")
        return real(problem, *args, **kwargs)

    monkeypatch.setattr(run_module, "run_study", flaky)
    from trajopt.app.sweep.run import run_sweep

    outcome = run_sweep(fast_problem, {"flow.v_max": [0.5, 0.7]}, out=tmp_path / "s.nc")
    ds = outcome.dataset
    assert list(ds["status"].values) == ["optimal", "error"]
    assert ds["message"].values[1] == "RuntimeError: the back-end fell over"
    assert np.isnan(ds["objective"].values[1]) and np.isfinite(ds["objective"].values[0])
    assert outcome.failed == [(("flow.v_max=0.7",), "RuntimeError: the back-end fell over")]


def test_the_report_draws_the_swept_quantities_and_counts_statuses(fast_problem, tmp_path):
    from trajopt.app.sweep.run import run_sweep

    outcome = run_sweep(fast_problem, {"flow.v_max": [0.5, 0.7], "decision.radius": [8, 10]}, out=tmp_path / "s.nc")
    page = outcome.written["report"]
    assert page == tmp_path / "s" / "index.html"
    text = page.read_text()
    for name in ("objective_vs_flow_v_max.png", "objective_vs_decision_radius.png", "x_center_distance_vs_flow_v_max.png",
                 "objective_map.png", "status_counts.png"):
        assert f"src='{name}'" in text and (page.parent / name).stat().st_size > 1000
    import re

    for link in re.findall(r"(?:src|href)=['\"]([^'\"]+)['\"]", text):
        assert (page.parent / link).exists(), link
    summary = json.loads((page.parent / "summary.json").read_text())
    assert summary["status"] == {"optimal": 4} and summary["dims"] == {"flow.v_max": 2, "decision.radius": 2}
    xr.testing.assert_identical(xr.open_dataset(page.parent / "sweep.nc", engine="h5netcdf").load(),
                                xr.open_dataset(tmp_path / "s.nc", engine="h5netcdf").load())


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


def test_a_bar_with_eta_on_a_terminal_nothing_off_it_or_when_quiet(fast_problem, monkeypatch, capsys):
    trajopt.sweep(fast_problem, grid={"flow.v_max": [0.5, 0.6]})
    assert capsys.readouterr().err == ""  # pytest's stderr is no terminal
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    trajopt.sweep(fast_problem, grid={"flow.v_max": [0.5, 0.6]})
    assert "variants" in term.text and "/2 [" in term.text and "<" in term.text  # count and ETA
    assert "candidates" not in term.text  # the tasks' own bars are held off under the sweep's
    term.text = ""
    trajopt.sweep(fast_problem, grid={"flow.v_max": [0.5, 0.6]}, progress=False)
    assert term.text == ""


def test_the_command_line_writes_one_stdout_line_per_stage_and_nothing_on_stderr(tmp_path, capsys):
    assert main(["sweep", "rankine_circle_center", "--grid", "decision.center_distance=20,30", "--out",
                 str(tmp_path / "s.nc")]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    lines = captured.out.strip().splitlines()
    assert lines[0].startswith("trajopt: sweeping 2 variants of") and "on 1 worker(s)" in lines[0]
    assert lines[1].startswith("trajopt: writing the sweep's report")
    assert lines[2].startswith(f"wrote {tmp_path / 's.nc'} (2 variants: ")
    assert lines[3] == f"wrote {tmp_path / 's' / 'index.html'}"


def test_identical_for_any_n_jobs_and_checkpointed_by_task_key(tmp_path):
    from trajopt.problems import resolve_problem_file
    import hashlib

    from trajopt.app.sweep.plan import task_key

    grid = ["--grid", "flow.v_max=0.5:0.7:2", "--grid", "decision.radius=8,10"]
    cache = tmp_path / "cache"
    one, two = tmp_path / "one.nc", tmp_path / "two.nc"
    assert main(["sweep", "rankine_circle_center", *grid, "--n-jobs", "1", "--out", str(one),
                 "--cache-dir", str(cache)]) == 0
    a = xr.open_dataset(one, engine="h5netcdf").load()
    assert dict(a.sizes) == {"flow.v_max": 2, "decision.radius": 2}
    np.testing.assert_array_equal(a["x_radius"].values, [[8.0, 10.0], [8.0, 10.0]])
    assert main(["sweep", "rankine_circle_center", *grid, "--n-jobs", "2", "--out", str(two)]) == 0
    xr.testing.assert_identical(a, xr.open_dataset(two, engine="h5netcdf").load())
    digest = hashlib.sha256(resolve_problem_file("rankine_circle_center").read_bytes()).hexdigest()
    key = task_key(digest, ("flow.v_max=0.5", "decision.radius=8"), None)
    doc = json.loads((cache / f"{key}.json").read_text())
    assert doc["row"]["x"]["radius"] == 8.0 and len(list(cache.glob("*.json"))) == 4


def test_the_task_key_changes_with_the_problem_the_overrides_and_the_seed():
    from trajopt.app.sweep.plan import task_key

    base = task_key("p", ("a=1",), 0)
    assert len({base, task_key("q", ("a=1",), 0), task_key("p", ("a=2",), 0), task_key("p", ("a=1",), 1)}) == 4
    assert task_key("p", ("a=1",), 0) == base


def test_a_sweep_killed_with_sigkill_resumes_to_the_uninterrupted_result(tmp_path):
    """Kill a sweep once two variants are checkpointed; the rerun recomputes only the rest and
    its dataset equals an uninterrupted run's."""
    args = ["sweep", "rankine_circle_center", "--grid", "flow.v_max=0.4:0.9:6", "--n-jobs", "1", "--quiet", "--no-report"]
    cache = tmp_path / "cache"
    proc = subprocess.Popen([sys.executable, "-m", "trajopt.app.cli", *args, "--cache-dir", str(cache),
                             "--out", str(tmp_path / "killed.nc")], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while len(list(cache.glob("*.json"))) < 2:
            assert proc.poll() is None and time.monotonic() < deadline, "the sweep ended or stalled"
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    done_before = {p.name: p.stat().st_mtime_ns for p in cache.glob("*.json")}
    assert 2 <= len(done_before) < 6 and not (tmp_path / "killed.nc").exists()
    assert main([*args, "--cache-dir", str(cache), "--out", str(tmp_path / "resumed.nc")]) == 0
    after = {p.name: p.stat().st_mtime_ns for p in cache.glob("*.json")}
    assert len(after) == 6 and all(after[n] == t for n, t in done_before.items()), "a finished variant was recomputed"
    assert not list(cache.glob("*.tmp")), "a partial checkpoint was left"
    assert main([*args, "--out", str(tmp_path / "fresh.nc")]) == 0
    resumed = xr.open_dataset(tmp_path / "resumed.nc", engine="h5netcdf").load()
    fresh = xr.open_dataset(tmp_path / "fresh.nc", engine="h5netcdf").load()
    xr.testing.assert_identical(resumed, fresh)


def test_a_task_holds_every_kind_of_bar_off_and_the_last_one_out_restores_them(monkeypatch):
    import threading

    from trajopt import progress
    from trajopt.parallel import progress_bar, suspended_progress

    monkeypatch.setattr(sys, "stderr", _Terminal())
    assert progress.shown() and not progress_bar(3, "x").disable
    inside, release = threading.Event(), threading.Event()

    def task():
        with suspended_progress():
            inside.set()
            release.wait(5)

    other = threading.Thread(target=task)
    other.start()
    inside.wait(5)
    with suspended_progress():
        assert not progress.shown() and progress_bar(3, "x").disable
    assert not progress.shown()  # the other task is still running
    release.set()
    other.join()
    assert progress.shown() and not progress_bar(3, "x").disable
