"""What starting trajopt loads: the command line and building a problem stay clear of the heavy libraries.

Each check runs in a fresh interpreter (``sys.modules`` of the test process already holds
everything other tests imported).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

#: the libraries ``import trajopt`` and building a problem must not load
HEAVY = ("numba", "matplotlib", "casadi", "pyomo", "cvxpy")
#: also left alone by building a formation problem (loaded by solvers, sweeps and reports)
HEAVY_FOR_BUILD = HEAVY + ("xarray", "pandas", "scipy", "joblib")


def _loaded_after(code: str, names: tuple[str, ...]) -> list[str]:
    """The top-level packages among ``names`` in ``sys.modules`` after running ``code`` in a fresh interpreter."""
    probe = (f"{code}\nimport json, sys\n"
             f"print(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}} & set({list(names)!r}))))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_import_trajopt_loads_no_heavy_library() -> None:
    assert _loaded_after("import trajopt", HEAVY) == []


def test_import_registry_loads_no_heavy_library() -> None:
    assert _loaded_after("import trajopt.problems", HEAVY_FOR_BUILD) == []


def test_building_a_formation_problem_loads_no_heavy_library() -> None:
    code = "import trajopt\np = trajopt.load('rankine_circle_center')\nassert p.study == 'formation_selection'"
    assert _loaded_after(code, HEAVY_FOR_BUILD) == []


def test_refused_value_loads_no_heavy_library() -> None:
    code = ("from trajopt.app.cli import main\n"
            "assert main(['run', 'rankine_circle_center', '--set', 'flow.r_max=-1']) == 2")
    assert _loaded_after(code, HEAVY_FOR_BUILD) == []


def test_a_refused_value_imports_only_its_own_study() -> None:
    """The registry imports a study's package when its entry is first read: refusing a formation
    file imports no other study (each costs tenths of a second to import)."""
    code = ("from trajopt.app.cli import main\n"
            "assert main(['run', 'rankine_circle_center', '--set', 'flow.r_max=-1']) == 2\n"
            "import sys\n"
            "print(sorted(m for m in sys.modules if m.startswith('trajopt.problems.') and m.count('.') == 2))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    studies = {m.split(".")[2] for m in eval(out.stdout.strip().splitlines()[-1])}
    assert studies <= {"formation", "files", "flow_spec", "registry", "spec"}, studies
    assert "formation" in studies


def test_the_registry_names_each_study_by_its_own_name() -> None:
    from trajopt.problems import STUDIES, STUDY_PACKAGES

    assert [STUDIES[name].name for name in STUDY_PACKAGES] == list(STUDY_PACKAGES)
    assert len(STUDIES) == 8 and "nope" not in STUDIES
    with pytest.raises(KeyError):
        STUDIES["nope"]


def test_list_loads_no_heavy_library() -> None:
    code = "from trajopt.app.cli import main\nassert main(['list']) == 0"
    assert _loaded_after(code, HEAVY_FOR_BUILD) == []


@pytest.mark.parametrize("module", ["trajopt.flows", "trajopt.estimation", "trajopt.adaptive.mission",
                                    "trajopt.kernels.planar_circle_soa", "trajopt.kernels.planar_circle_split",
                                    "trajopt.levelset.kernels", "trajopt.wake.observability", "trajopt.shear.loop",
                                    "trajopt.flows.moving_street", "trajopt.lateral_line.single_vortex"])
def test_compiled_modules_import_without_numba(module: str) -> None:
    assert _loaded_after(f"import {module}", ("numba",)) == []


def test_lazy_function_compiles_on_first_call() -> None:
    code = ("import sys\nfrom trajopt.flows import RankineVortex\n"
            "from trajopt.flows.rankine import rankine_velocity_at\n"
            "assert 'numba' not in sys.modules\n"
            "v = RankineVortex(r_max=30.0, v_max=0.6, mu=0.8).velocity(10.0 + 5.0j)\n"
            "assert complex(v) == rankine_velocity_at(10.0, 5.0, 30.0, 0.6, 0.8)")
    assert _loaded_after(code, ("numba",)) == ["numba"]
