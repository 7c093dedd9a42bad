"""Study: observability-based adaptive sampling in an unknown Rankine vortex (Table 1, §5.3–5.4).

Vehicles estimate the vortex ``Ω = (r_max, v_max, μ)`` with a grid-based Bayesian filter while
flying circular formations ``χ = (|c0|, radius)``; every ``T_opt`` the formation that minimises
the unobservability index under the current estimate is chosen (Figs 5.8–5.13). With
``montecarlo.missions > 1`` the study runs many seeded missions (random initial positions and
initial estimates) and reports the statistics of Figs 5.9, 5.11 and 5.13.

The tables of a problem file are turned into the library's objects
(:class:`trajopt.adaptive.mission.Mission` and its parts) on construction, so that every bad value is
reported under the field of the file that holds it.

Problem files: ``adaptive_moderate.toml`` (Fig 5.8), ``adaptive_strong.toml`` (Fig 5.12),
``adaptive_montecarlo.toml`` (Figs 5.9/5.11/5.13).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from trajopt.problems.spec import GridSpec, decision_values, file_fields
from trajopt.adaptive import mission as adaptive
from trajopt.errors import ProblemTypeError, ProblemValueError, check_budget
from trajopt.estimation import Grid
from trajopt.flows import RankineVortex
from trajopt import checks

__all__ = ["TrueFlow", "Estimator", "Decision", "Vehicles", "Steering", "Observability", "Algorithm", "MonteCarlo",
           "Simulation", "SolverSpec", "AdaptiveSampling"]


def _built(obj: Any, value: Any) -> None:
    """Keep a library object built from a frozen spec (a non-init field)."""
    object.__setattr__(obj, "_built", value)


@dataclass(frozen=True)
class TrueFlow:
    """The vortex the vehicles fly in (unknown to them)."""

    model: Literal["rankine"] = "rankine"  # [-] model of the true flow: a Rankine vortex (3.34)
    r_max: float = 30.0  # [L] true radius of maximum wind r_max
    v_max: float = 0.6  # [L/T] true maximum tangential flow speed v_max
    mu: float = 0.8  # [-] true decay exponent μ outside r_max
    _built: RankineVortex = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _built(self, RankineVortex(self.r_max, self.v_max, self.mu))

    def build(self) -> RankineVortex:
        return self._built


#: Grid-sized float arrays the filter holds at once (for the memory budget of ``estimator.cells``).
_FILTER_ARRAYS = 4


@dataclass(frozen=True)
class Estimator:
    """Grid-based recursive Bayesian filter over a uniform prior (2.22)–(2.25), likelihood (4.32).

    Each parameter's ``[lower, upper]`` is split into ``cells`` equal cells with nodes at
    ``lower + h, lower + 2h, ..., upper``: the lower bound itself is not a node (``r_max = 0``
    is a singular vortex), so with the default bounds round values such as (30, 0.6, 0.8) are
    nodes.
    """

    r_max: tuple[float, ...] = (0.0, 100.0)  # [L] prior bounds [lower, upper] of r_max (uniform prior)
    v_max: tuple[float, ...] = (0.0, 1.0)  # [L/T] prior bounds [lower, upper] of v_max (uniform prior)
    mu: tuple[float, ...] = (0.0, 1.0)  # [-] prior bounds [lower, upper] of μ (uniform prior)
    cells: tuple[int, ...] = (50, 25, 25)  # [count] filter grid cells along r_max, v_max and μ
    noise: float = 0.05  # [L/T] standard deviation of each measured flow-velocity component (4.32)
    measure_every: float = 1.0  # [T] every vehicle measures the flow once per this interval
    _built: adaptive.GridEstimator = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in adaptive.PARAMS:
            b = getattr(self, name)
            if len(b) != 2 or not b[0] < b[1]:
                raise ProblemValueError(name, f"must be [lower, upper] with lower < upper, got {list(b)}")
            if b[0] < 0:
                raise ProblemValueError(name, f"lower bound must be >= 0, got {b[0]}")
        if not isinstance(self.cells, (tuple, list)) or any(isinstance(c, bool) or not isinstance(c, (int, np.integer))
                                                              for c in self.cells):
            raise ProblemTypeError("cells", f"expected three integers >= 2, got {self.cells!r}")
        if len(self.cells) != 3 or min(self.cells) < 2:
            raise ProblemValueError("cells", f"must be three integers >= 2, got {list(self.cells)}")
        # the filter keeps a few arrays of the grid's size (log-posterior, likelihood, workspace)
        check_budget("cells", math.prod(int(c) for c in self.cells), item_bytes=8 * _FILTER_ARRAYS,
                     what="filter cells")
        with file_fields({f"axes.{p}": p for p in adaptive.PARAMS}):
            grid = Grid({p: np.linspace(*getattr(self, p), c + 1)[1:] for p, c in zip(adaptive.PARAMS, self.cells)})
        _built(self, adaptive.GridEstimator(grid, self.noise, self.measure_every))

    def build(self) -> adaptive.GridEstimator:
        return self._built


#: library names of :class:`trajopt.adaptive.mission.Candidates` -> fields of the ``decision`` table
_DECISION = {"center_distances": "center_distance", "radii": "radius"}
#: ... and of the ``algorithm`` table
_SEARCH = {"search": "search", "stride": "stride", "feasible_only": "feasibility"}


@dataclass(frozen=True)
class Decision:
    """Candidate formations: a grid (or one value) of centre distance and of radius."""

    center_distance: float | GridSpec = field(default_factory=lambda: GridSpec(0.0, 80.0, 81))  # [L] candidate distances |c0| of the formation centre from the vortex centre
    radius: float | GridSpec = 10.0  # [L] candidate circle radii |ω0|⁻¹

    def __post_init__(self) -> None:
        with file_fields(_DECISION):
            adaptive.Candidates(decision_values(self.center_distance), decision_values(self.radius))


@dataclass(frozen=True)
class Vehicles:
    """The sampling vehicles (3.12); initial positions uniform in ``[-init_box, init_box]²``."""

    n: int = 5  # [count] number of vehicles
    u_max: float = math.pi / 2  # [rad/T] turn-rate bound u_max (3.13)
    init_box: float = 60.0  # [L] initial positions uniform in [-init_box, init_box]², headings uniform
    _built: adaptive.Fleet = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _built(self, adaptive.Fleet(self.n, self.u_max, self.init_box))

    def build(self) -> adaptive.Fleet:
        return self._built


@dataclass(frozen=True)
class Steering:
    """The multi-vehicle distance law (3.77), steering with the estimated flow."""

    gain: float = 0.1  # [1/T] gain K of the multi-vehicle distance law (3.77)
    nu_max: float = math.pi / 2  # [rad/T] course-rate saturation ν_max (3.56); inf disables it
    _built: adaptive.Steering = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _built(self, adaptive.Steering(self.gain, self.nu_max))

    def build(self) -> adaptive.Steering:
        return self._built


#: library names of :class:`trajopt.adaptive.mission.Scoring` -> fields of the ``algorithm`` table
_SCORING = {"mode": "scoring", "hysteresis": "hysteresis", "placement": "placement", "vehicles": "pooling",
            "estimate": "estimate"}
#: ... and of the ``observability`` table
_OBSERVABILITY = {"window": "window", "perturbation_of": "perturbation_of"}


@dataclass(frozen=True)
class Observability:
    """The objective: a Gramian metric over the horizon ``T_opt`` with relative perturbations.

    ``window`` is the Gramian's horizon in units of ``T_opt`` (1: over the next ``T_opt``);
    ``perturbation_of`` = ``"estimate"`` (the perturbation is a fraction of the current
    estimate) or ``"truth"`` (of the true parameters, an oracle for diagnosis).
    """

    horizon: float = 150.0  # [T] T_opt: horizon of the Gramian and time between optimisations
    perturbation: float = 0.2  # [-] each parameter is perturbed by ± this fraction of its estimate (2.15)
    metric: str = "unobservability_index"  # [-] Gramian metric minimised (e.g. the unobservability index ξ)
    window: float = 1.0  # [T_opt] Gramian horizon in units of T_opt (1: over the next T_opt)
    perturbation_of: Literal["estimate", "truth"] = "estimate"  # [-] perturbations are a fraction of the current estimate, or of the truth (an oracle)

    def __post_init__(self) -> None:
        with file_fields(_OBSERVABILITY):
            adaptive.Scoring(self.horizon, self.perturbation, self.metric, window=self.window,
                             perturbation_of=self.perturbation_of)


@dataclass(frozen=True)
class Algorithm:
    """The adaptive algorithm's settings (Table 1) and its stabilising options (the file's
    ``[algorithm]`` table).

    ``placement`` (``"splay"`` or ``"phase"``): where the steady score starts the vehicles on a
    candidate circle — evenly spaced, or at their current azimuths about its centre;
    ``pooling`` (``"pooled"`` or ``"single"``): the Gramian of all vehicles' measurements or of
    one vehicle flown alone; ``estimate`` (``"map"`` or ``"mean"``): the estimate the
    candidates are scored under (steering always uses the MAP).
    """

    duration: float = 1350.0  # [T] mission length T_final, a whole number of horizons T_opt
    scoring: Literal["transient", "steady", "steady+transient"] = "transient"  # [-] Gramian of the transient from the current states (Table 1), of vehicles already on the candidate, or both
    hysteresis: float = 0.0  # [-] keep the formation unless a candidate improves ξ by more than this fraction
    placement: Literal["splay", "phase"] = "splay"  # [-] steady score: vehicles evenly spaced on the candidate, or at their current azimuths
    pooling: Literal["pooled", "single"] = "pooled"  # [-] one Gramian of all vehicles' measurements, or of one vehicle flown alone
    estimate: Literal["map", "mean"] = "map"  # [-] estimate candidates are scored under: MAP or posterior mean
    feasibility: bool = False  # [-] score only candidates feasible under the estimate (Theorem 1, §5.4.3)
    search: Literal["grid", "refine"] = "refine"  # [-] score every candidate, or a coarse sub-grid then a pattern search around the best
    stride: int = 4  # [count] spacing of the coarse sub-grid of the refine search, in candidates
    seed: int = 0  # [-] seed of the first mission (random initial positions and estimates)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ProblemValueError("duration", f"must be finite and > 0, got {self.duration}")
        with file_fields(_SCORING):
            adaptive.Scoring(mode=self.scoring, hysteresis=self.hysteresis, placement=self.placement,
                             vehicles=self.pooling, estimate=self.estimate)
        with file_fields(_SEARCH):
            adaptive.Candidates(search=self.search, stride=self.stride, feasible_only=self.feasibility)
        if self.seed < 0:
            raise ProblemValueError("seed", f"must be >= 0, got {self.seed}")


@dataclass(frozen=True)
class MonteCarlo:
    """Many missions with seeds ``algorithm.seed, algorithm.seed + 1, ...`` (random positions and
    initial estimates)."""

    missions: int = 1  # [count] number of seeded missions flown

    def __post_init__(self) -> None:
        if self.missions < 1:
            raise ProblemValueError("missions", f"must be >= 1, got {self.missions}")


@dataclass(frozen=True)
class Simulation:
    """Integration settings (fixed-step RK4)."""

    dt: float = 0.1  # [T] fixed RK4 step

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ProblemValueError("dt", f"must be finite and > 0, got {self.dt}")


@dataclass(frozen=True)
class SolverSpec:
    """How the missions are run (the defaults of ``solve(method="mission")``'s options).

    ``n_jobs`` workers on a joblib ``backend`` run a Monte Carlo; ``cache_dir`` (when not
    empty) is its resume cache. None of them changes the result.
    """

    method: Literal["mission"] = "mission"  # [-] solver of trajopt run: the mission runner
    n_jobs: int = 2  # [count] parallel workers of a Monte Carlo (-1: all cores)
    backend: Literal["loky", "dask", "threading", "sequential"] = "loky"  # [-] joblib backend the missions run on
    cache_dir: str = ""  # [-] directory of the resume cache of a Monte Carlo (empty: none)

    def __post_init__(self) -> None:
        checks.n_jobs(self.n_jobs, "n_jobs")


#: library names of :class:`trajopt.adaptive.mission.Mission`'s own checks -> paths in the file
_MISSION = {"duration": "algorithm.duration", "dt": "simulation.dt", "estimator.measure_every": "estimator.measure_every",
            "scoring.window": "observability.window"}


@dataclass(frozen=True)
class AdaptiveSampling:
    """The adaptive sampling study, frozen and self-validating.

    Examples
    --------
    >>> from trajopt.problems import load_problem
    >>> p = load_problem("adaptive_moderate", ["algorithm.duration=300.0"])
    >>> p.mission().iterations, p.seeds()
    (2, [1])
    """

    study: Literal["adaptive_sampling"] = "adaptive_sampling"  # [-] study key of the problem file
    title: str = ""  # [-] free-text title of the problem file, shown in the report
    flow: TrueFlow = field(default_factory=TrueFlow)
    estimator: Estimator = field(default_factory=Estimator)
    decision: Decision = field(default_factory=Decision)
    vehicles: Vehicles = field(default_factory=Vehicles)
    steering: Steering = field(default_factory=Steering)
    observability: Observability = field(default_factory=Observability)
    algorithm: Algorithm = field(default_factory=Algorithm)  # [-] the adaptive algorithm's settings (Table 1) and its stabilising options
    montecarlo: MonteCarlo = field(default_factory=MonteCarlo)  # [-] many seeded missions (random initial positions and estimates)
    simulation: Simulation = field(default_factory=Simulation)
    solver: SolverSpec = field(default_factory=SolverSpec)
    _mission: adaptive.Mission = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        with file_fields({k: f"decision.{v}" for k, v in _DECISION.items()} | {k: f"algorithm.{v}" for k, v in _SEARCH.items()}):
            candidates = adaptive.Candidates(decision_values(self.decision.center_distance),
                                             decision_values(self.decision.radius), self.algorithm.search,
                                             self.algorithm.stride, self.algorithm.feasibility)
        o, al = self.observability, self.algorithm
        scoring = adaptive.Scoring(o.horizon, o.perturbation, o.metric, al.scoring, al.hysteresis, placement=al.placement,
                                   vehicles=al.pooling, window=o.window, perturbation_of=o.perturbation_of,
                                   estimate=al.estimate)
        with file_fields(_MISSION):
            built = adaptive.Mission(self.flow.build(), self.estimator.build(), candidates, scoring, self.steering.build(),
                                     self.vehicles.build(), self.algorithm.duration, self.simulation.dt)
        object.__setattr__(self, "_mission", built)

    # --- the MissionProblem protocol (trajopt.solvers.protocols) -----------------------------------
    def mission(self) -> adaptive.Mission:
        """The library's mission built from the file."""
        return self._mission

    def seeds(self) -> list[int]:
        """Seeds of the missions to fly: ``algorithm.seed`` and the next ``montecarlo.missions - 1``."""
        return [self.algorithm.seed + k for k in range(self.montecarlo.missions)]
