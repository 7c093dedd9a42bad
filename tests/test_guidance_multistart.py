"""Multi-start horizon plans: the bent and fast-marching starts, the exact objective, the choice.

Known answers: the bent paths' geometry; Simpson's rule exact on a cost quadratic along a
straight path; the choice by the exact cost among successful solves. On Fig 6.3 variants that
the other tests do not fly (other targets), the multi-start plan is never worse under the exact
cost than the straight start's and is markedly better where that start stops in a poor basin;
the fast-marching start (the grid's global optimum of ∫ l ds) is the one that wins on one of them.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from trajopt.errors import ProblemValueError
from trajopt.guidance import HorizonOptions, HorizonPlanner, bent_starts, gaussian_sum_map, straight_path
from trajopt.problems import load_problem
from trajopt.solvers import solve
from trajopt.solvers.guidance_starts import choose_plan, exact_path_objective, fast_marching_start

BOUNDS = ((-2.0, 2.0), (-2.0, 2.0))


def _options(**kw) -> HorizonOptions:
    return HorizonOptions(**{"intervals": 20, "horizon": 5.0, "u_max": 0.7, **kw})


def test_bent_starts_bend_across_the_straight_line_by_their_amplitude():
    opts = _options()
    r0, rd = np.array([1.0, -1.0]), np.array([-1.0, -1.0])
    starts = bent_starts(r0, rd, opts, BOUNDS, amplitudes=(-0.5, 0.5))
    assert len(starts) == 4
    _, straight, _ = straight_path(r0, rd, opts.horizon, opts.intervals, opts.velocity_sign)
    for (q, u), a in zip(starts[:2], (-0.5, 0.5)):  # half sines: largest offset |a| at mid-horizon, along z
        assert q.shape == (21, 2) and u.shape == (20, 2)
        np.testing.assert_array_equal(q[[0, -1]], [r0, rd])
        off = q - straight
        np.testing.assert_allclose(off[:, 0], 0.0, atol=1e-12)  # the normal of a line along y is z
        assert off[10, 1] == pytest.approx(-a)  # n = (-d_z, d_y)/|d| = (0, -1) for d = (-2, 0)
        assert np.all(np.abs(u) <= opts.u_max)
    q, _ = starts[2]  # a full sine crosses the line at mid-horizon
    assert q[10, 1] == pytest.approx(-1.0)


def test_bent_starts_stay_inside_the_map():
    q, _ = bent_starts(np.array([1.9, 1.9]), np.array([-1.9, 1.9]), _options(), BOUNDS, amplitudes=(-1.5,))[0]
    assert q[:, 1].max() < 2.0


def test_exact_objective_is_simpson_on_a_quadratic_cost():
    """c(r) = y² along r(t) = r0 + (rd − r0) t/T: ∫ κ c dt + T uᵀRu, exact for Simpson's rule; κ = 0.7,
    a non-identity R."""
    opts = _options(R=((2.0, 0.0), (0.0, 3.0)))
    r0, rd = np.array([1.5, -0.5]), np.array([-0.5, 0.5])
    _, q, u = straight_path(r0, rd, opts.horizon, opts.intervals, opts.velocity_sign)
    problem = SimpleNamespace(exact_cost=lambda pts: np.asarray(pts)[:, 0] ** 2)
    kappa, T = 0.7, opts.horizon
    y0, dy = r0[0], rd[0] - r0[0]
    state = T * (y0**2 + y0 * dy + dy**2 / 3.0)
    energy = T * (2.0 * u[0, 0] ** 2 + 3.0 * u[0, 1] ** 2)
    assert exact_path_objective(problem, q, u, kappa, opts) == pytest.approx(kappa * state + energy, rel=1e-12)
    infinite = SimpleNamespace(exact_cost=lambda pts: np.where(np.asarray(pts)[:, 1] > 0.4, np.inf, 1.0))
    assert exact_path_objective(infinite, q, u, kappa, opts) == float("inf")


def test_the_choice_is_the_lowest_exact_objective_among_successful_plans():
    opts = _options()
    r0, rd = np.array([1.0, 0.0]), np.array([-1.0, 0.0])
    _, q, u = straight_path(r0, rd, opts.horizon, opts.intervals, opts.velocity_sign)
    problem = SimpleNamespace(exact_cost=lambda pts: np.abs(np.asarray(pts)[:, 1]))

    def plan(offset, success=True, objective=1.0):
        return SimpleNamespace(positions=q + [0.0, offset], controls=u, success=success, objective=objective)

    plans = [plan(0.5), plan(0.2), plan(0.0, success=False), plan(0.3)]
    chosen, exact = choose_plan(problem, plans, 1.0, opts)
    assert chosen == 1 and exact[2] == float("inf") and exact[1] < exact[3] < exact[0]
    assert choose_plan(problem, [plan(0.1, False), plan(0.0, False)], 1.0, opts)[0] == 0
    tied = [plan(0.2), plan(0.2)]
    assert choose_plan(problem, tied, 1.0, opts)[0] == 0  # one optimum reached twice: the first start's


def test_solve_starts_returns_the_straight_start_first_and_refuses_a_misshapen_start():
    cm = gaussian_sum_map([(0.0, 0.0)], [0.5], [3.0], points=41)
    opts = _options(kappa=1.0)
    planner = HorizonPlanner(cm, opts)
    r0, rd = np.array([1.5, 0.0]), np.array([-1.5, 0.0])
    starts = bent_starts(r0, rd, opts, cm.bounds, amplitudes=(-1.0, 1.0))
    plans = planner.solve_starts(r0, rd, starts)
    assert len(plans) == 5 and all(p.success for p in plans)
    assert plans[0].objective == pytest.approx(planner.solve(r0, rd).objective, rel=1e-9)
    # the bump at the origin has a way round on either side: the two half-sine starts take one each
    assert plans[1].positions[10, 1] * plans[2].positions[10, 1] < 0
    assert plans[1].objective == pytest.approx(plans[2].objective, rel=1e-6)  # mirror images
    with pytest.raises(ProblemValueError, match="^starts:"):
        planner.solve_starts(r0, rd, [(starts[0][0][:-1], starts[0][1])])


def test_fast_marching_start_reaches_the_target_on_the_planner_nodes():
    cm = gaussian_sum_map([(0.0, 0.0)], [0.5], [3.0], points=41)
    opts = _options()
    r0, rd = np.array([1.5, 0.0]), np.array([-1.5, 0.0])
    q, u = fast_marching_start(cm, r0, rd, 1.0, opts)
    assert q.shape == (21, 2) and u.shape == (20, 2)
    np.testing.assert_array_equal(q[[0, -1]], [r0, rd])
    assert np.abs(q[:, 1]).max() > 0.3  # it goes round the bump, not over it
    assert np.all(np.abs(u) <= opts.u_max)


def _exact(result) -> list[float]:
    opts = result.details.planner.options
    return [exact_path_objective(result.problem, p.positions, p.controls, k, opts)
            for k, p in zip(result.details.kappas, result.details.plans)]


@pytest.mark.parametrize("target, kappa, gain", [((0.0, -1.0), 0.8, 0.05), ((-1.7, -0.2), 0.3, 0.01)])
def test_multi_start_beats_the_straight_start_on_fig_6_3_variants(target, kappa, gain):
    """Targets the other tests do not fly: the straight start stops in a basin worse by more than
    ``gain`` (relative, exact cost) than the multi-start plan."""
    p = load_problem("rhc_kappa_sweep", [f"guidance.target=[{target[0]}, {target[1]}]", f"guidance.kappa=[{kappa}]"])
    multi, single = _exact(solve(p, "ipopt")), _exact(solve(p, "ipopt", multi_start=False))
    assert multi[0] < (1 - gain) * single[0], (multi, single)


def test_the_fast_marching_start_is_used():
    """(−0.5, 1.5), κ = 0.8: the plan from the fast-marching path is the best under the exact cost
    (0.16 % below the next start's); the chosen plan is at least as good."""
    p = load_problem("rhc_kappa_sweep", ["guidance.target=[-0.5, 1.5]", "guidance.kappa=[0.8]"])
    result = solve(p, "ipopt")
    planner, opts = result.details.planner, result.details.planner.options
    r0, rd = p.endpoints()
    fmm = fast_marching_start(planner.cost_map, r0, rd, 0.8, opts)
    from_fmm = planner.solve_starts(r0, rd, [fmm], kappa=0.8)[1]
    assert from_fmm.success
    chosen = _exact(result)[0]
    assert chosen <= exact_path_objective(p, from_fmm.positions, from_fmm.controls, 0.8, opts) * (1 + 1e-9)
    others = [s["exact_objective"] for s in result.extra["plans"][0]["starts"] if s["start"] != "fast marching"]
    assert chosen < min(others)


def test_fig_6_3_plans_are_unchanged_by_the_multi_start():
    """Every start of the shipped file converges to the straight start's optimum (J* to 1e-6)."""
    p = load_problem("rhc_kappa_sweep")
    multi, single = solve(p, "ipopt"), solve(p, "ipopt", multi_start=False)
    for a, b in zip(multi.extra["plans"], single.extra["plans"]):
        assert a["objective"] == pytest.approx(b["objective"], rel=1e-6)
        assert all(s["success"] for s in a["starts"]) and len(a["starts"]) == 10
