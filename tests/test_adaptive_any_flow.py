"""Adaptive sampling (Table 1) in any steady flow: the Holland profile, a user's own class.

The general path — the filter's likelihood evaluated from the flow at every node, the fleet
flown by the batched model, the candidates scored by the any-flow kernel or the numpy engine —
is held to the Rankine vortex's specialised path (sufficient statistics, the compiled interval)
on the same mission: a Rankine subclass is a flow trajopt does not specialise, so it takes the
general path with the same equations.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from trajopt.adaptive import mission as adaptive
from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.estimation import Grid
from trajopt.flows import HollandVortex, RankineVortex
from trajopt.flows.translating import TranslatingRankine
from trajopt.kernels.planar_circle import fly_circle
from trajopt.problems import load_problem
from trajopt.problems.adaptive.problem import AdaptiveSampling, Estimator

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "examples" / "own_flow"


@dataclass(frozen=True)
class PlainRankine(RankineVortex):
    """The Rankine vortex as a flow trajopt has no special path for."""


def _grid(names=("r_max", "v_max", "mu")) -> Grid:
    third = {"mu": np.linspace(0.2, 1.0, 5), "b": np.linspace(0.7, 2.5, 10)}[names[2]]
    return Grid({names[0]: np.arange(10.0, 61.0, 10.0), names[1]: np.linspace(0.2, 1.0, 5), names[2]: third})


def _mission(truth, **kw) -> adaptive.Mission:
    names = truth.param_names
    return adaptive.Mission(truth, adaptive.GridEstimator(_grid(names), noise=0.03),
                            adaptive.Candidates(np.array([20.0, 30.0, 40.0]), np.array([10.0]), search="grid"),
                            adaptive.Scoring(horizon=30.0, mode="steady"), dt=0.1,
                            fleet=adaptive.Fleet(n=3, init_box=40.0), **{"duration": 60.0, **kw})


# --- the pieces ---------------------------------------------------------------------------

def test_batched_flight_converges_to_the_compiled_flight_and_steers_with_the_estimate():
    """The kernel integrates the heading as a unit vector, the batched model as an angle: two RK4
    discretisations of (3.12), equal to fourth order in the step."""
    truth = np.array([30.0, 0.6, 0.8])
    r = np.array([20.0 + 5.0j, -10.0 + 30.0j, 3.0 - 40.0j])
    heading = np.array([0.3, -2.0, 1.1])
    estimate = np.array([40.0, 0.3, 0.5])  # far from the truth: the steering must use it
    kw = dict(distance=25.0, gain=0.1, u_max=np.pi / 2, nu_max=np.pi / 2)
    gaps = []
    for dt, steps in ((0.1, 40), (0.05, 80)):
        ref = fly_circle("rankine", truth, estimate, r, heading, 8.0, dt=dt, nsteps=steps, **kw)
        got = adaptive.fly_formation(PlainRankine(*truth), estimate, r, heading, 8.0, dt=dt, nsteps=steps, **kw)
        gaps.append(max(np.max(np.abs(got[0] - ref[0])), np.max(np.abs(got[1] - ref[1]))))
    assert gaps[0] < 1e-6 and gaps[1] < gaps[0] / 8  # fourth order: 16x per halving
    other = adaptive.fly_formation(PlainRankine(*truth), truth, r, heading, 8.0, dt=0.1, nsteps=40, **kw)
    assert np.max(np.abs(other[0] - got[0])) > 1e-2  # steered with the truth instead: elsewhere


def test_compiled_holland_flight_converges_to_the_batched_flight():
    """The any-flow kernel's flight (moved by the truth, steered with the estimate) against the
    batched model, fourth order in the step; and it steers with the estimate it is given."""
    truth = HollandVortex(30.0, 0.6, 1.5)
    r = np.array([20.0 + 5.0j, -10.0 + 30.0j, 3.0 - 40.0j])
    heading = np.array([0.3, -2.0, 1.1])
    estimate = np.array([40.0, 0.3, 2.0])
    kw = dict(distance=25.0, gain=0.1, u_max=np.pi / 2, nu_max=np.pi / 2)
    gaps = []
    for dt, steps in ((0.1, 40), (0.05, 80)):
        fast = adaptive.fly_formation(truth, estimate, r, heading, 8.0, dt=dt, nsteps=steps, **kw)
        plain = adaptive.fly_formation(truth, estimate, r, heading, 8.0, dt=dt, nsteps=steps, compiled=False, **kw)
        gaps.append(max(np.max(np.abs(fast[0] - plain[0])), np.max(np.abs(fast[1] - plain[1]))))
    assert gaps[0] < 1e-6 and gaps[1] < gaps[0] / 8
    steered_by_truth = adaptive.fly_formation(truth, truth.params, r, heading, 8.0, dt=0.05, nsteps=80, **kw)
    assert np.max(np.abs(steered_by_truth[0] - fast[0])) > 1e-2


def test_flow_prediction_is_the_flow_at_every_node():
    grid = _grid(("r_max", "v_max", "b"))
    z = np.array([12.0 + 30.0j, -25.0 + 4.0j])
    pred = adaptive.FlowPrediction(HollandVortex(30.0, 0.6, 1.5))(grid.mesh, z=z)
    assert pred.shape == (2,) + grid.shape
    for idx in [(0, 0, 0), (2, 3, 7), (5, 4, 9)]:
        theta = np.array([a[i] for a, i in zip(grid.axes, idx)])
        np.testing.assert_allclose(pred[(slice(None),) + idx], HollandVortex(*theta).velocity(z), rtol=1e-13)


def test_a_flow_the_filter_does_not_specialise_is_assimilated_directly():
    est = adaptive.GridEstimator(_grid(("r_max", "v_max", "b")))
    lik = est.likelihood(HollandVortex())
    assert isinstance(lik.predict, adaptive.FlowPrediction)
    assert type(adaptive.GridEstimator(_grid()).likelihood(RankineVortex())).__name__ == "RankineLikelihood"


def test_model_key_tells_models_and_their_fixed_fields_apart():
    key = adaptive._model_key
    assert key(RankineVortex(30, 0.6, 0.8)) == key(RankineVortex(10, 0.2, 0.5))  # parameters are not the model
    assert key(RankineVortex()) != key(PlainRankine())
    assert key(HollandVortex()) != key(RankineVortex())


# --- whole missions -------------------------------------------------------------------------

@pytest.mark.parametrize("seed", [2, pytest.param(5, marks=pytest.mark.slow)])
def test_general_path_flies_the_rankine_mission_of_the_specialised_path(seed):
    adaptive.SHARED_SCORES.clear()
    fast = adaptive.run_mission(_mission(RankineVortex(30.0, 0.6, 0.8)), seed)
    general = adaptive.run_mission(_mission(PlainRankine(30.0, 0.6, 0.8)), seed)
    np.testing.assert_array_equal(general.estimates, fast.estimates)
    np.testing.assert_array_equal(general.chi, fast.chi)
    np.testing.assert_allclose(general.xi, fast.xi, rtol=1e-5)  # numpy engine against the fused kernel
    np.testing.assert_allclose(general.trajectory, fast.trajectory, atol=1e-4)  # two RK4 forms of (3.12)
    assert general.param_names == ("r_max", "v_max", "mu")


def test_a_steady_mission_does_not_mix_scores_of_two_models():
    adaptive.SHARED_SCORES.clear()
    holland = _mission(HollandVortex(30.0, 0.6, 0.8))
    rankine = _mission(RankineVortex(30.0, 0.6, 0.8))
    r, h = np.array([[30j]]), np.array([[0.0]])
    estimate = np.array([30.0, 0.6, 0.8])
    _, xi_h, _ = adaptive.search_formation(holland, estimate, r, h, shared=adaptive.SHARED_SCORES)
    _, xi_r, _ = adaptive.search_formation(rankine, estimate, r, h, shared=adaptive.SHARED_SCORES)
    both = np.isfinite(xi_h) & np.isfinite(xi_r)
    assert both.sum() >= 2
    assert np.all(np.abs(np.log10(xi_h[both] / xi_r[both])) > 1e-3)  # the same numbers, another flow: another score


def test_candidates_are_scored_under_the_estimate_not_the_truth():
    """Only the model of the truth enters a score (perturbation_of = "estimate"): two truths, one
    estimate, the same scores; another estimate, other scores."""
    estimate = np.array([24.0, 0.5, 1.2])
    r, h = np.array([[30j, 10.0 + 5.0j, -8.0j]]), np.array([[0.0, 1.0, 2.0]])
    d, a = np.array([20.0, 30.0]), np.array([10.0, 10.0])
    one = adaptive.score_candidates(_mission(HollandVortex(30.0, 0.6, 1.5)), estimate, r, h, d, a)
    two = adaptive.score_candidates(_mission(HollandVortex(40.0, 0.8, 2.0)), estimate, r, h, d, a)
    np.testing.assert_array_equal(one, two)
    other = adaptive.score_candidates(_mission(HollandVortex(30.0, 0.6, 1.5)), np.array([30.0, 0.6, 1.5]), r, h, d, a)
    assert np.all(np.abs(np.log10(other / one)) > 1e-3)


# --- problem files ------------------------------------------------------------------------------

#: adaptive_holland.toml shortened: two optimisations on a coarse grid whose nodes hold the truth
SHORT = ["algorithm.duration=300.0", "estimator.cells=[20, 10, 10]",
         "decision.center_distance={start = 0.0, stop = 80.0, num = 21}"]


def test_adaptive_holland_file_shortened_converges_to_the_truth_within_five_percent():
    import trajopt

    result = trajopt.run(load_problem(ROOT / "problems" / "adaptive_holland.toml", SHORT))
    v = result.validation
    assert v.passed, v.verdict.reasons()
    assert set(v.summary["estimate_relative_error"]) == {"r_max", "v_max", "b"}
    assert max(v.summary["estimate_relative_error"].values()) <= 0.05
    assert {c.name for c in v.verdict.checks} >= {"estimate_relative_error", "objective_recomputed"}
    assert v.reproduction == ()  # no figure of the dissertation holds the Holland mission


@pytest.mark.slow
def test_adaptive_holland_file_exits_0_with_the_estimate_within_five_percent(tmp_path):
    out = tmp_path / "report"
    done = subprocess.run([sys.executable, "-m", "trajopt", "run", str(ROOT / "problems" / "adaptive_holland.toml"),
                           "--out", str(out)], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout + done.stderr
    import json

    record = json.loads((out / "result.json").read_text())
    relative = record["validation"]["estimate_relative_error"]
    assert set(relative) == {"r_max", "v_max", "b"} and max(relative.values()) <= 0.05
    assert record["reproduction"] == []
    assert (out / "marginals.png").is_file()


def test_estimator_priors_follow_the_flows_parameters():
    p = load_problem(ROOT / "problems" / "adaptive_holland.toml")
    m = p.mission()
    assert m.param_names == ("r_max", "v_max", "b") and m.estimator.grid.names == ("r_max", "v_max", "b")
    assert m.estimator.grid.shape == (50, 25, 20)
    np.testing.assert_allclose(m.estimator.grid.axes[2][[0, -1]], [0.6, 2.5])
    # cells are in the order of the flow's parameters, whatever the order of the bounds
    e = Estimator(bounds=(("b", (0.5, 2.5)), ("r_max", (0.0, 100.0)), ("v_max", (0.0, 1.0))), cells=(10, 20, 5))
    assert e.build(HollandVortex()).grid.shape == (10, 20, 5)


def test_a_flow_object_from_python_poses_the_mission():
    p = AdaptiveSampling(flow=HollandVortex(25.0, 0.5, 1.2),
                         estimator=Estimator(bounds=(("r_max", (0.0, 100.0)), ("v_max", (0.0, 1.0)), ("b", (0.5, 2.5))),
                                             cells=(20, 10, 10)))
    assert p.flow.model == "holland" and p.mission().truth == HollandVortex(25.0, 0.5, 1.2)


@pytest.mark.parametrize("overrides, field, words", [
    (["estimator.b=[2.5, 0.5]"], "estimator.b", "lower < upper"),
    (["estimator.c=[0.0, 1.0]"], "estimator.cells", "(r_max, v_max, b, c)"),
    (["estimator.c=[0.0, 1.0]", "estimator.cells=[5, 5, 5, 5]"], "estimator.c", "unknown field"),
    (["estimator.cells=[50, 25]"], "estimator.cells", "3 integers"),
    (["estimator.nosie=0.1"], "estimator.nosie", "did you mean 'noise'"),
    (["estimator.b=[-3.0, 2.5]"], "estimator", "b node -2.725 is not a HollandVortex parameter (must be finite and > 0"),
])
def test_bad_priors_are_named(overrides, field, words):
    with pytest.raises((ProblemValueError, ProblemTypeError)) as info:
        load_problem(ROOT / "problems" / "adaptive_holland.toml", overrides)
    assert info.value.field == field and words in str(info.value)


def test_a_missing_prior_is_named():
    with pytest.raises(ProblemValueError, match="^estimator.b: missing"):
        AdaptiveSampling(flow=HollandVortex())


def test_a_time_varying_flow_is_refused_before_any_work():
    with pytest.raises(ProblemValueError, match="^flow.model: .*depends on time"):
        AdaptiveSampling(flow=TranslatingRankine())
    with pytest.raises(ProblemValueError, match="^truth: .*depends on time"):
        adaptive.Mission(TranslatingRankine(), adaptive.GridEstimator(
            Grid({n: np.linspace(0.1, 1.0, 3) for n in TranslatingRankine.param_names})))


def test_grid_must_estimate_the_flows_parameters():
    with pytest.raises(ProblemValueError, match="^estimator.grid: axes must be the flow's parameters r_max, v_max, b"):
        adaptive.Mission(HollandVortex(), adaptive.GridEstimator(_grid()))


def test_users_own_flow_from_its_own_folder_runs_a_mission(tmp_path):
    folder = tmp_path / "study"
    folder.mkdir()
    shutil.copy(EXAMPLE / "lamb_oseen.py", folder / "lamb_oseen.py")
    (folder / "lamb_adaptive.toml").write_text('''study = "adaptive_sampling"
[flow]
model = "lamb_oseen:LambOseen"
gamma = 60.0
core = 18.0
[estimator]
gamma = [0.0, 100.0]
core = [0.0, 30.0]
cells = [10, 10]
noise = 0.02
[decision]
center_distance = { start = 10.0, stop = 40.0, num = 4 }
radius = 10.0
[vehicles]
n = 3
[observability]
horizon = 30.0
[algorithm]
duration = 60.0
scoring = "steady"
search = "grid"
seed = 4
''')
    done = subprocess.run([sys.executable, "-m", "trajopt", "run", "lamb_adaptive.toml", "--out", "report"],
                          cwd=folder, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    import json

    record = json.loads((folder / "report" / "result.json").read_text())
    assert record["validation"]["estimate"] == {"gamma": 60.0, "core": 18.0}
