"""Wake studies: reproductions of Figs 6.2–6.5, verdicts that fail on broken results, bad input,
and the guidance status table.

Expected values and their tolerances are in :data:`EXPECTED` (targets.md, Chapter 6 rows); the
shipped problem files are solved once per module.
"""

import dataclasses
import json
import math

import numpy as np
import pytest

from trajopt.problems import load_problem
from trajopt.problems.wake_guidance.validate import validate as validate_guidance
from trajopt.problems.wake_observability.validate import validate as validate_observability
from trajopt.solvers import Status, solve
from trajopt.solvers.guidance import GUIDANCE_STATUS, guidance_status
from trajopt.app.cli import main
from trajopt.app.run import run_study
from trajopt.flows.lifting_line import STATE_NAMES
from trajopt.guidance import EXCEPTION_STATUS, HOLD_STATUS, PRECHECK_STATUS, straight_path
from trajopt.guidance.closed_loop import CommandLaw, RecedingHorizonLaw, convergence_time, run_closed_loop
from trajopt.vehicles.follower import relative_step

#: targets.md, Chapter 6, with the tolerance each test states
EXPECTED = {
    # Fig 6.2: xi ~7 orders of magnitude larger 2 wingspans out than at the origin ("roughly": ±1.5)
    "growth_orders": 7.0,
    "growth_tolerance": 1.5,
    # Fig 6.2 note: Gamma_L least observable over most of the map at Gamma_L ~ 1 ("most": > 80 %) ...
    "gamma_least_observable_fraction": 0.8,
    # ... the positions at a physically sized Gamma_L ~ 0.05 (> 90 %)
    "position_least_observable_fraction": 0.9,
    # the map is symmetric in z_L (mirrored positions scored afresh), relative
    "symmetry_rtol": 1e-8,
    # Fig 6.3: V_y = 0.7 wingspans/s throughout (IPOPT's bound slack, 1e-6 relative)
    "v_y_max": 0.7,
    "bound_rtol": 1e-6,
    # Fig 6.3: kappa = 0 is the straight minimum-energy path (to IPOPT's tolerance)
    "straight_tolerance": 1e-6,
    # Figs 6.4/6.5: the slot reached with the estimate, within 0.1 wingspans (the number)
    "slot_tolerance": 0.1,
    # final estimate within two filter cells of the truth in y_L and z_L
    "estimate_cells": 2.0,
}


def _failed(validation) -> set[str]:
    return {c.name for c in validation.verdict.failed}


@pytest.fixture(scope="module")
def maps():
    """Fig 6.2 for both Gamma_L cases, solved and validated."""
    return {g: run_study(load_problem(name)) for g, name in ((1.0, "wake_observability"),
                                                            (0.05, "wake_observability_physical"))}


@pytest.fixture(scope="module")
def sweep():
    """Fig 6.3: the kappa sweep, solved and validated."""
    return run_study(load_problem("rhc_kappa_sweep"))


@pytest.fixture(scope="module")
def loops():
    """Figs 6.4 and 6.5: the closed loops, solved and validated."""
    return {name: run_study(load_problem(name)) for name in ("formation_flight_rhc", "refuelling_rhc")}


# ----------------------------------------------------------------------------- Fig 6.2
def test_fig6_2_map_is_solved_validated_and_symmetric(maps):
    for r in maps.values():
        assert r.status is Status.OPTIMAL, r.message
        assert r.validation.passed, r.validation.verdict.reasons()
        xi = r.map.unobservability_index.values
        assert r.map.sizes["y_L"] == r.map.sizes["z_L"] == 201
        np.testing.assert_allclose(xi, xi[:, ::-1], rtol=EXPECTED["symmetry_rtol"])
        assert r.validation.summary["symmetry_max_relative_difference"] <= EXPECTED["symmetry_rtol"]


def test_fig6_2_xi_grows_by_about_seven_orders_at_two_wingspans(maps):
    for r in maps.values():
        growth = r.validation.summary["growth_orders"]
        assert abs(growth - EXPECTED["growth_orders"]) <= EXPECTED["growth_tolerance"], growth


def test_fig6_2_high_xi_pockets_run_diagonally(maps):
    """The record's diagonal-pocket claim holds on both files (excess 0.96, 0.65 orders at Γ_L = 1;
    0.89, 0.39 at Γ_L = 0.05; recomputed here on the rings), and its measure gives 0 on a ξ that
    depends on |r| only, a negative excess on pockets along the axes, a positive one on pockets
    along the diagonals."""
    from trajopt.problems.wake_observability.validate import POCKET_ORDERS, POCKET_RINGS, diagonal_excess

    th = np.linspace(0.0, 2 * np.pi, 361)[:-1]
    for name, r in maps.items():
        p = r.problem
        (pockets,) = [c for c in validate_observability(r).reproduction if "pockets" in c.claim]
        assert pockets.holds, name
        for radius in POCKET_RINGS:
            xi = p.observability.at_points(p.model.line(), radius * np.cos(th), radius * np.sin(th))["unobservability_index"]
            lx = np.log10(xi)
            deg = np.rad2deg(th) % 90.0
            mine = np.median(lx[np.abs(deg - 45.0) < 15.0]) - np.median(lx[(deg < 15.0) | (deg > 75.0)])
            assert pockets.measured[f"r={radius:g}"] == pytest.approx(mine, abs=1e-12)
            assert mine > POCKET_ORDERS
    assert diagonal_excess(th, np.full(th.size, 3.0)) == 0.0
    assert diagonal_excess(th, 3.0 + np.cos(4 * th)) < -1.0  # maxima on the axes (cos 4θ = 1 at 0°, 90°, ...)
    assert diagonal_excess(th, 3.0 - np.cos(4 * th)) > 1.0  # maxima on the diagonals


def test_fig6_2_least_observable_state_depends_on_gamma_scale(maps):
    """targets.md, note under Fig 6.2."""
    los1 = maps[1.0].map.least_observable_state.values
    los005 = maps[0.05].map.least_observable_state.values
    assert np.mean(los1 == STATE_NAMES.index("Gamma_L")) > EXPECTED["gamma_least_observable_fraction"]
    assert np.mean(los005 != STATE_NAMES.index("Gamma_L")) > EXPECTED["position_least_observable_fraction"]


def test_fig6_2_verdict_fails_on_a_tampered_map(maps):
    r = maps[1.0]
    ds = r.map.copy(deep=True)
    ds["unobservability_index"].values[0, 0] *= 1.01
    broken = dataclasses.replace(r, map=ds)
    assert "loop_baseline" in _failed(validate_observability(broken))
    ds = r.map.copy(deep=True)
    ds["least_observable_state"].values[:] = 0.0
    assert {"least_observable_state", "least_observable_agrees"} <= _failed(
        validate_observability(dataclasses.replace(r, map=ds)))


def test_wake_map_file_writes_map_nc(tmp_path, capsys):
    import xarray as xr

    assert main(["run", "wake_observability", "--out", str(tmp_path / "m")]) == 0
    ds = xr.open_dataset(tmp_path / "m" / "map.nc", engine="h5netcdf")
    assert {"unobservability_index", "condition_number", "least_observable_state"} <= set(ds.data_vars)
    assert (tmp_path / "m" / "fig6_2_observability.png").exists()


# ----------------------------------------------------------------------------- Fig 6.3
def _plans(sweep):
    return dict(zip(sweep.details.kappas, sweep.details.plans))


def test_fig6_3_kappa_0_is_the_analytic_straight_path(sweep):
    assert sweep.status is Status.OPTIMAL and sweep.validation.passed, sweep.validation.verdict.reasons()
    plan = _plans(sweep)[0.0]
    r0, r_des = sweep.problem.endpoints()
    opts = sweep.details.planner.options
    _, pos, ctl = straight_path(r0, r_des, opts.horizon, opts.intervals)
    np.testing.assert_allclose(plan.positions, pos, atol=EXPECTED["straight_tolerance"])
    np.testing.assert_allclose(plan.controls, np.tile([0.7, 0.0], (opts.intervals, 1)),
                               atol=EXPECTED["straight_tolerance"])


def test_fig6_3_v_y_at_its_bound_throughout(sweep):
    for plan in _plans(sweep).values():
        np.testing.assert_allclose(plan.controls[:, 0], EXPECTED["v_y_max"], rtol=EXPECTED["bound_rtol"])


def test_fig6_3_larger_kappa_bends_towards_lower_xi(sweep):
    """The mean exact log xi along the path falls, and the largest deviation from the straight path
    grows, as kappa increases (the paths climb towards the follower, Fig 6.3a)."""
    rows = sweep.validation.summary["plans"]
    mean_cost = [row["mean_cost_along_path"] for row in rows]
    deviation = sweep.x["max_deviation"]
    assert sweep.x["kappa"] == [0.0, 0.1, 0.3, 0.8]
    assert np.all(np.diff(mean_cost) < 0), mean_cost
    assert np.all(np.diff(deviation) > 0), deviation
    assert deviation[1] > 0.5  # kappa = 0.1 already bends by half a wingspan


def test_fig6_3_optimum_does_not_exceed_the_straight_path(sweep):
    for row in sweep.extra["plans"]:
        assert row["objective"] <= row["straight_objective"] * (1 + 1e-9), row
    doc = sweep.to_dict()
    assert {"objective", "straight_objective", "interpolation_error"} <= set(doc["plans"][0])


def test_fig6_3_verdict_fails_on_a_tampered_objective(sweep):
    rows = [dict(row) for row in sweep.extra["plans"]]
    rows[2]["objective"] *= 1.3  # above the straight path (29.4 against 24.0)
    broken = dataclasses.replace(sweep, extra={**sweep.extra, "plans": rows})
    failed = _failed(validate_guidance(broken))
    assert "objective_exact[kappa=0.3]" in failed and "not_above_straight[kappa=0.3]" in failed


# ----------------------------------------------------------------------------- Figs 6.4 / 6.5
@pytest.mark.parametrize("name", ["formation_flight_rhc", "refuelling_rhc"])
def test_fig6_4_6_5_closed_loop_reaches_the_slot_with_the_estimate(loops, name):
    r = loops[name]
    assert r.status is Status.FEASIBLE and r.validation.passed, r.validation.verdict.reasons()
    assert r.extra["slot_miss"] <= EXPECTED["slot_tolerance"]
    h = r.details.history
    cells = np.abs(np.asarray(r.extra["final_estimate"]) - np.asarray(r.extra["final_position"])) / h.spacing[:2]
    assert cells.max() <= EXPECTED["estimate_cells"]
    assert r.extra["ipopt_solves"] == 15 and r.extra["ipopt_failures"] == 0
    assert h.times[-1] == pytest.approx(15.0) and h.times.size == 76  # 5 Hz for 15 s, and t = 0
    assert math.isfinite(r.extra["filter_convergence_time"])
    doc = json.loads(r.to_json())
    assert {"final_position", "final_estimate", "filter_convergence_time", "control_effort", "ipopt_solves",
            "ipopt_failures"} <= set(doc)


def test_closed_loop_verdict_fails_on_a_tampered_final_position(loops):
    r = loops["formation_flight_rhc"]
    moved = [r.extra["final_position"][0] + 0.3, r.extra["final_position"][1]]
    failed = _failed(validate_guidance(dataclasses.replace(r, extra={**r.extra, "final_position": moved})))
    assert {"truth_reflown", "slot_reached", "estimate_at_truth"} <= failed
    est = [r.extra["final_estimate"][0], r.extra["final_estimate"][1] + 0.5]
    assert {"estimate_at_truth", "estimate_recorded"} <= _failed(
        validate_guidance(dataclasses.replace(r, extra={**r.extra, "final_estimate": est})))


def test_closed_loop_figures_draw_from_the_traces(loops, tmp_path):
    from trajopt.problems.wake_guidance.figures import figures

    drawn = figures(loops["refuelling_rhc"], tmp_path)
    assert [p.name for _, p in drawn] == ["closed_loop.png"] and drawn[0][1].exists()


# ----------------------------------------------------------------------------- the loop's pieces
def test_sensing_loop_moves_the_truth_by_the_relative_kinematics():
    """(6.9): the leader moves opposite to the follower's commands; the filter updates at 5 Hz."""
    loop = load_problem("refuelling_rhc").closed_loop()
    start = loop.truth
    u = np.array([[0.5, -0.2], [0.1, 0.3]])
    end = loop.fly([0.0, 0.3, 1.0], u)
    expected = relative_step(relative_step(start, u[0], 0.3), u[1], 0.7)
    np.testing.assert_allclose(end, expected[:2], atol=1e-14)
    np.testing.assert_allclose(end, start[:2] - 0.3 * u[0] - 0.7 * u[1], atol=1e-14)
    h = loop.history()
    np.testing.assert_allclose(h.times, [0.0, 0.2, 0.4, 0.6, 0.8, 1.0])
    np.testing.assert_allclose(h.mean_commands()[1], (0.1 * u[0] + 0.1 * u[1]) / 0.2)
    assert h.control_effort() == pytest.approx(0.3 * 0.29 + 0.7 * 0.1)


def test_convergence_time_is_the_first_instant_from_which_the_error_stays_inside():
    t = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    errors = [[3.0, 0.0], [0.5, 0.5], [2.0, 0.1], [1.0, 1.0], [0.2, 0.0], [0.0, 0.9]]
    assert convergence_time(t, errors) == 0.6
    assert convergence_time(t, np.zeros((6, 2))) == 0.0
    assert convergence_time(t, [[0.0, 0.0]] * 5 + [[1.5, 0.0]]) == math.inf
    assert convergence_time(t, [[0.0, 0.0]] * 5 + [[1.5, 0.0]], tolerance=2.0) == 0.0


def test_a_command_law_flies_the_same_loop_and_reports_the_same_keys():
    """The hook for feedback laws (e.g. a level-set law): a saturated proportional law on the estimate."""
    p = load_problem("refuelling_rhc")
    target = np.asarray(p.guidance.target)

    def command(t, estimate):
        return np.clip(estimate - target, -0.7, 0.7)  # ṙ = −u drives r towards the target

    out = run_closed_loop(CommandLaw(command, "proportional"), p.closed_loop(), 15.0)
    s = out.summary()
    assert {"final_position", "final_estimate", "filter_convergence_time", "control_effort", "guidance"} <= set(s)
    assert s["guidance"]["commands"] == 75
    assert np.linalg.norm(np.asarray(s["final_position"]) - target) <= EXPECTED["slot_tolerance"]


# ----------------------------------------------------------------------------- statuses and fallbacks
def test_guidance_status_table_covers_the_planner_strings():
    assert GUIDANCE_STATUS[PRECHECK_STATUS] is Status.INFEASIBLE
    assert GUIDANCE_STATUS[EXCEPTION_STATUS] is Status.SOLVER_ERROR
    assert GUIDANCE_STATUS[HOLD_STATUS] is Status.SOLVER_ERROR
    assert guidance_status("Solve_Succeeded") is Status.OPTIMAL
    assert guidance_status("Maximum_Iterations_Exceeded") is Status.ITERATION_LIMIT
    assert guidance_status("something new") is Status.SOLVER_ERROR


def test_forced_iteration_limit_is_iteration_limit():
    r = solve(load_problem("rhc_kappa_sweep"), "ipopt", max_iter=1)
    assert r.status is Status.ITERATION_LIMIT
    assert set(r.stats["return_status"]) == {"Maximum_Iterations_Exceeded"}
    assert "Maximum_Iterations_Exceeded" in r.message
    loop = solve(load_problem("refuelling_rhc"), "ipopt", max_iter=1)
    assert loop.status is Status.ITERATION_LIMIT and loop.extra["ipopt_failures"] == 15
    assert np.all(np.isfinite(loop.details.history.truth))


class _OffMapOnce:
    """A sensing loop whose estimate is off the cost map at one planning instant (a bad cycle)."""

    def __init__(self, loop, at: float):
        self.loop, self.at = loop, at

    def __getattr__(self, name):
        return getattr(self.loop, name)

    def estimate(self):
        return np.array([5.0, 5.0]) if abs(self.loop.time - self.at) < 1e-9 else self.loop.estimate()


def test_a_failed_cycle_is_counted_and_flies_the_shifted_previous_plan():
    from trajopt.guidance import HorizonPlanner

    p = load_problem("formation_flight_rhc")
    planner = HorizonPlanner(p.cost_map(), p.horizon_options())
    law = RecedingHorizonLaw(planner, p.guidance.target, 1.0, 2.0)
    out = run_closed_loop(law, _OffMapOnce(p.closed_loop(), 3.0), 15.0)
    record = out.record
    bad = record.records[3]
    assert record.failures == 1 and record.solves == 15
    assert bad.status == PRECHECK_STATUS and bad.fallback and bad.plan.shifted_by == pytest.approx(1.0)
    assert guidance_status(bad.status) is Status.INFEASIBLE
    np.testing.assert_allclose(bad.segment.controls[0], record.records[2].plan.controls[10], atol=1e-12)
    assert all(r.success for i, r in enumerate(record.records) if i != 3)
    assert np.all(np.isfinite(out.history.truth))


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("args, field", [
    (["wake_observability", "--set", "decision.y_L=0.0125", "--set", "decision.z_L=0.0"], "decision.y_L"),
    (["formation_flight_rhc", "--set", "guidance.start=[0.0125, 0.0]"], "guidance.start"),
    (["wake_observability", "--set", "observability.gamma_l=-1"], "observability.gamma_l"),
    (["formation_flight_rhc", "--set", "truth.gamma_l=0"], "truth.gamma_l"),
    (["rhc_kappa_sweep", "--set", "cost.gamma_l=0"], "cost.gamma_l"),
    (["wake_observability", "--set", "model.n_vortices=1"], "model.n_vortices"),
    (["formation_flight_rhc", "--set", "model.n_vortices=1"], "model.n_vortices"),
    (["formation_flight_rhc", "--set", "guidance.horizon=0.5"], "guidance.horizon"),
    (["rhc_kappa_sweep", "--set", "guidance.horizon=4.0"], "guidance.target"),
    (["formation_flight_rhc", "--set", "cost.points=201"], "cost.points"),
    (["formation_flight_rhc", "--set", "guidance.target=[3.0, 0.0]"], "guidance.target"),
    (["formation_flight_rhc", "--set", "estimator.gamma_bounds=[0.0, 0.1]"], "estimator.gamma_bounds"),
])
def test_bad_input_is_one_line_naming_the_field(tmp_path, capsys, args, field):
    assert main(["run", *args, "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"trajopt: error: {field}: "), err
