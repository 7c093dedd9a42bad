"""Known-answer tests of the receding-horizon planner (2.6)/(6.14) and its loop (§6.4.1).

Closed forms used:

* kappa = 0: the minimum-energy path between fixed ends in fixed time is the straight,
  constant-velocity one, ``r(t) = r0 + (r_des - r0) t / T_f``, for any positive definite R
  (the mean of u is fixed and u^T R u is strictly convex), with J = Δ^T R Δ / T_f.
* At the shortest horizon T_f = max|Δ_i| / u_max the binding component runs at its bound for
  the whole path (Fig 6.3: |V_y| = 0.7 wingspans/s throughout, r0 = (1.7, -1.7) →
  r_des = (-1.7, -1.7)).
* kappa = 0 receding loop with an exact estimate: every cycle flies T_e/T_f of the remaining
  distance, so after k cycles the distance left is (1 - T_e/T_f)^k of the initial one.
"""

from __future__ import annotations

import numpy as np
import pytest

from trajopt.errors import ProblemValueError
from trajopt.guidance import (
    HOLD_STATUS,
    PRECHECK_STATUS,
    CostMap,
    HorizonOptions,
    HorizonPlanner,
    gaussian_sum_map,
    minimum_horizon,
    straight_path,
)
from trajopt.guidance.bench import exact_truth
from trajopt.guidance.receding import run_receding_horizon

FIG63 = {"r0": (1.7, -1.7), "r_des": (-1.7, -1.7), "u_max": 0.7, "kappas": (0.0, 0.1, 0.3, 0.8)}
FORMATION = {"r0": (-0.8, 1.4), "r_des": (np.pi / 4, 0.0), "horizon": 5.0, "t_execute": 1.0}
TIGHT = 1e-7  # IPOPT tol is 1e-8; the known answers are exact for the transcription
BOUND_SLACK = 1e-7  # relative: IPOPT relaxes bounds by 1e-8 (bound_relax_factor)


@pytest.fixture(scope="module")
def valley() -> CostMap:
    """log(1 - 0.9 G) with a low-cost valley at (0, -1), above the Fig 6.3 straight path."""
    return gaussian_sum_map([(0.0, -1.0)], [0.5], [-0.9], floor=1.0, extent=2.0, points=81)


@pytest.fixture(scope="module")
def planner(valley: CostMap) -> HorizonPlanner:
    return HorizonPlanner(valley, HorizonOptions(horizon=FORMATION["horizon"], u_max=0.7))


def _fig63_planner(valley: CostMap, **options) -> HorizonPlanner:
    horizon = options.pop("horizon", minimum_horizon(FIG63["r0"], FIG63["r_des"], FIG63["u_max"]))
    return HorizonPlanner(valley, HorizonOptions(horizon=horizon, u_max=FIG63["u_max"], **options))


# --- kappa = 0: the straight minimum-energy path ------------------------------------------------


@pytest.mark.parametrize("R", [((1.0, 0.0), (0.0, 1.0)), ((1.0, 0.3), (0.3, 4.0))])
def test_kappa_zero_is_the_straight_minimum_energy_path(valley: CostMap, R) -> None:
    opts = HorizonOptions(horizon=FORMATION["horizon"], u_max=0.7, R=R)
    plan = HorizonPlanner(valley, opts).solve(FORMATION["r0"], FORMATION["r_des"], kappa=0.0)
    delta = np.subtract(FORMATION["r_des"], FORMATION["r0"])
    t = plan.times[:, None]
    assert plan.success, plan.message
    np.testing.assert_allclose(plan.positions, FORMATION["r0"] + delta * t / opts.horizon, atol=TIGHT)
    # dr/dt = -u (6.13): the follower's command is minus the relative velocity
    np.testing.assert_allclose(plan.controls, np.tile(-delta / opts.horizon, (opts.intervals, 1)), atol=TIGHT)
    assert plan.objective == pytest.approx(delta @ np.asarray(R) @ delta / opts.horizon, rel=1e-9)


def test_velocity_sign_is_a_parameter(valley: CostMap) -> None:
    opts = HorizonOptions(horizon=5.0, u_max=0.7, velocity_sign=1.0)
    plan = HorizonPlanner(valley, opts).solve(FORMATION["r0"], FORMATION["r_des"], kappa=0.0)
    delta = np.subtract(FORMATION["r_des"], FORMATION["r0"])
    np.testing.assert_allclose(plan.controls[0], delta / 5.0, atol=TIGHT)


def test_fig63_shortest_horizon_saturates_vy_throughout(valley: CostMap) -> None:
    """Fig 6.3: V_y at its bound 0.7 for the whole path, for every kappa; V_z free."""
    planner = _fig63_planner(valley)
    assert planner.options.horizon == pytest.approx(3.4 / 0.7)
    for kappa in FIG63["kappas"]:
        plan = planner.solve(FIG63["r0"], FIG63["r_des"], kappa=kappa)
        assert plan.success, (kappa, plan.message)
        # r_y decreases by 3.4, so with dr/dt = -u the command u_y = +0.7 on every interval
        np.testing.assert_allclose(plan.controls[:, 0], FIG63["u_max"], atol=1e-6)
        assert np.all(np.abs(plan.controls[:, 1]) <= FIG63["u_max"] * (1 + BOUND_SLACK))
        if kappa == 0.0:
            np.testing.assert_allclose(plan.controls[:, 1], 0.0, atol=1e-6)  # degenerate: u_y pinned
        else:
            assert plan.positions[:, 1].max() > FIG63["r0"][1] + 0.05  # bends up toward the valley


def test_box_bound_holds_on_both_axes_when_the_cost_pulls_hard(valley: CostMap) -> None:
    planner = _fig63_planner(valley, horizon=8.0)
    plan = planner.solve(FIG63["r0"], FIG63["r_des"], kappa=100.0)
    assert plan.success, plan.message
    peak = np.abs(plan.controls).max(axis=0)
    assert np.all(peak <= FIG63["u_max"] * (1 + BOUND_SLACK))
    assert peak[1] == pytest.approx(FIG63["u_max"], rel=1e-6)  # the climb to the valley saturates u_z


def test_norm_bound(valley: CostMap) -> None:
    planner = _fig63_planner(valley, horizon=6.0, bound="norm")
    plan = planner.solve(FIG63["r0"], FIG63["r_des"], kappa=100.0)
    assert plan.success, plan.message
    speed = np.linalg.norm(plan.controls, axis=1)
    assert speed.max() <= FIG63["u_max"] * (1 + BOUND_SLACK)
    assert speed.max() == pytest.approx(FIG63["u_max"], rel=1e-6)
    assert np.abs(plan.controls).max() < FIG63["u_max"] * (1 - 1e-3)  # the box alone would allow more
    # needs 3.4 / 0.7 = 4.86 s in the box, 3.4 sqrt(2) / 0.7 = 6.87 s in norm
    diagonal = planner.solve((1.7, -1.7), (-1.7, 1.7), kappa=0.0)
    assert diagonal.status == PRECHECK_STATUS and "unreachable" in diagonal.message
    box = _fig63_planner(valley, horizon=6.0).solve((1.7, -1.7), (-1.7, 1.7), kappa=0.0)
    assert box.success


def test_path_stays_on_an_asymmetric_map(valley: CostMap) -> None:
    """The spline is 0 off the map, so the nodes are bounded by each axis's own range."""
    y, z = np.linspace(-2.0, 2.0, 41), np.linspace(-2.0, 0.5, 26)
    uphill_down = CostMap(y, z, np.tile(-3.0 * z, (y.size, 1)))  # cheaper the higher z
    planner = HorizonPlanner(uphill_down, HorizonOptions(horizon=8.0, u_max=0.7))
    plan = planner.solve((1.7, -1.7), (-1.7, -1.7), kappa=5.0)
    assert plan.success, plan.message
    assert plan.positions[:, 1].max() == pytest.approx(0.5, abs=1e-5)  # pressed against the edge
    assert plan.positions[:, 1].max() <= 0.5 + 1e-7


# --- kappa > 0 on a map with a valley -----------------------------------------------------------


def test_cost_bends_the_path_and_never_beats_the_straight_path_by_losing(valley: CostMap) -> None:
    """Larger kappa: closer to the valley; the optimum's J <= the straight path's J (same rule)."""
    planner = _fig63_planner(valley, horizon=5.0)
    _, line, line_u = straight_path(FIG63["r0"], FIG63["r_des"], 5.0, planner.options.intervals)
    lows = []
    for kappa in FIG63["kappas"][1:]:
        plan = planner.solve(FIG63["r0"], FIG63["r_des"], kappa=kappa)
        assert plan.success, plan.message
        assert plan.objective == pytest.approx(planner.objective(plan.positions, plan.controls, kappa), rel=1e-12)
        assert plan.objective <= planner.objective(line, line_u, kappa) - 1e-3
        lows.append(plan.positions[:, 1].max())
    assert np.all(np.diff(lows) > 0.01)  # monotone in kappa
    assert lows[-1] < -1.0 + 0.2  # but no further than the valley floor


def test_refinement_in_n_converges(valley: CostMap) -> None:
    """Piecewise-constant controls with exact dynamics and a trapezoidal cost: J_N is O(h^2).

    Measured: successive differences of J shrink by 4-5 per halving of h; the path's largest
    distance from the N = 320 path is 5e-3 at N = 20, 1e-4 at N = 80.
    """
    values, paths = [], []
    common = np.linspace(0.0, 5.0, 41)
    for n in (20, 40, 80, 160, 320):
        planner = _fig63_planner(valley, horizon=5.0, intervals=n)
        plan = planner.solve(FIG63["r0"], FIG63["r_des"], kappa=0.8)
        assert plan.success, plan.message
        values.append(plan.objective)
        paths.append(np.column_stack([np.interp(common, plan.times, plan.positions[:, j]) for j in range(2)]))
    dj = np.abs(np.diff(values))
    assert np.all(dj[1:] < dj[:-1] / 3.0), dj
    error = [np.abs(p - paths[-1]).max() for p in paths[:-1]]
    assert error[0] > error[1] > error[2] and max(error[2:]) < 2e-4, error


# --- warm starts and shifting -------------------------------------------------------------------


def test_shift_moves_the_plan_along_time(planner: HorizonPlanner) -> None:
    plan = planner.solve(FORMATION["r0"], FORMATION["r_des"], kappa=1.0)
    k = 10  # 1 s at h = 0.1 s
    moved = planner.shift(plan, 1.0)
    np.testing.assert_allclose(moved.positions[:-k], plan.positions[k:], atol=1e-12)
    np.testing.assert_allclose(moved.positions[-k:], np.tile(plan.positions[-1], (k, 1)), atol=1e-12)
    np.testing.assert_allclose(moved.controls[:-k], plan.controls[k:], atol=1e-12)
    np.testing.assert_allclose(moved.controls[-k:], 0.0, atol=1e-12)
    np.testing.assert_allclose(moved.lam_g[: 2 * (50 - k)], plan.lam_g[2 * k : 100], atol=1e-12)
    retimed = planner.shift(plan, 1.0, retime=True)
    np.testing.assert_allclose(retimed.positions[[0, -1]], plan.positions[[k, -1]], atol=1e-12)
    for shifted in (moved, retimed):  # still satisfies r_{k+1} = r_k - h u_k
        np.testing.assert_allclose(np.diff(shifted.positions, axis=0), -0.1 * shifted.controls, atol=1e-12)


def test_warm_start_from_the_solution_uses_its_multipliers(planner: HorizonPlanner) -> None:
    plan = planner.solve(FORMATION["r0"], FORMATION["r_des"], kappa=1.0)
    again = planner.solve(FORMATION["r0"], FORMATION["r_des"], kappa=1.0, warm=plan)
    assert again.success and again.warm
    assert again.iterations <= 2 < plan.iterations
    assert again.objective == pytest.approx(plan.objective, rel=1e-7)


def _noisy_estimator(visited: list, sigma: float, seed: int):
    rng = np.random.default_rng(seed)
    return lambda t: visited[-1] + (rng.normal(0.0, sigma, 2) if t > 0 else 0.0)


def test_warm_start_takes_fewer_iterations_than_cold(planner: HorizonPlanner, monkeypatch) -> None:
    step, visited = exact_truth(FORMATION["r0"])
    starts = []
    solve = planner.solve

    def spy(r0, r_des, *, kappa=None, warm=None):
        starts.append(warm)
        return solve(r0, r_des, kappa=kappa, warm=warm)

    monkeypatch.setattr(planner, "solve", spy)
    result = run_receding_horizon(
        planner, _noisy_estimator(visited, 0.02, 1), step, target=FORMATION["r_des"], t_final=10.0, kappa=1.0
    )
    monkeypatch.undo()
    assert result.converged_fraction == 1.0
    for previous, warm in zip(result.records, starts[1:]):  # the last plan moved on by T_e
        assert warm.shifted_by == pytest.approx(previous.plan.shifted_by + 1.0)
        np.testing.assert_allclose(warm.positions[0], previous.plan.positions[10], atol=1e-12)
    warm = [r for r in result.records if r.warm]
    cold = [planner.solve(r.estimate, FORMATION["r_des"], kappa=1.0) for r in warm]
    assert len(warm) == 9 and not result.records[0].warm
    assert sum(r.iterations for r in warm) < 0.8 * sum(p.iterations for p in cold)
    for record, fresh in zip(warm, cold):  # same optimum either way
        np.testing.assert_allclose(record.plan.positions, fresh.positions, atol=1e-5)


# --- the receding loop --------------------------------------------------------------------------


def test_loop_kappa_zero_closes_the_distance_geometrically(planner: HorizonPlanner) -> None:
    step, visited = exact_truth(FORMATION["r0"])
    result = run_receding_horizon(
        planner, lambda t: visited[-1], step, target=FORMATION["r_des"], t_final=5.5, t_execute=1.0, kappa=0.0
    )
    assert result.solves == 6 and result.failures == 0
    gap = np.linalg.norm(np.array(visited) - FORMATION["r_des"], axis=1)
    expected = gap[0] * np.concatenate([0.8 ** np.arange(6), [0.8**5 * 0.9]])  # last cycle cut to 0.5 s
    np.testing.assert_allclose(gap, expected, rtol=1e-6)
    assert result.records[-1].segment.duration == pytest.approx(0.5)
    assert result.control_effort == pytest.approx(
        sum(np.sum(np.diff(r.segment.times) * np.sum(r.segment.controls**2, 1)) for r in result.records)
    )


def test_loop_falls_back_to_the_shifted_plan_and_counts_it(planner: HorizonPlanner) -> None:
    step, visited = exact_truth(FORMATION["r0"])
    off_map = np.array([5.0, 5.0])  # a bad estimate at t = 2 s: the solve is rejected

    def estimate(t: float) -> np.ndarray:
        return off_map if t == 2.0 else visited[-1]

    result = run_receding_horizon(planner, estimate, step, target=FORMATION["r_des"], t_final=4.0, kappa=1.0)
    assert result.failures == 1 and result.converged_fraction == pytest.approx(0.75)
    bad = result.records[2]
    assert bad.fallback and not bad.success and bad.status == PRECHECK_STATUS and "outside" in bad.message
    expected = planner.shift(result.records[1].plan, 1.0)
    np.testing.assert_allclose(bad.plan.positions, expected.positions, atol=1e-12)
    np.testing.assert_allclose(bad.segment.controls, expected.controls[:10], atol=1e-12)
    assert result.records[3].success and result.records[3].warm
    assert "cycle 2" in result.summary()["failure_messages"][0]


def test_loop_survives_ipopt_failing_every_cycle(valley: CostMap) -> None:
    starved = HorizonPlanner(valley, HorizonOptions(horizon=5.0, u_max=0.7, max_iter=1))
    step, visited = exact_truth(FORMATION["r0"])
    result = run_receding_horizon(starved, lambda t: visited[-1], step, target=FORMATION["r_des"], t_final=3.0)
    assert result.failures == 3 and result.statuses == ("Maximum_Iterations_Exceeded",) * 3
    assert all(r.plan.status == HOLD_STATUS for r in result.records)  # nothing solved yet: hold
    np.testing.assert_allclose(visited[-1], FORMATION["r0"])
    assert np.all(np.isfinite(result.truths))


# --- failures and bad input ---------------------------------------------------------------------


def test_unreachable_target_is_a_status_not_a_hang(valley: CostMap) -> None:
    planner = _fig63_planner(valley, horizon=4.0)  # needs 3.4 / 0.7 = 4.86 s
    plan = planner.solve(FIG63["r0"], FIG63["r_des"], kappa=0.3)
    assert not plan.success and plan.status == PRECHECK_STATUS and plan.iterations == 0
    assert "unreachable" in plan.message and "4.857" in plan.message
    assert np.all(np.isfinite(plan.positions)) and np.all(np.isfinite(plan.controls))


def test_ipopt_failure_is_reported_with_its_own_status(valley: CostMap) -> None:
    planner = HorizonPlanner(valley, HorizonOptions(horizon=5.0, max_iter=2))
    plan = planner.solve(FIG63["r0"], FIG63["r_des"], kappa=0.8)
    assert not plan.success
    assert plan.status == "Maximum_Iterations_Exceeded" and plan.status in plan.message


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("intervals", 1),
        ("horizon", 0.0),
        ("u_max", -0.7),
        ("R", ((1.0, 0.0), (0.0, 0.0))),
        ("R", ((1.0, 1.0), (0.0, 1.0))),
        ("kappa", -0.1),
        ("bound", "circle"),
        ("velocity_sign", 2.0),
        ("max_iter", 0),
    ],
)
def test_options_reject_bad_values_by_name(field: str, value) -> None:
    with pytest.raises(ProblemValueError, match=f"^{field}:"):
        HorizonOptions(**{field: value})


def test_bad_points_and_loop_settings_are_typed_errors(planner: HorizonPlanner) -> None:
    with pytest.raises(ProblemValueError, match="^r0:"):
        planner.solve((np.nan, 0.0), FORMATION["r_des"])
    with pytest.raises(ProblemValueError, match="^kappa:"):
        planner.solve(FORMATION["r0"], FORMATION["r_des"], kappa=-1.0)
    step, _ = exact_truth(FORMATION["r0"])
    with pytest.raises(ProblemValueError, match="^t_execute:"):
        run_receding_horizon(planner, lambda t: FORMATION["r0"], step, target=FORMATION["r_des"], t_final=10.0,
                             t_execute=6.0)
    with pytest.raises(ProblemValueError, match="^estimate:"):
        run_receding_horizon(planner, lambda t: (np.inf, 0.0), step, target=FORMATION["r_des"], t_final=1.0)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"y": [0, 1, 1, 2], "z": [0, 1, 2, 3], "values": np.zeros((4, 4))}, "y"),
        ({"y": [0, 1, 2, 3], "z": [0, 1, 2], "values": np.zeros((4, 3))}, "z"),
        ({"y": [0, 1, 2, 3], "z": [0, 1, 2, 3], "values": np.zeros((3, 4))}, "values"),
        ({"y": [0, 1, 2, 3], "z": [0, 1, 2, 3], "values": np.full((4, 4), np.nan)}, "values"),
    ],
)
def test_cost_map_rejects_bad_tables_by_name(kwargs: dict, field: str) -> None:
    with pytest.raises(ProblemValueError, match=f"^{field}:"):
        CostMap(**kwargs)
