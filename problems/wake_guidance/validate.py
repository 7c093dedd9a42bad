"""Verdict on a guidance run, by paths independent of the one that produced it.

A plan run (Fig 6.3), for every κ:

* ``reaches_target`` — the plan's controls re-flown by the relative kinematics (6.13)
  (:func:`trajopt.vehicles.follower.relative_trajectory`, not the NLP's defects) end within
  ``reach_tolerance`` of the target (IPOPT meets the defects to its tolerance, 1e-8 each, so
  N of them add up to well below 1e-6);
* ``objective_exact`` — the reported objective against an independent quadrature of (2.6):
  ``quadrature_points`` Gauss–Legendre nodes per interval of the re-flown path, with the
  *exact* cost (the per-point Gramian, not the B-spline) and the exact control energy, within
  ``objective_rtol`` relative (the difference is the spline's interpolation error plus the
  trapezoidal rule's: 3e-4 at most on the Fig 6.3 paths, so 1 % leaves room for paths that
  run closer to z_L = 0, where the lifting line's collocation-scale structure is what the
  spline smooths; a wrong objective or a dropped term is far larger);
* ``not_above_straight`` — the optimum does not exceed the straight path's objective under the
  same cost, the straight path built afresh here (1e-9 relative slack);
* ``within_bounds`` — every command within ``u_max`` (1e-6 relative, IPOPT's bound slack);
* ``straight_at_kappa_0`` — with κ = 0 the plan is the analytic straight path to 1e-6.

Its reproduction record (Fig 6.3a–b): V_y at its bound throughout (every command within
``VY_BOUND_SLACK = 1e-3`` of ``u_max``) and, in increasing κ, paths bent further from the
straight one through lower mean log ξ.

A closed loop (Figs 6.4–6.5):

* ``truth_reflown`` — the commands flown, integrated afresh by (6.13) from the start, end at the
  reported final position (to 1e-9);
* ``slot_reached`` — the reported final position within ``slot_tolerance`` of the target
  (0.1 wingspans: the issue's number);
* ``estimate_at_truth`` — the reported final estimate within ``estimate_cells`` grid cells of
  the final position in both y_L and z_L (two cells: the MAP is a grid node, and near z_L = 0,
  where both slots lie, ΔC_p is even in z_L so z_L is the weakest direction);
* ``estimate_recorded`` — the reported estimate is the filter's last MAP;
* ``planning_solves`` — the fraction of failed planning solves (each flew the shifted previous
  plan) at most ``max_fallback_fraction``;
* ``within_bounds`` and ``finite`` — no command beyond ``u_max``, no NaN in the records.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from trajopt.verdict import Claim, Validation, Verdict, at_most, holds, relative_difference
from trajopt.vehicles.follower import relative_position_rate, relative_trajectory

__all__ = ["validate", "GuidanceTrace", "exact_objective"]

_BOUND_SLACK = 1e-6
#: Fig 6.3b: how far below u_max a command may be and V_y still count as "at its bound" (relative)
VY_BOUND_SLACK = 1e-3


@dataclass(frozen=True, eq=False)
class GuidanceTrace:
    """What the guidance figures draw.

    Attributes
    ----------
    cost_y, cost_z, cost : ndarray
        The cost map's axes and log ξ table (ny, nz).
    target : ndarray, shape (2,)
    run : object
        :class:`trajopt.solvers.guidance.PlanRun` (plans) or
        :class:`trajopt.guidance.closed_loop.ClosedLoopResult` (closed loop).
    """

    cost_y: np.ndarray
    cost_z: np.ndarray
    cost: np.ndarray
    target: np.ndarray
    run: Any


def exact_objective(problem, r0: np.ndarray, controls: np.ndarray, step: float, kappa: float, points: int) -> float:
    """(2.6) of piecewise-constant controls from ``r0``: Gauss–Legendre quadrature of the exact cost.

    Parameters
    ----------
    problem : WakeGuidance
    r0 : ndarray, shape (2,)
    controls : ndarray, shape (N, 2)
        Held over intervals of ``step`` s.
    kappa : float
    points : int
        Quadrature nodes per interval.
    """
    path = relative_trajectory(r0, controls, step)
    nodes, weights = np.polynomial.legendre.leggauss(points)
    s = 0.5 * (nodes + 1.0)
    pts = path[:-1, None, :] + s[None, :, None] * (path[1:] - path[:-1])[:, None, :]
    cost = problem.exact_cost(pts.reshape(-1, 2)).reshape(pts.shape[:2])
    state = float(np.sum(cost * (0.5 * weights)[None, :]) * step)
    weight = np.asarray(problem.horizon_options().R, dtype=float)
    energy = float(step * np.einsum("ki,ij,kj->", controls, weight, controls))
    return kappa * state + energy


def _validate_plan(result) -> Validation:
    from trajopt.guidance import straight_path

    p, run, v = result.problem, result.details, result.problem.validation
    opts = run.planner.options
    r0, r_des = p.endpoints()
    _, s_pos, s_ctl = straight_path(r0, r_des, opts.horizon, opts.intervals, opts.velocity_sign)
    checks, rows = [], []
    for kappa, plan, reported in zip(run.kappas, run.plans, result.extra["plans"]):
        tag = f"[kappa={kappa:g}]"
        flown = relative_trajectory(r0, plan.controls, opts.step)
        reach = float(np.linalg.norm(flown[-1] - r_des))
        exact = exact_objective(p, r0, plan.controls, opts.step, kappa, v.quadrature_points)
        rel = relative_difference(exact, reported["objective"])
        straight = run.planner.objective(s_pos, s_ctl, kappa)
        excess = (reported["objective"] - straight) / max(abs(straight), 1e-12)
        u_top = float(np.max(np.abs(plan.controls))) / opts.u_max - 1.0
        checks += [
            at_most("reaches_target" + tag, reach, v.reach_tolerance,
                    "distance from the target of the plan's controls re-flown by (6.13), wingspans"),
            at_most("objective_exact" + tag, rel, v.objective_rtol,
                    f"reported J {reported['objective']:.6g} against {exact:.6g} by Gauss-Legendre quadrature of the "
                    "exact cost along the re-flown path (relative)"),
            at_most("not_above_straight" + tag, excess, 1e-9,
                    f"(J* - J_straight) / J_straight; straight path J = {straight:.6g} under the same cost"),
            at_most("within_bounds" + tag, u_top, _BOUND_SLACK, "largest |command| / u_max - 1"),
        ]
        if kappa == 0.0:
            dev = float(np.max(np.abs(plan.positions - s_pos)))
            checks.append(at_most("straight_at_kappa_0", dev, 1e-6,
                                  "largest distance of the kappa = 0 plan from the analytic straight path, wingspans"))
        rows.append({"kappa": kappa, "reflown_miss": reach, "objective_exact_quadrature": exact,
                     "objective_relative_difference": rel, "straight_objective": straight,
                     "mean_cost_along_path": exact_path_mean(p, flown)})
    finite = all(np.all(np.isfinite(pl.positions)) and np.all(np.isfinite(pl.controls)) for pl in run.plans)
    checks.append(holds("finite", finite, "no NaN in any plan"))
    cm = p.cost_map()
    trace = GuidanceTrace(cm.y, cm.z, cm.values, r_des, run)
    return Validation(Verdict(tuple(checks)), {"plans": rows}, trace, _plan_claims(run, rows, s_pos, opts.u_max))


def _plan_claims(run, rows: list[dict], straight: np.ndarray, u_max: float) -> tuple[Claim, ...]:
    """Fig 6.3a–b: V_y at its bound throughout, and a larger κ bends the path toward observable regions.

    "At its bound" is ``min_k |V_y,k| ≥ (1 − VY_BOUND_SLACK) u_max`` over every plan. "Bends toward
    observable regions" is, in increasing κ, a strictly larger largest distance from the straight
    path and a strictly lower mean exact log ξ along the re-flown path.
    """
    order = np.argsort(run.kappas)
    vy = min(float(np.min(np.abs(pl.controls[:, 0]))) / u_max for pl in run.plans)
    bend = [float(np.max(np.linalg.norm(run.plans[i].positions - straight, axis=1))) for i in order]
    mean = [rows[i]["mean_cost_along_path"] for i in order]
    bends = len(order) > 1 and bool(np.all(np.diff(bend) > 0) and np.all(np.diff(mean) < 0))
    kappas = [float(run.kappas[i]) for i in order]
    return (
        Claim("6.3b", "V_y at its bound throughout (smallest |V_y| / u_max over every plan)",
              vy >= 1.0 - VY_BOUND_SLACK, vy, f">= {1.0 - VY_BOUND_SLACK:g}"),
        Claim("6.3a", "larger κ bends the path toward observable regions (largest distance from the straight path, "
                      "wingspans, and mean exact log ξ along the path, in increasing κ)", bends,
              {"kappa": kappas, "bend": bend, "mean_log_xi": mean},
              "bend strictly increasing and mean log ξ strictly decreasing in κ"),
    )


def exact_path_mean(problem, path: np.ndarray) -> float:
    """Mean of the exact log ξ over the nodes of a path (N+1, 2) (for "bends toward lower ξ")."""
    cost = problem.exact_cost(path)
    return float(np.mean(cost[np.isfinite(cost)])) if np.isfinite(cost).any() else float("nan")


def _validate_closed_loop(result) -> Validation:
    p, outcome, v = result.problem, result.details, result.problem.validation
    h, record = outcome.history, outcome.record
    r0, r_des = p.endpoints()
    reported = result.extra
    final = np.asarray(reported["final_position"], dtype=float)
    estimate = np.asarray(reported["final_estimate"], dtype=float)
    moved = np.diff(h.piece_times)[:, None] * relative_position_rate(h.piece_controls)
    reflown = r0 + moved.sum(axis=0)
    reflown_error = float(np.linalg.norm(reflown - final))
    miss = float(np.linalg.norm(final - r_des))
    cells = float(np.max(np.abs(estimate - final) / h.spacing[:2]))
    recorded = float(np.max(np.abs(estimate - h.estimate[-1, :2])))
    fallback = record.failures / record.solves if record.solves else 1.0
    u_top = float(np.max(np.abs(h.piece_controls))) / p.guidance.u_max - 1.0 if h.piece_controls.size else 0.0
    arrays = [h.truth, h.estimate, h.piece_controls, *h.marginals.values()]
    finite = all(np.all(np.isfinite(a)) for a in arrays)
    checks = (
        at_most("truth_reflown", reflown_error, 1e-9,
                "distance between the reported final position and the commands re-flown by (6.13) from the start"),
        at_most("slot_reached", miss, v.slot_tolerance,
                f"distance of the true final position from the slot {r_des.tolist()}, wingspans"),
        at_most("estimate_at_truth", cells, v.estimate_cells,
                "largest error of the final estimate in y_L, z_L, in filter grid cells"),
        at_most("estimate_recorded", recorded, 1e-12, "reported final estimate against the filter's last MAP"),
        at_most("planning_solves", fallback, v.max_fallback_fraction,
                f"fraction of the {record.solves} planning solves that failed and flew the fallback"),
        at_most("within_bounds", u_top, _BOUND_SLACK, "largest |command| / u_max - 1"),
        holds("finite", finite, "no NaN in the truth, estimates, commands or marginals"),
    )
    summary = {
        "slot_miss": miss,
        "reflown_error": reflown_error,
        "final_estimate_error_cells": cells,
        "fallback_fraction": fallback,
        "filter_convergence_time": outcome.filter_convergence_time(v.convergence_cells),
        "convergence_cells": v.convergence_cells,
        "gamma_l_final_error_cells": float(abs(h.estimate[-1, 2] - h.truth[-1, 2]) / h.spacing[2]),
    }
    cm = p.cost_map()
    figure = "6.5" if float(np.linalg.norm(r_des)) < 1e-12 else "6.4"  # refuelling at (0, 0), else formation flight
    claims = (Claim(figure, "the receding-horizon law reaches r_des with the estimate (slot miss, wingspans; final "
                    "estimate error, cells)", bool(checks[1].passed and checks[2].passed),
                    {"slot_miss": miss, "final_estimate_error_cells": cells},
                    f"miss <= {v.slot_tolerance:g}, estimate <= {v.estimate_cells:g} cells"),)
    return Validation(Verdict(checks), summary, GuidanceTrace(cm.y, cm.z, cm.values, r_des, outcome), claims)


def validate(result) -> Validation:
    """The verdict of a plan run or a closed loop (module notes)."""
    if result.problem.run_kind == "plan":
        return _validate_plan(result)
    return _validate_closed_loop(result)
