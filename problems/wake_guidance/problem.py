"""Study: observability-weighted follower guidance by IPOPT through CasADi (§6.4.1, §6.5; Figs 6.3–6.5).

The follower steers the leader's relative position ``r = (y_L, z_L)`` (6.13) to a slot
``r_des`` while keeping the leader's wake observable: the horizon NLP

    min ∫_0^{T_f} κ log ξ(r) + uᵀRu dt,   ṙ = −u,   |V_y|, |V_z| <= u_max,   r(0) = r̂0, r(T_f) = r_des

(2.6)/(6.14), with ξ the unobservability index of the wake study (Fig 6.2) as a B-spline of
log ξ over a grid of leader positions. Two kinds of run:

* ``run = "plan"`` (Fig 6.3): one open-loop plan per κ of ``guidance.kappa`` from
  ``guidance.start`` to ``guidance.target``, each next to the straight path under the same cost;
* ``run = "closed_loop"`` (Figs 6.4–6.5): the true leader is simulated, the follower's grid Bayes
  filter estimates ``(y_L, z_L, Γ_L)`` from noisy ``ΔC_p`` and sign readings, and the
  receding-horizon law re-plans every ``T_e`` from the estimate.

The cost map. ξ is the Gramian of the five ``ΔC_p`` outputs: the sign output adds information
only within ``ε_z`` of ``z_L = 0`` (a finite-difference step of a step function, narrower than
any grid cell), and ``ΔC_p`` is even in ``z_L``, so on ``z_L = 0`` itself ξ is infinite. The cost
grid therefore has no node on ``z_L = 0`` (an even number of points over a symmetric range);
a node where ξ is not finite is a typed error naming ``cost.points``, never a NaN in IPOPT.

Problem files: ``rhc_kappa_sweep.toml`` (Fig 6.3), ``formation_flight_rhc.toml`` (Fig 6.4),
``refuelling_rhc.toml`` (Fig 6.5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from trajopt.errors import CANDIDATE_BUDGET, ProblemValueError, check_budget
from trajopt.estimation import Grid
from trajopt.wake.estimation import pressure_table, wake_grid
from trajopt.wake.observability import perturbation_sizes
from trajopt.wake.tracking import WakeSensingLoop

from trajopt.problems.spec import file_fields
from trajopt.problems.wake_observability.problem import WakeModel
from trajopt.checks import positive_float

if TYPE_CHECKING:  # the guidance library imports CasADi: built on construction, not on import
    from trajopt.guidance import CostMap, HorizonOptions

__all__ = ["CostMapSpec", "GuidanceSpec", "TruthSpec", "SensorSpec", "EstimatorSpec", "GuidanceValidation",
           "SolverSpec", "WakeGuidance"]

_HORIZON_FIELDS = {"intervals": "intervals", "horizon": "horizon", "u_max": "u_max", "bound": "bound",
                   "R": "control_weight", "max_iter": "max_iter", "tol": "tol"}


def _point(value: tuple[float, ...], name: str) -> np.ndarray:
    p = np.asarray(value, dtype=float)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise ProblemValueError(name, f"expected [y_L, z_L], two finite numbers in wingspans, got {list(value)}")
    return p


def _bounds(value: tuple[float, ...], name: str) -> tuple[float, float]:
    b = tuple(float(v) for v in value)
    if len(b) != 2 or not all(math.isfinite(v) for v in b) or not b[0] < b[1]:
        raise ProblemValueError(name, f"expected [lower, upper] with lower < upper, got {list(value)}")
    return b


#: most planning cycles (t_final / t_execute) of one closed loop (15 in the shipped files)
MAX_PLANS = 100_000
#: bytes per cost-grid node while the map is built: ten unit-vortex responses of six sensors, the
#: 3 × 3 Gramian and the spline's copy (8-byte floats)
_BYTES_PER_COST_NODE = 8 * (10 * 6 + 9 + 2)

@dataclass(frozen=True)
class CostMapSpec:
    """The running cost: log ξ of the ``ΔC_p`` Gramian (2.15) on ``points`` × ``points`` leader
    positions over ``±half_width`` wingspans, at the nominal ``gamma_l`` with perturbations
    ``eps``, fitted by a cubic B-spline."""

    gamma_l: float = 0.05  # [wingspans × cruise speed] nominal wake circulation Γ_L of the cost map's Gramian
    eps: tuple[float, ...] = (1e-3, 1e-3, 5e-5)  # [wingspans, wingspans, wingspans × cruise speed] perturbations (ε_y, ε_z, ε_Γ) of the Gramian (2.15)
    noise_std: float = 1.0  # [-] weight (noise standard deviation) of the ΔC_p outputs in the Gramian
    half_width: float = 2.0  # [wingspans] the cost grid spans ±half_width in y_L and z_L
    points: int = 200  # [count] cost-grid nodes per axis (even: no node on z_L = 0, where ξ is infinite)

    def __post_init__(self) -> None:
        perturbation_sizes(self.gamma_l, self.eps)  # names gamma_l or eps
        positive_float(self.noise_std, "noise_std")
        positive_float(self.half_width, "half_width")
        if self.points < 4:
            raise ProblemValueError("points", f"a cubic B-spline needs >= 4 points per axis, got {self.points}")
        check_budget("points", self.points**2, item_bytes=_BYTES_PER_COST_NODE, limit=CANDIDATE_BUDGET,
                     what="cost-grid nodes (points²)")

    @property
    def axis(self) -> np.ndarray:
        """The grid of either coordinate, wingspans."""
        return np.linspace(-self.half_width, self.half_width, self.points)


@dataclass(frozen=True)
class GuidanceSpec:
    """The horizon NLP (2.6)/(6.14) and the receding loop.

    ``start`` and ``target`` are ``r0`` and ``r_des`` (wingspans); ``kappa`` the weights of
    log ξ (one plan each, or the one weight of a closed loop); ``horizon`` T_f (s) over
    ``intervals`` N multiple-shooting intervals; ``u_max`` (wingspans/s) bounds each component
    (``bound = "box"``) or also the norm (``"norm"``); ``control_weight`` the diagonal of R;
    ``t_execute`` T_e and ``t_final`` T of the closed loop (s); ``max_iter``, ``tol`` IPOPT's.
    """

    start: tuple[float, ...] = (-0.8, 1.4)  # [wingspans] initial relative leader position r0 = (y_L, z_L)
    target: tuple[float, ...] = (math.pi / 4, 0.0)  # [wingspans] slot r_des = (y_L, z_L) the follower steers to
    kappa: tuple[float, ...] = (2.0,)  # [-] weights κ of log ξ in the running cost (one plan each; one for a closed loop)
    horizon: float = 5.0  # [s] horizon T_f of the NLP (2.6)/(6.14)
    intervals: int = 50  # [count] multiple-shooting intervals N over the horizon
    u_max: float = 0.7  # [wingspans/s] bound on each velocity command component |V_y|, |V_z|
    bound: Literal["box", "norm"] = "box"  # [-] bound each component (box), or also the norm of the command (norm)
    control_weight: tuple[float, ...] = (1.0, 1.0)  # [(wingspans/s)⁻²] diagonal of the control weight R of uᵀRu
    t_execute: float = 1.0  # [s] planning cycle T_e: the closed loop re-plans every t_execute
    t_final: float = 15.0  # [s] duration T of the closed loop
    max_iter: int = 200  # [count] IPOPT iteration limit
    tol: float = 1e-8  # [-] IPOPT convergence tolerance
    _options: Any = field(init=False, repr=False, compare=False)  # HorizonOptions

    def __post_init__(self) -> None:
        from trajopt.guidance import HorizonOptions

        _point(self.start, "start")
        _point(self.target, "target")
        if not self.kappa:
            raise ProblemValueError("kappa", "give at least one weight")
        for k in self.kappa:
            positive_float(k, "kappa", allow_zero=True)
        positive_float(self.t_execute, "t_execute")
        positive_float(self.t_final, "t_final")
        if not self.t_final / self.t_execute <= MAX_PLANS:
            raise ProblemValueError("t_final", f"t_final / t_execute = {self.t_final / self.t_execute:.3g} planning cycles; "
                                               f"the budget is {MAX_PLANS:,}")
        weight = np.asarray(self.control_weight, dtype=float)
        if weight.shape != (2,) or not np.all(np.isfinite(weight)) or np.any(weight <= 0):
            raise ProblemValueError("control_weight",
                                    f"expected the two diagonal entries of R, > 0, got {list(self.control_weight)}")
        with file_fields(_HORIZON_FIELDS):
            options = HorizonOptions(intervals=self.intervals, horizon=self.horizon, u_max=self.u_max, bound=self.bound,
                                     R=((weight[0], 0.0), (0.0, weight[1])), kappa=self.kappa[0],
                                     max_iter=self.max_iter, tol=self.tol)
        if self.t_execute > self.horizon:
            raise ProblemValueError("horizon", f"T_f = {self.horizon:g} s is shorter than the planning cycle "
                                    f"t_execute = {self.t_execute:g} s")
        object.__setattr__(self, "_options", options)

    def options(self) -> HorizonOptions:
        """The built :class:`~trajopt.guidance.HorizonOptions`."""
        return self._options


@dataclass(frozen=True)
class TruthSpec:
    """The simulated leader of a closed loop: its wake circulation and the noise seed."""

    gamma_l: float = 0.05  # [wingspans × cruise speed] true wake circulation Γ_L of the simulated leader
    seed: int = 0  # [-] seed of the simulated sensor noise

    def __post_init__(self) -> None:
        positive_float(self.gamma_l, "gamma_l")


@dataclass(frozen=True)
class SensorSpec:
    """Noise of the readings: ``ΔC_p`` (standard deviation, dimensionless) and the sign of ``z_L``."""

    pressure_noise_std: float = 1e-5  # [-] standard deviation of the ΔC_p readings
    sign_noise_std: float = 0.1  # [-] standard deviation of the sign-of-z_L reading (6.8)

    def __post_init__(self) -> None:
        positive_float(self.pressure_noise_std, "pressure_noise_std")
        positive_float(self.sign_noise_std, "sign_noise_std", allow_zero=True)


@dataclass(frozen=True)
class EstimatorSpec:
    """The grid Bayes filter over ``(y_L, z_L, Γ_L)`` (§6.3) with a uniform prior within the bounds.

    ``rate`` (Hz) of the readings and updates; ``counts`` nodes per axis; ``process_noise_std``
    the motion model's standard deviation per axis over one update; ``sign_sigma`` σ_ζ of
    (6.12); ``boundary`` the grid-edge rule of the motion update.
    """

    rate: float = 5.0  # [Hz] rate of the readings and filter updates
    y_bounds: tuple[float, ...] = (-2.0, 2.0)  # [wingspans] [lower, upper] of the filter grid in y_L (uniform prior)
    z_bounds: tuple[float, ...] = (-2.0, 2.0)  # [wingspans] [lower, upper] of the filter grid in z_L (uniform prior)
    gamma_bounds: tuple[float, ...] = (0.01, 0.1)  # [wingspans × cruise speed] [lower, upper] of the filter grid in Γ_L (uniform prior)
    counts: tuple[int, ...] = (100, 100, 19)  # [count] filter grid nodes along y_L, z_L, Γ_L
    process_noise_std: tuple[float, ...] = (0.05, 0.05, 0.001)  # [wingspans, wingspans, wingspans × cruise speed] motion-model standard deviation per axis over one update
    sign_sigma: float = 0.1  # [-] σ_ζ of the sign likelihood (6.12)
    boundary: Literal["drop", "clamp"] = "clamp"  # [-] grid-edge rule of the motion update: drop the mass that leaves, or clamp it to the edge
    _grid: Grid = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        positive_float(self.rate, "rate")
        positive_float(self.sign_sigma, "sign_sigma")
        y, z = _bounds(self.y_bounds, "y_bounds"), _bounds(self.z_bounds, "z_bounds")
        g = _bounds(self.gamma_bounds, "gamma_bounds")
        if len(self.counts) != 3 or any(c < 2 for c in self.counts):
            raise ProblemValueError("counts",
                                    f"expected three node counts >= 2 (y_L, z_L, Gamma_L), got {list(self.counts)}")
        noise = np.asarray(self.process_noise_std, dtype=float)
        if noise.shape != (3,) or not np.all(np.isfinite(noise)) or np.any(noise < 0):
            raise ProblemValueError("process_noise_std",
                                    f"expected three standard deviations >= 0, got {list(self.process_noise_std)}")
        object.__setattr__(self, "_grid", wake_grid(y, z, g, tuple(int(c) for c in self.counts)))

    def grid(self) -> Grid:
        """The filter's grid (:func:`trajopt.wake.estimation.wake_grid`)."""
        return self._grid

    @property
    def noise(self) -> dict[str, float]:
        """Process noise by grid-axis name."""
        return dict(zip(("y_L", "z_L", "Gamma_L"), (float(v) for v in self.process_noise_std)))


@dataclass(frozen=True)
class GuidanceValidation:
    """What the verdict holds a run to (``validate.py`` says why each tolerance is what it is)."""

    slot_tolerance: float = 0.1  # [wingspans] the final position must be within this of the target
    estimate_cells: float = 2.0  # [cells] the final estimate must be within this many grid cells of the truth in y_L and z_L
    max_fallback_fraction: float = 0.1  # [-] largest allowed fraction of failed planning solves
    reach_tolerance: float = 1e-6  # [wingspans] a re-flown plan must end within this of the target
    objective_rtol: float = 0.01  # [-] relative tolerance of the reported objective against an exact quadrature
    quadrature_points: int = 4  # [count] Gauss–Legendre nodes per interval of the exact quadrature
    convergence_cells: float = 1.0  # [cells] the filter counts as converged when within this many cells of the truth

    def __post_init__(self) -> None:
        for name in ("slot_tolerance", "estimate_cells", "reach_tolerance", "objective_rtol", "convergence_cells"):
            positive_float(getattr(self, name), name)
        if not 0 <= self.max_fallback_fraction <= 1:
            raise ProblemValueError("max_fallback_fraction", f"must be in [0, 1], got {self.max_fallback_fraction}")
        if self.quadrature_points < 1:
            raise ProblemValueError("quadrature_points", f"must be >= 1, got {self.quadrature_points}")


@dataclass(frozen=True)
class SolverSpec:
    """Default solver and its settings (``trajopt run`` uses them): ``warm_start`` starts each
    closed-loop cycle from the retimed previous plan and its multipliers."""

    method: Literal["ipopt"] = "ipopt"  # [-] solver of trajopt run: IPOPT through CasADi
    warm_start: bool = True  # [-] start each closed-loop cycle from the retimed previous plan and its multipliers


def _check_positions(line, gamma_l: float, eps: tuple[float, ...], points: dict[str, np.ndarray]) -> None:
    """Raise naming the field when a point puts a (perturbed) wake vortex on a collocation point."""
    from trajopt.wake.observability import local_gramians

    for name, p in points.items():
        try:
            local_gramians(line, np.append(p, gamma_l), eps, sign_sensor=False)
        except ProblemValueError as exc:
            if exc.field != "leader_position":
                raise
            raise ProblemValueError(name, f"{list(map(float, p))}: " + str(exc).split(": ", 1)[1]) from None


@dataclass(frozen=True)
class WakeGuidance:
    """Observability-weighted follower guidance (Figs 6.3–6.5), frozen and self-validating.

    The :class:`trajopt.solvers.protocols.GuidanceProblem` of ``method="ipopt"``. The library objects —
    the cost map, the horizon options, the filter grid — are built on construction, so every bad
    value is reported under the field of the file that holds it.
    """

    study: Literal["wake_guidance"] = "wake_guidance"  # [-] study key of the problem file
    run: Literal["plan", "closed_loop"] = "closed_loop"  # [-] one open-loop plan per κ (Fig 6.3) or the receding-horizon closed loop (Figs 6.4–6.5)
    model: WakeModel = field(default_factory=WakeModel)
    cost: CostMapSpec = field(default_factory=CostMapSpec)  # [-] the running cost map: log ξ of the ΔC_p Gramian (2.15) on a grid of leader positions, as a cubic B-spline
    guidance: GuidanceSpec = field(default_factory=GuidanceSpec)
    truth: TruthSpec = field(default_factory=TruthSpec)
    sensors: SensorSpec = field(default_factory=SensorSpec)
    estimator: EstimatorSpec = field(default_factory=EstimatorSpec)
    validation: GuidanceValidation = field(default_factory=GuidanceValidation)
    solver: SolverSpec = field(default_factory=SolverSpec)  # [-] default solver of trajopt run and its settings
    title: str = ""  # [-] free-text title of the problem file, shown in the report
    _cost: Any = field(init=False, repr=False, compare=False)  # CostMap

    def __post_init__(self) -> None:
        from trajopt.guidance import minimum_horizon

        g = self.guidance
        start, target = _point(g.start, "guidance.start"), _point(g.target, "guidance.target")
        line = self.model.line()
        _check_positions(line, self.cost.gamma_l, self.cost.eps, {"guidance.start": start, "guidance.target": target})
        cost = self._build_cost_map()
        for name, p in (("guidance.start", start), ("guidance.target", target)):
            if not cost.contains(p):
                raise ProblemValueError(name, f"{p.tolist()} lies outside the cost map (cost.half_width = "
                                        f"{self.cost.half_width:g})")
        need = minimum_horizon(start, target, g.u_max, g.bound)
        if need > g.horizon * (1.0 + 1e-9):
            raise ProblemValueError("guidance.target", f"unreachable from guidance.start under the bounds: it needs "
                                    f"T_f >= {need:.6g} s at u_max = {g.u_max:g} ({g.bound}), guidance.horizon is "
                                    f"{g.horizon:g} s")
        if self.run == "closed_loop":
            self._check_closed_loop(start)
        object.__setattr__(self, "_cost", cost)

    def _build_cost_map(self) -> CostMap:
        """log ξ of the ΔC_p Gramian on the cost grid (module notes); a typed error if not finite."""
        from trajopt.guidance import CostMap
        from trajopt.wake.observability import observability_map

        c = self.cost
        axis = c.axis
        try:
            ds = observability_map(self.model.line(), y_l=axis, z_l=axis, gamma_l=c.gamma_l, eps=c.eps,
                                   noise_std=c.noise_std, sign_sensor=False)
        except ProblemValueError as exc:
            if exc.field != "leader_position":
                raise
            raise ProblemValueError("cost.points", str(exc).split(": ", 1)[1]) from None
        xi = np.asarray(ds.unobservability_index.values, dtype=float)
        bad = ~(np.isfinite(xi) & (xi > 0))
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise ProblemValueError("cost.points", f"xi is not finite at {int(bad.sum())} node(s), first (y_L, z_L) = "
                                    f"({axis[i]:.6g}, {axis[j]:.6g}): the Delta C_p Gramian is singular on z_L = 0; "
                                    "use an even number of points so that no node lies on it")
        return CostMap(axis, axis, np.log(xi), name="log_xi")

    def _check_closed_loop(self, start: np.ndarray) -> None:
        g, e = self.guidance, self.estimator
        if len(g.kappa) != 1:
            raise ProblemValueError("guidance.kappa", f"a closed loop flies one weight, got {len(g.kappa)}")
        lo_g, hi_g = e.gamma_bounds
        if not lo_g <= self.truth.gamma_l <= hi_g:
            raise ProblemValueError("truth.gamma_l", f"{self.truth.gamma_l:g} lies outside "
                                    f"estimator.gamma_bounds {list(e.gamma_bounds)}")
        bounds = (("estimator.y_bounds", e.y_bounds, start[0]), ("estimator.z_bounds", e.z_bounds, start[1]))
        for name, (lo, hi), v in bounds:
            if not lo <= v <= hi:
                raise ProblemValueError(name, f"the start {start.tolist()} lies outside the filter's bounds {[lo, hi]}")
        (y0, y1), (z0, z1) = self.cost.axis[[0, -1]], self.cost.axis[[0, -1]]
        if e.y_bounds[0] < y0 or e.y_bounds[1] > y1 or e.z_bounds[0] < z0 or e.z_bounds[1] > z1:
            raise ProblemValueError("estimator.y_bounds", "the filter's position bounds must lie within the cost map "
                                    f"(+-{self.cost.half_width:g}): estimates off the map cannot be planned from")
        try:
            pressure_table(self.model.line(), e.grid())
        except ProblemValueError as exc:
            if exc.field != "leader_position":
                raise
            raise ProblemValueError("estimator.counts", "a filter node " + str(exc).split(": ", 1)[1]) from None
        if g.t_final < g.t_execute:
            raise ProblemValueError("guidance.t_final", f"{g.t_final:g} s is shorter than one planning cycle "
                                    f"(guidance.t_execute = {g.t_execute:g} s)")

    # --- the GuidanceProblem protocol ---------------------------------------------------------
    @property
    def run_kind(self) -> str:
        return self.run

    @property
    def t_final(self) -> float:
        return float(self.guidance.t_final)

    @property
    def t_execute(self) -> float:
        return float(self.guidance.t_execute)

    def cost_map(self) -> CostMap:
        """The cost map (its B-spline is fitted on first use and kept)."""
        return self._cost

    def horizon_options(self) -> HorizonOptions:
        return self.guidance.options()

    def endpoints(self) -> tuple[np.ndarray, np.ndarray]:
        """``(r0, r_des)`` of the file, wingspans."""
        return np.asarray(self.guidance.start, dtype=float), np.asarray(self.guidance.target, dtype=float)

    def kappas(self) -> tuple[float, ...]:
        return tuple(float(k) for k in self.guidance.kappa)

    def exact_cost(self, points: np.ndarray) -> np.ndarray:
        """log ξ by the per-point Gramian of the same model and settings as the map, shape (M,)."""
        from trajopt.wake.observability import MAP_RTOL, gramian_metrics, local_gramians

        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        c = self.cost
        omega = np.column_stack([pts, np.full(len(pts), c.gamma_l)])
        w = local_gramians(self.model.line(), omega, c.eps, noise_std=c.noise_std, sign_sensor=False)
        xi = gramian_metrics(w, MAP_RTOL)["unobservability_index"]
        with np.errstate(divide="ignore"):
            return np.log(xi)

    def closed_loop(self) -> WakeSensingLoop:
        """A fresh sensing loop: the true leader at ``guidance.start`` with ``truth.gamma_l``, the
        sensors' noise, and the grid filter with a uniform prior after its first readings."""
        e, s = self.estimator, self.sensors
        truth = np.append(np.asarray(self.guidance.start, dtype=float), self.truth.gamma_l)
        return WakeSensingLoop(self.model.line(), truth, e.grid(), pressure_noise_std=s.pressure_noise_std,
                               sign_noise_std=s.sign_noise_std, sign_sigma=e.sign_sigma, process_noise_std=e.noise,
                               rate=e.rate, velocity_scale=self.model.velocity_scale, seed=self.truth.seed,
                               boundary=e.boundary)

    def describe(self) -> dict:
        """Settings a report states next to the results."""
        g = self.guidance
        return {"run": self.run, "start": list(g.start), "target": list(g.target), "kappa": list(g.kappa),
                "horizon": g.horizon, "intervals": g.intervals, "u_max": g.u_max, "t_execute": g.t_execute,
                "t_final": g.t_final, "cost_map_gamma_l": self.cost.gamma_l}
