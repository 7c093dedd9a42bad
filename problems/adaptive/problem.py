"""Study: observability-based adaptive sampling in an unknown flow (Table 1, §5.3–5.4).

Vehicles estimate the vortex ``Ω = (r_max, v_max, μ)`` (or the parameters of another steady
flow model, ``[flow] model = "holland"`` or a user's ``"module:Class"``, with one prior bound per
parameter in ``[estimator]``) with a grid-based Bayesian filter while
flying circular formations ``χ = (|c0|, radius)``; every ``T_opt`` the formation that minimises
the unobservability index under the current estimate is chosen (Figs 5.8–5.13). With
``montecarlo.missions > 1`` the study runs many seeded missions (random initial positions and
initial estimates) and reports the statistics of Figs 5.9, 5.11 and 5.13.

The tables of a problem file are turned into the library's objects
(:class:`trajopt.adaptive.mission.Mission` and its parts) on construction, so that every bad value is
reported under the field of the file that holds it.

Problem files: ``adaptive_moderate.toml`` (Fig 5.8), ``adaptive_strong.toml`` (Fig 5.12),
``adaptive_montecarlo.toml`` (Figs 5.9/5.11/5.13), ``adaptive_holland.toml`` (Table 1 in the
Holland profile).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from trajopt.problems.flow_spec import FlowSpec
from trajopt.problems.spec import GridSpec, decision_values, file_fields, unknown_field
from trajopt.adaptive import mission as adaptive
from trajopt.errors import ProblemTypeError, ProblemValueError, check_budget
from trajopt.estimation import Grid
from trajopt.flows import RankineVortex
from trajopt.flows.base import Flow
from trajopt import checks

__all__ = ["Estimator", "Decision", "Vehicles", "Steering", "Observability", "Algorithm", "MonteCarlo",
           "Simulation", "SolverSpec", "AdaptiveSampling"]


def _built(obj: Any, value: Any) -> None:
    """Keep a library object built from a frozen spec (a non-init field)."""
    object.__setattr__(obj, "_built", value)


#: Grid-sized float arrays the filter holds at once (for the memory budget of ``estimator.cells``).
_FILTER_ARRAYS = 4


#: the prior of the dissertation's missions: bounds of r_max, v_max and μ (Table 1)
RANKINE_PRIOR = (("r_max", (0.0, 100.0)), ("v_max", (0.0, 1.0)), ("mu", (0.0, 1.0)))
#: the [estimator] keys that are not prior bounds
_SETTINGS = ("cells", "noise", "measure_every")
#: most vehicles of one fleet (5 in the shipped files; every candidate flies the whole fleet)
MAX_VEHICLES = 1_000
#: most seeded missions of one Monte Carlo run (20 in the shipped file; each keeps its record)
MAX_MISSIONS = 100_000


@dataclass(frozen=True)
class Estimator:
    """Grid-based recursive Bayesian filter over a uniform prior (2.22)–(2.25), likelihood (4.32).

    A file gives each estimated parameter's prior bounds ``[lower, upper]`` as a key of
    ``[estimator]`` named as the flow's parameter (``r_max = [0.0, 100.0]``; the Rankine vortex's
    ``r_max``, ``v_max``, ``mu`` by default). Each ``[lower, upper]`` is split into ``cells`` equal
    cells (one count per parameter, in the order of the flow's parameters) with nodes at
    ``lower + h, lower + 2h, ..., upper``: the lower bound itself is not a node (``r_max = 0``
    is a singular vortex), so with the default bounds round values such as (30, 0.6, 0.8) are
    nodes.
    """

    bounds: tuple[tuple[str, tuple[float, ...]], ...] = RANKINE_PRIOR  # [-] not a file key: each estimated parameter's prior bounds [lower, upper] (a file writes them as keys of [estimator] named as the flow's parameters, e.g. r_max = [0.0, 100.0]; default: the Rankine vortex's r_max [0, 100], v_max [0, 1], mu [0, 1])
    cells: tuple[int, ...] = (50, 25, 25)  # [count] filter grid cells along each parameter, in the order of the flow's parameters (Rankine: r_max, v_max and μ)
    noise: float = 0.05  # [L/T] standard deviation of each measured flow-velocity component (4.32)
    measure_every: float = 1.0  # [T] every vehicle measures the flow once per this interval

    def __post_init__(self) -> None:
        if not isinstance(self.bounds, (tuple, list)) or not all(
                isinstance(b, (tuple, list)) and len(b) == 2 and isinstance(b[0], str) for b in self.bounds):
            raise ProblemTypeError("bounds", f"expected (name, [lower, upper]) pairs, got {self.bounds!r}")
        for name, b in self.bounds:
            if not isinstance(b, (tuple, list)) or any(isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating))
                                                       for v in b):
                raise ProblemTypeError(name, f"expected [lower, upper] numbers, got {b!r}")
            if len(b) != 2 or not (math.isfinite(b[0]) and math.isfinite(b[1]) and b[0] < b[1]):
                raise ProblemValueError(name, f"must be [lower, upper] with lower < upper, got {list(b)}")
        g = len(self.bounds)
        if not isinstance(self.cells, (tuple, list)) or any(isinstance(c, bool) or not isinstance(c, (int, np.integer))
                                                              for c in self.cells):
            raise ProblemTypeError("cells", f"expected {g} integers >= 2, got {self.cells!r}")
        if len(self.cells) != g or min(self.cells) < 2:
            raise ProblemValueError("cells", f"must be {g} integers >= 2, one per parameter given prior bounds "
                                             f"({', '.join(n for n, _ in self.bounds)}) in the order of the flow's "
                                             f"parameters, got {list(self.cells)}")
        # the filter keeps a few arrays of the grid's size (log-posterior, likelihood, workspace)
        check_budget("cells", math.prod(int(c) for c in self.cells), item_bytes=8 * _FILTER_ARRAYS,
                     what="filter cells")
        checks.positive_float(self.noise, "noise")
        checks.positive_float(self.measure_every, "measure_every")

    @classmethod
    def from_table(cls, table: dict, prefix: str = "estimator") -> "Estimator":
        """Build from a file's ``[estimator]`` table: the settings, and every other key a prior bound."""
        from trajopt.problems.spec import coerce, type_hints

        settings = {k: v for k, v in table.items() if k in _SETTINGS}
        bounds = {k: v for k, v in table.items() if k not in _SETTINGS}
        for name, b in bounds.items():
            if not isinstance(b, (list, tuple)):  # not a bound: a mistyped setting
                exc = unknown_field(prefix, str(name), list(_SETTINGS))
                raise ProblemValueError(exc.field, str(exc).split(": ", 1)[-1] + ", or a flow parameter's prior "
                                                                                 "bounds [lower, upper]")
        base = dict(RANKINE_PRIOR) if not bounds else {}
        pairs = tuple((k, tuple(v)) for k, v in (base | bounds).items())
        hints = type_hints(cls)
        kwargs = {k: coerce(v, hints[k], f"{prefix}.{k}") for k, v in settings.items()}
        try:
            return cls(bounds=pairs, **kwargs)
        except (ProblemValueError, ProblemTypeError) as exc:
            raise type(exc)(f"{prefix}.{exc.field}", str(exc).split(": ", 1)[-1]) from None

    def to_table(self) -> dict[str, Any]:
        """The ``[estimator]`` table of a file that builds this estimator (a report's problem.toml)."""
        return {**{n: list(b) for n, b in self.bounds}, "cells": list(self.cells), "noise": self.noise,
                "measure_every": self.measure_every}

    def build(self, flow: Flow) -> adaptive.GridEstimator:
        """The library's filter over ``flow``'s parameters, in their order; the bounds must name exactly them."""
        names = tuple(flow.param_names)
        given = dict(self.bounds)
        missing = [n for n in names if n not in given]
        if missing:
            raise ProblemValueError(f"estimator.{missing[0]}", f"missing: the prior bounds [lower, upper] of each "
                                                               f"parameter of the flow ({', '.join(names)})")
        for name in given:
            if name not in names:
                raise unknown_field("estimator", name, list(names) + list(_SETTINGS))
        if type(flow) is RankineVortex:
            for name in names:
                if given[name][0] < 0:
                    raise ProblemValueError(f"estimator.{name}", f"lower bound must be >= 0, got {given[name][0]}")
        cells = dict(zip(names, self.cells))  # cells are in the order of the flow's parameters
        with file_fields({f"axes.{p}": f"estimator.{p}" for p in names}):
            grid = Grid({p: np.linspace(*given[p], int(cells[p]) + 1)[1:] for p in names})
        return adaptive.GridEstimator(grid, self.noise, self.measure_every)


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
        check_budget("vehicles.n", self.n, limit=MAX_VEHICLES, what="vehicles")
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
_OBSERVABILITY = {"window": "window", "perturbation_of": "perturbation_of", "posterior_scale": "posterior_scale",
                  "posterior_floor": "posterior_floor", "roundoff_check": "roundoff_check"}


@dataclass(frozen=True)
class Observability:
    """The objective: a Gramian metric over the horizon ``T_opt`` with relative perturbations.

    ``window`` is the Gramian's horizon in units of ``T_opt`` (1: over the next ``T_opt``);
    ``perturbation_of`` = ``"estimate"`` (the perturbation is a fraction of the current
    estimate) or ``"truth"`` (of the true parameters, an oracle for diagnosis).
    """

    horizon: float = 150.0  # [T] T_opt: horizon of the Gramian and time between optimisations
    perturbation: float | Literal["posterior"] = 0.2  # [-] each parameter is perturbed by ± this fraction of its estimate (2.15), or "posterior": by the filter's own uncertainty (§8.2.1), max(posterior_scale · σ_i, posterior_floor · h_i)
    metric: str = "unobservability_index"  # [-] Gramian metric minimised (e.g. the unobservability index ξ)
    window: float = 1.0  # [T_opt] Gramian horizon in units of T_opt (1: over the next T_opt)
    perturbation_of: Literal["estimate", "truth"] = "estimate"  # [-] perturbations are a fraction of the current estimate, or of the truth (an oracle)
    posterior_scale: float = 1.0  # [-] perturbation = "posterior": ε_i in posterior standard deviations σ_i of parameter i
    posterior_floor: float = 1.0  # [cells] perturbation = "posterior": the smallest ε_i, in filter-grid node spacings h_i (a posterior on one node has σ_i = 0)
    roundoff_check: bool = False  # [-] score each candidate twice, its start headings moved by 4 ulp; a score that moves by more than 1e-6 (relative) is decided by round-off and unusable (doubles the scoring cost)

    def __post_init__(self) -> None:
        with file_fields(_OBSERVABILITY):
            adaptive.Scoring(self.horizon, self.perturbation, self.metric, window=self.window,
                             perturbation_of=self.perturbation_of, posterior_scale=self.posterior_scale,
                             posterior_floor=self.posterior_floor, roundoff_check=self.roundoff_check)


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
        check_budget("missions", self.missions, limit=MAX_MISSIONS, what="missions")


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
            "scoring.window": "observability.window", "truth": "flow.model", "estimator.grid": "estimator"}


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
    flow: FlowSpec = field(default_factory=FlowSpec)  # [-] the flow the vehicles fly in (unknown to them: its model is known, the filter estimates its parameters)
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
        if isinstance(self.flow, Flow):  # any steady flow object, from Python
            object.__setattr__(self, "flow", FlowSpec.of(self.flow))
        truth = self.flow.build()
        if truth.time_varying:
            raise ProblemValueError("flow.model", f"{self.flow.model} depends on time: an adaptive mission scores its "
                                                  "candidates from t = 0, so it takes a steady flow")
        estimator = self.estimator.build(truth)
        with file_fields({k: f"decision.{v}" for k, v in _DECISION.items()} | {k: f"algorithm.{v}" for k, v in _SEARCH.items()}):
            candidates = adaptive.Candidates(decision_values(self.decision.center_distance),
                                             decision_values(self.decision.radius), self.algorithm.search,
                                             self.algorithm.stride, self.algorithm.feasibility)
        o, al = self.observability, self.algorithm
        scoring = adaptive.Scoring(o.horizon, o.perturbation, o.metric, al.scoring, al.hysteresis, placement=al.placement,
                                   vehicles=al.pooling, window=o.window, perturbation_of=o.perturbation_of,
                                   posterior_scale=o.posterior_scale, posterior_floor=o.posterior_floor,
                                   estimate=al.estimate, roundoff_check=o.roundoff_check)
        with file_fields(_MISSION):
            built = adaptive.Mission(truth, estimator, candidates, scoring, self.steering.build(),
                                     self.vehicles.build(), self.algorithm.duration, self.simulation.dt)
        object.__setattr__(self, "_mission", built)

    # --- the MissionProblem protocol (trajopt.solvers.protocols) -----------------------------------
    def mission(self) -> adaptive.Mission:
        """The library's mission built from the file."""
        return self._mission

    def seeds(self) -> list[int]:
        """Seeds of the missions to fly: ``algorithm.seed`` and the next ``montecarlo.missions - 1``."""
        return [self.algorithm.seed + k for k in range(self.montecarlo.missions)]
