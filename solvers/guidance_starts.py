"""Starts and the choice of a multi-start horizon plan (Fig 6.3 and its variants).

A horizon NLP (2.6) on a map as rugged as log ξ has many local optima: from the straight path
alone IPOPT stops in whichever basin that path lies in. The plan run therefore solves it from
several starts and keeps one:

* the straight path and the paths of :func:`trajopt.guidance.bent_starts` (bent across the
  straight line by a half and a full sine);
* the fast-marching path of the same cost (:func:`fast_marching_start`): the global optimum
  of ``∫ l ds`` on the map's grid (2.7) with ``l = κ (c − c_min) / v + v``, the running cost
  (2.6) per unit length of a path flown at the straight path's speed ``v`` (``∫ (κ c + v²) dt
  = ∫ (κ c / v + v) ds``, shifted by ``κ c_min / v`` so that ``l > 0``), traced down the
  cost-to-go and resampled to the planner's nodes at equal arc length;
* of the successful solves, the one with the lowest objective under the *exact* cost
  (:func:`exact_path_objective`: the model's own log ξ at the nodes and midpoints, Simpson's
  rule, plus the exact control energy), not under the B-spline the NLP minimised: a solve
  that found a low spline value where the map is wrong — along its singular line z_L = 0,
  where ξ is infinite and the spline reads it low — does not win.
"""

from __future__ import annotations

import numpy as np

__all__ = ["fast_marching_start", "exact_path_objective", "choose_plan"]


def fast_marching_start(cost_map, r0: np.ndarray, r_des: np.ndarray, kappa: float, options
                        ) -> tuple[np.ndarray, np.ndarray] | None:
    """The fast-marching path of the running cost, on the planner's nodes (module notes); None
    when the march or the descent does not reach the target (or the map's axes are not uniform,
    which fast marching needs)."""
    from trajopt.errors import TrajoptError
    from trajopt.levelset import cost_to_go, follow_path

    r0, r_des = np.asarray(r0, dtype=float), np.asarray(r_des, dtype=float)
    c = np.asarray(cost_map.values, dtype=float)
    finite = np.isfinite(c)
    if not finite.any():
        return None
    v = max(float(np.linalg.norm(r_des - r0)) / options.horizon, 1e-9)
    lo = float(c[finite].min())
    cost = np.where(finite, kappa * (c - lo) / v + v, np.inf)
    try:
        field = cost_to_go((cost_map.y, cost_map.z), cost, r_des)
        traced = follow_path(field, r0, gain=10.0, u_max=1.0, motion_sign=1)
    except TrajoptError:
        return None
    if not traced.reached:
        return None
    path = np.vstack([traced.path, r_des])
    seg = np.hypot(*np.diff(path, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    at = np.linspace(0.0, s[-1], options.intervals + 1)
    positions = np.column_stack([np.interp(at, s, path[:, 0]), np.interp(at, s, path[:, 1])])
    positions[0], positions[-1] = r0, r_des
    controls = np.clip(np.diff(positions, axis=0) / (options.velocity_sign * options.step), -options.u_max, options.u_max)
    return positions, controls


def exact_path_objective(problem, positions: np.ndarray, controls: np.ndarray, kappa: float, options) -> float:
    """(2.6) of a plan under the exact cost: ``Σ_k h/6 (c_k + 4 c_{k+½} + c_{k+1}) κ + h u_kᵀ R u_k``
    (inf where the exact cost is infinite on the path)."""
    mid = 0.5 * (positions[1:] + positions[:-1])
    c_nodes = problem.exact_cost(positions)
    c_mid = problem.exact_cost(mid)
    h = options.step
    state = h / 6.0 * float(np.sum(c_nodes[:-1] + 4.0 * c_mid + c_nodes[1:]))
    r = np.asarray(options.R, dtype=float)
    energy = h * float(np.einsum("ki,ij,kj->", controls, r, controls))
    total = kappa * state + energy
    return total if np.isfinite(total) else float("inf")


def choose_plan(problem, plans: list, kappa: float, options) -> tuple[int, list[float]]:
    """Index of the plan to keep and every plan's exact objective (inf for a failed solve).

    The successful plan with the lowest exact objective (the first of the plans within a
    relative 1e-9 of it, so that starts converging to one optimum keep the straight start's);
    when none has a finite one, the successful plan with the lowest objective; when none
    succeeded, the first (the straight start's, whose failure is then reported).
    """
    exact = [exact_path_objective(problem, p.positions, p.controls, kappa, options) if p.success else float("inf")
             for p in plans]
    ok = [i for i, p in enumerate(plans) if p.success]
    if not ok:
        return 0, exact
    finite = [i for i in ok if np.isfinite(exact[i])]
    if finite:
        best = min(exact[i] for i in finite)
        return next(i for i in finite if exact[i] <= best + 1e-9 * abs(best)), exact
    return min(ok, key=lambda i: plans[i].objective), exact
