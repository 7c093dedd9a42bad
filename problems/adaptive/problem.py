"""Study: observability-based adaptive sampling in an unknown Rankine vortex (Table 1, §5.3–5.4).

Vehicles estimate the vortex ``Ω = (r_max, v_max, μ)`` with a grid-based Bayesian filter while
flying circular formations ``χ = (|c0|, radius)``; every ``T_opt`` the formation that minimises
the unobservability index under the current estimate is chosen (Figs 5.8–5.13). With
``montecarlo.missions > 1`` the study runs many seeded missions (random initial positions and
initial estimates) through :func:`trajopt.sweep.parallel_map` and reports the statistics of
Figs 5.9, 5.11 and 5.13.

Problem files: ``adaptive_moderate.toml`` (Fig 5.8), ``adaptive_strong.toml`` (Fig 5.12),
``adaptive_montecarlo.toml`` (Figs 5.9/5.11/5.13).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from problems.spec import GridSpec, decision_values
from trajopt.adaptive import MissionSettings
from trajopt.errors import ProblemValueError
from trajopt.gramian import metric

__all__ = ["TrueFlow", "Estimator", "Decision", "Vehicles", "Steering", "Observability", "Mission", "MonteCarlo",
           "Simulation", "SolverSpec", "AdaptiveSampling"]


@dataclass(frozen=True)
class TrueFlow:
    """The vortex the vehicles fly in (unknown to them)."""

    model: Literal["rankine"] = "rankine"
    r_max: float = 30.0
    v_max: float = 0.6
    mu: float = 0.8

    def __post_init__(self) -> None:
        from trajopt.flows import RankineVortex

        RankineVortex(self.r_max, self.v_max, self.mu)


@dataclass(frozen=True)
class Estimator:
    """Grid-based recursive Bayesian filter over a uniform prior (2.22)–(2.25), likelihood (4.32)."""

    r_max: tuple[float, ...] = (0.0, 100.0)
    v_max: tuple[float, ...] = (0.0, 1.0)
    mu: tuple[float, ...] = (0.0, 1.0)
    cells: tuple[int, ...] = (50, 25, 25)
    noise: float = 0.05
    measure_every: float = 1.0

    def __post_init__(self) -> None:
        for name in ("r_max", "v_max", "mu"):
            b = getattr(self, name)
            if len(b) != 2 or not b[0] < b[1]:
                raise ProblemValueError(f"estimator.{name}", f"must be [lower, upper] with lower < upper, got {list(b)}")
            if b[0] < 0:
                raise ProblemValueError(f"estimator.{name}", f"lower bound must be >= 0, got {b[0]}")
        if len(self.cells) != 3 or min(self.cells) < 2:
            raise ProblemValueError("estimator.cells", f"must be three integers >= 2, got {list(self.cells)}")
        if not self.noise > 0:
            raise ProblemValueError("estimator.noise", f"must be > 0, got {self.noise}")
        if not self.measure_every > 0:
            raise ProblemValueError("estimator.measure_every", f"must be > 0, got {self.measure_every}")


@dataclass(frozen=True)
class Decision:
    """Candidate formations: a grid (or one value) of centre distance and of radius."""

    center_distance: float | GridSpec = field(default_factory=lambda: GridSpec(0.0, 80.0, 81))
    radius: float | GridSpec = 10.0

    def __post_init__(self) -> None:
        if np.any(decision_values(self.center_distance) < 0):
            raise ProblemValueError("decision.center_distance", "must be >= 0")
        if np.any(decision_values(self.radius) <= 0):
            raise ProblemValueError("decision.radius", "must be > 0")


@dataclass(frozen=True)
class Vehicles:
    n: int = 5
    u_max: float = math.pi / 2
    init_box: float = 60.0  # initial positions uniform in [-init_box, init_box]²

    def __post_init__(self) -> None:
        if self.n < 1:
            raise ProblemValueError("vehicles.n", f"must be >= 1, got {self.n}")
        if not self.u_max > 0:
            raise ProblemValueError("vehicles.u_max", f"must be > 0, got {self.u_max}")
        if not self.init_box > 0:
            raise ProblemValueError("vehicles.init_box", f"must be > 0, got {self.init_box}")


@dataclass(frozen=True)
class Steering:
    """The multi-vehicle distance law (3.77), steering with the estimated flow."""

    gain: float = 0.1
    nu_max: float = math.pi / 2

    def __post_init__(self) -> None:
        if not self.gain > 0:
            raise ProblemValueError("steering.gain", f"must be > 0, got {self.gain}")


@dataclass(frozen=True)
class Observability:
    horizon: float = 150.0       # T_opt
    perturbation: float = 0.2
    metric: str = "unobservability_index"

    def __post_init__(self) -> None:
        if not self.horizon > 0:
            raise ProblemValueError("observability.horizon", f"must be > 0, got {self.horizon}")
        if not 0 < self.perturbation < 1:
            raise ProblemValueError("observability.perturbation", f"must be in (0, 1), got {self.perturbation}")
        metric(np.eye(2), self.metric)


@dataclass(frozen=True)
class Mission:
    """The adaptive algorithm's settings (Table 1) and its stabilising options."""

    duration: float = 1350.0
    scoring: Literal["transient", "steady", "steady+transient"] = "transient"
    hysteresis: float = 0.0
    feasibility: bool = False
    search: Literal["grid", "refine"] = "refine"
    stride: int = 4
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.duration > 0:
            raise ProblemValueError("mission.duration", f"must be > 0, got {self.duration}")
        if not 0 <= self.hysteresis < 1:
            raise ProblemValueError("mission.hysteresis", f"must be in [0, 1), got {self.hysteresis}")
        if self.stride < 1:
            raise ProblemValueError("mission.stride", f"must be >= 1, got {self.stride}")


@dataclass(frozen=True)
class MonteCarlo:
    """Many missions with seeds ``seed, seed+1, ...`` (random positions and initial estimates)."""

    missions: int = 1
    n_jobs: int = 2
    backend: Literal["loky", "dask", "threading", "sequential"] = "loky"
    cache_dir: str = ""

    def __post_init__(self) -> None:
        if self.missions < 1:
            raise ProblemValueError("montecarlo.missions", f"must be >= 1, got {self.missions}")
        if self.n_jobs == 0 or self.n_jobs < -1:
            raise ProblemValueError("montecarlo.n_jobs", f"must be >= 1 or -1, got {self.n_jobs}")


@dataclass(frozen=True)
class Simulation:
    dt: float = 0.1

    def __post_init__(self) -> None:
        if not self.dt > 0:
            raise ProblemValueError("simulation.dt", f"must be > 0, got {self.dt}")


@dataclass(frozen=True)
class SolverSpec:
    method: Literal["mission"] = "mission"


@dataclass(frozen=True)
class AdaptiveSampling:
    """The adaptive sampling study, frozen and self-validating."""

    study: Literal["adaptive_sampling"] = "adaptive_sampling"
    title: str = ""
    flow: TrueFlow = field(default_factory=TrueFlow)
    estimator: Estimator = field(default_factory=Estimator)
    decision: Decision = field(default_factory=Decision)
    vehicles: Vehicles = field(default_factory=Vehicles)
    steering: Steering = field(default_factory=Steering)
    observability: Observability = field(default_factory=Observability)
    mission: Mission = field(default_factory=Mission)
    montecarlo: MonteCarlo = field(default_factory=MonteCarlo)
    simulation: Simulation = field(default_factory=Simulation)
    solver: SolverSpec = field(default_factory=SolverSpec)

    kind = "mission"
    methods = ("mission",)

    def __post_init__(self) -> None:
        self.settings()  # cross-field checks (whole iterations, divisible steps) with named fields

    @property
    def objective_metric(self) -> str:
        return self.observability.metric

    def settings(self) -> MissionSettings:
        """The library-level settings of one mission."""
        e = self.estimator
        return MissionSettings(
            truth=(self.flow.r_max, self.flow.v_max, self.flow.mu),
            prior_bounds=(tuple(e.r_max), tuple(e.v_max), tuple(e.mu)),
            prior_cells=tuple(e.cells),
            n=self.vehicles.n,
            center_distances=decision_values(self.decision.center_distance),
            radii=decision_values(self.decision.radius),
            t_opt=self.observability.horizon,
            t_final=self.mission.duration,
            dt=self.simulation.dt,
            measure_every=e.measure_every,
            noise=e.noise,
            gain=self.steering.gain,
            u_max=self.vehicles.u_max,
            nu_max=self.steering.nu_max,
            perturbation=self.observability.perturbation,
            metric=self.observability.metric,
            scoring=self.mission.scoring,
            hysteresis=self.mission.hysteresis,
            feasibility=self.mission.feasibility,
            search=self.mission.search,
            stride=self.mission.stride,
            init_box=self.vehicles.init_box,
        )
