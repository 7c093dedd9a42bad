"""Observability-based adaptive sampling (Table 1, §5.3): estimate the flow, re-optimise the formation.

A fleet of planar vehicles (3.12) flies in a flow — the Rankine vortex (3.34) of the
dissertation, or any steady :class:`~trajopt.flows.Flow` (the Holland profile, a user's own
class) — whose parameters ``Ω`` it does not know. A grid-based recursive Bayesian filter (2.22)–(2.25) with the complex Gaussian
likelihood (4.32) assimilates the noisy flow measured at every vehicle; the controller (3.77)
steers with the current MAP estimate ``Ω̂(t)`` (2.23). Every ``T_opt`` the formation
``χ* = argmin ξ(χ; Ω̂, T_opt)`` (5.5) is recomputed from the vehicles' current states (the
transient to each candidate formation counts in its Gramian, as §5.3 says). Optionally only
candidates feasible under ``Ω̂`` (Theorem 1) are considered (strong flow, §5.4.3).

A mission is built from library objects, each validating its own parameters:

* the true flow, a :class:`~trajopt.flows.RankineVortex` or another steady flow (the filter
  estimates its ``param_names``; the model is known, its parameters are not);
* :class:`GridEstimator` — the filter's grid (axes named as the flow's parameters), the
  measurement noise and how often the vehicles measure;
* :class:`Candidates` — the candidate centre distances and radii and how they are searched;
* :class:`Scoring` — the horizon ``T_opt``, the Gramian perturbation, the metric and how each
  candidate is scored;
* :class:`Fleet` and :class:`Steering` — the vehicles and the gains of (3.77);
* :class:`Mission` — all of the above with the mission's timing.

Two departures from the plain algorithm are options of :class:`Scoring`, both off by default:
``mode="steady"`` scores each candidate by the Gramian of vehicles already on it (as in Fig 5.4)
instead of the transient from the current states (``"steady+transient"`` adds the two
Gramians), and ``hysteresis=h`` keeps the current formation unless a candidate improves ξ by
more than a fraction ``h``. Other readings of step 4 are options of :class:`Scoring` too: where
the steady score places the vehicles on a candidate (``placement``), whether all vehicles'
measurements are pooled or one vehicle is scored (``vehicles``), the Gramian's horizon relative
to ``T_opt`` (``window``), what the perturbation is a fraction of (``perturbation_of``) and the
estimate scored under (``estimate``, MAP or posterior mean).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from trajopt.adaptive.interval import (IMPOSSIBLE, INF_LIKELIHOOD, NAN_LIKELIHOOD, NONFINITE_MEASUREMENT, NONFINITE_STATE,
                                       OK, run_interval)
from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.estimation import GaussianLikelihood, Grid, GridFilter, GridHistory, RankineLikelihood, as_leading
from trajopt.control.circle import CircleFormation
from trajopt.control.feasibility import theorem1
from trajopt.flows.base import Flow, split_params
from trajopt.flows.rankine import RankineVortex, rankine_profile
from trajopt.observability.formations import formation_gramians, start_on_circle
from trajopt.observability.gramian import metric
from trajopt.kernels.any_flow import compiled_flight
from trajopt.kernels.planar_circle import MODE_DISTANCE, fly_circle
from trajopt.simulate import rk4_step
from trajopt.vehicles.planar import PlanarParticles, heading_for_course
from trajopt.checks import count, positive_float

__all__ = ["Fleet", "Steering", "GridEstimator", "Candidates", "Scoring", "Mission", "MissionResult",
           "MissionSummary", "run_mission", "SteadyScoreCache", "SHARED_SCORES", "circle_feasible", "score_candidates", "search_formation",
           "roundoff_moved", "roundoff_stable", "ROUNDOFF_ULPS", "ROUNDOFF_RTOL",
           "FlowPrediction", "fly_formation", "posterior_perturbation",
           "PARAMS", "SCORING_MODES", "SEARCHES", "PLACEMENTS", "POOLINGS", "PERTURBATION_BASES", "SCORING_ESTIMATES"]

#: the estimated parameters of the dissertation's missions, in the order of :attr:`RankineVortex.param_names`
#: (another flow's mission estimates its own ``param_names``: :attr:`Mission.param_names`)
PARAMS = RankineVortex.param_names
SCORING_MODES = ("transient", "steady", "steady+transient")
SEARCHES = ("grid", "refine")
#: where the steady score puts the vehicles on a candidate circle (:class:`Scoring`)
PLACEMENTS = ("splay", "phase")
#: whose measurements a candidate's Gramian holds
POOLINGS = ("pooled", "single")
#: ``scoring.roundoff_check``: the start headings are moved by this many ulp ...
ROUNDOFF_ULPS = 4
#: ... and a score that moves by more than this (relative) is decided by round-off. Measured on the
#: strong vortex of Fig 5.12 under the true estimate (steady scores of the 397 feasible candidates):
#: the 269 that pass agree to 4e-8 at worst (median 2e-14), the 128 that fail move by 1.6e-4 to
#: 19x; on the moderate vortex of Fig 5.8 every candidate agrees to 5e-11.
ROUNDOFF_RTOL = 1e-6
#: what the Gramian perturbation is a fraction of
PERTURBATION_BASES = ("estimate", "truth")
#: which estimate of the filter the candidates are scored under
SCORING_ESTIMATES = ("map", "mean")
_WHOLE = 1e-9  # relative tolerance of "a whole number of steps"


def _whole_multiple(total: float, step: float) -> int | None:
    """``total / step`` when it is a whole number >= 1 (to a relative 1e-9), else None."""
    k = total / step
    return round(k) if round(k) >= 1 and abs(k - round(k)) <= _WHOLE * max(1.0, k) else None


@dataclass(frozen=True)
class Fleet:
    """The sampling vehicles (3.12).

    Parameters
    ----------
    n : int
        Number of vehicles (>= 1).
    u_max : float
        Turn-rate bound (3.13), rad per unit time.
    init_box : float
        Initial positions are uniform in ``[-init_box, init_box]²``, headings uniform.
    """

    n: int = 5
    u_max: float = math.pi / 2
    init_box: float = 60.0

    def __post_init__(self) -> None:
        count(self.n, "n")
        positive_float(self.u_max, "u_max")
        positive_float(self.init_box, "init_box")


@dataclass(frozen=True)
class Steering:
    """Gains of the multi-vehicle distance law (3.77).

    Parameters
    ----------
    gain : float
        ``K`` (finite, > 0: with ``K = 0`` the vehicles never reach the prescribed distance).
    nu_max : float
        Course-rate saturation (3.56) (> 0; ``inf`` disables it).
    """

    gain: float = 0.1
    nu_max: float = math.pi / 2

    def __post_init__(self) -> None:
        positive_float(self.gain, "gain")
        if not self.nu_max > 0:
            raise ProblemValueError("nu_max", f"must be > 0, got {self.nu_max}")


#: how the filter evaluates the likelihood (4.32): same posterior, different cost (:class:`GridEstimator`)
UPDATES = ("statistics", "direct")


@dataclass(frozen=True)
class GridEstimator:
    """The grid-based recursive Bayesian filter (2.22)–(2.25) and what it assimilates.

    Parameters
    ----------
    grid : Grid
        Filter grid with one axis per parameter of the true flow, named and ordered as its
        ``param_names`` (a Rankine vortex: ``r_max``, ``v_max``, ``mu``, with nodes ``r_max > 0``);
        the prior is uniform on it. :class:`Mission` checks it against the flow.
    noise : float
        Standard deviation of each flow-velocity component measured (4.32).
    measure_every : float
        Every vehicle measures the flow once per ``measure_every`` time units.
    update : {"statistics", "direct"}
        How the likelihood (4.32) is evaluated; the posterior is the same up to round-off.
        ``"statistics"``: (3.34) is linear in ``v_max``, so the prediction is evaluated on the
        ``(r_max, μ)`` sub-grid only and reduced to sufficient statistics
        (:class:`~trajopt.estimation.RankineLikelihood`); ``"direct"``: the residual at
        every grid node (:class:`~trajopt.estimation.GaussianLikelihood`), the reference.
        The statistics exist for the Rankine vortex only: another flow is always assimilated
        directly, its velocity evaluated at every node (:class:`FlowPrediction`).
    """

    grid: Grid
    noise: float = 0.05
    measure_every: float = 1.0
    update: Literal["statistics", "direct"] = "statistics"

    def __post_init__(self) -> None:
        if not isinstance(self.grid, Grid):
            raise ProblemTypeError("grid", f"expected a trajopt.estimation.Grid, got {type(self.grid).__name__}")
        positive_float(self.noise, "noise")
        positive_float(self.measure_every, "measure_every")
        if self.update not in UPDATES:
            raise ProblemValueError("update", f"must be one of {', '.join(UPDATES)}, got {self.update!r}")

    def likelihood(self, flow: Flow | None = None) -> GaussianLikelihood | RankineLikelihood:
        """The likelihood (4.32) of ``flow`` (default: a Rankine vortex) measured at positions ``z``
        (keyword input), as ``update`` says."""
        if flow is not None and type(flow) is not RankineVortex:
            return GaussianLikelihood(FlowPrediction(flow), self.noise)
        if self.update == "direct":
            return GaussianLikelihood(_vortex_prediction, self.noise)
        return RankineLikelihood(self.grid, self.noise)


class FlowPrediction:
    """The velocity of a flow at the vehicles for every node of a filter grid (the ``predict`` of (4.32)).

    ``FlowPrediction(flow)(params, z=z)`` is ``flow.evaluate(z, *params)`` with the positions
    ``z`` (shape M) put before the grid's axes: shape ``M + grid shape``. The flow's fields other
    than its parameters are kept.
    """

    def __init__(self, flow: Flow) -> None:
        self.flow = flow

    def __call__(self, params: tuple[NDArray, ...], z: NDArray) -> NDArray:
        return self.flow.evaluate(as_leading(np.asarray(z, dtype=complex), params), *params)


def _vortex_prediction(params: tuple[NDArray, ...], z: NDArray) -> NDArray:
    """Flow (3.34) at the vehicles ``z`` for every grid cell, shape ``z.shape + grid shape``.

    The profile (:func:`~trajopt.flows.rankine.rankine_profile`) is linear in ``v_max``: it is
    evaluated on the ``(r_max, μ)`` sub-grid with ``v_max = 1`` and scaled by broadcasting.
    """
    r_max, v_max, mu = params
    zz = as_leading(np.asarray(z, dtype=complex), params)
    g, _ = rankine_profile(np.abs(zz), r_max, 1.0, mu)
    return (1j * zz) * g * v_max


@dataclass(frozen=True, eq=False)
class Candidates:
    """Candidate circle formations ``χ = (|c0|, radius)`` and how (5.5) searches them.

    Parameters
    ----------
    center_distances : array_like, shape (D,)
        Centre distances ``|c0| >= 0`` (centres on the positive imaginary axis).
    radii : array_like, shape (A,)
        Radii ``> 0`` (a single radius fixes it, as in Fig 5.8).
    search : {"grid", "refine"}
        ``"grid"`` scores every candidate; ``"refine"`` a coarse sub-grid, then a pattern
        search around the incumbent (:func:`search_formation`).
    stride : int
        Spacing of the coarse sub-grid, in candidates (>= 1).
    feasible_only : bool
        Score only candidates feasible under the estimate (Theorem 1, §5.4.3).
    """

    center_distances: Any = field(default_factory=lambda: np.linspace(0.0, 80.0, 81))
    radii: Any = field(default_factory=lambda: np.array([10.0]))
    search: Literal["grid", "refine"] = "refine"
    stride: int = 4
    feasible_only: bool = False

    def __post_init__(self) -> None:
        d = _axis("center_distances", self.center_distances)
        a = _axis("radii", self.radii)
        if np.any(d < 0):
            raise ProblemValueError("center_distances", f"must be >= 0, got {d.min()}")
        if np.any(a <= 0):
            raise ProblemValueError("radii", f"must be > 0, got {a.min()}")
        object.__setattr__(self, "center_distances", d)
        object.__setattr__(self, "radii", a)
        if self.search not in SEARCHES:
            raise ProblemValueError("search", f"must be one of {', '.join(SEARCHES)}, got {self.search!r}")
        count(self.stride, "stride")
        if not isinstance(self.feasible_only, (bool, np.bool_)):
            raise ProblemTypeError("feasible_only", f"expected true or false, got {self.feasible_only!r}")

    @property
    def shape(self) -> tuple[int, int]:
        """``(D, A)``."""
        return self.center_distances.size, self.radii.size


def _axis(name: str, values: Any) -> NDArray:
    a = np.array(values, dtype=float).ravel()
    if a.size < 1 or not np.all(np.isfinite(a)):
        raise ProblemValueError(name, "must be a non-empty array of finite values")
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Scoring:
    """How each candidate formation is scored (5.5).

    Parameters
    ----------
    horizon : float
        ``T_opt``, the horizon of the Gramian and the time between optimisations.
    perturbation : float or "posterior"
        Each parameter is perturbed by ± this fraction of its estimate (2.15), in (0, 1); or
        ``"posterior"``: by the estimate's own uncertainty (§8.2.1), ``ε_i = max(posterior_scale · σ_i,
        posterior_floor · h_i)`` with ``σ_i`` the grid posterior's standard deviation of parameter
        ``i`` (from its 1-D marginal) and ``h_i`` the grid's node spacing, recomputed at every
        optimisation (:func:`posterior_perturbation`).
    metric : str
        Gramian metric minimised (:func:`trajopt.observability.gramian.metric`), e.g. the unobservability
        index ξ.
    mode : {"transient", "steady", "steady+transient"}
        Gramian of the transient from the current states (Table 1), of vehicles already on
        the candidate (Fig 5.4), or the sum of the two.
    hysteresis : float
        Keep the current formation unless a candidate improves ξ by more than this fraction
        (in [0, 1)).
    placement : {"splay", "phase"}
        Where the steady score starts the vehicles on the candidate circle ``c0 + a e^{iφ_k}``:
        ``"splay"`` at ``φ_k = 2πk/n`` (evenly spaced); ``"phase"`` at each vehicle's current
        azimuth about the candidate centre, ``φ_k = arg(r_k − c0)``, so a bunched fleet is
        scored bunched (the distance law (3.77) steers the centres, not the spacing).
    vehicles : {"pooled", "single"}
        ``"pooled"``: one Gramian (2.15) of all ``n`` vehicles' measurements; ``"single"``: the
        Gramian of the first vehicle flown alone (the single-vehicle analysis of §5.2).
    window : float
        Gramian horizon in units of ``T_opt`` (> 0): the candidates are scored over
        ``window · T_opt`` and re-chosen every ``T_opt``.
    perturbation_of : {"estimate", "truth"}
        ``ε_i = perturbation · |Ω̂_i|`` (2.15) of the estimate the Gramian is computed at, or of
        the true parameters (as §5.2 does in a known flow: 20 % of ``r_max = 30`` is 6) — an
        oracle, for diagnosis.
    estimate : {"map", "mean"}
        The estimate candidates are scored under: the MAP ``sup p(Ω̂ | A)`` of Table 1 step 3
        (2.23), or the posterior mean ``∫ Ω p(Ω | A) dΩ``. Steering always uses the MAP.
    posterior_scale : float
        ``perturbation = "posterior"``: ε in posterior standard deviations (> 0).
    posterior_floor : float
        ``perturbation = "posterior"``: the smallest ε, in grid node spacings (> 0): a posterior
        concentrated on one node (σ = 0) is perturbed by this.
    roundoff_check : bool
        Score every candidate twice, the second time with its start headings moved by
        :data:`ROUNDOFF_ULPS` ulp (alternately up and down); a candidate whose two metrics differ
        by more than :data:`ROUNDOFF_RTOL` (relative) is unusable (inf): its score is decided by
        round-off, not by the flow (in a vortex stronger than the vehicles, the perturbed closed
        loops of (2.15) on some circles diverge from one another chaotically). Doubles the cost.
    """

    horizon: float = 150.0
    perturbation: float | Literal["posterior"] = 0.2
    metric: str = "unobservability_index"
    mode: Literal["transient", "steady", "steady+transient"] = "transient"
    hysteresis: float = 0.0
    placement: Literal["splay", "phase"] = "splay"
    vehicles: Literal["pooled", "single"] = "pooled"
    window: float = 1.0
    perturbation_of: Literal["estimate", "truth"] = "estimate"
    estimate: Literal["map", "mean"] = "map"
    posterior_scale: float = 1.0
    posterior_floor: float = 1.0
    roundoff_check: bool = False

    def __post_init__(self) -> None:
        positive_float(self.horizon, "horizon")
        if not isinstance(self.roundoff_check, bool):
            raise ProblemTypeError("roundoff_check", f"expected true or false, got {self.roundoff_check!r}")
        if isinstance(self.perturbation, str):
            if self.perturbation != "posterior":
                raise ProblemValueError("perturbation", f"must be a fraction in (0, 1) or \"posterior\", got "
                                                        f"{self.perturbation!r}")
            if self.perturbation_of == "truth":
                raise ProblemValueError("perturbation_of", "a posterior perturbation is the estimate's own: "
                                                           "perturbation_of = \"truth\" does not apply")
        elif isinstance(self.perturbation, bool) or not 0 < self.perturbation < 1:
            raise ProblemValueError("perturbation", f"must be in (0, 1) or \"posterior\", got {self.perturbation}")
        positive_float(self.posterior_scale, "posterior_scale")
        positive_float(self.posterior_floor, "posterior_floor")
        try:
            metric(np.eye(len(PARAMS)), self.metric)
        except (ProblemValueError, ProblemTypeError) as exc:
            raise ProblemValueError("metric", str(exc).split(": ", 1)[-1]) from None
        if self.mode not in SCORING_MODES:
            raise ProblemValueError("mode", f"must be one of {', '.join(SCORING_MODES)}, got {self.mode!r}")
        if not 0 <= self.hysteresis < 1:
            raise ProblemValueError("hysteresis", f"must be in [0, 1), got {self.hysteresis}")
        for name, accepted in (("placement", PLACEMENTS), ("vehicles", POOLINGS),
                               ("perturbation_of", PERTURBATION_BASES), ("estimate", SCORING_ESTIMATES)):
            value = getattr(self, name)
            if not isinstance(value, str):
                raise ProblemTypeError(name, f"expected one of {', '.join(accepted)} as a string, got {value!r}")
            if value not in accepted:
                raise ProblemValueError(name, f"must be one of {', '.join(accepted)}, got {value!r}")
        positive_float(self.window, "window")

    @property
    def gramian_horizon(self) -> float:
        """``window · T_opt``: the time each candidate's Gramian integrates over."""
        return self.window * self.horizon


def _check_truth_and_grid(truth: Flow, grid: Grid) -> None:
    """The filter grid estimates the true flow's parameters, and the flow is finite at its corners."""
    names = tuple(truth.param_names)
    if truth.time_varying:
        raise ProblemValueError("truth", f"{type(truth).__name__} depends on time: an adaptive mission scores its "
                                         "candidates from t = 0, so it takes a steady flow")
    if grid.names != names:
        raise ProblemValueError("estimator.grid", f"axes must be the flow's parameters {', '.join(names)} in that order, "
                                                  f"got {', '.join(grid.names)}")
    if type(truth) is RankineVortex and not grid.axes[0][0] > 0:
        raise ProblemValueError("estimator.grid", f"r_max nodes must be > 0, got {grid.axes[0][0]}")
    import dataclasses

    from trajopt.flows.user import CHECK_POSITIONS

    for corner in (np.array([a[0] for a in grid.axes]), np.array([a[-1] for a in grid.axes])):
        for name, value in zip(names, corner):  # the model's own checks on the parameters it is built with
            try:
                dataclasses.replace(truth, **{name: float(value)})
            except Exception as exc:  # a library flow's typed error, or whatever a user's class raises
                reason = str(exc).split(": ", 1)[-1] if isinstance(exc, (ProblemValueError, ProblemTypeError)) else repr(exc)
                raise ProblemValueError("estimator.grid", f"{name} node {value:g} is not a {type(truth).__name__} "
                                                          f"parameter ({reason}): narrow the prior bounds") from None
        f = truth.velocity(CHECK_POSITIONS, corner)
        if not np.all(np.isfinite(f)):
            shown = ", ".join(f"{p}={v:g}" for p, v in zip(names, corner))
            raise ProblemValueError("estimator.grid", f"{type(truth).__name__} is not finite at the grid corner "
                                                      f"({shown}): narrow the prior bounds")


@dataclass(frozen=True)
class Mission:
    """One adaptive sampling mission (Table 1), built from library objects.

    Parameters
    ----------
    truth : Flow
        The flow the vehicles fly in: its model is known, its parameters are not (the filter
        estimates its ``param_names``). A steady flow: a time-varying one is refused.
    estimator : GridEstimator
    candidates : Candidates
    scoring : Scoring
    steering : Steering
    fleet : Fleet
    duration : float
        ``T_final``: a whole number (>= 1) of horizons ``T_opt``.
    dt : float
        RK4 step; ``estimator.measure_every`` must be a whole number of steps and divide
        ``T_opt``.
    store_every : float
        Vehicle positions are kept every ``store_every`` time units (rounded to whole
        measurement intervals) for the figures.

    Examples
    --------
    >>> from trajopt.estimation import Grid
    >>> grid = Grid({"r_max": np.arange(2.0, 101.0, 2.0), "v_max": np.linspace(0.04, 1, 25),
    ...              "mu": np.linspace(0.04, 1, 25)})
    >>> m = Mission(RankineVortex(30, 0.6, 0.8), GridEstimator(grid), Candidates(), Scoring(mode="steady"))
    >>> m.iterations
    9
    """

    truth: RankineVortex
    estimator: GridEstimator
    candidates: Candidates = field(default_factory=Candidates)
    scoring: Scoring = field(default_factory=Scoring)
    steering: Steering = field(default_factory=Steering)
    fleet: Fleet = field(default_factory=Fleet)
    duration: float = 1350.0
    dt: float = 0.1
    store_every: float = 5.0

    def __post_init__(self) -> None:
        for name, kind in (("truth", Flow), ("estimator", GridEstimator), ("candidates", Candidates),
                           ("scoring", Scoring), ("steering", Steering), ("fleet", Fleet)):
            if not isinstance(getattr(self, name), kind):
                raise ProblemTypeError(name, f"expected a {kind.__name__}, got {type(getattr(self, name)).__name__}")
        positive_float(self.duration, "duration")
        positive_float(self.dt, "dt")
        positive_float(self.store_every, "store_every")
        _check_truth_and_grid(self.truth, self.estimator.grid)
        if _whole_multiple(self.duration, self.scoring.horizon) is None:
            raise ProblemValueError("duration", f"must be a whole number (>= 1) of horizons T_opt = {self.scoring.horizon}")
        if _whole_multiple(self.scoring.horizon, self.estimator.measure_every) is None:
            raise ProblemValueError("estimator.measure_every", f"must divide the horizon T_opt = {self.scoring.horizon}")
        if _whole_multiple(self.estimator.measure_every, self.dt) is None:
            raise ProblemValueError("dt", f"must divide the measurement interval {self.estimator.measure_every}")
        if _whole_multiple(self.scoring.gramian_horizon, self.dt) is None:
            raise ProblemValueError("scoring.window", f"window · T_opt = {self.scoring.gramian_horizon:g} must be a "
                                                      f"whole number of steps dt = {self.dt}")

    @property
    def param_names(self) -> tuple[str, ...]:
        """The estimated parameters: the true flow's ``param_names`` (the filter grid's axes)."""
        return tuple(self.truth.param_names)

    @property
    def length_scale(self) -> float:
        """The length formations are reported relative to: the true flow's ``r_max`` if it has one, else 1."""
        return float(getattr(self.truth, "r_max", 1.0))

    @property
    def iterations(self) -> int:
        """Optimisations of the formation, ``T_final / T_opt``."""
        return round(self.duration / self.scoring.horizon)

    @property
    def steps_per_measurement(self) -> int:
        return round(self.estimator.measure_every / self.dt)

    @property
    def measurements_per_iteration(self) -> int:
        return round(self.scoring.horizon / self.estimator.measure_every)


@dataclass(frozen=True, eq=False)
class MissionSummary:
    """What a Monte Carlo keeps of one mission (small and picklable).

    Attributes
    ----------
    seed : int
    chi : ndarray, shape (I, 2)
        ``(|c0|, radius)`` chosen at each iteration.
    xi : ndarray, shape (I,)
        Metric of the chosen formation at each iteration.
    feasible_estimated, feasible_true : ndarray of bool, shape (I,)
        Whether each chosen formation is feasible under the estimate and under the truth.
    estimates : ndarray, shape (I + 1, G)
        MAP estimate at each optimisation and at the end, in the order of ``param_names``.
    evaluations : int
        Candidate scores the mission needed (computed, or found in :data:`SHARED_SCORES`; the
        same number either way).
    seconds : float
        Wall time of the mission.
    cpu_seconds : float
        CPU time of the process that flew it, over the mission (all its threads).
    param_names : tuple of str
        The estimated parameters (the columns of ``estimates``).
    """

    seed: int
    chi: NDArray
    xi: NDArray
    feasible_estimated: NDArray
    feasible_true: NDArray
    estimates: NDArray
    evaluations: int
    seconds: float
    cpu_seconds: float = float("nan")
    param_names: tuple[str, ...] = PARAMS


@dataclass(frozen=True, eq=False)
class MissionResult(MissionSummary):
    """Outcome of :func:`run_mission`: the :class:`MissionSummary` fields and the traces.

    Attributes
    ----------
    xi_maps : ndarray, shape (I, D, A)
        Metric over the candidates at each iteration: NaN where not scored (refined search),
        inf where unobservable or excluded.
    positions, headings : ndarray, shape (I, n)
        Vehicle states (complex positions, headings) at each optimisation: what the
        candidates were scored from.
    history : xarray.Dataset
        Posterior marginals and estimates over time (:meth:`GridHistory.to_dataset`).
    trajectory : ndarray of complex, shape (K, n)
        Vehicle positions every ``store_every`` time units; ``times`` (K,) their times.
    perturbations : ndarray, shape (I, G), or None
        With ``scoring.perturbation = "posterior"``: the ε each optimisation scored with.
    """

    xi_maps: NDArray = None
    positions: NDArray = None
    headings: NDArray = None
    history: Any = field(default=None, repr=False)
    trajectory: NDArray = None
    times: NDArray = None
    perturbations: NDArray | None = None

    @property
    def final_estimate(self) -> dict[str, float]:
        """The MAP estimate at the end of the mission, by parameter."""
        return {p: float(v) for p, v in zip(self.param_names, self.estimates[-1])}

    def summary(self) -> MissionSummary:
        """The mission without its traces."""
        return MissionSummary(self.seed, self.chi, self.xi, self.feasible_estimated, self.feasible_true,
                              self.estimates, self.evaluations, self.seconds, self.cpu_seconds, self.param_names)


def circle_feasible(flow: Flow, theta: NDArray, center_distance: NDArray, radius: NDArray,
                    direction: int = 1, samples: int = 96) -> NDArray[np.bool_]:
    """Theorem 1 (3.35) on whole circles ``(|c0|, radius)`` (centres on the imaginary axis).

    Returns
    -------
    ndarray of bool, shape of the broadcast candidates.
    """
    d, a = np.broadcast_arrays(np.asarray(center_distance, float), np.asarray(radius, float))
    phi = np.linspace(0, 2 * np.pi, samples, endpoint=False)
    z = 1j * d[..., None] + a[..., None] * np.exp(1j * phi)
    tangent = direction * 1j * np.exp(1j * phi) * np.ones_like(z)
    f = flow.velocity(z, theta)
    return np.all(theorem1(tangent, f), axis=-1)


def score_candidates(mission: Mission, estimate: NDArray, r: NDArray, heading: NDArray, center_distance: NDArray,
                     radius: NDArray, *, engine: str = "fused", eps: NDArray | None = None) -> NDArray:
    """Metric of every candidate ``(center_distance[i], radius[i])`` under the estimate (5.5).

    Parameters
    ----------
    mission : Mission
    estimate : ndarray, shape (G,)
        ``Ω̂``: the parameters of the true flow's model the Gramian is computed at, perturbed by
        ``scoring.perturbation``.
    r, heading : ndarray, shape (1, n)
        Current vehicle states (the start of the transient scoring).
    center_distance, radius : ndarray, shape (B,)
    engine : {"fused", "numpy"}
        Gramian engine (:func:`trajopt.observability.formations.formation_gramians`).
    eps : ndarray, shape (G,), optional
        The perturbations (2.15) themselves; required with ``scoring.perturbation = "posterior"``
        (:func:`posterior_perturbation` of the filter at this optimisation).

    Returns
    -------
    ndarray, shape (B,)
        The metric; inf where a simulation was flagged.

    Notes
    -----
    The Gramian (2.15) of candidate ``χ`` is ``W = Σ_i 1/(4ε_i²) ∫_0^T (y⁺ − y⁻)ᵀ(y⁺ − y⁻) dt``
    over the measurements ``y`` of the scored vehicles (all ``n``, or one with
    ``scoring.vehicles = "single"``), with ``T = scoring.window · T_opt`` and
    ``ε_i = scoring.perturbation · |Ω_i|`` of the estimate (or of the truth,
    ``scoring.perturbation_of``); the score is the metric of ``W`` (ξ = 1/σ_min, (2.20)).
    """
    sc = mission.scoring
    flow = mission.truth  # the model; its parameters are the estimate's throughout
    g = len(flow.param_names)
    if eps is None:
        if sc.perturbation == "posterior":
            raise ProblemValueError("eps", "a posterior perturbation needs the filter's eps (posterior_perturbation)")
        nominal = np.asarray(mission.truth.params if sc.perturbation_of == "truth" else estimate, dtype=float)
        eps = sc.perturbation * np.maximum(np.abs(nominal), 1e-6)
    eps = np.asarray(eps, dtype=float)
    n = 1 if sc.vehicles == "single" else mission.fleet.n
    r, heading = np.asarray(r)[:, :n], np.asarray(heading)[:, :n]
    b = center_distance.size
    kw = dict(distance=center_distance, gain=mission.steering.gain, u_max=mission.fleet.u_max,
              nu_max=mission.steering.nu_max, horizon=sc.gramian_horizon, dt=mission.dt, engine=engine)
    total = np.zeros((b, g, g))
    bad = np.zeros(b, dtype=bool)
    starts = []
    if sc.mode in ("transient", "steady+transient"):
        starts.append((np.repeat(r, b, axis=0), np.repeat(heading, b, axis=0)))
    if sc.mode in ("steady", "steady+transient"):
        if sc.placement == "phase":
            starts.append(_on_circle_at_phases(flow, estimate, 1j * center_distance, radius, r[0]))
        else:
            starts.append(start_on_circle(flow, 1j * center_distance, radius, n, theta=estimate)[:2])
    moved = np.zeros((b, g, g)) if sc.roundoff_check else None
    for r0, h0 in starts:
        w, status = formation_gramians(flow, estimate, eps, r0, h0, radius, **kw)
        total += w
        bad |= status != 0
        if moved is not None:
            h0 = np.asarray(h0, dtype=float)
            w, status = formation_gramians(flow, estimate, eps, r0, roundoff_moved(h0), radius, **kw)
            moved += w
            bad |= status != 0
    score = metric(total, sc.metric)
    if moved is not None:
        bad |= ~roundoff_stable(score, metric(moved, sc.metric))
    return np.where(bad, np.inf, score)


def roundoff_moved(heading: NDArray) -> NDArray:
    """``heading`` moved by :data:`ROUNDOFF_ULPS` ulp, up for even vehicles and down for odd ones."""
    heading = np.asarray(heading, dtype=float)
    sign = np.where(np.arange(heading.shape[-1]) % 2 == 0, 1.0, -1.0)
    return heading + sign * ROUNDOFF_ULPS * np.spacing(np.abs(heading))


def roundoff_stable(score: NDArray, moved: NDArray) -> NDArray:
    """Where two scores of the same candidates agree within :data:`ROUNDOFF_RTOL` (both infinite
    counts as agreeing; a NaN never does)."""
    score, moved = np.asarray(score, dtype=float), np.asarray(moved, dtype=float)
    with np.errstate(invalid="ignore"):
        rel = np.abs(score - moved) / np.minimum(np.abs(score), np.abs(moved))
    return (score == moved) | (rel <= ROUNDOFF_RTOL)


def _on_circle_at_phases(flow: Flow, theta: NDArray, center: NDArray, radius: NDArray, r: NDArray
                         ) -> tuple[NDArray, NDArray]:
    """Vehicles on each candidate circle at their current azimuths about its centre, in ``flow`` at ``theta``.

    Parameters
    ----------
    center : ndarray of complex, shape (B,)
    radius : ndarray, shape (B,)
    r : ndarray of complex, shape (n,)
        Current positions.

    Returns
    -------
    (r0, heading0) : shapes (B, n): ``r0 = c0 + a e^{iφ_k}`` with ``φ_k = arg(r_k − c0)``, and the
        flow-relative headings whose inertial course is the circle's tangent ``φ_k + π/2``
        (direction +1, as :func:`~trajopt.observability.formations.start_on_circle`).
    """
    c = np.asarray(center, dtype=complex)[:, None]
    phi = np.angle(np.asarray(r, dtype=complex)[None, :] - c)
    r0 = c + np.asarray(radius, dtype=float)[:, None] * np.exp(1j * phi)
    heading0, _, _ = heading_for_course(phi + np.pi / 2, flow.velocity(r0, theta))
    return r0, heading0


def posterior_perturbation(filt: GridFilter, scale: float = 1.0, floor: float = 1.0) -> NDArray:
    """Gramian perturbations from the estimate's uncertainty (§8.2.1): ``ε_i = max(scale · σ_i, floor · h_i)``.

    Parameters
    ----------
    filt : GridFilter
        The mission's filter; ``σ_i`` is the standard deviation of its 1-D marginal of parameter
        ``i`` on the grid's nodes.
    scale, floor : float
        ε in standard deviations, and its smallest value in node spacings ``h_i`` (the grid's
        mean spacing along axis ``i``: a posterior on a single node has σ = 0).

    Returns
    -------
    ndarray, shape (G,)
    """
    sigma = filt.std()
    return np.array([max(scale * sigma[name], floor * float(np.diff(axis).mean()))
                     for name, axis in zip(filt.grid.names, filt.grid.axes)])


def _steady_context(mission: Mission, engine: str = "fused") -> tuple | None:
    """What a steady score reads besides the estimate and the candidate (None: the score depends on the states).

    A steady score with ``placement="splay"`` starts the vehicles evenly spaced on the candidate
    (:func:`score_candidates`), so it is a function of this context, the estimate and ``(|c0|, radius)``
    only: every field :func:`score_candidates` reads is here.
    """
    sc = mission.scoring
    if sc.mode != "steady" or sc.placement != "splay":
        return None
    truth = tuple(float(v) for v in mission.truth.params) if sc.perturbation_of == "truth" else None
    return (_model_key(mission.truth), sc.perturbation, sc.posterior_scale, sc.posterior_floor, sc.metric, sc.vehicles, float(sc.gramian_horizon), sc.perturbation_of, truth, sc.roundoff_check,
            int(mission.fleet.n), float(mission.fleet.u_max), float(mission.steering.gain),
            float(mission.steering.nu_max), float(mission.dt), engine)


def _model_key(flow: Flow) -> tuple:
    """The flow's model without its parameters: its class and its other fields (an array by its digest)."""
    import dataclasses
    import hashlib

    fixed = []
    for f in dataclasses.fields(flow):
        if f.init and f.name not in flow.param_names:
            v = getattr(flow, f.name)
            if isinstance(v, np.ndarray):
                v = (v.shape, str(v.dtype), hashlib.sha1(np.ascontiguousarray(v).tobytes()).hexdigest())
            fixed.append((f.name, v if isinstance(v, (int, float, str, bool, tuple, type(None))) else repr(v)))
    return (type(flow).__module__, type(flow).__qualname__, tuple(fixed))


class SteadyScoreCache:
    """Steady scores kept across optimisations and missions: ``(context, Ω̂, |c0|, radius) -> metric``.

    Missions of a Monte Carlo converge on the same estimate (the truth's node, Fig 5.9), where
    the same candidates are scored again; a process keeps one cache for the missions it flies
    (:data:`SHARED_SCORES`). A score does not depend on which other candidates it was computed
    with (the kernel integrates every candidate in its own lanes), so a cached value is the value
    a fresh computation gives, and a Monte Carlo's result does not depend on how its missions are
    spread over workers. At most ``max_entries`` are kept (the oldest are dropped first).
    """

    def __init__(self, max_entries: int = 200_000) -> None:
        count(max_entries, "max_entries")
        self.max_entries = int(max_entries)
        self._values: dict[tuple, float] = {}
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    def __len__(self) -> int:
        return len(self._values)

    def clear(self) -> None:
        """Forget every score (and the hit counts)."""
        with self._lock:
            self._values.clear()
        self.hits = self.misses = 0

    def get(self, key: tuple) -> float | None:
        """The score kept under ``key``, or None."""
        value = self._values.get(key)
        if value is None:
            self.misses += 1
        else:
            self.hits += 1
        return value

    def put(self, key: tuple, value: float) -> None:
        """Keep ``value`` under ``key`` (dropping the oldest scores beyond ``max_entries``)."""
        with self._lock:  # missions on threads of one process (a threading or in-process Dask backend) share it
            self._values[key] = float(value)
            while len(self._values) > self.max_entries:
                del self._values[next(iter(self._values))]


#: the steady scores of the missions flown in this process (:func:`run_mission`, ``shared_scores=True``)
SHARED_SCORES = SteadyScoreCache()


class _CandidateScores:
    """The metric over the candidate grid, filled in as candidates are scored.

    Steady scores (with ``placement="splay"``) depend on the estimate and the candidate only
    (:func:`_steady_context`), so with ``cache`` (a dict kept across the iterations of a
    mission) a candidate already scored under the same estimate is not scored again, and with
    ``shared`` (a :class:`SteadyScoreCache` kept across missions) one scored by another mission
    is not either. ``computed`` counts the scores the mission needed that were not in ``cache``
    (as if ``shared`` were empty), so it does not depend on which missions ran before.
    """

    def __init__(self, mission: Mission, estimate: NDArray, r: NDArray, heading: NDArray,
                 allowed: NDArray | None, cache: dict | None, shared: SteadyScoreCache | None = None,
                 eps: NDArray | None = None) -> None:
        self.mission, self.estimate, self.r, self.heading, self.eps = mission, estimate, r, heading, eps
        shape = mission.candidates.shape
        self.values = np.full(shape, np.nan)
        self.allowed = np.ones(shape, dtype=bool) if allowed is None else allowed
        self.context = _steady_context(mission)
        cacheable = self.context is not None
        self.cache = cache if (cache is not None and cacheable) else None
        self.shared = shared if cacheable else None
        self.key = tuple(float(v) for v in estimate) + (() if eps is None else tuple(float(v) for v in eps))
        self.computed = 0

    def best(self) -> tuple[int, int]:
        """Grid index of the best candidate scored so far."""
        filled = np.where(np.isnan(self.values), np.inf, self.values)
        i, j = np.unravel_index(np.argmin(filled), filled.shape)
        return int(i), int(j)

    def _lookup(self, store: Any, rows: NDArray, cols: NDArray, keys: list[tuple]
                ) -> tuple[NDArray, NDArray, list[tuple]]:
        """Fill in the values ``store`` holds; the rows, columns and keys still missing."""
        found = [store.get(k) for k in keys]
        hit = np.array([v is not None for v in found], dtype=bool)
        if hit.any():
            self.values[rows[hit], cols[hit]] = [v for v in found if v is not None]
        return rows[~hit], cols[~hit], [k for k, h in zip(keys, hit) if not h]

    def evaluate(self, mask: NDArray) -> None:
        """Score the candidates of ``mask`` not scored yet (excluded ones get inf)."""
        todo = mask & np.isnan(self.values)
        self.values[todo & ~self.allowed] = np.inf
        rows, cols = np.nonzero(todo & self.allowed)
        if self.cache is None and self.shared is None:
            keys: list[tuple] = []
        else:
            c = self.mission.candidates
            d, a = c.center_distances.tolist(), c.radii.tolist()
            keys = [(self.context, self.key, d[i], a[j]) for i, j in zip(rows.tolist(), cols.tolist())]
        if self.cache is not None:
            rows, cols, keys = self._lookup(self.cache, rows, cols, keys)
        if rows.size == 0:
            return
        self.computed += rows.size
        fresh_rows, fresh_cols, fresh_keys = rows, cols, keys
        if self.shared is not None:
            fresh_rows, fresh_cols, fresh_keys = self._lookup(self.shared, rows, cols, keys)
        if fresh_rows.size:
            c = self.mission.candidates
            self.values[fresh_rows, fresh_cols] = score_candidates(
                self.mission, self.estimate, self.r, self.heading, c.center_distances[fresh_rows],
                c.radii[fresh_cols], eps=self.eps)
            if self.shared is not None:
                for k, i, j in zip(fresh_keys, fresh_rows, fresh_cols):
                    self.shared.put(k, float(self.values[i, j]))
        if self.cache is not None:
            for k, i, j in zip(keys, rows, cols):
                self.cache[k] = float(self.values[i, j])


def _coarse_mask(shape: tuple[int, int], stride: int) -> NDArray[np.bool_]:
    """Every ``stride``-th candidate along each axis, and the last of each."""
    mask = np.zeros(shape, dtype=bool)
    mask[::stride, ::stride] = True
    mask[-1, ::stride] = True
    mask[::stride, -1] = True
    mask[-1, -1] = True
    return mask


def _window_mask(shape: tuple[int, int], centre: tuple[int, int], reach: int, step: int) -> NDArray[np.bool_]:
    """Nodes ``step`` apart within ``reach`` nodes of ``centre`` (aligned on it)."""
    mask = np.zeros(shape, dtype=bool)
    rows = np.arange(max(0, centre[0] - reach), min(shape[0], centre[0] + reach + 1))
    cols = np.arange(max(0, centre[1] - reach), min(shape[1], centre[1] + reach + 1))
    mask[np.ix_(rows[(rows - centre[0]) % step == 0], cols[(cols - centre[1]) % step == 0])] = True
    return mask


def search_formation(mission: Mission, estimate: NDArray, r: NDArray, heading: NDArray,
                     allowed: NDArray | None = None, search: str | None = None,
                     cache: dict | None = None, shared: SteadyScoreCache | None = None,
                     eps: NDArray | None = None) -> tuple[tuple[int, int], NDArray, int]:
    """``argmin`` of the metric over the candidate grid (5.5).

    ``search="grid"`` scores every candidate; ``"refine"`` scores every ``stride``-th candidate
    along each axis, then repeatedly the nodes at half the previous step within one previous
    step of the incumbent, down to a step of one node (a coarse map plus pattern search).
    ``allowed`` (bool, grid-shaped) excludes candidates (infeasible under the estimate).
    ``cache`` (a dict kept across calls) memoises steady scores, and ``shared`` (a
    :class:`SteadyScoreCache`) is consulted before a steady score is computed
    (:class:`_CandidateScores`). ``eps`` are the perturbations of a posterior-scaled score
    (:func:`score_candidates`).

    Returns
    -------
    (index, values, evaluations) : grid index of the best candidate, the grid of values (NaN
        where not evaluated, inf where unusable or excluded), and the number of scores not found in
        ``cache`` (Gramians computed or found in ``shared``).
    """
    scores = _CandidateScores(mission, estimate, r, heading, allowed, cache, shared, eps)
    shape = mission.candidates.shape
    if (search or mission.candidates.search) == "grid":
        scores.evaluate(np.ones(shape, dtype=bool))
    else:
        step = mission.candidates.stride
        scores.evaluate(_coarse_mask(shape, step))
        while step > 1:
            reach, step = step, max(1, step // 2)
            scores.evaluate(_window_mask(shape, scores.best(), reach, step))
    return scores.best(), scores.values, scores.computed


def _initial_conditions(mission: Mission, rng: np.random.Generator, grid: Grid) -> tuple[NDArray, NDArray, NDArray]:
    """Table 1 inputs: a random initial estimate (a grid node), positions and headings."""
    estimate = np.array([rng.choice(axis) for axis in grid.axes])
    box, n = mission.fleet.init_box, mission.fleet.n
    r = (rng.uniform(-box, box, n) + 1j * rng.uniform(-box, box, n))[None, :]
    heading = rng.uniform(-np.pi, np.pi, n)[None, :]
    return estimate, r, heading


def _feasible_candidates(mission: Mission, estimate: NDArray) -> NDArray | None:
    """Candidates feasible under the estimate (None: no constraint, or nothing is feasible)."""
    if not mission.candidates.feasible_only:
        return None
    c = mission.candidates
    dd, aa = np.meshgrid(c.center_distances, c.radii, indexing="ij")
    allowed = circle_feasible(mission.truth, estimate, dd, aa)
    return allowed if allowed.any() else None  # nothing feasible: fall back to all candidates


def _choose(mission: Mission, estimate: NDArray, r: NDArray, heading: NDArray, current: tuple[int, int] | None,
            cache: dict, shared: SteadyScoreCache | None, eps: NDArray | None = None
            ) -> tuple[tuple[int, int], float, NDArray, int]:
    """One optimisation (Table 1, step 4) with the hysteresis rule.

    Returns
    -------
    (index, xi, values, evaluations) : the chosen candidate, its metric, the map, Gramians computed.
    """
    best, values, n_eval = search_formation(mission, estimate, r, heading, _feasible_candidates(mission, estimate),
                                            cache=cache, shared=shared, eps=eps)
    h = mission.scoring.hysteresis
    if current is None or h == 0:
        return best, float(values[best]), values, n_eval
    cur = values[current]
    if np.isnan(cur):
        c = mission.candidates
        cur = score_candidates(mission, estimate, r, heading, c.center_distances[[current[0]]],
                               c.radii[[current[1]]], eps=eps)[0]
        n_eval += 1
    if np.isfinite(cur) and not values[best] < (1 - h) * cur:
        return current, float(cur), values, n_eval
    return best, float(values[best]), values, n_eval


def fly_formation(truth: Flow, estimate: NDArray, r: NDArray, heading: NDArray, radius: float, *, distance: float,
                  gain: float, u_max: float, nu_max: float, dt: float, nsteps: int, compiled: bool = True
                  ) -> tuple[NDArray, NDArray]:
    """Fly the fleet ``nsteps`` RK4 steps in ``truth``, steered (3.77) with the same model at ``estimate``.

    Table 1, step 2: the vehicles move in the true flow and measure it; the distance law (3.77)
    through (3.6) uses the estimated flow. A Rankine vortex runs its compiled kernel
    (:func:`~trajopt.kernels.planar_circle.fly_circle`), a flow with a compiled scalar velocity
    the any-flow kernel's flight (:func:`~trajopt.kernels.any_flow.compiled_flight`); any other
    flow (or ``compiled=False``) the batched model (:class:`~trajopt.vehicles.PlanarParticles`):
    the same equations, the kernels integrating the heading as a unit vector, the batched model as
    an angle (equal to fourth order in ``dt``).

    Returns
    -------
    (r, heading) : complex positions (n,) and headings θ (n,).
    """
    if type(truth) is RankineVortex:
        return fly_circle("rankine", truth.params, estimate, r, heading, radius, distance=distance, gain=gain,
                          u_max=u_max, nu_max=nu_max, dt=dt, nsteps=nsteps)
    r = np.asarray(r, dtype=complex).ravel()
    heading = np.asarray(heading, dtype=float).ravel()
    flight = compiled_flight(truth) if compiled else None
    if flight is not None:
        x, y, th = flight(np.asarray(truth.params, dtype=float), np.asarray(estimate, dtype=float),
                          np.ascontiguousarray(r.real), np.ascontiguousarray(r.imag), np.ascontiguousarray(heading),
                          float(radius), 1.0, MODE_DISTANCE, 0.0, 0.0, float(distance), float(gain),
                          np.ones(r.size), float(u_max), float(nu_max), float(dt), int(nsteps))
        return x + 1j * y, th
    steer = CircleFormation(radius=float(radius), distance=float(distance), gain=gain, nu_max=nu_max)
    model = PlanarParticles(truth, steer, u_max=u_max, control_flow=truth,
                            theta_control=np.asarray(estimate, dtype=float))
    state = (r.reshape(1, -1), heading.reshape(1, -1))
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        for k in range(int(nsteps)):
            state = rk4_step(model.rhs, k * dt, state, dt)
    return state[0][0], state[1][0]


class _ClosedLoop:
    """The vehicles, the filter and the measurement noise of one mission (Table 1, steps 1–3)."""

    def __init__(self, mission: Mission, seed: int, reference: bool = False) -> None:
        self.mission, self.seed = mission, seed
        self.rng = np.random.default_rng(seed)
        grid = mission.estimator.grid
        self.filter = GridFilter(grid, sparse=not reference)
        self.likelihood = mission.estimator.likelihood(mission.truth)
        self.history = GridHistory(grid)
        self.estimate, self.r, self.heading = _initial_conditions(mission, self.rng, grid)
        self.t = 0.0
        self.history.record(self.filter, self.t)

    def fly(self, center_distance: float, radius: float) -> None:
        """Steps 1–2: one measurement interval in the true flow, steered (3.77) with the estimate."""
        m = self.mission
        r, heading = fly_formation(m.truth, self.estimate, self.r[0], self.heading[0], radius,
                                   distance=center_distance, gain=m.steering.gain, u_max=m.fleet.u_max,
                                   nu_max=m.steering.nu_max, dt=m.dt, nsteps=m.steps_per_measurement)
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(heading))):
            raise FloatingPointError(f"mission seed {self.seed}: non-finite vehicle state after t = {self.t:g}")
        self.r, self.heading = r[None, :], heading[None, :]
        self.t += m.estimator.measure_every

    def assimilate(self) -> None:
        """Step 3: every vehicle measures the flow with noise (4.32); the filter's MAP estimate (2.23)."""
        m = self.mission
        n = m.fleet.n
        noise = m.estimator.noise * (self.rng.standard_normal(n) + 1j * self.rng.standard_normal(n))
        self.filter.update(self.likelihood, m.truth.velocity(self.r[0]) + noise, z=self.r[0])
        best = self.filter.map_estimate()
        self.estimate = np.array([best[p] for p in m.param_names])
        self.history.record(self.filter, self.t)

    def interval(self, center_distance: float, radius: float, count: int, store_stride: int,
                 trajectory: list, times: list) -> None:
        """``count`` times steps 1–3 (:meth:`fly`, then :meth:`assimilate`), with the per-step set-up done once.

        The same numbers as the two methods: the measurement noise of all ``count`` steps is
        drawn in one call (the generator's stream is the same), the true flow is evaluated on
        parameters split once (:meth:`~trajopt.flows.base.Flow.evaluate`), and the MAP estimate
        is read off the grid axes. Positions are appended to ``trajectory`` (and ``times``)
        every ``store_stride`` steps.
        """
        m = self.mission
        n, sigma, every = m.fleet.n, m.estimator.noise, m.estimator.measure_every
        draws = self.rng.standard_normal(2 * n * count).reshape(count, 2, n)
        noise = sigma * (draws[:, 0] + 1j * draws[:, 1])
        if isinstance(self.likelihood, RankineLikelihood):
            self._compiled_interval(center_distance, radius, noise, store_stride, trajectory, times)
            return
        truth, theta = m.truth, m.truth.params
        split = split_params(theta, self.r[0], len(theta))
        axes, filt, lik = m.estimator.grid.axes, self.filter, self.likelihood
        kw = dict(distance=center_distance, gain=m.steering.gain, u_max=m.fleet.u_max, nu_max=m.steering.nu_max,
                  dt=m.dt, nsteps=m.steps_per_measurement)
        for k in range(count):
            r, heading = fly_formation(truth, self.estimate, self.r[0], self.heading[0], radius, **kw)
            if not (np.isfinite(r).all() and np.isfinite(heading).all()):
                raise FloatingPointError(f"mission seed {self.seed}: non-finite vehicle state after t = {self.t:g}")
            self.r, self.heading = r[None, :], heading[None, :]
            self.t += every
            filt.update(lik, truth.evaluate(r, *split) + noise[k], z=r)
            self.estimate = np.array([a[i] for a, i in zip(axes, filt.map_index())])
            self.history.record(filt, self.t)
            if (k + 1) % store_stride == 0:
                trajectory.append(r.copy())
                times.append(self.t)

    def _compiled_interval(self, center_distance: float, radius: float, noise: NDArray, store_stride: int,
                           trajectory: list, times: list) -> None:
        """:meth:`interval` as one compiled loop (:func:`~trajopt.adaptive.interval.run_interval`)."""
        m = self.mission
        every = m.estimator.measure_every
        steps = run_interval(self.filter, self.likelihood, np.asarray(m.truth.params, dtype=float), self.estimate,
                             self.r[0], self.heading[0], noise, radius=radius, distance=center_distance,
                             gain=m.steering.gain, u_max=m.fleet.u_max, nu_max=m.steering.nu_max, dt=m.dt,
                             nsteps=m.steps_per_measurement)
        t, step_times = self.t, []
        for _ in range(steps.marginals.shape[0]):
            t += every
            step_times.append(t)
        self.history.extend(steps.marginals, steps.modes, step_times)
        if steps.done:
            self.r = (steps.x[-1] + 1j * steps.y[-1])[None, :]
            self.heading = steps.heading[-1][None, :]
        self.estimate = steps.estimate
        for k in range(store_stride - 1, steps.marginals.shape[0], store_stride):
            trajectory.append(steps.x[k] + 1j * steps.y[k])
            times.append(step_times[k])
        self.t = t
        if steps.status == NONFINITE_STATE:
            raise FloatingPointError(f"mission seed {self.seed}: non-finite vehicle state after t = {self.t:g}")
        if steps.status != OK:
            raise ProblemValueError("measurement", {
                NONFINITE_MEASUREMENT: "every component must be finite (NaN or inf given)",
                NAN_LIKELIHOOD: f"log-likelihood is NaN at {steps.nans} grid point(s); check predict; posterior "
                                "unchanged",
                INF_LIKELIHOOD: "log-likelihood is +inf somewhere; posterior unchanged",
                IMPOSSIBLE: "zero likelihood at every grid point (the measurement is impossible under the model); "
                            "posterior unchanged"}[steps.status])


def _scoring_estimate(mission: Mission, loop: _ClosedLoop) -> NDArray:
    """The estimate step 4 of Table 1 scores under: the MAP (2.23) or the posterior mean."""
    if mission.scoring.estimate == "mean":
        mean = loop.filter.mean()
        return np.array([mean[p] for p in mission.param_names], dtype=float)
    return loop.estimate


def run_mission(mission: Mission, seed: int, on_iteration: Callable[[int], None] | None = None, *,
                shared_scores: bool = True, reference: bool = False) -> MissionResult:
    """Run one adaptive sampling mission (Table 1).

    Parameters
    ----------
    mission : Mission
    seed : int
        Seeds the initial positions and headings, the initial estimate and the measurement noise.
    on_iteration : callable, optional
        Called with the number of finished optimisation cycles (steps 1–4) after each one, for
        progress display; it does not change the mission.
    shared_scores : bool
        Look steady scores up in, and add them to, the process's :data:`SHARED_SCORES` (scores
        other missions computed under the same estimate); False scores every candidate the
        mission needs (the mission's own iterations still share theirs). The result is the same.
    reference : bool
        Fly and assimilate one measurement at a time through the general interfaces, with the
        dense normalisation of the filter (:class:`~trajopt.estimation.GridFilter`,
        ``sparse=False``): the path the fast one (``False``) is tested against. Same result.

    Returns
    -------
    MissionResult

    Raises
    ------
    FloatingPointError
        If a vehicle state becomes non-finite.
    """
    t_start, cpu_start = time.perf_counter(), time.process_time()
    loop = _ClosedLoop(mission, seed, reference)
    truth, c = mission.truth, mission.candidates
    rec: dict[str, list] = {k: [] for k in ("chi", "xi", "maps", "fe", "ft", "pos", "head")}
    estimates = [loop.estimate.copy()]
    evaluations, current, cache = 0, None, {}
    store_stride = max(1, round(mission.store_every / mission.estimator.measure_every))
    trajectory, times = [loop.r[0].copy()], [0.0]
    sc = mission.scoring
    perturbations = []
    for _ in range(mission.iterations):
        est = _scoring_estimate(mission, loop)
        eps = (posterior_perturbation(loop.filter, sc.posterior_scale, sc.posterior_floor)
               if sc.perturbation == "posterior" else None)
        perturbations.append(eps)
        current, xi, values, n_eval = _choose(mission, est, loop.r, loop.heading, current, cache,
                                              SHARED_SCORES if shared_scores else None, eps)
        evaluations += n_eval
        d, a = float(c.center_distances[current[0]]), float(c.radii[current[1]])
        for key, value in (("chi", (d, a)), ("xi", xi), ("maps", values), ("pos", loop.r[0].copy()),
                           ("head", loop.heading[0].copy()),
                           ("fe", bool(circle_feasible(truth, est, d, a))),
                           ("ft", bool(circle_feasible(truth, truth.params, d, a)))):
            rec[key].append(value)
        if reference:
            for k in range(mission.measurements_per_iteration):
                loop.fly(d, a)
                loop.assimilate()
                if (k + 1) % store_stride == 0:
                    trajectory.append(loop.r[0].copy())
                    times.append(loop.t)
        else:
            loop.interval(d, a, mission.measurements_per_iteration, store_stride, trajectory, times)
        estimates.append(loop.estimate.copy())
        if on_iteration is not None:
            on_iteration(len(estimates) - 1)
    return MissionResult(
        seed=int(seed), chi=np.array(rec["chi"]), xi=np.array(rec["xi"]), feasible_estimated=np.array(rec["fe"]),
        feasible_true=np.array(rec["ft"]), estimates=np.array(estimates), evaluations=evaluations,
        seconds=time.perf_counter() - t_start, cpu_seconds=time.process_time() - cpu_start,
        param_names=mission.param_names, xi_maps=np.stack(rec["maps"]), positions=np.array(rec["pos"]), headings=np.array(rec["head"]),
        history=loop.history.to_dataset(), trajectory=np.array(trajectory), times=np.array(times),
        perturbations=None if sc.perturbation != "posterior" else np.array(perturbations),
    )
