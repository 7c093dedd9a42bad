"""Study: observability-based sensor placement on a streamlined body (Chapter 7, §7.3, §7.5).

Where should ``N_f`` flow sensors and ``N_p`` pressure sensors go on a Joukowski foil (7.1) so
that the uniform flow ``Ω = (U, α)`` (7.2) is most observable? Candidates are polar angles
about the origin of (7.1) — a discretised arc or the mounting slots of a prototype. Each
candidate flow sensor contributes a Gramian ``F_i`` and each candidate pressure pair a
Gramian ``D_ij`` (exact (2.17), noise-weighted (2.19)), computed once; a configuration's
Gramian is their sum (7.18), scored by a metric of §2.3.2 at one operating point or robustly
over an envelope of them (worst case or sum).

The decision is a subset: the problem satisfies :class:`trajopt.solvers.protocols.SubsetProblem`, so
``grid`` (exhaustive enumeration), ``convex`` (relaxation + rounding + certificate),
``greedy`` (greedy + swaps) and ``milp`` (exact, cutting planes) apply.

Every dataclass here is frozen and checks its fields on construction; an error names the field
as a problem file spells it (``flow_sensors.sigma``, ``validation.rheotaxis_gain``, ...).

Problem files: ``single_sensor_metrics.toml`` (Figs 7.3–7.4), ``sensor_config_montecarlo.toml``
(Figs 7.5–7.6), ``prototype_slots.toml`` (slot selection on the §7.5.1 prototype, Figs 7.7–7.9).
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from trajopt.problems.spec import GridSpec, decision_values
from trajopt.errors import CANDIDATE_BUDGET, ProblemTypeError, ProblemValueError, check_budget
from trajopt.flows.foil import FoilUniformFlow, JoukowskiFoil
from trajopt.observability.gramian import METRICS, metric, metric_sense
from trajopt.lateral_line.sensors import PROTOTYPE_FLOW_DEG, PROTOTYPE_PRESSURE_DEG
from trajopt.checks import positive_float
from trajopt.checks import finite_float
from trajopt.checks import count
from trajopt.lateral_line import (
    AGGREGATES,
    MEASUREMENTS,
    DesignGramians,
    LateralLine,
    SensorGroup,
    empirical_flow_sensor_information,
    flow_sensor_information,
    pressure_pair_information,
    uniform_flow_table,
)

__all__ = ["FoilSpec", "Candidates", "FlowSensors", "PressureSensors", "OperatingPoint", "Envelope",
           "Objective", "ValidationSpec", "SolverSpec", "SensorPlacement", "PROTOTYPE_FLOW_SLOTS_DEG",
           "PROTOTYPE_PRESSURE_SLOTS_DEG", "PROTOTYPE_FLOW_DEG", "PROTOTYPE_PRESSURE_DEG", "ALPHA_RANGE_DEG"]

#: The text gives ten IPMC clamping slots per side but only the four used angles; the other six
#: per side are a choice: midpoints of the gaps between used slots (118.2°, 145.9°), two
#: toward the tail at ~20° steps (45°, 65°) and two toward the nose (168°, 175°).
PROTOTYPE_FLOW_SLOTS_DEG = tuple(s * a for a in (45.0, 65.0, 84.9, 105.6, 118.2, 130.7, 145.9, 161.0, 168.0, 175.0)
                                 for s in (1, -1))
#: Nine pressure slots: the nose and four symmetric pairs; the used pairs at ±170.7°, ±156.3°
#: are 1.96 cm apart along the surface, and the two unused pairs continue that spacing
#: (5.11 cm and 7.08 cm of arc from the nose: ±141.9°, ±122.3°) — a choice.
PROTOTYPE_PRESSURE_SLOTS_DEG = (180.0, 170.7, -170.7, 156.3, -156.3, 141.9, -141.9, 122.3, -122.3)
#: Angles of attack the attached potential flow (7.2) is used for, degrees.
ALPHA_RANGE_DEG = (-15.0, 15.0)

_CUSP_CLEARANCE_DEG = 1.0
_FLOW_PARAMETERS = ("log_speed", "raw")
_GRAMIANS = ("analytic", "empirical")
_METHODS = ("grid", "convex", "greedy", "milp")


# ---------------------------------------------------------------------- field checks
@contextmanager
def _named(path: str) -> Iterator[None]:
    """Re-raise a library's value error under the problem file's field name ``path``."""
    try:
        yield
    except ProblemValueError as exc:
        raise ProblemValueError(path, str(exc).split(": ", 1)[-1]) from None


def _choice(path: str, value: object, accepted: tuple[str, ...]) -> str:
    if value not in accepted:
        raise ProblemValueError(path, f"must be one of {', '.join(map(repr, accepted))}, got {value!r}")
    return str(value)


def _flag(path: str, value: object) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ProblemTypeError(path, f"expected true or false, got {value!r}")
    return bool(value)


def _within(path: str, values: np.ndarray, low: float, high: float, unit: str) -> None:
    if np.any(values < low - 1e-9) or np.any(values > high + 1e-9):
        raise ProblemValueError(path, f"must lie in [{low:g}, {high:g}] {unit}, got [{values.min():g}, {values.max():g}]")


def _kind(path: str, value: object, cls: type) -> None:
    if not isinstance(value, cls):
        raise ProblemTypeError(path, f"expected a {cls.__name__}, got {type(value).__name__}")


# ---------------------------------------------------------------------- the problem's parts
#: most steps of the validation's rheotaxis loop (100 in the shipped file; each step updates the grid filter)
MAX_RHEOTAXIS_STEPS = 1_000_000

@dataclass(frozen=True)
class FoilSpec:
    """Joukowski foil (7.1): disk radius ``R`` and offset ``xi0``, cm (``−R < xi0 < 0``)."""

    R: float = 4.35  # [cm] disk radius R of the Joukowski map (7.1)
    xi0: float = -1.5  # [cm] offset ξ0 of the disk centre, −R < xi0 < 0 (symmetric foil)

    def __post_init__(self) -> None:
        r = positive_float(self.R, "foil.R", unit="cm")
        x = finite_float(self.xi0, "foil.xi0")
        if not -r < x < 0:
            raise ProblemValueError("foil.xi0", f"must be in (−R, 0) = ({-r:g}, 0) cm for a symmetric foil, got {x}")
        with _named("foil"):
            self.build()

    def build(self) -> JoukowskiFoil:
        return JoukowskiFoil(R=self.R, xi0=self.xi0)


@dataclass(frozen=True)
class Candidates:
    """Candidate mount points: a discretised arc of polar angles or a list of slots (degrees).

    Give exactly one of ``arc`` (``{start, stop, num}``, e.g. the [π/6, 11π/6] arc of §7.3.1 as
    ``{start = 30, stop = 330, num = 601}``) and ``slots_deg``. No candidate may sit within 1°
    of the trailing-edge cusp (0°), and no two may coincide modulo 360°.
    """

    arc: GridSpec | None = None  # [deg] candidate polar angles as an evenly spaced arc {start, stop, num} (or use slots_deg)
    slots_deg: tuple[float, ...] = ()  # [deg] candidate polar angles as a list of mounting slots (or use arc)

    def __post_init__(self) -> None:
        if self.arc is not None:
            _kind("arc", self.arc, GridSpec)
        if (self.arc is None) == (len(self.slots_deg) == 0):
            raise ProblemValueError("slots_deg", "give exactly one of candidates.arc = {start, stop, num} and "
                                                 "candidates.slots_deg = [...]")
        name = "arc" if self.arc is not None else "slots_deg"
        for v in self.slots_deg:
            finite_float(v, "slots_deg")
        a = self.angles()
        near = np.abs(np.angle(np.exp(1j * np.deg2rad(a)), deg=True)) < _CUSP_CLEARANCE_DEG
        if near.any():
            raise ProblemValueError(name, f"candidates within {_CUSP_CLEARANCE_DEG}° of the trailing-edge cusp "
                                          f"(0°) are not allowed, got {a[near].tolist()}")
        wrapped = np.round(np.mod(a, 360.0), 9)
        if np.unique(wrapped).size != a.size:
            raise ProblemValueError(name, "candidate polar angles must be distinct (modulo 360°)")

    def angles(self) -> np.ndarray:
        """Candidate polar angles, degrees, shape (S,)."""
        return self.arc.values() if self.arc is not None else np.asarray(self.slots_deg, dtype=float)


@dataclass(frozen=True)
class FlowSensors:
    """Flow sensors protruding ``length`` cm along the surface normal (§7.2).

    ``measurement``: ``total`` (the flow, §7.3 and (7.22)), ``speed_sq``, ``normal_sq``
    ((7.12)) or ``tangential_sq`` (§7.5.2); ``sigma`` is the noise standard deviation in the
    measurement's units (m/s for ``total``, (m/s)² for the squared kinds), ``sigma_v`` that of
    the cross-stream component of ``total`` (default ``sigma``).
    """

    n: int = 9  # [count] number N_f of flow sensors to place
    measurement: Literal["total", "speed_sq", "normal_sq", "tangential_sq"] = "total"  # [-] what each flow sensor measures: the flow (total) or its squared speed, normal or tangential component
    length: float = 1.0  # [cm] how far the sensor protrudes along the surface normal
    sigma: float = 0.05  # [m/s or (m/s)²] noise standard deviation of a measurement (m/s for total, (m/s)² for the squared kinds)
    sigma_v: float | None = None  # [m/s] noise standard deviation of the cross-stream component of total (unset: sigma)
    candidates: Candidates = field(default_factory=lambda: Candidates(arc=GridSpec(30.0, 330.0, 601)))

    def __post_init__(self) -> None:
        _kind("flow_sensors.candidates", self.candidates, Candidates)
        n = count(self.n, "flow_sensors.n", minimum=0)
        size = self.candidates.angles().size
        if n > size:
            raise ProblemValueError("flow_sensors.n", f"must be <= the {size} candidates, got {n}")
        _choice("flow_sensors.measurement", self.measurement, MEASUREMENTS)
        if finite_float(self.length, "flow_sensors.length") < 0:
            raise ProblemValueError("flow_sensors.length", f"must be >= 0 cm, got {self.length}")
        positive_float(self.sigma, "flow_sensors.sigma")
        if self.sigma_v is not None:
            positive_float(self.sigma_v, "flow_sensors.sigma_v")

    @property
    def noise(self) -> float | tuple[float, float]:
        """The noise of one sensor's measurement: ``(σ_u, σ_v)`` for ``total``, else ``σ``."""
        if self.measurement == "total":
            return (self.sigma, self.sigma if self.sigma_v is None else self.sigma_v)
        return self.sigma


@dataclass(frozen=True)
class PressureSensors:
    """Flush pressure sensors (7.13); every pair's difference is measured (7.14).

    ``sigma`` is the noise standard deviation of each difference, kPa; ``rho`` the water
    density, kg/m³.
    """

    n: int = 0  # [count] number N_p of flush pressure sensors to place (0 or >= 2)
    sigma: float = 0.2  # [kPa] noise standard deviation of each pressure difference (7.14)
    rho: float = 1000.0  # [kg/m³] water density
    candidates: Candidates = field(default_factory=lambda: Candidates(slots_deg=PROTOTYPE_PRESSURE_SLOTS_DEG))

    def __post_init__(self) -> None:
        _kind("pressure_sensors.candidates", self.candidates, Candidates)
        n = count(self.n, "pressure_sensors.n", minimum=0)
        if n == 1:
            raise ProblemValueError("pressure_sensors.n", "must be 0 or >= 2 (a difference needs a pair), got 1")
        size = self.candidates.angles().size
        if n > size:
            raise ProblemValueError("pressure_sensors.n", f"must be <= the {size} candidates, got {n}")
        positive_float(self.sigma, "pressure_sensors.sigma", unit="kPa")
        positive_float(self.rho, "pressure_sensors.rho", unit="kg/m³")


@dataclass(frozen=True)
class OperatingPoint:
    """The nominal flow: speed ``U`` (m/s) and angle of attack ``alpha_deg`` (degrees)."""

    U: float = 0.3  # [m/s] nominal free-stream speed U
    alpha_deg: float = 10.0  # [deg] nominal angle of attack α

    def __post_init__(self) -> None:
        positive_float(self.U, "operating_point.U", unit="m/s")
        a = finite_float(self.alpha_deg, "operating_point.alpha_deg")
        if not ALPHA_RANGE_DEG[0] <= a <= ALPHA_RANGE_DEG[1]:
            raise ProblemValueError("operating_point.alpha_deg", f"must be in [-15, 15] degrees (the potential-flow "
                                                                 f"range), got {a}")


@dataclass(frozen=True)
class Envelope:
    """The flow envelope of a robust design: a grid of ``U`` (m/s) and ``alpha_deg`` (degrees)."""

    U: float | GridSpec = field(default_factory=lambda: GridSpec(0.01, 0.6, 3))  # [m/s] free-stream speeds of the robust design's envelope
    alpha_deg: float | GridSpec = field(default_factory=lambda: GridSpec(-15.0, 15.0, 7))  # [deg] angles of attack of the robust design's envelope

    def __post_init__(self) -> None:
        for name in ("U", "alpha_deg"):
            v = getattr(self, name)
            if not isinstance(v, GridSpec):
                finite_float(v, f"envelope.{name}")
        if np.any(decision_values(self.U) <= 0):
            raise ProblemValueError("envelope.U", "every speed must be > 0 m/s")
        _within("envelope.alpha_deg", decision_values(self.alpha_deg), *ALPHA_RANGE_DEG, "degrees")

    def points(self) -> np.ndarray:
        """``(U, α)`` of every envelope point (m/s, rad), shape (K, 2)."""
        u, a = np.meshgrid(decision_values(self.U), np.deg2rad(decision_values(self.alpha_deg)), indexing="ij")
        return np.stack([u.ravel(), a.ravel()], axis=-1)


@dataclass(frozen=True)
class Objective:
    """What is optimised.

    ``metric`` — a Gramian metric (``log_det``, ``sigma_min``, ``unobservability_index``,
    ``trace``, ``trace_inverse``, ``condition_number``, ``diag_0`` (speed), ``diag_1`` (angle));
    ``robust`` — ``nominal`` (the operating point), ``worst`` or ``sum`` over the envelope;
    ``parameterisation`` — ``log_speed`` (Gramian in (ln U, α): relative speed perturbations,
    every element ∝ U²) or ``raw`` ((U, α)); ``gramian`` — ``analytic`` (exact (2.17)) or
    ``empirical`` ((2.15) with perturbations ``eps`` in the chosen parameterisation);
    ``rtol`` — the rank tolerance of the metrics.
    """

    metric: str = "log_det"  # [-] Gramian metric optimised (log_det, sigma_min, unobservability_index, trace, ..., diag_0, diag_1)
    robust: Literal["nominal", "worst", "sum"] = "nominal"  # [-] score at the operating point, or the worst case or sum over the envelope
    parameterisation: Literal["log_speed", "raw"] = "log_speed"  # [-] Gramian in (ln U, α) (relative speed perturbations) or in (U, α)
    gramian: Literal["analytic", "empirical"] = "analytic"  # [-] exact Gramian (2.17) or empirical Gramian (2.15)
    eps: tuple[float, ...] = (1e-4, 1e-4)  # [— or m/s; rad] perturbations of (ln U or U, α) of the empirical Gramian
    rtol: float = 1e-10  # [-] relative rank tolerance of the metrics

    def __post_init__(self) -> None:
        if not isinstance(self.metric, str):
            raise ProblemTypeError("objective.metric", f"expected a string, got {self.metric!r}")
        with _named("objective.metric"):
            metric(np.eye(2), self.metric)
        _choice("objective.robust", self.robust, AGGREGATES)
        _choice("objective.parameterisation", self.parameterisation, _FLOW_PARAMETERS)
        _choice("objective.gramian", self.gramian, _GRAMIANS)
        if len(self.eps) != 2:
            raise ProblemValueError("objective.eps", f"must be two perturbations > 0 (ln U, α rad), got {self.eps}")
        for e in self.eps:
            positive_float(e, "objective.eps")
        if not 0 < finite_float(self.rtol, "objective.rtol") < 1:
            raise ProblemValueError("objective.rtol", f"must be in (0, 1), got {self.rtol}")


#: Sensors per random configuration assumed by the size budget of ``validation.n_random``.
_MAX_CONFIG_SENSORS = 32
#: Bounds on the closed-loop comparison (runs are stepped together; memory grows with both).
_MAX_CLOSED_LOOP_S = 600.0
_MAX_CLOSED_LOOP_SEEDS = 100


@dataclass(frozen=True)
class ValidationSpec:
    """How a design is re-evaluated (``problems/sensor/validate.py``).

    The one-shot grid-Bayes posterior (uniform prior) of the chosen sensors at the operating
    point on the ``(U, alpha_deg)`` grid below (the truth must be a grid node); with
    ``n_random > 0`` the KL divergence (7.23) of seeded random configurations of the flow
    sensors (angles drawn without repetition from a ``random_lattice_deg`` lattice over the
    candidate arc) and of the heuristic placement of §7.3.2 (Figs 7.5–7.6); ``modalities``
    adds the flow / pressure / fused likelihoods and their symmetrised KL (7.27) over the
    ``kl_map_*`` grid (Figs 7.7–7.8); ``rheotaxis`` runs the closed loop (7.28) with the grid
    filter (Fig 7.9): ``rheotaxis_steps`` steps of ``rheotaxis_dt`` s, gain ``K_α`` (1/s) with
    ``K_α dt < 2`` (the stability limit of the first-order discretisation), from
    ``rheotaxis_alpha0_deg`` toward ``rheotaxis_alpha_des_deg``, measurement noise
    ``rheotaxis_sigma_flow`` (flow-measurement units) and ``rheotaxis_sigma_pressure`` (kPa),
    and process-noise variance rates ``Σ_p`` ((m/s)²/s, rad²/s; the per-step variance is
    ``Σ_p dt``). ``seed`` seeds the random configurations and the rheotaxis noise.

    ``closed_loop`` validates the design by the loop (``problems/sensor/closed_loop.py``): the
    lateral-line scenarios ``rheotaxis.toml`` (Fig 7.9) and ``station_holding_high_re.toml``
    (Fig 7.10) flown with the design's angles and with the prototype's, ``closed_loop_duration`` s
    each (steady state after ``closed_loop_transient`` s), the nominal start and
    ``closed_loop_seeds`` seeded ones; the design fails if a figure is worse than
    ``(1 + closed_loop_margin)`` times the prototype's plus a floor. ``closed_loop_noise``:
    ``"scenario"`` (the loop files' σ_f, σ_p) or ``"design"`` (this problem's
    ``flow_sensors.sigma``, ``pressure_sensors.sigma``). The loops measure the squared normal
    flow (7.12), so the design's flow sensors must be ``normal_sq``.
    """

    U: GridSpec = field(default_factory=lambda: GridSpec(0.01, 0.6, 60))  # [m/s] speed axis of the validation grid-Bayes posterior
    alpha_deg: GridSpec = field(default_factory=lambda: GridSpec(-15.0, 15.0, 61))  # [deg] angle-of-attack axis of the validation grid-Bayes posterior
    n_random: int = 0  # [count] seeded random flow-sensor configurations compared by KL divergence (7.23)
    random_lattice_deg: float = 0.1  # [deg] spacing of the lattice the random configurations' angles are drawn from
    seed: int = 0  # [-] seed of the random configurations and of the rheotaxis noise
    modalities: bool = False  # [-] add the flow, pressure and fused likelihoods and their symmetrised KL (7.27) (Figs 7.7–7.8)
    kl_map_U: GridSpec = field(default_factory=lambda: GridSpec(0.05, 0.6, 12))  # [m/s] speed axis of the modality KL map
    kl_map_alpha_deg: GridSpec = field(default_factory=lambda: GridSpec(-15.0, 15.0, 7))  # [deg] angle-of-attack axis of the modality KL map
    rheotaxis: bool = False  # [-] run the rheotaxis closed loop (7.28) with the grid filter (Fig 7.9)
    rheotaxis_steps: int = 100  # [count] steps of the rheotaxis loop
    rheotaxis_dt: float = 0.1  # [s] step of the rheotaxis loop
    rheotaxis_gain: float = 1.0  # [1/s] rheotaxis gain K_α (K_α dt < 2)
    rheotaxis_alpha0_deg: float = 10.0  # [deg] initial angle of attack of the rheotaxis loop
    rheotaxis_alpha_des_deg: float = 0.0  # [deg] desired angle of attack α_des of the rheotaxis loop
    rheotaxis_sigma_flow: float = 0.02  # [m/s or (m/s)²] flow-measurement noise standard deviation of the rheotaxis loop
    rheotaxis_sigma_pressure: float = 0.08  # [kPa] pressure-difference noise standard deviation of the rheotaxis loop
    rheotaxis_process_var: tuple[float, ...] = (0.025, 0.05)  # [(m/s)²/s, rad²/s] process-noise variance rates Σ_p of (U, α); per-step variance Σ_p dt
    closed_loop: bool = False  # [-] also validate the design in the lateral-line closed loops (Figs 7.9–7.10)
    closed_loop_duration: float = 20.0  # [s] length of each closed-loop run
    closed_loop_transient: float = 10.0  # [s] time after which a closed-loop run counts as steady
    closed_loop_seeds: int = 5  # [count] seeded starts flown besides the nominal one
    closed_loop_margin: float = 0.25  # [-] the design fails if a figure is worse than (1 + margin) × the prototype's plus a floor
    closed_loop_noise: Literal["scenario", "design"] = "scenario"  # [-] sensor noise of the loops: the loop files' σ_f, σ_p, or this design's sigmas

    def __post_init__(self) -> None:
        self._check_grids()
        count(self.n_random, "validation.n_random", minimum=0)
        # each configuration holds its sensor indices (at most _MAX_CONFIG_SENSORS) and its KL value
        check_budget("validation.n_random", self.n_random, item_bytes=8 * (_MAX_CONFIG_SENSORS + 1),
                     limit=CANDIDATE_BUDGET, what="random configurations")
        lat = positive_float(self.random_lattice_deg, "validation.random_lattice_deg", unit="degrees")
        if lat > 10:
            raise ProblemValueError("validation.random_lattice_deg", f"must be in (0, 10] degrees, got {lat}")
        count(self.seed, "validation.seed", minimum=0)
        _flag("validation.modalities", self.modalities)
        _flag("validation.rheotaxis", self.rheotaxis)
        self._check_rheotaxis()
        self._check_closed_loop()

    def _check_closed_loop(self) -> None:
        _flag("validation.closed_loop", self.closed_loop)
        dur = positive_float(self.closed_loop_duration, "validation.closed_loop_duration", unit="s")
        tr = positive_float(self.closed_loop_transient, "validation.closed_loop_transient", unit="s")
        if not tr < dur:
            raise ProblemValueError("validation.closed_loop_transient", f"must be shorter than closed_loop_duration "
                                                                        f"({dur:g} s), got {tr:g}")
        if dur > _MAX_CLOSED_LOOP_S:
            raise ProblemValueError("validation.closed_loop_duration", f"must be <= {_MAX_CLOSED_LOOP_S:g} s, got {dur:g}")
        if count(self.closed_loop_seeds, "validation.closed_loop_seeds", minimum=0) > _MAX_CLOSED_LOOP_SEEDS:
            raise ProblemValueError("validation.closed_loop_seeds", f"must be <= {_MAX_CLOSED_LOOP_SEEDS}, "
                                                                    f"got {self.closed_loop_seeds}")
        if finite_float(self.closed_loop_margin, "validation.closed_loop_margin") < 0:
            raise ProblemValueError("validation.closed_loop_margin", f"must be >= 0, got {self.closed_loop_margin}")
        _choice("validation.closed_loop_noise", self.closed_loop_noise, ("scenario", "design"))

    def _check_grids(self) -> None:
        for name in ("U", "alpha_deg", "kl_map_U", "kl_map_alpha_deg"):
            _kind(f"validation.{name}", getattr(self, name), GridSpec)
        for name in ("U", "alpha_deg"):
            if getattr(self, name).num < 2:
                raise ProblemValueError(f"validation.{name}", "the validation grid needs at least 2 nodes per axis")
        if self.U.start <= 0:
            raise ProblemValueError("validation.U", f"speeds must be > 0 m/s, got start = {self.U.start}")
        _within("validation.alpha_deg", self.alpha_deg.values(), *ALPHA_RANGE_DEG, "degrees")
        _within("validation.kl_map_U", self.kl_map_U.values(), self.U.start, self.U.stop, "m/s (the validation grid)")
        _within("validation.kl_map_alpha_deg", self.kl_map_alpha_deg.values(), self.alpha_deg.start,
                self.alpha_deg.stop, "degrees (the validation grid)")

    def _check_rheotaxis(self) -> None:
        count(self.rheotaxis_steps, "validation.rheotaxis_steps", minimum=2)
        check_budget("validation.rheotaxis_steps", self.rheotaxis_steps, limit=MAX_RHEOTAXIS_STEPS, what="steps")
        dt = positive_float(self.rheotaxis_dt, "validation.rheotaxis_dt", unit="s")
        gain = positive_float(self.rheotaxis_gain, "validation.rheotaxis_gain", unit="1/s")
        if not gain * dt < 2:
            raise ProblemValueError("validation.rheotaxis_gain", f"K_α dt must be < 2 for the discrete loop to converge, "
                                                                 f"got {gain} × {dt} = {gain * dt:g}")
        lo, hi = self.alpha_deg.start, self.alpha_deg.stop
        for name in ("rheotaxis_alpha0_deg", "rheotaxis_alpha_des_deg"):
            _within(f"validation.{name}", np.array([finite_float(getattr(self, name), f"validation.{name}")]), lo, hi,
                    "degrees (the validation grid)")
        positive_float(self.rheotaxis_sigma_flow, "validation.rheotaxis_sigma_flow")
        positive_float(self.rheotaxis_sigma_pressure, "validation.rheotaxis_sigma_pressure", unit="kPa")
        if len(self.rheotaxis_process_var) != 2:
            raise ProblemValueError("validation.rheotaxis_process_var", "give two variance rates >= 0 ((m/s)²/s, rad²/s)")
        for v in self.rheotaxis_process_var:
            if finite_float(v, "validation.rheotaxis_process_var") < 0:
                raise ProblemValueError("validation.rheotaxis_process_var", f"variance rates must be >= 0, got {v}")


@dataclass(frozen=True)
class SolverSpec:
    """Default method of ``trajopt run``."""

    method: Literal["grid", "convex", "greedy", "milp"] = "convex"  # [-] default subset solver of trajopt run: exhaustive, convex relaxation, greedy, or MILP

    def __post_init__(self) -> None:
        _choice("solver.method", self.method, _METHODS)


_PARTS = {"foil": FoilSpec, "flow_sensors": FlowSensors, "pressure_sensors": PressureSensors,
          "operating_point": OperatingPoint, "envelope": Envelope, "objective": Objective,
          "validation": ValidationSpec, "solver": SolverSpec}


@dataclass(frozen=True)
class SensorPlacement:
    """Observability-based sensor placement on a Joukowski foil (§7.3), frozen and self-validating.

    Examples
    --------
    >>> from trajopt.problems.sensor.problem import SensorPlacement, FlowSensors
    >>> p = SensorPlacement(flow_sensors=FlowSensors(n=3))
    >>> from trajopt.solvers import solve
    >>> r = solve(p, "greedy")
    >>> r.x["flow_sensors_deg"]
    (154.5, 180.0, 205.5)
    """

    study: Literal["sensor_placement"] = "sensor_placement"  # [-] study key of the problem file
    title: str = ""  # [-] free-text title of the problem file, shown in the report
    foil: FoilSpec = field(default_factory=FoilSpec)
    flow_sensors: FlowSensors = field(default_factory=FlowSensors)
    pressure_sensors: PressureSensors = field(default_factory=PressureSensors)
    operating_point: OperatingPoint = field(default_factory=OperatingPoint)
    envelope: Envelope = field(default_factory=Envelope)
    objective: Objective = field(default_factory=Objective)
    validation: ValidationSpec = field(default_factory=ValidationSpec)
    solver: SolverSpec = field(default_factory=SolverSpec)

    def __post_init__(self) -> None:
        _choice("study", self.study, ("sensor_placement",))
        if not isinstance(self.title, str):
            raise ProblemTypeError("title", f"expected a string, got {self.title!r}")
        for name, cls in _PARTS.items():
            _kind(name, getattr(self, name), cls)
        if self.flow_sensors.n + self.pressure_sensors.n == 0:
            raise ProblemValueError("flow_sensors.n", "place at least one sensor (flow_sensors.n or pressure_sensors.n)")
        if self.objective.gramian == "empirical" and self.pressure_sensors.n > 0:
            raise ProblemValueError("objective.gramian", "the empirical Gramian is offered for flow sensors only; use 'analytic'")
        if self.objective.robust != "nominal" and self.envelope.points().shape[0] < 2:
            raise ProblemValueError("envelope", f"robust = {self.objective.robust!r} needs an envelope of two or more points")
        self.truth_index()  # the operating point must be a validation-grid node
        if self.validation.closed_loop and self.flow_sensors.n > 0 and self.flow_sensors.measurement != "normal_sq":
            raise ProblemValueError("validation.closed_loop", f"the loops measure the squared normal flow (7.12): "
                                                              f"flow_sensors.measurement must be 'normal_sq', got "
                                                              f"{self.flow_sensors.measurement!r}")

    # --- models ---------------------------------------------------------------------------
    def build_foil(self) -> JoukowskiFoil:
        return self.foil.build()

    def flow_model(self, U: float | None = None, alpha_deg: float | None = None) -> FoilUniformFlow:
        """The uniform flow (7.2) at the operating point (or at the given one)."""
        u = self.operating_point.U if U is None else U
        a = self.operating_point.alpha_deg if alpha_deg is None else alpha_deg
        return FoilUniformFlow(foil=self.build_foil(), U=float(u), alpha=float(np.deg2rad(a)))

    def operating_points(self) -> np.ndarray:
        """``(U, α)`` (m/s, rad) the objective is evaluated at, shape (K, 2)."""
        if self.objective.robust == "nominal":
            return np.array([[self.operating_point.U, np.deg2rad(self.operating_point.alpha_deg)]])
        return self.envelope.points()

    def lateral_line(self, x: dict | None = None) -> LateralLine:
        """The array of a decision ``x`` (``{"flow_sensors_deg": [...], "pressure_sensors_deg": [...]}``)."""
        x = x or {}
        return LateralLine(foil=self.build_foil(), flow_angles_deg=tuple(x.get("flow_sensors_deg", ())),
                           pressure_angles_deg=tuple(x.get("pressure_sensors_deg", ())), length=self.flow_sensors.length,
                           measurement=self.flow_sensors.measurement, rho=self.pressure_sensors.rho)

    # --- the subset-problem protocol -------------------------------------------------------
    @property
    def objective_metric(self) -> str:
        return self.objective.metric

    @property
    def sense(self) -> str:
        return metric_sense(self.objective.metric)

    @property
    def metric_names(self) -> tuple[str, ...]:
        names = tuple(METRICS) + ("diag_0", "diag_1")
        return names if self.objective.metric in names else names + (self.objective.metric,)

    def flow_information(self, angles: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Per-sensor noise-weighted Gramians of flow sensors, shape (K, S, 2, 2)."""
        fs, ob = self.flow_sensors, self.objective
        flow = self.flow_model()
        kw = dict(sigma=fs.noise, length=fs.length, measurement=fs.measurement, theta=points,
                  parameterisation=ob.parameterisation)
        if ob.gramian == "empirical":
            return empirical_flow_sensor_information(flow, angles, eps=ob.eps, **kw)
        return flow_sensor_information(flow, angles, **kw)

    def pressure_information(self, angles: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Per-pair noise-weighted Gramians of pressure differences, shape (K, S, S, 2, 2)."""
        ps = self.pressure_sensors
        return pressure_pair_information(self.flow_model(), angles, sigma=ps.sigma, theta=points, rho=ps.rho,
                                         parameterisation=self.objective.parameterisation)

    def design(self, metric_name: str | None = None) -> DesignGramians:
        """The per-candidate information and objective the subset solvers work on (cached)."""
        return self._design(metric_name or self.objective.metric)

    @functools.lru_cache(maxsize=8)  # noqa: B019 - the problem is frozen and hashable
    def _design(self, metric_name: str) -> DesignGramians:
        pts = self.operating_points()
        groups = []
        if self.flow_sensors.n > 0:
            a = self.flow_sensors.candidates.angles()
            groups.append(SensorGroup("flow_sensors_deg", a, self.flow_sensors.n, linear=self.flow_information(a, pts)))
        if self.pressure_sensors.n > 0:
            a = self.pressure_sensors.candidates.angles()
            groups.append(SensorGroup("pressure_sensors_deg", a, self.pressure_sensors.n,
                                      pairwise=self.pressure_information(a, pts)))
        return DesignGramians(tuple(groups), metric_name, self.objective.robust, pts, self.parameter_names,
                              self.objective.rtol)

    @property
    def parameter_names(self) -> tuple[str, str]:
        """Names of the Gramian's parameters in the objective's parameterisation."""
        return ("ln_U", "alpha") if self.objective.parameterisation == "log_speed" else ("U", "alpha")

    def evaluate_design(self, x: dict, metric_name: str | None = None) -> float:
        """Objective of a decision, recomputed from the lateral line (not from the candidate cache)."""
        d = self.design(metric_name)
        ll = self.lateral_line(x)
        fs, ps = self.flow_sensors, self.pressure_sensors
        w = ll.information(self.flow_model(), self.operating_points(), sigma_flow=fs.noise, sigma_pressure=ps.sigma,
                           parameterisation=self.objective.parameterisation)
        return float(d.objective(w))

    # --- the validation grid ----------------------------------------------------------------
    def validation_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """Grid axes of the one-shot posteriors: U (m/s) and α (degrees)."""
        return self.validation.U.values(), self.validation.alpha_deg.values()

    def truth_index(self) -> tuple[int, int]:
        """Grid multi-index of the operating point (which must be a node of the validation grid)."""
        u, a = self.validation_axes()
        iu = int(np.argmin(np.abs(u - self.operating_point.U)))
        ia = int(np.argmin(np.abs(a - self.operating_point.alpha_deg)))
        if abs(u[iu] - self.operating_point.U) > 1e-9 * max(1.0, abs(u[iu])):
            raise ProblemValueError("validation.U", f"the operating point U = {self.operating_point.U} must be a grid node "
                                                    f"(nearest {u[iu]:.6g})")
        if abs(a[ia] - self.operating_point.alpha_deg) > 1e-9 * max(1.0, abs(a[ia])):
            raise ProblemValueError("validation.alpha_deg", f"the operating point alpha_deg = {self.operating_point.alpha_deg} "
                                                            f"must be a grid node (nearest {a[ia]:.6g})")
        return iu, ia

    def flow_table(self, angles: np.ndarray, kind: str | None = None, U_axis=None, alpha_deg_axis=None) -> np.ndarray:
        """Measurements of flow sensors (or ``kind="pressure"``) over the validation grid, (S, nU, nα)."""
        u, a = self.validation_axes()
        u = u if U_axis is None else np.asarray(U_axis, dtype=float)
        a = a if alpha_deg_axis is None else np.asarray(alpha_deg_axis, dtype=float)
        kind = kind or self.flow_sensors.measurement
        return uniform_flow_table(self.build_foil(), angles, u, np.deg2rad(a), kind=kind,
                                  length=self.flow_sensors.length, rho=self.pressure_sensors.rho)

    # --- the analyses of problems/sensor/analysis.py, for this problem ------------------------
    def max_speed_angle(self, alpha_deg: float, *, upper: bool = True, U: float | None = None) -> float:
        """Polar angle (deg) of the fastest flow at the sensor tips on one side (§7.3.2)."""
        from trajopt.problems.sensor.analysis import max_speed_angle

        return max_speed_angle(self, alpha_deg, upper=upper, U=U)

    def heuristic_configuration(self, n: int | None = None, alpha_step_deg: float | None = None) -> tuple[float, ...]:
        """The §7.3.2 placement (Fig 7.5); see :func:`trajopt.problems.sensor.analysis.heuristic_configuration`."""
        from trajopt.problems.sensor.analysis import heuristic_configuration

        return heuristic_configuration(self, n, alpha_step_deg)

    def one_shot_kl(self, configurations: list | np.ndarray, angles: np.ndarray | None = None) -> np.ndarray:
        """KL(δ_truth ‖ posterior) of flow-sensor configurations (Fig 7.6), nats; see
        :func:`trajopt.problems.sensor.analysis.one_shot_kl`."""
        from trajopt.problems.sensor.analysis import one_shot_kl

        return one_shot_kl(self, configurations, angles)

    def random_lattice(self) -> np.ndarray:
        """The lattice random configurations are drawn from, degrees."""
        from trajopt.problems.sensor.analysis import random_lattice

        return random_lattice(self)

    def random_configurations(self, n_configs: int | None = None, seed: int | None = None) -> np.ndarray:
        """Indices into :meth:`random_lattice` of seeded random configurations, shape (C, N_f)."""
        from trajopt.problems.sensor.analysis import random_configurations

        return random_configurations(self, n_configs, seed)

    def describe(self) -> dict:
        """Fields a report states next to the results."""
        fs, ps = self.flow_sensors, self.pressure_sensors
        return {
            "foil": {"R_cm": self.foil.R, "xi0_cm": self.foil.xi0, "c0_cm": self.build_foil().c0},
            "flow_sensors": {"n": fs.n, "measurement": fs.measurement, "length_cm": fs.length, "sigma": fs.noise,
                             "candidates": int(fs.candidates.angles().size)},
            "pressure_sensors": {"n": ps.n, "sigma_kPa": ps.sigma, "candidates": int(ps.candidates.angles().size)},
            "operating_point": {"U_m_s": self.operating_point.U, "alpha_deg": self.operating_point.alpha_deg},
            "objective": {"metric": self.objective.metric, "robust": self.objective.robust,
                          "parameterisation": self.objective.parameterisation, "gramian": self.objective.gramian,
                          "operating_points": int(self.operating_points().shape[0])},
        }
