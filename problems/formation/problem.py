"""Study: formation-parameter selection by observability (Chapter 5, §5.2; Figs 5.4, 5.6).

Which circular sampling formation ``χ = (|c0|, radius)`` makes the flow parameters ``Ω`` most
observable? For every candidate the closed loop of (3.12) under the steering law (3.77)
(or (3.71)) is simulated with each flow parameter perturbed by ± ``perturbation`` of its
nominal value, and a metric of the empirical observability Gramian (2.15) of the flow measured
at the vehicles (5.3) scores the candidate; ``χ* = argmin ξ(χ)`` (5.5).

Problem files: ``problems/rankine_circle_center.toml`` (Fig 5.4), ``rankine_circle_map.toml``
(Fig 5.6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from trajopt.problems.flow_spec import FlowSpec
from trajopt.problems.spec import GridSpec, check_field_types, decision_values
from trajopt.errors import ProblemValueError, check_budget
from trajopt.flows.base import Flow
from trajopt.observability.formations import (feasible_perturbations, formation_gramians, spirograph_gramians,
                                              start_on_circle)
from trajopt.observability.gramian import METRICS, metric, metric_sense
from trajopt.observability.metrics import parse_metric
from trajopt import checks
from trajopt.simulate import TrajectoryStatus

#: most RK4 steps of one trajectory over the horizon (1500 in the shipped files)
STEP_BUDGET = 1_000_000
#: bytes the closed-loop validation stores per vehicle state (complex position and heading)
_STATE_BYTES = 24

__all__ = ["FlowSpec", "Decision", "Formation", "Vehicles", "Steering", "Observability", "Simulation",
           "SolverSpec", "FormationSelection", "pattern_subset"]


@dataclass(frozen=True)
class Decision:
    """Decision variables: a single value or a grid ``{start, stop, num}`` each."""

    center_distance: float | GridSpec = 28.0  # [L] candidate distance |c0| of the formation centre from the vortex centre
    radius: float | GridSpec = 10.0  # [L] candidate circle radius |ω0|⁻¹
    rotation_rate: float | GridSpec = 0.0  # [rad/T] rotation rate Ω of the spirograph family's rotating frame (§3.3.3)

    def __post_init__(self) -> None:
        check_field_types(self, "decision")
        cd = decision_values(self.center_distance)
        rd = decision_values(self.radius)
        if not np.all(np.isfinite(decision_values(self.rotation_rate))):
            raise ProblemValueError("decision.rotation_rate", "must be finite")
        if not (np.all(np.isfinite(cd)) and np.all(cd >= 0)):
            raise ProblemValueError("decision.center_distance", "must be finite and >= 0")
        if not (np.all(np.isfinite(rd)) and np.all(rd > 0)):
            raise ProblemValueError("decision.radius", "must be finite and > 0")


@dataclass(frozen=True)
class Formation:
    """Formation family, where the centres lie and which way the vehicles travel.

    ``family = "circle"``: circles in the inertial frame; ``"spirograph"``: circles in a frame
    rotating at ``decision.rotation_rate`` (§3.3.3), which are spirographs in the inertial frame.
    """

    family: Literal["circle", "spirograph"] = "circle"  # [-] circles in the inertial frame, or circles in a rotating frame (spirographs)
    center_azimuth: float = 90.0  # [deg] azimuth of the formation centres (90: on the positive imaginary axis)
    direction: Literal["ccw", "cw"] = "ccw"  # [-] direction of travel on the circle: counter-clockwise (with the vortex) or clockwise

    def __post_init__(self) -> None:
        check_field_types(self, "formation")
        if not (math.isfinite(self.center_azimuth) and -360.0 <= self.center_azimuth <= 360.0):
            raise ProblemValueError("formation.center_azimuth", f"must be in [-360, 360] degrees, got {self.center_azimuth}")

    @property
    def sign(self) -> int:
        return 1 if self.direction == "ccw" else -1


@dataclass(frozen=True)
class Vehicles:
    """The sampling vehicles (3.12)."""

    n: int = 1  # [count] number of vehicles
    u_max: float = math.pi / 2  # [rad/T] turn-rate bound u_max (3.13)
    start: Literal["on_circle"] = "on_circle"  # [-] initial state: each vehicle starts on its circle at c0 + radius

    def __post_init__(self) -> None:
        check_field_types(self, "vehicles")
        if self.n < 1:
            raise ProblemValueError("vehicles.n", f"must be >= 1, got {self.n}")
        if not (math.isfinite(self.u_max) and self.u_max > 0):
            raise ProblemValueError("vehicles.u_max", f"must be a finite number > 0, got {self.u_max}")


@dataclass(frozen=True)
class Steering:
    """Steering law: prescribed centre distance (3.77) or prescribed centre (3.71)."""

    law: Literal["distance", "center"] = "distance"  # [-] prescribed centre distance (3.77) (one vehicle: (3.62)) or prescribed centre (3.71)
    gain: float = 0.1  # [1/T] gain K of the steering law
    nu_max: float = math.pi / 2  # [rad/T] course-rate saturation ν_max (3.56)

    def __post_init__(self) -> None:
        check_field_types(self, "steering")
        if not (math.isfinite(self.gain) and self.gain > 0):
            raise ProblemValueError("steering.gain", f"must be a finite number > 0, got {self.gain}")
        if not (math.isfinite(self.nu_max) and self.nu_max > 0):
            raise ProblemValueError("steering.nu_max", f"must be a finite number > 0, got {self.nu_max}")


@dataclass(frozen=True)
class Observability:
    """Objective: a Gramian metric over the horizon with relative perturbations.

    ``perturbation_limit = "feasible"`` halves a candidate's perturbations (at most six times)
    until every perturbed flow lets the vehicles follow its circle (Theorem 1, (3.35)): the
    Gramian then flies only flows the steering law is valid in
    (:func:`~trajopt.observability.formations.feasible_perturbations`). A candidate whose perturbed
    flows stay feasible at the full fraction is scored as with ``"none"``; a candidate no halving
    makes feasible (its circle is outside the nominal flow's feasible set, or on its edge) is
    flagged ``INFEASIBLE`` and not used.
    """

    horizon: float = 150.0  # [T] horizon of the empirical observability Gramian (2.15)
    perturbation: float = 0.2  # [-] each parameter is perturbed by ± this fraction of its nominal value (2.15)
    metric: str = "unobservability_index"  # [-] Gramian metric scored: unobservability_index, condition_number, trace, log_det, ... or diag_<i>
    observed: tuple[str, ...] = ("r_max", "v_max", "mu")  # [-] flow parameters Ω whose observability is scored (names of the flow model's parameters)
    rtol: float = 1e-10  # [-] relative rank tolerance: ξ = inf where σ_min <= rtol · σ_max
    perturbation_limit: Literal["none", "feasible"] = "none"  # [-] "feasible": halve a candidate's perturbations until every perturbed flow keeps its circle feasible (Theorem 1)

    def __post_init__(self) -> None:
        check_field_types(self, "observability")
        if not (math.isfinite(self.horizon) and self.horizon > 0):
            raise ProblemValueError("observability.horizon", f"must be a finite number > 0, got {self.horizon}")
        if not 0 < self.perturbation < 1:
            raise ProblemValueError("observability.perturbation", f"must be in (0, 1), got {self.perturbation}")
        if not self.observed:
            raise ProblemValueError("observability.observed", "name at least one flow parameter")
        parse_metric(self.metric, len(self.observed))  # a ProblemValueError naming the field if unknown
        if not 0 < self.rtol < 1:
            raise ProblemValueError("observability.rtol", f"must be in (0, 1), got {self.rtol}")


@dataclass(frozen=True)
class Simulation:
    """Integration settings (fixed-step RK4).

    ``engine``: ``"fused"`` (compiled, lane-parallel), ``"fused_split"`` (the same with its steps
    split at the ``r_max`` kink and the saturation switches, for one vehicle in a Rankine
    vortex: within 0.0043 in log10 ξ of a refined reference at dt = 0.1, where ``"fused"`` is
    off by up to 0.0125 on circles that graze r_max) or ``"numpy"`` (any flow).

    ``split_step``: the largest RK4 step of the ``"fused_split"`` engine, which also corrects the
    time quadrature of (2.15) at the ends and at every r_max crossing and steps each candidate by
    at most 0.2 × its radius (:mod:`trajopt.kernels.planar_circle_split`); at 0.5 the Fig 5.6
    map is within 0.0014 in log10 ξ of a dt = 0.025 reference. Default: ``dt``. The other engines
    (the closed-loop validation, IPOPT's model, the figures' trajectories) step at ``dt``, and so
    does scoring with any other ``engine`` (``split_step`` is then unused).
    """

    dt: float = 0.1  # [T] fixed RK4 step; must divide observability.horizon
    engine: Literal["fused", "fused_split", "numpy"] = "fused"  # [-] integration engine: compiled fused kernel, fused with split steps, or numpy (any flow)
    split_step: float | None = None  # [T] largest RK4 step of the fused_split engine (unset: dt)

    def __post_init__(self) -> None:
        check_field_types(self, "simulation")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ProblemValueError("simulation.dt", f"must be a finite number > 0, got {self.dt}")
        if self.split_step is not None:
            if not (math.isfinite(self.split_step) and 0 < self.split_step <= 1.0):
                raise ProblemValueError("simulation.split_step", f"must be in (0, 1] time units, got {self.split_step}")

    def step_of(self, engine: str) -> float:
        """The RK4 step the engine ``engine`` integrates with (``split_step`` for ``"fused_split"``)."""
        return self.split_step if engine == "fused_split" and self.split_step is not None else self.dt


@dataclass(frozen=True)
class SolverSpec:
    """Default solver and its settings (``trajopt run`` uses these)."""

    method: Literal["grid", "parallel", "ipopt"] = "grid"  # [-] default solver of trajopt run: grid search, parallel grid search, or IPOPT
    n_jobs: int = 2  # [count] parallel workers (-1: all cores)

    def __post_init__(self) -> None:
        check_field_types(self, "solver")
        checks.n_jobs(self.n_jobs, "solver.n_jobs")


@dataclass(frozen=True)
class FormationSelection:
    """Formation-parameter selection by observability (§5.2), frozen and self-validating.

    Examples
    --------
    >>> from trajopt.problems.formation.problem import FormationSelection, Decision
    >>> from trajopt.problems.spec import GridSpec
    >>> p = FormationSelection(decision=Decision(center_distance=GridSpec(0, 80, 81), radius=10.0))
    """

    study: Literal["formation_selection"] = "formation_selection"  # [-] study key of the problem file
    flow: FlowSpec = field(default_factory=FlowSpec)
    decision: Decision = field(default_factory=Decision)
    formation: Formation = field(default_factory=Formation)
    vehicles: Vehicles = field(default_factory=Vehicles)
    steering: Steering = field(default_factory=Steering)
    observability: Observability = field(default_factory=Observability)
    simulation: Simulation = field(default_factory=Simulation)
    solver: SolverSpec = field(default_factory=SolverSpec)
    title: str = ""  # [-] free-text title of the problem file, shown in the report


    def __post_init__(self) -> None:
        if isinstance(self.flow, Flow):  # any flow object, from Python
            object.__setattr__(self, "flow", FlowSpec.of(self.flow))
        check_field_types(self, "")
        built = self.flow.build()
        names = built.param_names
        if built.time_varying and self.formation.family != "circle":
            raise ProblemValueError("formation.family", f"the {self.flow.model} flow depends on time; "
                                                        "spirograph formations take steady flows only")
        if self.observability.perturbation_limit == "feasible" and self.formation.family != "circle":
            raise ProblemValueError("observability.perturbation_limit", "\"feasible\" applies to circle formations "
                                                                        "(Theorem 1 on the circle); set it to \"none\" "
                                                                        "for a spirograph")
        bad = [p for p in self.observability.observed if p not in names]
        if bad:
            raise ProblemValueError("observability.observed", f"unknown parameter(s) {', '.join(bad)}; the {self.flow.model} flow has {', '.join(names)}")
        horizon = self.observability.horizon
        ratio = horizon / self.simulation.dt
        if not ratio <= STEP_BUDGET:
            where = "simulation.dt" if self.simulation.dt < 1e-3 else "observability.horizon"
            raise ProblemValueError(where, f"observability.horizon / simulation.dt = {ratio:.3g} time steps; "
                                           f"the budget is {STEP_BUDGET:,}")
        steps = math.ceil(ratio) + 1
        check_budget("vehicles.n", steps * (2 * len(names) + 1) * self.vehicles.n, item_bytes=_STATE_BYTES,
                     what="stored vehicle states (time steps × perturbed runs × vehicles)")
        if not _divides(self.simulation.dt, horizon):
            raise ProblemValueError("simulation.dt", f"must divide observability.horizon = {horizon}")
        step = self.simulation.split_step
        if step is not None and self.simulation.engine == "fused_split":
            if not self.split_applies("fused_split"):
                raise ProblemValueError("simulation.split_step", "applies to the split kernel only: one vehicle on "
                                                                 "circles in a Rankine vortex")
            if not _divides(step, horizon):
                raise ProblemValueError("simulation.split_step", f"must divide observability.horizon = {horizon}, "
                                                                 f"got {step}")

    def split_applies(self, engine: str) -> bool:
        """Whether ``engine`` scores this problem with the split kernel (one vehicle, Rankine, circles)."""
        return (engine == "fused_split" and self.flow.model == "rankine" and self.vehicles.n == 1
                and self.formation.family == "circle")

    def scoring_step(self, engine: str) -> float:
        """The RK4 step candidates are scored with by ``engine``: ``split_step`` where the split kernel
        scores them (:meth:`split_applies`), ``dt`` otherwise."""
        return self.simulation.step_of(engine) if self.split_applies(engine) else self.simulation.dt

    # --- the problem protocol used by solvers ------------------------------------------
    @property
    def decision_names(self) -> tuple[str, ...]:
        base = ("center_distance", "radius")
        return base + ("rotation_rate",) if self.formation.family == "spirograph" else base

    def decision_grid(self) -> dict[str, np.ndarray]:
        """Grid of every decision variable (a fixed value is a grid of one)."""
        grid = {"center_distance": decision_values(self.decision.center_distance),
                "radius": decision_values(self.decision.radius)}
        if self.formation.family == "spirograph":
            grid["rotation_rate"] = decision_values(self.decision.rotation_rate)
        return grid

    @property
    def objective_metric(self) -> str:
        return self.observability.metric

    @property
    def sense(self) -> str:
        return metric_sense(self.observability.metric)

    @property
    def metric_names(self) -> tuple[str, ...]:
        names = tuple(METRICS)
        return names if self.observability.metric in names else names + (self.observability.metric,)

    def gramians(self, center_distance: np.ndarray, radius: np.ndarray, *, rotation_rate: np.ndarray | None = None,
                  engine: str | None = None, heading: str = "unit") -> tuple[np.ndarray, np.ndarray]:
        """Gramians of the observed parameters and status per candidate (arrays of shape (M,)).

        Spirograph candidates are simulated by the numpy rotating-frame model, one batch per
        distinct rotation rate. ``heading`` is the numpy engine's heading state
        (:func:`~trajopt.observability.formations.formation_gramians`).
        """
        flow = self.flow.build()
        cd = np.asarray(center_distance, dtype=float).ravel()
        rad = np.broadcast_to(np.asarray(radius, dtype=float).ravel(), cd.shape)
        az = np.deg2rad(self.formation.center_azimuth)
        c0 = cd * np.exp(1j * az)
        sign = self.formation.sign
        theta = flow.params
        eps = self.observability.perturbation * np.abs(theta)
        eps = np.where(eps > 0, eps, self.observability.perturbation)
        engine = engine or self.simulation.engine
        step = self.scoring_step(engine)
        kw = dict(direction=sign, gain=self.steering.gain, u_max=self.vehicles.u_max, nu_max=self.steering.nu_max,
                  horizon=self.observability.horizon, dt=step)
        law = "distance" if self.steering.law == "distance" else "center"
        if self.formation.family == "spirograph":
            omega = np.broadcast_to(np.asarray(0.0 if rotation_rate is None else rotation_rate, dtype=float).ravel(), cd.shape)
            w = np.zeros((cd.size, len(theta), len(theta)))
            status = np.zeros(cd.size, dtype=int)
            for om in np.unique(omega):
                sel = omega == om
                prescribed = {"distance": cd[sel]} if law == "distance" else {"center": c0[sel]}
                w[sel], status[sel] = spirograph_gramians(flow, theta, eps, om, rad[sel], self.vehicles.n,
                                                          **prescribed, **kw)
        else:
            r0, h0, _ = start_on_circle(flow, c0, rad, self.vehicles.n, sign)
            prescribed = {"distance": cd} if law == "distance" else {"center": c0}
            inside = None
            if self.observability.perturbation_limit == "feasible":
                eps, inside = feasible_perturbations(flow, theta, eps, c0, rad, sign)
            w, status = formation_gramians(flow, theta, eps, r0, h0, rad, engine=engine, heading=heading,
                                           **prescribed, **kw)
            if inside is not None:
                status = np.where(inside, status, int(TrajectoryStatus.INFEASIBLE))
        idx = [flow.param_names.index(p) for p in self.observability.observed]
        return w[:, idx][:, :, idx], status

    def evaluate(self, points: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Every metric at the candidate points, and the status code per candidate."""
        w, status = self.gramians(points["center_distance"], points["radius"], rotation_rate=points.get("rotation_rate"))
        vals = {m: metric(w, m, self.observability.rtol) for m in self.metric_names}
        return vals, status

    def describe(self) -> dict:
        """Fields that a report states next to the results."""
        return {"flow": self.flow.describe(), "perturbation": self.observability.perturbation,
                "perturbation_limit": self.observability.perturbation_limit,
                "horizon": self.observability.horizon, "dt": self.simulation.dt,
                "scoring_step": self.scoring_step(self.simulation.engine), "engine": self.simulation.engine,
                "n": self.vehicles.n,
                "steering": self.steering.__dict__}


def _divides(step: float, horizon: float) -> bool:
    """Whether ``step`` divides ``horizon`` into whole steps (to 1e-9 relative)."""
    n = round(horizon / step)
    return n >= 1 and abs(n * step - horizon) <= 1e-9 * horizon


def pattern_subset(center_distance: np.ndarray, radius: np.ndarray, r_max: float) -> np.ndarray:
    """Pattern subsets of Fig 5.5 by geometry, as strings.

    ``inside`` — circle entirely inside ``r_max`` (``d + a ≤ r_max``); ``crossing`` — the circle
    crosses ``r_max`` (``|d − a| < r_max < d + a``); ``enclosing`` — it contains the ``r_max``
    circle (``a − d ≥ r_max``); ``outside`` — entirely outside (``d − a ≥ r_max``).
    (The reference labels these PS1, PS2, PS4/PS3 inconsistently; the geometry is what counts.)
    """
    d = np.asarray(center_distance, dtype=float)
    a = np.asarray(radius, dtype=float)
    d, a = np.broadcast_arrays(d, a)
    out = np.full(d.shape, "crossing", dtype=object)
    out[d + a <= r_max] = "inside"
    out[a - d >= r_max] = "enclosing"
    out[d - a >= r_max] = "outside"
    return out
