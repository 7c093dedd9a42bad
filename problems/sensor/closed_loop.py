"""A placement validated by the loop: rheotaxis and station-holding with the design and the prototype.

The lateral-line closed-loop scenarios of §7.4 (``problems/rheotaxis.toml``, Fig 7.9, and
``problems/station_holding_high_re.toml``, Fig 7.10: grid Bayes (7.24)–(7.26), the laws
(7.28) and (7.30), the files' noise and model error) are flown twice with the same initial
values and the same noise draws (common random numbers): once with the chosen design's sensor
angles and once with the prototype's (flow at ±84.9°, ±105.6°, ±130.7°, ±161.0°; pressure at
±156.3°, ±170.7°, §7.5.2). Only the sensor angles differ between the two arms; the truth's
mounting error (every flow sensor rotated by the file's ``truth.flow_offset_deg``) applies to
both. The runs are stepped together (:func:`trajopt.lateral_line.ensemble.run_loop_ensemble`).

Per run, with ``e = q − target`` and the scenario file's ``validation.steady_tol`` as the band:

* ``settling_time`` — the first time after which ``|e|`` stays within the band (``inf`` if the
  last step is outside it);
* ``steady_state_error`` — the mean ``|e|`` after the transient;
* ``estimate_error`` — the mean filter error ``|q̂ − q|`` of the controlled coordinate after the
  transient (the ψ of (7.29)/(7.31));
* ``auxiliary_error`` — ``|median Û − U|`` or ``|median d̂ − d|`` after the transient (reported).

Each arm's figure is the mean over runs (the median for the settling time, which may be
infinite). The verdict holds the design to the prototype, for each scenario and each of the
three figures: ``design <= (1 + margin) · prototype + floor``, with ``margin`` the file's
``validation.closed_loop_margin`` (relative) and the floors one time constant ``1/K`` of the law
for the settling time and half a cell of the filter's ``q`` grid for the errors (the mode's
quantisation, below which two arrays cannot be told apart).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from trajopt.lateral_line.sensors import PROTOTYPE_FLOW_DEG, PROTOTYPE_PRESSURE_DEG
from trajopt.verdict import Check, at_most

__all__ = ["CLOSED_LOOP_SCENARIOS", "ArmResult", "loop_problem", "fly_arm", "run_metrics", "compare", "prototype_arrays", "validate_by_loop"]

#: The loops a placement is validated by (problem files of the lateral-line study).
CLOSED_LOOP_SCENARIOS = ("rheotaxis", "station_holding_high_re")
_FIGURES = ("settling_time", "steady_state_error", "estimate_error")


@dataclass(frozen=True)
class ArmResult:
    """One array flown through one scenario: per-run metrics and the traces."""

    scenario: str
    arm: str
    flow_deg: tuple[float, ...]
    pressure_deg: tuple[float, ...]
    runs: list
    traces: list

    def figure(self, name: str) -> float:
        """The arm's figure ``name`` (module notes): median settling time, mean errors."""
        vals = np.array([r[name] for r in self.runs], dtype=float)
        return float(np.median(vals)) if name == "settling_time" else float(np.mean(vals))

    def summary(self) -> dict:
        out = {name: self.figure(name) for name in _FIGURES}
        out["auxiliary_error"] = float(np.mean([r["auxiliary_error"] for r in self.runs]))
        out["worst_steady_state_error"] = float(max(r["steady_state_error"] for r in self.runs))
        out.update(flow_deg=list(self.flow_deg), pressure_deg=list(self.pressure_deg), runs=self.runs)
        return out


def loop_problem(scenario: str, flow_deg, pressure_deg, *, duration: float, transient: float, seeds: int):
    """The scenario's problem file with the given sensor angles, duration, transient and seeded runs."""
    from trajopt.problems.files import resolve_problem_file
    from trajopt.problems.lateral_line_loop.problem import LateralLineLoop
    from trajopt.problems.spec import build, read_toml

    p = build(LateralLineLoop, read_toml(resolve_problem_file(scenario)))
    return dataclasses.replace(
        p, sensors=dataclasses.replace(p.sensors, flow_deg=tuple(float(a) for a in flow_deg),
                                       pressure_deg=tuple(float(a) for a in pressure_deg)),
        loop=dataclasses.replace(p.loop, duration=float(duration)),
        validation=dataclasses.replace(p.validation, transient=float(transient)),
        seeds=dataclasses.replace(p.seeds, n=int(seeds)))


def run_metrics(trace, target: float, band: float, transient: float, aux_axis: str, aux_truth: float) -> dict:
    """The per-run figures of the module notes."""
    e = np.abs(trace.q - target)
    w = trace.t >= transient
    out = np.flatnonzero(e > band)
    if out.size == 0:
        settle = 0.0
    elif out[-1] + 1 < e.size:
        settle = float(trace.t[out[-1]] + trace.dt)
    else:
        settle = float("inf")
    return {"q0": float(trace.q[0]), "settling_time": settle, "steady_state_error": float(np.mean(e[w])),
            "estimate_error": float(np.mean(np.abs(trace.estimate_error[w]))),
            "auxiliary_error": float(abs(np.median(trace.estimate[aux_axis][w]) - aux_truth)),
            "final_state": float(trace.final_q)}


def fly_arm(problem, arm: str) -> ArmResult:
    """Every run of a lateral-line ``problem`` (nominal and seeded), stepped together."""
    from trajopt.problems.lateral_line_loop.scenarios import setup
    from trajopt.estimation.matrix_filter import MatrixGridFilter
    from trajopt.lateral_line.ensemble import run_loop_ensemble

    s = setup(problem)
    names = s.grid.names
    axis = names.index(problem.q_axis)
    sig = problem.sensors.sigmas()
    pred = np.asarray(s.likelihood.prediction)
    pstd = (s.process_std[names[0]], s.process_std[names[1]])
    q0 = problem.initial_values()
    filters = [MatrixGridFilter(s.grid.axes, pred, sig, pstd, boundary=problem.filter.boundary) for _ in q0]
    rngs = [np.random.default_rng(problem.seeds.seed + 1000 + k) for k in range(q0.size)]

    def measure_many(q):
        return s.probe.measure_many(s.truth_flow, np.stack([s.truth_theta(v) for v in q]))

    traces = run_loop_ensemble(measure_many, filters, axis=axis, names=names, q0=q0, law=s.law, sign=s.sign,
                               steps=problem.loop.steps, dt=problem.loop.dt, measurement_std=sig, rngs=rngs)
    aux = problem.truth_values()[problem.aux_axis]
    val = problem.validation
    runs = [run_metrics(t, problem.loop.target, val.steady_tol, val.transient, problem.aux_axis, aux) for t in traces]
    return ArmResult(problem.scenario, arm, tuple(problem.sensors.flow_deg), tuple(problem.sensors.pressure_deg), runs, traces)


def compare(design: ArmResult, prototype: ArmResult, problem, margin: float) -> tuple[list[Check], dict]:
    """Checks ``design <= (1 + margin) · prototype + floor`` for each figure (module notes)."""
    q = problem.q_axis_values()
    half_cell = 0.5 * float(q[1] - q[0])
    floors = {"settling_time": 1.0 / problem.loop.gain, "steady_state_error": half_cell, "estimate_error": half_cell}
    unit = "deg" if problem.scenario == "rheotaxis" else "cm"
    checks, table = [], {}
    for name in _FIGURES:
        d, pr = design.figure(name), prototype.figure(name)
        tol = (1.0 + margin) * pr + floors[name]
        u = "s" if name == "settling_time" else unit
        checks.append(at_most(f"closed_loop_{problem.scenario}_{name}", d, tol,
                              f"design's {'median' if name == 'settling_time' else 'mean'} {name.replace('_', ' ')} "
                              f"over {len(design.runs)} runs, {u}, against (1 + {margin:g}) × the prototype's "
                              f"{pr:.3g} + {floors[name]:.3g}"))
        table[name] = {"design": d, "prototype": pr, "tolerance": tol}
    return checks, table


def prototype_arrays() -> dict:
    """The prototype's sensor angles (§7.5.2)."""
    return {"flow_sensors_deg": PROTOTYPE_FLOW_DEG, "pressure_sensors_deg": PROTOTYPE_PRESSURE_DEG}


def validate_by_loop(p, x: dict) -> tuple[list[Check], dict, dict]:
    """Fly both arrays through every scenario of :data:`CLOSED_LOOP_SCENARIOS` and compare them.

    Parameters
    ----------
    p : SensorPlacement
        Its ``validation.closed_loop_*`` fields set the runs and the margin.
    x : dict
        The design, ``{"flow_sensors_deg": ..., "pressure_sensors_deg": ...}``.

    Returns
    -------
    (checks, summary, traces)
        Three checks per scenario; ``summary[scenario] = {"design": ..., "prototype": ...,
        "comparison": ...}``; ``traces[scenario][arm]`` the runs' :class:`LoopTrace` list.
    """
    v = p.validation
    arrays = {"design": x, "prototype": prototype_arrays()}
    checks, summary, traces = [], {}, {}
    for scenario in CLOSED_LOOP_SCENARIOS:
        arms = {}
        for arm, arr in arrays.items():
            lp = loop_problem(scenario, arr.get("flow_sensors_deg", ()), arr.get("pressure_sensors_deg", ()),
                              duration=v.closed_loop_duration, transient=v.closed_loop_transient, seeds=v.closed_loop_seeds)
            if v.closed_loop_noise == "design":
                lp = dataclasses.replace(lp, sensors=dataclasses.replace(lp.sensors, sigma_flow=p.flow_sensors.sigma,
                                                                         sigma_pressure=p.pressure_sensors.sigma))
            arms[arm] = fly_arm(lp, arm)
        c, table = compare(arms["design"], arms["prototype"], lp, v.closed_loop_margin)
        checks += c
        summary[scenario] = {"design": arms["design"].summary(), "prototype": arms["prototype"].summary(),
                             "comparison": table, "band": lp.validation.steady_tol, "target": lp.loop.target,
                             "noise": {"sigma_flow": lp.sensors.sigma_flow, "sigma_pressure": lp.sensors.sigma_pressure}}
        traces[scenario] = {arm: a.traces for arm, a in arms.items()}
    summary["margin"] = v.closed_loop_margin
    summary["runs_per_arm"] = v.closed_loop_seeds + 1
    return checks, summary, traces
