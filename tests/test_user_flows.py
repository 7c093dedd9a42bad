"""A researcher's own flow (issue: bring your own model) and the Holland (1980) profile.

* Holland: known answers (peak ``v_max`` at ``r_max``, the far-field power law of exponent B/2,
  the pressure-deficit form), its Jacobian against a central difference, with non-unit
  parameters throughout.
* A ``Flow`` subclass in the user's own module, named ``"module:Class"`` in a problem file, runs
  from the file's folder (before ``sys.path``) and from Python, in the grid, parallel and IPOPT
  solvers and in a sweep over its own fields; it gives the library's answer when it is the
  library's flow written again; bad flows are refused in one line naming the field before any
  work, and a flow that raises mid-run ends the solve with a status and its message.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.flows import HollandVortex, RankineVortex, holland_speed
from trajopt.flows.base import central_difference_jacobian
from trajopt.flows.user import check_flow, resolve_flow_class

# --- the Holland profile --------------------------------------------------------------------


def test_holland_peaks_at_r_max_with_v_max():
    r_max, v_max, b = 47.0, 38.5, 1.3
    rho = np.linspace(1.0, 300.0, 299 * 50 + 1)
    speed = holland_speed(rho, r_max, v_max, b)
    assert abs(rho[np.argmax(speed)] - r_max) <= rho[1] - rho[0]
    assert holland_speed(r_max, r_max, v_max, b) == pytest.approx(v_max, rel=1e-14)
    assert holland_speed(0.0, r_max, v_max, b) == 0.0


def test_holland_far_field_is_a_power_law_of_exponent_b_over_2():
    r_max, v_max, b = 25.0, 52.0, 1.8
    rho = r_max * np.array([1e3, 1e4])
    x = (r_max / rho) ** b
    law = v_max * math.sqrt(math.e) * (r_max / rho) ** (b / 2)
    np.testing.assert_allclose(holland_speed(rho, r_max, v_max, b) / law, 1 - x / 2, rtol=1e-8)


def test_holland_pressure_deficit_form():
    # V² = (B Δp / ρ_air) (R/r)^B exp(−(R/r)^B), and v_max² = B Δp / (ρ_air e)
    dp, rho_air, b, r_max = 4500.0, 1.15, 1.7, 40e3
    v_max = math.sqrt(b * dp / (rho_air * math.e))
    r = np.array([5e3, 20e3, 40e3, 90e3, 400e3])
    x = (r_max / r) ** b
    np.testing.assert_allclose(holland_speed(r, r_max, v_max, b) ** 2, b * dp / rho_air * x * np.exp(-x), rtol=1e-12)


def test_holland_turns_counter_clockwise_and_its_jacobian_is_the_derivative():
    flow = HollandVortex(r_max=33.0, v_max=2.7, b=1.4)
    assert flow.velocity(50.0 + 0j).imag > 0 and abs(flow.velocity(50.0 + 0j).real) < 1e-15
    rng = np.random.default_rng(4)
    z = rng.uniform(-120, 120, 40) + 1j * rng.uniform(-120, 120, 40)
    theta = np.column_stack([rng.uniform(20, 40, 40), rng.uniform(0.5, 5, 40), rng.uniform(1.0, 2.5, 40)])
    fx, fy = flow.jacobian(z, theta)
    cx, cy = central_difference_jacobian(flow._velocity, z, *flow._split(z, theta))
    scale = np.maximum(np.abs(cx), np.abs(cy)).max()
    assert np.abs(fx - cx).max() < 1e-7 * scale and np.abs(fy - cy).max() < 1e-7 * scale


def test_holland_refuses_bad_parameters_by_name():
    with pytest.raises(ProblemValueError, match="^b: must be finite and > 0"):
        HollandVortex(b=0.0)
    with pytest.raises(ProblemValueError, match="^r_max:"):
        HollandVortex(r_max=-1.0)


# --- a user's own module --------------------------------------------------------------------

#: the example's module (LambOseen) followed by the classes below
EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "examples" / "own_flow"
USER_MODULE = (EXAMPLE / "lamb_oseen.py").read_text(encoding="utf-8") + '''
from dataclasses import dataclass
from typing import ClassVar
import numpy as np
from trajopt.flows import Flow


@dataclass(frozen=True)
class MyRankine(Flow):
    """(3.34) written again by a user: the library's answer is the known one."""
    r_max: float = 30.0
    v_max: float = 0.6
    mu: float = 0.8
    param_names: ClassVar[tuple[str, ...]] = ("r_max", "v_max", "mu")

    def _velocity(self, z, r_max, v_max, mu):
        rho = np.abs(z)
        ratio = np.where(rho > r_max, rho / r_max, 1.0)
        return 1j * z * (v_max / r_max) * ratio ** (-1.0 - mu)


@dataclass(frozen=True)
class WrongShape(Flow):
    a: float = 1.0
    param_names: ClassVar[tuple[str, ...]] = ("a",)

    def _velocity(self, z, a):
        return np.zeros(3, dtype=complex)


@dataclass(frozen=True)
class MakesNaN(Flow):
    a: float = 1.0
    param_names: ClassVar[tuple[str, ...]] = ("a",)

    def _velocity(self, z, a):
        return np.sqrt(z.real - 100.0 + 0j) * np.nan


@dataclass(frozen=True)
class Undeclared(Flow):
    a: float = 1.0
    param_names: ClassVar[tuple[str, ...]] = ("a", "strength")

    def _velocity(self, z, a, strength):
        return a * strength + 0 * z


@dataclass(frozen=True)
class WrongJacobian(Flow):
    a: float = 0.02
    param_names: ClassVar[tuple[str, ...]] = ("a",)

    def _velocity(self, z, a):
        return 1j * a * z

    def _jacobian(self, z, a):  # the sign of d/dx flipped
        return -1j * a + 0 * z, -a + 0 * z


@dataclass(frozen=True)
class RaisesFarOut(Flow):
    gamma: float = 60.0
    param_names: ClassVar[tuple[str, ...]] = ("gamma",)

    def _velocity(self, z, gamma):
        if np.any(np.abs(z) > 45):
            raise RuntimeError("outside the forecast domain")
        return 1j * z * gamma / 2000.0


class NotAFlow:
    pass
'''

FILE = '''
study = "formation_selection"
title = "a user's Lamb-Oseen vortex"

[flow]
model = "userflows:LambOseen"
gamma = 60.0
core = 18.0

[decision]
center_distance = {{ start = 0.0, stop = 40.0, num = {num} }}
radius = 10.0

[observability]
horizon = 60.0
observed = ["gamma", "core"]
'''


@pytest.fixture()
def user_folder(tmp_path: Path) -> Path:
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "userflows.py").write_text(USER_MODULE)
    (folder / "lamb.toml").write_text(FILE.format(num=5))
    return folder


def _load(path: Path, *overrides: str):
    from trajopt.problems import load_problem

    return load_problem(path, overrides=list(overrides))


def test_user_flow_from_a_problem_file_scores_like_the_library_flow_it_rewrites(user_folder):
    """MyRankine (no Jacobian: the central difference) against the library's RankineVortex on the
    numpy engine: the same closed loops, so ξ agrees to the central difference's accuracy."""
    import trajopt

    common = ["decision.center_distance={start=10.0, stop=50.0, num=5}", "observability.horizon=60.0",
              'simulation.engine="numpy"', 'observability.observed=["r_max", "v_max", "mu"]']
    params = "r_max=26.0, v_max=0.7, mu=0.6"  # a flow slower than the vehicles
    mine = _load(user_folder / "lamb.toml", f'flow={{model="userflows:MyRankine", {params}}}', *common)
    assert type(mine.flow.build()).__name__ == "MyRankine" and mine.flow.folder == str(user_folder.resolve())
    lib = _load(user_folder / "lamb.toml", f'flow={{model="rankine", {params}}}', *common)
    vm, sm = mine.evaluate({"center_distance": np.array([10.0, 30.0, 50.0]), "radius": np.full(3, 10.0)})
    vl, sl = lib.evaluate({"center_distance": np.array([10.0, 30.0, 50.0]), "radius": np.full(3, 10.0)})
    assert (sm == 0).all() and (sl == 0).all()
    np.testing.assert_allclose(vm["unobservability_index"], vl["unobservability_index"], rtol=1e-7)
    # and through a solver, the same choice
    assert trajopt.solve(mine, method="grid").x == trajopt.solve(lib, method="grid").x


def test_the_problem_files_folder_comes_before_sys_path(user_folder, tmp_path, monkeypatch):
    other = tmp_path / "elsewhere"
    other.mkdir()
    (other / "userflows.py").write_text(USER_MODULE.replace("gamma: float = 60.0", "gamma: float = 999.0"))
    monkeypatch.syspath_prepend(str(other))
    sys.modules.pop("userflows", None)
    (user_folder / "bare.toml").write_text(FILE.format(num=3).replace("gamma = 60.0\n", ""))
    p = _load(user_folder / "bare.toml")
    assert p.flow.build().gamma == 60.0  # the class beside the file, not the one on sys.path
    assert Path(sys.modules[type(p.flow.build()).__module__].__file__).parent == user_folder


def test_user_flow_runs_from_the_command_line_in_its_own_folder(user_folder, tmp_path):
    env = {**os.environ, "PYTHONSAFEPATH": "1"}
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "trajopt", "run", str(user_folder / "lamb.toml"), "--out", str(out)],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    import json

    result = json.loads((out / "result.json").read_text())
    assert result["status"] == "optimal" and result["validation"]["passed"]
    checks = {c["name"]: c["passed"] for c in result["validation"]["checks"]}
    assert checks["objective_recomputed"] and checks["final_formation_error"]


def test_user_flow_from_python_in_grid_parallel_and_ipopt(user_folder, monkeypatch):
    import trajopt
    from trajopt.problems.formation.problem import Decision, FormationSelection, Observability
    from trajopt.problems.spec import GridSpec

    monkeypatch.syspath_prepend(str(user_folder))
    sys.modules.pop("userflows", None)
    from userflows import LambOseen  # the user's own import

    p = FormationSelection(flow=LambOseen(gamma=45.0, core=12.0),
                           decision=Decision(center_distance=GridSpec(0.0, 40.0, 5), radius=10.0),
                           observability=Observability(horizon=60.0, observed=("gamma", "core")))
    assert p.flow.model == "userflows:LambOseen" and p.describe()["flow"] == {"model": "userflows:LambOseen",
                                                                             "gamma": 45.0, "core": 12.0}
    grid = trajopt.solve(p, method="grid")
    par = trajopt.solve(p, method="parallel", n_jobs=2)
    assert grid.status.value == "optimal" and grid.x == par.x and grid.objective == pytest.approx(par.objective, rel=1e-12)
    ipopt = trajopt.solve(p, method="ipopt", coarse=5, refine=1, starts=1)
    assert ipopt.success and ipopt.objective <= grid.objective * (1 + 1e-9)


def test_the_example_runs_from_a_folder_outside_the_repository(tmp_path):
    import shutil

    folder = shutil.copytree(EXAMPLE, tmp_path / "mine")
    run = subprocess.run([sys.executable, "-m", "trajopt", "run", "lamb_oseen_map.toml", "--out", "out"], cwd=folder,
                         env={**os.environ, "PYTHONSAFEPATH": "1"}, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    assert "optimal" in run.stdout and (folder / "out" / "index.html").is_file()


def test_a_sweep_varies_the_user_classs_own_fields(user_folder, tmp_path):
    import trajopt

    ds = trajopt.sweep(user_folder / "lamb.toml", grid={"flow.core": [9.0, 24.0]}, out=tmp_path / "sw.nc", n_jobs=1)
    assert ds["status"].values.tolist() == ["optimal", "optimal"]
    objective = ds["objective"].values
    assert np.all(np.isfinite(objective)) and objective[0] != objective[1]


@pytest.mark.parametrize(("model", "message"), [
    ("userflows:WrongShape", r"^flow\.model: userflows:WrongShape\._velocity returned shape \(3,\) for \(5,\) positions$"),
    ("userflows:MakesNaN", r"^flow\.model: userflows:MakesNaN\._velocity returned a non-finite value \(nan\+nanj\) at z = \(3\+4j\)$"),
    ("userflows:Undeclared", r"^flow\.model: userflows:Undeclared declares parameter\(s\) strength in param_names"),
    ("userflows:WrongJacobian", r"^flow\.model: userflows:WrongJacobian\._jacobian differs from a central difference"),
    ("userflows:NotAFlow", r"^flow\.model: userflows:NotAFlow is not a subclass of trajopt\.flows\.Flow$"),
    ("userflows:Missing", r"^flow\.model: module 'userflows' \(.*\) has no 'Missing'$"),
    ("nosuchmodule:X", r"^flow\.model: no module 'nosuchmodule'"),
    ("vortex", r"^flow\.model: unknown model 'vortex'; accepted: .*holland.*'module:Class'"),
])
def test_bad_user_flows_are_refused_in_one_line_naming_the_field(user_folder, model, message):
    with pytest.raises(ProblemValueError, match=message):
        _load(user_folder / "lamb.toml", f'flow={{model="{model}"}}', 'observability.observed=["a"]')


def test_unknown_keys_of_a_user_flow_name_its_fields(user_folder):
    with pytest.raises(ProblemValueError, match=r"^flow\.cor: unknown field; did you mean 'core'\? accepted: core, gamma, folder, model$"):
        _load(user_folder / "lamb.toml", "flow.cor=3.0")
    with pytest.raises(ProblemTypeError, match=r"^flow\.core: expected a number, got 'wide'$"):
        _load(user_folder / "lamb.toml", 'flow.core="wide"')


def test_a_refusal_on_the_command_line_is_one_line_and_exit_2(user_folder, tmp_path):
    run = subprocess.run([sys.executable, "-m", "trajopt", "run", str(user_folder / "lamb.toml"), "--set",
                          'flow={model="userflows:WrongShape"}', "--out", str(tmp_path / "o")],
                         cwd=tmp_path, env={**os.environ, "PYTHONSAFEPATH": "1"}, capture_output=True, text=True, timeout=300)
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [
        "trajopt: error: flow.model: userflows:WrongShape._velocity returned shape (3,) for (5,) positions"]
    assert not (tmp_path / "o").exists()


def test_a_flow_that_raises_mid_run_is_a_failed_status_with_its_message(user_folder, tmp_path):
    import trajopt

    p = _load(user_folder / "lamb.toml", 'flow={model="userflows:RaisesFarOut"}', 'observability.observed=["gamma"]')
    for method in ("grid", "parallel"):
        r = trajopt.solve(p, method=method)
        assert r.status.value == "solver_error"
        assert r.message == "flow.model: userflows:RaisesFarOut._velocity raised RuntimeError: outside the forecast domain"
    run = subprocess.run([sys.executable, "-m", "trajopt", "run", str(user_folder / "lamb.toml"), "--set",
                          'flow={model="userflows:RaisesFarOut"}', "--set", 'observability.observed=["gamma"]',
                          "--out", str(tmp_path / "o")],
                         cwd=tmp_path, env={**os.environ, "PYTHONSAFEPATH": "1"}, capture_output=True, text=True, timeout=300)
    assert run.returncode == 1 and "Traceback" not in run.stderr + run.stdout
    assert "outside the forecast domain" in run.stdout + run.stderr


def test_a_library_flows_own_bug_is_not_hidden_as_a_status(monkeypatch):
    """Only a user's class becomes a status: an exception inside trajopt's own flows propagates."""
    def broken(self, z, *p):
        raise ZeroDivisionError("library bug")

    monkeypatch.setattr(HollandVortex, "_velocity", broken)
    with pytest.raises(ZeroDivisionError):
        HollandVortex().velocity(1.0 + 1j)


def test_check_flow_passes_the_library_flows():
    for flow in (RankineVortex(r_max=12.0, v_max=3.0, mu=0.4), HollandVortex(r_max=12.0, v_max=3.0, b=2.2)):
        assert check_flow(flow) is flow
    assert resolve_flow_class("holland") is HollandVortex


def test_a_python_built_flow_is_written_as_a_flow_table_that_loads_back():
    import tomllib

    from trajopt.app.report.writer import problem_text
    from trajopt.problems import problem_from_table
    from trajopt.problems.formation.problem import FormationSelection, Observability

    p = FormationSelection(flow=HollandVortex(r_max=41.0, v_max=0.45, b=1.9), observability=Observability(observed=("b",)))
    text, _ = problem_text(p, None, [])
    table = tomllib.loads(text)
    assert table["flow"] == {"model": "holland", "r_max": 41.0, "v_max": 0.45, "b": 1.9}
    assert problem_from_table(table).flow.build() == p.flow.build()
