"""Study: observability of the leader's wake from the follower's pressure sensors (§6.1–6.2, Fig 6.2).

How observable is ``Ω = (y_L, z_L, Γ_L)`` — the leader's position relative to the follower and
its wake circulation — from five ``ΔC_p`` sensors on the follower's 3/4-chord line (6.6)–(6.7)
and the sign of ``z_L`` (6.8), for a stationary leader anywhere in the ``(y_L, z_L)`` plane?
At every candidate position the empirical Gramian (2.15) of the six outputs with perturbations
``Ω ± ε_i e_i`` gives the unobservability index ξ (2.20), the condition number (2.21) and the
least observable state (the largest component of the σ_min eigenvector).

The follower is the lifting line of (6.2)–(6.5) (D horseshoe vortices, C-17 geometry), the
leader's wake the vortex pair (6.1); everything is in wingspans and cruise speeds. The
reference does not give Γ_L's nominal value or the perturbation sizes: the files state them,
and the least observable state depends on Γ_L's scale (targets.md, note under Fig 6.2).

:class:`WakeModel` and :class:`Observability` are shared with the guidance study
(:mod:`trajopt.problems.wake_guidance`), whose cost map is this study's ξ.

Problem files: ``problems/wake_observability.toml`` (Γ_L = 1), ``wake_observability_physical.toml``
(Γ_L = 0.05).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from trajopt.problems.spec import file_fields
from trajopt.problems.spec import GridSpec, decision_values
from trajopt.errors import CANDIDATE_BUDGET, ProblemValueError, check_budget
from trajopt.flows.lifting_line import (
    C17_ASPECT_RATIO,
    C17_CRUISE_SPEED,
    C17_SPAN_M,
    DEFAULT_N_VORTICES,
    STATE_NAMES,
    LiftingLine,
)
from trajopt.flows.wake import LeaderWake
from trajopt.checks import positive_float
from trajopt.wake.observability import (
    MAP_RTOL,
    gramian_metrics,
    local_gramians,
    observability_map,
    perturbation_sizes,
)

__all__ = ["WakeModel", "Observability", "Decision", "WakeValidation", "SolverSpec", "WakeObservability", "METRICS"]

#: The metrics a wake map reports, in the order of its data variables.
METRICS = ("unobservability_index", "condition_number", "least_observable_state")

_MODEL_FIELDS = {"aspect_ratio": "aspect_ratio", "n_vortices": "n_vortices", "alpha": "alpha",
                 "wake.span": "leader_span", "wake.core_radius": "core_radius"}


@dataclass(frozen=True)
class WakeModel:
    """The follower's lifting line (6.2)–(6.5) in the leader's vortex-pair wake (6.1).

    ``aspect_ratio``, ``n_vortices`` (D) and ``alpha`` (rad) define the follower's flat
    rectangular wing; ``leader_span`` is the leader's span in follower wingspans and
    ``core_radius`` its vortices' Lamb–Oseen core (0: the potential vortices of (6.1)).
    ``span_m`` and ``cruise_speed`` (m, m/s) convert commands in wingspans/s to the fractions of
    the cruise speed the lifting line takes as ``V_z``.
    """

    aspect_ratio: float = C17_ASPECT_RATIO  # [-] aspect ratio A of the follower's flat rectangular wing (default: the C-17's)
    n_vortices: int = DEFAULT_N_VORTICES  # [count] number D of horseshoe vortices of the lifting line
    alpha: float = 0.0  # [rad] geometric angle of attack of the follower's wing
    leader_span: float = 1.0  # [wingspans] leader wingspan b, in follower wingspans (the wake vortices are b apart)
    core_radius: float = 0.0  # [wingspans] Lamb–Oseen core radius of the wake vortices (0: potential vortices (6.1))
    span_m: float = C17_SPAN_M  # [m] follower wingspan, to convert wingspans/s to fractions of the cruise speed
    cruise_speed: float = C17_CRUISE_SPEED  # [m/s] cruise speed Q∞, to convert wingspans/s to fractions of the cruise speed
    _line: LiftingLine = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        with file_fields(_MODEL_FIELDS):
            line = LiftingLine(aspect_ratio=self.aspect_ratio, n_vortices=self.n_vortices, alpha=self.alpha,
                               wake=LeaderWake(span=self.leader_span, core_radius=self.core_radius))
        positive_float(self.span_m, "span_m")
        positive_float(self.cruise_speed, "cruise_speed")
        object.__setattr__(self, "_line", line)

    def line(self) -> LiftingLine:
        """The built (and LU-factored) lifting line."""
        return self._line

    @property
    def velocity_scale(self) -> float:
        """``b / Q∞`` (s): a velocity in wingspans/s times this is a fraction of the cruise speed."""
        return self.span_m / self.cruise_speed


@dataclass(frozen=True)
class Observability:
    """The empirical Gramian (2.15) of Ω: nominal ``Γ_L``, perturbations and sensor weights.

    ``eps = (ε_y, ε_z, ε_Γ)`` in wingspans, wingspans and wingspans × cruise speed;
    ``noise_std`` weights the ``ΔC_p`` outputs and ``sign_noise_std`` the sign output (both 1:
    (2.15) as printed); ``sign_sensor = false`` drops the sign output. ``rtol``: σ_min counts as
    zero below ``rtol σ_max`` (ξ = ∞).
    """

    gamma_l: float = 1.0  # [wingspans × cruise speed] nominal wake circulation Γ_L the Gramian is computed at
    eps: tuple[float, ...] = (1e-3, 1e-3, 1e-3)  # [wingspans, wingspans, wingspans × cruise speed] perturbations (ε_y, ε_z, ε_Γ) of the empirical Gramian (2.15)
    noise_std: float = 1.0  # [-] weight (noise standard deviation) of the ΔC_p outputs in the Gramian
    sign_noise_std: float = 1.0  # [-] weight (noise standard deviation) of the sign-of-z_L output (6.8)
    sign_sensor: bool = True  # [-] include the sign-of-z_L output (6.8)
    metric: Literal["unobservability_index", "condition_number"] = "unobservability_index"  # [-] metric of the map: unobservability index ξ (2.20) or condition number (2.21)
    rtol: float = MAP_RTOL  # [-] relative rank tolerance: σ_min counts as zero below rtol · σ_max (ξ = ∞)

    def __post_init__(self) -> None:
        perturbation_sizes(self.gamma_l, self.eps)  # names gamma_l or eps
        positive_float(self.noise_std, "noise_std")
        positive_float(self.sign_noise_std, "sign_noise_std")
        if not 0 <= self.rtol < 1:
            raise ProblemValueError("rtol", f"must be in [0, 1), got {self.rtol}")

    @property
    def perturbations(self) -> np.ndarray:
        """``(ε_y, ε_z, ε_Γ)`` as an array."""
        return np.asarray(self.eps, dtype=float)

    def map(self, line: LiftingLine, y: np.ndarray, z: np.ndarray, *, sign_sensor: bool | None = None):
        """The fast map (:func:`trajopt.wake.observability.observability_map`) on the product ``y × z``."""
        return observability_map(line, y_l=y, z_l=z, gamma_l=self.gamma_l, eps=self.eps, noise_std=self.noise_std,
                                 sign_noise_std=self.sign_noise_std,
                                 sign_sensor=self.sign_sensor if sign_sensor is None else sign_sensor, rtol=self.rtol)

    def at_points(self, line: LiftingLine, y: np.ndarray, z: np.ndarray, *, sign_sensor: bool | None = None) -> dict:
        """Metrics at arbitrary positions (:func:`~trajopt.wake.observability.local_gramians`), arrays of shape (M,)."""
        omega = np.stack([np.ravel(y), np.ravel(z), np.full(np.size(y), self.gamma_l)], axis=-1)
        w = local_gramians(line, omega, self.eps, noise_std=self.noise_std, sign_noise_std=self.sign_noise_std,
                           sign_sensor=self.sign_sensor if sign_sensor is None else sign_sensor)
        return gramian_metrics(w, self.rtol)


@dataclass(frozen=True)
class Decision:
    """Candidate leader positions: a value or a grid ``{start, stop, num}`` each, wingspans."""

    y_L: float | GridSpec = GridSpec(-2.0, 2.0, 201)  # [wingspans] candidate lateral positions y_L of the leader relative to the follower
    z_L: float | GridSpec = GridSpec(-2.0, 2.0, 201)  # [wingspans] candidate vertical positions z_L of the leader relative to the follower

    def __post_init__(self) -> None:
        for name in ("y_L", "z_L"):
            decision_values(getattr(self, name))


@dataclass(frozen=True)
class WakeValidation:
    """What the verdict holds the map to (``validate.py`` says why).

    ``loop_samples`` positions per axis (a strided subset of the map) are recomputed by the
    loop baseline within ``loop_rtol``; ξ must grow by ``growth_orders`` (min, max) orders of
    magnitude from the disc ``|r| <= 0.1`` to the ring ``|r| = 2`` wingspans; the least
    observable state must be one of ``least_observable`` on at least
    ``least_observable_fraction`` of the map; ``symmetry_rtol`` bounds
    ``|ξ(y, z) − ξ(y, −z)|/ξ``.
    """

    loop_samples: int = 12  # [count] map positions per axis recomputed by the loop baseline
    loop_rtol: float = 1e-6  # [-] relative tolerance of the loop baseline against the fast map
    symmetry_rtol: float = 1e-8  # [-] bound on |ξ(y, z) − ξ(y, −z)|/ξ
    growth_orders: tuple[float, ...] = (5.5, 8.5)  # [decades] [min, max] growth of ξ from the disc |r| <= 0.1 to the ring |r| = 2 wingspans
    least_observable: tuple[str, ...] = ("Gamma_L",)  # [-] states (y_L, z_L, Gamma_L) the least observable state must be one of
    least_observable_fraction: float = 0.8  # [-] fraction of the map on which the least observable state must be one of those

    def __post_init__(self) -> None:
        if self.loop_samples < 2:
            raise ProblemValueError("loop_samples", f"must be >= 2, got {self.loop_samples}")
        check_budget("loop_samples", self.loop_samples**2, limit=CANDIDATE_BUDGET, what="loop positions (loop_samples²)")
        for name in ("loop_rtol", "symmetry_rtol"):
            positive_float(getattr(self, name), name)
        lo_hi = tuple(float(v) for v in self.growth_orders)
        if len(lo_hi) != 2 or not lo_hi[0] < lo_hi[1]:
            raise ProblemValueError("growth_orders",
                                    f"expected [min, max] with min < max, got {list(self.growth_orders)}")
        bad = [s for s in self.least_observable if s not in STATE_NAMES]
        if bad or not self.least_observable:
            raise ProblemValueError("least_observable",
                                    f"name states among {', '.join(STATE_NAMES)}, got {list(self.least_observable)}")
        if not 0 < self.least_observable_fraction <= 1:
            raise ProblemValueError("least_observable_fraction",
                                    f"must be in (0, 1], got {self.least_observable_fraction}")


@dataclass(frozen=True)
class SolverSpec:
    """Default solver (``trajopt run`` uses it)."""

    method: Literal["grid", "parallel"] = "grid"  # [-] default solver of trajopt run: grid evaluation, serial or parallel
    n_jobs: int = 2  # [count] parallel workers (-1: all cores)


def _check_clear(line: LiftingLine, obs: Observability, y: np.ndarray, z: np.ndarray) -> None:
    """Raise naming ``decision.y_L`` when a (perturbed) candidate puts a wake vortex on a collocation point.

    Only rows within ``ε_z`` of ``z_L = 0`` can be singular; the library's own check runs on them.
    """
    near = z[np.abs(z) <= obs.perturbations[1] * (1.0 + 1e-9) + 1e-9]
    if near.size == 0 or line.wake.core_radius > 0:
        return
    try:
        obs.map(line, y, near)
    except ProblemValueError as exc:
        if exc.field != "leader_position":
            raise
        raise ProblemValueError("decision.y_L", "a candidate near z_L = 0: " + str(exc).split(": ", 1)[1]) from None


@dataclass(frozen=True)
class WakeObservability:
    """Observability of the leader's wake over candidate leader positions (Fig 6.2), frozen.

    The :class:`trajopt.solvers.protocols.GridProblem` of ``method="grid"``: the decision grid is
    ``(y_L, z_L)``, :meth:`evaluate` returns ξ, the condition number and the least observable
    state (0 = y_L, 1 = z_L, 2 = Γ_L) per candidate, and the best candidate is the most
    observable position.

    Examples
    --------
    >>> from trajopt.problems import load_problem
    >>> p = load_problem("wake_observability")
    >>> p.decision_grid()["y_L"].size
    201
    """

    study: Literal["wake_observability"] = "wake_observability"  # [-] study key of the problem file
    model: WakeModel = field(default_factory=WakeModel)
    decision: Decision = field(default_factory=Decision)
    observability: Observability = field(default_factory=Observability)
    validation: WakeValidation = field(default_factory=WakeValidation)
    solver: SolverSpec = field(default_factory=SolverSpec)
    title: str = ""  # [-] free-text title of the problem file, shown in the report

    def __post_init__(self) -> None:
        grid = self.decision_grid()
        _check_clear(self.model.line(), self.observability, grid["y_L"], grid["z_L"])

    # --- the GridProblem protocol -------------------------------------------------------------
    def decision_grid(self) -> dict[str, np.ndarray]:
        """The candidate leader positions ``{"y_L": (n_y,), "z_L": (n_z,)}``, wingspans."""
        return {"y_L": decision_values(self.decision.y_L), "z_L": decision_values(self.decision.z_L)}

    @property
    def objective_metric(self) -> str:
        return self.observability.metric

    @property
    def sense(self) -> str:
        return "min"

    def evaluate(self, points: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """ξ, condition number and least observable state at candidate positions, shape (M,) each.

        Candidates that fill a product of their distinct coordinates (a grid, or a chunk of
        one) are scored by the fast table map and gathered; scattered candidates by the
        per-point Gramians. Both are (2.15) with the same settings; status is 0 everywhere.
        """
        y = np.asarray(points["y_L"], dtype=float).ravel()
        z = np.asarray(points["z_L"], dtype=float).ravel()
        line, obs = self.model.line(), self.observability
        yu, zu = np.unique(y), np.unique(z)
        if yu.size * zu.size <= 4 * y.size:
            ds = obs.map(line, yu, zu)
            iy, iz = np.searchsorted(yu, y), np.searchsorted(zu, z)
            values = {m: np.asarray(ds[m].values, dtype=float)[iy, iz] for m in METRICS}
        else:
            m = obs.at_points(line, y, z)
            values = {k: np.asarray(m[k], dtype=float) for k in METRICS}
        return values, np.zeros(y.size, dtype=int)

    def describe(self) -> dict:
        """Settings a report states next to the results."""
        o = self.observability
        return {"gamma_l": o.gamma_l, "eps": list(o.eps), "noise_std": o.noise_std, "sign_noise_std": o.sign_noise_std,
                "sign_sensor": o.sign_sensor, "model": self.model.line().describe()}
