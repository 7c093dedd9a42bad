"""Formation-parameter selection (§5.2): Fig 5.4 and Fig 5.6 reproductions and cross-checks."""

import dataclasses

import numpy as np
import pytest

from trajopt.problems import load_problem
from trajopt.problems.formation.problem import pattern_subset
from trajopt.solvers import solve
from trajopt.observability.gramian import sensitivity_gramian, unobservability_index
from trajopt.observability.sensitivity import circle_rankine_output, circle_rankine_rhs, forward_sensitivities
from trajopt.vehicles import heading_for_course

# targets.md, Chapter 5, Fig 5.4: one vehicle, radius 10, Rankine (30, 0.6, 0.8), ±20 %.
FIG_5_4 = {
    "unobservable_below": 20.0,   # ξ = ∞ for |c0| < r_max − radius (and at the tangent circle, 20)
    "argmin": 28.0,               # minimum at |c0|* ≈ 28: the unit grid's node, exactly
    "grows_beyond": 40.0,         # ξ increases for |c0| > 40
}
# Fig 5.6 on the coarse grid below (centre distance every 4, radius every 2): the optimum's
# centre is the node nearest r_max = 30 (28 or 32, half a spacing away); "small" radius.
FIG_5_6_COARSE = {"r_max": 30.0, "center_tolerance": 2.0, "radius_at_most": 15.0}
LOG10_XI_STEP_TOLERANCE = 0.0043  # 1 % in ξ


@pytest.fixture(scope="module")
def fig54():
    problem = load_problem("problems/rankine_circle_center.toml")
    return problem, solve(problem, "grid")


def test_fig_5_4_reproduction(fig54):
    problem, result = fig54
    assert result.success
    d = result.map.center_distance.values
    xi = result.map.unobservability_index.values[:, 0]
    np.testing.assert_array_equal(d, np.arange(0.0, 81.0))  # the unit grid the claims are pinned on
    # the optimum on the unit grid: a ±10 % perturbation instead of ±20 % moves it to 29
    assert result.x["center_distance"] == FIG_5_4["argmin"]
    assert d[np.nanargmin(np.where(np.isfinite(xi), xi, np.nan))] == FIG_5_4["argmin"]
    # the ∞ boundary between 20 and 21: circles inside or tangent to r_max leave μ unobservable
    inside = d <= FIG_5_4["unobservable_below"]
    assert np.all(np.isinf(xi[inside])), "μ must be unobservable for circles inside r_max"
    assert np.all(np.isfinite(xi[~inside]))
    beyond = d >= FIG_5_4["grows_beyond"]
    assert np.all(np.diff(xi[beyond]) > 0)
    assert result.map.status.values.max() == 0


def test_parallel_matches_grid_exactly(fig54):
    problem, result = fig54
    par = solve(problem, "parallel", n_jobs=2)
    assert par.x == result.x
    np.testing.assert_array_equal(par.map.unobservability_index.values, result.map.unobservability_index.values)
    np.testing.assert_array_equal(par.map.condition_number.values, result.map.condition_number.values)


def test_step_refinement_keeps_xi_within_one_percent(fig54):
    """The problem file's dt = 0.1 against a dt = 0.025 reference on observable candidates."""
    problem, _ = fig54
    d = np.array([21.0, 25.0, 28.0, 33.0, 40.0, 46.0, 60.0, 80.0])
    rad = np.full(d.size, 10.0)
    coarse, _ = problem.gramians(d, rad)
    fine_problem = dataclasses.replace(problem, simulation=dataclasses.replace(problem.simulation, dt=0.025))
    fine, _ = fine_problem.gramians(d, rad)
    err = np.abs(np.log10(unobservability_index(coarse)) - np.log10(unobservability_index(fine)))
    assert err.max() <= LOG10_XI_STEP_TOLERANCE


def test_fused_kernel_matches_numpy_engine(fig54):
    problem, _ = fig54
    d = np.array([5.0, 25.0, 28.0, 45.0, 70.0])
    rad = np.array([10.0, 4.0, 10.0, 25.0, 10.0])
    wf, sf = problem.gramians(d, rad, engine="fused")
    wn, sn = problem.gramians(d, rad, engine="numpy")
    np.testing.assert_array_equal(sf, sn)
    np.testing.assert_allclose(wf, wn, rtol=1e-6, atol=1e-9 * np.abs(wn).max())


@pytest.mark.parametrize("distance, smooth", [(10.0, True), (50.0, True), (28.0, False)])
def test_empirical_gramian_tends_to_ad_sensitivity_gramian_on_the_closed_loop(distance, smooth):
    """ε→0: the empirical Gramian of the simulated closed loop converges to the CasADi
    forward-sensitivity Gramian (2.17) of the same RK4 discretisation.

    Circles that stay on one side of r_max see a smooth flow: central differences converge at
    second order. A circle crossing r_max sees the kink of (3.34); the discrete map is then
    piecewise smooth in Ω and the difference quotient converges once ε is below the spacing
    of its breakpoints.
    """
    from trajopt.flows import RankineVortex
    from trajopt.observability.formations import formation_gramians

    flow = RankineVortex(30, 0.6, 0.8)
    a, horizon, dt = 10.0, 30.0, 0.1
    r0 = np.array([[1j * distance + a]])
    th0, _, _ = heading_for_course(np.pi / 2, flow.velocity(r0))
    y, s = forward_sensitivities(circle_rankine_rhs(a, distance), circle_rankine_output,
                                 [r0.real[0, 0], r0.imag[0, 0], th0[0, 0]], flow.params, horizon, dt)
    w0 = sensitivity_gramian(s, np.linspace(0, horizon, s.shape[0]))
    errs = []
    for frac in (1e-2, 1e-3, 1e-4):
        w, st = formation_gramians(flow, flow.params, frac * flow.params, r0, th0, a, distance=distance,
                                   horizon=horizon, dt=dt, engine="numpy", heading="angle")  # the AD model's state
        assert st[0] == 0
        errs.append(np.abs(w[0] - w0).max() / np.abs(w0).max())
    if smooth:
        orders = np.log10(np.array(errs[:-1]) / np.array(errs[1:]))
        assert np.all(np.abs(orders - 2) < 0.1)
    assert errs[-1] < 1e-6


def test_fig_5_6_pattern_subsets_ordered_by_geometry():
    """Fig 5.6 on a coarse grid: crossing < enclosing < outside < inside (= ∞); optimum is a
    small circle centred near r_max."""
    problem = load_problem("problems/rankine_circle_map.toml",
                           ["decision.center_distance={start=0.0, stop=80.0, num=21}",
                            "decision.radius={start=2.0, stop=40.0, num=20}"])
    result = solve(problem, "grid")
    ds = result.map
    dd, aa = np.meshgrid(ds.center_distance.values, ds.radius.values, indexing="ij")
    sub = pattern_subset(dd, aa, 30.0)
    xi = ds.unobservability_index.values
    strictly_inside = (dd + aa) < 30.0
    assert np.all(np.isinf(xi[strictly_inside]))
    med = {k: np.median(np.log10(xi[(sub == k) & np.isfinite(xi)])) for k in ("crossing", "enclosing", "outside")}
    assert med["crossing"] < med["enclosing"] < med["outside"]
    np.testing.assert_allclose(np.diff(ds.center_distance.values), 4.0)
    c = FIG_5_6_COARSE
    assert abs(result.x["center_distance"] - c["r_max"]) <= c["center_tolerance"]
    assert result.x["radius"] <= c["radius_at_most"]
    assert sub[np.unravel_index(np.nanargmin(np.where(np.isfinite(xi), xi, np.nan)), xi.shape)] == "crossing"


@pytest.mark.slow
def test_fig_5_6_full_map():
    problem = load_problem("problems/rankine_circle_map.toml")
    result = solve(problem, "grid")
    assert result.map.unobservability_index.shape == (81, 40)
    assert result.x["center_distance"] == pytest.approx(28.0, abs=3.0)
    assert result.x["radius"] <= 12.0


def test_validation_resimulates_the_solution(fig54):
    from trajopt.problems.formation.validate import validate

    problem, result = fig54
    v = validate(result)
    assert v.passed, v.verdict.reasons()
    assert {c.name for c in v.verdict.checks} == {"objective_recomputed", "simulation_status",
                                                   "final_formation_error", "objective_finite"}
    assert v.summary["objective_relative_difference"] < 1e-6
    assert v.summary["final_formation_error"] < 0.01 * result.x["radius"]
    assert v.traces.positions.shape[2] == problem.vehicles.n


def test_validation_fails_on_a_tampered_objective(fig54):
    import dataclasses

    from trajopt.problems.formation.validate import validate

    _, result = fig54
    v = validate(dataclasses.replace(result, objective=result.objective * 1.5))
    assert not v.passed
    assert [c.name for c in v.verdict.failed] == ["objective_recomputed"]
    failed = result.with_validation(v)
    assert failed.status.value == "validation_failed" and not failed.success
    assert "objective_recomputed" in failed.message and failed.stats["solver_status"] == "optimal"


def test_validation_fails_on_a_tampered_decision(fig54):
    """The reported objective belongs to (28, 10); claim it for a circle inside r_max instead."""
    import dataclasses

    from trajopt.problems.formation.validate import validate

    _, result = fig54
    v = validate(dataclasses.replace(result, x={"center_distance": 5.0, "radius": 10.0}))
    assert not v.passed
    assert "objective_recomputed" in {c.name for c in v.verdict.failed}
    assert "objective_finite" in {c.name for c in v.verdict.failed}


def test_ipopt_agrees_with_grid_on_fig_5_6_within_grid_spacing():
    """Cross-check: the exhaustive 81 × 40 map and IPOPT on the spline surrogate find the same
    optimum to within one grid spacing (1 in centre distance, 1 in radius)."""
    problem = load_problem("problems/rankine_circle_map.toml")
    grid = solve(problem, "grid")
    ipopt = solve(problem, "ipopt")
    assert ipopt.success, ipopt.message
    assert ipopt.stats["return_status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert abs(ipopt.x["center_distance"] - grid.x["center_distance"]) <= 1.0
    assert abs(ipopt.x["radius"] - grid.x["radius"]) <= 1.0
    # the simulated objective at IPOPT's point is as good as the grid's best to within 5 %
    assert ipopt.objective <= 1.05 * grid.objective


def test_ipopt_iteration_limit_is_a_status():
    problem = load_problem("problems/rankine_circle_center.toml")
    r = solve(problem, "ipopt", max_iter=0, starts=1, refine=0)
    assert r.status.value == "iteration_limit"
    assert "Maximum_Iterations_Exceeded" in r.stats["return_status"]


def test_spirograph_family_at_zero_rotation_is_the_circle_family():
    """A circle in a frame rotating at Ω = 0 is the inertial circle: identical Gramians."""
    none = 'observability.perturbation_limit="none"'
    circle = load_problem("problems/rankine_circle_center.toml", [none])
    spiro = load_problem("problems/rankine_circle_center.toml", ["formation.family=\"spirograph\"", none])
    d, a = np.array([25.0, 30.0, 50.0]), np.array([10.0, 8.0, 12.0])
    wc, sc = circle.gramians(d, a, engine="numpy", heading="angle")  # the rotating-frame model's state
    ws, ss = spiro.gramians(d, a, rotation_rate=np.zeros(3))
    np.testing.assert_array_equal(sc, ss)
    np.testing.assert_allclose(ws, wc, rtol=1e-12, atol=1e-14 * np.abs(wc).max())


def test_spirograph_scan_has_rotation_rate_coordinate():
    p = load_problem("problems/rankine_circle_center.toml",
                     ["formation.family=\"spirograph\"", 'observability.perturbation_limit="none"',
                      "decision.center_distance={start=20.0, stop=40.0, num=3}",
                      "decision.rotation_rate={start=0.0, stop=0.0125, num=2}", "decision.radius=20.0",
                      "observability.horizon=60.0"])
    r = solve(p, "grid")
    assert r.success
    assert set(r.map.unobservability_index.dims) == {"center_distance", "radius", "rotation_rate"}
    assert "rotation_rate" in r.x
    assert np.isfinite(r.map.unobservability_index.values).all()


def test_validation_engines_agree_on_the_closed_loop(fig54):
    """The CasADi closed loop and the numpy model fly the same trajectory and give the same
    Gramian (same RK4, same equations, independent implementations)."""
    from trajopt.problems.formation.validate import _closed_loop_casadi, _closed_loop_numpy

    problem, result = fig54
    d, a = result.x["center_distance"], result.x["radius"]
    t1, r1, th1, w1, s1 = _closed_loop_casadi(problem, d, a)
    t2, r2, th2, w2, s2 = _closed_loop_numpy(problem, d, a, heading="angle")  # the CasADi loop's state
    assert s1 == s2 == 0
    np.testing.assert_allclose(t1, t2)
    assert np.abs(r1 - r2).max() < 1e-9 * a
    np.testing.assert_allclose(w1, w2, rtol=1e-9, atol=1e-12 * np.abs(w2).max())


def test_validation_by_the_numpy_engine_for_the_centre_law():
    """The prescribed-centre law (3.71) has no CasADi form here: the numpy model validates it."""
    from trajopt.problems.formation.validate import validate

    p = load_problem("problems/rankine_circle_center.toml",
                     ["steering.law=\"center\"", "decision.center_distance={start=26.0, stop=30.0, num=3}",
                      "observability.horizon=60.0"])
    r = solve(p, "grid")
    v = validate(r)
    assert v.passed, v.verdict.reasons()
    assert v.summary["engine"].startswith("numpy")


def _perturbed_positions(problem, distance: float, radius: float, dt: float) -> np.ndarray:
    """Positions every 1 time unit of the 2G perturbed closed loops of one candidate (numpy model)."""
    from trajopt.control import CircleFormation
    from trajopt.observability.formations import perturbation_batch, start_on_circle
    from trajopt.simulate import integrate
    from trajopt.vehicles import PlanarParticles

    flow = problem.flow.build()
    theta = np.asarray(flow.params, dtype=float)
    pts, _ = perturbation_batch(theta[None], problem.observability.perturbation * np.abs(theta)[None])
    pts = pts.reshape(-1, theta.size)
    r0, h0, _ = start_on_circle(flow, np.array([1j * distance]), np.array([radius]), 1, 1)
    steer = CircleFormation(radius=radius, distance=distance, direction=1, gain=problem.steering.gain,
                            nu_max=problem.steering.nu_max)
    model = PlanarParticles(flow, steer, u_max=problem.vehicles.u_max, theta_true=pts)
    n = len(pts)
    sim = integrate(model.rhs, (np.repeat(r0, n, 0), np.repeat(h0, n, 0)), problem.observability.horizon, dt,
                    store=True)
    return sim.states[0][:: round(1.0 / dt), :, 0]


@pytest.mark.parametrize(("v_max", "distance", "sensitive"), [(0.6, 28.0, False), (1.0, 27.0, True)])
def test_sensitive_perturbed_loop_is_why_strong_vortex_designs_fail_validation(v_max, distance, sensitive):
    """docs/studies/formation_selection.md, "Sweeping the vortex strength": without the feasible limit, at v_max = 1.0 the +20 % flow makes the chosen circle's loop step-sensitive.

    Halving the step moves one perturbed trajectory along its circle by many length units, and
    the solver's index disagrees with the CasADi re-simulation, so the verdict fails; at the
    shipped v_max = 0.6 every perturbed loop agrees under halving and the verdict passes.
    """
    from trajopt.problems.formation.validate import validate

    # the circle the full grid chooses at this v_max (docs/studies/formation_selection.md), scored alone
    p = load_problem("rankine_circle_center", overrides=[
        f"flow.v_max={v_max}", f"decision.center_distance={{start={distance}, stop={distance}, num=1}}",
        'observability.perturbation_limit="none"'])
    moved = np.abs(_perturbed_positions(p, distance, 10.0, 0.1) - _perturbed_positions(p, distance, 10.0, 0.05))
    result = solve(p, "grid")
    passed = validate(result).verdict.passed
    if sensitive:
        assert moved.max() > 5.0 and not passed
    else:
        assert moved.max() < 0.05 and passed


def test_split_step_scores_with_the_split_kernel_at_that_step():
    """``simulation.split_step`` reaches the split kernel (and only it): the map's candidates equal the
    kernel run at dt = split_step, and ``dt`` stays the step of everything else."""
    sub = ["decision.center_distance={start=20.0, stop=40.0, num=3}", "decision.radius={start=1.0, stop=21.0, num=3}",
           'simulation.engine="fused_split"']
    p = load_problem("rankine_circle_map", overrides=[*sub, "simulation.split_step=0.5"])
    assert p.simulation.dt == 0.1 and p.describe()["scoring_step"] == 0.5
    d, a = np.meshgrid([20.0, 30.0, 40.0], [1.0, 11.0, 21.0], indexing="ij")
    w, status = p.gramians(d.ravel(), a.ravel())
    w2, _ = load_problem("rankine_circle_map", overrides=[*sub, "simulation.dt=0.5"]).gramians(d.ravel(), a.ravel())
    np.testing.assert_array_equal(w, w2)
    at_dt = load_problem("rankine_circle_map", overrides=sub).gramians(d.ravel(), a.ravel())[0]
    assert not np.array_equal(w, at_dt)  # a different step, so not the same bits
    ok = (status == 0) & np.isfinite(unobservability_index(at_dt))
    xi, xi_dt = unobservability_index(w)[ok], unobservability_index(at_dt)[ok]
    assert np.max(np.abs(np.log10(xi) - np.log10(xi_dt))) <= LOG10_XI_STEP_TOLERANCE
