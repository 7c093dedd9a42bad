"""A bad value in a problem file is reported under the file's field, while the library names its
own parameters; the adaptive problem builds the library's mission on construction."""

import math

import numpy as np
import pytest

from trajopt.problems import load_problem
from trajopt.solvers import solve
from trajopt.adaptive import mission as adaptive
from trajopt.control import CircleFormation
from trajopt.errors import ProblemTypeError, ProblemValueError, UnknownOptionError
from trajopt.flows import RankineVortex
from trajopt.vehicles import PlanarParticles

ADAPTIVE_FIELDS = [
    ("flow.r_max=-1.0", "flow.r_max"),
    ("flow.v_max=nan", "flow.v_max"),
    ("flow.mu=-0.5", "flow.mu"),
    ("estimator.noise=0.0", "estimator.noise"),
    ("estimator.measure_every=0.7", "estimator.measure_every"),  # does not divide T_opt = 150
    ("estimator.cells=[50, 1, 25]", "estimator.cells"),
    ("estimator.r_max=[-1.0, 100.0]", "estimator.r_max"),
    ("decision.radius=0.0", "decision.radius"),
    ("decision.center_distance=-1.0", "decision.center_distance"),
    ("vehicles.n=0", "vehicles.n"),
    ("vehicles.u_max=0.0", "vehicles.u_max"),
    ("vehicles.init_box=inf", "vehicles.init_box"),
    ("steering.gain=inf", "steering.gain"),
    ("steering.nu_max=0.0", "steering.nu_max"),
    ("observability.horizon=0.0", "observability.horizon"),
    ("observability.perturbation=1.5", "observability.perturbation"),
    ("observability.metric=\"nonsense\"", "observability.metric"),
    ("algorithm.duration=1000.0", "algorithm.duration"),
    ("algorithm.hysteresis=1.0", "algorithm.hysteresis"),
    ("algorithm.stride=0", "algorithm.stride"),
    ("algorithm.seed=-1", "algorithm.seed"),
    ("montecarlo.missions=0", "montecarlo.missions"),
    ("simulation.dt=0.3", "simulation.dt"),  # does not divide the measurement interval
    ("solver.n_jobs=0", "solver.n_jobs"),
    ("solver.backend=\"mpi\"", "solver.backend"),
]

FORMATION_FIELDS = [
    ("flow.r_max=-1.0", "flow.r_max"),
    ("flow.mu=-0.5", "flow.mu"),
    ("vehicles.u_max=0.0", "vehicles.u_max"),
    ("steering.gain=-1.0", "steering.gain"),
]


@pytest.mark.parametrize("override, field", ADAPTIVE_FIELDS)
def test_adaptive_file_errors_name_the_file_field(override, field):
    with pytest.raises((ProblemValueError, ProblemTypeError)) as err:
        load_problem("adaptive_moderate", [override])
    assert err.value.field == field


@pytest.mark.parametrize("override, field", FORMATION_FIELDS)
def test_formation_file_errors_name_the_file_field(override, field):
    with pytest.raises((ProblemValueError, ProblemTypeError)) as err:
        load_problem("rankine_circle_center", [override])
    assert err.value.field == field


@pytest.mark.parametrize("make, field", [
    (lambda: RankineVortex(r_max=-1.0), "r_max"),
    (lambda: PlanarParticles(RankineVortex(), CircleFormation(), u_max=0.0), "u_max"),
    (lambda: CircleFormation(gain=math.inf), "gain"),
    (lambda: adaptive.Steering(gain=math.inf), "gain"),
    (lambda: adaptive.Fleet(n=0), "n"),
    (lambda: adaptive.Scoring(mode="best"), "mode"),
    (lambda: adaptive.Scoring(metric="nonsense"), "metric"),
    (lambda: adaptive.Candidates(radii=[0.0]), "radii"),
    (lambda: adaptive.Mission(RankineVortex(), _estimator(), duration=1000.0), "duration"),
    (lambda: adaptive.Mission(RankineVortex(), _estimator(), dt=0.3), "dt"),
])
def test_library_errors_name_the_library_parameter(make, field):
    with pytest.raises((ProblemValueError, ProblemTypeError)) as err:
        make()
    assert err.value.field == field


def _estimator() -> adaptive.GridEstimator:
    from trajopt.estimation import Grid

    return adaptive.GridEstimator(Grid({"r_max": np.arange(2.0, 101.0, 2.0), "v_max": np.linspace(0.04, 1, 25),
                                        "mu": np.linspace(0.04, 1, 25)}))


def test_problem_builds_the_library_mission():
    p = load_problem("adaptive_strong")
    m = p.mission()
    assert isinstance(m, adaptive.Mission) and m.iterations == 9
    assert m.truth == RankineVortex(30.0, 1.2, 0.8)
    assert m.estimator.grid.shape == (50, 25, 25) and m.estimator.grid.axes[1][-1] == 2.0
    assert m.candidates.shape == (41, 20) and m.candidates.feasible_only
    assert m.scoring.mode == "steady" and m.steering.gain == 0.1 and m.fleet.n == 5
    assert p.seeds() == [1]
    assert load_problem("adaptive_montecarlo").seeds() == list(range(400))


def test_mission_options_are_checked():
    p = load_problem("adaptive_moderate", ["algorithm.duration=150.0"])
    with pytest.raises(UnknownOptionError, match="accepted"):
        solve(p, workers=2)
    with pytest.raises(ProblemValueError) as err:
        solve(p, n_jobs=0)
    assert err.value.field == "n_jobs"
    with pytest.raises(ProblemValueError) as err:
        solve(p, backend="mpi")
    assert err.value.field == "backend"
