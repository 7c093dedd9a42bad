"""Closed-loop validation of a solved formation (independent of the kernel that scored it).

The chosen formation is flown under the steering law (3.77) or (3.71) by an engine other than the
compiled kernel that scored it — CasADi's RK4 of the closed loop written in symbols
(:func:`trajopt.observability.sensitivity.circle_rankine_rhs`, one vehicle in a Rankine vortex under the
distance law: the shipped Fig 5.4/5.6 files), else the batched numpy model of (3.12) — its
Gramian (2.15) recomputed from those trajectories, and the trajectory summarised. Each engine is
pinned against the reference model in ``tests/test_model_copies.py``. The verdict holds the run to:

* ``objective_recomputed`` — the numpy engine's objective within 1 % of the solver's (both
  integrate the same closed loop with RK4 at the same step; they differ by round-off and by the
  order of operations only, so 1 % is loose and a real mismatch is far larger);
* ``simulation_status`` — no trajectory flagged (NaN, domain exit, stall);
* ``final_formation_error`` — at the end of the horizon the circle centre of every vehicle within
  ``FORMATION_TOLERANCE`` of the radius from the prescribed one (the law converges exponentially;
  a vehicle that cannot hold the circle, e.g. infeasible under Theorem 1, leaves it);
* ``objective_finite`` — the chosen formation is observable.

The reproduction record (Figs 5.4 and 5.6, read off the map) is
:mod:`trajopt.problems.formation.claims`'s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trajopt.problems.formation.claims import reproduction_claims
from trajopt.verdict import Validation, Verdict, at_most, holds, relative_difference

__all__ = ["validate", "fly_formation", "FormationTrace", "OBJECTIVE_TOLERANCE", "FORMATION_TOLERANCE"]

#: relative difference allowed between the solver's objective and the closed-loop recomputation
OBJECTIVE_TOLERANCE = 0.01
#: final circle-centre error allowed, as a fraction of the formation radius
FORMATION_TOLERANCE = 0.05


@dataclass(frozen=True)
class FormationTrace:
    """What the formation figures draw: the stored closed loop of the chosen formation.

    Attributes
    ----------
    t : ndarray, shape (T,)
    positions : ndarray of complex, shape (T, 1, N)
    headings : ndarray, shape (T, 1, N)
    formation_error : ndarray, shape (T, 1, N)
        Distance of each vehicle's circle centre from the prescribed one.
    """

    t: np.ndarray
    positions: np.ndarray
    headings: np.ndarray
    formation_error: np.ndarray


def fly_formation(problem, center_distance: float, radius: float, *, store_every: int = 5):
    """Simulate the formation ``(center_distance, radius)`` of a formation-selection problem.

    Returns
    -------
    (sim, steering, model) : the :class:`trajopt.simulate.Simulation` (states stored every
        ``store_every`` steps), the steering law and the closed-loop model.
    """
    from trajopt.control import CircleFormation
    from trajopt.observability.formations import start_on_circle
    from trajopt.simulate import integrate
    from trajopt.vehicles import PlanarParticles

    flow = problem.flow.build()
    c0 = center_distance * np.exp(1j * np.deg2rad(problem.formation.center_azimuth))
    r0, h0, _ = start_on_circle(flow, c0, radius, problem.vehicles.n, problem.formation.sign)
    law = dict(distance=center_distance) if problem.steering.law == "distance" else dict(center=c0)
    steer = CircleFormation(radius=radius, direction=problem.formation.sign, gain=problem.steering.gain,
                            nu_max=problem.steering.nu_max, **law)
    model = PlanarParticles(flow, steer, u_max=problem.vehicles.u_max)
    sim = integrate(model.rhs, (r0, h0), problem.observability.horizon, problem.simulation.dt,
                    monitor=model.monitor, store=True, store_every=store_every)
    return sim, steer, model


def _casadi_applies(p) -> bool:
    """Whether the CasADi closed loop of :func:`trajopt.observability.sensitivity.circle_rankine_rhs` models ``p``."""
    return (p.flow.model == "rankine" and p.vehicles.n == 1 and p.steering.law == "distance"
            and p.formation.family == "circle")


def _closed_loop_casadi(p, d: float, a: float):
    """Nominal trajectory and Gramian by the CasADi engine (one vehicle, Rankine, distance law)."""
    from trajopt.observability.formations import start_on_circle
    from trajopt.observability.gramian import empirical_observability_gramian
    from trajopt.observability.sensitivity import circle_rankine_output, circle_rankine_rhs, rk4_ensemble

    flow = p.flow.build()
    c0 = d * np.exp(1j * np.deg2rad(p.formation.center_azimuth))
    r0, h0, _ = start_on_circle(flow, c0, a, 1, p.formation.sign)
    x0 = np.array([r0[0, 0].real, r0[0, 0].imag, h0[0, 0]])
    rhs = circle_rankine_rhs(a, d, direction=p.formation.sign, gain=p.steering.gain, u_max=p.vehicles.u_max,
                             nu_max=p.steering.nu_max)
    horizon, dt = p.observability.horizon, p.simulation.dt
    theta = np.asarray(flow.params, dtype=float)

    def observe(points: np.ndarray) -> np.ndarray:
        return rk4_ensemble(rhs, circle_rankine_output, np.repeat(x0[None], len(points), axis=0), points,
                            horizon, dt)[1]

    eps = _perturbations(p, flow, theta, c0, a)
    t = np.linspace(0.0, horizon, round(horizon / dt) + 1)
    w = empirical_observability_gramian(observe, theta, eps, t)
    states, _ = rk4_ensemble(rhs, circle_rankine_output, x0[None], theta[None], horizon, dt)
    r = (states[0, :, 0] + 1j * states[0, :, 1])[:, None, None]
    th = states[0, :, 2][:, None, None]
    idx = [flow.param_names.index(q) for q in p.observability.observed]
    ok = bool(np.all(np.isfinite(states)))
    return t, r, th, w[np.ix_(idx, idx)][None], 0 if ok else 1


def _perturbations(p, flow, theta: np.ndarray, c0: complex, a: float) -> np.ndarray:
    """The perturbation sizes the problem scores the circle ``(c0, a)`` with: ``perturbation · |θ|`` (or the
    plain size), halved into the feasible set with ``perturbation_limit = "feasible"``."""
    from trajopt.observability.formations import feasible_perturbations

    eps = p.observability.perturbation * np.abs(theta)
    eps = np.where(eps > 0, eps, p.observability.perturbation)
    if p.observability.perturbation_limit == "feasible":
        eps = feasible_perturbations(flow, theta, eps, np.array([c0]), a, p.formation.sign)[0][0]
    return eps


def _closed_loop_numpy(p, d: float, a: float, heading: str = "unit"):
    """Nominal trajectory and Gramian by the batched numpy model (any flow, vehicles, law); the
    Gramian's heading carried as ``heading`` (the compiled kernels' unit vector by default)."""
    sim, _, _ = fly_formation(p, d, a, store_every=1)
    w, status = p.gramians(np.array([d]), np.array([a]), engine="numpy", heading=heading)
    r, th = sim.states
    return sim.t, r, th, w, max(int(sim.status.max()), int(np.max(status)))


def validate(result) -> Validation:
    """Fly the solved formation, recompute its objective and return the verdict (module notes)."""
    from trajopt.control import CircleFormation
    from trajopt.observability.gramian import metric
    from trajopt.vehicles import course_speed

    p = result.problem
    if p.formation.family == "spirograph":
        return _validate_spirograph(result)
    d, a = result.x["center_distance"], result.x["radius"]
    engine = "casadi" if _casadi_applies(p) else "numpy"
    t, r, th, w, flagged = (_closed_loop_casadi if engine == "casadi" else _closed_loop_numpy)(p, d, a)
    c0 = d * np.exp(1j * np.deg2rad(p.formation.center_azimuth))
    law = dict(distance=d) if p.steering.law == "distance" else dict(center=c0)
    steer = CircleFormation(radius=a, direction=p.formation.sign, gain=p.steering.gain, nu_max=p.steering.nu_max,
                            **law)
    flow = p.flow.build()
    f = (np.stack([flow.velocity(r[k], None, t[k]) for k in range(len(t))]) if flow.time_varying
         else flow.velocity(r))
    e, _ = course_speed(th, f)
    c = steer.centers(r, e)
    err = np.abs(np.abs(c) - d) if p.steering.law == "distance" else np.abs(c - c0)
    recomputed = float(metric(w, p.observability.metric, p.observability.rtol)[0])
    rel = relative_difference(recomputed, result.objective)
    dth = np.diff(np.unwrap(th, axis=0), axis=0) / (t[1] - t[0])
    checks = (
        at_most("objective_recomputed", rel, OBJECTIVE_TOLERANCE,
                f"{engine} engine {recomputed:.6g} against the solver's {result.objective:.6g} (relative difference)"),
        holds("simulation_status", flagged == 0,
              "no trajectory flagged" if flagged == 0 else f"trajectory flagged with status {flagged}"),
        at_most("final_formation_error", float(err[-1].max()) / a, FORMATION_TOLERANCE,
                "circle-centre error at the end of the horizon over the radius"),
        holds("objective_finite", bool(np.isfinite(recomputed)), "the chosen formation is observable"),
    )
    summary = {
        "engine": f"{engine} (independent of the compiled scoring kernel)",
        "objective_recomputed": recomputed,
        "objective_relative_difference": rel,
        "max_formation_error": float(err.max()),
        "final_formation_error": float(err[-1].max()),
        "mean_turn_rate_squared": float(np.mean(dth**2)),
    }
    subsets = _pattern_subset_summary(result)
    if subsets is not None:
        summary["pattern_subsets"] = subsets
    every = max(1, len(t) // 300)
    return Validation(Verdict(checks), summary, FormationTrace(t[::every], r[::every], th[::every], err[::every]),
                      reproduction_claims(result))


def _validate_spirograph(result) -> Validation:
    """Spirograph formations: recompute the objective by a second, un-batched evaluation."""
    p = result.problem
    from trajopt.observability.gramian import metric

    x = result.x
    w, status = p.gramians(np.array([x["center_distance"]]), np.array([x["radius"]]),
                           rotation_rate=np.array([x["rotation_rate"]]))
    recomputed = float(metric(w, p.observability.metric, p.observability.rtol)[0])
    rel = relative_difference(recomputed, result.objective)
    checks = (at_most("objective_recomputed", rel, OBJECTIVE_TOLERANCE, "single-candidate re-evaluation"),
              holds("simulation_status", int(np.max(status)) == 0, "no trajectory flagged"),
              holds("objective_finite", bool(np.isfinite(recomputed)), "the chosen formation is observable"))
    return Validation(Verdict(checks), {"objective_recomputed": recomputed, "objective_relative_difference": rel})


def _pattern_subset_summary(result) -> dict | None:
    """Candidates, unobservable count and median log10 objective per pattern subset (Fig 5.5)."""
    from trajopt.problems.formation.problem import pattern_subset

    p, ds = result.problem, result.map
    if ds is None or p.flow.model != "rankine" or not all(ds.sizes.get(k, 1) > 1 for k in ("center_distance", "radius")):
        return None
    sub = pattern_subset(*np.meshgrid(ds.center_distance.values, ds.radius.values, indexing="ij"), p.flow.r_max)
    obj = ds[p.objective_metric].values
    summary = {}
    for name in ("inside", "crossing", "enclosing", "outside"):
        sel = sub == name
        if sel.any():
            v = obj[sel]
            fin = v[np.isfinite(v)]
            summary[name] = {"candidates": int(sel.sum()), "unobservable": int((~np.isfinite(v)).sum()),
                             "median_log10": float(np.median(np.log10(fin))) if fin.size else None}
    return summary
