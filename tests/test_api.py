"""The public Python API (``trajopt.load/solve/run/sweep/write_report/studies``) and the one
import namespace, as a user meets them in a folder of their own."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import trajopt
from trajopt.errors import ProblemValueError

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "problems" / "rankine_circle_center.toml"


def _python(code: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize("name", ["problems", "solvers"])
def test_only_trajopt_is_importable(name, tmp_path):
    """``pip install .`` installs one top-level name: the studies and back-ends live under it."""
    out = _python(f"import {name}", tmp_path)
    assert out.returncode != 0 and "ModuleNotFoundError" in out.stderr
    assert _python(f"import trajopt.{name}", tmp_path).returncode == 0


def test_a_users_own_problems_folder_does_not_shadow_trajopt(tmp_path):
    """From a folder holding its own ``problems/mine.toml`` the API runs the user's file."""
    (tmp_path / "problems").mkdir()
    (tmp_path / "problems" / "mine.toml").write_text(SHIPPED.read_text())
    code = ("import json, trajopt\n"
            "r = trajopt.run(trajopt.load('problems/mine.toml', overrides=['flow.r_max=40']))\n"
            "print(json.dumps({'status': r.status.value, 'x': r.x, 'passed': r.validation.verdict.passed}))\n")
    out = _python(code, tmp_path)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got == {"status": "optimal", "x": {"center_distance": 37.0, "radius": 10.0}, "passed": True}


def test_load_resolves_a_name_like_the_command_line(tmp_path, monkeypatch):
    """A name is ``./problems/NAME.toml`` first, then the shipped file of that name."""
    local = tmp_path / "problems"
    local.mkdir()
    (local / "rankine_circle_center.toml").write_text(SHIPPED.read_text().replace("r_max = 30.0", "r_max = 35.0"))
    monkeypatch.chdir(tmp_path)
    assert trajopt.load("rankine_circle_center").flow.r_max == 35.0
    monkeypatch.chdir(ROOT / "tests")
    assert trajopt.load("rankine_circle_center").flow.r_max == 30.0
    assert trajopt.load("rankine_circle_center", overrides=("flow.r_max=12.5",)).flow.r_max == 12.5
    with pytest.raises(ProblemValueError, match="flow.r_max"):
        trajopt.load("rankine_circle_center", overrides=["flow.r_max=-1"])


def test_solve_does_not_validate_and_run_does(tmp_path):
    problem = trajopt.load("rankine_circle_center", overrides=["flow.r_max=40"])
    solved = trajopt.solve(problem)
    assert solved.validation is None and solved.x == {"center_distance": 37.0, "radius": 10.0}
    ran = trajopt.run(problem)
    assert ran.x == solved.x and ran.objective == pytest.approx(solved.objective, rel=1e-12)
    assert ran.validation is not None and ran.validation.verdict.passed
    assert trajopt.run(problem, validate=False).validation is None
    with pytest.raises(ProblemValueError, match="solver.method"):
        trajopt.run(problem, "milp")
    written = trajopt.write_report(ran, tmp_path / "report")
    assert Path(written["html"]).is_file()
    assert json.loads(Path(written["result"]).read_text())["x"] == {"center_distance": 37.0, "radius": 10.0}


def test_studies_lists_the_registry_with_its_files():
    from trajopt.problems import STUDIES, problem_files, read_toml

    info = {s.name: s for s in trajopt.studies()}
    assert list(info) == list(STUDIES)
    for name, s in info.items():
        assert s.methods == STUDIES[name].methods and s.summary
    shipped = {stem: read_toml(path)["study"] for stem, path in problem_files(ROOT / "tests").items()}
    assert {f: s.name for s in info.values() for f in s.files} == shipped


def test_the_api_names_are_the_documented_ones():
    assert set(trajopt.__all__) == {"load", "solve", "run", "sweep", "write_report", "studies", "__version__"}
    for name in trajopt.__all__[:-1]:
        assert callable(getattr(trajopt, name)) and getattr(trajopt, name).__doc__
    with pytest.raises(AttributeError):
        trajopt.run_study  # noqa: B018  (the CLI's old name is not part of the API)
