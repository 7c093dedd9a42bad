"""Fly a lateral-line scenario: the filter's tables, the truth, the loop per initial value, the summaries.

The filter's likelihood (7.24)–(7.25) is tabulated once on its grid from the *model* line and
flow (:meth:`LateralLine.measurements`); the truth is measured by a :class:`SensorProbe` of the
*true* line in the *true* flow, so the model error of the problem file enters every step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trajopt.solvers.protocols import ScenarioOutcome
from trajopt.lateral_line.estimation_loop import LoopTrace, run_estimation_loop
from trajopt.lateral_line.rheotaxis import rheotaxis_rate
from trajopt.lateral_line.station_holding import station_holding_velocity, ultimate_bound
from trajopt.estimation import Grid, GridFilter, PrecomputedGaussian
from trajopt.lateral_line.probe import SensorProbe

__all__ = ["LoopSetup", "setup", "fly_one", "run_summary", "fly"]


@dataclass(frozen=True)
class LoopSetup:
    """Everything a run needs that does not depend on the initial value."""

    grid: Grid
    likelihood: PrecomputedGaussian
    probe: SensorProbe
    truth_theta: object  # q -> the true flow's parameter vector
    truth_flow: object
    process_std: dict
    law: object
    sign: float
    command_axis: int


def _grid(problem) -> Grid:
    f = problem.filter
    if problem.scenario == "rheotaxis":
        return Grid({"U": f.U.values(), "alpha_deg": f.alpha_deg.values()})
    return Grid({"y_obs": f.y_obs.values(), "d": f.d.values()})


def _model_theta(problem, grid: Grid) -> np.ndarray:
    """The model flow's parameter vector at every grid node, shape ``grid.shape + (G,)``."""
    mesh = np.broadcast_arrays(*grid.mesh)
    if problem.scenario == "rheotaxis":
        return np.stack([mesh[0], np.deg2rad(mesh[1])], axis=-1)
    fl = problem.flow
    ones = np.ones_like(mesh[0])
    return np.stack([fl.U * ones, 0.0 * ones, fl.x_obs * ones, mesh[0], mesh[1]], axis=-1)


def setup(problem) -> LoopSetup:
    """Tabulate the filter's likelihood and build the truth of ``problem``."""
    grid = _grid(problem)
    line = problem.model_line()
    pred = np.moveaxis(line.measurements(problem.model_flow(), _model_theta(problem, grid)), -1, 0)
    lik = PrecomputedGaussian(pred, problem.sensors.sigmas(), points_shape=grid.shape)
    tr = problem.truth
    dt = problem.loop.dt
    v1, v2 = problem.filter.process_var
    gain, target = problem.loop.gain, problem.loop.target
    if problem.scenario == "rheotaxis":
        theta = lambda q: np.array([tr.U, np.deg2rad(q)])  # noqa: E731
        pstd = {"U": float(np.sqrt(v1 * dt)), "alpha_deg": float(np.rad2deg(np.sqrt(v2 * dt)))}
        law = lambda qh: rheotaxis_rate(qh, target, gain)  # noqa: E731  (7.28), degrees/s
        sign, axis = 1.0, 1
    else:
        theta = lambda q: np.array([tr.U, 0.0, tr.x_obs, q, tr.d])  # noqa: E731
        pstd = {"y_obs": float(np.sqrt(v1 * dt)), "d": float(np.sqrt(v2 * dt))}
        law = lambda qh: station_holding_velocity(qh - target, gain)  # noqa: E731  (7.30), cm/s
        sign, axis = -1.0, 0  # (7.16): the obstacle's offset falls as the foil moves toward it
    return LoopSetup(grid, lik, SensorProbe(problem.truth_line()), theta, problem.truth_flow(), pstd, law, sign, axis)


def fly_one(problem, s: LoopSetup, q0: float, seed: int) -> LoopTrace:
    """One closed-loop run from ``q0`` with the noise of generator ``seed``."""
    rng = np.random.default_rng(seed)
    return run_estimation_loop(lambda q: s.probe.measure(s.truth_flow, s.truth_theta(q)), s.likelihood,
                               GridFilter(s.grid), axis=problem.q_axis, q0=q0, law=s.law, sign=s.sign,
                               steps=problem.loop.steps, dt=problem.loop.dt, measurement_std=problem.sensors.sigmas(),
                               process_std=s.process_std, rng=rng, command_axis=s.command_axis,
                               boundary=problem.filter.boundary)


def run_summary(trace: LoopTrace, target: float, gain: float, transient: float, aux_axis: str) -> dict:
    """Summary of one run: the steady-state filter error ζ, the bound, settling time and errors.

    ``zeta = max |q̂ − q|`` over ``t >= transient``; ``bound = ζ·max(1, 1/K)``
    (:func:`~trajopt.lateral_line.station_holding.ultimate_bound`); the settling time is the first
    time after which ``|q − target|`` stays within the bound; the steady-state error is the mean
    ``|q − target|`` over ``t >= transient``.
    """
    e = trace.q - target
    w = trace.t >= transient
    zeta = float(np.max(np.abs(trace.estimate_error[w])))
    bound = ultimate_bound(zeta, gain)
    outside = np.flatnonzero(np.abs(e) > bound)
    settle = 0.0 if outside.size == 0 else (float(trace.t[outside[-1]] + trace.dt) if outside[-1] + 1 < e.size else float("inf"))
    return {"q0": float(trace.q[0]), "final_state": float(trace.final_q), "zeta": zeta, "bound": bound,
            "settling_time": settle, "steady_state_error": float(np.mean(np.abs(e[w]))),
            "final_estimate": {k: float(v[-1]) for k, v in trace.estimate.items()},
            "median_aux_estimate": float(np.median(trace.estimate[aux_axis][w]))}


def fly(problem) -> ScenarioOutcome:
    """Every run of ``problem`` (nominal first, then the seeded ones) as a ScenarioOutcome."""
    s = setup(problem)
    lp, val = problem.loop, problem.validation
    traces, runs = [], []
    for k, q0 in enumerate(problem.initial_values()):
        tr = fly_one(problem, s, float(q0), problem.seeds.seed + 1000 + k)
        traces.append(tr)
        runs.append(run_summary(tr, lp.target, lp.gain, val.transient, problem.aux_axis))
    nominal = runs[0]
    truth = {problem.q_axis: lp.target, **{k: v for k, v in problem.truth_values().items() if k != "target"}}
    extra = {"final_state": {problem.q_axis: nominal["final_state"]}, "final_estimate": nominal["final_estimate"],
             "truth": truth, "settling_time": nominal["settling_time"],
             "steady_state_error": nominal["steady_state_error"],
             "runs": runs, "model_error": dict(vars(problem.truth)) | {"model_xi0": problem.foil.xi0,
                                                                       "model_length": problem.sensors.length,
                                                                       "model_U": problem.flow.U}}
    worst = max(r["steady_state_error"] for r in runs)
    msg = (f"{problem.scenario}: {len(runs)} runs, nominal final {problem.q_axis} = {nominal['final_state']:.3g}, "
           f"worst steady-state error {worst:.3g}")
    return ScenarioOutcome(x={"final_state": nominal["final_state"]}, objective=nominal["steady_state_error"],
                           message=msg, extra=extra, details={"setup": s, "traces": traces, "runs": runs})
