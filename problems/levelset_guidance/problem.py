"""Study: level-set cost-to-go guidance of the follower, and its comparison with receding-horizon guidance
(§6.4.2, §6.5; Figs 6.3(c), 6.4(d–f), 6.5(d–f)).

The cost-to-go ``J_W(r) = min ∫ l ds`` to the slot ``r_des`` (2.7) is fast-marched once over the
wake study's cost grid, and the follower steers by ``u = −K_W ∇J_W(r̂)``, ``|u| <= u_max``
(2.8)/(6.15), on the grid Bayes estimate ``r̂``. Three kinds of run:

* ``run = "cost_to_go"`` (Fig 6.3(c)): the field to ``guidance.target`` and the path followed
  down it from ``guidance.start`` (:func:`trajopt.levelset.follow_path`);
* ``run = "closed_loop"`` (Figs 6.4(d–f), 6.5(d–f)): the law flown on the wake study's sensing
  loop (true leader, noisy ``ΔC_p`` and sign readings, 5 Hz grid filter) for ``guidance.t_final``;
* ``run = "comparison"``: ``comparison.runs`` seeded closed loops of the level-set law and as
  many of the receding-horizon law of :mod:`trajopt.problems.wake_guidance` on the same settings
  (seed ``comparison.first_seed + k``: it sets the measurement noise and a Gaussian offset of
  ``comparison.start_jitter`` wingspans of the true start, so that the initial estimate varies
  too: with ``ΔC_p`` noise of 1e-5 the first readings alone put the MAP of the uniform prior on
  the same node for almost every seed, and the runs would repeat one another).

Why a method of its own. The level-set law has nothing to solve per cycle: its "solve" is one
fast march and a closed loop of look-ups, with its own statuses (a start the march cannot
reach is ``infeasible``), options and compute profile. A ``guidance.law`` switch inside
``wake_guidance`` would make the IPOPT back-end fly a law that never calls IPOPT, so the law
is ``method = "levelset"`` (back-end :mod:`trajopt.solvers.levelset`, protocol
:class:`trajopt.solvers.protocols.LevelSetProblem`); the comparison calls the ``ipopt`` back-end of the
receding-horizon problem built from the same file (:meth:`LevelSetGuidance.receding_problem`).

Cost choice. ``levelset.cost_kind = "log"`` (the shipped files) marches
``l = ln(ξ/ξ_min) + log_offset``; ``"as_given"`` marches ``l = ξ`` as §6.4.2 writes it. ξ spans
eleven orders of magnitude over the ±2-wingspan map, so under ``"as_given"`` the field is a deep
funnel into the best-observed strip and its gradient varies by as much: on Fig 6.3(c) the
follower stalls on a fast-marching artefact 2.75 wingspans short of the target, where every
discrete neighbour is higher (``trajopt run levelset_cost_to_go --set
'levelset.cost_kind="as_given"'`` exits 1 with that message). The log cost trades orders of
magnitude of ξ against distance, as the reference's receding-horizon cost does (§6.4.1).

Problem files: ``levelset_cost_to_go.toml``, ``formation_flight_levelset.toml``,
``refuelling_levelset.toml``, ``guidance_comparison.toml``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from trajopt.problems.spec import file_fields
from trajopt.problems.wake_guidance.problem import (
    CostMapSpec,
    EstimatorSpec,
    GuidanceSpec,
    SensorSpec,
    TruthSpec,
    WakeGuidance,
)
from trajopt.problems.wake_guidance.problem import SolverSpec as RecedingSolverSpec
from trajopt.problems.wake_observability.problem import WakeModel
from trajopt.errors import ProblemTypeError, ProblemValueError, check_budget
from trajopt.levelset import COST_KINDS, CostToGo, LevelSetFeedback, cost_to_go
from trajopt.wake.tracking import WakeSensingLoop
from trajopt import checks
from trajopt.parallel import BACKENDS

__all__ = ["LevelSetSpec", "ComparisonSpec", "LevelSetValidation", "LevelSetSolverSpec", "LevelSetGuidance",
           "LIBRARY_FIELDS", "wake_cost_to_go"]

#: the level-set library's parameter names → the problem file's fields
LIBRARY_FIELDS = {"target": "guidance.target", "axes": "cost.points", "target_radius": "levelset.target_radius",
                  "log_offset": "levelset.log_offset", "cost_kind": "levelset.cost_kind", "mask": "levelset.keep_out",
                  "cost": "cost", "gain": "levelset.gain", "u_max": "guidance.u_max"}

#: leader-relative kinematics (6.13): r moves by −u
MOTION_SIGN = -1


#: most seeded closed loops of a comparison per guidance law (20 in the shipped file); each keeps its trajectory
MAX_RUNS = 10_000

@dataclass(frozen=True)
class LevelSetSpec:
    """The level-set law (2.8)/(6.15) and its field.

    ``gain`` K_W (wingspans/s per unit of ``l``; ``|∇J| = l`` by the eikonal equation, so the
    command is ``K_W l`` until it saturates at ``guidance.u_max`` in norm); ``cost_kind`` and
    ``log_offset`` the marched cost (module notes); ``target_radius`` the target disc ρ in
    wingspans (0: the library's default of two cells); ``keep_out`` discs ``[y_L, z_L, radius]``
    excluded from the map (masked nodes the march and the follower never enter);
    ``no_overshoot`` bounds each command, held for one filter update (``1/estimator.rate``), by
    the distance left to the target disc, ``|u| ≤ J/(|∇J| Δt)``
    (:class:`trajopt.levelset.LevelSetFeedback`'s ``hold``), so the sampled loop stops on the
    disc rather than crossing it and chattering about the slot; ``false`` is (6.15) as written.
    """

    gain: float = 0.1  # [wingspans/s] gain K_W of u = −K_W ∇J_W (2.8)/(6.15), per unit of the running cost l
    cost_kind: Literal["log", "as_given"] = "log"  # [-] marched running cost: l = ln(ξ/ξ_min) + log_offset (log) or l = ξ (as_given)
    log_offset: float = 1.0  # [-] offset of the log cost: the running cost of the best-observed cell
    target_radius: float = 0.0  # [wingspans] radius ρ of the target disc of the march (0: two cells)
    keep_out: tuple[tuple[float, ...], ...] = ()  # [wingspans] discs [y_L, z_L, radius] the march and the follower never enter
    no_overshoot: bool = True  # [-] bound each held command by the distance left to the target disc, |u| <= J/(|∇J| Δt)

    def __post_init__(self) -> None:
        if not isinstance(self.no_overshoot, bool):
            raise ProblemTypeError("no_overshoot", f"must be true or false, got {self.no_overshoot!r}")
        if not (math.isfinite(self.gain) and self.gain > 0):
            raise ProblemValueError("gain", f"must be a finite number > 0, got {self.gain}")
        if self.cost_kind not in COST_KINDS:
            raise ProblemValueError("cost_kind", f"must be one of {', '.join(COST_KINDS)}, got {self.cost_kind!r}")
        if not (math.isfinite(self.target_radius) and self.target_radius >= 0):
            raise ProblemValueError("target_radius", f"must be >= 0 (0: two cells), got {self.target_radius}")
        for disc in self.keep_out:
            if len(disc) != 3 or not all(math.isfinite(v) for v in disc) or not disc[2] > 0:
                raise ProblemValueError("keep_out", f"each disc is [y_L, z_L, radius > 0], got {list(disc)}")


@dataclass(frozen=True)
class ComparisonSpec:
    """The seeded comparison: ``runs`` seeds from ``first_seed``, flown ``n_jobs`` at a time by
    :func:`trajopt.parallel.parallel_map` (``backend`` a joblib backend, "" for the default);
    ``start_jitter`` the standard deviation (wingspans) of the seeded offset of the true start;
    "ξ high" is ξ above its ``high_xi_quantile`` over the cost map."""

    runs: int = 20  # [count] seeded closed loops flown by each guidance law
    start_jitter: float = 0.1  # [wingspans] standard deviation of the seeded offset of the true start
    first_seed: int = 0  # [-] seed of the first run (run k uses first_seed + k)
    n_jobs: int = 2  # [count] runs flown at a time (-1: all cores)
    backend: str = ""  # [-] joblib backend of the runs (empty: the default)
    high_xi_quantile: float = 0.5  # [-] quantile of ξ over the cost map above which ξ counts as high

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise ProblemValueError("runs", f"must be >= 1, got {self.runs}")
        check_budget("runs", self.runs, limit=MAX_RUNS, what="seeded closed loops per law")
        checks.n_jobs(self.n_jobs, "n_jobs")
        if self.backend != "":  # "": the default back-end of trajopt.parallel.parallel_map
            checks.one_of(self.backend, "backend", BACKENDS)
        if not (math.isfinite(self.start_jitter) and self.start_jitter >= 0):
            raise ProblemValueError("start_jitter", f"must be a finite number >= 0, got {self.start_jitter}")
        if not 0.0 < self.high_xi_quantile < 1.0:
            raise ProblemValueError("high_xi_quantile", f"must be in (0, 1), got {self.high_xi_quantile}")


@dataclass(frozen=True)
class LevelSetValidation:
    """What the verdict holds a run to (``validate.py`` says why)."""

    slot_tolerance: float = 0.1  # [wingspans] the re-flown true final position must be within this of the slot
    estimate_cells: float = 2.0  # [cells] the final estimate must be within this many filter cells of the truth
    convergence_cells: float = 1.0  # [cells] the filter counts as converged when within this many cells of the truth
    reach_fraction: float = 1.0  # [-] fraction of comparison seeds that must reach the slot with the estimate
    convergence_time_max: float = 10.0  # [s] a closed loop's filter must have converged (within convergence_cells to the end) by this time

    def __post_init__(self) -> None:
        for name in ("slot_tolerance", "estimate_cells", "convergence_cells", "convergence_time_max"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ProblemValueError(name, f"must be a finite number > 0, got {v}")
        if not 0.0 < self.reach_fraction <= 1.0:
            raise ProblemValueError("reach_fraction", f"must be in (0, 1], got {self.reach_fraction}")


@dataclass(frozen=True)
class LevelSetSolverSpec:
    """Default solver of ``trajopt run``; ``warm_start`` is the receding-horizon law's in a comparison."""

    method: Literal["levelset"] = "levelset"  # [-] solver of trajopt run: the level-set law
    warm_start: bool = True  # [-] warm start of the receding-horizon law's cycles in a comparison


def _discs_mask(axis: np.ndarray, discs: tuple[tuple[float, ...], ...]) -> np.ndarray | None:
    """Nodes inside any keep-out disc, shape (n, n), or None without discs."""
    if not discs:
        return None
    yy, zz = np.meshgrid(axis, axis, indexing="ij")
    mask = np.zeros(yy.shape, dtype=bool)
    for y, z, radius in discs:
        mask |= np.hypot(yy - y, zz - z) <= radius
    return mask


def wake_cost_to_go(axis: np.ndarray, xi: np.ndarray, target: np.ndarray, spec: LevelSetSpec) -> CostToGo:
    """The cost-to-go (2.7) of ξ on the square cost grid, library errors named by the file's fields.

    Parameters
    ----------
    axis : ndarray, shape (n,)
        Either coordinate of the cost grid, wingspans.
    xi : ndarray, shape (n, n)
        The unobservability index (2.20) at the nodes (> 0, not NaN).
    target : ndarray, shape (2,)
        ``r_des``, wingspans.
    spec : LevelSetSpec

    Returns
    -------
    CostToGo

    Raises
    ------
    ProblemValueError
        Under the file's names (:data:`LIBRARY_FIELDS`): a target outside the grid or on a
        keep-out disc (``guidance.target``), a bad cost (``cost``), a grid too coarse for the
        disc (``cost.points``), ...
    """
    with file_fields(LIBRARY_FIELDS):
        return cost_to_go((axis, axis), xi, target, mask=_discs_mask(axis, spec.keep_out),
                          target_radius=spec.target_radius or None, cost_kind=spec.cost_kind,
                          log_offset=spec.log_offset)


@dataclass(frozen=True)
class LevelSetGuidance:
    """Level-set follower guidance on the wake's unobservability index, frozen and self-validating.

    The :class:`trajopt.solvers.protocols.LevelSetProblem` of ``method="levelset"``. The tables
    ``model`` … ``estimator`` are those of the receding-horizon files (same names, same
    checks: a :class:`~trajopt.problems.wake_guidance.problem.WakeGuidance` is built from them on
    construction); ``levelset``, ``comparison`` and ``validation`` are this study's.
    """

    study: Literal["levelset_guidance"] = "levelset_guidance"  # [-] study key of the problem file
    run: Literal["cost_to_go", "closed_loop", "comparison"] = "closed_loop"  # [-] the cost-to-go field and its path, one closed loop, or the seeded comparison with receding horizon
    model: WakeModel = field(default_factory=WakeModel)
    cost: CostMapSpec = field(default_factory=CostMapSpec)  # [-] the running cost map: log ξ of the ΔC_p Gramian (2.15) on a grid of leader positions
    guidance: GuidanceSpec = field(default_factory=GuidanceSpec)
    truth: TruthSpec = field(default_factory=TruthSpec)
    sensors: SensorSpec = field(default_factory=SensorSpec)
    estimator: EstimatorSpec = field(default_factory=EstimatorSpec)
    levelset: LevelSetSpec = field(default_factory=LevelSetSpec)
    comparison: ComparisonSpec = field(default_factory=ComparisonSpec)  # [-] the seeded comparison of the level-set and receding-horizon laws
    validation: LevelSetValidation = field(default_factory=LevelSetValidation)
    solver: LevelSetSolverSpec = field(default_factory=LevelSetSolverSpec)
    title: str = ""  # [-] free-text title of the problem file, shown in the report
    _receding: Any = field(init=False, repr=False, compare=False)  # WakeGuidance
    _field: Any = field(init=False, repr=False, compare=False)  # CostToGo

    def __post_init__(self) -> None:
        receding = WakeGuidance(run="plan" if self.run == "cost_to_go" else "closed_loop", model=self.model,
                                cost=self.cost, guidance=self.guidance, truth=self.truth, sensors=self.sensors,
                                estimator=self.estimator, solver=RecedingSolverSpec(warm_start=self.solver.warm_start),
                                title=self.title)
        cm = receding.cost_map()
        _, target = receding.endpoints()
        field_ = wake_cost_to_go(cm.y, np.exp(cm.values), target, self.levelset)
        object.__setattr__(self, "_receding", receding)
        object.__setattr__(self, "_field", field_)

    # --- the LevelSetProblem protocol ---------------------------------------------------------
    @property
    def run_kind(self) -> str:
        return self.run

    @property
    def t_final(self) -> float:
        return float(self.guidance.t_final)

    def endpoints(self) -> tuple[np.ndarray, np.ndarray]:
        """``(r0, r_des)``, wingspans."""
        return self._receding.endpoints()

    def cost_to_go(self) -> CostToGo:
        """The field, fast-marched on construction."""
        return self._field

    def feedback(self) -> LevelSetFeedback:
        """The law (6.15) on the field: gain ``levelset.gain``, ``|u| <= guidance.u_max``, ``ṙ = −u``;
        held for one filter update without overshoot when ``levelset.no_overshoot``."""
        hold = 1.0 / self.estimator.rate if self.levelset.no_overshoot else 0.0
        with file_fields(LIBRARY_FIELDS):
            return LevelSetFeedback(self._field, self.levelset.gain, self.guidance.u_max, MOTION_SIGN, hold)

    def log_xi(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The cost grid and its log ξ table (ny, nz), for the figures and the ξ-high threshold."""
        cm = self._receding.cost_map()
        return cm.y, cm.z, cm.values

    def high_log_xi(self) -> float:
        """The log ξ above which a position counts as poorly observed (``comparison.high_xi_quantile``)."""
        return float(np.quantile(self._receding.cost_map().values, self.comparison.high_xi_quantile))

    def closed_loop(self) -> WakeSensingLoop:
        """A fresh sensing loop (the receding-horizon files'), its noise seeded by ``truth.seed``."""
        return self._receding.closed_loop()

    def receding_problem(self) -> WakeGuidance:
        """The receding-horizon closed loop of the same settings (for the comparison)."""
        return self._receding

    def seeded(self, seed: int) -> LevelSetGuidance:
        """The closed loop of one comparison seed: ``truth.seed = seed`` and the start moved by a
        Gaussian offset of ``comparison.start_jitter`` wingspans drawn from ``seed``."""
        offset = np.random.default_rng([int(seed), 1]).normal(0.0, self.comparison.start_jitter, 2)
        start = tuple(float(v) for v in np.asarray(self.guidance.start) + offset)
        with file_fields({"guidance.start": "comparison.start_jitter"}):
            return replace(self, run="closed_loop", truth=replace(self.truth, seed=int(seed)),
                           guidance=replace(self.guidance, start=start))

    def seeds(self) -> list[int]:
        """The comparison's seeds."""
        c = self.comparison
        return [c.first_seed + k for k in range(c.runs)]

    def exact_cost(self, points: np.ndarray) -> np.ndarray:
        """log ξ by the per-point Gramian (the receding-horizon study's exact model), shape (M,)."""
        return self._receding.exact_cost(points)

    def describe(self) -> dict:
        """Settings a report states next to the results."""
        out = self._receding.describe()
        out.update(run=self.run, gain=self.levelset.gain, cost_kind=self.levelset.cost_kind,
                   target_radius=float(self._field.target_radius), no_overshoot=self.levelset.no_overshoot)
        return out
